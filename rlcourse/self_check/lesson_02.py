"""Lesson 02's self-check, and the pieces of its checks and its find-the-bug (DQN on PixelPong).

``QUIZ``: five questions on the lesson's ideas (a Bellman target, epsilon-greedy's probabilities,
the target network, off-policy learning, double DQN's bias).

``loop_check_case``: a short training run on a small, fast config (``SMALL_LOOP_CONFIG``), the case on which
Exercise 2.7's check compares the learner's training loop with the course's (weights, optimiser, memory, history,
target refreshes: :class:`RefreshWatch`).

``planted_sample``: Exercise 2.8's shipped code, the replay memory's ``sample`` with a planted bug. For teachers:
it draws its rows below ``batch_size`` instead of below ``len(memory)``, so every batch comes from the first
``batch_size`` transitions ever stored, the first few steps of play, in which no point ends (until the memory
wraps around and overwrites those rows with another few steps). The run trains without an error; its mean Q stays
near 0 and its loss falls to almost nothing, while a healthy run's mean Q sinks steadily as the lost points' -1
flows back (results/02_research.md, "Find the bug in code").
"""

from __future__ import annotations

import numpy as np
import torch

from rlcourse.algos import dqn
from rlcourse.self_check import Question, Quiz

QUIZ = Quiz("Lesson 02 self-check", (
    Question(
        text=("A transition from the replay memory: $r = 0$, the point goes on (`terminated` = 0), the target "
              "network values the next screen at $Q'(s', \\text{UP}) = 0.5$ and $Q'(s', \\text{DOWN}) = -0.2$, "
              "and $\\gamma = 0.9$. What is DQN's target $y$ (the plain max target)?"),
        answer=0.45,
        tolerance=0.005,
        explanation=("$y = r + \\gamma (1 - \\text{terminated}) \\max_{a'} Q'(s', a')$ "
                     "$= 0 + 0.9 \\cdot 1 \\cdot \\max(0.5, -0.2) = 0.45$. Had the point ended there "
                     "(`terminated` = 1), the target would have been $r$ alone."),
        hint="Reread section 3: the target, then which of the two next values the max takes.",
    ),
    Question(
        text=("Epsilon-greedy with $\\epsilon = 0.1$ and two actions (UP, DOWN). With what probability does the "
              "agent take the greedy action?"),
        answer=0.95,
        tolerance=0.005,
        explanation=("With probability $1 - \\epsilon = 0.9$ it takes the greedy action; with probability "
                     "$\\epsilon = 0.1$ it draws uniformly from both actions, and half of those draws are the "
                     "greedy action again: $0.9 + 0.1 / 2 = 0.95$."),
        hint="Reread section 2: the random action may happen to be the greedy one.",
    ),
    Question(
        text="What is the target network for?",
        answer="b",
        choices={
            "a": "It is a second network that votes with the online one on which action to take while playing.",
            "b": ("It gives the targets, and is a copy of $Q$ refreshed only every few hundred updates, so the "
                  "regression's target stands still while $Q$ moves towards it."),
            "c": "It stores the best weights seen so far, to fall back on if training diverges.",
            "d": "It makes the targets unbiased: without it, the max over actions overestimates.",
        },
        explanation=("Regressing $Q_\\theta$ onto $r + \\gamma \\max Q_\\theta(s', \\cdot)$ with the same $\\theta$ "
                     "means each step also moves its own target, and errors can feed on themselves. A frozen copy "
                     "turns each stretch of updates into an ordinary regression. It does not remove the max's "
                     "bias (d): that is double DQN's job, and it needs both networks."),
        hint="Reread the optional block in section 1 ('Why does the naive deep version diverge?').",
    ),
    Question(
        text=("The training games are played epsilon-greedily, yet the target's max asks what the *best* next action "
              "is worth. Why may DQN learn the greedy policy's values from such games?"),
        answer="a",
        choices={
            "a": ("Q-learning is off-policy: its target does not depend on which action the playing policy takes "
                  "next, so transitions from any policy, old ones from the memory included, teach $Q^*$."),
            "b": "It may not: the epsilon-greedy moves bias the values, which is why epsilon falls to 0.02.",
            "c": "Because the replay memory only keeps the greedy transitions.",
            "d": "Because the Huber loss ignores the transitions where the action was random.",
        },
        explanation=("Each transition $(s, a, r, s')$ says what the game did after $a$ in $s$, whoever chose $a$; "
                     "the target then values $s'$ by its best action, not by the action the player took next. That "
                     "is what lets DQN reuse a replay memory of old play, and what REINFORCE, on-policy, cannot."),
        hint="Reread the end of section 2 and the comparison with REINFORCE in section 9.",
    ),
    Question(
        text=("Two actions are truly worth the same, and each estimate of their values carries an independent "
              "error of mean 0. What does the plain DQN target's $\\max_{a'} Q'(s', a')$ do on average, and "
              "what does double DQN change?"),
        answer="d",
        choices={
            "a": "The max is unbiased, as each estimate is; double DQN only halves its variance.",
            "b": "The max underestimates, as a noisy estimate is sometimes low; double DQN takes the larger of two.",
            "c": "The max overestimates; double DQN fixes it by refreshing the target network more often.",
            "d": ("The max overestimates, as it picks whichever error is positive; double DQN picks the action with "
                  "the online network and values it with the target network, whose error is independent of the "
                  "pick."),
        },
        explanation=("$\\mathbb{E}[\\max_a (Q + \\varepsilon_a)] \\ge \\max_a Q$: for two independent normal errors "
                     "of spread $\\sigma$ the max's mean is about $0.56\\sigma$ above the truth. Valuing the picked "
                     "action with another network's estimate, whose error did not take part in the pick, removes "
                     "most of it. Lesson 03's TD3 meets the same bias for continuous actions."),
        hint="Reread section 5 and its optional worked case.",
    ),
))

def planted_sample(memory: dqn.ReplayMemory, batch_size: int, rng: np.random.Generator) -> dqn.Batch:
    """Exercise 2.8's shipped code, with its planted bug (for teachers: the rows are drawn below ``batch_size``, not
    below ``len(memory)``, so every batch comes from the memory's first ``batch_size`` rows)."""
    if len(memory) == 0:
        raise ValueError("the replay memory is empty: add transitions before sampling")
    rows = rng.integers(0, batch_size, size=batch_size)  # the planted bug: batch_size where len(memory) belongs
    observations = dqn.unpack_observations(memory.observations[rows])
    next_observations = dqn.unpack_observations(memory.next_observations[rows])
    return dqn.Batch(
        observations=dqn.SparseInputs.from_pixels(observations, memory.block_sizes),
        actions=torch.from_numpy(memory.actions[rows]),
        rewards=torch.from_numpy(memory.rewards[rows]),
        next_observations=dqn.SparseInputs.from_pixels(next_observations, memory.block_sizes),
        terminated=torch.from_numpy(memory.terminated[rows]),
    )


# ---- Exercise 2.7's check: a short training run on a small, fast config --------------------------
class RefreshWatch:
    """The games of a training loop under check, recording at each step when the target network was refreshed.

    Behaves as the games (``encode``, ``step``); ``refreshes`` lists, for each step at which the target network's
    weights differ from those at the step before, the env steps played before it: the refreshes the loop made, by
    the env steps they came at (a refresh after the last step shows in the target network's weights afterwards).
    """

    def __init__(self, games, target_network: torch.nn.Module, num_envs: int) -> None:
        self.games, self.target_network, self.num_envs = games, target_network, int(num_envs)
        self.steps = 0
        self.refreshes: list[int] = []
        self._last = self._weights()

    def _weights(self) -> list[torch.Tensor]:
        return [value.detach().clone() for value in self.target_network.state_dict().values()]

    def encode(self):
        return self.games.encode()

    def step(self, actions):
        weights = self._weights()
        if any(not torch.equal(now, before) for now, before in zip(weights, self._last)):
            self.refreshes.append(self.steps * self.num_envs)
        self._last = weights
        self.steps += 1
        return self.games.step(actions)


SMALL_LOOP_CONFIG = dict(block_sizes=(8,), hidden_size=8, num_envs=4, batch_size=16, replay_capacity=300,
                         learning_starts=200, env_steps_per_update=2, target_update_every=25, epsilon_decay_steps=300,
                         env_kwargs={"max_episode_steps": 60})
"""a config small enough for a check to train twice in a few seconds: the memory wraps around, epsilon reaches its end,
more than one update per step, a few target refreshes, games cut by the time limit (every 60 steps) and points won
and lost"""


def loop_check_case(seed: int = 0, max_env_steps: int = 400, row_every_env_steps: int = 160, **changes) -> dict:
    """The arguments of one call of ``training_loop`` for a check: a short run of ``dqn.DQNConfig(**SMALL_LOOP_CONFIG,
    **changes)``, made from ``seed`` as ``dqn.train`` makes it (``dqn.training_parts``), with the reference functions,
    a history row every ``row_every_env_steps`` env steps and a fixed clock (so the rows' wall times agree), and
    the games watched for target refreshes (:class:`RefreshWatch`)."""
    from rlcourse.budgets import TrainingBudget

    config = dqn.DQNConfig(**{**SMALL_LOOP_CONFIG, **changes})
    budget = TrainingBudget(max_env_steps=max_env_steps)
    parts = dqn.training_parts(config, seed, budget)
    parts["games"] = RefreshWatch(parts["games"], parts["target_network"], config.num_envs)
    log = dqn.TrainingLog(budget, parts["q_network"], every_env_steps=row_every_env_steps, clock=_no_time)
    return dict(parts, functions=dqn.DQNFunctions(), log=log)


def _no_time() -> float:
    return 0.0

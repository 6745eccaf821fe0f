"""Lesson 02's self-check and find-the-bug exercise (DQN on PixelPong).

``QUIZ``: five questions on the lesson's ideas (a Bellman target, epsilon-greedy's probabilities,
the target network, off-policy learning, double DQN's bias). ``FIND_THE_BUG``: one question on a
run of ``dqn.train`` with a planted bug, passed as ``functions=planted_bug_functions()``.

For teachers: the planted bug is an inverted terminal mask, ``gamma * terminated * ...`` in both
targets. Every step inside a point gets the target r (0), and only the transition that ends a point
bootstraps. Q then learns each step's own reward: over the lesson's ``BUG_ENV_STEPS`` its mean Q
stays flat at the mean reward per step (just below 0) and the loss falls to almost 0, while a healthy
run's mean Q sinks steadily as the lost points' -1 flows back. (A target with no mask at all looks
like the healthy run over those env steps, which is why it is not the planted bug; the measurements
are in results/02_research.md, "The find-the-bug run".)
"""

from __future__ import annotations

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
        hint="Reread the end of section 2 and the comparison with REINFORCE in section 8.",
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

FIND_THE_BUG = Quiz("Lesson 02: find the bug", (
    Question(
        text=("The run above used `dqn.train` with one piece changed. Compare its curves with your run's over the "
              "same env steps. Which bug is it?"),
        answer="c",
        choices={
            "a": "The epsilon schedule never falls: every action is random, the whole run.",
            "b": ("The target has no terminal mask: after the transition that ends a point, it adds "
                  "$\\gamma$ times the value of the next point's first screen."),
            "c": ("The terminal mask is inverted (`terminated` where `1 - terminated` belongs): the target "
                  "bootstraps only from the transitions that end a point, and nowhere else."),
            "d": "The Huber loss's $\\delta$ is 100: it is a squared error for every error that occurs here.",
        },
        explanation=("With the mask inverted, every step inside a point gets the target $y = r = 0$, as if nothing "
                     "followed it, and only a point's last step bootstraps (from the next point's first screen). So "
                     "$Q$ learns each step's own reward and nothing of what comes after: its mean sits flat at the "
                     "mean reward per step (just below 0) and the loss falls to almost 0, an easy regression onto "
                     "near-constant targets. A healthy run's mean $Q$ sinks steadily over the same steps as the "
                     "lost points' -1 flows back through the screens before them; its points won rise later. With no mask at all (b) $Q$ would sum all the points to come and sink "
                     "*further* than the healthy run's, below -1 in a long run (over these env steps it looks much "
                     "like yours). A schedule stuck at 1 (a) would show in the epsilon curve itself. A squared error "
                     "(d) with errors below 1 is almost the Huber loss here: the curves would look like yours."),
        hint=("Reread section 8, 'Reading the training signals': what does a healthy run's mean $Q$ do while the agent "
              "still loses most points, and what would it do if no step's target looked beyond its own reward?"),
    ),
))


def _double_q_learning_target_inverted_mask(rewards: torch.Tensor, next_q_online: torch.Tensor,
                                            next_q_target: torch.Tensor, terminated: torch.Tensor,
                                            gamma: float) -> torch.Tensor:
    """The planted bug (for teachers): double DQN's target with ``terminated`` where ``1 - terminated`` belongs."""
    next_values = next_q_target.gather(1, next_q_online.argmax(dim=1, keepdim=True)).squeeze(1)
    return rewards + gamma * terminated * next_values  # the mask inverted


def _q_learning_target_inverted_mask(rewards: torch.Tensor, next_q_values: torch.Tensor, terminated: torch.Tensor,
                                     gamma: float) -> torch.Tensor:
    """The same bug in the plain target, so the run has it whichever target its config uses."""
    return rewards + gamma * terminated * next_q_values.max(dim=1).values


def planted_bug_functions() -> dqn.DQNFunctions:
    """The pieces of the find-the-bug run: the reference's, except both targets, whose terminal mask is inverted."""
    return dqn.DQNFunctions(double_q_learning_target=_double_q_learning_target_inverted_mask,
                            q_learning_target=_q_learning_target_inverted_mask)

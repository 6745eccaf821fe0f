"""Lesson 06's self-check (rollout budgets, the numpy trap, compounding error, a fair control) and the planted
code of its find-the-bug exercise (6.6).

For teachers: :func:`planted_dagger_iteration` is the code the learner's notebook ships for exercise 6.6, one
DAgger iteration written out, whose relabelling passes the learner (``policy.policy``) where the expert belongs.
The buffer grows as it should, but every pair added after behaviour cloning says "do what you did": the learner
is trained towards itself. Its loss on the buffer falls as far as the healthy run's or further (its own actions
are the easiest labels there are), while the expert's disagreement with it on the states it reaches stays around
behaviour cloning's level or above it, far above the healthy run's, and the return falls below behaviour cloning's:
DAgger trained on its own mistakes. The lesson runs it through ``run_dagger(..., functions=...)`` and shows
its stored full-budget curves (``results/06_curves_find_the_bug.json``) beside a healthy run's.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch

from rlcourse.algos import imitation
from rlcourse.self_check import Question, Quiz

QUIZ = Quiz("Self-check: lesson 06", (
    Question(
        "`collect_trajectories` with `min_steps` = 2000 and `max_episode_steps` = 1000: the expert's first "
        "episode falls after 700 steps, every later one lasts the full 1000. How many steps does it return?",
        answer=2700, tolerance=0,
        explanation="Whole episodes until the budget is reached: 700 (not enough), 1700 (not enough), 2700 "
                    "(done). The last episode is finished, not cut at 2000, so a budget of 2000 steps gives "
                    "2000 *or more*, and \"2 rollouts\" are 2000 steps only if neither falls.",
        hint="Reread section 2's table: is `EXPERT_STEPS` a number of episodes, or a budget of whole episodes?",
    ),
    Question(
        "A learner writes BC's loss from `policy.policy(observations)` (the numpy action) instead of "
        "`policy(torch.as_tensor(observations))`. What happens when it trains?",
        choices={
            "a": "it trains as before, only slower, because of the conversions",
            "b": "`loss.backward()` raises: the loss has no path back to the weights",
            "c": "the loss falls to 0 at once, because numpy arrays are treated as constants",
            "d": "it trains, but towards the negative of the expert's actions",
        },
        answer="b",
        explanation="Converting to numpy leaves the autograd graph: the loss $L(\\theta)$ is then a number built "
                    "from constants, with nothing that requires a gradient, and `backward` says \"element 0 of "
                    "tensors does not require grad\". The loss must use the network's tensor output "
                    "$\\pi_\\theta(s_i)$, which carries the graph to $\\theta$.",
        hint="Reread section 4, *The trap*, and run its cell again.",
    ),
    Question(
        "Sections 6 and 7's bounds, with the per-step mistake probability $\\epsilon$ held fixed: the episode "
        "grows from $T = 100$ to $T = 1000$ steps. About how many times larger may BC's bound on the expected "
        "cost become (DAgger's grows 10 times)?",
        answer=100, tolerance=5,
        explanation="BC's bound is $\\epsilon T + \\epsilon T (T + 1) = O(\\epsilon T^2)$: ten times the "
                    "horizon, about a hundred times the bound (98 exactly). A mistake at step $t$ can be paid "
                    "for at every later step, and the chance of having made one grows like $\\epsilon t$. DAgger "
                    "measures its error on its own states, $\\epsilon T$, so ten times the horizon is ten times "
                    "the bound.",
        hint="Reread the optional derivation of section 6: how does the sum over $t$ of $\\epsilon + 2\\epsilon t$ "
             "grow with $T$?",
    ),
    Question(
        "DAgger's final learner took `DAGGER_ITERATIONS + 1` times as many gradient steps as BC's. Which run tells "
        "you whether DAgger's *data* (the relabelled states), rather than its extra training, closes BC's gap?",
        choices={
            "a": "DAgger again with another seed",
            "b": "BC trained for as many gradient steps as DAgger's learner, on the expert data alone",
            "c": "BC trained for `TRAIN_STEPS` steps on twice as much expert data",
            "d": "DAgger with `TRAIN_STEPS` gradient steps in all, spread over its iterations",
        },
        answer="b",
        explanation="The control changes one thing: the data. BC with as many gradient steps on the expert data "
                    "alone isolates what the relabelled states add. On Hopper and Walker2d it closes most of the "
                    "gap, not all of it: DAgger's extra data matters most where the learner leaves the expert's "
                    "path. More expert data (c) or fewer steps (d) change something else as well.",
        hint="Reread the end of section 7, *Is it the data, or just more training?*",
    ),
))


def planted_dagger_iteration(policy: imitation.MLPPolicy, optimizer: torch.optim.Optimizer,
                             buffer: imitation.ReplayBuffer, env: gym.Env, expert, rng: np.random.Generator,
                             config: imitation.ImitationConfig, functions: imitation.ImitationFunctions,
                             roll_out: bool = True) -> imitation.IterationResult:
    """Exercise 6.6 as the learner's notebook ships it: one DAgger iteration whose relabelling asks the learner.

    It has :func:`imitation.dagger_iteration`'s signature and does the same rollout, aggregation and
    training, but the visited states are labelled by ``policy.policy`` instead of ``expert``: each
    new label is the action the learner would take there (the one it took, before this iteration's
    training), clipped.
    """
    env_steps = 0
    if roll_out:
        seed = int(rng.integers(2**31))
        visited = functions.collect_trajectories(env, policy.policy, config.dagger_steps, config.episode_length, seed)
        states = np.concatenate([t.observations for t in visited])
        labels = imitation.relabel(states, policy.policy, env.action_space)  # the planted bug: not the expert
        buffer.add(states, labels)
        env_steps = len(states)
    loss = float("nan")
    for _ in range(config.train_steps_per_iteration):
        observations, actions = functions.sample(buffer, config.batch_size, rng)
        loss = functions.bc_update(policy, optimizer, observations, actions)
    return imitation.IterationResult(loss, env_steps)

"""Lesson 06's self-check (rollout budgets, the numpy trap, compounding error, a fair control) and its
find-the-bug exercise.

For teachers: the find-the-bug run trains with :func:`planted_bug_functions`, whose relabel step
keeps the learner's own actions as the labels of the states it visited instead of asking the
expert (see :func:`relabel_and_aggregate_as_acted`). The buffer grows as it should, but every
pair added after behaviour cloning says "do what you did": the learner is trained towards itself.
Its loss on the buffer falls as far as the healthy run's or further (its own actions are easy to
fit), while the expert's disagreement with it on the states it reaches stays around behaviour
cloning's level and the return does not climb: DAgger trained on its own mistakes.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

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


def relabel_and_aggregate_as_acted(buffer: imitation.ReplayBuffer, trajectories: list[imitation.Trajectory],
                                   expert, action_space: gym.spaces.Box) -> imitation.ReplayBuffer:
    """The planted bug: the learner's visited states are added with the learner's own actions as labels.

    It has :func:`imitation.relabel_and_aggregate`'s signature and grows the buffer by the same
    states, but ``expert`` is never asked: each new label is the (clipped) action the learner took.
    """
    states = np.concatenate([t.observations for t in trajectories])
    buffer.add(states, np.concatenate([t.actions for t in trajectories]))
    return buffer


def planted_bug_functions() -> imitation.ImitationFunctions:
    """The reference BC and DAgger pieces with one of them broken, for the find-the-bug run (which: see the module)."""
    return imitation.ImitationFunctions(relabel_and_aggregate=relabel_and_aggregate_as_acted)


FIND_THE_BUG = Quiz("Find the bug: lesson 06", (
    Question(
        "The planted-bug run trained from the same expert data and seed as your run of section 7. Which bug gives "
        "its curves?",
        choices={
            "a": "the aggregation replaces the buffer with the newest relabelled rollouts instead of adding to it",
            "b": "the relabel step stores the learner's own actions for the states it visited, not the expert's",
            "c": "`bc_update` compares predictions of shape (B, 1, A) with labels of shape (1, B, A): broadcasting "
                 "pulls every prediction towards every label of the batch",
            "d": "`bc_update` never calls `optimizer.zero_grad()`, so every step's gradient adds to all the "
                 "earlier ones",
        },
        answer="b",
        explanation="Iteration 0 is BC, and it matches your run: the same return, loss and disagreement, so the "
                    "data, the sampling and the BC update are sound. (c) and (d) break the update, which BC "
                    "uses too: (c) fits every prediction to the batch's mean action, a loss far above yours and a "
                    "return far below the expert's from iteration 0 on; (d) sends the loss far above yours "
                    "and the return near 0. The buffer grows by `DAGGER_STEPS` or more an "
                    "iteration, so nothing is replaced: (a) would keep it flat at about `DAGGER_STEPS` pairs and "
                    "forget the expert data. What is left is the labels: the loss on the buffer falls as yours "
                    "does (or lower: the learner's own actions are the easiest targets there are), while the "
                    "expert's disagreement on the learner's states stays around BC's level, several times above "
                    "yours at every iteration, and the return does not climb: it stays around BC's level or below. Every new "
                    "pair says \"do what you did\": DAgger trained on its own mistakes.",
        hint="Reread section 8: in a healthy run the loss and the expert's disagreement both end small and "
             "within a few times of each other. "
             "Which signal goes its own way here, from which iteration on, and which piece of DAgger could keep "
             "the loss low while the learner still disagrees with the expert?",
    ),
))

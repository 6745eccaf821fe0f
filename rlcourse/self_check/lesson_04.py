"""Lesson 04's self-check (GAE, the clipped surrogate, the value loss, PPO's training signals) and its
find-the-bug exercise.

For teachers: the find-the-bug run trains with :func:`planted_bug_functions`, whose value loss
receives the critic's values as a (B, 1) column against (B,) targets (see
:func:`value_loss_on_a_column`). Broadcasting turns ``V - R`` into a (B, B) matrix of every
``V_i - R_j``, so the critic is pulled towards the batch mean of the targets and never learns
which states are better: explained variance stays near 0 and the value loss stays near half the
targets' variance. The policy side is untouched.
"""

from __future__ import annotations

import torch

from rlcourse.algos import ppo
from rlcourse.self_check import Question, Quiz

QUIZ = Quiz("Self-check: lesson 04", (
    Question(
        "A rollout of one env, $\\gamma = 0.5$, $\\lambda = 1$, a critic that says $V = 0$ everywhere, "
        "rewards $r = (1, 1, 1)$, no episode end, `last_value` = 0. What is GAE's $A_0$?",
        answer=1.75, tolerance=1e-3,
        explanation="With $V = 0$ every $\\delta_t = r_t$, and with $\\lambda = 1$ GAE is the whole discounted "
                    "sum: $A_0 = \\delta_0 + \\gamma\\lambda\\,\\delta_1 + (\\gamma\\lambda)^2 \\delta_2 = "
                    "1 + 0.5 + 0.25 = 1.75$, the return minus $V(s_0)$. It is the first case of the GAE check; "
                    "with $\\lambda = 0$ it would be $\\delta_0 = 1$.",
        hint="Reread section 4, *Advantages*: write $A_t = \\delta_t + \\gamma\\lambda A_{t+1}$ backwards from "
             "the last step.",
    ),
    Question(
        "Step $t$ of a rollout ended its episode at the time limit (truncated, not terminated), and the env "
        "resets on the next call. Which $\\delta_t$ and which recursion are right?",
        choices={
            "a": "$\\delta_t = r_t - V(s_t)$, and $A_t = \\delta_t$: the episode is over, so no future counts",
            "b": "$\\delta_t = r_t + \\gamma V(s_\\text{final}) - V(s_t)$ with $s_\\text{final}$ the episode's "
                 "final observation, and $A_t = \\delta_t$: the sum stops there",
            "c": "$\\delta_t = r_t + \\gamma V(s_{t+1}) - V(s_t)$ with $s_{t+1}$ the next row's observation, "
                 "and $A_t = \\delta_t + \\gamma\\lambda A_{t+1}$ as inside an episode",
        },
        answer="b",
        explanation="The time limit is not part of the task: the robot could have gone on, so $\\delta_t$ still "
                    "bootstraps from $V$ of where it stood, its final observation. But $A_{t+1}$ belongs to the "
                    "next episode, so the recursion stops. (a) treats the cut as a death, which teaches the critic "
                    "that states near the time limit are worth nothing; (c) bootstraps from the next episode's "
                    "start and mixes two episodes.",
        hint="Reread the two traps above exercise 4.2: which of the two ends has a future?",
    ),
    Question(
        "$\\epsilon = 0.2$. A sample has advantage $A = +1$ and its ratio $\\rho = \\pi_\\theta / \\pi_\\text{old}$ "
        "is already 1.5. What does it contribute to the gradient of $L^\\text{clip}$?",
        choices={
            "a": "nothing: the clipped term is the smaller one and does not depend on $\\theta$",
            "b": "a push to raise $\\rho$ further, since $A > 0$",
            "c": "a push back down to $\\rho = 1.2$",
        },
        answer="a",
        explanation="$\\min(\\rho A, \\text{clip}(\\rho, 0.8, 1.2) A) = \\min(1.5, 1.2) = 1.2$, a constant: the "
                    "sample has moved as far as this batch may move it and gives no gradient. Clipping removes the "
                    "incentive to go further; nothing pulls the ratio back, which is why `approx_kl` and "
                    "`clip_fraction` are worth watching.",
        hint="Reread the puzzle after exercise 4.3 and the box *Why clip?*: which of the two terms does the "
             "min pick here?",
    ),
    Question(
        "In a run's first updates `approx_kl` jumps to about 1 and `clip_fraction` to about 0.8, and they stay "
        "there, while `explained_variance` climbs as in a healthy run. Which change to `PPOConfig` is the "
        "likeliest cause?",
        choices={
            "a": "`learning_rate=3e-2` instead of 3e-4",
            "b": "`vf_coef=0`: the critic is not trained",
            "c": "`ent_coef=0.001`: a small entropy bonus",
        },
        answer="a",
        explanation="The KL and the clip fraction measure how far one update moves the policy. A step 100 times "
                    "too big carries most ratios past $1 \\pm \\epsilon$ within the first minibatches; the "
                    "clipped samples then give no gradient, but the shared weights keep moving with the others, "
                    "so the KL runs far above a healthy run's. (b) would show in the critic's "
                    "signal, an explained variance near 0; (c) slows the entropy's fall a little and leaves the "
                    "KL alone.",
        hint="Reread section 6: which two signals say how far an update moved the policy, and what makes them "
             "large?",
    ),
    Question(
        "The policy starts with $\\log\\sigma = 0$ for both of its actions, $v$ and $w$. About what does the "
        "first `entropy` of the history read, in nats?",
        answer=2.838, tolerance=0.01,
        explanation="A Gaussian's entropy is $\\frac12 \\log(2\\pi e \\sigma^2)$ per action: 1.419 nats at "
                    "$\\sigma = 1$, so $\\log(2\\pi e) \\approx 2.838$ for the two (your run's first row "
                    "reads about that: the first update barely moves $\\sigma$). Each halving of one action's "
                    "$\\sigma$ takes $\\log 2 \\approx 0.69$ nats off: the falling curve is the policy growing "
                    "sure of itself.",
        hint="Reread the `entropy` item of section 6: the formula, at $\\sigma = 1$, summed over the two actions.",
    ),
))


def value_loss_on_a_column(new_values: torch.Tensor, old_values: torch.Tensor, returns: torch.Tensor,
                           clip_coef: float | None = 0.2) -> torch.Tensor:
    """The planted bug: the reference value loss, with V as a (B, 1) column against (B,) targets.

    As if the critic's raw (B, 1) output had been passed without its ``squeeze(-1)``. Broadcasting
    makes ``new_values - returns`` a (B, B) matrix of every ``V_i - R_j`` (and the clipped term the
    same), so the loss is 0.5 * mean over all pairs: it is smallest when every ``V_i`` is the mean
    of the batch's targets. The critic learns a constant, explained variance stays near 0, and the
    advantages keep all the noise a baseline should have removed. No error is raised: the mean of
    a (B, B) matrix is a scalar too.

    Args, returns: as :func:`rlcourse.algos.ppo.value_loss`.
    """
    return ppo.value_loss(new_values.unsqueeze(-1), old_values, returns, clip_coef)


def planted_bug_functions() -> ppo.PPOFunctions:
    """The find-the-bug run's PPO pieces: the reference GAE and surrogate, the planted value loss."""
    return ppo.PPOFunctions(value_loss=value_loss_on_a_column)


FIND_THE_BUG = Quiz("Find the bug: lesson 04", (
    Question(
        "The run above trained with one bug planted in its PPO. Which one? Read its signals against your run's.",
        choices={
            "a": "the clip range far too wide (`clip_coef=10`): the ratios are never clipped",
            "b": "the learning rate 100 times too high",
            "c": "the value loss compares the critic's (B, 1) output with the (B,) targets, so every V is pulled "
                 "towards the batch mean",
            "d": "an entropy bonus of 0.05 added with the wrong sign: it rewards a narrower policy",
        },
        answer="c",
        explanation="The critic is what failed: explained variance stays near 0 (a critic that predicts the "
                    "batch mean explains none of the targets' spread) and the value loss stays above yours, while "
                    "the policy's signals look like a healthy run's: `approx_kl` and `clip_fraction` in the same "
                    "range, the entropy falling about as slowly, the learning rate on its band. Each of the other bugs "
                    "would show on the policy's side, with a healthy critic: (a) a clip fraction near 0 while the "
                    "KL runs far above yours; (b) the learning-rate curve a hundred times above "
                    "its band, the KL far above its own, most samples clipped, and success collapsing; (d) the entropy "
                    "falling much faster than yours. Success still rises, but levels off below "
                    "yours: advantages without a working baseline are noisy, not useless, because the progress "
                    "reward is dense.",
        hint="Section 6: which signal says how well the critic predicts the returns, and which ones say how far "
             "the policy moved? Find the signals that differ from your run's.",
    ),
))

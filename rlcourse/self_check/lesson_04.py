"""Lesson 04's self-check (GAE, the clipped surrogate, the value loss, PPO's training signals) and the planted
GAE of its find-the-bug exercise (4.6).

For teachers: the find-the-bug run trains with :func:`planted_bug_functions`, whose advantages come from
:func:`planted_advantages_cleanrl_style`, GAE in CleanRL's loop with each step masked by the *next* step's
episode-end flags (CleanRL's ``dones[t + 1]``, where this course's ``terminated[t]`` already means "step t
ended"). An episode's last step then bootstraps from the next episode's first state, and the step before it is
cut off, so the goal's bonus and the collision's penalty never reach the steps that led to them. The learner's
notebook ships the same code (the cell of exercise 4.6) and fixes it; ``rlcourse.check_fix`` checks the fix.
"""

from __future__ import annotations

import dataclasses

import numpy as np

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


def planted_advantages_cleanrl_style(rewards: np.ndarray, values: np.ndarray, terminated: np.ndarray,
                                     truncated: np.ndarray, last_value: np.ndarray, gamma: float = 0.99,
                                     lam: float = 0.95) -> np.ndarray:
    """The planted bug: GAE in CleanRL's loop, with the episode-end flags of the *next* step inside the rollout.

    CleanRL stores ``dones[t]``, "observation t starts a new episode", and masks step t with ``dones[t + 1]``;
    this course's ``terminated[t]`` already says "step t ended its episode". Copied as ``terminated[t + 1]``,
    the mask lags one step behind the episode: an episode's last step bootstraps from ``values[t + 1]``, the
    next episode's first state, and its advantage runs on into that episode's, while the step before it is cut
    off as if the episode had ended there, so a collision's penalty and the goal's bonus reach only the one step
    that earned them, never the steps that led to them. The rollout's last step (the ``if`` branch) is right.
    Nothing fails: every index is in range, every shape as it should be.

    Behaves as the cell the learner's notebook ships (exercise 4.6, ``advantages_cleanrl_style``); the
    reference is :func:`rlcourse.algos.ppo.generalized_advantage_estimates`. Args, returns: as the reference.
    """
    rewards = np.asarray(rewards, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    terminated, truncated = np.asarray(terminated, dtype=np.float64), np.asarray(truncated, dtype=np.float64)
    advantages = np.zeros_like(rewards)
    last_advantage = np.zeros_like(rewards[0])
    for t in reversed(range(len(rewards))):
        if t == len(rewards) - 1:
            next_value = np.asarray(last_value, dtype=np.float64)
            next_not_terminal = 1.0 - terminated[t]
            next_continues = next_not_terminal * (1.0 - truncated[t])
        else:
            next_value = values[t + 1]
            next_not_terminal = 1.0 - terminated[t + 1]
            next_continues = next_not_terminal * (1.0 - truncated[t + 1])
        delta = rewards[t] + gamma * next_not_terminal * next_value - values[t]
        last_advantage = delta + gamma * lam * next_continues * last_advantage
        advantages[t] = last_advantage
    return advantages


def planted_bug_functions(functions: ppo.PPOFunctions | None = None) -> ppo.PPOFunctions:
    """The find-the-bug run's PPO pieces: ``functions`` (the reference's by default) with the planted GAE."""
    return dataclasses.replace(functions or ppo.PPOFunctions(), advantages=planted_advantages_cleanrl_style)

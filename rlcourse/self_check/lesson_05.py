"""Lesson 05's self-check (the reach reward's slopes, many envs against wall time, same-step autoreset,
damped least squares, the decaying learning rate) and its find-the-bug exercise.

For teachers: the find-the-bug run (section 10) trains with :func:`planted_reach_reward` as the env's reward
(``ReachFunctions(reward=planted_reach_reward)``); its docstring says what the bug is and what it does to the
curves. The learner's notebook ships the same code as exercise 5.6, to fix.
"""

from __future__ import annotations

import numpy as np

from rlcourse.envs.arm_reach import RewardWeights, reach_reward
from rlcourse.self_check import Question, Quiz

QUIZ = Quiz("Self-check: lesson 05", (
    Question(
        "With the fine bonus on (`RewardWeights(fine_bonus=0.1)`: $w_d = 1$, $w_b = 0.1$, $s_b = 0.1$ m, "
        "$w_f = 0.1$, $s_f = 0.01$ m), how much reward per step does the gripper gain per metre it moves "
        "closer, right at the target ($d \\to 0$)? That is, $-\\,dr/dd$ at $d = 0$ of the distance, bonus and "
        "fine bonus terms.",
        answer=12.0, tolerance=0.05,
        explanation="$\\frac{d}{dd}\\, w (1 - \\tanh(d/s)) = -\\frac{w}{s}(1 - \\tanh^2(d/s))$, which is "
                    "$-w/s$ at $d = 0$. So the slope is $w_d + w_b/s_b + w_f/s_f = 1 + 1 + 10 = 12$ per metre: "
                    "the distance term alone gives 1, as it does anywhere in the box, while the fine bonus makes "
                    "the last millimetres worth ten times more. That is how it buys precision.",
        hint="Reread section 3: differentiate $w(1 - \\tanh(d/s))$ and evaluate it at $d = 0$ for each term.",
    ),
    Question(
        "The sweep gives each env count the same minute. Why can 1024 envs end the minute worse than 256, though "
        "they collect more env steps in it?",
        choices={
            "a": "1024 envs step slower per env than 256, so they collect fewer env steps in the minute",
            "b": "the samples per second level off while one iteration takes about 4 times longer, so there "
                 "are far fewer updates, and each step on a 4 times bigger minibatch is little better",
            "c": "with 1024 envs the transitions are too correlated for PPO's clipped objective",
            "d": "1024 envs overfit the 1000 evaluation targets",
        },
        answer="b",
        explanation="One iteration collects $B = 16N$ transitions and takes 40 gradient steps, each on $2N$ of "
                    "them. At 256 envs most of the time is already the network's, so samples per second barely "
                    "grow with $N$, and the iterations per second fall as $1/N$. Each Adam step moves the "
                    "policy about as much whatever its minibatch, once the gradient's noise is small: "
                    "fewer steps, less learning in the minute (on a fast machine both may get enough of them, "
                    "and tie). On a GPU the network's cost per transition is far smaller and the turn comes at "
                    "thousands of envs.",
        hint="Reread section 7's optional derivation: count the updates per second as $N$ grows.",
    ),
    Question(
        "`ArmReachVectorEnv` resets in the same step. At the step that ends an episode, what is the "
        "observation that `step` returns?",
        choices={
            "a": "the last observation of the episode that ended",
            "b": "the first observation of the next episode; the ended one's last is in `info[\"final_obs\"]`",
            "c": "zeros, until the next call to `reset`",
        },
        answer="b",
        explanation="With same-step autoreset the env resets the sub-env inside that `step`, so what comes back "
                    "is already the next episode's start (a new target). Whatever needs the state the episode "
                    "ended in (the final distance, the value that bootstraps a time limit) must read "
                    "`info[\"final_obs\"]`, as your `batched_rollout` does, and as `ppo.train` does to add "
                    "$\\gamma V$ of it to the last reward.",
        hint="Reread section 5, the paragraph before exercise 5.3.",
    ),
    Question(
        "Damped least squares scales the error along each singular direction of $J$ by "
        "$\\sigma_i / (\\sigma_i^2 + \\lambda^2)$. With the controller's $\\lambda = 0.05$, what is the largest "
        "that factor can be, whatever $\\sigma_i$?",
        answer=10.0, tolerance=0.05,
        explanation="$\\sigma / (\\sigma^2 + \\lambda^2)$ is largest at $\\sigma = \\lambda$, where it is "
                    "$1/(2\\lambda) = 10$. The undamped pseudo-inverse's $1/\\sigma$ would grow without bound as "
                    "a singular pose is approached; the damping caps the joint step there, at the price of "
                    "removing only $\\sigma^2/(\\sigma^2 + \\lambda^2)$ of the error per step in that direction.",
        hint="Reread the optional derivation in section 6: where is $\\sigma/(\\sigma^2 + \\lambda^2)$ largest?",
    ),
    Question(
        "In section 9's plots the approximate KL and the clip fraction of the healthy run fall toward 0 over the "
        "last updates. Why?",
        choices={
            "a": "the policy has converged, so the advantages are all 0",
            "b": "the learning rate decays linearly to 0 over the budget, so the last updates hardly move the "
                 "policy",
            "c": "the entropy has reached 0, so the ratio is always 1",
            "d": "the value loss has reached 0, so there is no gradient left",
        },
        answer="b",
        explanation="`anneal_lr` scales Adam's step size by the budget that is left: at the end each step is "
                    "tiny, so the new policy stays next to the old one and the ratio close to 1. The advantages "
                    "are standardised per minibatch, so they never all vanish; a Gaussian's entropy can go below "
                    "0 (here it does) and a small $\\sigma$ makes the ratio more sensitive, not 1. A KL near 0 "
                    "early in a run, with the learning rate still high, would mean that the policy gets no "
                    "gradient.",
        hint="Reread section 9: compare the KL curve with the learning rate's.",
    ),
))


def planted_reach_reward(distance: np.ndarray, action: np.ndarray, previous_action: np.ndarray, qvel: np.ndarray,
                         weights: RewardWeights = RewardWeights(),
                         angle: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The planted bug: the reach reward with its near-target bonus turned inside out, ``w_b tanh(d / s_b)``
    instead of ``w_b (1 - tanh(d / s_b))``.

    Behaves as the cell the learner's notebook ships (exercise 5.6, ``reward_under_review``); the reference is
    :func:`rlcourse.envs.arm_reach.reach_reward`. The planted bonus is the right one negated plus the constant
    ``w_b``, so it pays for distance instead of closeness: 0 at the target, ``w_b`` far away. Its slope at the
    target, ``w_b / s_b`` (1 per m with the default weights), cancels the distance term's ``w_d`` (1 per m)
    there, so within a couple of centimetres of the target the reward is nearly flat: PPO brings the gripper
    close and then has nothing left to pull it in. The run trains, the return rises, no value is out of range,
    and PPO's signals stay healthy; the training success at 5 cm climbs later than the healthy run's, the final
    distance stops falling at centimetres, and the policy's spread shrinks less. The fine bonus (off by
    default) and the orientation terms are as in the reference.
    """
    terms = reach_reward(distance, action, previous_action, qvel, weights, angle)
    terms["bonus"] = weights.bonus * np.tanh(distance / weights.bonus_scale)
    return terms

"""Lesson 05's self-check (the reach reward's slopes, many envs against wall time, same-step autoreset,
damped least squares, the decaying learning rate) and its find-the-bug exercise.

For teachers: :func:`planted_bug_functions` gives the PPO pieces of the find-the-bug run; the bug is
on the policy side (the probability ratio inverted), and its docstring says what it is and what it does
to the training signals. ``FIND_THE_BUG``'s explanation says how each other candidate's curves look.
"""

from __future__ import annotations

import torch

from rlcourse.algos import ppo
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


def _surrogate_of_the_planted_run(new_log_prob: torch.Tensor, old_log_prob: torch.Tensor, advantages: torch.Tensor,
                                  clip_coef: float = 0.2) -> torch.Tensor:
    """The clipped surrogate with the probability ratio inverted: exp(old - new), not exp(new - old).

    The planted bug. At the start of an update (new == old) its gradient is exactly the negative
    of the reference's, -A * grad log pi instead of A * grad log pi: gradient descent lowers the
    probability of actions that did better than average and raises that of the worse ones, and
    the clipping still stops each update after about the same distance (its range is now on 1/r).
    So the approximate KL and the clip fraction look healthy while the return falls below where
    it started and the training success stays at 0; the entropy falls as the policy commits to
    moving away from the target.
    """
    ratio = torch.exp(old_log_prob - new_log_prob)
    unclipped = ratio * advantages
    clipped = torch.clamp(ratio, 1.0 - clip_coef, 1.0 + clip_coef) * advantages
    return -torch.min(unclipped, clipped).mean()


def planted_bug_functions() -> ppo.PPOFunctions:
    """The PPO pieces of the find-the-bug run: the reference GAE and value loss, and a policy loss
    whose probability ratio is inverted (``exp(old_log_prob - new_log_prob)``), see
    :func:`_surrogate_of_the_planted_run`."""
    return ppo.PPOFunctions(policy_loss=_surrogate_of_the_planted_run)


FIND_THE_BUG = Quiz("Find the bug: lesson 05", (
    Question(
        "The run beside the healthy one was trained with one of these bugs in its PPO. Which one?",
        choices={
            "a": "the clipping removed: the policy loss is `-(ratio * advantages).mean()`, no `min` and no "
                 "`clamp`",
            "b": "the probability ratio inverted: `ratio = torch.exp(old_log_prob - new_log_prob)`",
            "c": "the new log-probabilities detached (`new_log_prob.detach()`): the policy loss gives the actor "
                 "no gradient",
            "d": "the advantage estimator ignores where episodes end: each episode's sum runs on into the next "
                 "episode's rewards and values",
        },
        answer="b",
        explanation="The approximate KL and the clip fraction stay in the healthy band: every update moves the "
                    "policy about as far as a healthy one, so the trust region works. But the return falls "
                    "below where it started and the success stays at 0: the policy moves the wrong way. With "
                    "the ratio inverted the gradient at the start of each update is $-A\\,\\nabla\\log\\pi$, "
                    "so each update makes the better-than-average actions less likely. The other bugs look "
                    "different: without clipping (a) the KL is tens to hundreds of times the healthy one and "
                    "most of the batch is clipped; with no gradient (c) the KL and the clip fraction are exactly "
                    "0 and the entropy is flat; summing across episodes (d) sends the explained variance below "
                    "0 once episodes end, while the return still climbs, more slowly. KL and clip fraction "
                    "say how far a policy moves, not in which direction: only the return and the success say "
                    "that.",
        hint="Reread section 9: which signals say how far each update moves the policy, and which say whether "
             "it moves the right way? Then check each candidate against both.",
    ),
))

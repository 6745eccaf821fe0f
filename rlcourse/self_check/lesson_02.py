"""Lesson 02's self-check (the TD target and its time-limit cut, clipped double Q, the actor's gradient,
reading a critic's Q) and its find-the-bug exercise.

For teachers: the find-the-bug run trains plain DDPG with :func:`planted_bug_functions`, whose TD
target is :func:`target_with_a_column` (see its docstring for what goes wrong and what the curves show).
"""

from __future__ import annotations

import dataclasses

import torch

from rlcourse.algos import ddpg
from rlcourse.self_check import Question, Quiz

QUIZ = Quiz("Self-check: lesson 02", (
    Question(
        "The drone hovers exactly on the target and earns the most there is, 1 per step, forever; $\\gamma = 0.99$. "
        "At step 1000 the 10-second limit cuts the episode (truncated, not terminated). The critic is exact: "
        "what should the TD target $y$ of that last transition be?",
        answer=100.0, tolerance=0.5,
        explanation="A time-limit cut is not a crash: the drone would have flown on, so the target bootstraps, "
                    "$y = r + \\gamma\\,Q(s', \\mu(s')) = 1 + 0.99 \\times 100 = 100$, the same as at every other "
                    "step of a perfect hover (an exact critic's $Q$ is $1 / (1 - \\gamma) = 100$ there). Storing "
                    "`terminated or truncated` would make this target $1$ and teach the critic that a perfect "
                    "hover is worth almost nothing at some moments, and since the observation holds no clock, it "
                    "cannot tell which.",
        hint="Reread the trap at the end of section 4's first part, then section 7's bound on Q: which of the two "
             "ends has a future?",
    ),
    Question(
        "TD3's two target critics rate the next step $Q_1' = 40$ and $Q_2' = 46$. Why does the target use 40, "
        "rather than their mean, 43?",
        choices={
            "a": "the mean of two estimates that the actor pushes upwards is still biased upwards; the smaller one "
                 "is biased low, and nothing seeks out an underestimate, so it does not compound",
            "b": "the minimum has half the variance of the mean, so the critic's loss falls faster",
            "c": "the second critic is trained on older transitions, so its values are less reliable",
            "d": "the minimum keeps every target below the bound of 100",
        },
        answer="a",
        explanation="Each critic's error is the largest where the actor has been pulled, so both lean high there, "
                    "and averaging keeps that lean. $\\min(Q + \\varepsilon_1, Q + \\varepsilon_2) = Q + "
                    "\\min(\\varepsilon_1, \\varepsilon_2)$ has a negative mean, and a slightly low target does no "
                    "harm, because the actor climbs the critic's peaks, not its dips. (b) is not what the min "
                    "does (it is a biased estimate, not a lower-variance one); (c) both critics regress on the same "
                    "batches; (d) a min of two overestimates can still exceed 100.",
        hint="Reread section 9, fix 1, and the optional block *What does each fix do to the bias?*",
    ),
    Question(
        "One update calls `actor_loss(actor, critic, observations)` $= -\\mathrm{mean}\\,Q(s, \\mu(s))$, then "
        "`loss.backward()` and the actor optimizer's step. Which weights does this step change?",
        choices={
            "a": "the actor's and the critic's: the gradient reaches both",
            "b": "the actor's only: the gradient flows through the critic to the action and on into the actor, "
                 "and only the actor's optimizer steps",
            "c": "the critic's only: the actor is trained by the TD target",
            "d": "the target actor's, through the soft update's gradient",
        },
        answer="b",
        explanation="Autograd's chain rule carries $\\partial Q / \\partial a$ back through the action "
                    "$\\mu_\\theta(s)$ into $\\theta$; the critic's weights get gradients too, but no optimizer "
                    "steps on them for this loss (the critic's optimizer zeroes them before its own next step). "
                    "The targets never take gradient steps: they move by soft updates only.",
        hint="Reread section 5's last sentence before the optional block.",
    ),
    Question(
        "A DDPG run's mean Q on the replay batches reaches 150 after 100,000 steps, with rewards of at most 1 per "
        "step, $\\gamma = 0.99$ and `reward_scale=1`. What does this say?",
        choices={
            "a": "the agent has learnt to hover well: a high Q means high returns",
            "b": "the critic overestimates: no true value can exceed $1 / (1 - \\gamma) = 100$, and the memory is "
                 "mostly imperfect flights",
            "c": "nothing yet: Q is in scaled rewards, so it cannot be compared with the returns",
            "d": "the critic's learning rate is too low: its Q has not caught up with the returns",
        },
        answer="b",
        explanation="With `reward_scale=1` Q is in the reward's own units, and a discounted sum of rewards of at "
                    "most 1 is at most $\\sum_k 0.99^k = 100$, even for a perfect hover. A Q of 150 is a value no "
                    "flight can earn, so it is the critic's error, and the actor, which climbs Q, is being pulled "
                    "towards it. Held against the discounted returns the training episodes earn (section 11), the "
                    "gap says by how much. With another reward scale, multiply the bound by it.",
        hint="Reread section 7's bound on Q and section 11's mean-Q signal.",
    ),
))


def target_with_a_column(rewards: torch.Tensor, next_q: torch.Tensor, terminated: torch.Tensor,
                         gamma: float) -> torch.Tensor:
    """The planted bug: DDPG's TD target with Q' as a (B, 1) column against the (B,) rewards and flags.

    As if the target critic's raw (B, 1) output had been used without its ``squeeze(-1)``.
    Broadcasting makes the target a (B, B) matrix, ``y[i, j] = r_j + gamma (1 - terminated_j) Q'_i``,
    and the critic's mean squared error against it (each ``Q_j`` against column j) is smallest at
    ``Q_j = r_j + gamma (1 - terminated_j) mean_i Q'_i``: every transition's future is the batch's
    mean value, whatever state it leads to. The critic learns the reward of one step and a constant,
    so its slope in the action says only how to earn the next step's reward, and the actor never
    learns to fly. No error is raised: the loss's mean over a (B, B) matrix is a scalar too.

    Args, returns: as :func:`rlcourse.algos.ddpg.critic_target` (but the result is (B, B)).
    """
    return ddpg.critic_target(rewards, next_q.unsqueeze(-1), terminated, gamma)


def squared_error(q_values: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """``mean((q_values - targets) ** 2)``: the reference critic loss, written out.

    The same number as :func:`rlcourse.algos.ddpg.critic_loss` on (B,) inputs; it is here because
    ``F.mse_loss`` warns when the shapes differ, which would give the planted bug away.
    """
    return ((q_values - targets) ** 2).mean()


def planted_bug_functions(functions: ddpg.DDPGFunctions | None = None) -> ddpg.DDPGFunctions:
    """``functions`` (the references when None) with the planted TD target, for the find-the-bug run.

    The critic loss becomes :func:`squared_error` (equal to the reference), so that no warning names
    the bug; everything else is ``functions``' own.
    """
    functions = functions or ddpg.DDPGFunctions()
    return dataclasses.replace(functions, critic_target=target_with_a_column, critic_loss=squared_error)


FIND_THE_BUG = Quiz("Find the bug: lesson 02", (
    Question(
        "The run above is plain DDPG with one of its functions swapped for a wrong one. Which one? Read its signals "
        "against the healthy run's over the same steps.",
        choices={
            "a": "the time-limit cut treated as a crash: the target of a flight's last step at 10 s has no future",
            "b": "the TD target ignores `terminated`: a crash bootstraps from the crashed state as if the flight "
                 "went on",
            "c": "the TD target keeps $Q'$ as a (B, 1) column against the (B,) rewards: every transition's future "
                 "is the batch's mean value",
            "d": "the actor loss has the wrong sign: the actor descends the critic's slope instead of climbing it",
        },
        answer="c",
        explanation="Nothing in the run learns: the mean Q settles within a few thousand updates at a small "
                    "negative value and stays there, the actor loss mirrors it, flat, the critic loss never falls "
                    "as the healthy run's does, the flights stay about as short as the untrained actor's and the "
                    "evaluations stay at or below its level. The critic's start values even match what those short "
                    "flights earn: it is not an overestimate, it is a critic that cannot see the future. With the "
                    "(B, B) target each $Q(s_j, a_j)$ is fitted to $r_j + \\gamma (1 - \\text{terminated}_j)$ times "
                    "the *batch's mean* $Q'$, the same for every transition, so Q differs between actions only by "
                    "the next step's reward, and the actor, which climbs Q's slope, has nothing to climb towards "
                    "the target. The others look different: (a) changes only the rare flights that reach the "
                    "10-second limit, a handful in these steps (the table counts them), so its curves would be the "
                    "healthy run's; (b) still learns: its flights grow long and its evaluations rise, as fast as "
                    "the healthy run's or faster, with a Q that dips below 0 on the way; (d) sends Q far "
                    "below anything the flights earn, since the actor hunts the critic's lowest values, with the "
                    "actor loss falling with it instead of mirroring it (the loss is then $+Q$), the critic loss "
                    "growing and the evaluations below the untrained actor's.",
        hint="Section 11: does the bug run's Q follow the flights, fall far below what they earn, or not move? And do "
             "its flights get longer at all?",
    ),
))

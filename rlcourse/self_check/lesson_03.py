"""Lesson 03's self-check (the TD target and its time-limit cut, clipped double Q, the actor's gradient,
reading a critic's Q) and its find-the-bug exercise.

For teachers: the find-the-bug run trains plain DDPG with :func:`planted_bug_functions`, whose actor
loss has its sign flipped (:func:`_actor_loss`; see its docstring for what goes wrong and what the curves show).
"""

from __future__ import annotations

import dataclasses

import torch

from rlcourse.algos import ddpg
from rlcourse.self_check import Question, Quiz

QUIZ = Quiz("Self-check: lesson 03", (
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


def _actor_loss(actor: torch.nn.Module, critic: torch.nn.Module, observations: torch.Tensor) -> torch.Tensor:
    """The planted bug (for teachers): the reference actor loss with its sign flipped, ``+mean(Q(s, mu(s)))``.

    Exactly the negative of :func:`rlcourse.algos.ddpg.actor_loss`, so its gradient with respect to
    the actor's weights is the reference's negated: the actor descends the critic's slope instead of
    climbing it, towards the actions the critic rates lowest. Nothing fails and nothing warns. The
    critic still fits honest TD targets, but of an actor that hunts for its lowest values, so at full
    budget the mean Q on the batches falls steadily, far below anything the flights earn, where the
    healthy run's climbs with its flights. The actor loss, now ``+mean Q(s, mu(s))``, falls with it
    instead of mirroring it, so ``-actor loss - mean Q`` is large, not a few tenths; the critic loss
    keeps growing where the healthy run's bumps and settles; the training flights stay short and the
    evaluations fall below the untrained actor's, every flight a crash. (The measured values are in
    results/03_research.md.)
    """
    return critic(observations, actor(observations)).mean()


def planted_bug_functions(functions: ddpg.DDPGFunctions | None = None) -> ddpg.DDPGFunctions:
    """``functions`` (the references when None) with the planted actor loss, for the find-the-bug run.

    For teachers: the bug is the actor loss's sign (:func:`_actor_loss`, the reference's negative), so
    the actor descends Q instead of ascending it; the signals it gives are in that function's
    docstring. The learning step is the reference :func:`rlcourse.algos.ddpg.update`, which runs on the
    pieces here (a learner's own update would call the learner's own actor loss, not the planted one);
    everything else (the sampling, the action mapping, the targets, the critic loss, the soft update)
    is ``functions``' own.
    """
    functions = functions or ddpg.DDPGFunctions()
    return dataclasses.replace(functions, actor_loss=_actor_loss, update=ddpg.update)


FIND_THE_BUG = Quiz("Find the bug: lesson 03", (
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
        answer="d",
        explanation="The mean Q falls from the first updates on and keeps falling, far below anything the flights "
                    "earn (the healthy run's climbs with its flights): the critic's $Q(s_0, a_0)$ of the last "
                    "flights sits well below the discounted return they earned. The actor loss falls with it "
                    "instead of mirroring it (the loss is now $+Q(s, \\mu(s))$, so `-actor loss - mean Q` is large, "
                    "not a few tenths); the critic loss keeps growing where the healthy run's bumps and settles; the "
                    "flights stay short, and the evaluations fall below the untrained actor's, every flight a "
                    "crash. With the sign flipped the actor moves its actions *down* "
                    "the critic's slope, to what the critic rates lowest, so the TD target $r + \\gamma Q'(s', "
                    "\\mu'(s'))$ values every next state by its worst action, and the critic's low errors, which "
                    "the actor seeks out, feed on themselves: plain DDPG's overestimation, mirrored. The others "
                    "look different: (a) changes only the rare flights that reach the 10-second limit, hardly any "
                    "in a run this short (the table counts them), so its curves would be the healthy run's; (b) "
                    "still learns: its flights grow long and its evaluations rise, as fast as the healthy run's or "
                    "faster, with a Q that dips below 0 on the way; (c) learns nothing but falls nowhere: the "
                    "mean Q settles within a few thousand updates at a small value below 0 and stays flat, the "
                    "actor loss mirrors it (`-actor loss - mean Q` near 0: the critic sees no better action), the "
                    "critic loss creeps up slowly and the flights stay as short as the untrained actor's.",
        hint="Section 11: does the bug run's Q follow the flights, fall far below what they earn, or not move? And "
             "does its actor loss mirror its mean Q?",
    ),
))

"""Lesson 01's self-check and find-the-bug exercise (REINFORCE on PixelPong).

``QUIZ``: five questions on the lesson's ideas (the reward-to-go's restart, the policy's
starting entropy, the baseline, sampling versus predicting, what the loss's value says).
``FIND_THE_BUG``: one question on a run of ``pg.train`` with a planted bug, passed as
``functions=planted_bug_functions()``.

For teachers: the planted bug is a (B, 1) against (B,) broadcast in the policy-gradient loss.
Without its ``squeeze(1)`` the log-probabilities stay a (B, 1) column, the product with the
(B,) advantages is a (B, B) matrix, and its mean is ``mean(log pi) * mean(advantages)``:
zero, as the advantages are normalised to zero mean. The policy gets no gradient, so its
entropy stays at ln 2 = 0.693 and the points won at the random player's level, while a healthy
run's entropy falls and its points won rise over the same env steps. The value head, trained
by its own term, still learns.
"""

from __future__ import annotations

import torch

from rlcourse.algos import policy_gradient as pg
from rlcourse.self_check import Question, Quiz

QUIZ = Quiz("Lesson 01 self-check", (
    Question(
        text=("One point of Pong: the rewards are $r = (0, 1, 0, 0, -1)$ (a point won at step 1, one lost at step "
              "4) and $\\gamma = 0.5$. What is the reward-to-go $G_0$ that `discounted_reward_to_go` gives the "
              "first step?"),
        answer=0.5,
        tolerance=0.01,
        explanation=("$G_1 = r_1 = 1$, and the sum restarts there, so $G_0 = r_0 + \\gamma G_1 = 0 + 0.5 \\cdot 1 = 0.5$. "
                     "Without the restart the later lost point would leak back: "
                     "$G_2 = 0.5 \\cdot 0.5 \\cdot (-1) = -0.25$, $G_1 = 1 + 0.5 \\cdot (-0.25) = 0.875$ "
                     "and $G_0 = 0.4375$. The restart credits a move only with the point it belonged to."),
        hint=("Reread section 3: walk backwards from the last step, $G_t = r_t + \\gamma G_{t+1}$, and remember where "
              "the running sum starts again from 0."),
    ),
    Question(
        text=("A freshly made `pg.PolicyNetwork` (its logits layer starts at zero) chooses between UP and DOWN. What "
              "is the entropy of its policy, $-\\sum_a \\pi(a \\mid s) \\ln \\pi(a \\mid s)$, in nats, on any "
              "input? (This is where `history.entropy` starts.)"),
        answer=0.693,
        tolerance=0.005,
        explanation=("Zero logits give softmax probabilities of 1/2 each, so the entropy is "
                     "$-2 \\cdot \\tfrac12 \\ln \\tfrac12 = \\ln 2 \\approx 0.693$ nats, the most two actions can "
                     "have. As the agent learns, it grows sure in the states where one move is clearly better and "
                     "the mean entropy falls; 0 would be a policy that no longer explores at all."),
        hint=("Reread section 4 (the first probabilities printed before any training) and apply the entropy's "
              "formula to them."),
    ),
    Question(
        text=("Section 7 subtracts a learned baseline: the advantage is $G_t - V(s_t)$. Which statement is true?"),
        answer="c",
        choices={
            "a": "It changes the expected gradient, towards the actions the value head prefers.",
            "b": "It keeps the expected gradient unchanged only once $V(s_t)$ has learned the true expected return.",
            "c": ("It keeps the expected gradient unchanged for any $b(s_t)$ that does not depend on the action, and "
                  "shrinks its variance the closer $b(s_t)$ is to the return usually seen from $s_t$."),
            "d": "It makes the gradient estimate exact, so fewer games are needed per update only because of that.",
        },
        explanation=("$\\mathbb{E}_{a \\sim \\pi}[\\nabla_\\theta \\log \\pi_\\theta(a \\mid s)\\, b(s)] = b(s)\\, "
                     "\\nabla_\\theta \\sum_a \\pi_\\theta(a \\mid s) = b(s) \\nabla_\\theta 1 = 0$, whatever "
                     "$b(s)$ is, as long as it does not see the action and no gradient flows through it (the "
                     "detach). A $V$ that is still wrong leaves the gradient unbiased, only noisier; a good one "
                     "removes the part of $G_t$ that the state alone explains."),
        hint="Reread the optional block 'Why does subtracting a baseline leave the gradient unbiased?' in section 7.",
    ),
    Question(
        text="Why does `pg.train` *sample* its actions from $\\pi$, while `evaluate` takes the most likely one?",
        answer="b",
        choices={
            "a": "Sampling is faster than taking the argmax of the logits.",
            "b": ("The policy gradient is an expectation over actions drawn from the current policy, and sampling is "
                  "how it explores; evaluation judges the policy's best guess in each state."),
            "c": "The argmax has no gradient, so the loss could not be computed from greedy actions.",
            "d": "Sampling gives a higher score, and training needs the highest score it can get.",
        },
        explanation=("REINFORCE's estimate $\\frac1B \\sum_t \\nabla_\\theta \\log \\pi_\\theta(a_t \\mid s_t) A_t$ "
                     "is unbiased only for $a_t \\sim \\pi_\\theta(\\cdot \\mid s_t)$: greedy actions would never try "
                     "the other move and would give the gradient nothing to compare. The loss never differentiates "
                     "through the choice itself (only through $\\log \\pi$ of the action taken), so (c) is not the "
                     "reason."),
        hint="Reread section 4 and the end of the optional derivation in section 5 (what the theorem assumes).",
    ),
    Question(
        text=("In plain REINFORCE's history, `loss` stays close to 0 from the first update to the last. What does "
              "that tell you?"),
        answer="a",
        choices={
            "a": ("Little: with advantages normalised to zero mean over the batch, the surrogate loss sits near 0 "
                  "whether the agent learns or not; read the return and the points won instead."),
            "b": "The agent has stopped learning: a loss that does not fall means the gradient is zero.",
            "c": "The agent has converged: a loss near 0 means the policy is already optimal.",
            "d": "The learning rate is too large: the loss is jumping around 0.",
        },
        explanation=("$L = -\\frac1B \\sum_t \\log \\pi_\\theta(a_t \\mid s_t) \\hat A_t$ with $\\sum_t \\hat A_t = 0$: "
                     "its value is a correlation between log-probabilities and advantages within one batch, and "
                     "each batch is new games. Its *gradient* is the policy-gradient estimate; its value is not a "
                     "learning curve and is not the return."),
        hint="Reread the last paragraph of the optional derivation in section 5, and the loss's entry in section 8.",
    ),
))

FIND_THE_BUG = Quiz("Lesson 01: find the bug", (
    Question(
        text=("The run above used `pg.train` with one piece changed. Compare its curves with your healthy run's "
              "over the same env steps. Which bug is it?"),
        answer="b",
        choices={
            "a": "The policy-gradient loss has its sign flipped: $+\\frac1B \\sum_t \\log \\pi(a_t \\mid s_t) A_t$.",
            "b": ("In `policy_gradient_loss` the log-probabilities stay a (B, 1) column (the `squeeze(1)` is "
                  "missing) and are multiplied by the (B,) advantages."),
            "c": ("The reward-to-go does not restart at a point: it discounts across the whole game, as PARL's "
                  "`calc_reward_to_go`."),
            "d": "The value head is not trained (`value_coef=0`): the baseline $V(s)$ stays what it was at the start.",
        },
        explanation=("`(B, 1) * (B,)` broadcasts to a (B, B) matrix of every log-probability times every advantage; "
                     "its mean is $\\overline{\\log \\pi} \\cdot \\bar A$, and the normalised advantages have "
                     "mean 0. So the policy gets no gradient: it stays uniform, its entropy a flat line at "
                     "$\\ln 2 = 0.693$, and the points won and the return stay at the random player's level, "
                     "while the healthy run's entropy falls and its points won rise over the same steps (the "
                     "value head still learns from its own term, so the loss is not 0). A flipped sign (a) changes "
                     "the policy fast, towards losing moves: its entropy falls at least as fast as the healthy "
                     "run's while the points won stay at the bottom. Without the restart (c) each move is still "
                     "credited mostly with its own point (the next point's reward reaches back discounted by "
                     "$0.95^{30} \\approx 0.2$ or less when points last 30 steps or more): the policy learns, and "
                     "the curves would look much like the healthy run's. An untrained "
                     "baseline (d) still gives an unbiased policy gradient, only a noisier one: the entropy would "
                     "fall and the points won rise, more slowly."),
        hint=("Reread section 8, 'Reading the training signals': which signal shows whether the policy changed at "
              "all? Then ask, for each candidate, whether the policy would still get a gradient."),
    ),
))


def _policy_gradient_loss(logits: torch.Tensor, actions: torch.Tensor, advantages: torch.Tensor) -> torch.Tensor:
    """The planted bug (for teachers): the reference loss without the ``squeeze(1)``.

    The log-probabilities stay a (B, 1) column, and ``(B, 1) * (B,)`` broadcasts to a (B, B)
    matrix of every log-probability times every advantage. Its mean is
    ``mean(log pi) * mean(advantages)``, and the advantages are normalised to zero mean: the
    policy gets (up to rounding) no gradient, while the value head still learns.
    """
    log_probs = torch.log_softmax(logits, dim=-1).gather(1, actions.unsqueeze(1))  # (B, 1): squeeze(1) is missing
    return -(log_probs * advantages.detach()).mean()


def planted_bug_functions() -> pg.PGFunctions:
    """The pieces of the find-the-bug run: the reference's, except the policy-gradient loss, whose
    log-probabilities broadcast against the advantages (see :func:`_policy_gradient_loss`)."""
    return pg.PGFunctions(policy_gradient_loss=_policy_gradient_loss)

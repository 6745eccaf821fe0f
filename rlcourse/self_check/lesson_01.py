"""Lesson 01's self-check and find-the-bug exercise (REINFORCE on PixelPong).

``QUIZ``: five questions on the lesson's ideas (the reward-to-go's restart, the policy's
starting entropy, the baseline, sampling versus predicting, what the loss's value says).
``FIND_THE_BUG``: one question on what the curves of the run with the planted bug show, the step
before the code. :func:`planted_update_policy`: the update of that run, with its planted bug, as the
learner's notebook shows it (exercise 1.7, checked with ``rlcourse.check_fix``).

For teachers: the planted bug is the advantage's sign. The update forms the raw advantages as
``V(s) - reward_to_go`` instead of ``reward_to_go - V(s)``, so after the normalisation every
advantage has its sign flipped and the policy's step climbs the gradient of losing: the share
of points won falls from the random player's level towards zero, and the entropy falls (the
policy grows sure of the moves that lose). Nothing raises: the shapes, the value head's own loss
(which still learns V) and the advantages' spread are what a healthy update gives.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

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
        text=("Before you read the code: over the same env steps, what do the curves of the run with the bug show "
              "against the healthy run's?"),
        answer="b",
        choices={
            "a": ("The entropy stays a flat line at $\\ln 2$ and the points won at the random level: the policy "
                  "gets no gradient at all."),
            "b": ("The share of points won falls below the random player's level while the entropy falls: the policy "
                  "learns, but it learns to lose."),
            "c": ("The policy learns as the healthy one does, but the advantages' spread does not fall: the baseline "
                  "does not learn."),
            "d": "Nothing tells them apart: the two runs' curves differ only by their noise.",
        },
        explanation=("The entropy falls, so the policy gets a gradient and follows it; the points won fall below what "
                     "moving at random wins, so that gradient points away from winning. A step that makes the "
                     "policy worse at every update, with a loss, an entropy and an advantages' spread of healthy "
                     "sizes, is a sign gone wrong in what the policy climbs: now find the line in the update below."),
        hint=("Reread section 8: what does the share of points won mean when it ends below the random level, and "
              "what does a falling entropy say about whether the policy gets a gradient?"),
    ),
))


def planted_update_policy(policy: pg.PolicyNetwork, optimizer: torch.optim.Optimizer, batch: pg.Batch,
                          config: pg.TrainConfig, functions: pg.PGFunctions | None = None) -> dict[str, float]:
    """The update of the find-the-bug run (for teachers): :func:`pg.update_policy` with the advantage's sign flipped.

    The raw advantages are ``V(s) - reward_to_go``: how much *worse* than expected the outcome was. Normalising keeps
    the flipped sign, so the policy's step makes the moves that led to lost points more likely. Everything else (the
    value head's loss, the entropy bonus, the statistics, whose advantages' spread is the same either way) is the
    reference's, so the run trains without an error.
    """
    functions = functions if functions is not None else pg.PGFunctions()
    logits, values = policy.forward_sparse(batch.indices, batch.offsets, batch.signs)
    if values is None:
        raw_advantages = batch.reward_to_go.numpy()
    else:
        raw_advantages = (values.detach() - batch.reward_to_go).numpy()  # the planted bug: the sign flipped
    advantages = torch.from_numpy(functions.normalize(raw_advantages))
    loss = functions.policy_gradient_loss(logits, batch.actions, advantages)
    if values is not None:
        loss = loss + config.value_coef * F.mse_loss(values, batch.reward_to_go)
    if config.entropy_coef:
        loss = loss - config.entropy_coef * pg.mean_entropy(logits)
    optimizer.zero_grad()
    loss.backward()
    optimizer.step()
    return pg.update_statistics(loss, logits, raw_advantages)

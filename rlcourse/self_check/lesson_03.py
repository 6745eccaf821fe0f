"""Lesson 03's self-check (the TD target and its time-limit cut, clipped double Q, the actor's gradient,
reading a critic's Q) and the planted function of its find-the-bug exercise.

For teachers: the find-the-bug run trains TD3 with :func:`planted_td3_learning_step` as its update, the flat TD3
update the learner's notebook shows as exercise 3.10 (``td3_learning_step``), whose soft update moves the networks
towards their targets instead of the targets towards them (see its docstring for what goes wrong).
"""

from __future__ import annotations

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


def planted_td3_learning_step(agent: ddpg.Agent, actor_optimizer: torch.optim.Optimizer,
                              critic_optimizer: torch.optim.Optimizer, batch: ddpg.Batch, config: ddpg.DDPGConfig,
                              update_number: int, generator: torch.Generator | None = None) -> dict[str, float]:
    """The planted bug (for teachers): TD3's update written flat, its soft update's loop binding the names wrongly.

    Behaves as the cell the learner's notebook ships (exercise 3.10, ``td3_learning_step``); the reference is
    :func:`rlcourse.algos.ddpg.update` with TD3's three fixes on (the check's cases and the run use them all).
    Everything is the reference's but the soft update's loop, ``zip(target.parameters(), network.parameters())``:
    the name ``parameter`` gets the target's weights and ``target_parameter`` the network's, so the Polyak line
    below it, right as written, moves each *network* by ``tau`` towards its target, and the target networks never
    move. They keep their initial weights, whose values are near 0 everywhere (the last layers start near 0), so
    the TD target is about ``r``: the critics learn what one step earns and nothing after it, and the actor climbs
    a critic that sees one step ahead. Nothing fails: a network and its target have the same shapes, every value
    is ordinary, the losses are finite. What the curves show is in results/03_research.md.
    """
    observations, next_observations = agent.normalize(batch.observations), agent.normalize(batch.next_observations)
    actions, rewards, terminated = (torch.from_numpy(x) for x in (batch.actions, batch.rewards, batch.terminated))
    with torch.no_grad():  # the TD target: a constant of the regression
        noise = (torch.randn(actions.shape, generator=generator) * config.target_policy_noise).clamp(
            -config.target_noise_clip, config.target_noise_clip)
        next_actions = (agent.actor_target(next_observations) + noise).clamp(-1.0, 1.0)
        next_q1, next_q2 = (target(next_observations, next_actions) for target in agent.critic_targets)
        targets = rewards + config.gamma * (1.0 - terminated) * torch.minimum(next_q1, next_q2)
    q_values = [critic(observations, actions) for critic in agent.critics]
    loss = sum(((q - targets) ** 2).mean() for q in q_values)
    critic_optimizer.zero_grad()
    loss.backward()
    critic_optimizer.step()
    stats = {"critic_loss": loss.item() / len(q_values), "q": q_values[0].mean().item()}
    if update_number % config.policy_delay == 0:
        policy_loss = -agent.critics[0](observations, agent.actor(observations)).mean()
        actor_optimizer.zero_grad()
        policy_loss.backward()
        actor_optimizer.step()
        with torch.no_grad():  # the targets follow their networks
            for network, target in ((agent.actor, agent.actor_target), (agent.critics, agent.critic_targets)):
                for parameter, target_parameter in zip(target.parameters(), network.parameters()):
                    target_parameter.copy_(config.tau * parameter + (1.0 - config.tau) * target_parameter)
        stats["actor_loss"] = policy_loss.item()
    return stats

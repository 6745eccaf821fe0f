"""Lesson 03's exercise checks hold against realistic wrong answers.

The checks are the solution notebook's own: its exercise and check cells run here (they need only
the imports), with ``rlcourse.check`` recording each check's cases. Then every wrong answer below must
fail its exercise's check, and the reference and every correct alternative must pass it.
"""

from __future__ import annotations

import dataclasses
import functools

import nbformat
import numpy as np
import pytest
import torch
import torch.nn.functional as F

import rlcourse
from rlcourse.algos import ddpg
from rlcourse.envs.quadrotor_hover import motor_thrust
from rlcourse.exercises import check_against_reference
from rlcourse.paths import REPO_ROOT

NOTEBOOK = REPO_ROOT / "solutions" / "03_ddpg_hover.ipynb"
EXERCISE_CELLS = ["cell-08", "cell-11", "cell-15", "cell-18", "cell-23", "lesson03-ddpg-update-0", "cell-33",
                  "lesson03-td3-update-0"]
CHECK_CELLS = ["cell-09", "lesson03-sample-check-1", "cell-16", "cell-19", "cell-25", "lesson03-ddpg-update-2",
               "cell-34", "lesson03-td3-update-2"]


@functools.cache
def notebook_checks() -> dict[str, tuple[list, dict]]:
    """{exercise number: (the check's cases, its keyword arguments)}, from the solution notebook's check cells."""
    cells = {cell.get("id"): cell for cell in nbformat.read(NOTEBOOK, as_version=4).cells}
    recorded: dict[str, tuple[list, dict]] = {}

    def record(function, cases, **options):
        recorded[function.exercise_number] = (list(cases), options)

    namespace = {"rlcourse": rlcourse, "np": np, "torch": torch, "ddpg": ddpg, "dataclasses": dataclasses,
                 "motor_thrust": motor_thrust}
    real_check = rlcourse.check
    rlcourse.check = record
    try:
        for cell_id in [*EXERCISE_CELLS, *CHECK_CELLS]:
            exec(compile(cells[cell_id].source, f"{NOTEBOOK.name}:{cell_id}", "exec"), namespace)
    finally:
        rlcourse.check = real_check
    return recorded


REFERENCES = {"3.1": ddpg.map_action, "3.2": ddpg.ReplayMemory.sample, "3.3": ddpg.critic_target,
              "3.4": ddpg.critic_loss, "3.5": ddpg.actor_loss, "3.6": ddpg.soft_update, "3.7": ddpg.update,
              "3.8": ddpg.clipped_double_q_target, "3.9": ddpg.update}


def check(number: str, function):
    cases, options = notebook_checks()[number]
    return check_against_reference(function, REFERENCES[number], cases, number=number, **options)


def test_every_exercise_of_the_lesson_has_its_check_here():
    assert sorted(notebook_checks()) == sorted(REFERENCES)
    assert all(options.get("calls") == 3 for number, (_, options) in notebook_checks().items() if number in ("3.7", "3.9"))


# ---- 2.1 map_action -------------------------------------------------------------------------
def map_no_clip(action, low, high):
    return low + (action + 1.0) * 0.5 * (high - low)


def map_no_half(action, low, high):
    return np.clip(low + (np.clip(action, -1, 1) + 1.0) * (high - low), low, high)


def map_from_zero(action, low, high):
    return np.clip(low + np.clip(action, -1, 1) * (high - low), low, high)


def map_clip_only(action, low, high):
    return np.clip(action, low, high)


def map_middle_full_range(action, low, high):
    return np.clip((low + high) / 2 + np.clip(action, -1, 1) * (high - low), low, high)


def map_clip_last_only(action, low, high):  # correct: the final clip alone bounds it
    return np.clip(low + (action + 1.0) / 2 * (high - low), low, high)


def map_interpolated(action, low, high):  # correct
    a = np.clip(action, -1.0, 1.0)
    return (1 - a) / 2 * low + (1 + a) / 2 * high


# ---- 2.2 sample_batch -----------------------------------------------------------------------
def fields(memory, idx):
    return (memory.observations[idx], memory.actions[idx], memory.rewards[idx], memory.next_observations[idx],
            memory.terminated[idx])


def sample_from_capacity(memory, batch_size, rng):
    return ddpg.Batch(*fields(memory, rng.integers(0, memory.capacity, size=batch_size)))


def sample_first_rows(memory, batch_size, rng):
    return ddpg.Batch(*fields(memory, np.arange(batch_size) % len(memory)))


def sample_plain_tuple(memory, batch_size, rng):
    return fields(memory, rng.integers(0, len(memory), size=batch_size))


def sample_float64(memory, batch_size, rng):
    return ddpg.Batch(*(x.astype(np.float64) for x in fields(memory, rng.integers(0, len(memory), size=batch_size))))


def sample_without_replacement(memory, batch_size, rng):
    return ddpg.Batch(*fields(memory, rng.choice(len(memory), size=batch_size, replace=False)))


def sample_off_by_one(memory, batch_size, rng):
    return ddpg.Batch(*fields(memory, rng.integers(0, len(memory) - 1, size=batch_size)))


def sample_fields_swapped(memory, batch_size, rng):
    o, a, r, n, t = fields(memory, rng.integers(0, len(memory), size=batch_size))
    return ddpg.Batch(o, a, t, n, r)


def sample_by_keyword(memory, batch_size, rng):  # correct
    idx = rng.integers(len(memory), size=batch_size)
    return ddpg.Batch(observations=memory.observations[idx], actions=memory.actions[idx], rewards=memory.rewards[idx],
                      next_observations=memory.next_observations[idx], terminated=memory.terminated[idx])


def sample_with_the_memorys_method(memory, batch_size, rng):  # correct
    return memory.sample(batch_size, rng)


# ---- 2.3 critic_target ----------------------------------------------------------------------
def target_ignores_terminated(rewards, next_q, terminated, gamma):
    return rewards + gamma * next_q


def target_inverted_terminated(rewards, next_q, terminated, gamma):
    return rewards + gamma * terminated * next_q


def target_drops_the_last_reward(rewards, next_q, terminated, gamma):
    return (1.0 - terminated) * (rewards + gamma * next_q)


def target_no_gamma(rewards, next_q, terminated, gamma):
    return rewards + (1.0 - terminated) * next_q


def target_column(rewards, next_q, terminated, gamma):
    return rewards + gamma * (1.0 - terminated) * next_q.unsqueeze(-1)


def target_reordered(rewards, next_q, terminated, gamma):  # correct
    return gamma * next_q * (1 - terminated) + rewards


def target_where(rewards, next_q, terminated, gamma):  # correct in value and in its gradient by rewards and next_q
    return torch.where(terminated > 0.5, rewards, rewards + gamma * next_q)


def target_detached(rewards, next_q, terminated, gamma):  # correct: the target is a constant of the regression
    return rewards + gamma * (1.0 - terminated) * next_q.detach()


def target_under_no_grad(rewards, next_q, terminated, gamma):  # correct, as lesson 02's targets are computed
    with torch.no_grad():
        return rewards + gamma * (1.0 - terminated) * next_q


# ---- 2.4 critic_loss ------------------------------------------------------------------------
def loss_item(q_values, targets):
    return torch.tensor(((q_values - targets) ** 2).mean().item())


def loss_numpy(q_values, targets):
    return torch.tensor(np.mean((q_values.detach().numpy() - targets.detach().numpy()) ** 2))


def loss_sum(q_values, targets):
    return ((q_values - targets) ** 2).sum()


def loss_l1(q_values, targets):
    return (q_values - targets).abs().mean()


def loss_huber(q_values, targets):
    return F.smooth_l1_loss(q_values, targets)


def loss_mean_error_squared(q_values, targets):
    return (q_values - targets).mean() ** 2


def loss_mse_swapped(q_values, targets):  # correct
    return F.mse_loss(targets, q_values)


def loss_detached_targets(q_values, targets):
    return F.mse_loss(q_values, targets.detach())  # the targets are constants in training: no harm


def loss_pow(q_values, targets):  # correct
    return torch.mean((targets - q_values).pow(2))


# ---- 2.5 actor_loss -------------------------------------------------------------------------
def actor_detached_action(actor, critic, observations):
    return -critic(observations, actor(observations).detach()).mean()


def actor_plus_q(actor, critic, observations):
    return critic(observations, actor(observations)).mean()


def actor_sum(actor, critic, observations):
    return -critic(observations, actor(observations)).sum()


def actor_critic_without_gradient(actor, critic, observations):
    actions = actor(observations)
    with torch.no_grad():
        return -critic(observations, actions).mean()


def actor_through_numpy(actor, critic, observations):
    actions = torch.as_tensor(actor(observations).detach().numpy())
    return -critic(observations, actions).mean()


def actor_times_minus_one(actor, critic, observations):  # correct
    q = critic(observations, actor(observations))
    return q.sum() / len(q) * -1


# ---- 2.6 soft_update ------------------------------------------------------------------------
def soft_swapped_tau(target, source, tau):
    with torch.no_grad():
        for t, s in zip(target.parameters(), source.parameters()):
            t.mul_(tau).add_(s, alpha=1.0 - tau)


def soft_rebinds(target, source, tau):
    for t, s in zip(target.parameters(), source.parameters()):
        t = tau * s + (1.0 - tau) * t  # a new tensor: the target is unchanged


def soft_moves_the_source(target, source, tau):
    with torch.no_grad():
        for t, s in zip(target.parameters(), source.parameters()):
            s.mul_(1.0 - tau).add_(t, alpha=tau)


def soft_hard_copy(target, source, tau):
    target.load_state_dict(source.state_dict())


def soft_lerp(target, source, tau):  # correct
    with torch.no_grad():
        for t, s in zip(target.parameters(), source.parameters()):
            t.lerp_(s, tau)


def soft_copy(target, source, tau):  # correct
    with torch.no_grad():
        for t, s in zip(target.parameters(), source.parameters()):
            t.copy_(tau * s + (1.0 - tau) * t)


# ---- 2.8 clipped_double_q_target --------------------------------------------------------------
def double_q_max(rewards, next_q1, next_q2, terminated, gamma):
    return ddpg.critic_target(rewards, torch.maximum(next_q1, next_q2), terminated, gamma)


def double_q_mean(rewards, next_q1, next_q2, terminated, gamma):
    return ddpg.critic_target(rewards, (next_q1 + next_q2) / 2, terminated, gamma)


def double_q_first_only(rewards, next_q1, next_q2, terminated, gamma):
    return ddpg.critic_target(rewards, next_q1, terminated, gamma)


def double_q_batch_min(rewards, next_q1, next_q2, terminated, gamma):
    return ddpg.critic_target(rewards, torch.stack([next_q1, next_q2]).min(), terminated, gamma)


def double_q_min_of_targets(rewards, next_q1, next_q2, terminated, gamma):  # correct: gamma (1 - t) >= 0
    return torch.minimum(ddpg.critic_target(rewards, next_q1, terminated, gamma),
                         ddpg.critic_target(rewards, next_q2, terminated, gamma))


def double_q_torch_min(rewards, next_q1, next_q2, terminated, gamma):  # correct
    return rewards + gamma * (1 - terminated) * torch.min(next_q1, next_q2)


def double_q_under_no_grad(rewards, next_q1, next_q2, terminated, gamma):  # correct: a target is a constant
    with torch.no_grad():
        return rewards + gamma * (1 - terminated) * torch.minimum(next_q1, next_q2)


WRONG = {
    "3.1": [map_no_clip, map_no_half, map_from_zero, map_clip_only, map_middle_full_range],
    "3.2": [sample_from_capacity, sample_first_rows, sample_plain_tuple, sample_float64, sample_without_replacement,
            sample_off_by_one, sample_fields_swapped],
    "3.3": [target_ignores_terminated, target_inverted_terminated, target_drops_the_last_reward, target_no_gamma,
            target_column],
    "3.4": [loss_item, loss_numpy, loss_sum, loss_l1, loss_huber, loss_mean_error_squared],
    "3.5": [actor_detached_action, actor_plus_q, actor_sum, actor_critic_without_gradient, actor_through_numpy],
    "3.6": [soft_swapped_tau, soft_rebinds, soft_moves_the_source, soft_hard_copy],
    "3.8": [double_q_max, double_q_mean, double_q_first_only, double_q_batch_min],
}
CORRECT = {
    "3.1": [map_clip_last_only, map_interpolated],
    "3.2": [sample_by_keyword, sample_with_the_memorys_method],
    "3.3": [target_reordered, target_detached, target_under_no_grad],
    "3.4": [loss_mse_swapped, loss_pow, loss_detached_targets],
    "3.5": [actor_times_minus_one],
    "3.6": [soft_lerp, soft_copy],
    "3.8": [double_q_torch_min, double_q_under_no_grad],
}
# Correct answers that are the same function of the rewards and the values but not of the `terminated` mask
# (torch.where gives the mask no gradient; a min of the two targets splits it at the terminal rows' tie): the
# checks name the mask a constant (constants=("terminated",)), so they pass.
SAME_BUT_FOR_THE_MASKS_GRADIENT = {"3.3": [target_where], "3.8": [double_q_min_of_targets]}


# ---- 2.7 and 2.9: the update, with one mistake at a time ---------------------------------------
@dataclasses.dataclass(frozen=True)
class Mistakes:
    """What an update gets wrong; all False: the reference algorithm, written out as a learner might."""

    detached_action: bool = False  # the actor loss through a detached action: the actor never moves
    online_critic_target: bool = False  # the TD target from the critic being trained (under no_grad)
    target_with_gradient: bool = False  # ... and without no_grad: the target carries the critic's gradient
    loss_item: bool = False  # the critic loss rebuilt from .item(): no gradient reaches the critic
    online_next_action: bool = False  # the next action from the actor, not the target actor
    raw_observations: bool = False  # forgets agent.normalize
    soft_update_first: bool = False  # the targets move before the steps
    no_critic_zero_grad: bool = False
    no_actor_zero_grad: bool = False
    actor_first: bool = False  # the actor climbs the critic before the critic's step
    no_critic_soft_update: bool = False
    actor_every_step: bool = False  # ignores policy_delay
    delay_of_two: bool = False  # update_number % 2 instead of % config.policy_delay
    soft_update_every_step: bool = False  # the targets move at every update, the actor at every policy_delay-th
    no_smoothing: bool = False  # ignores target_policy_noise
    global_noise: bool = False  # smoothing noise from torch's global generator
    unclipped_noise: bool = False
    max_of_critics: bool = False
    actor_on_both_critics: bool = False
    first_critic_only: bool = False  # trains only critics[0]
    summed_loss_stat: bool = False  # critic_loss: the sum over the critics, not their mean
    no_q_stat: bool = False
    detach_instead_of_no_grad: bool = False  # correct: .detach() the target
    critic_targets_after_critic_step: bool = False  # correct: the critic targets move before the actor step
    two_backward_passes: bool = False  # correct: one backward per critic, then one step


def _next_actions(agent, next_observations, config, generator, m: Mistakes):
    actor = agent.actor if m.online_next_action else agent.actor_target
    next_actions = actor(next_observations)
    if config.target_policy_noise > 0 and not m.no_smoothing:
        if m.global_noise or m.unclipped_noise:
            noise = torch.randn(next_actions.shape, generator=None if m.global_noise else generator)
            noise = noise * config.target_policy_noise
            if not m.unclipped_noise:
                noise = noise.clamp(-config.target_noise_clip, config.target_noise_clip)
            next_actions = (next_actions + noise).clamp(-1, 1)
        else:
            next_actions = ddpg.smoothed_target_action(next_actions, config.target_policy_noise, config.target_noise_clip,
                                                       generator)
    return next_actions


def _targets(agent, rewards, next_observations, terminated, config, generator, m: Mistakes):
    critics = agent.critics if (m.online_critic_target or m.target_with_gradient) else agent.critic_targets
    next_actions = _next_actions(agent, next_observations, config, generator, m)
    next_q = [critic(next_observations, next_actions) for critic in critics]
    if len(next_q) == 2:
        smaller = torch.maximum(*next_q) if m.max_of_critics else torch.minimum(*next_q)
        return ddpg.critic_target(rewards, smaller, terminated, config.gamma)
    return ddpg.critic_target(rewards, next_q[0], terminated, config.gamma)


def _critic_step(agent, critic_optimizer, observations, actions, targets, m: Mistakes) -> tuple[float, float]:
    critics = agent.critics[:1] if m.first_critic_only else agent.critics
    q_values = [critic(observations, actions) for critic in critics]
    losses = [ddpg.critic_loss(q, targets) for q in q_values]
    if not m.no_critic_zero_grad:
        critic_optimizer.zero_grad()
    if m.loss_item:
        loss = torch.tensor(sum(loss.item() for loss in losses), requires_grad=True)
        loss.backward()
    elif m.two_backward_passes:
        for loss in losses:
            loss.backward()
    else:
        sum(losses).backward()
    critic_optimizer.step()
    total = sum(loss.item() for loss in losses)
    return (total if m.summed_loss_stat else total / len(losses)), q_values[0].mean().item()


def _actor_step(agent, actor_optimizer, observations, m: Mistakes) -> float:
    actions = agent.actor(observations)
    if m.detached_action:
        actions = actions.detach()
    critics = agent.critics if m.actor_on_both_critics else agent.critics[:1]
    loss = -torch.stack([critic(observations, actions) for critic in critics]).mean()
    if not m.no_actor_zero_grad:
        actor_optimizer.zero_grad()
    loss.backward()
    actor_optimizer.step()
    return loss.item()


def _soft_updates(agent, config, m: Mistakes, critics_too: bool = True):
    ddpg.soft_update(agent.actor_target, agent.actor, config.tau)
    if critics_too and not m.no_critic_soft_update:
        ddpg.soft_update(agent.critic_targets, agent.critics, config.tau)


def _actor_moves(update_number: int, config, m: Mistakes) -> bool:
    if m.actor_every_step:
        return True
    return update_number % (2 if m.delay_of_two else config.policy_delay) == 0


def update_with(m: Mistakes):
    """An update with the mistakes ``m`` (the reference algorithm when there are none)."""

    def update(agent, actor_optimizer, critic_optimizer, batch, config, update_number, generator=None):
        normalize = (lambda x: torch.as_tensor(x)) if m.raw_observations else agent.normalize
        observations, next_observations = normalize(batch.observations), normalize(batch.next_observations)
        actions, rewards, terminated = (torch.from_numpy(x) for x in (batch.actions, batch.rewards, batch.terminated))
        moves = _actor_moves(update_number, config, m)
        if m.soft_update_first and moves:
            _soft_updates(agent, config, m)
        stats = {}
        if m.actor_first and moves:
            stats["actor_loss"] = _actor_step(agent, actor_optimizer, observations, m)
        if m.target_with_gradient:
            targets = _targets(agent, rewards, next_observations, terminated, config, generator, m)
        elif m.detach_instead_of_no_grad:
            targets = _targets(agent, rewards, next_observations, terminated, config, generator, m).detach()
        else:
            with torch.no_grad():
                targets = _targets(agent, rewards, next_observations, terminated, config, generator, m)
        stats["critic_loss"], stats["q"] = _critic_step(agent, critic_optimizer, observations, actions, targets, m)
        if m.critic_targets_after_critic_step and moves:
            ddpg.soft_update(agent.critic_targets, agent.critics, config.tau)
        if moves and not m.actor_first:
            stats["actor_loss"] = _actor_step(agent, actor_optimizer, observations, m)
        if (moves and not m.soft_update_first) or m.soft_update_every_step:
            _soft_updates(agent, config, m, critics_too=not m.critic_targets_after_critic_step)
        if m.no_q_stat:
            stats.pop("q")
        return stats

    update.__name__ = "update"
    return update


UPDATE_WRONG_IN_BOTH = ["detached_action", "online_critic_target", "target_with_gradient", "loss_item",
                        "online_next_action", "raw_observations", "soft_update_first", "no_critic_zero_grad",
                        "no_actor_zero_grad", "actor_first", "no_critic_soft_update", "no_q_stat"]
UPDATE_WRONG_IN_TD3 = ["actor_every_step", "delay_of_two", "soft_update_every_step", "no_smoothing", "global_noise",
                       "unclipped_noise", "max_of_critics", "actor_on_both_critics", "first_critic_only",
                       "summed_loss_stat"]
UPDATE_CORRECT = ["detach_instead_of_no_grad", "critic_targets_after_critic_step", "two_backward_passes"]


def case_id(value) -> str:
    return getattr(value, "__name__", str(value))


@pytest.mark.parametrize(("number", "wrong"), [(n, f) for n, fs in WRONG.items() for f in fs], ids=case_id)
def test_a_wrong_answer_fails_its_check(number, wrong):
    result = check(number, wrong)
    assert result.status == "failed", f"{wrong.__name__} passed the check of exercise {number}"


@pytest.mark.parametrize(("number", "correct"),
                         [(n, REFERENCES[n]) for n in WRONG] + [(n, f) for n, fs in CORRECT.items() for f in fs],
                         ids=case_id)
def test_the_reference_and_correct_alternatives_pass(number, correct):
    result = check(number, correct)
    assert result.status == "passed", result.message


@pytest.mark.parametrize(("number", "correct"), [(n, f) for n, fs in SAME_BUT_FOR_THE_MASKS_GRADIENT.items() for f in fs],
                         ids=case_id)
def test_correct_answers_that_differ_only_in_the_masks_gradient(number, correct):
    result = check(number, correct)
    assert result.status == "passed", result.message


@pytest.mark.parametrize("number", ["3.7", "3.9"])
@pytest.mark.parametrize("mistake", UPDATE_WRONG_IN_BOTH)
def test_a_wrong_update_fails_both_update_checks(number, mistake):
    result = check(number, update_with(Mistakes(**{mistake: True})))
    assert result.status == "failed", f"an update with {mistake} passed the check of exercise {number}"


@pytest.mark.parametrize("mistake", UPDATE_WRONG_IN_TD3)
def test_a_wrong_td3_update_fails_its_check(mistake):
    result = check("3.9", update_with(Mistakes(**{mistake: True})))
    assert result.status == "failed", f"a TD3 update with {mistake} passed"


@pytest.mark.parametrize("number", ["3.7", "3.9"])
@pytest.mark.parametrize("alternative", [None, *UPDATE_CORRECT])
def test_the_reference_update_and_correct_alternatives_pass(number, alternative):
    update = update_with(Mistakes(**({alternative: True} if alternative else {})))
    result = check(number, update)
    assert result.status == "passed", result.message
    assert check(number, ddpg.update).status == "passed"


def test_the_plain_update_is_not_a_td3_update():
    """The plain DDPG update (exercise 3.7's solution) ignores the fixes: TD3's check must reject it."""
    namespace = {"rlcourse": rlcourse, "np": np, "torch": torch, "ddpg": ddpg}
    cells = {cell.get("id"): cell for cell in nbformat.read(NOTEBOOK, as_version=4).cells}
    for cell_id in ["cell-15", "cell-18", "cell-23", "lesson03-ddpg-update-0", "cell-33", "lesson03-td3-update-0"]:
        exec(cells[cell_id].source, namespace)
    assert check("3.7", namespace["ddpg_update"]).status == "passed"
    assert check("3.9", namespace["td3_update"]).status == "passed"
    assert check("3.7", namespace["td3_update"]).status == "passed"  # TD3's update with the fixes off is DDPG's
    assert check("3.9", namespace["ddpg_update"]).status == "failed"


def test_the_update_checks_compare_the_inputs_state_not_only_what_the_update_returns():
    """A doubled soft update of the target actor, after the stats: one call returns the reference's stats."""

    def update_then_soft_update_again(agent, actor_optimizer, critic_optimizer, batch, config, update_number,
                                      generator=None):
        stats = ddpg.update(agent, actor_optimizer, critic_optimizer, batch, config, update_number, generator)
        ddpg.soft_update(agent.actor_target, agent.actor, config.tau)
        return stats

    for number in ("3.7", "3.9"):
        cases, options = notebook_checks()[number]
        once = check_against_reference(update_then_soft_update_again, ddpg.update, cases, number=number, calls=1)
        assert once.status == "failed" and "actor_target.net" in once.message, once.message
        assert check(number, update_then_soft_update_again).status == "failed"

"""Lesson 01's planted bug: the policy-gradient loss's (B, 1) against (B,) broadcast, and nothing else."""

import numpy as np
import pytest
import torch

from rlcourse.algos import policy_gradient as pg
from rlcourse.self_check import lesson_01


def loss_inputs(seed: int = 0, batch: int = 7, actions: int = 2):
    generator = torch.Generator().manual_seed(seed)
    logits = torch.randn(batch, actions, generator=generator, requires_grad=True)
    taken = torch.randint(0, actions, (batch,), generator=generator)
    advantages = torch.randn(batch, generator=generator) + 0.3  # not centred: generic data
    return logits, taken, advantages


def test_only_the_loss_differs_from_the_reference():
    functions = lesson_01.planted_bug_functions()
    assert isinstance(functions, pg.PGFunctions)
    assert functions.normalize is pg.normalize
    assert functions.discounted_reward_to_go is pg.discounted_reward_to_go
    assert functions.policy_gradient_loss is not pg.policy_gradient_loss


@pytest.mark.parametrize("seed, actions", [(0, 2), (1, 2), (2, 3)])
def test_the_planted_loss_is_the_mean_of_a_b_by_b_broadcast(seed, actions):
    planted = lesson_01.planted_bug_functions().policy_gradient_loss
    logits, taken, advantages = loss_inputs(seed, actions=actions)
    log_probs = torch.log_softmax(logits, -1)[torch.arange(len(taken)), taken]  # (B,)
    every_pair = log_probs[:, None] * advantages[None, :]  # (B, B)
    torch.testing.assert_close(planted(logits, taken, advantages), -every_pair.mean())
    torch.testing.assert_close(planted(logits, taken, advantages), -log_probs.mean() * advantages.mean())
    assert not torch.allclose(planted(logits, taken, advantages), pg.policy_gradient_loss(logits, taken, advantages))


def test_with_normalised_advantages_the_policy_gets_no_gradient():
    planted = lesson_01.planted_bug_functions().policy_gradient_loss
    logits, taken, advantages = loss_inputs(4, batch=64)
    advantages = torch.from_numpy(pg.normalize(advantages.numpy()))
    (gradient,) = torch.autograd.grad(planted(logits, taken, advantages), logits)
    (reference_gradient,) = torch.autograd.grad(pg.policy_gradient_loss(logits, taken, advantages), logits)
    assert gradient.abs().max() < 1e-6 < reference_gradient.abs().max()


def test_the_planted_loss_keeps_the_advantages_detached():
    planted = lesson_01.planted_bug_functions().policy_gradient_loss
    logits, taken, _ = loss_inputs(3)
    advantages = torch.randn(7, requires_grad=True)
    planted(logits, taken, advantages).backward()
    assert advantages.grad is None and logits.grad is not None


def test_a_short_run_with_the_planted_bug_trains_and_records_its_signals():
    config = pg.TrainConfig(num_envs=4, batch_steps=150, hidden_size=16)
    _, history = pg.train(config, seed=0, max_env_steps=600, progress=False,
                          functions=lesson_01.planted_bug_functions())
    assert len(history.entropy) == len(history.env_steps) >= 2
    # The policy never moves from the uniform start: its entropy stays ln 2 at every update.
    np.testing.assert_allclose(history.entropy, np.log(2), atol=1e-5)


def test_find_the_bug_names_the_broadcast():
    (question,) = lesson_01.FIND_THE_BUG.questions
    assert "(B, 1) column" in question.choices[question.answer]
    assert 3 <= len(question.choices) <= 4

import numpy as np
import pytest
import torch

import rlcourse
from rlcourse.algos.returns import discounted_return, discounted_returns_to_go
from rlcourse.exercises import check_against_reference

CASES = [dict(rewards=np.array([1.0, 2.0, 3.0]), gamma=0.5), dict(rewards=np.array([]), gamma=0.9)]


def test_the_reference_passes_its_own_check():
    assert check_against_reference(discounted_return, discounted_return, CASES).status == "passed"


def test_a_wrong_implementation_fails_and_says_which_input_and_what_differs():
    def undiscounted(rewards, gamma):
        return float(np.sum(rewards))

    result = check_against_reference(undiscounted, discounted_return, CASES, number="0.1")
    assert result.status == "failed"
    assert "case 1 differs" in result.message
    assert "gamma=0.5" in result.message
    assert "expected: 2.75" in result.message and "got:      6.0" in result.message


def test_a_wrong_shape_is_reported():
    result = check_against_reference(lambda rewards, gamma: np.zeros(2), discounted_returns_to_go,
                                     [dict(rewards=np.ones(3), gamma=0.9)])
    assert result.status == "failed" and "shape (2,) instead of (3,)" in result.message


def test_an_exception_in_the_learners_code_is_reported_not_raised():
    result = check_against_reference(lambda rewards, gamma: rewards[10], discounted_return, CASES)
    assert result.status == "failed" and "raised IndexError" in result.message


def test_the_stub_counts_as_not_done_and_the_lesson_runs_on_with_the_reference(capsys):
    @rlcourse.exercise("9.9", reference=discounted_return)
    def my_return(rewards, gamma):
        raise NotImplementedError

    assert my_return(np.array([1.0, 1.0]), 0.5) == 1.5  # the reference's answer
    my_return(np.array([1.0]), 0.5)
    printed = capsys.readouterr().out
    assert printed.count("is not done yet") == 1  # said once, not at every call
    assert "Exercise 9.9 `my_return` is not done yet: using the reference so the lesson runs on" in printed
    result = rlcourse.check(my_return, CASES)
    assert result.status == "not done"
    assert "not done yet" in capsys.readouterr().out


def test_a_finished_exercise_uses_the_learners_code(capsys):
    calls = []

    @rlcourse.exercise("9.8", reference=discounted_return)
    def my_return(rewards, gamma):
        calls.append(1)
        return float(sum(r * gamma**t for t, r in enumerate(rewards)))

    assert my_return([1.0, 1.0], 0.5) == 1.5 and calls
    assert rlcourse.check(my_return, CASES).passed
    assert "passed (2 cases)" in capsys.readouterr().out


def test_inputs_are_copied_so_mutation_cannot_fool_the_check():
    def mutating(rewards, gamma):
        rewards *= 0  # spoils the input in place
        return 0.0

    result = check_against_reference(mutating, discounted_return, [dict(rewards=np.ones(3), gamma=0.5)])
    assert result.status == "failed"


def test_tensors_tuples_and_dicts_are_compared():
    def ref(x):
        return {"loss": torch.tensor(1.0), "parts": (np.ones(2), 3)}

    assert check_against_reference(ref, ref, [(0,)]).passed
    off = check_against_reference(lambda x: {"loss": torch.tensor(1.5), "parts": (np.ones(2), 3)}, ref, [(0,)])
    assert off.status == "failed" and "key 'loss'" in off.message


def test_dataclasses_are_compared_field_by_field():
    from dataclasses import dataclass

    @dataclass
    class Pair:
        first: np.ndarray
        second: float

    def ref(x):
        return Pair(np.arange(3.0), 2.0)

    assert check_against_reference(ref, ref, [(0,)]).passed
    off = check_against_reference(lambda x: Pair(np.arange(3.0), 2.5), ref, [(0,)])
    assert off.status == "failed" and "field 'second'" in off.message
    wrong_type = check_against_reference(lambda x: (np.arange(3.0), 2.0), ref, [(0,)])
    assert wrong_type.status == "failed" and "expected a Pair" in wrong_type.message


def test_check_refuses_a_plain_function():
    with pytest.raises(TypeError, match="is not an exercise"):
        rlcourse.check(discounted_return, CASES)


def test_discounted_returns_to_go_starts_with_the_discounted_return():
    rewards = np.array([1.0, -2.0, 0.5, 3.0])
    to_go = discounted_returns_to_go(rewards, 0.9)
    assert to_go[0] == pytest.approx(discounted_return(rewards, 0.9))
    assert to_go[-1] == 3.0
    assert to_go[2] == pytest.approx(0.5 + 0.9 * 3.0)


# ---- gradients: a loss whose value is right but whose gradient is cut fails ------------------
from rlcourse.algos import ddpg, ppo  # noqa: E402
from rlcourse.algos import policy_gradient as pg  # noqa: E402

GENERATOR = torch.Generator().manual_seed(0)
PG_CASES = [dict(logits=torch.randn(6, 2, generator=GENERATOR), actions=torch.tensor([0, 1, 1, 0, 1, 0]),
                 advantages=torch.randn(6, generator=GENERATOR))]


def test_a_correct_torch_loss_passes_with_its_gradient():
    def loss(logits, actions, advantages):
        log_probs = torch.log_softmax(logits, dim=-1).gather(1, actions[:, None]).squeeze(1)
        return -(log_probs * advantages.detach()).mean()

    def trains_the_advantages_too(logits, actions, advantages):
        log_probs = torch.log_softmax(logits, dim=-1).gather(1, actions[:, None]).squeeze(1)
        return -(log_probs * advantages).mean()

    assert check_against_reference(loss, pg.policy_gradient_loss, PG_CASES).status == "passed"
    result = check_against_reference(trains_the_advantages_too, pg.policy_gradient_loss, PG_CASES)
    assert result.status == "failed" and "the gradient reaches `advantages`" in result.message


@pytest.mark.parametrize("cut", ["item", "numpy", "detach", "no_grad"])
def test_a_loss_with_the_right_value_and_no_gradient_fails(cut):
    def loss(logits, actions, advantages):
        value = pg.policy_gradient_loss(logits, actions, advantages)
        if cut == "item":
            return torch.tensor(value.item())
        if cut == "numpy":
            return torch.from_numpy(value.detach().numpy().copy())
        if cut == "detach":
            return value.detach()
        with torch.no_grad():
            return pg.policy_gradient_loss(logits, actions, advantages)

    result = check_against_reference(loss, pg.policy_gradient_loss, PG_CASES, number="1.4")
    assert result.status == "failed"
    assert "right value" in result.message and "carries no gradient" in result.message


def test_a_loss_computed_in_numpy_fails_with_words_that_say_why():
    def loss(logits, actions, advantages):
        logits = logits.numpy()
        log_probs = logits - np.log(np.exp(logits).sum(1, keepdims=True))
        return torch.tensor(-(log_probs[np.arange(len(actions)), actions.numpy()] * advantages.numpy()).mean())

    result = check_against_reference(loss, pg.policy_gradient_loss, PG_CASES)
    assert result.status == "failed" and "require gradients" in result.message and ".numpy()" in result.message


def test_a_gradient_that_reaches_a_constant_fails():
    cases = [dict(new_log_prob=torch.randn(8, generator=GENERATOR), old_log_prob=torch.randn(8, generator=GENERATOR),
                  advantages=torch.randn(8, generator=GENERATOR), clip_coef=0.2)]

    def reference(new_log_prob, old_log_prob, advantages, clip_coef):  # the advantages are constants
        return ppo.clipped_surrogate_loss(new_log_prob, old_log_prob.detach(), advantages.detach(), clip_coef)

    result = check_against_reference(ppo.clipped_surrogate_loss, reference, cases)
    assert result.status == "failed" and "the gradient reaches `old_log_prob`" in result.message


def test_a_target_that_should_be_a_constant_and_carries_a_gradient_fails():
    cases = [dict(rewards=torch.randn(5, generator=GENERATOR), next_q=torch.randn(5, generator=GENERATOR),
                  terminated=torch.tensor([0.0, 1.0, 0.0, 0.0, 1.0]), gamma=0.9)]

    def detached_target(rewards, next_q, terminated, gamma):
        return ddpg.critic_target(rewards, next_q, terminated, gamma).detach()

    result = check_against_reference(ddpg.critic_target, detached_target, cases)
    assert result.status == "failed" and "constant" in result.message and "no_grad" in result.message


def test_gradients_through_modules_are_compared_parameter_by_parameter():
    torch.manual_seed(0)
    actor = ddpg.Actor(5, -np.ones(2), np.ones(2), hidden_sizes=(8,))
    critic = ddpg.Critic(5, 2, hidden_sizes=(8,))
    cases = [dict(actor=actor, critic=critic, observations=torch.randn(16, 5, generator=GENERATOR))]

    def detached_action(actor, critic, observations):  # the right number, but the actor gets no gradient
        return -critic(observations, actor(observations).detach()).mean()

    assert check_against_reference(ddpg.actor_loss, ddpg.actor_loss, cases).status == "passed"
    result = check_against_reference(detached_action, ddpg.actor_loss, cases)
    assert result.status == "failed" and "no gradient reaches `actor." in result.message


def test_strict_mode_raises_under_the_tests(monkeypatch):
    @rlcourse.exercise("9.9", reference=pg.policy_gradient_loss)
    def cut_loss(logits, actions, advantages):
        return pg.policy_gradient_loss(logits, actions, advantages).detach()

    @rlcourse.exercise("9.8", reference=pg.policy_gradient_loss)
    def unfinished(logits, actions, advantages):
        raise NotImplementedError

    monkeypatch.delenv("RLCOURSE_STRICT_CHECKS", raising=False)
    assert rlcourse.check(cut_loss, PG_CASES).status == "failed"  # JupyterLab: it only prints
    monkeypatch.setenv("RLCOURSE_STRICT_CHECKS", "failed")
    with pytest.raises(AssertionError, match="carries no gradient"):
        rlcourse.check(cut_loss, PG_CASES)
    assert rlcourse.check(unfinished, PG_CASES).status == "not done"  # a learner's notebook runs on
    monkeypatch.setenv("RLCOURSE_STRICT_CHECKS", "all")
    with pytest.raises(AssertionError, match="not done"):
        rlcourse.check(unfinished, PG_CASES)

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


# ---- updates are checked by their effect; samplers by their distribution ---------------------
def _model_and_optimizer(seed: int = 0):
    torch.manual_seed(seed)
    model = torch.nn.Linear(3, 2)
    return dict(model=model, optimizer=torch.optim.Adam(model.parameters(), lr=0.1),
                inputs=torch.randn(5, 3, generator=torch.Generator().manual_seed(seed)))


def _update(model, optimizer, inputs):
    optimizer.zero_grad()
    loss = model(inputs).pow(2).mean()
    loss.backward()
    optimizer.step()
    return loss.item()


def test_an_update_is_checked_by_the_weights_after_k_calls():
    assert check_against_reference(_update, _update, [_model_and_optimizer()], calls=3).passed

    def forgets_zero_grad(model, optimizer, inputs):
        loss = model(inputs).pow(2).mean()
        loss.backward()
        optimizer.step()
        return 0.0  # even a "right" return value cannot hide the weights

    def steps_before_backward(model, optimizer, inputs):
        optimizer.zero_grad()
        loss = model(inputs).pow(2).mean()
        optimizer.step()
        loss.backward()
        return loss.item()

    for wrong in (forgets_zero_grad, steps_before_backward):
        result = check_against_reference(wrong, _update, [_model_and_optimizer()], calls=3)
        assert result.status == "failed", wrong.__name__
        assert "after 3 calls" in result.message


def test_the_state_message_names_the_input_and_the_parameter():
    def returns_right_but_steps_twice(model, optimizer, inputs):
        loss = _update(model, optimizer, inputs)
        optimizer.step()
        return loss

    result = check_against_reference(returns_right_but_steps_twice, _update, [_model_and_optimizer()], calls=1)
    assert result.status == "failed"
    assert "`model parameter weight` afterwards" in result.message


def test_a_function_that_changes_an_input_it_should_leave_alone_fails():
    def appends_twice(memory, item):
        memory.append(item)
        memory.append(item)

    def appends(memory, item):
        memory.append(item)

    result = check_against_reference(appends_twice, appends, [([1.0], 2.0)])
    assert result.status == "failed" and "`argument 1` holds 3 items afterwards, the reference's 2" in result.message
    # the positional argument is named by the reference's parameter
    assert "its argument 1 (memory) is not as the reference leaves it" in result.message, result.message


def test_objects_inside_a_case_stay_shared_in_its_copy():
    shared = torch.nn.Linear(2, 1)

    def same_object(a, b):
        return a is b

    assert check_against_reference(same_object, lambda a, b: True, [dict(a=shared, b=shared)]).passed


def _categorical(logits, generator):
    uniform = torch.rand(logits.shape[0], 1, generator=generator)
    return (torch.softmax(logits, dim=-1).cumsum(dim=-1) < uniform).sum(dim=-1)


SAMPLER_CASE = dict(logits=torch.tensor([[0.0, 1.0], [2.0, -1.0], [0.0, 0.0], [1.0, 1.5]]),
                    generator=torch.Generator().manual_seed(3))


def test_a_correct_sampler_that_draws_differently_passes_by_its_distribution():
    def multinomial(logits, generator):
        return torch.multinomial(torch.softmax(logits, dim=-1), 1, generator=generator).squeeze(-1)

    assert check_against_reference(multinomial, _categorical, [SAMPLER_CASE], draws=2000).passed


@pytest.mark.parametrize("wrong", ["softmax over the batch", "argmax", "uniform"])
def test_a_sampler_with_the_wrong_distribution_fails(wrong):
    def sampler(logits, generator):
        if wrong == "softmax over the batch":
            probabilities = torch.softmax(logits, dim=0)
            return torch.multinomial(probabilities / probabilities.sum(-1, keepdim=True), 1, generator=generator)[:, 0]
        if wrong == "argmax":
            return logits.argmax(dim=-1)
        return torch.randint(0, 2, (logits.shape[0],), generator=generator)

    result = check_against_reference(sampler, _categorical, [SAMPLER_CASE], draws=2000)
    assert result.status == "failed" and "of the time at index" in result.message


def test_a_sampler_of_reals_is_checked_by_mean_and_spread():
    def gaussian(mean, generator):
        return mean + torch.randn(mean.shape, generator=generator)

    case = dict(mean=torch.tensor([[0.0, 1.0], [2.0, 3.0]]), generator=torch.Generator().manual_seed(0))
    assert check_against_reference(lambda mean, generator: mean + torch.randn(mean.shape, generator=generator),
                                   gaussian, [case], draws=2000).passed
    wide = check_against_reference(lambda mean, generator: mean + 2 * torch.randn(mean.shape, generator=generator),
                                   gaussian, [case], draws=2000)
    assert wide.status == "failed" and "spread" in wide.message and "at position (0, 0)" in wide.message


# ---- messages a learner can act on -----------------------------------------------------------
def test_positions_are_given_as_row_and_column():
    result = check_against_reference(lambda: np.eye(3), lambda: np.ones((3, 3)), [()])
    assert "at position (0, 1): expected 1, got 0" in result.message


def test_a_plain_tuple_where_a_named_one_is_expected_fails_and_fields_are_named():
    from collections import namedtuple

    Batch = namedtuple("Batch", "observations actions")
    plain = check_against_reference(lambda: (np.ones(2), np.zeros(2)), lambda: Batch(np.ones(2), np.zeros(2)), [()])
    assert plain.status == "failed" and "expected a Batch, got tuple" in plain.message
    off = check_against_reference(lambda: Batch(np.ones(2), np.ones(2)), lambda: Batch(np.ones(2), np.zeros(2)), [()])
    assert "field 'actions'" in off.message


def test_dtypes_and_array_kinds_are_compared():
    float64 = check_against_reference(lambda: np.ones(3), lambda: np.ones(3, dtype=np.float32), [()])
    assert float64.status == "failed" and "float64" in float64.message and "float32" in float64.message
    numpy_for_torch = check_against_reference(lambda: np.ones(3, np.float32), lambda: torch.ones(3), [()])
    assert numpy_for_torch.status == "failed" and "expected a torch tensor" in numpy_for_torch.message


def test_missing_and_extra_keys_are_named():
    result = check_against_reference(lambda: {"loss": 1.0, "kl": 0.1}, lambda: {"loss": 1.0, "clip_fraction": 0.0}, [()])
    assert "missing keys ['clip_fraction']" in result.message and "extra keys ['kl']" in result.message


def test_a_generator_input_is_shown_by_its_seed():
    result = check_against_reference(lambda rng, g: 1.0, lambda rng, g: 2.0,
                                     [(np.random.default_rng(7), torch.Generator().manual_seed(5))])
    assert "np.random.default_rng(7)" in result.message and "torch.Generator(seed=5)" in result.message


# ---- after training: whose code ran ---------------------------------------------------------
def test_functions_used_says_whose_code_each_piece_was(capsys):
    from collections.abc import Callable
    from dataclasses import dataclass, field

    @rlcourse.exercise("9.7", reference=discounted_return)
    def done(rewards, gamma):
        return float(sum(r * gamma**t for t, r in enumerate(rewards)))

    @rlcourse.exercise("9.6", reference=discounted_return)
    def not_done(rewards, gamma):
        raise NotImplementedError

    @rlcourse.exercise("9.5", reference=discounted_return)
    def unused(rewards, gamma):
        return 0.0

    @dataclass
    class Functions:
        zeroth: Callable = discounted_return
        first: Callable = discounted_return
        second: Callable = discounted_return
        third: Callable = discounted_return
        fourth: Callable = discounted_return
        fifth: Callable = field(default=discounted_return)

    done([1.0], 0.5)
    done([1.0], 0.5)
    not_done([1.0], 0.5)
    capsys.readouterr()
    rows = rlcourse.report_functions_used(Functions(zeroth=unused, first=done, second=not_done, fourth=len))
    ran = {row["piece"]: row["ran"] for row in rows}
    assert ran["zeroth"].startswith("not called since its cell ran (these settings may not use it")
    assert ran["first"] == "your code (2 calls)"
    assert ran["second"] == "the reference: your exercise is not done yet (1 call)"
    assert ran["third"] == "the course's reference"
    assert "your own `len`" in ran["fourth"]
    assert rows[1]["exercise"] == "9.7 `done`"
    assert "| `first` | 9.7 `done` | your code (2 calls) |" in capsys.readouterr().out
    with pytest.raises(TypeError, match="PGFunctions"):
        rlcourse.report_functions_used([done])


def test_inputs_named_constants_are_not_differentiated():
    def target(rewards, next_q, terminated, gamma):
        return rewards + gamma * (1 - terminated) * next_q

    def target_where(rewards, next_q, terminated, gamma):  # the same function of rewards and next_q, not of the mask
        return torch.where(terminated > 0.5, rewards, rewards + gamma * next_q)

    case = dict(rewards=torch.tensor([1.0, 0.5]), next_q=torch.tensor([2.0, 3.0]), terminated=torch.tensor([0.0, 1.0]),
                gamma=0.9)
    assert "no gradient reaches `terminated`" in check_against_reference(target_where, target, [case]).message
    assert check_against_reference(target_where, target, [case], constants=("terminated",)).passed
    detached = check_against_reference(lambda rewards, next_q, terminated, gamma:
                                       target(rewards, next_q.detach(), terminated, gamma),
                                       target, [case], constants=("terminated",))
    assert detached.status == "failed" and "`next_q`" in detached.message


def _targets_reference(rewards, next_values, terminated, gamma=0.9):
    return rewards + gamma * (1 - terminated) * next_values


def _targets_planted(rewards, next_values, terminated, gamma=0.9):
    return rewards + gamma * next_values


FIX_CASES = [dict(rewards=np.array([1.0, 0.0, -1.0]), next_values=np.array([0.5, 2.0, 1.0]),
                  terminated=np.array([0.0, 1.0, 0.0]))]


@pytest.mark.parametrize("body,status", [
    (_targets_reference, "passed"),
    (_targets_planted, "not done"),
    (lambda rewards, next_values, terminated, gamma=0.9: rewards + gamma * terminated * next_values, "failed"),
])
def test_check_fix_tells_a_fix_from_the_shipped_bug_and_from_a_new_one(body, status, monkeypatch, capsys):
    from rlcourse.exercises import check_fix, exercise

    monkeypatch.delenv("RLCOURSE_STRICT_CHECKS", raising=False)
    learner = exercise("9.1", reference=_targets_reference)(body)
    result = check_fix(learner, FIX_CASES, planted=_targets_planted)
    assert result.status == status
    out = capsys.readouterr().out
    assert {"passed": "fixed", "not done": "not fixed yet", "failed": "not into what it should do"}[status] in out


def test_check_fix_raises_under_the_tests_where_check_does(monkeypatch):
    from rlcourse.exercises import ExerciseCheckError, check_fix, exercise

    planted = exercise("9.1", reference=_targets_reference)(_targets_planted)
    monkeypatch.setenv("RLCOURSE_STRICT_CHECKS", "failed")
    assert check_fix(planted, FIX_CASES, planted=_targets_planted).status == "not done"  # the learner's notebook runs
    monkeypatch.setenv("RLCOURSE_STRICT_CHECKS", "all")
    with pytest.raises(ExerciseCheckError, match="not fixed yet"):  # a solution that still has the bug fails
        check_fix(planted, FIX_CASES, planted=_targets_planted)


# ---- issue 41: what got through the checks -----------------------------------------------------
def _epsilon_greedy_one_coin(q_values, epsilon, generator=None):
    """Right for each row alone, wrong for the batch: one coin decides for every row."""
    batch, num_actions = q_values.shape
    explore = torch.rand(1, generator=generator) < epsilon
    random_actions = torch.randint(num_actions, (batch,), generator=generator)
    return torch.where(explore, random_actions, q_values.argmax(dim=-1))


def _epsilon_greedy_global_state(q_values, epsilon, generator=None):
    """Right distribution, but from the global random state: a seeded run would not repeat."""
    batch, num_actions = q_values.shape
    explore = torch.rand(batch) < epsilon
    return torch.where(explore, torch.randint(num_actions, (batch,)), q_values.argmax(dim=-1))


def _epsilon_greedy_cases():
    q_values = torch.tensor([[1.0, 0.0, -1.0], [0.0, 2.0, 1.0], [0.5, 0.4, 0.6], [3.0, 2.0, 1.0]])
    return [dict(q_values=q_values, epsilon=0.5, generator=torch.Generator().manual_seed(3))]


@pytest.mark.parametrize("wrong,reason", [
    (_epsilon_greedy_one_coin, "come together"),
    (_epsilon_greedy_global_state, "do not come from the generator it is given"),
])
def test_a_sampler_check_fails_one_coin_for_the_batch_and_an_ignored_generator(wrong, reason):
    from rlcourse.algos.dqn import epsilon_greedy_actions

    result = check_against_reference(wrong, epsilon_greedy_actions, _epsilon_greedy_cases(), draws=2000)
    assert result.status == "failed" and reason in result.message, result.message
    assert check_against_reference(epsilon_greedy_actions, epsilon_greedy_actions, _epsilon_greedy_cases(),
                                   draws=2000).passed


def test_the_generator_check_leaves_the_global_random_state_as_it_was():
    from rlcourse.algos.dqn import epsilon_greedy_actions

    torch.manual_seed(7)
    np.random.seed(7)
    expected = (torch.rand(3), np.random.rand(3))
    torch.manual_seed(7)
    np.random.seed(7)
    check_against_reference(epsilon_greedy_actions, epsilon_greedy_actions, _epsilon_greedy_cases(), draws=50)
    assert torch.equal(torch.rand(3), expected[0]) and np.array_equal(np.random.rand(3), expected[1])


def test_a_numpy_sampler_that_ignores_its_generator_fails():
    def reference(size, rng):
        return rng.integers(0, 10, size)

    def global_state(size, rng):
        return np.random.randint(0, 10, size)

    result = check_against_reference(global_state, reference, [(5, np.random.default_rng(0))], draws=500)
    assert result.status == "failed" and "generator it is given" in result.message


def test_an_update_that_returns_tensors_where_the_trainer_needs_numbers_fails():
    """Issue 41: such an update passed, and the trainer then crashed at its first history row."""
    def reference(weights):
        loss = (weights ** 2).sum()
        return {"loss": float(loss), "steps": 1}

    def returns_tensors(weights):
        loss = (weights ** 2).sum()
        return {"loss": loss, "steps": 1}

    result = check_against_reference(returns_tensors, reference, [dict(weights=torch.tensor([1.0, 2.0]))])
    assert result.status == "failed" and "return a plain number (.item())" in result.message, result.message


def test_a_state_message_says_what_was_returned_and_names_the_argument_without_reprs():
    # issue 45: lesson 02's update with the target from the online network got truncated reprs
    # ("QNetwork( (body)...", "<function epsilon_at at 0x7f...>") and no word on the returned loss
    import dataclasses

    @dataclasses.dataclass
    class Settings:
        gamma: float = 0.99
        steps: int = 3

    @dataclasses.dataclass
    class Functions:
        loss: object = torch.nn.functional.mse_loss

    def update(model, optimizer, inputs, settings=Settings(), functions=Functions(), schedule=_update):
        return _update(model, optimizer, inputs)

    def steps_twice(model, optimizer, inputs, settings=Settings(), functions=Functions(), schedule=_update):
        loss = _update(model, optimizer, inputs)
        optimizer.step()
        return loss

    case = dict(_model_and_optimizer(), settings=Settings(gamma=0.9), functions=Functions(), schedule=_update)
    result = check_against_reference(steps_twice, update, [case], calls=1)
    assert result.status == "failed"
    first = result.message.splitlines()[0]
    assert "after the call, it returns" in first
    assert "it returns what the reference returns, but `model` is not as the reference leaves it" in first, first
    inputs_line = result.message.splitlines()[1]
    assert "model=a Linear (" in inputs_line and "parameters)" in inputs_line
    assert "settings=Settings(gamma=0.9)" in inputs_line and "functions=Functions() (its defaults)" in inputs_line
    assert "schedule=function _update" in inputs_line
    assert " at 0x" not in result.message and "(weight)" not in result.message.lower()
    assert "`model parameter weight` afterwards" in result.message  # then where, exactly


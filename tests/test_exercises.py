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

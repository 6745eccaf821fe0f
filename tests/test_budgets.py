import numpy as np
import pytest

import rlcourse
from rlcourse.budgets import is_quick


@pytest.mark.parametrize("value,quick", [("1", True), ("true", True), ("YES", True), ("0", False), ("", False), ("off", False)])
def test_budget_follows_the_quick_variable(monkeypatch, value, quick):
    monkeypatch.setenv("RLCOURSE_QUICK", value)
    assert is_quick() is quick
    assert rlcourse.budget(quick=10, full=1000) == (10 if quick else 1000)


def test_budget_is_full_when_the_variable_is_unset(monkeypatch):
    monkeypatch.delenv("RLCOURSE_QUICK", raising=False)
    assert rlcourse.budget(quick="q", full="f") == "f"


def test_unknown_quick_value_is_a_clear_error(monkeypatch):
    monkeypatch.setenv("RLCOURSE_QUICK", "maybe")
    with pytest.raises(ValueError, match="RLCOURSE_QUICK='maybe' is not understood"):
        rlcourse.budget(quick=1, full=2)


def test_training_seed_reads_the_benchmark_variable(monkeypatch):
    monkeypatch.delenv("RLCOURSE_SEED", raising=False)
    assert rlcourse.training_seed(default=7) == 7
    monkeypatch.setenv("RLCOURSE_SEED", "3")
    assert rlcourse.training_seed(default=7) == 3
    monkeypatch.setenv("RLCOURSE_SEED", "three")
    with pytest.raises(ValueError, match="not a non-negative integer"):
        rlcourse.training_seed()


def test_seed_everything_makes_numpy_torch_and_random_repeat():
    import random

    import torch

    def draw():
        return random.random(), np.random.rand(), torch.rand(1).item(), rlcourse.seed_everything(5).random()

    rlcourse.seed_everything(5)
    first = draw()
    rlcourse.seed_everything(5)
    assert draw() == first
    rlcourse.seed_everything(6)
    assert draw() != first


def test_seed_everything_rejects_a_negative_seed():
    with pytest.raises(ValueError, match="non-negative"):
        rlcourse.seed_everything(-1)

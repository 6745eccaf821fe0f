"""Quick mode, training seeds and seeding, and a trainer's budget of env steps and seconds.

The tests run every notebook in *quick mode*: budgets shrink so a lesson runs in a couple of
minutes, but every cell still runs (videos, recordings and checks included). Quick mode is
read from one environment variable, ``RLCOURSE_QUICK``; the benchmark passes the training
seed the same way, in ``RLCOURSE_SEED``.
"""

from __future__ import annotations

import os
import random
import time
from typing import TypeVar

import numpy as np

QUICK_VARIABLE = "RLCOURSE_QUICK"
SEED_VARIABLE = "RLCOURSE_SEED"

_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"", "0", "false", "no", "off"}

T = TypeVar("T")


def is_quick() -> bool:
    """True when ``RLCOURSE_QUICK`` asks for quick mode (1/true/yes/on); False when unset or 0/false/no/off."""
    value = os.environ.get(QUICK_VARIABLE, "").strip().lower()
    if value in _TRUE:
        return True
    if value in _FALSE:
        return False
    raise ValueError(
        f"{QUICK_VARIABLE}={os.environ[QUICK_VARIABLE]!r} is not understood: "
        f"set it to 1 for quick mode or 0 (or leave it unset) for the full budgets."
    )


def budget(*, quick: T, full: T) -> T:
    """The full budget normally, the quick one in quick mode.

    Example: ``TRAIN_STEPS = rlcourse.budget(quick=5_000, full=500_000)``.

    The first call also checks the results folder (``RLCOURSE_RESULTS_DIR``), so that a lesson
    whose record could not be written stops in its parameters cell, not after its training.
    """
    quick_mode = is_quick()
    _check_results_dir_once()
    return quick if quick_mode else full


_checked_results_dirs: set[str | None] = set()


def _check_results_dir_once() -> None:
    from rlcourse.results import RESULTS_VARIABLE, results_dir  # results imports this module

    value = os.environ.get(RESULTS_VARIABLE)
    if value not in _checked_results_dirs:
        results_dir()  # raises ResultsError naming the variable and the fix
        _checked_results_dirs.add(value)


def training_seed(default: int = 0) -> int:
    """The training seed: ``RLCOURSE_SEED`` when the benchmark sets it, else ``default``."""
    value = os.environ.get(SEED_VARIABLE, "").strip()
    if not value:
        return default
    try:
        seed = int(value)
    except ValueError:
        seed = -1
    if seed < 0:
        raise ValueError(f"{SEED_VARIABLE}={value!r} is not a non-negative integer seed: set it to 0, 1, 2, ... "
                         "or unset it.")
    return seed


def seed_everything(seed: int) -> np.random.Generator:
    """Seed Python's ``random``, NumPy's global generator and torch (if installed).

    Returns:
        A fresh ``np.random.Generator`` seeded with ``seed``, for code that takes a generator.
    """
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    seed = int(seed)
    random.seed(seed)
    np.random.seed(seed)
    try:
        import torch
    except ImportError:
        pass
    else:
        torch.manual_seed(seed)
    return np.random.default_rng(seed)


class TrainingBudget:
    """A trainer's budget: ``max_env_steps``, ``max_seconds``, or both (whichever binds first).

    Every trainer takes these two arguments and keeps one of these::

        budget = TrainingBudget(max_env_steps, max_seconds)   # the clock starts here
        while not budget.exhausted(env_steps):
            ...
            learning_rate = base_rate * (1 - budget.spent(env_steps))

    Raises:
        ValueError: neither budget is given, or one is not a positive number.
    """

    def __init__(self, max_env_steps: int | None = None, max_seconds: float | None = None):
        if max_env_steps is None and max_seconds is None:
            raise ValueError("give a budget: max_env_steps, max_seconds, or both (training stops at whichever binds first)")
        for name, value in (("max_env_steps", max_env_steps), ("max_seconds", max_seconds)):
            if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating))
                                      or not value > 0 or not np.isfinite(value)):
                raise ValueError(f"{name} must be a positive number (or None for no limit), got {value!r}")
        self.max_env_steps = None if max_env_steps is None else int(max_env_steps)
        self.max_seconds = None if max_seconds is None else float(max_seconds)
        self._clock = time.perf_counter
        self.start = self._clock()

    def start_clock(self) -> None:
        """Start the clock again now: for a trainer whose set-up (a worker process) should not count."""
        self.start = self._clock()

    @property
    def elapsed(self) -> float:
        """Seconds since the budget was made."""
        return self._clock() - self.start

    def fractions(self, env_steps: int) -> tuple[float, float]:
        """(fraction of the env steps spent, fraction of the seconds spent); 0 for a budget not given."""
        steps = env_steps / self.max_env_steps if self.max_env_steps else 0.0
        seconds = self.elapsed / self.max_seconds if self.max_seconds else 0.0
        return steps, seconds

    def spent(self, env_steps: int) -> float:
        """The fraction of the budget spent, of whichever budget is nearer its end (for schedules)."""
        return max(self.fractions(env_steps))

    def exhausted(self, env_steps: int) -> bool:
        """True once either budget is used up."""
        return self.spent(env_steps) >= 1.0

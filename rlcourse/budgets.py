"""Quick mode, training seeds and seeding.

The tests run every notebook in *quick mode*: budgets shrink so a lesson runs in a couple of
minutes, but every cell still runs (videos, recordings and checks included). Quick mode is
read from one environment variable, ``RLCOURSE_QUICK``; the benchmark passes the training
seed the same way, in ``RLCOURSE_SEED``.
"""

from __future__ import annotations

import os
import random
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

"""Result records: what a lesson measured, as JSON, for the benchmark table.

A lesson ends with ``rlcourse.record_result("01", score=..., env_steps=..., wall_time_s=...)``.
The record goes to ``RLCOURSE_RESULTS_DIR`` when set (the benchmark sets it to ``results/``)
and otherwise to ``runs/results/``, so a learner's or a test's run never overwrites the
committed benchmark numbers.
"""

from __future__ import annotations

import json
import os
import platform
import time
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path

from rlcourse.budgets import is_quick, training_seed
from rlcourse.checkpoints import atomic_write_bytes
from rlcourse.paths import runs_dir

RESULTS_VARIABLE = "RLCOURSE_RESULTS_DIR"
PACKAGES = ("rlcourse", "numpy", "torch", "mujoco", "gymnasium", "rerun-sdk", "ale-py")


def results_dir() -> Path:
    value = os.environ.get(RESULTS_VARIABLE)
    path = Path(value) if value else runs_dir("results")
    path.mkdir(parents=True, exist_ok=True)
    return path


def record_result(lesson: str, *, env_steps: int, wall_time_s: float, seed: int | None = None,
                  **metrics: float) -> Path:
    """Write ``<results dir>/<lesson>_seed<seed>.json`` and return its path.

    Args:
        lesson: the lesson number as text, e.g. ``"01"``.
        env_steps: environment steps the training used.
        wall_time_s: seconds of wall time the training took.
        seed: the training seed (default: :func:`rlcourse.training_seed`).
        metrics: the headline numbers (``score=...``, ``success_rate=...``); JSON numbers or text.
    """
    if not lesson.isdigit():
        raise ValueError(f"lesson must be the lesson number as text, like '01', got {lesson!r}")
    seed = training_seed() if seed is None else seed
    record = {
        "lesson": lesson,
        "seed": seed,
        "quick_mode": is_quick(),
        "env_steps": int(env_steps),
        "wall_time_s": round(float(wall_time_s), 2),
        "metrics": {name: _json_value(name, value) for name, value in metrics.items()},
        "versions": _versions(),
        "machine": _machine(),
        "finished_at": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
    path = results_dir() / f"{lesson}_seed{seed}.json"
    atomic_write_bytes(path, (json.dumps(record, indent=2) + "\n").encode())
    return path


def read_results(directory: Path | None = None) -> list[dict]:
    """All result records in ``directory`` (default: the results dir), sorted by lesson and seed."""
    directory = results_dir() if directory is None else Path(directory)
    records = [json.loads(p.read_text()) for p in sorted(directory.glob("*_seed*.json"))]
    return sorted(records, key=lambda r: (r["lesson"], r["seed"]))


class Stopwatch:
    """Wall time since construction, for ``wall_time_s``: ``watch = Stopwatch(); ...; watch.seconds``."""

    def __init__(self) -> None:
        self._start = time.perf_counter()

    @property
    def seconds(self) -> float:
        return time.perf_counter() - self._start


def _json_value(name: str, value):
    if hasattr(value, "item"):  # numpy or torch scalar
        value = value.item()
    if not isinstance(value, (int, float, str, bool)):
        raise TypeError(f"metric {name!r} must be a number or text, got {type(value).__name__}")
    return value


def _versions() -> dict[str, str]:
    versions = {"python": platform.python_version()}
    for package in PACKAGES:
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            pass
    return versions


def _machine() -> dict[str, object]:
    return {"platform": platform.platform(), "processor": platform.machine(), "cpus": os.cpu_count()}

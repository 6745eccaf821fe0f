"""Result records: what a lesson measured, as JSON, for the benchmark table.

A lesson ends with ``rlcourse.record_result("01", score=..., env_steps=..., wall_time_s=...)``.
The record goes to ``RLCOURSE_RESULTS_DIR`` when set (the benchmark sets it to ``results/``)
and otherwise to ``runs/results/``, so a learner's or a test's run never overwrites the
committed benchmark numbers. A quick-mode record is named ``NN_seed<S>_quick.json``, so it never
replaces a full-budget one, and it never goes into the repository's ``results/`` at all.
"""

from __future__ import annotations

import json
import math
import numbers
import os
import platform
import re
import tempfile
import time
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path

from rlcourse.budgets import is_quick, training_seed
from rlcourse.checkpoints import atomic_write_bytes
from rlcourse.paths import REPO_ROOT, runs_dir

RESULTS_VARIABLE = "RLCOURSE_RESULTS_DIR"
PACKAGES = ("rlcourse", "numpy", "torch", "mujoco", "gymnasium", "rerun-sdk", "ale-py")


# The benchmark's own records, committed with the course: only full-budget runs go here.
BENCHMARK_RESULTS = REPO_ROOT / "results"
RECORD_FIELDS = ("lesson", "seed", "env_steps", "wall_time_s", "metrics")


class ResultsError(RuntimeError):
    """The results folder cannot be used, or a record in it cannot be read."""


def results_dir() -> Path:
    """The folder records go to (``RLCOURSE_RESULTS_DIR``, else ``runs/results/``), created and checked writable.

    Raises:
        ResultsError: the variable names a file, or a folder that cannot be made or written to.
    """
    value = os.environ.get(RESULTS_VARIABLE)
    path = Path(value) if value else runs_dir("results")
    where = f"{RESULTS_VARIABLE}={value!r}" if value else f"the results folder {path}"
    fix = f"point {RESULTS_VARIABLE} to a folder you can write to, or unset it (records then go to runs/results/)"
    if path.exists() and not path.is_dir():
        raise ResultsError(f"{where} is a file, not a folder: {fix}.")
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as error:
        raise ResultsError(f"{where} cannot be written to ({type(error).__name__}: {error.strerror or error}): "
                           f"{fix}.") from None
    return path


LESSON_NAME = re.compile(r"[0-9]{2}(-[a-z0-9]+)?")
"""What a record's ``lesson`` may be: ``"01"``, or ``"02-ale"`` for a benchmark entry of lesson 02's own."""


def _not_finite_note(names: list[str], values: dict) -> str:
    """The record's note on metrics with no finite value, in words: what happened, and that the record keeps them empty."""
    parts = []
    for name in names:
        if math.isnan(values[name]):
            parts.append(f"{name} is not a number (nothing was measured: the run crashed or diverged)")
        else:
            parts.append(f"{name}={values[name]} (infinite: the run crashed before it could be measured)")
    these = "it" if len(names) == 1 else "them"
    return f"{'; '.join(parts)}. The record keeps {these} as an empty value (null) instead of a number."


def record_result(lesson: str, *, env_steps: int, wall_time_s: float, seed: int | None = None,
                  target: str | None = None, time_to_target_s: float | None = None,
                  env_steps_to_target: int | None = None, **metrics: float) -> Path:
    """Write ``<results dir>/<lesson>_seed<seed>.json`` and return its path.

    In quick mode the file is ``<lesson>_seed<seed>_quick.json`` instead, and when the results
    folder is the repository's ``results/`` (the benchmark's) it goes to ``runs/results/``: a
    quick run never replaces a full-budget record. A metric that is NaN or infinite (a crashed
    flight's position error, say) is recorded as null, with a printed note.

    Args:
        lesson: the lesson number as text, e.g. ``"01"``; or a benchmark entry of a lesson's own, the number, a hyphen
            and a lowercase name (``"02-ale"``: lesson 02's hour of real Atari Pong).
        env_steps: environment steps the training used.
        wall_time_s: seconds of wall time the training took.
        seed: the training seed (default: :func:`rlcourse.training_seed`), a non-negative integer.
        target, time_to_target_s, env_steps_to_target: the lesson's target in words, and the training
            time and env steps of the first evaluation that met it (both None if none did); pass
            ``**rlcourse.time_to_target(...).record_fields()``.
        metrics: the headline numbers (``score=...``, ``success_rate=...``); JSON numbers or text.
    """
    if not isinstance(lesson, str) or not LESSON_NAME.fullmatch(lesson):
        raise ValueError(f"lesson must be the lesson number as text, like '01' (or an entry of a lesson's own, "
                         f"like '02-ale'), got {lesson!r}")
    seed = training_seed() if seed is None else seed
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, like 0, got {seed!r}")
    seed = int(seed)
    values = {name: _json_value(name, value) for name, value in metrics.items()}
    not_finite = [name for name, value in values.items() if isinstance(value, float) and not math.isfinite(value)]
    if not_finite:
        print(f"Note: {_not_finite_note(not_finite, values)}", flush=True)
        values.update({name: None for name in not_finite})
    if (time_to_target_s is None) != (env_steps_to_target is None):
        raise ValueError("give both time_to_target_s and env_steps_to_target (the first evaluation that met the "
                         "target), or neither (none did)")
    if time_to_target_s is not None and target is None:
        raise ValueError("a time to target needs the target it was measured against (target='eval_return >= 0')")
    quick = is_quick()
    record = {
        "lesson": lesson,
        "seed": seed,
        "quick_mode": quick,
        "env_steps": int(env_steps),
        "wall_time_s": round(float(wall_time_s), 2),
        "metrics": values,
        **({"target": str(target)} if target is not None else {}),
        **({"time_to_target_s": round(float(time_to_target_s), 2), "env_steps_to_target": int(env_steps_to_target)}
           if time_to_target_s is not None else {}),
        "versions": _versions(),
        "machine": _machine(),
        "finished_at": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
    directory = results_dir()
    if quick and directory.resolve() == BENCHMARK_RESULTS.resolve():
        directory = runs_dir("results")
        print(f"Note: quick mode, so this record goes to {directory}, not to results/ (the benchmark's "
              "full-budget records).", flush=True)
    path = directory / f"{lesson}_seed{seed}{'_quick' if quick else ''}.json"
    atomic_write_bytes(path, (json.dumps(record, indent=2, allow_nan=False) + "\n").encode())
    kind = "quick-mode record (never a benchmark number)" if quick else "record"
    print(f"This run's numbers are saved as a {kind} in {path}", flush=True)
    return path


def read_results(directory: Path | None = None) -> list[dict]:
    """All result records in ``directory`` (default: the results dir), sorted by lesson and seed.

    Raises:
        ResultsError: a record that is not JSON or lacks a field, naming the file.
    """
    directory = results_dir() if directory is None else Path(directory)
    records = []
    for path in sorted(directory.glob("*_seed*.json")):
        try:
            record = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
            raise ResultsError(f"{path} is not a readable result record ({type(error).__name__}: {error}): "
                               "run that lesson and seed again, or delete the file.") from None
        missing = [name for name in RECORD_FIELDS if not isinstance(record, dict) or name not in record]
        if missing:
            raise ResultsError(f"{path} is not a result record: it has no {', '.join(missing)}. "
                               "Run that lesson and seed again, or delete the file.")
        wrong = _wrong_fields(record)
        if wrong:
            raise ResultsError(f"{path} is not a result record as record_result writes it: {'; '.join(wrong)}. "
                               "Run that lesson and seed again, or delete the file.")
        records.append(record)
    return sorted(records, key=lambda r: (r["lesson"], r["seed"], bool(r.get("quick_mode"))))


def _wrong_fields(record: dict) -> list[str]:
    """What in a record's :data:`RECORD_FIELDS` is not of the kind :func:`record_result` writes, in words."""
    def integer(value) -> bool:
        return isinstance(value, int) and not isinstance(value, bool) and value >= 0

    wrong = []
    if not isinstance(record["lesson"], str) or not LESSON_NAME.fullmatch(record["lesson"]):
        wrong.append(f"lesson is {record['lesson']!r}, not a lesson number as text like '01'")
    for name in ("seed", "env_steps"):
        if not integer(record[name]):
            wrong.append(f"{name} is {record[name]!r}, not a non-negative integer")
    if isinstance(record["wall_time_s"], bool) or not isinstance(record["wall_time_s"], (int, float)):
        wrong.append(f"wall_time_s is {record['wall_time_s']!r}, not a number of seconds")
    metrics = record["metrics"]
    if not isinstance(metrics, dict):
        wrong.append(f"metrics is a {type(metrics).__name__}, not an object of name -> number or text")
    else:
        odd = [name for name, value in metrics.items() if not isinstance(value, (int, float, str, type(None)))]
        if odd:
            wrong.append(f"metrics {', '.join(odd)} {'is' if len(odd) == 1 else 'are'} not a number, text or null")
    return wrong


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
    machine: dict[str, object] = {"platform": platform.platform(), "processor": platform.machine(),
                                  "cpus": os.cpu_count()}
    if hasattr(os, "getloadavg"):  # what else ran: a wall time measured beside other jobs is not a quiet machine's
        machine["load_average_1_5_15_min"] = [round(load, 2) for load in os.getloadavg()]
    return machine

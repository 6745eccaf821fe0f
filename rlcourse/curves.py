"""Training curves kept with the benchmark, so that a lesson in quick mode shows a full run's curves.

A lesson's find-the-bug section compares a healthy run with a run that has a planted bug. In quick mode
both runs are a few updates long, too short to tell anything, so the lesson shows the curves of a full-budget
run instead, which the benchmark stored beside its records::

    runs = {"healthy": healthy_history, "with the bug": buggy_history}
    rlcourse.record_curves("01", "find_the_bug", runs, fields=["env_steps", "entropy", "mean_return"])
    rlcourse.show_curves("01", "find_the_bug", SIGNALS, this_run=runs)

:func:`record_curves` writes ``<results dir>/<lesson>_curves_<name>.json`` at full budget only (the benchmark's
results dir is ``results/``; a learner's is ``runs/results/``), atomically. :func:`show_curves` plots this run's
curves at full budget, and the benchmark's stored ones in quick mode (saying so), and says how to make them where
none are stored.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

from rlcourse.budgets import is_quick
from rlcourse.checkpoints import atomic_write_bytes
from rlcourse.paths import REPO_ROOT

STORED = REPO_ROOT / "results"
"""where the benchmark's stored curves are read from"""


class CurvesError(ValueError):
    """Curves that cannot be stored or read: what was wrong and what to do."""


def curves_path(lesson: str, name: str, directory: Path | None = None) -> Path:
    """``<directory>/<lesson>_curves_<name>.json`` (default directory: the benchmark's ``results/``)."""
    if not name.replace("_", "").isalnum():
        raise CurvesError(f"a curves name is letters, digits and underscores (like 'find_the_bug'), got {name!r}")
    return (STORED if directory is None else Path(directory)) / f"{lesson}_curves_{name}.json"


def _as_lists(runs: Mapping[str, object], fields: Sequence[str]) -> dict[str, dict[str, list[float | None]]]:
    """{run label: history (attributes or a dict of lists)} -> {label: {field: list of floats (None: not finite)}}."""
    out = {}
    for label, history in runs.items():
        columns = {}
        for field in fields:
            values = history.get(field) if isinstance(history, Mapping) else getattr(history, field, None)
            if values is None:
                raise CurvesError(f"run {label!r} has no {field!r}: pass fields its history has")
            columns[field] = [float(v) if math.isfinite(float(v)) else None for v in values]
        lengths = {len(column) for column in columns.values()}
        if len(lengths) > 1:
            raise CurvesError(f"run {label!r}: its fields have different lengths ({sorted(lengths)}): pass fields of "
                              "one history row each")
        out[str(label)] = columns
    return out


def record_curves(lesson: str, name: str, runs: Mapping[str, object], fields: Sequence[str]) -> Path | None:
    """Store ``runs``' ``fields`` as ``<results dir>/<lesson>_curves_<name>.json`` at full budget; in quick mode store
    nothing (a quick run's curves are too short to show a learner) and return None.

    Args:
        lesson: the lesson number as text, e.g. ``"01"``.
        name: what the curves are, e.g. ``"find_the_bug"``.
        runs: {label: a trainer's history, or a dict of lists}.
        fields: the history's lists to keep (the x axis among them, e.g. ``"env_steps"``).
    """
    from rlcourse.results import results_dir  # results imports budgets, which this module needs first

    if is_quick():
        return None
    data = {"lesson": lesson, "name": name, "runs": _as_lists(runs, fields)}
    path = curves_path(lesson, name, results_dir())
    atomic_write_bytes(path, (json.dumps(data) + "\n").encode())
    return path


def stored_curves(lesson: str, name: str, directory: Path | None = None) -> dict[str, dict[str, list]] | None:
    """The benchmark's stored runs ``{label: {field: list}}`` for ``lesson`` and ``name``, or None where none are.

    Raises:
        CurvesError: the file is there but is not such a record (naming the file and the command that remakes it).
    """
    path = curves_path(lesson, name, directory)
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
        runs = data["runs"]
        if not isinstance(runs, dict) or not all(isinstance(run, dict) for run in runs.values()):
            raise TypeError("'runs' is not a mapping of runs")
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError) as error:
        raise CurvesError(f"{path} is not a stored-curves record ({type(error).__name__}: {error}): make it again with "
                          f"python -m rlcourse.bench {lesson} (a full run), or delete it.") from None
    return {label: {field: [math.nan if v is None else v for v in values] for field, values in run.items()}
            for label, run in runs.items()}


def show_curves(lesson: str, name: str, signals: Sequence, this_run: Mapping[str, object] | None = None, *,
                directory: Path | None = None, **plot_options):
    """Plot this run's curves at full budget, or in quick mode the benchmark's stored ones; return the Figure or None.

    Args:
        lesson, name: which stored curves (:func:`record_curves`).
        signals: the :class:`rlcourse.plotting.Signal` list to draw.
        this_run: {label: history} of this notebook's runs; drawn at full budget (and in quick mode when nothing
            is stored).
        directory: where the stored curves are (default: the benchmark's ``results/``).
        plot_options: passed to :func:`rlcourse.plotting.plot_training_signals`.
    """
    from rlcourse.plotting import plot_training_signals

    stored = stored_curves(lesson, name, directory)
    if this_run is not None and (not is_quick() or stored is None):
        if is_quick():
            print(f"No stored full run for these curves ({curves_path(lesson, name, directory).name}); these are this "
                  f"quick run's, too short to read. python -m rlcourse.bench {lesson} stores a full run's.")
        return plot_training_signals(this_run, signals, **plot_options)
    if stored is None:
        print(f"No curves to show: none stored ({curves_path(lesson, name, directory).name}) and no run given.")
        return None
    print(f"Quick mode: these are the curves of a full-budget run, stored with the benchmark "
          f"(results/{curves_path(lesson, name).name}); a full run of this lesson draws its own.")
    plot_options.setdefault("suptitle", "a full run, stored with the benchmark")
    return plot_training_signals(stored, signals, **plot_options)

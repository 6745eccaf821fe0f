"""The benchmark: run solution notebooks at full budget, once per training seed, and tabulate.

Usage::

    python -m rlcourse.bench                      # every lesson, seeds 100 101 102 (FRESH_SEEDS; lesson 01: 105-107)
    python -m rlcourse.bench 00 01 --seeds 100    # chosen lessons and seeds
    python -m rlcourse.bench 01 --seeds 100 101 --jobs 2  # two runs at once, one core each
    python -m rlcourse.bench 02-ale               # lesson 02's hour of real Atari Pong, an entry of its own
    python -m rlcourse.bench 01-ale --seeds 100   # the same hour for lesson 01's REINFORCE (the comparison)
    python -m rlcourse.bench 04 --quick           # quick mode, to try the set-up: seed 100 only
    python -m rlcourse.bench --table-only --readme # re-print the table from results/, update README
    python -m rlcourse.bench 01 03 --ray          # as Ray tasks on a Ray instance started here
    python -m rlcourse.bench --ray ray://head:10001  # ... or on an existing cluster (or RAY_ADDRESS)

The default seeds are ones no lesson's settings were tuned on (:data:`FRESH_SEEDS`, or a lesson's own in
:data:`OWN_FRESH_SEEDS` where a setting of it was chosen on some of those); tuning and research use
:data:`TUNING_SEEDS`, so a benchmark record says how a lesson does on a seed it has not seen.

Each run executes ``solutions/NN_*.ipynb`` headless with ``RLCOURSE_QUICK=0``,
``RLCOURSE_SEED=<seed>`` and ``RLCOURSE_RESULTS_DIR=results/``; the lesson's own
``rlcourse.record_result`` call writes ``results/NN_seed<seed>.json``, and the executed notebook
is kept as ``runs/bench/NN_name_seed<seed>.ipynb``. An entry that does not fit its lesson's budget (real Atari
Pong's hour, ``02-ale``) runs a script instead (:data:`SCRIPT_ENTRIES`), which writes ``results/02-ale_seed<seed>.json``
itself; its output goes to ``runs/bench/02-ale_seed<seed>.log``. The table gives the median of each metric over
seeds with its range, and ``results/NN.json`` holds the same summary per lesson (median, min,
max and the value of each seed, for every metric).

With ``--ray``, each lesson x seed is one Ray task that asks for ``--cpus-per-run`` CPUs (2 by
default: the lessons are timed on a 2-core laptop) and executes the notebook on whichever node
Ray picks, in that node's own checkout of the course (every node needs the course installed as
the README says, at the same commit). The task sends the record and the executed notebook back,
and they land in this machine's results/ and runs/bench/ exactly as a local run's do.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from rlcourse.checkpoints import atomic_write_bytes
from rlcourse.paths import REPO_ROOT, runs_dir
from rlcourse.results import RESULTS_VARIABLE, ResultsError, read_results

FRESH_SEEDS = (100, 101, 102)
"""the benchmark's default seeds, the README's: no lesson's settings were tuned on them"""
TUNING_SEEDS = (0, 1, 2, 3, 4)
"""the seeds settings were chosen on (0-2 every lesson's, 3-4 lesson 04's research): kept apart from FRESH_SEEDS"""
OWN_FRESH_SEEDS: dict[str, tuple[int, ...]] = {"01": (105, 106, 107)}
"""default seeds of a lesson's own, where one of its settings was chosen on some of FRESH_SEEDS: lesson 01's entropy
bonus on seeds 100, 101, 103 and 104 (CONTRIBUTING.md)"""
README_BEGIN = "<!-- results table: written by python -m rlcourse.bench --readme -->"
README_END = "<!-- end of results table -->"


@dataclass(frozen=True)
class ScriptEntry:
    """A benchmark entry that runs a script rather than a lesson's notebook; the script writes the record."""

    script: str
    """path from the repository root"""
    arguments: tuple[str, ...]
    """its arguments at full budget (``--seed``, ``--out`` and ``--threads`` are added per run)"""
    quick_arguments: tuple[str, ...]
    """added in quick mode: a budget small enough to try the set-up"""


SCRIPT_ENTRIES: dict[str, ScriptEntry] = {
    # lesson 01's REINFORCE (the improved agent, value baseline) for the same hour: the other agent measured there;
    # without the entropy bonus, as its record was measured (PixelPong's default, 0.01, is not measured there)
    "01-ale": ScriptEntry("scripts/train_pong.py",
                          ("--config", "improved", "--set", "game='ale_pong'", "--set", "num_workers=2",
                           "--set", "entropy_coef=0.0", "--minutes", "60", "--eval-games", "10", "--record", "01-ale"),
                          ("--minutes", "0.05", "--eval-games", "1")),
    # lesson 02's last section at full length: DQN on ALE/Pong-v5 for 60 minutes, then 10 greedy evaluation games; with
    # the full-resolution inputs, as its records were measured (PixelPong's default, (2, 4, 8), is not measured there)
    "02-ale": ScriptEntry("scripts/train_pong.py",
                          ("--config", "dqn", "--set", "game='ale_pong'", "--set", "num_workers=2",
                           "--set", "block_sizes=(1, 2, 4, 8)", "--minutes", "60",
                           "--eval-games", "10", "--record", "02-ale"),
                          ("--minutes", "0.05", "--eval-games", "1")),
}


def lesson_notebooks(lessons: list[str] | None = None) -> list[Path]:
    """solutions/NN_*.ipynb for the given lesson numbers (all when None)."""
    found = sorted((REPO_ROOT / "solutions").glob("[0-9][0-9]_*.ipynb"))
    if not lessons:
        return found
    chosen = []
    for lesson in lessons:
        matches = [p for p in found if p.name.startswith(f"{lesson}_")]
        if not matches:
            known = ", ".join([p.name[:2] for p in found] + list(SCRIPT_ENTRIES))
            raise SystemExit(f"No lesson {lesson!r} in solutions/ (lessons: {known}).")
        chosen += matches
    return chosen


def benchmark_entries(lessons: list[str] | None = None) -> list[Path | str]:
    """What the benchmark runs for the given names: the named lessons' notebooks, then the :data:`SCRIPT_ENTRIES`
    named; when None, all of both in the lessons' order (``02-ale`` after lesson 02's notebook)."""
    if not lessons:
        return sorted([*lesson_notebooks(), *SCRIPT_ENTRIES], key=lambda entry: (_entry_name(entry)[:2], isinstance(entry, str)))
    notebooks = [lesson for lesson in lessons if lesson not in SCRIPT_ENTRIES]
    return [*(lesson_notebooks(notebooks) if notebooks else []), *(lesson for lesson in lessons if lesson in SCRIPT_ENTRIES)]


def _entry_name(entry: Path | str) -> str:
    return entry.name if isinstance(entry, Path) else entry


def run_script_entry(name: str, seed: int, results_dir: Path, threads: int | None = None, quick: bool = False) -> float:
    """Run :data:`SCRIPT_ENTRIES` ``[name]`` for one seed; return its wall time in seconds.

    The script gets ``RLCOURSE_QUICK``, ``RLCOURSE_SEED`` and ``RLCOURSE_RESULTS_DIR`` as a notebook's kernel does,
    writes its record there itself, and its output goes to ``runs/bench/<name>_seed<seed>.log``. It runs to its own
    budget (no timeout). ``threads`` (default 1) is its torch threads.
    """
    import subprocess

    entry = SCRIPT_ENTRIES[name]
    folder = runs_dir("bench")
    log = folder / f"{name}_seed{seed}.log"
    command = [sys.executable, str(REPO_ROOT / entry.script), *entry.arguments, *(entry.quick_arguments if quick else ()),
               "--seed", str(seed), "--threads", str(threads or 1), "--out", str(folder / f"{name}_seed{seed}"),
               "--overwrite"]  # the benchmark's own scratch copy of the run, replaced as the executed notebooks are
    env = dict(os.environ, RLCOURSE_QUICK="1" if quick else "0", RLCOURSE_SEED=str(seed),
               **{RESULTS_VARIABLE: str(results_dir)})
    start = time.perf_counter()
    with open(log, "w") as output:
        finished = subprocess.run(command, env=env, cwd=REPO_ROOT, stdout=output, stderr=subprocess.STDOUT)
    if finished.returncode != 0:
        tail = log.read_text(errors="replace")[-2000:]
        raise RuntimeError(f"{entry.script} ({name}, seed {seed}) exited with status {finished.returncode}; "
                           f"its output is in {log}. Its end:\n{tail}")
    return time.perf_counter() - start


def run_notebook(path: Path, seed: int, results_dir: Path, timeout_s: int, threads: int | None = None,
                 quick: bool = False, executed_dir: Path | None = None) -> float:
    """Execute one solution notebook at full budget (or in quick mode); return its wall time in seconds.

    The kernel gets ``RLCOURSE_QUICK``, ``RLCOURSE_SEED`` and ``RLCOURSE_RESULTS_DIR`` in its
    own environment (so several can run at once); ``threads`` caps torch's and OpenMP's threads.
    The executed copy goes to ``executed_dir`` (default ``runs/bench/``) as ``<name>_seed<seed>.ipynb``.
    """
    import nbclient
    import nbformat

    notebook = nbformat.read(path, as_version=4)
    env = dict(os.environ, RLCOURSE_QUICK="1" if quick else "0", RLCOURSE_SEED=str(seed),
               **{RESULTS_VARIABLE: str(results_dir)})
    if threads is not None:
        env.update(OMP_NUM_THREADS=str(threads), MKL_NUM_THREADS=str(threads))
    start = time.perf_counter()
    try:
        nbclient.NotebookClient(notebook, timeout=timeout_s, kernel_name="python3",
                                resources={"metadata": {"path": str(path.parent)}}).execute(env=env)
    finally:  # the executed copy, outputs and all, to look at (git-ignored)
        nbformat.write(notebook, (executed_dir or runs_dir("bench")) / f"{path.stem}_seed{seed}.ipynb")
    return time.perf_counter() - start


# ---- on Ray: one task per lesson x seed, the files come back here -----------------------------
def run_notebook_as_task(name: str, seed: int, timeout_s: int, threads: int, quick: bool) -> dict:
    """What a Ray task runs: ``solutions/<name>`` of this node's checkout, into a scratch folder.

    Returns ``{"records": {file name: bytes}, "notebook": bytes or None, "error": text or None,
    "seconds", "node"}``: everything the caller needs to file the run as a local one would.
    """
    path = REPO_ROOT / "solutions" / name
    with tempfile.TemporaryDirectory(prefix="rlcourse-bench-") as scratch:
        scratch = Path(scratch)
        (scratch / "executed").mkdir()
        error, seconds = None, float("nan")
        try:
            seconds = run_notebook(path, seed, scratch, timeout_s, threads, quick=quick, executed_dir=scratch / "executed")
        except Exception as failure:  # the notebook's error travels back as text, with what the run wrote
            error = f"{type(failure).__name__}: {str(failure)[-3000:]}"
        executed = scratch / "executed" / f"{path.stem}_seed{seed}.ipynb"
        return {"records": {p.name: p.read_bytes() for p in scratch.glob("*_seed*.json")},
                "notebook": executed.read_bytes() if executed.exists() else None,
                "error": error, "seconds": seconds, "node": platform.node()}


def run_on_ray(runs: list[tuple[Path, int]], address: str | None, results_dir: Path, *, cpus_per_run: int,
               timeout_s: int, quick: bool) -> list[str]:
    """Run each (notebook, seed) as a Ray task; file what comes back; return the failures, in words.

    ``address``: a running cluster's (``ray://host:10001`` or ``host:6379``); None: ``RAY_ADDRESS`` if
    set, else a Ray instance started on this machine (no dashboard) and stopped at the end.
    """
    try:
        import ray
    except ImportError:
        raise SystemExit("--ray needs Ray, which environment.txt pins: pip install -r environment.txt") from None
    address = address or os.environ.get("RAY_ADDRESS") or None
    if address:
        _check_reachable(address)
    try:
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(include_dashboard=False, log_to_driver=False)
    except (ConnectionError, RuntimeError, ValueError) as error:
        raise SystemExit(f"Could not reach the Ray cluster at {address!r}: {error}\nCheck the address (the head "
                         "node's `ray status` prints it), that this machine can reach that host and port, and that "
                         "its Ray version is this one's; or leave --ray's address out to use this machine.") from None
    try:
        task = ray.remote(num_cpus=cpus_per_run, max_retries=0)(run_notebook_as_task)
        pending = {task.remote(path.name, seed, timeout_s, cpus_per_run, quick): (path, seed) for path, seed in runs}
        print(f"{len(pending)} runs sent to Ray ({ray.cluster_resources().get('CPU', 0):.0f} CPUs, "
              f"{cpus_per_run} per run)", flush=True)
        failures = []
        while pending:
            [done], _ = ray.wait(list(pending), num_returns=1)
            path, seed = pending.pop(done)
            outcome = ray.get(done)
            _file_task_outcome(outcome, path, seed, results_dir, quick)
            if outcome["error"]:
                failures.append(f"{path.name} seed {seed} on {outcome['node']}: {outcome['error']}")
                print(f"  {path.name} seed {seed} FAILED on {outcome['node']}", flush=True)
            else:
                print(f"  {path.name} seed {seed} done in {outcome['seconds']:.0f} s on {outcome['node']}", flush=True)
        return failures
    finally:
        ray.shutdown()


def _check_reachable(address: str, timeout_s: float = 10.0) -> None:
    """Fail fast, in words, when nothing answers at a Ray address's host and port (Ray itself retries for minutes)."""
    import socket

    if address == "auto":
        return
    host_port = address.split("://", 1)[-1].rsplit("/", 1)[0]
    host, _, port = host_port.rpartition(":")
    if not host or not port.isdigit():
        raise SystemExit(f"The Ray address {address!r} is not HOST:PORT or ray://HOST:PORT (for example "
                         "ray://10.0.0.5:10001, or 10.0.0.5:6379 from the head node's `ray status`).")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s).close()
    except OSError as error:
        raise SystemExit(f"Could not reach the Ray cluster at {address!r}: nothing answered at {host}:{port} "
                         f"({error.strerror or error}). Check the address (the head node's `ray status` prints it) "
                         "and that this machine can reach it; or leave --ray's address out to use this machine.") \
            from None


def _file_task_outcome(outcome: dict, path: Path, seed: int, results_dir: Path, quick: bool) -> None:
    """Write a task's records and executed notebook where a local run puts them (atomically)."""
    from rlcourse import results

    if quick and results_dir.resolve() == results.BENCHMARK_RESULTS.resolve():
        results_dir = runs_dir("results")  # as record_result does: a quick record never goes into results/
    for name, data in outcome["records"].items():
        atomic_write_bytes(results_dir / name, data)
    if outcome["notebook"] is not None:
        atomic_write_bytes(runs_dir("bench") / f"{path.stem}_seed{seed}.ipynb", outcome["notebook"])


def results_table(records: list[dict]) -> str:
    """A markdown table: one row per lesson, each metric as median (min to max) over seeds."""
    if not records:
        return "No results yet: run `python -m rlcourse.bench`."
    rows = ["| lesson | metric (median over seeds, range) | wall time | env steps | time to target | seeds |",
            "| --- | --- | --- | --- | --- | --- |"]
    lessons = sorted({r["lesson"] for r in records})
    for lesson in lessons:
        group = [r for r in records if r["lesson"] == lesson and not r.get("quick_mode")]
        if not group:
            continue
        metric_names = sorted({name for r in group for name in r["metrics"]})
        metrics = "<br>".join(f"{name}: {_median_range([r['metrics'][name] for r in group if name in r['metrics']])}"
                              for name in metric_names)
        wall = _median_range([r["wall_time_s"] for r in group], unit=" s")
        steps = _median_range([r["env_steps"] for r in group], integer=True)
        seeds = " ".join(str(r["seed"]) for r in group)
        rows.append(f"| {lesson} | {metrics} | {wall} | {steps} | {time_to_target_text(group)} | {seeds} |")
    return "\n".join(rows)


def time_to_target_text(group: list[dict], with_target: bool = True) -> str:
    """One lesson's time to target over its seeds: median (range) of the training time and env steps of the first
    evaluation that met the target, and on how many seeds any did; "not measured" for records made before."""
    watched = [r for r in group if "target" in r]
    if not watched:
        return "not measured"
    reached = [r for r in watched if "time_to_target_s" in r]
    seeds = f"{len(reached)} of {len(watched)} seeds"
    target = f"{watched[0]['target']}: " if with_target else ""
    if not reached:
        return f"{target}not reached ({seeds})"
    time_s = _median_range([r["time_to_target_s"] for r in reached], unit=" s")
    steps = _median_range([r["env_steps_to_target"] for r in reached], integer=True)
    return f"{target}{time_s}, {steps} env steps ({seeds})"


# What a person reads first, per lesson: (metric, what it measures, the lesson's target, how to show it:
# "fraction" is shown as a percentage, "%" is one already, "signed" with its sign (a return), "number" as it is).
# The lessons state these targets at their top; every other metric stays in results/NN.json.
HEADLINES: dict[str, list[tuple[str, str, str, str]]] = {
    "00": [("eval_return", "random search: evaluation return (1,000 = pole balanced throughout)", "1,000", "number"),
           ("q_learning_success", "FrozenLake: Q-learning's greedy policy, goal reached in 1,000 seeded episodes",
            ">= value iteration's - 5 points", "fraction"),
           ("value_iteration_success", "FrozenLake: value iteration's optimal policy, the same episodes", "", "fraction")],
    "01": [("eval_return", "mean return over 10 games against the built-in player", ">= 0 after 20 min", "signed")],
    "02": [("eval_return", "mean return over 10 games against the built-in player", ">= 0 after 20 min", "signed")],
    "01-ale": [("eval_return", "real Atari Pong (ALE/Pong-v5), lesson 01's REINFORCE: mean return over 10 games",
                ">= 0 after 60 min", "signed")],
    "02-ale": [("eval_return", "real Atari Pong (ALE/Pong-v5), lesson 02's DQN: mean return over 10 games", ">= 0 after 60 min",
                "signed")],
    "03": [("percent_of_pd", "return, % of the PD controller's, 10 unseen starts", ">= 90% within 20 min", "%"),
           ("crashes", "crashes in those flights", "0", "number"),
           ("position_error_m", "position error over the last 5 s (m)", "< 0.10", "number")],
    "04": [("default_success", "default level: goals reached, 500 unseen layouts", ">= 97% after 10 min", "fraction"),
           ("default_collisions", "default level: collisions", "<= 2%", "fraction"),
           ("hard_success", "hard level: goals reached", ">= 85% within 20 min", "fraction")],
    "05": [("position_success_1min", "position reach: success within 0.05 m, 1000 targets", ">= 99% after 1 min",
            "fraction"),
           ("position_median_mm", "position reach: median final distance (mm)", "< 5 after 5 min", "number"),
           ("pose_success", "pose reach: success (0.02 m and 0.1 rad)", ">= 95% after 10 min", "fraction")],
    "06": [("hopper_dagger_percent", "Hopper: DAgger's return, % of the expert's", ">= 90%, lesson < 15 min", "%"),
           ("walker2d_dagger_percent", "Walker2d: DAgger's return, % of the expert's", ">= 90%, lesson < 15 min", "%"),
           ("walker2d_bc_percent", "Walker2d: behaviour cloning from the same data, for comparison", "", "%")],
}


def headline_table(records: list[dict]) -> str:
    """A markdown table of each lesson's headline numbers against its target (median over seeds, range), in the
    format of :func:`benchmark_text` (what the lessons show)."""
    if not records:
        return "No results yet: run `python -m rlcourse.bench`."
    rows = ["| lesson | what is measured | target | result: median over seeds (range) | time to target | seeds |",
            "| --- | --- | --- | --- | --- | --- |"]
    for lesson, summary in lesson_summaries(records).items():
        seeds = " ".join(map(str, summary["seeds"]))
        group = [r for r in records if r["lesson"] == lesson and not r.get("quick_mode")]
        for row, (name, what, target, kind) in enumerate(HEADLINES.get(lesson, [])):
            metric = summary["metrics"].get(name)
            if metric is None:
                continue
            shown = _spread(list(metric["per_seed"].values()), kind)
            to_target = _time_to_target_spread(group) if row == 0 else ""  # results/ says how
            rows.append(f"| {lesson} | {what} | {target} | {shown} | {to_target} | {seeds} |")
    return "\n".join(rows)


def _time_to_target_spread(group: list[dict]) -> str:
    """One lesson's time to target over its seeds' records, as :func:`benchmark_text` shows it."""
    watched = [r for r in group if "target" in r]
    if not watched:
        return "not measured"
    reached = [r for r in watched if "time_to_target_s" in r]
    if not reached:
        return f"not reached (0 of {len(watched)} seeds)"
    return (f"{_spread([r['time_to_target_s'] for r in reached], 'seconds')}, "
            f"{_spread([r['env_steps_to_target'] for r in reached], 'count')} env steps "
            f"({len(reached)} of {len(watched)} seeds)")


def lesson_summaries(records: list[dict]) -> dict[str, dict]:
    """Per lesson, over its full-budget seeds: each metric's median, min, max and value per seed.

    Returns ``{lesson: {"lesson", "seeds", "wall_time_s", "env_steps", "metrics": {name: {...}}}}``;
    text metrics keep only their value per seed.
    """
    summaries = {}
    for lesson in sorted({r["lesson"] for r in records}):
        group = [r for r in records if r["lesson"] == lesson and not r.get("quick_mode")]
        if not group:
            continue
        names = sorted({name for r in group for name in r["metrics"]})
        summaries[lesson] = {
            "lesson": lesson,
            "seeds": [r["seed"] for r in group],
            "wall_time_s": _seed_summary({r["seed"]: r["wall_time_s"] for r in group}),
            "env_steps": _seed_summary({r["seed"]: r["env_steps"] for r in group}),
            "metrics": {name: _seed_summary({r["seed"]: r["metrics"][name] for r in group if name in r["metrics"]})
                        for name in names},
            "time_to_target": {"target": next((r["target"] for r in group if "target" in r), None),
                               "time_s": _seed_summary({r["seed"]: r.get("time_to_target_s") for r in group}),
                               "env_steps": _seed_summary({r["seed"]: r.get("env_steps_to_target") for r in group})},
            "machine": group[0].get("machine"),
        }
    return summaries


def _seed_summary(values: dict[int, object]) -> dict:
    """{seed: value} -> {"per_seed": ..., "median", "min", "max"} (the last three only when all are numbers)."""
    present = [v for v in values.values() if v is not None]  # null: a metric that was not a finite number
    numbers = [v for v in present if isinstance(v, (int, float)) and not isinstance(v, bool)]
    out: dict = {"per_seed": {str(seed): value for seed, value in values.items()}}
    if numbers and len(numbers) == len(present):
        out.update(median=statistics.median(numbers), min=min(numbers), max=max(numbers))
    return out


def write_summaries(records: list[dict], results_dir: Path) -> list[Path]:
    """Write ``results_dir/NN.json`` (:func:`lesson_summaries`) for every lesson with full-budget records."""
    paths = []
    for lesson, summary in lesson_summaries(records).items():
        path = results_dir / f"{lesson}.json"
        atomic_write_bytes(path, (json.dumps(summary, indent=2) + "\n").encode())
        paths.append(path)
    return paths


def _median_range(values: list, unit: str = "", integer: bool = False) -> str:
    values = [v for v in values if v is not None]  # null: a metric that was not a finite number
    if not values:
        return "n/a"
    numbers = [v for v in values if isinstance(v, (int, float)) and not isinstance(v, bool)]
    if not numbers:
        return ", ".join(dict.fromkeys(map(str, values)))  # each distinct text once, in seed order
    def fmt(value: float) -> str:
        return f"{value:,.0f}" if integer or abs(value) >= 100 else f"{value:.3g}"

    median = statistics.median(numbers)
    if min(numbers) == max(numbers):
        return f"{fmt(median)}{unit}"
    return f"{fmt(median)}{unit} ({fmt(min(numbers))} to {fmt(max(numbers))})"


def with_table(text: str, table: str) -> str:
    """``text`` (the README) with the block between :data:`README_BEGIN` and :data:`README_END` replaced by ``table``.

    Raises:
        ValueError: the text has no such block.
    """
    if README_BEGIN not in text or README_END not in text:
        raise ValueError(f"no results table markers ({README_BEGIN} ... {README_END})")
    head, rest = text.split(README_BEGIN, 1)
    _, tail = rest.split(README_END, 1)
    return f"{head}{README_BEGIN}\n{table}\n{README_END}{tail}"


def update_readme(table: str, readme: Path = REPO_ROOT / "README.md") -> None:
    """Write ``table`` (the :func:`headline_table`) into README.md's results block."""
    try:
        text = with_table(readme.read_text(), table)
    except ValueError:
        raise SystemExit(f"README.md has no results table markers ({README_BEGIN} ... {README_END}).") from None
    atomic_write_bytes(readme, text.encode())


# What a lesson shows of the benchmark: the one place a lesson's measured numbers come from (a lesson never types one).
SPEED_NOT_MEANINGFUL = {"06": "its env steps are the expert-labelled states, not a simulation's pace"}
"""lessons whose record's env steps a second say nothing of the machine's pace, and why"""


def benchmark_text(lesson: str, *, metrics: dict[str, str | tuple[str, str]] | None = None,
                   your_run: dict[str, object] | None = None, results_dir: Path | None = None) -> str:
    """What the benchmark measured for ``lesson``, read from ``results/<lesson>.json``, as a few lines of text.

    The lines: the headline metrics (:data:`HEADLINES`: what is measured, the target, the median over the seeds and
    their range), any ``metrics`` asked for, the time to target, how long a run trained and how many env steps it
    played (and so the benchmark machine's env steps a second), and which seeds, of which kind, on what machine.

    Args:
        lesson: ``"01"``, or an entry of a lesson's own such as ``"02-ale"``.
        metrics: further metrics of the record to show, ``{name: label}`` or ``{name: (label, kind)}`` with kind
            ``"number"`` (the default), ``"signed"`` (a return: +4.0), ``"fraction"`` (shown as a percentage) or
            ``"%"`` (one already).
        your_run: this run's values by metric name, shown beside the benchmark's; a ``"time_to_target"`` entry
            (a :class:`rlcourse.evaluation.TimeToTarget`, or text) is shown beside the benchmark's time to target.
        results_dir: where the summaries are (default: the repository's ``results/``).
    """
    directory = REPO_ROOT / "results" if results_dir is None else Path(results_dir)
    path = directory / f"{lesson}.json"
    shown_path = path.relative_to(REPO_ROOT) if path.is_relative_to(REPO_ROOT) else path
    if not path.is_file():
        return (f"No benchmark numbers for {lesson} yet ({shown_path} is missing): "
                f"python -m rlcourse.bench {lesson} makes them (full budget, several runs).")
    try:
        summary = json.loads(path.read_text())
        seeds, recorded = [int(seed) for seed in summary["seeds"]], summary["metrics"]
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError, ValueError) as error:
        return (f"The benchmark summary {shown_path} cannot be read ({type(error).__name__}: {error}): "
                f"python -m rlcourse.bench --table-only writes it again from the records in {directory}.")
    your_run = dict(your_run or {})
    shown = [(name, what, target, kind) for name, what, target, kind in HEADLINES.get(lesson, [])]
    for name, label in (metrics or {}).items():
        label, kind = (label, "number") if isinstance(label, str) else label
        shown.append((name, label, "", kind))
    if all(seed in TUNING_SEEDS for seed in seeds):
        kind_of_seeds = "the seeds its settings were tuned on"
    elif any(seed in TUNING_SEEDS for seed in seeds):
        kind_of_seeds = "seeds partly among those its settings were tuned on"
    else:
        kind_of_seeds = "seeds no setting was tuned on"
    lines = [f"The benchmark ({shown_path}): {len(seeds)} full-budget run{'s' if len(seeds) != 1 else ''} on {kind_of_seeds} ({', '.join(map(str, seeds))}); each line gives "
             "the median over the runs and, in brackets, their range."]
    for name, what, target, kind in shown:
        if name not in recorded:
            lines.append(f"- {what}: not in the benchmark's records")
            continue
        line = f"- {what}{f' (target {target})' if target else ''}: {_spread(list(recorded[name]['per_seed'].values()), kind)}"
        if name in your_run:
            line += f"; your run: {_spread([your_run.pop(name)], kind)}"
        lines.append(line)
    to_target = summary.get("time_to_target") or {}
    if to_target.get("target"):
        times = [t for t in to_target["time_s"]["per_seed"].values() if t is not None]
        steps = [s for s in to_target["env_steps"]["per_seed"].values() if s is not None]
        line = f"- time to target ({to_target['target']}): "
        if times:
            line += (f"{_spread(times, 'seconds')} of training, {_spread(steps, 'count')} env steps "
                     f"(met in {len(times)} of {len(seeds)} runs)")
        else:
            line += f"not met in any of the {len(seeds)} runs"
        if "time_to_target" in your_run:
            line += f"; your run: {your_run.pop('time_to_target')}"
        lines.append(line)
    wall, steps = summary.get("wall_time_s", {}), summary.get("env_steps", {})
    if wall.get("median") and steps.get("median"):
        machine = summary.get("machine") or {}
        line = (f"- a run trained for {_spread(list(wall['per_seed'].values()), 'seconds')} and played "
                f"{_spread(list(steps['per_seed'].values()), 'count')} env steps")
        if lesson in SPEED_NOT_MEANINGFUL:
            line += f" ({SPEED_NOT_MEANINGFUL[lesson]})"
        else:
            cpus = f", {machine['cpus']} CPUs" if machine.get("cpus") else ""
            line += (f": about {steps['median'] / wall['median']:,.0f} env steps a second on the benchmark's "
                     f"machine{cpus} (the progress bar shows yours)")
        lines.append(line)
    for name, value in your_run.items():
        lines.append(f"- your run's {name}: {_spread([value], 'number')}")
    return "\n".join(lines)


def _spread(values: list, kind: str) -> str:
    """Values over runs as "median (min to max)", or the one value; kind: "number", "signed", "fraction", "%",
    "seconds" or "count". Text values are listed, each distinct one once; a missing one (null) is "n/a"."""
    present = [v for v in values if v is not None]
    numbers = [v for v in present if isinstance(v, (int, float)) and not isinstance(v, bool)]
    if not numbers:
        return ", ".join(dict.fromkeys(map(str, present))) or "n/a"

    def fmt(value: float) -> str:
        if kind == "signed":
            return f"{value:+.1f}"
        if kind in ("fraction", "%"):
            return f"{value * (100 if kind == 'fraction' else 1):.3g}%"
        if kind == "seconds":
            return f"{value / 60:.1f} min" if value >= 600 else f"{value:.0f} s"
        if kind == "count":
            return f"{value / 1e6:.1f}M" if value >= 1e6 else f"{value:,.0f}"
        return f"{value:,.0f}" if abs(value) >= 100 else f"{value:.3g}"

    low, median, high = fmt(min(numbers)), fmt(statistics.median(numbers)), fmt(max(numbers))
    return median if low == high else f"{median} ({low} to {high})"


def show_benchmark(lesson: str, *, metrics: dict[str, str | tuple[str, str]] | None = None,
                   your_run: dict[str, object] | None = None) -> None:
    """Print :func:`benchmark_text`: what a lesson's frame and its closing cell show of the benchmark."""
    print(benchmark_text(lesson, metrics=metrics, your_run=your_run), flush=True)


def make_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m rlcourse.bench``."""
    parser = argparse.ArgumentParser(prog="python -m rlcourse.bench", description=__doc__.split("\n")[0])
    parser.add_argument("lessons", nargs="*", help="lesson numbers such as 00 01, or an entry of a lesson's own such as "
                                                    f"02-ale ({', '.join(SCRIPT_ENTRIES)}; default: all of them)")
    parser.add_argument("--seeds", nargs="+", type=int, default=None,
                        help=f"training seeds (default: {' '.join(map(str, FRESH_SEEDS))}, seeds no setting was tuned "
                             f"on; lesson 01: {' '.join(map(str, OWN_FRESH_SEEDS['01']))}, since its entropy bonus was "
                             f"chosen on 100-104; with --quick only the first). Settings are chosen on {TUNING_SEEDS[0]}-{TUNING_SEEDS[-1]} (0-2 tuned the lessons' "
                             "settings, 3-4 went into lesson 04's research); seeds from 100 up only measure "
                             "(CONTRIBUTING.md)")
    parser.add_argument("--timeout", type=int, default=3600, help="seconds allowed per notebook cell")
    parser.add_argument("--jobs", type=int, default=1,
                        help="runs at once (each then gets cpus/jobs threads; wall times are per run)")
    parser.add_argument("--results-dir", type=Path, default=REPO_ROOT / "results")
    parser.add_argument("--quick", action="store_true",
                        help="quick mode (small budgets): to try the set-up; its records never go into results/")
    parser.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                        help="run each lesson x seed as a Ray task: on the cluster at ADDRESS (or RAY_ADDRESS), "
                             "else on a Ray instance started here")
    parser.add_argument("--cpus-per-run", type=int, default=2, help="CPUs each Ray task asks for (default: 2)")
    parser.add_argument("--table-only", action="store_true", help="do not run; tabulate what results/ holds")
    parser.add_argument("--readme", action="store_true", help="also write the table into README.md")
    return parser


def parse_arguments(argv: list[str] | None = None) -> argparse.Namespace:
    """The parsed command line; ``seeds`` stays None where ``--seeds`` is not given (see :func:`entry_seeds`).

    A value no run could use (``--jobs 0``, a negative seed, a ``--results-dir`` that is a file) is refused here, in
    one line, before anything runs.
    """
    parser = make_parser()
    args = parser.parse_args(argv)
    negative = [seed for seed in args.seeds or () if seed < 0]
    if negative:
        parser.error(f"--seeds {' '.join(map(str, negative))}: a training seed is a non-negative integer, "
                     f"e.g. --seeds {' '.join(map(str, FRESH_SEEDS))}")
    for option, value in (("--jobs", args.jobs), ("--timeout", args.timeout), ("--cpus-per-run", args.cpus_per_run)):
        if value < 1:
            parser.error(f"{option} must be at least 1, got {value}")
    if args.results_dir.exists() and not args.results_dir.is_dir():
        parser.error(f"--results-dir {args.results_dir} is a file, not a folder: name the folder the records go to "
                     "(default: results/; it is made if missing)")
    return args


def entry_seeds(entry: Path | str, seeds: list[int] | None, quick: bool = False) -> list[int]:
    """The seeds to run a notebook or script entry on: ``seeds`` where given (``--seeds``), else the lesson's own
    (:data:`OWN_FRESH_SEEDS`) or :data:`FRESH_SEEDS`; in quick mode (a try of the set-up, whose records never reach
    results/) only the first of those."""
    if seeds is not None:
        return list(seeds)
    name = _entry_name(entry)
    lesson = name[:2] if isinstance(entry, Path) else name
    fresh = OWN_FRESH_SEEDS.get(lesson, FRESH_SEEDS)
    return list(fresh[:1] if quick else fresh)


def main(argv: list[str] | None = None) -> int:
    args = parse_arguments(argv)
    args.results_dir = args.results_dir.resolve()  # the kernels and scripts run in other folders
    try:
        args.results_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        print(f"error: --results-dir {args.results_dir} cannot be made ({type(error).__name__}: "
              f"{error.strerror or error}): name a folder you can write to.", file=sys.stderr)
        return 2
    failures: list[str] = []
    if not args.table_only and args.ray is not None:
        named_scripts = [lesson for lesson in args.lessons if lesson in SCRIPT_ENTRIES]
        if named_scripts:
            raise SystemExit(f"{', '.join(named_scripts)} runs a script, which the benchmark runs only on this machine: "
                             "leave out --ray for it, or run it in a separate command without --ray.")
        if not args.lessons:
            print(f"On Ray: the lessons' notebooks only; {', '.join(SCRIPT_ENTRIES)} runs here only "
                  f"(python -m rlcourse.bench {' '.join(SCRIPT_ENTRIES)}).", flush=True)
        runs = [(path, seed) for path in lesson_notebooks(args.lessons) for seed in entry_seeds(path, args.seeds, args.quick)]
        failures = run_on_ray(runs, args.ray or None, args.results_dir, cpus_per_run=args.cpus_per_run,
                              timeout_s=args.timeout, quick=args.quick)
    elif not args.table_only:
        runs = [(entry, seed) for entry in benchmark_entries(args.lessons)
                for seed in entry_seeds(entry, args.seeds, args.quick)]
        threads = max(1, (os.cpu_count() or 1) // args.jobs) if args.jobs > 1 else None

        def run(job: tuple[Path | str, int]) -> None:
            entry, seed = job
            budget = "in quick mode" if args.quick else "at full budget"
            print(f"running {_entry_name(entry)} {budget}, seed {seed} ...", flush=True)
            if isinstance(entry, Path):
                seconds = run_notebook(entry, seed, args.results_dir, args.timeout, threads, quick=args.quick)
            else:
                seconds = run_script_entry(entry, seed, args.results_dir, threads, quick=args.quick)
            print(f"  {_entry_name(entry)} seed {seed} done in {seconds:.0f} s", flush=True)

        with ThreadPoolExecutor(max_workers=args.jobs) as pool:
            list(pool.map(run, runs))
    try:
        records = read_results(args.results_dir)
    except ResultsError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(results_table(records))
    write_summaries(records, args.results_dir)
    if args.readme:  # the README shows the headline numbers; results/NN.json holds every metric
        update_readme(headline_table(records))
    for failure in failures:
        print(f"error: {failure}", file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())

"""Lesson 02's find-the-bug in code (Exercise 2.8: the replay memory's sample, with a planted bug) and its stored curves."""

import json

import nbformat
import numpy as np
import pytest
import torch

import rlcourse
from rlcourse.algos import dqn
from rlcourse.curves import stored_curves
from rlcourse.exercises import check_against_reference, check_fix, exercise
from rlcourse.paths import REPO_ROOT
from rlcourse.self_check import lesson_02

CELL = "lesson02-bug-fix"
SHIPPED_LINE = "    rows = rng.integers(0, batch_size, size=batch_size)\n"


def filled_memory(capacity: int, stored: int, seed: int) -> dqn.ReplayMemory:
    """A memory after ``stored`` transitions of random screens, row i rewarded i (so a batch says which rows it drew)."""
    rng = np.random.default_rng(seed)
    memory = dqn.ReplayMemory(capacity, (2, 4, 8))
    for start in range(0, stored, 4):
        count = min(4, stored - start)
        frames, previous = rng.integers(0, 2, (2, count + 1, 6400), dtype=np.int8)
        screens = np.concatenate([frames, frames - previous], axis=1)
        memory.add(screens[:-1], rng.integers(0, 2, count), np.arange(start, start + count, dtype=np.float32),
                   screens[1:], rng.random(count) < 0.2)
    return memory


def cases():
    return [(filled_memory(200, 150, 0), 32, np.random.default_rng(0)),
            (filled_memory(200, 7, 1), 32, np.random.default_rng(1)),
            (filled_memory(60, 150, 2), 16, np.random.default_rng(2))]


def cell_source(folder: str) -> str:
    notebook = nbformat.read(REPO_ROOT / folder / "02_dqn_pong.ipynb", as_version=4)
    (source,) = [cell.source for cell in notebook.cells if cell.get("id") == CELL]
    return source


def sample_function(source: str):
    """The exercise cell's function, defined as the notebook defines it (decorated with rlcourse.exercise)."""
    namespace = {"rlcourse": rlcourse, "dqn": dqn, "np": np, "torch": torch}
    exec(compile(source, f"<{CELL}>", "exec"), namespace)  # noqa: S102 (our own notebook)
    return namespace["sample"]


def test_the_planted_function_behaves_as_the_learners_shipped_code():
    shipped = cell_source("notebooks")
    assert SHIPPED_LINE in shipped and "BUG" not in shipped and "FIX" not in shipped  # nothing says where the bug is
    result = check_against_reference(sample_function(shipped), lesson_02.planted_sample, cases())
    assert result.passed, result.message


def test_the_cases_tell_the_planted_code_from_the_reference():
    assert not check_against_reference(lesson_02.planted_sample, dqn.ReplayMemory.sample, cases()).passed
    memory = filled_memory(200, 150, 0)
    drawn = lesson_02.planted_sample(memory, 32, np.random.default_rng(0)).rewards
    assert drawn.max() < 32  # only the first batch_size rows: the first transitions stored


def test_check_fix_says_not_done_for_the_shipped_code_and_passed_for_the_fix(monkeypatch):
    monkeypatch.delenv("RLCOURSE_STRICT_CHECKS", raising=False)
    assert check_fix(sample_function(cell_source("notebooks")), cases(), planted=lesson_02.planted_sample).status == "not done"
    solution = cell_source("solutions")
    assert "# BUG: rows = rng.integers(0, batch_size, size=batch_size)" in solution
    assert check_fix(sample_function(solution), cases(), planted=lesson_02.planted_sample).status == "passed"


WRONG_FIXES = {
    "the whole capacity, filled or not": "    rows = rng.integers(0, memory.capacity, size=batch_size)\n",
    "below the write position: the wrap-around ignored": "    rows = rng.integers(0, memory.position, size=batch_size)\n",
    "never the newest row (one too few)": "    rows = rng.integers(0, len(memory) - 1, size=batch_size)\n",
    "the newest batch_size rows only": "    rows = (memory.position - 1 - rng.integers(0, batch_size, size=batch_size)) % memory.capacity\n",
    "as many rows as stored, not a batch": "    rows = rng.integers(0, len(memory), size=len(memory))\n",
}


@pytest.mark.parametrize("wrong", WRONG_FIXES)
def test_check_fix_fails_realistic_wrong_fixes(wrong, monkeypatch):
    monkeypatch.delenv("RLCOURSE_STRICT_CHECKS", raising=False)
    source = cell_source("notebooks")
    edited = sample_function(source.replace(SHIPPED_LINE, WRONG_FIXES[wrong]))
    assert check_fix(edited, cases(), planted=lesson_02.planted_sample).status == "failed"


def test_the_solutions_check_cell_says_fixed():
    notebook = nbformat.read(REPO_ROOT / "solutions" / "02_dqn_pong.ipynb", as_version=4)
    (check,) = [cell.source for cell in notebook.cells if cell.get("id") == "lesson02-bug-fix-check"]
    assert "rlcourse.check_fix(sample," in check and "planted=lesson_02.planted_sample" in check


def test_the_stored_curves_hold_both_runs_at_full_budget():
    path = REPO_ROOT / "results" / "02_curves_find_the_bug.json"
    assert path.is_file(), "make it as results/02_research.md says (section 'Find the bug in code')"
    runs = stored_curves("02", "find_the_bug")
    assert set(runs) == {"healthy", "with the bug"}
    for run in runs.values():
        assert {"env_steps", "q", "loss", "point_win_rate", "mean_return", "epsilon"} <= set(run)
        assert len(run["env_steps"]) >= 10 and run["env_steps"][-1] >= 300_000  # the full find-the-bug budget
    assert path.stat().st_size < 50_000 and json.loads(path.read_text())["lesson"] == "02"


def test_the_planted_run_trains_without_an_error_on_a_short_run():
    config = dqn.DQNConfig(block_sizes=(8,), hidden_size=8, num_envs=4, learning_starts=200, batch_size=16,
                           env_steps_per_update=4, replay_capacity=400)
    _, history = dqn.train(config, max_env_steps=800, progress=False,
                           functions=dqn.DQNFunctions(sample=lesson_02.planted_sample))
    assert history.updates[-1] > 0 and np.isfinite(history.q[-1]) and np.isfinite(history.loss[-1])


def test_the_exercise_decorator_falls_back_to_the_reference_sample():
    @exercise("2.8", reference=dqn.ReplayMemory.sample)
    def unfinished(memory, batch_size, rng):
        raise NotImplementedError

    batch = unfinished(filled_memory(20, 10, 3), 4, np.random.default_rng(0))
    assert isinstance(batch, dqn.Batch) and unfinished.reference_calls == 1

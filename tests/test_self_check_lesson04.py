"""Lesson 04's find-the-bug exercise (4.6): a GAE in CleanRL's loop whose episode mask comes from the next step.

The learner's notebook ships the planted code; :func:`rlcourse.check_fix` must say "not done" for it, "passed" for
the solution's fix and "failed" for realistic wrong fixes, and the planted function in the self-check module must
behave as the shipped cell. The stored curves of the full run must hold both runs.
"""

from __future__ import annotations

import math

import nbformat
import numpy as np
import pytest

import rlcourse
from rlcourse.algos import ppo
from rlcourse.curves import stored_curves
from rlcourse.paths import REPO_ROOT
from rlcourse.self_check import lesson_04

NAME = "04_ppo_navigation"
EXERCISE, CHECK = "find-the-bug-02", "find-the-bug-03"
SETUP = ("cell-01", "cell-15", "cell-16")  # the imports, exercise 4.2 and its cases (the check reuses gae_cases)


def _sources(folder: str) -> dict[str, str]:
    notebook = nbformat.read(REPO_ROOT / folder / f"{NAME}.ipynb", as_version=4)
    return {cell.id: cell.source for cell in notebook.cells if cell.cell_type == "code"}


@pytest.fixture(scope="module")
def shipped():
    return _sources("notebooks")


@pytest.fixture(scope="module")
def solution():
    return _sources("solutions")


def _run(sources: dict[str, str], replacements: tuple[tuple[str, str], ...] = ()) -> dict:
    """A namespace after the setup cells, the exercise cell (changed by ``replacements``) and the check cell.

    The check prints its outcome and raises nowhere (``RLCOURSE_STRICT_CHECKS`` is unset by the callers)."""
    namespace: dict = {"lesson_04": lesson_04}  # imported by the cell of the two runs, which this does not run
    for cell_id in SETUP:
        exec(compile(sources[cell_id], f"<{cell_id}>", "exec"), namespace)  # noqa: S102 (our own notebook)
    source = sources[EXERCISE]
    for old, new in replacements:
        assert old in source, f"the exercise cell has no {old!r}: the notebook changed, update the test"
        source = source.replace(old, new)
    exec(compile(source, f"<{EXERCISE}>", "exec"), namespace)  # noqa: S102
    exec(compile(sources[CHECK], f"<{CHECK}>", "exec"), namespace)  # noqa: S102
    return namespace


def _status(namespace: dict) -> str:
    return rlcourse.check_fix(namespace["advantages_cleanrl_style"], namespace["bug_cases"],
                              planted=lesson_04.planted_advantages_cleanrl_style).status


@pytest.fixture(autouse=True)
def _checks_only_print(monkeypatch):
    monkeypatch.delenv("RLCOURSE_STRICT_CHECKS", raising=False)


def test_the_learners_notebook_ships_the_planted_lines_and_no_marker(shipped, solution):
    assert "terminated[t + 1]" in shipped[EXERCISE] and "truncated[t + 1]" in shipped[EXERCISE]
    assert "BUG" not in shipped[EXERCISE] and "FIX" not in shipped[EXERCISE]
    assert "# BEGIN FIX" in solution[EXERCISE] and "# BUG: next_not_terminal = 1.0 - terminated[t + 1]" in solution[EXERCISE]


def test_the_planted_function_behaves_as_the_shipped_cell(shipped):
    namespace = _run(shipped)
    learner = namespace["advantages_cleanrl_style"].learner_function
    cases = namespace["bug_cases"]
    assert rlcourse.exercises.check_against_reference(learner, lesson_04.planted_advantages_cleanrl_style,
                                                      cases).passed
    # and the cases tell it from the reference
    assert not rlcourse.exercises.check_against_reference(lesson_04.planted_advantages_cleanrl_style,
                                                          ppo.generalized_advantage_estimates, cases).passed


def test_the_shipped_code_is_not_done_and_the_solution_passes(shipped, solution):
    assert _status(_run(shipped)) == "not done"
    assert _status(_run(solution)) == "passed"


WRONG_FIXES = {  # edits of the shipped code a learner could make
    "only the terminated flag moved": [("1.0 - terminated[t + 1]", "1.0 - terminated[t]")],
    "only the truncated flag moved": [("(1.0 - truncated[t + 1])", "(1.0 - truncated[t])")],
    "the flags of the step before": [("terminated[t + 1]", "terminated[t - 1]"), ("truncated[t + 1]", "truncated[t - 1]")],
    "a time limit treated as a death": [
        ("next_not_terminal = 1.0 - terminated[t + 1]", "next_not_terminal = 1.0 - np.maximum(terminated[t], truncated[t])"),
        ("(1.0 - truncated[t + 1])", "(1.0 - truncated[t])")],
    "the recursion runs on past a death": [("next_not_terminal = 1.0 - terminated[t + 1]", "next_not_terminal = 1.0 - terminated[t]"),
                                           ("next_not_terminal * (1.0 - truncated[t + 1])", "(1.0 - truncated[t])")],
    "the wrong line: the rollout's last step never ends": [(
        "next_not_terminal = 1.0 - terminated[t]\n            next_continues = next_not_terminal * (1.0 - truncated[t])",
        "next_not_terminal = 1.0\n            next_continues = 1.0")],
}


@pytest.mark.parametrize("wrong", WRONG_FIXES, ids=list(WRONG_FIXES))
def test_a_wrong_fix_fails(shipped, wrong):
    assert _status(_run(shipped, WRONG_FIXES[wrong])) == "failed"


def test_what_the_bug_does_to_one_episode_end():
    """One env, an episode that ends (terminated) at step 2 of 4, lambda = 0 so each advantage is its delta."""
    rewards = np.array([[0.1], [0.2], [-5.0], [0.3]])
    values = np.array([[1.0], [2.0], [3.0], [4.0]])
    terminated = np.array([[0], [0], [1], [0]], bool)
    args = dict(rewards=rewards, values=values, terminated=terminated, truncated=np.zeros_like(terminated),
                last_value=np.array([5.0]), gamma=0.5, lam=0.0)
    right = ppo.generalized_advantage_estimates(**args)[:, 0]
    planted = lesson_04.planted_advantages_cleanrl_style(**args)[:, 0]
    np.testing.assert_allclose(right, [0.1 + 0.5 * 2 - 1, 0.2 + 0.5 * 3 - 2, -5.0 - 3, 0.3 + 0.5 * 5 - 4])
    # the step before the end is cut off as if the episode ended there: V(s_2) does not reach it
    assert planted[1] == pytest.approx(0.2 - 2)
    # the last step bootstraps from the next episode's first state, V(s_3) = 4
    assert planted[2] == pytest.approx(-5.0 + 0.5 * 4 - 3)
    assert planted[0] == pytest.approx(right[0]) and planted[3] == pytest.approx(right[3])


def test_only_the_advantages_are_planted():
    mine = ppo.PPOFunctions(policy_loss=lambda *args: None)
    functions = lesson_04.planted_bug_functions(mine)
    assert functions.advantages is lesson_04.planted_advantages_cleanrl_style
    assert functions.policy_loss is mine.policy_loss and functions.update is mine.update
    assert lesson_04.planted_bug_functions().value_loss is ppo.value_loss


def test_the_stored_curves_hold_both_runs_and_show_the_bug():
    runs = stored_curves("04", "find_the_bug")
    assert runs is not None, "results/04_curves_find_the_bug.json is missing: make it with a full run of lesson 04"
    assert set(runs) == {"healthy", "with the bug"}
    for label, run in runs.items():
        assert {"env_steps", "success_rate", "collision_rate", "explained_variance"} <= set(run), label
        assert len({len(values) for values in run.values()}) == 1, label
        assert 50 <= len(run["env_steps"]) <= 500, label  # one row per update, a few hundred at most
    assert runs["healthy"]["env_steps"] == runs["with the bug"]["env_steps"]  # the same env-step budget

    def late(label: str, field: str) -> float:
        values = [v for v in runs[label][field][-len(runs[label][field]) // 4:] if not math.isnan(v)]
        return float(np.mean(values))

    assert late("healthy", "success_rate") > late("with the bug", "success_rate")

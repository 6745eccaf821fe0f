"""Lesson 05's find-the-bug (exercise 5.6): the planted reward is what the learner's notebook ships, the check tells
the fix from the bug and from wrong fixes, and the stored curves hold both runs."""

from __future__ import annotations

import nbformat
import numpy as np
import pytest
from lesson_checks import LessonCells  # tests/ is on the path under pytest

from rlcourse.curves import stored_curves
from rlcourse.envs import arm_reach
from rlcourse.envs.arm_reach import RewardWeights
from rlcourse.exercises import STRICT_VARIABLE, check_against_reference, check_fix
from rlcourse.paths import REPO_ROOT
from rlcourse.self_check import lesson_05

FIX_CELL, CHECK_CELL = "bug05-fix", "bug05-check"
PLANTED_LINE = 'terms["bonus"] = weights.bonus * np.tanh(distance / weights.bonus_scale)'
FIXED_LINE = 'terms["bonus"] = weights.bonus * (1.0 - np.tanh(distance / weights.bonus_scale))'


@pytest.fixture(scope="module")
def lesson():
    cells = LessonCells("05_ppo_reach", setup=("cell-01",))
    cells.namespace["lesson_05"] = lesson_05  # what section 10's first cell imports
    return cells


@pytest.fixture()
def lenient(monkeypatch):
    """check_fix reports its status instead of raising (as in JupyterLab)."""
    monkeypatch.delenv(STRICT_VARIABLE, raising=False)


def _cases(lesson) -> list[dict]:
    namespace = dict(lesson.namespace)
    source = lesson.sources[CHECK_CELL]
    exec(compile(source.split("rlcourse.check_fix(")[0], "<bug05-check>", "exec"), namespace)  # only the cases
    return namespace["bug_cases"]


def _function(lesson, source: str):
    namespace = dict(lesson.namespace)
    exec(compile(source, "<bug05-fix>", "exec"), namespace)
    return namespace["reward_under_review"]


def _learners_source() -> str:
    notebook = nbformat.read(REPO_ROOT / "notebooks" / "05_ppo_reach.ipynb", as_version=4)
    (cell,) = [c for c in notebook.cells if c.get("id") == FIX_CELL]
    return cell.source


def test_the_learners_notebook_ships_the_planted_line_and_no_marker():
    source = _learners_source()
    assert PLANTED_LINE in source and FIXED_LINE not in source
    assert "BUG" not in source and "FIX" not in source


def test_the_planted_function_behaves_as_the_learners_shipped_code(lesson):
    shipped = _function(lesson, _learners_source())
    assert check_against_reference(shipped, lesson_05.planted_reach_reward, _cases(lesson)).passed


def test_the_cases_tell_the_planted_reward_from_the_reference(lesson):
    assert not check_against_reference(lesson_05.planted_reach_reward, arm_reach.reach_reward, _cases(lesson)).passed


def test_the_planted_bonus_pays_for_distance_and_flattens_the_reward_at_the_target():
    zeros = np.zeros((3, 7))
    d = np.array([0.0, 0.02, 0.5])
    planted = lesson_05.planted_reach_reward(d, zeros, zeros, zeros)
    reference = arm_reach.reach_reward(d, zeros, zeros, zeros)
    assert set(planted) == set(reference)
    assert planted["bonus"][0] == 0.0 and planted["bonus"][2] > planted["bonus"][1]  # grows with the distance
    np.testing.assert_allclose(planted["bonus"], RewardWeights().bonus - reference["bonus"])
    for name in ("distance", "action_rate", "joint_velocity"):
        np.testing.assert_array_equal(planted[name], reference[name])
    # the slope at the target: w_d + w_b / s_b = 2 per m in the reference, 0 with the bug
    h = 1e-6
    def slope(reward):
        near = sum(reward(np.array([h]), zeros[:1], zeros[:1], zeros[:1]).values())
        at = sum(reward(np.array([0.0]), zeros[:1], zeros[:1], zeros[:1]).values())
        return float((at - near)[0] / h)
    assert slope(arm_reach.reach_reward) == pytest.approx(2.0, abs=1e-3)
    assert slope(lesson_05.planted_reach_reward) == pytest.approx(0.0, abs=1e-3)


def test_check_fix_says_not_done_for_the_shipped_code(lesson, lenient):
    shipped = _function(lesson, _learners_source())
    assert check_fix(shipped, _cases(lesson), planted=lesson_05.planted_reach_reward).status == "not done"


RIGHT_FIXES = {
    "the solution": [],
    "the constant written apart": [(FIXED_LINE, 'terms["bonus"] = weights.bonus - weights.bonus * np.tanh('
                                                "distance / weights.bonus_scale)")],
}


@pytest.mark.parametrize("right", RIGHT_FIXES, ids=list(RIGHT_FIXES))
def test_check_fix_passes_the_fix(lesson, lenient, right):
    fixed = _function(lesson, _replaced(lesson.sources[FIX_CELL], RIGHT_FIXES[right]))
    assert check_fix(fixed, _cases(lesson), planted=lesson_05.planted_reach_reward).status == "passed"


WRONG_FIXES = {
    "the bonus negated: the right slope, but never a bonus": [
        (FIXED_LINE, 'terms["bonus"] = -weights.bonus * np.tanh(distance / weights.bonus_scale)')],
    "1 - tanh without the bonus's scale": [
        (FIXED_LINE, 'terms["bonus"] = weights.bonus * (1.0 - np.tanh(distance))')],
    "the bonus dropped": [(FIXED_LINE, "pass")],
    "the wrong line: the distance term's sign flipped, the bonus left": [
        (FIXED_LINE, PLANTED_LINE), ('terms = {"distance": -weights.distance * distance}',
                                     'terms = {"distance": weights.distance * distance}')],
    "the wrong line: the fine bonus turned inside out too": [
        (FIXED_LINE, PLANTED_LINE),
        ('terms["fine_bonus"] = weights.fine_bonus * (1.0 - np.tanh(distance / weights.fine_bonus_scale))',
         'terms["fine_bonus"] = weights.fine_bonus * np.tanh(distance / weights.fine_bonus_scale)')],
}


@pytest.mark.parametrize("wrong", WRONG_FIXES, ids=list(WRONG_FIXES))
def test_check_fix_fails_wrong_fixes(lesson, lenient, wrong):
    edited = _function(lesson, _replaced(lesson.sources[FIX_CELL], WRONG_FIXES[wrong]))
    assert check_fix(edited, _cases(lesson), planted=lesson_05.planted_reach_reward).status == "failed"


def test_the_solutions_check_cell_passes(lesson):
    assert lesson.check_passes(FIX_CELL, CHECK_CELL)


def test_the_stored_curves_hold_both_runs():
    runs = stored_curves("05", "find_the_bug")
    assert runs is not None, "results/05_curves_find_the_bug.json is missing: make it with a full run"
    assert set(runs) == {"healthy", "with the bug"}
    for label, run in runs.items():
        lengths = {len(values) for values in run.values()}
        assert len(lengths) == 1 and 5 <= lengths.pop() <= 500, label
        assert {"env_steps", "success", "median_mm", "approx_kl", "entropy"} <= set(run), label
    healthy, planted = runs["healthy"], runs["with the bug"]
    assert healthy["env_steps"][-1] == planted["env_steps"][-1]  # the same env-step budget
    # what the lesson's text says: the planted run ends with lower success and a larger final distance
    assert planted["success"][-1] < healthy["success"][-1]
    assert planted["median_mm"][-1] > 2 * healthy["median_mm"][-1]


def test_the_quiz_has_three_to_five_questions_and_no_multiple_choice_find_the_bug():
    assert 3 <= len(lesson_05.QUIZ.questions) <= 5
    assert not hasattr(lesson_05, "FIND_THE_BUG")


def _replaced(source: str, replacements) -> str:
    for old, new in replacements:
        assert old in source, f"the fix cell has no {old!r}: the solution changed, update the test"
        source = source.replace(old, new)
    return source

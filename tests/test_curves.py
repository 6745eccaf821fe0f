"""Curves stored with the benchmark, so that quick mode shows a full run's (rlcourse.curves)."""

import json
import math

import matplotlib
import pytest

import rlcourse
from rlcourse import curves
from rlcourse.plotting import Signal

matplotlib.use("Agg")
SIGNALS = [Signal("entropy", "entropy (nats)")]


class History:
    def __init__(self, entropy):
        self.env_steps = [100 * (i + 1) for i in range(len(entropy))]
        self.entropy = entropy


def test_a_full_run_stores_its_curves_and_quick_mode_stores_none(tmp_path, monkeypatch):
    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(tmp_path))
    runs = {"healthy": History([0.69, 0.5, 0.3]), "with the bug": {"env_steps": [100, 200], "entropy": [0.69, math.nan]}}
    assert rlcourse.record_curves("01", "find_the_bug", runs, fields=["env_steps", "entropy"]) is None  # quick mode
    assert not list(tmp_path.iterdir())
    monkeypatch.setenv("RLCOURSE_QUICK", "0")
    path = rlcourse.record_curves("01", "find_the_bug", runs, fields=["env_steps", "entropy"])
    assert path == tmp_path / "01_curves_find_the_bug.json"
    assert json.loads(path.read_text())["runs"]["with the bug"]["entropy"] == [0.69, None]  # JSON has no NaN
    stored = curves.stored_curves("01", "find_the_bug", tmp_path)
    assert stored["healthy"]["entropy"] == [0.69, 0.5, 0.3] and math.isnan(stored["with the bug"]["entropy"][1])


def test_quick_mode_shows_the_stored_full_run_and_says_so(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(tmp_path))
    monkeypatch.setenv("RLCOURSE_QUICK", "0")
    rlcourse.record_curves("03", "find_the_bug", {"full": History([0.7, 0.1])}, fields=["env_steps", "entropy"])
    monkeypatch.setenv("RLCOURSE_QUICK", "1")
    figure = rlcourse.show_curves("03", "find_the_bug", SIGNALS, {"quick": History([0.7])}, directory=tmp_path)
    assert "curves of a full-budget run, stored with the benchmark" in capsys.readouterr().out
    assert [line.get_label() for line in figure.axes[0].get_lines()] == ["full"]
    monkeypatch.setenv("RLCOURSE_QUICK", "0")  # a full run draws its own
    figure = rlcourse.show_curves("03", "find_the_bug", SIGNALS, {"this run": History([0.7, 0.2])}, directory=tmp_path)
    assert [line.get_label() for line in figure.axes[0].get_lines()] == ["this run"]


def test_with_nothing_stored_quick_mode_draws_its_own_run_and_says_how_to_store_one(tmp_path, monkeypatch, capsys):
    figure = rlcourse.show_curves("04", "find_the_bug", SIGNALS, {"quick": History([0.7])}, directory=tmp_path)
    assert "python -m rlcourse.bench 04 stores a full run's" in capsys.readouterr().out and figure is not None
    assert rlcourse.show_curves("04", "find_the_bug", SIGNALS, directory=tmp_path) is None


@pytest.mark.parametrize("text", ["{not json", '{"runs": [1, 2]}', '{"lesson": "05"}'])
def test_a_damaged_record_is_an_error_that_says_how_to_remake_it(tmp_path, text):
    (tmp_path / "05_curves_find_the_bug.json").write_text(text)
    with pytest.raises(curves.CurvesError, match="python -m rlcourse.bench 05"):
        curves.stored_curves("05", "find_the_bug", tmp_path)


def test_runs_whose_fields_do_not_line_up_are_refused(tmp_path, monkeypatch):
    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(tmp_path))
    monkeypatch.setenv("RLCOURSE_QUICK", "0")
    with pytest.raises(curves.CurvesError, match="has no 'loss'"):
        rlcourse.record_curves("01", "x", {"a": History([0.1])}, fields=["env_steps", "loss"])
    with pytest.raises(curves.CurvesError, match="different lengths"):
        rlcourse.record_curves("01", "x", {"a": {"env_steps": [1, 2], "entropy": [0.1]}}, fields=["env_steps", "entropy"])
    with pytest.raises(curves.CurvesError, match="letters, digits and underscores"):
        curves.curves_path("01", "../x")

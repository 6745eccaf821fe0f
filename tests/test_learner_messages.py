"""What the library itself prints to a learner says what happened in words, and never "nan" (issue 45)."""

from __future__ import annotations

import math

import rlcourse
from rlcourse.progress import _shown


def test_a_metric_with_no_finite_value_is_explained_in_words(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(tmp_path))
    monkeypatch.delenv("RLCOURSE_QUICK", raising=False)
    rlcourse.record_result("03", env_steps=10, wall_time_s=1.0, seed=0, position_error_m=math.inf,
                           return_std=math.nan, score=1.5)
    printed = capsys.readouterr().out
    assert "position_error_m=inf (infinite: the run crashed" in printed
    assert "return_std is not a number (nothing was measured" in printed
    assert "empty value (null)" in printed and "nan" not in printed


def test_a_progress_bars_nan_is_a_dash():
    assert _shown("nan") == "-" and _shown(float("nan")) == "-" and _shown("nan%") == "-"
    assert _shown("1.5") == "1.5" and _shown("0.25") == "0.25"

import json

import numpy as np
import pytest

import rlcourse
from rlcourse.bench import results_table, update_readme, write_summaries
from rlcourse.results import read_results


def test_a_record_holds_metrics_versions_and_machine(tmp_path, monkeypatch):
    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(tmp_path))
    monkeypatch.setenv("RLCOURSE_SEED", "2")
    path = rlcourse.record_result("01", env_steps=1234, wall_time_s=5.5, score=np.float32(3.5), note="ok")
    assert path.name == "01_seed2.json"
    record = json.loads(path.read_text())
    assert record["seed"] == 2 and record["env_steps"] == 1234 and record["wall_time_s"] == 5.5
    assert record["metrics"] == {"score": 3.5, "note": "ok"}
    assert {"python", "numpy", "torch", "mujoco", "gymnasium"} <= set(record["versions"])
    assert record["machine"]["cpus"] >= 1


def test_metrics_must_be_numbers_or_text(tmp_path, monkeypatch):
    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(tmp_path))
    with pytest.raises(TypeError, match="metric 'curve' must be a number or text"):
        rlcourse.record_result("01", env_steps=1, wall_time_s=1, curve=[1, 2])
    with pytest.raises(ValueError, match="lesson number as text"):
        rlcourse.record_result("one", env_steps=1, wall_time_s=1)


def test_table_gives_median_and_range_over_seeds(tmp_path, monkeypatch):
    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(tmp_path))
    monkeypatch.delenv("RLCOURSE_QUICK", raising=False)
    for seed, score in [(0, 1.0), (1, 5.0), (2, 3.0)]:
        rlcourse.record_result("01", env_steps=1000 * (seed + 1), wall_time_s=60, seed=seed, score=score)
    records = read_results(tmp_path)
    assert [r["seed"] for r in records] == [0, 1, 2]
    table = results_table(records)
    assert "| 01 | score: 3 (1 to 5) | 60 s | 2,000 (1,000 to 3,000) | 0 1 2 |" in table


def test_a_summary_per_lesson_holds_each_seeds_value_and_the_median(tmp_path, monkeypatch):
    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(tmp_path))
    monkeypatch.delenv("RLCOURSE_QUICK", raising=False)
    for seed, score in [(0, 1.0), (1, 5.0), (2, 3.0)]:
        rlcourse.record_result("03", env_steps=100, wall_time_s=60 + seed, seed=seed, score=score, note="x")
    [path] = write_summaries(read_results(tmp_path), tmp_path)
    assert path.name == "03.json"
    summary = json.loads(path.read_text())
    assert summary["seeds"] == [0, 1, 2]
    assert summary["metrics"]["score"] == {"per_seed": {"0": 1.0, "1": 5.0, "2": 3.0}, "median": 3.0, "min": 1.0,
                                           "max": 5.0}
    assert summary["metrics"]["note"] == {"per_seed": {"0": "x", "1": "x", "2": "x"}}
    assert summary["wall_time_s"]["median"] == 61
    assert [r["seed"] for r in read_results(tmp_path)] == [0, 1, 2]  # the summary is not read back as a record


def test_quick_mode_records_stay_out_of_the_table(tmp_path, monkeypatch):
    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(tmp_path))
    monkeypatch.setenv("RLCOURSE_QUICK", "1")
    rlcourse.record_result("01", env_steps=1, wall_time_s=1, seed=0, score=1.0)
    assert "| 01 |" not in results_table(read_results(tmp_path))


def test_readme_table_is_replaced_between_markers(tmp_path):
    from rlcourse.bench import README_BEGIN, README_END

    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{README_BEGIN}\nold\n{README_END}\nrest\n")
    update_readme("| new |", readme)
    assert readme.read_text() == f"intro\n{README_BEGIN}\n| new |\n{README_END}\nrest\n"

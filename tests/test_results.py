import json
import os

import numpy as np
import pytest

import rlcourse
from rlcourse.bench import results_table, update_readme, write_summaries
from rlcourse.results import read_results


def test_a_record_holds_metrics_versions_and_machine(tmp_path, monkeypatch):
    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(tmp_path))
    monkeypatch.setenv("RLCOURSE_SEED", "2")
    monkeypatch.delenv("RLCOURSE_QUICK", raising=False)
    path = rlcourse.record_result("01", env_steps=1234, wall_time_s=5.5, score=np.float32(3.5), note="ok")
    assert path.name == "01_seed2.json"
    record = json.loads(path.read_text())
    assert record["seed"] == 2 and record["env_steps"] == 1234 and record["wall_time_s"] == 5.5
    assert record["metrics"] == {"score": 3.5, "note": "ok"}
    assert {"python", "numpy", "torch", "mujoco", "gymnasium"} <= set(record["versions"])
    assert record["machine"]["cpus"] >= 1
    assert len(record["machine"]["load_average_1_5_15_min"]) == 3  # how busy the machine was as the run ended


def test_metrics_must_be_numbers_or_text(tmp_path, monkeypatch):
    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(tmp_path))
    with pytest.raises(TypeError, match="metric 'curve' must be a number or text"):
        rlcourse.record_result("01", env_steps=1, wall_time_s=1, curve=[1, 2])
    for wrong in ("one", "1", "02_ale", "02-ALE", "02-", 2):
        with pytest.raises(ValueError, match="lesson number as text"):
            rlcourse.record_result(wrong, env_steps=1, wall_time_s=1)


def test_an_entry_of_a_lesson_own_is_recorded_and_sorted_after_the_lesson(tmp_path, monkeypatch):
    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(tmp_path))
    monkeypatch.delenv("RLCOURSE_QUICK", raising=False)
    for lesson in ("03", "02-ale", "02"):
        rlcourse.record_result(lesson, env_steps=1, wall_time_s=1, seed=0, score=1.0)
    assert (tmp_path / "02-ale_seed0.json").exists()
    assert [r["lesson"] for r in read_results(tmp_path)] == ["02", "02-ale", "03"]


def test_table_gives_median_and_range_over_seeds(tmp_path, monkeypatch):
    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(tmp_path))
    monkeypatch.delenv("RLCOURSE_QUICK", raising=False)
    for seed, score in [(0, 1.0), (1, 5.0), (2, 3.0)]:
        rlcourse.record_result("01", env_steps=1000 * (seed + 1), wall_time_s=60, seed=seed, score=score)
    records = read_results(tmp_path)
    assert [r["seed"] for r in records] == [0, 1, 2]
    table = results_table(records)
    assert "| 01 | score: 3 (1 to 5) | 60 s | 2,000 (1,000 to 3,000) | not measured | 0 1 2 |" in table


def test_a_summary_per_lesson_holds_each_seeds_value_and_the_median(tmp_path, monkeypatch):
    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(tmp_path))
    monkeypatch.delenv("RLCOURSE_QUICK", raising=False)
    for seed, score in [(0, 1.0), (1, 5.0), (2, 3.0)]:
        rlcourse.record_result("04", env_steps=100, wall_time_s=60 + seed, seed=seed, score=score, note="x")
    [path] = write_summaries(read_results(tmp_path), tmp_path)
    assert path.name == "04.json"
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


# ---- records are never lost or replaced by quick runs, and bad input is a clear error ------------
def test_a_quick_record_never_replaces_a_full_budget_one(tmp_path, monkeypatch):
    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(tmp_path))
    monkeypatch.setenv("RLCOURSE_QUICK", "0")
    full = rlcourse.record_result("00", env_steps=1000, wall_time_s=60, seed=0, score=900.0)
    monkeypatch.setenv("RLCOURSE_QUICK", "1")
    quick = rlcourse.record_result("00", env_steps=1, wall_time_s=1, seed=0, score=0)
    assert quick != full and quick.name == "00_seed0_quick.json"
    assert json.loads(full.read_text())["metrics"] == {"score": 900.0}
    assert "| 00 | score: 900 | 60 s | 1,000 | not measured | 0 |" in results_table(read_results(tmp_path))


def test_quick_records_never_go_into_the_benchmarks_results_folder(tmp_path, monkeypatch, capsys):
    from rlcourse import results

    benchmark = tmp_path / "results"
    benchmark.mkdir()
    monkeypatch.setattr(results, "BENCHMARK_RESULTS", benchmark)
    monkeypatch.setenv("RLCOURSE_RUNS_DIR", str(tmp_path / "runs"))
    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(benchmark))
    monkeypatch.setenv("RLCOURSE_QUICK", "1")
    path = rlcourse.record_result("00", env_steps=1, wall_time_s=1, seed=0, score=0)
    assert list(benchmark.iterdir()) == []
    assert path.parent == tmp_path / "runs" / "results"
    assert "not to results/" in capsys.readouterr().out


def test_the_test_configuration_keeps_results_out_of_results():
    from rlcourse.paths import REPO_ROOT

    # conftest.py sets the folder outright, whatever the shell that started pytest exported.
    assert os.environ["RLCOURSE_RESULTS_DIR"] == str(REPO_ROOT / "runs" / "test_results")


@pytest.mark.parametrize("kind", ["file", "unwritable"])
def test_a_bad_results_folder_fails_at_the_first_budget_not_after_training(tmp_path, monkeypatch, kind):
    if kind == "file":
        target = tmp_path / "a_file"
        target.write_text("x")
    else:
        target = tmp_path / "locked"
        target.mkdir()
        target.chmod(0o500)
        if os.geteuid() == 0:  # root writes anywhere: make the write fail as it does for a learner

            def refuse(*args, **kwargs):
                raise PermissionError(13, "Permission denied")

            from rlcourse import results
            monkeypatch.setattr(results.tempfile, "TemporaryFile", refuse)
    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(target))
    with pytest.raises(rlcourse.ResultsError, match="RLCOURSE_RESULTS_DIR=.*(is a file|cannot be written)"):
        rlcourse.budget(quick=1, full=2)


def test_a_results_folder_inside_a_file_is_a_clear_error(tmp_path, monkeypatch):
    (tmp_path / "a_file").write_text("x")
    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(tmp_path / "a_file" / "results"))
    with pytest.raises(rlcourse.ResultsError, match="cannot be written to.*unset it"):
        rlcourse.budget(quick=1, full=2)


def test_nan_and_infinite_metrics_are_recorded_as_null(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(tmp_path))
    monkeypatch.delenv("RLCOURSE_QUICK", raising=False)
    rlcourse.record_result("03", env_steps=1, wall_time_s=1, seed=0, error_m=float("inf"), q=np.float32("nan"), ok=1.5)
    rlcourse.record_result("03", env_steps=1, wall_time_s=1, seed=1, error_m=0.5, q=float("nan"), ok=2.5)
    assert "error_m=inf" in capsys.readouterr().out
    text = (tmp_path / "03_seed0.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text)["metrics"] == {"error_m": None, "q": None, "ok": 1.5}
    table = results_table(read_results(tmp_path))
    assert "error_m: 0.5<br>ok: 2 (1.5 to 2.5)<br>q: n/a" in table
    [summary] = write_summaries(read_results(tmp_path), tmp_path)
    assert json.loads(summary.read_text())["metrics"]["error_m"]["median"] == 0.5


@pytest.mark.parametrize("seed", ["../../x", -3, 1.5, True, "0"])
def test_a_seed_that_is_not_a_non_negative_integer_is_refused(tmp_path, monkeypatch, seed):
    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(tmp_path))
    with pytest.raises(ValueError, match="seed must be a non-negative integer"):
        rlcourse.record_result("01", env_steps=1, wall_time_s=1, seed=seed, score=1)
    assert list(tmp_path.iterdir()) == [] and not (tmp_path.parent.parent / "x_seed.json").exists()


def test_a_negative_seed_variable_is_refused(monkeypatch):
    monkeypatch.setenv("RLCOURSE_SEED", "-1")
    with pytest.raises(ValueError, match="RLCOURSE_SEED='-1' is not a non-negative integer"):
        rlcourse.training_seed()


@pytest.mark.parametrize("content,message", [('{"lesson": "01", "seed"', "not a readable result record"),
                                             ('{"lesson": "01", "seed": 0}', "has no env_steps, wall_time_s, metrics"),
                                             ('[1, 2]', "has no lesson")])
def test_table_only_names_a_damaged_record(tmp_path, monkeypatch, capsys, content, message):
    from rlcourse.bench import main

    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(tmp_path))
    rlcourse.record_result("01", env_steps=1, wall_time_s=1, seed=0, score=1)  # a good record beside the bad one
    (tmp_path / "01_seed1.json").write_text(content)
    assert main(["--table-only", "--results-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "01_seed1.json" in err and message in err


def test_a_record_says_in_words_where_it_went(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(tmp_path))
    monkeypatch.setenv("RLCOURSE_QUICK", "1")
    path = rlcourse.record_result("00", env_steps=1, wall_time_s=1, seed=0, score=0)
    assert f"saved as a quick-mode record (never a benchmark number) in {path}" in capsys.readouterr().out


def test_the_headline_table_shows_each_lessons_numbers_against_its_target(tmp_path, monkeypatch):
    from rlcourse.bench import headline_table

    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(tmp_path))
    monkeypatch.delenv("RLCOURSE_QUICK", raising=False)
    for seed, success in [(0, 0.988), (1, 0.996), (2, 0.988)]:
        rlcourse.record_result("04", env_steps=1, wall_time_s=1, seed=seed, default_success=success,
                               default_collisions=0.0, hard_success=0.87, not_a_headline=5)
    table = headline_table(read_results(tmp_path))
    assert ("| 04 | default level: goals reached, 500 unseen layouts | >= 97% after 10 min | 98.8% (98.8% to 99.6%) "
            "| not measured | 0 1 2 |") in table
    assert "not_a_headline" not in table and "| 04 | hard level: goals reached | >= 85% within 20 min | 87% |" in table


def test_time_to_target_is_recorded_and_tabulated_over_seeds(tmp_path, monkeypatch):
    from rlcourse.bench import headline_table, lesson_summaries

    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(tmp_path))
    monkeypatch.delenv("RLCOURSE_QUICK", raising=False)
    for seed, (seconds, steps) in enumerate([(300.0, 1_000_000), (500.0, 2_000_000), (None, None)]):
        to_target = {} if seconds is None else dict(time_to_target_s=seconds, env_steps_to_target=steps)
        rlcourse.record_result("01", env_steps=3_000_000, wall_time_s=1200, seed=seed, eval_return=1.0,
                               target="eval_return >= 0", **to_target)
    records = read_results(tmp_path)
    assert records[0]["time_to_target_s"] == 300.0 and records[0]["env_steps_to_target"] == 1_000_000
    assert "time_to_target_s" not in records[2] and records[2]["target"] == "eval_return >= 0"
    expected = "400 s (300 to 500), 1,500,000 (1,000,000 to 2,000,000) env steps (2 of 3 seeds)"
    assert f"eval_return >= 0: {expected}" in results_table(records)
    assert "| 400 s (300 s to 500 s), 1.5M (1.0M to 2.0M) env steps (2 of 3 seeds) |" in headline_table(records)
    summary = lesson_summaries(records)["01"]["time_to_target"]
    assert summary["target"] == "eval_return >= 0" and summary["time_s"]["per_seed"] == {"0": 300.0, "1": 500.0,
                                                                                          "2": None}


def test_a_time_to_target_needs_its_target_and_both_numbers(tmp_path, monkeypatch):
    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(tmp_path))
    with pytest.raises(ValueError, match="give both"):
        rlcourse.record_result("01", env_steps=1, wall_time_s=1, seed=0, target="x >= 0", time_to_target_s=3.0)
    with pytest.raises(ValueError, match="needs the target"):
        rlcourse.record_result("01", env_steps=1, wall_time_s=1, seed=0, time_to_target_s=3.0, env_steps_to_target=9)


def test_a_text_metric_shows_each_distinct_value_once(tmp_path, monkeypatch):
    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(tmp_path))
    monkeypatch.delenv("RLCOURSE_QUICK", raising=False)
    for seed, best in enumerate(("64 envs", "64 envs", "256 envs")):
        rlcourse.record_result("05", env_steps=1, wall_time_s=1, seed=seed, best=best)
    assert "best: 64 envs, 256 envs |" in results_table(read_results(tmp_path))

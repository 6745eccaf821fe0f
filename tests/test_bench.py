"""The benchmark's entries: lesson notebooks, and scripts for what does not fit a lesson's budget (real Atari Pong)."""

import json
import re

import nbformat
import pytest

import rlcourse
from rlcourse import bench
from rlcourse.results import read_results


@pytest.fixture
def folders(tmp_path, monkeypatch):
    monkeypatch.setenv("RLCOURSE_RUNS_DIR", str(tmp_path / "runs"))
    (tmp_path / "results").mkdir()
    return tmp_path


def test_real_pong_is_an_entry_of_its_own_after_lesson_02():
    names = [bench._entry_name(entry) for entry in bench.benchmark_entries()]
    assert names.index("02-ale") == names.index("02_dqn_pong.ipynb") + 1
    assert names.index("01-ale") == names.index("01_policy_gradient_pong.ipynb") + 1
    assert bench.benchmark_entries(["02-ale"]) == ["02-ale"]
    assert [bench._entry_name(e) for e in bench.benchmark_entries(["02-ale", "01"])] == \
        ["01_policy_gradient_pong.ipynb", "02-ale"]
    with pytest.raises(SystemExit, match="No lesson '02-atari'.*02-ale"):
        bench.benchmark_entries(["02-atari"])


def test_the_default_seeds_are_ones_no_setting_was_tuned_on():
    """Issue 24: the README's records come from seeds tuning never saw, and the help says which seeds are whose."""
    parser = bench.make_parser()
    notebook = bench.lesson_notebooks(["00"])[0]
    assert bench.entry_seeds(notebook, bench.parse_arguments([]).seeds) == list(bench.FRESH_SEEDS)
    assert bench.entry_seeds("02-ale", None) == list(bench.FRESH_SEEDS)
    assert not set(bench.FRESH_SEEDS) & set(bench.TUNING_SEEDS)
    help_text = " ".join(parser.format_help().split())
    assert "default: 100 101 102" in help_text
    assert bench.entry_seeds(notebook, bench.parse_arguments(["--seeds", "3"]).seeds) == [3]


def test_a_lesson_tuned_on_some_fresh_seeds_defaults_to_seeds_of_its_own():
    """Lesson 01's entropy bonus was chosen on seeds 100-104: its benchmark runs on seeds after them by default,
    its script entry (01-ale, measured without the bonus) and every other lesson keep FRESH_SEEDS."""
    lesson01 = bench.lesson_notebooks(["01"])[0]
    own = bench.entry_seeds(lesson01, None)
    assert own == list(bench.OWN_FRESH_SEEDS["01"]) and min(own) > 104
    assert not set(own) & set(bench.TUNING_SEEDS)
    assert bench.entry_seeds(lesson01, None, quick=True) == own[:1]
    assert bench.entry_seeds(lesson01, [7]) == [7]
    assert bench.entry_seeds("01-ale", None) == list(bench.FRESH_SEEDS)
    assert "lesson 01: 105 106 107" in " ".join(bench.make_parser().format_help().split())


def test_quick_mode_tries_the_set_up_on_one_seed_unless_told_more():
    """``--quick`` is a try of the set-up: three quick runs of every lesson would only take three times as long."""
    notebook = bench.lesson_notebooks(["00"])[0]
    assert bench.entry_seeds(notebook, bench.parse_arguments(["--quick"]).seeds, quick=True) == [bench.FRESH_SEEDS[0]]
    assert bench.entry_seeds(notebook, bench.parse_arguments(["--quick", "--seeds", "5", "6"]).seeds, quick=True) == [5, 6]


def test_every_lesson_records_its_results_under_its_own_number():
    """A renumbered lesson must not go on writing (and overwriting) another lesson's records."""
    for path in bench.lesson_notebooks():
        code = "\n".join(cell.source for cell in nbformat.read(path, as_version=4).cells if cell.cell_type == "code")
        names = re.findall(r"record_result\(\s*\"([^\"]+)\"", code)
        assert names == [path.name[:2]], f"{path.name} calls record_result for lesson(s) {names}, not {path.name[:2]}"


def test_the_real_pong_entry_in_quick_mode_writes_its_record(folders, capsys):
    assert bench.main(["02-ale", "--seeds", "3", "--quick", "--results-dir", str(folders / "results")]) == 0
    assert "02-ale seed 3 done in" in capsys.readouterr().out
    record = json.loads((folders / "results" / "02-ale_seed3_quick.json").read_text())
    assert record["lesson"] == "02-ale" and record["seed"] == 3 and record["quick_mode"]
    assert record["metrics"]["game"] == "ale_pong" and record["metrics"]["eval_games"] == 1
    assert record["env_steps"] > 0 and record["target"].startswith("training games")
    assert (folders / "runs" / "bench" / "02-ale_seed3.log").exists()


def test_a_failing_script_entry_says_where_its_output_is(folders, monkeypatch, tmp_path):
    script = tmp_path / "broken.py"
    script.write_text("import sys\nprint('the reason it broke')\nsys.exit(3)\n")
    monkeypatch.setitem(bench.SCRIPT_ENTRIES, "02-broken", bench.ScriptEntry(str(script), (), ()))
    with pytest.raises(RuntimeError, match=r"(?s)exited with status 3; its output is in .*02-broken_seed0.log.*"
                                           r"the reason it broke"):
        bench.main(["02-broken", "--seeds", "0", "--quick", "--results-dir", str(folders / "results")])


def test_ray_is_refused_for_a_script_entry_in_words(folders):
    with pytest.raises(SystemExit, match="02-ale runs a script, which the benchmark runs only on this machine"):
        bench.main(["02-ale", "--ray", "--quick", "--results-dir", str(folders / "results")])


def test_a_relative_results_folder_means_the_same_folder_to_the_script(folders, monkeypatch, tmp_path):
    script = tmp_path / "where.py"
    script.write_text("import os\nprint('results in', os.environ['RLCOURSE_RESULTS_DIR'])\n")
    monkeypatch.setitem(bench.SCRIPT_ENTRIES, "02-where", bench.ScriptEntry(str(script), (), ()))
    monkeypatch.chdir(tmp_path)  # the script itself runs in the repository's root
    assert bench.main(["02-where", "--seeds", "0", "--quick", "--results-dir", "mine"]) == 0
    log = (tmp_path / "runs" / "bench" / "02-where_seed0.log").read_text()
    assert f"results in {tmp_path / 'mine'}" in log


def test_the_sites_start_page_shows_the_readmes_headline_table(tmp_path, monkeypatch):
    """Issue 40: the site's start page rewrites the README's table as the README has it (the headline table), not as
    the full table of every metric."""
    from rlcourse import site

    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(tmp_path))
    monkeypatch.delenv("RLCOURSE_QUICK", raising=False)
    for seed in (100, 101):
        rlcourse.record_result("01", env_steps=10, wall_time_s=5, seed=seed, eval_return=2.0 + seed - 100,
                               not_a_headline=7)
    readme = tmp_path / "README.md"
    readme.write_text(f"# title\n{bench.README_BEGIN}\nold\n{bench.README_END}\nrest\n")
    page = site.start_page(readme, tmp_path)
    assert bench.headline_table(read_results(tmp_path)) in page and "+2.5 (+2.0 to +3.0)" in page
    assert "old" not in page and "not_a_headline" not in page and page.endswith("rest\n")
    readme.write_text("# a README without the markers\n")
    assert site.start_page(readme, tmp_path) == "# a README without the markers\n"


def _summary(tmp_path, lesson, records):
    for seed, metrics in records.items():
        rlcourse.record_result(lesson, env_steps=1_000_000, wall_time_s=100, seed=seed, **metrics)
    bench.write_summaries(read_results(tmp_path), tmp_path)


def test_show_benchmark_reads_the_lessons_summary_and_shows_a_run_beside_it(tmp_path, monkeypatch):
    """Issue 40: a lesson's measured numbers come from results/NN.json through one helper."""
    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(tmp_path))
    monkeypatch.delenv("RLCOURSE_QUICK", raising=False)
    _summary(tmp_path, "01", {100: dict(eval_return=1.5, plain_eval_return=-20.0, target="x >= 0",
                                        time_to_target_s=300.0, env_steps_to_target=2_000_000),
                              101: dict(eval_return=4.0, plain_eval_return=-19.0, target="x >= 0")})
    text = bench.benchmark_text("01", results_dir=tmp_path, metrics={"plain_eval_return": ("plain", "signed")},
                                your_run={"eval_return": -0.5, "time_to_target": "not reached"})
    assert "2 full-budget runs on seeds no setting was tuned on (100, 101)" in text
    assert "(target >= 0 after 20 min): +2.8 (+1.5 to +4.0); your run: -0.5" in text
    assert "- plain: -19.5 (-20.0 to -19.0)" in text
    assert "300 s of training, 2.0M env steps (met in 1 of 2 runs); your run: not reached" in text
    assert "about 10,000 env steps a second on the benchmark's machine" in text


def test_show_benchmark_says_which_seeds_were_tuned_on_and_what_is_missing(tmp_path, monkeypatch):
    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(tmp_path))
    monkeypatch.delenv("RLCOURSE_QUICK", raising=False)
    _summary(tmp_path, "02-ale", {0: dict(eval_return=3.0), 1: dict(eval_return=5.0)})
    assert "the seeds its settings were tuned on (0, 1)" in bench.benchmark_text("02-ale", results_dir=tmp_path)
    missing = bench.benchmark_text("03", results_dir=tmp_path)
    assert "No benchmark numbers for 03 yet" in missing and "python -m rlcourse.bench 03" in missing
    (tmp_path / "04.json").write_text("{not json")
    broken = bench.benchmark_text("04", results_dir=tmp_path)
    assert "cannot be read" in broken and "--table-only" in broken

"""Issue 44, round two of "nothing lost": the training scripts keep earlier runs and the shipped experts, the site
builder never deletes what it did not write, and bad input to bench, the generator and the site builder is one line
that says what to fix (the generator's near-miss markers are in test_build_notebooks.py)."""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from rlcourse import bench, site
from rlcourse.checkpoints import OutputInUseError, refuse_earlier_run, run_lock
from rlcourse.paths import REPO_ROOT
from rlcourse.results import ResultsError, read_results

SCRIPTS = REPO_ROOT / "scripts"
pytestmark = [pytest.mark.filterwarnings("ignore::DeprecationWarning"),
              pytest.mark.filterwarnings("ignore::PendingDeprecationWarning")]


def script(name: str, *arguments: str, env: dict | None = None, timeout: int = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPTS / name), *arguments], capture_output=True, text=True,
                          timeout=timeout, env=None if env is None else dict(os.environ, **env))


def refused_in_words(result: subprocess.CompletedProcess, *words: str) -> None:
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr and all(word in result.stderr for word in words), result.stderr


def finished_process_id() -> int:
    process = subprocess.Popen([sys.executable, "-c", "pass"])
    process.wait()
    return process.pid


# ---- the shared rule: refuse an output that holds an earlier run; a lock while a run writes it ---------------------
def test_an_earlier_runs_files_are_refused_with_how_to_continue_or_overwrite(tmp_path):
    refuse_earlier_run("--out x", [tmp_path / "a.pt", tmp_path / "a.json"], instead="another --out")  # none there
    (tmp_path / "a.pt").write_text("weights")
    with pytest.raises(OutputInUseError, match=r"--out x: .*a.pt already exists \(an earlier run\)\. Continue that "
                                               r"run with --resume a.pt, choose another --out, or add --overwrite"):
        refuse_earlier_run("--out x", [tmp_path / "a.pt", tmp_path / "a.json"], instead="another --out",
                           resume="--resume a.pt")


def test_a_second_run_on_a_locked_output_refuses_and_a_killed_runs_lock_is_taken_over(tmp_path):
    lock = tmp_path / "run.lock"
    with run_lock(lock, "--out run"):
        assert lock.read_text().strip() == str(os.getpid())
        with pytest.raises(OutputInUseError, match=f"--out run: another run is writing there now .*process "
                                                   f"{os.getpid()}.*Wait for it to finish"):
            with run_lock(lock, "--out run"):
                pass
        assert lock.exists()  # the refused second run leaves the first one's lock alone
    assert not lock.exists()
    lock.write_text(f"{finished_process_id()}\n")  # left by a run that was killed (kill -9: no finally ran)
    with run_lock(lock, "--out run"):
        assert lock.read_text().strip() == str(os.getpid())
    assert not lock.exists()


# ---- item 2: train_reach.py NAME and train_nav.py --out refuse an earlier run -------------------------------------
def test_train_reach_refuses_a_name_that_holds_an_earlier_run(tmp_path):
    folder = tmp_path / "runs" / "reach_research"
    folder.mkdir(parents=True)
    (folder / "r0.pt").write_bytes(b"an hour of training")
    result = script("train_reach.py", "r0", "--env-steps", "64", "--envs", "2",
                    env={"RLCOURSE_RUNS_DIR": str(tmp_path / "runs")})
    refused_in_words(result, "NAME r0:", "r0.pt already exists (an earlier run)", "Choose another NAME",
                     "--overwrite")
    assert (folder / "r0.pt").read_bytes() == b"an hour of training"
    assert sorted(p.name for p in folder.iterdir()) == ["r0.pt"]  # no record, and the lock is gone


def test_train_nav_refuses_an_out_that_holds_an_earlier_run(tmp_path):
    out = tmp_path / "d0"
    out.mkdir()
    (out / "agent.pt").write_bytes(b"the curriculum's first stage")
    (out / "result.json").write_text("{}")
    result = script("train_nav.py", "--steps", "64", "--out", str(out))
    refused_in_words(result, f"--out {out}:", "agent.pt and", "result.json already exist (an earlier run)",
                     f"--init-from {out / 'agent.pt'} --out NEW_FOLDER", "--overwrite")
    assert (out / "agent.pt").read_bytes() == b"the curriculum's first stage"
    assert sorted(p.name for p in out.iterdir()) == ["agent.pt", "result.json"]


# ---- item 3: train_experts.py writes beside the shipped experts and never replaces a better one ------------------
def load_train_experts():
    spec = importlib.util.spec_from_file_location("train_experts", SCRIPTS / "train_experts.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def experts_copy(folder: Path) -> Path:
    """A copy of the shipped Hopper expert and its experts.json entry in ``folder`` (the repository's stay as they are)."""
    folder.mkdir()
    shutil.copy(REPO_ROOT / "rlcourse" / "experts" / "Hopper-v5.pt", folder / "Hopper-v5.pt")
    shipped = json.loads((REPO_ROOT / "rlcourse" / "experts" / "experts.json").read_text())
    (folder / "experts.json").write_text(json.dumps({"Hopper-v5": shipped["Hopper-v5"]}, indent=2) + "\n")
    return folder


def test_new_experts_go_beside_the_shipped_ones_unless_asked():
    experts = load_train_experts()
    assert experts.make_parser().parse_args(["Hopper-v5"]).output == REPO_ROOT / "runs" / "experts"
    with pytest.raises(ValueError, match=r"has no evaluation in .*experts.json.*add --replace"):
        experts.return_to_beat("Hopper-v5", REPO_ROOT / "rlcourse" / "experts" / "Hopper-v5.pt", {}, replace=False)
    assert experts.return_to_beat("Hopper-v5", REPO_ROOT / "rlcourse" / "experts" / "Hopper-v5.pt", {},
                                  replace=True) == float("-inf")


def test_a_corrupt_experts_json_is_refused_before_any_training(tmp_path):
    folder = experts_copy(tmp_path / "experts")
    weights = (folder / "Hopper-v5.pt").read_bytes()
    (folder / "experts.json").write_text('{"Hopper-v5": {"mean_return": 35')
    result = script("train_experts.py", "Hopper-v5", "--minutes", "0.02", "--eval-episodes", "1",
                    "--output", str(folder))
    refused_in_words(result, "experts.json is not readable (JSONDecodeError", "Nothing was trained")
    assert (folder / "Hopper-v5.pt").read_bytes() == weights and "env steps" not in result.stderr


def test_a_short_run_never_replaces_a_better_expert(tmp_path):
    """The issue's probe: --minutes 0.1 replaced the shipped expert (return 3569) with a 6-second agent (119)."""
    folder = experts_copy(tmp_path / "experts")
    before = {path.name: path.read_bytes() for path in folder.iterdir()}
    result = script("train_experts.py", "Hopper-v5", "--minutes", "0.02", "--eval-episodes", "1",
                    "--output", str(folder))
    assert result.returncode == 0, result.stderr
    assert "kept the expert in" in result.stdout and "Add --replace to replace it anyway" in result.stdout
    assert {path.name: path.read_bytes() for path in folder.iterdir()} == before


def test_the_shipped_experts_are_untouched_by_these_tests():
    changed = subprocess.run(["git", "status", "--porcelain", "rlcourse/experts"], cwd=REPO_ROOT,
                             capture_output=True, text=True)
    assert changed.returncode != 0 or changed.stdout == ""


# ---- item 4: two train_pong.py runs on the same --out at once: the second refuses at once ------------------------
def test_train_pong_refuses_an_out_another_run_is_writing(tmp_path):
    out = tmp_path / "run"
    (tmp_path / "run.lock").write_text(f"{os.getpid()}\n")  # a run that goes on: this test's own process
    result = script("train_pong.py", "--config", "plain", "--env-steps", "500", "--eval-games", "1", "--out", str(out))
    refused_in_words(result, f"--out {out}: another run is writing there now", f"process {os.getpid()}")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.lock"]


def test_two_train_pong_runs_on_the_same_out_at_once_keep_one_record(tmp_path):
    out = str(tmp_path / "run")
    command = [sys.executable, str(SCRIPTS / "train_pong.py"), "--config", "plain", "--env-steps", "500",
               "--eval-games", "1", "--out", out]
    runs = [subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    finished = [(run.wait(timeout=300), *run.communicate()) for run in runs]
    assert sorted(rc for rc, _, _ in finished) == [0, 2], finished
    [(_, _, refusal)] = [run for run in finished if run[0] == 2]
    assert "another run is writing there now" in refusal or "already exist (an earlier run)" in refusal, refusal
    record = json.loads((tmp_path / "run.json").read_text())
    assert len(record["eval_returns"]) == 1 and record["earlier_runs"] == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.json", "run.pt"]  # the lock went with its run


# ---- item 1: the site builder never deletes what it did not write ---------------------------------------------------
@pytest.fixture
def fake_sphinx(monkeypatch):
    """Sphinx replaced by a stand-in that writes two pages: the tests are about where the build goes."""
    import sphinx.cmd.build

    def build_main(args):
        html = Path(args[args.index("-d") - 1])
        (html / "notebooks").mkdir(parents=True)
        (html / "index.html").write_text("<p>start</p>")
        (html / "notebooks" / "00_tour.html").write_text("<p>lesson</p>")
        return 0

    monkeypatch.setattr(sphinx.cmd.build, "build_main", build_main)


def build(output: Path, executed: Path) -> dict:
    return site.build(output, executed_dir=executed, lessons=["00"], results_dir=None)


def test_the_site_refuses_a_folder_it_did_not_build_and_leaves_it_as_it_was(tmp_path, fake_sphinx, capsys):
    mine = tmp_path / "thesis"
    (mine / "chapters").mkdir(parents=True)
    (mine / "chapters" / "one.tex").write_text("a year of work")
    with pytest.raises(site.SiteError, match=r"holds files the site builder did not write \(chapters/one.tex\)"):
        build(mine, tmp_path / "executed")
    assert site.main(["--output", str(mine), "--lessons", "00", "--executed", str(tmp_path / "executed")]) == 2
    assert "error: --output" in capsys.readouterr().err
    assert (mine / "chapters" / "one.tex").read_text() == "a year of work"
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(site.SiteError, match="is a file, not a folder"):
        build(tmp_path / "notes.txt", tmp_path / "executed")
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_an_earlier_site_build_is_replaced_but_not_files_added_to_it(tmp_path, fake_sphinx):
    output = tmp_path / "site"
    build(output, tmp_path / "executed")
    assert (output / "index.html").is_file() and "notebooks/00_tour.html" in (output / site.MANIFEST).read_text()
    (output / "index.html").write_text("an older build's page")
    build(output, tmp_path / "executed")  # an earlier build: swapped for the new one
    assert (output / "index.html").read_text() == "<p>start</p>"
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no staging or old folder left
    (output / "notebooks" / "my_notes.md").write_text("written into the site folder by hand")
    with pytest.raises(site.SiteError, match=r"is an earlier site build, but holds files the site did not write "
                                             r"\(notebooks/my_notes.md\)"):
        build(output, tmp_path / "executed")
    assert (output / "notebooks" / "my_notes.md").read_text() == "written into the site folder by hand"


def test_a_site_built_before_the_manifest_is_named_as_such(tmp_path):
    output = tmp_path / "site"
    (output / "_static").mkdir(parents=True)
    (output / "index.html").write_text("<p>old</p>")
    (output / "_static" / "rlcourse.css").write_text("video {}")
    with pytest.raises(site.SiteError, match=rf"looks like a site built before .*rm -r {output}"):
        site.check_output(output)


# ---- item 13: one line each that says what to fix -------------------------------------------------------------------
def test_the_site_builder_names_a_bad_executed_notebook_and_how_to_make_it_again(tmp_path, capsys):
    executed = tmp_path / "executed"
    executed.mkdir()
    (executed / "00_tour_seed0.ipynb").write_text('{"cells": [ half a notebook')
    assert site.main(["--output", str(tmp_path / "site"), "--lessons", "00", "--executed", str(executed)]) == 2
    err = capsys.readouterr().err
    assert "00_tour_seed0.ipynb is not a readable executed notebook (NotJSONError" in err
    assert "python -m rlcourse.bench 00 --seeds 0" in err and "Traceback" not in err
    assert not (tmp_path / "site").exists()


@pytest.mark.parametrize("arguments,message", [
    (["--jobs", "0"], "--jobs must be at least 1, got 0"),
    (["--seeds", "-1"], "--seeds -1: a training seed is a non-negative integer"),
    (["--timeout", "0"], "--timeout must be at least 1"),
    (["--cpus-per-run", "0"], "--cpus-per-run must be at least 1"),
])
def test_bench_refuses_values_no_run_could_use_before_running(arguments, message, capsys):
    with pytest.raises(SystemExit) as stop:
        bench.main(["00", "--quick", *arguments])
    assert stop.value.code == 2 and message in capsys.readouterr().err


def test_bench_refuses_a_results_dir_that_is_a_file(tmp_path, capsys):
    (tmp_path / "results").write_text("not a folder")
    with pytest.raises(SystemExit) as stop:
        bench.main(["--table-only", "--results-dir", str(tmp_path / "results")])
    assert stop.value.code == 2 and "is a file, not a folder" in capsys.readouterr().err


def test_a_record_whose_metrics_is_a_list_is_named_in_one_line(tmp_path, capsys):
    record = {"lesson": "00", "seed": 0, "env_steps": 10, "wall_time_s": 1.0, "metrics": [1.0, 2.0]}
    (tmp_path / "00_seed0.json").write_text(json.dumps(record))
    with pytest.raises(ResultsError, match=r"00_seed0.json is not a result record .*metrics is a list, not an object"):
        read_results(tmp_path)
    assert bench.main(["--table-only", "--results-dir", str(tmp_path)]) == 2
    assert "Run that lesson and seed again, or delete the file" in capsys.readouterr().err
    record.update(metrics={"score": [1.0]}, seed="0")
    (tmp_path / "00_seed0.json").write_text(json.dumps(record))
    with pytest.raises(ResultsError, match=r"seed is '0', not a non-negative integer; metrics score is not a number"):
        read_results(tmp_path)


def test_the_committed_records_are_all_valid():
    assert read_results(REPO_ROOT / "results")

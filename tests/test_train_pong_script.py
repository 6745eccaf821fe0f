"""scripts/train_pong.py from a terminal: weights saved as it trains, a resume from them, clear errors."""

import json
import subprocess
import sys

from rlcourse.paths import REPO_ROOT

SCRIPT = REPO_ROOT / "scripts" / "train_pong.py"


def train_pong(*arguments: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *arguments], capture_output=True, text=True, timeout=300)


def test_a_run_saves_its_weights_and_a_second_run_resumes_from_them(tmp_path):
    first = train_pong("--config", "dqn", "--env-steps", "3000", "--eval-games", "1", "--out", str(tmp_path / "a"))
    assert first.returncode == 0, first.stderr
    assert (tmp_path / "a.pt").exists() and json.loads((tmp_path / "a.json").read_text())["resumed_from"] is None
    second = train_pong("--config", "dqn", "--env-steps", "1000", "--eval-games", "1", "--resume", str(tmp_path / "a.pt"),
                        "--checkpoint-minutes", "0.001", "--out", str(tmp_path / "b"))
    assert second.returncode == 0, second.stderr
    record = json.loads((tmp_path / "b.json").read_text())
    assert record["resumed_from"] == str(tmp_path / "a.pt")
    assert record["config"]["epsilon_start"] == record["config"]["epsilon_end"]  # a trained Q explores little


def test_a_resume_from_something_else_is_a_clear_error_before_any_training(tmp_path):
    (tmp_path / "notes.pt").write_text("not weights")
    result = train_pong("--config", "dqn", "--env-steps", "1000", "--resume", str(tmp_path / "notes.pt"),
                        "--out", str(tmp_path / "c"))
    assert result.returncode == 2 and f"--resume {tmp_path / 'notes.pt'}" in result.stderr
    assert "Traceback" not in result.stderr and not (tmp_path / "c.json").exists()
    result = train_pong("--config", "dqn", "--checkpoint-minutes", "0", "--out", str(tmp_path / "d"))
    assert result.returncode == 2 and "--checkpoint-minutes must be more than 0" in result.stderr


def test_an_earlier_run_is_never_overwritten_unless_asked_and_a_resume_in_place_keeps_its_record(tmp_path):
    out = str(tmp_path / "run")
    first = train_pong("--config", "plain", "--env-steps", "500", "--eval-games", "1", "--out", out)
    assert first.returncode == 0, first.stderr
    weights_before = (tmp_path / "run.pt").read_bytes()
    again = train_pong("--config", "plain", "--env-steps", "500", "--eval-games", "1", "--out", out)
    assert again.returncode == 2 and "already exist (an earlier run)" in again.stderr
    assert f"--resume {out}.pt --out {out}" in again.stderr and "Traceback" not in again.stderr
    assert (tmp_path / "run.pt").read_bytes() == weights_before
    resumed = train_pong("--config", "plain", "--env-steps", "500", "--eval-games", "1", "--resume", out + ".pt",
                         "--out", out)
    assert resumed.returncode == 0, resumed.stderr
    record = json.loads((tmp_path / "run.json").read_text())
    assert record["resumed_from"] == out + ".pt" and len(record["earlier_runs"]) == 1
    assert record["earlier_runs"][0]["resumed_from"] is None and len(record["earlier_runs"][0]["eval_returns"]) == 1
    replaced = train_pong("--config", "plain", "--env-steps", "500", "--eval-games", "1", "--out", out, "--overwrite")
    assert replaced.returncode == 0, replaced.stderr
    assert json.loads((tmp_path / "run.json").read_text())["earlier_runs"] == []

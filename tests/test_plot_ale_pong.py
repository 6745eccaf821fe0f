"""scripts/plot_ale_pong.py: real Pong's curves from train_pong.py's outputs, and a clear error for anything else."""

import json
import subprocess
import sys

from rlcourse.paths import REPO_ROOT

SCRIPT = REPO_ROOT / "scripts" / "plot_ale_pong.py"


def fake_run(path, seed):
    history = {"env_steps": [20_000, 40_000, 60_000], "wall_time_s": [10.0, 20.0, 30.0], "games": [0, 16, 40],
               "mean_return": [float("nan"), -20.5, -19.0]}
    path.write_text(json.dumps({"seed": seed, "eval_mean": -21.0, "history": history}))  # NaN as train_pong writes it
    return path


def test_it_writes_the_figure_and_the_curves(tmp_path):
    runs = [fake_run(tmp_path / f"seed{seed}.json", seed) for seed in (1, 0)]
    subprocess.run([sys.executable, SCRIPT, *map(str, runs), "--out", str(tmp_path / "curves")], check=True,
                   capture_output=True)
    assert (tmp_path / "curves.png").read_bytes().startswith(b"\x89PNG")
    curves = json.loads((tmp_path / "curves.json").read_text())  # strict JSON: no NaN
    assert list(curves) == ["dqn_seed0", "dqn_seed1"] and curves["dqn_seed0"]["mean_return"] == [None, -20.5, -19.0]


def test_reinforce_runs_are_told_apart_from_dqn_runs(tmp_path):
    dqn_run = fake_run(tmp_path / "dqn.json", 0)
    pg_run = fake_run(tmp_path / "pg.json", 0)
    pg_run.write_text(json.dumps(json.loads(pg_run.read_text()) | {"config_name": "improved"}))
    older_pg_run = fake_run(tmp_path / "older.json", 1)  # written before train_pong.py named its config
    older_pg_run.write_text(json.dumps(json.loads(older_pg_run.read_text()) | {"config": {"value_baseline": True}}))
    subprocess.run([sys.executable, SCRIPT, str(pg_run), str(dqn_run), str(older_pg_run), "--out",
                    str(tmp_path / "curves")], check=True, capture_output=True)
    assert list(json.loads((tmp_path / "curves.json").read_text())) == ["dqn_seed0", "reinforce_seed0",
                                                                        "reinforce_seed1"]


def test_a_file_that_is_not_a_run_is_named_in_the_error(tmp_path):
    wrong = tmp_path / "record.json"
    wrong.write_text(json.dumps({"lesson": "02-ale", "seed": 0}))  # a benchmark record, not train_pong's output
    result = subprocess.run([sys.executable, SCRIPT, str(wrong), "--out", str(tmp_path / "curves")],
                            capture_output=True, text=True)
    assert result.returncode != 0 and "record.json is not what scripts/train_pong.py writes" in result.stderr
    assert "Traceback" not in result.stderr and not (tmp_path / "curves.png").exists()

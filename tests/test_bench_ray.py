"""The benchmark on Ray: a lesson x seed as a Ray task on a local instance files the same record as a local run.

Ray starts its own instance on this machine (no dashboard), runs lesson 00 in quick mode as one
task, and the record and executed notebook come back into the caller's results and runs folders.
"""

import json

import pytest

from rlcourse import bench

pytest.importorskip("ray")

COMPARED = ("lesson", "seed", "quick_mode", "env_steps", "metrics")  # wall times and dates differ by run


@pytest.fixture
def folders(tmp_path, monkeypatch):
    monkeypatch.setenv("RLCOURSE_RUNS_DIR", str(tmp_path / "runs"))
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    local, on_ray = tmp_path / "local", tmp_path / "ray"
    local.mkdir()
    on_ray.mkdir()
    return tmp_path, local, on_ray


def test_lesson_00_through_ray_brings_back_the_record_a_local_run_makes(folders, monkeypatch, capsys):
    tmp_path, local, on_ray = folders
    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(local))  # the local run's kernel writes here
    assert bench.main(["00", "--seeds", "1", "--quick", "--results-dir", str(local)]) == 0
    monkeypatch.setenv("RLCOURSE_RESULTS_DIR", str(on_ray))
    assert bench.main(["00", "--seeds", "1", "--quick", "--ray", "--cpus-per-run", "1", "--results-dir",
                       str(on_ray)]) == 0
    printed = capsys.readouterr().out
    assert "1 runs sent to Ray" in printed and "00_tour.ipynb seed 1 done in" in printed
    [local_record] = list(local.glob("00_seed1_quick.json"))
    [ray_record] = list(on_ray.glob("00_seed1_quick.json"))
    local_values, ray_values = json.loads(local_record.read_text()), json.loads(ray_record.read_text())
    assert {k: local_values[k] for k in COMPARED} == {k: ray_values[k] for k in COMPARED}
    executed = tmp_path / "runs" / "bench" / "00_tour_seed1.ipynb"
    assert executed.exists() and '"outputs"' in executed.read_text()


def test_an_unreachable_cluster_gives_a_clear_error(folders, monkeypatch):
    monkeypatch.setenv("RAY_ADDRESS", "127.0.0.1:1")
    with pytest.raises(SystemExit, match="Could not reach the Ray cluster at '127.0.0.1:1'"):
        bench.main(["00", "--seeds", "0", "--quick", "--ray", "--results-dir", str(folders[2])])

"""MuJoCo's warnings reach Python and leave no MUJOCO_LOG.TXT behind."""

import gymnasium as gym
import pytest

import rlcourse


def test_a_mujoco_warning_is_a_python_warning_and_writes_no_log_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.warns(rlcourse.MujocoWarning, match="settotalmass"):
        gym.make("HalfCheetah-v5")  # its model uses a deprecated compiler attribute
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()

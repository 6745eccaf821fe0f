"""MuJoCo's warnings reach Python and leave no MUJOCO_LOG.TXT behind; known notices about Gymnasium's models stay quiet."""

import logging
import warnings

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import rlcourse


def test_a_mujoco_warning_is_a_python_warning_and_writes_no_log_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><joint type='slide'/><geom size='0.1'/></body></worldbody></mujoco>")
    data = mujoco.MjData(model)
    data.qvel[:] = np.nan  # an unstable simulation: MuJoCo warns and resets
    with pytest.warns(rlcourse.MujocoWarning, match="MuJoCo: Nan, Inf or huge value"):
        mujoco.mj_step(model, data)
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_halfcheetahs_deprecated_attribute_is_logged_not_shown(tmp_path, monkeypatch, caplog):
    # lesson 06's pink box: gymnasium's half_cheetah.xml sets compiler settotalmass, which MuJoCo deprecates
    monkeypatch.chdir(tmp_path)
    with warnings.catch_warnings(record=True) as caught, caplog.at_level(logging.DEBUG, logger="rlcourse.mujoco"):
        warnings.simplefilter("always")
        gym.make("HalfCheetah-v5").close()
    assert not [w for w in caught if "settotalmass" in str(w.message)], [str(w.message) for w in caught]
    assert any("settotalmass" in record.getMessage() for record in caplog.records)
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()

"""What every course env does with input it cannot use: a clear error, the same in all of them."""

import numpy as np
import pytest

import rlcourse  # noqa: F401  (sets MUJOCO_GL before mujoco loads)
from rlcourse.envs.arm_reach import ArmReachEnv, ArmReachVectorEnv
from rlcourse.envs.diff_drive_nav import DiffDriveNavEnv, DiffDriveNavVectorEnv
from rlcourse.envs.pixel_pong import PixelPongEnv
from rlcourse.envs.quadrotor_hover import QuadrotorHoverEnv

SINGLE_ENVS = [PixelPongEnv, QuadrotorHoverEnv, DiffDriveNavEnv, ArmReachEnv]


@pytest.mark.parametrize("env_class", SINGLE_ENVS, ids=lambda c: c.__name__)
def test_render_before_reset_is_an_error_in_every_env(env_class):
    kwargs = {"render_mode": "rgb_array"}
    if env_class is not PixelPongEnv:
        kwargs.update(width=64, height=48)
    env = env_class(**kwargs)
    with pytest.raises(RuntimeError, match=r"call reset\(\) before render\(\)"):
        env.render()
    env.reset(seed=0)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.any()  # a real frame once reset, not a black one
    env.close()


@pytest.mark.parametrize("vector_class", [DiffDriveNavVectorEnv, ArmReachVectorEnv], ids=lambda c: c.__name__)
@pytest.mark.parametrize("num_envs", [2.5, True, "4", 0, -1, None])
def test_num_envs_must_be_a_positive_int(vector_class, num_envs):
    with pytest.raises(ValueError, match=f"num_envs must be a whole number of at least 1 \\(an int\\), got {num_envs!r}"):
        vector_class(num_envs=num_envs, nthread=1)


@pytest.mark.parametrize("vector_class", [DiffDriveNavVectorEnv, ArmReachVectorEnv], ids=lambda c: c.__name__)
def test_num_envs_takes_python_and_numpy_ints(vector_class):
    for num_envs in (3, np.int64(3)):
        envs = vector_class(num_envs=num_envs, nthread=1)
        assert envs.num_envs == 3 and type(envs.num_envs) is int
        envs.close()
    with pytest.raises(ValueError, match="nthread must be a whole number of at least 0"):
        vector_class(num_envs=2, nthread=1.5)


@pytest.mark.parametrize("env_class", SINGLE_ENVS + [DiffDriveNavVectorEnv, ArmReachVectorEnv], ids=lambda c: c.__name__)
def test_an_unknown_reset_option_is_an_error_in_every_env(env_class):
    env = env_class(num_envs=2, nthread=1) if env_class in (DiffDriveNavVectorEnv, ArmReachVectorEnv) else env_class()
    with pytest.raises(ValueError, match=rf"{env_class.__name__}.reset: unknown option\(s\) 'layuot'"):
        env.reset(seed=0, options={"layuot": None})  # a typo is not silently ignored
    with pytest.raises(TypeError, match="options must be a dict"):
        env.reset(seed=0, options=["layout"])
    env.reset(seed=0, options={})  # no options, as Gymnasium's env checker passes them
    env.reset(seed=0, options=None)
    env.close()


@pytest.mark.parametrize("layout", ["bogus", {"obstacles": {}}, 3])
def test_diff_drive_nav_says_what_a_layout_option_must_be(layout):
    env = DiffDriveNavEnv()
    with pytest.raises(TypeError, match=r"option 'layout' must be a Layout, got"):
        env.reset(seed=0, options={"layout": layout})
    obs, _ = env.reset(seed=0, options={"layout": None})  # None: draw one, as without the option
    assert obs.shape == env.observation_space.shape

"""Checks of rlcourse/QuadrotorHover-v0 and its PD baseline: Gymnasium's contract, seeding, physics, rewards, endings."""

import rlcourse  # noqa: F401,I001  (first: sets MUJOCO_GL before mujoco loads; registers rlcourse/QuadrotorHover-v0)

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from rlcourse.algos.hover_controller import HoverController
from rlcourse.envs.quadrotor_hover import (
    ANGULAR_VELOCITY,
    LINEAR_VELOCITY,
    POSITION_ERROR,
    ROTATION,
    QuadrotorHoverEnv,
    allocation_matrix,
    evaluate_hover,
    hover_reward,
    motor_thrust,
    yaw_pitch_roll_quaternion,
)

STILL = dict(start_position_noise=0.0, start_velocity_noise=0.0, start_tilt_degrees=0.0, start_spin_noise=0.0)
REWARD_TERMS = ("alive", "distance", "speed", "spin", "energy")


@pytest.mark.filterwarnings("ignore:.*Box observation space (minimum|maximum) value is")  # velocities are unbounded
def test_passes_the_gymnasium_env_checker():
    env = gym.make("rlcourse/QuadrotorHover-v0").unwrapped
    check_env(env, skip_render_check=True)
    assert env.observation_space.shape == (18,)
    assert env.action_space.shape == (4,)
    assert env.mass == pytest.approx(0.8)
    assert env.max_thrust == pytest.approx(2 * env.hover_thrust)  # thrust-to-weight 2
    assert env.arm_length == pytest.approx(0.1414, abs=1e-3)
    assert env.dt == pytest.approx(0.01)  # 100 Hz


def test_same_seed_same_trajectory_and_another_seed_another_start():
    def run(seed):
        env = QuadrotorHoverEnv()
        observations = [env.reset(seed=seed)[0]]
        for action in np.random.default_rng(0).uniform(-0.2, 0.2, size=(30, 4)):
            observations.append(env.step(action)[0])
        return np.array(observations)

    np.testing.assert_array_equal(run(3), run(3))
    assert not np.allclose(run(3)[0], run(4)[0])


def test_the_start_is_drawn_within_the_documented_ranges():
    env = QuadrotorHoverEnv(observation_frame="world")
    for seed in range(20):
        obs, info = env.reset(seed=seed)
        assert np.all(np.abs(obs[POSITION_ERROR]) <= 0.3 + 1e-6)
        assert info["position_error"] == pytest.approx(np.linalg.norm(obs[POSITION_ERROR]), rel=1e-5)
        assert obs[ROTATION][8] >= np.cos(np.radians(15)) ** 2 - 1e-6  # R[2, 2] = cos(roll) cos(pitch)
        assert np.all(np.abs(obs[LINEAR_VELOCITY]) <= 0.3 + 1e-6)
        assert np.all(np.abs(obs[ANGULAR_VELOCITY]) <= 0.5 + 1e-6)
        np.testing.assert_allclose(obs[ROTATION].reshape(3, 3), env.rotation(), atol=1e-6)


def test_body_and_world_frame_observations_are_the_same_vectors_in_other_axes():
    body, world = QuadrotorHoverEnv(), QuadrotorHoverEnv(observation_frame="world")
    b, _ = body.reset(seed=5)
    w, _ = world.reset(seed=5)
    rotation = w[ROTATION].reshape(3, 3).astype(np.float64)
    np.testing.assert_allclose(rotation @ b[POSITION_ERROR], w[POSITION_ERROR], atol=1e-6)
    np.testing.assert_allclose(rotation @ b[LINEAR_VELOCITY], w[LINEAR_VELOCITY], atol=1e-6)
    np.testing.assert_array_equal(b[ANGULAR_VELOCITY], w[ANGULAR_VELOCITY])
    np.testing.assert_allclose(w[POSITION_ERROR], world.target - world.position(), atol=1e-6)


def test_a_wrong_action_shape_is_a_clear_error():
    env = QuadrotorHoverEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(4,\)"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([0.0, np.nan, 0.0, 0.0]))


def test_action_zero_is_hover_thrust_and_keeps_the_drone_still():
    env = QuadrotorHoverEnv(**STILL)
    env.reset(seed=0)
    start = env.position()
    for _ in range(200):  # 2 s
        obs, reward, terminated, truncated, info = env.step(np.zeros(4))
    assert not terminated
    np.testing.assert_allclose(info["thrust"], np.full(4, 0.8 * 9.81 / 4))
    np.testing.assert_allclose(env.position(), start, atol=1e-6)
    np.testing.assert_allclose(obs[LINEAR_VELOCITY], 0.0, atol=1e-6)
    assert reward == pytest.approx(1.0)  # alive, on target, still, no energy


def test_motor_thrust_maps_minus_one_zero_one_to_off_hover_max():
    np.testing.assert_allclose(motor_thrust(np.array([-1.0, 0.0, 1.0, 3.0]), 1.962), [0.0, 1.962, 3.924, 3.924])


def test_the_allocation_matrix_is_what_the_physics_does():
    env = QuadrotorHoverEnv(**STILL)
    env.reset(seed=0)
    thrusts = np.array([2.2, 1.7, 1.9, 2.05])
    env.data.ctrl[:] = thrusts
    mujoco.mj_forward(env.model, env.data)
    total, *torque = allocation_matrix(env.model) @ thrusts
    # level and at rest: body frame = world frame, so the body's angular acceleration is J^-1 torque
    np.testing.assert_allclose(env.data.qacc[3:6], np.array(torque) / env.inertia, rtol=1e-6)
    assert env.data.qacc[2] == pytest.approx(total / env.mass - 9.81)
    # front rotors up pitches the nose up (negative pitch about the body's y axis)
    assert (allocation_matrix(env.model) @ [1, 0, 1, 0])[2] < 0
    # the counter-clockwise pair (0, 1) faster yaws the body clockwise
    assert (allocation_matrix(env.model) @ [1, 1, 0, 0])[3] < 0


def test_reward_terms_are_in_info_and_sum_to_the_reward():
    env = QuadrotorHoverEnv()
    env.reset(seed=1)
    obs, reward, terminated, truncated, info = env.step(np.array([0.3, -0.2, 0.1, 0.0]))
    assert reward == pytest.approx(sum(info[f"reward_{name}"] for name in REWARD_TERMS))
    assert info["reward_alive"] == 1.0
    assert info["reward_distance"] == pytest.approx(-0.5 * info["position_error"])
    assert info["reward_energy"] == pytest.approx(-0.1 * np.mean(np.square([0.3, -0.2, 0.1, 0.0])))
    assert info["crash"] is False and info["crash_cause"] == "" and info["is_success"] is True
    terms = hover_reward(0.2, 1.0, 2.0, np.ones(4), alive_reward=1.0, distance_weight=0.5, speed_weight=0.05,
                         spin_weight=0.02, energy_weight=0.1)
    assert terms == pytest.approx({"alive": 1.0, "distance": -0.1, "speed": -0.05, "spin": -0.04, "energy": -0.1})


def test_motors_off_is_a_crash_on_the_floor():
    env = QuadrotorHoverEnv(**STILL)
    env.reset(seed=0)
    for step in range(200):  # noqa: B007 (step is read after the loop)
        obs, reward, terminated, truncated, info = env.step(-np.ones(4))
        if terminated:
            break
    assert terminated and not truncated
    assert info["crash"] and info["crash_cause"] == "floor" and not info["is_success"]
    assert step == pytest.approx(42, abs=2)  # free fall from 1 m to 0.1 m: sqrt(2 * 0.9 / 9.81) = 0.43 s


def test_upside_down_is_a_flip_and_far_away_leaves_the_arena():
    env = QuadrotorHoverEnv(**STILL)
    env.reset(seed=0)
    env.data.qpos[3:7] = yaw_pitch_roll_quaternion(0.0, 0.0, np.radians(120))
    _, _, terminated, _, info = env.step(np.zeros(4))
    assert terminated and info["crash_cause"] == "flip"
    env.reset(seed=0)
    env.data.qpos[0] += 2.5
    _, _, terminated, _, info = env.step(np.zeros(4))
    assert terminated and info["crash_cause"] == "arena"


def test_truncation_after_max_episode_steps():
    env = QuadrotorHoverEnv(max_episode_steps=5, **STILL)
    env.reset(seed=0)
    ends = [env.step(np.zeros(4))[2:4] for _ in range(5)]
    assert ends == [(False, False)] * 4 + [(False, True)]


@pytest.mark.parametrize("frame", ["body", "world"])
def test_the_pd_baseline_hovers_without_a_crash(frame):
    env = gym.make("rlcourse/QuadrotorHover-v0", observation_frame=frame)
    result = evaluate_hover(env, HoverController(env), episodes=3, seed=123)
    assert result.crashes == 0 and result.success_rate == 1.0
    assert result.lengths == [1000, 1000, 1000]
    assert result.mean_final_error < 0.02
    assert result.mean_return > 950  # of at most 1000


def test_a_crash_before_settling_counts_as_infinite_error():
    env = QuadrotorHoverEnv()
    result = evaluate_hover(env, lambda obs: -np.ones(4, dtype=np.float32), episodes=2, seed=0)
    assert result.crashes == 2 and result.success_rate == 0.0
    assert result.mean_final_error == np.inf


@pytest.mark.parametrize("camera", ["chase", "side"])
def test_renders_frames_from_both_cameras(camera):
    env = QuadrotorHoverEnv(render_mode="rgb_array", camera=camera, width=64, height=48)
    env.reset(seed=0)
    frame = env.render()
    env.close()
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8
    assert frame.std() > 1  # not a blank image


def test_a_crashed_evaluation_says_crashed_and_its_real_settle_time():
    env = QuadrotorHoverEnv()
    result = evaluate_hover(env, lambda obs: -np.ones(4, dtype=np.float32), episodes=1, seed=0, settle_seconds=2.5)
    assert result.error_text() == "crashed"
    assert "position error crashed over the last 2.5 s" in str(result) and "inf" not in str(result)
    steady = evaluate_hover(env, HoverController(env), episodes=1, seed=0, settle_seconds=2.5)
    assert steady.error_text().endswith(" m") and "over the last 2.5 s" in str(steady)

"""Checks of rlcourse/ArmReach-v0 and its batched form: Gymnasium's contract, seeding, the batch, the pieces, the baseline."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

import rlcourse  # noqa: F401  (sets MUJOCO_GL, registers rlcourse/ArmReach-v0)
from rlcourse.algos.reach_controller import DampedLeastSquaresController
from rlcourse.envs.arm_reach import (
    ACTION_SCALE,
    DOWN,
    HOME,
    OBSERVATION_SIZE,
    TARGET_BOX,
    TARGET_YAW,
    TASKS,
    ArmReachEnv,
    ArmReachVectorEnv,
    ReachFunctions,
    RewardWeights,
    batched_rollout,
    evaluate_reach,
    joint_actions,
    joint_targets,
    orientation_error,
    reach_observations,
    reach_reward,
    reach_success,
    sample_target,
    yaw_matrix,
)

LOW = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
HIGH = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])


@pytest.mark.filterwarnings("ignore:.*Box observation space (minimum|maximum) value is")  # velocities are unbounded
@pytest.mark.parametrize("task", TASKS)
def test_passes_the_gymnasium_env_checker(task):
    env = gym.make("rlcourse/ArmReach-v0", task=task).unwrapped
    check_env(env, skip_render_check=True)
    assert env.observation_space.shape == (OBSERVATION_SIZE[task],)
    assert env.action_space.shape == (7,)
    np.testing.assert_allclose(env.joint_low, LOW)
    np.testing.assert_allclose(env.joint_high, HIGH)


def test_home_pose_puts_the_gripper_where_the_panda_has_it():
    env = ArmReachEnv()
    env.reset(seed=0)
    env.data.qpos[:] = HOME
    import mujoco

    mujoco.mj_kinematics(env.model, env.data)
    # the Panda's "ready" pose: tool centre point 0.307 m ahead, 0.487 m up, pointing down
    np.testing.assert_allclose(env.data.site_xpos[env.site], [0.307, 0.0, 0.487], atol=2e-3)
    np.testing.assert_allclose(env.data.site_xmat[env.site].reshape(3, 3), DOWN, atol=1e-3)


def test_same_seed_same_trajectory_and_another_seed_another_target():
    def run(seed):
        env = ArmReachEnv(task="pose")
        obs, _ = env.reset(seed=seed)
        actions = np.random.default_rng(1).uniform(-1, 1, (30, 7))
        return np.stack([obs] + [env.step(a)[0] for a in actions])

    np.testing.assert_array_equal(run(5), run(5))
    assert not np.allclose(run(5)[0], run(6)[0])


@pytest.mark.parametrize("task", TASKS)
def test_vector_env_follows_the_single_envs_bit_for_bit_through_an_autoreset(task):
    n = 3
    envs = ArmReachVectorEnv(n, nthread=1, task=task)
    singles = [ArmReachEnv(task=task) for _ in range(n)]
    obs, _ = envs.reset(seed=11)
    np.testing.assert_array_equal(obs, np.stack([e.reset(seed=11 + i)[0] for i, e in enumerate(singles)]))
    rng = np.random.default_rng(0)
    ended_once = False
    for _ in range(230):  # past the 200-step truncation
        actions = rng.uniform(-1.2, 1.2, (n, 7)).astype(np.float32)
        obs, reward, terminated, truncated, info = envs.step(actions)
        outs = [e.step(actions[i]) for i, e in enumerate(singles)]
        expected_obs = np.stack([o[0] for o in outs])
        np.testing.assert_array_equal(reward, np.array([o[1] for o in outs]))
        np.testing.assert_array_equal(truncated, np.array([o[3] for o in outs]))
        assert not terminated.any()
        if truncated.any():
            ended_once = True
            np.testing.assert_array_equal(np.stack(info["final_obs"]), expected_obs)
            np.testing.assert_array_equal(info["final_info"]["is_success"], [o[4]["is_success"] for o in outs])
            np.testing.assert_array_equal(info["final_info"]["distance"], [o[4]["distance"] for o in outs])
            resets = [e.reset() for e in singles]
            expected_obs = np.stack([r[0] for r in resets])
            # the top level holds the new episodes' reset info, as Gymnasium's SyncVectorEnv
            np.testing.assert_array_equal(info["distance"], [r[1]["distance"] for r in resets])
            assert info["_distance"].all() and "is_success" not in info  # every episode ended: none reports it
        np.testing.assert_array_equal(obs, expected_obs)
    assert ended_once


def test_vector_env_takes_torch_actions_and_says_what_is_wrong():
    envs = ArmReachVectorEnv(4, nthread=1)
    with pytest.raises(RuntimeError, match="reset"):
        envs.step(np.zeros((4, 7)))
    envs.reset(seed=0)
    obs, *_ = envs.step(torch.zeros(4, 7))
    assert obs.shape == (4, 30) and obs.dtype == np.float32
    with pytest.raises(ValueError, match=r"shape \(4, 7\)"):
        envs.step(np.zeros((4, 6)))
    with pytest.raises(ValueError, match="finite"):
        envs.step(np.full((4, 7), np.nan))
    with pytest.raises(ValueError, match="one seed per env"):
        envs.reset(seed=[1, 2])
    with pytest.raises(ValueError, match="render"):
        ArmReachVectorEnv(2, render_mode="rgb_array")
    with pytest.raises(ValueError, match="task must be one of"):
        ArmReachEnv(task="grasp")
    with pytest.raises(TypeError, match=r"reward_weights must be a RewardWeights, got NoneType"):
        ArmReachVectorEnv(2, nthread=1, reward_weights=None)
    with pytest.raises(TypeError, match=r"RewardWeights\(\*\*\{'fine_bonus': 0.2\}\)"):
        ArmReachEnv(reward_weights={"fine_bonus": 0.2})
    with pytest.raises(TypeError, match="functions must be a ReachFunctions, got function"):
        ArmReachEnv(functions=reach_reward)
    with pytest.raises(TypeError, match=r"ReachFunctions.reward must be a function, got NoneType"):
        ArmReachVectorEnv(2, nthread=1, functions=ReachFunctions(reward=None))
    with pytest.raises(ValueError, match=r"shape \(7,\)"):
        env = ArmReachEnv()
        env.reset(seed=0)
        env.step(np.zeros(3))


def test_joint_targets_map_zero_to_home_and_one_to_the_scale_within_the_limits():
    n = len(HOME)
    np.testing.assert_allclose(joint_targets(np.zeros((1, n)), LOW, HIGH)[0], HOME)
    np.testing.assert_allclose(joint_targets(np.ones((1, n)), LOW, HIGH)[0], np.minimum(HOME + ACTION_SCALE, HIGH))
    np.testing.assert_allclose(joint_targets(-np.ones((1, n)), LOW, HIGH)[0], np.maximum(HOME - ACTION_SCALE, LOW))
    np.testing.assert_allclose(joint_targets(np.full((1, n), 5.0), LOW, HIGH), joint_targets(np.ones((1, n)), LOW, HIGH))
    actions = np.random.default_rng(0).uniform(-0.3, 0.3, (20, n))
    np.testing.assert_allclose(joint_actions(joint_targets(actions, LOW, HIGH)), actions, atol=1e-12)


def test_orientation_error_gives_the_rotation_from_gripper_to_target():
    gripper = DOWN.reshape(1, 9)
    target = (yaw_matrix(0.3) @ DOWN).reshape(1, 9)
    vector, angle = orientation_error(gripper, target)
    np.testing.assert_allclose(angle, [0.3], atol=1e-12)
    np.testing.assert_allclose(vector[0], [0.0, 0.0, 0.3], atol=1e-12)  # a turn of 0.3 rad about world z
    vector, angle = orientation_error(gripper, gripper)
    np.testing.assert_allclose(angle, [0.0], atol=1e-7)
    np.testing.assert_allclose(vector, 0.0, atol=1e-7)


def test_observation_layout():
    n = 2
    rng = np.random.default_rng(0)
    qpos, qvel, prev = rng.normal(size=(n, 7)), rng.normal(size=(n, 7)), rng.normal(size=(n, 7))
    gripper, target = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    obs = reach_observations(qpos, qvel, gripper, target, prev)
    assert obs.shape == (n, 30) and obs.dtype == np.float32
    np.testing.assert_allclose(obs[:, 20:23], target - gripper, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(obs[:, 23:30], prev, rtol=1e-6)
    xmat = np.tile(DOWN.reshape(9), (n, 1))
    pose = reach_observations(qpos, qvel, gripper, target, prev, xmat, xmat)
    assert pose.shape == (n, 45)
    np.testing.assert_allclose(pose[:, 30:36], [[1, 0, 0, 0, -1, 0]] * n)
    np.testing.assert_allclose(pose[:, 42:45], 0.0, atol=1e-6)


def test_reward_terms():
    w = RewardWeights()
    terms = reach_reward(np.array([0.0, 0.1]), np.ones((2, 7)), np.zeros((2, 7)), np.ones((2, 7)), w)
    np.testing.assert_allclose(terms["distance"], [0.0, -0.1])
    np.testing.assert_allclose(terms["bonus"], [0.1, 0.1 * (1 - np.tanh(1.0))])
    np.testing.assert_allclose(terms["action_rate"], [-7e-3] * 2)
    np.testing.assert_allclose(terms["joint_velocity"], [-7e-4] * 2)
    assert "orientation" not in terms
    pose = reach_reward(np.zeros(1), np.zeros((1, 7)), np.zeros((1, 7)), np.zeros((1, 7)), w, angle=np.array([0.5]))
    np.testing.assert_allclose(pose["orientation"], [-0.1])
    np.testing.assert_allclose(pose["orientation_bonus"], [0.1 * (1 - np.tanh(2.5))])


def test_success_needs_both_thresholds_in_the_pose_task():
    np.testing.assert_array_equal(reach_success(np.array([0.01, 0.06]), max_distance=0.05), [True, False])
    np.testing.assert_array_equal(reach_success(np.array([0.01, 0.01]), np.array([0.05, 0.2]), max_distance=0.02),
                                  [True, False])


@pytest.mark.parametrize("task", TASKS)
def test_targets_lie_in_the_box_and_pose_yaws_within_range_of_the_radial_direction(task):
    rng = np.random.default_rng(0)
    low, high = TARGET_BOX[task]
    for _ in range(200):
        position, xmat = sample_target(rng, task)
        assert np.all(position >= low) and np.all(position <= high)
        r = xmat.reshape(3, 3)
        np.testing.assert_allclose(r[:, 2], [0, 0, -1], atol=1e-12)  # pointing down
        yaw = np.arctan2(r[1, 0], r[0, 0])
        relative = (yaw - np.arctan2(position[1], position[0]) + np.pi) % (2 * np.pi) - np.pi
        assert abs(relative) <= TARGET_YAW + 1e-9 if task == "pose" else yaw == 0


def test_damped_least_squares_reaches_and_a_still_arm_does_not():
    controller = DampedLeastSquaresController("pose")
    result = evaluate_reach(controller, task="pose", episodes=20, nthread=1)
    assert result.success_rate == 1.0 and result.median_distance < 1e-3
    still = evaluate_reach(lambda obs: np.zeros((len(obs), 7), np.float32), task="position", episodes=50, nthread=1)
    assert still.success_rate < 0.5
    with pytest.raises(ValueError, match="45 entries"):
        controller(np.zeros(30))


def test_batched_rollout_records_one_episode_per_env():
    envs = ArmReachVectorEnv(5, nthread=1)
    rollout = batched_rollout(envs, lambda obs: np.zeros((len(obs), 7), np.float32), seed=0)
    assert rollout.observations.shape == (200, 5, 30) and rollout.actions.shape == (200, 5, 7)
    assert rollout.rewards.shape == rollout.distances.shape == (200, 5)
    assert np.isnan(rollout.angles).all()
    # the final observation is the ended episode's: its distance matches the last recorded one
    final_error = np.linalg.norm(rollout.final_observations[:, 20:23], axis=1)
    np.testing.assert_allclose(final_error, rollout.distances[-1], rtol=1e-5)


def test_render_gives_a_frame():
    env = ArmReachEnv(render_mode="rgb_array", width=64, height=48)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8 and frame.std() > 0
    env.close()


def test_a_deep_copy_of_the_vector_env_continues_the_same_trajectory():
    import copy

    envs = ArmReachVectorEnv(3, nthread=1, task="pose")
    envs.reset(seed=2)
    rng = np.random.default_rng(0)
    for _ in range(20):
        envs.step(rng.uniform(-1, 1, (3, 7)))
    twin = copy.deepcopy(envs)
    assert twin.batch is not envs.batch
    for _ in range(200):  # through an autoreset: the copied generators draw the same next targets
        actions = rng.uniform(-1, 1, (3, 7))
        np.testing.assert_array_equal(envs.step(actions)[0], twin.step(actions)[0])


def test_the_env_computes_with_the_functions_it_is_given():
    def doubled_reward(*args, **kwargs):
        return {name: 2 * value for name, value in reach_reward(*args, **kwargs).items()}

    def never(distance, angle=None, *, max_distance, max_angle=0.1):
        return np.zeros(len(distance), dtype=bool)

    plain = ArmReachVectorEnv(2, nthread=1)
    custom = ArmReachVectorEnv(2, nthread=1, functions=ReachFunctions(reward=doubled_reward, success=never))
    plain.reset(seed=0)
    custom.reset(seed=0)
    actions = np.zeros((2, 7))
    _, reward, _, _, info = plain.step(actions)
    _, custom_reward, _, _, custom_info = custom.step(actions)
    np.testing.assert_allclose(custom_reward, 2 * reward)
    assert not custom_info["is_success"].any()


def test_torch_in_and_out():
    envs = ArmReachVectorEnv(2, nthread=1, output="torch")
    obs, _ = envs.reset(seed=0)
    assert isinstance(obs, torch.Tensor) and obs.shape == (2, 30) and obs.dtype == torch.float32
    obs, reward, terminated, truncated, info = envs.step(torch.zeros(2, 7))
    assert isinstance(reward, torch.Tensor) and reward.dtype == torch.float64
    assert truncated.dtype == torch.bool and isinstance(info["distance"], np.ndarray)
    numpy_envs = ArmReachVectorEnv(2, nthread=1)
    numpy_envs.reset(seed=0)
    np.testing.assert_array_equal(numpy_envs.step(np.zeros((2, 7)))[0], obs.numpy())
    with pytest.raises(ValueError, match="output must be"):
        ArmReachVectorEnv(2, output="jax")

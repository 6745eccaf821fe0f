"""Checks of rlcourse/DiffDriveNav-v0: Gymnasium's contract, seeding, the lidar, the drive, rewards, levels."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rlcourse  # noqa: F401  (sets MUJOCO_GL, registers rlcourse/DiffDriveNav-v0)
from rlcourse.envs.diff_drive_nav import (
    LEVELS,
    ROBOT_RADIUS,
    DiffDriveNavEnv,
    DiffDriveNavVectorEnv,
    Layout,
    StallCounter,
    capsule_clearance,
    free_distance_ahead,
    navigation_reward,
    speed_limit,
    wheel_speeds,
)

RAYS = 36
DISTANCE, COS_BEARING, SIN_BEARING, SPEED, YAW_RATE, STALLED = 36, 37, 38, 39, 40, 41


def test_the_named_observation_entries_are_the_documented_ones():
    from rlcourse.envs import diff_drive_nav as nav

    assert nav.LIDAR == slice(0, RAYS) and nav.GOAL_DISTANCE == DISTANCE
    assert nav.GOAL_BEARING == slice(COS_BEARING, SIN_BEARING + 1)
    assert (nav.FORWARD_SPEED, nav.YAW_RATE, nav.STALLED) == (SPEED, YAW_RATE, STALLED)
    env = nav.DiffDriveNavEnv(stall_input=True)
    obs, info = env.reset(seed=0)
    assert obs.shape == (nav.STALLED + 1,) and obs[nav.GOAL_DISTANCE] == pytest.approx(info["goal_distance"])
    assert np.hypot(*obs[nav.GOAL_BEARING]) == pytest.approx(1.0, abs=1e-5)


def empty_arena(robot_pose=(0.0, 0.0, 0.0), goal=(2.5, 2.5), obstacles=None) -> Layout:
    return Layout(robot_pose=robot_pose, goal=goal, obstacles=obstacles or {})


@pytest.mark.parametrize("level", ["default", "hard"])
def test_passes_the_gymnasium_env_checker(level):
    env = gym.make("rlcourse/DiffDriveNav-v0", level=level).unwrapped
    check_env(env, skip_render_check=True)
    assert env.observation_space.shape == (41,)
    assert env.action_space.shape == (2,)
    assert env.model.geom("bumper").size[0] == pytest.approx(ROBOT_RADIUS)  # the layouts' clearances use it


def test_same_seed_same_trajectory_and_another_seed_another_layout():
    def run(seed):
        env = DiffDriveNavEnv()
        obs, _ = env.reset(seed=seed)
        actions = np.random.default_rng(0).uniform(-1, 1, size=(40, 2))
        observations = [obs]
        for action in actions:
            obs, reward, terminated, truncated, _ = env.step(action)
            observations.append(obs)
            if terminated or truncated:
                break
        return env.layout, np.array(observations)

    layout_a, obs_a = run(7)
    layout_b, obs_b = run(7)
    layout_c, _ = run(8)
    assert layout_a == layout_b
    np.testing.assert_array_equal(obs_a, obs_b)
    assert layout_c != layout_a


def test_lidar_reads_the_distance_to_the_arena_walls_and_to_a_post():
    env = DiffDriveNavEnv(lidar_range=4.0)
    obs, _ = env.reset(seed=0, options={"layout": empty_arena()})
    ranges = obs[:RAYS] * 4.0
    # the robot stands at the centre, heading +x; the walls' inner faces are 3 m away
    np.testing.assert_allclose(ranges[[0, 9, 18, 27]], 3.0, atol=1e-4)  # ahead, left, behind, right
    np.testing.assert_allclose(ranges[4], 3.0 / np.cos(np.radians(40)), atol=1e-4)  # 40 degrees: 3.92 m
    assert ranges[5] == pytest.approx(3.0 / np.sin(np.radians(50)), abs=1e-4)
    # 45 degrees would be 4.24 m: beyond the range, so capped at 1.0 (no ray points exactly there,
    # but the readings near the corner directions at 30-60 degrees stay under the cap)
    assert np.all(obs[:RAYS] <= 1.0) and np.all(obs[:RAYS] > 0.7)

    radius = float(env.model.geom_size[env.model.body("post00").geomadr[0]][0])
    obs, _ = env.reset(options={"layout": empty_arena(obstacles={"post00": (1.2, 0.0, 0.0)})})
    assert obs[0] * 4.0 == pytest.approx(1.2 - radius, abs=1e-4)
    assert obs[18] * 4.0 == pytest.approx(3.0, abs=1e-4)  # behind: still the wall

    obs, _ = env.reset(options={"layout": empty_arena(robot_pose=(0.0, 0.0, np.pi / 2))})
    assert obs[DISTANCE] == pytest.approx(np.hypot(2.5, 2.5), abs=1e-5)
    # heading +y, the goal is at 45 degrees to the right
    assert obs[COS_BEARING] == pytest.approx(np.cos(np.radians(-45)), abs=1e-5)
    assert obs[SIN_BEARING] == pytest.approx(np.sin(np.radians(-45)), abs=1e-5)


def test_driving_straight_at_the_goal_earns_progress_and_reaches_it():
    env = DiffDriveNavEnv()
    obs, _ = env.reset(seed=0, options={"layout": empty_arena(robot_pose=(-2.0, 0.5, 0.0), goal=(1.0, 0.5))})
    progress, info = [], {}
    for step in range(100):  # noqa: B007 (step is read after the loop)
        obs, reward, terminated, truncated, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
        progress.append(info["reward_progress"])
        assert reward == pytest.approx(sum(info[f"reward_{k}"] for k in ("progress", "step", "collision", "goal",
                                                                         "proximity")))
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert info["is_success"] and not info["collision"]
    assert info["reward_goal"] == 5.0
    assert all(p > 0 for p in progress[1:])  # every step after the first moves toward the goal
    assert sum(progress) == pytest.approx(5.0 * (3.0 - info["goal_distance"]), abs=1e-3)
    # at full speed forward the robot drives close to max_linear_speed (0.5 m/s): 3 m in about 6 s
    assert 50 <= step + 1 <= 75
    assert obs[SPEED] == pytest.approx(0.5, abs=0.05)


@pytest.mark.parametrize("max_reverse_speed", [0.1, 0.5])
def test_reverse_is_capped_at_max_reverse_speed(max_reverse_speed):
    env = DiffDriveNavEnv(max_reverse_speed=max_reverse_speed)
    env.reset(options={"layout": empty_arena(robot_pose=(1.0, 0.0, 0.0))})
    speeds = {}
    for command in (-1.0, 1.0):
        for _ in range(15):
            obs, *_ = env.step(np.array([command, 0.0]))
        speeds[command] = obs[SPEED]
    assert speeds[-1.0] == pytest.approx(-max_reverse_speed, rel=0.1)
    assert speeds[1.0] == pytest.approx(0.5, rel=0.1)


def test_turning_in_place_turns_counter_clockwise_without_driving_away():
    env = DiffDriveNavEnv()
    env.reset(options={"layout": empty_arena()})
    for _ in range(20):
        obs, *_ = env.step(np.array([0.0, 1.0]))
    x, y, heading = env.robot_pose()
    assert obs[YAW_RATE] == pytest.approx(2.0, abs=0.2)  # max_angular_speed
    assert np.hypot(x, y) < 0.02
    assert heading != pytest.approx(0.0, abs=0.5)


def test_the_stalled_input_counts_steps_without_moving_and_resets_once_the_robot_moves():
    assert DiffDriveNavEnv().observation_space.shape == (41,)  # only with stall_input
    env = DiffDriveNavEnv(stall_input=True)
    check_env(env, skip_render_check=True)
    assert env.observation_space.shape == (42,)
    obs, _ = env.reset(options={"layout": empty_arena()})
    assert obs[STALLED] == 0.0
    stalled = []
    for _ in range(40):  # turning in place: the robot's centre stays within 0.1 m
        obs, *_ = env.step(np.array([0.0, 1.0]))
        stalled.append(obs[STALLED])
    np.testing.assert_allclose(stalled[:30], np.arange(1, 31) / 30, atol=1e-6)
    assert stalled[30:] == [1.0] * 10  # capped
    for step in range(10):  # noqa: B007 (read after the loop); then forward at 0.5 m/s: 0.1 m takes 3-4 steps (it accelerates first)
        obs, *_ = env.step(np.array([1.0, 0.0]))
        if obs[STALLED] == 0.0:
            break
    assert 2 <= step <= 5
    assert env.reset(options={"layout": empty_arena()})[0][STALLED] == 0.0


def test_stall_counter_keeps_one_count_per_robot():
    counter = StallCounter(2)
    counter.reset(np.zeros((2, 2)))
    counter.update(np.array([[0.05, 0.0], [0.2, 0.0]]))  # robot 0 stays within 0.1 m, robot 1 moves
    counter.update(np.array([[0.09, 0.0], [0.25, 0.0]]))  # robot 1 is measured from where it moved to
    np.testing.assert_array_equal(counter.steps, [2, 1])
    np.testing.assert_allclose(counter.fraction(), [2 / 30, 1 / 30])
    counter.reset(np.zeros((1, 2)), np.array([0]))
    np.testing.assert_array_equal(counter.steps, [0, 1])


def test_a_collision_ends_the_episode_with_the_penalty():
    env = DiffDriveNavEnv(collision_reward=-7.0, slowdown_distance=0.0)  # no speed limiter to stop it
    env.reset(options={"layout": empty_arena(goal=(-2.0, -2.0), obstacles={"post01": (0.8, 0.0, 0.0)})})
    for _ in range(40):
        obs, reward, terminated, truncated, info = env.step(np.array([1.0, 0.0]))
        if terminated:
            break
    assert terminated and info["collision"] and not info["is_success"]
    assert info["reward_collision"] == -7.0 and info["reward_goal"] == 0.0
    assert reward < -6.0
    assert obs[0] * 4.0 < ROBOT_RADIUS + 0.05  # the ray straight ahead sees the post at the bumper


def test_free_distance_ahead_counts_only_hits_in_the_bumpers_path():
    ranges = np.full((3, RAYS), -1.0)  # -1: no hit
    ranges[0, 0] = 1.0  # straight ahead: the bumper's front touches it after 1 m - radius
    ranges[1, 9] = 0.3  # 90 degrees to the left, beside the path: does not count
    ranges[1, 1] = 0.5  # 10 degrees: y = 0.087 m, inside the 0.17 m half-width of the path
    ranges[2, 18] = 0.3  # straight behind: does not count
    free = free_distance_ahead(ranges, lidar_range=4.0)
    # looking 90 degrees to the left instead, the hit at 90 degrees is straight ahead
    assert free_distance_ahead(ranges, lidar_range=4.0, turn=np.pi / 2)[1] == pytest.approx(0.3 - ROBOT_RADIUS)
    y = 0.5 * np.sin(np.deg2rad(10))
    np.testing.assert_allclose(free, [1.0 - ROBOT_RADIUS, 0.5 * np.cos(np.deg2rad(10)) - np.sqrt(ROBOT_RADIUS ** 2 - y ** 2),
                                      4.0])


def test_speed_limit_is_zero_near_full_far_and_linear_between():
    np.testing.assert_allclose(speed_limit(np.array([0.0, 0.02, 0.16, 0.3, 2.0]), slowdown_distance=0.3,
                                           stop_distance=0.02), [0.0, 0.0, 0.5, 1.0, 1.0])


def test_the_limiter_looks_where_the_commanded_turn_points():
    """A post close beside the robot is not in the way straight ahead, but it is in a hard turn toward it."""
    env = DiffDriveNavEnv()
    env.reset(options={"layout": empty_arena(goal=(-2.0, -2.0), obstacles={"post01": (0.1, 0.5, 0.0)})})
    sensordata = env.data.sensordata[None]
    (straight, left), limits = env._wheel_commands(np.array([[1.0, 0.0], [1.0, 1.0]]), sensordata)
    off = DiffDriveNavEnv(slowdown_distance=0.0)
    off.reset(options={"layout": empty_arena(goal=(-2.0, -2.0), obstacles={"post01": (0.1, 0.5, 0.0)})})
    (straight_off, left_off), limits_off = off._wheel_commands(np.array([[1.0, 0.0], [1.0, 1.0]]), sensordata)
    np.testing.assert_allclose(straight, straight_off)  # nothing ahead: full speed
    assert np.mean(left) < np.mean(left_off) - 1.0  # turning toward the post: slower forward speed
    assert limits[0] == 1.0 and 0.0 < limits[1] < 1.0 and np.all(limits_off == 1.0)


@pytest.mark.parametrize("slowdown_distance", [0.0, 0.3])
def test_the_speed_limiter_stops_the_robot_before_a_post(slowdown_distance):
    """Driving straight at a post: a collision without the limiter, a stop just short of it with it."""
    env = DiffDriveNavEnv(slowdown_distance=slowdown_distance)
    env.reset(options={"layout": empty_arena(goal=(-2.0, -2.0), obstacles={"post01": (1.5, 0.0, 0.0)})})
    speeds, limits, info = [], [], {}
    for _ in range(80):
        obs, _, terminated, _, info = env.step(np.array([1.0, 0.0]))
        speeds.append(obs[SPEED])
        limits.append(info["speed_limit"])
        if terminated:
            break
    if slowdown_distance == 0:
        assert info["collision"] and all(limit == 1.0 for limit in limits)
    else:  # full speed while the post is far, then slower and slower, and no contact
        assert limits[0] == 1.0 and limits[-1] < 0.01 and all(np.diff(limits[-10:]) <= 1e-12)  # braking to a stop
        assert not info["collision"] and max(speeds) == pytest.approx(0.5, abs=0.05)
        free = free_distance_ahead(env.lidar_ranges()[None], 4.0)[0]
        assert speeds[-1] < 0.01 and 0.01 < free < 0.03  # it stops about STOP_DISTANCE (0.02 m) short
        env.step(np.array([0.0, 1.0]))  # turning in place is still allowed
        assert abs(env.robot_pose()[2]) > 0.05
    for bad in (-1.0, 0.01):
        with pytest.raises(ValueError, match="slowdown_distance"):
            DiffDriveNavEnv(slowdown_distance=bad)


def test_the_robot_stops_at_the_arena_wall_as_a_collision():
    env = DiffDriveNavEnv(slowdown_distance=0.0)  # no speed limiter to stop it
    env.reset(options={"layout": empty_arena(robot_pose=(2.0, 0.0, 0.0), goal=(-2.0, 0.0))})
    for _ in range(40):
        *_, terminated, truncated, info = env.step(np.array([1.0, 0.0]))
        if terminated:
            break
    assert info["collision"]


def test_truncation_after_max_episode_steps():
    env = DiffDriveNavEnv(max_episode_steps=5)
    env.reset(options={"layout": empty_arena()})
    for step in range(5):
        _, _, terminated, truncated, _ = env.step(np.zeros(2))
        assert not terminated
        assert truncated == (step == 4)


def test_reward_terms_and_weights():
    weights = dict(progress_reward_weight=2.0, step_reward=-0.1, collision_reward=-3.0, goal_reward=4.0,
                   proximity_reward=-0.5, safety_margin=0.2)
    assert navigation_reward(2.0, 1.5, False, False, 0.2, **weights) == {
        "progress": 1.0, "step": -0.1, "collision": 0.0, "goal": 0.0, "proximity": 0.0}
    assert navigation_reward(1.0, 1.2, True, False, **weights)["collision"] == -3.0
    assert navigation_reward(0.4, 0.2, False, True, **weights)["goal"] == 4.0
    assert navigation_reward(0.4, 0.2, True, True, **weights)["goal"] == 0.0  # a crash is no success
    assert navigation_reward(2.0, 1.5, False, False, 0.05, **weights)["proximity"] == pytest.approx(-0.375)
    assert navigation_reward(2.0, 1.5, False, False, -0.01, **weights)["proximity"] == pytest.approx(-0.5)
    batch = navigation_reward(np.array([2.0, 1.0]), np.array([1.5, 1.2]), np.array([False, True]),
                              np.array([False, False]), np.array([1.0, 0.0]), **weights)
    np.testing.assert_allclose(batch["collision"], [0.0, -3.0])
    np.testing.assert_allclose(batch["proximity"], [0.0, -0.5])
    env = DiffDriveNavEnv(progress_reward_weight=0.0, step_reward=0.0)
    env.reset(options={"layout": empty_arena(robot_pose=(-1.0, 0.0, 0.0), goal=(1.0, 0.0))})
    _, reward, *_ = env.step(np.array([1.0, 0.0]))
    assert reward == 0.0


def test_wheel_speeds_of_the_differential_drive():
    assert wheel_speeds(0.5, 0.0, 0.3, 0.05) == pytest.approx((10.0, 10.0))
    left, right = wheel_speeds(0.0, 2.0, 0.3, 0.05)  # turning left: the right wheel runs forward
    assert left == pytest.approx(-6.0) and right == pytest.approx(6.0)


def test_a_wrong_action_shape_is_a_clear_error():
    env = DiffDriveNavEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros((1, 2)))


def test_levels_keep_their_gaps_and_the_hard_one_has_dead_ends():
    for level in ("default", "hard"):
        env = DiffDriveNavEnv(level=level)
        for seed in range(5):
            obs, _ = env.reset(seed=seed)
            assert np.min(obs[:RAYS]) * env.lidar_range > ROBOT_RADIUS + 0.2  # a free start
            assert obs[DISTANCE] >= LEVELS[level].min_goal_distance
            posts = [name for name in env.layout.obstacles if not name.startswith("wall")]
            # every pair of posts and boxes (bounding circles) keeps the level's gap
            circles = np.array([[*env.layout.obstacles[n][:2], *env.layout.obstacles[n][:2],
                                 env._capsules[n][4]] for n in posts])
            for i in range(len(circles)):
                others = np.delete(circles, i, axis=0)
                assert capsule_clearance(circles[i][None, None], others)[0] >= LEVELS[level].min_gap - 1e-9
            walls = [name for name in env.layout.obstacles if name.startswith("wall")]
            if level == "hard":
                assert len(walls) >= 6 and len(walls) % 3 == 0  # 2-3 U-shapes of three walls
                assert len(env.layout.obstacles) - len(walls) >= 7
            else:
                assert not walls and 4 <= len(env.layout.obstacles) <= 8


def test_works_in_a_sync_vector_env():
    envs = gym.vector.SyncVectorEnv([lambda: DiffDriveNavEnv() for _ in range(3)])
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (3, 41)
    obs, reward, terminated, truncated, info = envs.step(np.zeros((3, 2), dtype=np.float32))
    assert reward.shape == (3,) and "reward_progress" in info
    envs.close()


@pytest.mark.parametrize("level, slowdown_distance, stall_input",
                         [("default", 0.0, False), ("hard", 0.0, False), ("hard", 0.3, True)])
def test_the_batched_vector_env_matches_single_envs_step_for_step(level, slowdown_distance, stall_input):
    """Sub-env i of DiffDriveNavVectorEnv(seed=s) is DiffDriveNavEnv(seed=s + i), across autoresets too."""
    num_envs = 3
    kwargs = dict(level=level, max_episode_steps=60, slowdown_distance=slowdown_distance, stall_input=stall_input)
    envs = DiffDriveNavVectorEnv(num_envs, nthread=2, **kwargs)
    singles = [DiffDriveNavEnv(**kwargs) for _ in range(num_envs)]
    obs, _ = envs.reset(seed=20)
    expected = np.stack([env.reset(seed=20 + i)[0] for i, env in enumerate(singles)])
    np.testing.assert_array_equal(obs, expected)
    rng = np.random.default_rng(1)
    episodes_ended, stalled_seen = 0, 0.0
    for _ in range(150):
        actions = rng.uniform(-1, 1, size=(num_envs, 2)).astype(np.float32)
        obs, reward, terminated, truncated, info = envs.step(actions)
        for i, env in enumerate(singles):
            single_obs, single_reward, single_term, single_trunc, single_info = env.step(actions[i])
            assert (terminated[i], truncated[i]) == (single_term, single_trunc)
            assert reward[i] == pytest.approx(single_reward, abs=1e-12)
            if single_term or single_trunc:
                # Gymnasium's same-step layout: the ended episode's last values in final_info, the new
                # episode's reset info at the top level (the step's other keys zero, masked out)
                episodes_ended += 1
                np.testing.assert_array_equal(info["final_obs"][i], single_obs)
                for key in ("is_success", "collision", "speed_limit", "goal_distance"):
                    assert info["final_info"][key][i] == single_info[key] and info["final_info"][f"_{key}"][i]
                single_obs, single_info = env.reset()
                assert info["goal_distance"][i] == single_info["goal_distance"] and info["_goal_distance"][i]
                assert not info.get("_collision", np.zeros(num_envs, bool))[i]  # absent when every env ended
            else:
                assert info["collision"][i] == single_info["collision"] and info["_collision"][i]
                assert info["speed_limit"][i] == single_info["speed_limit"]
            np.testing.assert_array_equal(obs[i], single_obs)
            if stall_input:
                stalled_seen = max(stalled_seen, float(obs[i, STALLED]))
    assert episodes_ended >= num_envs  # the autoreset path was exercised
    assert stalled_seen > 0 or not stall_input  # the stall counters were compared too, not only zeros
    envs.close()


def test_a_deep_copy_of_the_batched_vector_env_continues_the_same_trajectory():
    import copy

    kwargs = dict(level="hard", max_episode_steps=40, stall_input=True)
    envs = DiffDriveNavVectorEnv(3, nthread=1, **kwargs)
    envs.reset(seed=5)
    rng = np.random.default_rng(2)
    for _ in range(25):
        envs.step(rng.uniform(-1, 1, size=(3, 2)).astype(np.float32))
    twin = copy.deepcopy(envs)
    assert twin.batch is not envs.batch and twin._qpos is not envs._qpos
    ended = 0
    for _ in range(90):  # through autoresets: the copied generators draw the same next layouts
        actions = rng.uniform(-1, 1, size=(3, 2)).astype(np.float32)
        obs, reward, terminated, truncated, _ = envs.step(actions)
        twin_obs, twin_reward, twin_terminated, twin_truncated, _ = twin.step(actions)
        np.testing.assert_array_equal(obs, twin_obs)
        np.testing.assert_array_equal(reward, twin_reward)
        np.testing.assert_array_equal(terminated | truncated, twin_terminated | twin_truncated)
        ended += int((terminated | truncated).sum())
    assert ended >= 3
    twin.step(np.full((3, 2), 0.5, dtype=np.float32))  # the twin steps its own batch: the original is untouched
    np.testing.assert_array_equal(envs._qpos, envs.batch.bind("qpos"))
    assert not np.array_equal(envs._qpos, twin._qpos)


def test_the_batched_vector_env_explains_bad_input():
    envs = DiffDriveNavVectorEnv(2)
    with pytest.raises(RuntimeError, match="reset"):
        envs.step(np.zeros((2, 2)))
    envs.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2, 2\)"):
        envs.step(np.zeros(2))
    with pytest.raises(ValueError, match="render"):
        DiffDriveNavVectorEnv(2, render_mode="rgb_array")
    with pytest.raises(ValueError, match="one seed per env"):
        envs.reset(seed=[1, 2, 3])


def test_renders_top_down_frames():
    env = DiffDriveNavEnv(render_mode="rgb_array", width=64, height=48)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8
    assert frame.std() > 5  # not a blank image
    env.close()


def test_lidar_rays_end_at_the_measured_ranges():
    env = DiffDriveNavEnv()
    obs, _ = env.reset(seed=0, options={"layout": empty_arena(robot_pose=(0.0, 0.0, 0.5))})
    origins, ends = env.lidar_rays()
    assert origins.shape == ends.shape == (RAYS, 3)
    np.testing.assert_allclose(np.linalg.norm(ends - origins, axis=1), obs[:RAYS] * env.lidar_range, atol=1e-9)
    # ray 0 points straight ahead, along the heading of 0.5 rad
    direction = (ends[0] - origins[0]) / np.linalg.norm(ends[0] - origins[0])
    np.testing.assert_allclose(direction[:2], [np.cos(0.5), np.sin(0.5)], atol=1e-6)


def test_the_batched_vector_env_lays_out_info_as_gymnasiums_sync_vector_env():
    """At every step, autoresets included, the same keys, values and masks as SyncVectorEnv(SAME_STEP)
    of the single envs: the new episodes' reset info at the top level, the ended ones' in final_info."""
    num_envs, kwargs = 3, dict(max_episode_steps=25)
    ours = DiffDriveNavVectorEnv(num_envs, nthread=1, **kwargs)
    theirs = gym.vector.SyncVectorEnv([lambda: DiffDriveNavEnv(**kwargs) for _ in range(num_envs)],
                                      autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)

    def assert_same(a: dict, b: dict, where: str) -> None:
        assert sorted(a) == sorted(b), f"{where}: keys {sorted(a)} != {sorted(b)}"
        for key in a:
            if isinstance(a[key], dict):
                assert_same(a[key], b[key], f"{where}[{key!r}]")
            elif key == "final_obs":
                mask = b["_final_obs"]
                np.testing.assert_array_equal(np.stack(a[key][mask]), np.stack(b[key][mask]), err_msg=f"{where} {key}")
            else:
                np.testing.assert_array_equal(np.asarray(a[key], dtype=float), np.asarray(b[key], dtype=float),
                                              err_msg=f"{where}[{key!r}]")

    obs, info = ours.reset(seed=5)
    their_obs, their_info = theirs.reset(seed=5)
    np.testing.assert_array_equal(obs, their_obs)
    np.testing.assert_array_equal(info["goal_distance"], their_info["goal_distance"])
    rng = np.random.default_rng(3)
    ended_steps = 0
    for t in range(80):
        actions = rng.uniform(-1, 1, size=(num_envs, 2)).astype(np.float32)
        obs, _, terminated, truncated, info = ours.step(actions)
        their_obs, _, their_terminated, their_truncated, their_info = theirs.step(actions)
        np.testing.assert_array_equal(obs, their_obs)
        np.testing.assert_array_equal(terminated | truncated, their_terminated | their_truncated)
        assert_same(info, their_info, f"step {t} info")
        ended_steps += bool((terminated | truncated).any())
    assert ended_steps >= 3  # autoresets were compared, not only ordinary steps
    ours.close()
    theirs.close()

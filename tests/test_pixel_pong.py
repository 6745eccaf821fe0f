"""Checks of rlcourse/PixelPong-v0: Gymnasium's contract, the Atari layout, seeding, errors."""

import copy

import gymnasium as gym
import numpy as np
import pytest
from classic_pong import classic_prepro  # tests/ is on the path under pytest
from gymnasium.utils.env_checker import check_env

import rlcourse.envs  # noqa: F401  (registers rlcourse/PixelPong-v0)
from rlcourse.envs.pixel_pong import (
    AGENT_COLOR,
    BACKGROUND_COLOR,
    OPPONENT_COLOR,
    WALL_COLOR,
    PixelPongEnv,
)


def play(env, actions, seed):
    frames, rewards = [env.reset(seed=seed)[0]], []
    for action in actions:
        frame, reward, terminated, truncated, _ = env.step(action)
        frames.append(frame)
        rewards.append(reward)
        if terminated or truncated:
            break
    return np.array(frames), np.array(rewards)


def test_passes_gymnasiums_env_checker():
    check_env(gym.make("rlcourse/PixelPong-v0", render_mode="rgb_array").unwrapped, skip_render_check=False)


def test_make_by_id_and_spaces():
    env = gym.make("rlcourse/PixelPong-v0", points_to_win=5)
    frame, info = env.reset(seed=0)
    assert env.action_space == gym.spaces.Discrete(6)
    assert env.observation_space.shape == (210, 160, 3) and env.observation_space.dtype == np.uint8
    assert frame.shape == (210, 160, 3) and frame.dtype == np.uint8
    assert info == {"agent_score": 0, "opponent_score": 0}
    assert env.unwrapped.get_action_meanings() == ["NOOP", "FIRE", "RIGHT", "LEFT", "RIGHTFIRE", "LEFTFIRE"]


def test_same_seed_same_game_and_other_seed_other_game():
    actions = np.random.default_rng(1).integers(6, size=600).tolist()
    frames_a, rewards_a = play(PixelPongEnv(), actions, seed=7)
    frames_b, rewards_b = play(PixelPongEnv(), actions, seed=7)
    frames_c, _ = play(PixelPongEnv(), actions, seed=8)
    np.testing.assert_array_equal(frames_a, frames_b)
    np.testing.assert_array_equal(rewards_a, rewards_b)
    assert frames_a.shape != frames_c.shape or not np.array_equal(frames_a, frames_c)


def test_atari_layout_and_palette():
    env = PixelPongEnv()
    frame, _ = env.reset(seed=0)
    assert tuple(frame[24, 0]) == WALL_COLOR and tuple(frame[33, 80]) == WALL_COLOR
    assert tuple(frame[194, 5]) == WALL_COLOR and tuple(frame[209, 150]) == WALL_COLOR
    assert tuple(frame[34, 60]) == BACKGROUND_COLOR and tuple(frame[193, 100]) == BACKGROUND_COLOR
    agent_rows = np.flatnonzero((frame[:, 140] == AGENT_COLOR).all(axis=1))
    opponent_rows = np.flatnonzero((frame[:, 16] == OPPONENT_COLOR).all(axis=1))
    assert agent_rows.min() >= 34 and (frame[agent_rows, 140:144] == AGENT_COLOR).all()
    assert len(opponent_rows[opponent_rows >= 34]) == 16


def test_classic_preprocessing_sees_both_paddles_and_the_ball_every_step():
    env = PixelPongEnv()
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(300):
        frame, *_ = env.step(int(rng.integers(6)))
        image = classic_prepro(frame)
        assert image[:, 70:72].sum() >= 16  # the agent's paddle: 8 sampled rows x 2 columns
        assert image[:, 8:10].sum() >= 16  # the opponent's paddle
        # Ball 1 column x 2 rows: 34 lit pixels in all, unless it overlaps a paddle.
        assert image.sum() == 34 or not 20 <= env.ball_x <= 138


def test_incremental_drawing_matches_a_full_redraw():
    env = PixelPongEnv(points_to_win=3)
    env.reset(seed=5)
    rng = np.random.default_rng(5)
    for step in range(3000):
        _, _, terminated, truncated, _ = env.step(int(rng.integers(6)))
        if step % 7 == 0 or terminated:
            redrawn = copy.deepcopy(env)
            redrawn._draw_full_screen()
            np.testing.assert_array_equal(env._screen, redrawn._screen, err_msg=f"step {step}")
        if terminated or truncated:
            env.reset()


def test_actions_move_the_agent_paddle_as_in_ale():
    env = PixelPongEnv(agent_speed=4.0)
    env.reset(seed=0)
    start = env.agent_y
    env.step(2)  # RIGHT: up
    assert env.agent_y == start - 4
    env.step(3)  # LEFT: down
    env.step(3)
    assert env.agent_y == start + 4
    for action in (0, 1):
        y = env.agent_y
        env.step(action)
        assert env.agent_y == y
    env.step(np.int64(4))
    assert env.agent_y == start


def test_rewards_scores_and_game_end():
    env = PixelPongEnv(points_to_win=3)
    env.reset(seed=0)
    total, rewards = 0.0, set()
    for _ in range(10_000):
        _, reward, terminated, truncated, info = env.step(0)
        total += reward
        rewards.add(reward)
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert rewards <= {-1.0, 0.0, 1.0}
    assert max(info["agent_score"], info["opponent_score"]) == 3
    assert total == info["agent_score"] - info["opponent_score"]


def test_truncation_caps_the_game():
    env = PixelPongEnv(max_episode_steps=40, opponent_speed=0.0)
    env.reset(seed=0)
    for _ in range(40):
        _, _, terminated, truncated, _ = env.step(0)
        assert not terminated
    assert truncated


def test_render_returns_a_copy_of_the_screen():
    env = PixelPongEnv(render_mode="rgb_array")
    frame, _ = env.reset(seed=0)
    picture = env.render()
    np.testing.assert_array_equal(frame, picture)
    env.step(2)
    assert not np.array_equal(env.render(), picture)  # the earlier one did not change under us
    np.testing.assert_array_equal(frame, picture)


@pytest.mark.parametrize("action", [6, -1, 2.5, "up", None])
def test_bad_action_is_a_clear_value_error(action):
    env = PixelPongEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must be an int in 0\.\.5"):
        env.step(action)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(points_to_win=0), "points_to_win"),
        (dict(agent_paddle_height=2), "agent_paddle_height"),
        (dict(opponent_speed=-1), "opponent_speed"),
        (dict(ball_speed=7, max_ball_speed=6), "ball_speed"),
        (dict(serve="left"), "serve"),
        (dict(render_mode="human"), "render_mode"),
    ],
)
def test_bad_arguments_are_clear_value_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        PixelPongEnv(**kwargs)


def test_step_before_reset_is_an_error():
    with pytest.raises(RuntimeError, match="reset"):
        PixelPongEnv().step(0)


@pytest.mark.parametrize("action", [True, False, np.True_, 1.0, "2", -1, 6])
def test_an_action_that_is_not_an_int_in_range_is_refused(action):
    env = gym.make("rlcourse/PixelPong-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must be an int in 0\.\.5"):
        env.step(action)
    for fine in (2, np.int64(3), np.array(4)):
        env.step(fine)

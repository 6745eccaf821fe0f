"""Lesson 02's planted bug is the one its docstring names, and the history's critic diagnostics hold what they say."""

from __future__ import annotations

import dataclasses
import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch

from rlcourse.algos import ddpg
from rlcourse.envs.quadrotor_hover import QuadrotorHoverEnv
from rlcourse.self_check import lesson_02

B, GAMMA = 6, 0.9


def transitions(seed: int = 0):
    generator = torch.Generator().manual_seed(seed)
    rewards = torch.randn(B, generator=generator)
    next_q = 5 + 3 * torch.randn(B, generator=generator)
    terminated = torch.tensor([0.0, 1.0, 0.0, 0.0, 1.0, 0.0])
    return rewards, next_q, terminated


def test_the_planted_target_is_the_reference_with_q_as_a_column():
    rewards, next_q, terminated = transitions()
    planted = lesson_02.target_with_a_column(rewards, next_q, terminated, GAMMA)
    reference = ddpg.critic_target(rewards, next_q, terminated, GAMMA)
    assert reference.shape == (B,) and planted.shape == (B, B)
    # y[i, j] = r_j + gamma (1 - terminated_j) Q'_i: row i takes transition i's future, column j everything else
    expected = rewards[None, :] + GAMMA * (1 - terminated[None, :]) * next_q[:, None]
    torch.testing.assert_close(planted, expected)
    torch.testing.assert_close(torch.diagonal(planted), reference)  # only the diagonal is right


def test_the_planted_target_teaches_every_transition_the_batch_mean_future():
    rewards, next_q, terminated = transitions(1)
    planted = lesson_02.target_with_a_column(rewards, next_q, terminated, GAMMA)
    learnt = rewards + GAMMA * (1 - terminated) * next_q.mean()  # where the planted loss is smallest
    q = learnt.clone().requires_grad_(True)
    lesson_02.squared_error(q, planted).backward()
    torch.testing.assert_close(q.grad, torch.zeros(B), atol=1e-6, rtol=0)
    right = ddpg.critic_target(rewards, next_q, terminated, GAMMA).requires_grad_(True)
    lesson_02.squared_error(right, planted).backward()
    assert right.grad.abs().max() > 0.1  # the right values are not what the planted loss settles on
    assert not torch.allclose(learnt, ddpg.critic_target(rewards, next_q, terminated, GAMMA))


def test_the_written_out_loss_equals_the_reference_on_matching_shapes():
    q, y = torch.randn(8), torch.randn(8)
    torch.testing.assert_close(lesson_02.squared_error(q, y), ddpg.critic_loss(q, y))


def test_the_planted_functions_change_only_the_target_and_warn_about_nothing():
    base = ddpg.DDPGFunctions(actor_loss=lambda actor, critic, observations: ddpg.actor_loss(actor, critic, observations))
    planted = lesson_02.planted_bug_functions(base)
    changed = {f.name for f in dataclasses.fields(planted) if getattr(planted, f.name) is not getattr(base, f.name)}
    assert changed == {"critic_target", "critic_loss"}
    assert planted.critic_target is lesson_02.target_with_a_column
    assert lesson_02.planted_bug_functions().actor_loss is ddpg.actor_loss  # None: the references

    torch.manual_seed(0)
    agent = ddpg.Agent(18, -np.ones(4, dtype=np.float32), np.ones(4, dtype=np.float32), (16, 16), num_critics=1)
    optimizers = [torch.optim.Adam(agent.actor.parameters()), torch.optim.Adam(agent.critics.parameters())]
    rng = np.random.default_rng(0)
    batch = ddpg.Batch(rng.normal(size=(32, 18)).astype(np.float32), rng.uniform(-1, 1, (32, 4)).astype(np.float32),
                       rng.normal(size=32).astype(np.float32), rng.normal(size=(32, 18)).astype(np.float32),
                       (rng.random(32) < 0.2).astype(np.float32))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # torch's mse_loss would warn about the (B,) against (B, B) shapes
        stats = ddpg.update(agent, *optimizers, batch, ddpg.DDPGConfig.plain(), update_actor=True, functions=planted)
    assert np.isfinite(stats["critic_loss"]) and np.isfinite(stats["actor_loss"])


class RecordingEnv(gym.Wrapper):
    """Keeps every episode's first observation, first action and rewards."""

    def __init__(self, env):
        super().__init__(env)
        self.episodes: list[dict] = []

    def reset(self, **kwargs):
        observation, info = self.env.reset(**kwargs)
        self.episodes.append({"observation": observation, "action": None, "rewards": []})
        return observation, info

    def step(self, action):
        episode = self.episodes[-1]
        if episode["action"] is None:
            episode["action"] = np.array(action, dtype=np.float32)
        result = self.env.step(action)
        episode["rewards"].append(float(result[1]))
        return result


@pytest.mark.parametrize("reward_scale", [1.0, 0.1])
def test_the_history_holds_each_episodes_start_q_and_discounted_return(tmp_path, reward_scale):
    recording = RecordingEnv(QuadrotorHoverEnv(max_episode_steps=40))
    config = ddpg.DDPGConfig.plain(hidden_sizes=(16, 16), batch_size=16, learning_starts=10_000, eval_every_steps=300,
                                   eval_episodes=1, reward_scale=reward_scale, gamma=0.95)
    agent, history = ddpg.train(lambda: recording, config, seed=0, max_env_steps=300, checkpoint_dir=tmp_path,
                                evaluation_env=QuadrotorHoverEnv(max_episode_steps=40), progress=False)
    assert history.updates == 0  # the critic never moved: the final one is the one each start was valued with
    finished = recording.episodes[:len(history.episode_end_steps)]
    assert len(history.episode_start_q) == len(history.episode_discounted_returns) == len(finished) > 3
    for episode, start_q, discounted in zip(finished, history.episode_start_q, history.episode_discounted_returns):
        rewards = np.array(episode["rewards"])
        assert discounted == pytest.approx(reward_scale * np.sum(0.95 ** np.arange(len(rewards)) * rewards), rel=1e-6)
        with torch.no_grad():
            expected = agent.critics[0](torch.as_tensor(np.asarray(episode["observation"], dtype=np.float32)[None]),
                                        torch.from_numpy(episode["action"][None])).item()
        assert start_q == pytest.approx(expected, abs=1e-6)


def test_the_log_rows_come_every_thousand_updates(tmp_path):
    config = ddpg.DDPGConfig(hidden_sizes=(8, 8), batch_size=8, learning_starts=100, eval_every_steps=2_000,
                             eval_episodes=1)  # TD3: the actor moves every second update
    _, history = ddpg.train(lambda: QuadrotorHoverEnv(max_episode_steps=50), config, seed=0, max_env_steps=2_350,
                            checkpoint_dir=tmp_path, progress=False)
    assert history.updates == 2_250 and ddpg.LOG_EVERY_UPDATES == 1_000
    assert history.log_steps == [1_100, 2_100]
    for name in ("log_critic_loss", "log_actor_loss", "log_mean_q"):
        values = getattr(history, name)
        assert len(values) == 2 and np.all(np.isfinite(values))

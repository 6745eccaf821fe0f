"""rlcourse.sb3_bridge: SB3's PPO under the course's budget, its per-rollout history, settings and policy."""

import gymnasium as gym
import numpy as np
import pytest
import torch

from rlcourse import sb3_bridge
from rlcourse.algos import ppo
from rlcourse.budgets import TrainingBudget

EPISODE_STEPS = 4


class AlternatingEnv(gym.Env):
    """Episodes of 4 steps, reward 1 per step; every other episode of each env succeeds (the first does).

    Observations sit around 5 (so a normaliser changes them); ``report_success=False`` leaves
    ``info["is_success"]`` out.
    """

    observation_space = gym.spaces.Box(-np.inf, np.inf, (3,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

    def __init__(self, report_success: bool = True):
        self.report_success = report_success
        self.episodes = 0
        self.steps = 0

    def _observation(self) -> np.ndarray:
        return (5.0 + self.np_random.normal(size=3)).astype(np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.episodes += 1
        self.steps = 0
        return self._observation(), {}

    def step(self, action):
        self.steps += 1
        info = {"is_success": self.episodes % 2 == 1} if self.report_success else {}
        return self._observation(), 1.0, False, self.steps >= EPISODE_STEPS, info


CONFIG = ppo.PPOConfig(num_steps=8, update_epochs=2, num_minibatches=2, hidden_sizes=(8,))


def test_an_env_step_budget_stops_training_after_whole_rollouts_with_one_history_row_each():
    run = sb3_bridge.train_sb3_ppo(AlternatingEnv, CONFIG, num_envs=2, seed=0, max_env_steps=3 * 16,
                                   progress=False)
    assert run.env_steps == 48
    h = run.history
    assert h.env_steps == [16, 32, 48]
    assert h.episodes == [4, 4, 4]  # 2 envs x 8 steps, episodes of 4 steps
    # each env's episodes alternate success / failure, so half of each rollout's 4 episodes succeed
    assert h.success_rate == [0.5, 0.5, 0.5]
    assert h.mean_return == [4.0, 4.0, 4.0]  # raw returns, not VecNormalize's scaled rewards
    assert all(np.diff(h.wall_time_s) > 0)


def test_a_wall_time_budget_stops_training_soon_after_it_runs_out():
    run = sb3_bridge.train_sb3_ppo(AlternatingEnv, CONFIG, num_envs=2, seed=0, max_seconds=1.0, progress=False)
    assert 1.0 <= run.seconds < 3.0
    assert len(run.history.env_steps) >= 2
    assert run.history.wall_time_s[-1] <= run.seconds
    assert run.env_steps_per_second == run.env_steps / run.seconds


def test_the_same_seed_trains_the_same_weights_and_another_seed_others():
    def weights(seed: int) -> list[torch.Tensor]:
        run = sb3_bridge.train_sb3_ppo(AlternatingEnv, CONFIG, num_envs=2, seed=seed, max_env_steps=32,
                                       progress=False)
        return [p.detach().clone() for p in run.model.policy.parameters()]

    first, again, other = weights(3), weights(3), weights(4)
    assert all(torch.equal(a, b) for a, b in zip(first, again))
    assert not all(torch.equal(a, b) for a, b in zip(first, other))


def test_the_learning_rate_decays_to_zero_over_the_budget():
    callback = sb3_bridge.BudgetCallback(TrainingBudget(max_env_steps=100), progress=False)
    schedule = callback.learning_rate(1e-3)
    callback.num_timesteps = 0
    assert schedule(1.0) == pytest.approx(1e-3)
    callback.num_timesteps = 25
    assert schedule(1.0) == pytest.approx(7.5e-4)  # SB3's own progress argument is not what it reads
    callback.num_timesteps = 120
    assert schedule(0.5) == 0.0


def test_the_policy_normalises_observations_as_training_saw_them():
    run = sb3_bridge.train_sb3_ppo(AlternatingEnv, CONFIG, num_envs=2, seed=0, max_env_steps=64, progress=False)
    observations = np.random.default_rng(0).normal(5.0, 1.0, (6, 3)).astype(np.float32)
    actions = run.policy(observations)
    expected, _ = run.model.predict(run.normalizer.normalize_obs(observations), deterministic=True)
    raw, _ = run.model.predict(observations, deterministic=True)
    assert actions.shape == (6, 2) and actions.dtype == np.float32
    np.testing.assert_array_equal(actions, expected)
    assert not np.allclose(actions, raw)  # normalising changes the inputs around 5 a lot
    assert run.policy(observations[0]).shape == (2,)
    assert np.all(np.abs(actions) <= 1.0)


def test_settings_are_the_course_config_in_sb3_terms():
    config = ppo.PPOConfig(num_steps=64, num_minibatches=8, update_epochs=10, init_log_std=-1.0, ent_coef=0.01)
    settings = sb3_bridge.sb3_ppo_settings(config, num_envs=64)
    assert settings["n_steps"] == 64 and settings["batch_size"] == 64 * 64 // 8 and settings["n_epochs"] == 10
    assert settings["clip_range"] == settings["clip_range_vf"] == 0.2
    assert settings["ent_coef"] == 0.01 and settings["vf_coef"] == 0.5 and settings["max_grad_norm"] == 0.5
    assert settings["policy_kwargs"]["net_arch"] == dict(pi=[128, 128], vf=[128, 128])
    assert settings["policy_kwargs"]["activation_fn"] is torch.nn.Tanh
    assert settings["policy_kwargs"]["log_std_init"] == -1.0
    no_value_clip = sb3_bridge.sb3_ppo_settings(ppo.PPOConfig(clip_value_loss=False), num_envs=16)
    assert no_value_clip["clip_range_vf"] is None


def test_bad_input_is_a_clear_error():
    with pytest.raises(ValueError, match="does not split into 3 equal minibatches"):
        sb3_bridge.sb3_ppo_settings(ppo.PPOConfig(num_steps=8, num_minibatches=3), num_envs=2)
    with pytest.raises(ValueError, match="SB3's PPO has no floor under the policy's std"):
        sb3_bridge.sb3_ppo_settings(ppo.PPOConfig(min_std=0.2), num_envs=16)
    with pytest.raises(ValueError, match="give a budget"):
        sb3_bridge.train_sb3_ppo(AlternatingEnv, CONFIG, num_envs=2)
    with pytest.raises(ValueError, match="num_envs must be a positive integer"):
        sb3_bridge.sb3_vector_env(AlternatingEnv, 0, CONFIG)
    with pytest.raises(ValueError, match=r"needs info\['is_success'\]"):
        sb3_bridge.train_sb3_ppo(lambda: AlternatingEnv(report_success=False), CONFIG, num_envs=2,
                                 max_env_steps=32, progress=False)


def test_vec_env_steps_per_second_counts_every_env():
    envs = sb3_bridge.sb3_vector_env(AlternatingEnv, 3, CONFIG)
    assert sb3_bridge.vec_env_steps_per_second(envs, 20) > 0
    with pytest.raises(ValueError, match="steps must be a positive integer"):
        sb3_bridge.vec_env_steps_per_second(envs, 0)

"""Checks of rlcourse.algos.ppo: GAE, the losses, the normaliser, checkpoints and the training loop."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
import torch

from rlcourse.algos.normalization import RunningMeanStd
from rlcourse.algos.ppo import (
    Agent,
    PPOConfig,
    PPOFunctions,
    clipped_surrogate_loss,
    collect_rollout,
    generalized_advantage_estimates,
    load_agent,
    make_vector_env,
    ppo_update,
    save_agent,
    train,
    value_loss,
    with_new_inputs,
)


# ---- GAE ---------------------------------------------------------------------------------
def test_gae_matches_a_hand_computed_case_with_truncation_bootstrap():
    gamma, lam = 0.9, 0.8
    rewards = np.array([1.0, 2.0, 0.0, 3.0])
    values = np.array([0.5, 1.0, 4.0, 2.0])  # values[2] is V(final observation of episode 1)
    terminated = np.array([False, False, False, False])
    truncated = np.array([False, True, False, False])  # step 1 hits the time limit; row 2 is the reset step
    last_value = 1.5
    a3 = 3 + gamma * 1.5 - 2.0  # 2.35
    a2 = (0 + gamma * 2.0 - 4.0) + gamma * lam * a3  # -0.508 (meaningless: masked out in training)
    a1 = 2 + gamma * 4.0 - 1.0  # 4.6: bootstraps from the final observation, then stops
    a0 = (1 + gamma * 1.0 - 0.5) + gamma * lam * a1  # 4.712
    got = generalized_advantage_estimates(rewards, values, terminated, truncated, last_value, gamma, lam)
    np.testing.assert_allclose(got, [a0, a1, a2, a3], rtol=1e-12)

    # the same step *terminated*: no bootstrap at all
    got = generalized_advantage_estimates(rewards, values, truncated, terminated, last_value, gamma, lam)
    a1_terminal = 2 - 1.0
    np.testing.assert_allclose(got[:2], [(1 + gamma * 1.0 - 0.5) + gamma * lam * a1_terminal, a1_terminal])


def test_gae_with_lambda_one_is_the_discounted_return_minus_the_value():
    rng = np.random.default_rng(0)
    rewards, values = rng.normal(size=6), rng.normal(size=6)
    no = np.zeros(6, dtype=bool)
    got = generalized_advantage_estimates(rewards, values, no, no, last_value=0.7, gamma=0.95, lam=1.0)
    returns = [sum(0.95**k * r for k, r in enumerate(rewards[t:])) + 0.95 ** (6 - t) * 0.7 for t in range(6)]
    np.testing.assert_allclose(got, np.array(returns) - values, rtol=1e-10)


def test_gae_over_several_envs_is_gae_of_each_env():
    rng = np.random.default_rng(1)
    rewards, values = rng.normal(size=(5, 3)), rng.normal(size=(5, 3))
    terminated, truncated = rng.random((5, 3)) < 0.2, rng.random((5, 3)) < 0.2
    last = rng.normal(size=3)
    both = generalized_advantage_estimates(rewards, values, terminated, truncated, last, 0.99, 0.95)
    for i in range(3):
        one = generalized_advantage_estimates(rewards[:, i], values[:, i], terminated[:, i], truncated[:, i],
                                              last[i], 0.99, 0.95)
        np.testing.assert_allclose(both[:, i], one)


# ---- losses ------------------------------------------------------------------------------
def test_clipped_loss_equals_the_unclipped_one_at_ratio_one():
    advantages = torch.tensor([1.0, -2.0, 0.5, 3.0])
    old = torch.tensor([-1.0, -0.3, -2.0, -0.7])
    new = old.clone().requires_grad_(True)
    loss = clipped_surrogate_loss(new, old, advantages, clip_coef=0.2)
    loss.backward()
    assert loss.item() == pytest.approx(-advantages.mean().item())
    np.testing.assert_allclose(new.grad.numpy(), -advantages.numpy() / 4, rtol=1e-6)  # d(-mean(r A))/d log pi


def test_clipped_loss_stops_the_gradient_outside_the_clip_range():
    advantages = torch.tensor([1.0, 1.0])
    old = torch.zeros(2)
    new = torch.log(torch.tensor([1.5, 0.5])).requires_grad_(True)  # ratios 1.5 and 0.5
    loss = clipped_surrogate_loss(new, old, advantages, clip_coef=0.2)
    loss.backward()
    assert loss.item() == pytest.approx(-(1.2 + 0.5) / 2)  # 1.5 clipped to 1.2; 0.5 kept (the pessimistic side)
    assert new.grad[0].item() == 0.0 and new.grad[1].item() != 0.0


def test_value_loss_plain_and_clipped():
    new, old, returns = torch.tensor([1.0, 2.0]), torch.tensor([0.0, 2.0]), torch.tensor([1.0, 1.0])
    assert value_loss(new, old, returns, clip_coef=None).item() == pytest.approx(0.5 * (0.0 + 1.0) / 2)
    # first value: the clipped value 0.2 misses the target by 0.8, worse than the unclipped 0
    assert value_loss(new, old, returns, clip_coef=0.2).item() == pytest.approx(0.5 * (0.64 + 1.0) / 2)


# ---- the normaliser and the agent --------------------------------------------------------
def test_running_mean_std_matches_numpy_over_batches():
    rng = np.random.default_rng(2)
    batches = [rng.normal(3.0, 2.0, size=(n, 4)) for n in (1, 7, 50, 3)]
    rms = RunningMeanStd((4,))
    for batch in batches:
        rms.update(batch)
    everything = np.concatenate(batches)
    np.testing.assert_allclose(rms.mean.numpy(), everything.mean(0), rtol=1e-10)
    np.testing.assert_allclose(rms.var.numpy(), everything.var(0), rtol=1e-10)
    assert rms.count.item() == len(everything)
    x = torch.as_tensor(everything[:5])
    expected = (everything[:5] - everything.mean(0)) / np.sqrt(everything.var(0) + 1e-8)
    np.testing.assert_allclose(rms.normalize(x).numpy(), expected, rtol=1e-5)


def test_agent_saved_and_loaded_acts_the_same_with_its_statistics(tmp_path):
    torch.manual_seed(0)
    agent = Agent(5, np.array([-1.0, -2.0]), np.array([1.0, 2.0]), hidden_sizes=(16, 8))
    agent.normalize(np.random.default_rng(3).normal(4.0, 3.0, size=(100, 5)), update=True)
    path = save_agent(agent, tmp_path / "agent.pt")
    loaded = load_agent(path)
    observation = np.random.default_rng(4).normal(size=(3, 5)).astype(np.float32)
    np.testing.assert_array_equal(loaded.policy(observation), agent.policy(observation))
    np.testing.assert_array_equal(loaded.obs_rms.mean.numpy(), agent.obs_rms.mean.numpy())
    assert [m.out_features for m in loaded.actor_mean if isinstance(m, torch.nn.Linear)] == [16, 8, 2]
    action = loaded.policy(observation[0] * 100)
    assert action.shape == (2,) and np.all(np.abs(action) <= [1.0, 2.0])


def test_an_agent_widened_with_new_inputs_acts_and_values_the_same_until_trained():
    torch.manual_seed(0)
    agent = Agent(5, np.array([-1.0, -2.0]), np.array([1.0, 2.0]), hidden_sizes=(16, 8))
    agent.normalize(np.random.default_rng(3).normal(4.0, 3.0, size=(100, 5)), update=True)
    wider = with_new_inputs(agent, mean=[0.1, 5.0], var=[0.05, 4.0])
    observation = np.random.default_rng(4).normal(size=(6, 5)).astype(np.float32)
    extra = np.random.default_rng(5).uniform(-50, 50, size=(6, 2)).astype(np.float32)
    widened = np.concatenate([observation, extra], axis=1)
    np.testing.assert_allclose(wider.policy(widened), agent.policy(observation), atol=1e-6)
    np.testing.assert_allclose(wider.value(wider.normalize(widened)).detach().numpy(),
                               agent.value(agent.normalize(observation)).detach().numpy(), atol=1e-5)
    np.testing.assert_allclose(wider.obs_rms.mean.numpy(), [*agent.obs_rms.mean.numpy(), 0.1, 5.0])
    np.testing.assert_allclose(wider.obs_rms.var.numpy()[-2:], [0.05, 4.0])
    assert wider.actor_log_std is not agent.actor_log_std  # a copy: training one leaves the other alone
    np.testing.assert_array_equal(wider.actor_log_std.detach().numpy(), agent.actor_log_std.detach().numpy())
    with pytest.raises(ValueError, match="var > 0"):
        with_new_inputs(agent, mean=[0.0], var=[0.0])


def test_training_an_agent_on_envs_of_another_observation_size_is_a_clear_error():
    agent = Agent(3, np.array([-1.0]), np.array([1.0]), hidden_sizes=(8,))
    with pytest.raises(ValueError, match="takes 3 observation entries and the envs give 1"):
        train(Bandit, SMALL, seed=0, max_env_steps=128, agent=agent, progress=False)


# ---- training ----------------------------------------------------------------------------
class Bandit(gym.Env):
    """One step per episode; reward -(a - 0.3)^2; success when the action is within 0.1 of 0.3."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(1, np.float32), {}

    def step(self, action):
        error = float(action[0]) - 0.3
        return np.zeros(1, np.float32), -error**2, True, False, {"is_success": abs(error) < 0.1}


class Corridor(gym.Env):
    """Episodes of exactly three steps with reward 1 each: terminated after three, or truncated."""

    observation_space = gym.spaces.Box(0.0, 3.0, (1,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self, truncate: bool = False):
        self.truncate = truncate

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(1, np.float32), {}

    def step(self, action):
        self.t += 1
        end = self.t == 3
        return np.array([self.t], np.float32), 1.0, end and not self.truncate, end and self.truncate, {}


SMALL = PPOConfig(num_envs=4, num_steps=32, update_epochs=4, num_minibatches=4, learning_rate=3e-3,
                  hidden_sizes=(16,))


def test_ppo_learns_a_one_step_bandit():
    config = dataclasses.replace(SMALL, init_log_std=-1.0)
    agent, history = train(Bandit, config, seed=0, max_env_steps=4 * 32 * 15, progress=False)
    assert agent.policy(np.zeros(1, np.float32))[0] == pytest.approx(0.3, abs=0.1)
    assert len(history.env_steps) == 15 and history.env_steps[-1] == 4 * 32 * 15
    assert history.success_rate[-1] > history.success_rate[0]


@pytest.mark.parametrize("truncate", [False, True])
def test_episode_bookkeeping_with_same_step_autoreset(truncate):
    envs = gym.vector.SyncVectorEnv([lambda: Corridor(truncate) for _ in range(2)],
                                    autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    _, history = train(envs, SMALL, seed=0, max_env_steps=2 * 32 * 2, progress=False)
    assert history.mean_return == [3.0, 3.0]
    assert history.mean_length == [3.0, 3.0]
    assert history.episodes[0] == 2 * 10  # 32 steps per env: 10 whole episodes of 3 steps


@pytest.mark.parametrize("mode", ["NextStep", "Disabled"])
def test_train_says_it_needs_same_step_autoreset(mode):
    envs = gym.vector.SyncVectorEnv([lambda: Corridor(False) for _ in range(2)], autoreset_mode=gym.vector.AutoresetMode(mode))
    with pytest.raises(ValueError, match="needs a vector env with same-step autoreset"):
        train(envs, SMALL, seed=0, max_env_steps=64, progress=False)


def test_make_vector_env_resets_in_the_same_step():
    envs = make_vector_env(lambda: Corridor(False), 2)
    assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP


def test_train_stops_at_max_seconds():
    _, history = train(Bandit, SMALL, seed=0, max_seconds=0.5, progress=False)
    assert 1 <= len(history.env_steps) and history.wall_time_s[-1] < 5.0


def test_train_uses_the_functions_it_is_given():
    calls = dict.fromkeys(["advantages", "policy_loss", "value_loss", "update", "collect_rollout"], 0)

    def counted(name, function):
        def wrapper(*args, **kwargs):
            calls[name] += 1
            return function(*args, **kwargs)
        return wrapper

    functions = PPOFunctions(**{name: counted(name, getattr(PPOFunctions(), name)) for name in calls})
    train(Bandit, SMALL, seed=0, max_env_steps=4 * 32 * 2, progress=False, functions=functions)
    assert calls["advantages"] == calls["update"] == calls["collect_rollout"] == 2  # one per update
    assert calls["policy_loss"] == calls["value_loss"] == 2 * SMALL.update_epochs * SMALL.num_minibatches


def test_the_update_calls_the_losses_it_is_given_and_train_hands_it_the_functions_losses():
    seen = []

    def update(agent, optimizer, batch, config, generator, policy_loss, value_loss):
        seen.append((policy_loss, value_loss))
        return ppo_update(agent, optimizer, batch, config, generator, policy_loss=policy_loss, value_loss=value_loss)

    def my_value_loss(new_values, old_values, returns, clip_coef):
        return value_loss(new_values, old_values, returns, clip_coef)

    train(Bandit, SMALL, seed=0, max_env_steps=4 * 32, progress=False,
          functions=PPOFunctions(update=update, value_loss=my_value_loss))
    assert seen == [(clipped_surrogate_loss, my_value_loss)]


def test_callback_gets_the_history_and_the_agent_after_every_update():
    seen = []
    agent, _ = train(Bandit, SMALL, seed=0, max_env_steps=4 * 32 * 3, progress=False,
                     callback=lambda history, current: seen.append((len(history.env_steps), current)))
    assert [n for n, _ in seen] == [1, 2, 3]
    assert all(current is agent for _, current in seen)


def test_train_needs_a_budget():
    with pytest.raises(ValueError, match="give a budget"):
        train(Bandit, SMALL, seed=0, progress=False)


# ---- the rollout -------------------------------------------------------------------------
@pytest.mark.parametrize("truncate", [False, True])
def test_the_rollout_bootstraps_a_time_limit_from_the_final_observation_and_a_termination_not_at_all(truncate):
    envs = make_vector_env(lambda: Corridor(truncate), 2)
    torch.manual_seed(0)
    agent = Agent(1, np.array([-1.0]), np.array([1.0]), hidden_sizes=(8,), normalize_observations=False)
    observation, _ = envs.reset(seed=0)
    rollout = collect_rollout(envs, agent, agent.normalize(observation, update=True), num_steps=7, gamma=0.9,
                              generator=torch.Generator().manual_seed(0))
    ends = np.array([False, False, True] * 2 + [False])  # episodes of three steps
    np.testing.assert_array_equal(rollout.terminated, np.stack([ends, ends], axis=1))
    with torch.no_grad():
        final_value = agent.value(torch.tensor([[3.0]])).item()  # V of the last observation, not of the reset one (0)
    expected = np.where(ends, 1.0 + (0.9 * final_value if truncate else 0.0), 1.0)
    np.testing.assert_allclose(rollout.rewards, np.stack([expected, expected], axis=1), rtol=1e-6)
    np.testing.assert_array_equal(rollout.inputs[:, 0, 0].numpy(), [0, 1, 2, 0, 1, 2, 0])  # same-step resets
    np.testing.assert_array_equal(rollout.next_inputs.numpy(), [[1.0], [1.0]])
    assert rollout.rewards.dtype == np.float64 and rollout.terminated.dtype == bool


def test_the_rollouts_actions_come_from_the_generator_it_is_given():
    envs = make_vector_env(lambda: Bandit(), 3)
    agent = Agent(1, np.array([-1.0]), np.array([1.0]), hidden_sizes=(8,))
    inputs = agent.normalize(envs.reset(seed=0)[0], update=True)
    first, second = (collect_rollout(envs, agent, inputs, 4, 0.99, torch.Generator().manual_seed(7)) for _ in range(2))
    torch.manual_seed(123)  # torch's global generator plays no part
    third = collect_rollout(envs, agent, inputs, 4, 0.99, torch.Generator().manual_seed(7))
    assert torch.equal(first.actions, second.actions) and torch.equal(first.actions, third.actions)
    assert first.actions.abs().max() > 1.0  # kept as sampled, beyond the bounds the envs were given


def test_min_std_is_a_floor_under_the_policys_std_after_every_update():
    stds = {}
    for floor in (None, 0.5):
        config = dataclasses.replace(SMALL, init_log_std=-1.0, min_std=floor)  # starts at std 0.37, below the floor
        seen = stds[floor] = []
        train(Bandit, config, seed=0, max_env_steps=4 * 32 * 6, progress=False,
              callback=lambda history, agent, seen=seen: seen.append(agent.actor_log_std.exp().min().item()))
    assert min(stds[0.5]) == pytest.approx(0.5) and min(stds[0.5]) >= 0.5 - 1e-6  # raised at the first update, held
    assert max(stds[None]) < 0.5  # without the floor the bandit's std stays below it


@pytest.mark.parametrize("floor", [0.0, -0.2])
def test_a_min_std_that_is_not_positive_is_a_clear_error(floor):
    with pytest.raises(ValueError, match="min_std must be a positive std"):
        train(Bandit, dataclasses.replace(SMALL, min_std=floor), seed=0, max_env_steps=128, progress=False)

"""Checks of rlcourse.algos.imitation: experts, trajectories, the buffer, the BC update, relabelling, DAgger."""

import gymnasium as gym
import numpy as np
import pytest
import torch

import rlcourse
from rlcourse.algos import ddpg, imitation, ppo


def pendulum_expert(observation: np.ndarray) -> np.ndarray:
    """A PD controller that balances InvertedPendulum-v5 (obs: cart x, pole angle, their velocities)."""
    batch = np.atleast_2d(observation)
    action = (2.0 * batch[:, 0] + 20.0 * batch[:, 1] + 1.0 * batch[:, 2] + 3.0 * batch[:, 3])[:, None]
    return action[0] if np.ndim(observation) == 1 else action


def test_the_pd_expert_balances():
    env = gym.make("InvertedPendulum-v5")
    trajectories = imitation.collect_trajectories(env, pendulum_expert, 500, 500, seed=0)
    assert len(trajectories) == 1 and len(trajectories[0]) == 500 and not trajectories[0].terminated


def test_collect_trajectories_gives_whole_episodes_up_to_the_budget_with_clipped_actions():
    env = gym.make("InvertedPendulum-v5")
    wild = lambda o: np.array([10.0])  # noqa: E731  (pushes the cart off: short episodes, actions past the bound)
    trajectories = imitation.collect_trajectories(env, wild, 50, 1000, seed=1)
    assert sum(len(t) for t in trajectories) >= 50
    assert sum(len(t) for t in trajectories[:-1]) < 50  # it stopped after the episode that passed the budget
    assert all(t.terminated for t in trajectories)
    assert np.all(np.concatenate([t.actions for t in trajectories]) == env.action_space.high)
    capped = imitation.collect_trajectories(env, pendulum_expert, 30, 10, seed=0)
    assert [len(t) for t in capped] == [10, 10, 10] and not any(t.terminated for t in capped)
    with pytest.raises(ValueError, match="at least 1"):
        imitation.collect_trajectories(env, wild, 0, 10)


def test_trajectories_record_the_forward_reward_and_repeat_with_the_seed():
    env = gym.make("Hopper-v5")
    policy = lambda o: np.full(3, 0.3)  # noqa: E731
    first = imitation.collect_trajectories(env, policy, 300, 1000, seed=4)
    again = imitation.collect_trajectories(env, policy, 300, 1000, seed=4)
    assert rlcourse.exercises._difference(first, again, 0.0, 0.0) is None  # field by field, bit for bit
    trajectory = first[0]
    assert trajectory.forward_rewards.shape == trajectory.rewards.shape
    # Hopper's reward is forward + survive - control: survive is 1 per step while it stands, 0 once it fell
    control = 1e-3 * np.sum(trajectory.actions ** 2, axis=1)
    survive = np.ones(len(trajectory))
    survive[-1] = 0.0 if trajectory.terminated else 1.0
    np.testing.assert_allclose(trajectory.rewards, trajectory.forward_rewards + survive - control, atol=1e-6)
    evaluation = imitation.evaluate_policy(env, policy, 2, 1000, seed=4)
    np.testing.assert_array_equal(evaluation[0].rewards, first[0].rewards)  # episode i starts from seed + i
    assert evaluation[1].rewards[0] != first[0].rewards[0]


def test_replay_buffer_aggregates_and_samples():
    buffer = imitation.ReplayBuffer()
    with pytest.raises(ValueError, match="empty"):
        buffer.sample(4, np.random.default_rng(0))
    buffer.add(np.zeros((3, 2)), np.zeros((3, 1)))
    buffer.add(np.ones((5, 2)), np.ones((5, 1)))
    assert len(buffer) == 8
    obs, act = buffer.sample(1000, np.random.default_rng(0))
    assert obs.shape == (1000, 2) and act.shape == (1000, 1)
    np.testing.assert_array_equal(obs[:, 0], act[:, 0])  # pairs stay pairs
    assert 0.5 < obs.mean() < 0.75  # 5 of 8 are ones
    with pytest.raises(ValueError, match="3 observations but 2 actions"):
        buffer.add(np.zeros((3, 2)), np.zeros((2, 1)))


def test_relabel_and_aggregate_keeps_the_states_and_takes_the_experts_actions():
    env = gym.make("InvertedPendulum-v5")
    wild = lambda o: np.array([3.0])  # noqa: E731
    visited = imitation.collect_trajectories(env, wild, 20, 1000, seed=0)
    buffer = imitation.ReplayBuffer()
    buffer.add(np.zeros((5, 4)), np.zeros((5, 1)))
    grown = imitation.relabel_and_aggregate(buffer, visited, pendulum_expert, env.action_space)
    states = np.concatenate([t.observations for t in visited])
    assert grown is buffer and len(buffer) == 5 + len(states)
    np.testing.assert_array_equal(buffer.observations[5:], states)
    np.testing.assert_allclose(buffer.actions[5:], np.clip(pendulum_expert(states), -3.0, 3.0), rtol=1e-6)
    assert not np.allclose(buffer.actions[5:], 3.0)  # the learner's own actions are gone


def test_bc_update_fits_a_linear_expert():
    rng = np.random.default_rng(0)
    observations = rng.normal(size=(512, 4)).astype(np.float32)
    actions = observations @ np.array([[1.0], [-2.0], [0.5], [0.0]], dtype=np.float32)
    policy = imitation.MLPPolicy(4, 1)
    optimizer = torch.optim.Adam(policy.parameters(), lr=5e-3)
    first = imitation.bc_update(policy, optimizer, observations, actions)
    for _ in range(500):
        last = imitation.bc_update(policy, optimizer, observations, actions)
    assert last < 0.05 * first


def test_normalization_is_saved_with_the_policy(tmp_path):
    policy = imitation.MLPPolicy(3, 2)
    policy.fit_normalization(np.array([[0.0, 1.0, 5.0], [2.0, 1.0, 7.0]]))
    np.testing.assert_allclose(policy.input_mean.numpy(), [1.0, 1.0, 6.0])
    assert policy.input_std[1].item() == pytest.approx(1e-3)  # a constant input: the floor, not 0
    path = rlcourse.save_checkpoint(policy, tmp_path / "bc.pt")
    loaded = imitation.MLPPolicy(3, 2)
    rlcourse.load_checkpoint(path, into=loaded)
    probe = np.array([[1.0, 2.0, 3.0]])
    np.testing.assert_array_equal(loaded.policy(probe), policy.policy(probe))


def test_relabel_clips_to_the_action_space():
    space = gym.spaces.Box(-1.0, 1.0, (2,))
    labels = imitation.relabel(np.zeros((3, 4)), lambda o: np.full((len(o), 2), 5.0), space)
    np.testing.assert_array_equal(labels, np.ones((3, 2)))


def test_load_expert_says_what_is_wrong(tmp_path):
    env = gym.make("InvertedPendulum-v5")
    with pytest.raises(FileNotFoundError, match="train one"):
        imitation.load_expert(tmp_path / "missing.pt", env)
    agent = ppo.Agent(4, env.action_space.low, env.action_space.high)
    path = ppo.save_agent(agent, tmp_path / "expert.pt")
    loaded = imitation.load_expert(path, env)
    probe = np.zeros((2, 4), np.float32)
    np.testing.assert_array_equal(loaded.policy(probe), agent.policy(probe))
    with pytest.raises(ValueError, match="size 4"):
        imitation.load_expert(path, gym.make("Hopper-v5"))
    broken = tmp_path / "broken.pt"
    broken.write_bytes(path.read_bytes()[:500])
    with pytest.raises(rlcourse.CheckpointError):
        imitation.load_expert(broken, env)
    stranger = rlcourse.save_checkpoint(torch.nn.Linear(4, 1), tmp_path / "linear.pt")
    with pytest.raises(rlcourse.CheckpointError, match="neither a PPO agent nor a TD3 actor"):
        imitation.load_expert(stranger, env)


def test_load_expert_reads_a_td3_actor(tmp_path):
    env = gym.make("InvertedPendulum-v5")
    actor = ddpg.Actor(4, env.action_space.low, env.action_space.high, hidden_sizes=(32, 32),
                       normalize_observations=True)
    actor.obs_rms.update(np.random.default_rng(0).normal(size=(50, 4)))
    path = rlcourse.save_checkpoint(actor, tmp_path / "td3_actor.pt")
    loaded = imitation.load_expert(path, env)
    probe = np.random.default_rng(1).normal(size=(3, 4)).astype(np.float32)
    np.testing.assert_array_equal(loaded.policy(probe), actor.policy(probe))
    with pytest.raises(ValueError, match="size 4"):
        imitation.load_expert(path, gym.make("Hopper-v5"))


def test_dagger_aggregates_and_evaluates_each_iteration():
    env = gym.make("InvertedPendulum-v5")
    config = imitation.ImitationConfig(expert_steps=200, train_steps_per_iteration=50, dagger_iterations=2,
                                       dagger_steps=100, episode_length=200, eval_episodes=2)
    policy, history = imitation.run_dagger(env, pendulum_expert, config, seed=0, progress=False)
    assert len(history.mean_return) == len(history.forward_return) == 3
    assert history.dataset_size[0] >= 200
    assert all(b - a >= 100 for a, b in zip(history.dataset_size, history.dataset_size[1:]))
    assert history.env_steps == history.dataset_size  # every collected step is in the buffer, nothing else
    assert history.wall_time_s == sorted(history.wall_time_s) and history.wall_time_s[0] > 0
    _, bc_only = imitation.run_dagger(env, pendulum_expert, config, seed=0, dagger=False, progress=False)
    assert len(bc_only.mean_return) == 1 and bc_only.mean_return[0] == history.mean_return[0]


def test_run_dagger_calls_back_after_every_iteration():
    env = gym.make("InvertedPendulum-v5")
    config = imitation.ImitationConfig(expert_steps=200, train_steps_per_iteration=20, dagger_iterations=2,
                                       dagger_steps=100, episode_length=200, eval_episodes=1)
    seen = []
    imitation.run_dagger(env, pendulum_expert, config, seed=0, progress=False,
                         callback=lambda history, policy: seen.append((len(history.iteration), type(policy).__name__)))
    assert seen == [(1, "MLPPolicy"), (2, "MLPPolicy"), (3, "MLPPolicy")]


def test_run_dagger_uses_the_learners_functions():
    env = gym.make("InvertedPendulum-v5")
    calls = {"collect": 0, "sample": 0, "update": 0, "aggregate": 0}

    def counting(name, function):
        def run(*args, **kwargs):
            calls[name] += 1
            return function(*args, **kwargs)
        return run

    functions = imitation.ImitationFunctions(
        collect_trajectories=counting("collect", imitation.collect_trajectories),
        sample=counting("sample", imitation.ReplayBuffer.sample),
        bc_update=counting("update", imitation.bc_update),
        relabel_and_aggregate=counting("aggregate", imitation.relabel_and_aggregate))
    config = imitation.ImitationConfig(expert_steps=100, train_steps_per_iteration=7, dagger_iterations=2,
                                       dagger_steps=50, episode_length=100, eval_episodes=1)
    imitation.run_dagger(env, pendulum_expert, config, seed=0, functions=functions, progress=False)
    assert calls == {"collect": 1 + 2, "sample": 3 * 7, "update": 3 * 7, "aggregate": 2}


def test_run_dagger_runs_every_iteration_through_the_learners_loop():
    env = gym.make("InvertedPendulum-v5")
    seen = []

    def recording(policy, optimizer, buffer, env, expert, rng, config, functions, roll_out=True):
        before = len(buffer)
        result = imitation.dagger_iteration(policy, optimizer, buffer, env, expert, rng, config, functions, roll_out)
        seen.append((roll_out, len(buffer) - before, result.env_steps))
        return result

    config = imitation.ImitationConfig(expert_steps=100, train_steps_per_iteration=5, dagger_iterations=2,
                                       dagger_steps=50, episode_length=100, eval_episodes=1)
    functions = imitation.ImitationFunctions(dagger_iteration=recording)
    _, history = imitation.run_dagger(env, pendulum_expert, config, seed=0, functions=functions, progress=False)
    assert [roll_out for roll_out, _, _ in seen] == [False, True, True]  # iteration 0 is behaviour cloning
    assert seen[0][1:] == (0, 0) and all(added == steps >= 50 for _, added, steps in seen[1:])
    assert history.env_steps == [100, 100 + seen[1][2], 100 + seen[1][2] + seen[2][2]]
    _, bc_only = imitation.run_dagger(env, pendulum_expert, config, seed=0, dagger=False, functions=functions,
                                      progress=False)
    assert [roll_out for roll_out, _, _ in seen[3:]] == [False] and bc_only.final_loss == history.final_loss[:1]


def test_a_dagger_iteration_rolls_out_the_learner_then_trains_on_the_whole_buffer():
    env = gym.make("InvertedPendulum-v5")
    expert_data = imitation.collect_trajectories(env, pendulum_expert, 60, 60, seed=0)
    buffer = imitation.ReplayBuffer()
    buffer.add(np.concatenate([t.observations for t in expert_data]), np.concatenate([t.actions for t in expert_data]))
    torch.manual_seed(0)
    policy = imitation.MLPPolicy(4, 1)
    optimizer = torch.optim.Adam(policy.parameters(), lr=1e-3)
    config = imitation.ImitationConfig(train_steps_per_iteration=3, batch_size=8, dagger_steps=30, episode_length=20)
    rng, twin = np.random.default_rng(5), np.random.default_rng(5)
    weights = [p.detach().clone() for p in policy.parameters()]
    result = imitation.dagger_iteration(policy, optimizer, buffer, env, pendulum_expert, rng, config,
                                        imitation.ImitationFunctions())
    assert isinstance(result, imitation.IterationResult) and result.env_steps >= 30 and np.isfinite(result.loss)
    assert len(buffer) == 60 + result.env_steps  # aggregated: the expert data stays
    start, _ = gym.make("InvertedPendulum-v5").reset(seed=int(twin.integers(2**31)))  # the rollouts' seed, drawn first
    np.testing.assert_array_equal(buffer.observations[60], start.astype(np.float32))
    assert not all(torch.equal(a, b) for a, b in zip(weights, policy.parameters()))
    np.testing.assert_allclose(buffer.actions[60:], np.clip(pendulum_expert(buffer.observations[60:]), -3, 3),
                               rtol=1e-6)
    bc = imitation.dagger_iteration(policy, optimizer, buffer, env, pendulum_expert, rng, config,
                                    imitation.ImitationFunctions(), roll_out=False)
    assert bc.env_steps == 0 and len(buffer) == 60 + result.env_steps
    nothing = imitation.dagger_iteration(policy, optimizer, buffer, env, pendulum_expert, rng,
                                         imitation.ImitationConfig(train_steps_per_iteration=0),
                                         imitation.ImitationFunctions(), roll_out=False)
    assert np.isnan(nothing.loss)


def test_a_policy_with_memory_is_reset_before_every_episode():
    class Counting:
        def __init__(self):
            self.resets, self.steps_since_reset = 0, []

        def reset(self):
            self.resets += 1
            self.steps_since_reset.append(0)

        def __call__(self, observation):
            self.steps_since_reset[-1] += 1  # an IndexError if the first action comes before any reset
            return pendulum_expert(observation)

    player = Counting()
    trajectories = imitation.collect_trajectories(gym.make("InvertedPendulum-v5"), player, 25, 10, seed=0)
    assert player.resets == len(trajectories) == 3 and player.steps_since_reset == [10, 10, 10]
    imitation.evaluate_policy(gym.make("InvertedPendulum-v5"), player, 2, 5, seed=0)
    assert player.resets == 5


def test_an_episode_cut_by_the_envs_time_limit_is_not_terminated():
    trajectories = imitation.collect_trajectories(gym.make("InvertedPendulum-v5", max_episode_steps=15),
                                                  pendulum_expert, 20, 1000, seed=0)
    assert [len(t) for t in trajectories] == [15, 15] and not any(t.terminated for t in trajectories)



def test_every_shipped_expert_loads_for_its_env():
    import json

    from rlcourse.paths import REPO_ROOT

    experts_dir = REPO_ROOT / "rlcourse" / "experts"
    summary = json.loads((experts_dir / "experts.json").read_text())
    assert {"Hopper-v5", "Walker2d-v5", "HalfCheetah-v5", "Ant-v5"} <= set(summary)
    for env_id, record in summary.items():
        env = gym.make(env_id, **record["env_kwargs"])
        expert = imitation.load_expert(experts_dir / f"{env_id}.pt", env)
        observation, _ = env.reset(seed=0)
        action = expert.policy(observation)
        assert action.shape == env.action_space.shape and env.action_space.contains(action.astype(np.float32))


# ---- the expert-data cache and damaged experts --------------------------------------------------
def test_cached_trajectories_round_trip_and_are_reused(tmp_path):
    env = gym.make("InvertedPendulum-v5")
    calls = []

    def collect():
        calls.append(1)
        return imitation.collect_trajectories(env, lambda o: np.array([2.0]), 40, 1000, seed=3)

    first = imitation.cached_trajectories(tmp_path / "data.npz", collect)
    again = imitation.cached_trajectories(tmp_path / "data.npz", collect)
    assert len(calls) == 1 and len(first) >= 2
    assert rlcourse.exercises._difference(first, again, 0.0, 0.0) is None
    assert [p.name for p in tmp_path.iterdir()] == ["data.npz"]


@pytest.mark.parametrize("damage", ["truncated", "empty", "not_npz", "missing_array"])
def test_a_cache_that_does_not_load_is_collected_again_with_a_note(tmp_path, capsys, damage):
    env = gym.make("InvertedPendulum-v5")
    collect = lambda: imitation.collect_trajectories(env, pendulum_expert, 30, 10, seed=0)  # noqa: E731
    path = tmp_path / "data.npz"
    good = imitation.save_trajectories(path, collect()).read_bytes()
    if damage == "truncated":  # what a kill during a plain np.savez left, every time
        path.write_bytes(good[: len(good) // 2])
    elif damage == "empty":
        path.write_bytes(b"")
    elif damage == "not_npz":
        path.write_text("hello")
    else:
        np.savez(path, observations=np.zeros((3, 4)))
    with pytest.raises(imitation.TrajectoryCacheError, match=str(path)):
        imitation.load_trajectories(path)
    data = imitation.cached_trajectories(path, collect)
    assert [len(t) for t in data] == [10, 10, 10]
    assert "collecting the data again" in capsys.readouterr().out
    assert path.read_bytes() == good  # rebuilt, and the same data


def test_saving_trajectories_is_atomic(tmp_path, monkeypatch):
    env = gym.make("InvertedPendulum-v5")
    data = imitation.collect_trajectories(env, pendulum_expert, 30, 10, seed=0)
    path = imitation.save_trajectories(tmp_path / "data.npz", data)
    before = path.read_bytes()

    def crash(*args, **kwargs):
        raise KeyboardInterrupt  # killed while writing

    monkeypatch.setattr(imitation.np, "savez", crash)
    with pytest.raises(KeyboardInterrupt):
        imitation.save_trajectories(path, data)
    assert path.read_bytes() == before and [p.name for p in tmp_path.iterdir()] == ["data.npz"]


@pytest.mark.parametrize("damage", ["nan_weight", "negative_variance", "bare_tensor", "list"])
def test_a_damaged_expert_is_refused_at_load(tmp_path, damage):
    from rlcourse.checkpoints import CheckpointError, save_checkpoint

    env = gym.make("Hopper-v5")
    state = torch.load(rlcourse.paths.REPO_ROOT / "rlcourse" / "experts" / "Hopper-v5.pt", weights_only=True)
    path = tmp_path / "Hopper-v5.pt"
    if damage == "nan_weight":
        state["actor_mean.0.weight"][0, 0] = float("nan")
        save_checkpoint(state, path)
        match = "NaN or infinite values in .*actor_mean.0.weight"
    elif damage == "negative_variance":
        state["obs_rms.var"][2] = -1.0
        save_checkpoint(state, path)
        match = "negative observation variance"
    else:
        torch.save(torch.zeros(3) if damage == "bare_tensor" else [torch.zeros(3)], path)
        match = "not a checkpoint"
    with pytest.raises(CheckpointError, match=match):
        imitation.load_expert(path, env)


def test_save_and_load_the_learner(tmp_path):
    policy = imitation.MLPPolicy(11, 3, (32, 16))
    policy.fit_normalization(np.random.default_rng(0).normal(2.0, 3.0, size=(100, 11)))
    path = imitation.save_policy(policy, tmp_path / "learner.pt")
    restored = imitation.load_policy(path)
    probe = np.random.default_rng(1).normal(size=(4, 11)).astype(np.float32)
    np.testing.assert_array_equal(restored.policy(probe), policy.policy(probe))
    rlcourse.save_checkpoint(torch.nn.Linear(2, 2), tmp_path / "other.pt")
    with pytest.raises(rlcourse.CheckpointError, match="not a learner"):
        imitation.load_policy(tmp_path / "other.pt")

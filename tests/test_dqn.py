"""Unit checks of rlcourse.algos.dqn (fast: no training to a score)."""

import copy

import numpy as np
import pytest
import torch

from rlcourse.algos import dqn
from rlcourse.algos import policy_gradient as pg
from rlcourse.checkpoints import CheckpointError
from rlcourse.envs.pixel_pong import PixelPongEnv

SMALL = dict(block_sizes=(1, 2, 4, 8), hidden_size=16, num_envs=4, learning_starts=200, replay_capacity=2_000,
             batch_size=32, env_steps_per_update=8, target_update_every=5, epsilon_decay_steps=1_000)


def pixel_inputs(count: int, seed: int = 0) -> np.ndarray:
    """(count, 2 * 6400) int8 frame-and-difference inputs of consecutive screens of one game."""
    env, inputs = PixelPongEnv(), pg.PongInputs("frame_and_difference")
    rng = np.random.default_rng(seed)
    frame, _ = env.reset(seed=seed)
    rows = []
    for _ in range(count):
        rows.append(inputs.pixel_inputs([frame])[0])
        frame = env.step(int(rng.integers(6)))[0]
    return np.stack(rows)


def filled_memory(count: int, capacity: int = 100) -> tuple[dqn.ReplayMemory, np.ndarray]:
    memory = dqn.ReplayMemory(capacity)
    pixels = pixel_inputs(count + 1)
    rewards = np.arange(count, dtype=np.float32)  # row i has reward i: says which transition was drawn
    for start in range(0, count, 3):  # a few at a time, as the games' steps come
        rows = slice(start, min(start + 3, count))
        memory.add(pixels[:-1][rows], np.arange(count)[rows] % 2, rewards[rows], pixels[1:][rows],
                   np.zeros(count, bool)[rows])
    return memory, pixels


# ---- the replay memory ----------------------------------------------------------------------
def test_observations_round_trip_through_bits():
    pixels = pixel_inputs(30)
    assert set(np.unique(pixels[:, 6400:])) <= {-1, 0, 1} and (pixels[:, 6400:] != 0).any()
    packed = dqn.pack_observations(pixels)
    assert packed.shape == (30, 1600) and packed.dtype == np.uint8
    np.testing.assert_array_equal(dqn.unpack_observations(packed), pixels)


def test_a_partly_filled_memory_samples_only_what_it_holds():
    memory, _ = filled_memory(10, capacity=100)
    assert len(memory) == 10
    batch = memory.sample(2_000, np.random.default_rng(0))
    drawn = batch.rewards.numpy()
    assert set(drawn.tolist()) == set(range(10))  # every stored row, nothing beyond
    assert isinstance(batch, dqn.Batch) and isinstance(batch.observations, dqn.SparseInputs)
    assert batch.actions.dtype == torch.int64 and batch.terminated.dtype == torch.float32


def test_the_memory_overwrites_the_oldest_and_keeps_observations_with_their_rewards():
    memory, pixels = filled_memory(15, capacity=10)
    assert len(memory) == 10 and memory.position == 5
    assert sorted(memory.rewards.tolist()) == list(range(5, 15))
    row = int(np.flatnonzero(memory.rewards == 12)[0])
    np.testing.assert_array_equal(dqn.unpack_observations(memory.observations[row:row + 1])[0], pixels[12])
    np.testing.assert_array_equal(dqn.unpack_observations(memory.next_observations[row:row + 1])[0], pixels[13])


def test_a_sampled_batch_is_the_network_input_of_its_observations():
    memory, pixels = filled_memory(5)
    batch = memory.sample(5, np.random.default_rng(1))
    network = dqn.QNetwork(pg.PongInputs("frame_and_difference", block_sizes=(1, 2, 4, 8)).size, 8)
    torch.nn.init.normal_(network.body.logits_layer.weight)
    rows = batch.rewards.numpy().astype(int)
    dense = torch.from_numpy(np.stack([_dense(pixels[r]) for r in rows]).astype(np.float32))
    torch.testing.assert_close(network(batch.observations), network.body(dense)[0])


def _dense(pixel_row: np.ndarray) -> np.ndarray:
    """One pixel-input row -> the dense input with block sums, as PongInputs.dense computes it."""
    images = pixel_row.reshape(2, 80, 80).astype(np.int32)
    parts = [images.reshape(2, 80 // k, k, 80 // k, k).sum((2, 4)).reshape(2, -1) for k in (1, 2, 4, 8)]
    return np.concatenate(parts, axis=1).ravel()


def test_an_empty_memory_and_too_many_transitions_say_what_is_wrong():
    memory = dqn.ReplayMemory(4)
    with pytest.raises(ValueError, match="empty"):
        memory.sample(2, np.random.default_rng(0))
    pixels = pixel_inputs(6)
    with pytest.raises(ValueError, match="capacity 4"):
        memory.add(pixels[:5], np.zeros(5, int), np.zeros(5), pixels[1:], np.zeros(5, bool))


# ---- acting ---------------------------------------------------------------------------------
def test_epsilon_greedy_takes_the_greedy_action_with_the_right_probability():
    q_values = torch.tensor([[0.0, 1.0, 0.5]]).repeat(30_000, 1)
    generator = torch.Generator().manual_seed(0)
    assert (dqn.epsilon_greedy_actions(q_values, 0.0, generator) == 1).all()
    uniform = np.bincount(dqn.epsilon_greedy_actions(q_values, 1.0, generator).numpy(), minlength=3) / 30_000
    np.testing.assert_allclose(uniform, 1 / 3, atol=0.015)
    some = np.bincount(dqn.epsilon_greedy_actions(q_values, 0.3, generator).numpy(), minlength=3) / 30_000
    np.testing.assert_allclose(some, [0.1, 0.8, 0.1], atol=0.015)
    rows = torch.tensor([[1.0, 0.0], [0.0, 1.0]])
    assert dqn.epsilon_greedy_actions(rows, 0.0).tolist() == [0, 1]  # per row, not one action for all


def test_the_epsilon_schedule_falls_linearly_then_stays():
    assert dqn.epsilon_at(0, 1.0, 0.1, 100) == 1.0
    assert dqn.epsilon_at(50, 1.0, 0.1, 100) == pytest.approx(0.55)
    assert dqn.epsilon_at(100, 1.0, 0.1, 100) == pytest.approx(0.1)
    assert dqn.epsilon_at(10_000, 1.0, 0.1, 100) == pytest.approx(0.1)


# ---- the targets and the loss ----------------------------------------------------------------
def test_the_q_learning_target_bootstraps_from_the_best_next_action_unless_terminal():
    rewards = torch.tensor([0.0, 1.0, -1.0, 0.0])
    next_q = torch.tensor([[0.2, 0.5], [0.9, 0.1], [0.3, 0.4], [-0.6, -0.2]])
    terminated = torch.tensor([0.0, 1.0, 1.0, 0.0])
    expected = torch.tensor([0.9 * 0.5, 1.0, -1.0, 0.9 * -0.2])
    torch.testing.assert_close(dqn.q_learning_target(rewards, next_q, terminated, 0.9), expected)


def test_the_double_q_target_values_the_online_choice_with_the_target_network():
    rewards, terminated = torch.zeros(2), torch.tensor([0.0, 1.0])
    online = torch.tensor([[1.0, 0.0], [0.0, 1.0]])  # picks action 0, then 1
    target = torch.tensor([[0.2, 0.7], [0.5, 0.3]])
    torch.testing.assert_close(dqn.double_q_learning_target(rewards, online, target, terminated, 0.5),
                               torch.tensor([0.1, 0.0]))
    assert dqn.q_learning_target(rewards, target, torch.zeros(2), 0.5)[0] == pytest.approx(0.35)  # the max is larger


def test_the_huber_loss_is_quadratic_then_linear_with_a_clipped_gradient():
    q = torch.tensor([0.5, 3.0], requires_grad=True)
    loss = dqn.huber_loss(q, torch.zeros(2), delta=1.0)
    assert loss.item() == pytest.approx((0.5 * 0.25 + (3.0 - 0.5)) / 2)
    loss.backward()
    torch.testing.assert_close(q.grad, torch.tensor([0.25, 0.5]))


# ---- one update -----------------------------------------------------------------------------
def test_an_update_fits_its_batch_and_leaves_the_target_network_alone():
    config = dqn.DQNConfig(**{**SMALL, "learning_rate": 3e-3})
    memory, _ = filled_memory(40, capacity=40)
    memory.rewards[:] = np.where(np.arange(40) % 3 == 0, 1.0, 0.0)
    memory.terminated[:] = memory.rewards
    network = dqn.make_q_network(config)
    target = copy.deepcopy(network)
    before = copy.deepcopy(target.state_dict())
    optimizer = dqn.make_optimizer(network, config)
    batch = memory.sample(64, np.random.default_rng(0))
    losses = [dqn.update(network, target, optimizer, batch, config)["loss"] for _ in range(50)]
    assert losses[-1] < 0.5 * losses[0]
    assert all(torch.equal(before[name], value) for name, value in target.state_dict().items())
    stats = dqn.update(network, target, optimizer, batch, config)
    assert set(stats) == {"loss", "q"} and all(isinstance(v, float) for v in stats.values())


# ---- training -------------------------------------------------------------------------------
def test_training_records_its_history_and_is_the_same_for_the_same_seed():
    config = dqn.DQNConfig(**SMALL)
    first, history = dqn.train(config, seed=3, max_env_steps=1_200, progress=False)
    second, _ = dqn.train(config, seed=3, max_env_steps=1_200, progress=False)
    rows = history.as_dict()
    assert len({len(values) for values in rows.values()}) == 1 and rows["env_steps"][-1] >= 1_200
    assert history.updates[-1] == (history.env_steps[-1] - config.learning_starts) // config.env_steps_per_update + 1
    assert all(torch.equal(a, b) for a, b in zip(first.state_dict().values(), second.state_dict().values()))
    assert history.epsilon[-1] == pytest.approx(config.epsilon_start + (config.epsilon_end - config.epsilon_start)
                                                * min(1.0, (history.env_steps[-1] - config.num_envs) / 1_000))


def test_training_uses_the_learners_functions_and_checks_what_their_update_returns():
    calls = []

    def counting_loss(q_values, targets, delta=1.0):
        calls.append(len(q_values))
        return dqn.huber_loss(q_values, targets, delta)

    config = dqn.DQNConfig(**SMALL)
    dqn.train(config, max_env_steps=400, progress=False, functions=dqn.DQNFunctions(huber_loss=counting_loss))
    assert calls and set(calls) == {config.batch_size}
    with pytest.raises(ValueError, match="it must return"):
        dqn.train(config, max_env_steps=400, progress=False,
                  functions=dqn.DQNFunctions(update=lambda *args: 0.0))


def test_train_runs_the_loop_of_its_functions_on_the_parts_it_made_and_returns_the_logs_history():
    seen = {}

    def my_loop(**arguments):
        seen.update(arguments)
        dqn.training_loop(**arguments)

    config = dqn.DQNConfig(**SMALL)
    network, history = dqn.train(config, seed=2, max_env_steps=400, progress=False,
                                 functions=dqn.DQNFunctions(training_loop=my_loop))
    assert set(seen) == {"q_network", "target_network", "optimizer", "memory", "games", "budget", "config", "functions",
                         "rng", "generator", "log"}
    assert seen["q_network"] is network and seen["log"].history is history and seen["config"] is config
    assert isinstance(seen["memory"], dqn.ReplayMemory) and len(seen["memory"]) == 400
    assert not seen["target_network"].body.hidden_weight.requires_grad
    reference, reference_history = dqn.train(config, seed=2, max_env_steps=400, progress=False)
    assert all(torch.equal(a, b) for a, b in zip(network.state_dict().values(), reference.state_dict().values()))
    assert history.updates == reference_history.updates and history.env_steps == reference_history.env_steps


def test_the_training_log_writes_a_row_when_due_and_at_the_budgets_end():
    from rlcourse.budgets import TrainingBudget

    rows = []
    log = dqn.TrainingLog(TrainingBudget(max_env_steps=50), callback=lambda history, _: rows.append(len(history.env_steps)),
                          every_env_steps=20, clock=lambda: 1.5)
    log.learned({"loss": 0.5, "q": -0.25})
    for env_steps in range(10, 60, 10):
        log.step(env_steps, 0.3, np.array([1.0, -1.0, -1.0, 0.0]), [-3.0] if env_steps == 20 else [], updates=env_steps // 10)
    assert log.history.env_steps == [20, 40, 50] and rows == [1, 2, 3]
    assert log.history.point_win_rate[0] == pytest.approx(2 / 6) and log.history.games == [1, 1, 1]
    assert log.history.loss[0] == 0.5 and np.isnan(log.history.loss[1]) and log.history.wall_time_s == [1.5] * 3
    with pytest.raises(ValueError, match="it must return"):
        log.learned(0.5)


def test_a_game_cut_by_the_time_limit_is_not_stored_as_a_transition(monkeypatch):
    stored = []
    original_add = dqn.ReplayMemory.add

    def recording_add(self, observations, actions, rewards, next_observations, terminated):
        stored.append(len(actions))
        original_add(self, observations, actions, rewards, next_observations, terminated)

    monkeypatch.setattr(dqn.ReplayMemory, "add", recording_add)
    config = dqn.DQNConfig(**{**SMALL, "env_kwargs": {"max_episode_steps": 25, "points_to_win": 21}})
    dqn.train(config, max_env_steps=4 * 100, progress=False)
    assert sum(stored) == 4 * 100 - 4 * 4  # each game is cut at steps 25, 50, 75, 100 (no point ends that fast)


def test_training_needs_a_budget_and_the_config_checks_its_values():
    with pytest.raises(ValueError, match="give a budget"):
        dqn.train(dqn.DQNConfig(**SMALL))
    with pytest.raises(ValueError, match="num_workers"):
        dqn.DQNConfig(num_workers=3)
    with pytest.raises(ValueError, match="epsilon"):
        dqn.DQNConfig(epsilon_end=1.5)
    assert dqn.DQNConfig.plain().double_q is False and dqn.DQNConfig().double_q is True


# ---- evaluation and checkpoints -------------------------------------------------------------
def test_evaluation_plays_greedy_games_and_checkpoints_round_trip(tmp_path):
    config = dqn.DQNConfig(**{**SMALL, "env_kwargs": {"points_to_win": 2}})
    network = dqn.make_q_network(config)
    torch.nn.init.normal_(network.body.logits_layer.weight)
    returns = dqn.evaluate(network, config, games=2, seed=5)
    assert len(returns) == 2 and all(-2 <= r <= 2 for r in returns)
    assert returns == dqn.evaluate(network, config, games=2, seed=5)
    path = dqn.save_q_network(network, tmp_path / "q.pt")
    restored = dqn.load_q_network(path)
    assert all(torch.equal(a, b) for a, b in zip(network.state_dict().values(), restored.state_dict().values()))
    with pytest.raises(CheckpointError, match="actions"):
        dqn.load_q_network(path, actions=(0, 2, 3))
    pg.save_policy(pg.PolicyNetwork(100, 4), tmp_path / "policy.pt")
    with pytest.raises(CheckpointError, match="not a Q-network"):
        dqn.load_q_network(tmp_path / "policy.pt")


def test_a_network_of_other_inputs_than_the_config_is_refused_with_the_block_sizes_to_pass(tmp_path):
    full = dqn.DQNConfig(**SMALL)  # the full-resolution inputs, (1, 2, 4, 8)
    path = dqn.save_q_network(dqn.make_q_network(full), tmp_path / "q.pt")
    lighter = dqn.DQNConfig(**{**SMALL, "block_sizes": (2, 4, 8)})
    restored = dqn.load_q_network(path)
    with pytest.raises(ValueError, match=r"block_sizes=\(1, 2, 4, 8\)"):
        dqn.QPlayer(restored, lighter)
    with pytest.raises(ValueError, match=r"pass DQNConfig\(block_sizes=\(1, 2, 4, 8\)\)"):
        dqn.train(lighter, max_env_steps=100, q_network=restored, progress=False)
    dqn.QPlayer(restored, full)  # the inputs it was trained with


# ---- real Atari Pong ------------------------------------------------------------------------
def test_both_trainers_play_real_atari_pong_and_are_the_same_for_the_same_seed():
    config = dqn.DQNConfig(**{**SMALL, "game": "ale_pong", "learning_starts": 64})
    first, history = dqn.train(config, seed=1, max_env_steps=320, progress=False)
    second, _ = dqn.train(config, seed=1, max_env_steps=320, progress=False)
    assert history.updates[-1] > 0
    assert all(torch.equal(a, b) for a, b in zip(first.state_dict().values(), second.state_dict().values()))
    pg_config = pg.TrainConfig(game="ale_pong", num_envs=4, batch_steps=100, hidden_size=8)
    _, pg_history = pg.train(pg_config, max_env_steps=400, progress=False)
    assert len(pg_history.env_steps) >= 2 and pg_history.env_steps[-1] > 300  # it updated on real Pong
    with pytest.raises(ValueError, match="game must be one of"):
        dqn.DQNConfig(game="pong")

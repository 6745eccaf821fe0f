"""Checks of rlcourse.algos.ddpg: the replay memory, the targets and losses, the update, training and checkpoints."""

import numpy as np
import pytest
import torch
from torch import nn

from rlcourse.algos.ddpg import (
    Actor,
    Agent,
    DDPGConfig,
    DDPGFunctions,
    ReplayMemory,
    actor_loss,
    clipped_double_q_target,
    critic_loss,
    critic_target,
    load_actor,
    map_action,
    save_actor,
    smoothed_target_action,
    soft_update,
    train,
    update,
)
from rlcourse.envs.quadrotor_hover import QuadrotorHoverEnv, evaluate_hover

LOW, HIGH = np.array([-2.0, 0.0]), np.array([2.0, 4.0])


def filled_memory(count: int, capacity: int = 100) -> ReplayMemory:
    memory = ReplayMemory(capacity, observation_size=3, action_size=2)
    for i in range(count):
        memory.add(np.full(3, i), np.full(2, i / 1000), float(i), np.full(3, i + 1), terminated=i % 7 == 0)
    return memory


# ---- the replay memory --------------------------------------------------------------------
def test_memory_samples_the_indices_the_generator_draws():
    memory = filled_memory(10)
    batch = memory.sample(6, np.random.default_rng(5))
    idx = np.random.default_rng(5).integers(0, 10, size=6)
    np.testing.assert_array_equal(batch.rewards, idx)
    np.testing.assert_array_equal(batch.observations, np.repeat(idx[:, None], 3, axis=1))
    np.testing.assert_array_equal(batch.next_observations[:, 0], idx + 1)
    np.testing.assert_array_equal(batch.terminated, (idx % 7 == 0).astype(np.float32))
    assert batch.actions.shape == (6, 2) and batch.observations.dtype == np.float32


def test_memory_overwrites_the_oldest_when_full():
    memory = filled_memory(13, capacity=10)
    assert len(memory) == 10 and memory.position == 3
    assert sorted(memory.rewards.tolist()) == list(range(3, 13))
    assert set(memory.sample(500, np.random.default_rng(0)).rewards.tolist()) == set(range(3, 13))


def test_an_empty_memory_cannot_be_sampled():
    with pytest.raises(ValueError, match="empty"):
        ReplayMemory(5, 3, 2).sample(4, np.random.default_rng(0))


# ---- actions, targets, losses -------------------------------------------------------------
def test_map_action_goes_from_minus_one_one_to_the_bounds():
    np.testing.assert_allclose(map_action(np.array([-1.0, -1.0]), LOW, HIGH), LOW)
    np.testing.assert_allclose(map_action(np.array([1.0, 1.0]), LOW, HIGH), HIGH)
    np.testing.assert_allclose(map_action(np.array([[0.0, 0.5], [3.0, -7.0]]), LOW, HIGH), [[0.0, 3.0], [2.0, 0.0]])


def test_soft_update_is_polyak_averaging():
    target, source = nn.Linear(2, 1), nn.Linear(2, 1)
    with torch.no_grad():
        target.weight[:] = torch.tensor([[1.0, 2.0]])
        target.bias[:] = 4.0
        source.weight[:] = torch.tensor([[5.0, -2.0]])
        source.bias[:] = 0.0
    soft_update(target, source, tau=0.25)
    np.testing.assert_allclose(target.weight.detach().numpy(), [[0.25 * 5 + 0.75 * 1, 0.25 * -2 + 0.75 * 2]])
    np.testing.assert_allclose(target.bias.detach().numpy(), [3.0])
    np.testing.assert_allclose(source.weight.detach().numpy(), [[5.0, -2.0]])  # the source is untouched


def test_critic_target_by_hand():
    rewards, next_q, terminated = torch.tensor([1.0, 0.5, -1.0]), torch.tensor([10.0, 2.0, 3.0]), torch.tensor([0.0, 0.0, 1.0])
    got = critic_target(rewards, next_q, terminated, gamma=0.9)
    np.testing.assert_allclose(got.numpy(), [1 + 0.9 * 10, 0.5 + 0.9 * 2, -1.0])  # no future after a terminal step


def test_clipped_double_q_target_takes_the_smaller_critic():
    rewards, terminated = torch.tensor([1.0, 2.0]), torch.tensor([0.0, 0.0])
    q1, q2 = torch.tensor([5.0, 1.0]), torch.tensor([3.0, 4.0])
    got = clipped_double_q_target(rewards, q1, q2, terminated, gamma=0.5)
    np.testing.assert_allclose(got.numpy(), [1 + 0.5 * 3, 2 + 0.5 * 1])


def test_target_policy_smoothing_clips_the_noise_and_the_action():
    actions = torch.tensor([[0.0, 0.95], [-0.95, 0.3]]).repeat(500, 1)
    smoothed = smoothed_target_action(actions, noise_std=1.0, noise_clip=0.2, generator=torch.Generator().manual_seed(0))
    assert torch.all((smoothed - actions).abs() <= 0.2 + 1e-6)
    assert torch.all(smoothed.abs() <= 1.0) and smoothed[:, 1].max() == 1.0
    assert torch.equal(smoothed_target_action(actions, 0.0, 0.5), actions)


def test_critic_loss_is_the_mean_squared_error():
    assert critic_loss(torch.tensor([1.0, 3.0]), torch.tensor([2.0, 0.0])).item() == pytest.approx((1 + 9) / 2)


def test_actor_loss_is_minus_the_mean_q_of_the_actors_actions():
    torch.manual_seed(0)
    agent = Agent(3, LOW, HIGH, hidden_sizes=(8,), num_critics=1)
    observations = torch.randn(5, 3)
    loss = actor_loss(agent.actor, agent.critics[0], observations)
    expected = -agent.critics[0](observations, agent.actor(observations)).mean()
    assert loss.item() == pytest.approx(expected.item())
    loss.backward()
    assert agent.actor.net[0].weight.grad is not None  # the gradient reaches the actor through the critic


# ---- the update ---------------------------------------------------------------------------
def make_update_setup(config: DDPGConfig):
    torch.manual_seed(0)
    agent = Agent(3, LOW, HIGH, hidden_sizes=(8,), num_critics=2 if config.clipped_double_q else 1)
    actor_optimizer = torch.optim.Adam(agent.actor.parameters(), lr=1e-2)
    critic_optimizer = torch.optim.Adam(agent.critics.parameters(), lr=1e-2)
    batch = filled_memory(20).sample(8, np.random.default_rng(0))
    return agent, actor_optimizer, critic_optimizer, batch


def flat(module: nn.Module) -> torch.Tensor:
    return torch.cat([p.detach().reshape(-1) for p in module.parameters()])


def test_a_delayed_step_moves_only_the_critics_and_a_full_step_moves_everything():
    config = DDPGConfig()
    agent, actor_optimizer, critic_optimizer, batch = make_update_setup(config)
    before = {name: flat(getattr(agent, name)) for name in ("actor", "critics", "actor_target", "critic_targets")}
    stats = update(agent, actor_optimizer, critic_optimizer, batch, config, update_number=1)  # delay 2: no actor step
    assert set(stats) == {"critic_loss", "q"}
    assert not torch.equal(flat(agent.critics), before["critics"])
    for name in ("actor", "actor_target", "critic_targets"):
        assert torch.equal(flat(getattr(agent, name)), before[name])
    critics_now = flat(agent.critics)
    stats = update(agent, actor_optimizer, critic_optimizer, batch, config, update_number=2)
    assert "actor_loss" in stats
    assert not torch.equal(flat(agent.actor), before["actor"])
    # targets moved a tau-step toward the networks
    expected = (1 - config.tau) * before["critic_targets"] + config.tau * flat(agent.critics)
    torch.testing.assert_close(flat(agent.critic_targets), expected)
    assert not torch.equal(flat(agent.critics), critics_now)


def test_plain_ddpg_has_one_critic_and_no_fixes():
    config = DDPGConfig.plain(hidden_sizes=(8,))
    assert (config.clipped_double_q, config.policy_delay, config.target_policy_noise) == (False, 1, 0.0)
    agent, actor_optimizer, critic_optimizer, batch = make_update_setup(config)
    assert len(agent.critics) == 1
    assert "actor_loss" in update(agent, actor_optimizer, critic_optimizer, batch, config, update_number=1)


def test_actor_acts_in_the_env_bounds():
    actor = Actor(3, LOW, HIGH, hidden_sizes=(8,))
    one = actor.policy(np.zeros(3))
    many = actor.policy(np.random.default_rng(0).normal(size=(4, 3)) * 100)
    assert one.shape == (2,) and many.shape == (4, 2)
    assert np.all(many >= LOW) and np.all(many <= HIGH)
    np.testing.assert_allclose(one, (LOW + HIGH) / 2, atol=0.05)  # the last layer starts near zero


# ---- training and checkpoints -------------------------------------------------------------
TINY = DDPGConfig(hidden_sizes=(16, 16), batch_size=32, learning_starts=200, eval_every_steps=300, eval_episodes=1,
                  normalize_observations=True)


def test_a_tiny_training_run_checkpoints_every_evaluation_and_restores_the_best(tmp_path):
    evaluations = []
    agent, history = train(lambda: QuadrotorHoverEnv(max_episode_steps=100), TINY, seed=0, max_env_steps=600,
                           evaluate_fn=evaluate_hover, checkpoint_dir=tmp_path,
                           callback=lambda h, agent: evaluations.append(len(h.env_steps)), progress=False)
    assert history.env_steps == [300, 600] and evaluations == [1, 2]
    assert history.updates == 400 and sum(history.episode_lengths) <= 600
    assert [p.split("/")[-1] for p in history.checkpoints] == ["actor_00000300.pt", "actor_00000600.pt"]
    assert all(hasattr(e, "crashes") for e in history.evaluations)
    assert history.best_index == int(np.argmax(history.eval_returns))
    best = load_actor(history.checkpoints[history.best_index])
    observation = np.random.default_rng(0).normal(size=18).astype(np.float32)
    np.testing.assert_array_equal(best.policy(observation), agent.policy(observation))
    np.testing.assert_array_equal(best.action_low.numpy(), -np.ones(4))
    # the input statistics are saved with the actor: those of the best evaluation's step came back
    assert bool(best.normalizes) and best.obs_rms.count.item() == history.env_steps[history.best_index]


def test_training_on_an_env_instance_with_a_time_budget(tmp_path):
    env = QuadrotorHoverEnv(max_episode_steps=50)
    agent, history = train(env, DDPGConfig.plain(**{**TINY.__dict__, "clipped_double_q": True}), seed=1,
                           max_env_steps=400, max_seconds=60, checkpoint_dir=tmp_path, progress=False)
    assert history.env_steps[-1] == 400 and len(history.checkpoints) == 2
    assert len(agent.critics) == 2


def test_evaluations_can_fly_another_env(tmp_path):
    task = QuadrotorHoverEnv(max_episode_steps=30)
    shaped = lambda: QuadrotorHoverEnv(max_episode_steps=30, distance_weight=2.0)  # noqa: E731
    _, history = train(shaped, TINY, seed=2, max_env_steps=300, evaluate_fn=evaluate_hover, evaluation_env=task,
                       checkpoint_dir=tmp_path, progress=False)
    assert len(history.evaluations) == 1
    assert task._steps > 0  # the given env flew the evaluation (training never touches it)


def test_train_uses_the_functions_it_is_given(tmp_path):
    calls = dict.fromkeys(["sample", "map_action", "critic_target", "clipped_double_q_target", "critic_loss",
                           "actor_loss", "soft_update"], 0)
    references = DDPGFunctions()

    def counted(name):
        def wrapper(*args, **kwargs):
            calls[name] += 1
            return getattr(references, name)(*args, **kwargs)
        return wrapper

    functions = DDPGFunctions(**{name: counted(name) for name in calls})
    config = DDPGConfig(**{**TINY.__dict__, "normalize_observations": False})  # TD3: two critics, delay 2
    train(lambda: QuadrotorHoverEnv(max_episode_steps=100), config, seed=0, max_env_steps=300, checkpoint_dir=tmp_path,
          progress=False, functions=functions)
    updates = 300 - config.learning_starts
    assert calls["map_action"] == 300 and calls["sample"] == updates
    assert calls["clipped_double_q_target"] == updates and calls["critic_target"] == 0
    assert calls["critic_loss"] == 2 * updates  # one per critic
    assert calls["actor_loss"] == updates // 2 and calls["soft_update"] == 2 * (updates // 2)  # actor and critics
    plain = DDPGConfig.plain(hidden_sizes=(16, 16), batch_size=32, learning_starts=200, eval_every_steps=300,
                             eval_episodes=1)  # one critic, no delay
    calls.update(dict.fromkeys(calls, 0))
    train(lambda: QuadrotorHoverEnv(max_episode_steps=100), plain, seed=0, max_env_steps=250, checkpoint_dir=tmp_path,
          progress=False, functions=functions)
    assert calls["critic_target"] == calls["actor_loss"] == 50 and calls["clipped_double_q_target"] == 0


def test_train_needs_a_budget():
    with pytest.raises(ValueError, match="budget"):
        train(QuadrotorHoverEnv, TINY)


def test_a_shared_command_actor_moves_all_motors_together_within_the_offset(tmp_path):
    torch.manual_seed(0)
    actor = Actor(3, -np.ones(4), np.ones(4), hidden_sizes=(8,), shared_offset=0.1)
    with torch.no_grad():
        actor.net[-1].bias[0] = 0.5  # the shared command's pre-activation
    actions = actor(torch.randn(6, 3))
    assert actions.shape == (6, 4)
    spread = actions.max(dim=1).values - actions.min(dim=1).values
    assert torch.all(spread <= 0.2 + 1e-6)
    torch.testing.assert_close(actions.mean(dim=1), torch.full((6,), float(np.tanh(0.5))), atol=0.01, rtol=0)
    assert save_actor(actor, tmp_path / "shared.pt") == tmp_path / "shared.pt"
    np.testing.assert_array_equal(load_actor(tmp_path / "shared.pt").policy(np.ones(3)), actor.policy(np.ones(3)))


def test_train_calls_a_learners_own_update_with_the_update_number(tmp_path):
    seen = []

    def my_update(agent, actor_optimizer, critic_optimizer, batch, config, update_number, generator):
        seen.append((update_number, len(batch.observations), isinstance(generator, torch.Generator)))
        return update(agent, actor_optimizer, critic_optimizer, batch, config, update_number, generator)

    _, history = train(lambda: QuadrotorHoverEnv(max_episode_steps=100), TINY, seed=0, max_env_steps=260,
                       checkpoint_dir=tmp_path, progress=False, functions=DDPGFunctions(update=my_update))
    assert [n for n, _, _ in seen] == list(range(1, 61)) and history.updates == 60
    assert all(size == TINY.batch_size and has_generator for _, size, has_generator in seen)
    assert DDPGFunctions(update=my_update).update_step() is my_update
    assert DDPGFunctions().update_step().keywords["functions"] == DDPGFunctions()  # the reference runs on the pieces


@pytest.mark.parametrize("returned", [None, 1.5, {"q": 0.0}, {"critic_loss": 1.0, "q": 0.0, "loss": 2.0}])
def test_an_update_that_returns_no_stats_is_a_clear_error(tmp_path, returned):
    with pytest.raises(TypeError, match="'critic_loss'"):
        train(lambda: QuadrotorHoverEnv(max_episode_steps=100), TINY, seed=0, max_env_steps=210, checkpoint_dir=tmp_path,
              progress=False, functions=DDPGFunctions(update=lambda *args: returned))


def test_a_memory_shows_its_capacity_and_how_much_it_holds():
    assert repr(filled_memory(7, capacity=10)) == "ReplayMemory(capacity=10, 7 stored, observation_size=3, action_size=2)"

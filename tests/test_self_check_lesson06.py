"""Lesson 06's planted bug is what its find-the-bug exercise explains (the relabelling asks the learner, not the
expert), its stored curves show it, and the signals it is read from are what section 8 says they are."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
import torch

from rlcourse.algos import imitation
from rlcourse.curves import curves_path, stored_curves
from rlcourse.self_check import lesson_06


def pendulum_expert(observation: np.ndarray) -> np.ndarray:
    """A PD controller that balances InvertedPendulum-v5 (obs: cart x, pole angle, their velocities)."""
    batch = np.atleast_2d(observation)
    action = (2.0 * batch[:, 0] + 20.0 * batch[:, 1] + 1.0 * batch[:, 2] + 3.0 * batch[:, 3])[:, None]
    return action[0] if np.ndim(observation) == 1 else action


def _learner_rollouts(env: gym.Env, seed: int = 0) -> list[imitation.Trajectory]:
    """Episodes of a poor learner (a quarter of the expert's gains): its actions differ from the expert's."""
    return imitation.collect_trajectories(env, lambda obs: 0.25 * pendulum_expert(obs), 60, 30, seed)


def _config(**changes) -> imitation.ImitationConfig:
    settings = dict(expert_steps=200, train_steps_per_iteration=40, batch_size=32, dagger_iterations=2,
                    dagger_steps=100, episode_length=100, eval_episodes=2)
    settings.update(changes)
    return imitation.ImitationConfig(**settings)


def _iteration_state(env: gym.Env, seed: int = 0):
    """A learner, its optimiser, a buffer of expert pairs and a generator: one small DAgger state on the pendulum."""
    torch.manual_seed(seed)
    learner = imitation.MLPPolicy(4, 1)
    experts_own = imitation.collect_trajectories(env, pendulum_expert, 60, 30, seed)
    buffer = imitation.ReplayBuffer()
    buffer.add(np.concatenate([t.observations for t in experts_own]), np.concatenate([t.actions for t in experts_own]))
    return learner, torch.optim.Adam(learner.parameters(), lr=1e-3), buffer, np.random.default_rng(seed)


def test_the_planted_iteration_labels_the_learners_states_with_the_learners_own_actions():
    """Everything but the labels is DAgger's: the same states added to the same buffer, the same training."""
    config = _config(train_steps_per_iteration=0, dagger_steps=60, episode_length=30)
    env = gym.make("InvertedPendulum-v5")
    learner, optimizer, buffer, rng = _iteration_state(env)
    before = len(buffer)

    def never_asked(observations):
        raise AssertionError("the planted iteration asked the expert")

    result = lesson_06.planted_dagger_iteration(learner, optimizer, buffer, env, never_asked, rng, config,
                                                imitation.ImitationFunctions())
    assert result.env_steps == len(buffer) - before >= 60  # aggregated, not replaced
    # the same rollouts from the same seed, run again with the learner: its actions are the new labels
    reference_env = gym.make("InvertedPendulum-v5")
    seed = int(np.random.default_rng(0).integers(2**31))
    visited = imitation.collect_trajectories(reference_env, learner.policy, 60, 30, seed)
    np.testing.assert_array_equal(buffer.observations[before:], np.concatenate([t.observations for t in visited]))
    np.testing.assert_allclose(buffer.actions[before:], np.concatenate([t.actions for t in visited]), atol=1e-6)
    assert buffer.actions.dtype == np.float32
    expert_labels = imitation.relabel(buffer.observations[before:], pendulum_expert, env.action_space)
    assert np.mean((expert_labels - buffer.actions[before:]) ** 2) > 1e-3  # not what the expert says: the bug
    assert imitation._buffer_loss(learner, _part(buffer, before)) < 1e-10  # the learner already fits them exactly


def _part(buffer: imitation.ReplayBuffer, start: int) -> imitation.ReplayBuffer:
    part = imitation.ReplayBuffer()
    part.add(buffer.observations[start:], buffer.actions[start:])
    return part


def test_the_planted_iteration_is_the_reference_with_the_expert_where_the_learner_is_passed():
    """One argument is wrong: given the learner as the expert, the reference does exactly what the planted code does."""
    config = _config(train_steps_per_iteration=7, dagger_steps=60, episode_length=30)
    env_a, env_b = gym.make("InvertedPendulum-v5"), gym.make("InvertedPendulum-v5")
    learner_a, optimizer_a, buffer_a, rng_a = _iteration_state(env_a, seed=1)
    learner_b, optimizer_b, buffer_b, rng_b = _iteration_state(env_b, seed=1)
    planted = lesson_06.planted_dagger_iteration(learner_a, optimizer_a, buffer_a, env_a, pendulum_expert, rng_a,
                                                 config, imitation.ImitationFunctions())
    reference = imitation.dagger_iteration(learner_b, optimizer_b, buffer_b, env_b, learner_b.policy, rng_b, config,
                                           imitation.ImitationFunctions())
    assert planted == reference
    np.testing.assert_array_equal(buffer_a.actions, buffer_b.actions)
    for a, b in zip(learner_a.parameters(), learner_b.parameters()):
        torch.testing.assert_close(a, b)
    # without roll_out (behaviour cloning's iteration 0) the bug cannot show: the same as the reference
    learner_c, optimizer_c, buffer_c, rng_c = _iteration_state(env_a, seed=2)
    learner_d, optimizer_d, buffer_d, rng_d = _iteration_state(env_b, seed=2)
    assert lesson_06.planted_dagger_iteration(learner_c, optimizer_c, buffer_c, env_a, pendulum_expert, rng_c, config,
                                              imitation.ImitationFunctions(), roll_out=False) == \
        imitation.dagger_iteration(learner_d, optimizer_d, buffer_d, env_b, pendulum_expert, rng_d, config,
                                   imitation.ImitationFunctions(), roll_out=False)


def test_the_stored_curves_hold_both_full_runs_and_show_the_bug():
    """results/06_curves_find_the_bug.json: the healthy and the planted run, every iteration, as the lesson reads them."""
    assert curves_path("06", "find_the_bug").is_file(), "make it with a full run of the lesson (python -m rlcourse.bench 06)"
    assert json.loads(curves_path("06", "find_the_bug").read_text())["lesson"] == "06"
    runs = stored_curves("06", "find_the_bug")
    assert set(runs) == {"healthy", "planted bug"}
    fields = {"iteration", "env_steps", "percent_of_expert", "buffer_loss", "expert_disagreement", "dataset_size"}
    for label, run in runs.items():
        assert fields <= set(run), label
        assert run["iteration"] == list(range(11)), label  # the full budget: BC, then 10 DAgger iterations
        assert all(np.isfinite(run[field]).all() for field in fields), label
    healthy, planted = runs["healthy"], runs["planted bug"]
    # iteration 0 is behaviour cloning, the same in both; then the pairs grow alike
    for field in ("percent_of_expert", "buffer_loss", "expert_disagreement", "dataset_size"):
        assert healthy[field][0] == planted[field][0], field
    assert all(np.diff(planted["dataset_size"]) >= 1000) and all(np.diff(healthy["dataset_size"]) >= 1000)
    # what the lesson's explanation says: the healthy run ends near the expert, the planted one below BC's level,
    # its loss as low as the healthy run's or lower, the expert's disagreement above BC's and far above healthy's
    assert healthy["percent_of_expert"][-1] >= 90
    assert max(planted["percent_of_expert"][-3:]) < planted["percent_of_expert"][0]
    assert np.median(planted["percent_of_expert"][1:]) < np.median(healthy["percent_of_expert"][1:]) - 30
    assert planted["buffer_loss"][-1] <= healthy["buffer_loss"][-1]
    assert np.median(planted["expert_disagreement"][1:]) > planted["expert_disagreement"][0]
    assert np.median(planted["expert_disagreement"][1:]) > 5 * np.median(healthy["expert_disagreement"][1:])
    assert all(p > h for p, h in zip(planted["expert_disagreement"][1:], healthy["expert_disagreement"][1:]))


def test_the_signals_are_recorded_once_per_iteration_and_mean_what_they_say():
    env = gym.make("InvertedPendulum-v5")
    buffers = []

    def keeping(buffer, trajectories, expert, action_space):
        buffers.append(imitation.relabel_and_aggregate(buffer, trajectories, expert, action_space))
        return buffers[-1]

    policy, history = imitation.run_dagger(env, pendulum_expert, _config(), seed=0, progress=False,
                                           functions=imitation.ImitationFunctions(relabel_and_aggregate=keeping))
    assert history.iteration == [0, 1, 2]
    for name in ("mean_return", "dataset_size", "final_loss", "buffer_loss", "expert_disagreement"):
        assert len(getattr(history, name)) == 3, name
    # the last iteration's loss: the final learner's MSE on every pair of the buffer it trained on
    assert history.dataset_size[-1] == len(buffers[-1]) >= 200 + 2 * 100
    assert history.buffer_loss[-1] == imitation._buffer_loss(policy, buffers[-1])
    # the disagreement: the expert against the final learner on its evaluation episodes (the same starts again)
    evaluation = imitation.evaluate_policy(env, policy.policy, 2, 100, 10_000)
    assert np.mean([t.episode_return for t in evaluation]) == history.mean_return[-1]
    states = np.concatenate([t.observations for t in evaluation])
    acted = np.concatenate([t.actions for t in evaluation])
    expected = np.mean((imitation.relabel(states, pendulum_expert, env.action_space) - acted) ** 2)
    assert history.expert_disagreement[-1] == pytest.approx(float(expected), rel=1e-6)


def test_the_expert_disagreement_is_zero_for_the_expert_and_the_mse_otherwise():
    env = gym.make("InvertedPendulum-v5")
    experts_own = imitation.collect_trajectories(env, pendulum_expert, 50, 50, 0)
    assert imitation._expert_disagreement(experts_own, pendulum_expert, env.action_space) < 1e-12  # rounding only
    rollouts = _learner_rollouts(env)
    states = np.concatenate([t.observations for t in rollouts])
    acted = np.concatenate([t.actions for t in rollouts])
    expected = np.mean((np.clip(pendulum_expert(states), -3.0, 3.0) - acted) ** 2)
    assert imitation._expert_disagreement(rollouts, pendulum_expert, env.action_space) == pytest.approx(expected)


def test_the_buffer_loss_is_bc_loss_on_every_pair():
    torch.manual_seed(0)
    learner = imitation.MLPPolicy(3, 2)
    buffer = imitation.ReplayBuffer()
    rng = np.random.default_rng(0)
    buffer.add(rng.normal(size=(37, 3)), rng.normal(size=(37, 2)))
    with torch.no_grad():
        predicted = learner(torch.as_tensor(buffer.observations)).numpy()
    assert imitation._buffer_loss(learner, buffer) == pytest.approx(float(np.mean((predicted - buffer.actions) ** 2)),
                                                                   rel=1e-5)


def test_with_the_planted_bug_the_disagreement_is_measured_against_the_expert_not_the_labels():
    """The signal that gives the bug away: the buffer's new labels are the learner's, the disagreement is not 0."""
    env = gym.make("InvertedPendulum-v5")
    _, history = imitation.run_dagger(env, pendulum_expert, _config(), seed=0, progress=False,
                                      functions=imitation.ImitationFunctions(
                                          dagger_iteration=lesson_06.planted_dagger_iteration))
    _, healthy = imitation.run_dagger(env, pendulum_expert, _config(), seed=0, progress=False)
    assert history.iteration == healthy.iteration == [0, 1, 2]
    # iteration 0 is BC, which the bug does not touch
    assert history.mean_return[0] == healthy.mean_return[0]
    assert history.buffer_loss[0] == healthy.buffer_loss[0]
    assert history.expert_disagreement[0] == healthy.expert_disagreement[0]
    assert all(np.diff(history.dataset_size) >= 100)  # the buffer grows as DAgger's should
    assert all(d > 0 for d in history.expert_disagreement)

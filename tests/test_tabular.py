"""rlcourse.algos.tabular: the model of a toy-text env, dynamic programming, and Q-learning's pieces and loop."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

from rlcourse.algos import tabular


@pytest.fixture(scope="module")
def lake():
    return gym.make("FrozenLake-v1")


@pytest.fixture(scope="module")
def model(lake):
    return tabular.model_from_env(lake)


def linear_solution(model: tabular.TabularModel, policy: np.ndarray, gamma: float) -> np.ndarray:
    """V^pi from the Bellman expectation equation solved as a linear system: (I - gamma P_pi) V = r_pi."""
    p_pi = np.einsum("sa,sat->st", policy, model.transitions)
    r_pi = (policy * model.rewards).sum(axis=1)
    return np.linalg.solve(np.eye(len(r_pi)) - gamma * p_pi, r_pi)


def test_the_model_of_frozen_lake(model):
    assert model.transitions.shape == (16, 4, 16) and model.rewards.shape == (16, 4)
    np.testing.assert_allclose(model.transitions.sum(axis=2), 1.0)
    np.testing.assert_array_equal(model.start, np.eye(16)[0])
    for terminal in (5, 7, 11, 12, 15):  # holes and the goal: absorbing, nothing more to earn
        np.testing.assert_array_equal(model.transitions[terminal], np.tile(np.eye(16)[terminal], (4, 1)))
        np.testing.assert_array_equal(model.rewards[terminal], 0.0)
    # the reward is only for stepping into the goal: from 14, every action but left slips into it with p = 1/3
    np.testing.assert_allclose(model.rewards[14], [0, 1 / 3, 1 / 3, 1 / 3])
    assert np.count_nonzero(model.rewards) == 3  # the goal's other neighbour, 11, is a hole


@pytest.mark.parametrize("gamma", [0.0, 0.5, 0.95])
def test_policy_evaluation_solves_the_bellman_expectation_equation(gamma):
    model = tabular.random_model(np.random.default_rng(3), 6, 3)
    policy = np.random.default_rng(4).dirichlet(np.ones(3), size=6)
    values = tabular.policy_evaluation(model.transitions, model.rewards, policy, gamma, tolerance=1e-12)
    np.testing.assert_allclose(values, linear_solution(model, policy, gamma), atol=1e-9)


def test_value_iteration_satisfies_the_optimality_equation_and_beats_every_policy():
    model = tabular.random_model(np.random.default_rng(5), 7, 3)
    gamma = 0.9
    q_star = tabular.value_iteration(model.transitions, model.rewards, gamma, tolerance=1e-12)
    residual = model.rewards + gamma * model.transitions @ q_star.max(axis=1) - q_star
    assert np.max(np.abs(residual)) < 1e-9
    greedy = tabular.one_hot_policy(tabular.greedy_policy(q_star), 3)
    np.testing.assert_allclose(linear_solution(model, greedy, gamma), q_star.max(axis=1), atol=1e-8)
    rng = np.random.default_rng(6)
    for _ in range(20):  # no other policy, deterministic or not, has a larger value anywhere
        other = rng.dirichlet(np.ones(3), size=7)
        assert np.all(linear_solution(model, other, gamma) <= q_star.max(axis=1) + 1e-9)


def test_the_sweeps_stop_at_the_guard():
    model = tabular.random_model(np.random.default_rng(0), 4, 2)
    policy = np.full((4, 2), 0.5)
    one = tabular.policy_evaluation(model.transitions, model.rewards, policy, 0.9, max_sweeps=1)
    np.testing.assert_allclose(one, model.rewards.mean(axis=1))  # one sweep from V = 0: the expected reward
    np.testing.assert_allclose(tabular.value_iteration(model.transitions, model.rewards, 0.9, max_sweeps=1),
                               model.rewards)


def test_the_optimal_policy_of_frozen_lake_is_cautious(model):
    q_star = tabular.value_iteration(model.transitions, model.rewards, 0.99, tolerance=1e-12)
    actions = tabular.greedy_policy(q_star)
    assert actions[0] == 0  # at the start: left, into the wall, where no slip leads to a hole
    success = model.start @ tabular.finite_horizon_value(model.transitions, model.rewards, actions, 100)
    uniform = model.start @ tabular.policy_evaluation(model.transitions, model.rewards, np.full((16, 4), 0.25), 0.99)
    assert 0.6 < success < 0.9 and uniform < 0.05


def test_finite_horizon_value_is_the_probability_of_reaching_the_goal_in_time(model):
    actions = np.random.default_rng(0).integers(4, size=16)
    states = np.arange(16)
    distribution = model.start.copy()
    reached = 0.0
    for _ in range(30):  # push the state distribution forward, collecting the reward of each step
        reached += distribution @ model.rewards[states, actions]
        distribution = distribution @ model.transitions[states, actions]
    values = tabular.finite_horizon_value(model.transitions, model.rewards, actions, 30)
    assert model.start @ values == pytest.approx(reached)
    np.testing.assert_array_equal(tabular.finite_horizon_value(model.transitions, model.rewards, actions, 0), 0.0)


def test_epsilon_greedy_explores_breaks_ties_at_random_and_repeats_from_its_seed():
    rng = np.random.default_rng(0)
    draws = np.array([tabular.epsilon_greedy(np.array([0.0, 1.0, 1.0, -1.0]), 0.2, rng) for _ in range(20_000)])
    frequencies = np.bincount(draws, minlength=4) / len(draws)
    np.testing.assert_allclose(frequencies, [0.05, 0.45, 0.45, 0.05], atol=0.015)
    assert all(isinstance(tabular.epsilon_greedy(np.zeros(3), 0.5, rng), int) for _ in range(10))
    assert {tabular.epsilon_greedy(np.array([0.0, 2.0]), 0.0, rng) for _ in range(50)} == {1}
    first = [tabular.epsilon_greedy(np.zeros(4), 0.3, np.random.default_rng(7)) for _ in range(1)]
    assert first == [tabular.epsilon_greedy(np.zeros(4), 0.3, np.random.default_rng(7))]


@pytest.mark.parametrize("terminated, truncated, bootstraps", [(False, False, True), (True, False, False),
                                                                (False, True, True)])
def test_the_update_bootstraps_except_after_a_terminal_state(terminated, truncated, bootstraps):
    q_table = np.arange(12, dtype=np.float64).reshape(4, 3) / 10
    before = q_table.copy()
    error = tabular.q_learning_update(q_table, 1, 2, 0.7, 3, terminated, truncated, learning_rate=0.5, gamma=0.9)
    target = 0.7 + (0.9 * before[3].max() if bootstraps else 0.0)
    assert error == pytest.approx(target - before[1, 2]) and isinstance(error, float)
    assert q_table[1, 2] == pytest.approx(before[1, 2] + 0.5 * (target - before[1, 2]))
    changed = q_table != before
    assert changed[1, 2] and changed.sum() == 1


def test_epsilon_falls_linearly_then_stays():
    config = tabular.QLearningConfig(episodes=100, epsilon_start=1.0, epsilon_end=0.1, decay_fraction=0.5)
    assert tabular.epsilon_at(0, config) == 1.0
    assert tabular.epsilon_at(25, config) == pytest.approx(0.55)
    assert tabular.epsilon_at(50, config) == pytest.approx(0.1) and tabular.epsilon_at(99, config) == pytest.approx(0.1)


def test_the_learning_rate_falls_linearly_over_the_run():
    config = tabular.QLearningConfig(episodes=11, learning_rate=0.1, learning_rate_end=0.01)
    assert tabular.learning_rate_at(0, config) == pytest.approx(0.1)
    assert tabular.learning_rate_at(5, config) == pytest.approx(0.055)
    assert tabular.learning_rate_at(10, config) == pytest.approx(0.01)


def test_q_learning_finds_the_way_across_an_ice_that_does_not_slip():
    env = gym.make("FrozenLake-v1", is_slippery=False)
    config = tabular.QLearningConfig(episodes=600, learning_rate=0.5, gamma=0.9, log_every=100)
    q_table, history = tabular.q_learning(env, config, seed=0, progress=False)
    actions = tabular.greedy_policy(q_table)
    model = tabular.model_from_env(env)
    assert model.start @ tabular.finite_horizon_value(model.transitions, model.rewards, actions, 100) == 1.0
    lengths = {len(v) for v in history.as_dict().values()}
    assert lengths == {6} and history.episodes == [100, 200, 300, 400, 500, 600]
    assert history.env_steps == sorted(history.env_steps) and history.training_success[-1] > 0.5


def test_q_learning_runs_the_functions_it_is_given_with_both_flags_and_repeats_from_its_seed(lake):
    seen = {"choices": 0, "updates": 0, "truncated": 0, "terminated": 0}

    def counting_choice(q_values, epsilon, rng):
        seen["choices"] += 1
        return tabular.epsilon_greedy(q_values, epsilon, rng)

    def counting_update(q_table, state, action, reward, next_state, terminated, truncated, learning_rate, gamma):
        seen["updates"] += 1
        seen["terminated"] += terminated
        seen["truncated"] += truncated
        return tabular.q_learning_update(q_table, state, action, reward, next_state, terminated, truncated,
                                         learning_rate, gamma)

    config = tabular.QLearningConfig(episodes=300, log_every=100, epsilon_end=0.0, decay_fraction=0.01)
    functions = tabular.QLearningFunctions(epsilon_greedy=counting_choice, q_learning_update=counting_update)
    q_table, history = tabular.q_learning(lake, config, seed=1, functions=functions, progress=False)
    assert seen["choices"] == seen["updates"] == history.env_steps[-1]
    assert seen["terminated"] + seen["truncated"] == config.episodes  # each episode ends once, by one flag or the other
    again, _ = tabular.q_learning(lake, config, seed=1, progress=False)
    np.testing.assert_array_equal(q_table, again)


def test_an_update_that_returns_no_td_error_is_a_clear_error(lake):
    def silent_update(q_table, *args):
        tabular.q_learning_update(q_table, *args)

    config = dataclasses.replace(tabular.QLearningConfig(), episodes=20, log_every=10)
    with pytest.raises(TypeError, match="must return the TD error"):
        tabular.q_learning(lake, config, seed=0, functions=tabular.QLearningFunctions(q_learning_update=silent_update),
                           progress=False)

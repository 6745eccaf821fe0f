"""Tabular RL: dynamic programming on a known model, and Q-learning from samples (lesson 00's foundations).

A finite MDP with S states and A actions is held as two arrays (:class:`TabularModel`): ``transitions`` (S, A, S),
the probabilities p(s' | s, a), and ``rewards`` (S, A), the expected reward r(s, a) of a step. A terminal state is
*absorbing*, as in Gymnasium's tables: every action leads back to it with reward 0, so its value is 0 and dynamic
programming needs no special case for it. Q-learning learns from transitions one at a time instead, and there the
``terminated`` flag is what stops the target from looking past the end of an episode.

All randomness goes through a ``np.random.Generator`` that the caller passes in.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import NamedTuple

import gymnasium as gym
import numpy as np

from rlcourse.progress import progress_bar

FROZEN_LAKE_ARROWS = ("←", "↓", "→", "↑")
"""FrozenLake's actions 0-3 (left, down, right, up), as arrows for plots"""


class TabularModel(NamedTuple):
    """A finite MDP's model, read from a Gymnasium env's transition table by :func:`model_from_env`."""

    transitions: np.ndarray
    """(S, A, S) p(s' | s, a); each [s, a] row sums to 1"""
    rewards: np.ndarray
    """(S, A) expected reward of a step, r(s, a) = sum_{s'} p(s' | s, a) r(s, a, s')"""
    start: np.ndarray
    """(S,) the distribution of the first state of an episode"""


def model_from_env(env: gym.Env) -> TabularModel:
    """The model of a toy-text env (FrozenLake, CliffWalking, Taxi) from its table ``env.unwrapped.P``.

    ``P[s][a]`` is a list of ``(probability, next_state, reward, terminated)``; a terminal state's entries lead back to
    it with reward 0 (Gymnasium builds them so), which makes it absorbing with value 0.
    """
    table = env.unwrapped.P
    num_states, num_actions = env.observation_space.n, env.action_space.n
    transitions = np.zeros((num_states, num_actions, num_states))
    rewards = np.zeros((num_states, num_actions))
    for state in range(num_states):
        for action in range(num_actions):
            for probability, next_state, reward, _ in table[state][action]:
                transitions[state, action, next_state] += probability
                rewards[state, action] += probability * reward
    start = np.asarray(getattr(env.unwrapped, "initial_state_distrib", np.eye(num_states)[0]), dtype=np.float64)
    return TabularModel(transitions, rewards, start)


def random_model(rng: np.random.Generator, num_states: int, num_actions: int) -> TabularModel:
    """A random MDP with generic numbers (for checks and tests): dynamics (S, A, S) drawn from a flat Dirichlet,
    rewards (S, A) standard normal, the start uniform."""
    transitions = rng.dirichlet(np.ones(num_states), size=(num_states, num_actions))
    return TabularModel(transitions, rng.normal(size=(num_states, num_actions)), np.full(num_states, 1 / num_states))


# ---- dynamic programming: the Bellman equations on a known model ----------------------------------
def policy_evaluation(transitions: np.ndarray, rewards: np.ndarray, policy: np.ndarray, gamma: float,
                      tolerance: float = 1e-8, max_sweeps: int = 100_000) -> np.ndarray:
    """V^pi by iterating the Bellman expectation equation until a sweep changes no value by ``tolerance`` or more.

    V(s) <- sum_a pi(a | s) [ r(s, a) + gamma sum_{s'} p(s' | s, a) V(s') ], for all s at once, from V = 0.

    Args:
        transitions: (S, A, S) p(s' | s, a).
        rewards: (S, A) expected reward r(s, a).
        policy: (S, A) pi(a | s); each row sums to 1.
        gamma: the discount factor in [0, 1).
        tolerance: stop after the first sweep whose largest change is below it.
        max_sweeps: stop after this many sweeps whatever the change (a guard against a loop that never converges).

    Returns:
        (S,) float64 V^pi.
    """
    values = np.zeros(transitions.shape[0])
    for _ in range(max_sweeps):
        q_values = rewards + gamma * transitions @ values  # (S, A): one step, then V of where it leads
        new_values = (policy * q_values).sum(axis=1)
        change = np.max(np.abs(new_values - values))
        values = new_values
        if change < tolerance:
            break
    return values


def value_iteration(transitions: np.ndarray, rewards: np.ndarray, gamma: float, tolerance: float = 1e-8,
                    max_sweeps: int = 100_000) -> np.ndarray:
    """Q* by iterating the Bellman optimality equation until a sweep changes no value by ``tolerance`` or more.

    Q(s, a) <- r(s, a) + gamma sum_{s'} p(s' | s, a) max_{a'} Q(s', a'), for all (s, a) at once, from Q = 0.

    Args:
        transitions: (S, A, S) p(s' | s, a).
        rewards: (S, A) expected reward r(s, a).
        gamma: the discount factor in [0, 1).
        tolerance: stop after the first sweep whose largest change is below it.
        max_sweeps: stop after this many sweeps whatever the change.

    Returns:
        (S, A) float64 Q*; V* is its row maximum and a greedy policy its row argmax.
    """
    q_values = np.zeros(rewards.shape)
    for _ in range(max_sweeps):
        new_q_values = rewards + gamma * transitions @ q_values.max(axis=1)
        change = np.max(np.abs(new_q_values - q_values))
        q_values = new_q_values
        if change < tolerance:
            break
    return q_values


def greedy_policy(q_values: np.ndarray) -> np.ndarray:
    """The greedy action of every state, (S, A) -> (S,) int64 (the first of tied actions: deterministic, to evaluate)."""
    return np.argmax(q_values, axis=1)


def one_hot_policy(actions: np.ndarray, num_actions: int) -> np.ndarray:
    """A deterministic policy as probabilities: actions (S,) -> pi (S, A), 1 at the chosen action."""
    return np.eye(num_actions)[np.asarray(actions)]


def finite_horizon_value(transitions: np.ndarray, rewards: np.ndarray, actions: np.ndarray, horizon: int) -> np.ndarray:
    """The expected undiscounted reward within ``horizon`` steps of the deterministic policy ``actions`` (S,), per start.

    V_0 = 0, V_h(s) = r(s, pi(s)) + sum_{s'} p(s' | s, pi(s)) V_{h-1}(s'). On FrozenLake (reward 1 at the goal only,
    the goal absorbing) V_horizon(s) is the probability of reaching the goal within the time limit: an exact success
    rate, with no evaluation noise.

    Returns:
        (S,) float64.
    """
    states = np.arange(transitions.shape[0])
    step_transitions, step_rewards = transitions[states, actions], rewards[states, actions]  # (S, S), (S,)
    values = np.zeros(len(states))
    for _ in range(horizon):
        values = step_rewards + step_transitions @ values
    return values


# ---- Q-learning: the pieces a learner writes -----------------------------------------------------
def epsilon_greedy(q_values: np.ndarray, epsilon: float, rng: np.random.Generator) -> int:
    """With probability epsilon a uniformly random action, else a greedy one, ties broken at random.

    The random action may be the greedy one: with A actions and no tie, the greedy action comes with probability
    1 - epsilon + epsilon / A. Breaking ties at random matters at the start, when all values are 0.

    Args:
        q_values: (A,) the values of one state's actions.
        epsilon: the exploration rate in [0, 1].
        rng: the generator every draw comes from.

    Returns:
        the action, a Python int.
    """
    if rng.random() < epsilon:
        return int(rng.integers(len(q_values)))
    best = np.flatnonzero(q_values == np.max(q_values))
    return int(best[rng.integers(len(best))])


def q_learning_update(q_table: np.ndarray, state: int, action: int, reward: float, next_state: int,
                      terminated: bool, truncated: bool, learning_rate: float, gamma: float) -> float:
    """One Q-learning step on a transition (s, a, r, s'): move Q(s, a) towards r + gamma max_a' Q(s', a').

    The target bootstraps from the next state unless the episode *terminated* there (a terminal state has no future:
    the target is r). A *truncated* episode (the time limit) still bootstraps: its state had a future that the clock
    cut off.

    Args:
        q_table: (S, A) float64, changed in place at [state, action] only.
        state, action, reward, next_state: the transition.
        terminated: the episode ended at next_state (a hole or the goal).
        truncated: the time limit cut the episode at next_state.
        learning_rate: the step size alpha in (0, 1].
        gamma: the discount factor.

    Returns:
        the TD error target - Q(s, a) before the update, a Python float.
    """
    target = reward if terminated else reward + gamma * np.max(q_table[next_state])
    error = target - q_table[state, action]
    q_table[state, action] += learning_rate * error
    return float(error)


@dataclass(frozen=True)
class QLearningFunctions:
    """The pieces of Q-learning a lesson's learner writes; :func:`q_learning` calls these (defaults: the references)."""

    epsilon_greedy: Callable = epsilon_greedy
    """(q_values (A,), epsilon, rng) -> action"""
    q_learning_update: Callable = q_learning_update
    """(q_table (S, A), state, action, reward, next_state, terminated, truncated, learning_rate, gamma) -> TD error"""


@dataclass(frozen=True)
class QLearningConfig:
    """The settings of :func:`q_learning`."""

    episodes: int = 10_000
    """training episodes (each ends at a terminal state or the env's time limit)"""
    learning_rate: float = 0.1
    """alpha at the first episode: how far one update moves Q(s, a) towards its target"""
    learning_rate_end: float = 0.01
    """alpha at the last episode; it falls linearly in between (a small step at the end averages the noisy targets)"""
    gamma: float = 0.99
    """the discount factor"""
    epsilon_start: float = 1.0
    """the exploration rate of the first episode"""
    epsilon_end: float = 0.05
    """the exploration rate from the end of the decay on"""
    decay_fraction: float = 0.5
    """epsilon falls linearly from start to end over this fraction of the episodes"""
    log_every: int = 100
    """episodes between two rows of the history"""


def epsilon_at(episode: int, config: QLearningConfig) -> float:
    """The exploration rate of an episode: linear from ``epsilon_start`` to ``epsilon_end``, then constant."""
    decay_episodes = max(1, round(config.decay_fraction * config.episodes))
    fraction = min(episode / decay_episodes, 1.0)
    return config.epsilon_start + fraction * (config.epsilon_end - config.epsilon_start)


def learning_rate_at(episode: int, config: QLearningConfig) -> float:
    """The learning rate of an episode: linear from ``learning_rate`` at the first to ``learning_rate_end`` at the last."""
    fraction = episode / max(1, config.episodes - 1)
    return config.learning_rate + fraction * (config.learning_rate_end - config.learning_rate)


@dataclass
class QLearningHistory:
    """What :func:`q_learning` saw, one row per ``config.log_every`` episodes (lists of equal length)."""

    episodes: list[int] = field(default_factory=list)
    """training episodes so far"""
    env_steps: list[int] = field(default_factory=list)
    """env steps so far"""
    wall_time_s: list[float] = field(default_factory=list)
    """seconds since the training started"""
    epsilon: list[float] = field(default_factory=list)
    """the exploration rate of the row's last episode"""
    training_success: list[float] = field(default_factory=list)
    """the share of the row's episodes that reached a reward (the goal, on FrozenLake), exploring as they went"""
    mean_abs_td_error: list[float] = field(default_factory=list)
    """the mean |TD error| of the row's updates, as the update returned them"""
    greedy_actions: list[np.ndarray] = field(default_factory=list)
    """(S,) the greedy policy of the Q-table at the row: evaluate it afterwards (on a model, or by playing)"""

    def as_dict(self) -> dict[str, list]:
        return asdict(self)


def q_learning(env: gym.Env, config: QLearningConfig, seed: int,
               functions: QLearningFunctions = QLearningFunctions(),
               progress: bool = True) -> tuple[np.ndarray, QLearningHistory]:
    """Tabular Q-learning on a discrete env, from its transitions alone (it never reads a model).

    Each episode: reset; then, until it terminates or is truncated, choose an action epsilon-greedily from the
    current state's values (``functions.epsilon_greedy``), step, and update that one entry of the table
    (``functions.q_learning_update``, which gets both flags). Epsilon and the learning rate follow
    :func:`epsilon_at` and :func:`learning_rate_at`.

    Args:
        env: an env with Discrete observation and action spaces (``FrozenLake-v1``).
        config: the settings.
        seed: seeds the generator of every draw (actions, and the seed of each episode's reset).
        functions: the pieces that choose and update.
        progress: show a progress bar.

    Returns:
        (the Q-table (S, A) float64, the :class:`QLearningHistory`).
    """
    rng = np.random.default_rng(seed)
    q_table = np.zeros((env.observation_space.n, env.action_space.n))
    history = QLearningHistory()
    env_steps, successes, td_errors = 0, 0, []
    start = time.perf_counter()
    bar = progress_bar(config.episodes, f"Q-learning, seed {seed}", unit="episode") if progress else None
    for episode in range(config.episodes):
        epsilon, learning_rate = epsilon_at(episode, config), learning_rate_at(episode, config)
        state, _ = env.reset(seed=int(rng.integers(2**31)))
        episode_reward = 0.0
        while True:
            action = functions.epsilon_greedy(q_table[state].copy(), epsilon, rng)  # a copy: the table is not its to change
            next_state, reward, terminated, truncated, _ = env.step(action)
            td_errors.append(functions.q_learning_update(q_table, state, action, float(reward), next_state,
                                                         bool(terminated), bool(truncated), learning_rate,
                                                         config.gamma))
            env_steps += 1
            episode_reward += float(reward)
            state = next_state
            if terminated or truncated:
                break
        successes += episode_reward > 0
        if (episode + 1) % config.log_every == 0 or episode + 1 == config.episodes:
            done_in_row = (episode + 1) - (history.episodes[-1] if history.episodes else 0)
            history.episodes.append(episode + 1)
            history.env_steps.append(env_steps)
            history.wall_time_s.append(time.perf_counter() - start)
            history.epsilon.append(epsilon)
            history.training_success.append(successes / done_in_row)
            history.mean_abs_td_error.append(_mean_abs_td_error(td_errors, functions.q_learning_update))
            history.greedy_actions.append(greedy_policy(q_table))
            successes, td_errors = 0, []
            if bar is not None:
                bar.update(done_in_row)
                bar.set_postfix(success=f"{history.training_success[-1]:.2f}", epsilon=f"{epsilon:.2f}")
    if bar is not None:
        bar.close()
    return q_table, history


def _mean_abs_td_error(td_errors: list, update: Callable) -> float:
    """The mean |TD error| of a row's updates, or a clear error where the update returned something else."""
    wrong = [e for e in td_errors if isinstance(e, bool) or not isinstance(e, (int, float, np.number))]
    if wrong:
        raise TypeError(f"{getattr(update, '__name__', 'the update')} returned {wrong[0]!r}; it must return the TD "
                        "error target - Q(s, a), before the update, as a float")
    return float(np.mean(np.abs(td_errors)))

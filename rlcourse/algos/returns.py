"""Returns of an episode: the quantity every RL algorithm in the course optimises."""

from __future__ import annotations

import numpy as np


def discounted_return(rewards: np.ndarray, gamma: float) -> float:
    """The discounted return G = sum_t gamma^t r_t of one episode.

    Args:
        rewards: (T,) the rewards r_0 ... r_{T-1} in the order they were received.
        gamma: the discount factor in [0, 1].
    """
    rewards = np.asarray(rewards, dtype=np.float64)
    return float(np.sum(rewards * gamma ** np.arange(len(rewards))))


def discounted_returns_to_go(rewards: np.ndarray, gamma: float) -> np.ndarray:
    """The discounted return from every step onward, G_t = r_t + gamma G_{t+1}.

    Args:
        rewards: (T,) rewards of one episode.
        gamma: the discount factor in [0, 1].

    Returns:
        (T,) float64 array; element 0 equals :func:`discounted_return`.
    """
    rewards = np.asarray(rewards, dtype=np.float64)
    returns = np.zeros_like(rewards)
    running = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        running = rewards[t] + gamma * running
        returns[t] = running
    return returns

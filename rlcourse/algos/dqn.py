"""DQN on Pong pixels: the reference implementation of lesson 02.

Read top to bottom, in CleanRL's order: the configuration, the replay memory, the Q-network,
acting (greedy, epsilon-greedy, the epsilon schedule), the targets and the loss (each a small
function the lesson turns into an exercise), one update (also an exercise; :class:`DQNFunctions`
passes a learner's own pieces to the training), then the training loop, evaluation and the
checkpoint helpers.

DQN (Mnih et al. 2015) learns Q(s, a), the discounted return expected after action a in state s
when acting greedily afterwards, by regressing Q(s, a) onto the Bellman optimality target
``y = r + gamma * (1 - terminated) * max_a' Q'(s', a')``. Three things keep the deep version from
diverging:

* a *replay memory*: each update learns from transitions drawn at random from the last
  ``replay_capacity``, not from the last few correlated steps;
* a *target network* Q': a copy of Q, refreshed every ``target_update_every`` updates, gives
  the targets, so they stand still while Q regresses onto them;
* the *Huber loss*: quadratic near 0, linear beyond ``huber_delta``, so one surprising
  transition cannot send a huge gradient.

*Double DQN* (van Hasselt et al. 2016) picks the next action with Q and values it with Q': the
max over noisy estimates is biased upwards, and taking it from one network and the value from
another removes most of the bias (the overestimation that TD3 fixes again for continuous actions).

A point is an episode here: a transition that ends a point (reward +1 or -1) is terminal, as
lesson 01's reward-to-go restarts at every point. Q(s, a) is then the discounted outcome of the
point being played, in [-1, 1]. A game cut by the time limit is not terminal: its last
transition is not stored (its next screen is the next game's).

The network sees what lesson 01's improved agent sees (the frame and its difference from the
previous one, also summed over blocks; :class:`~rlcourse.algos.policy_gradient.PongInputs`) through
the same sparse first layer, so the two lessons' agents differ only in how they learn.

Symbols: ``N`` games played at once, ``B`` a batch of transitions, ``D`` input size, ``A`` actions.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from rlcourse.algos.policy_gradient import (
    DOWN,
    FRAME_SIZE,
    GAMES,
    UP,
    PolicyNetwork,
    PongInputs,
    _GameGroups,
    block_sparse_inputs,
    game_env,
    sparse_batch,
)
from rlcourse.budgets import TrainingBudget
from rlcourse.checkpoints import CheckpointError, load_checkpoint, save_checkpoint
from rlcourse.evaluation import evaluate as evaluate_policy
from rlcourse.progress import BudgetBar

RECENT_GAMES = 20  # the history's and the progress bar's return: the mean of the last this many finished games


@dataclass
class DQNConfig:
    """DQN's hyperparameters (CleanRL's names where it has the same one). Defaults: double DQN."""

    block_sizes: tuple[int, ...] = (2, 4, 8)
    """the inputs summed over k x k blocks, for each k: lesson 01's improved agent's without its full-resolution
    copy (``1``), which would make the first layer about four times as large (results/02_research.md)"""
    hidden_size: int = 200
    """hidden units H"""
    actions: tuple[int, ...] = (UP, DOWN)
    """the env actions the Q-network values (ALE numbers: 2 = up, 3 = down, 0 = stay)"""
    num_envs: int = 16
    """games played side by side; one network call acts in all of them"""
    num_workers: int = 1
    """processes that step games: 1, or 2 (a worker process steps half of them)"""
    gamma: float = 0.99
    """discount per env step (a point ends the episode: see the module's docstring)"""
    learning_rate: float = 2.5e-4
    """Adam's step size"""
    batch_size: int = 128
    """transitions per update"""
    replay_capacity: int = 100_000
    """transitions the replay memory holds (each takes 3.2 kB: its two observations as bits)"""
    learning_starts: int = 20_000
    """env steps played (epsilon-greedily) before the first update"""
    env_steps_per_update: int = 64
    """one update per this many env steps of all games together (replay ratio: batch_size / this, 2 here: each
    transition is drawn about twice)"""
    target_update_every: int = 250
    """copy Q into the target network every this many updates"""
    epsilon_start: float = 1.0
    """the probability of a random action at the start"""
    epsilon_end: float = 0.02
    """... and after ``epsilon_decay_steps`` env steps (linear in between)"""
    epsilon_decay_steps: int = 250_000
    """env steps over which epsilon falls"""
    huber_delta: float = 1.0
    """the Huber loss is quadratic within +- this of the target, linear beyond"""
    max_grad_norm: float = 10.0
    """gradients are rescaled to at most this global norm"""
    double_q: bool = True
    """double DQN's target (the online network picks the next action, the target network values it)"""
    env_kwargs: dict = field(default_factory=dict)
    """keyword arguments of :class:`~rlcourse.envs.pixel_pong.PixelPongEnv` (default difficulty if empty)"""
    game: str = "pixel_pong"
    """``"pixel_pong"`` or ``"ale_pong"`` (real Atari Pong; ``num_workers`` is then the number of ale-py's threads)"""
    input_kind: str = "frame_and_difference"
    """what the network sees (fixed: the replay memory stores the frame and the previous one)"""

    def __post_init__(self) -> None:
        if self.input_kind != "frame_and_difference":
            raise ValueError(f"DQN's inputs are 'frame_and_difference', got input_kind={self.input_kind!r}")
        for name in ("num_envs", "batch_size", "replay_capacity", "env_steps_per_update", "target_update_every",
                     "epsilon_decay_steps"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be at least 1, got {getattr(self, name)!r}")
        if self.num_workers not in (1, 2):
            raise ValueError(f"num_workers must be 1 or 2, got {self.num_workers!r}")
        if self.game not in GAMES:
            raise ValueError(f"game must be one of {GAMES}, got {self.game!r}")
        if not (0.0 <= self.epsilon_end <= 1.0 and 0.0 <= self.epsilon_start <= 1.0):
            raise ValueError(f"epsilon_start and epsilon_end must be probabilities in [0, 1], got "
                             f"{self.epsilon_start!r} and {self.epsilon_end!r}")

    @classmethod
    def plain(cls, **changes: Any) -> DQNConfig:
        """DQN as in Mnih et al. 2015: the plain max target (no double Q)."""
        return cls(**{"double_q": False, **changes})


# ---- the replay memory ----------------------------------------------------------------------
class SparseInputs(NamedTuple):
    """B network inputs given by their nonzero entries (``PolicyNetwork.forward_sparse``'s arguments)."""

    indices: torch.Tensor
    """(nnz,) int64: positions in 0..D-1 of the nonzero inputs of all B rows"""
    offsets: torch.Tensor
    """(B,) int64: where each row's entries start in ``indices``"""
    signs: torch.Tensor
    """(nnz,) float32: the input values there"""

    @classmethod
    def from_pixels(cls, pixels: np.ndarray, block_sizes: Sequence[int]) -> SparseInputs:
        """(B, 2 * 6400) int8 pixel inputs (:meth:`PongInputs.pixel_inputs`) -> their sparse form."""
        return cls(*sparse_batch(*block_sparse_inputs(pixels, block_sizes), num_rows=len(pixels)))


class Batch(NamedTuple):
    """B transitions (s, a, r, s', terminated), as :meth:`ReplayMemory.sample` gives them."""

    observations: SparseInputs
    """the B observations s, ready for the Q-network"""
    actions: torch.Tensor
    """(B,) int64: the indices (into the A outputs) of the actions taken"""
    rewards: torch.Tensor
    """(B,) float32: +1, -1 (the point ended) or 0"""
    next_observations: SparseInputs
    """the B observations s' that followed"""
    terminated: torch.Tensor
    """(B,) float32: 1.0 where the point ended at s' (no future value), 0.0 otherwise"""


def pack_observations(pixels: np.ndarray) -> np.ndarray:
    """(N, 2 * 6400) int8 frame-and-difference inputs -> (N, 1600) uint8: the frame and the previous one, as bits."""
    frame = pixels[:, :FRAME_SIZE]
    previous = frame - pixels[:, FRAME_SIZE:]  # the difference is frame - previous: both are 0s and 1s
    return np.packbits(np.concatenate([frame, previous], axis=1).astype(bool), axis=1)


def unpack_observations(packed: np.ndarray) -> np.ndarray:
    """The inverse of :func:`pack_observations`: (N, 1600) uint8 -> (N, 2 * 6400) int8."""
    bits = np.unpackbits(packed, axis=1, count=2 * FRAME_SIZE).astype(np.int8)
    frame, previous = bits[:, :FRAME_SIZE], bits[:, FRAME_SIZE:]
    return np.concatenate([frame, frame - previous], axis=1)


class ReplayMemory:
    """A ring buffer of transitions; observations are stored as bits (:func:`pack_observations`).

    Once ``capacity`` transitions are stored, each new one overwrites the oldest.

    Args:
        capacity: how many transitions it holds.
        block_sizes: the Q-network's input blocks, for the batches :meth:`sample` returns.
    """

    def __init__(self, capacity: int, block_sizes: Sequence[int] = (1, 2, 4, 8)):
        self.capacity = int(capacity)
        self.block_sizes = tuple(block_sizes)
        packed_size = 2 * FRAME_SIZE // 8
        self.observations = np.zeros((capacity, packed_size), np.uint8)
        self.next_observations = np.zeros((capacity, packed_size), np.uint8)
        self.actions = np.zeros(capacity, np.int64)
        self.rewards = np.zeros(capacity, np.float32)
        self.terminated = np.zeros(capacity, np.float32)
        self.position = 0  # where the next transition goes
        self.size = 0  # how many are stored

    def __len__(self) -> int:
        return self.size

    def __repr__(self) -> str:
        return f"ReplayMemory(capacity={self.capacity}, {self.size} stored)"

    def add(self, observations: np.ndarray, actions: np.ndarray, rewards: np.ndarray, next_observations: np.ndarray,
            terminated: np.ndarray) -> None:
        """Store n transitions at once: pixel inputs (n, 2 * 6400) int8, action indices (n,), rewards (n,),
        next pixel inputs (n, 2 * 6400) int8, terminated (n,) bool."""
        count = len(actions)
        if count > self.capacity:
            raise ValueError(f"cannot add {count} transitions at once to a memory of capacity {self.capacity}")
        rows = (self.position + np.arange(count)) % self.capacity
        self.observations[rows] = pack_observations(observations)
        self.next_observations[rows] = pack_observations(next_observations)
        self.actions[rows] = actions
        self.rewards[rows] = rewards
        self.terminated[rows] = terminated
        self.position = int((self.position + count) % self.capacity)
        self.size = min(self.size + count, self.capacity)

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        """``batch_size`` transitions drawn uniformly, with replacement, from the stored ones.

        The indices are ``rng.integers(0, len(self), size=batch_size)``, so the same generator state
        gives the same batch.
        """
        if self.size == 0:
            raise ValueError("the replay memory is empty: add transitions before sampling")
        rows = rng.integers(0, self.size, size=batch_size)
        return Batch(
            SparseInputs.from_pixels(unpack_observations(self.observations[rows]), self.block_sizes),
            torch.from_numpy(self.actions[rows]),
            torch.from_numpy(self.rewards[rows]),
            SparseInputs.from_pixels(unpack_observations(self.next_observations[rows]), self.block_sizes),
            torch.from_numpy(self.terminated[rows]),
        )


# ---- the Q-network ----------------------------------------------------------------------------
class QNetwork(nn.Module):
    """``Q(s, .)``: sparse inputs (B rows) -> (B, A) action values.

    Lesson 01's network (:class:`~rlcourse.algos.policy_gradient.PolicyNetwork`, ``D -> H (ReLU) -> A``
    with a sparse first layer); its A outputs are read as action values instead of logits.

    Args:
        input_size: D, ``PongInputs("frame_and_difference", block_sizes=...).size``.
        hidden_size: H.
        actions: the env's action numbers the outputs stand for.
    """

    def __init__(self, input_size: int, hidden_size: int = 200, actions: Sequence[int] = (UP, DOWN)):
        super().__init__()
        self.body = PolicyNetwork(input_size, hidden_size, actions)
        self.actions = self.body.actions

    def forward(self, inputs: SparseInputs) -> torch.Tensor:
        return self.body.forward_sparse(*inputs)[0]


def make_q_network(config: DQNConfig) -> QNetwork:
    """The network :func:`train` trains for ``config``."""
    size = PongInputs(config.input_kind, block_sizes=config.block_sizes).size
    return QNetwork(size, config.hidden_size, config.actions)


def check_inputs_match(q_network: QNetwork, config: DQNConfig) -> None:
    """Raises a ValueError that says what to pass when ``q_network`` reads another number of inputs than
    ``config``'s ``block_sizes`` make (a network saved with other inputs, e.g. the full-resolution ones)."""
    expected = PongInputs(config.input_kind, block_sizes=config.block_sizes).size
    got = q_network.body.input_size
    if got != expected:
        known = {PongInputs(config.input_kind, block_sizes=blocks).size: blocks
                 for blocks in ((1, 2, 4, 8), (2, 4, 8), (1, 4), (1,))}
        hint = (f"it was trained with block_sizes={known[got]}: pass DQNConfig(block_sizes={known[got]})"
                if got in known else "pass the DQNConfig(block_sizes=...) it was trained with")
        raise ValueError(f"the Q-network reads {got:,} inputs, but DQNConfig(block_sizes={config.block_sizes}) makes "
                         f"{expected:,}: {hint}")


def make_optimizer(q_network: QNetwork, config: DQNConfig) -> torch.optim.Optimizer:
    """Adam over Q's parameters; PyTorch's fused Adam, the same maths as the default one, steps the large first
    layer faster on a CPU (results/02_research.md)."""
    return torch.optim.Adam(q_network.parameters(), lr=config.learning_rate, fused=True)


# ---- acting -----------------------------------------------------------------------------------
def greedy_actions(q_values: torch.Tensor) -> torch.Tensor:
    """The action index of the largest value in each row: (B, A) -> (B,) int64."""
    return q_values.argmax(dim=-1)


def epsilon_greedy_actions(q_values: torch.Tensor, epsilon: float, generator: torch.Generator | None = None
                           ) -> torch.Tensor:
    """With probability ``epsilon`` a uniformly random action, else the greedy one, per row: (B, A) -> (B,) int64.

    (A random action may be the greedy one: the greedy action's probability is 1 - epsilon + epsilon / A.)
    """
    batch, num_actions = q_values.shape
    explore = torch.rand(batch, generator=generator) < epsilon
    random_actions = torch.randint(num_actions, (batch,), generator=generator)
    return torch.where(explore, random_actions, greedy_actions(q_values))


def epsilon_at(env_steps: int, start: float, end: float, decay_steps: int) -> float:
    """The exploration rate after ``env_steps``: from ``start`` linearly down to ``end`` at ``decay_steps``, then ``end``."""
    fraction = min(env_steps / decay_steps, 1.0)
    return start + fraction * (end - start)


# ---- the targets and the loss -----------------------------------------------------------------
def q_learning_target(rewards: torch.Tensor, next_q_values: torch.Tensor, terminated: torch.Tensor,
                      gamma: float) -> torch.Tensor:
    """DQN's target ``y = r + gamma * (1 - terminated) * max_a' Q'(s', a')``.

    Args:
        rewards: (B,) r.
        next_q_values: (B, A) the target network's values of the next observations.
        terminated: (B,) 1.0 where s' ends the episode (no future), 0.0 otherwise.
        gamma: discount factor.

    Returns:
        (B,) targets.
    """
    return rewards + gamma * (1.0 - terminated) * next_q_values.max(dim=1).values


def double_q_learning_target(rewards: torch.Tensor, next_q_online: torch.Tensor, next_q_target: torch.Tensor,
                             terminated: torch.Tensor, gamma: float) -> torch.Tensor:
    """Double DQN's target ``y = r + gamma * (1 - terminated) * Q'(s', argmax_a' Q(s', a'))``.

    Args:
        rewards, terminated, gamma: as :func:`q_learning_target`'s.
        next_q_online: (B, A) the online network's values of the next observations (picks a').
        next_q_target: (B, A) the target network's values of them (values a').

    Returns:
        (B,) targets.
    """
    next_actions = greedy_actions(next_q_online)
    next_values = next_q_target.gather(1, next_actions.unsqueeze(1)).squeeze(1)
    return rewards + gamma * (1.0 - terminated) * next_values


def huber_loss(q_values: torch.Tensor, targets: torch.Tensor, delta: float = 1.0) -> torch.Tensor:
    """Mean Huber loss of Q(s, a) against the targets: (B,), (B,) -> scalar.

    Per transition ``0.5 * e^2`` for ``|e| <= delta``, else ``delta * (|e| - 0.5 * delta)``, where
    ``e = Q(s, a) - y``: the gradient is the error, clipped to +-delta.
    """
    return F.huber_loss(q_values, targets, delta=delta)


# ---- one update -------------------------------------------------------------------------------
def update(q_network: QNetwork, target_network: QNetwork, optimizer: torch.optim.Optimizer, batch: Batch,
           config: DQNConfig, functions: DQNFunctions | None = None) -> dict[str, float]:
    """One learning step of Q on ``batch``.

    In this order: (1) the targets, without gradient, from the target network (double DQN: the
    online network picks the next action); (2) Q(s, a) of the actions taken; (3) the Huber loss;
    (4) ``zero_grad``, ``backward``, the gradient's norm clipped to ``config.max_grad_norm``, ``step``.
    The target network is not changed here: :func:`train` copies Q into it every
    ``config.target_update_every`` updates.

    Args:
        q_network: Q; changed in place.
        target_network: Q'.
        optimizer: over ``q_network``'s parameters.
        batch: B transitions (:class:`Batch`).
        config: reads ``gamma``, ``double_q``, ``huber_delta``, ``max_grad_norm``.
        functions: the targets and the loss to use (None: this module's references).

    Returns:
        ``loss`` and ``q`` (the mean of Q(s, a) over the batch): Python floats.
    """
    functions = functions if functions is not None else DQNFunctions()
    with torch.no_grad():  # the targets are constants of the regression
        next_q_target = target_network(batch.next_observations)
        if config.double_q:
            targets = functions.double_q_learning_target(batch.rewards, q_network(batch.next_observations),
                                                         next_q_target, batch.terminated, config.gamma)
        else:
            targets = functions.q_learning_target(batch.rewards, next_q_target, batch.terminated, config.gamma)
    q_values = q_network(batch.observations).gather(1, batch.actions.unsqueeze(1)).squeeze(1)
    loss = functions.huber_loss(q_values, targets, config.huber_delta)
    optimizer.zero_grad()
    loss.backward()
    nn.utils.clip_grad_norm_(q_network.parameters(), config.max_grad_norm)
    optimizer.step()
    return {"loss": float(loss.detach()), "q": float(q_values.detach().mean())}


# ---- training -------------------------------------------------------------------------------
LOG_EVERY_ENV_STEPS = 20_000
""":class:`History` gets one row per this many env steps"""


@dataclass
class History:
    """What :func:`train` measured, one row per ``LOG_EVERY_ENV_STEPS`` env steps (lists of equal length)."""

    env_steps: list[int] = field(default_factory=list)
    """env steps played so far, all games together"""
    wall_time_s: list[float] = field(default_factory=list)
    """seconds since the training started"""
    epsilon: list[float] = field(default_factory=list)
    """the exploration rate at the row"""
    point_win_rate: list[float] = field(default_factory=list)
    """fraction of the points finished since the previous row that the agent won"""
    mean_return: list[float] = field(default_factory=list)
    """mean return of the last 20 finished games (nan until one finishes)"""
    games: list[int] = field(default_factory=list)
    """finished games so far"""
    updates: list[int] = field(default_factory=list)
    """updates made so far"""
    loss: list[float] = field(default_factory=list)
    """mean Huber loss of the updates since the previous row (nan before the first)"""
    q: list[float] = field(default_factory=list)
    """mean Q(s, a) over those updates' batches: compare it with what the points are worth"""

    def add(self, **row: float) -> None:
        for name, value in row.items():
            getattr(self, name).append(value)

    def as_dict(self) -> dict[str, list]:
        return asdict(self)


def _checked_statistics(stats, update_function: Callable) -> dict[str, float]:
    """``stats`` if it is the dict :func:`update` returns, else a clear error naming the update function."""
    if not isinstance(stats, dict) or set(stats) != {"loss", "q"}:
        keys = sorted(stats) if isinstance(stats, dict) else type(stats).__name__
        raise ValueError(f"{getattr(update_function, '__name__', 'update')} returned {keys}; it must return "
                         "{'loss': float, 'q': float}, as the reference update does")
    return stats


class TrainingLog:
    """The course's bookkeeping around :func:`training_loop`: the :class:`History`, the progress bar, the callback.

    The loop reports each step (:meth:`step`) and each update's statistics (:meth:`learned`); the log counts the
    points won and lost and the finished games, and writes a row of the history every ``every_env_steps`` env steps
    and at the step that ends the budget.

    Args:
        budget: the loop's budget (its clock gives the rows' ``wall_time_s``; its end, the last row).
        q_network: passed to ``callback``.
        bar: the progress bar to update each step (None: none).
        callback: called as ``callback(history, q_network)`` after every row.
        log_every_seconds: also print a line this often.
        every_env_steps: env steps between rows.
        clock: seconds since the training started (default: the budget's clock); a check passes a fixed one.
    """

    def __init__(self, budget: TrainingBudget, q_network: QNetwork | None = None, bar: BudgetBar | None = None,
                 callback: Callable[[History, QNetwork], None] | None = None, log_every_seconds: float | None = None,
                 every_env_steps: int = LOG_EVERY_ENV_STEPS, clock: Callable[[], float] | None = None) -> None:
        self.history = History()
        self.budget, self.q_network, self.bar, self.callback = budget, q_network, bar, callback
        self.log_every_seconds, self.every_env_steps = log_every_seconds, int(every_env_steps)
        self.clock = clock
        self.finished_returns: list[float] = []
        self.points_won = self.points_lost = 0
        self.row_stats: list[dict[str, float]] = []
        self.next_row_steps = self.every_env_steps
        self.last_log_s = 0.0

    def _seconds(self) -> float:
        return self.budget.elapsed if self.clock is None else float(self.clock())

    def learned(self, stats, update_function: Callable = update) -> dict[str, float]:
        """Keep one update's statistics (``{"loss": float, "q": float}``, checked) for the next row."""
        self.row_stats.append(_checked_statistics(stats, update_function))
        return stats

    def step(self, env_steps: int, epsilon: float, rewards: np.ndarray, finished: Sequence[float], updates: int) -> None:
        """After each step of all N games: env steps and updates so far, the step's epsilon, its rewards (N,) and the
        returns of the games it finished. Writes a row when one is due."""
        self.finished_returns.extend(finished)
        self.points_won += int((np.asarray(rewards) > 0).sum())
        self.points_lost += int((np.asarray(rewards) < 0).sum())
        if env_steps >= self.next_row_steps or self.budget.exhausted(env_steps):
            self.next_row_steps += self.every_env_steps
            self._row(env_steps, epsilon, updates)
        if self.bar is not None:
            recent = self.finished_returns[-RECENT_GAMES:]
            self.bar.update(env_steps, ret=f"{np.mean(recent):.1f}" if recent else "-", eps=f"{epsilon:.2f}")

    def _row(self, env_steps: int, epsilon: float, updates: int) -> None:
        recent, stats = self.finished_returns[-RECENT_GAMES:], self.row_stats
        history = self.history
        history.add(env_steps=env_steps, wall_time_s=self._seconds(), epsilon=epsilon,
                    point_win_rate=self.points_won / max(self.points_won + self.points_lost, 1),
                    mean_return=float(np.mean(recent)) if recent else float("nan"),
                    games=len(self.finished_returns), updates=updates,
                    loss=float(np.mean([s["loss"] for s in stats])) if stats else float("nan"),
                    q=float(np.mean([s["q"] for s in stats])) if stats else float("nan"))
        self.points_won = self.points_lost = 0
        self.row_stats = []
        if self.callback is not None:
            self.callback(history, self.q_network)
        if self.log_every_seconds is not None and history.wall_time_s[-1] - self.last_log_s >= self.log_every_seconds:
            self.last_log_s = history.wall_time_s[-1]
            print(f"{history.wall_time_s[-1]:7.0f}s {env_steps:10d} steps {history.games[-1]:6d} games "
                  f"return(last 20) {history.mean_return[-1]:6.2f} points won {history.point_win_rate[-1]:.3f} "
                  f"eps {epsilon:.3f} q {history.q[-1]:.3f}", flush=True)


def training_loop(q_network: QNetwork, target_network: QNetwork, optimizer: torch.optim.Optimizer,
                  memory: ReplayMemory, games, budget: TrainingBudget, config: DQNConfig, functions: DQNFunctions,
                  rng: np.random.Generator, generator: torch.Generator, log: TrainingLog) -> None:
    """DQN's training loop: play epsilon-greedily, store, learn from the memory, refresh the target network.

    Each step one network call values the screens of all N games, ``functions.epsilon_greedy_actions`` picks the
    actions, and the step's transitions go into ``memory`` (a game cut by its time limit stores none, since its next
    screen is the next game's). Once ``config.learning_starts`` env steps are played, updates keep pace with the env
    steps: after ``env_steps`` of them, ``(env_steps - learning_starts) // env_steps_per_update + 1`` updates have
    been made, each on a batch drawn from the memory (``functions.sample``) and followed, every ``config.target_update_every`` updates, by copying Q into the target network.

    Args:
        q_network, target_network, optimizer: Q, Q' and the optimiser over Q's parameters; changed in place.
        memory: the replay memory, empty at the start.
        games: the N games: ``games.encode()`` gives their screens as pixel inputs (N, 2 * 6400) int8;
            ``games.step(actions)`` plays action indices (N,) and returns (rewards (N,), truncated (N,) bool, returns
            of the games that ended); a game that ends starts again by itself.
        budget: ``budget.exhausted(env_steps)``, env steps of all games together.
        config: the hyperparameters.
        functions: the pieces to use (:class:`DQNFunctions`).
        rng, generator: the batches' and the exploration's random generators.
        log: the course's bookkeeping (:class:`TrainingLog`): told each step and each update's statistics.
    """
    pixels = games.encode()
    env_steps = updates = 0
    while not budget.exhausted(env_steps):
        # -- act: one network call values the screens of all N games --
        epsilon = functions.epsilon_at(env_steps, config.epsilon_start, config.epsilon_end,
                                       config.epsilon_decay_steps)
        with torch.no_grad():
            q_values = q_network(SparseInputs.from_pixels(pixels, config.block_sizes))
        actions = np.asarray(functions.epsilon_greedy_actions(q_values, epsilon, generator), dtype=np.int64)
        rewards, truncated, finished = games.step(actions)
        next_pixels = games.encode()
        kept = ~truncated  # a cut game's next screen is the next game's: not a transition
        memory.add(pixels[kept], actions[kept], rewards[kept], next_pixels[kept], (rewards != 0)[kept])
        pixels = next_pixels
        env_steps += config.num_envs

        # -- learn: updates from the replay memory, at a fixed ratio to the env steps --
        while env_steps >= config.learning_starts and \
                updates < (env_steps - config.learning_starts) // config.env_steps_per_update + 1:
            batch = functions.sample(memory, config.batch_size, rng)
            log.learned(functions.update(q_network, target_network, optimizer, batch, config, functions),
                        functions.update)
            updates += 1
            if updates % config.target_update_every == 0:
                target_network.load_state_dict(q_network.state_dict())

        log.step(env_steps, epsilon, rewards, finished, updates)


# ---- the pieces a learner writes ------------------------------------------------------------
@dataclass(frozen=True)
class DQNFunctions:
    """The pieces of DQN a lesson's learner writes; :func:`train` uses these.

    Each defaults to this module's reference, so ``DQNFunctions()`` is the reference DQN and
    ``DQNFunctions(huber_loss=my_loss)`` swaps in one piece. While ``update`` is the reference
    :func:`update`, it runs on this dataclass's targets and loss; while ``training_loop`` is the reference
    :func:`training_loop`, it runs on this dataclass's pieces (a learner's own loop may call them or not).
    """

    epsilon_at: Callable = epsilon_at
    """(env_steps, start, end, decay_steps) -> epsilon"""
    epsilon_greedy_actions: Callable = epsilon_greedy_actions
    """(q_values (N, A), epsilon, torch.Generator) -> action indices (N,)"""
    q_learning_target: Callable = q_learning_target
    """(rewards (B,), next_q_values (B, A), terminated (B,), gamma) -> targets (B,)"""
    double_q_learning_target: Callable = double_q_learning_target
    """(rewards, next_q_online (B, A), next_q_target (B, A), terminated, gamma) -> targets (B,)"""
    huber_loss: Callable = huber_loss
    """(q_values (B,), targets (B,), delta) -> scalar tensor"""
    update: Callable = update
    """(q_network, target_network, optimizer, batch, config, functions) -> stats dict, as :func:`update`"""
    sample: Callable = ReplayMemory.sample
    """(memory, batch_size, rng) -> Batch, as ``ReplayMemory.sample``"""
    training_loop: Callable = training_loop
    """(q_network, target_network, optimizer, memory, games, budget, config, functions, rng, generator, log) -> None,
    as :func:`training_loop`"""


def training_parts(config: DQNConfig, seed: int, budget: TrainingBudget, q_network: QNetwork | None = None
                   ) -> dict[str, Any]:
    """What :func:`training_loop` trains with, made from ``seed`` as :func:`train` makes it: ``q_network`` (a new one
    unless given), ``target_network`` (its copy), ``optimizer``, an empty ``memory``, the ``games`` (close them
    after), ``budget``, ``config``, ``rng`` and ``generator``. (Not ``functions`` and ``log``: the caller's.)"""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    generator = torch.Generator().manual_seed(seed)
    q_network = q_network if q_network is not None else make_q_network(config)
    check_inputs_match(q_network, config)
    target_network = copy.deepcopy(q_network).requires_grad_(False)
    optimizer = make_optimizer(q_network, config)
    memory = ReplayMemory(config.replay_capacity, config.block_sizes)
    games = _GameGroups(config, q_network.actions, seed * 1000, encoding="pixels")
    return dict(q_network=q_network, target_network=target_network, optimizer=optimizer, memory=memory, games=games,
                budget=budget, config=config, rng=rng, generator=generator)


def train(
    config: DQNConfig,
    seed: int = 0,
    max_env_steps: int | None = None,
    max_seconds: float | None = None,
    q_network: QNetwork | None = None,
    progress: bool = True,
    log_every_seconds: float | None = None,
    functions: DQNFunctions = DQNFunctions(),
    callback: Callable[[History, QNetwork], None] | None = None,
    description: str = "DQN",
) -> tuple[QNetwork, History]:
    """Trains a Q-network on PixelPong with DQN, ``config.num_envs`` games at once.

    Makes the networks, the optimiser, the replay memory and the games (:func:`training_parts`), then runs
    ``functions.training_loop`` (:func:`training_loop` unless a learner's): each step one network call values the
    screens of all N games, ``functions.epsilon_greedy_actions`` picks the actions and the transitions go into the
    replay memory. After ``config.learning_starts`` env steps, one ``functions.update`` per
    ``config.env_steps_per_update`` env steps learns from a batch drawn from the memory, and every
    ``config.target_update_every`` updates the target network becomes a copy of Q.

    Args:
        config: the hyperparameters.
        seed: seeds the games, the network's initialisation, the exploration and the sampling.
        max_env_steps, max_seconds: the budget, env steps of all games together and seconds of
            training; at least one; whichever binds first stops it.
        q_network: a network to go on training (e.g. one loaded with :func:`load_q_network`); the
            replay memory starts empty and epsilon from ``config.epsilon_start``.
        progress: show a progress bar of the budget that binds, labelled ``description``.
        log_every_seconds: also print a line this often (for scripts and logs).
        functions: the pieces a learner writes (see :class:`DQNFunctions`), the training loop among them.
        callback: called as ``callback(history, q_network)`` after every row of the history.

    Returns:
        (the trained Q-network, the :class:`History`).
    """
    budget = TrainingBudget(max_env_steps, max_seconds)  # a clear error before any process starts
    parts = training_parts(config, seed, budget, q_network)
    budget.start_clock()  # the worker's start-up does not count
    bar = BudgetBar(budget, description, enabled=progress)
    log = TrainingLog(budget, parts["q_network"], bar, callback, log_every_seconds)
    try:
        functions.training_loop(**parts, functions=functions, log=log)
    finally:
        parts["games"].close()
        bar.close()
    return parts["q_network"], log.history


# ---- playing and evaluation -----------------------------------------------------------------
class QPlayer:
    """``choose_action(frame)`` for ``rlcourse.evaluate``: the greedy action of a trained Q-network.

    Args:
        q_network: the network.
        config: the :class:`DQNConfig` it was trained with (for its inputs).
    """

    def __init__(self, q_network: QNetwork, config: DQNConfig) -> None:
        check_inputs_match(q_network, config)
        self.q_network, self.block_sizes = q_network, config.block_sizes
        self.inputs = PongInputs(config.input_kind, 1, config.block_sizes)
        self.last_q_values = np.zeros(len(q_network.actions), np.float32)  # of the last frame: for plots

    def reset(self) -> None:
        """Call at the start of each game."""
        self.inputs.reset()

    @torch.no_grad()
    def __call__(self, frame: np.ndarray) -> int:
        q_values = self.q_network(SparseInputs.from_pixels(self.inputs.pixel_inputs([frame]), self.block_sizes))
        self.last_q_values = q_values[0].numpy()
        return self.q_network.actions[int(greedy_actions(q_values)[0])]


def evaluate(q_network: QNetwork, config: DQNConfig, games: int = 10, seed: int = 10_000) -> list[float]:
    """Returns of ``games`` full games of the config's game (``game_env``; seeds ``seed``, ``seed + 1``, ...),
    taking the greedy action."""
    return evaluate_policy(game_env(config), QPlayer(q_network, config), episodes=games, seed=seed).returns


# ---- checkpoints: weights only --------------------------------------------------------------
def save_q_network(q_network: QNetwork, path: str | os.PathLike) -> Path:
    """Writes the weights (``state_dict``, no pickle) to ``path`` atomically (temp file + rename); returns the path."""
    return save_checkpoint(q_network, path)


def load_q_network(path: str | os.PathLike, actions: Sequence[int] = (UP, DOWN)) -> QNetwork:
    """Rebuilds the :class:`QNetwork` saved by :func:`save_q_network`: its sizes are read off the weights.

    Args:
        path: the checkpoint.
        actions: the env actions its outputs stand for (weights do not say); the default is
            :class:`DQNConfig`'s.

    Raises:
        rlcourse.checkpoints.CheckpointError: the file is missing, not a readable weights file, not a
            Q-network's, or has another number of outputs than ``actions``.
    """
    state = load_checkpoint(path)
    if "body.hidden_weight" not in state or "body.logits_layer.weight" not in state:
        raise CheckpointError(f"{path} is not a Q-network saved by save_q_network (it has {sorted(state)[:4]}...)")
    input_size, hidden_size = state["body.hidden_weight"].shape
    outputs = state["body.logits_layer.weight"].shape[0]
    if outputs != len(actions):
        raise CheckpointError(f"{path} holds a Q-network over {outputs} actions, not {len(actions)}: pass its "
                              f"actions, e.g. load_q_network(path, actions=(UP, DOWN, NOOP))")
    q_network = QNetwork(input_size, hidden_size, actions)
    load_checkpoint(path, into=q_network)
    return q_network


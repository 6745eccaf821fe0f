"""REINFORCE on Pong pixels: the reference implementation of lesson 01.

Read top to bottom: the preprocessing, the discounted reward-to-go, the policy network,
sampling versus predicting, the policy-gradient loss, a scripted baseline, evaluation,
then the update step (:func:`update_policy`), the training loop that plays many games at once and
the checkpoint helpers. The pieces a lesson's learner writes reach the training through
:class:`PGFunctions`.

Two configurations of the same loop (see :class:`TrainConfig`):

* ``TrainConfig.plain()``: Karpathy's pg-pong. The input is the difference of two
  preprocessed frames, an MLP 6400 -> 200 -> 2 (UP, DOWN), RMSProp, gamma 0.99, the
  reward-to-go normalised per batch.
* ``TrainConfig()`` (the default, "improved"): the input is the current frame *and* the
  difference (so the paddle shows even when it stands still), each also summed over 2x2,
  4x4 and 8x8 blocks (weights shared across nearby positions), a learned value baseline on
  the same hidden layer (advantage = reward-to-go - V(s)), a small entropy bonus (0.01), Adam,
  gamma 0.95.

Both play 32 games at once and compute the first layer only over the nonzero inputs
(``embedding_bag``): the same maths as the dense layer, about 100 times cheaper.

Symbols: ``T`` steps, ``N`` games played at once, ``B`` a batch of steps, ``D`` input size
(6400 for the plain input, 17000 for the improved one), ``H`` hidden units, ``A`` actions.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from rlcourse.budgets import TrainingBudget
from rlcourse.checkpoints import CheckpointError, load_checkpoint, save_checkpoint
from rlcourse.envs.pixel_pong import PixelPongEnv
from rlcourse.evaluation import evaluate as evaluate_policy
from rlcourse.progress import BudgetBar

FRAME_SIZE = 80 * 80  # pixels in one preprocessed frame
UP, DOWN, NOOP = 2, 3, 0  # ALE Pong's action numbers (RIGHT moves the paddle up)


# ---- preprocessing ----------------------------------------------------------------------
def _field_red(frame: np.ndarray) -> np.ndarray:
    """(..., 210, 160, 3) screen -> (..., 80, 80): channel 0 of the field (rows 35:195), every second row and column.

    A contiguous copy: the background test then runs about twice as fast as on the strided view."""
    return np.ascontiguousarray(frame[..., 35:195:2, ::2, 0])


def _is_lit(red: np.ndarray) -> np.ndarray:
    """True where :func:`_field_red`'s values are not the background (144, or 109 outside the field)."""
    return (red != 144) & (red != 109)


def preprocess_frame(frame: np.ndarray, flatten: bool = True) -> np.ndarray:
    """Atari Pong's classic preprocessing (Karpathy's ``prepro``).

    Crop rows 35:195 (the field), keep every second row and column of channel 0, erase the
    background values 144 and 109, set everything else to 1.

    Args:
        frame: uint8 screen, shape (210, 160, 3), or (..., 210, 160, 3) for a batch.
        flatten: return (..., 6400) instead of (..., 80, 80).

    Returns:
        float32 array of 0s and 1s, shape (..., 6400) or (..., 80, 80).
    """
    image = _is_lit(_field_red(frame)).astype(np.float32)
    return image.reshape(*image.shape[:-2], FRAME_SIZE) if flatten else image


def lit_pixel_indices(frame: np.ndarray) -> np.ndarray:
    """Indices in 0..6399 of the pixels that :func:`preprocess_frame` sets to 1.

    The same information as the 6400 inputs, for frames that are nearly all background:
    Pong lights about 40 of 6400 pixels, so a first layer over these is 100x cheaper.

    Args:
        frame: uint8 screen, shape (210, 160, 3).

    Returns:
        int64 array, shape (number of lit pixels,), sorted.
    """
    return np.flatnonzero(_is_lit(_field_red(frame)))


# ---- returns ----------------------------------------------------------------------------
def discounted_reward_to_go(rewards: np.ndarray, gamma: float) -> np.ndarray:
    """Discounted reward-to-go of one game that restarts at every point (``calc_reward_to_go``).

    ``G[t] = r[t] + gamma * G[t+1]``, except that the sum restarts after each nonzero reward:
    a point is won or lost and the next one starts fresh, so a step is credited only with
    the point it belongs to. :func:`train` applies it to each game's column of rewards
    (:func:`reward_to_go_per_game`).

    Args:
        rewards: shape (T,), one game's rewards in time order: 0 on most steps, +1 or -1 where a
            point ended.
        gamma: discount per step, in [0, 1].

    Returns:
        float32 array of shape (T,).
    """
    rewards = np.asarray(rewards, dtype=np.float32)
    if rewards.ndim != 1:
        raise ValueError(f"rewards must be one game's, shape (T,), got shape {rewards.shape}: "
                         "for N games side by side (T, N) use reward_to_go_per_game")
    reward_to_go = np.zeros_like(rewards)
    running = 0.0
    for t in reversed(range(len(rewards))):
        if rewards[t] != 0:
            running = 0.0  # a point ended here: what came after it belongs to the next point
        running = running * gamma + rewards[t]  # float32 arithmetic: rewards[t] is a float32
        reward_to_go[t] = running
    return reward_to_go


def reward_to_go_per_game(reward_to_go: Callable[[np.ndarray, float], np.ndarray], rewards: np.ndarray,
                          gamma: float) -> np.ndarray:
    """Applies a one-game ``reward_to_go(rewards (T,), gamma) -> (T,)`` to N games side by side.

    Args:
        reward_to_go: e.g. :func:`discounted_reward_to_go`, or a learner's own.
        rewards: shape (T, N), time first: column n is game n's rewards.
        gamma: discount per step.

    Returns:
        float32 array of shape (T, N).
    """
    rewards = np.asarray(rewards, dtype=np.float32)
    if rewards.ndim != 2:
        raise ValueError(f"rewards must be (T, N), time first, got shape {rewards.shape}")
    columns = []
    for game in range(rewards.shape[1]):
        column = np.asarray(reward_to_go(rewards[:, game], gamma), dtype=np.float32)
        if column.shape != rewards[:, game].shape:
            raise ValueError(f"{getattr(reward_to_go, '__name__', 'reward_to_go')} returned shape {column.shape} "
                             f"for rewards of shape {rewards[:, game].shape}: it must return one value per step")
        columns.append(column)
    return np.stack(columns, axis=1) if columns else np.zeros(rewards.shape, np.float32)


def normalize(values: np.ndarray, eps: float = 1e-8) -> np.ndarray:
    """``(values - mean) / (std + eps)``: zero mean, unit spread (float32, same shape)."""
    values = np.asarray(values, dtype=np.float32)
    return (values - values.mean()) / (values.std() + eps)


# ---- the policy network -----------------------------------------------------------------
class PolicyNetwork(nn.Module):
    """MLP ``D -> H (ReLU) -> A`` action logits, with an optional value head ``H -> 1``.

    The first layer's weight is stored as (D, H), so that the same layer can be applied to a
    dense input (``forward``) or, much faster, to the list of nonzero inputs of a sparse one
    (``forward_sparse``, via ``embedding_bag``): the maths is the same.

    Args:
        input_size: D, ``PongInputs(...).size`` (6400 for a difference frame).
        hidden_size: H.
        actions: the env's action numbers the outputs stand for, e.g. (2, 3) = UP, DOWN.
        value_head: add a head that predicts the reward-to-go (the learned baseline).
    """

    def __init__(
        self,
        input_size: int = FRAME_SIZE,
        hidden_size: int = 200,
        actions: Sequence[int] = (UP, DOWN),
        value_head: bool = False,
    ) -> None:
        super().__init__()
        self.input_size = int(input_size)
        self.actions = tuple(int(a) for a in actions)
        # Xavier-like start, as Karpathy's: weights ~ N(0, 1/D).
        self.hidden_weight = nn.Parameter(torch.randn(input_size, hidden_size) / np.sqrt(input_size))
        self.hidden_bias = nn.Parameter(torch.zeros(hidden_size))
        self.logits_layer = nn.Linear(hidden_size, len(self.actions))
        nn.init.zeros_(self.logits_layer.weight)  # start from the uniform policy
        nn.init.zeros_(self.logits_layer.bias)
        self.value_layer = nn.Linear(hidden_size, 1) if value_head else None

    def _heads(self, hidden: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        hidden = torch.relu(hidden + self.hidden_bias)
        value = self.value_layer(hidden).squeeze(-1) if self.value_layer is not None else None
        return self.logits_layer(hidden), value

    def forward(self, inputs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Dense inputs (B, D) -> logits (B, A) and values (B,) (None without a value head)."""
        return self._heads(inputs @ self.hidden_weight)

    def forward_sparse(
        self, indices: torch.Tensor, offsets: torch.Tensor, signs: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The same as ``forward`` on inputs given by their nonzero entries.

        Args:
            indices: (nnz,) int64, positions in 0..D-1 of the nonzero inputs of all B rows.
            offsets: (B,) int64, where each row's entries start in ``indices``.
            signs: (nnz,) float32, the input values there (+1 or -1 here).
        """
        hidden = F.embedding_bag(indices, self.hidden_weight, offsets, mode="sum", per_sample_weights=signs)
        return self._heads(hidden)


# ---- acting: sample while training, take the most likely action when evaluating -------
def sample_actions(logits: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
    """Draw one action index per row from ``softmax(logits)``: (B, A) -> (B,) int64."""
    return torch.multinomial(torch.softmax(logits, dim=-1), 1, generator=generator).squeeze(-1)


def predict_actions(logits: torch.Tensor) -> torch.Tensor:
    """The most likely action index per row: (B, A) -> (B,) int64."""
    return logits.argmax(dim=-1)


# ---- the loss -----------------------------------------------------------------------------
def policy_gradient_loss(logits: torch.Tensor, actions: torch.Tensor, advantages: torch.Tensor) -> torch.Tensor:
    """REINFORCE's surrogate loss ``-mean(log pi(a|s) * advantage)``.

    Its gradient is the policy gradient estimate: actions followed by a better-than-usual
    return become more likely. ``advantages`` carry no gradient (a detached baseline).

    Args:
        logits: (B, A) action logits.
        actions: (B,) int64, the indices (into the A outputs) of the actions taken.
        advantages: (B,) float, e.g. the normalised reward-to-go, or reward-to-go - V(s).

    Returns:
        scalar tensor.
    """
    log_probs = torch.log_softmax(logits, dim=-1).gather(1, actions.unsqueeze(1)).squeeze(1)
    return -(log_probs * advantages.detach()).mean()


# ---- inputs: what the network sees of the game ------------------------------------------
INPUT_KINDS = ("difference", "frame_and_difference")


class PongInputs:
    """Turns the screens of N games, step by step, into the network's nonzero inputs.

    ``"difference"``: ``preprocess(frame) - preprocess(previous frame)``: 6400 inputs in
    {-1, 0, 1} (Karpathy's). ``"frame_and_difference"``: the preprocessed frame followed by
    the difference. A paddle that stands still vanishes from a difference frame; with the
    frame beside it, the network sees where its paddle is.

    ``block_sizes`` shares weights across positions: each 80x80 image is also given summed
    over k x k blocks, for each k (``(1, 2, 4, 8)``: 6400 + 1600 + 400 + 100 inputs). A
    weight of a 8x8 block is learned from every ball that passes anywhere in it, so the
    network generalises across nearby positions long before it has seen each pixel; the
    fine weights refine it later. (The same maths as one dense layer whose weight for a
    pixel is the sum of its block weights: a structured first layer, not new information.)

    Args:
        kind: one of ``INPUT_KINDS``.
        num_games: N.
        block_sizes: divisors of 80; must include 1 to see single pixels.
        preprocess: ``(screen (210, 160, 3) uint8) -> (6400,) 0s and 1s``, applied to each
            screen: :func:`preprocess_frame`, or a learner's own.
    """

    def __init__(self, kind: str, num_games: int = 1, block_sizes: Sequence[int] = (1,),
                 preprocess: Callable[[np.ndarray], np.ndarray] = preprocess_frame) -> None:
        if kind not in INPUT_KINDS:
            raise ValueError(f"input kind must be one of {INPUT_KINDS}, got {kind!r}")
        if not block_sizes or any(80 % k for k in block_sizes):
            raise ValueError(f"block_sizes must be divisors of 80, got {block_sizes!r}")
        self.kind = kind
        self.preprocess = preprocess
        self.block_sizes = tuple(int(k) for k in block_sizes)
        self.num_images = 1 if kind == "difference" else 2
        self.block_offsets = np.cumsum([0] + [(80 // k) ** 2 for k in self.block_sizes])
        self.image_size = int(self.block_offsets[-1])  # inputs per image, all block sizes
        self.size = self.num_images * self.image_size
        self.previous = np.zeros((num_games, FRAME_SIZE), np.int8)
        self.fresh = np.ones(num_games, bool)  # a game's first frame has a zero difference

    def reset(self, game: int | None = None) -> None:
        """Forget the previous frame of one game (or of all)."""
        if game is None:
            self.fresh[:] = True
        else:
            self.fresh[game] = True

    def pixel_inputs(self, frames: Sequence[np.ndarray]) -> np.ndarray:
        """N screens (210, 160, 3) -> (N, images * 6400) int8: frame and/or difference pixels.

        Remembers these screens as the previous ones of the next call."""
        current = np.empty((len(frames), FRAME_SIZE), np.int8)
        for i, frame in enumerate(frames):  # one call per screen, written in place (no float copy of all N)
            image = self.preprocess(frame)
            if np.shape(image) != (FRAME_SIZE,):
                raise ValueError(f"{getattr(self.preprocess, '__name__', 'preprocess')} returned shape {np.shape(image)} "
                                 f"for a screen; expected ({FRAME_SIZE},), the flattened 80x80 image")
            current[i] = image
        self.previous[self.fresh] = current[self.fresh]
        self.fresh[:] = False
        difference = current - self.previous
        self.previous = current
        if self.kind == "difference":
            return difference
        return np.concatenate([current, difference], axis=1)

    def dense(self, frames: Sequence[np.ndarray]) -> np.ndarray:
        """N screens -> all inputs (N, D) int8 (pixels, then block sums, per image)."""
        pixels = self.pixel_inputs(frames).reshape(len(frames), self.num_images, 80, 80)
        parts = []
        for k in self.block_sizes:
            blocks = pixels.reshape(len(frames), self.num_images, 80 // k, k, 80 // k, k).sum((3, 5))
            parts.append(blocks.reshape(len(frames), self.num_images, -1))
        return np.concatenate(parts, axis=2).reshape(len(frames), self.size).astype(np.int8)

    def __call__(self, frames: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """N screens -> the nonzero inputs of :meth:`dense`, as :func:`block_sparse_inputs` gives them."""
        return block_sparse_inputs(self.pixel_inputs(frames), self.block_sizes)


def block_sparse_inputs(pixels: np.ndarray, block_sizes: Sequence[int] = (1,)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pixel inputs -> the nonzero entries of :meth:`PongInputs.dense`'s inputs (pixels, then block sums).

    Args:
        pixels: (N, images * 6400) int8, :meth:`PongInputs.pixel_inputs`'s output (or a replay
            memory's stored copy of it).
        block_sizes: as :class:`PongInputs`'s.

    Returns:
        (rows (nnz,) in 0..N-1, columns (nnz,) in 0..D-1, values (nnz,) float32), rows in
        increasing order; a block with several lit pixels appears once per pixel
        (``embedding_bag`` sums them).
    """
    flat = np.flatnonzero(pixels != 0)  # (much faster on booleans than on int8)
    rows, columns = np.divmod(flat, pixels.shape[1])
    values = pixels.ravel()[flat].astype(np.float32)
    block_sizes = tuple(int(k) for k in block_sizes)
    if block_sizes == (1,):
        return rows, columns, values
    offsets = np.cumsum([0] + [(80 // k) ** 2 for k in block_sizes])
    image_size = int(offsets[-1])
    image, pixel = np.divmod(columns, FRAME_SIZE)
    row, column = np.divmod(pixel, 80)
    expanded = np.stack(
        [image * image_size + offset + (row // k) * (80 // k) + column // k for k, offset in zip(block_sizes, offsets)],
        axis=1,
    )  # (nnz, number of block sizes): rows stay in order when flattened
    count = len(block_sizes)
    return np.repeat(rows, count), expanded.ravel(), np.repeat(values, count)


def sparse_batch(
    rows: np.ndarray, columns: np.ndarray, values: np.ndarray, num_rows: int
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Nonzero entries (rows sorted) -> the ``(indices, offsets, signs)`` of ``forward_sparse``."""
    offsets = np.zeros(num_rows, np.int64)
    np.cumsum(np.bincount(rows, minlength=num_rows)[:-1], out=offsets[1:])
    return (
        torch.from_numpy(np.ascontiguousarray(columns, dtype=np.int64)),
        torch.from_numpy(offsets),
        torch.from_numpy(np.ascontiguousarray(values, dtype=np.float32)),
    )


# ---- baselines and evaluation ---------------------------------------------------------------
def ball_tracker_action(frame: np.ndarray) -> int:
    """A scripted player: move the right paddle (columns 140-143) towards the ball's row.

    Reads only pixels (the preprocessed image), so it plays ``ALE/Pong-v5`` too.

    Args:
        frame: uint8 screen (210, 160, 3).

    Returns:
        UP (2), DOWN (3) or NOOP (0).
    """
    image = preprocess_frame(frame, flatten=False)  # (80, 80)
    paddle_rows = np.flatnonzero(image[:, 70])
    ball_pixels = np.argwhere(image[:, 12:70])  # between the paddles
    if len(paddle_rows) == 0 or len(ball_pixels) == 0:
        return NOOP
    paddle_centre = paddle_rows.mean()
    ball_centre = ball_pixels[:, 0].mean()
    if ball_centre < paddle_centre - 1:
        return UP
    if ball_centre > paddle_centre + 1:
        return DOWN
    return NOOP


class PolicyPlayer:
    """``choose_action(frame)`` for ``rlcourse.evaluate`` from a trained network.

    Args:
        policy: the network.
        config: the :class:`TrainConfig` it was trained with (for its inputs).
        greedy: take the most likely action (evaluation) instead of sampling one.
        generator: torch generator for sampling.
    """

    def __init__(self, policy: PolicyNetwork, config: TrainConfig, greedy: bool = True, generator=None) -> None:
        self.policy, self.greedy, self.generator = policy, greedy, generator
        self.inputs = PongInputs(config.input_kind, 1, config.block_sizes)

    def reset(self) -> None:
        """Call at the start of each game."""
        self.inputs.reset()

    @torch.no_grad()
    def __call__(self, frame: np.ndarray) -> int:
        logits, _ = self.policy.forward_sparse(*sparse_batch(*self.inputs([frame]), num_rows=1))
        choice = predict_actions(logits) if self.greedy else sample_actions(logits, self.generator)
        return self.policy.actions[int(choice[0])]


def evaluate(
    policy: PolicyNetwork, config: TrainConfig, games: int = 10, seed: int = 10_000, greedy: bool = True
) -> list[float]:
    """Returns of ``games`` full games of the config's game (:func:`game_env`; seeds ``seed``,
    ``seed + 1``, ...), taking the most likely action (``greedy``) or sampling."""
    player = PolicyPlayer(policy, config, greedy=greedy, generator=torch.Generator().manual_seed(seed))
    return evaluate_policy(game_env(config), player, episodes=games, seed=seed).returns


GAMES = ("pixel_pong", "ale_pong")


def game_env(config: TrainConfig):
    """One env of the game ``config`` trains on: ``PixelPongEnv(**config.env_kwargs)`` or real Pong (``ALE/Pong-v5``)."""
    if config.game not in GAMES:
        raise ValueError(f"game must be one of {GAMES}, got {config.game!r}")
    if config.game == "ale_pong":
        from rlcourse.envs.atari import make_ale

        if config.env_kwargs:
            raise ValueError(f"env_kwargs are PixelPong's; real Atari Pong takes none (got {config.env_kwargs!r}): "
                             "leave env_kwargs empty with game='ale_pong'")

        return make_ale("ALE/Pong-v5")
    return PixelPongEnv(**config.env_kwargs)


# ---- one update: from a batch of finished points to one optimiser step -----------------------
class Batch(NamedTuple):
    """B finished steps of the N games, as :func:`update_policy` learns from them.

    The inputs are given by their nonzero entries (``PolicyNetwork.forward_sparse``'s arguments).
    """

    indices: torch.Tensor
    """(nnz,) int64: positions in 0..D-1 of the nonzero inputs of all B steps."""
    offsets: torch.Tensor
    """(B,) int64: where each step's entries start in ``indices``."""
    signs: torch.Tensor
    """(nnz,) float32: the input values there."""
    actions: torch.Tensor
    """(B,) int64: the indices (into the A outputs) of the actions taken."""
    reward_to_go: torch.Tensor
    """(B,) float32: each step's discounted reward-to-go within its point."""


def mean_entropy(logits: torch.Tensor) -> torch.Tensor:
    """Mean entropy (nats) of ``softmax(logits)`` over the rows: (B, A) -> scalar tensor."""
    return -(torch.softmax(logits, -1) * torch.log_softmax(logits, -1)).sum(-1).mean()


def update_statistics(loss: torch.Tensor, logits: torch.Tensor, raw_advantages: np.ndarray | torch.Tensor) -> dict[str, float]:
    """What :func:`train`'s :class:`History` records of one update.

    Args:
        loss: the scalar loss the step minimised.
        logits: (B, A), the logits of the batch before the step.
        raw_advantages: (B,), the advantages before normalising.

    Returns:
        ``loss`` (its value), ``entropy`` (:func:`mean_entropy` of the logits, read outside the
        graph) and ``advantage_std`` (the raw advantages' standard deviation; nan for B = 0).
    """
    if isinstance(raw_advantages, torch.Tensor):
        raw_advantages = raw_advantages.detach().numpy()
    with torch.no_grad():  # a diagnostic only
        entropy = mean_entropy(logits.detach())
    return {"loss": float(loss.detach()), "entropy": float(entropy),
            "advantage_std": float(np.std(raw_advantages)) if len(raw_advantages) else float("nan")}


def update_policy(policy: PolicyNetwork, optimizer: torch.optim.Optimizer, batch: Batch, config: TrainConfig,
                  functions: PGFunctions | None = None) -> dict[str, float]:
    """One REINFORCE step on a batch of B finished steps: the policy's and, with a value head, its baseline's.

    In this order:

    1. one forward pass: logits (B, A) and, with a value head, V(s) (B,);
    2. the raw advantages (B,): the reward-to-go minus V(s) (V detached: the policy's loss must
       not train the baseline), or the reward-to-go itself without a value head;
    3. normalised (``functions.normalize``: zero mean, unit spread), so that the step size does not
       depend on the rewards' scale;
    4. the loss: ``functions.policy_gradient_loss`` plus ``config.value_coef`` times the baseline's
       own loss, the mean squared error of V(s) against the reward-to-go; minus
       ``config.entropy_coef`` times :func:`mean_entropy` where that is nonzero;
    5. ``zero_grad`` (gradients add up across ``backward`` calls), ``backward``, ``step``.

    Args:
        policy: the network; changed in place.
        optimizer: over ``policy``'s parameters; its state changes in place.
        batch: the finished steps (:class:`Batch`).
        config: reads ``value_coef`` and ``entropy_coef``.
        functions: the pieces it uses (``normalize``, ``policy_gradient_loss``); the references
            if None.

    Returns:
        :func:`update_statistics`: ``loss``, ``entropy``, ``advantage_std``.
    """
    functions = functions if functions is not None else PGFunctions()
    logits, values = policy.forward_sparse(batch.indices, batch.offsets, batch.signs)
    if values is not None:
        # The learned baseline: credit an action with how much better the return was than V(s) expected.
        raw_advantages = (batch.reward_to_go - values.detach()).numpy()
    else:
        raw_advantages = batch.reward_to_go.numpy()
    advantages = torch.from_numpy(np.asarray(functions.normalize(raw_advantages), dtype=np.float32))
    loss = functions.policy_gradient_loss(logits, batch.actions, advantages)
    if values is not None:
        loss = loss + config.value_coef * F.mse_loss(values, batch.reward_to_go)
    if config.entropy_coef:
        loss = loss - config.entropy_coef * mean_entropy(logits)
    optimizer.zero_grad()
    loss.backward()
    optimizer.step()
    return update_statistics(loss, logits, raw_advantages)


# ---- the pieces a learner writes ------------------------------------------------------------
@dataclass(frozen=True)
class PGFunctions:
    """The pieces of REINFORCE a lesson's learner writes; :func:`train` uses these.

    Each defaults to this module's reference, so ``PGFunctions()`` is the reference
    REINFORCE, and ``PGFunctions(policy_gradient_loss=my_loss)`` swaps in one piece. In the
    order :func:`train` uses them:
    """

    preprocess_frame: Callable = preprocess_frame
    """(screen (210, 160, 3) uint8) -> (6400,) float32 0s and 1s; every game's screen, every step"""
    sample_actions: Callable = sample_actions
    """(logits (N, A), torch.Generator) -> action indices (N,), one sample from each softmax"""
    discounted_reward_to_go: Callable = discounted_reward_to_go
    """(rewards (T,) of one game, gamma) -> reward-to-go (T,), restarting at every point; applied
    to each game's column (:func:`reward_to_go_per_game`)"""
    normalize: Callable = normalize
    """(values (B,) numpy) -> (B,) float32, zero mean and unit spread (used by the reference update)"""
    policy_gradient_loss: Callable = policy_gradient_loss
    """(logits (B, A), actions (B,), advantages (B,)) -> scalar tensor (used by the reference update)"""
    update_policy: Callable = update_policy
    """(policy, optimizer, batch, config, functions) -> stats dict, one optimiser step, as :func:`update_policy`"""


# ---- training -------------------------------------------------------------------------------
@dataclass
class TrainConfig:
    """Hyperparameters of :func:`train`. Defaults: the improved agent."""

    input_kind: str = "frame_and_difference"
    """``"difference"`` (Karpathy's) or ``"frame_and_difference"`` (see :class:`PongInputs`)."""
    block_sizes: tuple[int, ...] = (1, 2, 4, 8)
    """the input also summed over k x k blocks, for each k (weights shared across positions;
    see :class:`PongInputs`); ``(1,)`` = pixels only."""
    hidden_size: int = 200
    """hidden units H."""
    actions: tuple[int, ...] = (UP, DOWN)
    """the env actions the policy chooses from (ALE numbers: 2 = up, 3 = down, 0 = stay)."""
    value_baseline: bool = True
    """learn V(s) and use advantage = reward-to-go - V(s); else the normalised reward-to-go."""
    value_coef: float = 0.5
    """weight of the value loss (MSE to the reward-to-go) beside the policy loss."""
    entropy_coef: float = 0.01
    """weight of an entropy bonus (keeps exploring); 0.01 is A3C's, and why it was chosen is in
    results/01_research.md. :meth:`plain` sets 0."""
    optimizer: str = "adam"
    """``"adam"`` or ``"rmsprop"`` (Karpathy's: decay 0.99)."""
    learning_rate: float = 1e-3
    """step size."""
    anneal_learning_rate: bool = False
    """lower the step size linearly to 0 over the budget (the fraction of it spent)."""
    gamma: float = 0.95
    """discount per env step; the sum restarts at every point. Below 0.99 a returned ball
    counts: the loss it postpones is discounted more (0.95**40 = 0.13)."""
    num_envs: int = 32
    """games played side by side; one network call acts in all of them."""
    num_workers: int = 1
    """processes that step games: 1, or 2 to use both cores (a worker steps half of them)."""
    batch_steps: int = 4_000
    """update once the finished points hold this many steps (a point's steps wait until
    its reward is known)."""
    env_kwargs: dict = field(default_factory=dict)
    """keyword arguments of :class:`PixelPongEnv` (default difficulty if empty)."""
    game: str = "pixel_pong"
    """``"pixel_pong"`` (:class:`PixelPongEnv` with ``env_kwargs``) or ``"ale_pong"`` (real Atari Pong,
    ``ALE/Pong-v5``'s settings; ``num_workers`` is then the number of ale-py's threads)."""

    @classmethod
    def plain(cls, **changes: Any) -> TrainConfig:
        """Karpathy's pg-pong: difference frames, pixels only, no baseline, RMSProp, gamma 0.99."""
        settings = dict(
            input_kind="difference", block_sizes=(1,), value_baseline=False, entropy_coef=0.0, optimizer="rmsprop",
            learning_rate=1e-3, gamma=0.99,
        )
        settings.update(changes)
        return cls(**settings)


@dataclass
class History:
    """What :func:`train` measured, one entry per update (lists of equal length).

    The diagnostics (``entropy``, ``return_std``, ``advantage_std``) are read off the same
    tensors and returns the update uses; computing them changes nothing in the training.
    """

    env_steps: list[int] = field(default_factory=list)
    """env steps played so far, all games together."""
    wall_time_s: list[float] = field(default_factory=list)
    """seconds since the training started."""
    point_win_rate: list[float] = field(default_factory=list)
    """fraction of the points finished since the previous update that the agent won."""
    mean_return: list[float] = field(default_factory=list)
    """mean return of the last 20 finished games (nan until one finishes)."""
    return_std: list[float] = field(default_factory=list)
    """spread of the returns: standard deviation (ddof=1) of the last 20 finished games'
    returns (nan until two have finished)."""
    games: list[int] = field(default_factory=list)
    """finished games so far."""
    loss: list[float] = field(default_factory=list)
    """the update's total loss (policy term, plus the value and entropy terms where used)."""
    entropy: list[float] = field(default_factory=list)
    """mean entropy (nats) of the policy over the update's batch, before the step:
    ``ln 2 = 0.693`` for a uniform choice of two actions, 0 for a certain one."""
    advantage_std: list[float] = field(default_factory=list)
    """standard deviation of the advantages before they are normalised: of
    ``reward_to_go - V(s)`` with the value baseline, of the reward-to-go without."""

    def add(self, **row: float) -> None:
        for name, value in row.items():
            getattr(self, name).append(value)

    def as_dict(self) -> dict[str, list]:
        return dataclasses.asdict(self)


def make_policy(config: TrainConfig) -> PolicyNetwork:
    """The network :func:`train` trains for ``config``."""
    size = PongInputs(config.input_kind, block_sizes=config.block_sizes).size
    return PolicyNetwork(size, config.hidden_size, config.actions, value_head=config.value_baseline)


def _make_optimizer(policy: PolicyNetwork, config: TrainConfig) -> torch.optim.Optimizer:
    if config.optimizer == "adam":
        return torch.optim.Adam(policy.parameters(), lr=config.learning_rate)
    if config.optimizer == "rmsprop":
        return torch.optim.RMSprop(policy.parameters(), lr=config.learning_rate, alpha=0.99)
    raise ValueError(f"optimizer must be 'adam' or 'rmsprop', got {config.optimizer!r}")


class _StepBuffer:
    """The steps of N games since the oldest point not yet used, as sparse rows.

    A step can be learned from once its point is over (its reward-to-go is known), so each
    game keeps its unfinished point here until the next update.
    """

    def __init__(self, num_games: int) -> None:
        self.num_games = num_games
        self.columns: list[np.ndarray] = []  # per step: columns of all N games' nonzero inputs
        self.rows: list[np.ndarray] = []
        self.values: list[np.ndarray] = []
        self.actions: list[np.ndarray] = []  # per step: (N,) action indices
        self.rewards: list[np.ndarray] = []  # per step: (N,)
        self.first_unused = np.zeros(num_games, np.int64)  # per game: its oldest step not learned from
        self.point_end = np.full(num_games, -1, np.int64)  # per game: its last step with a reward

    def add(self, rows, columns, values, actions: np.ndarray, rewards: np.ndarray, truncated: np.ndarray) -> None:
        t = len(self.actions)
        self.rows.append(rows)
        self.columns.append(columns)
        self.values.append(values)
        self.actions.append(actions)
        self.rewards.append(rewards)
        self.point_end[rewards != 0] = t
        # A cut-off game's unfinished point never gets its reward: skip its steps.
        self.first_unused[truncated] = t + 1
        self.point_end[truncated] = t

    def finished_steps(self) -> int:
        return int(np.maximum(self.point_end + 1 - self.first_unused, 0).sum())

    def take(self, gamma: float, reward_to_go_function: Callable = discounted_reward_to_go) -> Batch:
        """Returns the finished steps as a :class:`Batch` and drops what is no longer needed;
        ``reward_to_go_function(rewards (T,), gamma)`` computes each game's reward-to-go."""
        steps = len(self.actions)
        time_index = np.arange(steps)[:, None]
        usable = (time_index >= self.first_unused) & (time_index <= self.point_end)  # (T, N)
        reward_to_go = reward_to_go_per_game(reward_to_go_function, np.stack(self.rewards), gamma)[usable]
        actions = np.stack(self.actions)[usable]
        lengths = np.array([len(r) for r in self.rows])
        global_rows = np.concatenate(self.rows) + np.repeat(np.arange(steps) * self.num_games, lengths)
        keep = usable.ravel()[global_rows]
        new_row = np.cumsum(usable.ravel()) - 1  # row in the batch of each usable (t, n)
        batch = sparse_batch(
            new_row[global_rows[keep]], np.concatenate(self.columns)[keep], np.concatenate(self.values)[keep],
            num_rows=int(usable.sum()),
        )
        # Keep the steps of unfinished points.
        self.first_unused = np.maximum(self.first_unused, self.point_end + 1)
        drop = int(self.first_unused.min())
        for name in ("rows", "columns", "values", "actions", "rewards"):
            setattr(self, name, getattr(self, name)[drop:])
        self.first_unused -= drop
        self.point_end -= drop
        return Batch(*batch, torch.from_numpy(actions.astype(np.int64)), torch.from_numpy(reward_to_go))


def _checked_encoding(encoding: str) -> str:
    """How the games hand their screens to the network: ``"sparse"`` (the nonzero inputs) or ``"pixels"``."""
    if encoding not in ("sparse", "pixels"):
        raise ValueError(f"encoding must be 'sparse' or 'pixels', got {encoding!r}")
    return encoding


class _Games:
    """A group of games stepped together: their envs, their inputs, their running scores.

    The training loop keeps one group in its own process and, with ``num_workers=2``, a
    second group in a worker process (:func:`_games_worker`), so both cores step games.
    ``config`` is read for ``env_kwargs``, ``input_kind`` and ``block_sizes`` (a :class:`TrainConfig`,
    or DQN's config, which has the same fields). ``encoding`` is what :meth:`encode` gives:
    ``"sparse"`` (the nonzero inputs) or ``"pixels"`` (:meth:`PongInputs.pixel_inputs`).
    """

    def __init__(self, config: TrainConfig, actions: Sequence[int], first_seed: int, count: int,
                 preprocess: Callable[[np.ndarray], np.ndarray] = preprocess_frame, encoding: str = "sparse") -> None:
        self.encoding = _checked_encoding(encoding)
        self.envs = [PixelPongEnv(**config.env_kwargs) for _ in range(count)]
        self.inputs = PongInputs(config.input_kind, count, config.block_sizes, preprocess)
        self.actions_table = np.array(actions)
        self.frames = [env.reset(seed=first_seed + i)[0] for i, env in enumerate(self.envs)]
        self.game_returns = np.zeros(count)

    def encode(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | np.ndarray:
        """The current screens as inputs: nonzero entries, or (count, images * 6400) int8 pixels."""
        return self.inputs(self.frames) if self.encoding == "sparse" else self.inputs.pixel_inputs(self.frames)

    def step(self, choices: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[float]]:
        """Plays action indices (count,); returns (rewards, truncated, returns of finished games)."""
        rewards = np.zeros(len(self.envs), np.float32)
        truncated = np.zeros(len(self.envs), bool)
        finished: list[float] = []
        for i, (env, action) in enumerate(zip(self.envs, self.actions_table[choices].tolist())):
            frame, reward, terminated, cut, _ = env.step(action)
            rewards[i] = reward
            self.game_returns[i] += reward
            if terminated or cut:
                truncated[i] = cut and not terminated
                finished.append(float(self.game_returns[i]))
                self.game_returns[i] = 0.0
                frame, _ = env.reset()
                self.inputs.reset(i)
            self.frames[i] = frame
        return rewards, truncated, finished

    def begin_step(self, choices: np.ndarray) -> None:
        self._results = self.step(choices)

    def end_step(self) -> tuple[np.ndarray, np.ndarray, list[float]]:
        return self._results


def _games_worker(connection, config: TrainConfig, actions: Sequence[int], first_seed: int, count: int,
                  preprocess: Callable[[np.ndarray], np.ndarray], encoding: str) -> None:
    """Runs a :class:`_Games` in a worker process: receive choices, send back the step's
    results and the next inputs; ``None`` ends it."""
    games = _Games(config, actions, first_seed, count, preprocess, encoding)
    connection.send(games.encode())
    while True:
        choices = connection.recv()
        if choices is None:
            break
        results = games.step(choices)
        connection.send((results, games.encode()))
    connection.close()


class _WorkerGames:
    """A :class:`_Games` in a worker process, behind the same interface (the pipe hidden)."""

    def __init__(self, config: TrainConfig, actions: Sequence[int], first_seed: int, count: int,
                 preprocess: Callable[[np.ndarray], np.ndarray], encoding: str = "sparse") -> None:
        import multiprocessing

        context = multiprocessing.get_context("fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn")
        self.count = count
        self._connection, worker_end = context.Pipe()
        self._process = context.Process(target=_games_worker, args=(worker_end, config, actions, first_seed, count, preprocess,
                                                                          encoding),
                                        daemon=True)
        self._process.start()
        self._inputs = self._connection.recv()

    def encode(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | np.ndarray:
        return self._inputs

    def begin_step(self, choices: np.ndarray) -> None:
        """Send the choices; the worker steps its games while this process steps its own."""
        self._connection.send(choices)

    def end_step(self) -> tuple[np.ndarray, np.ndarray, list[float]]:
        results, self._inputs = self._connection.recv()
        return results

    def close(self) -> None:
        self._connection.send(None)
        self._process.join(timeout=10)
        if self._process.is_alive():
            self._process.terminate()


class _AtariGames(_Games):
    """N games of real Atari Pong in ale-py's C++ vector env (:func:`~rlcourse.envs.atari.make_pong_vector_env`),
    behind :class:`_Games`'s interface; ``config.num_workers`` C++ threads step them."""

    def __init__(self, config: TrainConfig, actions: Sequence[int], first_seed: int, count: int,
                 preprocess: Callable[[np.ndarray], np.ndarray] = preprocess_frame, encoding: str = "sparse") -> None:
        from rlcourse.envs.atari import make_pong_vector_env

        self.encoding = _checked_encoding(encoding)
        self.envs = make_pong_vector_env(count, num_threads=config.num_workers)
        self.inputs = PongInputs(config.input_kind, count, config.block_sizes, preprocess)
        self.actions_table = np.array(actions, dtype=np.int64)
        screens, _ = self.envs.reset(seed=first_seed)
        self.frames = list(screens[:, 0])
        self.game_returns = np.zeros(count)

    def begin_step(self, choices: np.ndarray) -> None:
        """Send the actions: the C++ threads step the games while this process goes on."""
        self.envs.send(self.actions_table[choices])

    def end_step(self) -> tuple[np.ndarray, np.ndarray, list[float]]:
        screens, rewards, terminated, cut, _ = self.envs.recv()
        rewards = np.asarray(rewards, np.float32)
        self.game_returns += rewards
        ended = np.flatnonzero(terminated | cut)
        finished = [float(self.game_returns[i]) for i in ended]
        self.game_returns[ended] = 0.0
        for i in ended:  # same-step autoreset: the screen is the next game's first
            self.inputs.reset(int(i))
        self.frames = list(screens[:, 0])
        return rewards, np.asarray(cut & ~terminated), finished

    def step(self, choices: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[float]]:
        self.begin_step(choices)
        return self.end_step()

    def close(self) -> None:
        self.envs.close()


class _GameGroups:
    """All N games: one :class:`_Games` here and, with ``num_workers=2``, a :class:`_WorkerGames`.

    ``config`` is read for ``num_envs`` and ``num_workers`` too; ``encoding`` as :class:`_Games`'s."""

    def __init__(self, config: TrainConfig, actions: Sequence[int], first_seed: int,
                 preprocess: Callable[[np.ndarray], np.ndarray] = preprocess_frame, encoding: str = "sparse") -> None:
        self.encoding = encoding
        if config.game == "ale_pong":  # one C++ vector env, its own threads
            self.groups: list = [_AtariGames(config, actions, first_seed, config.num_envs, preprocess, encoding)]
            self.counts = [config.num_envs]
            return
        local_count = config.num_envs if config.num_workers == 1 else config.num_envs // 2
        self.groups = [_Games(config, actions, first_seed, local_count, preprocess, encoding)]
        if config.num_workers == 2:
            self.groups.append(_WorkerGames(config, actions, first_seed + local_count, config.num_envs - local_count,
                                            preprocess, encoding))
        self.counts = [local_count, config.num_envs - local_count][: len(self.groups)]

    def encode(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | np.ndarray:
        """The inputs of all N screens, as :meth:`_Games.encode` (rows 0..N-1)."""
        parts = [group.encode() for group in self.groups]
        if self.encoding == "pixels":
            return np.concatenate(parts)
        first_rows = np.cumsum([0, *self.counts[:-1]])
        return (np.concatenate([rows + first for (rows, _, _), first in zip(parts, first_rows)]),
                np.concatenate([columns for _, columns, _ in parts]), np.concatenate([values for *_, values in parts]))

    def step(self, choices: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[float]]:
        """Plays action indices (N,); returns (rewards (N,), truncated (N,), returns of finished games)."""
        parts = np.split(choices, np.cumsum(self.counts[:-1]))
        for group, part in reversed(list(zip(self.groups, parts))):  # the worker's first: both cores step
            group.begin_step(part)
        results = [group.end_step() for group in self.groups]
        return (np.concatenate([r for r, _, _ in results]), np.concatenate([t for _, t, _ in results]),
                [ret for *_, finished in results for ret in finished])

    def close(self) -> None:
        for group in self.groups:
            if hasattr(group, "close"):
                group.close()


def train(
    config: TrainConfig,
    seed: int = 0,
    max_env_steps: int | None = None,
    max_seconds: float | None = None,
    policy: PolicyNetwork | None = None,
    progress: bool = True,
    log_every_seconds: float | None = None,
    functions: PGFunctions = PGFunctions(),
    callback: Callable[[History, PolicyNetwork], None] | None = None,
    description: str = "REINFORCE",
) -> tuple[PolicyNetwork, History]:
    """Trains a policy on PixelPong with REINFORCE, ``config.num_envs`` games at once.

    Stops when either budget is spent (at least one must be given). Pass ``policy`` to
    resume training a network (e.g. one loaded with :func:`load_policy`).

    Each step, ``functions.preprocess_frame`` reads every game's screen and one network call
    picks the actions of all N games (``functions.sample_actions``). Once the finished points
    hold ``batch_steps`` steps, ``functions.discounted_reward_to_go`` credits each game's steps
    and ``functions.update_policy`` makes one optimiser step on them (the references by
    default: see :class:`PGFunctions`). With
    ``config.num_workers=2`` a worker process steps half of the games (the same games and
    the same result as with one process, on two cores; the update stays in this process).

    Args:
        max_env_steps, max_seconds: the budget, env steps of all games together and seconds of
            training; at least one; whichever binds first stops it (and ends the learning-rate
            decay, with ``config.anneal_learning_rate``).
        functions: preprocessing, sampling, reward-to-go and the update, with the normalisation
            and loss the reference update uses (a learner's own, say).
        callback: called as ``callback(history, policy)`` after every update.
        progress: show a progress bar of the budget that binds, labelled ``description``.
        log_every_seconds: also print a line this often (for scripts and logs).

    Returns:
        (the trained policy, the :class:`History`).
    """
    if config.num_workers not in (1, 2):
        raise ValueError(f"num_workers must be 1 or 2, got {config.num_workers!r}")
    budget = TrainingBudget(max_env_steps, max_seconds)  # a clear error before any process starts
    torch.manual_seed(seed)
    policy = policy if policy is not None else make_policy(config)
    optimizer = _make_optimizer(policy, config)
    generator = torch.Generator().manual_seed(seed)
    games = _GameGroups(config, policy.actions, seed * 1000, functions.preprocess_frame)
    buffer = _StepBuffer(config.num_envs)
    finished_returns: list[float] = []
    points_won = points_lost = 0
    history = History()
    env_steps = 0
    budget.start_clock()  # the worker's start-up does not count
    last_log_s = 0.0  # budget.elapsed at the last printed line
    bar = BudgetBar(budget, description, enabled=progress)
    try:
        while not budget.exhausted(env_steps):
            # -- act: one network call picks the actions of all N games --
            rows, columns, values = games.encode()
            with torch.no_grad():
                logits, _ = policy.forward_sparse(*sparse_batch(rows, columns, values, config.num_envs))
                choices = functions.sample_actions(logits, generator).numpy()
            rewards, truncated, finished = games.step(choices)
            buffer.add(rows, columns, values, choices, rewards, truncated)
            finished_returns.extend(finished)
            points_won += int((rewards > 0).sum())
            points_lost += int((rewards < 0).sum())
            env_steps += config.num_envs
            if buffer.finished_steps() < config.batch_steps:
                continue

            # -- learn: one gradient step on the finished points --
            if config.anneal_learning_rate:
                for group in optimizer.param_groups:
                    group["lr"] = config.learning_rate * max(1.0 - budget.spent(env_steps), 0.0)
            batch = buffer.take(config.gamma, functions.discounted_reward_to_go)
            stats = _checked_statistics(functions.update_policy(policy, optimizer, batch, config, functions),
                                        functions.update_policy)
            recent = finished_returns[-20:]
            history.add(env_steps=env_steps, wall_time_s=budget.elapsed,
                        point_win_rate=points_won / max(points_won + points_lost, 1),
                        mean_return=float(np.mean(recent)) if recent else float("nan"),
                        return_std=float(np.std(recent, ddof=1)) if len(recent) >= 2 else float("nan"),
                        games=len(finished_returns), **stats)
            points_won = points_lost = 0
            bar.update(env_steps, ret="-" if not recent else f"{history.mean_return[-1]:.1f}",
                       won=f"{history.point_win_rate[-1]:.2f}")
            if callback is not None:
                callback(history, policy)
            if log_every_seconds is not None and budget.elapsed - last_log_s >= log_every_seconds:
                last_log_s = budget.elapsed
                print(f"{history.wall_time_s[-1]:7.0f}s {env_steps:10d} steps {len(finished_returns):6d} games "
                      f"return(last 20) {history.mean_return[-1]:6.2f} points won {history.point_win_rate[-1]:.3f}",
                      flush=True)
    finally:
        games.close()
        bar.close()
    return policy, history


def _checked_statistics(stats, update: Callable) -> dict[str, float]:
    """``stats`` if it is the dict :func:`update_policy` returns, else a clear error naming ``update``."""
    expected = {"loss", "entropy", "advantage_std"}
    if not isinstance(stats, dict) or set(stats) != expected:
        keys = sorted(stats) if isinstance(stats, dict) else type(stats).__name__
        raise ValueError(f"{getattr(update, '__name__', 'update_policy')} returned {keys}; it must return the dict of "
                         f"update_statistics(loss, logits, raw_advantages), with keys {sorted(expected)}")
    return stats


# ---- checkpoints: weights only --------------------------------------------------------------
def save_policy(policy: PolicyNetwork, path: str | os.PathLike) -> Path:
    """Writes the weights (``state_dict``, no pickle) to ``path`` atomically (temp file + rename); returns the path."""
    return save_checkpoint(policy, path)


def load_policy(path: str | os.PathLike, actions: Sequence[int] = (UP, DOWN)) -> PolicyNetwork:
    """Rebuilds the :class:`PolicyNetwork` saved by :func:`save_policy`: its sizes are read off the weights.

    Args:
        path: the checkpoint.
        actions: the env actions its outputs stand for (weights do not say); the default is
            :class:`TrainConfig`'s.

    Raises:
        rlcourse.checkpoints.CheckpointError: the file is missing, not a readable weights file,
            not a policy's, or has another number of outputs than ``actions``.
    """
    state = load_checkpoint(path)
    if "hidden_weight" not in state or "logits_layer.weight" not in state:
        raise CheckpointError(f"{path} is not a policy saved by save_policy (it has {sorted(state)[:4]}...)")
    input_size, hidden_size = state["hidden_weight"].shape
    outputs = state["logits_layer.weight"].shape[0]
    if outputs != len(actions):
        raise CheckpointError(f"{path} holds a policy over {outputs} actions, not {len(actions)}: pass its actions, "
                              f"e.g. load_policy(path, actions=(UP, DOWN, NOOP))")
    policy = PolicyNetwork(input_size, hidden_size, actions, value_head="value_layer.weight" in state)
    load_checkpoint(path, into=policy)
    return policy

"""Evaluating a policy: mean and spread of return, episode lengths, success rate; and when training first met a target."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np


class ActionSpaceError(ValueError):
    """The policy's output does not fit the env's action space."""


@dataclass
class EvaluationResult:
    """What :func:`evaluate` measured over its episodes."""

    mean_return: float
    std_return: float
    returns: list[float]
    lengths: list[int]
    success_rate: float | None = None  # None when the env reports no success
    successes: list[bool] = field(default_factory=list)
    collision_rate: float | None = None  # None when the env reports no collisions
    collisions: list[bool] = field(default_factory=list)

    @property
    def mean_length(self) -> float:
        return float(np.mean(self.lengths))

    def __str__(self) -> str:
        text = (f"return {self.mean_return:.1f} +- {self.std_return:.1f} over {len(self.returns)} episodes, "
                f"mean length {self.mean_length:.0f}")
        if self.success_rate is not None:
            text += f", success {100 * self.success_rate:.1f}%"
        if self.collision_rate is not None:
            text += f", collisions {100 * self.collision_rate:.1f}%"
        return text


def evaluate(env: gym.Env, policy: Callable[[np.ndarray], np.ndarray], episodes: int = 10,
             seed: int = 0, max_steps: int | None = None) -> EvaluationResult:
    """Run ``episodes`` episodes of ``policy`` in ``env`` and summarise them.

    Args:
        env: a Gymnasium env (single, not vectorised).
        policy: maps one observation to one action (a deterministic policy for evaluation).
            A policy with a ``reset()`` method (one that remembers, e.g. the previous frame)
            has it called at the start of every episode.
        episodes: how many episodes; episode ``i`` is reset with ``seed + i``.
        seed: the first episode's seed, so the same seed gives the same episodes.
        max_steps: cut each episode after this many steps (None: run to termination/truncation).

    Success is read from ``info["is_success"]`` (or ``info["success"]``) at the last step of
    each episode, where the env reports it.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")
    returns, lengths, successes = [], [], []
    reports_success = False
    for episode in range(episodes):
        obs, info = env.reset(seed=seed + episode)
        if hasattr(policy, "reset"):
            policy.reset()
        total, steps, done = 0.0, 0, False
        while not done:
            action = as_valid_action(env.action_space, policy(obs))
            obs, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
            steps += 1
            done = terminated or truncated or (max_steps is not None and steps >= max_steps)
        key = "is_success" if "is_success" in info else "success" if "success" in info else None
        if key is not None:
            reports_success = True
            successes.append(bool(info[key]))
        returns.append(total)
        lengths.append(steps)
    return EvaluationResult(
        mean_return=float(np.mean(returns)), std_return=float(np.std(returns)), returns=returns,
        lengths=lengths, success_rate=float(np.mean(successes)) if reports_success else None,
        successes=successes,
    )


def evaluate_vector_env(envs: gym.vector.VectorEnv, policy: Callable[[np.ndarray], np.ndarray],
                        episodes: int = 500, seed: int = 0) -> EvaluationResult:
    """Like :func:`evaluate`, with all sub-envs of a vector env running episodes at once.

    Sub-env i is seeded with ``seed + i`` and counts its first ``ceil(episodes / num_envs)``
    episodes (so short episodes are not over-represented); the first ``episodes`` of those,
    in sub-env order, are summarised. Success and collisions are read from the final
    infos' ``is_success`` and ``collision`` where the env reports them.

    Args:
        envs: a vector env with same-step autoreset that reports ``final_info``
            (e.g. :class:`rlcourse.envs.diff_drive_nav.DiffDriveNavVectorEnv`).
        policy: maps a batch of observations (N, ...) to a batch of actions (N, ...).
        episodes: how many episodes in all.
        seed: the first sub-env's seed.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")
    mode = envs.metadata.get("autoreset_mode")
    if mode not in (gym.vector.AutoresetMode.SAME_STEP, "SameStep"):
        raise ValueError(f"evaluate_vector_env needs a same-step autoreset vector env, got autoreset mode {mode}")
    num_envs = envs.num_envs
    per_env = -(-episodes // num_envs)
    records: list[list[tuple[float, int, bool | None, bool | None]]] = [[] for _ in range(num_envs)]
    totals, lengths = np.zeros(num_envs), np.zeros(num_envs, dtype=int)
    obs, _ = envs.reset(seed=seed)
    while min(len(r) for r in records) < per_env:
        action = np.asarray(policy(obs))
        if action.shape != envs.action_space.shape:
            raise ActionSpaceError(f"The policy returned actions of shape {action.shape} for {num_envs} envs; "
                                   f"the vector env expects shape {envs.action_space.shape}.")
        obs, reward, terminated, truncated, info = envs.step(action)
        totals += reward
        lengths += 1
        for i in np.flatnonzero(terminated | truncated):
            final = info["final_info"]
            success = bool(final["is_success"][i]) if "is_success" in final else None
            collision = bool(final["collision"][i]) if "collision" in final else None
            records[i].append((float(totals[i]), int(lengths[i]), success, collision))
            totals[i], lengths[i] = 0.0, 0
    kept = [episode for per_sub_env in records for episode in per_sub_env[:per_env]][:episodes]
    returns = [r for r, _, _, _ in kept]
    successes = [s for _, _, s, _ in kept if s is not None]
    collisions = [c for _, _, _, c in kept if c is not None]
    return EvaluationResult(
        mean_return=float(np.mean(returns)), std_return=float(np.std(returns)), returns=returns,
        lengths=[n for _, n, _, _ in kept], success_rate=float(np.mean(successes)) if successes else None,
        successes=successes, collision_rate=float(np.mean(collisions)) if collisions else None, collisions=collisions,
    )


def as_valid_action(space: gym.Space, action):
    """Convert a policy's output (numpy, torch, list, int) to what ``space`` takes, or explain why not."""
    if hasattr(action, "detach"):  # a torch tensor
        action = action.detach().cpu().numpy()
    if isinstance(space, gym.spaces.Discrete):
        array = np.asarray(action)
        if array.size != 1 or not np.issubdtype(array.dtype, np.integer):
            raise ActionSpaceError(
                f"The policy returned {action!r} (shape {array.shape}, dtype {array.dtype}), but the action "
                f"space is {space}: return one integer in [{space.start}, {space.start + space.n - 1}]."
            )
        value = int(array.reshape(()))
        if not space.contains(value):
            raise ActionSpaceError(f"The policy returned action {value}, outside {space}.")
        return value
    if isinstance(space, gym.spaces.Box):
        array = np.asarray(action, dtype=space.dtype)
        if array.shape != space.shape:
            raise ActionSpaceError(
                f"The policy returned an action of shape {array.shape}, but the action space {space} expects "
                f"shape {space.shape}. (A batch dimension left in? Try action.reshape({space.shape}).)"
            )
        if not np.all(np.isfinite(array)):
            raise ActionSpaceError(f"The policy returned a non-finite action: {array}.")
        return array
    if not space.contains(action):
        raise ActionSpaceError(f"The policy returned {action!r}, which is not in the action space {space}.")
    return action


# ---- time to target: the first evaluation that met the lesson's target -------------------------
@dataclass
class TimeToTarget:
    """When training first met a target: the wall time and env steps of the first evaluation that did.

    ``time_s`` and ``env_steps`` are None when no evaluation met it. ``target`` says what was
    asked, in words, for the record (for example ``"eval_return >= 0"``).
    """

    target: str
    time_s: float | None = None
    env_steps: int | None = None
    evaluations: int = 0

    @property
    def reached(self) -> bool:
        return self.time_s is not None

    def record_fields(self) -> dict[str, object]:
        """The fields ``rlcourse.record_result(..., **fields)`` stores: the target, and when it was met (absent if never)."""
        fields: dict[str, object] = {"target": self.target}
        if self.reached:
            fields.update(time_to_target_s=round(self.time_s, 2), env_steps_to_target=int(self.env_steps))
        return fields

    def __str__(self) -> str:
        if not self.reached:
            return f"{self.target}: not reached in {self.evaluations} evaluations"
        return f"{self.target}: reached after {self.time_s:.0f} s of training and {self.env_steps:,} env steps"


def time_to_target(env_steps: list[int], wall_time_s: list[float], scores: list[float], target: float,
                   *, higher_is_better: bool = True, name: str = "score", counts: list[int] | None = None,
                   min_count: int = 1) -> TimeToTarget:
    """The first of a series of evaluations whose score met ``target`` (``>=``, or ``<=`` if lower is better).

    Args:
        env_steps, wall_time_s, scores: one entry per evaluation, in the order they were made (N,).
            A trainer's history rows serve too, with a training signal as the scores.
        target: the score to reach; a score equal to it meets it.
        name: what the score is, for the record's text.
        counts, min_count: for a rate over each row's episodes (the success rate of the episodes that ended in
            each update), ``counts`` (N,) says how many episodes each row's rate is over; each row's score is
            then the rate pooled over the fewest trailing rows that hold at least ``min_count`` episodes (NaN
            until that many have ended), so a rate read off a handful of early, short episodes cannot meet it.
    """
    if not len(env_steps) == len(wall_time_s) == len(scores):
        raise ValueError(f"one env-step count, wall time and score per evaluation, got {len(env_steps)}, "
                         f"{len(wall_time_s)} and {len(scores)}")
    if counts is not None:
        scores = _pooled_rates(scores, counts, min_count)
        name = f"{name} (pooled over at least {min_count:,} episodes)"
    result = TimeToTarget(f"{name} {'>=' if higher_is_better else '<='} {target:g}", evaluations=len(scores))
    for steps, seconds, score in zip(env_steps, wall_time_s, scores):
        met = score >= target if higher_is_better else score <= target
        if np.isfinite(score) and met:
            result.time_s, result.env_steps = float(seconds), int(steps)
            break
    return result


def _pooled_rates(rates: list[float], counts: list[int], min_count: int) -> list[float]:
    """Per row, the count-weighted mean of ``rates`` over the fewest trailing rows with ``min_count`` in all (N,)."""
    if len(counts) != len(rates):
        raise ValueError(f"one episode count per score, got {len(counts)} counts and {len(rates)} scores")
    if min_count < 1:
        raise ValueError(f"min_count must be at least 1, got {min_count}")
    rates = np.nan_to_num(np.asarray(rates, dtype=float))  # a row where no episode ended has rate NaN, count 0
    counts = np.asarray(counts, dtype=float)
    successes, total = np.cumsum(rates * counts), np.cumsum(counts)
    pooled = []
    for i in range(len(rates)):
        # the latest start j such that rows j..i hold at least min_count episodes
        enough = np.flatnonzero(total[i] - np.concatenate([[0.0], total[:i]]) >= min_count)
        if not enough.size:
            pooled.append(np.nan)
            continue
        j = enough[-1]
        before_s, before_n = (successes[j - 1], total[j - 1]) if j else (0.0, 0.0)
        pooled.append(float((successes[i] - before_s) / (total[i] - before_n)))
    return pooled

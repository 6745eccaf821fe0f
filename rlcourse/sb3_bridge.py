"""Stable-Baselines3's PPO on the course's envs, under the course's budget, beside the course's own PPO.

Lessons 04 and 05 end with the library a learner is likely to pick up next. To compare it fairly with
``rlcourse.algos.ppo`` this module gives SB3:

- :class:`BudgetCallback`: a ``BaseCallback`` that stops ``learn()`` when a :class:`TrainingBudget` (wall
  time, env steps or both) is spent, shows the course's :class:`BudgetBar`, decays the learning rate over
  the budget as ``ppo.train`` does, and keeps one row per rollout (:class:`SB3History`): the training
  success of the episodes that ended, the series ``rlcourse.time_to_target`` reads;
- :func:`sb3_ppo_settings`: a :class:`~rlcourse.algos.ppo.PPOConfig` in SB3's terms (the closest match);
- :func:`train_sb3_ppo`: SB3's PPO on a ``DummyVecEnv`` of ``num_envs`` copies of one env, as SB3's own
  examples build it, returning an :class:`SB3Run` whose ``policy`` the course's evaluations take.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecMonitor, VecNormalize

from rlcourse.algos.ppo import PPOConfig
from rlcourse.budgets import TrainingBudget
from rlcourse.progress import BudgetBar
from rlcourse.results import Stopwatch


@dataclass
class SB3History:
    """One row per SB3 rollout, written after SB3 trained on it (as ``ppo.History`` is after each update).

    Fields (lists, one entry per rollout): ``env_steps`` so far (every env counted), ``wall_time_s`` of
    training so far, and of the episodes that ended in that rollout ``success_rate`` (their
    ``info["is_success"]``; NaN when none ended), ``mean_return`` (raw rewards, NaN when none ended) and
    ``episodes`` (how many).
    """

    env_steps: list[int] = field(default_factory=list)
    wall_time_s: list[float] = field(default_factory=list)
    success_rate: list[float] = field(default_factory=list)
    mean_return: list[float] = field(default_factory=list)
    episodes: list[int] = field(default_factory=list)

    def as_dict(self) -> dict[str, list]:
        return {name: list(values) for name, values in vars(self).items()}


class BudgetCallback(BaseCallback):
    """Stops SB3's ``learn()`` once ``budget`` is spent and records an :class:`SB3History` of its rollouts.

    Like ``ppo.train``, it decides at the start of each rollout: a rollout that starts with budget left
    is collected and trained on whole (so training ends a little past a wall-time budget); one that
    starts with the budget spent stops at its first env step (``_on_step`` returns False, SB3's signal),
    untrained. The env must be wrapped in ``VecMonitor`` (for the raw episode returns) and report
    ``info["is_success"]``.

    Args:
        budget: the wall time and/or env steps; its clock restarts when training starts (SB3's set-up
            does not count).
        description: the progress bar's label.
        progress: show the course's :class:`BudgetBar` (the budget that binds, the last episodes' return
            and success).
    """

    def __init__(self, budget: TrainingBudget, description: str = "SB3 PPO", *, progress: bool = True):
        super().__init__()
        self.budget, self.description, self.progress = budget, description, progress
        self.history = SB3History()
        self.bar: BudgetBar | None = None
        self._returns: list[float] = []
        self._successes: list[float] = []
        self._pending: tuple[int, list[float], list[float]] | None = None  # a rollout not yet trained on
        self._budget_left = True  # at the start of the rollout under way

    def learning_rate(self, initial: float) -> Callable[[float], float]:
        """An SB3 schedule: ``initial`` decayed linearly to 0 over this callback's budget (as ``ppo.train``)."""
        return lambda _progress_remaining: initial * max(1.0 - self.budget.spent(self.num_timesteps), 0.0)

    def _on_training_start(self) -> None:
        self.budget.start_clock()
        self.bar = BudgetBar(self.budget, self.description, enabled=self.progress)

    def _on_step(self) -> bool:
        for done, info in zip(self.locals["dones"], self.locals["infos"]):
            if done:
                if "is_success" not in info or "episode" not in info:
                    raise ValueError("BudgetCallback needs info['is_success'] from the env and info['episode'] "
                                     f"from a VecMonitor around it; an ended episode's info has {sorted(info)}")
                self._successes.append(float(info["is_success"]))
                self._returns.append(float(info["episode"]["r"]))
        return self._budget_left

    def _on_rollout_start(self) -> None:
        self._write_pending()
        self._budget_left = not self.budget.exhausted(self.num_timesteps)

    def _on_rollout_end(self) -> None:
        # SB3 trains on this rollout next: its row is written once that is done, at the next rollout's start
        self._pending = (self.num_timesteps, self._returns, self._successes)
        self._returns, self._successes = [], []

    def _on_training_end(self) -> None:
        self._write_pending()
        if self.bar is not None:
            self.bar.close()

    def _write_pending(self) -> None:
        if self._pending is None:
            return
        steps, returns, successes = self._pending
        self._pending = None
        h = self.history
        h.env_steps.append(int(steps))
        h.wall_time_s.append(self.budget.elapsed)
        h.success_rate.append(float(np.mean(successes)) if successes else float("nan"))
        h.mean_return.append(float(np.mean(returns)) if returns else float("nan"))
        h.episodes.append(len(returns))
        if self.bar is not None:
            postfix = {"ret": f"{np.mean(returns):.2f}"} if returns else {}
            if successes:
                postfix["success"] = f"{100 * np.mean(successes):.0f}%"
            self.bar.update(int(steps), **postfix)


def sb3_ppo_settings(config: PPOConfig, num_envs: int) -> dict:
    """``config`` as SB3 ``PPO(...)`` keyword arguments (all but the learning rate): the closest match.

    Same rollout (``n_steps`` per env), minibatch size (B / num_minibatches), epochs, discount, GAE,
    clipping (the value's change too: ``clip_range_vf``), coefficients, gradient clip, target KL, networks
    (separate actor and critic of ``hidden_sizes``, tanh, orthogonal initialisation, as ``ppo.Agent``) and
    starting log std. What SB3 does differently stays so: its value loss is the MSE of the clipped value
    (``ppo.value_loss`` takes the larger of the clipped and unclipped squared errors, times 0.5).

    Raises:
        ValueError: B = num_envs * num_steps does not split into ``num_minibatches`` equal minibatches, or the
            config has a ``min_std`` (SB3's PPO has no floor under the std).
    """
    if config.min_std is not None:
        raise ValueError(f"SB3's PPO has no floor under the policy's std: compare it with a config whose min_std is "
                         f"None (dataclasses.replace(config, min_std=None)), not {config.min_std}")
    batch = num_envs * config.num_steps
    if batch % config.num_minibatches:
        raise ValueError(f"a rollout of {num_envs} envs x {config.num_steps} steps = {batch} transitions does not "
                         f"split into {config.num_minibatches} equal minibatches (SB3 takes a minibatch size)")
    hidden = list(config.hidden_sizes)
    return dict(n_steps=config.num_steps, batch_size=batch // config.num_minibatches, n_epochs=config.update_epochs,
                gamma=config.gamma, gae_lambda=config.gae_lambda, clip_range=config.clip_coef,
                clip_range_vf=config.clip_coef if config.clip_value_loss else None,
                normalize_advantage=config.normalize_advantages, ent_coef=config.ent_coef, vf_coef=config.vf_coef,
                max_grad_norm=config.max_grad_norm, target_kl=config.target_kl,
                policy_kwargs=dict(net_arch=dict(pi=hidden, vf=hidden), activation_fn=torch.nn.Tanh,
                                   log_std_init=config.init_log_std, ortho_init=True))


@dataclass
class SB3Run:
    """A trained SB3 PPO: the model, its observation normaliser, its :class:`SB3History`, and its budget's use."""

    model: PPO
    normalizer: VecNormalize
    history: SB3History
    seconds: float
    """wall time of ``learn()``, SB3's set-up left out"""
    env_steps: int
    """env steps SB3 took, every env counted (with the one step of each env that found the budget spent)"""

    def policy(self, observation: np.ndarray) -> np.ndarray:
        """Deterministic actions: (obs,) -> (act,) or (N, obs) -> (N, act), clipped to the action space.

        The observations are normalised with the statistics training ended with, as SB3's own
        evaluation with a ``VecNormalize`` does.
        """
        inputs = self.normalizer.normalize_obs(np.asarray(observation, dtype=np.float32))
        action, _ = self.model.predict(inputs, deterministic=True)
        return action

    @property
    def env_steps_per_second(self) -> float:
        return self.env_steps / self.seconds


def sb3_vector_env(make_env: Callable[[], gym.Env], num_envs: int, config: PPOConfig) -> VecNormalize:
    """``num_envs`` copies of ``make_env()`` in SB3's ``DummyVecEnv`` (one Python loop over single envs), with
    ``VecMonitor`` (raw episode returns) and ``VecNormalize`` set as ``config`` normalises (observations and
    rewards, their clips, the reward's discount)."""
    if not (isinstance(num_envs, int) and num_envs >= 1):
        raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
    return VecNormalize(VecMonitor(DummyVecEnv([make_env] * num_envs)), norm_obs=config.normalize_observations,
                        norm_reward=config.normalize_rewards, clip_obs=config.observation_clip,
                        clip_reward=config.reward_clip, gamma=config.gamma)


def train_sb3_ppo(make_env: Callable[[], gym.Env], config: PPOConfig, num_envs: int, seed: int = 0, *,
                  max_seconds: float | None = None, max_env_steps: int | None = None, description: str = "SB3 PPO",
                  progress: bool = True) -> SB3Run:
    """Train SB3's PPO with ``config``'s settings (:func:`sb3_ppo_settings`) until the budget is spent.

    Args:
        make_env: makes one env (reporting ``info["is_success"]``); ``num_envs`` copies run in a DummyVecEnv.
        config: the course's PPO settings; the learning rate decays to 0 over the budget when ``anneal_lr``.
        num_envs: N, the envs stepped together (the course's config's ``num_envs`` is not read).
        seed: seeds SB3 (torch, the actions) and the envs: env i gets ``seed + i``, as in ``ppo.train``.
        max_seconds, max_env_steps: the budget (at least one; whichever binds first), as ``ppo.train``'s.
        description, progress: the progress bar.
    """
    budget = TrainingBudget(max_env_steps, max_seconds)
    callback = BudgetCallback(budget, description, progress=progress)
    envs = sb3_vector_env(make_env, num_envs, config)
    learning_rate = callback.learning_rate(config.learning_rate) if config.anneal_lr else config.learning_rate
    model = PPO("MlpPolicy", envs, learning_rate=learning_rate, seed=seed, device="cpu",
                **sb3_ppo_settings(config, num_envs))
    watch = Stopwatch()
    try:
        # SB3 needs a step count; the callback stops it at the budget (a wall-time budget has none of its own)
        model.learn(total_timesteps=budget.max_env_steps or 2**62, callback=callback)
    finally:
        seconds = watch.seconds
        envs.close()
    envs.training = False
    return SB3Run(model, envs, callback.history, seconds, int(model.num_timesteps))


def vec_env_steps_per_second(envs: VecEnv, steps: int, seed: int = 0) -> float:
    """Env steps per second of an SB3 vector env alone, uniform random actions, ``steps`` steps of every env."""
    if not (isinstance(steps, int) and steps >= 1):
        raise ValueError(f"steps must be a positive integer, got {steps!r}")
    space = envs.action_space
    actions = np.random.default_rng(seed).uniform(space.low, space.high, (steps, envs.num_envs, *space.shape))
    envs.seed(seed)
    envs.reset()
    watch = Stopwatch()
    for action in actions.astype(space.dtype):
        envs.step(action)
    return steps * envs.num_envs / watch.seconds

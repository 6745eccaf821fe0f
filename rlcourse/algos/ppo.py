"""Proximal Policy Optimization (PPO) for continuous actions: the reference implementation of lessons 04 and 05.

Lessons 05 and 06 import it. Read top to bottom, in CleanRL's order: the configuration, the
running normaliser, the agent (a Gaussian actor and a critic), generalized advantage
estimation, the three losses, one PPO update, the rollout, then the training loop and
checkpoints. :class:`PPOFunctions` names the pieces a learner writes (GAE, the two losses,
the update, the rollout); :func:`train` calls them.

Symbols: ``T`` steps per env in one rollout, ``N`` envs stepped together, ``B = T * N``,
``D`` observation size, ``A`` action size.

:func:`train` needs vector envs that reset an ended episode in the same step (Gymnasium's
"same-step" autoreset, as the course's batched envs do): the observation a step returns
then already belongs to the next episode, and the ended episode's last one is in
``info["final_obs"]``. :func:`collect_rollout` bootstraps a truncated episode from it.
"""

from __future__ import annotations

import os
import re
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from torch import nn
from torch.distributions import Normal

from rlcourse.algos.normalization import RunningMeanStd
from rlcourse.budgets import TrainingBudget
from rlcourse.checkpoints import load_checkpoint, save_checkpoint
from rlcourse.progress import BudgetBar

RECENT_EPISODES = 100  # the progress bar's return and success: over the last this many finished episodes


@dataclass
class PPOConfig:
    """PPO's hyperparameters (CleanRL's names and, where not said otherwise, its defaults)."""

    num_envs: int = 16
    """envs stepped together (a SyncVectorEnv of them when ``train`` is given a make_env)"""
    num_steps: int = 256
    """steps per env per rollout: one update uses B = num_envs * num_steps transitions"""
    learning_rate: float = 3e-4
    """Adam's step size at the start"""
    anneal_lr: bool = True
    """decay the learning rate linearly to 0 over the budget (steps or seconds, whichever runs out first)"""
    gamma: float = 0.99
    """discount factor"""
    gae_lambda: float = 0.95
    """GAE's lambda: 0 is one-step TD (low variance, biased), 1 is Monte Carlo (unbiased, noisy)"""
    update_epochs: int = 10
    """passes over the rollout per update"""
    num_minibatches: int = 16
    """minibatches per pass (each about B / num_minibatches transitions)"""
    clip_coef: float = 0.2
    """the surrogate clips the probability ratio to [1 - clip_coef, 1 + clip_coef]"""
    clip_value_loss: bool = True
    """clip the value's change per update to +-clip_coef too (PPO's original code does)"""
    ent_coef: float = 0.0
    """weight of the entropy bonus (more: more exploration)"""
    min_std: float | None = None
    """a floor under the policy's std, applied by ``train`` after every update (None: none): it keeps exploring"""
    vf_coef: float = 0.5
    """weight of the value loss"""
    max_grad_norm: float = 0.5
    """gradients are rescaled to at most this global norm"""
    target_kl: float | None = None
    """stop an update's epochs early when the approximate KL passes this (None: never)"""
    normalize_advantages: bool = True
    """standardise advantages per minibatch"""
    normalize_observations: bool = True
    """standardise observations with running statistics (saved with the agent)"""
    normalize_rewards: bool = True
    """divide rewards by a running std of the discounted return (CleanRL's NormalizeReward)"""
    observation_clip: float = 10.0
    """normalised observations are clipped to +- this"""
    reward_clip: float = 10.0
    """scaled rewards are clipped to +- this"""
    hidden_sizes: tuple[int, ...] = (128, 128)
    """hidden layers of the actor and of the critic (tanh)"""
    init_log_std: float = 0.0
    """log standard deviation of the Gaussian policy at the start (a learned parameter)"""


# ---- running normalisation ---------------------------------------------------------------
class RewardScaler:
    """Divides rewards by a running std of each env's discounted return (not of the rewards).

    Keeps the value targets near unit scale whatever the reward's units, without shifting
    the rewards (a shift would change which behaviour is optimal when episodes can end).
    """

    def __init__(self, num_envs: int, gamma: float, clip: float = 10.0):
        self.gamma, self.clip = gamma, clip
        self.discounted_return = np.zeros(num_envs)
        self.rms = RunningMeanStd(())

    def __call__(self, rewards: np.ndarray, episode_ended: np.ndarray) -> np.ndarray:
        """(N,) raw rewards -> (N,) scaled."""
        self.discounted_return = self.discounted_return * self.gamma + rewards
        self.rms.update(self.discounted_return)
        scaled = rewards / np.sqrt(self.rms.var.item() + 1e-8)
        self.discounted_return[episode_ended] = 0.0
        return np.clip(scaled, -self.clip, self.clip)


# ---- the agent ---------------------------------------------------------------------------
def mlp(sizes: list[int], output_std: float) -> nn.Sequential:
    """Linear layers of ``sizes`` with tanh between them, orthogonally initialised (CleanRL's ``layer_init``).

    The last layer is scaled by ``output_std``: 0.01 for the actor (start near a zero mean
    action), 1 for the critic.
    """
    layers: list[nn.Module] = []
    for k, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:])):
        last = k == len(sizes) - 2
        layer = nn.Linear(n_in, n_out)
        nn.init.orthogonal_(layer.weight, output_std if last else np.sqrt(2))
        nn.init.zeros_(layer.bias)
        layers += [layer] if last else [layer, nn.Tanh()]
    return nn.Sequential(*layers)


class Agent(nn.Module):
    """A Gaussian policy pi(a|s) = N(mu(s), diag(sigma^2)) and a value function V(s), two MLPs.

    The observation normaliser lives inside the agent (``obs_rms``), so saving the agent
    saves the statistics its networks were trained with. ``policy`` takes raw observations.

    Args:
        observation_size: D.
        action_low, action_high: (A,) the action space's bounds; actions are clipped to them.
        hidden_sizes: hidden layers of each network.
        normalize_observations: standardise inputs with ``obs_rms`` (else pass them through).
        observation_clip: clip normalised inputs to +- this.
        init_log_std: the policy's log sigma at the start (state independent, learned).
    """

    def __init__(self, observation_size: int, action_low: np.ndarray, action_high: np.ndarray,
                 hidden_sizes: tuple[int, ...] = (128, 128), normalize_observations: bool = True,
                 observation_clip: float = 10.0, init_log_std: float = 0.0):
        super().__init__()
        action_size = len(action_low)
        self.obs_rms = RunningMeanStd((observation_size,))
        self.actor_mean = mlp([observation_size, *hidden_sizes, action_size], output_std=0.01)
        self.actor_log_std = nn.Parameter(torch.full((action_size,), float(init_log_std)))
        self.critic = mlp([observation_size, *hidden_sizes, 1], output_std=1.0)
        self.register_buffer("action_low", torch.as_tensor(action_low, dtype=torch.float32))
        self.register_buffer("action_high", torch.as_tensor(action_high, dtype=torch.float32))
        self.register_buffer("normalizes", torch.tensor(bool(normalize_observations)))
        self.register_buffer("observation_clip", torch.tensor(float(observation_clip)))

    def normalize(self, observations: torch.Tensor | np.ndarray, update: bool = False) -> torch.Tensor:
        """Raw observations (B, D) -> network inputs (B, D); ``update`` first folds them into the statistics."""
        observations = torch.as_tensor(np.asarray(observations), dtype=torch.float32)
        if not self.normalizes:
            return observations
        if update:
            self.obs_rms.update(observations)
        return self.obs_rms.normalize(observations, clip=float(self.observation_clip))

    def distribution(self, inputs: torch.Tensor) -> Normal:
        """The policy for normalised inputs (B, D): a Normal with mean and std of shape (B, A)."""
        mean = self.actor_mean(inputs)
        return Normal(mean, self.actor_log_std.exp().expand_as(mean))

    def value(self, inputs: torch.Tensor) -> torch.Tensor:
        """V(s) for normalised inputs (B, D) -> (B,)."""
        return self.critic(inputs).squeeze(-1)

    @torch.no_grad()
    def policy(self, observation: np.ndarray, deterministic: bool = True) -> np.ndarray:
        """Raw observation (D,) or (B, D) -> action (A,) or (B, A), clipped to the bounds.

        Deterministic (the mean action) by default, as for evaluation and videos.
        """
        single = np.ndim(observation) == 1
        inputs = self.normalize(np.atleast_2d(observation))
        dist = self.distribution(inputs)
        action = dist.mean if deterministic else dist.sample()
        action = torch.maximum(torch.minimum(action, self.action_high), self.action_low).numpy()
        return action[0] if single else action


def with_new_inputs(agent: Agent, mean: np.ndarray, var: np.ndarray) -> Agent:
    """A copy of ``agent`` that takes K more observation entries, appended at the end, and acts the same.

    The first layer of the actor and of the critic gets K new input columns with zero weights, so
    the new agent's actions and values equal the old one's whatever the new entries read; training
    then learns what they are worth. (For a curriculum whose next stage observes more.)

    Args:
        agent: the agent to widen (D inputs).
        mean, var: (K,) the statistics that ``obs_rms`` starts with for the new entries (a guess
            of their values on the new task; they then update with the others, slowly, since the
            running count includes every observation the agent saw before).

    Returns:
        An :class:`Agent` with D + K inputs.
    """
    mean, var = np.atleast_1d(np.asarray(mean, dtype=np.float64)), np.atleast_1d(np.asarray(var, dtype=np.float64))
    if mean.shape != var.shape or mean.ndim != 1 or np.any(var <= 0):
        raise ValueError(f"mean and var must be two (K,) arrays, var > 0; got shapes {mean.shape} and {var.shape}")
    old = agent.state_dict()
    size = int(old["obs_rms.mean"].shape[0])
    hidden = tuple(module.out_features for module in agent.actor_mean if isinstance(module, nn.Linear))[:-1]
    wider = Agent(size + len(mean), agent.action_low.numpy(), agent.action_high.numpy(), hidden,
                  bool(agent.normalizes), float(agent.observation_clip))
    state = wider.state_dict()
    for key, value in old.items():
        if key == "obs_rms.mean":
            value = torch.cat([value, torch.as_tensor(mean)])
        elif key == "obs_rms.var":
            value = torch.cat([value, torch.as_tensor(var)])
        elif key in ("actor_mean.0.weight", "critic.0.weight"):
            value = torch.cat([value, torch.zeros(value.shape[0], len(mean))], dim=1)
        state[key] = value.clone()
    wider.load_state_dict(state)
    return wider


# ---- advantages and losses ---------------------------------------------------------------
def generalized_advantage_estimates(rewards: np.ndarray, values: np.ndarray, terminated: np.ndarray,
                                    truncated: np.ndarray, last_value: np.ndarray, gamma: float = 0.99,
                                    lam: float = 0.95) -> np.ndarray:
    """GAE(gamma, lambda) advantages of a rollout, computed backwards in time.

        delta_t = r_t + gamma * (1 - terminated_t) * V(s_{t+1}) - V(s_t)
        A_t     = delta_t + gamma * lam * (1 - terminated_t) * (1 - truncated_t) * A_{t+1}

    A terminated episode has no future (its next value is 0); a *truncated* one does (the
    time limit is not part of the task), so it bootstraps from V of its final observation,
    but the sum stops there: the next row belongs to another episode.

    Args:
        rewards: (T, ...) r_t, the reward of step t (``...``: any env dimensions, e.g. N).
        values: (T, ...) V(s_t), the value of the observation step t acted on.
        terminated, truncated: (T, ...) bool, whether step t ended its episode either way.
        last_value: (...) V of the observation returned by the last step.
        gamma, lam: discount and GAE's lambda.

    ``values[t + 1]`` (or ``last_value``) is V of the observation *step t returned*. With same-step
    autoreset (the course's envs) that is already the next episode's first observation where step
    t ended an episode, so V of it must not enter step t's delta: :func:`collect_rollout` adds
    ``gamma * V(final observation)`` to a truncated step's reward and flags the step as terminated,
    and :func:`train` passes ``truncated`` all False. A ``truncated`` step here bootstraps from
    ``values[t + 1]``, which is right only where that row acted on the episode's own final observation.

    Returns:
        (T, ...) float advantages; the value targets are ``advantages + values``.
    """
    rewards = np.asarray(rewards, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    not_terminal = 1.0 - np.asarray(terminated, dtype=np.float64)
    continues = not_terminal * (1.0 - np.asarray(truncated, dtype=np.float64))
    next_values = np.concatenate([values[1:], np.asarray(last_value, dtype=np.float64)[None]], axis=0)
    advantages = np.zeros_like(rewards)
    running = np.zeros_like(rewards[0])
    for t in reversed(range(len(rewards))):
        delta = rewards[t] + gamma * not_terminal[t] * next_values[t] - values[t]
        running = delta + gamma * lam * continues[t] * running
        advantages[t] = running
    return advantages


def clipped_surrogate_loss(new_log_prob: torch.Tensor, old_log_prob: torch.Tensor, advantages: torch.Tensor,
                           clip_coef: float = 0.2) -> torch.Tensor:
    """PPO's policy loss: -mean(min(ratio * A, clip(ratio, 1 - eps, 1 + eps) * A)), ratio = pi_new / pi_old.

    Args:
        new_log_prob: (B,) log pi(a|s) under the policy being updated.
        old_log_prob: (B,) log pi(a|s) under the policy that collected the data.
        advantages: (B,) A(s, a).

    Returns:
        A scalar tensor. Where the ratio is already outside the clip range in the direction
        that A favours, the gradient is zero: one update cannot move the policy far.
    """
    ratio = torch.exp(new_log_prob - old_log_prob)
    unclipped = ratio * advantages
    clipped = torch.clamp(ratio, 1.0 - clip_coef, 1.0 + clip_coef) * advantages
    return -torch.min(unclipped, clipped).mean()


def value_loss(new_values: torch.Tensor, old_values: torch.Tensor, returns: torch.Tensor,
               clip_coef: float | None = 0.2) -> torch.Tensor:
    """0.5 * mean squared error of V against the targets, optionally clipped as PPO's code does.

    Clipped: the new value may move at most ``clip_coef`` from the old one before the error
    stops giving a gradient; the loss is the larger of the clipped and unclipped errors.

    Args:
        new_values: (B,) V(s) now.
        old_values: (B,) V(s) when the data was collected.
        returns: (B,) the targets, advantages + old values.
        clip_coef: None for the plain squared error.
    """
    unclipped = (new_values - returns) ** 2
    if clip_coef is None:
        return 0.5 * unclipped.mean()
    clipped_values = old_values + torch.clamp(new_values - old_values, -clip_coef, clip_coef)
    return 0.5 * torch.max(unclipped, (clipped_values - returns) ** 2).mean()


# ---- one update --------------------------------------------------------------------------
@dataclass
class Batch:
    """A rollout's transitions, flattened to (B, ...) with B = T * N, inputs already normalised."""

    inputs: torch.Tensor  # (B, D)
    actions: torch.Tensor  # (B, A), as sampled (before clipping to the action space)
    log_probs: torch.Tensor  # (B,)
    values: torch.Tensor  # (B,)
    advantages: torch.Tensor  # (B,)
    returns: torch.Tensor  # (B,)


def ppo_update(agent: Agent, optimizer: torch.optim.Optimizer, batch: Batch, config: PPOConfig,
               generator: np.random.Generator, policy_loss: Callable = clipped_surrogate_loss,
               value_loss: Callable = value_loss) -> dict[str, float]:
    """``update_epochs`` passes of minibatch gradient steps on the PPO loss.

        loss = policy_loss - ent_coef * entropy + vf_coef * value_loss

    Each epoch visits the B transitions in the order ``generator.permutation(B)``, in
    ``B // num_minibatches`` long minibatches (a last, shorter one is left out); advantages are
    standardised per minibatch when ``normalize_advantages``; each minibatch's gradient is
    clipped to the global norm ``max_grad_norm`` before the step. With ``target_kl``, the
    epochs stop after the first whose mean approximate KL passes it.

    Args:
        agent: updated in place; optimizer: over the agent's parameters, stepped once per minibatch.
        batch: the rollout, flattened to (B, ...). config: the hyperparameters used here.
        generator: draws each epoch's minibatch order.
        policy_loss, value_loss: (new_log_prob, old_log_prob, advantages, clip_coef) and
            (new_values, old_values, returns, clip_coef or None) -> scalar tensors.

    Returns:
        Means over the minibatches: policy_loss, value_loss, entropy (per sample, summed over the
        action's entries), approx_kl (over the last epoch's minibatches only: the E[(rho - 1) -
        log rho] estimate), clip_fraction (the share of ratios rho with |rho - 1| > clip_coef).
    """
    size = len(batch.returns)
    minibatch = max(1, size // config.num_minibatches)
    stats: dict[str, list[float]] = {"policy_loss": [], "value_loss": [], "entropy": [], "approx_kl": [],
                                     "clip_fraction": []}
    for _ in range(config.update_epochs):
        order = generator.permutation(size)
        kls = []
        for start in range(0, size - minibatch + 1, minibatch):
            idx = torch.as_tensor(order[start:start + minibatch])
            dist = agent.distribution(batch.inputs[idx])
            new_log_prob = dist.log_prob(batch.actions[idx]).sum(-1)
            entropy = dist.entropy().sum(-1).mean()
            advantages = batch.advantages[idx]
            if config.normalize_advantages and len(idx) > 1:
                advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
            pg_loss = policy_loss(new_log_prob, batch.log_probs[idx], advantages, config.clip_coef)
            v_loss = value_loss(agent.value(batch.inputs[idx]), batch.values[idx], batch.returns[idx],
                                config.clip_coef if config.clip_value_loss else None)
            loss = pg_loss - config.ent_coef * entropy + config.vf_coef * v_loss
            optimizer.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(agent.parameters(), config.max_grad_norm)
            optimizer.step()
            with torch.no_grad():
                log_ratio = new_log_prob - batch.log_probs[idx]
                kls.append(((log_ratio.exp() - 1) - log_ratio).mean().item())  # low-variance KL estimate
                stats["clip_fraction"].append(((log_ratio.exp() - 1).abs() > config.clip_coef).float().mean().item())
            stats["policy_loss"].append(pg_loss.item())
            stats["value_loss"].append(v_loss.item())
            stats["entropy"].append(entropy.item())
        stats["approx_kl"] = kls
        if config.target_kl is not None and np.mean(kls) > config.target_kl:
            break
    return {name: float(np.mean(values)) if values else float("nan") for name, values in stats.items()}



# ---- the rollout ---------------------------------------------------------------------------
@dataclass
class Rollout:
    """T steps of N envs, as :func:`collect_rollout` collects them."""

    inputs: torch.Tensor  # (T, N, D) float32: the normalised inputs each action was chosen from
    actions: torch.Tensor  # (T, N, A) float32: as sampled (before clipping to the action space)
    log_probs: torch.Tensor  # (T, N) float32: log pi(a|s) of the sampled actions, summed over A
    values: torch.Tensor  # (T, N) float32: V(s) of the inputs
    rewards: np.ndarray  # (T, N) float64: the env's rewards; at a truncated step plus gamma * V(final obs)
    terminated: np.ndarray  # (T, N) bool: step t ended its episode (terminated, or truncated and bootstrapped)
    next_inputs: torch.Tensor  # (N, D) float32: the normalised inputs of the observation the last step returned


def collect_rollout(envs: gym.vector.VectorEnv, agent: Agent, inputs: torch.Tensor, num_steps: int, gamma: float,
                    generator: torch.Generator) -> Rollout:
    """``num_steps`` steps of all N envs with the agent's sampled actions; the envs reset in the same step.

    Per step: sample a ~ N(mu, sigma) with ``generator``, keep its log-probability and V(s), step
    the envs with a clipped to the action space, and normalise the returned observation with
    ``agent.normalize(..., update=True)`` for the next step. Where a step ended an episode, the
    returned observation is already the next episode's first: a terminated step has no future,
    and a *truncated* one (the time limit) does, so its reward gets ``gamma * V`` of the episode's
    final observation (``info["final_obs"]``, normalised without updating the statistics); both
    are then flagged in ``terminated``, so that GAE bootstraps neither from the next row.

    Args:
        envs: N envs with same-step autoreset.
        agent: acts and values; its observation statistics are updated.
        inputs: (N, D) the normalised inputs of the observation the first step acts on.
        num_steps: T.
        gamma: the discount of the bootstrap.
        generator: draws the actions (``torch.normal(mean, std, generator=generator)``).

    Returns:
        A :class:`Rollout`.
    """
    num_envs, space = envs.num_envs, envs.single_action_space
    rollout = Rollout(inputs=torch.zeros((num_steps, *inputs.shape)),
                      actions=torch.zeros((num_steps, num_envs, space.shape[0])),
                      log_probs=torch.zeros((num_steps, num_envs)), values=torch.zeros((num_steps, num_envs)),
                      rewards=np.zeros((num_steps, num_envs)), terminated=np.zeros((num_steps, num_envs), dtype=bool),
                      next_inputs=inputs)
    for t in range(num_steps):
        rollout.inputs[t] = inputs
        with torch.no_grad():
            dist = agent.distribution(inputs)
            action = torch.normal(dist.mean, dist.stddev, generator=generator)
            rollout.log_probs[t] = dist.log_prob(action).sum(-1)
            rollout.values[t] = agent.value(inputs)
        rollout.actions[t] = action
        observation, reward, terminated, truncated, info = envs.step(np.clip(action.numpy(), space.low, space.high))
        rollout.rewards[t] = reward
        if truncated.any():
            # the returned observation already belongs to the next episode: bootstrap from the final one
            final = np.stack([np.asarray(o, dtype=np.float32).reshape(-1) for o in info["final_obs"][truncated]])
            with torch.no_grad():
                rollout.rewards[t, truncated] += gamma * agent.value(agent.normalize(final)).numpy()
        rollout.terminated[t] = terminated | truncated
        inputs = agent.normalize(observation.reshape(num_envs, -1), update=True)
    rollout.next_inputs = inputs
    return rollout


@dataclass(frozen=True)
class PPOFunctions:
    """The pieces of PPO a lesson's learner writes; :func:`train` uses these (the references by default)."""

    advantages: Callable = generalized_advantage_estimates
    """(rewards, values, terminated, truncated, last_value, gamma, lam) -> advantages, as the reference"""
    policy_loss: Callable = clipped_surrogate_loss
    """(new_log_prob, old_log_prob, advantages, clip_coef) -> scalar tensor"""
    value_loss: Callable = value_loss
    """(new_values, old_values, returns, clip_coef or None) -> scalar tensor"""
    update: Callable = ppo_update
    """(agent, optimizer, batch, config, generator, policy_loss=, value_loss=) -> stats, as :func:`ppo_update`"""
    collect_rollout: Callable = collect_rollout
    """(envs, agent, inputs, num_steps, gamma, generator) -> Rollout, as :func:`collect_rollout`"""


# ---- training ----------------------------------------------------------------------------
@dataclass
class History:
    """One row per update. Episode numbers are over the episodes that ended in that update's rollout."""

    env_steps: list[int] = field(default_factory=list)
    wall_time_s: list[float] = field(default_factory=list)
    mean_return: list[float] = field(default_factory=list)  # NaN where no episode ended
    success_rate: list[float] = field(default_factory=list)  # from info["is_success"]; NaN if not reported
    collision_rate: list[float] = field(default_factory=list)  # from info["collision"]; NaN if not reported
    mean_length: list[float] = field(default_factory=list)
    episodes: list[int] = field(default_factory=list)
    learning_rate: list[float] = field(default_factory=list)
    policy_loss: list[float] = field(default_factory=list)
    value_loss: list[float] = field(default_factory=list)
    entropy: list[float] = field(default_factory=list)
    approx_kl: list[float] = field(default_factory=list)
    clip_fraction: list[float] = field(default_factory=list)
    explained_variance: list[float] = field(default_factory=list)

    def add(self, **row: float) -> None:
        for name, value in row.items():
            getattr(self, name).append(value)

    def as_dict(self) -> dict[str, list]:
        return asdict(self)


def make_vector_env(make_env: Callable[[], gym.Env], num_envs: int) -> gym.vector.SyncVectorEnv:
    """``num_envs`` copies of ``make_env()`` stepped one after another in this process, with same-step
    autoreset as the course's batched envs (what :func:`train` needs)."""
    return gym.vector.SyncVectorEnv([make_env for _ in range(num_envs)], autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)


def _ended_info(info: dict, key: str, ended: np.ndarray) -> np.ndarray | None:
    """The values of a vector env's ``info[key]`` for the envs where ``ended``, or None if not reported."""
    if key not in info:
        return None
    mask = info.get(f"_{key}", np.ones(len(ended), dtype=bool))
    if not np.all(mask[ended]):
        return None
    return np.asarray(info[key])[ended].astype(np.float64)


class _TrainingEnvs(gym.vector.VectorWrapper):
    """The envs as :func:`train` hands them to the rollout: rewards scaled (with a :class:`RewardScaler`, or
    as they are), and every episode that ends recorded (its raw return, length, success and collision)."""

    def __init__(self, envs: gym.vector.VectorEnv, reward_scaler: RewardScaler | None):
        super().__init__(envs)
        self.reward_scaler = reward_scaler
        self.episode_return = np.zeros(envs.num_envs)
        self.episode_length = np.zeros(envs.num_envs, dtype=int)
        self.ended: dict[str, list[float]] = {"returns": [], "lengths": [], "successes": [], "collisions": []}

    def step(self, actions: np.ndarray):
        observation, reward, terminated, truncated, info = self.env.step(actions)
        ended = terminated | truncated
        reward = np.asarray(reward, dtype=np.float64)
        self.episode_return += reward
        self.episode_length += 1
        scaled = self.reward_scaler(reward, ended) if self.reward_scaler is not None else reward
        if ended.any():
            self.ended["returns"] += self.episode_return[ended].tolist()
            self.ended["lengths"] += self.episode_length[ended].tolist()
            episode_info = info["final_info"]  # the ended episodes' (the top level's may be the new ones')
            for key, out in (("is_success", "successes"), ("collision", "collisions")):
                got = _ended_info(episode_info, key, ended)
                if got is None and key == "is_success":
                    got = _ended_info(episode_info, "success", ended)
                if got is not None:
                    self.ended[out] += got.tolist()
            self.episode_return[ended] = 0.0
            self.episode_length[ended] = 0
        return observation, scaled, terminated, truncated, info

    def take_ended(self) -> dict[str, list[float]]:
        """The episodes that ended since the last call: {"returns", "lengths", "successes", "collisions"}."""
        ended, self.ended = self.ended, {name: [] for name in self.ended}
        return ended


def _mean_or_nan(values: list[float]) -> float:
    return float(np.mean(values)) if values else float("nan")


def train(env: Callable[[], gym.Env] | gym.vector.VectorEnv, config: PPOConfig | None = None, seed: int = 0,
          *, max_env_steps: int | None = None, max_seconds: float | None = None, agent: Agent | None = None,
          callback: Callable[[History, Agent], None] | None = None, progress: bool = True,
          description: str = "PPO", functions: PPOFunctions = PPOFunctions()) -> tuple[Agent, History]:
    """Train a PPO agent until ``max_env_steps`` or ``max_seconds`` runs out (at least one; whichever binds first).

    Args:
        env: a function that makes one env (``num_envs`` copies run in :func:`make_vector_env`) or a
            vector env with same-step autoreset (its ``num_envs`` wins over the config's).
        config: the hyperparameters (:class:`PPOConfig` defaults when None).
        seed: seeds torch (the weights, the actions), the minibatch order and the envs (env i gets ``seed + i``).
        max_env_steps: env steps in all, counting every env (autoreset steps included); None: no limit.
        max_seconds: stop after the update that passes this wall time; None: no limit.
        agent: continue training this agent (e.g. on a harder level) instead of a new one.
        callback: called as ``callback(history, agent)`` after every update (a live plot, an
            evaluation, a checkpoint of the best agent so far).
        progress: show a progress bar of the budget that binds, with the mean return and success rate
            of the last finished episodes.
        functions: the rollout, the advantage estimator, the two losses and the update (a learner's own, say).

    Returns:
        The agent (use ``agent.policy`` to act) and the :class:`History` of the updates.
    """
    config = config or PPOConfig()
    if config.min_std is not None and not config.min_std > 0:
        raise ValueError(f"PPOConfig.min_std must be a positive std (or None for no floor), got {config.min_std}")
    envs = env if isinstance(env, gym.vector.VectorEnv) else make_vector_env(env, config.num_envs)
    owns_envs = envs is not env
    mode = envs.metadata.get("autoreset_mode", gym.vector.AutoresetMode.NEXT_STEP)
    if (gym.vector.AutoresetMode(mode) if isinstance(mode, str) else mode) != gym.vector.AutoresetMode.SAME_STEP:
        raise ValueError(f"train needs a vector env with same-step autoreset, got {mode}: make it with "
                         "autoreset_mode=gym.vector.AutoresetMode.SAME_STEP (ppo.make_vector_env does)")
    space = envs.single_action_space
    if not isinstance(space, gym.spaces.Box):
        raise ValueError(f"this PPO is for continuous (Box) actions, got {space}")
    num_envs, num_steps = envs.num_envs, config.num_steps
    obs_size = int(np.prod(envs.single_observation_space.shape))

    torch.manual_seed(seed)
    generator = np.random.default_rng(seed)
    if agent is None:
        agent = Agent(obs_size, space.low, space.high, config.hidden_sizes, config.normalize_observations,
                      config.observation_clip, config.init_log_std)
    elif int(agent.obs_rms.mean.shape[0]) != obs_size:
        raise ValueError(f"the agent takes {int(agent.obs_rms.mean.shape[0])} observation entries and the envs give "
                         f"{obs_size}: train it on envs like those it was made for (or widen it with "
                         "ppo.with_new_inputs)")
    optimizer = torch.optim.Adam(agent.parameters(), lr=config.learning_rate, eps=1e-5)
    reward_scaler = RewardScaler(num_envs, config.gamma, config.reward_clip) if config.normalize_rewards else None
    training_envs = _TrainingEnvs(envs, reward_scaler)
    history = History()

    observation, _ = envs.reset(seed=seed)
    next_inputs = agent.normalize(observation.reshape(num_envs, -1), update=True)
    # for the progress bar, the last finished episodes: a rollout is often shorter than an episode
    recent_returns, recent_successes = deque(maxlen=RECENT_EPISODES), deque(maxlen=RECENT_EPISODES)
    steps, budget = 0, TrainingBudget(max_env_steps, max_seconds)
    bar = BudgetBar(budget, description, enabled=progress)
    try:
        while not budget.exhausted(steps):
            if config.anneal_lr:  # linear decay over whichever budget runs out first
                optimizer.param_groups[0]["lr"] = config.learning_rate * max(1.0 - budget.spent(steps), 0.0)

            # -- collect a rollout: T steps of N envs (torch's seeded default generator draws the actions) --
            rollout = functions.collect_rollout(training_envs, agent, next_inputs, num_steps, config.gamma,
                                                torch.default_generator)
            next_inputs = rollout.next_inputs
            ended = training_envs.take_ended()
            steps += num_steps * num_envs

            # -- advantages, then the update on the rollout --
            with torch.no_grad():
                last_value = agent.value(next_inputs).numpy()
            values = rollout.values.numpy()
            # a truncated step's bootstrap is in its reward already: every episode end reaches GAE as terminated
            advantages = functions.advantages(rollout.rewards, values, rollout.terminated,
                                              np.zeros_like(rollout.terminated), last_value, config.gamma,
                                              config.gae_lambda)
            returns = advantages + values
            batch = Batch(rollout.inputs.reshape(-1, obs_size), rollout.actions.reshape(-1, space.shape[0]),
                          rollout.log_probs.reshape(-1), rollout.values.reshape(-1),
                          torch.as_tensor(advantages.reshape(-1), dtype=torch.float32),
                          torch.as_tensor(returns.reshape(-1), dtype=torch.float32))
            stats = functions.update(agent, optimizer, batch, config, generator, policy_loss=functions.policy_loss,
                                     value_loss=functions.value_loss)
            if config.min_std is not None:  # the floor: sigma = exp(log_std) >= min_std in every action entry
                with torch.no_grad():
                    agent.actor_log_std.clamp_(min=float(np.log(config.min_std)))
            target_var = batch.returns.var().item()
            explained = float("nan") if target_var == 0 else 1 - (batch.returns - batch.values).var().item() / target_var

            history.add(env_steps=steps, wall_time_s=budget.elapsed, mean_return=_mean_or_nan(ended["returns"]),
                        success_rate=_mean_or_nan(ended["successes"]),
                        collision_rate=_mean_or_nan(ended["collisions"]),
                        mean_length=_mean_or_nan(ended["lengths"]), episodes=len(ended["returns"]),
                        learning_rate=optimizer.param_groups[0]["lr"], explained_variance=explained, **stats)
            recent_returns.extend(ended["returns"])
            recent_successes.extend(ended["successes"])
            postfix = {"ret": f"{np.mean(recent_returns):.2f}" if recent_returns else "-"}
            if recent_successes:
                postfix["success"] = f"{100 * np.mean(recent_successes):.0f}%"
            bar.update(steps, **postfix)
            if callback is not None:
                callback(history, agent)
    finally:
        bar.close()
        if owns_envs:
            envs.close()
    return agent, history


# ---- checkpoints -------------------------------------------------------------------------
def save_agent(agent: Agent, path: str | os.PathLike) -> Path:
    """Write the agent's weights and observation statistics (a ``state_dict``, no pickle) atomically; returns the path."""
    return save_checkpoint(agent, path)


def load_agent(path: str | os.PathLike) -> Agent:
    """Rebuild an :class:`Agent` from a file of :func:`save_agent`: the sizes are read off the weights."""
    state = load_checkpoint(path)
    layers = sorted((int(m.group(1)), state[key]) for key in state
                    if (m := re.fullmatch(r"actor_mean\.(\d+)\.weight", key)))
    hidden_sizes = tuple(int(weight.shape[0]) for _, weight in layers[:-1])
    agent = Agent(int(state["obs_rms.mean"].shape[0]), state["action_low"].numpy(), state["action_high"].numpy(),
                  hidden_sizes)
    load_checkpoint(path, into=agent)
    return agent

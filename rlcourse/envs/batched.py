"""What the course's batched vector envs share: N copies of a MuJoCo env in one ``mujoco.batch.Batch``.

:class:`BatchedVectorEnv` holds a single env as the template (model, spaces, reward settings),
the batch, one random generator per sub-env seeded as the single env would be, and the
bookkeeping of same-step autoreset. Each subclass adds its own reset and step.
"""

from __future__ import annotations

import copy
from typing import Any

import gymnasium as gym
import mujoco
import mujoco.batch
import numpy as np
from gymnasium.vector.utils import batch_space

from rlcourse.envs.validation import checked_reset_options


class BatchedVectorEnv(gym.vector.VectorEnv):
    """The common part of a vector env whose sub-envs are copies of ``env_class(**env_kwargs)``.

    Args:
        env_class: the single env's class; one instance, ``self.env``, is the template.
        num_envs: how many sub-envs.
        nthread: MuJoCo threads for the physics (0: one per CPU core).
        env_kwargs: the single env's keyword arguments, except rendering ones.

    The batch is persistent (one MjData per sub-env, kept between steps; see ``mujoco.batch.Batch``).
    ``copy.deepcopy`` gives a second batch in the same state (the same physics state, per-env model
    fields, episodes, step counts and random generators), which continues exactly as this one would.
    """

    metadata = {"autoreset_mode": gym.vector.AutoresetMode.SAME_STEP, "render_modes": []}

    _VIEWS: tuple[str, ...] = ()
    """the attributes that are live views of the batch (made by ``_bind_fields``): a copy makes its own"""
    _EXPANDED: tuple[str, ...] = ()
    """the model fields given per-env values (``batch.expand``), which a copy takes over"""

    def __init__(self, env_class: type, num_envs: int, nthread: int, env_kwargs: dict[str, Any]):
        for name, value, least in (("num_envs", num_envs, 1), ("nthread", nthread, 0)):
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < least:
                raise ValueError(f"{name} must be a whole number of at least {least} (an int), got {value!r}")
        if env_kwargs.get("render_mode") is not None:
            raise ValueError(f"{type(self).__name__} does not render: make a single {env_class.__name__} with "
                             "render_mode='rgb_array' for videos")
        self.env = env_class(**env_kwargs)
        self.num_envs = int(num_envs)
        self.single_observation_space = self.env.observation_space
        self.single_action_space = self.env.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.batch = mujoco.batch.Batch(self.env.model, self.num_envs, nthread=nthread, persistent=True)
        self._rngs: list[np.random.Generator] = []

    def _bind_fields(self) -> None:
        """Make the attributes named in ``_VIEWS``: live views of the batch's fields that the env reads and writes."""
        raise NotImplementedError

    def __deepcopy__(self, memo: dict) -> BatchedVectorEnv:
        twin = type(self).__new__(type(self))
        memo[id(self)] = twin
        for name, value in self.__dict__.items():
            if name != "batch" and name not in self._VIEWS:
                twin.__dict__[name] = copy.deepcopy(value, memo)
        twin.batch = mujoco.batch.Batch(twin.env.model, self.num_envs, nthread=self.batch.nthread, persistent=True)
        twin._bind_fields()
        for name in self._EXPANDED:
            twin.batch.expand(name)[:] = self.batch.expanded(name)
        twin.batch.state[:] = self.batch.state  # qpos, qvel, ctrl, mocap, warm start, time...
        twin.batch.forward()  # the outputs (positions, sensors) follow from the state
        return twin

    def _seed_generators(self, seed: int | list[int] | None) -> None:
        """One generator per sub-env: seed + i for sub-env i (as ``env.reset(seed=seed + i)``), or one seed each.

        With ``seed=None`` the generators are kept (made fresh the first time).
        """
        if seed is None:
            if not self._rngs:
                self._rngs = [gym.utils.seeding.np_random(None)[0] for _ in range(self.num_envs)]
            return
        if isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            if len(seed) != self.num_envs:
                raise ValueError(f"give one seed per env ({self.num_envs}), got {len(seed)}")
            seeds = list(seed)
        self._rngs = [gym.utils.seeding.np_random(s)[0] for s in seeds]

    def _check_reset_options(self, options: dict[str, Any] | None) -> None:
        checked_reset_options(options, type(self).__name__)

    def _add_final(self, obs: np.ndarray, info: dict[str, np.ndarray], ended: np.ndarray) -> None:
        """Put the ended episodes' last observations and infos into ``info`` (Gymnasium's same-step keys).

        ``info["final_obs"]`` (an object array, masked by ``info["_final_obs"]``) and
        ``info["final_info"]`` (each entry zero where no episode ended, with ``_``-prefixed masks).
        Call it before the ended sub-envs are reset, with ``ended`` the (num_envs,) bool mask.
        """
        final_obs = np.empty(self.num_envs, dtype=object)
        for i in np.flatnonzero(ended):
            final_obs[i] = obs[i].copy()
        info["final_obs"], info["_final_obs"] = final_obs, ended.copy()
        final_info = {key: np.where(ended, value, np.zeros_like(value)) for key, value in info.items()
                      if not key.startswith(("final", "_"))}
        final_info.update({f"_{key}": ended.copy() for key in list(final_info)})
        info["final_info"], info["_final_info"] = final_info, ended.copy()

    def _autoreset(self, obs: np.ndarray, info: dict[str, np.ndarray], ended: np.ndarray) -> np.ndarray:
        """Same-step autoreset, the end of every step: the sub-envs whose episode ``ended`` start a new one.

        As Gymnasium's ``SyncVectorEnv`` with ``AutoresetMode.SAME_STEP``: the ended episodes' last
        observations and infos go into ``info["final_obs"]`` and ``info["final_info"]``
        (:meth:`_add_final`); those sub-envs are reset (``self._reset_envs(ids)``); their rows of
        ``obs`` (num_envs, D) become the new episodes' first observations (``self._observations(ids)``),
        in place; and their entries of the top-level ``info`` become the new episodes' reset info
        (``self._reset_info``), a key that reset does not report being zero there with its mask
        ``info["_key"]`` False, and absent when no sub-env has a value for it. Every top-level key
        has such a mask. Returns the ids reset (maybe none).
        """
        keys = list(info)
        for key in keys:
            info[f"_{key}"] = np.ones(self.num_envs, dtype=bool)
        ids = np.flatnonzero(ended)
        if ids.size:
            self._add_final(obs, info, ended)
            self._reset_envs(ids)
            obs[ids] = self._observations(ids)
            reset_info = self._reset_info(ids, obs[ids])
            for key in keys:
                value = np.array(info[key])  # a copy: the step's arrays may be the env's own
                if key in reset_info:
                    value[ids] = reset_info[key]
                else:
                    value[ids] = np.zeros((), dtype=value.dtype)
                    info[f"_{key}"][ids] = False
                info[key] = value
                if not info[f"_{key}"].any():  # no sub-env has a value for it: absent, as in Gymnasium
                    del info[key], info[f"_{key}"]
        return ids

    def _reset_info(self, ids: np.ndarray, observations: np.ndarray) -> dict[str, np.ndarray]:
        """The info ``reset`` reports for sub-envs ``ids``, each (len(ids),), given their first
        ``observations`` (len(ids), D); the single env's reset info, one row per sub-env."""
        raise NotImplementedError

    def close(self, **kwargs):
        self.env.close()

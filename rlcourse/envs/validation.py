"""Checks that the course's envs run on the actions and reset options they are given, with errors that say what to fix."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from gymnasium import spaces


def checked_action(action, space: spaces.Box, meaning: str) -> np.ndarray:
    """``action`` as a float64 array of ``space``'s shape, or a ValueError that says what is wrong.

    Args:
        action: what the caller passed to ``step`` (a list, a numpy or torch array...).
        space: the env's action space (a single env's or a vector env's batched one).
        meaning: what the entries are, for the message ("(v, w)", "one command per motor").

    Raises:
        ValueError: the shape differs from ``space.shape`` or an entry is NaN or infinite.
    """
    array = np.asarray(action, dtype=np.float64)
    if array.shape != space.shape:
        raise ValueError(f"action must have shape {space.shape} ({meaning}), got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"action must be finite (no NaN or inf), got {array}")
    return array


def checked_reset_options(options, env_name: str, accepted: Mapping[str, type] | None = None) -> dict:
    """``options`` as a dict (empty for None), or an error that names the option that is wrong.

    Args:
        options: what the caller passed as ``reset(options=...)``.
        env_name: the env's class name, for the message.
        accepted: option name -> the type its value must have (None is always allowed: the default).

    Raises:
        TypeError: ``options`` is not a dict, or an option's value has the wrong type.
        ValueError: an option the env does not know (a typo would otherwise be silently ignored).
    """
    accepted = accepted or {}
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise TypeError(f"{env_name}.reset: options must be a dict, got {type(options).__name__} {options!r}")
    unknown = sorted(map(str, set(options) - set(accepted)))
    if unknown:
        known = ", ".join(repr(name) for name in accepted) or "none"
        raise ValueError(f"{env_name}.reset: unknown option(s) {', '.join(map(repr, unknown))}; the options it takes: {known}")
    for name, kind in accepted.items():
        value = options.get(name)
        if value is not None and not isinstance(value, kind):
            raise TypeError(f"{env_name}.reset: option {name!r} must be a {kind.__name__}, got {type(value).__name__} {value!r}")
    return dict(options)

"""Checks that the course's envs run on the actions they are given, with errors that say what to fix."""

from __future__ import annotations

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

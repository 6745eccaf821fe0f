"""Saving and loading weights: atomic writes, no pickle, clear errors.

A checkpoint is a ``state_dict`` (name -> tensor) saved with ``torch.save`` and loaded with
``torch.load(..., weights_only=True)``, so loading a file can never run code. Writes go to a
temporary file in the same folder and are renamed into place, so a crash mid-write never
leaves a half-written checkpoint where a good one was.
"""

from __future__ import annotations

import io
import os
import tempfile
from pathlib import Path


class CheckpointError(RuntimeError):
    """A checkpoint is missing, unreadable, or does not fit the model."""


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temp file in the same folder, fsync, rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes files private; these are ordinary files
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def save_checkpoint(module_or_state, path: str | Path) -> Path:
    """Save a ``torch.nn.Module``'s weights (or a dict of tensors) to ``path`` atomically."""
    import torch

    state = module_or_state.state_dict() if hasattr(module_or_state, "state_dict") else module_or_state
    buffer = io.BytesIO()
    torch.save(state, buffer)
    return atomic_write_bytes(path, buffer.getvalue())


def load_checkpoint(path: str | Path, into=None):
    """Load weights saved by :func:`save_checkpoint`, without pickle.

    Args:
        path: the checkpoint file.
        into: optionally a ``torch.nn.Module`` to load the weights into (shapes must match).

    Returns:
        The state dict (name -> tensor); the module ``into`` is updated in place too.
    """
    import torch

    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"No checkpoint at {path}: train first (or check the path).")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:
        raise CheckpointError(
            f"{path} is not a readable weights-only checkpoint ({type(error).__name__}: {str(error)[:200]}). "
            "It may be corrupted or truncated: delete it and train again."
        ) from None
    if into is not None:
        expected = into.state_dict()
        missing = sorted(set(expected) - set(state))
        unexpected = sorted(set(state) - set(expected))
        wrong = [f"{k}: file {tuple(state[k].shape)} vs model {tuple(expected[k].shape)}"
                 for k in expected if k in state and tuple(state[k].shape) != tuple(expected[k].shape)]
        if missing or unexpected or wrong:
            raise CheckpointError(
                f"{path} was saved from a different network: "
                + "; ".join(filter(None, [missing and f"missing {missing}", unexpected and f"unexpected {unexpected}",
                                          wrong and f"shape mismatch {wrong}"]))
                + ". Build the network with the same sizes it was trained with."
            )
        into.load_state_dict(state)
    return state

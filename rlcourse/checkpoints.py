"""Saving and loading weights: atomic writes, no pickle, clear errors; the training scripts' rule for their output.

A checkpoint is a ``state_dict`` (name -> tensor) saved with ``torch.save`` and loaded with
``torch.load(..., weights_only=True)``, so loading a file can never run code. Writes go to a
temporary file in the same folder and are renamed into place, so a crash mid-write never
leaves a half-written checkpoint where a good one was.

The training scripts (``scripts/train_*.py``) share one rule for where they write: an output that
holds an earlier run's files is refused unless ``--overwrite`` is given (:func:`refuse_earlier_run`),
and a run holds a lock on its output while it runs, so a second run given the same output at the
same time refuses at once (:func:`run_lock`).
"""

from __future__ import annotations

import contextlib
import glob
import io
import os
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path


class CheckpointError(RuntimeError):
    """A checkpoint is missing, unreadable, or does not fit the model."""


class OutputInUseError(RuntimeError):
    """A training script's output holds an earlier run's files, or another run is writing to it now."""


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to; on success it is renamed onto ``path``.

    Example: ``with atomic_path("clip.mp4") as tmp: write_video(tmp, frames)``. If the block
    raises, ``path`` keeps what it held and the temporary file is removed. The temporary name
    keeps ``path``'s suffix (tools such as ffmpeg pick the format from it) and the writer's
    process id, so leftovers of a writer that was killed (which no ``finally`` can remove) are
    recognised and deleted at the next write to the same name.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    _remove_leftover_temp_files(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.tmp-{os.getpid()}-", suffix=path.suffix)
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes files private; these are ordinary files
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temp file in the same folder, fsync, rename)."""
    path = Path(path)
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise TypeError(f"atomic_write_bytes writes bytes, got {type(data).__name__}")
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return path


def _remove_leftover_temp_files(path: Path) -> None:
    """Delete ``.<name>.tmp-<pid>-*`` files beside ``path`` whose writing process no longer runs."""
    for leftover in path.parent.glob(f".{glob.escape(path.name)}.tmp-*"):
        pid = leftover.name[len(path.name) + 6:].split("-", 1)[0]
        if pid.isdigit() and int(pid) != os.getpid() and not _process_runs(int(pid), leftover):
            leftover.unlink(missing_ok=True)


def _process_runs(pid: int, leftover: Path) -> bool:
    if os.name == "nt":  # os.kill would end the process there: call a day-old file a leftover
        return time.time() - leftover.stat().st_mtime < 24 * 3600
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True  # it runs (as another user), or we cannot tell: keep its file
    return True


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
    if not isinstance(state, dict) or not all(isinstance(k, str) and isinstance(v, torch.Tensor)
                                              for k, v in state.items()):
        kind = type(state).__name__ if not isinstance(state, dict) else "dict with entries that are not named tensors"
        raise CheckpointError(
            f"{path} holds a {kind}, not a checkpoint (a dict of named tensors, as save_checkpoint writes): "
            "check the path, or save weights with rlcourse.save_checkpoint(module, path)."
        )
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


class PeriodicCheckpoint:
    """A trainer's ``callback(history, model)`` that saves the model every ``every_seconds`` of training.

    The trainers call their callback after each row of their history (``history.wall_time_s``
    holds the training's seconds), so a long run can be stopped at any time and resumed from a
    file at most ``every_seconds`` old. Each save is atomic: a run killed mid-write keeps the
    previous checkpoint.

    Args:
        path: the checkpoint file.
        every_seconds: seconds of training between saves (> 0).
        save: ``save(model, path)``, e.g. ``dqn.save_q_network`` (default :func:`save_checkpoint`).
    """

    def __init__(self, path: str | Path, every_seconds: float, save=None) -> None:
        if not every_seconds > 0:
            raise ValueError(f"every_seconds must be a number of seconds > 0, got {every_seconds!r}")
        self.path, self.every_seconds = Path(path), float(every_seconds)
        self.save = save if save is not None else save_checkpoint
        self.next_save_s = self.every_seconds
        self.saves = 0  # how many times it saved

    def __call__(self, history, model) -> None:
        if history.wall_time_s and history.wall_time_s[-1] >= self.next_save_s:
            self.save_now(model)
            while self.next_save_s <= history.wall_time_s[-1]:
                self.next_save_s += self.every_seconds

    def save_now(self, model) -> Path:
        """Save ``model`` to the path now (e.g. at the end of a run); returns the path."""
        self.save(model, self.path)
        self.saves += 1
        return self.path


def refuse_earlier_run(where: str, files, *, instead: str, resume: str | None = None) -> None:
    """Raise :class:`OutputInUseError` when any of ``files`` exists: an earlier run's, which a new run would replace.

    A script calls it before training unless ``--overwrite`` was given, so an hour of training is never
    lost to a command typed twice.

    Args:
        where: the option that named the output, as typed, e.g. ``"--out runs/pong/run0"``.
        files: the paths the run would write.
        instead: how to name another output, e.g. ``"another --out"``.
        resume: the options that continue the earlier run, where the script can (``"--resume X.pt --out X"``).
    """
    found = [str(path) for path in files if Path(path).exists()]
    if not found:
        return
    ways = ([f"Continue that run with {resume}", f"choose {instead}"] if resume else [f"Choose {instead}"])
    raise OutputInUseError(f"{where}: {' and '.join(found)} already {'exists' if len(found) == 1 else 'exist'} "
                           f"(an earlier run). {', '.join(ways)}, or add --overwrite to replace it.")


@contextlib.contextmanager
def run_lock(path: str | Path, where: str) -> Iterator[Path]:
    """Hold the lock file ``path`` (an exclusive create, holding this process's id) while a run writes its output.

    A second run given the same output while this one runs refuses at once with
    :class:`OutputInUseError`; the lock goes when the block ends. A lock left by a run that was killed
    (its process no longer runs) is taken over.

    Args:
        path: the lock file, beside what the run writes (e.g. ``OUT.lock``).
        where: the option that named the output, as typed, for the error (``"--out runs/pong/run0"``).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    for _ in range(3):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            holder = _lock_holder(path)
            if holder is None or _process_runs(holder, path):
                raise OutputInUseError(
                    f"{where}: another run is writing there now ({path} holds "
                    f"{f'process {holder}' if holder is not None else 'a lock being taken'}). Wait for it to "
                    f"finish, or choose another output; if no such run is going on, delete {path}.") from None
            if _lock_holder(path) == holder:  # left by a run that was killed: take it over
                path.unlink(missing_ok=True)
            continue
        with os.fdopen(fd, "w") as f:
            f.write(f"{os.getpid()}\n")
        if _lock_holder(path) != os.getpid():  # another run took over the same stale lock first
            continue
        break
    else:
        raise OutputInUseError(f"{where}: another run took the lock {path} at the same time: wait for it to finish, "
                               "or choose another output.")
    try:
        yield path
    finally:
        if _lock_holder(path) == os.getpid():
            path.unlink(missing_ok=True)


def _lock_holder(path: Path) -> int | None:
    """The process id in a lock file, or None while it is being written (or gone)."""
    try:
        text = path.read_text().strip()
    except (OSError, UnicodeDecodeError):
        return None
    return int(text) if text.isdigit() else None

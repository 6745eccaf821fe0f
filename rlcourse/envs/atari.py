"""Atari games of the Arcade Learning Environment (ale-py, which ships its ROMs), made quietly.

``make_ale("ALE/Pong-v5")`` is ``gymnasium.make`` after ``gymnasium.register_envs(ale_py)``, with
one difference: the ALE's C++ core prints a start-up banner ("A.L.E: Arcade Learning Environment
... [Powered by Stella]") on the process's standard error, which JupyterLab shows in a red box
as if it were an error. It is kept out; anything else the core prints there still comes through.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from collections.abc import Iterator

import gymnasium as gym

BANNER_LINES = ("A.L.E: Arcade Learning Environment", "[Powered by Stella]")


def make_ale(env_id: str = "ALE/Pong-v5", **kwargs) -> gym.Env:
    """``gymnasium.make(env_id, **kwargs)`` for an ALE game, without the ALE's start-up banner."""
    import ale_py

    gym.register_envs(ale_py)
    with _without_banner():
        return gym.make(env_id, **kwargs)


@contextlib.contextmanager
def _without_banner() -> Iterator[None]:
    """Capture what C++ code writes to file descriptor 2 meanwhile; pass on all but the banner's lines."""
    try:
        saved = os.dup(2)
    except OSError:  # no standard error to redirect (a windowed process)
        yield
        return
    with tempfile.TemporaryFile() as captured:
        sys.stderr.flush()
        os.dup2(captured.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            captured.seek(0)
            rest = [line for line in captured.read().decode(errors="replace").splitlines(keepends=True)
                    if not line.startswith(BANNER_LINES)]
            if rest:
                sys.stderr.write("".join(rest))

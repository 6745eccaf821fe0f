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


def make_pong_vector_env(num_envs: int, *, num_threads: int = 0):
    """Real Atari Pong with ``ALE/Pong-v5``'s settings, ``num_envs`` games stepped by ale-py's C++ threads.

    The settings are v5's: 4 frames per action, sticky actions (0.25: the previous action is
    repeated instead with this probability, each frame), the 6 minimal actions (as PixelPong's),
    episodes of at most 108,000 frames; no no-op starts, no FIRE at reset, rewards as they are.
    The observations are the full RGB screens, one per game (``(num_envs, 1, 210, 160, 3)``
    uint8), so that Pong's classic preprocessing applies unchanged. Episodes reset within the step
    that ends them (Gymnasium's same-step autoreset): the observation returned for a game that
    just ended is the next game's first screen.

    Args:
        num_envs: games played side by side.
        num_threads: C++ threads stepping them (0: one per CPU core).

    Returns:
        an ``ale_py.vector_env.AtariVectorEnv``; act with ``step(actions (num_envs,) int64)``, ALE's
        action numbers (2 = RIGHT moves the paddle up, 3 = LEFT down).
    """
    import ale_py.vector_env

    with _without_banner():
        return ale_py.vector_env.AtariVectorEnv(
            "pong", int(num_envs), num_threads=int(num_threads), frameskip=4, repeat_action_probability=0.25,
            max_num_frames_per_episode=108_000, img_height=210, img_width=160, grayscale=False, stack_num=1,
            maxpool=False, noop_max=0, use_fire_reset=False, reward_clipping=False, episodic_life=False,
            autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,
        )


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

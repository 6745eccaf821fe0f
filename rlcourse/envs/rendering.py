"""Frames from a course env's MuJoCo simulation, for ``render_mode="rgb_array"``."""

from __future__ import annotations

import gymnasium as gym
import numpy as np


class MujocoFrameRendering:
    """``render()`` and ``close()`` for a Gymnasium env that has ``model``, ``data``, ``render_mode``,
    ``height``, ``width`` and ``camera`` attributes, ``_video = None`` set in its ``__init__``, and
    ``_started``, False until its first ``reset()`` (a frame before it shows no episode: an error).
    An env may also set ``_scene_option`` (a ``mujoco.MjvOption``: which elements are drawn, such as
    rangefinder rays); without it MuJoCo's defaults apply.

    The renderer (shadows off, through :class:`rlcourse.video.MujocoFrames`) is made on the
    first ``render()``, so an env that never renders never needs OpenGL.
    """

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode: make the env with render_mode='rgb_array'.")
            return None
        if not self._started:
            raise RuntimeError("call reset() before render()")
        if self._video is None:
            from rlcourse.video import MujocoFrames  # loads mediapy and makes the GL context on first use

            self._video = MujocoFrames(self.model, self.height, self.width, camera=self.camera)
        frame = self._video.capture(self.data, scene_option=getattr(self, "_scene_option", None))
        self._video.frames.clear()  # the env hands out one frame at a time and keeps none
        return frame

    def close(self) -> None:
        if self._video is not None:
            self._video.close()
            self._video = None

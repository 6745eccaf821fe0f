"""Frames from rollouts, and showing them inline as videos.

Two sources of frames:

* any Gymnasium env made with ``render_mode="rgb_array"``: :func:`rollout_frames`;
* a MuJoCo model and data stepped by hand: :class:`MujocoFrames`.

Rendering on a CPU is slow with shadows, so both turn shadows and multisampling off
(about 1 ms instead of 35 ms per 240x320 frame of a small scene).
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import imageio_ffmpeg
import mediapy
import numpy as np

from rlcourse.checkpoints import atomic_path
from rlcourse.gl_backend import rendering_help

# mediapy needs an ffmpeg binary; imageio-ffmpeg ships one, so no system ffmpeg is needed.
mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())

Frames = list[np.ndarray]  # each (height, width, 3) uint8


def make_fast_to_render(model) -> None:
    """Turn shadows and offscreen multisampling off on a ``mujoco.MjModel``, in place."""
    model.light_castshadow[:] = 0
    model.vis.quality.offsamples = 0


class MujocoFrames:
    """Render frames of a MuJoCo simulation you step yourself.

    Example::

        with MujocoFrames(model, height=240, width=320) as video:
            for _ in range(200):
                mujoco.mj_step(model, data)
                video.capture(data)
        rlcourse.show_video(video.frames, fps=video.fps_for(model, steps_per_frame=1))

    Args:
        model: the ``mujoco.MjModel``; a copy with shadows off is rendered, yours is untouched.
        height, width: frame size in pixels (must fit the model's offscreen buffer,
            ``<visual><global offwidth offheight/></visual>``, 640x480 by default).
        camera: a camera name or id, or -1 for the free camera.
    """

    def __init__(self, model, height: int = 240, width: int = 320, camera: int | str = -1):
        import mujoco

        self._model = copy.copy(model)
        make_fast_to_render(self._model)
        try:
            self._renderer = mujoco.Renderer(self._model, height, width)
        except (mujoco.FatalError, RuntimeError, ImportError, OSError, AttributeError) as error:
            # what the GL layer raises when no context can be made (no display, no EGL, ...)
            raise rendering_help(error) from error
        self.camera = camera
        self.frames: Frames = []

    def capture(self, data, scene_option=None) -> np.ndarray:
        """Render ``data`` (a ``mujoco.MjData`` of the same model), keep and return the frame (H, W, 3)."""
        self._renderer.update_scene(data, camera=self.camera, scene_option=scene_option)
        frame = self._renderer.render().copy()
        self.frames.append(frame)
        return frame

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> MujocoFrames:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def rollout_frames(env, policy: Callable[[np.ndarray], np.ndarray] | None = None, *,
                   max_steps: int = 200, seed: int | None = None,
                   frame_every: int = 1) -> Frames:
    """Run one episode of a Gymnasium env and return its frames.

    Args:
        env: a Gymnasium env made with ``render_mode="rgb_array"``.
        policy: maps an observation to an action; None samples random actions. Its
            ``reset()`` method, if it has one, is called after ``env.reset``.
        max_steps: stop after this many steps even if the episode goes on.
        seed: passed to ``env.reset``; the random policy uses the action space seeded with it.
        frame_every: keep one frame every this many steps (smaller clips for long episodes).

    Returns:
        The frames, each (H, W, 3) uint8: the start state, then one every ``frame_every`` steps.
    """
    if env.render_mode != "rgb_array":
        raise ValueError(
            f"rollout_frames needs an env made with render_mode='rgb_array', got render_mode={env.render_mode!r}: "
            "use gymnasium.make(env_id, render_mode='rgb_array')."
        )
    model = getattr(env.unwrapped, "model", None)
    if model is not None and hasattr(model, "light_castshadow"):
        make_fast_to_render(model)
    obs, _ = env.reset(seed=seed)
    if hasattr(policy, "reset"):
        policy.reset()
    if policy is None and seed is not None:
        env.action_space.seed(seed)
    frames = [_render(env)]
    for step in range(1, max_steps + 1):
        action = env.action_space.sample() if policy is None else policy(obs)
        obs, _, terminated, truncated, _ = env.step(action)
        if step % frame_every == 0 or terminated or truncated:
            frames.append(_render(env))
        if terminated or truncated:
            break
    return frames


def _render(env) -> np.ndarray:
    try:
        return env.render()
    except Exception as error:
        if "GL" in type(error).__name__ or "GL" in str(error) or "FatalError" in type(error).__name__:
            raise rendering_help(error) from error
        raise


# Small frames (Pong's 210x160 screens, an 80x80 input) are shown enlarged by a whole factor, each pixel a
# block of pixels (nearest neighbour: sharp, as the game drew it), to about this many pixels on their longer side.
DISPLAY_SIDE_PX = 480


def display_scale(shape: Sequence[int], side_px: int = DISPLAY_SIDE_PX) -> int:
    """The whole factor that frames of ``shape`` (height, width, ...) are enlarged by for display: the largest
    that keeps both sides within ``side_px`` (1 for frames that big already). 210x160 -> 2, 80x80 -> 6."""
    height, width = int(shape[0]), int(shape[1])
    return max(1, min(side_px // max(height, 1), side_px // max(width, 1)))


def enlarge(frames, factor: int):
    """Each frame (H, W, 3), or one frame, ``factor`` times larger, nearest neighbour: (H * f, W * f, 3)."""
    if factor == 1:
        return frames
    if isinstance(frames, np.ndarray) and frames.ndim == 3:
        return np.repeat(np.repeat(frames, factor, axis=0), factor, axis=1)
    return [np.repeat(np.repeat(np.asarray(frame), factor, axis=0), factor, axis=1) for frame in frames]


def show_video(frames: Sequence[np.ndarray], *, fps: float = 30, title: str | None = None,
               width: int | None = None) -> None:
    """Show frames inline in a notebook as an h264 video (about 100 KB for a 10 s small clip).

    Small frames (a game's screen) are enlarged for display, nearest neighbour (:func:`display_scale`),
    unless ``width`` (pixels) is given; a saved video (:func:`save_video`) keeps their own size.
    """
    _check_frames(frames, title or "video")
    factor = 1 if width else display_scale(np.shape(frames[0]))
    mediapy.show_video(enlarge(frames, factor), fps=fps, title=title, width=width, codec="h264")


def show_image(frame: np.ndarray, *, title: str | None = None, width: int | None = None) -> None:
    """Show one frame (H, W, 3) uint8 inline, small frames enlarged as in :func:`show_video`."""
    _check_frames([frame], title or "image")
    factor = 1 if width else display_scale(np.shape(frame))
    mediapy.show_image(enlarge(np.asarray(frame), factor), title=title, width=width)


# About the width of JupyterLab's output area at its default size: rows of videos wrap to fit it.
ROW_WIDTH_PX = 900


def show_videos(clips: Mapping[str, Sequence[np.ndarray]], *, fps: float = 30,
                width: int | None = None) -> None:
    """Show several clips side by side, titled by the keys (e.g. before / after); small frames enlarged.

    As many clips go in a row as fit :data:`ROW_WIDTH_PX` (at least one); the rest wrap to the
    next row, so no clip needs horizontal scrolling.
    """
    for name, frames in clips.items():
        _check_frames(frames, name)
    if not width:  # small frames enlarged as in show_video, all clips by the same factor
        factor = min(display_scale(np.shape(frames[0])) for frames in clips.values())
        clips = {name: enlarge(list(frames), factor) for name, frames in clips.items()}
    widest = max(width or np.shape(frames[0])[1] for frames in clips.values())
    columns = max(1, min(len(clips), ROW_WIDTH_PX // (widest + 8)))  # 8 px: the table's padding
    mediapy.show_videos({name: list(f) for name, f in clips.items()}, fps=fps, width=width,
                        codec="h264", columns=columns)


def save_video(frames: Sequence[np.ndarray], path: str | Path, *, fps: float = 30) -> Path:
    """Write frames to an mp4 file atomically and return its path.

    The frames are checked first, and the video is written to a temporary file beside ``path``
    that replaces it only once complete: a failed save leaves the video that was there before.
    """
    _check_frames(frames, str(path))
    path = Path(path)
    with atomic_path(path) as tmp:
        mediapy.write_video(tmp, frames, fps=fps)
    return path


def _check_frames(frames: Sequence[np.ndarray], name: str) -> None:
    """Every frame (height, width, 3) uint8, all of one size, or a ValueError that says which one is not."""
    if len(frames) == 0:
        raise ValueError(f"{name}: no frames to show (the rollout produced none).")
    first = np.asarray(frames[0])
    if first.ndim != 3 or first.shape[2] != 3 or first.dtype != np.uint8:
        hint = " (RGBA: drop the alpha channel with frame[..., :3])" if first.ndim == 3 and first.shape[2] == 4 else ""
        raise ValueError(
            f"{name}: frames must be (height, width, 3) uint8 images, got shape {first.shape} dtype {first.dtype}"
            f"{hint}."
        )
    for index, frame in enumerate(frames):
        shape, dtype = np.shape(frame), getattr(frame, "dtype", None)
        if shape != first.shape or dtype != first.dtype:
            raise ValueError(f"{name}: frame {index} has shape {shape} dtype {dtype}, frame 0 has {first.shape} "
                             f"{first.dtype}: every frame of a video must have the same size.")

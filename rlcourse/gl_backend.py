"""Choosing MuJoCo's OpenGL backend so that rendering works with no display and no GPU.

MuJoCo reads ``MUJOCO_GL`` once, when ``mujoco`` is first imported, so the choice has to be
made before that: ``import rlcourse`` calls :func:`choose_gl_backend` first thing.

=============================  ==========================================================
situation                      ``MUJOCO_GL``
=============================  ==========================================================
the user set ``MUJOCO_GL``     left as it is: a user's own setting wins
Linux with no display          ``egl`` (Mesa's software renderer works without a GPU),
                               ``osmesa`` when only libOSMesa is installed
a desktop (display, macOS,     not set: MuJoCo's platform default (GLFW, CGL, WGL)
Windows)
=============================  ==========================================================
"""

from __future__ import annotations

import ctypes.util
import os
import sys
import warnings

# The one line that installs what headless rendering needs on Debian or Ubuntu.
APT_GET_LINE = "sudo apt-get install -y libegl1 libopengl0 libgl1-mesa-dri libosmesa6"


class RenderingUnavailableError(RuntimeError):
    """No OpenGL backend could make a MuJoCo rendering context."""


def _has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def choose_gl_backend() -> str | None:
    """Set ``MUJOCO_GL`` for this process unless the user already did; return its value.

    Returns:
        The backend now in ``os.environ["MUJOCO_GL"]``, or None where the platform default
        (a desktop with a display) is the right choice.
    """
    if os.environ.get("MUJOCO_GL"):
        _check_backend_name(os.environ["MUJOCO_GL"])
        return os.environ["MUJOCO_GL"]
    if not sys.platform.startswith("linux") or _has_display():
        return None
    if "mujoco" in sys.modules:
        warnings.warn(
            "mujoco was imported before rlcourse, so rlcourse could not choose a headless "
            "OpenGL backend. Put `import rlcourse` first, or set MUJOCO_GL=egl yourself.",
            stacklevel=3,
        )
        return None
    if ctypes.util.find_library("EGL") is None and ctypes.util.find_library("OSMesa"):
        backend = "osmesa"
    else:
        backend = "egl"
    os.environ["MUJOCO_GL"] = backend
    # PyOpenGL (used by gymnasium's MuJoCo renderer) must agree with MuJoCo.
    os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    return backend


def valid_backends(platform: str = sys.platform) -> tuple[str, ...]:
    """The ``MUJOCO_GL`` values MuJoCo accepts on ``platform`` (besides on/off words such as ``disable``)."""
    if platform.startswith("linux"):
        return ("egl", "osmesa", "glfw", "glx")
    if platform == "darwin":
        return ("cgl", "glfw")
    if platform.startswith("win"):
        return ("wgl", "glfw")
    return ("glfw",)


_SWITCH_WORDS = ("", "enable", "enabled", "on", "true", "1", "disable", "disabled", "off", "false", "0")


def _check_backend_name(value: str) -> None:
    """Raise a clear error, before MuJoCo's own traceback at ``import mujoco``, for an unknown ``MUJOCO_GL``."""
    name = value.strip().lower()
    if name in valid_backends() or name in _SWITCH_WORDS:
        return
    hint = (" (egl renders with no display and no GPU; osmesa is the slower software fallback; glfw needs a "
            "display)" if sys.platform.startswith("linux") else "")
    raise RenderingUnavailableError(
        f"MUJOCO_GL={value!r} is not a rendering backend MuJoCo knows. Valid values here: "
        f"{', '.join(valid_backends())}{hint}. Set one of them, or unset MUJOCO_GL and rlcourse picks one."
    )


def rendering_help(error: BaseException) -> RenderingUnavailableError:
    """Turn a low-level OpenGL failure into an error that says what to do.

    Args:
        error: what MuJoCo, PyOpenGL or gymnasium raised when making a rendering context.
    """
    backend = os.environ.get("MUJOCO_GL", "the platform default")
    first = f"MuJoCo could not render with MUJOCO_GL={backend} ({type(error).__name__}: {error})."
    if backend in ("the platform default", "glfw", "glx") and _has_display() and sys.platform.startswith("linux"):
        # A display variable is set, but no window context could be made there: installing GL
        # libraries would not help; not using the display does.
        display = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
        return RenderingUnavailableError("\n".join([
            first,
            f"DISPLAY={display!r} is set, but no OpenGL window could be opened on it (no X server answering "
            "there, or one without OpenGL).",
            "If this machine has no screen, render headless: unset DISPLAY (rlcourse then picks egl), or set "
            "MUJOCO_GL=egl before importing rlcourse, then restart the kernel.",
        ]))
    advice = [
        first,
        f"On a headless Debian or Ubuntu machine install the GL libraries with:\n    {APT_GET_LINE}",
        "then restart the kernel.",
    ]
    if backend == "egl":
        advice.append("If EGL still fails, try the software fallback: set MUJOCO_GL=osmesa before importing rlcourse.")
    elif backend == "the platform default" and not _has_display():
        advice.append("MUJOCO_GL was not set when mujoco was first imported, and there is no display here: "
                      "put `import rlcourse` before `import mujoco` (it sets MUJOCO_GL=egl), then restart the kernel.")
    elif backend == "glfw" and not _has_display():
        advice.append("There is no display here for glfw: unset MUJOCO_GL (rlcourse then picks egl) or set MUJOCO_GL=egl.")
    return RenderingUnavailableError("\n".join(advice))

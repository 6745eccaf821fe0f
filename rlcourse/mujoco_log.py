"""MuJoCo's warnings as Python warnings, instead of a MUJOCO_LOG.TXT file in the working directory.

By default MuJoCo prints each warning and also appends it to ``MUJOCO_LOG.TXT`` in whatever
folder the program runs from (a learner's notebook folder, say): Gymnasium's HalfCheetah model
alone triggers one (a deprecated compiler attribute). ``import rlcourse`` installs
:func:`warn_in_python` as MuJoCo's warning handler, so the same text arrives as a
:class:`MujocoWarning`, which Python shows once per message and which ``warnings.filterwarnings``
can silence or turn into an error.

Notices about Gymnasium's own model files that a learner can do nothing about (HalfCheetah's
``settotalmass``, an attribute MuJoCo deprecates) are not warnings a lesson should show: they go to
the ``rlcourse.mujoco`` logger at DEBUG level instead (:data:`KNOWN_MODEL_NOTICES`).
"""

from __future__ import annotations

import logging
import warnings

LOGGER = logging.getLogger("rlcourse.mujoco")

KNOWN_MODEL_NOTICES = (
    "compiler attribute 'settotalmass' is deprecated",  # gymnasium's half_cheetah.xml (and others of its kind)
)
"""the beginnings of MuJoCo notices about models the course loads from Gymnasium as they are"""


class MujocoWarning(UserWarning):
    """A warning from MuJoCo's C library (a model compiler notice, a simulation instability, ...)."""


def warn_in_python(message: str) -> None:
    """MuJoCo's warning handler: raise ``message`` as a :class:`MujocoWarning` (a known model notice: log it)."""
    if message.strip().startswith(KNOWN_MODEL_NOTICES):
        LOGGER.debug("MuJoCo: %s", message)
        return
    warnings.warn(f"MuJoCo: {message}", MujocoWarning, stacklevel=2)


def route_mujoco_warnings() -> None:
    """Install :func:`warn_in_python` as MuJoCo's warning handler (for the whole process)."""
    import mujoco

    mujoco.set_mju_user_warning(warn_in_python)

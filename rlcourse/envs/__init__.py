"""The course's environments, registered with Gymnasium as ``rlcourse/Name-v0``.

Importing :mod:`rlcourse` registers them, so ``gymnasium.make("rlcourse/PixelPong-v0")``
works in any lesson.
"""

from gymnasium.envs.registration import register, registry


def _register(env_id: str, entry_point: str, **kwargs) -> None:
    if env_id not in registry:
        register(id=env_id, entry_point=entry_point, **kwargs)


_register("rlcourse/PixelPong-v0", "rlcourse.envs.pixel_pong:PixelPongEnv")
_register("rlcourse/DiffDriveNav-v0", "rlcourse.envs.diff_drive_nav:DiffDriveNavEnv")
_register("rlcourse/QuadrotorHover-v0", "rlcourse.envs.quadrotor_hover:QuadrotorHoverEnv")
_register("rlcourse/ArmReach-v0", "rlcourse.envs.arm_reach:ArmReachEnv")

"""A quadrotor that must hover at a target point: ``rlcourse/QuadrotorHover-v0``.

The model is ``assets/quadrotor_hover.xml`` (its header comment lists what is in it). This
module maps normalised motor commands to thrust (:func:`motor_thrust`), derives the mixer
of the X frame from the model (:func:`allocation_matrix`), computes the reward
(:func:`hover_reward`), wraps it all as a Gymnasium env (:class:`QuadrotorHoverEnv`) and
measures a policy's flights (:func:`evaluate_hover`: returns, crashes, position error).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from rlcourse.envs.rendering import MujocoFrameRendering
from rlcourse.envs.validation import checked_action, checked_reset_options
from rlcourse.evaluation import EvaluationResult, evaluate

MODEL_PATH = Path(__file__).parent / "assets" / "quadrotor_hover.xml"

CONTROL_DT = 0.01  # s, one env step (100 Hz, a flight controller's outer loop)
EPISODE_SECONDS = 10.0  # s, an episode is truncated after this
DEFAULT_TARGET = (0.0, 0.0, 1.0)  # m, the point to hold
# Observation layout (see the class docstring)
POSITION_ERROR = slice(0, 3)
ROTATION = slice(3, 12)
LINEAR_VELOCITY = slice(12, 15)
ANGULAR_VELOCITY = slice(15, 18)


# ---- the drone ----------------------------------------------------------------------------
def motor_thrust(action: np.ndarray, hover_thrust: float) -> np.ndarray:
    """Normalised motor commands (4,) in [-1, 1] -> thrust per rotor (4,) in N.

    ``thrust = hover_thrust * (1 + action)``: -1 is off, 0 is the thrust that holds the
    drone's weight (all four together), +1 is twice that, the motors' maximum.
    """
    return hover_thrust * (1.0 + np.clip(action, -1.0, 1.0))


def yaw_pitch_roll_quaternion(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """MuJoCo's (w, x, y, z) quaternion of R = Rz(yaw) Ry(pitch) Rx(roll) (aerospace z-y-x Euler angles, rad)."""
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    return np.array([cy * cp * cr + sy * sp * sr, cy * cp * sr - sy * sp * cr,
                     cy * sp * cr + sy * cp * sr, sy * cp * cr - cy * sp * sr])


def allocation_matrix(model: mujoco.MjModel) -> np.ndarray:
    """The (4, 4) matrix M with (total thrust, roll, pitch, yaw torque) = M @ thrusts, read off the model.

    A rotor at (x, y) in the body frame pushing up with thrust T adds T to the total thrust,
    the torque r x F = (y T, -x T, 0) to roll and pitch, and its reaction torque k T to yaw
    (``k`` is the last entry of the actuator's gear: negative for a rotor spinning
    counter-clockwise). Invert it to mix desired thrust and torques into rotor thrusts.
    """
    matrix = np.zeros((4, model.nu))
    for i in range(model.nu):
        site = model.actuator_trnid[i, 0]
        x, y = model.site_pos[site][:2]
        matrix[:, i] = (1.0, y, -x, model.actuator_gear[i, 5])
    return matrix


def hover_reward(position_error: float, speed: float, spin: float, action: np.ndarray, *,
                 alive_reward: float, distance_weight: float, speed_weight: float, spin_weight: float,
                 energy_weight: float) -> dict[str, float]:
    """The reward terms of one step; the reward is their sum (as rlschool's hovering_control: alive minus costs).

    Args:
        position_error: distance from the drone's centre to the target (m).
        speed: |linear velocity| (m/s).
        spin: |angular velocity| (rad/s).
        action: (4,) the normalised motor commands of the step, clipped to [-1, 1].

    Returns:
        ``{"alive": alive_reward, "distance": -w_d * position_error, "speed": -w_v * speed,
        "spin": -w_w * spin, "energy": -w_e * mean(action ** 2)}``. The energy term is 0 at
        hover thrust and grows with every motor's departure from it.
    """
    return {
        "alive": alive_reward,
        "distance": -distance_weight * position_error,
        "speed": -speed_weight * speed,
        "spin": -spin_weight * spin,
        "energy": -energy_weight * float(np.mean(np.square(action))),
    }


class QuadrotorHoverEnv(MujocoFrameRendering, gym.Env):
    r"""
    ## Description
    A small quadrotor (0.8 kg, an X frame with rotors 0.141 m from the centre, about a
    280 mm racing or camera drone) starts near a target point, a little off in position,
    velocity and attitude, and must fly to the point and hold it for 10 seconds. It is the
    hovering task of Baidu's rlschool (`Quadrotor(task="hovering_control")`) rebuilt in
    MuJoCo.

    The drone is a free rigid body with the mass and inertia of a real one. Each of its four
    rotors is a MuJoCo motor at the rotor's position that pushes along the body's z axis
    and, through its gear, turns the body about z with the propeller's reaction torque
    (0.016 N m per N of thrust): a quadrotor yaws by spinning one diagonal pair faster than
    the other. Motor thrust follows the command at once (no motor lag), there is no drag,
    and nothing collides: the episode ends before the drone reaches the floor.

    ## Action Space
    The action space is a `Box(-1, 1, (4,), float32)`: one normalised command per motor,
    mapped to thrust by `motor_thrust` as `hover_thrust * (1 + action)`, so 0 on all four
    exactly holds the drone's weight, -1 is a stopped motor and +1 twice hover thrust
    (3.924 N, a thrust-to-weight ratio of 2).

    | Num | Action (motor, PX4 quad-X order)              | Min | Max | Unit after mapping |
    |-----|-----------------------------------------------|-----|-----|--------------------|
    | 0   | front right rotor (spins counter-clockwise)   | -1  | 1   | thrust, 0-3.924 N  |
    | 1   | rear left rotor (counter-clockwise)           | -1  | 1   | thrust, 0-3.924 N  |
    | 2   | front left rotor (clockwise)                  | -1  | 1   | thrust, 0-3.924 N  |
    | 3   | rear right rotor (clockwise)                  | -1  | 1   | thrust, 0-3.924 N  |

    Front is the body's +x axis (the red arms), left its +y. Actions outside [-1, 1] are
    clipped; an action of the wrong shape raises a `ValueError`. `allocation_matrix` gives
    how the four thrusts make total thrust and roll, pitch and yaw torques.

    ## Observation Space
    The observation is a `Box(-inf, inf, (18,), float32)` (the rotation entries lie in
    [-1, 1]):

    | Num   | Observation                                                       | Min  | Max | Unit  |
    |-------|-------------------------------------------------------------------|------|-----|-------|
    | 0-2   | position error: target - drone position, in the body frame (forward, left, up) | -Inf | Inf | m |
    | 3-11  | attitude: the body-to-world rotation matrix R, row by row (R[2, 2] = 1 when level) | -1 | 1 | - |
    | 12-14 | linear velocity in the body frame (forward, left, up)             | -Inf | Inf | m/s   |
    | 15-17 | angular velocity in the body frame (roll, pitch, yaw rates), as a gyro measures it | -Inf | Inf | rad/s |

    The drone starts pointing anywhere and the task does not care about heading, so the
    position error and the velocity are given in the body's own axes (R^T times the world
    vectors), as an onboard controller would use them: the same situation then looks the
    same whatever the heading, and a network need not learn to rotate vectors by the yaw.
    With `observation_frame="world"` entries 0-2 and 12-14 are in the world's x, y, z
    instead. R's last row, (R[2, 0], R[2, 1], R[2, 2]), is "up" seen from the body (gravity's
    direction, the accelerometer's tilt); the rotation matrix, not Euler angles or a
    quaternion, has no jumps and no double cover.

    ## Rewards
    The reward of a step is the sum of five terms (see `hover_reward`), with d the distance
    to the target (m), v the linear and w the angular velocity:

    - *alive*: `alive_reward` (1) every step the drone is still flying;
    - *distance*: -`distance_weight` (0.5) x d;
    - *speed*: -`speed_weight` (0.05) x |v|;
    - *spin*: -`spin_weight` (0.02) x |w|;
    - *energy*: -`energy_weight` (0.1) x mean(action^2): 0 at hover thrust.

    A perfect hover earns 1 per step, 1000 in a full episode. A crash earns nothing more, so
    it costs the alive rewards of the steps not flown. `info` holds each term
    (`reward_alive`, `reward_distance`, `reward_speed`, `reward_spin`, `reward_energy`),
    `position_error` (d, m), `thrust` (4,) in N, `crash` (the episode ended in a failure),
    `crash_cause` (`""`, `"floor"`, `"flip"` or `"arena"`) and `is_success` (not `crash`,
    so `rlcourse.evaluate` reports the share of episodes flown without a crash).

    ## Starting State
    The target is `target` (default (0, 0, 1): 1 m above the floor). Each reset draws, with
    `self.np_random`, the drone's position as target + U(-`start_position_noise`,
    +`start_position_noise`) per axis (0.3 m), its linear velocity U(-0.3, 0.3) m/s per axis
    (`start_velocity_noise`), a heading U(-180, 180) degrees, roll and pitch
    U(-`start_tilt_degrees`, +`start_tilt_degrees`) (15 degrees) and an angular velocity
    U(-0.5, 0.5) rad/s per axis (`start_spin_noise`). The same seed gives the same start and,
    with the same actions, the same trajectory.

    The physics runs at 0.005 s per step, `frame_skip` = 2 physics steps per env step (100 Hz).

    ## Episode End
    ### Termination
    The episode ends with a crash when the drone's centre comes within `floor_height`
    (0.1 m) of the floor (`"floor"`), when it turns upside down, its z axis pointing below
    the horizon (`"flip"`), or when it is more than `arena_radius` (2 m) from the target
    (`"arena"`).

    ### Truncation
    The episode is cut off after `max_episode_steps` steps (1000: 10 s).

    ## Arguments
    ```python
    import gymnasium as gym
    import rlcourse
    env = gym.make("rlcourse/QuadrotorHover-v0", render_mode="rgb_array", camera="side")
    ```

    | Parameter              | Type          | Default       | Description                                               |
    |------------------------|---------------|---------------|-----------------------------------------------------------|
    | `max_episode_steps`    | **int**       | `1000`        | truncation (10 s at 100 Hz)                               |
    | `target`               | **tuple**     | `(0, 0, 1)`   | m, the point to hold                                      |
    | `alive_reward`         | **float**     | `1.0`         | reward every step in flight                               |
    | `distance_weight`      | **float**     | `0.5`         | cost per metre from the target, per step                  |
    | `speed_weight`         | **float**     | `0.05`        | cost per m/s of speed, per step                           |
    | `spin_weight`          | **float**     | `0.02`        | cost per rad/s of angular speed, per step                 |
    | `energy_weight`        | **float**     | `0.1`         | cost per unit of mean squared motor command, per step     |
    | `start_position_noise` | **float**     | `0.3`         | m, half-width of the start's offset from the target, per axis |
    | `start_velocity_noise` | **float**     | `0.3`         | m/s, half-width of the start velocity, per axis           |
    | `start_tilt_degrees`   | **float**     | `15.0`        | half-width of the start's roll and pitch                  |
    | `start_spin_noise`     | **float**     | `0.5`         | rad/s, half-width of the start's angular velocity, per axis |
    | `floor_height`         | **float**     | `0.1`         | m; a crash when the centre is lower                       |
    | `arena_radius`         | **float**     | `2.0`         | m; a crash when farther from the target                   |
    | `observation_frame`    | **str**       | `"body"`      | axes of the position error and velocity: `"body"` or `"world"` |
    | `frame_skip`           | **int**       | `2`           | physics steps (0.005 s each) per env step                 |
    | `render_mode`          | **str\|None** | `None`        | `"rgb_array"` renders `camera` (shadows off, for CPU speed) |
    | `camera`               | **str**       | `"chase"`     | `"chase"` (follows the drone from behind) or `"side"` (fixed, turns to the drone) |
    | `width`, `height`      | **int**       | `480`         | frame size in pixels (at most 640)                        |
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": int(round(1 / CONTROL_DT))}

    def __init__(self, max_episode_steps: int = int(EPISODE_SECONDS / CONTROL_DT), *,
                 target: tuple[float, float, float] = DEFAULT_TARGET, alive_reward: float = 1.0,
                 distance_weight: float = 0.5, speed_weight: float = 0.05, spin_weight: float = 0.02,
                 energy_weight: float = 0.1, start_position_noise: float = 0.3, start_velocity_noise: float = 0.3,
                 start_tilt_degrees: float = 15.0, start_spin_noise: float = 0.5, floor_height: float = 0.1,
                 arena_radius: float = 2.0, observation_frame: str = "body", frame_skip: int = 2,
                 render_mode: str | None = None, camera: str = "chase", width: int = 480, height: int = 480):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if camera not in ("chase", "side"):
            raise ValueError(f"camera must be 'chase' or 'side', got {camera!r}")
        if frame_skip < 1:
            raise ValueError(f"frame_skip must be at least 1, got {frame_skip}")
        if observation_frame not in ("body", "world"):
            raise ValueError(f"observation_frame must be 'body' or 'world', got {observation_frame!r}")
        self.observation_frame = observation_frame
        self.max_episode_steps = int(max_episode_steps)
        self.target = np.array(target, dtype=np.float64)
        if self.target.shape != (3,) or self.target[2] <= floor_height:
            raise ValueError(f"target must be (x, y, z) with z above floor_height={floor_height}, got {target}")
        self.reward_weights = dict(alive_reward=alive_reward, distance_weight=distance_weight,
                                   speed_weight=speed_weight, spin_weight=spin_weight, energy_weight=energy_weight)
        self.start_position_noise = float(start_position_noise)
        self.start_velocity_noise = float(start_velocity_noise)
        self.start_tilt = float(np.radians(start_tilt_degrees))
        self.start_spin_noise = float(start_spin_noise)
        self.floor_height, self.arena_radius = float(floor_height), float(arena_radius)
        self.frame_skip = int(frame_skip)
        self.render_mode, self.camera, self.width, self.height = render_mode, camera, int(width), int(height)

        self.model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
        self.data = mujoco.MjData(self.model)
        model = self.model
        self.dt = model.opt.timestep * self.frame_skip
        self._body = model.body("drone").id
        self.mass = float(model.body_mass[self._body])
        self.inertia = model.body_inertia[self._body].copy()  # (3,) diagonal, kg m^2
        self.gravity = float(-model.opt.gravity[2])
        self.max_thrust = float(model.actuator_ctrlrange[0, 1])  # N per rotor
        self.hover_thrust = self.mass * self.gravity / model.nu  # N per rotor
        self.arm_length = float(np.linalg.norm(model.site_pos[model.site("thrust_front_right").id][:2]))
        model.site_pos[model.site("target").id] = self.target

        self.action_space = spaces.Box(-1.0, 1.0, shape=(model.nu,), dtype=np.float32)
        low = np.full(18, -np.inf, dtype=np.float32)
        low[ROTATION] = -1.0
        self.observation_space = spaces.Box(low, -low, dtype=np.float32)

        self._steps = 0
        self._started = False
        self._video = None

    # -- state ------------------------------------------------------------------------------
    def position(self) -> np.ndarray:
        """(3,) the drone's centre in the world (m)."""
        return self.data.qpos[0:3].copy()

    def rotation(self) -> np.ndarray:
        """(3, 3) the body-to-world rotation matrix R (its columns: the body's x, y, z axes in the world)."""
        return self.data.xmat[self._body].reshape(3, 3).copy()

    def _observation(self) -> np.ndarray:
        # A free joint's qvel is (linear velocity in the world frame, angular velocity in the body frame).
        error, velocity = self.target - self.data.qpos[0:3], self.data.qvel[0:3]
        if self.observation_frame == "body":  # R^T x: the world vector in the body's axes
            rotation = self.data.xmat[self._body].reshape(3, 3)
            error, velocity = error @ rotation, velocity @ rotation
        return np.concatenate([error, np.clip(self.data.xmat[self._body], -1.0, 1.0), velocity,
                               self.data.qvel[3:6]]).astype(np.float32)

    # -- Gymnasium API ----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        checked_reset_options(options, type(self).__name__)
        super().reset(seed=seed)
        rng, model, data = self.np_random, self.model, self.data
        mujoco.mj_resetData(model, data)
        data.qpos[0:3] = self.target + rng.uniform(-1, 1, 3) * self.start_position_noise
        yaw = rng.uniform(-np.pi, np.pi)
        roll, pitch = rng.uniform(-1, 1, 2) * self.start_tilt
        data.qpos[3:7] = yaw_pitch_roll_quaternion(yaw, pitch, roll)
        data.qvel[0:3] = rng.uniform(-1, 1, 3) * self.start_velocity_noise
        data.qvel[3:6] = rng.uniform(-1, 1, 3) * self.start_spin_noise
        mujoco.mj_forward(model, data)
        self._steps = 0
        self._started = True
        return self._observation(), {"position_error": float(np.linalg.norm(self.target - data.qpos[0:3]))}

    def step(self, action):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        action = np.clip(checked_action(action, self.action_space, "one command per motor"), -1.0, 1.0)
        thrust = motor_thrust(action, self.hover_thrust)
        self.data.ctrl[:] = thrust
        mujoco.mj_step(self.model, self.data, nstep=self.frame_skip)
        self._steps += 1

        position = self.data.qpos[0:3]
        error = float(np.linalg.norm(self.target - position))
        cause = ("floor" if position[2] < self.floor_height
                 else "flip" if self.data.xmat[self._body, 8] < 0.0  # R[2, 2]: the body z axis's world z
                 else "arena" if error > self.arena_radius
                 else "")
        crash = bool(cause)
        terms = hover_reward(error, float(np.linalg.norm(self.data.qvel[0:3])),
                             float(np.linalg.norm(self.data.qvel[3:6])), action, **self.reward_weights)
        truncated = not crash and self._steps >= self.max_episode_steps
        info = {f"reward_{name}": value for name, value in terms.items()}
        info.update(position_error=error, thrust=thrust, crash=crash, crash_cause=cause, is_success=not crash)
        return self._observation(), float(sum(terms.values())), crash, truncated, info


# ---- measuring flights --------------------------------------------------------------------
class _PositionErrorLog(gym.Wrapper):
    """Keeps ``info["position_error"]`` and ``info["crash"]`` of every step, one list per episode."""

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self.errors: list[list[float]] = []
        self.crashes: list[bool] = []

    def reset(self, **kwargs):
        self.errors.append([])
        self.crashes.append(False)
        return self.env.reset(**kwargs)

    def step(self, action):
        step = self.env.step(action)
        self.errors[-1].append(step[4]["position_error"])
        self.crashes[-1] = bool(step[4]["crash"])
        return step


@dataclass
class HoverEvaluation(EvaluationResult):
    """:class:`rlcourse.EvaluationResult` plus what the hover task's targets are about."""

    crashes: int = 0
    final_errors: list[float] = field(default_factory=list)  # per episode, m, mean over the last settle_seconds
    mean_final_error: float = float("nan")  # m, mean of final_errors (inf when an episode crashed before settling)
    settle_seconds: float = 5.0  # the final errors are means over each episode's last this many seconds

    def error_text(self) -> str:
        """The late position error as text: ``"0.071 m"``, or ``"crashed"`` when a flight crashed before settling."""
        return f"{self.mean_final_error:.3f} m" if np.isfinite(self.mean_final_error) else "crashed"

    def __str__(self) -> str:
        return (f"{super().__str__()}, {self.crashes} crashes, position error {self.error_text()} over the last "
                f"{self.settle_seconds:g} s")


def evaluate_hover(env: gym.Env, policy: Callable[[np.ndarray], np.ndarray], episodes: int = 10, seed: int = 0,
                   settle_seconds: float = 5.0) -> HoverEvaluation:
    """:func:`rlcourse.evaluate` on a hover env, also counting crashes and the late position error.

    Args:
        env: a QuadrotorHover env (``gym.make``'s or the class itself).
        policy: observation (18,) -> action (4,).
        episodes, seed: episode ``i`` is reset with ``seed + i``.
        settle_seconds: the position error is averaged over each episode's last this many
            seconds of flight (the first seconds are the approach from the start).

    An episode that crashes before it has flown ``settle_seconds`` has no late error: its
    error counts as infinite, so ``mean_final_error`` says at once that a policy crashed.
    """
    log = _PositionErrorLog(env)
    result = evaluate(log, policy, episodes=episodes, seed=seed)
    settle_steps = int(round(settle_seconds / env.unwrapped.dt))
    final_errors = [float(np.mean(errors[-settle_steps:])) if len(errors) >= settle_steps else float("inf")
                    for errors in log.errors]
    return HoverEvaluation(**vars(result), crashes=int(sum(log.crashes)), final_errors=final_errors,
                           mean_final_error=float(np.mean(final_errors)), settle_seconds=settle_seconds)

"""A 7-joint arm that must bring its gripper to a target: ``rlcourse/ArmReach-v0`` and its batched form.

The model is ``assets/arm_reach.xml`` (its header comment lists what is in it): the Franka
Panda's kinematics and joint limits built from capsules, with joint position servos. This
module holds what the single env (:class:`ArmReachEnv`) and the batched one
(:class:`ArmReachVectorEnv`, N copies stepped by ``mujoco.batch.Batch``) share, written for
arrays of any number of envs at once: the action mapping (:func:`joint_targets`), the
observation (:func:`reach_observations`), the reward (:func:`reach_reward`), the success test
(:func:`reach_success`) and the target sampler (:func:`sample_target`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import mujoco
import mujoco.batch
import numpy as np
from gymnasium import spaces

from rlcourse.envs.batched import BatchedVectorEnv
from rlcourse.envs.rendering import MujocoFrameRendering
from rlcourse.envs.validation import checked_action, checked_reset_options

MODEL_PATH = Path(__file__).parent / "assets" / "arm_reach.xml"

HOME = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])  # rad, the Panda's "ready" pose
# rad per unit of action, per joint: what reaching every target of both tasks needs, with some
# room (a damped-least-squares solver's joint angles on 1000 targets each stay within 0.6, 1.5,
# 0.7, 1.1, 0.4, 1.1, 1.6 rad of home). A smaller scale is a finer one: with a scale spanning
# the whole joint range (up to 2.9 rad per unit), 1 mm at the gripper is about 1e-3 of a unit.
ACTION_SCALE = np.array([1.0, 1.6, 1.0, 1.2, 1.0, 1.2, 1.8])
FRAME_SKIP = 2  # physics steps of 10 ms per action: 50 Hz control
EPISODE_STEPS = 200  # actions per episode: 4 s
TASKS = ("position", "pose")
SUCCESS_DISTANCE = {"position": 0.05, "pose": 0.02}  # m
SUCCESS_ANGLE = 0.1  # rad, pose task only
# m, the boxes the target positions are drawn from; pointing straight down, the gripper cannot
# reach the far high part of the first one (the wrist would be 0.85 m from the shoulder), so
# the pose task's box is smaller (as Isaac Lab's reach: x 0.35-0.65, y +-0.2, z 0.15-0.5)
TARGET_BOX = {"position": (np.array([0.30, -0.35, 0.15]), np.array([0.70, 0.35, 0.65])),
              "pose": (np.array([0.30, -0.30, 0.15]), np.array([0.60, 0.30, 0.50]))}
TARGET_YAW = np.pi / 2  # rad, pose task: the gripper's yaw about the radial direction is within +- this
# the gripper pointing straight down, as in the home pose (its z axis along -z of the world)
DOWN = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])

# Observation layout (see ArmReachEnv's docstring)
JOINT_POSITIONS = slice(0, 7)
JOINT_VELOCITIES = slice(7, 14)
GRIPPER_POSITION = slice(14, 17)
TARGET_POSITION = slice(17, 20)
POSITION_ERROR = slice(20, 23)
PREVIOUS_ACTION = slice(23, 30)
GRIPPER_ORIENTATION = slice(30, 36)
TARGET_ORIENTATION = slice(36, 42)
ORIENTATION_ERROR = slice(42, 45)
OBSERVATION_SIZE = {"position": 30, "pose": 45}


# ---- the pieces both forms share (arrays of N envs, or one env with N = 1) ------------------
def joint_targets(action: np.ndarray, low: np.ndarray, high: np.ndarray, home: np.ndarray = HOME,
                  scale: np.ndarray = ACTION_SCALE) -> np.ndarray:
    """Normalised actions (N, 7) in [-1, 1] -> joint targets (N, 7) in rad for the position servos.

    ``home + scale * action``, clipped to the joint limits ``low``..``high``: 0 holds the home
    pose, and +-1 turns joint j by ``scale[j]`` rad either way.
    """
    return np.clip(home + scale * np.clip(action, -1.0, 1.0), low, high)


def joint_actions(targets: np.ndarray, home: np.ndarray = HOME, scale: np.ndarray = ACTION_SCALE) -> np.ndarray:
    """The inverse of :func:`joint_targets` within the limits: joint targets (N, 7) in rad -> actions (N, 7).

    Targets further than ``scale`` from home give actions outside [-1, 1]; the env clips them.
    """
    return (targets - home) / scale


def rotation_6d(xmat: np.ndarray) -> np.ndarray:
    """Rotation matrices as MuJoCo stores them, (N, 9) row-major, -> (N, 6): their first two columns.

    Six numbers describe an orientation continuously (a quaternion jumps between q and -q,
    Euler angles wrap around); the third column is the cross product of the two.
    """
    r = xmat.reshape(-1, 3, 3)
    return np.concatenate([r[:, :, 0], r[:, :, 1]], axis=1)


def orientation_error(gripper_xmat: np.ndarray, target_xmat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rotation that takes the gripper's orientation to the target's.

    Args:
        gripper_xmat, target_xmat: (N, 9) rotation matrices (row-major, frame axes as columns).

    Returns:
        ``(rotation_vector, angle)``: (N, 3) the axis times the angle, in the world frame, and
        (N,) the angle in rad, in [0, pi].
    """
    g = gripper_xmat.reshape(-1, 3, 3)
    t = target_xmat.reshape(-1, 3, 3)
    difference = t @ np.transpose(g, (0, 2, 1))  # world-frame rotation: difference @ g = t
    cos = np.clip((np.trace(difference, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos)
    axis = np.stack([difference[:, 2, 1] - difference[:, 1, 2], difference[:, 0, 2] - difference[:, 2, 0],
                     difference[:, 1, 0] - difference[:, 0, 1]], axis=1)
    sin = np.sin(angle)
    # axis * angle; near 0 the axis entries are 2 sin(angle) * u, and angle / (2 sin) -> 1/2
    scale = np.where(sin > 1e-8, angle / np.maximum(2.0 * sin, 1e-12), 0.5)
    return axis * scale[:, None], angle


def reach_observations(qpos: np.ndarray, qvel: np.ndarray, gripper_pos: np.ndarray, target_pos: np.ndarray,
                       previous_action: np.ndarray, gripper_xmat: np.ndarray | None = None,
                       target_xmat: np.ndarray | None = None) -> np.ndarray:
    """The observation of N envs, (N, 30) for the position task or (N, 45) with the orientations.

    Args:
        qpos, qvel: (N, 7) joint positions (rad) and velocities (rad/s).
        gripper_pos, target_pos: (N, 3) the end-effector site's and the target's positions (m).
        previous_action: (N, 7) the action of the last step (zeros after a reset).
        gripper_xmat, target_xmat: (N, 9) their orientations, for the pose task (None: position task).

    Returns:
        float32 (N, 30): joint positions, joint velocities, gripper position, target position,
        target - gripper, previous action; for the pose task 15 more: the gripper's and the
        target's orientations as :func:`rotation_6d` and :func:`orientation_error`'s rotation vector.
    """
    parts = [qpos, qvel, gripper_pos, target_pos, target_pos - gripper_pos, previous_action]
    if gripper_xmat is not None:
        parts += [rotation_6d(gripper_xmat), rotation_6d(target_xmat),
                  orientation_error(gripper_xmat, target_xmat)[0]]
    return np.concatenate(parts, axis=1).astype(np.float32)


@dataclass(frozen=True)
class RewardWeights:
    """The weights of :func:`reach_reward`'s terms (Isaac Lab's reach task has the same kinds of term)."""

    distance: float = 1.0
    """per m of distance between the gripper and the target"""
    bonus: float = 0.1
    """the most the near-target bonus gives, at distance 0"""
    bonus_scale: float = 0.1
    """m: the bonus is bonus * (1 - tanh(distance / bonus_scale))"""
    fine_bonus: float = 0.0
    """the most a second, sharper bonus gives, at distance 0 (0: no such term)"""
    fine_bonus_scale: float = 0.01
    """m: that bonus is fine_bonus * (1 - tanh(distance / fine_bonus_scale))"""
    orientation: float = 0.2
    """per rad of orientation error (pose task)"""
    orientation_bonus: float = 0.1
    """the most the near-orientation bonus gives, at 0 rad (pose task)"""
    orientation_bonus_scale: float = 0.2
    """rad: that bonus is orientation_bonus * (1 - tanh(angle / orientation_bonus_scale))"""
    action_rate: float = 1e-3
    """per unit of |action - previous action|^2: smooth commands"""
    joint_velocity: float = 1e-4
    """per (rad/s)^2 of |joint velocities|^2: a calm arm"""


def reach_reward(distance: np.ndarray, action: np.ndarray, previous_action: np.ndarray, qvel: np.ndarray,
                 weights: RewardWeights = RewardWeights(), angle: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The reward terms of N envs' step; the reward is their sum.

    Args:
        distance: (N,) gripper-to-target distance after the step (m).
        action, previous_action: (N, 7) this step's and the last step's normalised actions.
        qvel: (N, 7) joint velocities after the step (rad/s).
        weights: the terms' weights.
        angle: (N,) orientation error after the step (rad), for the pose task (None: position task).

    Returns:
        ``{"distance": -w d, "bonus": w_b (1 - tanh(d / s)), "action_rate": -w_a |a - a'|^2,
        "joint_velocity": -w_v |qvel|^2}``, each (N,), plus ``"orientation"`` and
        ``"orientation_bonus"`` when ``angle`` is given.
    """
    terms = {
        "distance": -weights.distance * distance,
        "bonus": weights.bonus * (1.0 - np.tanh(distance / weights.bonus_scale)),
        "action_rate": -weights.action_rate * np.sum(np.square(action - previous_action), axis=-1),
        "joint_velocity": -weights.joint_velocity * np.sum(np.square(qvel), axis=-1),
    }
    if weights.fine_bonus:
        terms["fine_bonus"] = weights.fine_bonus * (1.0 - np.tanh(distance / weights.fine_bonus_scale))
    if angle is not None:
        terms["orientation"] = -weights.orientation * angle
        terms["orientation_bonus"] = weights.orientation_bonus * (
            1.0 - np.tanh(angle / weights.orientation_bonus_scale))
    return terms


def gripper_distance(target_pos: np.ndarray, gripper_pos: np.ndarray) -> np.ndarray:
    """(N, 3), (N, 3) -> (N,): the gripper-to-target distance (m) of N envs.

    The single env and the batched one both call this on (N, 3) rows (the single env with N = 1), so their
    distances agree to the last bit: a 1-D ``np.linalg.norm`` takes another path (a dot product) that can round
    differently on some CPUs.
    """
    return np.linalg.norm(target_pos - gripper_pos, axis=1)


def reach_success(distance: np.ndarray, angle: np.ndarray | None = None, *, max_distance: float,
                  max_angle: float = SUCCESS_ANGLE) -> np.ndarray:
    """(N,) bool: within ``max_distance`` m of the target (and, given ``angle``, within ``max_angle`` rad of its orientation)."""
    success = np.asarray(distance) < max_distance
    if angle is not None:
        success &= np.asarray(angle) < max_angle
    return success


def yaw_matrix(yaw: float) -> np.ndarray:
    """The (3, 3) rotation by ``yaw`` rad about the world's z axis."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def sample_target(rng: np.random.Generator, task: str) -> tuple[np.ndarray, np.ndarray]:
    """Draw a target: a position (3,) uniform in the task's box (TARGET_BOX), and a (9,) orientation.

    The orientation is the gripper pointing straight down; for the pose task it is turned
    about the vertical by the target's azimuth (the direction from the base, ``atan2(y, x)``,
    as the home pose's gripper is for a target straight ahead) plus a yaw uniform in
    [-TARGET_YAW, TARGET_YAW]. A parallel gripper grasps the same way turned by 180 degrees,
    so +-90 degrees about the radial direction covers every grasp yaw; measured from a fixed
    direction instead, some yaws at the sides of the box would need joint 7 past its limit.
    For the position task no orientation is drawn (straight down; the generator is not used).
    """
    position = rng.uniform(*TARGET_BOX[task])
    orientation = DOWN
    if task == "pose":
        azimuth = np.arctan2(position[1], position[0])
        orientation = yaw_matrix(azimuth + rng.uniform(-TARGET_YAW, TARGET_YAW)) @ DOWN
    return position, orientation.reshape(9)


def matrix_to_quaternion(xmat: np.ndarray) -> np.ndarray:
    """(9,) row-major rotation matrix -> MuJoCo's (w, x, y, z) quaternion."""
    quaternion = np.zeros(4)
    mujoco.mju_mat2Quat(quaternion, np.asarray(xmat, dtype=np.float64))
    return quaternion


@dataclass(frozen=True)
class ReachFunctions:
    """The functions an ArmReach env computes its observation, reward and success with (a learner's own, say).

    Each takes and returns what the module function of the same name does, for N envs at once.
    """

    observations: Callable = reach_observations
    reward: Callable = reach_reward
    success: Callable = reach_success


def _check_task(task: str) -> str:
    if task not in TASKS:
        raise ValueError(f"task must be one of {TASKS}, got {task!r}")
    return task


def _check_reward_weights(reward_weights) -> RewardWeights:
    if isinstance(reward_weights, RewardWeights):
        return reward_weights
    if isinstance(reward_weights, dict):
        hint = f"pass RewardWeights(**{reward_weights!r}) (a dict's keys are RewardWeights' fields)"
    else:
        hint = "pass RewardWeights() for the defaults, or RewardWeights(fine_bonus=0.2) to change one weight"
    raise TypeError(f"reward_weights must be a RewardWeights, got {type(reward_weights).__name__} "
                    f"{reward_weights!r}; {hint}")


def _check_functions(functions) -> ReachFunctions:
    if not isinstance(functions, ReachFunctions):
        raise TypeError(f"functions must be a ReachFunctions, got {type(functions).__name__} {functions!r}; "
                        "pass ReachFunctions() for the course's, or ReachFunctions(reward=my_reward) for your own")
    for name in ("observations", "reward", "success"):
        value = getattr(functions, name)
        if not callable(value):
            raise TypeError(f"ReachFunctions.{name} must be a function, got {type(value).__name__} {value!r}")
    return functions


# ---- the single env ---------------------------------------------------------------------------
class ArmReachEnv(MujocoFrameRendering, gym.Env):
    r"""
    ## Description
    A 7-joint arm with the kinematics and joint limits of a Franka Emika Panda stands on the
    floor; each episode a target appears in front of it and the arm must bring the point
    between its fingers (the site ``end_effector``, the Panda's tool centre point) to the
    target and hold it there. This is the "Franka reach" task of Isaac Gym and Isaac Lab
    tutorials, rebuilt in MuJoCo for a CPU.

    Two tasks, chosen by ``task``:

    * ``"position"``: reach the target's position; success within 0.05 m;
    * ``"pose"``: reach its position and orientation (the gripper pointing down, turned about
      the vertical within 90 degrees of the direction from the base, as for a top grasp);
      success within 0.02 m and 0.1 rad.

    The joints are driven by position servos (the model's header says how stiff); gravity is
    compensated on every link, as the Panda's controller does. Nothing collides.

    ## Action Space
    `Box(-1, 1, (7,), float32)`: one normalised joint target per joint, mapped by
    `joint_targets` to `HOME + ACTION_SCALE * action` rad, clipped to the joint limits: 0 is
    the home pose (the Panda's "ready" pose, gripper pointing down 0.49 m above the floor),
    +-1 turns joint j by `ACTION_SCALE[j]` (1.0-1.8 rad) either way. The servos track the
    targets; a target held constant is reached in about 0.1-0.2 s.

    ## Observation Space
    `Box(-inf, inf, (30,), float32)` for the position task, `(45,)` for the pose task:

    | Num   | Observation                                                    | Unit  |
    |-------|----------------------------------------------------------------|-------|
    | 0-6   | joint positions                                                | rad   |
    | 7-13  | joint velocities                                               | rad/s |
    | 14-16 | gripper (end-effector site) position, world frame              | m     |
    | 17-19 | target position                                                | m     |
    | 20-22 | target position - gripper position                             | m     |
    | 23-29 | the previous action (zeros after a reset)                      |       |
    | 30-35 | pose task: gripper orientation, the first two columns of its rotation matrix | |
    | 36-41 | pose task: target orientation, the same way                    |       |
    | 42-44 | pose task: orientation error, axis times angle, world frame    | rad   |

    The target is part of the observation. A policy cannot reach a target it cannot see: an
    observation without it (as in some tutorials) only allows learning one average reach.

    ## Rewards
    The sum of `reach_reward`'s terms (weights in `RewardWeights`): minus the distance,
    a bonus `0.1 (1 - tanh(d / 0.1))` that sharpens the last centimetres, small penalties on
    the action's change and on joint speed; for the pose task also minus 0.2 per rad of
    orientation error and a bonus `0.1 (1 - tanh(angle / 0.2))`.

    ## Starting State
    The home pose plus a uniform perturbation of up to `initial_noise` (0.1) rad per joint,
    at rest; a target drawn by `sample_target` from a box in front of the arm: x 0.30-0.70 m,
    y -0.35-0.35 m, z 0.15-0.65 m for the position task; x 0.30-0.60 m, y -0.30-0.30 m,
    z 0.15-0.50 m for the pose task (pointing down, the gripper cannot reach the far high
    corner of the bigger box).

    ## Episode End
    Truncation after 200 steps (4 s); there is no termination. `info["is_success"]` says at
    every step whether the gripper is within the success thresholds; at the last step it is
    the episode's outcome.

    ## Arguments
    Pass them to `gymnasium.make("rlcourse/ArmReach-v0", ...)` or to the class.

    | Parameter        | Type                | Default            | Description                                                   |
    |------------------|---------------------|--------------------|---------------------------------------------------------------|
    | `task`           | **str**             | `"position"`       | `"position"` or `"pose"` (see above)                          |
    | `initial_noise`  | **float**           | `0.1`              | rad; the largest perturbation of each joint from home at reset |
    | `reward_weights` | **RewardWeights**   | `RewardWeights()`  | the weights of the reward's terms                             |
    | `render_mode`    | **str\|None**       | `None`             | `"rgb_array"` renders `camera` (shadows off, for CPU speed)   |
    | `width`, `height`| **int**             | `320`              | frame size in pixels                                          |
    | `camera`         | **str**             | `"front"`          | the model's camera to render                                  |
    | `functions`      | **ReachFunctions**  | `ReachFunctions()` | other observation, reward and success functions (lesson 05's exercises) |

    `ArmReachVectorEnv(num_envs=256, nthread=0, output="numpy", **the arguments above except rendering)` steps many
    copies at once in one `mujoco.batch.Batch`, with same-step autoreset.

    ## Reset options
    None: any option is an error.

    ## Version History
    * v0: initial version.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, task: str = "position", initial_noise: float = 0.1,
                 reward_weights: RewardWeights = RewardWeights(), render_mode: str | None = None,
                 width: int = 320, height: int = 320, camera: str = "front",
                 functions: ReachFunctions = ReachFunctions()):
        self.task = _check_task(task)
        self.functions = _check_functions(functions)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
        self.data = mujoco.MjData(self.model)
        self.initial_noise = float(initial_noise)
        self.reward_weights = _check_reward_weights(reward_weights)
        self.render_mode, self.width, self.height, self.camera = render_mode, width, height, camera
        self.frame_skip = FRAME_SKIP
        self.max_episode_steps = EPISODE_STEPS
        self.joint_low, self.joint_high = self.model.jnt_range[:, 0].copy(), self.model.jnt_range[:, 1].copy()
        self.site = self.model.site("end_effector").id
        self.success_distance = SUCCESS_DISTANCE[self.task]
        self.action_space = spaces.Box(-1.0, 1.0, (7,), np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, (OBSERVATION_SIZE[self.task],), np.float32)
        self.metadata = dict(self.metadata, render_fps=round(1.0 / (self.model.opt.timestep * self.frame_skip)))
        self._target_pos = np.zeros(3)
        self._target_xmat = DOWN.reshape(9).copy()
        self._previous_action = np.zeros(7)
        self._steps = 0
        self._started = False
        self._video = None

    # the state a reset puts in place, shared with the vector env
    def _initial_state(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Draw (qpos (7,), target position (3,), target orientation (9,)) with ``rng``."""
        qpos = np.clip(HOME + rng.uniform(-self.initial_noise, self.initial_noise, 7), self.joint_low,
                       self.joint_high)
        target_pos, target_xmat = sample_target(rng, self.task)
        return qpos, target_pos, target_xmat

    def _observations(self, qpos, qvel, gripper_pos, gripper_xmat, target_pos, target_xmat, previous_action):
        observations = self.functions.observations
        if self.task == "pose":
            obs = observations(qpos, qvel, gripper_pos, target_pos, previous_action, gripper_xmat, target_xmat)
        else:
            obs = observations(qpos, qvel, gripper_pos, target_pos, previous_action)
        return np.asarray(obs, dtype=np.float32)

    def _outcomes(self, qvel, gripper_pos, gripper_xmat, target_pos, target_xmat, action, previous_action, steps):
        """Reward (N,), truncated (N,) and the info dict of arrays for N envs after their step."""
        distance = gripper_distance(target_pos, gripper_pos)
        angle = orientation_error(gripper_xmat, target_xmat)[1] if self.task == "pose" else None
        terms = self.functions.reward(distance, action, previous_action, qvel, self.reward_weights, angle)
        reward = np.asarray(sum(terms.values()), dtype=np.float64)
        truncated = steps >= self.max_episode_steps
        success = np.asarray(self.functions.success(distance, angle, max_distance=self.success_distance), dtype=bool)
        info = {"distance": distance, "is_success": success}
        if angle is not None:
            info["angle"] = angle
        info.update({f"reward_{name}": value for name, value in terms.items()})
        return reward, truncated, info

    def _observation(self) -> np.ndarray:
        site_pos, site_xmat = self.data.site_xpos[self.site][None], self.data.site_xmat[self.site][None]
        return self._observations(self.data.qpos[None], self.data.qvel[None], site_pos, site_xmat,
                                  self._target_pos[None], self._target_xmat[None], self._previous_action[None])[0]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        checked_reset_options(options, type(self).__name__)
        mujoco.mj_resetData(self.model, self.data)
        qpos, self._target_pos, self._target_xmat = self._initial_state(self.np_random)
        self.data.qpos[:] = qpos
        self.data.ctrl[:] = qpos
        self.data.mocap_pos[0], self.data.mocap_quat[0] = self._target_pos, matrix_to_quaternion(self._target_xmat)
        mujoco.mj_forward(self.model, self.data)
        self._previous_action = np.zeros(7)
        self._steps = 0
        self._started = True
        distance = float(gripper_distance(self._target_pos[None], self.data.site_xpos[self.site][None])[0])
        return self._observation(), {"distance": distance}

    def step(self, action):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        action = np.clip(checked_action(action, self.action_space, "one joint target per joint"), -1.0, 1.0)
        self.data.ctrl[:] = joint_targets(action[None], self.joint_low, self.joint_high)[0]
        mujoco.mj_step(self.model, self.data, nstep=self.frame_skip)
        mujoco.mj_fwdPosition(self.model, self.data)  # the site's pose at the new state, not one substep before
        self._steps += 1
        reward, truncated, info = self._outcomes(
            self.data.qvel[None], self.data.site_xpos[self.site][None], self.data.site_xmat[self.site][None],
            self._target_pos[None], self._target_xmat[None], action[None], self._previous_action[None],
            np.array([self._steps]))
        self._previous_action = action
        obs = self._observation()
        info = {name: value[0].item() for name, value in info.items()}
        return obs, float(reward[0]), False, bool(truncated[0]), info


# ---- the batched env ----------------------------------------------------------------------------
class ArmReachVectorEnv(BatchedVectorEnv):
    """``num_envs`` ArmReach envs stepped together by ``mujoco.batch.Batch`` on ``nthread`` threads.

    Each sub-env is exactly an :class:`ArmReachEnv` made with the same keyword arguments.
    ``reset(seed=s)`` seeds sub-env i with ``s + i``, so given the same actions it follows the
    trajectory of ``ArmReachEnv().reset(seed=s + i)``, autoresets included. The physics of all
    sub-envs runs in MuJoCo's C threads; observations, rewards and resets are computed for all
    at once with numpy. Actions may be a numpy array or a torch tensor of shape (num_envs, 7).

    Autoreset is same-step (``gymnasium.vector.AutoresetMode.SAME_STEP``): when an episode
    ends, ``step`` returns the first observation of the next one, ``info["final_obs"]``
    and ``info["final_info"]`` hold the last observation and info of the one that ended, and
    the top-level ``info`` holds the new one's reset info, as Gymnasium's ``SyncVectorEnv``.
    All episodes last 200 steps, so the sub-envs end theirs together: at that step the top level
    holds only ``distance`` (and its mask), the other keys being in ``info["final_info"]``.

    ``copy.deepcopy`` gives a second batch in the same state (the same arms, targets, step
    counts and random generators), which continues exactly as this one would.

    Args:
        num_envs: how many envs (256 by default).
        nthread: threads for the physics (0: one per CPU core).
        output: "numpy" (the default) or "torch": observations, rewards, terminated and
            truncated come back as CPU torch tensors (float32, float64, bool); ``info`` stays numpy.
        **env_kwargs: :class:`ArmReachEnv`'s keyword arguments (``task``, ``initial_noise``,
            ``reward_weights``, ``functions``), not rendering ones; render with a single env.
    """

    _VIEWS = ("_qpos", "_qvel", "_ctrl", "_mocap_pos", "_mocap_quat", "_site_xpos", "_site_xmat")

    def __init__(self, num_envs: int = 256, nthread: int = 0, output: str = "numpy", **env_kwargs):
        if output not in ("numpy", "torch"):
            raise ValueError(f"output must be 'numpy' or 'torch', got {output!r}")
        super().__init__(ArmReachEnv, num_envs, nthread, env_kwargs)
        self.output = output
        self.task = self.env.task
        self._bind_fields()
        self._target_pos = np.zeros((self.num_envs, 3))
        self._target_xmat = np.tile(DOWN.reshape(9), (self.num_envs, 1))
        self._previous_action = np.zeros((self.num_envs, 7))
        self._steps = np.zeros(self.num_envs, dtype=np.int64)

    def _bind_fields(self) -> None:
        """Live views of the batch's fields that the env reads and writes."""
        for name in self._VIEWS:
            setattr(self, name, self.batch.bind(name[1:]))

    def _reset_envs(self, ids: np.ndarray) -> None:
        """Draw new start states and targets for sub-envs ``ids`` (each with its own generator)."""
        self.batch.reset(ids, stage=mujoco.mjtStage.mjSTAGE_NONE)
        for i in ids:
            qpos, self._target_pos[i], self._target_xmat[i] = self.env._initial_state(self._rngs[i])
            self._qpos[i] = qpos
            self._ctrl[i] = qpos
            self._mocap_pos[i, 0] = self._target_pos[i]
            self._mocap_quat[i, 0] = matrix_to_quaternion(self._target_xmat[i])
        self.batch.forward(ids)
        self._previous_action[ids] = 0.0
        self._steps[ids] = 0

    def _observations(self, ids=slice(None)) -> np.ndarray:
        site = self.env.site
        return self.env._observations(self._qpos[ids], self._qvel[ids], self._site_xpos[ids, site],
                                      self._site_xmat[ids, site], self._target_pos[ids], self._target_xmat[ids],
                                      self._previous_action[ids])

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        self._check_reset_options(options)
        self._seed_generators(seed)
        ids = np.arange(self.num_envs)
        self._reset_envs(ids)
        obs = self._observations()
        return self._convert(obs), self._reset_info(ids, obs)

    def _reset_info(self, ids: np.ndarray, observations: np.ndarray) -> dict[str, np.ndarray]:
        """``{"distance": (len(ids),)}``: gripper to target at the start, as ``ArmReachEnv.reset`` reports."""
        return {"distance": gripper_distance(self._target_pos[ids], self._site_xpos[ids, self.env.site])}

    def step(self, actions):
        if not self._rngs:
            raise RuntimeError("call reset() before step()")
        if hasattr(actions, "detach"):  # a torch tensor
            actions = actions.detach().cpu().numpy()
        actions = np.clip(checked_action(actions, self.action_space, "one row of 7 joint targets per env"), -1.0, 1.0)
        self._ctrl[:] = joint_targets(actions, self.env.joint_low, self.env.joint_high)
        # The sites' poses at the new state, as mj_fwdPosition after mj_step in ArmReachEnv. A
        # persistent batch starts its next step from the stages computed here, so mjSTAGE_VEL
        # costs nothing extra (it is the first half of every mj_step anyway).
        self.batch.step(nstep=self.env.frame_skip, stage=mujoco.mjtStage.mjSTAGE_VEL)
        self._steps += 1
        site = self.env.site
        reward, truncated, info = self.env._outcomes(self._qvel, self._site_xpos[:, site], self._site_xmat[:, site],
                                                     self._target_pos, self._target_xmat, actions,
                                                     self._previous_action, self._steps)
        self._previous_action = actions
        obs = self._observations()
        terminated = np.zeros(self.num_envs, dtype=bool)

        self._autoreset(obs, info, truncated)
        return self._convert(obs), self._convert(reward), self._convert(terminated), self._convert(truncated), info

    def _convert(self, array: np.ndarray):
        """``array`` as it is, or as a torch tensor (sharing its memory) when ``output="torch"``."""
        if self.output == "torch":
            import torch

            return torch.from_numpy(array)
        return array


# ---- measuring a policy ---------------------------------------------------------------------------
@dataclass
class Rollout:
    """What :func:`batched_rollout` recorded: T steps of N envs.

    Attributes:
        observations: (T, N, obs) the observation each action was chosen from.
        actions: (T, N, 7) the actions taken.
        rewards: (T, N) the rewards received.
        distances: (T, N) gripper-to-target distance after each step (m).
        angles: (T, N) orientation error after each step (rad; NaN for the position task).
        final_observations: (N, obs) the observation after the last step (of the episode that
            ended there, not of the next one).
    """

    observations: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    distances: np.ndarray
    angles: np.ndarray
    final_observations: np.ndarray


def batched_rollout(envs: ArmReachVectorEnv, policy, steps: int = EPISODE_STEPS, seed: int | None = None) -> Rollout:
    """Reset ``envs`` (with ``seed``) and run ``policy`` on all of them for ``steps`` steps.

    Args:
        envs: the vector env.
        policy: observations (N, obs) -> actions (N, 7).
        steps: steps per env; EPISODE_STEPS gives exactly one whole episode each.
        seed: ``envs.reset(seed=seed)``: sub-env i draws its targets with seed + i.
    """
    observation, _ = envs.reset(seed=seed)
    n = envs.num_envs
    observations = np.zeros((steps, n, observation.shape[1]), dtype=np.float32)
    actions = np.zeros((steps, n, 7), dtype=np.float32)
    rewards, distances = np.zeros((steps, n)), np.zeros((steps, n))
    angles = np.full((steps, n), np.nan)
    for t in range(steps):
        observations[t] = observation
        actions[t] = policy(observation)
        observation, rewards[t], _, truncated, info = envs.step(actions[t])
        # Where an episode ended, the top-level info is the next episode's reset info: read that
        # episode's own last values from info["final_info"].
        ended_info = info["final_info"] if truncated.any() else info
        distances[t] = np.where(truncated, ended_info["distance"], info["distance"])
        if "angle" in ended_info:
            angles[t] = np.where(truncated, ended_info["angle"], info.get("angle", np.nan))
        if truncated.any():  # the episode that ended: its last observation, not the next one's first
            observation_at_end = observation.copy()
            observation_at_end[truncated] = np.stack(info["final_obs"][truncated])
            last = observation_at_end
        else:
            last = observation
    return Rollout(observations, actions, rewards, distances, angles, last)


@dataclass
class ReachResult:
    """One episode per target; the outcome is the gripper's state at the episode's last step."""

    success_rate: float
    median_distance: float  # m
    mean_distance: float  # m
    median_angle: float  # rad (NaN for the position task)
    mean_return: float
    episodes: int
    final_distances: np.ndarray  # (episodes,) m

    def __str__(self) -> str:
        text = (f"{100 * self.success_rate:.1f}% success over {self.episodes} targets, final distance median "
                f"{1000 * self.median_distance:.1f} mm (mean {1000 * self.mean_distance:.1f} mm)")
        if not np.isnan(self.median_angle):
            text += f", orientation error median {self.median_angle:.3f} rad"
        return text


def evaluate_reach(policy, task: str = "position", episodes: int = 1000, seed: int = 100_000, nthread: int = 0,
                   rollout: Callable = batched_rollout, **env_kwargs) -> ReachResult:
    """Success rate and final distances of ``policy`` on ``episodes`` targets, all run at once.

    Targets come from seeds ``seed`` ... ``seed + episodes - 1`` (training uses small seeds, so
    the default 100000 gives targets training never saw). ``policy``: observations (N, obs)
    -> actions (N, 7), e.g. a PPO agent's deterministic ``policy``. ``rollout`` collects the
    episodes (:func:`batched_rollout` or a learner's own); ``env_kwargs`` go to the vector env,
    whose ``functions.success`` decides each episode's outcome.
    """
    envs = ArmReachVectorEnv(episodes, nthread=nthread, task=task, **env_kwargs)
    try:
        result = rollout(envs, policy, EPISODE_STEPS, seed=seed)
    finally:
        envs.close()
    final_distance = result.distances[-1]
    final_angle = result.angles[-1] if task == "pose" else None
    success = envs.env.functions.success(final_distance, final_angle, max_distance=envs.env.success_distance)
    return ReachResult(success_rate=float(success.mean()), median_distance=float(np.median(final_distance)),
                       mean_distance=float(final_distance.mean()),
                       median_angle=float(np.median(final_angle)) if final_angle is not None else float("nan"),
                       mean_return=float(result.rewards.sum(axis=0).mean()), episodes=episodes,
                       final_distances=final_distance)

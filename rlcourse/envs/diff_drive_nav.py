"""A differential-drive robot with a lidar that must reach a goal among obstacles: ``rlcourse/DiffDriveNav-v0``.

The model is ``assets/diff_drive_nav.xml`` (its header comment lists what is in it). This
module places the obstacles, the robot and the goal each episode (:func:`sample_layout`),
maps (v, w) commands to wheel speeds (:func:`wheel_speeds`), computes the reward
(:func:`navigation_reward`) and wraps it all as a Gymnasium env (:class:`DiffDriveNavEnv`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from rlcourse.envs.batched import BatchedVectorEnv
from rlcourse.envs.rendering import MujocoFrameRendering
from rlcourse.envs.validation import checked_action, checked_reset_options

MODEL_PATH = Path(__file__).parent / "assets" / "diff_drive_nav.xml"

ROBOT_RADIUS = 0.17  # m, the bumper's radius: the robot is 0.34 m wide
ROBOT_WIDTH = 2 * ROBOT_RADIUS
ARENA_HALF_SIZE = 3.0  # m, the inner faces of the arena walls are at x, y = +-3
STOP_DISTANCE = 0.02  # m free ahead where the speed limiter stops forward motion (see speed_limit)
TURN_LOOKAHEAD = 0.3  # s: the limiter also looks where the commanded turn points the robot this much later
CONTROL_DT = 0.1  # s, one env step (10 Hz, as the lidar of a small robot)
MAX_GOAL_DISTANCE = float(np.ceil(2 * np.sqrt(2) * ARENA_HALF_SIZE))  # m, more than the arena's diagonal
MAX_SPEED_OBS = 2.0  # m/s, the observed forward speed is clipped to +- this (the robot drives at 0.5)
MAX_YAW_RATE_OBS = 10.0  # rad/s, the observed yaw rate is clipped to +- this (the robot turns at 2.6)
STALL_DISTANCE = 0.1  # m: the robot has "moved" once it is this far from where it last moved
STALL_STEPS = 30  # steps (3 s) without moving after which the stalled input reads 1

# The observation's entries by name (see the env's docstring), as the arm and the quadrotor have them.
NUM_RAYS = 36  # the model's rangefinders, one every 10 degrees
LIDAR = slice(0, NUM_RAYS)  # ranges / lidar_range, ray k at 10 k degrees counter-clockwise from ahead
GOAL_DISTANCE = 36  # m, from the robot's centre to the goal
GOAL_BEARING = slice(37, 39)  # cos and sin of the goal's bearing in the robot's frame
FORWARD_SPEED = 39  # m/s
YAW_RATE = 40  # rad/s
STALLED = 41  # only with stall_input=True: steps since the robot last moved, / STALL_STEPS, capped at 1


# ---- levels and layouts -------------------------------------------------------------------
@dataclass(frozen=True)
class Level:
    """How an episode's layout is drawn. Counts are inclusive ranges ``(low, high)``.

    Every two obstacles (a U counts as one), and every obstacle and the arena walls, are at
    least ``min_gap`` metres apart. With ``min_gap`` above the robot's width the free space
    is connected, so every goal can be reached (the inside of a U through its opening).
    """

    name: str
    posts: tuple[int, int]  # cylinders, radius 0.15-0.3 m
    boxes: tuple[int, int]  # boxes, 0.4-0.6 m a side
    u_shapes: tuple[int, int]  # U-shaped dead ends of three 1 m walls, 0.8 m wide inside
    min_gap: float  # m
    min_goal_distance: float  # m between the robot's start and the goal
    max_episode_steps: int


LEVELS = {
    "default": Level("default", posts=(3, 6), boxes=(1, 2), u_shapes=(0, 0), min_gap=0.6,
                     min_goal_distance=1.5, max_episode_steps=300),
    "hard": Level("hard", posts=(10, 14), boxes=(3, 5), u_shapes=(2, 3), min_gap=1.5 * ROBOT_WIDTH,
                  min_goal_distance=2.5, max_episode_steps=400),
}

START_CLEARANCE = 0.25  # m of free space around the robot's bumper at the start
GOAL_CLEARANCE = 0.12  # m of free space around the bumper of a robot standing on the goal


@dataclass
class Layout:
    """One episode's arena: where the robot starts, the goal, and the obstacles in use.

    ``obstacles`` maps a mocap body name of the model (``post03``, ``box01``, ``wall07``) to
    its pose ``(x, y, yaw)``; the bodies not listed are parked below the floor.
    """

    robot_pose: tuple[float, float, float]  # x (m), y (m), heading (rad)
    goal: tuple[float, float]  # x, y (m)
    obstacles: dict[str, tuple[float, float, float]] = field(default_factory=dict)


def _point_segment_distance(px, py, ax, ay, bx, by) -> np.ndarray:
    """Distance from points (px, py) to segments (ax, ay)-(bx, by); arrays that broadcast."""
    abx, aby = bx - ax, by - ay
    t = np.clip(((px - ax) * abx + (py - ay) * aby) / np.maximum(abx * abx + aby * aby, 1e-12), 0.0, 1.0)
    return np.hypot(px - ax - t * abx, py - ay - t * aby)


def _segments_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance between 2D segments ``a`` and ``b``, each (..., 4) = (x0, y0, x1, y1), broadcast -> (...).

    The smallest of the four end-to-segment distances, or 0 where the segments cross.
    """
    a0x, a0y, a1x, a1y = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    b0x, b0y, b1x, b1y = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    d = np.minimum(np.minimum(_point_segment_distance(a0x, a0y, b0x, b0y, b1x, b1y),
                              _point_segment_distance(a1x, a1y, b0x, b0y, b1x, b1y)),
                   np.minimum(_point_segment_distance(b0x, b0y, a0x, a0y, a1x, a1y),
                              _point_segment_distance(b1x, b1y, a0x, a0y, a1x, a1y)))

    def side(ox, oy, px, py, qx, qy):  # sign of the cross product (p - o) x (q - o)
        return (px - ox) * (qy - oy) - (py - oy) * (qx - ox)

    crossing = ((side(a0x, a0y, a1x, a1y, b0x, b0y) * side(a0x, a0y, a1x, a1y, b1x, b1y) < 0)
                & (side(b0x, b0y, b1x, b1y, a0x, a0y) * side(b0x, b0y, b1x, b1y, a1x, a1y) < 0))
    return np.where(crossing, 0.0, d)


def capsule_clearance(candidates: np.ndarray, placed: np.ndarray) -> np.ndarray:
    """Smallest surface-to-surface gap between each candidate's capsules and the placed ones.

    Every shape is a set of 2D capsules ``(x0, y0, x1, y1, radius)`` (a post is a capsule of
    zero length; a box is its bounding circle; a wall is the segment along it, its radius
    half its thickness), so the gap is conservative: the true gap is never smaller.

    Args:
        candidates: (A, M, 5), A candidate poses of one shape made of M capsules.
        placed: (N, 5), the capsules placed so far.

    Returns:
        (A,) the gap in metres (inf when nothing is placed yet).
    """
    if len(placed) == 0:
        return np.full(len(candidates), np.inf)
    c = candidates[:, :, None, :]  # (A, M, 1, 5)
    p = placed[None, None, :, :]  # (1, 1, N, 5)
    if np.all(candidates[..., 0:2] == candidates[..., 2:4]):  # circles: one point-to-segment distance
        distance = _point_segment_distance(c[..., 0], c[..., 1], p[..., 0], p[..., 1], p[..., 2], p[..., 3])
    else:
        distance = _segments_distance(c[..., 0:4], p[..., 0:4])
    return (distance - c[..., 4] - p[..., 4]).min(axis=(1, 2))


def wall_clearance(candidates: np.ndarray, half_size: float = ARENA_HALF_SIZE) -> np.ndarray:
    """(A, M, 5) capsules -> (A,) the smallest gap between each candidate and the arena walls (m)."""
    ends = np.concatenate([candidates[..., 0:2], candidates[..., 2:4]], axis=-1)  # (A, M, 4)
    room = half_size - np.abs(ends)  # distance of each end's x and y to the nearest wall
    return (room.min(axis=-1) - candidates[..., 4]).min(axis=-1)


def obstacle_capsules(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    """Each obstacle body of the model (``post*``, ``box*``, ``wall*``) as a capsule in its own frame, (5,)."""
    capsules = {}
    for body in range(model.nbody):
        name = model.body(body).name
        if not name.startswith(("post", "box", "wall")):
            continue
        geom = model.body_geomadr[body]
        size = model.geom_size[geom]
        if model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_CYLINDER:
            capsules[name] = np.array([0.0, 0.0, 0.0, 0.0, size[0]])
        elif name.startswith("wall"):  # a thin box: the segment along its long side
            capsules[name] = np.array([-size[0], 0.0, size[0], 0.0, size[1]])
        else:  # a box: its bounding circle
            capsules[name] = np.array([0.0, 0.0, 0.0, 0.0, np.hypot(size[0], size[1])])
    return capsules


# A U-shaped dead end in its own frame (opening towards +x): (x, y, yaw) of its three walls,
# each 1 m long and 0.1 m thick; 0.8 m wide and about 0.95 m deep inside.
U_WALL_POSES = ((-0.45, 0.0, np.pi / 2), (0.0, 0.45, 0.0), (0.0, -0.45, 0.0))


def _place(local: np.ndarray, x: np.ndarray, y: np.ndarray, yaw: np.ndarray,
           part_poses: tuple[tuple[float, float, float], ...] | None = None) -> np.ndarray:
    """Capsules (M, 5) of a shape in its frame -> (A, M, 5) in the world, for A poses (x, y, yaw)."""
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    out = np.empty((len(x), len(local), 5))
    for k, capsule in enumerate(local):
        px, py, pyaw = part_poses[k] if part_poses else (0.0, 0.0, 0.0)
        # each capsule's ends in the shape's frame, then rotated and moved
        for end, (ex, ey) in enumerate(((capsule[0], capsule[1]), (capsule[2], capsule[3]))):
            lx = px + np.cos(pyaw) * ex - np.sin(pyaw) * ey
            ly = py + np.sin(pyaw) * ex + np.cos(pyaw) * ey
            out[:, k, 2 * end] = x + c[:, 0] * lx - s[:, 0] * ly
            out[:, k, 2 * end + 1] = y + s[:, 0] * lx + c[:, 0] * ly
        out[:, k, 4] = capsule[4]
    return out


def sample_layout(capsules: dict[str, np.ndarray], level: Level, rng: np.random.Generator,
                  attempts: int = 64) -> Layout:
    """Draw an episode's obstacles, start pose and goal with ``rng``; same generator state, same layout.

    ``capsules`` is :func:`obstacle_capsules` of the model: the obstacle pool to draw from.

    Obstacles are placed largest first (U-shapes, boxes, posts): each takes the first of
    ``attempts`` random poses that keeps ``level.min_gap`` to everything placed and to the
    arena walls, or is left out when none does (dense levels may place fewer than drawn).
    Then the robot's start and the goal are drawn the same way.
    """
    half = ARENA_HALF_SIZE
    posts = [f"post{k:02d}" for k in rng.permutation(16)]
    boxes = [f"box{k:02d}" for k in rng.permutation(6)]
    walls = [f"wall{k:02d}" for k in range(9)]
    n_u = int(rng.integers(level.u_shapes[0], level.u_shapes[1] + 1))
    n_boxes = int(rng.integers(level.boxes[0], level.boxes[1] + 1))
    n_posts = int(rng.integers(level.posts[0], level.posts[1] + 1))
    shapes: list[tuple[list[str], tuple | None]] = []
    shapes += [(walls[3 * k:3 * k + 3], U_WALL_POSES) for k in range(n_u)]
    shapes += [([name], None) for name in boxes[:n_boxes]]
    shapes += [([name], None) for name in posts[:n_posts]]

    placed = np.zeros((0, 5))
    obstacles: dict[str, tuple[float, float, float]] = {}
    for bodies, part_poses in shapes:
        x, y = rng.uniform(-half, half, size=(2, attempts))
        yaw = rng.uniform(-np.pi, np.pi, size=attempts)
        world = _place(np.stack([capsules[name] for name in bodies]), x, y, yaw, part_poses)
        ok = (capsule_clearance(world, placed) >= level.min_gap) & (wall_clearance(world) >= level.min_gap)
        if not ok.any():
            continue
        i = int(np.argmax(ok))
        placed = np.concatenate([placed, world[i]])
        for k, name in enumerate(bodies):
            px, py, pyaw = part_poses[k] if part_poses else (0.0, 0.0, 0.0)
            c, s = np.cos(yaw[i]), np.sin(yaw[i])
            obstacles[name] = (float(x[i] + c * px - s * py), float(y[i] + s * px + c * py), float(yaw[i] + pyaw))

    def free_points(clearance: float, count: int) -> np.ndarray:
        margin = ROBOT_RADIUS + clearance
        points = rng.uniform(-half + margin, half - margin, size=(count, 2))
        circles = np.concatenate([points, points, np.full((count, 1), ROBOT_RADIUS)], axis=1)[:, None, :]
        return points[capsule_clearance(circles, placed) >= clearance]

    for _ in range(100):  # a free start, then a free goal far enough from it
        starts = free_points(START_CLEARANCE, attempts)
        goals = free_points(GOAL_CLEARANCE, attempts)
        if len(starts) and len(goals):
            far = np.linalg.norm(goals - starts[0], axis=1) >= level.min_goal_distance
            if far.any():
                start, goal = starts[0], goals[int(np.argmax(far))]
                heading = float(rng.uniform(-np.pi, np.pi))
                return Layout((float(start[0]), float(start[1]), heading), (float(goal[0]), float(goal[1])), obstacles)
    raise RuntimeError(f"could not find a free start and goal for level {level.name!r}")


# ---- the robot ----------------------------------------------------------------------------
def wheel_speeds(linear_velocity: float, angular_velocity: float, wheel_separation: float,
                 wheel_radius: float) -> tuple[float, float]:
    """A differential drive's inverse kinematics: body (v m/s, w rad/s) -> (left, right) wheel rad/s.

    A wheel at lateral offset +-L/2 moves at v -+ w L/2 over the ground, so it turns at that
    speed over its radius r:  w_left = (v - w L/2) / r,  w_right = (v + w L/2) / r.
    """
    half = 0.5 * wheel_separation
    return (linear_velocity - angular_velocity * half) / wheel_radius, (linear_velocity + angular_velocity * half) / wheel_radius


def navigation_reward(previous_goal_distance, goal_distance, collision, reached_goal, obstacle_clearance=np.inf, *,
                      progress_reward_weight: float, step_reward: float, collision_reward: float,
                      goal_reward: float, proximity_reward: float = 0.0,
                      safety_margin: float = 0.15) -> dict[str, float | np.ndarray]:
    """The reward terms of one step; the reward is their sum.

    Works on one env's floats and bools, or on (N,) arrays of N envs (then each term is (N,)).

    Args:
        previous_goal_distance, goal_distance: robot-goal distance before and after the step (m).
        collision: the bumper touched an obstacle or a wall (the episode ends).
        reached_goal: the robot is within the goal radius without a collision (the episode ends).
        obstacle_clearance: the gap between the bumper and the nearest lidar hit after the step (m).

    Returns:
        ``{"progress": w_p (d_before - d_after), "step": step_reward,
        "collision": collision_reward or 0, "goal": goal_reward or 0,
        "proximity": proximity_reward * max(0, 1 - clearance / safety_margin)}``.
    """
    collision, reached_goal = np.asarray(collision, dtype=bool), np.asarray(reached_goal, dtype=bool)
    closeness = np.clip(1.0 - np.asarray(obstacle_clearance, dtype=np.float64) / safety_margin, 0.0, 1.0)
    terms = {
        "progress": progress_reward_weight * (np.asarray(previous_goal_distance) - np.asarray(goal_distance)),
        "step": np.full(collision.shape, step_reward),
        "collision": np.where(collision, collision_reward, 0.0),
        "goal": np.where(reached_goal & ~collision, goal_reward, 0.0),
        "proximity": proximity_reward * closeness,
    }
    return {name: float(value) if np.ndim(value) == 0 else value for name, value in terms.items()}


def free_distance_ahead(ranges: np.ndarray, lidar_range: float, robot_radius: float = ROBOT_RADIUS,
                        turn: np.ndarray | float = 0.0) -> np.ndarray:
    """How far N robots can drive straight ahead before their bumper touches something the lidar sees.

    Ray k points 360 k / R degrees counter-clockwise from straight ahead. A hit at range r on
    a ray at angle a lies at (r cos a, r sin a) in the robot's frame; driving straight, the
    bumper (a disc of ``robot_radius``) sweeps the strip |y| < radius and touches that point
    after x - sqrt(radius^2 - y^2) metres. Hits beside or behind the strip do not count.

    Args:
        ranges: (N, R) the rangefinders' readings (m; -1 or more than ``lidar_range``: no hit).
        lidar_range: the lidar's maximum range (m).
        turn: (N,) or a float: the heading (rad, counter-clockwise) to look along instead of
            straight ahead, as if the robot had already turned that far in place.

    Returns:
        (N,) metres, at least 0; ``lidar_range`` when nothing is in the way.
    """
    ranges = np.asarray(ranges, dtype=np.float64)
    angles = 2 * np.pi * np.arange(ranges.shape[-1]) / ranges.shape[-1] - np.asarray(turn, dtype=np.float64)[..., None]
    hit = (ranges >= 0) & (ranges <= lidar_range)
    ahead, side = ranges * np.cos(angles), ranges * np.sin(angles)
    in_path = hit & (ahead > 0) & (np.abs(side) < robot_radius)
    travel = ahead - np.sqrt(np.maximum(robot_radius ** 2 - side ** 2, 0.0))
    return np.clip(np.where(in_path, travel, lidar_range).min(axis=-1), 0.0, lidar_range)


def speed_limit(free_distance: np.ndarray, slowdown_distance: float, stop_distance: float = STOP_DISTANCE) -> np.ndarray:
    """The fraction (N,) of full forward speed allowed with ``free_distance`` (N,) metres free ahead.

    0 within ``stop_distance``, 1 beyond ``slowdown_distance``, linear between: the robot
    keeps a roughly constant time to contact as it closes in, as Nav2's collision monitor
    does in its "approach" mode.
    """
    return np.clip((free_distance - stop_distance) / (slowdown_distance - stop_distance), 0.0, 1.0)


def heading_from_quaternion(quat: np.ndarray) -> np.ndarray:
    """(..., 4) MuJoCo quaternions (w, x, y, z) -> (...) the yaw angle (rad) of the body's x axis."""
    w, x, y, z = np.moveaxis(np.asarray(quat), -1, 0)
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


class StallCounter:
    """How long each of N robots has stood (nearly) still: steps since it last moved ``STALL_DISTANCE``.

    A policy that sees only the present cannot tell "I just got here" from "I have been
    pushing against this wall for 20 s": the lidar, the goal and the (zero) speed read the
    same. This count is the one piece of memory the observation carries. It is kept from the
    robot's position alone, as a real robot would keep it from ``/odom``.

    ``reset(xy)`` starts counting from positions (N, 2) (all robots, or those in ``ids``);
    ``update(xy)`` takes the positions after a step; ``fraction()`` is (N,) the count over
    ``STALL_STEPS``, capped at 1.
    """

    def __init__(self, num_robots: int):
        self.anchor = np.zeros((num_robots, 2))  # where each robot last moved to (m)
        self.steps = np.zeros(num_robots, dtype=np.int64)

    def reset(self, xy: np.ndarray, ids: np.ndarray | slice = slice(None)) -> None:
        self.anchor[ids] = xy
        self.steps[ids] = 0

    def update(self, xy: np.ndarray) -> None:
        moved = np.linalg.norm(xy - self.anchor, axis=-1) > STALL_DISTANCE
        self.steps = np.where(moved, 0, self.steps + 1)
        self.anchor = np.where(moved[:, None], xy, self.anchor)

    def fraction(self) -> np.ndarray:
        return np.minimum(self.steps / STALL_STEPS, 1.0)


def navigation_observations(root_qpos: np.ndarray, root_qvel: np.ndarray, ranges: np.ndarray,
                            goals: np.ndarray, lidar_range: float, stalled: np.ndarray | None = None) -> np.ndarray:
    """The observations of N robots (see the table in :class:`DiffDriveNavEnv`).

    Args:
        root_qpos: (N, 7) the robots' free-joint positions (x, y, z, quaternion w, x, y, z).
        root_qvel: (N, 6) their free-joint velocities (linear in the world frame, angular in the body's).
        ranges: (N, R) the rangefinders' raw readings (m; -1 where nothing is hit).
        goals: (N, 2) the goals' x, y (m).
        lidar_range: the lidar's maximum range (m).
        stalled: (N,) :meth:`StallCounter.fraction`, in [0, 1], or None (an env without ``stall_input``).

    Returns:
        (N, R + 5) float32, (N, R + 6) with ``stalled``.
    """
    heading = heading_from_quaternion(root_qpos[:, 3:7])
    dx, dy = goals[:, 0] - root_qpos[:, 0], goals[:, 1] - root_qpos[:, 1]
    c, s = np.cos(heading), np.sin(heading)
    ahead, left = c * dx + s * dy, -s * dx + c * dy  # the goal in the robot's frame
    distance = np.hypot(dx, dy)
    safe = np.maximum(distance, 1e-9)
    bearing_cos = np.where(distance > 1e-9, ahead / safe, 1.0)
    bearing_sin = np.where(distance > 1e-9, left / safe, 0.0)
    forward_speed = np.clip(c * root_qvel[:, 0] + s * root_qvel[:, 1], -MAX_SPEED_OBS, MAX_SPEED_OBS)
    yaw_rate = np.clip(root_qvel[:, 5], -MAX_YAW_RATE_OBS, MAX_YAW_RATE_OBS)
    ranges = np.where((ranges < 0) | (ranges > lidar_range), lidar_range, ranges)  # -1: no hit
    extra = [] if stalled is None else [stalled]
    return np.concatenate([ranges / lidar_range, np.stack([distance, bearing_cos, bearing_sin, forward_speed,
                                                           yaw_rate, *extra], axis=1)], axis=1).astype(np.float32)


class DiffDriveNavEnv(MujocoFrameRendering, gym.Env):
    r"""
    ## Description
    A small differential-drive robot (about the size of a TurtleBot, 0.34 m wide) in a 6 m x
    6 m walled arena must drive to a goal without touching anything. It sees the world
    through a 2D lidar: a ring of 36 MuJoCo rangefinder sensors, one every 10 degrees, 0.19 m
    above the floor, read up to `lidar_range` metres. Obstacles (posts, boxes and, on the
    hard level, U-shaped dead ends) and the goal are placed at random every episode.

    The robot is simulated with its own dynamics, not as a point that slides: a free body
    with two driven wheels on hinge joints (velocity actuators, 0.3 N m torque limit, 0.05 m
    radius, 0.30 m apart), a passive caster behind them and a skid in front that only
    touches the floor if the robot pitches forward. Wheel-floor friction moves it, so it
    accelerates, skids a little in hard turns and stops when the wheels stop.

    ## Action Space
    The action space is a `Box(-1, 1, (2,), float32)`: a velocity command, as `/cmd_vel`
    gives a ROS robot, scaled to [-1, 1]. It is mapped to wheel speeds by the drive's inverse
    kinematics (see `wheel_speeds`), which the wheels' velocity servos then track.

    | Num | Action                                         | Min | Max | Unit after scaling                 |
    |-----|------------------------------------------------|-----|-----|------------------------------------|
    | 0   | linear velocity v: times `max_linear_speed` forward, `max_reverse_speed` backward | -1 | 1 | m/s (forward is positive) |
    | 1   | angular velocity w, times `max_angular_speed`  | -1  | 1   | rad/s (counter-clockwise positive) |

    Actions outside [-1, 1] are clipped; an action of the wrong shape raises a `ValueError`.

    A speed limiter sits between the action and the wheels, as the safety layer of a real
    robot does (the "approach" mode of ROS 2 Nav2's collision monitor): the forward speed is
    capped at `max_linear_speed` x `speed_limit(free distance ahead)`, full beyond
    `slowdown_distance`, zero within `STOP_DISTANCE` (0.02 m), linear between. The free distance
    ahead (`free_distance_ahead`) is how far the bumper can drive before it touches a lidar hit,
    the smaller of straight ahead and along the heading that the commanded turn reaches in
    `TURN_LOOKAHEAD` (0.3 s). Turning and reverse are not limited. `slowdown_distance=0`
    switches it off.

    Reverse is slow by default (0.1 m/s against 0.5 m/s forward), as on a robot whose sensors
    and bumper face forward: with full-speed reverse allowed, PPO may learn to drive backwards,
    because nothing in the reward says which way is the front.

    ## Observation Space
    The observation is a `Box(low, high, (41,), float32)` with these bounds (`(42,)` with
    `stall_input=True`):

    | Num   | Observation                                                          | Min  | Max  | Unit  |
    |-------|----------------------------------------------------------------------|------|------|-------|
    | 0-35  | lidar range of ray k / `lidar_range`; ray k points 10 k degrees counter-clockwise from straight ahead; 1 when nothing is within range | 0 | 1 | - |
    | 36    | distance from the robot's centre to the goal                         | 0    | 9    | m     |
    | 37    | cos of the goal's bearing in the robot's frame (1: straight ahead)   | -1   | 1    | -     |
    | 38    | sin of the goal's bearing (positive: the goal is to the left)        | -1   | 1    | -     |
    | 39    | the robot's forward velocity (clipped)                               | -2   | 2    | m/s   |
    | 40    | the robot's yaw rate (clipped)                                       | -10  | 10   | rad/s |
    | 41    | only with `stall_input=True`: steps since the robot last moved 0.1 m, / 30, capped at 1 | 0 | 1 | - |

    Ranges are measured from the robot's centre, so the robot touches something when a ray
    reads about 0.17 m (0.0425 of the default 4 m range). Entries 0-35 are `/scan`, 36-38
    come from the goal and the robot's pose (`/odom` plus the goal), 39-40 are `/odom`'s twist,
    and 41 (with `stall_input=True`) is counted from `/odom`'s position (see `StallCounter`).
    Without 41, a robot that stands still in a dead end sees the same observation step after
    step, and a policy with no memory repeats the same action forever.
    The bearing is given as cos and sin so that it has no jump at +-180 degrees.

    ## Rewards
    The reward of a step is the sum of five terms (see `navigation_reward`):

    - *progress*: `progress_reward_weight` x (goal distance before the step - after it): the
      metres gained toward the goal; negative when the robot moves away.
    - *step*: `step_reward` every step (negative: a small cost of time).
    - *collision*: `collision_reward` when the bumper touches an obstacle or a wall (negative;
      the episode ends).
    - *goal*: `goal_reward` when the robot's centre is within `goal_radius` of the goal
      without a collision (the episode ends).
    - *proximity*: `proximity_reward` x max(0, 1 - clearance / `safety_margin`), where the
      clearance is the gap between the bumper and the nearest lidar hit: a warning that
      grows from 0 at `safety_margin` metres to `proximity_reward` at contact.

    `info` holds each term (`reward_progress`, `reward_step`, `reward_collision`,
    `reward_goal`, `reward_proximity`), `goal_distance` (m), `collision`, `is_success`
    (the goal was reached) and `speed_limit` (the fraction of `max_linear_speed` that the
    limiter allowed in the step; 1 with no limiter).

    ## Starting State
    Each reset draws a layout with `self.np_random` (see `sample_layout` and `LEVELS`):
    obstacles at random poses, at least `min_gap` apart from each other and the walls; the
    robot at rest at a random free position (0.25 m of free space around its bumper) with a
    random heading; the goal at a random free position at least `min_goal_distance` from the
    start. The same seed gives the same layouts and, with the same actions, the same
    trajectory. `reset(options={"layout": Layout(...)})` uses a given layout instead.

    | level       | posts | boxes | U-shaped dead ends | min gap                 | min goal distance | steps |
    |-------------|-------|-------|--------------------|-------------------------|-------------------|-------|
    | `"default"` | 3-6   | 1-2   | 0                  | 0.6 m (1.8 robot widths) | 1.5 m            | 300   |
    | `"hard"`    | 10-14 | 3-5   | 2-3                | 0.51 m (1.5 robot widths)| 2.5 m            | 400   |

    (Counts are drawn; an obstacle with no free place left is left out: on the hard level
    about 10 of the posts and boxes fit, 7-13 over 200 seeds, beside the dead ends.)

    The physics runs at 0.025 s per step, `frame_skip` = 4 physics steps per env step (10 Hz).

    ## Episode End
    ### Termination
    The episode ends when the robot touches an obstacle or a wall (a collision) or reaches
    the goal.

    ### Truncation
    The episode is cut off after `max_episode_steps` steps (300 on the default level, 400 on
    the hard one, unless given).

    ## Arguments
    ```python
    import gymnasium as gym
    import rlcourse
    env = gym.make("rlcourse/DiffDriveNav-v0", level="hard", render_mode="rgb_array")
    ```

    | Parameter                | Type          | Default     | Description                                                     |
    |--------------------------|---------------|-------------|-----------------------------------------------------------------|
    | `level`                  | **str**       | `"default"` | `"default"` (sparse obstacles) or `"hard"` (clutter, narrow gaps, dead ends) |
    | `max_episode_steps`      | **int\|None** | `None`      | truncation; None: the level's (300 or 400)                      |
    | `progress_reward_weight` | **float**     | `5.0`       | reward per metre gained toward the goal                         |
    | `step_reward`            | **float**     | `-0.01`     | reward every step                                               |
    | `collision_reward`       | **float**     | `-5.0`      | reward on a collision (ends the episode)                        |
    | `goal_reward`            | **float**     | `5.0`       | reward on reaching the goal (ends the episode)                  |
    | `proximity_reward`       | **float**     | `-0.2`      | reward per step at contact distance (0 beyond `safety_margin`)  |
    | `safety_margin`          | **float**     | `0.15`      | m between bumper and obstacle where the proximity term starts   |
    | `goal_radius`            | **float**     | `0.3`       | m; the goal is reached when the robot's centre is this close    |
    | `max_linear_speed`       | **float**     | `0.5`       | m/s for action[0] = 1                                           |
    | `max_reverse_speed`      | **float**     | `0.1`       | m/s backward for action[0] = -1                                 |
    | `slowdown_distance`      | **float**     | `0.3`       | m free ahead below which the speed limiter slows the robot; 0: off |
    | `max_angular_speed`      | **float**     | `2.0`       | rad/s for action[1] = 1                                         |
    | `lidar_range`            | **float**     | `4.0`       | m; longer readings are reported as this                         |
    | `frame_skip`             | **int**       | `4`         | physics steps (0.025 s each) per env step                       |
    | `stall_input`            | **bool**      | `False`     | add observation 41, the steps since the robot last moved (see `StallCounter`) |
    | `render_mode`            | **str\|None** | `None`      | `"rgb_array"` renders `camera` (shadows off, for CPU speed)     |
    | `camera`                 | **str**       | `"top"`     | `"top"` (the whole arena from above) or `"chase"` (behind the robot) |
    | `width`, `height`        | **int**       | `480`       | frame size in pixels (at most 640)                              |
    | `show_lidar`             | **bool**      | `True`      | draw the rangefinders' rays in rendered frames                  |

    ## Reset options
    `reset(options={"layout": Layout(...)})` starts the episode on that layout instead of a drawn
    one; any other option is an error.

    ## Version History
    * v0: initial version, 41 observations.
    * v0, `stall_input=True` (added with lesson 04's hard level): observation 41, the steps since the
      robot last moved 0.1 m; without the argument the observation is as before.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": int(round(1 / CONTROL_DT))}

    def __init__(self, level: str = "default", max_episode_steps: int | None = None, *,
                 progress_reward_weight: float = 5.0, step_reward: float = -0.01, collision_reward: float = -5.0,
                 goal_reward: float = 5.0, proximity_reward: float = -0.2, safety_margin: float = 0.15,
                 goal_radius: float = 0.3, max_linear_speed: float = 0.5,
                 max_reverse_speed: float = 0.1, slowdown_distance: float = 0.3,
                 max_angular_speed: float = 2.0, lidar_range: float = 4.0, frame_skip: int = 4,
                 stall_input: bool = False, render_mode: str | None = None, camera: str = "top",
                 width: int = 480, height: int = 480, show_lidar: bool = True):
        if level not in LEVELS:
            raise ValueError(f"level must be one of {sorted(LEVELS)}, got {level!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if frame_skip < 1:
            raise ValueError(f"frame_skip must be at least 1, got {frame_skip}")
        self.level = LEVELS[level]
        self.max_episode_steps = int(max_episode_steps or self.level.max_episode_steps)
        self.reward_weights = dict(progress_reward_weight=progress_reward_weight, step_reward=step_reward,
                                   collision_reward=collision_reward, goal_reward=goal_reward,
                                   proximity_reward=proximity_reward, safety_margin=safety_margin)
        self.goal_radius = float(goal_radius)
        self.max_linear_speed = float(max_linear_speed)
        self.max_reverse_speed = float(max_reverse_speed)
        if slowdown_distance != 0 and slowdown_distance <= STOP_DISTANCE:
            raise ValueError(f"slowdown_distance must be 0 (no speed limiter) or more than {STOP_DISTANCE} m, "
                             f"got {slowdown_distance}")
        self.slowdown_distance = float(slowdown_distance)
        self.max_angular_speed = float(max_angular_speed)
        self.lidar_range = float(lidar_range)
        self.frame_skip = int(frame_skip)
        self.stall_input = bool(stall_input)
        self.render_mode, self.camera, self.width, self.height = render_mode, camera, int(width), int(height)
        self._scene_option = mujoco.MjvOption()
        self._scene_option.flags[mujoco.mjtVisFlag.mjVIS_RANGEFINDER] = bool(show_lidar)

        self.model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
        self.data = mujoco.MjData(self.model)
        model = self.model
        self.dt = model.opt.timestep * self.frame_skip
        rangefinders = np.flatnonzero(model.sensor_type == mujoco.mjtSensor.mjSENS_RANGEFINDER)
        self.num_rays = len(rangefinders)
        if self.num_rays != NUM_RAYS:
            raise RuntimeError(f"{MODEL_PATH.name} has {self.num_rays} rangefinders; the observation layout expects {NUM_RAYS}")
        self._lidar_adr = model.sensor_adr[rangefinders]
        self._contact_adr = int(model.sensor_adr[model.sensor("bumper_contacts").id])
        self._lidar_sites = model.sensor_objid[rangefinders]
        self._robot_qpos = model.jnt_qposadr[model.joint("root").id]
        self._robot_qvel = model.jnt_dofadr[model.joint("root").id]
        self._goal_mocap = model.body("goal").mocapid[0]
        self._obstacle_mocap = {model.body(b).name: model.body(b).mocapid[0] for b in range(model.nbody)
                                if model.body_mocapid[b] >= 0 and model.body(b).name != "goal"}
        self._parked = np.array([0.0, 0.0, -10.0])  # below the floor: out of sight, out of the lidar's plane
        self._obstacle_z = {name: float(model.geom_size[model.body(name).geomadr[0]][-1])
                            for name in self._obstacle_mocap}
        self._capsules = obstacle_capsules(model)
        self.wheel_radius = float(model.geom("left_wheel").size[0])
        self.wheel_separation = float(model.body("left_wheel").pos[1] - model.body("right_wheel").pos[1])
        model.site_size[model.site("goal").id][0] = self.goal_radius

        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        extra_low, extra_high = ([0.0], [1.0]) if self.stall_input else ([], [])
        low = np.concatenate([np.zeros(self.num_rays), [0.0, -1.0, -1.0, -MAX_SPEED_OBS, -MAX_YAW_RATE_OBS],
                              extra_low])
        high = np.concatenate([np.ones(self.num_rays), [MAX_GOAL_DISTANCE, 1.0, 1.0, MAX_SPEED_OBS, MAX_YAW_RATE_OBS],
                               extra_high])
        self.observation_space = spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)

        self.layout: Layout | None = None
        self._steps = 0
        self._goal_distance = 0.0
        self._stall = StallCounter(1)
        self._video = None  # the renderer (MujocoFrameRendering), made on the first render()

    # -- state ------------------------------------------------------------------------------
    def robot_pose(self) -> np.ndarray:
        """(x, y, heading): the robot's centre (m) and heading (rad) now."""
        qpos = self.data.qpos[self._robot_qpos:self._robot_qpos + 7]
        return np.array([qpos[0], qpos[1], heading_from_quaternion(qpos[3:7])])

    def lidar_ranges(self) -> np.ndarray:
        """(num_rays,) the rangefinders' readings in metres, capped at ``lidar_range``."""
        ranges = self.data.sensordata[self._lidar_adr].copy()
        ranges[(ranges < 0) | (ranges > self.lidar_range)] = self.lidar_range  # -1: no hit
        return ranges

    def lidar_rays(self) -> tuple[np.ndarray, np.ndarray]:
        """The rays as the lidar casts them now: origins (num_rays, 3) and end points (num_rays, 3), in metres.

        Each ray ends where it hit something, or at ``lidar_range`` when it hit nothing.
        """
        sites = self._lidar_sites
        origins = self.data.site_xpos[sites].copy()
        directions = self.data.site_xmat[sites].reshape(-1, 3, 3)[:, :, 2]  # a rangefinder looks along its site's z
        return origins, origins + self.lidar_ranges()[:, None] * directions

    def _observations(self, qpos: np.ndarray, qvel: np.ndarray, sensordata: np.ndarray,
                      goals: np.ndarray, stalled: np.ndarray) -> np.ndarray:
        """(N, nq), (N, nv), (N, nsensordata) of N simulations, (N, 2) goals, (N,) stalled fractions
        -> (N, obs size) observations (``stalled`` is left out without ``stall_input``)."""
        return navigation_observations(qpos[:, self._robot_qpos:self._robot_qpos + 7],
                                       qvel[:, self._robot_qvel:self._robot_qvel + 6],
                                       sensordata[:, self._lidar_adr], goals, self.lidar_range,
                                       stalled if self.stall_input else None)

    def _xy(self, qpos: np.ndarray) -> np.ndarray:
        """(N, nq) -> (N, 2) the robots' positions (m)."""
        return qpos[:, self._robot_qpos:self._robot_qpos + 2]

    def _observation(self) -> np.ndarray:
        return self._observations(self.data.qpos[None], self.data.qvel[None], self.data.sensordata[None],
                                  np.asarray(self.layout.goal)[None], self._stall.fraction())[0]

    def _collided(self, sensordata: np.ndarray) -> np.ndarray:
        # The bitmasks let the bumper touch only obstacles and walls: any bumper contact is a collision.
        return sensordata[..., self._contact_adr] > 0

    def _outcomes(self, obs: np.ndarray, previous_goal_distance: np.ndarray, sensordata: np.ndarray,
                  steps: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Reward, terminated, truncated and info of N envs after a step, each (N,), from their new observations (N, D)."""
        distance = obs[:, GOAL_DISTANCE].astype(np.float64)
        collision = self._collided(sensordata)
        success = (distance <= self.goal_radius) & ~collision
        clearance = obs[:, LIDAR].min(axis=1).astype(np.float64) * self.lidar_range - ROBOT_RADIUS
        terms = navigation_reward(previous_goal_distance, distance, collision, success, clearance,
                                  **self.reward_weights)
        terminated = collision | success
        truncated = ~terminated & (steps >= self.max_episode_steps)
        info = {f"reward_{name}": value for name, value in terms.items()}
        info.update(goal_distance=distance, collision=collision, is_success=success)
        return sum(terms.values()), terminated, truncated, info

    def _wheel_commands(self, actions: np.ndarray, sensordata: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 2) actions (v, w) in [-1, 1] (clipped), (N, nsensordata) -> (N, 2) wheel speed commands in rad/s,
        and (N,) the fraction of full forward speed that the limiter allows (1 with no limiter).

        With ``slowdown_distance`` > 0 the forward speed is capped at ``max_linear_speed`` x
        :func:`speed_limit` of the free distance ahead (see :func:`free_distance_ahead`): the
        smaller of the distance straight ahead and the distance along the heading that the
        commanded turn reaches in ``TURN_LOOKAHEAD`` seconds.
        """
        v, w = np.moveaxis(np.clip(actions, -1.0, 1.0), -1, 0)
        limit = np.ones(v.shape)
        if self.slowdown_distance > 0:
            ranges = sensordata[:, self._lidar_adr]
            free = np.minimum(free_distance_ahead(ranges, self.lidar_range),
                              free_distance_ahead(ranges, self.lidar_range,
                                                  turn=w * self.max_angular_speed * TURN_LOOKAHEAD))
            limit = speed_limit(free, self.slowdown_distance)
        v = v * np.where(v >= 0, self.max_linear_speed * limit, self.max_reverse_speed)
        left, right = wheel_speeds(v, w * self.max_angular_speed, self.wheel_separation,
                                   self.wheel_radius)
        return np.stack([left, right], axis=-1), limit

    def _layout_state(self, layout: Layout) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A layout as (mocap_pos (nmocap, 3), mocap_quat (nmocap, 4), root qpos (7,)) of the model."""
        mocap_pos = np.zeros((self.model.nmocap, 3))
        mocap_quat = np.tile([1.0, 0.0, 0.0, 0.0], (self.model.nmocap, 1))
        for name, mocap in self._obstacle_mocap.items():
            if name in layout.obstacles:
                x, y, yaw = layout.obstacles[name]
                mocap_pos[mocap] = (x, y, self._obstacle_z[name])
                mocap_quat[mocap] = (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
            else:
                mocap_pos[mocap] = self._parked
        mocap_pos[self._goal_mocap] = (layout.goal[0], layout.goal[1], 0.0)
        x, y, heading = layout.robot_pose
        root = np.array([x, y, 0.0, np.cos(heading / 2), 0.0, 0.0, np.sin(heading / 2)])
        return mocap_pos, mocap_quat, root

    def _apply_layout(self, layout: Layout) -> None:
        model, data = self.model, self.data
        mujoco.mj_resetData(model, data)
        data.mocap_pos[:], data.mocap_quat[:], data.qpos[self._robot_qpos:self._robot_qpos + 7] = \
            self._layout_state(layout)
        mujoco.mj_forward(model, data)

    # -- Gymnasium API ----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        layout = checked_reset_options(options, type(self).__name__, {"layout": Layout}).get("layout")
        self.layout = layout if layout is not None else sample_layout(self._capsules, self.level, self.np_random)
        self._apply_layout(self.layout)
        self._steps = 0
        self._stall.reset(self._xy(self.data.qpos[None]))
        obs = self._observation()
        self._goal_distance = float(obs[GOAL_DISTANCE])
        return obs, {"goal_distance": self._goal_distance}

    def step(self, action):
        if self.layout is None:
            raise RuntimeError("call reset() before step()")
        action = checked_action(action, self.action_space, "(v, w)")
        commands, limit = self._wheel_commands(action[None], self.data.sensordata[None])
        self.data.ctrl[:] = commands[0]

        # Rangefinders cost as much as the rest of a physics step: skip them in the substeps,
        # then compute them once. mj_forward also matters for correctness: after mj_step the
        # sensors (and contacts) describe the state *before* the last integration step.
        self.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_SENSOR
        mujoco.mj_step(self.model, self.data, nstep=self.frame_skip)
        self.model.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        mujoco.mj_forward(self.model, self.data)
        self._steps += 1
        self._stall.update(self._xy(self.data.qpos[None]))

        obs = self._observation()
        reward, terminated, truncated, info = self._outcomes(obs[None], np.array([self._goal_distance]),
                                                             self.data.sensordata[None], np.array([self._steps]))
        self._goal_distance = float(info["goal_distance"][0])
        info["speed_limit"] = limit
        info = {name: value[0].item() for name, value in info.items()}
        return obs, float(reward[0]), bool(terminated[0]), bool(truncated[0]), info

    @property
    def _started(self) -> bool:
        return self.layout is not None


class DiffDriveNavVectorEnv(BatchedVectorEnv):
    """``num_envs`` DiffDriveNav envs stepped together by ``mujoco.batch.Batch`` on ``nthread`` threads.

    Each sub-env is exactly a :class:`DiffDriveNavEnv` made with the same keyword arguments:
    the same model, layouts, reward and observation. ``reset(seed=s)`` seeds sub-env i with
    ``s + i``, so it draws the layouts that ``DiffDriveNavEnv().reset(seed=s + i)`` draws and,
    given the same actions, follows the same trajectory. The physics of all sub-envs runs in
    MuJoCo's C threads, outside the Python interpreter; the observations, rewards and resets
    are computed for all sub-envs at once with numpy.

    Autoreset is same-step (``gymnasium.vector.AutoresetMode.SAME_STEP``): when a sub-env's
    episode ends, ``step`` returns the first observation of its next episode, and
    ``info["final_obs"]`` and ``info["final_info"]`` hold the last observation and info of
    the one that ended (masks ``info["_final_obs"]``, ``info["final_info"]["_is_success"]``...),
    and the top-level ``info`` holds the new episode's reset info there (its ``goal_distance``;
    the other keys zero, with masks such as ``info["_collision"]`` False), as Gymnasium's
    ``SyncVectorEnv`` does.

    Args:
        num_envs: how many envs.
        nthread: threads for the physics (0: one per CPU core).
        **env_kwargs: :class:`DiffDriveNavEnv`'s keyword arguments (``level``, reward
            weights, ...), except rendering ones; render with a single env.
    """

    _VIEWS = ("_disable", "_qpos", "_qvel", "_ctrl", "_mocap_pos", "_mocap_quat", "_sensordata")
    _EXPANDED = ("opt.disableflags",)

    def __init__(self, num_envs: int = 16, nthread: int = 0, **env_kwargs):
        super().__init__(DiffDriveNavEnv, num_envs, nthread, env_kwargs)
        self._bind_fields()
        self.layouts: list[Layout] = []
        self._goals = np.zeros((self.num_envs, 2))
        self._goal_distance = np.zeros(self.num_envs)
        self._steps = np.zeros(self.num_envs, dtype=np.int64)
        self._stall = StallCounter(self.num_envs)

    def _bind_fields(self) -> None:
        """Live views of the batch: the per-env disable flags (sensors off between frames) and the fields the env uses."""
        self._disable = self.batch.expand("opt.disableflags")
        for name in self._VIEWS[1:]:
            setattr(self, name, self.batch.bind(name[1:]))

    def _reset_envs(self, ids: np.ndarray) -> None:
        """Draw new layouts for sub-envs ``ids`` (each with its own generator) and put them in place."""
        self.batch.reset(ids, stage=mujoco.mjtStage.mjSTAGE_NONE)
        root = self.env._robot_qpos
        for i in ids:
            layout = sample_layout(self.env._capsules, self.env.level, self._rngs[i])
            self.layouts[i] = layout
            self._mocap_pos[i], self._mocap_quat[i], self._qpos[i, root:root + 7] = self.env._layout_state(layout)
            self._goals[i] = layout.goal
        self.batch.forward(ids)
        self._steps[ids] = 0
        self._stall.reset(self.env._xy(self._qpos[ids]), ids)

    def _observations(self, ids: np.ndarray | slice = slice(None)) -> np.ndarray:
        """(len(ids), D) observations of sub-envs ``ids`` at their current state."""
        return self.env._observations(self._qpos[ids], self._qvel[ids], self._sensordata[ids], self._goals[ids],
                                      self._stall.fraction()[ids])

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        self._check_reset_options(options)
        self._seed_generators(seed)
        self.layouts = [None] * self.num_envs
        self._reset_envs(np.arange(self.num_envs))
        ids = np.arange(self.num_envs)
        obs = self._observations()
        info = self._reset_info(ids, obs)
        self._goal_distance = info["goal_distance"].copy()
        return obs, info

    def _reset_info(self, ids: np.ndarray, observations: np.ndarray) -> dict[str, np.ndarray]:
        """``{"goal_distance": (len(ids),)}`` at the start, as ``DiffDriveNavEnv.reset`` reports."""
        return {"goal_distance": observations[:, GOAL_DISTANCE].astype(np.float64)}

    def step(self, actions):
        if not self.layouts:
            raise RuntimeError("call reset() before step()")
        actions = checked_action(actions, self.action_space, "one (v, w) per env")
        self._ctrl[:], limit = self.env._wheel_commands(actions, self._sensordata)
        # As in DiffDriveNavEnv.step: no rangefinders in the substeps, then once at the new state.
        sensor_bit = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        self._disable[:] = self._disable.astype(np.int64) | sensor_bit
        self.batch.step(nstep=self.env.frame_skip)
        self._disable[:] = self._disable.astype(np.int64) & ~sensor_bit
        self.batch.forward(stage=mujoco.mjtStage.mjSTAGE_POS)
        self._steps += 1
        self._stall.update(self.env._xy(self._qpos))

        obs = self._observations()
        reward, terminated, truncated, info = self.env._outcomes(obs, self._goal_distance, self._sensordata,
                                                                 self._steps)
        self._goal_distance = info["goal_distance"].copy()
        info["speed_limit"] = limit
        restarted = self._autoreset(obs, info, terminated | truncated)
        self._goal_distance[restarted] = info["goal_distance"][restarted]
        return obs, reward, terminated, truncated, info

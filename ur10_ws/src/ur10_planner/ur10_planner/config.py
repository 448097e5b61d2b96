"""Settings of the planner node as a frozen dataclass, validated without ROS.

:data:`PLANNER_PARAMETERS` describes every parameter once; the node
(:mod:`ur10_planner.planner_node`) declares them from it and calls :func:`build_config` on
their values, as the scenario loader and the unit tests do on plain mappings. Also here:
turning a goal given as position + quaternion or position + Euler angles into a pose, timing
a segment by the configured duration or limits, and checking that a path is reachable.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ur10_kinematics import (
    closest_inverse_kinematics,
    closest_inverse_kinematics_along,
    EULER_CONVENTIONS,
    get_model,
    KinematicsError,
    pose_from_position_and_orientation,
    UnreachablePathError,
    UnreachablePoseError,
)
from ur10_planner.errors import InvalidConfigError, UnreachableGoalError
from ur10_planner.plan import CartesianPlan
from ur10_planner.segment import as_pose, CartesianSegment
from ur10_ros.params import (
    hardware_id_param,
    model_param,
    Param,
    ParameterError,
    ParameterSchema,
)

PLANNER_PARAMETERS = ParameterSchema('planner_node', 'ur10_planner', [
    model_param('joint_states'),
    Param('frame_id', 'base', '', 'frame of the published poses and of goal_position (the DH '
          "base frame, UR's 'base'; goal_pose may also use 'base_link')"),
    hardware_id_param('planned for'),
    Param('rate_hz', 100.0, 'Hz', 'publishing rate of desired_pose / desired_twist; keep it '
          "well above 1 / the controller's desired_timeout", low=1.0, high=2000.0),
    Param('goal_position', (), 'm', 'goal [x, y, z] in frame_id; unset: wait for goal_pose '
          'messages', kind='float[]', lengths=(0, 3)),
    Param('goal_orientation_xyzw', (), '', 'goal orientation as a unit quaternion [x, y, z, w] '
          '(or give goal_euler)', kind='float[]', lengths=(0, 4)),
    Param('goal_euler', (), 'rad', 'goal orientation as three Euler angles in '
          'goal_euler_convention (or give goal_orientation_xyzw)', kind='float[]',
          lengths=(0, 3)),
    Param('goal_euler_convention', 'xyz_intrinsic', '', "'xyz_intrinsic': R = Rx Ry Rz "
          "(CoppeliaSim, the report's X0 / Xf); 'rpy': R = Rz(yaw) Ry(pitch) Rx(roll)",
          choices=EULER_CONVENTIONS),
    Param('duration', 0.0, 's', 'duration of each move; 0: the shortest within the limits',
          low=0.0, high=3600.0),
    Param('max_linear_speed', 0.25, 'm/s', 'peak tool speed of a limit-timed move (0: none)',
          low=0.0, high=10.0),
    Param('max_angular_speed', 0.5, 'rad/s', 'peak tool angular speed (0: none)', low=0.0,
          high=20.0),
    Param('max_linear_acceleration', 0.5, 'm/s^2', 'peak tool acceleration (0: none)',
          low=0.0, high=100.0),
    Param('max_angular_acceleration', 1.0, 'rad/s^2', 'peak tool angular acceleration '
          '(0: none)', low=0.0, high=200.0),
    Param('min_duration', 0.5, 's', 'shortest limit-timed move', low=0.0, high=3600.0),
    Param('start_delay', 0.0, 's', 'wait after the first joint_states before the parameter '
          'goal starts', low=0.0, high=3600.0),
    Param('exit_when_done', False, '', 'exit when the motion is done (after hold_time)'),
    Param('hold_time', 1.0, 's', 'final pose held this long before exit_when_done exits',
          low=0.0, high=3600.0),
    Param('path_samples', 100, '', 'poses per segment in planned_path', low=2, high=100000),
    Param('reachability_samples', 50, '', 'IK checks along each new segment (0: the goal '
          'only)', low=0, high=100000),
    Param('wait_for_subscribers', 0, '', 'the parameter goal starts only when desired_pose and '
          'desired_twist have this many subscribers (0: do not wait)', low=0, high=100),
    Param('lockstep', False, '', 'deterministic mode (with use_sim_time and sim_node '
          'lockstep): samples on a grid of 1 / rate_hz from the first joint state, published '
          'up to two periods ahead of each joint state, instead of the rate_hz timer'),
])
"""Every planner_node parameter: the node declares these, :func:`build_config` parses them."""


@dataclass(frozen=True)
class PlannerConfig:
    """Validated planner node settings (SI units, rad), as :func:`build_config` returns them.

    Every attribute but ``goal_T_base_tool`` is the planner_node parameter of its name; their
    meanings, units, ranges and defaults are in :data:`PLANNER_PARAMETERS`.

    Attributes:
        goal_T_base_tool: (4, 4) goal tool pose in ``frame_id`` (m) from goal_position and
            goal_orientation_xyzw / goal_euler; None: the node waits for goal_pose messages.
    """

    model: str
    frame_id: str
    hardware_id: str
    rate_hz: float
    goal_T_base_tool: NDArray[np.float64] | None = field(compare=False)
    duration: float
    max_linear_speed: float
    max_angular_speed: float
    max_linear_acceleration: float
    max_angular_acceleration: float
    min_duration: float
    start_delay: float
    exit_when_done: bool
    hold_time: float
    path_samples: int
    reachability_samples: int
    wait_for_subscribers: int
    lockstep: bool

    def limits(self) -> dict[str, float | None]:
        """Return the limits as keyword arguments of CartesianSegment.with_limits (0 -> None)."""
        return {
            'max_linear_speed': self.max_linear_speed or None,
            'max_angular_speed': self.max_angular_speed or None,
            'max_linear_acceleration': self.max_linear_acceleration or None,
            'max_angular_acceleration': self.max_angular_acceleration or None,
            'min_duration': self.min_duration,
        }


def goal_pose_from_values(position: Sequence[float], orientation_xyzw: Sequence[float] = (),
                          euler: Sequence[float] = (),
                          euler_convention: str = 'xyz_intrinsic') -> NDArray[np.float64]:
    """Return the (4, 4) goal pose from a position and ONE of a quaternion or Euler angles.

    The parameters goal_position, goal_orientation_xyzw, goal_euler and
    goal_euler_convention, read by
    :func:`ur10_kinematics.rotations.pose_from_position_and_orientation`.

    Args:
        position: [x, y, z] (m, base frame).
        orientation_xyzw: [x, y, z, w] unit quaternion (normalized when within 1e-3 of unit).
        euler: three angles (rad) in ``euler_convention``.
        euler_convention: ``'xyz_intrinsic'`` (R = Rx Ry Rz, CoppeliaSim, the report's X0 /
            Xf) or ``'rpy'`` (R = Rz(yaw) Ry(pitch) Rx(roll), goal_euler = [roll, pitch,
            yaw], ROS / URDF).

    Raises:
        InvalidConfigError: wrong lengths, NaN, zero or non-unit quaternion, both or neither
            orientation given, or an unknown convention.
    """
    try:
        return pose_from_position_and_orientation(position, orientation_xyzw, euler,
                                                  euler_convention, prefix='goal_')
    except KinematicsError as err:
        raise InvalidConfigError(str(err)) from err


def build_config(params: Mapping[str, Any]) -> PlannerConfig:
    """Return the validated :class:`PlannerConfig` of a parameter-name -> value mapping.

    Values are checked by :data:`PLANNER_PARAMETERS` (missing names take their defaults; an
    unset goal means the node waits for goal_pose messages), then for consistency.

    Raises:
        InvalidConfigError: an unknown name, a value of the wrong type or out of range, an
            inconsistent goal, or a goal no joint configuration of the model reaches.
    """
    try:
        v = PLANNER_PARAMETERS.parse({k: val for k, val in params.items() if val is not None})
    except ParameterError as err:
        raise InvalidConfigError(str(err)) from err
    if not v['frame_id']:
        raise InvalidConfigError('frame_id must not be empty')
    position, quat, euler = v['goal_position'], v['goal_orientation_xyzw'], v['goal_euler']
    goal: NDArray[np.float64] | None = None
    if position:
        goal = goal_pose_from_values(position, quat, euler, v['goal_euler_convention'])
        try:
            closest_inverse_kinematics(goal, np.zeros(6), get_model(v['model']))
        except UnreachablePoseError as err:
            raise InvalidConfigError(f'goal is unreachable: {err}') from err
    elif quat or euler:
        raise InvalidConfigError('goal orientation is set but goal_position is not')
    fields = set(PlannerConfig.__dataclass_fields__)
    cfg = PlannerConfig(goal_T_base_tool=goal, **{k: val for k, val in v.items() if k in fields})
    linear_limited = bool(cfg.max_linear_speed or cfg.max_linear_acceleration)
    angular_limited = bool(cfg.max_angular_speed or cfg.max_angular_acceleration)
    if cfg.duration == 0.0 and not (linear_limited and angular_limited):
        raise InvalidConfigError(
            'duration is 0 (time each move by the limits) but no linear limit '
            '(max_linear_speed / max_linear_acceleration) or no angular limit '
            '(max_angular_speed / max_angular_acceleration) is > 0')
    return cfg


def time_segment(T_start: ArrayLike, T_goal: ArrayLike, cfg: PlannerConfig) -> CartesianSegment:
    """Return the segment from T_start to T_goal timed by ``cfg`` (duration, else limits).

    Raises:
        PlannerError: malformed pose or timing (see :class:`CartesianSegment`).
    """
    if cfg.duration > 0.0:
        T_s, T_g = as_pose(T_start, 'T_start'), as_pose(T_goal, 'T_goal')
        if np.array_equal(T_s, T_g):
            return CartesianSegment(T_s, T_g, duration=cfg.min_duration)
        return CartesianSegment(T_s, T_g, duration=cfg.duration)
    lim = cfg.limits()
    return CartesianSegment.with_limits(
        T_start, T_goal, max_linear_speed=lim['max_linear_speed'],
        max_angular_speed=lim['max_angular_speed'],
        max_linear_acceleration=lim['max_linear_acceleration'],
        max_angular_acceleration=lim['max_angular_acceleration'],
        min_duration=cfg.min_duration)


def check_reachable(path: CartesianSegment | CartesianPlan, q_ref: ArrayLike, model: str,
                    samples: int) -> NDArray[np.float64]:
    """Check that the path's goal and ``samples`` points along it have an IK solution.

    Args:
        path: the segment or plan.
        q_ref: joint positions (rad, model convention) to start the IK branch from.
        model: kinematics preset name.
        samples: number of evenly spaced times checked besides the goal (0: the goal only).

    Returns:
        The (6,) IK solution at the goal closest along the branch (rad), the q_ref of the next
        goal.

    Raises:
        UnreachableGoalError: naming the first unreachable time and position.
    """
    m = get_model(model)
    times = np.linspace(0.0, path.duration, samples + 1)[1:] if samples else np.array(
        [path.duration])
    if times.size == 0 or times[-1] != path.duration:
        times = np.append(times, path.duration)
    T_all = path.sample(times).T_base_tool
    try:
        Q = closest_inverse_kinematics_along(T_all, q_ref, m)
    except UnreachablePathError as err:
        t, T = times[err.index], T_all[err.index]
        raise UnreachableGoalError(
            f'the path is unreachable at t = {t:.3f} s of {path.duration:.3f} s, position '
            f'{np.round(T[:3, 3], 4).tolist()} m (model {model!r}): {err.reason}') from err
    q_goal: NDArray[np.float64] = Q[-1]
    return q_goal

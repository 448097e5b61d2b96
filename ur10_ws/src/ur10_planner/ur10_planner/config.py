"""Settings of the planner node as a frozen dataclass, validated without ROS.

The node (:mod:`ur10_planner.planner_node`) declares one ROS parameter per field of
:class:`PlannerConfig`, collects their values in a dict and calls :func:`build_config`; a unit
test builds the same config from ``config/planner_node.yaml``. Also here: turning a goal given
as position + quaternion or position + Euler angles into a pose, timing a segment by the
configured duration or limits, and checking that a path is reachable (inverse kinematics).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ur10_kinematics import (
    closest_inverse_kinematics,
    EULER_CONVENTIONS,
    get_model,
    KinematicsError,
    pose_from_position_and_orientation,
    UnreachablePoseError,
)
from ur10_planner.errors import InvalidConfigError, PlannerError, UnreachableGoalError
from ur10_planner.plan import CartesianPlan
from ur10_planner.segment import as_pose, CartesianSegment

MODELS = ('report', 'ur')


@dataclass(frozen=True)
class PlannerConfig:
    """Validated planner node settings (SI units, rad). See the planner_node docstring."""

    model: str = 'ur'
    frame_id: str = 'base'
    hardware_id: str = 'ur10'
    rate_hz: float = 100.0
    goal_T_base_tool: NDArray[np.float64] | None = field(default=None, compare=False)
    duration: float = 0.0
    max_linear_speed: float = 0.25
    max_angular_speed: float = 0.5
    max_linear_acceleration: float = 0.5
    max_angular_acceleration: float = 1.0
    min_duration: float = 0.5
    start_delay: float = 0.0
    exit_when_done: bool = False
    hold_time: float = 1.0
    path_samples: int = 100
    reachability_samples: int = 50
    wait_for_subscribers: int = 0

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


def _number(params: Mapping[str, Any], name: str, default: float, low: float,
            high: float) -> float:
    value = params.get(name, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InvalidConfigError(f'{name} must be a number, got {value!r}')
    v = float(value)
    if not (math.isfinite(v) and low <= v <= high):
        raise InvalidConfigError(f'{name} = {value!r} is outside [{low:g}, {high:g}]')
    return v


def _floats(params: Mapping[str, Any], name: str) -> list[float]:
    value = params.get(name)
    if value is None:
        return []
    try:
        return [float(v) for v in value]
    except (TypeError, ValueError) as err:
        raise InvalidConfigError(f'{name} must be a list of numbers, got {value!r}') from err


def build_config(params: Mapping[str, Any]) -> PlannerConfig:
    """Return the validated :class:`PlannerConfig` of a parameter-name -> value mapping.

    Missing names take the defaults; list-valued goal parameters may be missing, None or empty
    (no goal: the node waits for goal_pose messages).

    Raises:
        InvalidConfigError: an unknown name, a value of the wrong type or out of range, an
            inconsistent goal, or a goal no joint configuration of the model reaches.
    """
    d = PlannerConfig()
    known = set(PlannerConfig.__dataclass_fields__) - {'goal_T_base_tool'} | {
        'goal_position', 'goal_orientation_xyzw', 'goal_euler', 'goal_euler_convention'}
    unknown = set(params) - known - {'use_sim_time'}
    if unknown:
        raise InvalidConfigError(f'unknown planner parameter(s) {sorted(unknown)}')
    model = str(params.get('model', d.model))
    if model not in MODELS:
        raise InvalidConfigError(f'model must be one of {MODELS}, got {model!r}')
    frame_id = str(params.get('frame_id', d.frame_id))
    if not frame_id:
        raise InvalidConfigError('frame_id must not be empty')
    hardware_id = str(params.get('hardware_id', d.hardware_id))
    position = _floats(params, 'goal_position')
    quat = _floats(params, 'goal_orientation_xyzw')
    euler = _floats(params, 'goal_euler')
    convention = str(params.get('goal_euler_convention', 'xyz_intrinsic'))
    if convention not in EULER_CONVENTIONS:
        raise InvalidConfigError(
            f'goal_euler_convention must be one of {EULER_CONVENTIONS}, got {convention!r}')
    goal: NDArray[np.float64] | None = None
    if position:
        goal = goal_pose_from_values(position, quat, euler, convention)
        try:
            closest_inverse_kinematics(goal, np.zeros(6), get_model(model))
        except UnreachablePoseError as err:
            raise InvalidConfigError(f'goal is unreachable: {err}') from err
    elif quat or euler:
        raise InvalidConfigError('goal orientation is set but goal_position is not')
    path_samples = params.get('path_samples', d.path_samples)
    reach = params.get('reachability_samples', d.reachability_samples)
    wait_subs = params.get('wait_for_subscribers', d.wait_for_subscribers)
    for name, value, low in (('path_samples', path_samples, 2),
                             ('reachability_samples', reach, 0),
                             ('wait_for_subscribers', wait_subs, 0)):
        if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= 100000:
            raise InvalidConfigError(f'{name} must be an integer in [{low}, 100000], got '
                                     f'{value!r}')
    exit_when_done = params.get('exit_when_done', d.exit_when_done)
    if not isinstance(exit_when_done, bool):
        raise InvalidConfigError(f'exit_when_done must be true or false, got {exit_when_done!r}')
    cfg = PlannerConfig(
        model=model, frame_id=frame_id, hardware_id=hardware_id,
        rate_hz=_number(params, 'rate_hz', d.rate_hz, 1.0, 2000.0),
        goal_T_base_tool=goal,
        duration=_number(params, 'duration', d.duration, 0.0, 3600.0),
        max_linear_speed=_number(params, 'max_linear_speed', d.max_linear_speed, 0.0, 10.0),
        max_angular_speed=_number(params, 'max_angular_speed', d.max_angular_speed, 0.0,
                                  20.0),
        max_linear_acceleration=_number(params, 'max_linear_acceleration',
                                        d.max_linear_acceleration, 0.0, 100.0),
        max_angular_acceleration=_number(params, 'max_angular_acceleration',
                                         d.max_angular_acceleration, 0.0, 200.0),
        min_duration=_number(params, 'min_duration', d.min_duration, 0.0, 3600.0),
        start_delay=_number(params, 'start_delay', d.start_delay, 0.0, 3600.0),
        exit_when_done=exit_when_done,
        hold_time=_number(params, 'hold_time', d.hold_time, 0.0, 3600.0),
        path_samples=path_samples, reachability_samples=reach,
        wait_for_subscribers=wait_subs)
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
    q = np.asarray(q_ref, dtype=np.float64)
    for t, T in zip(times, T_all):
        try:
            q = closest_inverse_kinematics(T, q, m)
        except (UnreachablePoseError, PlannerError) as err:
            raise UnreachableGoalError(
                f'the path is unreachable at t = {t:.3f} s of {path.duration:.3f} s, position '
                f'{np.round(T[:3, 3], 4).tolist()} m (model {model!r}): {err}') from err
    return q

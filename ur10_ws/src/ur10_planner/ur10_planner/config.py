"""Settings of the planner node as a frozen dataclass, validated without ROS.

:data:`PLANNER_PARAMETERS` describes every parameter once; the node
(:mod:`ur10_planner.planner_node`) declares them from it and calls
:func:`build_planner_settings` on their values, as the scenario loader and the unit tests do
on plain mappings. Also here: turning a goal given as position + quaternion or position +
Euler angles into a pose, timing a segment by the configured duration or limits, and
checking that a path is reachable.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ur10_kinematics import (
    closest_inverse_kinematics,
    EULER_CONVENTIONS,
    get_model,
    KinematicsError,
    pose_from_position_and_orientation,
    prefixed_frame,
    UnreachablePoseError,
)
from ur10_planner.errors import InvalidConfigError, PlannerError
from ur10_planner.planning import PlanningSettings
from ur10_planner.program import LIMIT_KEYS, load_program, MotionProgram, single_lin_pose_program
from ur10_planner.segment import as_pose, CartesianSegment
from ur10_planner.timeline import load_timeline, TimelineEvent
from ur10_ros.params import loop_node_params, Param, ParameterError, ParameterSchema

PLANNER_PARAMETERS = ParameterSchema('planner_node', 'ur10_planner', [
    *loop_node_params('joint_states', 'planned for'),
    Param('frame_id', 'base', '', 'frame of the published poses and of goal_position, without '
          "tf_prefix (the DH base frame, UR's 'base'; goals may also use 'base_link')"),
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
    Param('max_linear_speed', 0.25, 'm/s', 'peak tool speed of a limit-timed move (a limit-timed '
          'move needs all four speed and acceleration limits > 0)', low=0.0, high=10.0),
    Param('max_angular_speed', 0.5, 'rad/s', 'peak tool angular speed of a limit-timed move',
          low=0.0, high=20.0),
    Param('max_linear_acceleration', 0.5, 'm/s^2', 'peak tool acceleration of a limit-timed '
          'move (the centripetal part of a curve takes at most half of it)', low=0.0,
          high=100.0),
    Param('max_angular_acceleration', 1.0, 'rad/s^2', 'peak tool angular acceleration of a '
          'limit-timed move', low=0.0, high=200.0),
    Param('max_linear_jerk', 5.0, 'm/s^3', 'peak path jerk of a limit-timed move (speed '
          'changes are smooth: no acceleration steps)', low=0.01, high=1000.0),
    Param('max_angular_jerk', 10.0, 'rad/s^3', 'peak angular jerk of a limit-timed move',
          low=0.01, high=2000.0),
    Param('max_joint_speed', (1.6, 1.6, 2.4, 2.4, 2.4, 2.4), 'rad/s', 'joint speeds a '
          "limit-timed move keeps within, 1 value or 6 (UR joint order; at most the model's "
          'limits); where a path would exceed them it is slowed there, not refused',
          kind='float[]', lengths=(1, 6)),
    Param('max_joint_acceleration', (5.0,), 'rad/s^2', 'joint accelerations a limit-timed '
          'move keeps within, 1 value or 6', kind='float[]', lengths=(1, 6)),
    Param('min_duration', 0.5, 's', 'shortest limit-timed move', low=0.0, high=3600.0),
    Param('program_file', '', '', 'motion program (YAML: lin / circ / ptp motions, blends, '
          'limits; docs/motion_programs.md) run as the parameter goal: an absolute path, one '
          "relative to the working directory, or 'package://<package>/<path>'; '' : none"),
    Param('events_file', '', '', 'timeline (YAML: goals sent, cancels and speed_scaling '
          'changes at set times after the first joint_states; docs/motion_programs.md) for '
          "repeatable runs: a path or 'package://<package>/<path>'; '' : none"),
    Param('singular_position_tolerance', 0.02, 'm', 'a path through a singularity is refused '
          "when the controller's damped feed-forward would fall this far behind it along the "
          'pass (a pass the damping rides through costs a few mm, the feedback takes most of '
          'it back; one it cannot pass costs the rest of the path)', low=1e-6, high=1.0),
    Param('singular_orientation_tolerance', 0.1, 'rad', 'the same for the orientation',
          low=1e-6, high=3.2),
    Param('sigma_threshold', 0.04, '', "the controller's sigma_threshold (where its damping "
          'starts), for the singular check', low=0.0, high=10.0),
    Param('max_damping', 0.04, '', "the controller's max_damping, for the singular check",
          low=0.0, high=1.0),
    Param('start_delay', 0.0, 's', 'wait after the first joint_states before the parameter '
          'goal starts (with an events_file: after the first tick with wait_for_subscribers '
          "subscribers, the timeline's origin)", low=0.0, high=3600.0),
    Param('exit_when_done', False, '', 'exit when the motion is done (after hold_time)'),
    Param('hold_time', 1.0, 's', 'final pose held this long before exit_when_done exits',
          low=0.0, high=3600.0),
    Param('path_samples', 100, '', 'poses per segment in planned_path', low=2, high=100000),
    Param('reachability_samples', 50, '', 'not used any more: the planner follows the IK '
          'along the whole path (kept so that older parameter files load)', low=0,
          high=100000),
    Param('wait_for_subscribers', 0, '', 'the parameter goal starts only when desired_pose and '
          'desired_twist have this many subscribers (0: do not wait)', low=0, high=100),
    Param('lockstep', False, '',
          'deterministic mode (with use_sim_time and sim_node lockstep): samples on a grid of '
          '1 / rate_hz from the first joint state, published up to two periods ahead of each '
          'joint state, instead of the rate_hz timer'),
    Param('path_position_tolerance', 0.02, 'm', 'execute_motion goals: a tracking error |ep| '
          'above this for longer than path_tolerance_time aborts the goal (PATH_TOLERANCE)',
          low=1e-9, high=10.0),
    Param('path_orientation_tolerance', 0.1, 'rad', 'execute_motion goals: the same for |eo|',
          low=1e-9, high=10.0),
    Param('path_tolerance_time', 0.2, 's', 'execute_motion goals: how long a path tolerance '
          'may be exceeded', low=0.0, high=60.0),
    Param('goal_position_tolerance', 0.002, 'm', 'execute_motion goals: |ep| the arm must be '
          'within after the planned end for SUCCEEDED', low=1e-12, high=10.0),
    Param('goal_orientation_tolerance', 0.01, 'rad', 'execute_motion goals: the same for |eo|',
          low=1e-12, high=10.0),
    Param('goal_time_tolerance', 5.0, 's', 'execute_motion goals: time after the planned end '
          'to be within the goal tolerances, else GOAL_TOLERANCE', low=0.0, high=3600.0),
    Param('speed_scaling', 1.0, '', "factor on the plan's speed, times the last value on "
          'speed_scaling_state_broadcaster/speed_scaling (a UR speed slider); 0 pauses on the '
          'path', low=0.0, high=1.0, live=True),
])
"""Every planner_node parameter: the node declares these, build_planner_settings parses them."""


@dataclass(frozen=True)
class PlannerSettings:
    """Validated planner node settings (SI units, rad), as build_planner_settings returns them.

    Every attribute but ``goal_T_base_tool`` is the planner_node parameter of its name; their
    meanings, units, ranges and defaults are in :data:`PLANNER_PARAMETERS`. ``frame_id`` is the
    frame with ``tf_prefix`` in front (the name published and compared).

    Attributes:
        goal_T_base_tool: (4, 4) goal tool pose in ``frame_id`` (m) from goal_position and
            goal_orientation_xyzw / goal_euler; None: no parameter goal.
        program: the motion program of program_file (read and checked as a whole), or the
            one-lin program of the goal parameters; None: the node waits for goal_pose
            messages.
        timeline: the events of events_file, sorted by time (empty: none).
    """

    model: str
    frame_id: str
    tf_prefix: str
    hardware_id: str
    rate_hz: float
    goal_T_base_tool: NDArray[np.float64] | None = field(compare=False)
    program: MotionProgram | None = field(compare=False)
    timeline: tuple[TimelineEvent, ...] = field(compare=False)
    duration: float
    max_linear_speed: float
    max_angular_speed: float
    max_linear_acceleration: float
    max_angular_acceleration: float
    max_linear_jerk: float
    max_angular_jerk: float
    max_joint_speed: tuple[float, ...]
    max_joint_acceleration: tuple[float, ...]
    min_duration: float
    program_file: str
    events_file: str
    singular_position_tolerance: float
    singular_orientation_tolerance: float
    sigma_threshold: float
    max_damping: float
    start_delay: float
    exit_when_done: bool
    hold_time: float
    path_samples: int
    reachability_samples: int
    wait_for_subscribers: int
    lockstep: bool

    def planning_settings(self) -> PlanningSettings:
        """Return what :func:`ur10_planner.planning.plan_program` plans with."""
        limits: dict[str, Any] = {k: getattr(self, k) or None for k in LIMIT_KEYS}
        limits['max_joint_speed'] = _six(self.max_joint_speed)
        limits['max_joint_acceleration'] = _six(self.max_joint_acceleration)
        return PlanningSettings(
            model=self.model, frame_id=self.frame_id, tf_prefix=self.tf_prefix, limits=limits,
            min_duration=self.min_duration, sigma_threshold=self.sigma_threshold,
            max_damping=self.max_damping,
            singular_position_tolerance=self.singular_position_tolerance,
            singular_orientation_tolerance=self.singular_orientation_tolerance)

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


def build_planner_settings(params: Mapping[str, Any]) -> PlannerSettings:
    """Return the validated :class:`PlannerSettings` of a parameter-name -> value mapping.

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
    try:
        v['frame_id'] = prefixed_frame(v['tf_prefix'], v['frame_id'])
    except KinematicsError as err:
        raise InvalidConfigError(str(err)) from err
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
    program: MotionProgram | None = None
    if v['program_file']:
        if position:
            raise InvalidConfigError('give program_file or goal_position, not both')
        try:
            program = load_program(resolve_program_path(v['program_file']))
        except PlannerError as err:
            raise InvalidConfigError(f'program_file: {err}') from err
    elif goal is not None:
        program = goal_program(goal, v['duration'] or None, 'parameter')
    timeline: tuple[TimelineEvent, ...] = ()
    if v['events_file']:
        try:
            timeline = load_timeline(resolve_program_path(v['events_file'], 'events_file'),
                                     lambda name: resolve_program_path(name, 'send'))
        except PlannerError as err:
            raise InvalidConfigError(f'events_file: {err}') from err
    model = get_model(v['model'])
    for key in ('max_joint_speed', 'max_joint_acceleration'):
        values = _six(v[key])
        if min(values) <= 0.0:
            raise InvalidConfigError(f'{key} must be > 0 for every joint, got {list(v[key])}')
        if key == 'max_joint_speed':
            over = np.asarray(values) > model.velocity_limits
            if over.any():
                j = int(np.argmax(over))
                raise InvalidConfigError(
                    f'max_joint_speed {values[j]:g} rad/s for {model.joint_names[j]} is above '
                    f"the model's limit {model.velocity_limits[j]:g} rad/s")
    fields = set(PlannerSettings.__dataclass_fields__)
    cfg = PlannerSettings(goal_T_base_tool=goal, program=program, timeline=timeline,
                        **{k: val for k, val in v.items() if k in fields})
    zero = [k for k in ('max_linear_speed', 'max_linear_acceleration', 'max_angular_speed',
                        'max_angular_acceleration') if not getattr(cfg, k)]
    if cfg.duration == 0.0 and zero:
        raise InvalidConfigError(
            f'duration is 0 (time each move by the limits) but {", ".join(zero)} is 0: a '
            'limit-timed move needs every speed and acceleration limit > 0 (set it, or a '
            'duration)')
    return cfg


def _six(values: Sequence[float]) -> tuple[float, ...]:
    """A joint limit of 1 or 6 values as 6 values."""
    return tuple(float(x) for x in (list(values) * 6 if len(values) == 1 else values))


def goal_program(T_goal: NDArray[np.float64], duration: float | None, source: str,
                 frame_id: str = '') -> MotionProgram:
    """Return the one-lin program of a goal pose (the goal parameters, a ``goal_pose``).

    Args:
        T_goal: (4, 4) goal tool pose (m) in frame_id ('' : the planner's).
        duration: s (the report's quintic), or None: timed by the limits.
        source: where it came from, for messages.
        frame_id: the frame of T_goal ('' : the planner's).
    """
    return single_lin_pose_program(T_goal, duration, source, frame_id)


def resolve_program_path(name: str, what: str = 'program_file') -> Path:
    """Return the file a program_file (or events_file, a timeline's send: ``what``) names.

    ``package://<package>/<path>`` is looked up under ``share/<package>/`` of each prefix on
    AMENT_PREFIX_PATH (as ROS resolves package URLs); anything else is a path (relative to
    the working directory).

    Raises:
        InvalidConfigError: a package URL whose package or file is not found.
    """
    prefix = 'package://'
    if not name.startswith(prefix):
        return Path(name)
    package, _, rest = name[len(prefix):].partition('/')
    if not package or not rest:
        raise InvalidConfigError(f"{what} {name!r}: expected 'package://<package>/<path>'")
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    for root in prefixes:
        share = Path(root) / 'share' / package
        if share.is_dir():
            return share / rest
    raise InvalidConfigError(f'{what} {name!r}: package {package!r} is not on '
                             'AMENT_PREFIX_PATH (source the workspace)')


def time_segment(T_start: ArrayLike, T_goal: ArrayLike, cfg: PlannerSettings) -> CartesianSegment:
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

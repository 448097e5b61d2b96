"""Planning a motion program: geometry, blends, timing, and the checks along the joint path.

:func:`plan_program` turns a :class:`~ur10_planner.program.MotionProgram` and the arm's present
joints into a :class:`~ur10_planner.motion_plan.MotionPlan`, or refuses it before anything
moves. The program is cut into sections that each start and end at rest:

* a **ptp** alone: a synchronized quintic joint move (every joint starts and ends together),
  timed by its duration or by the joint speed and acceleration limits (the slowest joint);
* a lin or circ with a **duration** alone: the report's quintic law (a lin is exactly today's
  :class:`~ur10_planner.segment.CartesianSegment`);
* a **run** of limit-timed lin / circ motions, each but the last blending into the next:
  one path (windows of the primitives and the blends between them) traversed by a
  jerk-bounded :class:`~ur10_planner.speed_profile.SpeedProfile`.

Limits on a run's path: each piece gets the largest path speed, acceleration and jerk that
keep the tool within the Cartesian limits there (the centripetal acceleration ``v^2 kappa``
takes at most half of max_linear_acceleration, the rest is left for speeding up and slowing
down). Then the joint path is followed along the whole run by the inverse kinematics
(continuously from the present joints), and wherever a joint would exceed its speed or
acceleration limit (``q_dot = q_s s_dot``, ``q_ddot = q_s s_ddot + q_ss s_dot^2``) the path
speed there is lowered: the timing stretches, the path stays. The plan's notes say by how much
and where. Refused are only an unreachable pose, a joint path past a position limit, a pass
through a singularity the controller's damping cannot follow (see
:mod:`ur10_planner.joint_check`), and malformed geometry.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ur10_kinematics import (
    DHModel,
    forward_kinematics,
    get_model,
    ik_branch,
    inverse_kinematics,
    quaternion_from_rotation,
    rotations_from_unit_quaternions,
    UnreachablePoseError,
)
from ur10_kinematics.rotations import axis_angle_from_rotation
from ur10_planner.errors import (
    InvalidPoseError,
    InvalidTimingError,
    JointLimitPathError,
    PlannerError,
    UnreachableGoalError,
)
from ur10_planner.frames import frame_transform
from ur10_planner.joint_check import joint_path, JointPath
from ur10_planner.motion_plan import BlendZone, MotionPlan, PrimitiveTiming
from ur10_planner.paths import arc_about, arc_through, Blend, Piece, PrimitivePath, Window
from ur10_planner.program import Motion, MotionProgram
from ur10_planner.sections import PathSection, PtpSection, Section, SegmentSection
from ur10_planner.segment import as_pose, CartesianSegment, PlanSample
from ur10_planner.speed_profile import PieceLimits, QuinticLaw, ScaledLaw, SpeedProfile
from ur10_planner.time_law import QUINTIC_PEAK_ACCELERATION, QUINTIC_PEAK_SPEED

Array = NDArray[np.float64]

JOINT_LIMIT_MARGIN = 0.95
"""A stretched path keeps its joints at this fraction of their speed and acceleration limits:
the limits are met on the samples the check sees, and the margin covers what lies between."""

SUB_PIECE_LENGTH = 0.05
"""m (rad for a rotation): the joint limits are applied per part of a path this long, so that
a path is slowed only where a joint needs it."""

SAMPLES_PER_SUB_PIECE = 6
"""Joint-path samples per sub-piece (its ends shared with the neighbours)."""


@dataclass(frozen=True)
class PlanningSettings:
    """What the planner plans with, besides the program (from the planner's parameters).

    Attributes:
        model: kinematics preset name.
        frame_id: the planner's frame, tf_prefix included (targets in the other base frame
            are converted).
        tf_prefix: the arm's prefix of its frame names.
        limits: default limits, names of :data:`ur10_planner.program.LIMIT_KEYS` (joint ones
            as 6-tuples; None or missing: not set).
        min_duration: s, the shortest limit-timed section (a slower uniform time law).
        sigma_threshold, max_damping: the controller's damping (for the singular check).
        singular_position_tolerance: m, the most the damped feed-forward may fall behind the
            path along one pass through a singularity.
        singular_orientation_tolerance: rad, the same for the orientation.
        check_interval: s between the joint-path samples of a section timed by a duration.
    """

    model: str = 'ur'
    frame_id: str = 'base'
    tf_prefix: str = ''
    limits: Mapping[str, Any] = field(default_factory=dict)
    min_duration: float = 0.0
    sigma_threshold: float = 0.04
    max_damping: float = 0.04
    singular_position_tolerance: float = 0.02
    singular_orientation_tolerance: float = 0.1
    check_interval: float = 0.01


@dataclass
class _Pose:
    """Where the tool is between motions: pose, orientation quaternion, joints."""

    T: Array
    quat: Array
    q: Array


@dataclass
class _Limits:
    """The limits in force for one motion (SI units; joint ones (6,))."""

    linear_speed: float
    linear_acceleration: float
    linear_jerk: float
    angular_speed: float
    angular_acceleration: float
    angular_jerk: float
    joint_speed: Array
    joint_acceleration: Array


def _merged_limits(motion: Motion, program: MotionProgram, settings: PlanningSettings
                   ) -> dict[str, Any]:
    """The limits in force for a motion: its own, else the program's, else the settings'."""
    merged: dict[str, Any] = {k: v for k, v in settings.limits.items() if v}
    merged.update(program.defaults)
    merged.update(motion.limits)
    return merged


def _resolve_limits(motion: Motion, program: MotionProgram, settings: PlanningSettings,
                    model: DHModel, label: str) -> _Limits:
    """The motion's limits: its own, else the program's defaults, else the settings'."""
    merged = _merged_limits(motion, program, settings)
    missing = [k for k in ('max_linear_speed', 'max_linear_acceleration', 'max_angular_speed',
                           'max_angular_acceleration', 'max_linear_jerk', 'max_angular_jerk',
                           'max_joint_speed', 'max_joint_acceleration') if not merged.get(k)]
    if missing:
        raise InvalidTimingError(f'{label} is timed by its limits, but {", ".join(missing)} '
                                 'is not set (give it, or a duration)')
    joint_speed = np.asarray(merged['max_joint_speed'], dtype=np.float64) * np.ones(6)
    over = joint_speed > model.velocity_limits * (1.0 + 1e-12)
    if over.any():
        j = int(np.argmax(over))
        raise InvalidTimingError(
            f'{label}: max_joint_speed {joint_speed[j]:g} rad/s for {model.joint_names[j]} is '
            f"above the model's limit {model.velocity_limits[j]:g} rad/s")
    return _Limits(float(merged['max_linear_speed']), float(merged['max_linear_acceleration']),
                   float(merged['max_linear_jerk']), float(merged['max_angular_speed']),
                   float(merged['max_angular_acceleration']), float(merged['max_angular_jerk']),
                   joint_speed,
                   np.asarray(merged['max_joint_acceleration'], dtype=np.float64) * np.ones(6))


def _joint_limits_only(motion: Motion, program: MotionProgram, settings: PlanningSettings,
                       model: DHModel) -> tuple[Array, Array]:
    """Return (max_joint_speed, max_joint_acceleration) (6,) of a motion (rad/s, rad/s^2).

    Where none is set: the model's speed limits, and no acceleration limit.
    """
    merged = _merged_limits(motion, program, settings)
    speed = np.asarray(merged.get('max_joint_speed', model.velocity_limits),
                       dtype=np.float64) * np.ones(6)
    accel = np.asarray(merged.get('max_joint_acceleration', np.inf),
                       dtype=np.float64) * np.ones(6)
    return np.minimum(speed, model.velocity_limits), accel


def _target(motion: Motion, to_planner: Array | None, here: _Pose) -> tuple[Array, Array]:
    """The motion's goal position (3,) and orientation quaternion (4,) in the planner frame.

    A motion without an orientation keeps the one it starts with.
    """
    if motion.pose is not None:
        T = _exact_goal(motion, to_planner)
        p, quat = T[:3, 3].copy(), quaternion_from_rotation(T[:3, :3])
        return p, (-quat if float(quat @ here.quat) < 0.0 else quat)
    assert motion.position is not None
    p = np.array(motion.position, dtype=np.float64)
    if motion.orientation_xyzw is None:
        quat = here.quat
    else:
        quat = np.array(motion.orientation_xyzw, dtype=np.float64)
        if to_planner is not None:
            quat = quaternion_from_rotation(to_planner[:3, :3] @ _rotation(quat))
    if to_planner is not None:
        p = to_planner[:3, :3] @ p + to_planner[:3, 3]
    if float(quat @ here.quat) < 0.0:
        quat = -quat
    return p, quat


def _exact_goal(motion: Motion, to_planner: Array | None) -> Array:
    """The (4, 4) goal of a motion given as a pose, in the planner frame."""
    assert motion.pose is not None
    T = np.array(motion.pose, dtype=np.float64)
    return T if to_planner is None else to_planner @ T


def _point(value: tuple[float, ...] | None, to_planner: Array | None) -> Array:
    assert value is not None
    p = np.array(value, dtype=np.float64)
    return p if to_planner is None else to_planner[:3, :3] @ p + to_planner[:3, 3]


def _rotation(quat: Array) -> Array:
    """The rotation of a quaternion (x, y, z, w), normalized first."""
    out: Array = rotations_from_unit_quaternions(quat / np.linalg.norm(quat))
    return out


def _pose(p: Array, quat: Array) -> Array:
    T = np.eye(4)
    T[:3, :3] = _rotation(quat)
    T[:3, 3] = p
    return as_pose(T, 'goal')


def _primitive_path(motion: Motion, label: str, to_planner: Array | None,
                    here: _Pose) -> PrimitivePath:
    """The geometric path of a lin or circ from where the tool is."""
    p_goal, quat_goal = _target(motion, to_planner, here)
    R_start = _rotation(here.quat)
    axis, angle = axis_angle_from_rotation(R_start.T @ _rotation(quat_goal))
    p_start = here.T[:3, 3]
    if motion.kind == 'lin':
        return PrimitivePath(p_start, p_goal, here.quat, axis, angle)
    try:
        if motion.interim_position is not None:
            center, normal, arc = arc_through(p_start, _point(motion.interim_position,
                                                              to_planner), p_goal)
        else:
            center, normal, arc = arc_about(p_start, _point(motion.center, to_planner), p_goal)
    except InvalidPoseError as err:
        raise InvalidPoseError(f'{label}: {err}') from err
    return PrimitivePath(p_start, p_goal, here.quat, axis, angle, center, normal, arc)


def _piece_limits(piece: Piece, lim: _Limits, translates: bool) -> tuple[float, float, float]:
    """Largest path speed, acceleration and jerk on a piece within the Cartesian limits."""
    if not translates:  # a pure rotation: the path coordinate is its angle
        return lim.angular_speed, lim.angular_acceleration, lim.angular_jerk
    kappa, rho, rho_s = piece.curvature_max, piece.rotation_rate_max, \
        piece.rotation_rate_change_max
    V = lim.linear_speed
    if kappa > 0.0:
        V = min(V, math.sqrt(0.5 * lim.linear_acceleration / kappa))
    if rho > 0.0:
        V = min(V, lim.angular_speed / rho)
    if rho_s > 0.0:
        V = min(V, math.sqrt(0.5 * lim.angular_acceleration / rho_s))
    A = math.sqrt(max(lim.linear_acceleration ** 2 - (V * V * kappa) ** 2, 0.0))
    if rho > 0.0:
        A = min(A, (lim.angular_acceleration - rho_s * V * V) / rho)
    J = lim.linear_jerk if rho == 0.0 else min(lim.linear_jerk, lim.angular_jerk / rho)
    return V, A, J


@dataclass
class _RunPiece:
    """A geometric piece of a run with its sample range and what it belongs to."""

    piece: Piece
    motion: int          # the motion it belongs to (a blend: the one it leaves)
    is_blend: bool
    s0: float            # section coordinate of its start
    lim: _Limits
    translates: bool


def _blend_limits(a: _Limits, b: _Limits) -> _Limits:
    """The limits on a blend: the stricter of its two primitives'."""
    return _Limits(min(a.linear_speed, b.linear_speed),
                   min(a.linear_acceleration, b.linear_acceleration),
                   min(a.linear_jerk, b.linear_jerk), min(a.angular_speed, b.angular_speed),
                   min(a.angular_acceleration, b.angular_acceleration),
                   min(a.angular_jerk, b.angular_jerk),
                   np.minimum(a.joint_speed, b.joint_speed),
                   np.minimum(a.joint_acceleration, b.joint_acceleration))


def _merge(pieces: list[PieceLimits]) -> list[PieceLimits]:
    """Join neighbouring pieces with the same limits (fewer ramps to place)."""
    out: list[PieceLimits] = []
    for p in pieces:
        if out and (out[-1].speed, out[-1].acceleration, out[-1].jerk) == (
                p.speed, p.acceleration, p.jerk):
            out[-1] = PieceLimits(out[-1].length + p.length, p.speed, p.acceleration, p.jerk)
        else:
            out.append(p)
    return out


class _Planner:
    """One call of :func:`plan_program`: the state carried from motion to motion."""

    def __init__(self, program: MotionProgram, q_start: Array, settings: PlanningSettings,
                 T_start: Array | None) -> None:
        self.program = program
        self.settings = settings
        self.model = get_model(settings.model)
        T0 = forward_kinematics(q_start, self.model) if T_start is None else as_pose(
            T_start, 'T_start')
        self.here = _Pose(T0, quaternion_from_rotation(T0[:3, :3]), q_start.copy())
        self.T_first = T0
        self.to_planner = frame_transform(program.frame_id, settings.frame_id, settings.tf_prefix,
                                          f'{program.source or "program"} frame_id')
        self.sections: list[Section] = []
        self.primitives: list[PrimitiveTiming] = []
        self.blends: list[BlendZone] = []
        self.notes: list[str] = []
        self.t = 0.0

    def label(self, k: int) -> str:
        if len(self.program.motions) == 1 and self.program.motions[0].pose is not None:
            return 'the path'  # a goal: the caller names it
        return self.program.label(k)

    # -- sections --------------------------------------------------------------------------

    def plan(self) -> MotionPlan:
        motions = self.program.motions
        k = 0
        while k < len(motions):
            m = motions[k]
            if m.kind == 'ptp':
                self._ptp(k)
                k += 1
            elif m.duration is not None:
                self._timed(k)
                k += 1
            else:
                stop = k
                while motions[stop].blend_radius > 0.0:
                    stop += 1
                self._run(k, stop + 1)
                k = stop + 1
        return MotionPlan(self.sections, self.T_first, self.here.q, self.primitives,
                          self.blends, self.notes, self.program.source)

    def _add(self, section: Section) -> None:
        self.sections.append(section)
        self.t += section.duration

    def _ptp(self, k: int) -> None:
        m, label = self.program.motions[k], self.label(k)
        model, q0 = self.model, self.here.q
        if m.joints is not None:
            q1 = np.array(m.joints, dtype=np.float64)
            lo, hi = model.lower_limits, model.upper_limits
            bad = (q1 < lo) | (q1 > hi)
            if bad.any():
                j = int(np.argmax(bad))
                raise JointLimitPathError(
                    f'{label}: joints[{j}] ({model.joint_names[j]}) {q1[j]:+.4f} rad is outside '
                    f'its limits [{lo[j]:+.4f}, {hi[j]:+.4f}] rad')
        else:
            q1 = self._ptp_joints(m, label)
        speed, accel = _joint_limits_only(m, self.program, self.settings, model)
        delta = np.abs(q1 - q0)
        needed = float(np.max(np.maximum(QUINTIC_PEAK_SPEED * delta / speed,
                                         np.sqrt(QUINTIC_PEAK_ACCELERATION * delta / accel))))
        if m.duration is not None:
            duration = m.duration
            if needed > duration * (1.0 + 1e-9):
                by_speed = QUINTIC_PEAK_SPEED * delta / speed
                by_accel = np.sqrt(QUINTIC_PEAK_ACCELERATION * delta / accel)
                j = int(np.argmax(np.maximum(by_speed, by_accel)))
                if by_speed[j] >= by_accel[j]:
                    what = (f'{QUINTIC_PEAK_SPEED * delta[j] / duration:.3f} rad/s, above its '
                            f'speed limit {speed[j]:g} rad/s')
                else:
                    what = (f'{QUINTIC_PEAK_ACCELERATION * delta[j] / duration ** 2:.3f} '
                            f'rad/s^2, above its acceleration limit {accel[j]:g} rad/s^2')
                self.notes.append(
                    f'{label}: its duration {duration:g} s drives {model.joint_names[j]} to '
                    f'{what} (the controller limits its command; the arm falls behind): '
                    f'{needed:.3f} s would keep within the limits')
        else:
            duration = max(needed, self.settings.min_duration) if needed > 0.0 else 0.0
        section = PtpSection(q0, q1, duration, model)
        t0 = self.t
        self._add(section)
        T1 = forward_kinematics(q1, model)
        qd_peak = QUINTIC_PEAK_SPEED * delta / duration if duration > 0 else np.zeros(6)
        ratio = qd_peak / speed
        j = int(np.argmax(ratio))
        rows = section.rows(np.linspace(0.0, duration, 101))
        v = np.linalg.norm(rows[:, 12:15], axis=1)
        w = np.linalg.norm(rows[:, 15:18], axis=1)
        self.primitives.append(PrimitiveTiming(
            index=k, kind='ptp', label=self.program.label(k), t_start=t0, t_end=self.t,
            length=float(np.linalg.norm(T1[:3, 3] - self.here.T[:3, 3])),
            angle=float(axis_angle_from_rotation(self.here.T[:3, :3].T @ T1[:3, :3])[1]),
            target=tuple(T1[:3, 3].tolist()), linear_speed_limit=None,
            peak_linear_speed=float(v.max()), peak_angular_speed=float(w.max()),
            peak_joint_speed_ratio=float(ratio[j]), peak_joint=model.joint_names[j],
            stretch=None, stretch_reason=''))
        self.here = _Pose(T1, _continuous(quaternion_from_rotation(T1[:3, :3]), self.here.quat),
                          q1)

    def _ptp_joints(self, m: Motion, label: str) -> Array:
        """The IK solution of a ptp's pose on the start's branch, nearest the start."""
        p, quat = _target(m, self.to_planner, self.here)
        T = _pose(p, quat)
        try:
            sols = inverse_kinematics(T, self.model, q_ref=self.here.q)
        except UnreachablePoseError as err:
            raise UnreachableGoalError(f'{label}: {err}') from err
        branch = ik_branch(self.here.q, self.model)
        for q in sols:
            b = ik_branch(q, self.model)
            if all(x == y or x == 0 or y == 0 for x, y in zip(branch, b)):
                out: Array = q
                return out
        raise UnreachableGoalError(
            f'{label}: the pose {np.round(p, 4).tolist()} m is reached only on another IK '
            f"branch than the start's (shoulder, wrist, elbow signs {branch}; the solutions "
            f'have {sorted({ik_branch(q, self.model) for q in sols})}): a ptp does not change '
            'branch; give its joints instead')

    def _timed(self, k: int) -> None:
        """A lin or circ with a duration: the report's quintic law, from rest to rest."""
        m, label = self.program.motions[k], self.label(k)
        path = _primitive_path(m, label, self.to_planner, self.here)
        assert m.duration is not None
        section: Section
        if m.kind == 'lin':
            T_goal = (_exact_goal(m, self.to_planner) if m.pose is not None
                      else _pose(path.p_goal, path.quat_goal))
            if np.array_equal(self.here.T, T_goal):
                seg = CartesianSegment(self.here.T, T_goal, self.settings.min_duration)
            else:
                seg = CartesianSegment(self.here.T, T_goal, m.duration)
            section = SegmentSection(seg)
            T_end = seg.T_goal
        else:
            section = PathSection([Window(path, 0.0, path.length)],
                                  QuinticLaw(path.length, m.duration))
            T_end = _pose(path.p_goal, path.quat_goal)
        n = max(int(math.ceil(section.duration / self.settings.check_interval)), 20) + 1
        t = np.linspace(0.0, section.duration, n)
        rows = section.rows(t)
        T_all = PlanSample(t, rows).T_base_tool

        def where(i: int) -> str:
            return (f'at t = {t[i]:.3f} s of {section.duration:.3f} s, position '
                    f'{np.round(T_all[i, :3, 3], 4).tolist()} m')

        jp = self._joint_path(T_all, rows[:, 12:18], t, [], label, where)
        speed, _ = _joint_limits_only(m, self.program, self.settings, self.model)
        ratio = np.abs(jp.q_u) / speed
        i, j = (int(x) for x in np.unravel_index(np.argmax(ratio), ratio.shape))
        if ratio[i, j] > 1.0:
            self.notes.append(
                f'{label}: its duration {m.duration:g} s drives {self.model.joint_names[j]} to '
                f'{abs(jp.q_u[i, j]):.3f} rad/s {where(i)}, above its limit {speed[j]:g} rad/s '
                '(the controller scales its command down; the arm falls behind)')
        t0 = self.t
        self._add(section)
        v = np.linalg.norm(rows[:, 12:15], axis=1)
        w = np.linalg.norm(rows[:, 15:18], axis=1)
        self.primitives.append(PrimitiveTiming(
            index=k, kind=m.kind, label=self.program.label(k), t_start=t0, t_end=self.t,
            length=path.length if path.translates else 0.0, angle=path.angle,
            target=tuple(path.p_goal.tolist()), linear_speed_limit=None,
            peak_linear_speed=float(v.max()), peak_angular_speed=float(w.max()),
            peak_joint_speed_ratio=float(ratio[i, j]), peak_joint=self.model.joint_names[j],
            stretch=None, stretch_reason=''))
        self.here = _Pose(T_end, path.quat_goal.copy(), jp.q[-1].copy())

    def _joint_path(self, T_all: Array, X_u: Array, u: Array, breaks: Sequence[int],
                    label: str, where: Callable[[int], str]) -> JointPath:
        s = self.settings
        jp = joint_path(T_all, X_u, u, self.here.q, self.model, s.sigma_threshold,
                        s.max_damping, breaks, label, where)
        jp.check_limits(label, where)
        jp.check_singular_passes(label, where, s.singular_position_tolerance,
                                 s.singular_orientation_tolerance)
        return jp

    def _run(self, first: int, stop: int) -> None:
        """Motions first..stop-1, limit-timed, each but the last blending into the next."""
        motions = self.program.motions
        paths: list[PrimitivePath] = []
        limits: list[_Limits] = []
        here = self.here
        for k in range(first, stop):
            label = self.label(k)
            limits.append(_resolve_limits(motions[k], self.program, self.settings, self.model,
                                          label))
            path = _primitive_path(motions[k], label, self.to_planner, here)
            paths.append(path)
            here = _Pose(_pose(path.p_goal, path.quat_goal), path.quat_goal, here.q)
        radii = [motions[k].blend_radius for k in range(first, stop - 1)] + [0.0]
        self._check_radii(first, paths, radii)
        if len(paths) == 1 and paths[0].length == 0.0:
            # Nothing to move: hold the pose for min_duration.
            self._timed_hold(first)
            return
        # Geometric pieces: windows between the blends, and the blends.
        pieces: list[_RunPiece] = []
        s_here = 0.0
        blend_at: list[tuple[int, float, float]] = []   # (motion, s_start, s_end) of blends
        for i, path in enumerate(paths):
            r_in = radii[i - 1] if i > 0 else 0.0
            r_out = radii[i]
            w = Window(path, r_in, path.length - r_out)
            if w.length > 0.0:
                pieces.append(_RunPiece(w, first + i, False, s_here, limits[i],
                                        path.translates))
                s_here += w.length
            if r_out > 0.0:
                try:
                    b = Blend(path, paths[i + 1], r_out)
                except InvalidPoseError as err:
                    raise InvalidPoseError(f'{self.label(first + i)}: {err}') from err
                lim = _blend_limits(limits[i], limits[i + 1])
                pieces.append(_RunPiece(b, first + i, True, s_here, lim, True))
                blend_at.append((first + i, s_here, s_here + b.length))
                s_here += b.length
        self._timed_run(first, stop, paths, limits, pieces, blend_at)

    def _check_radii(self, first: int, paths: Sequence[PrimitivePath],
                     radii: Sequence[float]) -> None:
        for i, r in enumerate(radii):
            if r <= 0.0:
                continue
            a, b = paths[i], paths[i + 1]
            for which, p, k in (('its own', a, first + i), ('the next', b, first + i + 1)):
                if not p.translates:
                    raise InvalidPoseError(
                        f'{self.label(first + i)}: blend_radius {r:g} m at waypoint '
                        f'{first + i}: {self.label(k)} does not move the tool (a pure '
                        'rotation): there is no path to blend along')
                if r > 0.5 * p.length + 1e-12:
                    other = radii[i - 1] if k == first + i and i > 0 else (
                        radii[i + 1] if k != first + i else 0.0)
                    overlap = (f'; with the blend of {other:g} m at its other end the zones '
                               f'overlap by {r + other - p.length:.4g} m'
                               if r + other > p.length else '')
                    raise InvalidPoseError(
                        f'{self.label(first + i)}: blend_radius {r:g} m at waypoint '
                        f'{first + i} {np.round(a.p_goal, 4).tolist()} m is above half of '
                        f'{which} length ({self.label(k)} is {p.length:.4g} m long){overlap}; '
                        f'use at most {0.5 * p.length:.4g} m')

    def _timed_hold(self, k: int) -> None:
        m = self.program.motions[k]
        section = SegmentSection(CartesianSegment(self.here.T, self.here.T,
                                                  self.settings.min_duration))
        t0 = self.t
        self._add(section)
        self.primitives.append(PrimitiveTiming(
            index=k, kind=m.kind, label=self.program.label(k), t_start=t0, t_end=self.t,
            length=0.0, angle=0.0, target=tuple(self.here.T[:3, 3].tolist()),
            linear_speed_limit=None,
            peak_linear_speed=0.0, peak_angular_speed=0.0, peak_joint_speed_ratio=0.0,
            peak_joint=self.model.joint_names[0], stretch=1.0, stretch_reason=''))

    def _timed_run(self, first: int, stop: int, paths: Sequence[PrimitivePath],
                   limits: Sequence[_Limits], pieces: Sequence[_RunPiece],
                   blend_at: Sequence[tuple[int, float, float]]) -> None:
        # Samples along the run: each piece split into sub-pieces, sampled evenly.
        s_all, X_all, T_parts, breaks, sub_of = [], [], [], [], []
        n_samples = 0
        subs: list[tuple[int, float, float]] = []   # (piece, s0 local, s1 local)
        for pi, rp in enumerate(pieces):
            L = rp.piece.length
            n_sub = int(min(max(math.ceil(L / SUB_PIECE_LENGTH), 1), 16))
            edges = np.linspace(0.0, L, n_sub + 1)
            s_local = np.linspace(0.0, L, n_sub * (SAMPLES_PER_SUB_PIECE - 1) + 1)
            pts = rp.piece.evaluate(s_local)
            w_s, _ = pts.angular_rates()
            T = np.zeros((s_local.size, 4, 4))
            T[:, :3, :3] = rotations_from_unit_quaternions(pts.quat)
            T[:, :3, 3] = pts.p
            T[:, 3, 3] = 1.0
            breaks.append(n_samples)
            s_all.append(rp.s0 + s_local)
            X_all.append(np.concatenate([pts.p_s, w_s], axis=1))
            T_parts.append(T)
            for j in range(n_sub):
                subs.append((pi, float(edges[j]), float(edges[j + 1])))
            idx = np.minimum(np.arange(s_local.size) // (SAMPLES_PER_SUB_PIECE - 1), n_sub - 1)
            sub_of.append(len(subs) - n_sub + idx)
            n_samples += s_local.size
        u = np.concatenate(s_all)
        X_u = np.concatenate(X_all)
        T_all = np.concatenate(T_parts)
        sample_sub = np.concatenate(sub_of)
        piece_of = np.array([subs[i][0] for i in sample_sub])

        def where(i: int) -> str:
            rp = pieces[int(piece_of[i])]
            into = u[i] - rp.s0
            what = (f'in the blend after {self.label(rp.motion)}' if rp.is_blend
                    else f'in {self.label(rp.motion)}')
            # A pure rotation's path coordinate is its angle.
            amount = f'{into * 1e3:.0f} mm' if rp.translates else f'{into:.3f} rad'
            return f'{amount} {what}, position {np.round(T_all[i, :3, 3], 4).tolist()} m'

        label = (self.label(first) if stop - first == 1
                 else f'{self.label(first)} .. {self.program.label(stop - 1)}')
        jp = self._joint_path(T_all, X_u, u, breaks[1:], label, where)
        # Per sub-piece: Cartesian limits, then the joint caps.
        cart: list[PieceLimits] = []
        full: list[PieceLimits] = []
        binding: list[tuple[float, str]] = []
        qs_abs, qss_abs = np.abs(jp.q_u), np.abs(jp.q_uu)
        for si, (pi, a, b) in enumerate(subs):
            rp = pieces[pi]
            V, A, J = _piece_limits(rp.piece, rp.lim, rp.translates)
            cart.append(PieceLimits(b - a, V, A, J))
            sel = sample_sub == si
            qs, qss = qs_abs[sel].max(axis=0), qss_abs[sel].max(axis=0)
            qd = JOINT_LIMIT_MARGIN * rp.lim.joint_speed
            qdd = JOINT_LIMIT_MARGIN * rp.lim.joint_acceleration
            with np.errstate(divide='ignore', invalid='ignore'):
                v_speed = np.where(qs > 0, qd / qs, np.inf)
                v_acc = np.where(qss > 0, np.sqrt(0.5 * qdd / qss), np.inf)
            Vj = min(V, float(v_speed.min()), float(v_acc.min()))
            with np.errstate(divide='ignore', invalid='ignore'):
                a_j = np.where(qs > 0, (qdd - qss * Vj * Vj) / qs, np.inf)
            Aj = min(A, float(a_j.min()))
            reason = ''
            if Vj < V * (1.0 - 1e-9):
                j = int(np.argmin(np.minimum(v_speed, v_acc)))
                kind = 'speed' if v_speed[j] <= v_acc[j] else 'acceleration'
                worst_of = qs_abs if kind == 'speed' else qss_abs
                i_worst = int(np.flatnonzero(sel)[np.argmax(worst_of[sel][:, j])])
                value, unit = ((rp.lim.joint_speed[j], 'rad/s') if kind == 'speed'
                               else (rp.lim.joint_acceleration[j], 'rad/s^2'))
                reason = (f'{self.model.joint_names[j]} {kind} limit ({value:g} {unit}) '
                          f'{where(i_worst)}')
            binding.append((V / Vj if Vj > 0 else math.inf, reason))
            full.append(PieceLimits(b - a, Vj, Aj, J))
        profile_cart = SpeedProfile(_merge(cart))
        profile = SpeedProfile(_merge(full))
        law: SpeedProfile | ScaledLaw = profile
        if profile.duration < self.settings.min_duration:
            law = ScaledLaw(profile, self.settings.min_duration / profile.duration)
        section = PathSection([rp.piece for rp in pieces], law)
        t0 = self.t
        self._add(section)
        # The timing table: primitive spans meet in the middle of their blends.
        total = section.boundaries[-1]
        mids = [0.0] + [0.5 * (a + b) for _, a, b in blend_at] + [float(total)]
        spans_s = list(zip(mids[:-1], mids[1:]))
        t_full = _times(law, np.array(mids))
        t_cart = _times(profile_cart, np.array(mids))
        n_t = int(min(max(section.duration / 0.005, 200), 20000))
        tt = np.linspace(0.0, section.duration, n_t + 1)
        s_t, sd_t, _ = law.evaluate(tt)
        rows = section.rows(tt)
        v = np.linalg.norm(rows[:, 12:15], axis=1)
        w = np.linalg.norm(rows[:, 15:18], axis=1)
        qd_t = np.stack([np.interp(s_t, u, jp.q_u[:, j]) for j in range(6)], axis=1) * sd_t[
            :, None]
        for i, k in enumerate(range(first, stop)):
            m, path, lim = self.program.motions[k], paths[i], limits[i]
            ta, tb = float(t_full[i]), float(t_full[i + 1])
            in_span = (tt >= ta) & (tt <= tb)
            ratio = np.abs(qd_t[in_span]) / lim.joint_speed
            j = int(np.argmax(ratio.max(axis=0))) if ratio.size else 0
            cart_span = float(t_cart[i + 1] - t_cart[i])
            stretch = (tb - ta) / cart_span if cart_span > 0 else 1.0
            sub_sel = [si for si, (pi, _, _) in enumerate(subs)
                       if spans_s[i][0] <= pieces[pi].s0 + 0.5 * (subs[si][1] + subs[si][2])
                       <= spans_s[i][1]]
            worst = max(sub_sel, key=lambda si: binding[si][0]) if sub_sel else None
            reason = binding[worst][1] if worst is not None and binding[worst][0] > 1.0 + 1e-9 \
                else ''
            if stretch > 1.0 + 1e-3 and reason:
                self.notes.append(f'{self.label(k)}: slowed {stretch:.2f}x by the {reason}')
            self.primitives.append(PrimitiveTiming(
                index=k, kind=m.kind, label=self.program.label(k), t_start=t0 + ta, t_end=t0 + tb,
                length=path.length if path.translates else 0.0, angle=path.angle,
                target=tuple(path.p_goal.tolist()), linear_speed_limit=lim.linear_speed,
                peak_linear_speed=float(v[in_span].max()) if in_span.any() else 0.0,
                peak_angular_speed=float(w[in_span].max()) if in_span.any() else 0.0,
                peak_joint_speed_ratio=float(ratio[:, j].max()) if ratio.size else 0.0,
                peak_joint=self.model.joint_names[j], stretch=stretch,
                stretch_reason=reason if stretch > 1.0 + 1e-3 else ''))
        for (k, _, _), ta, tb in zip(blend_at, _times(law, np.array([x[1] for x in blend_at])),
                                     _times(law, np.array([x[2] for x in blend_at]))):
            self.blends.append(BlendZone(after=k, t_start=t0 + float(ta), t_end=t0 + float(tb),
                                         waypoint=tuple(paths[k - first].p_goal.tolist()),
                                         radius=self.program.motions[k].blend_radius))
        last = paths[-1]
        self.here = _Pose(_pose(last.p_goal, last.quat_goal), last.quat_goal.copy(),
                          jp.q[-1].copy())


def _times(law: SpeedProfile | ScaledLaw, s: Array) -> Array:
    """Times (s) at which a law reaches path coordinates s."""
    if s.size == 0:
        return s
    if isinstance(law, ScaledLaw):
        inner = law.law
        assert isinstance(inner, SpeedProfile)
        out: Array = inner.time_at(s) * law.factor
        return out
    return law.time_at(s)


def _continuous(quat: Array, reference: Array) -> Array:
    out: Array = -quat if float(quat @ reference) < 0.0 else quat
    return out


def plan_program(program: MotionProgram, q_start: ArrayLike, settings: PlanningSettings,
                 T_start: ArrayLike | None = None) -> MotionPlan:
    """Plan a motion program from the arm's present joints, or refuse it.

    Args:
        program: the validated program (targets in its frame_id).
        q_start: (6,) the joints the program starts from (rad, the model's convention).
        settings: model, frame, default limits and the controller's damping.
        T_start: (4, 4) the tool pose it starts from (m, settings.frame_id); default the
            forward kinematics of q_start (a queued program starts at the last one's goal).

    Returns:
        The :class:`MotionPlan` (sections, timing table, notes of stretches).

    Raises:
        PlannerError: an unreachable pose (:class:`UnreachableGoalError`), a joint limit
            crossed along the path (:class:`JointLimitPathError`), a singular pass the
            damping cannot follow (:class:`SingularPathError`), bad geometry (collinear circ
            points, blend radii; :class:`InvalidPoseError`) or timing
            (:class:`InvalidTimingError`), each naming the motion and where.
    """
    q0 = np.asarray(q_start, dtype=np.float64)
    if q0.shape != (6,) or not np.all(np.isfinite(q0)):
        raise PlannerError(f'q_start must be 6 finite joint positions, got {q0.tolist()}')
    planner = _Planner(program, q0, settings, None if T_start is None
                       else np.asarray(T_start, dtype=np.float64))
    return planner.plan()

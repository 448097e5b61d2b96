"""The pieces of a planned trajectory that are sampled: paths with a time law, and ptp moves.

A motion plan (:class:`ur10_planner.motion_plan.MotionPlan`) is a chain of sections, each from
rest to rest: a Cartesian path traversed by a time law (:class:`PathSection`: blended lin and
circ primitives, or one of them timed by a duration), the report's quintic segment
(:class:`SegmentSection`, a lin timed by a duration: exactly today's numbers), or a joint
move (:class:`PtpSection`). Each returns, for section times t (s), the rows of a
:class:`~ur10_planner.segment.PlanSample`: pose, twist and acceleration of the tool in the
base frame.
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ur10_kinematics import (
    DHModel,
    forward_kinematics_and_jacobian,
    quaternion_from_rotation,
    rotations_from_unit_quaternions,
)
from ur10_kinematics.rotations import quaternion_from_rotation_unchecked
from ur10_planner.paths import PathPoints, Piece, qmul
from ur10_planner.segment import CartesianSegment, sample_rows
from ur10_planner.speed_profile import QuinticLaw, ScaledLaw, SpeedProfile
from ur10_planner.time_law import quintic

Array = NDArray[np.float64]
TimeLaw = SpeedProfile | QuinticLaw | ScaledLaw


class PathSection:
    """Cartesian pieces traversed by a time law along their joined arc length.

    Args:
        pieces: the geometric pieces in order (windows of primitives and blends).
        law: the time law of the whole chain (its length is the pieces' total).
    """

    def __init__(self, pieces: Sequence[Piece], law: TimeLaw) -> None:
        self.pieces = tuple(pieces)
        self.law = law
        self.boundaries = np.concatenate([[0.0], np.cumsum([p.length for p in pieces])])
        self._bounds = self.boundaries.tolist()
        self.duration = float(law.duration)

    def points(self, s: ArrayLike) -> tuple[PathPoints, NDArray[np.intp]]:
        """Return the path at section coordinates s (N,), and the piece of each."""
        ss = np.atleast_1d(np.asarray(s, dtype=np.float64))
        k = np.clip(np.searchsorted(self.boundaries, ss, side='right') - 1, 0,
                    len(self.pieces) - 1)
        n = ss.size
        out = {name: np.empty((n, w)) for name, w in (('p', 3), ('p_s', 3), ('p_ss', 3),
                                                      ('quat', 4), ('quat_s', 4),
                                                      ('quat_ss', 4))}
        # The pieces present, ascending (bincount: np.unique imports numpy.ma at its first call).
        for j in np.flatnonzero(np.bincount(k)).tolist():
            sel = k == j
            pts = self.pieces[j].evaluate(ss[sel] - self.boundaries[j])
            for name, arr in out.items():
                arr[sel] = getattr(pts, name)
        return PathPoints(**out), k

    def rows(self, t: ArrayLike) -> Array:
        """Return the (N, SAMPLE_WIDTH) sample rows at section times t (N,) (s)."""
        s, sd, sdd = self.law.evaluate(t)
        pts, _ = self.points(s)
        w_s, w_ss = pts.angular_rates()
        sd2, sdd2, sq = sd[:, None], sdd[:, None], (sd * sd)[:, None]
        return sample_rows(pts.p, rotations_from_unit_quaternions(pts.quat), pts.p_s * sd2,
                           w_s * sd2, pts.p_s * sdd2 + pts.p_ss * sq, w_s * sdd2 + w_ss * sq,
                           pts.quat)


    def row(self, t: float) -> Array:
        """Return the (SAMPLE_WIDTH,) sample row at one section time t (s).

        The same formulas as :meth:`rows` in plain floats (the node timer's per-tick cost).
        """
        s, sd, sdd = self.law.scalar(t)
        j = min(max(bisect_right(self._bounds, s) - 1, 0), len(self.pieces) - 1)
        p, p_s, p_ss, q, q_s, q_ss = self.pieces[j].point(s - self._bounds[j])
        conj = (-q[0], -q[1], -q[2], q[3])
        w_s = [2.0 * x for x in qmul(q_s, conj)[:3]]
        w_ss = [2.0 * x for x in qmul(q_ss, conj)[:3]]
        x, y, z, w = q
        sq = sd * sd
        return np.array([
            *p,
            1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
            2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
            2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
            *(a * sd for a in p_s), *(a * sd for a in w_s),
            *(a * sdd + b * sq for a, b in zip(p_s, p_ss)),
            *(a * sdd + b * sq for a, b in zip(w_s, w_ss)),
            *q])


class SegmentSection:
    """One report segment (a lin timed by a duration): :class:`CartesianSegment` as it is."""

    def __init__(self, segment: CartesianSegment) -> None:
        self.segment = segment
        self.duration = segment.duration

    def rows(self, t: ArrayLike) -> Array:
        """Return the (N, SAMPLE_WIDTH) sample rows at section times t (N,) (s)."""
        data: Array = self.segment.sample(np.atleast_1d(np.asarray(t, dtype=np.float64))).data
        return data

    def row(self, t: float) -> Array:
        """Return the (SAMPLE_WIDTH,) sample row at one section time t (s)."""
        data: Array = self.segment.sample(float(t)).data
        return data


class PtpSection:
    """A synchronized joint move ``q(t) = q_start + r(t / T) (q_goal - q_start)``, r quintic.

    The tool's pose is the forward kinematics of q(t), its twist ``J q_dot`` and its
    acceleration ``J q_ddot + J_dot q_dot`` (J_dot by a central difference along the joint
    line, relative error about 1e-10).

    Args:
        q_start, q_goal: (6,) joints (rad, model convention).
        duration: s (> 0; 0 only when q_start == q_goal).
        model: the kinematic model.
    """

    _EPS = 1e-5

    def __init__(self, q_start: ArrayLike, q_goal: ArrayLike, duration: float,
                 model: DHModel) -> None:
        self.q_start = np.array(q_start, dtype=np.float64)
        self.q_goal = np.array(q_goal, dtype=np.float64)
        self.delta = self.q_goal - self.q_start
        self.duration = float(duration)
        self.model = model
        T0 = forward_kinematics_and_jacobian(self.q_start, model)[0]
        self._quat_start = quaternion_from_rotation(T0[:3, :3])

    def joints(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """Return ``(q, q_dot, q_ddot)`` (N, 6) (rad, rad/s, rad/s^2) at times t (N,)."""
        tt = np.atleast_1d(np.asarray(t, dtype=np.float64))
        r, rd, rdd = quintic(tt, self.duration)
        d = self.delta
        return (self.q_start + r[:, None] * d, rd[:, None] * d, rdd[:, None] * d)

    def rows(self, t: ArrayLike) -> Array:
        """Return the (N, SAMPLE_WIDTH) sample rows at section times t (N,) (s)."""
        tt = np.atleast_1d(np.asarray(t, dtype=np.float64))
        r, rd, rdd = quintic(tt, self.duration)
        d, e = self.delta, self._EPS
        n = tt.size
        q = np.concatenate([self.q_start + (r + off)[:, None] * d for off in (0.0, e, -e)])
        T_all, J_all = forward_kinematics_and_jacobian(q, self.model)
        T, J, J_plus, J_minus = T_all[:n], J_all[:n], J_all[n:2 * n], J_all[2 * n:]
        twist = (J @ d) * rd[:, None]
        # d/dt (J q_dot) = J q_ddot + (dJ/dr r_dot) (d r_dot) = J d r_ddot + (dJ/dr d) r_dot^2
        dJ_d = ((J_plus - J_minus) @ d) / (2.0 * e)
        accel = (J @ d) * rdd[:, None] + dJ_d * (rd * rd)[:, None]
        quat = _quaternions_continuous(T[:, :3, :3], self._quat_start)
        return sample_rows(T[:, :3, 3], T[:, :3, :3], twist[:, :3], twist[:, 3:], accel[:, :3],
                           accel[:, 3:], quat)


    def row(self, t: float) -> Array:
        """Return the (SAMPLE_WIDTH,) sample row at one section time t (s)."""
        out: Array = self.rows(np.array([t]))[0]
        return out


def _quaternions_continuous(R: Array, reference: Array) -> Array:
    """Quaternions (N, 4) of rotations (N, 3, 3), each with the sign nearest ``reference``."""
    quat = np.array([quaternion_from_rotation_unchecked(m) for m in R])
    sign = np.where(quat @ reference < 0.0, -1.0, 1.0)
    out: Array = quat * sign[:, None]
    return out


class RestSection:
    """One pose held at rest for ``duration`` s (a start delayed, ur10_planner.replace).

    Args:
        row: the (SAMPLE_WIDTH,) sample row of the pose; its twist and acceleration are set
            to 0.
        duration: s.
    """

    def __init__(self, row: ArrayLike, duration: float) -> None:
        self._row = np.array(row, dtype=np.float64)
        self._row[12:24] = 0.0  # twist and acceleration
        self.duration = float(duration)

    def rows(self, t: ArrayLike) -> Array:
        """Return the (N, SAMPLE_WIDTH) rows at section times t (N,) (s): the pose, at rest."""
        out: Array = np.tile(self._row, (np.size(t), 1))
        return out

    def row(self, t: float) -> Array:
        """Return the (SAMPLE_WIDTH,) row at section time t (s)."""
        out: Array = self._row.copy()
        return out


Section = PathSection | SegmentSection | PtpSection | RestSection
"""A part of a motion plan from rest to rest."""

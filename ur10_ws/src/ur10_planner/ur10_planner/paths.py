"""Tool paths as geometry: lines, arcs and the blends between them, by arc length.

A path piece gives, for path coordinates ``s`` (m along the tool's path; rad of rotation for a
pure rotation), the tool position ``p(s)`` and its first two derivatives, and the orientation
as a unit quaternion ``q(s)`` (x, y, z, w) with its first two derivatives: a
:class:`PathPoints`. The time law (:mod:`ur10_planner.speed_profile`) then gives ``s(t)``, and
the motion follows by the chain rule: ``v = p_s s_dot``, ``a = p_s s_ddot + p_ss s_dot^2``, the
angular velocity ``w = w_s s_dot`` with ``w_s = 2 vec(q_s (x) q*)``, and
``w_dot = w_s s_ddot + w_ss s_dot^2`` with ``w_ss = 2 vec(q_ss (x) q*)`` (base axes).

* :class:`PrimitivePath`: one lin (straight line) or circ (circular arc) from a start pose to
  a goal pose, the orientation turned about the fixed axis of start -> goal in proportion to
  the arc length (the report's axis-angle law, eq 35-40, on the path parameter). A lin that
  only turns is parametrized by its angle.
* :class:`Blend`: the curve that replaces the last ``r`` metres of one path and the first
  ``r`` metres of the next: ``(1 - h) pA + h pB`` with h the quintic step of the blend
  parameter, so that position, tangent and curvature meet both paths at its ends (velocity
  and acceleration continuous at any speed); the orientation is the normalized quaternion
  blend on the same parameter. It is traversed by its own arc length (computed by
  Gauss-Legendre quadrature and inverted by Newton's method), so the tool keeps the speed
  the time law gives through the corner: no dip where the limits allow.
* :class:`Window`: the part of a primitive path between two arc lengths (what is left of it
  between its blends).

Each piece evaluates N coordinates at once (``evaluate``: numpy, for planning, checks and
``planned_path``) and one coordinate in plain floats (``point``: the node timer's sample,
where numpy's per-call cost on tiny arrays would dominate); both compute the same formulas.
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ur10_kinematics import quaternion_multiply
from ur10_planner.errors import InvalidPoseError

Array = NDArray[np.float64]
Vec = tuple[float, ...]
Point = tuple[Vec, Vec, Vec, Vec, Vec, Vec]
"""One path coordinate in plain floats: ``(p, p_s, p_ss, quat, quat_s, quat_ss)`` as in
:class:`PathPoints`."""

COLLINEAR_TOLERANCE = 1e-6
"""m: a circ's interim point closer than this to the line through start and goal (or its
centre closer than this to the chord) makes the arc undefined: refused."""

CENTER_TOLERANCE = 1e-4
"""m: the largest difference between the distances of a circ's centre from start and goal."""

MAX_BLEND_TURN = math.radians(175.0)
"""rad: the largest change of direction a blend takes; a near reversal would have to stop."""


@dataclass(frozen=True)
class PathPoints:
    """Positions and orientations of a path at N path coordinates, with two derivatives.

    Attributes:
        p, p_s, p_ss: (N, 3) position (m) and its first and second derivatives by the path
            coordinate.
        quat, quat_s, quat_ss: (N, 4) unit quaternion (x, y, z, w) and its derivatives.
    """

    p: Array
    p_s: Array
    p_ss: Array
    quat: Array
    quat_s: Array
    quat_ss: Array

    def angular_rates(self) -> tuple[Array, Array]:
        """Return ``(w_s, w_ss)`` (N, 3): angular velocity per unit path and its derivative."""
        conj = self.quat * np.array([-1.0, -1.0, -1.0, 1.0])
        w_s = 2.0 * quaternion_multiply(self.quat_s, conj)[:, :3]
        w_ss = 2.0 * quaternion_multiply(self.quat_ss, conj)[:, :3]
        return w_s, w_ss


def qmul(a: Vec, b: Vec) -> Vec:
    """The Hamilton product of two quaternions (x, y, z, w) in plain floats."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + bw * ax + ay * bz - az * by, aw * by + bw * ay + az * bx - ax * bz,
            aw * bz + bw * az + ax * by - ay * bx, aw * bw - ax * bx - ay * by - az * bz)


def _geodesic(q0: Array, axis: Array, rate: float, phi: Array
              ) -> tuple[Array, Array, Array]:
    """``q0 (x) exp(phi u / 2)`` and its derivatives by the path: phi = rate * path."""
    half = 0.5 * phi
    c, s = np.cos(half)[:, None], np.sin(half)[:, None]
    e = np.concatenate([s * axis, c], axis=1)
    de = 0.5 * rate * np.concatenate([c * axis, -s], axis=1)
    dde = -(0.5 * rate) ** 2 * e
    return (quaternion_multiply(q0, e), quaternion_multiply(q0, de),
            quaternion_multiply(q0, dde))


class PrimitivePath:
    """The path of one lin or circ primitive, by arc length (angle for a pure rotation).

    Args:
        p_start, p_goal: (3,) start and goal positions (m, base frame).
        quat_start: (4,) unit start orientation (x, y, z, w); the goal's sign follows it.
        axis_start: (3,) unit rotation axis of start -> goal in the start frame.
        angle: rad in [0, pi], the rotation of start -> goal.
        center: (3,) the arc's centre for a circ, None for a line.
        normal: (3,) unit normal of the arc's plane (the arc turns positively about it).
        arc_angle: rad, the angle the arc sweeps (circ only).

    Attributes:
        kind: ``'lin'``, ``'circ'`` or ``'rotation'`` (a lin that only turns).
        length: m of path (rad for a rotation).
        rotation_per_length: rad of orientation per unit of path (theta / length).
        curvature: 1/m (0 for a line).
    """

    def __init__(self, p_start: ArrayLike, p_goal: ArrayLike, quat_start: ArrayLike,
                 axis_start: ArrayLike, angle: float, center: ArrayLike | None = None,
                 normal: ArrayLike | None = None, arc_angle: float = 0.0) -> None:
        self.p_start = np.array(p_start, dtype=np.float64)
        self.p_goal = np.array(p_goal, dtype=np.float64)
        self.quat_start = np.array(quat_start, dtype=np.float64)
        self.axis_start = np.array(axis_start, dtype=np.float64)
        self.angle = float(angle)
        self.center = None if center is None else np.array(center, dtype=np.float64)
        if self.center is not None:
            assert normal is not None
            self.kind = 'circ'
            self.radius = float(np.linalg.norm(self.p_start - self.center))
            self._e1 = (self.p_start - self.center) / self.radius
            self._e2 = np.cross(np.asarray(normal, dtype=np.float64), self._e1)
            self.arc_angle = float(arc_angle)
            self.length = self.radius * self.arc_angle
            self.curvature = 1.0 / self.radius
        else:
            delta = self.p_goal - self.p_start
            distance = float(np.linalg.norm(delta))
            self.kind = 'lin' if distance > 0.0 else 'rotation'
            self.length = distance if distance > 0.0 else self.angle
            self._direction = delta / distance if distance > 0.0 else np.zeros(3)
            self.curvature = 0.0
        self.rotation_per_length = self.angle / self.length if self.length > 0.0 else 0.0
        self._rate = self.rotation_per_length if self.kind != 'rotation' else 1.0
        self._q0 = tuple(self.quat_start.tolist())
        self._u = tuple(self.axis_start.tolist())
        self._p0 = tuple(self.p_start.tolist())
        if self.center is not None:
            self._c = tuple(self.center.tolist())
            self._e1t, self._e2t = tuple(self._e1.tolist()), tuple(self._e2.tolist())
        else:
            self._d = tuple(self._direction.tolist())
        self.quat_goal = self.evaluate(np.array([self.length])).quat[0]

    @property
    def translates(self) -> bool:
        """True when the tool position moves (a lin with distance, every circ)."""
        return self.kind != 'rotation'

    def evaluate(self, s: ArrayLike) -> PathPoints:
        """Return the path at coordinates ``s`` (N,) (m, or rad for a rotation; not clamped)."""
        ss = np.atleast_1d(np.asarray(s, dtype=np.float64))
        p, p_s, p_ss = self.positions(ss)
        rate = self.rotation_per_length if self.kind != 'rotation' else 1.0
        quat, quat_s, quat_ss = _geodesic(self.quat_start, self.axis_start, rate, rate * ss)
        return PathPoints(p, p_s, p_ss, quat, quat_s, quat_ss)

    def point(self, s: float) -> Point:
        """Return the path at one coordinate s (plain floats; see :meth:`evaluate`)."""
        if self.center is not None:
            r = self.radius
            phi = s / r
            c, sn = math.cos(phi), math.sin(phi)
            radial = tuple(c * a + sn * b for a, b in zip(self._e1t, self._e2t))
            p: Vec = tuple(o + r * x for o, x in zip(self._c, radial))
            p_s: Vec = tuple(-sn * a + c * b for a, b in zip(self._e1t, self._e2t))
            p_ss: Vec = tuple(-x / r for x in radial)
        else:
            p = tuple(o + s * d for o, d in zip(self._p0, self._d))
            p_s, p_ss = self._d, (0.0, 0.0, 0.0)
        rate = self._rate
        half = 0.5 * rate * s
        c, sn = math.cos(half), math.sin(half)
        ux, uy, uz = self._u
        k = 0.5 * rate
        e = (sn * ux, sn * uy, sn * uz, c)
        de = (k * c * ux, k * c * uy, k * c * uz, -k * sn)
        dde = tuple(-k * k * x for x in e)
        q0 = self._q0
        return p, p_s, p_ss, qmul(q0, e), qmul(q0, de), qmul(q0, dde)

    def positions(self, s: Array) -> tuple[Array, Array, Array]:
        """Return ``(p, p_s, p_ss)`` (N, 3) at coordinates ``s`` (N,): the position alone."""
        ss = s
        n = ss.size
        if self.center is not None:
            phi = ss / self.radius
            c, sn = np.cos(phi)[:, None], np.sin(phi)[:, None]
            radial = c * self._e1 + sn * self._e2
            p = self.center + self.radius * radial
            p_s = -sn * self._e1 + c * self._e2
            p_ss = -radial / self.radius
        else:
            p = self.p_start + ss[:, None] * self._direction
            p_s = np.broadcast_to(self._direction, (n, 3)).copy()
            p_ss = np.zeros((n, 3))
        return p, p_s, p_ss


def arc_through(p_start: Array, p_interim: Array, p_goal: Array
                ) -> tuple[Array, Array, float]:
    """Return ``(center, normal, arc_angle)`` of the circle through three points (m).

    The arc runs from p_start through p_interim to p_goal, turning positively about normal.

    Raises:
        InvalidPoseError: the three points are (nearly) collinear or two of them coincide,
            with the distance of the interim point from the line through the other two.
    """
    a, b = p_interim - p_start, p_goal - p_start
    n = np.cross(a, b)
    chord = float(np.linalg.norm(b))
    for what, d in (('start and position', chord),
                    ('start and interim_position', float(np.linalg.norm(a))),
                    ('interim_position and position', float(np.linalg.norm(p_goal - p_interim)))):
        if d < COLLINEAR_TOLERANCE:
            raise InvalidPoseError(f'circ: {what} coincide ({d:.3g} m apart): no arc is defined')
    offset = float(np.linalg.norm(n)) / chord
    if offset < COLLINEAR_TOLERANCE:
        raise InvalidPoseError(
            f'circ: start {np.round(p_start, 6).tolist()}, interim_position '
            f'{np.round(p_interim, 6).tolist()} and position {np.round(p_goal, 6).tolist()} m are '
            f'collinear (the interim point is {offset:.3g} m from the line through the others, '
            f'below {COLLINEAR_TOLERANCE:g} m): no arc is defined')
    n2 = float(n @ n)
    center = p_start + (float(a @ a) * np.cross(b, n) + float(b @ b) * np.cross(n, a)) / (
        2.0 * n2)
    normal = n / math.sqrt(n2)
    return center, normal, _swept(p_start - center, p_goal - center, normal)


def arc_about(p_start: Array, center: Array, p_goal: Array) -> tuple[Array, Array, float]:
    """Return ``(center, normal, arc_angle)`` of the shorter arc about ``center`` (m).

    The centre is moved within :data:`CENTER_TOLERANCE` onto the bisector of start and goal,
    so that the arc passes exactly through both.

    Raises:
        InvalidPoseError: the centre is not equidistant from start and goal (the two
            distances and their difference), start and goal coincide or lie on opposite sides
            of the centre (half a turn: the plane is not defined; give interim_position).
    """
    r0, r1 = float(np.linalg.norm(p_start - center)), float(np.linalg.norm(p_goal - center))
    if abs(r0 - r1) > CENTER_TOLERANCE:
        raise InvalidPoseError(
            f'circ: center {np.round(center, 6).tolist()} is {r0:.6f} m from the start and '
            f'{r1:.6f} m from position: not equidistant (difference {abs(r0 - r1):.3g} m, '
            f'tolerance {CENTER_TOLERANCE:g} m)')
    chord = p_goal - p_start
    if float(np.linalg.norm(chord)) < COLLINEAR_TOLERANCE:
        raise InvalidPoseError('circ: start and position coincide: a full circle is not '
                               'offered')
    n = np.cross(p_start - center, p_goal - center)
    if float(np.linalg.norm(n)) < COLLINEAR_TOLERANCE * max(r0, 1e-3):
        raise InvalidPoseError('circ: start and position lie on opposite sides of center (half '
                               'a turn): the plane of the arc is not defined; give '
                               'interim_position instead')
    normal = n / float(np.linalg.norm(n))
    mid = 0.5 * (p_start + p_goal)
    u = chord / float(np.linalg.norm(chord))
    c = center - float((center - mid) @ u) * u  # onto the bisector plane
    c = c - float((c - mid) @ normal) * normal  # and into the plane of the arc
    return c, normal, _swept(p_start - c, p_goal - c, normal)


def _swept(r_start: Array, r_goal: Array, normal: Array) -> float:
    """The angle (0, 2 pi) from r_start to r_goal turning positively about normal."""
    ang = math.atan2(float(np.cross(r_start, r_goal) @ normal), float(r_start @ r_goal))
    return ang if ang > 0.0 else ang + 2.0 * math.pi


class Window:
    """The part ``[s0, s1]`` of a :class:`PrimitivePath`, by its own arc length from 0."""

    def __init__(self, path: PrimitivePath, s0: float, s1: float) -> None:
        self.path = path
        self.s0 = float(s0)
        self.length = float(s1) - float(s0)
        self.curvature_max = path.curvature
        self.rotation_rate_max = path.rotation_per_length if path.translates else 1.0
        self.rotation_rate_change_max = 0.0

    def evaluate(self, s: ArrayLike) -> PathPoints:
        """Return the path at ``s`` (N,) from the window's start."""
        return self.path.evaluate(np.asarray(s, dtype=np.float64) + self.s0)

    def point(self, s: float) -> Point:
        """Return the path at one coordinate s from the window's start (plain floats)."""
        return self.path.point(s + self.s0)


_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)
_GL_INTERVALS = 128


def _step(lam: Array) -> tuple[Array, Array, Array]:
    """The quintic step h(lam) = 10 lam^3 - 15 lam^4 + 6 lam^5 and its two derivatives."""
    l2 = lam * lam
    h = l2 * lam * (10.0 + lam * (-15.0 + 6.0 * lam))
    dh = 30.0 * l2 * (1.0 - lam) ** 2
    ddh = 60.0 * lam * (1.0 - lam) * (1.0 - 2.0 * lam)
    return h, dh, ddh


class Blend:
    """The blend between the end of path A and the start of path B, radius ``r`` (m).

    On the blend parameter lam in [0, 1], A's coordinate is ``a = length_A - r + r lam`` and
    B's ``b = r lam``; position ``P = (1 - h) pA(a) + h pB(b)`` and quaternion
    ``normalize((1 - h) qA(a) + h qB(b))``, h the quintic step (zero slope and curvature at
    both ends). Its coordinate is its own arc length s in [0, length].

    Raises:
        InvalidPoseError: the paths turn by more than :data:`MAX_BLEND_TURN` at the waypoint.
    """

    def __init__(self, path_a: PrimitivePath, path_b: PrimitivePath, radius: float) -> None:
        self.path_a, self.path_b, self.radius = path_a, path_b, float(radius)
        t_a = path_a.evaluate(np.array([path_a.length])).p_s[0]
        t_b = path_b.evaluate(np.array([0.0])).p_s[0]
        self.turn = math.acos(max(-1.0, min(1.0, float(t_a @ t_b))))
        """rad: the change of direction at the waypoint."""
        if self.turn > MAX_BLEND_TURN:
            raise InvalidPoseError(
                f'the path turns by {math.degrees(self.turn):.1f} degrees at the waypoint '
                f'(above {math.degrees(MAX_BLEND_TURN):.0f}): a near reversal cannot be '
                'blended, the tool would have to stop (set blend_radius 0)')
        edges = np.linspace(0.0, 1.0, _GL_INTERVALS + 1)
        self._edges = edges
        self._cumulative = np.concatenate([[0.0], np.cumsum(self._integral(edges[:-1],
                                                                          edges[1:]))])
        self.length = float(self._cumulative[-1])
        """m: the blend's arc length."""
        self._hermite = self._inverse_table()
        lam = np.linspace(0.0, 1.0, 65)
        pts = self._at_lambda(lam)
        sigma = np.linalg.norm(pts.p_s, axis=1)
        tangent = pts.p_s / sigma[:, None]
        along = np.sum(tangent * pts.p_ss, axis=1)
        curvature = np.linalg.norm(pts.p_ss - along[:, None] * tangent, axis=1) / sigma ** 2
        s_pts = self._by_length(pts, sigma, along)
        w_s, w_ss = s_pts.angular_rates()
        # Sampled maxima, with a margin for what lies between the samples.
        self.curvature_max = 1.05 * float(curvature.max())
        """1/m: the largest curvature (sampled, 5 % margin)."""
        self.rotation_rate_max = 1.05 * float(np.linalg.norm(w_s, axis=1).max())
        """rad/m: the largest angular velocity per metre of path."""
        self.rotation_rate_change_max = 1.05 * float(np.linalg.norm(w_ss, axis=1).max())
        """rad/m^2: the largest change of it."""

    def _at_lambda(self, lam: Array) -> PathPoints:
        """The blend and its derivatives by the blend parameter lam (not by arc length)."""
        r = self.radius
        A = self.path_a.evaluate(self.path_a.length - r + r * lam)
        B = self.path_b.evaluate(r * lam)
        h, dh, ddh = (x[:, None] for x in _step(lam))
        dp = B.p - A.p
        p = A.p + h * dp
        p1 = (1.0 - h) * r * A.p_s + h * r * B.p_s + dh * dp
        p2 = ((1.0 - h) * r * r * A.p_ss + h * r * r * B.p_ss + 2.0 * dh * r * (B.p_s - A.p_s)
              + ddh * dp)
        dq = B.quat - A.quat
        m = A.quat + h * dq
        m1 = (1.0 - h) * r * A.quat_s + h * r * B.quat_s + dh * dq
        m2 = ((1.0 - h) * r * r * A.quat_ss + h * r * r * B.quat_ss
              + 2.0 * dh * r * (B.quat_s - A.quat_s) + ddh * dq)
        n = np.linalg.norm(m, axis=1)[:, None]
        q = m / n
        n1 = np.sum(q * m1, axis=1)[:, None]
        q1 = (m1 - q * n1) / n
        n2 = np.sum(q1 * m1 + q * m2, axis=1)[:, None]
        q2 = (m2 - 2.0 * q1 * n1 - q * n2) / n
        return PathPoints(p, p1, p2, q, q1, q2)

    def _speed(self, lam: Array) -> Array:
        """|dP/dlam| (m per unit lam)."""
        r = self.radius
        pa, pa_s, _ = self.path_a.positions(self.path_a.length - r + r * lam)
        pb, pb_s, _ = self.path_b.positions(r * lam)
        h, dh, _ = (x[:, None] for x in _step(lam))
        p1 = (1.0 - h) * r * pa_s + h * r * pb_s + dh * (pb - pa)
        speed: Array = np.linalg.norm(p1, axis=1)
        return speed

    def _integral(self, lo: Array, hi: Array) -> Array:
        """Arc length from lam = lo to lam = hi (arrays), 8-point Gauss-Legendre."""
        half = 0.5 * (hi - lo)
        nodes = (0.5 * (hi + lo))[:, None] + half[:, None] * _GL_X[None, :]
        values = self._speed(nodes.ravel()).reshape(nodes.shape)
        out: Array = half * (values @ _GL_W)
        return out

    def _length_at(self, lam: Array) -> Array:
        """Arc length S(lam) from the blend's start (m)."""
        i = np.clip((lam * _GL_INTERVALS).astype(np.intp), 0, _GL_INTERVALS - 1)
        out: Array = self._cumulative[i] + self._integral(self._edges[i], lam)
        return out

    def _inverse_table(self) -> tuple[list[float], list[float], list[float], list[float]] | None:
        """The quintic Hermite table of lam(S) on the quadrature edges, or None.

        At each edge: S, lam, dlam/dS = 1 / sigma and d2lam/dS2 = -sigma' / sigma^3 (sigma =
        |dP/dlam|). It is used when its points lie within 1e-11 x the blend's length of
        Newton's at the interval midpoints (checked here), which makes an evaluation a
        polynomial instead of a Newton iteration of quadratures.
        """
        lam = self._edges
        r = self.radius
        pa, pa_s, pa_ss = self.path_a.positions(self.path_a.length - r + r * lam)
        pb, pb_s, pb_ss = self.path_b.positions(r * lam)
        h, dh, ddh = (x[:, None] for x in _step(lam))
        dp = pb - pa
        p1 = (1.0 - h) * r * pa_s + h * r * pb_s + dh * dp
        p2 = ((1.0 - h) * r * r * pa_ss + h * r * r * pb_ss + 2.0 * dh * r * (pb_s - pa_s)
              + ddh * dp)
        sigma = np.linalg.norm(p1, axis=1)
        d_sigma = np.sum(p1 * p2, axis=1) / sigma
        table = (self._cumulative.tolist(), lam.tolist(), (1.0 / sigma).tolist(),
                 (-d_sigma / sigma ** 3).tolist())
        mid = 0.5 * (self._cumulative[1:] + self._cumulative[:-1])
        exact = self._newton(mid, np.interp(mid, self._cumulative, self._edges))
        approx = _hermite(table, mid)
        # Accepted when the point it gives is within 1e-11 of the blend's length of the exact
        # one everywhere (the table's error scales with the radius: the bound does too).
        worst = float(np.max(np.abs(approx - exact))) * float(sigma.max())
        return table if worst <= 1e-11 * self.length else None

    def _lambda_at(self, s: Array) -> Array:
        """The blend parameter at arc lengths s: the Hermite table, else Newton."""
        if self._hermite is not None:
            return _hermite(self._hermite, s)
        return self._newton(s, np.interp(s, self._cumulative, self._edges))

    def _newton(self, s: Array, lam: Array) -> Array:
        """Newton's method on S(lam) = s from the guess lam."""
        for _ in range(8):
            error = self._length_at(lam) - s
            if np.all(np.abs(error) <= 1e-14 * max(self.length, 1e-9)):
                break
            lam = np.clip(lam - error / np.maximum(self._speed(lam), 1e-300), 0.0, 1.0)
        return lam

    @staticmethod
    def _by_length(pts: PathPoints, sigma: Array, along: Array) -> PathPoints:
        """Derivatives by arc length from those by lam: d/ds = (1 / sigma) d/dlam."""
        sig = sigma[:, None]
        tangent = pts.p_s / sig
        p_ss = (pts.p_ss - along[:, None] * tangent) / sig ** 2
        d_sigma = along[:, None]  # d sigma / d lam = tangent . P''
        q_s = pts.quat_s / sig
        q_ss = (pts.quat_ss - pts.quat_s * d_sigma / sig) / sig ** 2
        return PathPoints(pts.p, tangent, p_ss, pts.quat, q_s, q_ss)

    def point(self, s: float) -> Point:
        """Return the blend at one arc length s (m; clamped; plain floats)."""
        s = min(max(s, 0.0), self.length)
        if self._hermite is None:
            pts = self.evaluate(np.array([s]))
            return (tuple(pts.p[0].tolist()), tuple(pts.p_s[0].tolist()),
                    tuple(pts.p_ss[0].tolist()), tuple(pts.quat[0].tolist()),
                    tuple(pts.quat_s[0].tolist()), tuple(pts.quat_ss[0].tolist()))
        lam = _hermite_scalar(self._hermite, s)
        r = self.radius
        a_p, a_s, a_ss, a_q, a_qs, a_qss = self.path_a.point(self.path_a.length - r + r * lam)
        b_p, b_s, b_ss, b_q, b_qs, b_qss = self.path_b.point(r * lam)
        l2 = lam * lam
        h = l2 * lam * (10.0 + lam * (-15.0 + 6.0 * lam))
        dh = 30.0 * l2 * (1.0 - lam) ** 2
        ddh = 60.0 * lam * (1.0 - lam) * (1.0 - 2.0 * lam)
        g, rr = 1.0 - h, r * r
        dp = [b - a for a, b in zip(a_p, b_p)]
        p = tuple(a + h * d for a, d in zip(a_p, dp))
        p1 = [g * r * a + h * r * b + dh * d for a, b, d in zip(a_s, b_s, dp)]
        p2 = [g * rr * a2 + h * rr * b2 + 2.0 * dh * r * (b1 - a1) + ddh * d
              for a1, b1, a2, b2, d in zip(a_s, b_s, a_ss, b_ss, dp)]
        dq = [b - a for a, b in zip(a_q, b_q)]
        m = [a + h * d for a, d in zip(a_q, dq)]
        m1 = [g * r * a + h * r * b + dh * d for a, b, d in zip(a_qs, b_qs, dq)]
        m2 = [g * rr * a2 + h * rr * b2 + 2.0 * dh * r * (b1 - a1) + ddh * d
              for a1, b1, a2, b2, d in zip(a_qs, b_qs, a_qss, b_qss, dq)]
        n = math.sqrt(sum(x * x for x in m))
        q = [x / n for x in m]
        n1 = sum(a * b for a, b in zip(q, m1))
        q1 = [(b - a * n1) / n for a, b in zip(q, m1)]
        n2 = sum(a * b + c * d for a, b, c, d in zip(q1, m1, q, m2))
        q2 = [(c - 2.0 * a * n1 - b * n2) / n for a, b, c in zip(q1, q, m2)]
        # By arc length: d/ds = (1 / sigma) d/dlam.
        sigma = math.sqrt(sum(x * x for x in p1))
        along = sum(a * b for a, b in zip(p1, p2)) / sigma
        tangent = tuple(x / sigma for x in p1)
        s2 = sigma * sigma
        p_ss = tuple((b - along * t) / s2 for t, b in zip(tangent, p2))
        q_s = tuple(x / sigma for x in q1)
        q_ss = tuple((b - a * along / sigma) / s2 for a, b in zip(q1, q2))
        return p, tangent, p_ss, tuple(q), q_s, q_ss

    def evaluate(self, s: ArrayLike) -> PathPoints:
        """Return the blend at arc lengths ``s`` (N,) from its start (m; clamped)."""
        ss = np.clip(np.atleast_1d(np.asarray(s, dtype=np.float64)), 0.0, self.length)
        pts = self._at_lambda(self._lambda_at(ss))
        sigma = np.linalg.norm(pts.p_s, axis=1)
        along = np.sum(pts.p_s * pts.p_ss, axis=1) / sigma
        return self._by_length(pts, sigma, along)


def _hermite(table: tuple[list[float], list[float], list[float], list[float]],
             s: Array) -> Array:
    """The quintic Hermite interpolant of a table (x, y, y', y'') at x = s (N,)."""
    X, Y, D1, D2 = (np.asarray(c) for c in table)
    i = np.clip(np.searchsorted(X, s, side='right') - 1, 0, len(X) - 2)
    H = X[i + 1] - X[i]
    t = np.clip((s - X[i]) / H, 0.0, 1.0)
    t2 = t * t
    t3 = t2 * t
    t4, t5 = t3 * t, t3 * t2
    out: Array = ((1 - 10 * t3 + 15 * t4 - 6 * t5) * Y[i]
                  + (t - 6 * t3 + 8 * t4 - 3 * t5) * H * D1[i]
                  + (0.5 * t2 - 1.5 * t3 + 1.5 * t4 - 0.5 * t5) * H * H * D2[i]
                  + (10 * t3 - 15 * t4 + 6 * t5) * Y[i + 1]
                  + (-4 * t3 + 7 * t4 - 3 * t5) * H * D1[i + 1]
                  + (0.5 * t3 - t4 + 0.5 * t5) * H * H * D2[i + 1])
    return out


def _hermite_scalar(table: tuple[list[float], list[float], list[float], list[float]],
                    s: float) -> float:
    """:func:`_hermite` at one x (plain floats)."""
    X, Y, D1, D2 = table
    i = min(max(bisect_right(X, s) - 1, 0), len(X) - 2)
    H = X[i + 1] - X[i]
    t = min(max((s - X[i]) / H, 0.0), 1.0)
    t2 = t * t
    t3 = t2 * t
    t4, t5 = t3 * t, t3 * t2
    return ((1 - 10 * t3 + 15 * t4 - 6 * t5) * Y[i]
            + (t - 6 * t3 + 8 * t4 - 3 * t5) * H * D1[i]
            + (0.5 * t2 - 1.5 * t3 + 1.5 * t4 - 0.5 * t5) * H * H * D2[i]
            + (10 * t3 - 15 * t4 + 6 * t5) * Y[i + 1]
            + (-4 * t3 + 7 * t4 - 3 * t5) * H * D1[i + 1]
            + (0.5 * t3 - t4 + 0.5 * t5) * H * H * D2[i + 1])


Piece = Window | Blend
"""A part of a section's path: what the time law traverses, one after the other."""

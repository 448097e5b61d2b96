"""Cartesian segment: straight-line position and axis-angle orientation on a quintic time law.

requirements section 4 (report eq 31-40): from ``T_start = (Ri, xi)`` to ``T_goal = (Rf, xf)``,

    xd(t) = xi + r(t) (xf - xi),        Rd(t) = Ri rot(u, r(t) theta),  rot(u, theta) = Ri^T Rf
    xd_dot = r_dot (xf - xi),           wd = r_dot theta (Ri u)          (base axes)
    xd_ddot = r_ddot (xf - xi),         wd_dot = r_ddot theta (Ri u)

where u is the rotation axis in the start frame. Since u is fixed, Rd(t) is the geodesic
(SLERP) from Ri to Rf, and the angular acceleration has no centripetal term.

The edge cases the report got wrong or skipped:

* theta = 0: no rotation, the orientation stays Ri (any axis; (0, 0, 1) is used);
* theta = pi: S = 0 as at theta = 0, yet the rotation is a half turn; the axis comes from the
  symmetric part of ``Ri^T Rf`` (:func:`ur10_kinematics.axis_angle_from_rotation`);
* rotations written to a few digits (the report's Rf, off SO(3) by 7e-5): a rotation within
  :data:`ORTHONORMALIZE_TOLERANCE` (1e-3 on ``max|R^T R - I| + |det R - 1|``) is replaced by
  the nearest rotation matrix (polar decomposition); beyond it the pose is rejected with
  :class:`RotationNotOrthonormalError`, never silently used;
* zero-length moves (same pose): every velocity is 0; with limits the duration is then
  ``min_duration``, which may be 0.

Implementation note: every sampled quantity (position, rotation, quaternion, velocities and
accelerations) is linear in ten scalar functions of t (1, r, sin(r theta), 1 - cos(r theta),
r_dot, ...), so sampling is one small matrix product: ``coefficients(t) @ M``. That makes the
vectorized path (N times) and the scalar path (the node's timer) the same formula.
"""

from __future__ import annotations

import math
from typing import overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ur10_kinematics import (
    axis_angle_from_rotation,
    KinematicsError,
    orthonormalize_rotation,
    quaternion_from_rotation,
    skew,
)
from ur10_kinematics.rotations import ORTHONORMALIZE_TOLERANCE
from ur10_planner.errors import InvalidPoseError, InvalidTimingError, RotationNotOrthonormalError
from ur10_planner.time_law import (
    minimum_duration,
    quintic,
    QUINTIC_PEAK_ACCELERATION,
    QUINTIC_PEAK_SPEED,
    quintic_scalar,
)

__all__ = ['as_pose', 'CartesianSegment', 'ORTHONORMALIZE_TOLERANCE', 'PlanSample',
           'SAMPLE_WIDTH', 'sample_rows']

# Layout of one sample row: position, rotation (row-major), linear velocity, angular velocity,
# linear acceleration, angular acceleration, quaternion (x, y, z, w).
_POS = slice(0, 3)
_ROT = slice(3, 12)
_LIN_VEL = slice(12, 15)
_ANG_VEL = slice(15, 18)
_TWIST = slice(12, 18)
_LIN_ACC = slice(18, 21)
_ANG_ACC = slice(21, 24)
_QUAT = slice(24, 28)
SAMPLE_WIDTH = 28
"""Number of floats in one sample row (see :class:`PlanSample`)."""
_N_COEFF = 10


class _Columns:
    """A read-only attribute of :class:`PlanSample`: columns of its row buffer ``data``.

    On a sample it returns the view ``data[..., columns]``, reshaped to
    ``data.shape[:-1] + shape`` when a shape is given; on the class, the descriptor itself
    (whose ``__doc__`` is the attribute's documentation).
    """

    def __init__(self, columns: slice, doc: str, shape: tuple[int, ...] = ()) -> None:
        self.columns = columns
        self.shape = shape
        self.__doc__ = doc

    @overload
    def __get__(self, sample: None, owner: type[PlanSample]) -> _Columns: ...

    @overload
    def __get__(self, sample: PlanSample, owner: type[PlanSample]) -> NDArray[np.float64]: ...

    def __get__(self, sample: PlanSample | None,
                owner: type[PlanSample]) -> NDArray[np.float64] | _Columns:
        if sample is None:
            return self
        view = sample.data[..., self.columns]
        return view.reshape(sample.data.shape[:-1] + self.shape) if self.shape else view


class PlanSample:
    """Desired pose, twist and acceleration of the tool at one time or at N times.

    All vectors are in the base frame (m, rad, s). For a scalar time the arrays are ``(3,)``,
    ``(3, 3)``...; for N times they gain a leading N axis. The arrays are views of one
    ``(SAMPLE_WIDTH,)`` / ``(N, SAMPLE_WIDTH)`` row buffer, ``data``.

    Attributes:
        time: the (clamped) trajectory time(s) in s, float or (N,).
        data: the row buffer.
    """

    __slots__ = ('data', 'time')

    position = _Columns(_POS, 'Desired tool position xd (m), (3,) or (N, 3).')
    rotation = _Columns(_ROT, 'Desired tool orientation Rd (tool axes in base axes), (3, 3) or '
                        '(N, 3, 3).', (3, 3))
    quaternion_xyzw = _Columns(_QUAT, 'Rd as a unit quaternion (x, y, z, w), (4,) or (N, 4), '
                               'continuous in t (w may be < 0).')
    linear_velocity = _Columns(_LIN_VEL, 'Desired linear velocity xd_dot (m/s, base axes), (3,) '
                               'or (N, 3).')
    angular_velocity = _Columns(_ANG_VEL, 'Wd (rad/s, base axes), (3,) or (N, 3).')
    twist = _Columns(_TWIST, '``[xd_dot; wd]`` (m/s, rad/s, base axes), (6,) or (N, 6).')
    linear_acceleration = _Columns(_LIN_ACC, 'Desired linear acceleration xd_ddot (m/s^2, base '
                                   'axes), (3,) or (N, 3).')
    angular_acceleration = _Columns(_ANG_ACC, 'Desired angular acceleration wd_dot (rad/s^2, '
                                    'base axes), (3,) or (N, 3).')

    def __init__(self, time: float | NDArray[np.float64], data: NDArray[np.float64]) -> None:
        self.time = time
        self.data = data

    @property
    def T_base_tool(self) -> NDArray[np.float64]:
        """Desired pose as a homogeneous transform, (4, 4) or (N, 4, 4) (a new array)."""
        lead = self.data.shape[:-1]
        T = np.zeros(lead + (4, 4))
        T[..., :3, :3] = self.rotation
        T[..., :3, 3] = self.position
        T[..., 3, 3] = 1.0
        return T

    def __repr__(self) -> str:
        return f'PlanSample(time={self.time!r}, position={self.position!r})'


def sample_rows(position: NDArray[np.float64], rotation: NDArray[np.float64],
                linear_velocity: NDArray[np.float64], angular_velocity: NDArray[np.float64],
                linear_acceleration: NDArray[np.float64],
                angular_acceleration: NDArray[np.float64],
                quaternion_xyzw: NDArray[np.float64]) -> NDArray[np.float64]:
    """Return the (N, SAMPLE_WIDTH) row buffer of a :class:`PlanSample` from its N-row parts.

    Args: (N, 3) vectors (m, m/s, rad/s, m/s^2, rad/s^2, base axes), (N, 3, 3) rotations and
    (N, 4) quaternions (x, y, z, w), in the layout :class:`PlanSample` reads.
    """
    n = len(position)
    rows = np.empty((n, SAMPLE_WIDTH))
    rows[:, _POS] = position
    rows[:, _ROT] = rotation.reshape(n, 9)
    rows[:, _LIN_VEL] = linear_velocity
    rows[:, _ANG_VEL] = angular_velocity
    rows[:, _LIN_ACC] = linear_acceleration
    rows[:, _ANG_ACC] = angular_acceleration
    rows[:, _QUAT] = quaternion_xyzw
    return rows


def as_pose(T: ArrayLike, name: str,
            tolerance: float = ORTHONORMALIZE_TOLERANCE) -> NDArray[np.float64]:
    """Return a validated (4, 4) pose whose rotation is exactly orthonormal.

    Args:
        T: homogeneous transform (m) of the tool in the base frame.
        name: argument name for error messages.
        tolerance: largest ``max|R^T R - I| + |det R - 1|`` repaired (default 1e-3, enough for
            rotations printed to 4 digits); the repair is the nearest rotation (polar
            decomposition).

    Raises:
        InvalidPoseError: wrong shape, NaN / inf, or last row not [0, 0, 0, 1].
        RotationNotOrthonormalError: the rotation is too far from SO(3), or a reflection.
    """
    try:
        m = np.array(T, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InvalidPoseError(f'{name} must be a numeric (4, 4) array, got {T!r}') from err
    if m.shape != (4, 4):
        raise InvalidPoseError(f'{name} must have shape (4, 4), got {m.shape}')
    if not np.all(np.isfinite(m)):
        raise InvalidPoseError(f'{name} contains NaN or inf: {m.tolist()}')
    if np.max(np.abs(m[3] - (0.0, 0.0, 0.0, 1.0))) > 1e-9:
        raise InvalidPoseError(f'{name} last row must be [0, 0, 0, 1], got {m[3].tolist()}')
    try:
        m[:3, :3] = orthonormalize_rotation(m[:3, :3], f'rotation of {name}', tolerance)
    except KinematicsError as err:
        raise RotationNotOrthonormalError(str(err)) from err
    return m


def _check_duration(value: float, name: str) -> float:
    try:
        d = float(value)
    except (TypeError, ValueError) as err:
        raise InvalidTimingError(f'{name} must be a number of seconds, got {value!r}') from err
    if not (math.isfinite(d) and d >= 0.0):
        raise InvalidTimingError(f'{name} must be finite and >= 0 s, got {value!r}')
    return d


class CartesianSegment:
    """One quintic Cartesian move between two tool poses, starting and ending at rest.

    Args:
        T_start: (4, 4) start pose of the tool in the base frame (m).
        T_goal: (4, 4) goal pose of the tool in the base frame (m).
        duration: tf in s (> 0; 0 only for a zero-length move).

    Raises:
        InvalidPoseError: a pose is malformed (see :func:`as_pose`).
        RotationNotOrthonormalError: a rotation is beyond repair.
        InvalidTimingError: duration negative, NaN, or 0 for a move that is not zero-length.

    Example::

        seg = CartesianSegment(np.eye(4), T_goal, duration=10.0)
        s = seg.sample(np.linspace(0.0, 10.0, 100))   # s.position (100, 3), s.twist (100, 6)
    """

    def __init__(self, T_start: ArrayLike, T_goal: ArrayLike, duration: float) -> None:
        self.T_start = as_pose(T_start, 'T_start')
        self.T_goal = as_pose(T_goal, 'T_goal')
        R_start = self.T_start[:3, :3]
        self.p_start = self.T_start[:3, 3].copy()
        delta = self.T_goal[:3, 3] - self.p_start
        self.distance = float(np.linalg.norm(delta))
        """Straight-line length of the move (m)."""
        u, theta = axis_angle_from_rotation(R_start.T @ self.T_goal[:3, :3])
        self.axis_start: NDArray[np.float64] = u
        """Rotation axis u in the start frame (unit vector)."""
        self.axis_base: NDArray[np.float64] = R_start @ u
        """Rotation axis Ri u in base axes (unit vector)."""
        self.angle = float(theta)
        """Rotation angle theta in [0, pi] (rad)."""
        self.duration = _check_duration(duration, 'duration')
        """tf (s)."""
        if self.duration == 0.0 and (self.distance > 0.0 or self.angle > 0.0):
            raise InvalidTimingError(
                f'duration 0 s for a move of {self.distance:.6g} m and {self.angle:.6g} rad: '
                'the pose would jump')
        self._M = self._sample_matrix(R_start, delta)

    @classmethod
    def with_limits(cls, T_start: ArrayLike, T_goal: ArrayLike,
                    max_linear_speed: float | None = None,
                    max_angular_speed: float | None = None,
                    max_linear_acceleration: float | None = None,
                    max_angular_acceleration: float | None = None,
                    min_duration: float = 0.0) -> CartesianSegment:
        """Return the fastest segment whose peak speeds and accelerations meet the limits.

        Peak linear speed is ``1.875 D / tf`` and peak linear acceleration ``5.7735 D / tf^2``
        (the same with theta for the angular ones); see
        :func:`ur10_planner.time_law.minimum_duration`.

        Args:
            T_start: (4, 4) start pose (m).
            T_goal: (4, 4) goal pose (m).
            max_linear_speed: m/s, None for no limit.
            max_angular_speed: rad/s, None for no limit.
            max_linear_acceleration: m/s^2, None for no limit.
            max_angular_acceleration: rad/s^2, None for no limit.
            min_duration: s, floor on the duration (a zero-length move takes this long).

        Raises:
            InvalidTimingError: a limit <= 0 or NaN, or a moving component without any limit.
            InvalidPoseError, RotationNotOrthonormalError: see the constructor.
        """
        T_s = as_pose(T_start, 'T_start')
        T_g = as_pose(T_goal, 'T_goal')
        distance = float(np.linalg.norm(T_g[:3, 3] - T_s[:3, 3]))
        _, angle = axis_angle_from_rotation(T_s[:3, :3].T @ T_g[:3, :3])
        try:
            tf = minimum_duration(distance, angle, max_linear_speed, max_angular_speed,
                                  max_linear_acceleration, max_angular_acceleration,
                                  _check_duration(min_duration, 'min_duration'))
        except ValueError as err:
            raise InvalidTimingError(str(err)) from err
        return cls(T_s, T_g, duration=tf)

    @property
    def peak_linear_speed(self) -> float:
        """Largest |xd_dot| along the segment (m/s)."""
        return QUINTIC_PEAK_SPEED * self.distance / self.duration if self.duration else 0.0

    @property
    def peak_angular_speed(self) -> float:
        """Largest |wd| along the segment (rad/s)."""
        return QUINTIC_PEAK_SPEED * self.angle / self.duration if self.duration else 0.0

    @property
    def peak_linear_acceleration(self) -> float:
        """Largest |xd_ddot| along the segment (m/s^2)."""
        if not self.duration:
            return 0.0
        return QUINTIC_PEAK_ACCELERATION * self.distance / self.duration ** 2

    @property
    def peak_angular_acceleration(self) -> float:
        """Largest |wd_dot| along the segment (rad/s^2)."""
        if not self.duration:
            return 0.0
        return QUINTIC_PEAK_ACCELERATION * self.angle / self.duration ** 2

    def _sample_matrix(self, R_start: NDArray[np.float64],
                       delta: NDArray[np.float64]) -> NDArray[np.float64]:
        """Build M (10, SAMPLE_WIDTH): a sample row is ``coefficients(t) @ M``."""
        K = skew(self.axis_start)
        q_start = quaternion_from_rotation(R_start)
        qv, qw = q_start[:3], q_start[3]
        # q_start (x) (u, 0): the quaternion rate direction; q(t) = cos(a/2) q_start + sin(a/2) qb.
        qb = np.concatenate([qw * self.axis_start + np.cross(qv, self.axis_start),
                             [-float(qv @ self.axis_start)]])
        M = np.zeros((_N_COEFF, SAMPLE_WIDTH))
        M[0, _POS] = self.p_start                     # 1
        M[0, _ROT] = R_start.ravel()
        M[1, _POS] = delta                            # r
        M[2, _ROT] = (R_start @ K).ravel()            # sin(r theta)
        M[3, _ROT] = (R_start @ K @ K).ravel()        # 1 - cos(r theta)
        M[4, _LIN_VEL] = delta                        # r_dot
        M[5, _ANG_VEL] = self.axis_base if self.angle else 0.0  # r_dot theta
        M[6, _LIN_ACC] = delta                        # r_ddot
        M[7, _ANG_ACC] = self.axis_base if self.angle else 0.0  # r_ddot theta
        M[8, _QUAT] = q_start                         # cos(r theta / 2)
        M[9, _QUAT] = qb                              # sin(r theta / 2)
        return M

    def sample(self, t: float | ArrayLike) -> PlanSample:
        """Return the desired pose, twist and acceleration at time(s) t.

        Args:
            t: time in s since the segment start, a float or an (N,) array; clamped to
                [0, duration] (before the start: the start pose at rest; after the end: the
                goal pose at rest).

        Returns:
            A :class:`PlanSample` (scalar fields for a float, leading N axis for an array).

        A float takes a fast path (plain-float time law, one (10,) @ (10, 28) product, about
        5 us), meant for a 500 Hz timer.
        """
        if isinstance(t, (float, int)):
            tc = min(max(float(t), 0.0), self.duration)
            r, r_dot, r_ddot = quintic_scalar(tc, self.duration)
            a = r * self.angle
            th = self.angle
            c = np.array((1.0, r, math.sin(a), 1.0 - math.cos(a), r_dot, r_dot * th, r_ddot,
                          r_ddot * th, math.cos(0.5 * a), math.sin(0.5 * a)))
            return PlanSample(tc, c @ self._M)
        tt = np.asarray(t, dtype=np.float64)
        if tt.ndim == 0:
            return self.sample(float(tt))
        tv = np.clip(tt, 0.0, self.duration)
        return PlanSample(tv, self._coefficients(tv) @ self._M)

    def _coefficients(self, tc: NDArray[np.float64]) -> NDArray[np.float64]:
        """Return the (N, 10) coefficient rows at clamped times tc (s).

        Built as (10, N) (contiguous writes) and returned transposed: BLAS takes the
        transpose for free in the product with M.
        """
        r, r_dot, r_ddot = quintic(tc, self.duration)
        a = r * self.angle
        C = np.empty((_N_COEFF,) + tc.shape)
        C[0] = 1.0
        C[1] = r
        np.sin(a, out=C[2])
        np.cos(a, out=C[3])
        np.subtract(1.0, C[3], out=C[3])
        C[4] = r_dot
        np.multiply(r_dot, self.angle, out=C[5])
        C[6] = r_ddot
        np.multiply(r_ddot, self.angle, out=C[7])
        np.multiply(a, 0.5, out=a)
        np.cos(a, out=C[8])
        np.sin(a, out=C[9])
        return np.moveaxis(C, 0, -1)

    def __repr__(self) -> str:
        return (f'CartesianSegment(distance={self.distance:.6g} m, angle={self.angle:.6g} rad, '
                f'duration={self.duration:.6g} s)')


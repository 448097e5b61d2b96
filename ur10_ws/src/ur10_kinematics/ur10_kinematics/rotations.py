"""Rotation utilities: skew, Rodrigues, axis-angle, quaternions, Euler angles, pose errors.

Conventions: rotation matrices map vectors from the rotated frame into the reference frame
(``v_base = R_base_x @ v_x``); quaternions are ``(x, y, z, w)`` as on ROS messages (REP 103);
Euler angles always carry their convention in the function name.

Each formula is written here once and used by every package: Rodrigues'
(:func:`rotation_from_rotation_vector`), Siciliano's orientation error
(:func:`orientation_error`), and the pose of a position with a quaternion or Euler angles, as
parameter files give it (:func:`pose_from_position_and_orientation`). The first two take
stacks of rotations as well (the analysis works on a whole bag at once); the controller's
real-time loop alone keeps plain-float copies of them (ur10_controller.law and
ur10_controller.pose_controller), where numpy's per-call overhead would dominate its cycle.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ur10_kinematics.errors import (
    InvalidInputError,
    InvalidQuaternionError,
    NotOrthonormalError,
)
from ur10_kinematics.validation import as_finite_array

ROTATION_TOLERANCE = 1e-6
"""Default largest accepted ``|R^T R - I|`` (max abs element) for a rotation matrix."""

ORTHONORMALIZE_TOLERANCE = 1e-3
"""Largest ``|R^T R - I|`` that :func:`orthonormalize_rotation` repairs (4-digit input)."""

QUATERNION_NORM_TOLERANCE = 1e-3
"""Largest accepted ``| |q| - 1 |`` of a quaternion; within it the quaternion is normalized."""


def skew(v: ArrayLike) -> NDArray[np.float64]:
    """Return the (3, 3) skew matrix S(v) with ``S(v) @ w == cross(v, w)``.

    Example: ``skew([1, 2, 3])`` is ``[[0, -3, 2], [3, 0, -1], [-2, 1, 0]]``.
    """
    x, y, z = as_finite_array(v, 'v', shape=(3,))
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rotation_error_from_so3(R: ArrayLike) -> float:
    """Return ``max |R^T R - I|`` plus ``|det R - 1|``: 0 for an exact rotation."""
    m = np.asarray(R, dtype=float)
    return float(np.max(np.abs(m.T @ m - np.eye(3))) + abs(np.linalg.det(m) - 1.0))


def validate_rotation(R: ArrayLike, name: str = 'R',
                      tolerance: float = ROTATION_TOLERANCE) -> NDArray[np.float64]:
    """Return ``R`` as a (3, 3) array after checking it is a rotation matrix.

    Raises:
        InvalidInputError: wrong shape or non-finite.
        NotOrthonormalError: ``R^T R`` differs from I, or det R from 1, by more than tolerance.
    """
    return _within_so3(R, name, tolerance, 'is not a rotation matrix')


def _within_so3(R: ArrayLike, name: str, tolerance: float, what: str) -> NDArray[np.float64]:
    """Return ``R`` as a finite (3, 3) array; NotOrthonormalError beyond ``tolerance``."""
    m = as_finite_array(R, name, shape=(3, 3))
    err = rotation_error_from_so3(m)
    if err > tolerance:
        raise NotOrthonormalError(f'{name} {what}: |R^T R - I| + |det R - 1| = {err:.3g} > '
                                  f'tolerance {tolerance:g}')
    return m


def orthonormalize_rotation(R: ArrayLike, name: str = 'R',
                            tolerance: float = ORTHONORMALIZE_TOLERANCE) -> NDArray[np.float64]:
    """Return the rotation matrix nearest to ``R`` (polar decomposition, Frobenius norm).

    Meant for rotations written to a few digits, such as the report's
    ``Rf = [[0.433, -0.75, 0.5], ...]``: they are repaired when within ``tolerance`` and
    rejected beyond it, never used as they are.

    Raises:
        NotOrthonormalError: further from SO(3) than ``tolerance``, or a reflection.
    """
    m = _within_so3(R, name, tolerance, 'is too far from a rotation matrix to repair')
    u, _, vt = np.linalg.svd(m)
    return np.asarray(u @ vt, dtype=np.float64)


def rotation_from_rotation_vector(rotation_vector: ArrayLike) -> NDArray[np.float64]:
    """Rodrigues' formula: the rotation matrix of a rotation vector ``w = theta u`` (rad).

    ``R = I + (sin theta / theta) [w]x + ((1 - cos theta) / theta^2) [w]x^2``, both
    coefficients by their Taylor series below theta = 1e-9 (the quotients are 0 / 0 at 0
    and lose their digits near it). Takes one vector (3,) or a stack (..., 3) and returns
    (3, 3) or (..., 3, 3).

    Example: ``rotation_from_rotation_vector([0, 0, pi / 2])`` maps x to y.

    Raises:
        InvalidInputError: not (..., 3) or not finite.
    """
    w = as_finite_array(rotation_vector, 'rotation vector', trailing=(3,))
    theta = np.sqrt(np.sum(w * w, axis=-1))
    K = np.zeros(w.shape + (3,))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -w[..., 2], w[..., 1], -w[..., 0]
    K[..., 1, 0], K[..., 2, 0], K[..., 2, 1] = w[..., 2], -w[..., 1], w[..., 0]
    regular = theta > 1e-9
    t = np.where(regular, theta, 1.0)  # no division by zero where the series is used
    a = np.where(regular, np.sin(t) / t, 1.0 - theta * theta / 6.0)
    b = np.where(regular, (1.0 - np.cos(t)) / (t * t), 0.5 - theta * theta / 24.0)
    R: NDArray[np.float64] = (np.eye(3) + a[..., None, None] * K
                              + b[..., None, None] * (K @ K))
    return R


def rotation_from_axis_angle(axis: ArrayLike, angle: float) -> NDArray[np.float64]:
    """Rodrigues' formula: rotation of ``angle`` rad about the unit ``axis`` (report eq 39).

    The axis is normalized; a zero axis is only accepted with a zero angle. The rotation is
    :func:`rotation_from_rotation_vector` of ``angle * axis``.

    Example: ``rotation_from_axis_angle([0, 0, 1], pi / 2)`` maps x to y.
    """
    u = as_finite_array(axis, 'axis', shape=(3,))
    n = float(np.linalg.norm(u))
    if n < 1e-12:
        if abs(angle) < 1e-12:
            return np.eye(3)
        raise NotOrthonormalError(f'axis {u.tolist()} has zero length for angle {angle}')
    return rotation_from_rotation_vector(u * (float(angle) / n))


def axis_angle_from_rotation(R: ArrayLike) -> tuple[NDArray[np.float64], float]:
    """Return ``(u, theta)`` with ``R = rot(u, theta)``, theta in [0, pi], u a unit vector.

    This is the report's eq 36-38, made robust: at theta = 0 the axis is arbitrary and
    ``(0, 0, 1)`` is returned; near theta = pi (where eq 38 divides by S = 0) the axis is taken
    from the symmetric part ``(R + I) / 2 = u u^T``.
    """
    m = validate_rotation(R, 'R', tolerance=ORTHONORMALIZE_TOLERANCE)
    vee = np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])
    s = 0.5 * float(np.linalg.norm(vee))
    c = 0.5 * (float(np.trace(m)) - 1.0)
    theta = math.atan2(s, c)
    if theta < 1e-12:
        return np.array([0.0, 0.0, 1.0]), 0.0
    if c > -0.5:
        return vee / (2.0 * s), theta
    # Near pi eq 38 divides by ~0; the symmetric part gives B = (R + R^T)/2 - c I = (1 - c) u u^T.
    B = 0.5 * (m + m.T) - c * np.eye(3)
    k = int(np.argmax(np.diag(B)))
    u = B[:, k] / math.sqrt(max(B[k, k] * (1.0 - c), 1e-300))
    u = u / np.linalg.norm(u)
    # The symmetric part fixes u only up to sign; the skew part (tiny but nonzero) picks it.
    if float(np.dot(u, vee)) < 0.0:
        u = -u
    return u, theta


def rotation_vector_from_rotation(R: ArrayLike) -> NDArray[np.float64]:
    """Return the rotation vector ``theta * u`` (rad) of a rotation matrix."""
    u, theta = axis_angle_from_rotation(R)
    return u * theta


def quaternion_from_rotation(R: ArrayLike) -> NDArray[np.float64]:
    """Return the unit quaternion ``(x, y, z, w)`` of a rotation matrix, with ``w >= 0``.

    Uses Shepperd's method (branch on the largest diagonal term), accurate for every rotation.
    """
    m = validate_rotation(R, 'R', tolerance=ORTHONORMALIZE_TOLERANCE)
    return quaternion_from_rotation_unchecked(m)


def quaternion_from_rotation_unchecked(m: NDArray[np.float64]) -> NDArray[np.float64]:
    """:func:`quaternion_from_rotation` without the input check, for exact rotations.

    For matrices that are rotations by construction (forward kinematics) in hot loops; any
    other input must go through :func:`quaternion_from_rotation`.
    """
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > max(m[0, 0], m[1, 1], m[2, 2]):
        w = 0.5 * math.sqrt(1.0 + tr)
        q = [(m[2, 1] - m[1, 2]) / (4 * w), (m[0, 2] - m[2, 0]) / (4 * w),
             (m[1, 0] - m[0, 1]) / (4 * w), w]
    elif m[0, 0] >= m[1, 1] and m[0, 0] >= m[2, 2]:
        x = 0.5 * math.sqrt(max(1.0 + m[0, 0] - m[1, 1] - m[2, 2], 0.0))
        q = [x, (m[0, 1] + m[1, 0]) / (4 * x), (m[0, 2] + m[2, 0]) / (4 * x),
             (m[2, 1] - m[1, 2]) / (4 * x)]
    elif m[1, 1] >= m[2, 2]:
        y = 0.5 * math.sqrt(max(1.0 - m[0, 0] + m[1, 1] - m[2, 2], 0.0))
        q = [(m[0, 1] + m[1, 0]) / (4 * y), y, (m[1, 2] + m[2, 1]) / (4 * y),
             (m[0, 2] - m[2, 0]) / (4 * y)]
    else:
        z = 0.5 * math.sqrt(max(1.0 - m[0, 0] - m[1, 1] + m[2, 2], 0.0))
        q = [(m[0, 2] + m[2, 0]) / (4 * z), (m[1, 2] + m[2, 1]) / (4 * z), z,
             (m[1, 0] - m[0, 1]) / (4 * z)]
    quat = np.array(q)
    quat /= np.linalg.norm(quat)
    return -quat if quat[3] < 0 else quat


def normalize_quaternion(quat_xyzw: ArrayLike, name: str = 'quaternion',
                         tolerance: float = QUATERNION_NORM_TOLERANCE) -> NDArray[np.float64]:
    """Return the quaternion ``(x, y, z, w)`` scaled to unit norm.

    Raises:
        InvalidInputError: not 4 finite numbers.
        InvalidQuaternionError: zero, or its norm differs from 1 by more than ``tolerance``
            (such a quaternion is a bug upstream, not rounding; pass ``tolerance=inf`` to
            accept any nonzero one).
    """
    q = as_finite_array(quat_xyzw, name, shape=(4,))
    n = float(np.linalg.norm(q))
    if n < 1e-9:
        raise InvalidQuaternionError(f'{name} {q.tolist()} is zero: no rotation is defined')
    if abs(n - 1.0) > tolerance:
        raise InvalidQuaternionError(
            f'{name} {q.tolist()} has norm {n:.6g}, not 1 (tolerance {tolerance:g})')
    return q / n


def rotation_from_quaternion(quat_xyzw: ArrayLike,
                             tolerance: float = QUATERNION_NORM_TOLERANCE
                             ) -> NDArray[np.float64]:
    """Return the rotation matrix of a quaternion ``(x, y, z, w)`` (normalized first).

    Raises:
        InvalidQuaternionError: see :func:`normalize_quaternion`.
    """
    x, y, z, w = normalize_quaternion(quat_xyzw, tolerance=tolerance)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def quaternion_multiply(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """Return the Hamilton product ``a (x) b`` of quaternions ``(x, y, z, w)``, (4,) or (N, 4).

    ``R(a (x) b) = R(a) R(b)``: the rotation b first in a's frame. Broadcasts over leading
    axes; no normalization (the product of unit quaternions is unit).

    Example: ``quaternion_multiply([0, 0, s, c], [0, 0, s, c])`` with ``s, c = sin, cos(pi/8)``
    is the quarter turn about z, ``[0, 0, 0.7071, 0.7071]``.
    """
    qa = np.asarray(a, dtype=np.float64)
    qb = np.asarray(b, dtype=np.float64)
    ax, ay, az, aw = qa[..., 0], qa[..., 1], qa[..., 2], qa[..., 3]
    bx, by, bz, bw = qb[..., 0], qb[..., 1], qb[..., 2], qb[..., 3]
    # Written out (not np.cross): several times faster on the short arrays a planner uses.
    out: NDArray[np.float64] = np.stack([
        aw * bx + bw * ax + ay * bz - az * by,
        aw * by + bw * ay + az * bx - ax * bz,
        aw * bz + bw * az + ax * by - ay * bx,
        aw * bw - ax * bx - ay * by - az * bz], axis=-1)
    return out


def rotations_from_unit_quaternions(quat_xyzw: ArrayLike) -> NDArray[np.float64]:
    """Return the (..., 3, 3) rotation matrices of unit quaternions ``(x, y, z, w)`` (..., 4).

    No check and no normalization: for quaternions that are unit by construction (a
    planner's samples, quaternions read and normalized elsewhere).
    """
    q = np.asarray(quat_xyzw, dtype=np.float64)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - z * w)
    R[..., 0, 2] = 2 * (x * z + y * w)
    R[..., 1, 0] = 2 * (x * y + z * w)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - x * w)
    R[..., 2, 0] = 2 * (x * z - y * w)
    R[..., 2, 1] = 2 * (y * z + x * w)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def _rx(a: float) -> NDArray[np.float64]:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(a: float) -> NDArray[np.float64]:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rz(a: float) -> NDArray[np.float64]:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_from_euler_xyz_intrinsic(alpha: float, beta: float,
                                      gamma: float) -> NDArray[np.float64]:
    """Return ``R = Rx(alpha) Ry(beta) Rz(gamma)`` (intrinsic X-Y'-Z'', rad).

    This is the convention of CoppeliaSim's Euler angles (the report's X0 and Xf).
    """
    as_finite_array([alpha, beta, gamma], 'euler_xyz_intrinsic', shape=(3,))
    return _rx(alpha) @ _ry(beta) @ _rz(gamma)


def euler_xyz_intrinsic_from_rotation(R: ArrayLike) -> NDArray[np.float64]:
    """Return ``(alpha, beta, gamma)`` rad with ``R = Rx(alpha) Ry(beta) Rz(gamma)``.

    beta is in [-pi/2, pi/2]; at gimbal lock (|beta| = pi/2) gamma is set to 0.
    """
    m = validate_rotation(R, 'R', tolerance=ORTHONORMALIZE_TOLERANCE)
    sb = max(-1.0, min(1.0, float(m[0, 2])))
    beta = math.asin(sb)
    if abs(sb) < 1.0 - 1e-12:
        alpha = math.atan2(-m[1, 2], m[2, 2])
        gamma = math.atan2(-m[0, 1], m[0, 0])
    else:
        gamma = 0.0
        alpha = math.atan2(m[2, 1], m[1, 1])
    return np.array([alpha, beta, gamma])


def rotation_from_rpy(roll: float, pitch: float, yaw: float) -> NDArray[np.float64]:
    """Return ``R = Rz(yaw) Ry(pitch) Rx(roll)`` (roll-pitch-yaw about fixed axes, rad).

    The ROS/URDF ``rpy`` convention: extrinsic X-Y-Z, equal to intrinsic Z-Y'-X''.
    """
    as_finite_array([roll, pitch, yaw], 'rpy', shape=(3,))
    return _rz(yaw) @ _ry(pitch) @ _rx(roll)


def rpy_from_rotation(R: ArrayLike) -> NDArray[np.float64]:
    """Return ``(roll, pitch, yaw)`` rad with ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

    pitch is in [-pi/2, pi/2]; at gimbal lock roll is set to 0.
    """
    m = validate_rotation(R, 'R', tolerance=ORTHONORMALIZE_TOLERANCE)
    sp = max(-1.0, min(1.0, float(-m[2, 0])))
    pitch = math.asin(sp)
    if abs(sp) < 1.0 - 1e-12:
        roll = math.atan2(m[2, 1], m[2, 2])
        yaw = math.atan2(m[1, 0], m[0, 0])
    else:
        roll = 0.0
        yaw = math.atan2(-m[0, 1], m[1, 1])
    return np.array([roll, pitch, yaw])


def orientation_error(R_des: ArrayLike, R_act: ArrayLike) -> NDArray[np.float64]:
    """Siciliano's orientation error ``eo = 1/2 (ne x nd + se x sd + ae x ad)``, base axes.

    ``R_des = [nd sd ad]`` and ``R_act = [ne se ae]`` are both poses in the base frame. For
    small errors eo is the rotation vector from actual to desired (rad); it equals
    ``sin(theta) u`` for an error of theta about u. Takes two (3, 3) rotations, or stacks
    (..., 3, 3) of them, and returns (3,) or (..., 3).
    """
    Rd = np.asarray(R_des, dtype=float)
    Re = np.asarray(R_act, dtype=float)
    # sum_k a_k x b_k = vee(B A^T - A B^T): with M = Rd Re^T, eo = vee(M - M^T) / 2.
    M = Rd @ np.swapaxes(Re, -1, -2)
    eo: NDArray[np.float64] = 0.5 * np.stack(
        [M[..., 2, 1] - M[..., 1, 2], M[..., 0, 2] - M[..., 2, 0], M[..., 1, 0] - M[..., 0, 1]],
        axis=-1)
    return eo


def orientation_error_matrix_L(R_des: ArrayLike, R_act: ArrayLike) -> NDArray[np.float64]:
    """Siciliano's ``L = -1/2 (S(nd) S(ne) + S(sd) S(se) + S(ad) S(ae))`` (3, 3).

    With it ``eo_dot = L^T w_des - L w_act``; L = I when the two orientations coincide and L
    becomes singular when the error reaches 90 degrees.
    """
    Rd = np.asarray(R_des, dtype=float)
    Re = np.asarray(R_act, dtype=float)
    # S(a) S(b) = b a^T - (a . b) I, so the sum is Re Rd^T - tr(Rd^T Re) I.
    L: NDArray[np.float64] = -0.5 * (Re @ Rd.T - float(np.trace(Rd.T @ Re)) * np.eye(3))
    return L


EULER_CONVENTIONS = ('xyz_intrinsic', 'rpy')
"""Euler conventions accepted by :func:`rotation_from_euler` (and config files)."""


def rotation_from_euler(angles: ArrayLike, convention: str) -> NDArray[np.float64]:
    """Return the rotation of three Euler angles (rad) in a named convention.

    Args:
        angles: three angles, rad.
        convention: ``'xyz_intrinsic'`` (R = Rx Ry Rz, CoppeliaSim) or ``'rpy'``
            (R = Rz(yaw) Ry(pitch) Rx(roll), ROS / URDF; angles given as roll, pitch, yaw).

    Raises:
        InvalidInputError: not three finite numbers, or an unknown convention.
    """
    a = as_finite_array(angles, f'euler angles ({convention})', shape=(3,))
    if convention == 'xyz_intrinsic':
        return rotation_from_euler_xyz_intrinsic(float(a[0]), float(a[1]), float(a[2]))
    if convention == 'rpy':
        return rotation_from_rpy(float(a[0]), float(a[1]), float(a[2]))
    raise InvalidInputError(
        f'unknown Euler convention {convention!r}; use one of {list(EULER_CONVENTIONS)}')


def euler_from_rotation(R: ArrayLike, convention: str) -> NDArray[np.float64]:
    """Return the three Euler angles (rad) of ``R`` in a named convention (see above).

    Raises:
        InvalidInputError: unknown convention.
    """
    if convention == 'xyz_intrinsic':
        return euler_xyz_intrinsic_from_rotation(R)
    if convention == 'rpy':
        return rpy_from_rotation(R)
    raise InvalidInputError(
        f'unknown Euler convention {convention!r}; use one of {list(EULER_CONVENTIONS)}')


def pose_from_position_and_orientation(position: ArrayLike, orientation_xyzw: ArrayLike = (),
                                       euler: ArrayLike = (),
                                       euler_convention: str = 'xyz_intrinsic',
                                       prefix: str = '') -> NDArray[np.float64]:
    """Return the (4, 4) pose of a position and ONE of a quaternion or Euler angles.

    The form a pose takes in parameter files (``goal_position`` + ``goal_euler``, ...).

    Args:
        position: [x, y, z], m, in the reference frame.
        orientation_xyzw: [x, y, z, w] unit quaternion (normalized when within 1e-3 of unit);
            empty when ``euler`` is given.
        euler: three angles, rad, in ``euler_convention`` (see :func:`rotation_from_euler`);
            empty when ``orientation_xyzw`` is given.
        euler_convention: one of :data:`EULER_CONVENTIONS`.
        prefix: the parameters' common prefix, for messages (``'goal_'`` names them
            goal_position, goal_orientation_xyzw, goal_euler).

    Example: ``pose_from_position_and_orientation([1, 0, 0], euler=[0, 0, pi / 2])`` is the
    frame at x = 1 m turned a quarter turn about z.

    Raises:
        InvalidInputError: wrong lengths, NaN, both or neither orientation, or an unknown
            convention.
        InvalidQuaternionError: a zero or non-unit quaternion.
    """
    p = _numbers(position, f'{prefix}position')
    quat = _numbers(orientation_xyzw, f'{prefix}orientation_xyzw')
    angles = _numbers(euler, f'{prefix}euler')
    if p.shape != (3,):
        raise InvalidInputError(f'{prefix}position needs 3 values [x, y, z] m, got {p.tolist()}')
    if not np.all(np.isfinite(p)):
        raise InvalidInputError(f'{prefix}position is not finite: {p.tolist()}')
    if quat.size and angles.size:
        raise InvalidInputError(f'give {prefix}orientation_xyzw or {prefix}euler, not both')
    T = np.eye(4)
    T[:3, 3] = p
    if quat.size:
        if quat.shape != (4,):
            raise InvalidInputError(f'{prefix}orientation_xyzw needs 4 values [x, y, z, w], '
                                    f'got {quat.tolist()}')
        try:
            T[:3, :3] = rotation_from_quaternion(quat)
        except InvalidQuaternionError as err:
            raise InvalidQuaternionError(f'{prefix}orientation_xyzw: {err}') from err
    elif angles.size:
        if angles.shape != (3,):
            raise InvalidInputError(f'{prefix}euler needs 3 angles (rad), got {angles.tolist()}')
        try:
            T[:3, :3] = rotation_from_euler(angles, euler_convention)
        except InvalidInputError as err:
            raise InvalidInputError(f'{prefix}euler: {err}') from err
    else:
        raise InvalidInputError(f'{prefix}position is set but neither {prefix}orientation_xyzw '
                                f'nor {prefix}euler is')
    return T


def _numbers(value: ArrayLike, name: str) -> NDArray[np.float64]:
    """``value`` as a flat float64 array (NaN kept: the caller names it)."""
    try:
        return np.asarray(value, dtype=np.float64).ravel()
    except (TypeError, ValueError) as err:
        raise InvalidInputError(f'{name} must be numbers, got {value!r}') from err

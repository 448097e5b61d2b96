"""Analytic inverse kinematics of UR-type arms: every joint solution for a tool pose.

The closed form follows the geometry used in :mod:`ur10_kinematics.forward`: the wrist centre
o5 = p - d6 z6 lies at distance d4 from the vertical plane of the upper arm, which fixes q1 (two
branches: shoulder left / right); the tool z axis then fixes q5 (wrist up / down), the tool x
and y axes q6, and a planar two-link problem gives q2 and q3 (elbow up / down), q4 last.
Every candidate is checked by forward kinematics before it is returned.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ur10_kinematics.errors import (
    InvalidInputError,
    UnreachablePathError,
    UnreachablePoseError,
)
from ur10_kinematics.forward import forward_kinematics, ModelLike
from ur10_kinematics.model import DHModel, get_model, URGeometry, wrap_to_pi
from ur10_kinematics.rotations import ROTATION_TOLERANCE, validate_rotation
from ur10_kinematics.validation import as_finite_array

IK_POSITION_TOLERANCE = 1e-9
"""m: largest tool-position error of a returned solution."""

IK_ROTATION_TOLERANCE = 1e-9
"""Largest element of ``R_solution - R_requested`` of a returned solution."""

_SINGULAR_EPS = 1e-10


def _candidates(R: NDArray[np.float64], p: NDArray[np.float64], g: URGeometry,
                q6_ref: NDArray[np.float64]
                ) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_],
                           NDArray[np.bool_]]:
    """The UR-convention closed-form candidates (q1..q6) of N flange poses (R, p) at once.

    Args:
        R: (N, 3, 3) flange rotations.
        p: (N, 3) flange positions, m.
        g: the arm's geometry.
        q6_ref: (N,) q6 (rad, UR convention) to use at a wrist singularity, where q4 and q6
            turn about the same axis and only their sum (or difference) is fixed.

    Returns:
        ``(Q, computed, too_close, singular)``: (N, 8, 6) candidates, in the order shoulder
        (2) x wrist (2) x elbow (2); (N, 8) whether the elbow reaches (the others are not
        solutions); (N,) the wrist centre is nearer the base axis than the shoulder offset
        d4 (no shoulder angle reaches it); (N,) a wrist singularity (q6 from ``q6_ref``).
    """
    n = len(p)
    z6, x6, y6 = R[:, :, 2], R[:, :, 0], R[:, :, 1]
    o5 = p - g.d6 * z6
    r = np.hypot(o5[:, 0], o5[:, 1])
    too_close = r < abs(g.d4) - 1e-12
    phi = np.arctan2(o5[:, 1], o5[:, 0])
    # o5 . z1 = d4 with z1 = (s1, -c1, 0): r sin(q1 - phi) = d4.
    delta = np.arcsin(np.clip(g.d4 / np.where(r > 0.0, r, 1.0), -1.0, 1.0)) * (r > 0.0)
    q1 = np.stack([phi + delta, phi + math.pi - delta], axis=1)            # (N, 2)
    c1, s1 = np.cos(q1), np.sin(q1)
    zero = np.zeros_like(c1)
    x1 = np.stack([c1, s1, zero], axis=-1)                                  # (N, 2, 3)
    z1 = np.stack([s1, -c1, zero], axis=-1)
    c5 = np.clip(np.einsum('nk,nik->ni', z6, z1), -1.0, 1.0)
    # atan2 of |z6 x z1|, not acos(c5): acos loses sqrt(eps) ~ 1.5e-8 rad near q5 = 0 or pi.
    a5 = np.arctan2(np.linalg.norm(np.cross(z6[:, None, :], z1), axis=-1), c5)
    q5 = np.stack([a5, -a5], axis=2)                                        # (N, 2, 2)
    s5 = np.sin(q5)
    at_singularity = np.abs(s5) < _SINGULAR_EPS
    s5 = np.where(at_singularity, 1.0, s5)
    # x6 . z1 = c6 s5 and y6 . z1 = -s6 s5.
    a = np.einsum('nk,nik->ni', y6, z1)[:, :, None]
    b = np.einsum('nk,nik->ni', x6, z1)[:, :, None]
    q6 = np.where(at_singularity, q6_ref[:, None, None], np.arctan2(-a / s5, b / s5))
    c6, s6 = np.cos(q6), np.sin(q6)
    z4 = -(s6[..., None] * x6[:, None, None, :] + c6[..., None] * y6[:, None, None, :])
    x1w, z1w = x1[:, :, None, :], z1[:, :, None, :]
    x4 = np.cross(z1w, z4)
    q234 = np.arctan2(x4[..., 2], np.sum(x4 * x1w, axis=-1))               # x4 . y1, x4 . x1
    o3 = o5[:, None, None, :] - g.d5 * z4 - g.d4 * z1w
    u = np.sum(o3 * x1w, axis=-1)
    v = o3[..., 2] - g.d1
    c3 = (u * u + v * v - g.a2 * g.a2 - g.a3 * g.a3) / (2.0 * g.a2 * g.a3)
    reaches = np.abs(c3) <= 1.0 + 1e-9  # else this shoulder / wrist branch is too short
    c3 = np.clip(c3, -1.0, 1.0)
    a3 = np.arccos(c3)
    q3 = np.stack([a3, -a3], axis=-1)                                       # (N, 2, 2, 2)
    q2 = (np.arctan2(v, u)[..., None]
          - np.arctan2(g.a3 * np.sin(q3), g.a2 + g.a3 * c3[..., None]))
    q4 = q234[..., None] - q2 - q3
    shape = q3.shape
    Q = np.stack([np.broadcast_to(q1[:, :, None, None], shape), q2, q3, q4,
                  np.broadcast_to(q5[..., None], shape), np.broadcast_to(q6[..., None], shape)],
                 axis=-1).reshape(n, 8, 6)
    computed = np.broadcast_to(reaches[..., None], shape).reshape(n, 8)
    return Q, computed, too_close, at_singularity.any(axis=(1, 2))


def _too_close_error(R: NDArray[np.float64], p: NDArray[np.float64],
                     g: URGeometry) -> UnreachablePoseError:
    """The error of a flange pose whose wrist centre is nearer the base axis than d4."""
    o5 = p - g.d6 * R[:, 2]
    return UnreachablePoseError(
        f'wrist centre {o5.round(6).tolist()} is {math.hypot(o5[0], o5[1]):.6f} m from the '
        f'base axis, closer than the shoulder offset d4 = {g.d4} m: no shoulder angle reaches '
        'it')


def _reaching(Q: NDArray[np.float64], R: NDArray[np.float64], p: NDArray[np.float64],
              m: DHModel) -> NDArray[np.bool_]:
    """Which candidates ``Q`` (..., 6) (rad, model convention) reach the pose (R, p).

    Checked by forward kinematics to :data:`IK_POSITION_TOLERANCE` and
    :data:`IK_ROTATION_TOLERANCE`; ``R`` (..., 3, 3) and ``p`` (..., 3) broadcast with Q.
    """
    T_check = forward_kinematics(Q.reshape(-1, 6), m).reshape(Q.shape[:-1] + (4, 4))
    position_error = np.max(np.abs(T_check[..., :3, 3] - p), axis=-1)
    rotation_error = np.max(np.abs(T_check[..., :3, :3] - R), axis=(-2, -1))
    reached: NDArray[np.bool_] = ((position_error <= IK_POSITION_TOLERANCE)
                                  & (rotation_error <= IK_ROTATION_TOLERANCE))
    return reached


def _solutions(Q: NDArray[np.float64], q_ref: NDArray[np.float64],
               m: DHModel) -> NDArray[np.float64]:
    """The solutions among the reaching candidates ``Q`` (k, 6), closest to ``q_ref`` first.

    Each angle is shifted by 2 pi to lie nearest to q_ref within the joint limits (a candidate
    that cannot is dropped); duplicates (singular poses) are merged in order, each against
    those kept before it; the sort by Euclidean distance is stable.
    """
    two_pi = 2.0 * math.pi
    lo, hi = m.lower_limits, m.upper_limits
    shifted = q_ref + (Q - q_ref + math.pi) % two_pi - math.pi
    shifted = np.where(shifted > hi, shifted - two_pi,
                       np.where(shifted < lo, shifted + two_pi, shifted))
    shifted = shifted[np.all((shifted >= lo - 1e-12) & (shifted <= hi + 1e-12), axis=1)]
    close = np.max(np.abs(wrap_to_pi(shifted[:, None] - shifted[None])), axis=2) < 1e-6
    kept: list[int] = []
    for i in range(len(shifted)):
        if not close[i, kept].any():
            kept.append(i)
    out = shifted[kept]
    ordered: NDArray[np.float64] = out[np.argsort(np.linalg.norm(out - q_ref, axis=1),
                                                  kind='stable')]
    return ordered


def inverse_kinematics(T_base_tool: ArrayLike, model: ModelLike = 'report',
                       q_ref: ArrayLike | None = None) -> NDArray[np.float64]:
    """Return every joint solution reaching the tool pose ``T_base_tool``.

    Args:
        T_base_tool: (4, 4) pose of the tool point in the base frame (m); its rotation must be
            orthonormal to 1e-6.
        model: preset name or :class:`DHModel` with a ``ur_geometry``.
        q_ref: joint positions (rad, model convention) to sort by: solutions come closest
            first (Euclidean distance), each angle shifted by 2 pi to lie nearest to q_ref
            within the joint limits. Default: zeros. At a wrist singularity (q5 = 0 or pi),
            where q4 + q6 (or q4 - q6) alone is fixed, q6 is taken from q_ref.

    Returns:
        (k, 6) array, k <= 8, in rad, model convention; each row reproduces the pose to 1e-9
        (checked by forward kinematics). Duplicates (at singular poses) are merged.

    Raises:
        InvalidInputError: T not a finite (4, 4) homogeneous matrix, or model without a closed
            form.
        NotOrthonormalError: the rotation part is not a rotation.
        UnreachablePoseError: no configuration within the joint limits reaches the pose.
    """
    m = get_model(model)
    g = m.ur_geometry
    if g is None:
        raise InvalidInputError(f'model {m.name!r} has no ur_geometry: no closed-form IK')
    T = as_finite_array(T_base_tool, 'T_base_tool', shape=(4, 4))
    if np.max(np.abs(T[3] - (0.0, 0.0, 0.0, 1.0))) > 1e-9:
        raise InvalidInputError(f'T_base_tool last row must be [0, 0, 0, 1], got {T[3]}')
    R = validate_rotation(T[:3, :3], 'rotation of T_base_tool')
    p = T[:3, 3]
    ref = np.zeros(6) if q_ref is None else as_finite_array(q_ref, 'q_ref', shape=(6,))
    offset = np.asarray(m.q_offset_to_ur)
    q6_ref_ur = float(ref[5] + offset[5])
    Q_ur, computed, too_close, _ = _candidates(R[None], p[None], g, np.array([q6_ref_ur]))
    if too_close[0]:
        raise _too_close_error(R, p, g)
    Q = Q_ur[0][computed[0]] - offset
    out = _solutions(Q[_reaching(Q, R, p, m)], ref, m)
    if not len(out):
        raise UnreachablePoseError(
            f'no joint configuration of model {m.name!r} reaches position {p.round(6).tolist()} '
            f'm with the requested orientation (outside the workspace or the joint limits)')
    return out


def closest_inverse_kinematics(T_base_tool: ArrayLike, q_ref: ArrayLike,
                               model: ModelLike = 'report') -> NDArray[np.float64]:
    """Return the single IK solution (rad, (6,)) closest to ``q_ref`` (the 'named branch').

    Raises:
        UnreachablePoseError: see :func:`inverse_kinematics`.
    """
    best: NDArray[np.float64] = inverse_kinematics(T_base_tool, model, q_ref=q_ref)[0]
    return best


def closest_inverse_kinematics_along(T_base_tool: ArrayLike, q_ref: ArrayLike,
                                     model: ModelLike = 'report') -> NDArray[np.float64]:
    """Return the IK solutions along a path: each the one closest to the solution before it.

    The same solutions as :func:`closest_inverse_kinematics` called on each pose in order,
    from ``q_ref`` and then from each result, with the closed form evaluated for every pose at
    once: a path of 50 poses takes a sixth of the time of 50 calls. They agree to rounding
    (1e-11 rad), and to 1e-7 rad at an exactly stretched elbow, where acos(c3) turns one
    rounding into sqrt(eps); both reach the pose to 1e-9. Poses at a wrist singularity, where
    q6 comes from the reference, go through :func:`closest_inverse_kinematics` itself.

    Args:
        T_base_tool: (N, 4, 4) tool poses in the base frame (m), N >= 1, in path order.
        q_ref: (6,) joint positions (rad, model convention) the branch starts from.
        model: preset name or :class:`DHModel` with a ``ur_geometry``.

    Returns:
        (N, 6) joint positions, rad, model convention.

    Raises:
        InvalidInputError: T not finite (N, 4, 4) homogeneous matrices, or q_ref not 6
            finite values, or a model without a closed form.
        NotOrthonormalError: a rotation is not a rotation matrix.
        UnreachablePathError: the first pose with no solution within the joint limits
            (its index, and the reason :func:`inverse_kinematics` gives for it alone).
    """
    m, T, R, p = _path_poses(T_base_tool, model)
    g = m.ur_geometry
    assert g is not None
    q = as_finite_array(q_ref, 'q_ref', shape=(6,))
    offset = np.asarray(m.q_offset_to_ur)
    # q6 at a wrist singularity comes from the solution before, known only pose by pose:
    # such poses are solved one at a time below, as are those with no candidate left.
    Q_ur, computed, too_close, singular = _candidates(R, p, g, np.full(len(T), q[5] + offset[5]))
    scalar = too_close | singular
    Q = Q_ur - offset
    exact = computed & _reaching(Q, R[:, None], p[:, None], m)
    out = np.empty((len(T), 6))
    for k in range(len(T)):
        solutions = None if scalar[k] else _solutions(Q[k][exact[k]], q, m)
        if solutions is None or not len(solutions):
            # The one-pose path: q6 from q at a singularity, or the precise error.
            q = _closest_or_raise(T[k], q, m, k)
        else:
            q = solutions[0]
        out[k] = q
    return out


def _closest_or_raise(T: NDArray[np.float64], q_ref: NDArray[np.float64], model: ModelLike,
                      index: int) -> NDArray[np.float64]:
    """:func:`closest_inverse_kinematics` of one pose of a path; its error names the pose."""
    try:
        return closest_inverse_kinematics(T, q_ref, model)
    except UnreachablePoseError as err:
        raise UnreachablePathError(index, str(err)) from err


def continuous_inverse_kinematics_along(T_base_tool: ArrayLike, q_start: ArrayLike,
                                        model: ModelLike = 'report') -> NDArray[np.float64]:
    """Return the joint path the arm follows along a path of tool poses, from ``q_start``.

    Each pose takes the solution nearest to the one before (Euclidean, every angle the value
    nearest to that joint's previous one), starting from ``q_start``. Unlike
    :func:`closest_inverse_kinematics_along`, the angles are never shifted by a turn into the
    joint limits: a joint cannot jump by 2 pi, so a path that winds a joint past its limit
    returns angles beyond it, and the caller checks them against the limits (a turn-shifted
    solution would hide the crossing). Poses must lie closely enough that the arm moves
    continuously between neighbours (far below pi per joint); at a singularity, where
    branches meet, the path may change branch.

    Args:
        T_base_tool: (N, 4, 4) tool poses in the base frame (m), N >= 1, in path order.
        q_start: (6,) joint positions (rad, model convention) the arm starts from.
        model: preset name or :class:`DHModel` with a ``ur_geometry``.

    Returns:
        (N, 6) joint positions, rad, model convention, possibly beyond the joint limits.

    Raises:
        InvalidInputError: T not finite (N, 4, 4) homogeneous matrices, q_start not 6 finite
            values, or a model without a closed form.
        NotOrthonormalError: a rotation is not a rotation matrix.
        UnreachablePathError: the first pose that no configuration reaches (its index).
    """
    m, T, R, p = _path_poses(T_base_tool, model)
    q = as_finite_array(q_start, 'q_start', shape=(6,)).copy()
    g = m.ur_geometry
    assert g is not None
    offset = np.asarray(m.q_offset_to_ur)
    Q_ur, computed, too_close, singular = _candidates(R, p, g, np.full(len(T), q[5] + offset[5]))
    Q = Q_ur - offset
    out = _nearest_along(Q, computed, too_close | singular, R, p, q, m, exact=None)
    reached = _reaching(out, R, p, m)
    if not np.all(reached):
        # A closed-form candidate that is not a solution was nearest somewhere (rare, at the
        # reach boundary): choose again among the candidates checked by forward kinematics.
        exact = computed & _reaching(Q, R[:, None], p[:, None], m)
        out = _nearest_along(Q, computed, too_close | singular, R, p, q, m, exact=exact)
    return out


def _path_poses(T_base_tool: ArrayLike, model: ModelLike
                ) -> tuple[DHModel, NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Check a path of (N, 4, 4) poses: ``(model, T, R, p)``, rotations validated."""
    m = get_model(model)
    if m.ur_geometry is None:
        raise InvalidInputError(f'model {m.name!r} has no ur_geometry: no closed-form IK')
    T = as_finite_array(T_base_tool, 'T_base_tool', trailing=(4, 4))
    if T.ndim != 3 or len(T) == 0:
        raise InvalidInputError(f'T_base_tool must be (N, 4, 4) with N >= 1, got {T.shape}')
    if np.max(np.abs(T[:, 3] - (0.0, 0.0, 0.0, 1.0))) > 1e-9:
        raise InvalidInputError('every T_base_tool last row must be [0, 0, 0, 1]')
    R = T[:, :3, :3]
    so3_error = (np.max(np.abs(np.swapaxes(R, 1, 2) @ R - np.eye(3)), axis=(1, 2))
                 + np.abs(np.linalg.det(R) - 1.0))
    for bad in np.flatnonzero(so3_error > ROTATION_TOLERANCE):
        validate_rotation(R[bad], f'rotation of T_base_tool[{bad}]')  # the precise error
    return m, T, R, T[:, :3, 3]


def _nearest_along(Q: NDArray[np.float64], computed: NDArray[np.bool_],
                   one_by_one: NDArray[np.bool_], R: NDArray[np.float64],
                   p: NDArray[np.float64], q: NDArray[np.float64], m: DHModel,
                   exact: NDArray[np.bool_] | None) -> NDArray[np.float64]:
    """Follow the candidates ``Q`` (N, 8, 6) pose by pose, each nearest to the one before.

    ``one_by_one`` poses (a wrist singularity, where q6 comes from the previous solution, or
    no shoulder solution) are solved again alone; ``exact`` (N, 8), when given, restricts the
    choice to candidates checked by forward kinematics.
    """
    g = m.ur_geometry
    assert g is not None
    offset = np.asarray(m.q_offset_to_ur)
    two_pi = 2.0 * math.pi
    out = np.empty((len(Q), 6))
    for k in range(len(Q)):
        if one_by_one[k]:
            Qk_ur, ok, too_close, _ = _candidates(R[k:k + 1], p[k:k + 1], g,
                                                  np.array([q[5] + offset[5]]))
            if too_close[0]:
                raise UnreachablePathError(k, str(_too_close_error(R[k], p[k], g)))
            Qk = Qk_ur[0] - offset
            usable = ok[0] & _reaching(Qk, R[k], p[k], m)
        else:
            Qk = Q[k]
            usable = computed[k] if exact is None else exact[k]
        d = (Qk - q + math.pi) % two_pi - math.pi
        cost = np.where(usable, np.sum(d * d, axis=1), np.inf)
        j = int(np.argmin(cost))
        if not math.isfinite(float(cost[j])):
            raise UnreachablePathError(k, (
                f'no joint configuration of model {m.name!r} reaches position '
                f'{p[k].round(6).tolist()} m with the requested orientation (outside the '
                'workspace)'))
        q = q + d[j]
        out[k] = q
    return out


def ik_branch(q: ArrayLike, model: ModelLike = 'report') -> tuple[int, int, int]:
    """Return the closed-form branch of a configuration: (shoulder, wrist, elbow) signs.

    The analytic inverse kinematics has up to eight solutions for a pose, two choices each of
    the shoulder (q1 = phi + delta or phi + pi - delta, phi the azimuth of the wrist centre),
    the wrist (sign of sin q5) and the elbow (sign of sin q3), all in UR's convention. Two
    configurations on the same branch differ by a continuous motion that crosses no
    singularity. A sign is 0 exactly at the singularity where the two choices meet.

    Args:
        q: (6,) joint positions, rad, model convention.
        model: preset name or :class:`DHModel` with a ``ur_geometry``.

    Returns:
        ``(shoulder, wrist, elbow)``, each +1, -1 or 0.

    Example: ``ik_branch([0.0, -1.2, 1.5, -1.9, -1.57, 0.0], 'ur')`` is ``(-1, -1, 1)``.
    """
    m = get_model(model)
    g = m.ur_geometry
    if g is None:
        raise InvalidInputError(f'model {m.name!r} has no ur_geometry: no closed-form IK')
    qa = as_finite_array(q, 'q', shape=(6,))
    T = forward_kinematics(qa, m)
    o5 = T[:3, 3] - g.d6 * T[:3, 2]
    q_ur = qa + np.asarray(m.q_offset_to_ur)
    phi = math.atan2(o5[1], o5[0])

    def sign(x: float) -> int:
        return 0 if abs(x) < 1e-12 else (1 if x > 0 else -1)

    return (sign(math.cos(q_ur[0] - phi)), sign(math.sin(q_ur[4])), sign(math.sin(q_ur[2])))

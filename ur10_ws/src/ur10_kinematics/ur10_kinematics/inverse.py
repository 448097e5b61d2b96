"""Analytic inverse kinematics of UR-type arms: every joint solution for a tool pose.

The closed form follows the geometry used in :mod:`ur10_kinematics.forward`: the wrist centre
o5 = p - d6 z6 lies at distance d4 from the vertical plane of the upper arm, which fixes q1 (two
branches: shoulder left / right); the tool z axis then fixes q5 (wrist up / down), the tool x
and y axes q6, and a planar two-link problem gives q2 and q3 (elbow up / down), q4 last.
Every candidate is checked by forward kinematics before it is returned.
"""

from __future__ import annotations

from collections.abc import Iterator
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


def _planar_candidates(R: NDArray[np.float64], p: NDArray[np.float64], g: URGeometry,
                       q6_ref: float) -> Iterator[NDArray[np.float64]]:
    """Yield UR-convention solutions (q1..q6) for the flange pose (R, p)."""
    z6 = R[:, 2]
    o5 = p - g.d6 * z6
    r = math.hypot(o5[0], o5[1])
    if r < abs(g.d4) - 1e-12:
        raise UnreachablePoseError(
            f'wrist centre {o5.round(6).tolist()} is {r:.6f} m from the base axis, closer than '
            f'the shoulder offset d4 = {g.d4} m: no shoulder angle reaches it')
    phi = math.atan2(o5[1], o5[0])
    delta = math.asin(max(-1.0, min(1.0, g.d4 / r))) if r > 0 else 0.0
    # o5 . z1 = d4 with z1 = (s1, -c1, 0): r sin(q1 - phi) = d4.
    for q1 in (phi + delta, phi + math.pi - delta):
        c1, s1 = math.cos(q1), math.sin(q1)
        x1 = np.array([c1, s1, 0.0])
        y1 = np.array([0.0, 0.0, 1.0])
        z1 = np.array([s1, -c1, 0.0])
        c5 = max(-1.0, min(1.0, float(z6 @ z1)))
        # atan2 of |z6 x z1|, not acos(c5): acos loses sqrt(eps) ~ 1.5e-8 rad near q5 = 0 or pi.
        a5 = math.atan2(float(np.linalg.norm(np.cross(z6, z1))), c5)
        for q5 in (a5, -a5):
            s5 = math.sin(q5)
            if abs(s5) < _SINGULAR_EPS:
                q6 = q6_ref  # wrist singularity: q4 and q6 turn about the same axis
            else:
                # x6 . z1 = c6 s5 and y6 . z1 = -s6 s5.
                q6 = math.atan2(-float(R[:, 1] @ z1) / s5, float(R[:, 0] @ z1) / s5)
            c6, s6 = math.cos(q6), math.sin(q6)
            y5 = s6 * R[:, 0] + c6 * R[:, 1]
            z4 = -y5
            x4 = np.cross(z1, z4)
            q234 = math.atan2(float(x4 @ y1), float(x4 @ x1))
            o3 = o5 - g.d5 * z4 - g.d4 * z1
            u = float(o3 @ x1)
            v = float(o3[2]) - g.d1
            c3 = (u * u + v * v - g.a2 * g.a2 - g.a3 * g.a3) / (2.0 * g.a2 * g.a3)
            if abs(c3) > 1.0 + 1e-9:
                continue  # this shoulder/wrist branch cannot reach: arm too short
            c3 = max(-1.0, min(1.0, c3))
            for q3 in (math.acos(c3), -math.acos(c3)):
                q2 = math.atan2(v, u) - math.atan2(g.a3 * math.sin(q3), g.a2 + g.a3 * c3)
                q4 = q234 - q2 - q3
                yield np.array([q1, q2, q3, q4, q5, q6])


def _nearest_equivalent(q: NDArray[np.float64], q_ref: NDArray[np.float64],
                        lo: NDArray[np.float64], hi: NDArray[np.float64]
                        ) -> NDArray[np.float64] | None:
    """Shift each angle by multiples of 2 pi to be closest to q_ref within [lo, hi]."""
    out = q_ref + (q - q_ref + math.pi) % (2.0 * math.pi) - math.pi
    for i in range(6):
        if out[i] > hi[i]:
            out[i] -= 2.0 * math.pi
        elif out[i] < lo[i]:
            out[i] += 2.0 * math.pi
        if not lo[i] - 1e-12 <= out[i] <= hi[i] + 1e-12:
            return None
    return out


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
    lo, hi = m.lower_limits, m.upper_limits
    solutions: list[NDArray[np.float64]] = []
    candidates = [c - offset for c in _planar_candidates(R, p, g, q6_ref_ur)]
    if candidates:
        Q = np.array(candidates)
        T_check = forward_kinematics(Q, m)
        pos_err = np.max(np.abs(T_check[:, :3, 3] - p), axis=1)
        rot_err = np.max(np.abs(T_check[:, :3, :3] - R), axis=(1, 2))
        for q, ep, er in zip(Q, pos_err, rot_err):
            if ep > IK_POSITION_TOLERANCE or er > IK_ROTATION_TOLERANCE:
                continue
            shifted = _nearest_equivalent(q, ref, lo, hi)
            if shifted is None:
                continue
            if any(np.max(np.abs(wrap_to_pi(shifted - s))) < 1e-6 for s in solutions):
                continue
            solutions.append(shifted)
    if not solutions:
        raise UnreachablePoseError(
            f'no joint configuration of model {m.name!r} reaches position {p.round(6).tolist()} '
            f'm with the requested orientation (outside the workspace or the joint limits)')
    out = np.array(solutions)
    order = np.argsort(np.linalg.norm(out - ref, axis=1), kind='stable')
    ordered: NDArray[np.float64] = out[order]
    return ordered


def closest_inverse_kinematics(T_base_tool: ArrayLike, q_ref: ArrayLike,
                               model: ModelLike = 'report') -> NDArray[np.float64]:
    """Return the single IK solution (rad, (6,)) closest to ``q_ref`` (the 'named branch').

    Raises:
        UnreachablePoseError: see :func:`inverse_kinematics`.
    """
    best: NDArray[np.float64] = inverse_kinematics(T_base_tool, model, q_ref=q_ref)[0]
    return best


def _candidates_of_path(R: NDArray[np.float64], p: NDArray[np.float64], g: URGeometry
                        ) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_]]:
    """The closed form of :func:`_planar_candidates` for N flange poses at once.

    Returns:
        ``(Q, computed, scalar)``: (N, 8, 6) UR-convention candidates in the order
        :func:`_planar_candidates` yields them (shoulder, wrist, elbow); (N, 8) whether a
        candidate exists (its elbow reaches); (N,) poses to solve one at a time instead: a
        wrist singularity (q6 comes from the reference there) or a wrist centre too close
        to the base axis (the scalar path raises the precise error).
    """
    n = len(p)
    z6, x6, y6 = R[:, :, 2], R[:, :, 0], R[:, :, 1]
    o5 = p - g.d6 * z6
    r = np.hypot(o5[:, 0], o5[:, 1])
    scalar = r < abs(g.d4) - 1e-12
    phi = np.arctan2(o5[:, 1], o5[:, 0])
    safe_r = np.where(r > 0.0, r, 1.0)
    delta = np.where(r > 0.0, np.arcsin(np.clip(g.d4 / safe_r, -1.0, 1.0)), 0.0)
    q1 = np.stack([phi + delta, phi + math.pi - delta], axis=1)            # (N, 2)
    c1, s1 = np.cos(q1), np.sin(q1)
    zero = np.zeros_like(c1)
    x1 = np.stack([c1, s1, zero], axis=-1)                                  # (N, 2, 3)
    z1 = np.stack([s1, -c1, zero], axis=-1)
    c5 = np.clip(np.einsum('nk,nik->ni', z6, z1), -1.0, 1.0)
    a5 = np.arctan2(np.linalg.norm(np.cross(z6[:, None, :], z1), axis=-1), c5)
    q5 = np.stack([a5, -a5], axis=2)                                        # (N, 2, 2)
    s5 = np.sin(q5)
    singular = np.abs(s5) < _SINGULAR_EPS
    scalar |= singular.any(axis=(1, 2))
    s5 = np.where(singular, 1.0, s5)
    a = np.einsum('nk,nik->ni', y6, z1)[:, :, None]
    b = np.einsum('nk,nik->ni', x6, z1)[:, :, None]
    q6 = np.arctan2(-a / s5, b / s5)                                        # (N, 2, 2)
    c6, s6 = np.cos(q6), np.sin(q6)
    z4 = -(s6[..., None] * x6[:, None, None, :] + c6[..., None] * y6[:, None, None, :])
    x1w, z1w = x1[:, :, None, :], z1[:, :, None, :]
    x4 = np.cross(z1w, z4)
    q234 = np.arctan2(x4[..., 2], np.sum(x4 * x1w, axis=-1))
    o3 = o5[:, None, None, :] - g.d5 * z4 - g.d4 * z1w
    u = np.sum(o3 * x1w, axis=-1)
    v = o3[..., 2] - g.d1
    c3 = (u * u + v * v - g.a2 * g.a2 - g.a3 * g.a3) / (2.0 * g.a2 * g.a3)
    reaches = np.abs(c3) <= 1.0 + 1e-9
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
    return Q, computed, scalar


def closest_inverse_kinematics_along(T_base_tool: ArrayLike, q_ref: ArrayLike,
                                     model: ModelLike = 'report') -> NDArray[np.float64]:
    """Return the IK solutions along a path: each the one closest to the solution before it.

    The same solutions as :func:`closest_inverse_kinematics` called on each pose in order,
    from ``q_ref`` and then from each result, with the closed form evaluated for every pose at
    once: a path of 50 poses takes a seventh of the time of 50 calls. They agree to rounding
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
    m = get_model(model)
    g = m.ur_geometry
    if g is None:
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
    q = as_finite_array(q_ref, 'q_ref', shape=(6,))
    p = T[:, :3, 3]
    Q_ur, computed, scalar = _candidates_of_path(R, p, g)
    offset = np.asarray(m.q_offset_to_ur)
    Q = Q_ur - offset
    T_check = forward_kinematics(Q.reshape(-1, 6), m).reshape(len(T), 8, 4, 4)
    exact = ((np.max(np.abs(T_check[:, :, :3, 3] - p[:, None, :]), axis=2)
              <= IK_POSITION_TOLERANCE)
             & (np.max(np.abs(T_check[:, :, :3, :3] - R[:, None]), axis=(2, 3))
                <= IK_ROTATION_TOLERANCE) & computed)
    out = np.empty((len(T), 6))
    for k in range(len(T)):
        best = None if scalar[k] else _closest_candidate(Q[k][exact[k]], q, m)
        # The scalar path for singular poses, and for the precise error when none is left.
        q = _closest_or_raise(T[k], q, m, k) if best is None else best
        out[k] = q
    return out


def _closest_candidate(candidates: NDArray[np.float64], q_ref: NDArray[np.float64],
                       m: DHModel) -> NDArray[np.float64] | None:
    """The candidate closest to ``q_ref`` as :func:`inverse_kinematics` chooses it, or None.

    Each angle is shifted by 2 pi to lie nearest to q_ref within the joint limits (those that
    cannot are dropped), duplicates are merged in order, and the first of the closest wins.
    """
    two_pi = 2.0 * math.pi
    lo, hi = m.lower_limits, m.upper_limits
    cand = q_ref + (candidates - q_ref + math.pi) % two_pi - math.pi
    cand = np.where(cand > hi, cand - two_pi, np.where(cand < lo, cand + two_pi, cand))
    cand = cand[np.all((cand >= lo - 1e-12) & (cand <= hi + 1e-12), axis=1)]
    if not len(cand):
        return None
    close = np.max(np.abs(wrap_to_pi(cand[:, None] - cand[None])), axis=2) < 1e-6
    kept: list[int] = []
    for i in range(len(cand)):
        if not close[i, kept].any():
            kept.append(i)
    chosen = cand[kept]
    best: NDArray[np.float64] = chosen[int(np.argmin(np.linalg.norm(chosen - q_ref, axis=1)))]
    return best


def _closest_or_raise(T: NDArray[np.float64], q_ref: NDArray[np.float64], model: ModelLike,
                      index: int) -> NDArray[np.float64]:
    """:func:`closest_inverse_kinematics` of one pose of a path; its error names the pose."""
    try:
        return closest_inverse_kinematics(T, q_ref, model)
    except UnreachablePoseError as err:
        raise UnreachablePathError(index, str(err)) from err

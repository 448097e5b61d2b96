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

from ur10_kinematics.errors import InvalidInputError, UnreachablePoseError
from ur10_kinematics.forward import forward_kinematics, ModelLike
from ur10_kinematics.model import get_model, URGeometry, wrap_to_pi
from ur10_kinematics.rotations import validate_rotation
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

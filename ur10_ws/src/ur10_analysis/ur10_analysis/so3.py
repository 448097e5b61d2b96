"""Vectorized SO(3) helpers of the analysis: log, relative angle, slerp-like resampling.

They work on (N, 3, 3) stacks of rotations read from a bag; the exponential (Rodrigues) and
Siciliano's orientation error are ur10_kinematics.rotations' own, which take stacks too.
ROS-free.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ur10_kinematics import rotation_from_rotation_vector

Array = NDArray[np.float64]


def rotation_angle(R: Array) -> Array:
    """Rotation angle (rad, in [0, pi]) of each matrix of an (N, 3, 3) stack."""
    cos = (np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0
    out: Array = np.arccos(np.clip(cos, -1.0, 1.0))
    return out


def relative_angle(R_act: Array, R_des: Array) -> Array:
    """Angle (rad) of ``R_act^T R_des`` for (N, 3, 3) stacks: the orientation error angle."""
    return rotation_angle(np.einsum('nji,njk->nik', R_act, R_des))


def log_so3(R: Array) -> Array:
    """Rotation vectors (N, 3) (axis times angle, rad) of an (N, 3, 3) stack; robust near pi."""
    R = np.asarray(R, dtype=np.float64).reshape(-1, 3, 3)
    theta = rotation_angle(R)
    vee = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0],
                    R[:, 1, 0] - R[:, 0, 1]], axis=1)
    out = np.zeros((len(R), 3))
    small = theta < 1e-8
    near_pi = theta > np.pi - 1e-4
    regular = ~small & ~near_pi
    out[regular] = vee[regular] * (theta[regular] / (2.0 * np.sin(theta[regular])))[:, None]
    out[small] = 0.5 * vee[small]
    for i in np.flatnonzero(near_pi):
        # axis from the largest diagonal of (R + I) / 2 = u u^T, sign from the vee part
        B = 0.5 * (R[i] + np.eye(3))
        k = int(np.argmax(np.diag(B)))
        u = B[:, k] / np.sqrt(max(B[k, k], 1e-12))
        if np.dot(u, vee[i]) < 0:
            u = -u
        out[i] = u * theta[i]
    return out


def interpolate_poses(t_src: Array, p_src: Array, R_src: Array, t_query: Array
                      ) -> tuple[Array, Array, NDArray[np.bool_]]:
    """Resample a pose series at ``t_query``: linear in position, geodesic in rotation.

    Before the first sample there is no value (``valid`` False, NaN); after the last one the
    last pose is held (a finished plan keeps its final pose).

    Args:
        t_src: (N,) increasing times, s.
        p_src: (N, 3) positions, m.
        R_src: (N, 3, 3) rotations.
        t_query: (M,) times, s.

    Returns:
        ``(p, R, valid)`` of shapes (M, 3), (M, 3, 3), (M,).
    """
    t_src = np.asarray(t_src, dtype=np.float64)
    tq = np.asarray(t_query, dtype=np.float64)
    order = np.argsort(t_src, kind='stable')
    t_src, p_src, R_src = t_src[order], p_src[order], R_src[order]
    valid = tq >= t_src[0]
    idx = np.clip(np.searchsorted(t_src, tq, side='right') - 1, 0, len(t_src) - 1)
    nxt = np.minimum(idx + 1, len(t_src) - 1)
    span = t_src[nxt] - t_src[idx]
    frac = np.where(span > 0, (tq - t_src[idx]) / np.where(span > 0, span, 1.0), 0.0)
    frac = np.clip(frac, 0.0, 1.0)
    p = p_src[idx] + frac[:, None] * (p_src[nxt] - p_src[idx])
    R_rel = np.einsum('nji,njk->nik', R_src[idx], R_src[nxt])
    R = R_src[idx] @ rotation_from_rotation_vector(log_so3(R_rel) * frac[:, None])
    p[~valid] = np.nan
    R[~valid] = np.nan
    return p, R, valid

"""Forward kinematics and the geometric Jacobian of the UR10, single and vectorized.

Frames: every pose is the pose of a frame in the robot base frame (UR's ``base``); the
Jacobian maps joint velocities (rad/s) to the twist of the tool point ``[v; w]`` (m/s, rad/s),
both in base axes (requirements section 2).

Two implementations, cross-checked by the tests:

* a generic DH chain (any :class:`DHModel`, both conventions), used for :func:`link_transforms`
  and for models without a closed form;
* a closed form of the UR geometry (the planar shoulder-elbow-wrist1 chain), used for the tool
  pose and Jacobian of UR-type models. The same arithmetic runs on Python floats for one
  configuration (a few microseconds) and on numpy arrays for many (no Python loop over N).
"""

from __future__ import annotations

from collections.abc import Sequence
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ur10_kinematics.model import DHModel, get_model, URGeometry
from ur10_kinematics.validation import as_joint_array

ModelLike = str | DHModel

_BLOCK = 4096
"""Configurations per block of the vectorized closed form."""


def _dh_matrices(model: DHModel, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Return the (N, 6, 4, 4) individual link transforms (i-1)T(i) for q of shape (N, 6)."""
    theta = q + np.asarray(model.theta_offset)
    ct, st = np.cos(theta), np.sin(theta)
    alpha = np.asarray(model.alpha)
    ca, sa = np.cos(alpha), np.sin(alpha)
    a = np.asarray(model.a)
    d = np.asarray(model.d)
    n = q.shape[0]
    A = np.zeros((n, 6, 4, 4))
    A[..., 3, 3] = 1.0
    if model.convention == 'modified':
        # TransX(a_{i-1}) RotX(alpha_{i-1}) TransZ(d_i) RotZ(theta_i), Craig eq 5.
        A[..., 0, 0] = ct
        A[..., 0, 1] = -st
        A[..., 0, 3] = a
        A[..., 1, 0] = st * ca
        A[..., 1, 1] = ct * ca
        A[..., 1, 2] = -sa
        A[..., 1, 3] = -sa * d
        A[..., 2, 0] = st * sa
        A[..., 2, 1] = ct * sa
        A[..., 2, 2] = ca
        A[..., 2, 3] = ca * d
    else:
        # RotZ(theta_i) TransZ(d_i) TransX(a_i) RotX(alpha_i).
        A[..., 0, 0] = ct
        A[..., 0, 1] = -st * ca
        A[..., 0, 2] = st * sa
        A[..., 0, 3] = a * ct
        A[..., 1, 0] = st
        A[..., 1, 1] = ct * ca
        A[..., 1, 2] = -ct * sa
        A[..., 1, 3] = a * st
        A[..., 2, 1] = sa
        A[..., 2, 2] = ca
        A[..., 2, 3] = d
    return A


def _chain(model: DHModel, q2d: NDArray[np.float64]) -> NDArray[np.float64]:
    A = _dh_matrices(model, q2d)
    T = np.empty_like(A)
    T[:, 0] = A[:, 0]
    for i in range(1, 6):  # six links: a loop over joints, not over configurations
        T[:, i] = T[:, i - 1] @ A[:, i]
    return T


def link_transforms(q: ArrayLike, model: ModelLike = 'report') -> NDArray[np.float64]:
    """Return 0T1 ... 0T6, the poses of the six DH frames in the base frame.

    Args:
        q: joint positions in rad, shape (6,) or (N, 6), in the model's convention.
        model: preset name or :class:`DHModel`.

    Returns:
        (6, 4, 4), or (N, 6, 4, 4) for a batch. Frame 6 is the last DH frame; the tool point
        is ``0T6 @ model.tool_matrix`` (see :func:`forward_kinematics`).

    Raises:
        InvalidInputError: q of the wrong shape or not finite.
        UnknownModelError: unknown preset name.

    Example: at ``q = 0`` with the report model, ``link_transforms(q)[5][:3, 3]`` is
    ``[-0.1639, 0, 1.4273]`` (requirements section 1).
    """
    m = get_model(model)
    qa = as_joint_array(q)
    T = _chain(m, np.atleast_2d(qa))
    return T[0] if qa.ndim == 1 else T


def _ur_tool_and_jacobian(c: Sequence[Any] | NDArray[np.float64],
                          s: Sequence[Any] | NDArray[np.float64],
                          g: URGeometry) -> tuple[Any, ...]:
    """Closed-form tool pose and Jacobian of a UR arm, in UR's convention.

    ``c`` and ``s`` hold the cosines and sines of ``(q1, q2, q2 + q3, q2 + q3 + q4, q5, q6)``
    (UR convention), as floats for one configuration or as numpy arrays for many: the same
    arithmetic serves both. Frame 1 has x1 = (c1, s1, 0), y1 = (0, 0, 1), z1 = (s1, -c1, 0);
    joints 2-4 turn about z1, so the points o1..o5 have in-plane coordinates (u, v) along
    (x1, y1) plus an offset d4 along z1.
    Returns the 12 entries of [R | p] (row-major) then the 36 Jacobian entries (row-major).
    """
    c1, c2, c23, c234, c5, c6 = c
    s1, s2, s23, s234, s5, s6 = s
    # In-plane coordinates of o2, o3, o5 and of the tool point.
    u2 = g.a2 * c2
    v2 = g.d1 + g.a2 * s2
    u3 = u2 + g.a3 * c23
    v3 = v2 + g.a3 * s23
    u5 = u3 + g.d5 * s234
    v5 = v3 - g.d5 * c234
    pu = u5 - g.d6 * s5 * c234
    pv = v5 - g.d6 * s5 * s234
    pw = g.d4 + g.d6 * c5  # along z1
    px = pu * c1 + pw * s1
    py = pu * s1 - pw * c1
    pz = pv
    # Axes: x4 = (c234 c1, c234 s1, s234), z4 = (s234 c1, s234 s1, -c234).
    x5x = c5 * c234 * c1 + s5 * s1
    x5y = c5 * c234 * s1 - s5 * c1
    x5z = c5 * s234
    y5x = -s234 * c1
    y5y = -s234 * s1
    y5z = c234
    z5x = -s5 * c234 * c1 + c5 * s1
    z5y = -s5 * c234 * s1 - c5 * c1
    z5z = -s5 * s234
    x6x = c6 * x5x + s6 * y5x
    x6y = c6 * x5y + s6 * y5y
    x6z = c6 * x5z + s6 * y5z
    y6x = -s6 * x5x + c6 * y5x
    y6y = -s6 * x5y + c6 * y5y
    y6z = -s6 * x5z + c6 * y5z
    # Linear Jacobian columns: z1 x (p - o_k) = (pu - u_k) y1 - (pv - v_k) x1 for k = 1, 2, 3;
    # column 5 is d6 z4 x z5 = -d6 (s5 z1 + c5 x4); column 6 is zero (z5 x d6 z5).
    w1 = pv - g.d1
    w2 = pv - v2
    w3 = pv - v3
    k5 = g.d6 * s5
    k5c = g.d6 * c5
    zero = 0.0 * c1
    one = zero + 1.0
    return (
        x6x, y6x, z5x, px,
        x6y, y6y, z5y, py,
        x6z, y6z, z5z, pz,
        # Jacobian rows: vx, vy, vz, wx, wy, wz
        -py, -w1 * c1, -w2 * c1, -w3 * c1, -k5 * s1 - k5c * c234 * c1, zero,
        px, -w1 * s1, -w2 * s1, -w3 * s1, k5 * c1 - k5c * c234 * s1, zero,
        zero, pu, pu - u2, pu - u3, -k5c * s234, zero,
        zero, s1, s1, s1, s234 * c1, z5x,
        zero, -c1, -c1, -c1, s234 * s1, z5y,
        one, zero, zero, zero, -c234, z5z,
    )


def forward_kinematics_and_jacobian(
        q: ArrayLike, model: ModelLike = 'report'
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Return the tool pose and the geometric Jacobian in one pass (shared work).

    Args:
        q: joint positions in rad, (6,) or (N, 6), in the model's convention.
        model: preset name or :class:`DHModel`.

    Returns:
        ``(T_base_tool, J_base)``: (4, 4) and (6, 6), or (N, 4, 4) and (N, 6, 6). J_base maps
        joint velocities (rad/s) to ``[v; w]`` of the tool point, in base axes.

    Raises:
        InvalidInputError: q of the wrong shape or not finite.
    """
    m = get_model(model)
    g = m.ur_geometry
    if g is not None and type(q) is np.ndarray and q.shape == (6,):
        # Fast path for the controller's one configuration per cycle: plain floats.
        qs = q.tolist()
        if not all(map(math.isfinite, qs)):
            as_joint_array(q)  # raises the precise error
        o = m.q_offset_to_ur
        q1, q2, q3, q4, q5, q6 = (qs[0] + o[0], qs[1] + o[1], qs[2] + o[2], qs[3] + o[3],
                                  qs[4] + o[4], qs[5] + o[5])
        q23 = q2 + q3
        angle_list = (q1, q2, q23, q23 + q4, q5, q6)
        vals = _ur_tool_and_jacobian([math.cos(a) for a in angle_list],
                                     [math.sin(a) for a in angle_list], g)
        return (np.array(vals[:12] + (0.0, 0.0, 0.0, 1.0)).reshape(4, 4),
                np.array(vals[12:]).reshape(6, 6))
    qa = as_joint_array(q)
    if g is None:
        return _generic_tool_and_jacobian(m, qa)
    if qa.ndim == 1:
        return forward_kinematics_and_jacobian(np.array(qa, dtype=np.float64), m)
    n = qa.shape[0]
    flat_T = np.zeros((16, n))
    flat_T[15] = 1.0
    flat_J = np.empty((36, n))
    qu = (qa + np.asarray(m.q_offset_to_ur)).T
    # Blocks of a few thousand configurations keep the ~100 temporaries in cache (2x faster
    # than one pass over 100,000); each block is fully vectorized.
    for lo in range(0, n, _BLOCK):
        hi = min(lo + _BLOCK, n)
        qb = qu[:, lo:hi]
        angles = np.empty((6, hi - lo))
        angles[[0, 1, 4, 5]] = qb[[0, 1, 4, 5]]
        angles[2] = qb[1] + qb[2]
        angles[3] = angles[2] + qb[3]
        vals = _ur_tool_and_jacobian(np.cos(angles), np.sin(angles), g)
        # Row-major entries along a leading axis (contiguous writes), viewed as (N, ...) below.
        for i, v in enumerate(vals[:12]):
            flat_T[i, lo:hi] = v
        for i, v in enumerate(vals[12:]):
            flat_J[i, lo:hi] = v
    return flat_T.T.reshape(n, 4, 4), flat_J.T.reshape(n, 6, 6)


def _generic_tool_and_jacobian(
        m: DHModel, qa: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    T_links = _chain(m, np.atleast_2d(qa))
    T_tool = T_links[:, 5] @ m.tool_matrix
    J = _jacobian_from_links(m, T_links, T_tool)
    if qa.ndim == 1:
        return T_tool[0], J[0]
    return T_tool, J


def _jacobian_from_links(m: DHModel, T_links: NDArray[np.float64],
                         T_tool: NDArray[np.float64]) -> NDArray[np.float64]:
    n = T_links.shape[0]
    if m.convention == 'modified':
        # Joint i turns about z_i of frame i, through o_i.
        z = T_links[:, :, :3, 2]
        o = T_links[:, :, :3, 3]
    else:
        # Joint i turns about z_{i-1} of frame i-1 (frame 0 = base).
        base = np.broadcast_to(np.eye(4), (n, 1, 4, 4))
        prev = np.concatenate([base, T_links[:, :5]], axis=1)
        z = prev[:, :, :3, 2]
        o = prev[:, :, :3, 3]
    p = T_tool[:, None, :3, 3]
    J = np.empty((n, 6, 6))
    J[:, :3, :] = np.cross(z, p - o).transpose(0, 2, 1)
    J[:, 3:, :] = z.transpose(0, 2, 1)
    return J


def forward_kinematics(q: ArrayLike, model: ModelLike = 'report') -> NDArray[np.float64]:
    """Return ``T_base_tool``, the pose of the tool point (UR's ``tool0``) in the base frame.

    Args:
        q: joint positions in rad, (6,) or (N, 6), in the model's convention.
        model: preset name or :class:`DHModel`.

    Returns:
        (4, 4) homogeneous transform (m), or (N, 4, 4).

    Raises:
        InvalidInputError: q of the wrong shape or not finite.

    Example: ``forward_kinematics(np.zeros(6))[:3, 3]`` is ``[-0.2561, 0, 1.4273]``.
    """
    return forward_kinematics_and_jacobian(q, model)[0]


def geometric_jacobian(q: ArrayLike, model: ModelLike = 'report') -> NDArray[np.float64]:
    """Return ``J_base``: (6, 6) (or (N, 6, 6)) geometric Jacobian of the tool point.

    Rows 0-2 give the linear velocity of the tool point (m/s), rows 3-5 the angular velocity
    (rad/s), both in base axes, for joint velocities in rad/s (requirements section 2, eq 10-19).

    Raises:
        InvalidInputError: q of the wrong shape or not finite.
    """
    return forward_kinematics_and_jacobian(q, model)[1]


def generic_forward_kinematics_and_jacobian(
        q: ArrayLike, model: ModelLike = 'report'
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The DH-chain implementation of :func:`forward_kinematics_and_jacobian`.

    Slower, but valid for any :class:`DHModel`; kept public so that the closed form can be
    checked against it.
    """
    return _generic_tool_and_jacobian(get_model(model), as_joint_array(q))

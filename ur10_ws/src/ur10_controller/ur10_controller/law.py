"""The report's eq 52 pose control law, singularity-robust and velocity-limited (no ROS).

Per cycle, from the measured joint positions q and the desired pose, twist of the tool:

    ep = p_des - p                                  (m, base axes)
    eo = 1/2 (ne x nd + se x sd + ae x ad)          (Siciliano, rad for small errors)
    L  = -1/2 (S(nd) S(ne) + S(sd) S(se) + S(ad) S(ae))
    q_dot = J^-1 [ v_des + Kp ep ;  L^-1 (L^T w_des + Ko eo) ]      (eq 52)

J^-1 is the damped inverse of ur10_kinematics (exact away from singularities); L^-1 is exact
unless L is ill-conditioned (orientation error near 90 degrees), where a damped inverse keeps it
bounded; the whole command is then scaled down uniformly (direction kept) when a joint would
exceed its speed limit. Every cycle returns a :class:`ControlOutput` with its status.

The law is a pure function of one measurement; :mod:`ur10_controller.pose_controller` runs it
with the input handling of a real controller and the acceleration limit.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import enum
import math

import numpy as np
from numpy.typing import NDArray

from ur10_controller.controller_config import ControllerConfig
from ur10_kinematics import forward_kinematics_and_jacobian
from ur10_kinematics.differential import damped_solve

L_CONDITION_LIMIT = 1e3
"""Condition number of L above which L^-1 is replaced by a damped inverse."""

L_DAMPING = 1e-2
"""Damping used for L^-1 when L is ill-conditioned."""


class CycleStatus(enum.Enum):
    """What one control cycle did (the most severe condition wins)."""

    OK = 'ok'
    ACCELERATION_LIMITED = 'acceleration_limited'  # command ramped (max_joint_acceleration)
    DAMPED = 'damped'          # near a singularity: damping on J^-1 (see sigma_min)
    SATURATED = 'saturated'    # command scaled down to respect joint speed limits
    HOLDING = 'holding'        # desired input stale: holding the last desired pose
    NO_DESIRED = 'no_desired'  # no desired pose received yet: zero velocity
    INPUT_STALE = 'input_stale'      # joint states too old: zero velocity
    INPUT_INVALID = 'input_invalid'  # joint states or desired input invalid: zero velocity
    WRITER_CONFLICT = 'writer_conflict'  # a second writer on a loop topic: zero velocity


@dataclass(frozen=True)
class ControlOutput:
    """Result of one control cycle.

    Attributes:
        q_dot: joint velocity command, rad/s, (6,), model joint order. Zero when the status
            is NO_DESIRED, INPUT_STALE or INPUT_INVALID.
        status: the cycle's :class:`CycleStatus`.
        T_base_tool: (4, 4) actual tool pose (None if q was invalid).
        ep: (3,) position error, m, base axes.
        eo: (3,) orientation error (Siciliano), base axes.
        sigma_min: smallest singular value of J (nan if not computed).
        damping: damping applied on J^-1.
        scale: factor (<= 1) applied to respect speed limits.
        L_damped: True when L was ill-conditioned and inverted with damping.
        message: human-readable reason for a non-OK status.
        acceleration_limited: True when the acceleration limit changed q_dot (the status
            says so unless a more severe condition applies).
        p_des: (3,) the desired position the law used, m, base frame (None on a stop).
        R_des: (3, 3) the desired orientation the law used (None on a stop).
    """

    q_dot: NDArray[np.float64]
    status: CycleStatus
    T_base_tool: NDArray[np.float64] | None = None
    ep: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    eo: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    sigma_min: float = math.nan
    damping: float = 0.0
    scale: float = 1.0
    L_damped: bool = False
    message: str = ''
    acceleration_limited: bool = False
    p_des: NDArray[np.float64] | None = None
    R_des: NDArray[np.float64] | None = None


def invert_L(L: NDArray[np.float64], cos_error: float) -> tuple[NDArray[np.float64], bool]:
    """Return ``(L^-1, damped)`` for the orientation-error matrix L.

    For an orientation error of angle theta, L has singular value |cos theta| along the error
    axis and cos(theta / 2) twice across it, so ``cos_error = cos theta`` tells directly how
    well-conditioned L is: below 1 / L_CONDITION_LIMIT a damped inverse replaces L^-1.
    """
    if abs(cos_error) * L_CONDITION_LIMIT > 1.0:
        exact = np.asarray(np.linalg.inv(L), dtype=np.float64)
        return exact, False
    Linv: NDArray[np.float64] = np.linalg.solve(L.T @ L + L_DAMPING ** 2 * np.eye(3), L.T)
    return Linv, True


def pose_control_law(q: NDArray[np.float64], p_des: NDArray[np.float64],
                     R_des: NDArray[np.float64], v_des: NDArray[np.float64],
                     w_des: NDArray[np.float64], config: ControllerConfig,
                     status_if_ok: CycleStatus = CycleStatus.OK) -> ControlOutput:
    """Compute eq 52 for one cycle.

    Args:
        q: (6,) measured joint positions, rad, model convention.
        p_des: (3,) desired tool position, m, base frame.
        R_des: (3, 3) desired tool orientation in the base frame.
        v_des: (3,) desired linear velocity of the tool, m/s, base axes.
        w_des: (3,) desired angular velocity of the tool, rad/s, base axes.
        config: gains, damping and limits.
        status_if_ok: status to report when nothing else applies (HOLDING when the caller
            is holding a stale desired pose).

    Returns:
        The :class:`ControlOutput` (q_dot bounded by the speed limits).
    """
    T_base_tool, J_base = forward_kinematics_and_jacobian(q, config.model)
    # 3 x 3 algebra in plain floats: at this size numpy's per-call overhead is most of the
    # cost, and the loop runs it at 500 Hz.
    p_act = T_base_tool[:3, 3].tolist()
    pd = p_des.tolist()
    ep = [pd[0] - p_act[0], pd[1] - p_act[1], pd[2] - p_act[2]]
    # eo and L from M = R_des R_act^T: one 3x3 product. These lines are the real-time loop's
    # own copy of ur10_kinematics.rotations.orientation_error and orientation_error_matrix_L,
    # which cost some 15 times more in numpy (test_control_law checks them against the
    # definitions: cross products and skew matrices).
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = (R_des @ T_base_tool[:3, :3].T).tolist()
    eo = [0.5 * (m21 - m12), 0.5 * (m02 - m20), 0.5 * (m10 - m01)]
    trace = m00 + m11 + m22
    # L = (trace I - M^T) / 2, and the right-hand side L^T w_des + Ko eo.
    L = ((0.5 * (trace - m00), -0.5 * m10, -0.5 * m20),
         (-0.5 * m01, 0.5 * (trace - m11), -0.5 * m21),
         (-0.5 * m02, -0.5 * m12, 0.5 * (trace - m22)))
    w = w_des.tolist()
    Ko = config.gain_lists[1]
    rhs = [L[0][i] * w[0] + L[1][i] * w[1] + L[2][i] * w[2]
           + Ko[i][0] * eo[0] + Ko[i][1] * eo[1] + Ko[i][2] * eo[2] for i in range(3)]
    cos_error = 0.5 * (trace - 1.0)
    L_damped = abs(cos_error) * L_CONDITION_LIMIT <= 1.0
    if L_damped:
        Linv = invert_L(np.array(L), cos_error)[0].tolist()
    else:
        Linv = _inverse_3x3(L)
    v = v_des.tolist()
    Kp = config.gain_lists[0]
    twist = np.array([v[i] + Kp[i][0] * ep[0] + Kp[i][1] * ep[1] + Kp[i][2] * ep[2]
                      for i in range(3)]
                     + [Linv[i][0] * rhs[0] + Linv[i][1] * rhs[1] + Linv[i][2] * rhs[2]
                        for i in range(3)])
    if config.use_damping:
        q_dot, s, lam = damped_solve(J_base, twist, config.sigma_threshold, config.max_damping)
    else:
        q_dot, s, lam = damped_solve(J_base, twist, 1e-300, 0.0)
    peak = max(abs(x) * k for x, k in zip(q_dot.tolist(), config.inverse_speed_limits))
    scale = 1.0 if peak <= 1.0 or not config.enforce_velocity_limits else 1.0 / peak
    if scale < 1.0:
        q_dot = q_dot * scale  # uniform scaling keeps the direction of the twist
        status = CycleStatus.SATURATED
    elif lam > 0.0:
        status = CycleStatus.DAMPED
    else:
        status = status_if_ok
    return ControlOutput(q_dot=q_dot, status=status, T_base_tool=T_base_tool, ep=np.array(ep),
                         eo=np.array(eo), sigma_min=float(s[-1]), damping=lam, scale=scale,
                         L_damped=L_damped, p_des=p_des, R_des=R_des)


def _inverse_3x3(A: tuple[tuple[float, float, float], ...]) -> list[list[float]]:
    """The inverse of a well-conditioned 3x3 matrix (rows of floats), by its adjugate."""
    (a, b, c), (d, e, f), (g, h, i) = A
    co00, co01, co02 = e * i - f * h, f * g - d * i, d * h - e * g
    inv_det = 1.0 / (a * co00 + b * co01 + c * co02)
    return [[co00 * inv_det, (c * h - b * i) * inv_det, (b * f - c * e) * inv_det],
            [co01 * inv_det, (a * i - c * g) * inv_det, (c * d - a * f) * inv_det],
            [co02 * inv_det, (b * g - a * h) * inv_det, (a * e - b * d) * inv_det]]


def zero_output(status: CycleStatus, message: str) -> ControlOutput:
    """Return a zero-velocity output with a status and the reason."""
    return ControlOutput(q_dot=np.zeros(6), status=status, message=message)

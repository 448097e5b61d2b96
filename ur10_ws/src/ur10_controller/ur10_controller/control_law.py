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

:class:`PoseController` adds what a real arm needs around the law: input checks, a hold on
stale desired input, and an acceleration limit (:class:`AccelerationLimiter`): the command
changes by at most ``max_joint_acceleration * dt`` per cycle, so a (re)started controller, a
planner that stops or a twist that arrives late ramps the joints instead of stepping them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
import enum
import functools
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ur10_controller.errors import InvalidGainError
from ur10_kinematics import (
    DEFAULT_MAX_DAMPING,
    DEFAULT_SIGMA_THRESHOLD,
    DHModel,
    forward_kinematics_and_jacobian,
    get_model,
    KinematicsError,
    validate_rotation,
)
from ur10_kinematics.differential import damped_solve
from ur10_kinematics.validation import as_finite_array

L_CONDITION_LIMIT = 1e3
"""Condition number of L above which L^-1 is replaced by a damped inverse."""

L_DAMPING = 1e-2
"""Damping used for L^-1 when L is ill-conditioned."""

DEFAULT_MAX_JOINT_ACCELERATION = 10.0
"""rad/s^2, every joint: the default bound on how fast the command may change."""

RAMP_MAX_DT = 0.01
"""s: a gap between two commands counts as at most this long (or 1.5 command periods, if
longer) for the acceleration limit, so a late joint state never allows a bigger step (the arm
ran the previous command meanwhile)."""

RAMP_TOLERANCE = 1e-12
"""rad/s: a change of the command this small is no change (rounding)."""

RAMP_RESTART_GAP = 0.1
"""s: after a gap this long without a command (the sim's and the UR's command timeout; or 3
command periods, if longer), the ramp restarts from the measured joint velocity (zero if the
joint states carry none)."""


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


def gain_matrix(gain: ArrayLike, name: str) -> NDArray[np.float64]:
    """Return a (3, 3) gain matrix from a scalar, a 3-vector (diagonal) or a 3x3 matrix.

    Raises:
        InvalidGainError: non-finite, wrong shape, or not positive semi-definite (a negative
            gain makes the error grow).
    """
    try:
        g = np.asarray(gain, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InvalidGainError(f'{name} must be numeric, got {gain!r}') from err
    if g.shape == ():
        g = float(g) * np.eye(3)
    elif g.shape == (3,):
        g = np.diag(g)
    elif g.shape == (9,):
        g = g.reshape(3, 3)
    if g.shape != (3, 3):
        raise InvalidGainError(f'{name} must be a scalar, 3 values or a 3x3 matrix, got '
                               f'shape {np.shape(gain)}')
    if not np.all(np.isfinite(g)):
        raise InvalidGainError(f'{name} contains NaN or inf: {g.tolist()}')
    eig = np.linalg.eigvalsh(0.5 * (g + g.T))
    if eig.min() < 0.0:
        raise InvalidGainError(f'{name} must be positive (semi-)definite; its symmetric part has '
                               f'eigenvalue {eig.min():.3g} < 0: the error would grow')
    return g


def acceleration_limits(value: ArrayLike) -> NDArray[np.float64]:
    """Return the (6,) joint acceleration bounds, rad/s^2, from one value or six.

    Raises:
        InvalidGainError: not 1 or 6 numbers, NaN, or not > 0 (inf means unlimited).
    """
    try:
        acc: NDArray[np.float64] = np.array(
            np.broadcast_to(np.asarray(value, dtype=np.float64), (6,)))
    except (TypeError, ValueError) as err:
        raise InvalidGainError(f'max_joint_acceleration must be 1 or 6 numbers (rad/s^2), '
                               f'got {value!r}') from err
    if np.any(np.isnan(acc)) or np.any(acc <= 0.0):
        raise InvalidGainError(f'max_joint_acceleration must be > 0 rad/s^2 (inf: '
                               f'unlimited), got {acc.tolist()}')
    return acc


@dataclass(frozen=True)
class ControllerConfig:
    """Parameters of the control law.

    Attributes:
        Kp: (3, 3) position gain, 1/s.
        Ko: (3, 3) orientation gain, 1/s.
        model: the kinematic model (limits and preset).
        sigma_threshold: smallest singular value of J below which damping starts.
        max_damping: damping reached at an exact singularity.
        velocity_scale: fraction (0, 1] of the model's joint speed limits the command may use.
        use_damping: False gives the plain eq 52 (J^-1 by SVD, no damping): for comparisons
            only, it blows up at singularities.
        enforce_velocity_limits: False leaves q_dot unscaled and unramped, the raw law (for
            comparisons only).
        max_joint_acceleration: (6,) rad/s^2, bound on the change of the command per second
            (inf: no bound); applied by :class:`PoseController` and the offline simulation.
    """

    Kp: NDArray[np.float64] = field(default_factory=lambda: 0.5 * np.eye(3))
    Ko: NDArray[np.float64] = field(default_factory=lambda: 1.0 * np.eye(3))
    model: DHModel = field(default_factory=lambda: get_model('report'))
    sigma_threshold: float = DEFAULT_SIGMA_THRESHOLD
    max_damping: float = DEFAULT_MAX_DAMPING
    velocity_scale: float = 1.0
    use_damping: bool = True
    enforce_velocity_limits: bool = True
    max_joint_acceleration: NDArray[np.float64] = field(
        default_factory=lambda: np.full(6, DEFAULT_MAX_JOINT_ACCELERATION))

    @functools.cached_property
    def gain_lists(self) -> tuple[list[list[float]], list[list[float]]]:
        """Kp and Ko as nested lists of floats, for the per-cycle arithmetic."""
        return self.Kp.tolist(), self.Ko.tolist()

    @functools.cached_property
    def inverse_speed_limits(self) -> list[float]:
        """1 / (velocity_scale x the model's speed limit) per joint, s/rad."""
        inverse: list[float] = (1.0 / (self.model.velocity_limits * self.velocity_scale)).tolist()
        return inverse

    @classmethod
    def create(cls, Kp: ArrayLike = 0.5, Ko: ArrayLike = 1.0, model: str | DHModel = 'report',
               sigma_threshold: float = DEFAULT_SIGMA_THRESHOLD,
               max_damping: float = DEFAULT_MAX_DAMPING, velocity_scale: float = 1.0,
               use_damping: bool = True,
               enforce_velocity_limits: bool = True,
               max_joint_acceleration: ArrayLike = DEFAULT_MAX_JOINT_ACCELERATION
               ) -> ControllerConfig:
        """Build and validate a configuration (gains as scalars, 3-vectors or 3x3).

        ``max_joint_acceleration`` (rad/s^2) is one value for every joint or six values, each
        > 0 (inf: unlimited).

        Raises:
            InvalidGainError: bad gains or limits.
            UnknownModelError: unknown model preset.
        """
        if not (math.isfinite(sigma_threshold) and sigma_threshold > 0.0):
            raise InvalidGainError(f'sigma_threshold must be > 0, got {sigma_threshold}')
        if not (math.isfinite(max_damping) and max_damping >= 0.0):
            raise InvalidGainError(f'max_damping must be >= 0, got {max_damping}')
        if not (math.isfinite(velocity_scale) and 0.0 < velocity_scale <= 1.0):
            raise InvalidGainError(f'velocity_scale must be in (0, 1], got {velocity_scale}')
        acc = acceleration_limits(max_joint_acceleration)
        return cls(Kp=gain_matrix(Kp, 'Kp'), Ko=gain_matrix(Ko, 'Ko'), model=get_model(model),
                   sigma_threshold=float(sigma_threshold), max_damping=float(max_damping),
                   velocity_scale=float(velocity_scale), use_damping=use_damping,
                   enforce_velocity_limits=enforce_velocity_limits,
                   max_joint_acceleration=acc)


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
    # eo and L from M = R_des R_act^T (see ur10_kinematics.rotations): one 3x3 product.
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


class AccelerationLimiter:
    """Bounds the change of a joint velocity command: ``|q_dot_k - q_dot_prev| <= a dt``.

    The change is scaled down uniformly (its direction kept) when a joint would exceed its
    bound; a result between two commands that are within the speed limits stays within them.
    ``dt`` is the time since the previous command, counted as at most
    ``max(RAMP_MAX_DT, 1.5 T)``, T the command period (over pairs of consecutive intervals
    between commands, zero stops included, that agree within a factor 1.5: the smallest
    larger one of a pair), so that a late joint state never allows a bigger step; and, when
    the caller gives the times the commands are sent (``t_sent``, its own clock), as at most
    the time since the previous one was sent: joint states answered late and in a burst (a
    controller catching up) then change the command by what that short time allows, not by
    what their stamps span, and the arm, which follows the newest command, never sees the
    ramp's steps bunched into one. The first command, and the first after a gap of
    ``max(RAMP_RESTART_GAP, 3 T)`` or more or after time went backwards, continues from the
    measured joint velocity (zero if none is given) without any change at that instant: the
    ramp starts from what the arm is doing.
    """

    def __init__(self, max_acceleration: ArrayLike,
                 velocity_limits: ArrayLike | None = None) -> None:
        """Create a limiter.

        Args:
            max_acceleration: rad/s^2, one value or (6,), each > 0 (inf: no bound on that
                joint).
            velocity_limits: (6,) rad/s; a measured velocity used as the start of a ramp is
                clipped to them (None: not clipped).

        Raises:
            InvalidGainError: max_acceleration not 1 or 6 values > 0.
        """
        self.max_acceleration = acceleration_limits(max_acceleration)
        self._acceleration_list = self.max_acceleration.tolist()
        self.velocity_limits = (None if velocity_limits is None
                                else np.asarray(velocity_limits, dtype=np.float64))
        self._previous: NDArray[np.float64] | None = None
        self._t_previous = -math.inf
        self._t_sent_previous = -math.inf
        self._period = math.inf  # the command period, s (see _count_interval)
        self._last_interval = math.inf

    def set_limits(self, max_acceleration: ArrayLike,
                   velocity_limits: ArrayLike | None = None) -> None:
        """Change the bounds (as in the constructor) and keep the ramp's state.

        The next command ramps from the previous one at the new rate: a change of limits made
        while the arm moves does not step the command.

        Raises:
            InvalidGainError: max_acceleration not 1 or 6 values > 0.
        """
        acceleration = acceleration_limits(max_acceleration)
        self.max_acceleration = acceleration
        self._acceleration_list = acceleration.tolist()
        self.velocity_limits = (None if velocity_limits is None
                                else np.asarray(velocity_limits, dtype=np.float64))

    def reset(self) -> None:
        """Forget the previous command: the next one starts a new ramp."""
        self._previous = None
        self._t_previous = -math.inf
        self._t_sent_previous = -math.inf

    def stopped(self, t: float, t_sent: float | None = None) -> None:
        """Record that a zero command (a stop, not limited) was sent for the time ``t`` (s).

        ``t_sent``: s, when it was sent, on the sender's clock (None: unknown).
        """
        self._count_interval(float(t) - self._t_previous)
        self._previous = np.zeros(6)
        self._t_previous = float(t)
        self._t_sent_previous = -math.inf if t_sent is None else float(t_sent)

    def _count_interval(self, interval: float) -> None:
        """Update the command period with the interval (s) since the previous command.

        The period is, over pairs of consecutive intervals within a factor 1.5 of each other,
        the smallest larger one of a pair: a single long gap, e.g. the first interval after a
        stall, is never taken for the period of a slow command rate (it would allow a step of
        a times 1.5 gaps).
        """
        if not 0.0 < interval < math.inf:
            return
        last = self._last_interval
        if math.isfinite(last) and max(interval, last) <= 1.5 * min(interval, last):
            self._period = min(self._period, max(interval, last))
        self._last_interval = interval

    def limit(self, q_dot: NDArray[np.float64], t: float,
              q_dot_measured: ArrayLike | None = None,
              t_sent: float | None = None) -> tuple[NDArray[np.float64], bool]:
        """Limit the command ``q_dot`` for the time ``t`` (sent at ``t_sent``).

        Args:
            q_dot: (6,) wanted joint velocities, rad/s (finite: see
                :func:`limit_acceleration`, which stops on a non-finite one).
            t: s, the time this command is for (the joint state's stamp).
            q_dot_measured: (6,) measured joint velocities, rad/s, used where a ramp starts;
                ignored unless 6 finite values.
            t_sent: s, when the command is sent, on the sender's clock (None: not known; the
                stamps alone then set dt). dt is at most the time since the previous send.

        Returns:
            ``(q_dot_limited, changed)``: the command to send, rad/s, (6,), and whether the
            limit changed it.
        """
        dt = t - self._t_previous
        self._count_interval(dt)
        period = self._period if math.isfinite(self._period) else 0.0
        if self._previous is None or not 0.0 <= dt < max(RAMP_RESTART_GAP, 3.0 * period):
            base = np.zeros(6)
            if q_dot_measured is not None:
                measured = np.asarray(q_dot_measured, dtype=np.float64).ravel()
                if measured.shape == (6,) and np.all(np.isfinite(measured)):
                    base = measured.copy()
                    if self.velocity_limits is not None:
                        base = np.clip(base, -self.velocity_limits, self.velocity_limits)
            dt = 0.0
        else:
            base = self._previous
            dt = min(dt, max(RAMP_MAX_DT, 1.5 * period))
            if t_sent is not None and math.isfinite(self._t_sent_previous):
                dt = min(dt, max(0.0, t_sent - self._t_sent_previous))
        # Per joint in plain floats (six values: numpy's per-call overhead would dominate).
        wanted = q_dot.tolist()
        delta = [x - y for x, y in zip(wanted, base.tolist())]
        out = np.array(wanted)
        changed = False
        if max(map(abs, delta)) > RAMP_TOLERANCE:
            # An unlimited joint allows any step; a change of a limited joint at dt = 0 (the
            # start of a ramp) is allowed on no joint: the whole command stays at its start.
            peak = 0.0
            for d, a in zip(delta, self._acceleration_list):
                if d != 0.0 and a != math.inf:
                    allowed = a * dt
                    peak = max(peak, abs(d) / allowed if allowed > 0.0 else math.inf)
            if peak > 1.0:
                changed = True
                out = (base + np.array(delta) / peak) if math.isfinite(peak) else base.copy()
        self._previous = out
        self._t_previous = float(t)
        self._t_sent_previous = -math.inf if t_sent is None else float(t_sent)
        return out, changed


def limit_acceleration(out: ControlOutput, limiter: AccelerationLimiter, t: float,
                       q_dot_measured: ArrayLike | None = None,
                       t_sent: float | None = None) -> ControlOutput:
    """Pass the command of one cycle through an acceleration limiter.

    Args:
        out: the cycle's output (its q_dot in rad/s).
        limiter: the limiter, holding the previous command.
        t: s, the time the command is for (the joint state's stamp).
        q_dot_measured: (6,) measured joint velocities, rad/s (where a ramp starts).
        t_sent: s, when the command is sent (sender's clock), see
            :meth:`AccelerationLimiter.limit`; None: stamps only.

    Returns:
        ``out`` with the limited q_dot. The status becomes ACCELERATION_LIMITED when the
        limit changed the command and the cycle was otherwise OK (DAMPED, SATURATED and
        HOLDING say more and are kept; the flag ``acceleration_limited`` is set in every
        case). A non-finite command (the raw law at an exact singularity) becomes a stop:
        zero velocity, status INPUT_INVALID.
    """
    if not math.isfinite(sum(out.q_dot.tolist())) and not np.all(np.isfinite(out.q_dot)):
        limiter.stopped(t, t_sent)
        return dataclasses.replace(out, q_dot=np.zeros(6), status=CycleStatus.INPUT_INVALID,
                                   message='the law gave a non-finite command: stopped')
    q_dot, changed = limiter.limit(out.q_dot, t, q_dot_measured, t_sent)
    if not changed:
        return out
    status = CycleStatus.ACCELERATION_LIMITED if out.status is CycleStatus.OK else out.status
    return dataclasses.replace(out, q_dot=q_dot, status=status, acceleration_limited=True)


DESIRED_BUFFER = 8
"""Desired samples kept by :class:`PoseController`: a measurement takes the newest one stamped
at or before it, so samples that arrive a little ahead of the joint states are kept until
their time comes (a few are enough: they arrive at the planner's rate, in order)."""


@dataclass
class _DesiredSample:
    """One desired sample of :class:`PoseController`.

    Reception time and stamp (s), pose (m, base frame), twist (m/s, rad/s) and the twist's
    rate of change estimated from the previous sample (m/s^2, rad/s^2).
    """

    t_received: float
    stamp: float | None
    p: NDArray[np.float64]
    R: NDArray[np.float64]
    twist: NDArray[np.float64]
    accel: NDArray[np.float64] = field(default_factory=lambda: np.zeros(6))


class PoseController:
    """Eq 52 with the input handling of a real controller: stale, missing or invalid input.

    Feed it the desired samples as they arrive (:meth:`set_desired`) and call :meth:`update`
    for every joint-state measurement; times are seconds on one clock (wall or sim time).
    The desired stream may be slower than the measurements: each measurement takes the newest
    sample stamped at or before it and carries it to the measurement's stamp, the pose along
    its twist and the twist along its rate of change (estimated from the previous sample's
    twist): a second-order hold. Holding the twist alone would not do: with Kp = 0.5 / s, a
    feed-forward that lags by half a 10 ms period costs 0.6 mm on the report's experiment;
    carried, it costs under a micrometre.

    Safe behaviour, by input condition:

    * no desired pose received yet: zero joint velocity (status NO_DESIRED);
    * desired input older than ``desired_timeout``: hold the last valid desired pose, carried
      along its twist up to the timeout, with zero feed-forward twist, i.e. feedback only
      (status HOLDING), so the arm settles where it was told to be instead of stopping with an
      error (at rest, as after the planner's final sample, the carried pose is that pose);
    * joint positions NaN / inf / wrong length: zero velocity (INPUT_INVALID);
    * a desired pose or twist that is invalid is refused (the previous one stays in force);
    * the command ramps at most at ``config.max_joint_acceleration`` (see
      :class:`AccelerationLimiter`; status ACCELERATION_LIMITED while it does); zero-velocity
      stops are sent at once, and the next motion ramps up from zero.
    """

    def __init__(self, config: ControllerConfig, desired_timeout: float = 0.1) -> None:
        """Create the controller.

        Args:
            config: law parameters.
            desired_timeout: s; desired input older than this is stale (> 0).

        Raises:
            InvalidGainError: desired_timeout not > 0.
        """
        if not (math.isfinite(desired_timeout) and desired_timeout > 0.0):
            raise InvalidGainError(f'desired_timeout must be > 0 s, got {desired_timeout}')
        self.config = config
        self.desired_timeout = float(desired_timeout)
        self._samples: list[_DesiredSample] = []  # by stamp, oldest first
        self._hold: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
        self._limiter = AccelerationLimiter(
            config.max_joint_acceleration, config.model.velocity_limits * config.velocity_scale)

    def reconfigure(self, config: ControllerConfig) -> None:
        """Use new law parameters from the next cycle on (live tuning).

        The desired samples and the acceleration ramp are kept, so the command moves to what
        the new gains ask for at most at the (new) acceleration limit.

        Raises:
            InvalidGainError: ``config`` is for another model (the joint states would be read
                in another convention).
        """
        if config.model != self.config.model:
            raise InvalidGainError(f'the model cannot change while running '
                                   f'({self.config.model.name} -> {config.model.name})')
        self.config = config
        self._limiter.set_limits(config.max_joint_acceleration,
                                 config.model.velocity_limits * config.velocity_scale)

    @property
    def twist_des(self) -> NDArray[np.float64]:
        """The newest sample's feed-forward twist, ``[v; w]`` (m/s, rad/s, base axes)."""
        if not self._samples:
            return np.zeros(6)
        return np.array(self._samples[-1].twist, dtype=np.float64)

    @property
    def has_desired(self) -> bool:
        """True once a valid desired pose has been received."""
        return bool(self._samples)

    @property
    def newest_desired_stamp(self) -> float | None:
        """s: stamp of the newest desired sample (None: none, or it had no stamp)."""
        return self._samples[-1].stamp if self._samples else None

    def set_desired(self, t: float, T_base_des: ArrayLike,
                    twist_des: ArrayLike | None = None, stamp: float | None = None) -> None:
        """Store a desired tool pose and twist received at time ``t`` (s).

        Args:
            t: s, reception time (on the clock passed to :meth:`update`).
            T_base_des: (4, 4) desired tool pose in the base frame.
            twist_des: (6,) desired ``[v; w]`` (m/s, rad/s, base axes); None = zero.
            stamp: s, the time the desired sample is for (its header stamp). With stamps,
                samples are kept (the newest DESIRED_BUFFER) and each measurement takes the
                newest one stamped at or before it (see :meth:`update`); a sample with the
                stamp of one already kept replaces it. None: this sample replaces them all.

        Raises:
            InvalidInputError: shape or NaN problems; NotOrthonormalError for a bad rotation.
                The previously stored desired state is kept.
        """
        T = as_finite_array(T_base_des, 'desired pose', shape=(4, 4))
        R = validate_rotation(T[:3, :3], 'desired orientation', tolerance=1e-6)
        tw = np.zeros(6) if twist_des is None else as_finite_array(
            twist_des, 'desired twist', shape=(6,))
        sample = _DesiredSample(float(t), None if stamp is None else float(stamp),
                                T[:3, 3].copy(), R.copy(), tw.copy())
        self._hold = None
        samples = self._samples
        if sample.stamp is None or not samples or samples[-1].stamp is None:
            samples[:] = [sample]
            return
        k = len(samples)
        while k > 0 and float(samples[k - 1].stamp) > sample.stamp:  # type: ignore[arg-type]
            k -= 1
        if k > 0 and samples[k - 1].stamp == sample.stamp:
            k -= 1
            samples[k] = sample
        else:
            samples.insert(k, sample)
        self._estimate_accel(k)
        self._estimate_accel(k + 1)
        del samples[:-DESIRED_BUFFER]

    def attach_twist(self, twist_des: ArrayLike, stamp: float | None = None) -> bool:
        """Set the feed-forward twist (m/s, rad/s) of a desired pose already stored.

        Args:
            twist_des: (6,) ``[v; w]``.
            stamp: s, the stamp of the pose it belongs to; None: the newest pose.

        Returns:
            True when it was attached; False when no kept pose has that stamp (nothing
            changes: the caller may keep the twist until its pose comes).

        Raises:
            InvalidInputError: not 6 finite values (the stored twist stays).
        """
        tw = np.array(as_finite_array(twist_des, 'desired twist', shape=(6,)))
        if not self._samples:
            return False
        k = len(self._samples) - 1
        if stamp is not None:
            found = [i for i, s in enumerate(self._samples) if s.stamp == stamp]
            if not found:
                return False
            k = found[0]
        self._samples[k].twist = tw
        self._estimate_accel(k)
        self._estimate_accel(k + 1)
        self._hold = None
        return True

    def _estimate_accel(self, k: int) -> None:
        """Set sample k's twist rate from sample k - 1 (zero without a close predecessor)."""
        samples = self._samples
        if not 0 <= k < len(samples):
            return
        sample = samples[k]
        sample.accel = np.zeros(6)
        if k == 0 or sample.stamp is None or samples[k - 1].stamp is None:
            return
        gap = sample.stamp - float(samples[k - 1].stamp)  # type: ignore[arg-type]
        if 0.0 < gap <= self.desired_timeout:
            sample.accel = (sample.twist - samples[k - 1].twist) / gap

    def update(self, t: float, q: ArrayLike, stamp: float | None = None,
               q_dot_measured: ArrayLike | None = None,
               t_sent: float | None = None) -> ControlOutput:
        """Return the command for the joint positions ``q`` (rad) measured at time ``t`` (s).

        Args:
            t: s, now (on the clock of :meth:`set_desired`'s ``t``).
            q: (6,) joint positions, rad.
            q_dot_measured: (6,) measured joint velocities, rad/s (optional): where the
                acceleration limit starts a ramp (first command, or after a gap), it starts
                from them.
            stamp: s, the measurement's own time stamp. When both it and the desired
                samples' stamps are known, the newest sample stamped at or before it is used
                (the oldest kept one if all are newer) and its pose is evaluated at the
                measurement time: ``p_des + v_des tau`` and ``rot(w_des tau) R_des`` with tau
                = stamp difference, clipped to [-desired_timeout, desired_timeout]. This
                removes the offset between the planner's and the sim's clocks (0.66 mm at
                0.33 m/s for one 2 ms period) and lets the desired stream run slower than
                the loop, without changing eq 52. The acceleration limit then counts dt on
                the stamps, and at most as the time since the previous update was sent
                (answers to late joint states that come in a burst are limited by the short
                time between them).
            t_sent: s, when this command is sent, on a clock of the caller's (a monotonic
                wall clock; None: ``t`` when a stamp is given). See
                :meth:`AccelerationLimiter.limit`.
        """
        t_cmd = t if stamp is None else stamp
        if t_sent is None and stamp is not None:
            t_sent = t
        out = self._law(t, q, stamp)
        if out.T_base_tool is None:  # a stop: sent at once, the next motion ramps from zero
            self._limiter.stopped(t_cmd, t_sent)
            return out
        if not self.config.enforce_velocity_limits:
            return out
        return limit_acceleration(out, self._limiter, t_cmd, q_dot_measured, t_sent)

    def stopped(self, t: float, t_sent: float | None = None) -> None:
        """Record a zero command sent outside :meth:`update` (a watchdog) for the time ``t``.

        ``t``: s, on the stamps' clock; ``t_sent``: s, when it was sent, on the clock of
        :meth:`update`'s send times (None: unknown). The next motion then ramps up from zero.
        """
        self._limiter.stopped(t, t_sent)

    def _sample_for(self, stamp: float | None) -> _DesiredSample:
        """The newest sample stamped at or before ``stamp``.

        Older ones are dropped but for the one before it, which its twist rate needs when its
        twist comes late.
        """
        samples = self._samples
        if stamp is None or samples[-1].stamp is None:
            return samples[-1]
        k = len(samples) - 1
        while k > 0 and float(samples[k].stamp) > stamp:  # type: ignore[arg-type]
            k -= 1
        if k > 1:
            del samples[:k - 1]
            k = 1
        return samples[k]

    def _law(self, t: float, q: ArrayLike, stamp: float | None) -> ControlOutput:
        """Eq 52 with the input handling of :meth:`update`, before the acceleration limit."""
        try:
            if (type(q) is np.ndarray and q.shape == (6,) and q.dtype == np.float64
                    and math.isfinite(sum(q.tolist()))):
                qa = q  # the common case, checked without numpy's per-call overhead
            else:
                qa = as_finite_array(q, 'joint positions', shape=(6,))
        except KinematicsError as err:
            return zero_output(CycleStatus.INPUT_INVALID, str(err))
        if not self._samples:
            return zero_output(CycleStatus.NO_DESIRED, 'no desired pose received yet')
        newest = self._samples[-1]
        if t - newest.t_received > self.desired_timeout:
            if self._hold is None:
                # The desired stream stopped (planner stalled or gone): hold the desired pose
                # carried along its twist to the timeout, so a stall shorter than the timeout
                # is bridged smoothly and a longer one never pulls the arm back.
                p_hold, R_hold, _ = _carried(newest, self.desired_timeout)
                self._hold = (p_hold, R_hold)
            return pose_control_law(qa, self._hold[0], self._hold[1], np.zeros(3), np.zeros(3),
                                    self.config, status_if_ok=CycleStatus.HOLDING)
        sample = self._sample_for(stamp)
        tau = 0.0
        if stamp is not None and sample.stamp is not None:
            tau = min(max(stamp - sample.stamp, -self.desired_timeout), self.desired_timeout)
        p_des, R_des, twist = _carried(sample, tau)
        return pose_control_law(qa, p_des, R_des, twist[:3], twist[3:], self.config)


def _carried(sample: _DesiredSample, tau: float
             ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """A desired sample carried tau seconds on: pose (m, rotation) and twist (m/s, rad/s).

    Second order: ``p + v tau + a tau^2 / 2``, ``rot(w tau + alpha tau^2 / 2) R`` and
    ``[v + a tau; w + alpha tau]``, with ``[a; alpha]`` the sample's estimated twist rate.
    """
    if tau == 0.0:
        return sample.p, sample.R, sample.twist
    moved = sample.twist * tau + (0.5 * tau * tau) * sample.accel
    return (sample.p + moved[:3], _rotate(moved[3:]) @ sample.R,
            sample.twist + sample.accel * tau)


def _rotate(rotation_vector: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rodrigues' rotation matrix of a rotation vector (rad), unchecked, for the hot path.

    ``R = cos(a) I + (1 - cos(a)) k k^T + sin(a) [k]x`` with angle a and unit axis k, written
    out in floats.
    """
    x, y, z = rotation_vector.tolist()
    angle = math.sqrt(x * x + y * y + z * z)
    if angle < 1e-15:
        return np.eye(3)
    x, y, z = x / angle, y / angle, z / angle
    c, s = math.cos(angle), math.sin(angle)
    C = 1.0 - c
    return np.array([[c + x * x * C, x * y * C - z * s, x * z * C + y * s],
                     [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
                     [z * x * C - y * s, z * y * C + x * s, c + z * z * C]])

"""PoseController: eq 52 run as a real controller runs it, one joint-state measurement at a time.

It holds the desired samples as they arrive (a buffer by stamp), carries the one in force to
each measurement's stamp (second-order hold), handles missing, stale and invalid input, runs
the law (:mod:`ur10_controller.law`) and the acceleration limit
(:mod:`ur10_controller.rate_limiter`). controller_node and the offline simulation
(:mod:`ur10_bringup.offline`) both step this one object. No ROS.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ur10_controller.controller_config import ControllerConfig
from ur10_controller.errors import InvalidGainError
from ur10_controller.law import ControlOutput, CycleStatus, pose_control_law, zero_output
from ur10_controller.rate_limiter import AccelerationLimiter, limit_acceleration
from ur10_kinematics import KinematicsError, validate_rotation
from ur10_kinematics.validation import as_finite_array

DESIRED_BUFFER = 8
"""Desired samples kept by :class:`PoseController`: a measurement takes the newest one stamped
at or before it, so samples that arrive a little ahead of the joint states are kept until
their time comes (a few are enough: they arrive at the planner's rate, in order)."""
_ZERO_TWIST = np.zeros(6)
_ZERO_TWIST.flags.writeable = False



@dataclass
class DesiredSample:
    """One desired sample as :class:`PoseController` keeps it.

    Attributes:
        t_received: s, when it came (the clock of :meth:`PoseController.update`'s ``t``).
        stamp: s, the time it is for (None: unstamped).
        p: (3,) m and R: (3, 3), the desired tool pose in the base frame.
        twist: (6,) ``[v; w]`` m/s, rad/s, base axes.
        twist_stamp: s, the stamp of the sample whose twist ``twist`` is: ``stamp`` once its
            own twist is in; before that the newest sample's twist stands in (the desired
            twist changes smoothly); None: a zero twist that belongs to no sample.
        accel: (6,) the twist's rate of change, m/s^2 and rad/s^2, estimated against
            ``accel_from``.
        accel_from: s, the stamp of the sample the rate is estimated against (None: no
            rate, ``accel`` is zero).
    """

    t_received: float
    stamp: float | None
    p: NDArray[np.float64]
    R: NDArray[np.float64]
    twist: NDArray[np.float64]
    twist_stamp: float | None
    accel: NDArray[np.float64] = field(default_factory=lambda: np.zeros(6))
    accel_from: float | None = None

    @property
    def own_twist(self) -> bool:
        """True when ``twist`` is this sample's own (not a stand-in for it)."""
        return self.twist_stamp == self.stamp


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
    * the command ramps at most at ``config.max_joint_acceleration`` (the rules:
      :class:`~ur10_controller.rate_limiter.AccelerationLimiter`; status
      ACCELERATION_LIMITED while it acts); the zero velocities above are sent at once,
      never ramped.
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
        self._samples: list[DesiredSample] = []  # by stamp, oldest first
        self._hold: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
        self._limiter = AccelerationLimiter(config.max_joint_acceleration, config.speed_limits)
        self._t_previous = -math.inf       # s, stamp of the previous command (stops included)
        self._t_sent_previous = -math.inf  # s, when it was sent (-inf: not known)
        self.used: DesiredSample | None = None
        """The desired sample the last cycle's law used (None: the law used none)."""
        self.used_carry = 0.0
        """s: how far that sample was carried to the measurement (holding: desired_timeout)."""
        self.used_twist = _ZERO_TWIST
        """(6,) the feed-forward twist ``[v; w]`` the last cycle's law took (m/s, rad/s)."""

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
        self._limiter.set_limits(config.max_joint_acceleration, config.speed_limits)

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
                    twist_des: ArrayLike | None = None, stamp: float | None = None,
                    twist_pending: bool = False) -> None:
        """Store a desired tool pose and twist received at time ``t`` (s).

        Args:
            t: s, reception time (on the clock passed to :meth:`update`).
            T_base_des: (4, 4) desired tool pose in the base frame.
            twist_des: (6,) desired ``[v; w]`` (m/s, rad/s, base axes); None = zero.
            stamp: s, the time the desired sample is for (its header stamp). With stamps,
                samples are kept (the newest DESIRED_BUFFER) and each measurement takes the
                newest one stamped at or before it (see :meth:`update`); a sample with the
                stamp of one already kept replaces it. None: this sample replaces them all.
            twist_pending: the pose came before its twist (``twist_des`` must be None): the
                newest sample's twist stands in until :meth:`attach_twist` brings its own,
                without a twist rate (see :class:`DesiredSample`).

        Raises:
            InvalidInputError: shape or NaN problems; NotOrthonormalError for a bad rotation.
                The previously stored desired state is kept.
        """
        T = as_finite_array(T_base_des, 'desired pose', shape=(4, 4))
        R = validate_rotation(T[:3, :3], 'desired orientation', tolerance=1e-6)
        tw = np.zeros(6) if twist_des is None else as_finite_array(
            twist_des, 'desired twist', shape=(6,))
        own = None if stamp is None else float(stamp)
        twist_stamp = own
        if twist_pending:
            if twist_des is not None:
                raise ValueError('twist_pending with a twist: the pose has its twist')
            newest = self._samples[-1] if self._samples else None
            tw = np.zeros(6) if newest is None else newest.twist
            twist_stamp = None if newest is None else newest.twist_stamp
        sample = DesiredSample(float(t), own, T[:3, 3].copy(), R.copy(), tw.copy(),
                               twist_stamp)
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
        self._samples[k].twist_stamp = self._samples[k].stamp
        self._estimate_accel(k)
        self._estimate_accel(k + 1)
        self._hold = None
        return True

    def _estimate_accel(self, k: int) -> None:
        """Set sample k's twist rate from sample k - 1.

        Zero without a predecessor at most desired_timeout older, or when either twist is a
        stand-in: a rate from a twist that is not the sample's own would be made up.
        """
        samples = self._samples
        if not 0 <= k < len(samples):
            return
        sample = samples[k]
        sample.accel, sample.accel_from = np.zeros(6), None
        if k == 0 or sample.stamp is None or samples[k - 1].stamp is None:
            return
        before = samples[k - 1]
        gap = sample.stamp - float(before.stamp)  # type: ignore[arg-type]
        if 0.0 < gap <= self.desired_timeout and sample.own_twist and before.own_twist:
            sample.accel = (sample.twist - before.twist) / gap
            sample.accel_from = before.stamp

    def update(self, t: float, q: ArrayLike, stamp: float | None = None,
               q_dot_measured: ArrayLike | None = None,
               t_sent: float | None = None) -> ControlOutput:
        """Return the command for the joint positions ``q`` (rad) measured at time ``t`` (s).

        Args:
            t: s, now (on the clock of :meth:`set_desired`'s ``t``).
            q: (6,) joint positions, rad.
            stamp: s, the measurement's own time stamp. When both it and the desired
                samples' stamps are known, the newest sample stamped at or before it is used
                (the oldest kept one if all are newer) and its pose is evaluated at the
                measurement time: ``p_des + v_des tau`` and ``rot(w_des tau) R_des`` with tau
                = stamp difference, clipped to [-desired_timeout, desired_timeout]. This
                removes the offset between the planner's and the sim's clocks (0.66 mm at
                0.33 m/s for one 2 ms period) and lets the desired stream run slower than
                the loop, without changing eq 52.
            q_dot_measured: (6,) measured joint velocities, rad/s (optional): where a ramp of
                the acceleration limit starts, it starts from them.
            t_sent: s, when this command is sent, on a clock of the caller's (a monotonic
                wall clock; None: ``t`` when a stamp is given, else not known).

        The acceleration limit's dt is the time since the previous command (or stop) on the
        stamps (``t`` without a stamp), and at most the time since it was sent: the arm
        takes each command when it arrives, so answers to late joint states that go out in a
        burst are ramped by the short time between them, not by what their stamps span.
        """
        t_cmd = t if stamp is None else stamp
        if t_sent is None and stamp is not None:
            t_sent = t
        out = self._law(t, q, stamp)
        if out.T_base_tool is None:  # a stop: sent at once
            self.stopped(t_cmd, t_sent)
            return out
        if not self.config.enforce_velocity_limits:
            return out
        return limit_acceleration(out, self._limiter, self._command_interval(t_cmd, t_sent),
                                  q_dot_measured)

    def stopped(self, t: float, t_sent: float | None = None) -> None:
        """Record a zero command that the caller sent itself (a watchdog's stop).

        ``t``: s, the time it was for, on the stamps' clock; ``t_sent``: s, when it was sent,
        on the clock of :meth:`update`'s send times (None: not known).
        """
        self._command_interval(t, t_sent)
        self._limiter.stopped()

    def _command_interval(self, t: float, t_sent: float | None) -> float:
        """Time (s) since the previous command, the limiter's dt (see :meth:`update`); records it.

        The send times cap it only when the interval on the stamps is finite: after a stop at
        an unknown time (-inf) the next command starts a ramp.
        """
        dt = t - self._t_previous
        if t_sent is not None and math.isfinite(self._t_sent_previous) and math.isfinite(dt):
            dt = min(dt, max(0.0, t_sent - self._t_sent_previous))
        self._t_previous = float(t)
        self._t_sent_previous = -math.inf if t_sent is None else float(t_sent)
        return dt

    def _sample_for(self, stamp: float | None) -> DesiredSample:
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
            self.used, self.used_carry, self.used_twist = None, 0.0, _ZERO_TWIST
            return zero_output(CycleStatus.INPUT_INVALID, str(err))
        if not self._samples:
            self.used, self.used_carry, self.used_twist = None, 0.0, _ZERO_TWIST
            return zero_output(CycleStatus.NO_DESIRED, 'no desired pose received yet')
        newest = self._samples[-1]
        if t - newest.t_received > self.desired_timeout:
            self.used, self.used_carry = newest, self.desired_timeout
            self.used_twist = _ZERO_TWIST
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
        self.used, self.used_carry, self.used_twist = sample, tau, twist
        return pose_control_law(qa, p_des, R_des, twist[:3], twist[3:], self.config)


def _carried(sample: DesiredSample, tau: float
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
    """Rodrigues' rotation matrix of a rotation vector (rad), in plain floats, unchecked.

    ``R = cos(a) I + (1 - cos(a)) k k^T + sin(a) [k]x`` with angle a and unit axis k: the
    hold's copy of :func:`ur10_kinematics.rotations.rotation_from_rotation_vector`, which
    costs some 20 times more in numpy on the cycles that carry a sample (most of them).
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

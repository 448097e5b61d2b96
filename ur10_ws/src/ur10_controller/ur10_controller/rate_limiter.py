"""The acceleration limit on the joint velocity command (no ROS).

A velocity-controlled arm (ur_robot_driver's forward_velocity_controller, sim_node) applies
each command at once, so a command that jumps makes the joints jump. :class:`AccelerationLimiter`
holds the previous command and bounds the change of the next one; its docstring is the one
statement of the rules. :class:`~ur10_controller.pose_controller.PoseController` runs it on
every cycle and measures the dt it passes (:meth:`PoseController.update`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ur10_controller.controller_config import acceleration_limits
from ur10_controller.law import ControlOutput, CycleStatus

RAMP_MAX_DT = 0.01
"""s: the longest dt one step of the ramp counts (see :class:`AccelerationLimiter`)."""

RAMP_RESTART_GAP = 0.1
"""s: a dt this long or longer starts a new ramp (see :class:`AccelerationLimiter`)."""

RAMP_TOLERANCE = 1e-12
"""rad/s: a change of the command this small is no change (rounding)."""


class AccelerationLimiter:
    """Bounds the change of a joint velocity command from one command to the next.

    The rules, with ``a`` the bound per joint (rad/s^2) and ``dt`` (s) the time since the
    previous command as the caller measures it (zero stops included):

    * A command changes joint j by at most ``a_j min(dt, RAMP_MAX_DT)``: when a joint would
      change more, the whole change is scaled down uniformly, so its direction is kept (and a
      result between two commands within the speed limits stays within them). A later
      command allows no bigger step, because the arm ran the previous one meanwhile.
    * A ramp starts at the first command, after :meth:`reset`, and when dt is not in
      [0, RAMP_RESTART_GAP): after that long without a command the arm's command timeout has
      stopped it (UR's and sim_node's: 0.1 s), and a negative dt is a clock that went back.
      It starts from what the arm does: the measured joint velocity (clipped to the speed
      limits; zero when none is given), without any change at that instant.
    * :meth:`stopped` records a zero command that was sent as it is (a stop is the safe
      action and is never ramped): the next command ramps up from zero.
    * A joint whose bound is inf changes freely.

    It is made for command rates from 1 / RAMP_MAX_DT = 100 Hz up (UR: 125 or 500 Hz): below,
    the ramp is slower than ``a``, and below 1 / RAMP_RESTART_GAP = 10 Hz every command
    starts a ramp, so the command stays at the measured velocity.

    Example: at a = 10 rad/s^2 and commands every 2 ms, a command that asks 0.1 rad/s more
    than the previous one gets 0.02 rad/s more, and reaches it after 5 commands.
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

    def set_limits(self, max_acceleration: ArrayLike,
                   velocity_limits: ArrayLike | None = None) -> None:
        """Change the bounds (as in the constructor) and keep the previous command.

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
        """Forget the previous command: the next one starts a ramp."""
        self._previous = None

    def stopped(self) -> None:
        """Record that a zero command (a stop, not limited) was sent."""
        self._previous = np.zeros(6)

    def limit(self, q_dot: NDArray[np.float64], dt: float,
              q_dot_measured: ArrayLike | None = None) -> tuple[NDArray[np.float64], bool]:
        """Limit the command ``q_dot`` that follows the previous one after ``dt``.

        Args:
            q_dot: (6,) wanted joint velocities, rad/s (finite: see
                :func:`limit_acceleration`, which stops on a non-finite one).
            dt: s since the previous command (or stop), as the caller measures it.
            q_dot_measured: (6,) measured joint velocities, rad/s, used where a ramp starts;
                ignored unless 6 finite values.

        Returns:
            ``(q_dot_limited, changed)``: the command to send, rad/s, (6,), and whether the
            limit changed it.
        """
        if self._previous is None or not 0.0 <= dt < RAMP_RESTART_GAP:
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
            dt = min(dt, RAMP_MAX_DT)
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
        return out, changed


def limit_acceleration(out: ControlOutput, limiter: AccelerationLimiter, dt: float,
                       q_dot_measured: ArrayLike | None = None) -> ControlOutput:
    """Pass the command of one cycle through an acceleration limiter.

    Args:
        out: the cycle's output (its q_dot in rad/s).
        limiter: the limiter, holding the previous command.
        dt: s since the previous command (see :meth:`AccelerationLimiter.limit`).
        q_dot_measured: (6,) measured joint velocities, rad/s (where a ramp starts).

    Returns:
        ``out`` with the limited q_dot. The status becomes ACCELERATION_LIMITED when the
        limit changed the command and the cycle was otherwise OK (DAMPED, SATURATED and
        HOLDING say more and are kept; the flag ``acceleration_limited`` is set in every
        case). A non-finite command (the raw law at an exact singularity) becomes a stop:
        zero velocity, status INPUT_INVALID.
    """
    if not math.isfinite(sum(out.q_dot.tolist())) and not np.all(np.isfinite(out.q_dot)):
        limiter.stopped()
        return dataclasses.replace(out, q_dot=np.zeros(6), status=CycleStatus.INPUT_INVALID,
                                   message='the law gave a non-finite command: stopped')
    q_dot, changed = limiter.limit(out.q_dot, dt, q_dot_measured)
    if not changed:
        return out
    status = CycleStatus.ACCELERATION_LIMITED if out.status is CycleStatus.OK else out.status
    return dataclasses.replace(out, q_dot=q_dot, status=status, acceleration_limited=True)

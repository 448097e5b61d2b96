"""Stopping on the path: the time warp that brings a running plan to rest where it is.

A cancelled (or replaced) motion does not leave its path: the plan's own time tau is slowed
from the wall rate 1 to 0 by a quintic step, so the tool keeps the planned pose of every tau
and its twist is the planned twist times the rate r. With u = (t - t_c) / T in [0, 1] and
h(u) = 10 u^3 - 15 u^4 + 6 u^5 the rate is r = 1 - h(u) and

    tau(t) = tau_c + T (u - H(u)),  H(u) = 5/2 u^4 - 3 u^5 + u^6,

so the stop ends at tau_c + T / 2 with r, dr/dt and d^2r/dt^2 continuous (no step in the
desired twist, nor in its derivative). The tool's acceleration along the path is
r^2 a_plan + (dr/dt) v_plan, |dr/dt| <= 15 / (8 T): :func:`stop_duration` chooses T from
the planner's linear and angular acceleration limits.
"""

from __future__ import annotations

from dataclasses import dataclass

PEAK_RATE_SLOPE = 15.0 / 8.0
"""max |d/du (1 - h(u))| of the quintic step, the peak of |dr/dt| * T."""


def stop_duration(linear_speed: float, angular_speed: float, max_linear_acceleration: float,
                  max_angular_acceleration: float, shortest: float,
                  linear_acceleration: float = 0.0, angular_acceleration: float = 0.0) -> float:
    """Return T (s): the shortest stop whose deceleration stays within the limits.

    The stop's own term |dr/dt| v peaks at 15 / (8 T) v; it is given what the plan's present
    acceleration leaves of each limit (at least half of it). A stop begun while the tool
    cruises stays within the limits; one begun while the plan itself accelerates or brakes
    hard adds to that, up to about 1.4 times a limit in the worst case.

    Args:
        linear_speed: m/s, the tool's planned speed when the stop begins.
        angular_speed: rad/s, its planned angular speed then.
        max_linear_acceleration: m/s^2 (> 0).
        max_angular_acceleration: rad/s^2 (> 0).
        shortest: s, the least T (a few planner periods, so the stop is sampled).
        linear_acceleration: m/s^2, |the plan's acceleration| when the stop begins.
        angular_acceleration: rad/s^2, the same for the angular acceleration.
    """
    lin = max(max_linear_acceleration - abs(linear_acceleration), 0.5 * max_linear_acceleration)
    ang = max(max_angular_acceleration - abs(angular_acceleration),
              0.5 * max_angular_acceleration)
    return max(shortest, PEAK_RATE_SLOPE * abs(linear_speed) / lin,
               PEAK_RATE_SLOPE * abs(angular_speed) / ang)


@dataclass(frozen=True)
class PathStop:
    """A stop on the path begun at wall plan time ``t_begin`` (s) at plan time ``tau_begin``.

    Attributes:
        t_begin: s on the plan's wall axis (since the plan start) when the stop began.
        tau_begin: s on the plan's own axis then.
        duration: s, T: the stop is over at ``t_begin + duration``.
    """

    t_begin: float
    tau_begin: float
    duration: float

    @property
    def t_end(self) -> float:
        """S on the wall axis when the tool is at rest."""
        return self.t_begin + self.duration

    @property
    def tau_end(self) -> float:
        """S on the plan's axis where the tool comes to rest."""
        return self.tau_begin + 0.5 * self.duration

    def warp(self, t: float) -> tuple[float, float]:
        """Return (tau, r) at wall plan time t (s): the plan time to sample and the rate.

        Before the stop tau = t - t_begin + tau_begin and r = 1; after it, tau_end and 0.
        """
        if t <= self.t_begin:
            return self.tau_begin + (t - self.t_begin), 1.0
        if t >= self.t_end:
            return self.tau_end, 0.0
        u = (t - self.t_begin) / self.duration
        u3 = u * u * u
        h = u3 * (10.0 - 15.0 * u + 6.0 * u * u)
        integral = u3 * u * (2.5 - 3.0 * u + u * u)
        return self.tau_begin + self.duration * (u - integral), max(1.0 - h, 0.0)

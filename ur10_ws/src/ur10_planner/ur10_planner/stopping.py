"""The plan's rate: stopping on the path and speed scaling, as a warp of the plan's time.

A cancelled (or replaced) motion does not leave its path, and a scaled one neither: the
plan's own time tau runs at a rate r of the wall time, so the tool keeps the planned pose of
every tau and its twist is the planned twist times r. A change of r from r0 to r1 is a
quintic step: with u = (t - t_c) / T in [0, 1] and h(u) = 10 u^3 - 15 u^4 + 6 u^5,
r = r0 + (r1 - r0) h(u) and

    tau(t) = tau_c + T (r0 u + (r1 - r0) H(u)),  H(u) = 5/2 u^4 - 3 u^5 + u^6,

so the change ends at tau_c + T (r0 + r1) / 2 with r, dr/dt and d^2r/dt^2 continuous (no
step in the desired twist, nor in its derivative, when it starts from a steady rate). A stop
is the step from the rate in force to 0. The tool's acceleration along the path is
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


def ramp_duration(rate_change: float, linear_speed: float, angular_speed: float,
                  max_linear_acceleration: float, max_angular_acceleration: float,
                  shortest: float) -> float:
    """Return T (s) of a change of the plan's rate by ``rate_change``.

    Its term |dr/dt| v peaks at 15 / (8 T) |rate_change| v: T keeps it within the limits at
    the plan's present speeds (``linear_speed`` m/s, ``angular_speed`` rad/s, unscaled).
    """
    k = PEAK_RATE_SLOPE * abs(rate_change)
    return max(shortest, k * abs(linear_speed) / max_linear_acceleration,
               k * abs(angular_speed) / max_angular_acceleration)


@dataclass(frozen=True)
class RateRamp:
    """The plan's rate going from ``rate_from`` to ``rate_to`` by a quintic step.

    Begun at wall plan time ``t_begin`` (s since the plan start) at plan time ``tau_begin``;
    a stop is the ramp to 0 from the rate in force (see the module docstring), a speed
    scaling change a ramp to the new factor. After the ramp the rate stays ``rate_to``.

    Attributes:
        t_begin: s on the plan's wall axis when the ramp began.
        tau_begin: s on the plan's own axis then.
        rate_from, rate_to: the rate before and after (0..1).
        duration: s; 0 for a constant rate (``rate_from == rate_to``).
    """

    t_begin: float
    tau_begin: float
    rate_from: float
    rate_to: float
    duration: float

    @property
    def t_end(self) -> float:
        """S on the wall axis when the rate is ``rate_to``."""
        return self.t_begin + self.duration

    @property
    def tau_end(self) -> float:
        """S on the plan's axis at the ramp's end."""
        return self.tau_begin + self.duration * 0.5 * (self.rate_from + self.rate_to)

    def warp(self, t: float) -> tuple[float, float]:
        """Return (tau, r) at wall plan time t (s): the plan time to sample and the rate.

        Before the ramp tau runs at ``rate_from``; after it at ``rate_to`` from tau_end.
        """
        if t <= self.t_begin:
            return self.tau_begin + self.rate_from * (t - self.t_begin), self.rate_from
        if t >= self.t_end:
            return self.tau_end + self.rate_to * (t - self.t_end), self.rate_to
        u = (t - self.t_begin) / self.duration
        u3 = u * u * u
        h = u3 * (10.0 - 15.0 * u + 6.0 * u * u)
        integral = u3 * u * (2.5 - 3.0 * u + u * u)
        step = self.rate_to - self.rate_from
        tau = self.tau_begin + self.duration * (self.rate_from * u + step * integral)
        return tau, min(max(self.rate_from + step * h, 0.0), 1.0)

"""Time laws along a path: the jerk-bounded speed profile of a blended section, and the quintic.

A section of a motion program (primitives blended into each other, from rest to rest) is a
chain of pieces, each with a length and the largest path speed, acceleration and jerk its
limits allow there (:class:`PieceLimits`). :class:`SpeedProfile` gives the path coordinate
``s(t)``: each piece runs at a constant cruise speed, and the speed changes between cruise
speeds (and from and to rest) by quintic ramps ``v0 + (v1 - v0) h(tau / T)``,
``h = 10 u^3 - 15 u^4 + 6 u^5``, so acceleration and jerk are continuous and bounded:

    T = max(1.875 |dv| / A, sqrt(5.7735 |dv| / J)),   distance = T (v0 + v1) / 2,

(1.875 and 5.7735 are the peaks of h' and |h''|). A ramp lies wholly inside the piece with the
higher cruise speed, which is how the speed stays within every piece's limit: the tool slows
down before a slower piece and speeds up only after it. The cruise speeds start at the
limits and are lowered, piece by piece, until every piece holds the ramps it must (a short
piece between slow ones cannot reach its own limit). The result is not time-optimal, but it
is continuous to the second derivative and never above a limit; a blend needs no stop.

:class:`QuinticLaw` is the report's rest-to-rest law ``s = L r(t / tf)`` (eq 31) for a section
timed by a duration.
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Sequence
from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ur10_planner.time_law import (
    quintic,
    QUINTIC_PEAK_ACCELERATION,
    QUINTIC_PEAK_SPEED,
    quintic_scalar,
)


@dataclass(frozen=True)
class PieceLimits:
    """A piece of path and the largest path speed, acceleration and jerk allowed on it.

    All four are > 0: ``length`` in path units (m, or rad for a rotation), ``speed``,
    ``acceleration`` and ``jerk`` in those units per s, s^2 and s^3.
    """

    length: float
    speed: float
    acceleration: float
    jerk: float


Array = NDArray[np.float64]


def ramp(v0: float, v1: float, acceleration: float, jerk: float) -> tuple[float, float]:
    """Return ``(duration, distance)`` of the quintic speed ramp from v0 to v1 within A and J.

    Example: ``ramp(0.0, 0.25, 0.5, 5.0)`` is ``(0.9375, 0.1171875)`` (the acceleration
    bounds it).
    """
    dv = abs(v1 - v0)
    if dv == 0.0:
        return 0.0, 0.0
    T = max(QUINTIC_PEAK_SPEED * dv / acceleration,
            math.sqrt(QUINTIC_PEAK_ACCELERATION * dv / jerk))
    return T, 0.5 * T * (v0 + v1)


class SpeedProfile:
    """The speed profile of a chain of pieces, from rest to rest (see the module docstring).

    Args:
        pieces: the pieces in path order (at least one, every length and limit > 0).

    Attributes:
        cruise: (n,) the cruise speed of each piece (units/s, <= its speed limit).
        duration: s from start to rest at the end.
        length: the total path length.
        boundaries: (n + 1,) path coordinate where each piece starts (and the end).
    """

    def __init__(self, pieces: Sequence[PieceLimits]) -> None:
        if not pieces:
            raise ValueError('a speed profile needs at least one piece')
        for k, p in enumerate(pieces):
            if not (p.length > 0.0 and p.speed > 0.0 and p.acceleration > 0.0 and p.jerk > 0.0
                    and all(map(math.isfinite, (p.length, p.speed, p.acceleration, p.jerk)))):
                raise ValueError(f'piece {k}: length and limits must be finite and > 0, got {p}')
        self.pieces = tuple(pieces)
        self.cruise = self._cruise_speeds()
        self.boundaries = np.concatenate([[0.0], np.cumsum([p.length for p in pieces])])
        self.length = float(self.boundaries[-1])
        self._phases = self._timeline()
        self._ph = np.array(self._phases)
        self._ph_t0 = self._ph[:, 0].copy()
        self._t0_list = self._ph_t0.tolist()
        self.duration = self._phases[-1][0] + self._phases[-1][4]

    def _neighbours(self, k: int, c: list[float]) -> tuple[float, float]:
        n = len(self.pieces)
        return (c[k - 1] if k > 0 else 0.0), (c[k + 1] if k + 1 < n else 0.0)

    def _hosted(self, k: int, speed: float, c: list[float]) -> float:
        """Path length of the ramps piece k holds at cruise ``speed`` (neighbours from c)."""
        p = self.pieces[k]
        return sum(ramp(u, speed, p.acceleration, p.jerk)[1]
                   for u in self._neighbours(k, c) if u < speed)

    def _cruise_speeds(self) -> Array:
        """Lower the cruise speeds from the limits until each piece holds its ramps."""
        c = [p.speed for p in self.pieces]
        for _ in range(100 * len(c) + 100):
            changed = False
            for k, p in enumerate(self.pieces):
                if self._hosted(k, c[k], c) <= p.length * (1.0 + 1e-12):
                    continue
                lo, hi = 0.0, c[k]
                for _ in range(80):  # the hosted length grows with the speed: bisect
                    mid = 0.5 * (lo + hi)
                    if self._hosted(k, mid, c) <= p.length:
                        lo = mid
                    else:
                        hi = mid
                c[k] = lo
                changed = True
            if not changed:
                break
        return np.array(c)

    def _timeline(self) -> list[tuple[float, float, float, float, float]]:
        """The phases ``(t0, s0, v0, dv, T)``: ramps (dv != 0) and cruises (dv = 0)."""
        c = self.cruise.tolist()
        phases: list[tuple[float, float, float, float, float]] = []
        t, s = 0.0, 0.0

        def add(v0: float, dv: float, T: float, length: float) -> None:
            nonlocal t, s
            if T > 0.0:
                phases.append((t, s, v0, dv, T))
                t += T
                s += length

        for k, p in enumerate(self.pieces):
            left, right = self._neighbours(k, c)
            start = float(self.boundaries[k])
            s = start
            T_in, d_in = ramp(left, c[k], p.acceleration, p.jerk) if left < c[k] else (0.0, 0.0)
            T_out, d_out = (ramp(c[k], right, p.acceleration, p.jerk) if right < c[k]
                            else (0.0, 0.0))
            add(left, c[k] - left, T_in, d_in)
            cruise = max(p.length - d_in - d_out, 0.0)
            add(c[k], 0.0, cruise / c[k], cruise)
            add(c[k], right - c[k], T_out, d_out)
        if not phases:
            phases.append((0.0, 0.0, 0.0, 0.0, 0.0))
        return phases

    def _at(self, k: NDArray[np.intp], tau: Array) -> tuple[Array, Array, Array]:
        """``(s, s_dot, s_ddot)`` at time tau (s) into phase k (arrays of one shape)."""
        ph = self._ph
        s0, v0, dv, T = ph[k, 1], ph[k, 2], ph[k, 3], ph[k, 4]
        tau = np.minimum(np.maximum(tau, 0.0), T)
        ramping = T > 0.0
        T_safe = np.where(ramping, T, 1.0)
        u = np.where(ramping, tau / T_safe, 0.0)
        is_ramp = dv != 0.0
        u2 = u * u
        h = u2 * u * (10.0 + u * (-15.0 + 6.0 * u))
        H = u2 * u2 * (2.5 + u * (-3.0 + u))  # integral of h over [0, u]
        dh = 30.0 * u2 * (1.0 - u) ** 2
        s = s0 + v0 * tau + np.where(is_ramp, dv * T * H, 0.0)
        sd = v0 + np.where(is_ramp, dv * h, 0.0)
        sdd = np.where(is_ramp, dv * dh / T_safe, 0.0)
        return s, sd, sdd

    def scalar(self, t: float) -> tuple[float, float, float]:
        """:meth:`evaluate` at one time t (s), in plain floats."""
        if t >= self.duration:
            return self.length, 0.0, 0.0
        t = max(t, 0.0)
        k = max(bisect_right(self._t0_list, t) - 1, 0)
        t0, s0, v0, dv, T = self._phases[k]
        tau = min(max(t - t0, 0.0), T)
        if T <= 0.0 or dv == 0.0:
            return s0 + v0 * tau, v0, 0.0
        u = tau / T
        u2 = u * u
        h = u2 * u * (10.0 + u * (-15.0 + 6.0 * u))
        H = u2 * u2 * (2.5 + u * (-3.0 + u))
        dh = 30.0 * u2 * (1.0 - u) ** 2
        return s0 + v0 * tau + dv * T * H, v0 + dv * h, dv * dh / T

    def evaluate(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """Return ``(s, s_dot, s_ddot)`` at times t (s; clamped to [0, duration])."""
        tt = np.atleast_1d(np.asarray(t, dtype=np.float64))
        tt = np.minimum(np.maximum(tt, 0.0), self.duration)
        k = np.minimum(np.searchsorted(self._ph_t0, tt, side='right') - 1, len(self._ph) - 1)
        k = np.maximum(k, 0)
        s, sd, sdd = self._at(k, tt - self._ph[k, 0])
        # At the end: exactly the length, at rest.
        end = tt >= self.duration
        if end.any():
            s = np.where(end, self.length, s)
            sd = np.where(end, 0.0, sd)
            sdd = np.where(end, 0.0, sdd)
        return s, sd, sdd

    def time_at(self, s: ArrayLike) -> Array:
        """Return the time (s) at which the path coordinate reaches s (the first such time).

        Bisection within the phase that holds s (s is non-decreasing in time), all s at once.
        """
        ss = np.atleast_1d(np.asarray(s, dtype=np.float64))
        k = np.maximum(np.searchsorted(self._ph[:, 1], ss, side='right') - 1, 0)
        lo, hi = np.zeros(ss.shape), self._ph[k, 4].copy()
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            below = self._at(k, mid)[0] < ss
            lo = np.where(below, mid, lo)
            hi = np.where(below, hi, mid)
        out: Array = self._ph[k, 0] + hi
        return out


class QuinticLaw:
    """The report's rest-to-rest law along a path: ``s = length r(t / duration)`` (eq 31).

    Args:
        length: path length (m, or rad for a rotation), >= 0.
        duration: s, > 0.
    """

    def __init__(self, length: float, duration: float) -> None:
        self.length = float(length)
        self.duration = float(duration)

    def evaluate(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """Return ``(s, s_dot, s_ddot)`` at times t (s; clamped to [0, duration])."""
        r, rd, rdd = quintic(np.atleast_1d(np.asarray(t, dtype=np.float64)), self.duration)
        return self.length * r, self.length * rd, self.length * rdd

    def scalar(self, t: float) -> tuple[float, float, float]:
        """:meth:`evaluate` at one time t (s), in plain floats."""
        r, rd, rdd = quintic_scalar(t, self.duration)
        return self.length * r, self.length * rd, self.length * rdd


class ScaledLaw:
    """A time law slowed uniformly by ``factor`` >= 1: ``s(t / factor)``."""

    def __init__(self, law: SpeedProfile | QuinticLaw, factor: float) -> None:
        self.law = law
        self.factor = float(factor)
        self.length = law.length
        self.duration = law.duration * self.factor

    def evaluate(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """Return ``(s, s_dot, s_ddot)`` at times t (s)."""
        f = self.factor
        s, sd, sdd = self.law.evaluate(np.asarray(t, dtype=np.float64) / f)
        return s, sd / f, sdd / (f * f)

    def scalar(self, t: float) -> tuple[float, float, float]:
        """:meth:`evaluate` at one time t (s), in plain floats."""
        f = self.factor
        s, sd, sdd = self.law.scalar(t / f)
        return s, sd / f, sdd / (f * f)

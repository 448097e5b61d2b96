"""The quintic time law of the report (requirements section 4, eq 31) and its timing bounds.

``r(t) = 10 s^3 - 15 s^4 + 6 s^5`` with ``s = t / tf``: r goes from 0 to 1 with zero velocity
and zero acceleration at both ends. The Cartesian segment scales its straight-line distance and
its rotation angle by r, so the bounds below give the shortest duration meeting speed and
acceleration limits.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

QUINTIC_PEAK_SPEED = 1.875
"""max over s of dr/ds (at s = 1/2): peak speed of a move of length D is ``1.875 D / tf``."""

QUINTIC_PEAK_ACCELERATION = 10.0 / math.sqrt(3.0)
"""max over s of |d2r/ds2| (at s = 1/2 -+ sqrt(3)/6) = 5.7735: peak acceleration
``5.7735 D / tf^2``."""


def quintic_scalar(t: float, tf: float) -> tuple[float, float, float]:
    """Return ``(r, r_dot, r_ddot)`` (1, 1/s, 1/s^2) at one time t (s), clamped to [0, tf].

    The fast path used by the node timer (plain floats, no numpy). For ``tf == 0`` the move is
    instantaneous: r = 1 and both derivatives are 0.
    """
    if tf <= 0.0:
        return 1.0, 0.0, 0.0
    s = min(max(t / tf, 0.0), 1.0)
    s2 = s * s
    r = s2 * s * (10.0 + s * (-15.0 + 6.0 * s))
    r_dot = s2 * (30.0 + s * (-60.0 + 30.0 * s)) / tf
    r_ddot = s * (60.0 + s * (-180.0 + 120.0 * s)) / (tf * tf)
    return r, r_dot, r_ddot


def quintic(t: ArrayLike, tf: float) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                              NDArray[np.float64]]:
    """Return ``(r, r_dot, r_ddot)`` of the quintic time law at times t (s), clamped to [0, tf].

    Args:
        t: a time or an array of times in s; values outside [0, tf] are clamped.
        tf: the duration in s (>= 0; 0 means an instantaneous move: r = 1, derivatives 0).

    Returns:
        Three float64 arrays of t's shape: r (unitless, 0 to 1), r_dot (1/s), r_ddot (1/s^2).

    Example: ``quintic(5.0, 10.0)`` is ``(0.5, 0.1875, 0.0)``.
    """
    tt = np.asarray(t, dtype=np.float64)
    if tf <= 0.0:
        return np.ones_like(tt), np.zeros_like(tt), np.zeros_like(tt)
    s = np.clip(tt / tf, 0.0, 1.0)
    s2 = s * s
    r = s2 * s * (10.0 + s * (-15.0 + 6.0 * s))
    r_dot = s2 * (30.0 + s * (-60.0 + 30.0 * s)) / tf
    r_ddot = s * (60.0 + s * (-180.0 + 120.0 * s)) / (tf * tf)
    return r, r_dot, r_ddot


def minimum_duration(distance: float, angle: float, max_linear_speed: float | None = None,
                     max_angular_speed: float | None = None,
                     max_linear_acceleration: float | None = None,
                     max_angular_acceleration: float | None = None,
                     min_duration: float = 0.0) -> float:
    """Return the shortest quintic duration (s) respecting the given limits.

    Args:
        distance: straight-line length D of the move (m, >= 0).
        angle: rotation angle theta of the move (rad, >= 0).
        max_linear_speed: m/s, or None for no limit.
        max_angular_speed: rad/s, or None.
        max_linear_acceleration: m/s^2, or None.
        max_angular_acceleration: rad/s^2, or None.
        min_duration: s, a floor on the result.

    Returns:
        ``max(1.875 D / v, 1.875 theta / w, sqrt(5.7735 D / a), sqrt(5.7735 theta / alpha),
        min_duration)`` over the limits given (a missing limit leaves that quantity free).

    Raises:
        ValueError: a negative or NaN input, a limit <= 0, or a move (D > 0 or theta > 0)
            whose duration no given limit bounds (it would be 0).
            The caller (the segment) turns it into :class:`InvalidTimingError`.
    """
    for name, value in (('distance', distance), ('angle', angle),
                        ('min_duration', min_duration)):
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f'{name} must be finite and >= 0, got {value!r}')
    tf = float(min_duration)
    for what, amount, speed, accel in (
            ('linear', distance, max_linear_speed, max_linear_acceleration),
            ('angular', angle, max_angular_speed, max_angular_acceleration)):
        for kind, limit in (('speed', speed), ('acceleration', accel)):
            if limit is not None and not (limit > 0.0):  # also catches NaN
                raise ValueError(f'max_{what}_{kind} must be > 0 or None, got {limit!r}')
        if speed is not None:
            tf = max(tf, QUINTIC_PEAK_SPEED * amount / speed)
        if accel is not None:
            tf = max(tf, math.sqrt(QUINTIC_PEAK_ACCELERATION * amount / accel))
    if tf == 0.0 and (distance > 0.0 or angle > 0.0):
        raise ValueError(
            f'the move ({distance:.6g} m, {angle:.6g} rad) is limited by no speed, acceleration '
            'or min_duration: its duration would be 0 (neither linear nor angular limits apply)')
    return tf

"""Multi-waypoint Cartesian plan: quintic segments that stop at each waypoint, sampled as one.

Segment k goes from waypoint k-1 (the start pose for k = 0) to waypoint k and starts when
segment k-1 ends, so the plan is continuous in pose and at rest (zero twist and acceleration)
at every waypoint. Used by the planner (action goals in mode queue become new waypoints) and
by the controller's offline simulation.
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ur10_planner.errors import InvalidTimingError
from ur10_planner.segment import CartesianSegment, PlanSample, SAMPLE_WIDTH


class CartesianPlan:
    """A chain of :class:`CartesianSegment` through waypoints, with one time axis.

    Args:
        T_start: (4, 4) start pose of the tool in the base frame (m).
        waypoints: the (4, 4) poses to visit in order (at least one).
        durations: one duration (s) per segment; or None to time each segment with the
            limits given as keyword arguments.
        **limits: ``max_linear_speed``, ``max_angular_speed``, ``max_linear_acceleration``,
            ``max_angular_acceleration``, ``min_duration`` of
            :meth:`CartesianSegment.with_limits` (only with ``durations=None``).

    Raises:
        InvalidTimingError: no waypoint, wrong number of durations, both or neither of
            durations and limits, or a bad duration / limit.
        InvalidPoseError, RotationNotOrthonormalError: a malformed pose.

    Example::

        plan = CartesianPlan(T0, [T1, T2], max_linear_speed=0.2, max_angular_speed=0.5)
        s = plan.sample(np.linspace(0.0, plan.duration, 500))
    """

    def __init__(self, T_start: ArrayLike, waypoints: Sequence[ArrayLike],
                 durations: Sequence[float] | None = None,
                 **limits: float | None) -> None:
        if len(waypoints) == 0:
            raise InvalidTimingError('a plan needs at least one waypoint')
        allowed = {'max_linear_speed', 'max_angular_speed', 'max_linear_acceleration',
                   'max_angular_acceleration', 'min_duration'}
        unknown = set(limits) - allowed
        if unknown:
            raise TypeError(f'unknown keyword argument(s) {sorted(unknown)}')
        segments: list[CartesianSegment] = []
        previous: ArrayLike = T_start
        if durations is not None:
            if limits:
                raise InvalidTimingError('give either durations or limits, not both')
            if len(durations) != len(waypoints):
                raise InvalidTimingError(
                    f'{len(durations)} durations for {len(waypoints)} waypoints')
            for T_goal, duration in zip(waypoints, durations):
                segments.append(CartesianSegment(previous, T_goal, duration))
                previous = segments[-1].T_goal
        else:
            if not limits:
                raise InvalidTimingError('give durations or at least one limit')
            min_duration = limits.pop('min_duration', None) or 0.0
            for T_goal in waypoints:
                segments.append(CartesianSegment.with_limits(
                    previous, T_goal, min_duration=min_duration, **limits))
                previous = segments[-1].T_goal
        self.segments: tuple[CartesianSegment, ...] = tuple(segments)
        """The segments, in order."""
        ends = np.cumsum([s.duration for s in segments])
        self.start_times: NDArray[np.float64] = np.concatenate([[0.0], ends[:-1]])
        """Start time of each segment on the plan's time axis (s)."""
        self._ends_inner = ends[:-1].copy()
        self._starts_list = self.start_times.tolist()
        self.duration = float(ends[-1])
        """Total duration (s)."""

    @property
    def T_start(self) -> NDArray[np.float64]:
        """(4, 4) start pose (orthonormalized)."""
        return self.segments[0].T_start

    @property
    def T_goal(self) -> NDArray[np.float64]:
        """(4, 4) final pose (orthonormalized)."""
        return self.segments[-1].T_goal

    def sample(self, t: float | ArrayLike) -> PlanSample:
        """Return the desired pose, twist and acceleration at plan time(s) t.

        Args:
            t: time in s since the plan start, float or (N,) array; clamped to
                [0, duration].

        Returns:
            A :class:`PlanSample` (see :meth:`CartesianSegment.sample`).
        """
        if isinstance(t, (float, int)):
            tc = min(max(float(t), 0.0), self.duration)
            k = max(bisect_right(self._starts_list, tc) - 1, 0)
            # A time exactly at a boundary belongs to the later segment (both give the same
            # pose at rest); zero-length segments are skipped that way too.
            while k + 1 < len(self.segments) and self._starts_list[k + 1] <= tc:
                k += 1
            s = self.segments[k].sample(tc - self._starts_list[k])
            return PlanSample(tc, s.data)
        tt = np.asarray(t, dtype=np.float64)
        if tt.ndim == 0:
            return self.sample(float(tt))
        tv = np.clip(tt, 0.0, self.duration)
        if len(self.segments) == 1:
            return PlanSample(tv, self.segments[0].sample(tv).data)
        flat = np.ravel(tv)
        index = np.searchsorted(self._ends_inner, flat, side='right')
        order: NDArray[np.intp] | None = None
        if np.any(index[1:] < index[:-1]):
            # Unsorted times: sample them sorted (contiguous blocks per segment), then unsort.
            order = np.argsort(flat, kind='stable')
            flat, index = flat[order], index[order]
        bounds = np.searchsorted(index, np.arange(len(self.segments) + 1), side='left')
        rows = np.empty((flat.size, SAMPLE_WIDTH))
        for k, seg in enumerate(self.segments):
            a, b = int(bounds[k]), int(bounds[k + 1])
            if b > a:
                rows[a:b] = seg.sample(flat[a:b] - self.start_times[k]).data
        if order is not None:
            unsorted = np.empty_like(rows)
            unsorted[order] = rows
            rows = unsorted
        data = rows.reshape(tt.shape + (SAMPLE_WIDTH,))
        return PlanSample(tv, data)

    def __repr__(self) -> str:
        return f'CartesianPlan({len(self.segments)} segments, duration={self.duration:.6g} s)'

"""Lockstep: the planner's tick source, a grid of desired-sample stamps driven by joint states.

In lockstep the planner has no clock of its own: the samples lie on a grid of 1 / rate_hz from
the first joint state's stamp, and each joint state makes due the grid points up to two
periods (of the grid or of the joint states, whichever is longer) after its stamp, so that
the controller has the sample in force and the one after it before it answers. On the sim's
clock, joint states far behind it are a backlog (a planner that joined, or stalled, while the
loop ran on without it): they are skipped, and the grid jumps over such a gap, so that the
planner goes on from the loop's present, never from its past. All times are int ns.
"""

from __future__ import annotations

LOCKSTEP_BACKLOG_NS = 500_000_000
"""Lockstep: 0.5 s of sim time; a joint state this far behind the sim's clock is a backlog.

In a lockstep loop with the planner in it, the controller waits for the planner's samples,
so its joint states lag the clock by a few periods at most (tens of ms)."""


class LockstepGrid:
    """The grid of sample stamps (ns) of a lockstep planner.

    Args:
        period_ns: the grid's period, 1 / rate_hz.
        skip_backlogs: the node runs on the sim's /clock (use_sim_time), so lags behind it
            are measurable and a backlog is skipped.
    """

    def __init__(self, period_ns: int, skip_backlogs: bool) -> None:
        """No grid until :meth:`start`."""
        self.period_ns = period_ns
        self.skip_backlogs = skip_backlogs
        self.next_ns: int | None = None
        """The next grid point not yet taken (None before :meth:`start`)."""
        self._js_period_ns = 0
        self._last_js_ns: int | None = None

    def is_backlog(self, lag_ns: int) -> bool:
        """True when a joint state ``lag_ns`` behind the sim's clock is a backlog."""
        return self.skip_backlogs and lag_ns > LOCKSTEP_BACKLOG_NS

    def start(self, stamp_ns: int) -> None:
        """Start the grid at the first joint state's stamp."""
        self.next_ns = stamp_ns

    def horizon(self, stamp_ns: int) -> int:
        """Take a joint state's stamp; the last stamp whose sample is due before its answer.

        Over a skipped backlog the grid first jumps to its point at or before ``stamp_ns``.

        Raises:
            RuntimeError: the grid was not started.
        """
        if self.next_ns is None:
            raise RuntimeError('the lockstep grid has no start yet')
        gap = stamp_ns - self.next_ns
        if self.is_backlog(gap):
            self.next_ns += gap - gap % self.period_ns
        elif self._last_js_ns is not None and stamp_ns > self._last_js_ns:
            self._js_period_ns = stamp_ns - self._last_js_ns
        self._last_js_ns = stamp_ns
        return stamp_ns + 2 * max(self.period_ns, self._js_period_ns)

    def take(self) -> int:
        """The next grid point's stamp; the grid moves on by a period.

        Raises:
            RuntimeError: the grid was not started.
        """
        if self.next_ns is None:
            raise RuntimeError('the lockstep grid has no start yet')
        stamp, self.next_ns = self.next_ns, self.next_ns + self.period_ns
        return stamp

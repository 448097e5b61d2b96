"""What one call of the planner's runtime returns, in order (:class:`Outputs`).

The samples, paths, statuses and log lines to publish, the goal outcomes to hand on and the
replaces to plan in a thread.

Times are int ns of the node clock (in lockstep, of the joint states' stamps); poses are
(4, 4) tool poses in the planner's ``frame_id`` (m); twists ``[v; w]`` (m/s, rad/s) in its
axes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

from ur10_planner.goals import GoalOutcome
from ur10_planner.replace_job import ReplaceJob
from ur10_ros.status import LogLine, Status


@dataclass(frozen=True, slots=True)
class DesiredSample:
    """One desired sample: ``desired_pose`` and ``desired_twist`` with one stamp.

    Attributes:
        stamp_ns: the time it is desired at (ns, node clock or lockstep grid).
        T_base_tool: (4, 4) desired tool pose in frame_id (m), rotation exact.
        twist: (6,) desired ``[v; w]`` (m/s, rad/s) in frame_id axes.
        quaternion_xyzw: (4,) the pose's orientation.
    """

    stamp_ns: int
    T_base_tool: NDArray[np.float64]
    twist: NDArray[np.float64]
    quaternion_xyzw: NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class PlannedPath:
    """The whole queued plan for ``planned_path``.

    Attributes:
        stamp_ns: the header stamp (ns): when the plan changed.
        stamps_ns: (N,) the time each pose is desired at (ns).
        T_base_tool: (N, 4, 4) the poses in frame_id (m), path_samples per primitive.
        quaternions_xyzw: (N, 4) their orientations, as the desired samples carry them.
        start_ns: the plan's start the stamps are counted from (ns).
        start_pending: the plan starts only when the node calls
            :meth:`PlannerRuntime.start_plan`, just before it sends this path (real time):
            the stamps then move with the start.
    """

    stamp_ns: int
    stamps_ns: tuple[int, ...]
    T_base_tool: NDArray[np.float64]
    quaternions_xyzw: NDArray[np.float64]
    start_ns: int = 0
    start_pending: bool = False


@dataclass(frozen=True, slots=True)
class Exit:
    """The node should end.

    Attributes:
        code: the process exit code (0: done after hold_time; 1: the parameter goal was
            rejected).
        deliver: wait for the subscribers to acknowledge the samples sent so far first (the
            final pose must reach a recorder before the process ends).
        message: a line to log when exiting ('' for none).
    """

    code: int
    deliver: bool
    message: str


Output = DesiredSample | PlannedPath | Status | LogLine | GoalOutcome | ReplaceJob
"""One thing to publish or log (or, a :class:`ReplaceJob`, to plan in a thread)."""

_Event = TypeVar('_Event', DesiredSample, PlannedPath, Status, LogLine, GoalOutcome)


class Outputs:
    """What one call of the planner's runtime asks the node to publish and log, in order.

    Attributes:
        events: every output in the order it arose (publish them in that order).
        rejections: the messages of the goals rejected by this call.
    """

    __slots__ = ('events', 'rejections')

    def __init__(self) -> None:
        """No output yet."""
        self.events: list[Output] = []
        self.rejections: list[str] = []

    def _of(self, kind: type[_Event]) -> list[_Event]:
        return [e for e in self.events if isinstance(e, kind)]

    @property
    def samples(self) -> list[DesiredSample]:
        """The desired samples, in time order."""
        return self._of(DesiredSample)

    @property
    def paths(self) -> list[PlannedPath]:
        """The planned paths (one per accepted goal); empty: the plan did not change."""
        return self._of(PlannedPath)

    @property
    def statuses(self) -> list[Status]:
        """The statuses (on each change of state, and each rejection)."""
        return self._of(Status)

    @property
    def logs(self) -> list[LogLine]:
        """The log lines."""
        return self._of(LogLine)

    @property
    def outcomes(self) -> list[GoalOutcome]:
        """The action goals that ended (or were refused)."""
        return self._of(GoalOutcome)

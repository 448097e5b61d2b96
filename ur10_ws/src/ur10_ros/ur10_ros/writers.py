"""One writer per loop topic: finding a second commander, planner or arm in the ROS graph.

Within a ROS domain any process may publish on any topic (the ROS wheels have DDS security
compiled out; docs/security.md). A second process publishing velocity commands, desired poses
or joint states mixes its samples with the loop's, and every node would report OK while two
commanders fight. Each loop node therefore counts the publishers of the loop topics it reads
and writes, from the ROS graph, several times a second:

* :class:`WriterWatch` (no ROS) decides: a topic with more publishers than allowed is a
  conflict at once; it ends only when every topic has been back within its allowance for
  ``clear_time_s`` without a break, so a writer that comes and goes cannot flicker the loop on
  and off.
* :class:`WriterGuard` polls the graph for a node (``get_publishers_info_by_topic``, every
  :data:`POLL_PERIOD_S`; rclpy offers no callback on a graph change) and hands each change to
  the node.

What the graph cannot tell: a process killed with SIGKILL leaves its publishers in discovery
until its DDS participant's lease expires (Fast DDS: 20 s by default; 3 s in the profile that
scripts/env.sh exports). The nodes that knew it count it as a second writer beside the node
restarted in its place for up to that lease, then resume by themselves. The restarted node
itself never sees it (a dead participant announces nothing), so controller_node also follows
the others' reports (:class:`PeerReports`). Publishers count by endpoint; two nodes of the
same name are two.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
import time
from typing import Any

from ur10_ros.status import Severity

POLL_PERIOD_S = 0.1
"""s between two counts of the publishers (a second writer is seen within this after DDS
discovery matched it)."""

@dataclass(frozen=True)
class Conflict:
    """A loop topic with more publishers than allowed.

    Attributes:
        topic: the resolved topic name.
        allowed: the publishers it may have (1: the loop's own writer).
        writers: fully qualified node names of all its publishers, one per endpoint, sorted.
    """

    topic: str
    allowed: int
    writers: tuple[str, ...]

    def describe(self) -> str:
        """e.g. ``'2 publishers of /joint_states (1 allowed): /sim_node, /teleop'``."""
        return (f'{len(self.writers)} publishers of {self.topic} ({self.allowed} allowed): '
                f'{", ".join(self.writers)}')


class WriterWatch:
    """Decides from publisher counts when a loop node must stop and when it may resume.

    Args:
        allowed: resolved topic name -> publishers it may have.
        clear_time_s: s every topic must be within its allowance before a conflict ends.
    """

    def __init__(self, allowed: Mapping[str, int], clear_time_s: float) -> None:
        """Start with no conflict (nothing seen yet)."""
        self.allowed = dict(allowed)
        self.clear_time_s = float(clear_time_s)
        self.conflicts: tuple[Conflict, ...] = ()
        """The conflicts of the latest count (empty: every topic within its allowance)."""
        self.blocked = False
        """True from a conflict until the topics were clear for ``clear_time_s``."""
        self.detections = 0
        """Conflicts that started (a node counts them for its /diagnostics)."""
        self._clear_since: float | None = None
        self._reason = ''

    @property
    def reason(self) -> str:
        """While blocked: what the conflict was (the latest one seen), else ''."""
        return self._reason if self.blocked else ''

    def update(self, now_s: float, writers: Mapping[str, Sequence[str]]
               ) -> tuple[Severity, str] | None:
        """Take a count of the publishers at ``now_s`` (s, a monotonic clock).

        Args:
            now_s: s, monotonic.
            writers: resolved topic name -> fully qualified node name of each publisher
                (topics not given count as having none).

        Returns:
            A log line (severity 2 when a conflict starts or changes, 0 when the node may
            resume) on a change of ``blocked`` or of the conflict, else None.
        """
        conflicts = tuple(
            Conflict(topic, n, tuple(sorted(writers.get(topic, ()))))
            for topic, n in self.allowed.items() if len(writers.get(topic, ())) > n)
        changed = conflicts != self.conflicts
        self.conflicts = conflicts
        if conflicts:
            self._clear_since = None
            reason = '; '.join(c.describe() for c in conflicts)
            started = not self.blocked
            self.blocked, self._reason = True, reason
            if started:
                self.detections += 1
            if started or changed:
                return Severity.ERROR, f'{reason}: a second writer on a loop topic (stopping)'
            return None
        if not self.blocked:
            return None
        if self._clear_since is None:
            self._clear_since = now_s
        if now_s - self._clear_since >= self.clear_time_s:
            previous, self.blocked, self._reason = self._reason, False, ''
            return Severity.OK, (f'one writer per loop topic again for {self.clear_time_s:g} s '
                       f'(was: {previous}): resuming')
        return None


UNKNOWN_NODE = '(node unknown)'
"""The name given to a publisher whose node the graph does not know (yet, or any more)."""


CONFLICT_STATUS = 'writer_conflict'
"""The word that starts the /diagnostics message of a loop node in a writer conflict."""


CONFLICT_REPORT_PERIOD_S = 0.1
"""s between two /diagnostics statuses of sim_node while its commands have two writers."""

REPORT_TTL_S = 2.5
"""s a conflict report on /diagnostics counts without being repeated (the loop nodes repeat
their status every 0.5 - 1 s; a node that ended never says that its conflict is over)."""


class PeerReports:
    """Writer conflicts on a topic that other nodes report on /diagnostics.

    A node restarted after a SIGKILL never learns of its dead predecessor (a dead DDS
    participant announces nothing), but the nodes that knew it do: sim_node then reports two
    commanders and ignores the commands. controller_node follows such reports about its
    command topic, so that it too commands zero and starts again from rest when the report
    ends, instead of a command that grew while the arm stood still. A report ends when its
    node reports otherwise, or after :data:`REPORT_TTL_S` without being repeated.

    Args:
        topic: the resolved topic whose conflicts count.
        own_status: the status name of the node itself (its own reports do not count).
    """

    def __init__(self, topic: str, own_status: str) -> None:
        """Start with no reports."""
        self.topic = topic
        self.own_status = own_status
        self.reports: dict[str, tuple[str, float]] = {}
        """status name -> (message, s when last seen) of each node that reports a conflict."""

    def update(self, status_name: str, message: str, now_s: float) -> bool:
        """Take one /diagnostics status seen at ``now_s`` (s, monotonic).

        Returns:
            True when the set of reports changed (also by the expiry of an old one).
        """
        changed = self.expire(now_s)
        if status_name == self.own_status:
            return changed
        conflict = (message.startswith(CONFLICT_STATUS)
                    and f'publishers of {self.topic} ' in message)
        if conflict:
            changed = changed or self.reports.get(status_name, ('', 0.0))[0] != message
            self.reports[status_name] = (message, now_s)
            return changed
        return self.reports.pop(status_name, None) is not None or changed

    def expire(self, now_s: float) -> bool:
        """Drop the reports not repeated for :data:`REPORT_TTL_S`; True when one went."""
        old = [k for k, (_, t) in self.reports.items() if now_s - t > REPORT_TTL_S]
        for k in old:
            del self.reports[k]
        return bool(old)

    @property
    def reason(self) -> str:
        """What the reports say ('' : none), e.g. ``'/sim_node reports: writer_conflict ...'``."""
        return '; '.join(f'{name.split(":", 1)[0]} reports: {message}'
                         for name, (message, _) in sorted(self.reports.items()))


def publisher_names(node: Any, topic: str) -> list[str]:
    """Fully qualified node name of each publisher of the resolved ``topic`` in the graph.

    An endpoint whose node name has not arrived (or a plain DDS writer) is
    :data:`UNKNOWN_NODE`: rmw reports it as ``_NODE_NAMESPACE_UNKNOWN_/_NODE_NAME_UNKNOWN_``.
    """
    names = []
    for info in node.get_publishers_info_by_topic(topic):
        if info.node_name.startswith('_NODE_NAME_UNKNOWN'):
            names.append(UNKNOWN_NODE)
            continue
        ns = info.node_namespace.rstrip('/')
        names.append(f'{ns}/{info.node_name}')
    return names


class WriterGuard:
    """Polls the ROS graph for a node and reports each change of its :class:`WriterWatch`.

    Args:
        node: the rclpy node (its graph is read; a timer is created on it).
        topics: topic name as the node uses it (relative or remapped) -> publishers allowed;
            each is resolved with the node's namespace and remappings.
        clear_time_s: see :class:`WriterWatch`.
        on_change: called with (blocked, reason, (severity, log line)) on every change.
    """

    def __init__(self, node: Any, topics: Mapping[str, int], clear_time_s: float,
                 on_change: Callable[[bool, str, tuple[Severity, str]], None]) -> None:
        """Resolve the topics and start the poll timer."""
        self._node = node
        self.watch = WriterWatch({node.resolve_topic_name(t): n for t, n in topics.items()},
                                 clear_time_s)
        self._on_change = on_change
        self.timer = node.create_timer(POLL_PERIOD_S, self.poll)

    def poll(self) -> None:
        """Count the publishers now and report a change (the timer's callback)."""
        try:
            seen = {t: publisher_names(self._node, t) for t in self.watch.allowed}
        except Exception:  # noqa: BLE001 - a context shutting down: nothing to watch
            return
        line = self.watch.update(time.monotonic(), seen)
        if line is not None:
            self._on_change(self.watch.blocked, self.watch.reason, line)

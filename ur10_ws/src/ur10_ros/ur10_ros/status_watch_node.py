"""The graph seen from outside: the newest /diagnostics status of each node.

A supervisor (``run_graph``) decides that a node is up, or that the recorder has a topic,
from what the nodes report on /diagnostics, the ROS-wide channel every node of this workspace
publishes its state on (twice a second, and at once on a change that matters), not from their
log lines, whose wording is for people. :class:`StatusWatch` subscribes to it from a node of
its own in a context of its own, spun in a thread, so the caller stays a plain program: it
keeps its own signal handling (rclpy installs none here) and polls :meth:`StatusWatch.latest`
or waits with :meth:`StatusWatch.wait_for`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import threading
import time
from types import TracebackType

from diagnostic_msgs.msg import DiagnosticArray
import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from ur10_ros.topics import DIAGNOSTICS


@dataclass(frozen=True)
class NodeStatus:
    """One node's newest status on /diagnostics.

    Attributes:
        node: the node's full name (``/ns/recorder_node``): the part of the status name
            before ``': '``.
        level: 0 OK, 1 WARN, 2 ERROR, 3 STALE.
        message: the status's one-line summary.
        values: its key-value pairs (values as the strings they were sent as).
        received: monotonic time it arrived here, s.
    """

    node: str
    level: int
    message: str
    values: dict[str, str]
    received: float

    def count(self, key: str) -> int:
        """The integer value of ``key`` (0 when absent or not an integer)."""
        try:
            return int(self.values.get(key, '0'))
        except ValueError:
            return 0


class StatusWatch:
    """Keeps the newest /diagnostics status per node, from a node and a thread of its own.

    Args:
        node_name: the watching node's name (what ``ros2 node list`` shows).
        namespace: its namespace ('' for the root); the statuses of every namespace are
            kept (/diagnostics is ROS-wide), by the nodes' full names.

    Use it as a context manager (or call :meth:`close`): the node, its context and the
    thread end there.
    """

    def __init__(self, node_name: str, namespace: str = '') -> None:
        """Join the ROS graph (the environment's domain and discovery range) and listen."""
        self._context = Context()
        rclpy.init(context=self._context, signal_handler_options=SignalHandlerOptions.NO)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._latest: dict[str, NodeStatus] = {}
        self._node = Node(node_name, namespace=namespace or None, context=self._context)
        self._node.create_subscription(DiagnosticArray, DIAGNOSTICS, self._on_array, 100)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)
        self._thread = threading.Thread(target=self._spin, name='status_watch', daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            while not self._stop.is_set() and self._context.ok():
                self._executor.spin_once(timeout_sec=0.1)
        except ExternalShutdownException:
            pass

    def _on_array(self, msg: DiagnosticArray) -> None:
        now = time.monotonic()
        with self._lock:
            for status in msg.status:
                node = status.name.split(': ', 1)[0]
                level = status.level[0] if isinstance(status.level, bytes) else int(status.level)
                self._latest[node] = NodeStatus(node, level, status.message,
                                                {kv.key: kv.value for kv in status.values}, now)

    def latest(self, node: str) -> NodeStatus | None:
        """The newest status of node ``node`` (its full name), None before its first."""
        with self._lock:
            return self._latest.get(node)

    def wait_for(self, node: str, ready: Callable[[NodeStatus], bool], timeout_s: float,
                 check: Callable[[], None] = lambda: None) -> NodeStatus | None:
        """Wait until the newest status of ``node`` satisfies ``ready``; that status.

        ``check`` runs every 50 ms meanwhile (it may raise, e.g. when the node's process
        exited). Returns None after ``timeout_s`` s without such a status.
        """
        deadline = time.monotonic() + timeout_s
        while True:
            status = self.latest(node)
            if status is not None and ready(status):
                return status
            if time.monotonic() >= deadline:
                return None
            check()
            time.sleep(0.05)

    def close(self) -> None:
        """Leave the graph: end the thread, destroy the node, shut the context down.

        Idempotent.
        """
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join(timeout=5.0)
        self._executor.shutdown(timeout_sec=1.0)
        self._node.destroy_node()  # type: ignore[no-untyped-call]
        self._context.try_shutdown()

    def __enter__(self) -> StatusWatch:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

"""recorder_node: records the UR10 graph's topics into a rosbag2 bag (MCAP storage).

Subscribes with ``raw=True`` (the stored bytes are the wire bytes; nothing is re-serialized)
to every topic of the configured list, from the start, even before publishers exist, with
transient-local durability where the graph publishes latched (``planned_path``). Each topic's
connection is added to the bag when its publishers are discovered (or at its first message)
with the publishers' offered QoS profiles, and a subscription whose QoS cannot match the
offered one is made again to match it, as rosbag2 adapts. Each subscription keeps
``queue_depth`` messages (10000: 20 s at 500 Hz), which bounds how far the recorder may lag
behind without dropping. Log time = receive time on the node clock (ns).
The bag is flushed every ``flush_period`` and finished (summary + metadata.yaml) on SIGINT /
SIGTERM, after the messages still queued in the subscriptions are recorded (a recorder that
lags behind its publishers keeps their last messages); after SIGKILL run ``salvage_bag`` on
it. The bag logic lives in
:mod:`ur10_analysis.bag_writer` (ROS-free).

Its ``/diagnostics`` status ``'<node>: recorder'`` (level OK) has the bag's path and, per
topic (its resolved name), the messages recorded so far. It goes out once the subscriptions
exist, at the first message of each topic and every STATUS_PERIOD_S on the wall clock (a
thread, so also with ``use_sim_time``): a supervisor (run_graph) starts the next node once the
recorder reports the topic before it, so that the bag holds the whole motion. It logs
``recording`` once its subscriptions exist, ``first message on <topic>`` per topic, and the
count per topic when it closes the bag.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime
from functools import partial
import importlib
import sys
import threading
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription

from ur10_analysis.bag_writer import BagRecorder, make_qos
from ur10_analysis.errors import BagWriteError
from ur10_analysis.recorder_params import RECORDER_PARAMETERS, TF_PREFIX_KEY
from ur10_kinematics import check_tf_prefix, KinematicsError
from ur10_ros.ros_node import (
    ConfigurationError,
    declare_schema,
    diagnostic_array,
    require,
    run_node,
    stamp_from_ns,
)
from ur10_ros.status import Severity
from ur10_ros.topics import DIAGNOSTICS, parse_topic_spec, TRANSIENT_LOCAL_TOPICS

DRAIN_QUIET_S = 0.1
"""s: at the stop, a subscription whose queue stays empty this long is drained (messages sent
just before the stop reach the queue within it on one machine)."""

STATUS_PERIOD_S = 0.5
"""s between the recorder's /diagnostics statuses (as the graph's other nodes)."""

STATUS_WHAT = 'recorder'
"""The recorder's status is named ``'<node's full name>: recorder'``."""


@dataclass(frozen=True)
class RecorderSettings:
    """The recorder's parameters, validated."""

    output_dir: str
    topics: tuple[tuple[str, str], ...]
    flush_period: float
    storage: str
    queue_depth: int
    discovery_period: float
    stop_drain_time: float
    tf_prefix: str = ''


def _message_class(msgtype: str) -> Any:
    """Import the Python class of ``pkg/msg/Type`` (or ``pkg/action/Action_FeedbackMessage``)."""
    pkg, kind, name = msgtype.split('/')
    try:
        if kind == 'action':
            action, _, part = name.rpartition('_')
            return getattr(getattr(importlib.import_module(f'{pkg}.action'), action).Impl, part)
        return getattr(importlib.import_module(f'{pkg}.msg'), name)
    except (ImportError, AttributeError) as err:
        raise ConfigurationError(f'message type {msgtype} is not installed') from err


def _duration_ns(duration: Any) -> int:
    return int(getattr(duration, 'nanoseconds', 0))


class _Topic:
    """One recorded topic: its subscription and QoS."""

    def __init__(self, relative: str, msgtype: str, msg_class: Any) -> None:
        self.relative = relative
        self.msgtype = msgtype
        self.msg_class = msg_class
        self.resolved = ''
        self.subscription: Subscription | None = None
        self.qos: QoSProfile | None = None
        self.received = 0


class RecorderNode(Node):
    """Records the configured topics into a rosbag2 MCAP bag."""

    def __init__(self) -> None:
        super().__init__('recorder_node')
        self._system_clock = not self.get_parameter('use_sim_time').value
        self.config = self._read_parameters()
        self.close_failed = False
        self.bag = BagRecorder(self.config.output_dir)  # raises BagWriteError if not empty
        self._topics: list[_Topic] = []
        for name, msgtype in self.config.topics:
            require(msgtype in self.bag.typestore.fielddefs,
                    f'topic {name}: type {msgtype} is not in the rosbags Jazzy typestore')
            self._topics.append(_Topic(name, msgtype, _message_class(msgtype)))
        self.bag.open({TF_PREFIX_KEY: self.config.tf_prefix})
        for topic in self._topics:
            transient = topic.relative in TRANSIENT_LOCAL_TOPICS
            self._subscribe(topic, transient_local=transient, reliable=True)
        self.create_timer(self.config.flush_period, self._flush)
        self.create_timer(self.config.discovery_period, self._discover)
        self._status_name = f'{self.get_fully_qualified_name()}: {STATUS_WHAT}'
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS, 10)
        # A thread on the wall clock, not a timer: with use_sim_time the node's timers wait for
        # /clock, and a supervisor waits for this status before it starts the sim.
        self._status_stop = threading.Event()
        self._status_lock = threading.Lock()  # no status goes out once destroy_node began
        threading.Thread(target=self._status_loop, name='recorder_status', daemon=True).start()
        self.get_logger().info(
            f'recording {len(self._topics)} topics to {self.bag.path} (mcap, flush every '
            f'{self.config.flush_period:g} s): '
            + ', '.join(t.resolved for t in self._topics))

    def _read_parameters(self) -> RecorderSettings:
        stamp = datetime.now().strftime('%Y_%m_%d-%H_%M_%S')
        v = declare_schema(self, RECORDER_PARAMETERS)
        output_dir, topics, flush_period = v['output_dir'], list(v['topics']), v['flush_period']
        storage, queue_depth, discovery_period = (v['storage'], v['queue_depth'],
                                                  v['discovery_period'])
        stop_drain_time = float(v['stop_drain_time'])
        try:
            tf_prefix = check_tf_prefix(v['tf_prefix'])
        except KinematicsError as err:
            raise ConfigurationError(str(err)) from err
        require(storage == 'mcap', f"storage must be 'mcap', got {storage!r}")
        require(isinstance(topics, list) and len(topics) > 0 and topics != [''],
                'topics must be a non-empty string array')
        parsed: list[tuple[str, str]] = []
        for spec in topics:
            try:
                name, msgtype = parse_topic_spec(str(spec))
            except ValueError as err:
                raise ConfigurationError(f'topics: {err}') from err
            require(msgtype is not None,
                    f'topics: type of {name!r} unknown, write it as {name}:pkg/msg/Type')
            assert msgtype is not None
            parsed.append((name, msgtype))
        names = [n for n, _ in parsed]
        require(len(set(names)) == len(names), f'topics: duplicate entries in {names}')
        output_dir = str(output_dir) or f'ur10_bag_{stamp}'
        return RecorderSettings(output_dir, tuple(parsed), float(flush_period), str(storage),
                              int(queue_depth), float(discovery_period), stop_drain_time,
                              tf_prefix)

    def _subscribe(self, topic: _Topic, transient_local: bool, reliable: bool) -> None:
        if topic.subscription is not None:
            self.destroy_subscription(topic.subscription)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=self.config.queue_depth,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=(DurabilityPolicy.TRANSIENT_LOCAL if transient_local
                        else DurabilityPolicy.VOLATILE))
        topic.qos = qos
        topic.subscription = self.create_subscription(
            topic.msg_class, topic.relative, partial(self._on_message, topic), qos, raw=True)
        topic.resolved = topic.subscription.topic_name

    def _on_message(self, topic: _Topic, data: bytes) -> None:
        # Without sim time the ROS clock is the system clock: read it directly (cheaper).
        now_ns = time.time_ns() if self._system_clock else self.get_clock().now().nanoseconds
        if not self.bag.is_open:
            return
        if not self.bag.has_topic(topic.resolved):
            self._add_connection(topic)
        self.bag.write(topic.resolved, now_ns, data)
        topic.received += 1
        if topic.received == 1:
            self.get_logger().info(f'first message on {topic.resolved}')
            self.publish_status()  # a supervisor waits for it before it starts the next node

    def _add_connection(self, topic: _Topic) -> None:
        infos = self.get_publishers_info_by_topic(topic.resolved)
        profiles = []
        for info in infos:
            q = info.qos_profile
            profiles.append(make_qos(
                int(q.history), int(q.depth), int(q.reliability), int(q.durability),
                _duration_ns(q.deadline), _duration_ns(q.lifespan), int(q.liveliness),
                _duration_ns(q.liveliness_lease_duration),
                bool(q.avoid_ros_namespace_conventions)))
        self.bag.add_topic(topic.resolved, topic.msgtype, profiles)
        self._adapt_qos(topic, infos)

    def _adapt_qos(self, topic: _Topic, infos: list[Any]) -> None:
        """Re-subscribe when our QoS cannot match the offered one (as rosbag2 adapts)."""
        if not infos or topic.qos is None:
            return
        all_reliable = all(int(i.qos_profile.reliability) == int(ReliabilityPolicy.RELIABLE)
                           for i in infos)
        all_latched = all(int(i.qos_profile.durability) == int(DurabilityPolicy.TRANSIENT_LOCAL)
                          for i in infos)
        reliable = topic.qos.reliability == ReliabilityPolicy.RELIABLE
        latched = topic.qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
        # Reliable-vs-best-effort and transient-local-vs-volatile pairs never match; a latched
        # publisher seen before any message is worth a transient-local re-subscription.
        if (reliable and not all_reliable) or (latched and not all_latched) or (
                not latched and all_latched and topic.received == 0):
            self.get_logger().info(
                f'{topic.resolved}: re-subscribing to match the offered QoS '
                f'(reliable={all_reliable}, transient_local={all_latched})')
            self._subscribe(topic, transient_local=all_latched, reliable=all_reliable)

    def _discover(self) -> None:
        for topic in self._topics:
            if self.bag.is_open and not self.bag.has_topic(topic.resolved):
                if self.get_publishers_info_by_topic(topic.resolved):
                    self._add_connection(topic)

    def _flush(self) -> None:
        self.bag.flush()

    def _status_loop(self) -> None:
        self.publish_status()
        while not self._status_stop.wait(STATUS_PERIOD_S):
            self.publish_status()

    def publish_status(self) -> None:
        """Publish the recorder's /diagnostics status: the bag, and messages per topic.

        Values: ``bag`` (its folder) and, per recorded topic, its resolved name -> the number
        of messages recorded so far.
        """
        with self._status_lock:
            if self._status_stop.is_set() or not self.context.ok():
                return
            values: dict[str, Any] = {'bag': str(self.bag.path)}
            values.update((t.resolved, t.received) for t in self._topics)
            message = (f'recording {len(self._topics)} topics' if self.bag.is_open
                       else 'bag closed')
            self._diagnostics_pub.publish(diagnostic_array(
                stamp_from_ns(self.get_clock().now().nanoseconds), self._status_name,
                int(Severity.OK), message, values))

    def drain_on_stop(self) -> None:
        """Record what was sent before the stop and is still queued (``stop_drain_time`` at most).

        Called by the spin loop after SIGINT / SIGTERM, before the bag is closed: a recorder
        that lags behind its publishers (a busy machine, a slow disk) still holds the last
        seconds of the run, and closing the bag without them would lose the end of the motion.
        A topic is done when its queue stays empty for DRAIN_QUIET_S (what is in flight lands
        meanwhile) or when it yields a message its publisher sent after the stop (source
        timestamp, system clock: live publishers do not keep the recorder going). Log times are
        the times the messages are taken, as for every message.
        """
        start = time.monotonic()
        stop_ns = time.time_ns()
        deadline = start + self.config.stop_drain_time
        pending = [t for t in self._topics if t.subscription is not None]
        taken, quiet_since = 0, None
        while pending and self.bag.is_open and time.monotonic() < deadline:
            got_any = False
            for topic in list(pending):
                sub = topic.subscription
                assert sub is not None
                with sub.handle:
                    got = sub.handle.take_message(sub.msg_type, sub.raw)
                if got is None:
                    continue
                got_any = True
                self._on_message(topic, got[0])
                taken += 1
                if int(got[1].get('source_timestamp', 0)) > stop_ns:
                    pending.remove(topic)
            if got_any:
                quiet_since = None
                continue
            now = time.monotonic()
            quiet_since = now if quiet_since is None else quiet_since
            if now - quiet_since >= DRAIN_QUIET_S:
                pending = []
                break
            time.sleep(0.005)
        text = (f'recorded {taken} messages still queued at the stop in '
                f'{time.monotonic() - start:.2f} s')
        if pending:
            self.get_logger().warning(
                f'{text}; stop_drain_time ({self.config.stop_drain_time:g} s) ran out before '
                f'the queues of {", ".join(t.resolved for t in pending)} went quiet')
        elif taken:
            self.get_logger().info(text)

    def close_bag(self) -> None:
        """Finish the bag and log the message count per topic (idempotent)."""
        if not self.bag.is_open:
            return
        try:
            counts = self.bag.close()
        except BagWriteError as err:
            self.close_failed = True
            self.get_logger().error(f'{err}; run salvage_bag on it')
            return
        total = sum(counts.values())
        lines = [f'  {name}: {count}' for name, count in sorted(counts.items())]
        missing = [t.resolved for t in self._topics if t.resolved not in counts]
        text = (f'bag {self.bag.path} closed: {total} messages written\n' + '\n'.join(lines)
                + (f'\n  never published: {", ".join(missing)}' if missing else ''))
        self.get_logger().info(text)

    def destroy_node(self) -> None:
        """Close the bag, then destroy the node."""
        with self._status_lock:
            self._status_stop.set()
        self.close_bag()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    """Run the recorder until SIGINT / SIGTERM (exit 0), 2 on bad parameters, 1 on write error."""
    nodes: list[RecorderNode] = []

    def factory() -> RecorderNode:
        try:
            node = RecorderNode()
        except BagWriteError as err:
            raise ConfigurationError(str(err)) from err
        nodes.append(node)
        return node

    code = run_node(factory, args)
    if nodes and nodes[0].close_failed:
        code = 1
    sys.exit(code)


if __name__ == '__main__':
    main()

"""Shared plumbing of the ROS 2 node modules: parameters, message conversions, diagnostics.

The node modules of every package (sim_node, planner_node, controller_node, recorder_node) use
these helpers so that they stay thin shells around the numpy cores. No core module uses it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
import gc
import math
import os
from pathlib import Path
import signal
import sys
import time
from typing import Any, TypeVar

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, TwistStamped
import numpy as np
from numpy.typing import NDArray
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
import rclpy
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
import rclpy.logging
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from ur10_kinematics.errors import KinematicsError
from ur10_kinematics.rotations import (
    pose_from_position_and_orientation,
    quaternion_from_rotation,
    quaternion_from_rotation_unchecked,
)
from ur10_ros.params import ParameterError, ParameterSchema
from ur10_ros.status import Severity, Status
from ur10_ros.topics import DIAGNOSTICS

PUBLISHER_HISTORY_DEPTH = 1000
"""History (messages) of the reliable publishers of the loop topics in real time.

A reliable KEEP_LAST writer drops, for a reader that lags, what its history has overwritten,
so the history covers 1 s at 1 kHz for a recorder that a busy machine starves; it stays that
short because a writer also keeps the backlog of a dead reader until it is gone, which delays
a restarted node's first messages."""
LOCKSTEP_PUBLISHER_HISTORY_DEPTH = 10000
"""History of the same publishers in lockstep: the loop runs as fast as it can there, so a
reader in another process falls further behind, and no dead reader's backlog grows while time
stands still."""


def loop_publisher_qos(lockstep: bool) -> QoSProfile:
    """Reliable QoS for a loop topic's publisher, with the history depth of the mode.

    Args:
        lockstep: the node runs in lockstep mode (LOCKSTEP_PUBLISHER_HISTORY_DEPTH), else
            real time (PUBLISHER_HISTORY_DEPTH).
    """
    depth = LOCKSTEP_PUBLISHER_HISTORY_DEPTH if lockstep else PUBLISHER_HISTORY_DEPTH
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


class ConfigurationError(ValueError):
    """A node parameter is missing, out of range or inconsistent: the node refuses to start."""


_ROS_TYPES = {'bool': Parameter.Type.BOOL, 'int': Parameter.Type.INTEGER,
              'float': Parameter.Type.DOUBLE, 'str': Parameter.Type.STRING,
              'float[]': Parameter.Type.DOUBLE_ARRAY, 'str[]': Parameter.Type.STRING_ARRAY}


def declare_schema(node: Node, schema: ParameterSchema) -> dict[str, Any]:
    """Declare every parameter of ``schema`` on ``node`` and return the values in force, parsed.

    Each descriptor carries the schema's description, unit, range and read-only flag (live
    parameters are writable); ``float|float[]`` parameters are dynamically typed.

    Raises:
        ConfigurationError: an override of the wrong type or out of range (the node refuses
            to start).
    """
    values: dict[str, Any] = {}
    for p in schema.params:
        desc = ParameterDescriptor(name=p.name, description=p.ros_description(),
                                   read_only=not p.live,
                                   dynamic_typing=p.kind == 'float|float[]')
        if p.kind == 'int' and p.low is not None and p.high is not None:
            desc.integer_range = [IntegerRange(from_value=int(p.low), to_value=int(p.high),
                                               step=0)]
        elif p.kind == 'float' and p.low is not None and p.high is not None:
            desc.floating_point_range = [FloatingPointRange(
                from_value=float(p.low), to_value=float(p.high), step=0.0)]
        default: Any = list(p.default) if isinstance(p.default, tuple) else p.default
        if isinstance(default, list) and not default:
            default = _ROS_TYPES[p.kind]  # an empty list has no type of its own
        try:
            value = node.declare_parameter(p.name, default, desc).value
        except Exception as err:  # rclpy raises several exception types for bad overrides
            raise ConfigurationError(f'parameter {p.name!r}: {err} (accepts '
                                     f'{p.accepted() or p.kind})') from err
        if value is not None:
            values[p.name] = list(value) if p.kind.endswith('[]') and not isinstance(
                value, (int, float)) else value
    message = schema.unknown_message(addressed_parameters(node))
    if message:
        raise ConfigurationError(message)
    try:
        return schema.parse(values)
    except ParameterError as err:
        raise ConfigurationError(str(err)) from err


_ROS_ARGS: list[str] = []
"""The command line rclpy was initialized with (set by :func:`run_nodes`)."""


def addressed_parameters(node: Node) -> set[str]:
    """The parameter names given to this node by ``-p`` or by a params file section of its own.

    rcl hands a node every override that matches it, those of a ``/**`` section too; only the
    ones addressed to it are its own business: ``-p name:=v`` (every node of the process),
    ``-p <node>:name:=v``, and a params file section keyed by its name or its full name (or
    ``/**/<name>``). A ``/**`` section is shared by every node of the graph, so a name there
    that this node does not declare is another node's, not a mistake (the scenario loader
    checks that some node of the graph declares it).
    """
    overrides = set(getattr(node, '_parameter_overrides', {}))
    name, full = node.get_name(), node.get_fully_qualified_name()
    own_keys = {name, '/' + name, full, '/**/' + name}
    addressed: set[str] = set()
    args = _ROS_ARGS[_ROS_ARGS.index('--ros-args') + 1:] if '--ros-args' in _ROS_ARGS else []
    i = 0
    while i < len(args):
        arg = args[i]
        if arg == '--':
            break
        value = args[i + 1] if i + 1 < len(args) else ''
        if arg in ('-p', '--param'):
            target, _, _ = value.partition(':=')
            node_part, sep, param = target.rpartition(':')
            if not sep:
                addressed.add(target)
            elif node_part in (name, full, full.lstrip('/')):
                addressed.add(param)
            i += 2
        elif arg == '--params-file':
            addressed |= _own_file_parameters(value, own_keys)
            i += 2
        else:
            i += 1
    return addressed & overrides


def _own_file_parameters(path: str, own_keys: set[str]) -> set[str]:
    """The parameter names of a params file's sections keyed to this node (not ``/**``)."""
    import yaml
    try:
        doc = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError):
        return set()  # rcl has refused an unreadable file already
    names: set[str] = set()
    for key, section in (doc or {}).items() if isinstance(doc, dict) else ():
        if str(key) not in own_keys or not isinstance(section, dict):
            continue
        params = section.get('ros__parameters')
        if isinstance(params, dict):
            names |= _flatten(params)
    return names


def _flatten(params: dict[str, Any], prefix: str = '') -> set[str]:
    """Dotted names of a nested ros__parameters mapping (as rcl names them)."""
    out: set[str] = set()
    for key, value in params.items():
        full = f'{prefix}{key}'
        if isinstance(value, dict):
            out |= _flatten(value, full + '.')
        else:
            out.add(full)
    return out


_LAST_LOGGED: dict[tuple[str, str], float] = {}
"""(logger name, kind of line) -> monotonic time it was last logged (see :func:`log_line`)."""


def log_line(logger: Any, severity: int, text: str, throttle_s: float = 0.0) -> None:
    """Log a runtime's line at its severity: OK as info, WARN as a warning, ERROR as an error.

    Args:
        logger: the node's rclpy logger.
        severity: a :class:`ur10_ros.status.Severity` (or its number, 0 / 1 / 2).
        text: the line.
        throttle_s: s; > 0: at most one line of its kind per period (monotonic wall time).
            The kind is the text before its first ':' (the whole text without one), so a
            repeated refusal is throttled without hiding a different event logged just
            after it (rclpy's own throttling would key all of them by this one call site).
    """
    if throttle_s > 0.0:
        key = (str(logger.name), text.split(':', 1)[0])
        now = time.monotonic()
        if now - _LAST_LOGGED.get(key, -math.inf) < throttle_s:
            return
        _LAST_LOGGED[key] = now
    if severity >= Severity.ERROR:
        logger.error(text)
    elif severity == Severity.WARN:
        logger.warning(text)
    else:
        logger.info(text)


def require(condition: bool, message: str) -> None:
    """Raise :class:`ConfigurationError` with ``message`` unless ``condition`` holds."""
    if not condition:
        raise ConfigurationError(message)


def stamp_from_ns(stamp_ns: int) -> TimeMsg:
    """Return the builtin_interfaces/Time of an integer stamp in ns (epoch or sim time)."""
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return TimeMsg(sec=sec, nanosec=nanosec)


def pose_to_msg(T_base_tool: NDArray[np.float64], stamp: TimeMsg, frame_id: str,
                msg: PoseStamped | None = None, trusted: bool = False) -> PoseStamped:
    """Return a PoseStamped (m, quaternion x y z w) of a (4, 4) pose in ``frame_id``.

    Args:
        T_base_tool: the pose.
        stamp: header stamp.
        frame_id: header frame.
        msg: a message to fill in place (saves an allocation per cycle), or None for a new one.
        trusted: the rotation is exact by construction (forward kinematics): skip its check.
    """
    if msg is None:
        msg = PoseStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    p = msg.pose.position
    p.x, p.y, p.z = T_base_tool[:3, 3].tolist()
    R = T_base_tool[:3, :3]
    quat = quaternion_from_rotation_unchecked(R) if trusted else quaternion_from_rotation(R)
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = quat.tolist()
    return msg


def pose_from_msg(msg: PoseStamped) -> NDArray[np.float64]:
    """Return the (4, 4) pose of a PoseStamped, validating every field.

    Raises:
        InvalidInputError: NaN / inf in the position or orientation.
        InvalidQuaternionError: zero or non-unit quaternion (beyond 1e-3).
    """
    p, o = msg.pose.position, msg.pose.orientation
    return pose_from_position_and_orientation([p.x, p.y, p.z], [o.x, o.y, o.z, o.w],
                                              prefix='pose ')


def twist_to_msg(twist: NDArray[np.float64], stamp: TimeMsg, frame_id: str) -> TwistStamped:
    """Return a TwistStamped of ``[v; w]`` (m/s, rad/s) expressed in ``frame_id`` axes."""
    msg = TwistStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    lin, ang = msg.twist.linear, msg.twist.angular
    lin.x, lin.y, lin.z, ang.x, ang.y, ang.z = (float(v) for v in twist)
    return msg


def diagnostic_array(stamp: TimeMsg, name: str, level: int, message: str,
                     values: dict[str, Any] | None = None,
                     hardware_id: str = 'ur10') -> DiagnosticArray:
    """Return a /diagnostics message with one status.

    Args:
        stamp: header stamp.
        name: status name, conventionally ``'<node name>: <what>'``.
        level: OK, WARN, ERROR or STALE of diagnostic_msgs/DiagnosticStatus.
        message: a short human-readable summary.
        values: key-value details (values are stringified; floats to 6 significant digits).
        hardware_id: the hardware the status is about.
    """
    status = DiagnosticStatus()
    # The level constants are bytes (b'\x00') in rclpy's generated messages; accept both.
    lvl = level[0] if isinstance(level, (bytes, bytearray)) else int(level)
    status.level = bytes([lvl]) if isinstance(DiagnosticStatus().level, bytes) else lvl
    status.name = name
    status.message = message
    status.hardware_id = hardware_id
    for key, val in (values or {}).items():
        text = f'{val:.6g}' if isinstance(val, float) else str(val)
        status.values.append(KeyValue(key=str(key), value=text))
    arr = DiagnosticArray()
    arr.header.stamp = stamp
    arr.status.append(status)
    return arr


class RuntimeNode(Node):
    """A node around a ROS-free runtime: the runtime's log lines and its /diagnostics status.

    Subclasses parse their parameters first, then call :meth:`start_status` with what the
    parameters say; the runtime logs through :meth:`runtime_log` and the node publishes
    the runtime's status with :meth:`publish_status`.
    """

    def start_status(self, what: str, hardware_id: str) -> None:
        """Create the /diagnostics publisher; the status is named ``'<node>: <what>'``."""
        self._status_name = f'{self.get_fully_qualified_name()}: {what}'
        self._hardware_id = hardware_id
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS, 10)

    def runtime_log(self, severity: int, text: str) -> None:
        """Log a runtime's line at its severity; one per kind a second at most."""
        log_line(self.get_logger(), severity, text, 1.0)

    def publish_status(self, status: Status) -> None:
        """Publish a runtime's status on /diagnostics (stamped with its ``stamp_ns``)."""
        self._diagnostics_pub.publish(diagnostic_array(
            stamp_from_ns(status.stamp_ns), self._status_name, int(status.level),
            status.message, status.values, hardware_id=self._hardware_id))


NodeT = TypeVar('NodeT', bound=Node)

EXECUTOR_ENV = 'UR10_EXECUTOR'
"""Environment variable choosing the executor: ``events`` (default) or ``single``."""


def make_executor() -> Executor:
    """Return the executor named by ``$UR10_EXECUTOR``: ``events`` (default) or ``single``.

    ``events`` is rclpy.experimental.EventsExecutor; ``single`` is SingleThreadedExecutor.
    Measured on the 500 Hz graph on a 2-core machine (docs/performance.md, "Executor"): the
    events executor needs about a third less CPU, answers every joint state (single: 93-98 %)
    and its latency is several times lower, so it is the default although rclpy still calls it
    experimental.
    """
    choice = os.environ.get(EXECUTOR_ENV, 'events').strip().lower()
    if choice in ('', 'events'):
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    if choice != 'single':
        raise ConfigurationError(f'{EXECUTOR_ENV} must be events or single, got {choice!r}')
    return SingleThreadedExecutor()


def _log_refusal(err: Exception) -> None:
    """Log why the process refuses to start, as an ERROR of the logger named after it.

    There is no node yet (its constructor raised), so the line goes to the console and the
    ROS log file, not to /rosout.
    """
    name = Path(sys.argv[0]).name if sys.argv and sys.argv[0] else 'ur10'
    try:
        rclpy.logging.get_logger(name).error(f'refusing to start: {err}')
    except Exception:  # logging itself unavailable: still say it
        print(f'[ERROR] [{name}]: refusing to start: {err}', file=sys.stderr, flush=True)


def freeze_startup_objects(collect: bool = True) -> None:
    """Take every object alive now out of the garbage collector's scans (``gc.freeze``).

    A full collection walks every tracked object: the modules, message types and nodes of a
    node process are about 40,000, which takes 15 - 20 ms on a machine of this project's kind,
    and at 500 Hz such a pause drops the joint states that arrive meanwhile. Frozen after
    start-up, they are never scanned again (they live as long as the process anyway); the
    collector then walks only what the loop allocated since. ``collect``: collect the garbage
    first (a pause of that length: only before any loop runs). ``UR10_GC_FREEZE=0`` disables
    it.
    """
    if os.environ.get('UR10_GC_FREEZE', '1') == '0':
        return
    if collect:
        gc.collect()
    gc.freeze()


LOOP_SWITCH_INTERVAL_S = 0.0005
"""The GIL switch interval of a process with a real-time loop thread, s."""
DDS_THREAD_PREFIX = 'dds.'
"""How Fast DDS (rmw_fastrtps, Jazzy's default) names its threads (dds.shm.<port>, dds.ev.0)."""
RT_PRIORITY_ENV = 'UR10_RT_PRIORITY'
"""The SCHED_FIFO priority (1..99) a loop node gives its loop thread, when set (run_graph sets
it for the sim and the controller where the system allows it)."""


def raise_thread_priority(dds_threads: bool = False) -> int:
    """Give the calling thread the SCHED_FIFO priority of ``$UR10_RT_PRIORITY``, if set.

    As ros2_control's controller manager and ur_robot_driver do for their control loops: a
    joint state then wakes the thread at once, whatever else the machine runs. Only the
    thread that answers (or ticks) gets it, and only after start-up, so that a node's imports
    and first discovery never run ahead of the other processes' loops.

    With ``dds_threads`` the middleware's threads get the same priority (Fast DDS names
    them ``dds.*``: the receive threads that hand a joint state to the executor, the event
    thread of its acknowledgements), so that a message wakes the loop at once; the process's
    other threads keep theirs. (The GIL switch interval is :func:`run_nodes`'.)

    Returns:
        The priority now in force (0: none; unset, invalid or not allowed here).
    """
    value = os.environ.get(RT_PRIORITY_ENV, '')
    if not value:
        return 0
    try:
        priority = int(value)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (ValueError, OSError):
        return 0
    if dds_threads:
        for task in Path('/proc/self/task').iterdir():
            try:
                if task.joinpath('comm').read_text().startswith(DDS_THREAD_PREFIX):
                    os.sched_setscheduler(int(task.name), os.SCHED_FIFO,
                                          os.sched_param(priority))
            except OSError:  # the thread ended meanwhile
                continue
    return priority


def run_node(factory: Callable[[], NodeT], args: list[str] | None = None) -> int:
    """Run a node until SIGINT / SIGTERM, the Jazzy way; return the process exit code.

    A :class:`ConfigurationError` or :class:`KinematicsError` raised while constructing the
    node is printed as one clear line and gives exit code 2 (the node refuses to start). A node
    may ask to stop by itself by setting ``node.finished = True`` (exit code 0) or
    ``node.exit_code``.

    SIGINT and SIGTERM are handled here, not by rclpy: they only set a flag that the spin loop
    checks between callbacks (within 0.1 s), so a signal never interrupts a callback half-way
    (with rclpy's handlers the KeyboardInterrupt lands inside whatever callback runs, which
    the executors log as FATAL), and the node is destroyed cleanly with exit code 0.
    """
    return run_nodes(lambda: [factory()], args)


def run_nodes(factory: Callable[[], Sequence[Node]], args: list[str] | None = None) -> int:
    """Run several nodes in one process and one executor (composition); return the exit code.

    As :func:`run_node`, for the nodes ``factory`` returns (built after ``rclpy.init``); a
    node's ``start_loop()`` (if it has one) is called once the executor holds them all, and
    the process's GIL switch interval is then LOOP_SWITCH_INTERVAL_S. The
    process ends on SIGINT / SIGTERM, or when a node sets ``finished``: with its
    ``exit_code`` if that is not 0 or the node does not set ``finish_keeps_process`` (then
    the others go on and only that node is destroyed). Once the loop ends, a node's
    ``drain_on_stop()`` (if it has one) runs before the nodes are destroyed in reverse order.
    """
    _ROS_ARGS[:] = list(sys.argv if args is None else args)
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as err:  # rcl reports bad --ros-args (e.g. a params file) this way
        _log_refusal(err)
        return 2
    # A plain flag, not a threading.Event: a second signal that lands while the handler of the
    # first is inside Event.set() would wait forever on the Event's own lock.
    stopped: list[int] = []

    def on_signal(signum: int, _frame: object) -> None:
        stopped.append(signum)

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    nodes: list[Node] = []
    code = 0
    try:
        # Before the nodes: no loop runs yet, so the collection's pause delays nothing; the
        # nodes' own objects are frozen after, without a collection.
        freeze_startup_objects()
        nodes = list(factory())
        executor = make_executor()
        for node in nodes:
            executor.add_node(node)
        freeze_startup_objects(collect=False)
        raise_thread_priority(dds_threads=True)  # this thread spins the executor
        loops = 0
        for node in nodes:  # loops of their own (the sim's) start once all is set up
            start_loop = getattr(node, 'start_loop', None)
            if callable(start_loop):
                start_loop()
                loops += 1
        if loops:
            # The loop thread shares the GIL with this one: woken at its deadline, it waits
            # for the GIL until the holder's switch interval ends (5 ms by default, more than
            # the loop's period); 0.5 ms keeps that wait under a quarter of it.
            sys.setswitchinterval(LOOP_SWITCH_INTERVAL_S)
        running = list(nodes)
        while rclpy.ok() and not stopped and running:
            executor.spin_once(timeout_sec=0.1)
            done = [n for n in running if getattr(n, 'finished', False)]
            for node in done:
                code = int(getattr(node, 'exit_code', 0))
                if code != 0 or not getattr(node, 'finish_keeps_process', False):
                    running = []
                    break
                running.remove(node)
                for timer in list(node.timers):
                    timer.cancel()
                executor.remove_node(node)
                node.get_logger().info('finished; the other nodes of this process go on')
                node.destroy_node()
                nodes.remove(node)
        for node in nodes:
            drain = getattr(node, 'drain_on_stop', None)
            if callable(drain):
                drain()
    except (ConfigurationError, KinematicsError) as err:
        _log_refusal(err)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return code

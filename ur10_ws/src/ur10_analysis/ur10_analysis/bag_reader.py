"""Read a UR10 graph bag into numpy time series (ROS-free: rosbags AnyReader, numpy).

First stage of the replay analysis: ``read_bag(path)`` returns a :class:`BagData` with one
series per topic of docs/design.md's graph (joint states mapped by name into JOINT_NAMES order,
with the arm's tf_prefix in front of each name,
poses as positions + rotation matrices, twists, commands, the last planned path,
diagnostics) plus per-topic log times for rate and gap statistics. Times are float seconds
relative to the bag's first log time ``t0_ns``; header stamps use the same origin, so
``t_log - t_stamp`` is a delay in seconds when publisher and recorder share a clock.

Every series also carries its times as integer nanoseconds since the epoch (``t_log_ns``,
``t_stamp_ns``: int64, exactly as stored): what joins two topics on their stamps (a
controller_state answers the joint state of its stamp) needs them, since float seconds
since the epoch resolve only 2.4e-7 s and relative ones are rounded.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores
import yaml

from ur10_analysis.errors import BagReadError
from ur10_analysis.recorder_params import TF_PREFIX_KEY
from ur10_kinematics import (
    check_tf_prefix,
    KinematicsError,
    prefixed_joint_names,
    rotations_from_unit_quaternions,
    tf_prefix_of_joint_names,
)
from ur10_ros.topics import (
    COMMANDS,
    CONTROLLER_STATE,
    DEFAULT_TOPIC_TYPES,
    DESIRED_POSE,
    DESIRED_TWIST,
    DIAGNOSTICS,
    GOAL_POSE,
    JOINT_STATES,
    PLANNED_PATH,
    relative_name,
    status_namespace,
    status_node_name,
    TCP_POSE,
)
from ur10_ros.wire import stamp_to_ns

Array = NDArray[np.float64]

LOOP_NODES = ('sim_node', 'controller_node', 'planner_node')
"""The nodes whose /diagnostics report the arm's tf_prefix."""
Nanoseconds = NDArray[np.int64]


def _no_ns() -> Nanoseconds:
    return np.zeros(0, dtype=np.int64)


@dataclass(frozen=True)
class TopicInfo:
    """One topic of the bag.

    Attributes:
        name: resolved name as stored (``'/joint_states'``).
        msgtype: ROS 2 type.
        count: number of messages.
        t_log: log (receive) times, s since ``t0``, shape (count,).
        offered_qos: the offered QoS profiles stored with the topic (rosbags Qos tuples).
        t_log_ns: log times, ns since the epoch (int64, as stored).
    """

    name: str
    msgtype: str
    count: int
    t_log: Array
    offered_qos: tuple[Any, ...] = ()
    t_log_ns: Nanoseconds = field(default_factory=_no_ns)


@dataclass(frozen=True)
class LoggedSeries:
    """The log times of a series of messages of one topic, in log order.

    Attributes:
        t_log: log (receive) times, s since the bag's ``t0``, shape (N,).
        t_log_ns: the same times, ns since the epoch (int64, as stored), shape (N,).
    """

    t_log: Array
    t_log_ns: Nanoseconds = field(default_factory=_no_ns, kw_only=True)


@dataclass(frozen=True)
class StampedSeries(LoggedSeries):
    """The times of a series of messages with a header: log times and header stamps.

    Subclasses add the message fields after ``t_log`` and ``t_stamp`` (positional order:
    ``t_log, t_stamp, <fields>``); the nanosecond times are keyword-only.

    Attributes:
        t_stamp: header stamps, s since the bag's ``t0`` (as ``t_log``), shape (N,).
        t_stamp_ns: header stamps, ns since the epoch (int64), shape (N,).
    """

    t_stamp: Array
    t_stamp_ns: Nanoseconds = field(default_factory=_no_ns, kw_only=True)


@dataclass(frozen=True)
class JointStates(StampedSeries):
    """joint_states: ``q`` (N, 6) rad and ``qd`` (N, 6) rad/s (NaN when not published).

    Columns in JOINT_NAMES order; the times are those of :class:`StampedSeries`.
    """

    q: Array
    qd: Array


@dataclass(frozen=True)
class PoseSeries(StampedSeries):
    """A PoseStamped topic: positions ``p`` (N, 3) m and rotations ``R`` (N, 3, 3), base frame.

    ``quat`` (N, 4) is (x, y, z, w) as stored; ``frame_id``: the first message's header frame.
    """

    p: Array
    quat: Array
    R: Array
    frame_id: str = ''


@dataclass(frozen=True)
class TwistSeries(StampedSeries):
    """A TwistStamped topic: ``linear`` and ``angular`` (N, 3) in the header frame's axes.

    desired_twist: m/s and rad/s; :attr:`BagData.tracking_error`: ep (m) and eo (rad).
    """

    linear: Array
    angular: Array


@dataclass(frozen=True)
class ControllerStates(StampedSeries):
    """controller_node's ``~/controller_state`` (ur10_msgs/ControllerState), in log order.

    The log order is the order of the commands (one publisher, both sent together), so the
    i-th state is the i-th command's. ``t_stamp``: the joint state answered. Per state:
    ``status`` (cycle status strings), ``answers`` (False: the watchdog's stop),
    ``desired_stamp_ns`` (the desired sample used, 0: none), ``desired_twist_stamp_ns`` (the
    sample whose twist was carried, 0: none), ``desired_twist_rate_from_ns`` (the sample the
    twist rate is against, 0: no rate), ``desired_carry`` (s), ``desired_p`` (N, 3) m and
    ``desired_quat`` (N, 4) x y z w (NaN: the law did not run), ``desired_twist`` (N, 6) m/s,
    rad/s, ``desired_twist_rate`` (N, 6) m/s^2, rad/s^2, ``ep`` (N, 3) m, ``eo`` (N, 3) rad
    (NaN: not run), ``command`` (N, 6) rad/s, ``velocity_scale``, ``sigma_min``, ``damping`` (N,),
    ``acceleration_limited`` and ``orientation_damped`` (N,) bool; base frame.
    """

    status: NDArray[np.str_]
    answers: NDArray[np.bool_]
    desired_stamp_ns: Nanoseconds
    desired_twist_stamp_ns: Nanoseconds
    desired_twist_rate_from_ns: Nanoseconds
    desired_carry: Array
    desired_p: Array
    desired_quat: Array
    desired_twist: Array
    desired_twist_rate: Array
    ep: Array
    eo: Array
    command: Array
    velocity_scale: Array
    sigma_min: Array
    damping: Array
    acceleration_limited: NDArray[np.bool_]
    orientation_damped: NDArray[np.bool_]

    @property
    def law_ran(self) -> NDArray[np.bool_]:
        """Bool per state: eq 52 ran (its errors and desired pose are finite)."""
        ran: NDArray[np.bool_] = np.all(np.isfinite(np.hstack([self.ep, self.eo])), axis=1)
        return ran


@dataclass(frozen=True)
class Commands(LoggedSeries):
    """forward_velocity_controller/commands: ``qd`` (N, 6) rad/s; no header, log times only.

    In log order (= the publisher's order); ``malformed``: messages without 6 values, left out.
    """

    qd: Array
    malformed: int = 0


@dataclass(frozen=True)
class PlannedPath:
    """A nav_msgs/Path of planned_path: ``p`` (M, 3), ``R`` (M, 3, 3), ``t_stamp`` (M,).

    ``t_log_ns`` (ns since the epoch) and ``t_stamp_ns`` (M,) int64: the same times exactly.
    """

    t_log: float
    t_stamp: Array
    p: Array
    R: Array
    t_log_ns: int = 0
    t_stamp_ns: Nanoseconds = field(default_factory=_no_ns)


@dataclass(frozen=True)
class DiagnosticRecord:
    """One status of a /diagnostics message (``values``: its key-value pairs).

    ``t_log_ns``: its log time, ns since the epoch; ``t_stamp_ns``: the DiagnosticArray's
    header stamp (the publisher's clock when it published), ns since the epoch.
    """

    t_log: float
    name: str
    level: int
    message: str
    values: dict[str, str] = field(default_factory=dict)
    t_log_ns: int = 0
    t_stamp_ns: int = 0
    hardware_id: str = ''


@dataclass
class BagData:
    """Everything the analysis uses from a bag (see module docstring for the time origin).

    Attributes:
        path: the bag folder.
        t0_ns: the first log time, ns since the epoch: the origin of every float time.
        duration: s from the first to the last log time.
        topics: every topic read, by name relative to the namespace.
        joint_states, commands, desired_pose, desired_twist, tcp_pose, goal_pose,
            controller_state: the series of the topics of those names (None: not in the bag,
            no message, or of another type).
        diagnostics: every status of the graph's nodes (those of other namespaces are left
            out: /diagnostics is ROS-wide) and of other systems, in log order.
        warnings: what was skipped or malformed, one line each.
        planned_paths: every planned_path message with poses, in log order.
        namespace: the graph's namespace ('' : the root), given or found from the topics.
        tf_prefix: the arm's prefix of its joint names, given or found in the bag; the
            joint states are read by the prefixed names.
    """

    path: Path
    t0_ns: int
    duration: float
    topics: dict[str, TopicInfo] = field(default_factory=dict)
    joint_states: JointStates | None = None
    commands: Commands | None = None
    desired_pose: PoseSeries | None = None
    desired_twist: TwistSeries | None = None
    tcp_pose: PoseSeries | None = None
    goal_pose: PoseSeries | None = None
    controller_state: ControllerStates | None = None
    diagnostics: list[DiagnosticRecord] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    planned_paths: list[PlannedPath] = field(default_factory=list)
    namespace: str = ''
    tf_prefix: str = ''

    @property
    def tracking_error(self) -> TwistSeries | None:
        """The controller's own ep and eo where its law ran (None: no controller_state).

        ``linear``: ep (m), ``angular``: eo (rad), stamped with the joint state answered, in
        log order.
        """
        cs = self.controller_state
        if cs is None:
            return None
        ran = cs.law_ran
        return TwistSeries(cs.t_log[ran], cs.t_stamp[ran], cs.ep[ran], cs.eo[ran],
                           t_log_ns=cs.t_log_ns[ran], t_stamp_ns=cs.t_stamp_ns[ran])

    @property
    def planned_path(self) -> PlannedPath | None:
        """The last planned path of :attr:`planned_paths` (the plan in force at the end)."""
        return self.planned_paths[-1] if self.planned_paths else None


def rotations_from_quaternions(quat_xyzw: Array) -> Array:
    """Return (N, 3, 3) rotation matrices of (N, 4) quaternions (x, y, z, w), normalized first.

    Raises:
        BagReadError: a quaternion has zero or non-finite norm.
    """
    qa = np.asarray(quat_xyzw, dtype=np.float64).reshape(-1, 4)
    norm = np.linalg.norm(qa, axis=1)
    if not np.all(np.isfinite(norm)) or np.any(norm < 1e-9):
        raise BagReadError('a pose has a zero or non-finite quaternion')
    R: Array = rotations_from_unit_quaternions(qa / norm[:, None])
    return R


def _seconds(ns: Any, t0: int) -> Array:
    """Float seconds since ``t0`` (ns) of integer ns times."""
    out: Array = (np.asarray(ns, dtype=np.int64) - t0).astype(np.float64) * 1e-9
    return out


def _time_ns(time: Any) -> int:
    return stamp_to_ns(time.sec, time.nanosec)


def _stamp_ns(header: Any) -> int:
    return _time_ns(header.stamp)


def _pose_series(rows: list[tuple[int, Any]], t0: int) -> PoseSeries:
    t_log = np.array([t for t, _ in rows], dtype=np.int64)
    stamps = np.array([_stamp_ns(m.header) for _, m in rows], dtype=np.int64)
    p = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z] for _, m in rows])
    quat = np.array([[m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
                      m.pose.orientation.w] for _, m in rows])
    return PoseSeries(_seconds(t_log, t0), _seconds(stamps, t0), p.reshape(-1, 3),
                      quat.reshape(-1, 4), rotations_from_quaternions(quat),
                      rows[0][1].header.frame_id if rows else '', t_log_ns=t_log,
                      t_stamp_ns=stamps)


def _twist_series(rows: list[tuple[int, Any]], t0: int) -> TwistSeries:
    t_log = np.array([t for t, _ in rows], dtype=np.int64)
    stamps = np.array([_stamp_ns(m.header) for _, m in rows], dtype=np.int64)
    lin = np.array([[m.twist.linear.x, m.twist.linear.y, m.twist.linear.z] for _, m in rows])
    ang = np.array([[m.twist.angular.x, m.twist.angular.y, m.twist.angular.z] for _, m in rows])
    return TwistSeries(_seconds(t_log, t0), _seconds(stamps, t0), lin.reshape(-1, 3),
                       ang.reshape(-1, 3), t_log_ns=t_log, t_stamp_ns=stamps)


def _controller_states(rows: list[tuple[int, Any]], t0: int) -> ControllerStates:
    msgs = [m for _, m in rows]
    t_log = np.array([t for t, _ in rows], dtype=np.int64)
    stamps = np.array([_stamp_ns(m.header) for m in msgs], dtype=np.int64)

    def vec(get: Any, width: int) -> Array:
        return np.array([get(m) for m in msgs], dtype=np.float64).reshape(-1, width)

    def flat(name: str, dtype: Any = np.float64) -> Any:
        return np.array([getattr(m, name) for m in msgs], dtype=dtype)

    def xyz(v: Any) -> list[float]:
        return [v.x, v.y, v.z]

    def stamp(name: str) -> Nanoseconds:
        return np.array([_time_ns(getattr(m, name)) for m in msgs], dtype=np.int64)

    return ControllerStates(
        _seconds(t_log, t0), _seconds(stamps, t0),
        np.array([m.status for m in msgs], dtype=np.str_), flat('answers_joint_state', bool),
        stamp('desired_stamp'), stamp('desired_twist_stamp'), stamp('desired_twist_rate_from'),
        flat('desired_carry'),
        vec(lambda m: xyz(m.desired_pose.position), 3),
        vec(lambda m: [*xyz(m.desired_pose.orientation), m.desired_pose.orientation.w], 4),
        vec(lambda m: xyz(m.desired_twist.linear) + xyz(m.desired_twist.angular), 6),
        vec(lambda m: xyz(m.desired_twist_rate.linear) + xyz(m.desired_twist_rate.angular), 6),
        vec(lambda m: xyz(m.position_error), 3), vec(lambda m: xyz(m.orientation_error), 3),
        vec(lambda m: list(m.command), 6), flat('velocity_scale'), flat('sigma_min'),
        flat('damping'), flat('acceleration_limited', bool), flat('orientation_damped', bool),
        t_log_ns=t_log, t_stamp_ns=stamps)


def _joint_states(rows: list[tuple[int, Any]], t0: int, warnings: list[str],
                  joint_names: tuple[str, ...]) -> JointStates:
    t_log, stamps, qs, qds = [], [], [], []
    bad = 0
    for t, m in rows:
        index = {n: i for i, n in enumerate(m.name)}
        pos = np.asarray(m.position, dtype=np.float64)
        vel = np.asarray(m.velocity, dtype=np.float64)
        try:
            idx = [index[n] for n in joint_names]
            q = pos[idx]
        except (KeyError, IndexError):
            bad += 1
            continue
        qd = vel[idx] if len(vel) == len(m.name) else np.full(6, np.nan)
        t_log.append(t)
        stamps.append(_stamp_ns(m.header))
        qs.append(q)
        qds.append(qd)
    if bad:
        warnings.append(f'{bad} joint_states messages lack a joint of {list(joint_names)} and '
                        'were skipped')
    log_ns, stamp_ns = np.array(t_log, dtype=np.int64), np.array(stamps, dtype=np.int64)
    return JointStates(_seconds(log_ns, t0), _seconds(stamp_ns, t0),
                       np.array(qs).reshape(-1, 6), np.array(qds).reshape(-1, 6),
                       t_log_ns=log_ns, t_stamp_ns=stamp_ns)


def read_bag(path: str | Path, namespace: str = '', tf_prefix: str | None = None) -> BagData:
    """Read a bag of the UR10 graph into numpy time series.

    Args:
        path: the bag folder (rosbag2, MCAP or sqlite3 storage).
        namespace: namespace of the graph in the bag (``'/ns'``); '': the namespace of the
            only graph whose topics the bag holds (the root graph when there are several,
            with a warning). Only the topics and the /diagnostics statuses of that
            namespace's nodes are read as the graph's.
        tf_prefix: the arm's prefix of its joint names (``'arm1_'``); None: found in the bag
            (see :func:`_bag_tf_prefix`).

    Returns:
        A :class:`BagData`; series of topics absent from the bag are None.

    Raises:
        BagReadError: the bag cannot be opened or a message cannot be decoded.
    """
    bag_path = Path(path)
    try:
        reader = AnyReader([bag_path], default_typestore=get_typestore(Stores.ROS2_JAZZY))
        reader.open()
    except Exception as err:  # rosbags raises several error classes (AnyReaderError, ...)
        raise BagReadError(f'cannot open bag {bag_path}: {err}') from err
    notes: list[str] = []
    if namespace and not namespace.startswith('/'):
        namespace = '/' + namespace
    namespace = namespace.rstrip('/')
    if not namespace:
        namespace = _graph_namespace([c.topic for c in reader.connections], notes)
    try:
        chosen: dict[str, Any] = {}
        for conn in reader.connections:
            rel = relative_name(conn.topic, namespace)
            if namespace and not conn.topic.startswith(namespace + '/'):
                rel = conn.topic  # not the graph's (the root's, or another namespace's)
            if namespace and rel.startswith('/') and rel != DIAGNOSTICS:
                continue
            if rel not in DEFAULT_TOPIC_TYPES:
                rel = conn.topic
            if rel in chosen and chosen[rel].msgcount >= conn.msgcount:
                continue
            chosen[rel] = conn
        t0 = int(reader.start_time) if reader.message_count else 0
        data = BagData(bag_path, t0, max(0, reader.end_time - reader.start_time) * 1e-9
                       if reader.message_count else 0.0, namespace=namespace)
        data.warnings.extend(notes)
        rows: dict[str, list[tuple[int, Any]]] = {rel: [] for rel in chosen}
        times: dict[str, list[int]] = {rel: [] for rel in chosen}
        by_id = {conn.id: rel for rel, conn in chosen.items()}
        decode = {rel for rel, conn in chosen.items()
                  if DEFAULT_TOPIC_TYPES.get(rel) == conn.msgtype}
        for conn, timestamp, raw in reader.messages(connections=list(chosen.values())):
            rel = by_id[conn.id]
            times[rel].append(timestamp)
            if rel in decode:
                try:
                    rows[rel].append((timestamp, reader.deserialize(raw, conn.msgtype)))
                except Exception as err:  # rosbags raises several deserialization errors
                    raise BagReadError(f'{conn.topic}: cannot decode a message: {err}') from err
    finally:
        reader.close()
    for rel, conn in chosen.items():
        qos = tuple(getattr(conn.ext, 'offered_qos_profiles', ()) or ())
        log_ns = np.array(times[rel], dtype=np.int64)
        data.topics[rel] = TopicInfo(conn.topic, conn.msgtype, len(times[rel]),
                                     _seconds(log_ns, t0), qos, log_ns)
        if rel in DEFAULT_TOPIC_TYPES and rel not in decode:
            data.warnings.append(f'{conn.topic} has type {conn.msgtype}, skipped')

    def has(rel: str) -> bool:
        return rel in decode and len(rows[rel]) > 0

    if has(DIAGNOSTICS):
        others: set[str] = set()
        for t, msg in rows[DIAGNOSTICS]:
            for st in msg.status:
                ns = status_namespace(st.name)
                if ns is not None and ns != namespace:
                    others.add(ns or '/')  # another graph's node (the topic is ROS-wide)
                    continue
                level = st.level if isinstance(st.level, int) else int.from_bytes(st.level,
                                                                                  'little')
                data.diagnostics.append(DiagnosticRecord(
                    (t - t0) * 1e-9, st.name, int(level), st.message,
                    {kv.key: kv.value for kv in st.values}, int(t), _stamp_ns(msg.header),
                    st.hardware_id))
        if others:
            listed = ', '.join(sorted(others))
            data.warnings.append(f'/diagnostics holds statuses of other namespaces too '
                                 f"({listed}): only those of {namespace or '/'} are read "
                                 '(--namespace chooses)')
    js_rows = rows[JOINT_STATES] if has(JOINT_STATES) else []
    if tf_prefix is None:
        tf_prefix = _bag_tf_prefix(js_rows, data.diagnostics, bag_path)
    try:
        data.tf_prefix = check_tf_prefix(tf_prefix)
    except KinematicsError as err:
        raise BagReadError(f'tf_prefix: {err}') from err
    if js_rows:
        data.joint_states = _joint_states(js_rows, t0, data.warnings,
                                          prefixed_joint_names(data.tf_prefix))
    if has(COMMANDS):
        ok = [(t, m) for t, m in rows[COMMANDS] if len(m.data) == 6]
        cmd = np.array([m.data for _, m in ok], dtype=np.float64).reshape(-1, 6)
        cmd_ns = np.array([t for t, _ in ok], dtype=np.int64)
        data.commands = Commands(_seconds(cmd_ns, t0), cmd, len(rows[COMMANDS]) - len(ok),
                                 t_log_ns=cmd_ns)
        if data.commands.malformed:
            data.warnings.append(f'{data.commands.malformed} commands do not have 6 values')
    for rel, attr in ((DESIRED_POSE, 'desired_pose'), (TCP_POSE, 'tcp_pose'),
                      (GOAL_POSE, 'goal_pose')):
        if has(rel):
            setattr(data, attr, _pose_series(rows[rel], t0))
    if has(DESIRED_TWIST):
        data.desired_twist = _twist_series(rows[DESIRED_TWIST], t0)
    if has(CONTROLLER_STATE):
        data.controller_state = _controller_states(rows[CONTROLLER_STATE], t0)
    if has(PLANNED_PATH):
        for t_path, msg in rows[PLANNED_PATH]:
            poses = [(0, ps) for ps in msg.poses]
            if poses:
                series = _pose_series(poses, t0)
                data.planned_paths.append(PlannedPath(
                    (t_path - t0) * 1e-9, series.t_stamp, series.p, series.R, int(t_path),
                    series.t_stamp_ns))
    return data


def _bag_tf_prefix(js_rows: list[tuple[int, Any]], diagnostics: list[DiagnosticRecord],
                   bag_path: Path) -> str:
    """The arm's tf_prefix a bag was recorded with.

    The prefix of the first joint state's names (what the arm published), else the
    ``tf_prefix`` its nodes report on /diagnostics, else the recorder's (metadata.yaml
    custom_data), else ''.
    """
    for _, msg in js_rows[:1]:
        found = tf_prefix_of_joint_names(list(msg.name))
        if found is not None:
            return found
    for record in reversed(diagnostics):
        if 'tf_prefix' in record.values and status_node_name(record.name) in LOOP_NODES:
            return record.values['tf_prefix']
    try:
        meta = yaml.safe_load((bag_path / 'metadata.yaml').read_text())
        custom = meta['rosbag2_bagfile_information'].get('custom_data') or {}
        return str(custom.get(TF_PREFIX_KEY, ''))
    except (OSError, yaml.YAMLError, KeyError, TypeError, AttributeError):
        return ''


def _graph_namespace(topics: list[str], notes: list[str]) -> str:
    """The namespace of the graph whose loop topics a bag holds ('' : the root).

    A bag of one namespaced graph is read as that namespace; one that holds several says so
    in ``notes`` and is read as the root graph if it has one, else the first namespace.
    """
    loop = [rel for rel in DEFAULT_TOPIC_TYPES if not rel.startswith('/')]
    spaces: set[str] = set()
    for topic in topics:
        for rel in loop:
            if topic.endswith('/' + rel):
                spaces.add(topic[:-len(rel) - 1])
    if len(spaces) <= 1:
        return next(iter(spaces), '')
    chosen = '' if '' in spaces else sorted(spaces)[0]
    notes.append(f'the bag holds the graphs of several namespaces '
                 f"({', '.join(sorted(x or '/' for x in spaces))}): reading {chosen or '/'} "
                 '(--namespace chooses)')
    return chosen

"""Synthetic UR10 bags with known errors, written with rosbags (shared by the analysis tests)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

from ur10_analysis.own_types import CONTROLLER_STATE_MESSAGE, register_own_types
from ur10_kinematics import (
    forward_kinematics,
    get_model,
    JOINT_NAMES,
    quaternion_from_rotation,
    rotation_from_axis_angle,
)

T0_NS = 1_700_000_000_000_000_000


@dataclass
class Scenario:
    """Ground truth of a synthetic run."""

    t: np.ndarray                 # joint_states stamps, s since T0
    q: np.ndarray                 # (N, 6)
    pos_offset: np.ndarray        # (N, 3) injected p_des - p_act
    angle: np.ndarray             # (N,) injected rotation angle of R_act^T R_des
    cmd_t: list = field(default_factory=list)       # command log times, s
    cmd_latency: list = field(default_factory=list)  # s
    saturated_time: float = 0.0
    n_saturated: int = 0
    tcp_t: np.ndarray | None = None
    n_intervals: int = 0
    n_exactly_one: int = 0


def make_scenario(duration: float = 4.0, rate: float = 200.0) -> Scenario:
    n = int(round(duration * rate)) + 1
    t = np.arange(n) / rate
    s = t / duration
    q = np.column_stack([0.3 + 0.5 * s, -0.8 + 0.2 * np.sin(np.pi * s), 1.2 - 0.3 * s,
                         -0.5 + 0.1 * s, 0.5 - 1.0 * s, 0.4 + 0.2 * s])
    pos_offset = np.column_stack([0.01 * s, -0.004 * s, np.zeros(n)])
    angle = 0.05 * np.sin(np.pi * s) + 0.001
    return Scenario(t, q, pos_offset, angle)


def _stamp(typestore, t_s: float):
    Time = typestore.types['builtin_interfaces/msg/Time']
    ns = T0_NS + int(round(t_s * 1e9))
    return Time(sec=ns // 10**9, nanosec=ns % 10**9)


def _pose_msg(ts, t_s, T):
    Header = ts.types['std_msgs/msg/Header']
    PoseStamped = ts.types['geometry_msgs/msg/PoseStamped']
    Pose = ts.types['geometry_msgs/msg/Pose']
    Point = ts.types['geometry_msgs/msg/Point']
    Quat = ts.types['geometry_msgs/msg/Quaternion']
    qx, qy, qz, qw = quaternion_from_rotation(T[:3, :3])
    return PoseStamped(header=Header(stamp=_stamp(ts, t_s), frame_id='base_link'),
                       pose=Pose(position=Point(x=T[0, 3], y=T[1, 3], z=T[2, 3]),
                                 orientation=Quat(x=qx, y=qy, z=qz, w=qw)))


def write_bag(path: Path, sc: Scenario, model: str = 'report',
              with_controller_state=False, with_tcp_pose=True, namespace: str = '',
              other_statuses: tuple[tuple[str, str], ...] = (), tf_prefix: str = '',
              diag_tf_prefix: str | None = None) -> Path:
    """Write the scenario: joint_states, desired_pose (= actual + known error), commands,
    tcp_pose (with a known gap), planned_path, diagnostics."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    JointState = ts.types['sensor_msgs/msg/JointState']
    Header = ts.types['std_msgs/msg/Header']
    F64 = ts.types['std_msgs/msg/Float64MultiArray']
    Layout = ts.types['std_msgs/msg/MultiArrayLayout']
    Twist = ts.types['geometry_msgs/msg/Twist']
    Accel = ts.types['geometry_msgs/msg/Accel']
    Vector3 = ts.types['geometry_msgs/msg/Vector3']
    PathMsg = ts.types['nav_msgs/msg/Path']
    DiagArray = ts.types['diagnostic_msgs/msg/DiagnosticArray']
    DiagStatus = ts.types['diagnostic_msgs/msg/DiagnosticStatus']
    KeyValue = ts.types['diagnostic_msgs/msg/KeyValue']
    dh = get_model(model)
    T_act = forward_kinematics(sc.q, model)
    n = len(sc.t)
    msgs = []  # (log_time_s, topic, msgtype, msg)
    ns = namespace.rstrip('/')

    def add(t_log, topic, typ, msg):
        msgs.append((t_log, topic if topic.startswith('/diagnostics') else f'{ns}/{topic}',
                     typ, msg))

    order = [5, 3, 0, 1, 4, 2]  # joint_states in a scrambled joint order
    qd = np.gradient(sc.q, sc.t, axis=0)
    for i in range(n):
        js = JointState(header=Header(stamp=_stamp(ts, sc.t[i]), frame_id=''),
                        name=[tf_prefix + JOINT_NAMES[k] for k in order],
                        position=np.array([sc.q[i, k] for k in order]),
                        velocity=np.array([qd[i, k] for k in order]),
                        effort=np.array([], dtype=np.float64))
        add(sc.t[i] + 0.001, 'joint_states', 'sensor_msgs/msg/JointState', js)
        # desired = actual with the injected error: p_des = p_act + offset,
        # R_des = R_act Rot(u, angle) (so R_act^T R_des has exactly that angle)
        T_des = T_act[i].copy()
        T_des[:3, 3] += sc.pos_offset[i]
        T_des[:3, :3] = T_act[i][:3, :3] @ rotation_from_axis_angle(
            np.array([1.0, 2.0, 2.0]) / 3.0, sc.angle[i])
        add(sc.t[i] + 0.0015, 'desired_pose', 'geometry_msgs/msg/PoseStamped',
            _pose_msg(ts, sc.t[i], T_des))
    # commands: one per joint_states, latency 2..5 ms, one missing, one doubled
    qd_max = dh.velocity_limits
    sat_idx = set(range(100, 150))
    cmd_i = []
    for i in range(n):
        if i == 100 + 7:
            continue
        lat = 0.002 + 0.001 * (i % 4)
        lat_list = [lat] + ([0.0055] if i == 200 else [])
        for lat_k in lat_list:
            v = np.full(6, 0.1)
            if i in sat_idx and lat_k == lat:
                v[2] = -qd_max[2]
            add(sc.t[i] + lat_k, 'forward_velocity_controller/commands',
                'std_msgs/msg/Float64MultiArray', F64(layout=Layout(dim=[], data_offset=0),
                                                      data=v))
            sc.cmd_t.append(sc.t[i] + lat_k)
            cmd_i.append(i)
            sc.cmd_latency.append(lat_k)
    # commands 100..149 saturate (107 has none): each lasts until the next command, so
    # together from the command of 100 to the command of 150
    t_cmd = dict(zip(cmd_i, sc.cmd_t))
    sc.saturated_time = t_cmd[150] - t_cmd[100]
    sc.n_saturated = len(sat_idx - {107})
    sc.n_intervals = n - 1
    sc.n_exactly_one = n - 1 - 2
    if with_tcp_pose:
        keep = [i for i in range(n) if not (400 <= i < 460)]
        sc.tcp_t = sc.t[keep] + 0.002
        for i in keep:
            add(sc.t[i] + 0.002, 'tcp_pose', 'geometry_msgs/msg/PoseStamped',
                _pose_msg(ts, sc.t[i], T_act[i]))
    if with_controller_state:
        assert CONTROLLER_STATE_MESSAGE in register_own_types(ts), 'ur10_msgs is not installed'
        State = ts.types[CONTROLLER_STATE_MESSAGE]
        nan = float('nan')
        for i in range(n + 1):
            # The last one is the watchdog's stop: no joint state answered, no law run.
            k, stop = min(i, n - 1), i == n
            ep = np.full(3, nan) if stop else sc.pos_offset[k]
            eo = np.full(3, nan) if stop else np.array([0.0, 0.0, sc.angle[k]])
            msg = State(
                header=Header(stamp=_stamp(ts, sc.t[k]), frame_id='base_link'),
                status='input_stale' if stop else 'ok', answers_joint_state=not stop,
                desired_stamp=_stamp(ts, sc.t[k]), desired_twist_stamp=_stamp(ts, sc.t[k]),
                desired_twist_rate_from=_stamp(ts, sc.t[max(k - 1, 0)]), desired_carry=0.0,
                desired_pose=_pose_msg(ts, sc.t[k], T_act[k]).pose,
                desired_twist=Twist(linear=Vector3(x=0.0, y=0.0, z=0.0),
                                    angular=Vector3(x=0.0, y=0.0, z=0.0)),
                desired_twist_rate=Accel(linear=Vector3(x=0.0, y=0.0, z=0.0),
                                         angular=Vector3(x=0.0, y=0.0, z=0.0)),
                position_error=Vector3(x=ep[0], y=ep[1], z=ep[2]),
                orientation_error=Vector3(x=eo[0], y=eo[1], z=eo[2]),
                command=np.zeros(6) if stop else np.full(6, 0.1), velocity_scale=1.0,
                sigma_min=0.1, damping=0.0, acceleration_limited=False,
                orientation_damped=False)
            add(sc.t[k] + 0.0025 + 0.5 * stop, 'controller_node/controller_state',
                CONTROLLER_STATE_MESSAGE, msg)
    path_msg = PathMsg(header=Header(stamp=_stamp(ts, 0.0), frame_id='base_link'),
                       poses=[_pose_msg(ts, sc.t[i], T_act[i]) for i in range(0, n, 50)])
    add(0.0, 'planned_path', 'nav_msgs/msg/Path', path_msg)
    for k in range(int(sc.t[-1])):
        d = DiagArray(header=Header(stamp=_stamp(ts, float(k)), frame_id=''),
                      status=[DiagStatus(level=0, name=f'{ns}/sim_node: simulator', message='ok',
                                         hardware_id='ur10',
                                         values=[KeyValue(key='model', value='report')] + (
                                             [] if diag_tf_prefix is None else
                                             [KeyValue(key='tf_prefix',
                                                       value=diag_tf_prefix)]))]
                      + [DiagStatus(level=0, name=f'{other}/sim_node: simulator', message='ok',
                                    hardware_id='ur10', values=[KeyValue(key='model',
                                                                         value=other_model)])
                         for other, other_model in other_statuses])
        add(float(k) + 0.0001, '/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', d)
    msgs.sort(key=lambda m: m[0])
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    conns = {}
    try:
        for t_log, topic, typ, msg in msgs:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, typ, typestore=ts)
            writer.write(conns[topic], T0_NS + int(round(t_log * 1e9)),
                         ts.serialize_cdr(msg, typ))
    finally:
        writer.close()
    return path

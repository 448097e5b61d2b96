"""Shared by the graph tests of this package: node processes, their logs, the bag they record.

Imported by test modules of this directory (``sys.path`` entry, as ur10_analysis does for its
synthetic bags). Every process is started in a process group of its own and stopped by that
group id, nothing else.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
import os
from pathlib import Path
import re
import signal
import subprocess
import threading
import time
from typing import Any

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores
from scipy.spatial.transform import Rotation, Slerp

from ur10_bringup.scenario import load_scenario
from ur10_kinematics import forward_kinematics, JOINT_NAMES
from ur10_ros.topics import status_node_name

WS = Path(__file__).resolve().parents[3]
INSTALL = WS / 'install'
SCENARIO = WS / 'src' / 'ur10_bringup' / 'config' / 'scenarios' / 'report_4_3.yaml'
SCENARIO_MODEL = str(load_scenario(SCENARIO).model.name)
"""Joint convention of the scenario's joint states (its nodes' ``model``)."""
EXES = {exe: INSTALL / pkg / 'lib' / pkg / exe for pkg, exe in [
    ('ur10_sim', 'sim_node'), ('ur10_controller', 'controller_node'),
    ('ur10_planner', 'planner_node'), ('ur10_analysis', 'recorder_node'),
    ('ur10_analysis', 'salvage_bag')]}

LOG_LINE = re.compile(r'\[(\d+\.\d+)\] \[(\w+)\]: (.*)')
TS = get_typestore(Stores.ROS2_JAZZY)


def loop_priority() -> list[str]:
    """``nice -n -10`` for the loop nodes when allowed (as run_graph.sh does), else nothing."""
    try:
        got = subprocess.run(['nice', '-n', '-10', 'nice'], capture_output=True, text=True,
                             timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return []
    if got.returncode != 0 or not got.stdout.strip().lstrip('-').isdigit():
        return []
    return ['nice', '-n', '-10'] if int(got.stdout) < os.nice(0) else []


# ---------------------------------------------------------------------------------------------
# Processes


@dataclass
class Proc:
    """One node process, in a process group of its own, output into its log file."""

    name: str
    popen: subprocess.Popen[bytes]
    log: Path
    started: float  # wall time, s
    code: int | None = None

    def text(self) -> str:
        return self.log.read_text(errors='replace') if self.log.exists() else ''

    def alive(self) -> bool:
        return self.popen.poll() is None

    def line_time(self, needle: str) -> float | None:
        """Wall time (s) of the first log line of this node whose message contains needle."""
        for line in self.text().splitlines():
            m = LOG_LINE.search(line)
            if m and needle in m.group(3):
                return float(m.group(1))
        return None


class Graph:
    """The processes this module started, their logs, and the times of the faults."""

    def __init__(self, out: Path, env: dict[str, str]) -> None:
        self.out = out
        (out / 'logs').mkdir(parents=True)
        self.env = env
        self.nice = loop_priority()
        self.procs: list[Proc] = []
        self.events: dict[str, float] = {}

    def start(self, exe: str, *ros_args: str, params: Path = SCENARIO) -> Proc:
        assert EXES[exe].exists(), f'{EXES[exe]} missing: build the workspace (ur10_env)'
        n = sum(p.name == exe for p in self.procs)
        log = self.out / 'logs' / f'{exe}.{n}.log'
        prio = self.nice if exe in ('sim_node', 'controller_node', 'planner_node') else []
        cmd = [*prio, str(EXES[exe]), '--ros-args', '--params-file', str(params), *ros_args]
        with open(log, 'wb') as f:
            popen = subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT, env=self.env,
                                     start_new_session=True)
        proc = Proc(exe, popen, log, time.time())
        self.procs.append(proc)
        return proc

    def wait_log(self, proc: Proc, needle: str, timeout: float = 30.0,
                 watch: Proc | None = None) -> float:
        """Wait for a log line of ``watch`` (default proc) containing needle; its wall time."""
        source = watch or proc
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            t = source.line_time(needle)
            if t is not None:
                return t
            for p in (proc, source):
                assert p.alive(), f'{p.name} exited ({p.popen.returncode}):\n{p.text()}'
            time.sleep(0.05)
        pytest.fail(f'no {needle!r} in the log of {source.name} within {timeout} s:\n'
                    f'{source.text()}')

    def signal(self, proc: Proc, sig: int, timeout: float = 20.0) -> float:
        """Send sig to the process group of proc, wait for its exit; the wall time of the send."""
        assert proc.alive(), f'{proc.name} is not running:\n{proc.text()}'
        t = time.time()
        os.killpg(proc.popen.pid, sig)
        try:
            proc.code = proc.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.popen.pid, signal.SIGKILL)
            proc.code = proc.popen.wait(timeout=10)
            pytest.fail(f'{proc.name} ignored {signal.Signals(sig).name} for {timeout} s')
        return t

    def cleanup(self) -> None:
        """SIGINT every process group still running, SIGKILL what is left after 10 s."""
        stop_process_groups(self.procs)


def stop_process_groups(procs: Iterable[Any], grace: float = 10.0) -> None:
    """SIGINT the process group of every proc still running, SIGKILL what is left after
    ``grace`` seconds; each proc has ``alive()``, ``popen`` (the group leader) and ``code``."""
    running = [p for p in procs if p.alive()]
    for p in running:
        try:
            os.killpg(p.popen.pid, signal.SIGINT)
        except ProcessLookupError:
            pass
    deadline = time.monotonic() + grace
    for p in running:
        try:
            p.code = p.popen.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            try:
                os.killpg(p.popen.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            p.code = p.popen.wait(timeout=10)


class ContextNode:
    """An rclpy node in a context of its own on ``domain`` (localhost discovery by the
    environment), spun by a thread once :meth:`start` is called (after its subscriptions are
    made): a test's probe that leaves the global context alone."""

    def __init__(self, name: str, domain: int) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        self._rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)

    def start(self) -> None:
        """Start spinning the node in its thread."""
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        """Stop the thread, destroy the node, shut the context down."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)


class JointStateProbe:
    """A subscriber to joint_states in this process (own rclpy context), spun by a thread."""

    def __init__(self, domain: int) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        self._rclpy = rclpy
        self._saved = {k: os.environ.get(k)
                       for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')}
        os.environ['ROS_DOMAIN_ID'] = str(domain)
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node('fault_probe', context=self.context)
        self.last: Any = None
        self.count = 0
        self.node.create_subscription(
            JointState, 'joint_states', self._on_joint_state,
            QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _on_joint_state(self, msg: Any) -> None:
        self.last = msg
        self.count += 1

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception:  # noqa: BLE001 - shutdown races end the spin
            pass

    def wait_for_messages(self, n: int, timeout: float = 20.0) -> None:
        deadline = time.monotonic() + timeout
        while self.count < n and time.monotonic() < deadline:
            time.sleep(0.02)
        assert self.count >= n, f'probe got {self.count} joint_states in {timeout} s'

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=2.0)
        self._thread.join(timeout=5.0)
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)
        for k, v in self._saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


# ---------------------------------------------------------------------------------------------
# The recorded run


@dataclass
class Bag:
    """The main bag, deserialized: log times (s, recorder clock = wall clock), stamps (s)."""

    js_log: np.ndarray
    js_t: np.ndarray
    js_q: np.ndarray  # (N, 6) rad, JOINT_NAMES order (mapped by name)
    js_qd: np.ndarray
    cmd_log: np.ndarray
    cmd: np.ndarray  # (M, 6) rad/s
    des_log: np.ndarray
    des_t: np.ndarray
    des_p: np.ndarray
    des_quat: np.ndarray  # (x, y, z, w)
    tw_t: np.ndarray
    tw: np.ndarray  # (K, 6) [v; w]
    err_log: np.ndarray
    err_t: np.ndarray
    err: np.ndarray  # (K, 6) [ep; eo]
    tcp: np.ndarray  # (K, 7) position + quaternion
    # (log time, name, message, values, stamp: the publisher's clock at publishing), s
    diag: list[tuple[float, str, str, dict[str, str], float]] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)


def read_bag(path: Path) -> Bag:
    cols: dict[str, list[Any]] = {k: [] for k in (
        'js_log', 'js_t', 'js_q', 'js_qd', 'cmd_log', 'cmd', 'des_log', 'des_t', 'des_p',
        'des_quat', 'tw_t', 'tw', 'err_log', 'err_t', 'err', 'tcp')}
    diag: list[tuple[float, str, str, dict[str, str], float]] = []
    counts: dict[str, int] = {}

    def t(stamp: Any) -> float:
        return float(stamp.sec) + 1e-9 * float(stamp.nanosec)

    with AnyReader([path], default_typestore=TS) as r:
        for conn, t_log, raw in r.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic in ('/planned_path',):
                continue
            msg = r.deserialize(raw, conn.msgtype)
            log = t_log * 1e-9
            if conn.topic == '/joint_states':
                idx = [list(msg.name).index(n) for n in JOINT_NAMES]
                cols['js_log'].append(log)
                cols['js_t'].append(t(msg.header.stamp))
                cols['js_q'].append(np.asarray(msg.position)[idx])
                cols['js_qd'].append(np.asarray(msg.velocity)[idx])
            elif conn.topic == '/forward_velocity_controller/commands':
                cols['cmd_log'].append(log)
                cols['cmd'].append(np.asarray(msg.data, dtype=float))
            elif conn.topic == '/desired_pose':
                p, o = msg.pose.position, msg.pose.orientation
                cols['des_log'].append(log)
                cols['des_t'].append(t(msg.header.stamp))
                cols['des_p'].append([p.x, p.y, p.z])
                cols['des_quat'].append([o.x, o.y, o.z, o.w])
            elif conn.topic == '/desired_twist':
                v, w = msg.twist.linear, msg.twist.angular
                cols['tw_t'].append(t(msg.header.stamp))
                cols['tw'].append([v.x, v.y, v.z, w.x, w.y, w.z])
            elif conn.topic == '/tracking_error':
                v, w = msg.twist.linear, msg.twist.angular
                cols['err_log'].append(log)
                cols['err_t'].append(t(msg.header.stamp))
                cols['err'].append([v.x, v.y, v.z, w.x, w.y, w.z])
            elif conn.topic == '/tcp_pose':
                p, o = msg.pose.position, msg.pose.orientation
                cols['tcp'].append([p.x, p.y, p.z, o.x, o.y, o.z, o.w])
            elif conn.topic == '/diagnostics':
                for s in msg.status:
                    diag.append((log, s.name, s.message, {kv.key: kv.value for kv in s.values},
                                 t(msg.header.stamp)))
    arrays = {k: np.array(v, dtype=float) for k, v in cols.items()}
    # Log order = reception order; the series that are sorted by stamp are sorted here.
    for keys in (('js_log', 'js_t', 'js_q', 'js_qd'), ('des_log', 'des_t', 'des_p', 'des_quat')):
        order = np.argsort(arrays[keys[1]], kind='stable')
        for k in keys:
            arrays[k] = arrays[k][order]
    order = np.argsort(arrays['tw_t'], kind='stable')
    arrays['tw_t'], arrays['tw'] = arrays['tw_t'][order], arrays['tw'][order]
    return Bag(**arrays, diag=sorted(diag, key=lambda d: d[0]), counts=counts)


# ---------------------------------------------------------------------------------------------
# Helpers on the bag


def desired_at(b: Bag, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Desired position (m) and rotation interpolated at the stamps t (inside the span)."""
    p = np.column_stack([np.interp(t, b.des_t, b.des_p[:, k]) for k in range(3)])
    R = Slerp(b.des_t, Rotation.from_quat(b.des_quat))(t).as_matrix()
    return p, R


def siciliano_eo(R_des: np.ndarray, R_act: np.ndarray) -> np.ndarray:
    """eo = 1/2 (n_e x n_d + s_e x s_d + a_e x a_d), rad, base axes; batch (N, 3, 3)."""
    return 0.5 * sum(np.cross(R_act[..., :, k], R_des[..., :, k]) for k in range(3))


def fk_tracking_error(b: Bag, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """|ep| (m), |eo| (rad) at the joint_states stamps in [t0, t1] (and in the desired span):
    FK of joint_states against desired_pose interpolated at the stamps."""
    inside = (b.js_t >= max(t0, b.des_t[0])) & (b.js_t <= min(t1, b.des_t[-1]))
    t = b.js_t[inside]
    T_act = forward_kinematics(b.js_q[inside], SCENARIO_MODEL)
    p_des, R_des = desired_at(b, t)
    ep = np.linalg.norm(p_des - T_act[:, :3, 3], axis=1)
    eo = np.linalg.norm(siciliano_eo(R_des, T_act[:, :3, :3]), axis=1)
    return t, ep, eo


def controller_status(b: Bag, t0: float, t1: float,
                      by_stamp: bool = False) -> list[tuple[float, str, str]]:
    """(time, status, message) of controller_node's /diagnostics with a time in [t0, t1], s.

    The time is the recorder's log time, or with ``by_stamp`` the message's stamp (the
    controller's clock when it published: free of the recorder's lag).
    """
    return [(stamp if by_stamp else t, v.get('status', ''), m)
            for t, name, m, v, stamp in b.diag
            if status_node_name(name) == 'controller_node'
            and t0 <= (stamp if by_stamp else t) <= t1]

"""Fault injection on the real node graph: nodes killed and restarted while the arm moves.

The issue: "Controller killed with SIGKILL mid-motion: the sim's velocity is zero within its
command timeout (measured from the bag); the controller restarted: it resumes tracking without
a jump. Planner killed: the controller holds the pose. Sim restarted: the controller waits and
resumes. Recorder killed: salvage recovers the bag up to about the last second."

One module fixture starts the installed executables (sim_node, controller_node, planner_node
with ``exit_when_done:=false``, recorder_node) with the scenario file report_4_3.yaml, each in
a process group of its own (ROS_DOMAIN_ID 230, discovery on localhost only), and performs the
faults in sequence on that one graph, in real time:

1. planner_node SIGKILLed 3 s into the motion X0 -> Xf; the controller holds; 7 s later the
   planner is started again (it starts from the actual pose and moves on to Xf: motion 2);
2. controller_node SIGKILLed 3 s into motion 2 and started again at once; it converges;
3. sim_node stopped with SIGINT, started again 1 s later at the last joint positions it
   published (read by a probe subscriber in this process);
4. the recorder is stopped with SIGINT (its bag is the measurement of 1-3); a second recorder
   records the still running graph for 5 s and is SIGKILLed; salvage_bag recovers its bag.

One behaviour the issue asks for is missing and is an xfail(strict=True) test: a restarted
controller resumes with a velocity step (no soft start; see its reason).

The tests then assert on the recorded bag (rosbags AnyReader), printing the measured numbers
(``pytest -s``). Everything the fixture started is stopped in a finally (SIGINT to the
process group, SIGKILL after a timeout), by process group id, nothing else.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
import json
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
import yaml

from ur10_controller.control_law import ControllerConfig, pose_control_law
from ur10_kinematics import forward_kinematics, geometric_jacobian, get_model, JOINT_NAMES

WS = Path(__file__).resolve().parents[3]
INSTALL = WS / 'install'
SCENARIO = WS / 'src' / 'ur10_bringup' / 'config' / 'scenarios' / 'report_4_3.yaml'
EXES = {exe: INSTALL / pkg / 'lib' / pkg / exe for pkg, exe in [
    ('ur10_kinematics', 'sim_node'), ('ur10_controller', 'controller_node'),
    ('ur10_planner', 'planner_node'), ('ur10_analysis', 'recorder_node'),
    ('ur10_analysis', 'salvage_bag')]}
DOMAIN = 230
"""This module's DDS domain (230..232 are reserved for it; the one shared graph uses 230)."""

RATE_HZ = 500.0
COMMAND_TIMEOUT = 0.1  # s, sim_node in report_4_3.yaml
DESIRED_TIMEOUT = 0.1  # s, controller_node in report_4_3.yaml
KP, KO = 0.5, 1.0  # 1/s, controller_node in report_4_3.yaml
SCHEDULING_MARGIN = 0.05  # s
VMAX = get_model('report').velocity_limits  # rad/s

# Timeline (s)
KILL_AFTER_MOVING = 3.0  # the planner's 'moving to' line -> the SIGKILL
PLANNER_DOWN = 7.0  # the planner's SIGKILL -> its restart (the arm comes to rest)
CONTROLLER_SETTLE = 24.0  # the controller's restart -> the sim fault
SIM_DOWN = 1.0  # the sim's exit -> its restart
SIM_UP = 5.0  # the sim's restart -> the recorder's SIGINT
RECORD_BEFORE_KILL = 5.0  # the second recorder's first joint_states -> its SIGKILL

LOG_LINE = re.compile(r'\[(\d+\.\d+)\] \[(\w+)\]: (.*)')
TS = get_typestore(Stores.ROS2_JAZZY)


def _loop_priority() -> list[str]:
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
        self.nice = _loop_priority()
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
        running = [p for p in self.procs if p.alive()]
        for p in running:
            try:
                os.killpg(p.popen.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + 10.0
        for p in running:
            try:
                p.code = p.popen.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(p.popen.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                p.code = p.popen.wait(timeout=10)


class JointStateProbe:
    """A subscriber to joint_states in this process (own rclpy context), spun by a thread."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        self._rclpy = rclpy
        self._saved = {k: os.environ.get(k)
                       for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')}
        os.environ['ROS_DOMAIN_ID'] = str(DOMAIN)
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        self.context = Context()
        rclpy.init(context=self.context, domain_id=DOMAIN)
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
    diag: list[tuple[float, str, str, dict[str, str]]] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)


@dataclass
class Faults:
    out: Path
    graph: Graph
    events: dict[str, float]
    bag: Bag
    salvage_stdout: str
    salvage_code: int
    restart_q: np.ndarray  # rad, initial_positions of the restarted sim
    runtime: float


def read_bag(path: Path) -> Bag:
    cols: dict[str, list[Any]] = {k: [] for k in (
        'js_log', 'js_t', 'js_q', 'js_qd', 'cmd_log', 'cmd', 'des_log', 'des_t', 'des_p',
        'des_quat', 'tw_t', 'tw', 'err_log', 'err_t', 'err', 'tcp')}
    diag: list[tuple[float, str, str, dict[str, str]]] = []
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
                    diag.append((log, s.name, s.message, {kv.key: kv.value for kv in s.values}))
    arrays = {k: np.array(v, dtype=float) for k, v in cols.items()}
    # Log order = reception order; the series that are sorted by stamp are sorted here.
    for keys in (('js_log', 'js_t', 'js_q', 'js_qd'), ('des_log', 'des_t', 'des_p', 'des_quat')):
        order = np.argsort(arrays[keys[1]], kind='stable')
        for k in keys:
            arrays[k] = arrays[k][order]
    order = np.argsort(arrays['tw_t'], kind='stable')
    arrays['tw_t'], arrays['tw'] = arrays['tw_t'][order], arrays['tw'][order]
    return Bag(**arrays, diag=sorted(diag, key=lambda d: d[0]), counts=counts)


@pytest.fixture(scope='module')
def faults(tmp_path_factory: pytest.TempPathFactory,
           ros_env: Callable[[int], dict[str, str]]) -> Iterator[Faults]:
    out = tmp_path_factory.mktemp('faults')
    g = Graph(out, ros_env(DOMAIN))
    ev = g.events
    t_start = time.monotonic()
    try:
        recorder = g.start('recorder_node', '-p', f'output_dir:={out / "bag"}')
        g.wait_log(recorder, 'recording')
        sim = g.start('sim_node')
        g.wait_log(sim, 'first message on /joint_states', watch=recorder)
        controller = g.start('controller_node')
        g.wait_log(controller, 'first message on /forward_velocity_controller/commands',
                   watch=recorder)
        # Node-qualified: a plain '-p name:=value' is a wildcard override, and ROS 2 lets the
        # params file's planner_node section win over wildcards (exit_when_done: true there).
        planner_args = ('-p', 'planner_node:exit_when_done:=false',
                        '-p', 'planner_node:wait_for_subscribers:=2')
        planner = g.start('planner_node', *planner_args)
        ev['moving_1'] = g.wait_log(planner, 'moving to', timeout=40.0)

        # 1. The planner dies mid-motion; the controller holds; the planner comes back.
        time.sleep(max(0.0, ev['moving_1'] + KILL_AFTER_MOVING - time.time()))
        ev['planner_kill'] = g.signal(planner, signal.SIGKILL)
        time.sleep(PLANNER_DOWN)
        planner = g.start('planner_node', *planner_args)
        ev['planner_restart'] = planner.started
        ev['moving_2'] = g.wait_log(planner, 'moving to', timeout=40.0)

        # 2. The controller dies mid-motion and is started again at once.
        time.sleep(max(0.0, ev['moving_2'] + KILL_AFTER_MOVING - time.time()))
        ev['controller_kill'] = g.signal(controller, signal.SIGKILL)
        controller = g.start('controller_node')
        ev['controller_restart'] = controller.started
        g.wait_log(controller, 'desired_timeout')  # constructed
        time.sleep(max(0.0, ev['controller_restart'] + CONTROLLER_SETTLE - time.time()))
        assert g.wait_log(planner, 'motion done', timeout=1.0) > ev['moving_2']

        # 3. The sim stops (SIGINT) and starts again 1 s later where it was.
        probe = JointStateProbe()
        try:
            probe.wait_for_messages(50)
            ev['sim_stop'] = g.signal(sim, signal.SIGINT)
            time.sleep(0.3)  # whatever was in flight has arrived
            last = probe.last
        finally:
            probe.close()
        idx = [list(last.name).index(n) for n in JOINT_NAMES]
        restart_q = np.asarray(last.position, dtype=float)[idx]
        doc = yaml.safe_load(SCENARIO.read_text())
        sim_params = doc['sim_node']['ros__parameters']
        for key in list(sim_params):
            if key.startswith('initial_'):
                del sim_params[key]
        sim_params['initial_positions'] = [float(x) for x in last.position]
        restart_yaml = out / 'sim_restart.yaml'
        restart_yaml.write_text(yaml.safe_dump(doc, sort_keys=False))
        ev['sim_exit'] = time.time()
        time.sleep(SIM_DOWN)
        sim = g.start('sim_node', params=restart_yaml)
        ev['sim_restart'] = sim.started
        g.wait_log(sim, 'start q')
        time.sleep(SIM_UP)

        # 4. The main recorder stops cleanly; a second one is SIGKILLed after 5 s.
        ev['recorder_stop'] = g.signal(recorder, signal.SIGINT)
        recorder2 = g.start('recorder_node', '-p', f'output_dir:={out / "killed_bag"}')
        ev['recorder2_recording'] = g.wait_log(recorder2, 'recording')
        ev['recorder2_first'] = g.wait_log(recorder2, 'first message on /joint_states')
        time.sleep(max(0.0, ev['recorder2_first'] + RECORD_BEFORE_KILL - time.time()))
        ev['recorder2_kill'] = g.signal(recorder2, signal.SIGKILL)
        for p in (planner, controller, sim):
            g.signal(p, signal.SIGINT)
    finally:
        g.cleanup()
    salvage = subprocess.run([str(EXES['salvage_bag']), str(out / 'killed_bag'), '--output',
                              str(out / 'salvaged')], env=g.env, capture_output=True, text=True,
                             timeout=120)
    (out / 'events.json').write_text(json.dumps(ev, indent=1))
    bag = read_bag(out / 'bag')
    runtime = time.monotonic() - t_start
    print(f'\n[faults] graph + faults + bag read: {runtime:.1f} s; events (s after the first '
          f'motion started): ' + ', '.join(f'{k} {v - ev["moving_1"]:+.2f}'
                                           for k, v in ev.items()))
    yield Faults(out, g, ev, bag, salvage.stdout + salvage.stderr, salvage.returncode,
                 restart_q, runtime)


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
    T_act = forward_kinematics(b.js_q[inside], 'report')
    p_des, R_des = desired_at(b, t)
    ep = np.linalg.norm(p_des - T_act[:, :3, 3], axis=1)
    eo = np.linalg.norm(siciliano_eo(R_des, T_act[:, :3, :3]), axis=1)
    return t, ep, eo


def controller_status(b: Bag, t0: float, t1: float) -> list[tuple[float, str, str]]:
    """(log time, status, message) of controller_node's /diagnostics in [t0, t1]."""
    return [(t, v.get('status', ''), m) for t, name, m, v in b.diag
            if name.startswith('controller_node') and t0 <= t <= t1]


# ---------------------------------------------------------------------------------------------
# The tests


def test_every_fault_happened_and_nothing_is_left(faults: Faults) -> None:
    ev, g = faults.events, faults.graph
    assert ev['moving_1'] < ev['planner_kill'] < ev['planner_restart'] < ev['moving_2'] < \
        ev['controller_kill'] < ev['controller_restart'] < ev['sim_stop'] < ev['sim_restart'] < \
        ev['recorder_stop'] < ev['recorder2_kill']
    codes = {f'{p.name}@{p.started - ev["moving_1"]:+.1f}s': p.code for p in g.procs}
    print(f'\n[faults] exit codes: {codes}')
    assert all(not p.alive() for p in g.procs)
    killed = {('planner_node', 0), ('controller_node', 0), ('recorder_node', 1)}
    seen: dict[str, int] = {}
    for p in g.procs:
        k = seen.get(p.name, 0)
        seen[p.name] = k + 1
        if (p.name, k) in killed:
            assert p.code == -signal.SIGKILL, (p.name, k, p.code)
        else:
            # Stopped with SIGINT: exit 0, and no traceback in the log.
            assert p.code == 0, f'{p.name} #{k} exited {p.code}:\n{p.text()}'
            assert 'Traceback' not in p.text(), p.text()
    assert seen == {'recorder_node': 2, 'sim_node': 2, 'controller_node': 2, 'planner_node': 2}
    print(f'[faults] module fixture runtime {faults.runtime:.1f} s')


def test_no_nan_anywhere(faults: Faults) -> None:
    b = faults.bag
    print(f'\n[faults] bag: {dict(sorted(b.counts.items()))}')
    for name in ('js_q', 'js_qd', 'cmd', 'des_p', 'des_quat', 'tw', 'err', 'tcp'):
        arr = getattr(b, name)
        assert arr.size > 0 and np.all(np.isfinite(arr)), name
    for _, name, _, values in b.diag:
        for key in ('position_error_m', 'orientation_error'):
            if key in values:
                assert values[key] not in ('nan', 'inf', '-inf'), (name, values)
    assert np.all(np.abs(b.cmd) <= VMAX * (1 + 1e-12))
    assert np.all(np.abs(b.js_qd) <= VMAX * (1 + 1e-12))


def test_controller_sigkill_stops_the_arm_within_the_command_timeout(faults: Faults) -> None:
    b, ev = faults.bag, faults.events
    t_kill = ev['controller_kill']
    # The last command of the killed controller: it is received within ms; the restarted one
    # needs > 0.3 s to start (its first command is a watchdog zero: no joint_states yet).
    t_last = float(b.cmd_log[b.cmd_log <= t_kill + 0.1].max())
    later = b.cmd_log[b.cmd_log > t_last]
    assert later[0] - t_last > 0.3, 'commands went on after the kill'
    t_next = float(later[np.any(b.cmd[b.cmd_log > t_last] != 0.0, axis=1)][0])
    moving = np.max(np.abs(b.js_qd[(b.js_log > t_last - 0.2) & (b.js_log <= t_last)]), axis=1)
    assert len(moving) > 10 and np.all(moving > 1e-2), 'the arm was not moving at the kill'
    after = np.flatnonzero((b.js_log > t_last) & np.all(b.js_qd == 0.0, axis=1))
    assert len(after) > 0, 'the sim never stopped'
    i = int(after[0])
    delay_log = b.js_log[i] - t_last
    delay_stamp = b.js_t[i] - t_last
    # From then on until the new controller's first command the arm stands still. (The
    # recorder may log the sim's answer to that command before the command itself: they come
    # from two processes on two topics, so the window ends a scheduling margin earlier.)
    still = (b.js_log > b.js_log[i]) & (b.js_log < t_next - SCHEDULING_MARGIN)
    bound = COMMAND_TIMEOUT + 3.0 / RATE_HZ + SCHEDULING_MARGIN
    pause = b.js_t[i] - b.js_t[i - 1]
    print(f'\n[faults] controller SIGKILL: last command at kill {t_last - t_kill:+.3f} s; first '
          f'joint_states with all velocities 0 after it: stamp +{delay_stamp * 1e3:.1f} ms, '
          f'received +{delay_log * 1e3:.1f} ms (command_timeout {COMMAND_TIMEOUT * 1e3:.0f} ms, '
          f'bound {bound * 1e3:.0f} ms); last moving state +'
          f'{(b.js_t[i - 1] - t_last) * 1e3:.1f} ms; standing still for {t_next - b.js_log[i]:.2f}'
          f' s ({int(still.sum())} states) until the restarted controller moves it')
    assert np.all(b.js_qd[still] == 0.0)
    assert int(still.sum()) > 50
    if b.js_t[i - 1] - t_last < COMMAND_TIMEOUT - SCHEDULING_MARGIN and pause > bound:
        # The sim published nothing for a while right after the kill (its publisher blocked,
        # seen once: 1 s): then the positions tell when it stopped. It moves on the last
        # command only until the command is command_timeout old, however long the step.
        moved = b.js_q[i] - b.js_q[i - 1]
        active = max(0.0, t_last + COMMAND_TIMEOUT - b.js_t[i - 1])
        expected = b.js_qd[i - 1] * active
        print(f'[faults] joint_states paused {pause:.3f} s after the kill: the arm moved '
              f'{np.abs(moved).max():.4f} rad meanwhile (on the last command for the rest of '
              f'the timeout: {np.abs(expected).max():.4f} rad; for the whole pause it would be '
              f'{np.abs(b.js_qd[i - 1] * pause).max():.4f} rad)')
        assert np.all(np.abs(moved - expected)
                      <= np.abs(b.js_qd[i - 1]) * SCHEDULING_MARGIN + 1e-9)
        return
    assert delay_stamp <= bound, f'{delay_stamp:.3f} s'
    assert delay_log <= bound + SCHEDULING_MARGIN, f'{delay_log:.3f} s'
    # It is the timeout, not an accident: the arm moved on the last command until about then.
    assert b.js_t[i - 1] - t_last >= COMMAND_TIMEOUT - SCHEDULING_MARGIN


@dataclass
class Restart:
    """The restarted controller's first answers and what eq 52 asks there (from the bag)."""

    t_first: float  # log time of its first command (maybe a watchdog zero), s
    k0: int  # index (in cmd) of its first eq 52 answer (non-zero)
    k_ff: int  # index (in cmd) of its first answer with the feed-forward twist
    cmd: np.ndarray  # its commands until the sim fault, rad/s
    cmd_log: np.ndarray
    expected_ff: np.ndarray  # (M, 6) eq 52 of its first M answers, with the desired twist
    expected_no_ff: np.ndarray  # (M, 6) the same with zero twist
    ep0: float  # m, accumulated position error at its first answer
    eo0: float  # rad
    qd_bound: float  # rad/s, (|v_des| + Kp |ep|, |w_des| + Ko |eo|) through J^-1
    t_answer: float  # stamp of the first answered joint state, s


def restart_of(faults: Faults, m: int = 300) -> Restart:
    """The restarted controller's first m answers against eq 52 computed from the bag.

    Each eq 52 answer is a command followed by a tracking_error stamped with the joint state
    it answers (zero commands of the watchdog or 'no desired pose yet' have none), so the
    i-th non-zero command after the restart answers the i-th tracking_error's joint state.
    """
    b, ev = faults.bag, faults.events
    t_end = ev['sim_stop']
    t_first = float(b.cmd_log[b.cmd_log > ev['controller_kill'] + 0.1].min())
    after = (b.cmd_log >= t_first) & (b.cmd_log < t_end)
    cmd, cmd_log = b.cmd[after], b.cmd_log[after]
    nonzero = np.flatnonzero(np.any(cmd != 0.0, axis=1))
    assert len(nonzero) > 1000, 'the restarted controller sent no (non-zero) commands'
    err_t = b.err_t[b.err_log >= t_first][:m]
    assert len(err_t) == m
    config = ControllerConfig.create(KP, KO, 'report')
    ff, no_ff = [], []
    for t in err_t:
        i_js = int(np.searchsorted(b.js_t, t))
        assert abs(b.js_t[i_js] - t) < 1e-9, 'tracking_error stamp is no joint_states stamp'
        p_des, R_des = desired_at(b, np.array([t]))
        tw = np.array([np.interp(t, b.tw_t, b.tw[:, k]) for k in range(6)])
        out = pose_control_law(b.js_q[i_js], p_des[0], R_des[0], tw[:3], tw[3:], config)
        if not ff:
            ep0, eo0 = float(np.linalg.norm(out.ep)), float(np.linalg.norm(out.eo))
            J = geometric_jacobian(b.js_q[i_js], 'report')
            twist_bound = np.hypot(np.linalg.norm(tw[:3]) + KP * ep0,
                                   np.linalg.norm(tw[3:]) + KO * eo0)
            qd_bound = float(twist_bound / np.linalg.svd(J, compute_uv=False)[-1])
        ff.append(out.q_dot)
        no_ff.append(pose_control_law(b.js_q[i_js], p_des[0], R_des[0], np.zeros(3),
                                      np.zeros(3), config).q_dot)
    expected_ff, expected_no_ff = np.array(ff), np.array(no_ff)
    answers = cmd[nonzero[:m]]
    with_ff = np.all(np.abs(answers - expected_ff) <= 0.05 * np.abs(expected_ff) + 2e-3, axis=1)
    assert with_ff.any(), 'no answer equals eq 52 with the feed-forward twist'
    k_ff = int(nonzero[int(np.argmax(with_ff))])
    return Restart(t_first, int(nonzero[0]), k_ff, cmd, cmd_log, expected_ff, expected_no_ff,
                   ep0, eo0, qd_bound, float(err_t[0]))


def test_restarted_controller_resumes_tracking(faults: Faults) -> None:
    b, ev = faults.bag, faults.events
    r = restart_of(faults)
    m = len(r.expected_ff)
    answers = r.cmd[np.any(r.cmd != 0.0, axis=1)][:m]
    tol_ff = 0.05 * np.abs(r.expected_ff) + 2e-3
    tol_no = 0.05 * np.abs(r.expected_no_ff) + 2e-3
    is_ff = np.all(np.abs(answers - r.expected_ff) <= tol_ff, axis=1)
    is_no_ff = np.all(np.abs(answers - r.expected_no_ff) <= tol_no, axis=1)
    n_no_ff = int(np.argmax(is_ff))  # answers before the first one with the twist
    first = r.cmd[r.k_ff]
    peak = np.abs(r.cmd).max(axis=0)
    # Step-to-step change between consecutive answers from the first one with the twist on
    # (< 20 ms apart, both non-zero: a DDS stall of the sim makes the watchdog send a zero,
    # which is not the law's doing).
    regular = (np.diff(r.cmd_log[r.k_ff:]) < 0.02) & np.any(r.cmd[r.k_ff + 1:] != 0.0, axis=1)
    steps = np.abs(np.diff(r.cmd[r.k_ff:], axis=0)).max(axis=1)[regular]
    t, ep, eo = fk_tracking_error(b, r.t_answer, ev['sim_stop'])
    above = np.flatnonzero(ep >= 1e-4)
    t_conv = t[above[-1] + 1] - t[0] if len(above) and above[-1] + 1 < len(t) else float('nan')
    # The law's own envelope: |ep| decays like exp(-Kp t) (feed-forward cancels the motion).
    envelope = 1.2 * r.ep0 * np.exp(-0.9 * KP * (t - t[0])) + 1e-3
    t_law = r.cmd_log[r.k0]
    print(f'\n[faults] controller restart: first command {r.t_first - ev["controller_kill"]:.2f} s'
          f' after the kill, first eq 52 answer {t_law - ev["controller_kill"]:.2f} s after it; '
          f'{r.k0} zero commands (watchdog, no desired pose yet) first, then {n_no_ff} answers '
          f'without the feed-forward twist (desired_twist not matched yet); accumulated error '
          f'|ep| {r.ep0 * 1e3:.1f} mm, |eo| {r.eo0 * 1e3:.1f} mrad')
    print(f'[faults] first answer with the twist {np.round(first, 4).tolist()} rad/s; eq 52 from '
          f'the bag {np.round(r.expected_ff[n_no_ff], 4).tolist()}; max |q_dot| after restart '
          f'{peak.max():.4f} rad/s = {peak.max() / VMAX.min() * 100:.1f} % of the smallest limit '
          f'(bound {r.qd_bound:.3f}); largest step-to-step change from then on '
          f'{steps.max():.5f} rad/s ({int((~regular).sum())} irregular steps skipped)')
    print(f'[faults] FK tracking error after restart: start {ep[0] * 1e3:.2f} mm, max '
          f'{ep.max() * 1e3:.2f} mm, final {ep[-1]:.2e} m / {eo[-1]:.2e} rad after '
          f'{t[-1] - t[0]:.1f} s; below 1e-4 m for good after {t_conv:.1f} s')
    assert np.all(np.isfinite(r.cmd))
    # Every answer is eq 52 on the accumulated error: without the feed-forward twist until
    # the twist stream is matched, with it from then on.
    assert np.all(is_no_ff[:n_no_ff]), 'an answer before the twist is neither form of eq 52'
    assert np.all(is_ff[n_no_ff:]), 'an answer is not eq 52 with the desired twist'
    assert np.max(np.linalg.norm(r.cmd, axis=1)) <= r.qd_bound * 1.05
    assert np.all(peak <= VMAX)  # never saturated
    assert len(steps) > 1000 and steps.max() <= 0.01 * VMAX.min(), f'{steps.max():.4f} rad/s'
    assert np.all(ep <= envelope), 'the error did not decay like exp(-Kp t)'
    assert ep[-1] < 1e-4 and eo[-1] < 1e-4


@pytest.mark.xfail(strict=True, reason=(
    'no soft start: a restarted controller_node answers its first joint state with eq 52 on '
    'the whole error accumulated while it was down (the planner kept moving the desired pose: '
    '0.31-0.77 m in the 1.6-3.6 s restart), so its command steps from 0 to 0.44-0.71 rad/s '
    '(21-34 % of the shoulder limit) in one 2 ms cycle (PoseController.update, '
    'control_law.py:347-348; controller_node.py:274). When desired_pose is matched before '
    'desired_twist, its first answers use a zero feed-forward twist (controller_node.py '
    '_desired_pose keeps the previous twist, zero after a start) and the command steps again '
    '(0.27 rad/s seen) when the twist arrives. The issue asks that it resume "without a jump"; '
    'a ramp / acceleration limit on q_dot, or a planner that re-plans from the actual pose, '
    'is needed.'))
def test_restarted_controller_starts_without_a_velocity_step(faults: Faults) -> None:
    r = restart_of(faults)
    # The arm stood still (the sim's command timeout) until its first answer: that is a step;
    # so is the change at the first answer with the twist.
    step = float(np.abs(r.cmd[r.k0]).max())
    step_ff = float(np.abs(r.cmd[r.k_ff] - r.cmd[r.k_ff - 1]).max()) if r.k_ff > r.k0 else 0.0
    print(f'\n[faults] velocity step of the restarted controller at its first command: '
          f'{step:.3f} rad/s ({step / VMAX.min() * 100:.1f} % of the smallest limit); when the '
          f'twist came in: {step_ff:.3f} rad/s')
    assert max(step, step_ff) <= 0.05 * VMAX.min()


def test_planner_sigkill_controller_holds_the_pose(faults: Faults) -> None:
    b, ev = faults.bag, faults.events
    t_kill, t_back = ev['planner_kill'], ev['planner_restart']
    last = int(np.flatnonzero(b.des_log <= t_kill + 0.5)[-1])
    assert b.des_log[last] <= t_kill + 0.1, 'desired_pose went on after the kill'
    p_last = b.des_p[last]
    # Its twist (the kill may fall between the pose and the twist of one tick: the controller
    # then keeps the previous twist, and so does this).
    i_tw = int(np.flatnonzero(b.tw_t <= b.des_t[last])[-1])
    assert b.des_t[last] - b.tw_t[i_tw] < 0.01, 'no desired_twist near the last pose'
    v_last = b.tw[i_tw, :3]
    p_hold = p_last + v_last * DESIRED_TIMEOUT
    status = controller_status(b, t_kill, t_back)
    holding = [t for t, s, _ in status if s == 'holding']
    # The arm comes to rest before the planner restarts.
    window = (b.js_log > t_kill) & (b.js_log < t_back)
    qd = np.abs(b.js_qd[window]).max(axis=1)
    moving = np.flatnonzero(qd >= 1e-3)
    assert len(moving) < len(qd), 'the arm did not come to rest'
    t_rest = b.js_log[window][moving[-1] + 1] if len(moving) else b.js_log[window][0]
    i_final = int(np.flatnonzero(window)[-1])
    p_final = forward_kinematics(b.js_q[i_final], 'report')[:3, 3]
    d_last = float(np.linalg.norm(p_final - p_last))
    d_hold = float(np.linalg.norm(p_final - p_hold))
    # The restarted planner starts from the actual pose: its first desired pose is where the
    # arm is (no jump).
    first2 = int(np.flatnonzero(b.des_log > t_back)[0])
    i_js = min(int(np.searchsorted(b.js_t, b.des_t[first2])), len(b.js_t) - 1)
    jump = float(np.linalg.norm(b.des_p[first2]
                                - forward_kinematics(b.js_q[i_js], 'report')[:3, 3]))
    print(f'\n[faults] planner SIGKILL: controller status holding at +'
          f'{holding[0] - t_kill if holding else float("nan"):.2f} s; |v_last| '
          f'{np.linalg.norm(v_last):.4f} m/s; arm at rest (all |q_dot| < 1e-3 rad/s) '
          f'{t_rest - t_kill:.2f} s after the kill; final pose {d_last * 1e3:.2f} mm from the '
          f'last desired pose (bound {(np.linalg.norm(v_last) * DESIRED_TIMEOUT + 1e-3) * 1e3:.2f}'
          f' mm), {d_hold * 1e3:.3f} mm from it carried {DESIRED_TIMEOUT} s along its twist')
    print(f'[faults] restarted planner: first desired pose {jump * 1e3:.3f} mm from the arm')
    assert holding, f'no holding status after the planner died: {status}'
    assert holding[0] - t_kill < 2.0
    assert all(s in ('holding', 'ok', 'damped', 'saturated') for _, s, _ in status), status
    assert t_rest - t_kill < 6.0
    assert d_last <= np.linalg.norm(v_last) * DESIRED_TIMEOUT + 1e-3
    assert d_hold <= 1e-3, 'the arm did not settle at the carried pose'
    assert jump < 1e-3


def test_sim_restart_controller_waits_and_resumes(faults: Faults) -> None:
    b, ev = faults.bag, faults.events
    t_stop, t_restart = ev['sim_stop'], ev['sim_restart']
    # Stamps tell the two sims apart (the new one cannot stamp before it was started); the
    # recorder or the controller may each discover the new sim first.
    old = int(np.flatnonzero(b.js_t < t_restart)[-1])  # the old sim's last joint state
    new = np.flatnonzero(b.js_t > t_restart)
    assert len(new) > 200, f'{len(new)} joint_states after the sim restart'
    new0 = int(new[0])
    answered = b.err_t[b.err_t > t_restart]  # tracking_error stamps = the answered states
    assert len(answered) > 0, 'the controller never answered the restarted sim'
    t_answer = float(answered[0])
    first_answer_log = float(b.err_log[b.err_t > t_restart].min())
    gap = min(b.js_t[new0], t_answer) - b.js_t[old]
    # Commands after its last answer to the old sim and before its first to the new one
    # (an answer's command is received just before its tracking_error: 5 ms margins).
    last_old_answer_log = float(b.err_log[b.err_t < t_restart].max())
    down = np.flatnonzero((b.cmd_log > last_old_answer_log + 0.005)
                          & (b.cmd_log < first_answer_log - 0.005))
    status = controller_status(b, t_stop, t_restart + 0.5)
    stale = [(t, m) for t, s, m in status if s == 'input_stale']
    js_after = b.js_t[b.js_t >= t_answer]
    answered_fraction = len(np.intersect1d(np.round(answered * 1e9), np.round(js_after * 1e9)))
    answered_fraction /= len(js_after)
    jump = float(np.abs(b.js_q[new0] - b.js_q[old]).max())
    t, ep, eo = fk_tracking_error(b, b.js_t[new0], b.js_t[-1])
    _, ep_b, _ = fk_tracking_error(b, b.js_t[old] - 1.0, b.js_t[old])
    last_down = np.round(b.cmd[down[-1]], 6).tolist() if len(down) else None
    stale_at = stale[0][0] - t_stop if stale else float('nan')
    print(f'\n[faults] sim SIGINT -> restart: no joint_states for {gap:.2f} s; commands while '
          f'it was down: {len(down)}, the last {last_down}; controller status input_stale at '
          f'+{stale_at:.2f} s ({stale[0][1] if stale else "-"!r}); restarted at the last '
          f'position (max |dq| {jump:.1e} rad); the controller answers it '
          f'{t_answer - t_restart:.2f} s after the restart (recorder: '
          f'{b.js_t[new0] - t_restart:.2f} s), then {answered_fraction * 100:.1f} % of '
          f'{len(js_after)} joint_states; |ep| max {ep.max():.2e} m after (before the stop '
          f'{ep_b.max():.2e} m), |eo| max {eo.max():.2e} rad')
    # While the sim is down the controller waits: its watchdog sends zero, nothing else.
    assert len(down) >= 1, 'no watchdog command while the sim was down'
    assert np.all(b.cmd[down] == 0.0), 'a non-zero command while the sim was down'
    assert stale, f'no input_stale status: {status}'
    assert 'no joint_states' in stale[0][1]
    # The new sim starts where the old one stopped (initial_positions from the probe).
    np.testing.assert_allclose(faults.restart_q, b.js_q[old], atol=1e-6)
    assert jump < 1e-3  # (it may move a little before the recorder hears the new sim)
    # The controller answers the new sim (one command per joint state) and stays on the pose.
    assert t_answer - t_restart < 10.0
    assert len(js_after) > 200 and answered_fraction >= 0.9
    assert ep.max() < 1e-3 and eo.max() < 1e-3


def test_recorder_sigkill_salvage_recovers_the_bag(faults: Faults) -> None:
    out, ev = faults.out, faults.events
    killed = out / 'killed_bag'
    assert not (killed / 'metadata.yaml').exists(), 'the killed recorder finished its bag'
    assert faults.salvage_code == 0, faults.salvage_stdout
    counts: dict[str, int] = {}
    js_log = []
    with AnyReader([out / 'salvaged'], default_typestore=TS) as r:
        for conn, t_log, raw in r.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic == '/joint_states':
                r.deserialize(raw, conn.msgtype)
                js_log.append(t_log * 1e-9)
    assert js_log, f'no joint_states salvaged: {counts}'
    loss = ev['recorder2_kill'] - max(js_log)
    span = max(js_log) - min(js_log)
    rate = (len(js_log) - 1) / span if span > 0 else 0.0
    recorded = ev['recorder2_kill'] - ev['recorder2_first']
    print(f'\n[faults] recorder SIGKILL after {recorded:.1f} s of recording: salvage_bag: '
          f'{faults.salvage_stdout.splitlines()[0]}')
    print(f'[faults] salvaged {len(js_log)} joint_states over {span:.2f} s ({rate:.0f} Hz); '
          f'last one {loss:.2f} s before the kill (lost); topics {dict(sorted(counts.items()))}')
    assert 'truncated' in faults.salvage_stdout
    assert loss <= 1.5
    assert span >= RECORD_BEFORE_KILL - 1.5
    assert rate > 0.8 * RATE_HZ
    # Every topic of the graph is in it (each recorded from its discovery on).
    for topic in ('/forward_velocity_controller/commands', '/desired_pose', '/desired_twist',
                  '/tcp_pose', '/tracking_error', '/diagnostics'):
        assert counts.get(topic, 0) > 0, f'{topic} missing: {counts}'

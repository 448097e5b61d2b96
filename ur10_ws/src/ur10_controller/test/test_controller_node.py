"""controller_node over real DDS (loopback): the installed executable and a test rclpy node.

The test node plays the sim (joint_states) and the planner (desired_pose / desired_twist) and
records what the controller publishes. Every command is checked against the eq 52 reference
of test_control_law.py (plain numpy, np.linalg.inv). These tests check the wiring: topics,
message fields, /diagnostics, /rosout, live parameters through the parameter services
(rclpy's AsyncParameterClient, what ``ros2 param set`` uses), exit codes. The decisions
behind them (pairing, gates, refusals, rates, severities) are test_runtime.py's.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
import contextlib
import os
from pathlib import Path
import re
import subprocess
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped
import numpy as np
import pytest
from rcl_interfaces.msg import Log, SetParametersResult
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ur10_kinematics import forward_kinematics, get_model, JOINT_NAMES
from ur10_msgs.msg import ControllerState
from ur10_ros.processes import stop_piped
from ur10_ros.testing_node import node_env, ros_context, statuses
from ur10_ros.topics import CONTROLLER_STATE

PKG = Path(__file__).resolve().parent.parent
WS = PKG.parent.parent
EXE = WS / 'install' / 'ur10_controller' / 'lib' / 'ur10_controller' / 'controller_node'
DOMAIN = str(201 + os.getpid() % 30)  # planner test: 101-200, closed-loop test: 150-199
# A second controller while the module's harness runs: another domain of the same range.
PREFIX_DOMAIN = str(201 + (os.getpid() + 15) % 30)
Q = np.array([0.3, -0.8, 1.2, -0.5, 1.0, 0.2])
N = 40  # joint states per burst, at ~100 Hz
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
VMAX = get_model('report').velocity_limits


def S(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def eq52_reference(q, T_des, Kp=0.5, Ko=1.0):
    """Eq 52 with zero desired twist, from the definitions (requirements section 5)."""
    from ur10_kinematics import geometric_jacobian
    T = forward_kinematics(q)
    ne, se, ae = T[:3, :3].T
    nd, sd, ad = T_des[:3, :3].T
    ep = T_des[:3, 3] - T[:3, 3]
    eo = 0.5 * (np.cross(ne, nd) + np.cross(se, sd) + np.cross(ae, ad))
    L = -0.5 * (S(nd) @ S(ne) + S(sd) @ S(se) + S(ad) @ S(ae))
    twist = np.concatenate((Kp * ep, np.linalg.inv(L) @ (Ko * eo)))
    return np.linalg.inv(geometric_jacobian(q)) @ twist, ep, eo


class Peer(Node):
    """Stands in for sim_node and planner_node; records the controller's output."""

    def __init__(self, context: Context) -> None:
        super().__init__('controller_node_test_peer', context=context)
        self.lock = threading.Lock()
        self.cmds: list[np.ndarray] = []
        self.tcp: list[PoseStamped] = []
        self.err: list[ControllerState] = []  # ~/controller_state
        self.diags: list[tuple[int, str, dict[str, str]]] = []
        self.logs: list[Log] = []
        self.js_pub = self.create_publisher(JointState, 'joint_states', RELIABLE)
        self.pose_pub = self.create_publisher(PoseStamped, 'desired_pose', RELIABLE)
        self.twist_pub = self.create_publisher(TwistStamped, 'desired_twist', RELIABLE)
        self.cmd_sub = self.create_subscription(
            Float64MultiArray, 'forward_velocity_controller/commands',
            lambda m: self._add(self.cmds, np.array(m.data)), RELIABLE)
        self.tcp_sub = self.create_subscription(PoseStamped, 'tcp_pose',
                                                lambda m: self._add(self.tcp, m), RELIABLE)
        self.err_sub = self.create_subscription(ControllerState, CONTROLLER_STATE,
                                                lambda m: self._add(self.err, m), RELIABLE)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 100)
        self.create_subscription(Log, '/rosout', lambda m: self._add(self.logs, m), 100)

    def _add(self, target: list, item: object) -> None:
        with self.lock:
            target.append(item)

    def _on_diag(self, arr: DiagnosticArray) -> None:
        for status in statuses([arr], 'controller_node'):
            self._add(self.diags, status)

    def clear(self) -> None:
        with self.lock:
            for x in (self.cmds, self.tcp, self.err, self.diags, self.logs):
                x.clear()

    def joint_state(self, q: np.ndarray = Q, order: list[int] | None = None,
                    extra: bool = False, drop: str | None = None,
                    prefix: str = '') -> JointState:
        msg = JointState()
        msg.header.stamp = self.get_clock().now().to_msg()
        idx = list(range(6)) if order is None else order
        names = [prefix + JOINT_NAMES[i] for i in idx]
        pos = [float(q[i]) for i in idx]
        if extra:
            names.append('gripper_finger_joint')
            pos.append(0.02)
        if drop is not None:
            k = names.index(drop)
            del names[k], pos[k]
        msg.name, msg.position = names, pos
        return msg

    def send_desired(self, T: np.ndarray, quat: list[float] | None = None,
                     frame: str = 'base') -> None:
        stamp = self.get_clock().now().to_msg()
        self.desired_stamp = stamp
        pose = PoseStamped()
        pose.header.stamp, pose.header.frame_id = stamp, frame
        p, o = pose.pose.position, pose.pose.orientation
        p.x, p.y, p.z = (float(v) for v in T[:3, 3])
        o.x, o.y, o.z, o.w = quat if quat is not None else \
            Rotation.from_matrix(T[:3, :3]).as_quat().tolist()
        twist = TwistStamped()
        twist.header.stamp, twist.header.frame_id = stamp, frame
        self.pose_pub.publish(pose)
        self.twist_pub.publish(twist)


def wait_for(cond: Callable[[], bool], timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.01)
    return cond()


def start_controller(*params: str, domain: str = DOMAIN) -> subprocess.Popen[str]:
    assert EXE.is_file(), f'{EXE} missing: build the workspace (ur10_env)'
    # The test's joint states and references are in the report's convention (the library's
    # default), not the node's default 'ur'.
    cmd = [str(EXE), '--ros-args', '-p', 'model:=report']
    for p in params:
        cmd += ['-p', p]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=node_env(domain), start_new_session=True)


stop = stop_piped


class Harness:
    def __init__(self, peer: Peer, proc: subprocess.Popen[str]) -> None:
        self.peer, self.proc = peer, proc
        self.startup_cmds: list[np.ndarray] = []
        self.startup_sent = 0
        self.startup_diags: list[tuple[int, str, dict[str, str]]] = []

    def burst(self, msgs: list[JointState] | JointState, n: int = N,
              settle: float = 0.25) -> list[np.ndarray]:
        """Send n joint states at ~100 Hz; return the commands they produced."""
        self.peer.clear()
        for k in range(n):
            msg = msgs if isinstance(msgs, JointState) else msgs[k]
            msg.header.stamp = self.peer.get_clock().now().to_msg()
            self.peer.js_pub.publish(msg)
            time.sleep(0.01)
        wait_for(lambda: len(self.peer.cmds) >= n, 5.0)
        time.sleep(settle)  # anything extra would arrive now
        with self.peer.lock:
            return list(self.peer.cmds)

    def set_desired(self, T: np.ndarray) -> None:
        """Publish a desired pose and wait until the commands use it."""
        ref, _, _ = eq52_reference(Q, T)
        self.peer.send_desired(T)
        ok = False
        deadline = time.monotonic() + 5.0
        while not ok and time.monotonic() < deadline:
            cmds = self.burst(self.peer.joint_state(), n=1, settle=0.0)
            ok = bool(cmds) and np.allclose(cmds[-1], ref, atol=1e-9, rtol=0)
        assert ok, 'the controller never used the desired pose'


@contextlib.contextmanager
def controller_with_peer(*params: str, domain: str = DOMAIN
                         ) -> Iterator[tuple[Peer, subprocess.Popen[str]]]:
    """controller_node started with ``params`` and a Peer spinning in a thread, on ``domain``.

    Yields once both have discovered each other (the test fails otherwise); on exit stops the
    controller if it still runs, then the peer, and restores the environment.
    """
    with ros_context(domain) as context, _peer_spinning(context) as peer:
        proc = start_controller(*params, domain=domain)
        try:
            found = wait_for(lambda: (peer.js_pub.get_subscription_count() > 0
                                      and peer.pose_pub.get_subscription_count() > 0
                                      and peer.twist_pub.get_subscription_count() > 0
                                      and peer.cmd_sub.get_publisher_count() > 0
                                      and peer.tcp_sub.get_publisher_count() > 0
                                      and peer.err_sub.get_publisher_count() > 0), 20.0)
            if not found:
                code, out = stop(proc)
                pytest.fail(f'controller_node not discovered (exit {code}):\n{out}')
            yield peer, proc
        finally:
            if proc.poll() is None:
                stop(proc)


@contextlib.contextmanager
def _peer_spinning(context: Context) -> Iterator[Peer]:
    """A Peer spinning in a thread of its own until the block ends."""
    peer = Peer(context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(peer)
    stop_spin = threading.Event()

    def spin() -> None:
        while not stop_spin.is_set():
            executor.spin_once(timeout_sec=0.02)

    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()
    try:
        yield peer
    finally:
        stop_spin.set()
        spinner.join()
        executor.shutdown()
        peer.destroy_node()


@pytest.fixture(scope='module')
def harness() -> Iterator[Harness]:
    # Long watchdog: a zero command per pause between bursts would spoil the counts. No
    # acceleration limit: every command is compared with eq 52 itself (the ramp is tested in
    # test_pose_controller.py and, through the graph, in ur10_bringup's test_faults.py).
    # tcp_pose with every answer (its own rate is tested below).
    with controller_with_peer('joint_state_timeout:=10.0', 'desired_timeout:=5.0',
                              'max_joint_acceleration:=.inf',
                              'state_publish_rate:=10000.0') as (peer, proc):
        h = Harness(peer, proc)
        # Discovery done both ways; wait until the first joint state is answered, then
        # record a burst with no desired pose yet.
        assert wait_for(lambda: bool(h.burst(peer.joint_state(), n=1, settle=0.05)), 10.0)
        time.sleep(0.2)
        h.startup_cmds = h.burst(peer.joint_state(), settle=0.6)  # one 2 Hz diagnostic
        h.startup_sent = N
        with peer.lock:
            h.startup_diags = list(peer.diags)
        yield h


def desired_1cm() -> np.ndarray:
    T = forward_kinematics(Q)
    T[:3, 3] += np.array([0.006, -0.0048, 0.006])  # |dp| = 9.8 mm
    T[:3, :3] = Rotation.from_rotvec([0.004, -0.003, 0.005]).as_matrix() @ T[:3, :3]
    return T


def test_no_desired_yet_gives_zero_commands(harness: Harness) -> None:
    cmds = harness.startup_cmds
    assert len(cmds) == harness.startup_sent
    for c in cmds:
        assert c.shape == (6,)
        np.testing.assert_array_equal(c, np.zeros(6))
    diags = harness.startup_diags
    assert diags, 'no /diagnostics from controller_node'
    assert all(d[2]['status'] == 'no_desired' and d[0] == 1 for d in diags), diags


def test_each_joint_state_produces_exactly_one_command(harness: Harness) -> None:
    harness.set_desired(desired_1cm())
    for _ in range(2):
        cmds = harness.burst(harness.peer.joint_state())
        assert len(cmds) == N, f'{len(cmds)} commands for {N} joint states'
        with harness.peer.lock:
            assert len(harness.peer.tcp) == N and len(harness.peer.err) == N


def test_command_is_eq52_and_tcp_pose_is_forward_kinematics(harness: Harness) -> None:
    T_des = desired_1cm()
    harness.set_desired(T_des)
    js = harness.peer.joint_state()
    cmds = harness.burst(js, n=5)
    ref, ep, eo = eq52_reference(Q, T_des)
    assert np.linalg.norm(ep) == pytest.approx(0.0098, abs=1e-4)
    assert len(cmds) == 5
    for c in cmds:
        np.testing.assert_allclose(c, ref, rtol=0, atol=1e-9)
    assert np.abs(ref).max() > 1e-3  # a real command, not zero
    T = forward_kinematics(Q)
    with harness.peer.lock:
        tcp, err = list(harness.peer.tcp), list(harness.peer.err)
    assert len(tcp) == 5 and len(err) == 5
    for m in tcp:
        assert m.header.frame_id == 'base'
        p, o = m.pose.position, m.pose.orientation
        np.testing.assert_allclose([p.x, p.y, p.z], T[:3, 3], atol=1e-12)
        assert o.x ** 2 + o.y ** 2 + o.z ** 2 + o.w ** 2 == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(Rotation.from_quat([o.x, o.y, o.z, o.w]).as_matrix(),
                                   T[:3, :3], atol=1e-9)
    stamps = {(m.header.stamp.sec, m.header.stamp.nanosec) for m in tcp}
    assert len(stamps) == 5  # each carries its own joint state's stamp
    # Each controller_state says what the law did: its joint state (the stamp tcp_pose has
    # too), the desired sample it used (the one sent, carried from its stamp to the joint
    # state's with a zero twist), the errors and the command, which went out with it.
    sample = harness.peer.desired_stamp
    sample_ns = sample.sec * 10 ** 9 + sample.nanosec
    for m, c, t in zip(err, cmds, tcp):
        js_ns = m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec
        assert m.status == 'ok' and m.answers_joint_state and m.header.frame_id == 'base'
        assert (m.header.stamp.sec, m.header.stamp.nanosec) == (t.header.stamp.sec,
                                                                t.header.stamp.nanosec)
        assert m.desired_stamp.sec * 10 ** 9 + m.desired_stamp.nanosec == sample_ns
        assert m.desired_carry == pytest.approx((js_ns - sample_ns) * 1e-9, abs=1e-9)
        # Its own (zero) twist carried it, at the rate against an earlier (zero) one: zero.
        assert m.desired_twist_stamp.sec * 10 ** 9 + m.desired_twist_stamp.nanosec == sample_ns
        rate_from = m.desired_twist_rate_from
        assert rate_from.sec * 10 ** 9 + rate_from.nanosec < sample_ns
        a = m.desired_twist_rate
        assert [a.linear.x, a.linear.y, a.linear.z, a.angular.x, a.angular.y,
                a.angular.z] == [0.0] * 6
        p, o = m.desired_pose.position, m.desired_pose.orientation
        np.testing.assert_allclose([p.x, p.y, p.z], T_des[:3, 3], atol=1e-12)
        np.testing.assert_allclose(Rotation.from_quat([o.x, o.y, o.z, o.w]).as_matrix(),
                                   T_des[:3, :3], atol=1e-9)
        lin, ang = m.position_error, m.orientation_error
        np.testing.assert_allclose([lin.x, lin.y, lin.z], ep, atol=1e-12)
        np.testing.assert_allclose([ang.x, ang.y, ang.z], eo, atol=1e-12)
        np.testing.assert_array_equal(np.array(m.command), c)
        assert m.velocity_scale == 1.0 and not m.acceleration_limited
        assert m.sigma_min > 0.0 and m.damping == 0.0


def test_joint_order_and_extra_joints_do_not_matter(harness: Harness) -> None:
    T_des = desired_1cm()
    harness.set_desired(T_des)
    in_order = harness.burst(harness.peer.joint_state(), n=3)
    shuffled = harness.burst(harness.peer.joint_state(order=[5, 2, 0, 4, 1, 3], extra=True),
                             n=3)
    ref, _, _ = eq52_reference(Q, T_des)
    assert len(in_order) == 3 and len(shuffled) == 3
    for a, b in zip(in_order, shuffled):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_allclose(b, ref, rtol=0, atol=1e-9)


def test_missing_joint_gives_zero_and_an_error_status(harness: Harness) -> None:
    harness.set_desired(desired_1cm())
    cmds = harness.burst(harness.peer.joint_state(order=[5, 2, 0, 4, 1, 3], drop='elbow_joint'),
                         n=10, settle=0.3)
    assert len(cmds) == 10
    for c in cmds:
        np.testing.assert_array_equal(c, np.zeros(6))
    with harness.peer.lock:
        diags = list(harness.peer.diags)
        n_tcp = len(harness.peer.tcp)
    assert n_tcp == 0  # no pose to report for an invalid measurement
    bad = [d for d in diags if d[0] >= 1 and 'elbow_joint' in d[1]]
    assert bad, f'no WARN/ERROR status naming elbow_joint in {diags}'
    assert bad[0][2]['status'] == 'input_invalid'
    # Recovery: the next complete joint state is answered with eq 52 again.
    ref, _, _ = eq52_reference(Q, desired_1cm())
    cmds = harness.burst(harness.peer.joint_state(), n=3)
    np.testing.assert_allclose(cmds[-1], ref, rtol=0, atol=1e-9)


def test_invalid_desired_pose_is_refused(harness: Harness) -> None:
    # Which poses are refused is test_runtime.py's; here: the refusal reaches /rosout and
    # the commands keep using the last valid pose.
    T_good = desired_1cm()
    harness.set_desired(T_good)
    T_bad = forward_kinematics(Q)
    T_bad[:3, 3] += [0.05, 0.05, 0.0]  # would give a clearly different command
    harness.peer.clear()
    harness.peer.send_desired(T_bad, [0.0, 0.0, 0.0, 0.0])
    refused = wait_for(lambda: any('refused desired_pose' in m.msg
                                   for m in list(harness.peer.logs)), 5.0)
    assert refused, 'no "refused desired_pose" log on /rosout'
    cmds = harness.burst(harness.peer.joint_state(), n=5)
    ref, _, _ = eq52_reference(Q, T_good)
    assert len(cmds) == 5
    for c in cmds:
        np.testing.assert_allclose(c, ref, rtol=0, atol=1e-9)


def test_a_prefixed_controller_drives_only_its_own_arms_names_and_frame() -> None:
    # A controller of the arm with tf_prefix arm1_ (ur_robot_driver's names of a two-arm cell).
    with controller_with_peer('tf_prefix:=arm1_', 'joint_state_timeout:=10.0',
                              'desired_timeout:=5.0', 'max_joint_acceleration:=.inf',
                              'state_publish_rate:=10000.0', domain=PREFIX_DOMAIN) as (peer, proc):
        h = Harness(peer, proc)
        T_des = desired_1cm()
        ref, _, _ = eq52_reference(Q, T_des)
        # Its own names and frame: eq 52, and tcp_pose / controller_state in arm1_base.
        ok = False
        deadline = time.monotonic() + 10.0
        while not ok and time.monotonic() < deadline:
            peer.send_desired(T_des, frame='arm1_base')
            cmds = h.burst(peer.joint_state(prefix='arm1_'), n=1, settle=0.0)
            ok = bool(cmds) and np.allclose(cmds[-1], ref, atol=1e-9, rtol=0)
        assert ok, 'the prefixed controller never answered its own joint states with eq 52'
        cmds = h.burst(peer.joint_state(prefix='arm1_'), n=5)
        assert len(cmds) == 5
        with peer.lock:
            frames = {m.header.frame_id for m in peer.tcp} | {m.header.frame_id
                                                              for m in peer.err}
        assert frames == {'arm1_base'}, frames
        # Another arm's (here unprefixed) joint states: zero, and a status that names the
        # expected and the received names.
        cmds = h.burst(peer.joint_state(), n=10, settle=0.6)
        assert len(cmds) == 10 and all(np.array_equal(c, np.zeros(6)) for c in cmds), cmds
        with peer.lock:
            bad = [d for d in peer.diags if d[0] >= 1 and 'arm1_shoulder_pan_joint' in d[1]]
        assert bad, f'no status naming the expected joints: {peer.diags}'
        text = bad[-1][1]
        assert "'shoulder_pan_joint'" in text and "tf_prefix ''" in text, text
        assert "this node has tf_prefix 'arm1_'" in text, text
        # A desired pose in another arm's frame is refused; its own stays in force.
        peer.clear()
        T_other = forward_kinematics(Q)
        T_other[:3, 3] += [0.05, 0.05, 0.0]
        peer.send_desired(T_other, frame='arm2_base')
        assert wait_for(lambda: any("refused desired_pose: in frame 'arm2_base', expected "
                                    "'arm1_base'" in m.msg for m in list(peer.logs)), 5.0), \
            [m.msg for m in peer.logs]
        cmds = h.burst(peer.joint_state(prefix='arm1_'), n=5)
        for c in cmds:
            np.testing.assert_allclose(c, ref, rtol=0, atol=1e-9)


@pytest.mark.parametrize('param, name', [('kp:=-1.0', 'kp'), ('ko:=[1.0, 2.0]', 'ko')])
def test_bad_parameters_refuse_to_start(param: str, name: str) -> None:
    # Which values are refused is test_runtime.py's; here: exit 2 and one ROS log line.
    proc = start_controller(param)
    try:
        out, _ = proc.communicate(timeout=8.0)
    except subprocess.TimeoutExpired:
        code, out = stop(proc)
        pytest.fail(f'controller_node still running with {param} (exit {code}):\n{out}')
    assert proc.returncode == 2, out
    lines = [ln for ln in out.splitlines() if 'refusing to start' in ln]
    assert len(lines) == 1, out
    assert name.lower() in lines[0].lower(), lines[0]
    # Through the logger named after the executable, in the ROS console format.
    assert re.match(r'\[ERROR\] \[[0-9.]+\] \[controller_node\]: refusing to start: ',
                    lines[0]), lines[0]
    assert 'Traceback' not in out


def wait_future(future: object, timeout: float = 10.0) -> bool:
    """Wait (the peer spins in its own thread) until ``future`` is done; return whether it is."""
    deadline = time.monotonic() + timeout
    while not future.done() and time.monotonic() < deadline:  # type: ignore[attr-defined]
        time.sleep(0.01)
    return bool(future.done())  # type: ignore[attr-defined]


def set_params(client: AsyncParameterClient, **values: object) -> list[SetParametersResult]:
    """Set parameters on the controller (one request, each value on its own, as ``ros2 param
    set``); return the per-value results."""
    future = client.set_parameters([Parameter(k, value=v) for k, v in values.items()])
    assert wait_future(future), 'no answer from /controller_node/set_parameters'
    return list(future.result().results)


def get_param(client: AsyncParameterClient, name: str) -> object:
    future = client.get_parameters([name])
    assert wait_future(future), 'no answer from /controller_node/get_parameters'
    return parameter_value_to_python(future.result().values[0])


def test_gains_and_velocity_scale_change_live_and_bad_values_are_refused(
        harness: Harness) -> None:
    # After the tests that assume the default gains; test_sigint_exits_0 ends the module.
    h, peer = harness, harness.peer
    T_des = desired_1cm()
    h.set_desired(T_des)
    client = AsyncParameterClient(peer, 'controller_node')
    assert client.wait_for_services(timeout_sec=10.0)
    js = peer.joint_state()
    before = h.burst(js, n=5)
    ref, _, _ = eq52_reference(Q, T_des)
    np.testing.assert_allclose(before[-1], ref, rtol=0, atol=1e-9)

    # Gains: the commands are eq 52 with the new ones (scalar and per-axis forms).
    results = set_params(client, kp=1.5, ko=[2.0, 1.0, 0.5])
    assert all(r.successful for r in results), [r.reason for r in results]
    cmds = h.burst(js, n=5)
    ref_new, _, _ = eq52_reference(Q, T_des, Kp=1.5, Ko=np.array([2.0, 1.0, 0.5]))
    assert np.abs(ref_new - ref).max() > 1e-3  # the change is visible
    for c in cmds:
        np.testing.assert_allclose(c, ref_new, rtol=0, atol=1e-9)
    print(f'\n[live] kp 0.5 -> 1.5, ko 1 -> [2, 1, 0.5]: command {np.round(ref, 5)} -> '
          f'{np.round(cmds[-1], 5)} rad/s')

    # A negative gain: refused with the reason, nothing changes.
    results = set_params(client, kp=-1.0)
    assert len(results) == 1 and not results[0].successful
    assert 'Kp' in results[0].reason, results[0].reason
    print(f'[live] kp -1.0 refused: {results[0].reason!r}')
    assert get_param(client, 'kp') == 1.5
    for c in h.burst(js, n=5):
        np.testing.assert_allclose(c, ref_new, rtol=0, atol=1e-9)
    # One bad value in an atomic request refuses the whole request.
    future = client.set_parameters_atomically([Parameter('kp', value=0.7),
                                               Parameter('ko', value=-2.0)])
    assert wait_future(future), 'no answer from set_parameters_atomically'
    assert not future.result().result.successful
    assert 'Ko' in future.result().result.reason, future.result().result.reason
    assert get_param(client, 'kp') == 1.5
    # Out of the declared range: rclpy refuses it before the node sees it.
    results = set_params(client, velocity_scale=1.5)
    assert not results[0].successful
    # Read-only parameters stay read-only.
    results = set_params(client, model='ur')
    assert not results[0].successful and 'read-only' in results[0].reason.lower(), \
        results[0].reason

    # velocity_scale: the peak joint speed is bounded by the new fraction of the limits.
    results = set_params(client, velocity_scale=0.001)
    assert results[0].successful, results[0].reason
    cmds = h.burst(js, n=5)
    ratio = np.abs(cmds[-1]) / VMAX
    print(f'[live] velocity_scale 0.001: peak |q_dot| / limit {ratio.max():.6f}')
    assert ratio.max() <= 0.001 * (1 + 1e-9)
    assert ratio.max() >= 0.001 * (1 - 1e-9)  # scaled down to the bound, not zeroed
    np.testing.assert_allclose(cmds[-1] / np.abs(cmds[-1]).max(),
                               ref_new / np.abs(ref_new).max(), atol=1e-9)
    results = set_params(client, kp=0.5, ko=1.0, velocity_scale=1.0)  # the defaults again
    assert all(r.successful for r in results), [r.reason for r in results]
    for c in h.burst(js, n=3):
        np.testing.assert_allclose(c, ref, rtol=0, atol=1e-9)


def test_sigint_exits_0(harness: Harness) -> None:
    harness.set_desired(desired_1cm())
    assert harness.proc.poll() is None
    t0 = time.monotonic()
    code, out = stop(harness.proc)
    assert code == 0, out
    assert time.monotonic() - t0 < 5.0
    assert 'Traceback' not in out

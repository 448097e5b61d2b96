"""planner_node over real DDS (loopback): a real process, a test node sending joint_states.

The planner runs as its installed executable in a domain of its own; the test publishes
joint_states (joints deliberately out of order) and records everything the planner publishes.
These tests check the wiring (topics, QoS, message fields, exit codes); the decisions behind
them (queueing, frames, rejections, lockstep, gating, exit) are test_runtime.py's.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
import os
from pathlib import Path
import subprocess
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Path as PathMsg
import numpy as np
import pytest
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from ur10_kinematics import forward_kinematics, JOINT_NAMES, quaternion_from_rotation
from ur10_ros.processes import stop_piped
from ur10_ros.ros_node import pose_from_msg
from ur10_ros.testing_node import node_env, ros_context, statuses

DOMAIN = os.getpid() % 100 + 101

PKG = Path(__file__).resolve().parent.parent
WS = PKG.parent.parent
EXE = WS / 'install' / 'ur10_planner' / 'lib' / 'ur10_planner' / 'planner_node'
PARAMS = PKG / 'config' / 'planner_node.yaml'
Q0 = np.array([0.3, -0.8, 1.2, -0.5, 1.0, 0.2])
Q1 = Q0 + np.array([0.25, 0.2, -0.3, 0.2, -0.2, 0.3])
RATE = 100.0


class Recorder(Node):
    def __init__(self, context: Context) -> None:
        super().__init__('planner_test_recorder', context=context)
        self.poses: list[PoseStamped] = []
        self.twists: list[TwistStamped] = []
        self.paths: list[PathMsg] = []
        self.diags: list[DiagnosticArray] = []
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE)
        self.create_subscription(PoseStamped, 'desired_pose', self.poses.append, 1000)
        self.create_subscription(TwistStamped, 'desired_twist', self.twists.append, 1000)
        self.create_subscription(PathMsg, 'planned_path', self.paths.append, latched)
        self.create_subscription(DiagnosticArray, '/diagnostics', self.diags.append, 100)
        self.js_pub = self.create_publisher(JointState, 'joint_states', 10)
        self.goal_pub = self.create_publisher(PoseStamped, 'goal_pose', 10)
        self.prefix = ''  # the tf_prefix of the joint names it sends
        self.create_timer(0.02, self.send_joint_states)

    def send_joint_states(self) -> None:
        msg = JointState()
        msg.header.stamp = self.get_clock().now().to_msg()
        order = [5, 2, 0, 4, 1, 3]  # drivers reorder joints: the planner must map by name
        msg.name = [self.prefix + JOINT_NAMES[i] for i in order] + ['gripper_joint']
        msg.position = [float(Q0[i]) for i in order] + [0.01]
        self.js_pub.publish(msg)

    def statuses(self) -> list[tuple[int, str, dict[str, str]]]:
        return statuses(self.diags)


@pytest.fixture(scope='module')
def ros() -> Iterator[Context]:
    with ros_context(DOMAIN) as context:
        yield context


@pytest.fixture
def recorder(ros: Context) -> Iterator[tuple[Recorder, SingleThreadedExecutor]]:
    node = Recorder(ros)
    ex = SingleThreadedExecutor(context=ros)
    ex.add_node(node)
    try:
        yield node, ex
    finally:
        ex.shutdown()
        node.destroy_node()


def spin_until(ex: SingleThreadedExecutor, cond: Callable[[], bool], timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.02)
        if cond():
            return True
    return False


def start_planner(*params: str) -> subprocess.Popen[str]:
    assert EXE.exists(), f'{EXE} missing: build the workspace (ur10_env)'
    # model report: the test's joint states and poses are in the library's default convention.
    cmd = [str(EXE), '--ros-args', '--params-file', str(PARAMS), '-p', f'rate_hz:={RATE}',
           '-p', 'model:=report']
    for p in params:
        cmd += ['-p', p]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=node_env(DOMAIN), start_new_session=True)


stop = stop_piped


def goal_pose_params(T: np.ndarray) -> list[str]:
    p = ', '.join(f'{v:.12f}' for v in T[:3, 3])
    q = ', '.join(f'{v:.12f}' for v in quaternion_from_rotation(T[:3, :3]))
    return [f'goal_position:=[{p}]', f'goal_orientation_xyzw:=[{q}]']


def test_motion_from_actual_pose_to_goal(recorder: tuple[Recorder, SingleThreadedExecutor]
                                         ) -> None:
    node, ex = recorder
    T0 = forward_kinematics(Q0)
    T1 = forward_kinematics(Q1)
    proc = start_planner(*goal_pose_params(T1), 'duration:=1.5', 'exit_when_done:=true',
                         'hold_time:=0.5', 'start_delay:=0.3')
    try:
        exited = spin_until(ex, lambda: proc.poll() is not None, 40.0)
        spin_until(ex, lambda: False, 0.3)  # drain what is still in flight
    finally:
        code, out = stop(proc)
    assert exited, f'planner did not exit by itself:\n{out}'
    assert code == 0, out
    assert len(node.poses) > 100, out
    # First desired pose = actual pose (no jump); last = goal, at rest.
    np.testing.assert_allclose(pose_from_msg(node.poses[0]), T0, atol=1e-9)
    np.testing.assert_allclose(pose_from_msg(node.poses[-1]), T1, atol=1e-9)
    last_twist = node.twists[-1].twist
    assert [last_twist.linear.x, last_twist.angular.z] == [0.0, 0.0]
    assert all(p.header.frame_id == 'base' for p in node.poses)
    # Pose and twist of a tick share the stamp; stamps increase at about rate_hz.
    pose_stamps = [(p.header.stamp.sec, p.header.stamp.nanosec) for p in node.poses]
    twist_stamps = {(t.header.stamp.sec, t.header.stamp.nanosec) for t in node.twists}
    assert set(pose_stamps) == twist_stamps
    secs = np.array([s + 1e-9 * ns for s, ns in pose_stamps])
    assert np.all(np.diff(secs) > 0)
    median_dt = float(np.median(np.diff(secs)))
    assert 0.5 / RATE < median_dt < 4.0 / RATE  # loose: the machine is shared
    # The motion: somewhere in the middle it moves, with a twist consistent with the poses.
    speeds = [np.hypot(t.twist.linear.x, np.hypot(t.twist.linear.y, t.twist.linear.z))
              for t in node.twists]
    assert max(speeds) > 0.0
    # The path: latched, from start to goal, stamped with the planned times.
    assert node.paths, 'no planned_path received'
    path = node.paths[-1]
    assert path.header.frame_id == 'base' and len(path.poses) == 100
    np.testing.assert_allclose(pose_from_msg(path.poses[0]), T0, atol=1e-9)
    np.testing.assert_allclose(pose_from_msg(path.poses[-1]), T1, atol=1e-9)
    path_t = [p.header.stamp.sec + 1e-9 * p.header.stamp.nanosec for p in path.poses]
    assert path_t[-1] - path_t[0] == pytest.approx(1.5, abs=1e-6)
    states = [v.get('state') for _, _, v in node.statuses()]
    assert 'moving' in states and 'done' in states
    assert all(level == 0 for level, _, _ in node.statuses())


def test_lockstep_samples_follow_the_joint_state_stamps(
        recorder: tuple[Recorder, SingleThreadedExecutor]) -> None:
    node, ex = recorder
    T1 = forward_kinematics(Q1)
    proc = start_planner(*goal_pose_params(T1), 'lockstep:=true', 'duration:=0.5',
                         'exit_when_done:=true', 'hold_time:=0.2')
    try:
        exited = spin_until(ex, lambda: proc.poll() is not None, 40.0)
        spin_until(ex, lambda: False, 0.3)
    finally:
        code, out = stop(proc)
    assert exited and code == 0, out
    np.testing.assert_allclose(pose_from_msg(node.poses[-1]), T1, atol=1e-9)
    # Samples on the 1 / rate_hz grid from a joint state's stamp, not on the node clock.
    ns = np.array([p.header.stamp.sec * 10**9 + p.header.stamp.nanosec for p in node.poses])
    assert np.all(np.diff(ns) == int(round(1e9 / RATE))), np.unique(np.diff(ns))
    assert len(node.poses) == len(node.twists)


def test_late_subscriber_gets_path_and_bad_goals_are_rejected(
        recorder: tuple[Recorder, SingleThreadedExecutor]) -> None:
    node, ex = recorder
    T0 = forward_kinematics(Q0)
    proc = start_planner('duration:=1.0')
    try:
        assert spin_until(ex, lambda: len(node.poses) > 20, 30.0), 'no desired_pose'
        np.testing.assert_allclose(pose_from_msg(node.poses[-1]), T0, atol=1e-9)
        assert not node.paths  # idle: no goal yet

        # One invalid goal_pose: its fields reach the planner's checks, and the rejection
        # reaches /diagnostics and the log (every kind of bad goal: test_runtime.py).
        msg = PoseStamped()
        msg.header.frame_id = 'base'
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = 0.5, 0.2, 0.6
        msg.pose.orientation.w = 0.0  # a zero quaternion
        node.goal_pub.publish(msg)
        assert spin_until(ex, lambda: any(
            lvl == 2 and 'zero' in text for lvl, text, _ in node.statuses()), 10.0), \
            'no ERROR diagnostics for the invalid goal'
        spin_until(ex, lambda: False, 0.3)
        assert not node.paths, 'a rejected goal produced a path'
        np.testing.assert_allclose(pose_from_msg(node.poses[-1]), T0, atol=1e-9)
        assert node.statuses()[-1][2]['state'] == 'rejected'
        # A valid goal moves the desired pose there. It is given in base_link (ur_description:
        # base turned by pi about z), which the planner converts to its frame, base.
        T1 = forward_kinematics(Q1)
        T1_base_link = np.diag([-1.0, -1.0, 1.0, 1.0]) @ T1
        msg = PoseStamped()
        msg.header.frame_id = 'base_link'
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = T1_base_link[:3, 3]
        o = msg.pose.orientation
        o.x, o.y, o.z, o.w = quaternion_from_rotation(T1_base_link[:3, :3])
        node.goal_pub.publish(msg)
        assert spin_until(ex, lambda: bool(node.paths), 10.0), 'no planned_path'
        assert spin_until(ex, lambda: np.allclose(pose_from_msg(node.poses[-1]), T1,
                                                  atol=1e-9), 20.0)
        # A late subscriber (transient local) still gets the whole path.
        late = node.create_subscription(
            PathMsg, 'planned_path', node.paths.append,
            QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                       reliability=ReliabilityPolicy.RELIABLE))
        n_paths = len(node.paths)
        assert spin_until(ex, lambda: len(node.paths) > n_paths, 10.0), 'late subscriber'
        np.testing.assert_allclose(pose_from_msg(node.paths[-1].poses[-1]), T1, atol=1e-9)
        node.destroy_subscription(late)
        assert node.statuses()[-1][2]['state'] in ('moving', 'done')
    finally:
        code, out = stop(proc)
    assert code == 0, out
    assert 'invalid goal_pose' in out and 'zero' in out


def test_bad_parameters_refuse_to_start(ros: None) -> None:
    proc = start_planner('goal_position:=[0.5, 0.2, 0.6]',
                         'goal_orientation_xyzw:=[0.0, 0.0, 0.0, 0.0]')
    proc.wait(timeout=30)
    code, out = stop(proc)
    assert code == 2, out
    assert 'refusing to start' in out and 'zero' in out


def test_a_prefixed_planner_reads_and_writes_its_arms_names_and_refuses_another_arms_goal(
        recorder: tuple[Recorder, SingleThreadedExecutor]) -> None:
    node, ex = recorder
    node.prefix = 'arm1_'
    T0, T1 = forward_kinematics(Q0), forward_kinematics(Q1)
    proc = start_planner('duration:=1.0', 'tf_prefix:=arm1_')
    try:
        assert spin_until(ex, lambda: len(node.poses) > 20, 30.0), 'no desired_pose'
        np.testing.assert_allclose(pose_from_msg(node.poses[-1]), T0, atol=1e-9)
        assert {p.header.frame_id for p in node.poses} == {'arm1_base'}
        assert {t.header.frame_id for t in node.twists} == {'arm1_base'}

        def goal(frame: str, T: np.ndarray) -> None:
            msg = PoseStamped()
            msg.header.frame_id = frame
            msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = T[:3, 3]
            o = msg.pose.orientation
            o.x, o.y, o.z, o.w = quaternion_from_rotation(T[:3, :3])
            node.goal_pub.publish(msg)

        goal('arm2_base', T1)  # the other arm's base: refused, nothing moves
        assert spin_until(ex, lambda: any(
            lvl == 2 and "'arm2_base'" in text and "'arm1_base'" in text
            for lvl, text, _ in node.statuses()), 10.0), node.statuses()[-3:]
        spin_until(ex, lambda: False, 0.3)
        assert not node.paths, "a goal in another arm's frame produced a path"
        np.testing.assert_allclose(pose_from_msg(node.poses[-1]), T0, atol=1e-9)
        goal('arm1_base_link', np.diag([-1.0, -1.0, 1.0, 1.0]) @ T1)  # its own: converted
        assert spin_until(ex, lambda: bool(node.paths), 10.0), 'no planned_path'
        path = node.paths[-1]
        assert path.header.frame_id == 'arm1_base'
        assert {p.header.frame_id for p in path.poses} == {'arm1_base'}
        np.testing.assert_allclose(pose_from_msg(path.poses[-1]), T1, atol=1e-9)
    finally:
        code, out = stop(proc)
    assert code == 0, out
    assert "tf_prefix 'arm2_'" in out, out

"""The ``execute_motion`` action over real DDS: goals, feedback, results, cancel, modes, faults.

One module fixture starts the installed sim_node, controller_node and planner_node as real
processes in real time (ROS domain ``ros_domain('programs')``, shared with modules that
run one after another), the UR convention, from the pick-and-place start joints. Each test
sends goals from an rclpy ActionClient in this process (a context of its own on that
domain) and checks what the planner answers and what the arm does (joint_states,
desired_twist). Lockstep and the offline run do not take action goals yet.
"""

from __future__ import annotations

import collections
from collections.abc import Callable, Iterator
import math
from pathlib import Path
import signal
import subprocess
import threading
import time
from typing import Any, TypeVar

from geometry_msgs.msg import PoseStamped, TwistStamped
from graph_harness import (
    future_result,
    INSTALL,
    Processes,
    ros_domain,
    ros_env,
    wait_for_action_graph,
    wait_until,
    write_ur_params,
)
import numpy as np
import pytest
import rclpy
from rclpy.action import ActionClient
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
import yaml

from ur10_analysis.bag_reader import read_bag as read_bag_data
from ur10_analysis.metrics import compute_metrics
from ur10_kinematics import forward_kinematics, quaternion_from_rotation
from ur10_msgs.action import ExecuteMotion
from ur10_msgs.msg import MotionPrimitive

T = TypeVar('T')

DOMAIN = ros_domain('programs')
Q_START = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]
T_START = forward_kinematics(np.array(Q_START), 'ur')
QUAT = quaternion_from_rotation(T_START[:3, :3]).tolist()
MAX_LINEAR_ACCELERATION = 0.5  # m/s^2, planner_node's default
PLANNER_RATE_HZ = 100.0
CLI = INSTALL / 'ur10_planner' / 'lib' / 'ur10_planner' / 'execute_motion'
CODES = {name: getattr(ExecuteMotion.Result, name) for name in (
    'SUCCEEDED', 'INVALID_GOAL', 'UNREACHABLE', 'JOINT_LIMIT', 'PREEMPTED', 'CANCELED',
    'CONTROLLER_FAULT', 'PATH_TOLERANCE', 'GOAL_TOLERANCE')}


def lin(dx: float, dy: float = 0.0, dz: float = 0.0, **extra: Any) -> MotionPrimitive:
    p = T_START[:3, 3] + np.array([dx, dy, dz])
    return MotionPrimitive(type='lin', position=p.tolist(), orientation_xyzw=QUAT, **extra)


class Client:
    """An action client, a joint_states and a desired_twist recorder, spun in a thread."""

    def __init__(self) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=DOMAIN)
        self.node = Node('execute_motion_test', context=self.context)
        self.action = ActionClient(self.node, ExecuteMotion, 'execute_motion')
        self.lock = threading.Lock()
        self.results: list[tuple[str, int]] = []  # (goal id, result code) of every result
        self.q: list[tuple[float, np.ndarray]] = []
        self.twist: list[tuple[float, np.ndarray]] = []
        self.desired: list[np.ndarray] = []
        self.node.create_subscription(JointState, 'joint_states', self._on_js, 100)
        self.node.create_subscription(PoseStamped, 'desired_pose', self._on_desired, 100)
        self.node.create_subscription(TwistStamped, 'desired_twist', self._on_twist, 100)
        self.scaling = self.node.create_publisher(
            Float64, 'speed_scaling_state_broadcaster/speed_scaling', 10)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _on_js(self, msg: JointState) -> None:
        with self.lock:
            self.q.append((time.monotonic(), np.array(msg.position)))

    def _on_desired(self, msg: PoseStamped) -> None:
        p, o = msg.pose.position, msg.pose.orientation
        with self.lock:
            self.desired.append(np.array([p.x, p.y, p.z, o.x, o.y, o.z, o.w]))

    def _on_twist(self, msg: TwistStamped) -> None:
        v = msg.twist.linear
        with self.lock:
            self.twist.append((msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9,
                               np.array([v.x, v.y, v.z])))

    def on_spin_thread(self, call: Callable[[], T]) -> T:
        """Run ``call`` in the executor's thread and return what it returns.

        The action client's ``*_async`` requests must be sent from the thread that spins it:
        sent from another, the answer can be taken before the client has stored the request's
        sequence number, and the client then drops it (its future never completes; rclpy
        issue 1123).
        """
        def guarded() -> tuple[bool, Any]:  # an exception raised here would end the spinning
            try:
                return True, call()
            except Exception as err:  # noqa: BLE001 (raised again in the test's thread)
                return False, err
        task = self.executor.create_task(guarded)
        wait_until(lambda: task.done() or None, 10.0, 'the spin thread')
        ok, value = task.result()
        if not ok:
            raise value
        return value

    def send(self, motions: list[MotionPrimitive], mode: int = 0,
             feedback: list[Any] | None = None, **tolerances: float) -> Any:
        goal = ExecuteMotion.Goal(motions=motions, mode=mode, **tolerances)
        fut = self.on_spin_thread(lambda: self.action.send_goal_async(
            goal, feedback_callback=(lambda m: feedback.append((time.monotonic(), m.feedback)))
            if feedback is not None else None))
        handle = future_result(fut, 20.0, 'goal response')
        assert handle.accepted
        return handle

    def result(self, handle: Any, timeout: float = 60.0) -> Any:
        fut = self.on_spin_thread(handle.get_result_async)
        result = future_result(fut, timeout, 'result').result
        self.results.append((bytes(handle.goal_id.uuid).hex(), result.error_code))
        return result

    def close(self) -> None:
        self.executor.shutdown()
        self.action.destroy()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture(scope='module')
def graph(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Processes, Client]]:
    out = tmp_path_factory.mktemp('execute_motion')
    params = write_ur_params(out / 'params.yaml', {
        'sim_node': {'rate_hz': 500.0, 'command_timeout': 0.1, 'initial_positions': Q_START},
        'planner_node': {'rate_hz': PLANNER_RATE_HZ},
        'controller_node': {'kp': [2.0] * 3, 'ko': [2.0] * 3, 'desired_timeout': 0.1}})
    with Processes(out, ros_env(DOMAIN)) as procs:
        recorder = procs.node('recorder_node', '-p', f'output_dir:={out / "bag"}', params=None)
        recorder.wait_log('recording', 40.0)
        nodes = [procs.node(exe, params=params)
                 for exe in ('sim_node', 'controller_node', 'planner_node')]
        client = Client()
        try:
            wait_for_action_graph(client.action, lambda: len(client.q), nodes[2], nodes)
            yield procs, client
        finally:
            client.close()


def test_goal_succeeds_with_feedback_at_10_hz(graph: tuple[Processes, Client]) -> None:
    _, client = graph
    feedback: list[Any] = []
    handle = client.send([lin(0.05, name='out'), lin(0.05, 0.05, name='across')],
                         feedback=feedback)
    result = client.result(handle)
    assert result.error_code == CODES['SUCCEEDED'], result.message
    p = result.final_desired_pose.pose.position
    assert np.allclose([p.x, p.y, p.z], T_START[:3, 3] + [0.05, 0.05, 0.0], atol=1e-9)
    assert result.final_position_error < 2e-3
    # The planner's rate, judged by the stamps it puts on the feedback (when it published),
    # not by when this process's executor got around to each message: its period is the
    # median interval (a stall of the machine delays a feedback and sends no burst after
    # it, so a mean over 2 s would measure the stall), and no interval reaches 0.5 s.
    times = np.array([f.desired_pose.header.stamp.sec + f.desired_pose.header.stamp.nanosec
                      * 1e-9 for _, f in feedback])
    intervals = np.diff(times)
    print(f'\n[action] {len(feedback)} feedback messages, median interval '
          f'{np.median(intervals) * 1e3:.1f} ms (largest {intervals.max() * 1e3:.1f} ms); '
          f'final |ep| {result.final_position_error * 1e3:.3f} mm')
    assert len(times) >= 10
    assert 0.09 <= np.median(intervals) <= 0.11 and intervals.max() < 0.5
    progress = [f.progress for _, f in feedback]
    assert progress == sorted(progress) and 0.0 <= progress[0] < progress[-1] <= 1.0
    assert {f.primitive_name for _, f in feedback} == {'out', 'across'}
    assert all(f.speed_scaling == 1.0 for _, f in feedback)


@pytest.mark.parametrize('motions, code', [
    ([MotionPrimitive(type='lin', position=[3.0, 0.0, 0.5])], 'UNREACHABLE'),
    ([MotionPrimitive(type='ptp', joints=[0.0, -1.57, 1.57, -1.57, -1.57, 7.0])], 'JOINT_LIMIT'),
    ([MotionPrimitive(type='line', position=[0.5, 0.0, 0.5])], 'INVALID_GOAL'),
    ([MotionPrimitive(type='lin', position=[0.5, 0.0, math.nan])], 'INVALID_GOAL'),
    ([], 'INVALID_GOAL'),
], ids=['unreachable', 'joint_limit', 'unknown_type', 'nan', 'empty'])
def test_refused_goals_say_why_and_the_arm_does_not_move(graph: tuple[Processes, Client],
                                                         motions: list[MotionPrimitive],
                                                         code: str) -> None:
    _, client = graph
    time.sleep(0.1)
    with client.lock:
        held, n = client.desired[-1].copy(), len(client.desired)
    result = client.result(client.send(motions))
    assert result.error_code == CODES[code], (result.error_code, result.message)
    assert result.message
    time.sleep(0.3)
    with client.lock:
        after = np.array(client.desired[n:])
    assert len(after) > 10 and np.all(after == held), 'the desired pose moved'
    print(f'\n[action] {code}: {result.message}')


def test_cancel_stops_on_the_path_within_the_acceleration_limit(
        graph: tuple[Processes, Client]) -> None:
    _, client = graph
    start = client.result(client.send([lin(0.0)])).final_desired_pose.pose.position
    p0 = np.array([start.x, start.y, start.z])
    with client.lock:
        client.twist.clear()
    handle = client.send([lin(0.0, 0.5, name='long')])
    time.sleep(1.2)  # cruising at 0.25 m/s: the stop alone decelerates
    cancel = client.on_spin_thread(handle.cancel_goal_async)
    wait_until(lambda: cancel.done() or None, 10.0, 'cancel response')
    assert len(cancel.result().goals_canceling) == 1
    result = client.result(handle)
    assert result.error_code == CODES['CANCELED'], result.message
    p = result.final_desired_pose.pose.position
    stop = np.array([p.x, p.y, p.z]) - p0
    print(f'\n[action] canceled after 1.2 s: stopped {stop[1] * 1e3:.1f} mm along the line')
    assert abs(stop[0]) < 1e-9 and abs(stop[2]) < 1e-9 and 0.1 < stop[1] < 0.45
    time.sleep(0.2)
    with client.lock:
        stamps = np.array([t for t, _ in client.twist])
        v = np.array([tw for _, tw in client.twist])
    accel = np.linalg.norm(np.diff(v, axis=0), axis=1) / np.diff(stamps)
    print(f'[action] peak desired acceleration {np.max(accel):.3f} m/s^2')
    assert np.max(accel) <= MAX_LINEAR_ACCELERATION * 1.05
    assert np.array_equal(v[-1], np.zeros(3))


def test_queue_runs_after_and_reject_refuses_while_moving(
        graph: tuple[Processes, Client]) -> None:
    _, client = graph
    first = client.send([lin(0.05)])
    time.sleep(0.2)
    refused = client.result(client.send([lin(0.0, 0.05)], mode=ExecuteMotion.Goal.MODE_REJECT))
    assert refused.error_code == CODES['INVALID_GOAL'] and 'running' in refused.message
    second = client.send([lin(0.05, 0.05)], mode=ExecuteMotion.Goal.MODE_QUEUE)
    r1, r2 = client.result(first), client.result(second)
    assert r1.error_code == CODES['SUCCEEDED'] and r2.error_code == CODES['SUCCEEDED']
    t1 = r1.final_desired_pose.header.stamp
    t2 = r2.final_desired_pose.header.stamp
    assert (t1.sec, t1.nanosec) < (t2.sec, t2.nanosec)


def test_replace_preempts_the_running_goal(graph: tuple[Processes, Client]) -> None:
    _, client = graph
    old = client.send([lin(0.0, 0.3)])
    time.sleep(1.0)
    new = client.send([lin(0.05, 0.0)], mode=ExecuteMotion.Goal.MODE_REPLACE)
    r_old, r_new = client.result(old), client.result(new)
    assert r_old.error_code == CODES['PREEMPTED'], r_old.message
    assert r_new.error_code == CODES['SUCCEEDED'], r_new.message
    p = r_new.final_desired_pose.pose.position
    assert np.allclose([p.x, p.y, p.z], T_START[:3, 3] + [0.05, 0.0, 0.0], atol=1e-9)


def test_execute_motion_cli_sends_a_program_file(graph: tuple[Processes, Client],
                                                 tmp_path: Path) -> None:
    program = tmp_path / 'square.yaml'
    start = T_START[:3, 3]
    program.write_text(yaml.safe_dump({'motions': [
        {'type': 'ptp', 'joints': Q_START, 'name': 'home'},
        {'type': 'lin', 'position': (start + [0.05, 0.0, 0.0]).tolist(), 'name': 'a',
         'blend_radius': 0.01},
        {'type': 'lin', 'position': (start + [0.05, 0.05, 0.0]).tolist(), 'name': 'b'}]}))
    done = subprocess.run([str(CLI), str(program)], capture_output=True, text=True,
                          env=ros_env(DOMAIN), timeout=120)
    print(f'\n[action] execute_motion printed:\n{done.stdout}{done.stderr}')
    assert done.returncode == 0, done.stdout + done.stderr
    assert 'SUCCEEDED' in done.stdout and '% motion' in done.stdout
    bad = subprocess.run([str(CLI), str(tmp_path / 'missing.yaml')], capture_output=True,
                         text=True, env=ros_env(DOMAIN), timeout=60)
    assert bad.returncode == 2 and 'missing.yaml' in bad.stderr


def test_speed_scaling_halves_the_speed_and_zero_pauses(graph: tuple[Processes, Client]) -> None:
    _, client = graph
    client.result(client.send([lin(0.0)]))  # back to the start
    speeds = {}
    # The factor scales time: any path's peak speed halves. The same 0.1 m line there at 1
    # and back at 0.5 (a quintic profile is symmetric in time).
    for factor, goal in ((1.0, lin(0.0, 0.1)), (0.5, lin(0.0))):
        client.scaling.publish(Float64(data=factor))
        time.sleep(0.3)
        with client.lock:
            client.twist.clear()
        client.result(client.send([goal]))
        with client.lock:
            speeds[factor] = max(float(np.linalg.norm(v)) for _, v in client.twist)
    print(f'\n[action] peak desired speed at scaling 1: {speeds[1.0]:.4f} m/s, at 0.5: '
          f'{speeds[0.5]:.4f} m/s')
    assert speeds[0.5] == pytest.approx(0.5 * speeds[1.0], rel=0.02)
    client.scaling.publish(Float64(data=1.0))
    time.sleep(0.3)
    feedback: list[Any] = []
    handle = client.send([lin(0.0, 0.3)], feedback=feedback)
    time.sleep(1.0)
    client.scaling.publish(Float64(data=0.0))
    time.sleep(1.5)
    with client.lock:
        n = len(client.desired)
    time.sleep(1.0)
    with client.lock:
        paused = np.array(client.desired[n:])
    assert len(paused) > 50 and np.all(paused == paused[0]), 'the desired pose moved while paused'
    assert feedback[-1][1].speed_scaling == 0.0
    result_future = client.on_spin_thread(handle.get_result_async)
    assert not result_future.done()
    client.scaling.publish(Float64(data=1.0))
    result = client.result(handle)
    assert result.error_code == CODES['SUCCEEDED'], result.message
    p = result.final_desired_pose.pose.position
    assert np.allclose([p.x, p.y, p.z], T_START[:3, 3] + [0.0, 0.3, 0.0], atol=1e-9)


def test_goal_and_path_tolerances(graph: tuple[Processes, Client]) -> None:
    _, client = graph
    ok = client.result(client.send([lin(0.0)], goal_position_tolerance=1e-4))
    assert ok.error_code == CODES['SUCCEEDED'] and ok.final_position_error <= 1e-4, ok.message
    # 1e-12 m is not reached within 0.5 s of the planned end (|ep| decays like exp(-2 t)).
    late = client.result(client.send([lin(0.0, 0.05)], goal_position_tolerance=1e-12,
                                     goal_time_tolerance=0.5))
    print(f'\n[action] GOAL_TOLERANCE: {late.message}')
    assert late.error_code == CODES['GOAL_TOLERANCE'], late.message
    assert late.final_position_error > 1e-12
    # The tracking error during a motion (about 0.1 mm) is beyond a 1 um path tolerance.
    with client.lock:
        client.twist.clear()
    t0 = time.monotonic()
    off = client.result(client.send([lin(0.0, 0.3)], path_position_tolerance=1e-6,
                                    path_tolerance_time=0.1))
    print(f'[action] PATH_TOLERANCE after {time.monotonic() - t0:.2f} s: {off.message}')
    assert off.error_code == CODES['PATH_TOLERANCE'], off.message
    time.sleep(1.0)
    with client.lock:
        assert np.array_equal(client.twist[-1][1], np.zeros(3)), 'the plan did not stop'
    bad = client.result(client.send([lin(0.0)], path_tolerance_time=-1.0))
    assert bad.error_code == CODES['INVALID_GOAL'] and 'path_tolerance_time' in bad.message


def test_a_killed_controller_aborts_the_goal(graph: tuple[Processes, Client]) -> None:
    procs, client = graph
    controller = next(p for p in procs.procs if p.name == 'controller_node')
    handle = client.send([lin(0.0, 0.2)])
    time.sleep(0.5)
    killed = time.monotonic()
    controller.stop(signal.SIGKILL)
    result = client.result(handle)
    elapsed = time.monotonic() - killed
    print(f'\n[action] CONTROLLER_FAULT {elapsed:.2f} s after SIGKILL: {result.message}')
    assert result.error_code == CODES['CONTROLLER_FAULT'], result.message
    # The design detects 0.5 s of silence; how long the result then takes depends on the
    # machine (0.27 - 3.03 s seen: the planner's executor can stall after the kill), so the
    # latency is printed, and only a detection well before the client's own timeout asserted.
    assert elapsed < 10.0


def test_the_recorded_run_lists_the_goals(graph: tuple[Processes, Client]) -> None:
    procs, client = graph
    recorder = next(p for p in procs.procs if p.name == 'recorder_node')
    assert recorder.stop().code == 0
    data = read_bag_data(procs.out / 'bag')
    goals = compute_metrics(data, 'ur').values['goals']
    codes = {v: k for k, v in CODES.items()}
    seen = {key: codes.get(code, str(code)) for key, code in client.results}
    recorded = {g['id']: g['code'] for g in goals}
    print(f'\n[action] the bag lists {len(goals)} goals: '
          f'{sorted(collections.Counter(recorded.values()).items())}')
    assert seen.items() <= recorded.items()
    extra = set(recorded) - set(seen)  # the goal the execute_motion CLI sent
    assert len(extra) == 1 and recorded[extra.pop()] == 'SUCCEEDED'
    assert all(g['accepted_s'] <= g['end_s'] for g in goals)
    status = data.topics.get('execute_motion/_action/status')
    assert status is not None and status.count > 0
    # The feedback too, our own type: the bag carries its definition (the feedback's fields
    # after the goal id), so rosbags reads it with nothing but the standard typestore.
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import get_typestore, Stores
    with AnyReader([procs.out / 'bag'],
                   default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        (conn,) = [c for c in reader.connections
                   if c.topic == '/execute_motion/_action/feedback']
        assert conn.msgtype == 'ur10_msgs/action/ExecuteMotion_FeedbackMessage'
        feedback = [reader.deserialize(raw, conn.msgtype)
                    for _, _, raw in reader.messages(connections=[conn])]
    by_goal = collections.Counter(bytes(f.goal_id.uuid).hex() for f in feedback)
    print(f'[action] the bag has {len(feedback)} feedback messages of {len(by_goal)} goals')
    assert set(by_goal) <= set(recorded) and len(by_goal) >= 5
    assert all(0.0 <= f.progress <= 1.0 for f in feedback)
    assert {f.primitive_name for f in feedback} >= {'out', 'across'}

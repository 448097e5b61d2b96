"""sim_node over real DDS (loopback): the installed executable as a process, a test node.

The test node subscribes joint_states and /diagnostics and publishes
forward_velocity_controller/commands; sim_node runs in a ROS domain of its own with -p
parameters. Rates and delays are measured and printed (``pytest -s``), never asserted beyond
very loose bounds: the machine is shared.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import pytest
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ur10_kinematics import (
    closest_inverse_kinematics,
    forward_kinematics,
    JOINT_NAMES,
    rotation_from_euler_xyz_intrinsic,
)
from ur10_ros.processes import stop_piped
from ur10_ros.testing_node import node_env, ros_context, statuses

sys.path.insert(0, str(Path(__file__).parent))
from test_runtime import X0_BRANCH, X0_EULER, X0_POSITION  # noqa: E402

WS = Path(__file__).resolve().parents[3]
EXE = WS / 'install' / 'ur10_sim' / 'lib' / 'ur10_sim' / 'sim_node'
DOMAIN = str(1 + os.getpid() % 50)  # 1..50: apart from the other test modules' domains
# sim_node's default: the report pose [0, 0.5, 1.2, -0.3, pi/2, 0] in UR's convention (model ur)
DEFAULT_Q0 = [-math.pi / 2, 0.5 - math.pi / 2, 1.2, -0.3 - math.pi / 2, math.pi / 2, 0.0]
Q0 = [0.3, 0.6, 1.0, -0.4, 1.4, 0.2]

def stamp_s(msg: JointState | DiagnosticArray) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


@dataclass
class Sample:
    t: float  # header stamp, s
    name: list[str]
    q: np.ndarray
    qd: np.ndarray


class Probe(Node):
    """Collects joint_states and /diagnostics; sends velocity commands."""

    def __init__(self, context: Context) -> None:
        super().__init__('sim_node_test_probe', context=context)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.samples: list[Sample] = []
        self.diags: list[DiagnosticArray] = []
        self.create_subscription(JointState, 'joint_states', self._on_js, qos)
        self.create_subscription(DiagnosticArray, '/diagnostics', self.diags.append, 100)
        self.cmd_pub = self.create_publisher(Float64MultiArray,
                                             'forward_velocity_controller/commands', qos)
        self.last_send = float('nan')

    def _on_js(self, msg: JointState) -> None:
        self.samples.append(Sample(stamp_s(msg), list(msg.name),
                                   np.array(msg.position, dtype=float),
                                   np.array(msg.velocity, dtype=float)))

    def send(self, values: Sequence[float]) -> None:
        msg = Float64MultiArray()
        msg.data = [float(v) for v in values]
        self.cmd_pub.publish(msg)
        self.last_send = self.get_clock().now().nanoseconds * 1e-9

    def statuses(self) -> list[tuple[int, str, dict[str, str]]]:
        return statuses(self.diags)


@dataclass
class Harness:
    probe: Probe
    executor: SingleThreadedExecutor

    def spin_until(self, cond: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)
            if cond():
                return True
        return False

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def drive(self, command: Sequence[float], seconds: float, period: float = 0.01) -> None:
        """Publish ``command`` every ``period`` s for ``seconds`` while spinning."""
        end = time.monotonic() + seconds
        next_send = time.monotonic()
        while time.monotonic() < end:
            if time.monotonic() >= next_send:
                self.probe.send(command)
                next_send += period
            self.executor.spin_once(timeout_sec=max(0.0, min(0.005, next_send -
                                                            time.monotonic())))

    def since(self, t: float) -> list[Sample]:
        return [s for s in self.probe.samples if s.t > t]


@pytest.fixture(scope='module')
def context() -> Iterator[Context]:
    with ros_context(DOMAIN) as ctx:
        yield ctx


@pytest.fixture
def harness(context: Context) -> Iterator[Harness]:
    probe = Probe(context)
    ex = SingleThreadedExecutor(context=context)
    ex.add_node(probe)
    try:
        yield Harness(probe, ex)
    finally:
        ex.shutdown()
        probe.destroy_node()


def sim_env() -> dict[str, str]:
    return dict(node_env(DOMAIN), PYTHONUNBUFFERED='1')


def list_param(values: Sequence[float]) -> str:
    return '[' + ', '.join(repr(float(v)) for v in values) + ']'


def start_sim(*params: str) -> subprocess.Popen[str]:
    assert EXE.exists(), f'{EXE} missing: build the workspace (ur10_env)'
    cmd = [str(EXE), '--ros-args']
    for p in params:
        cmd += ['-p', p]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=sim_env(), start_new_session=True)


stop = stop_piped


@pytest.fixture
def sim_factory(harness: Harness) -> Iterator[Callable[..., subprocess.Popen[str]]]:
    """Start sim_node with parameters and wait for its first joint_states; stop it after."""
    procs: list[subprocess.Popen[str]] = []

    def start(*params: str) -> subprocess.Popen[str]:
        proc = start_sim(*params)
        procs.append(proc)
        got = harness.spin_until(lambda: len(harness.probe.samples) >= 5
                                 or proc.poll() is not None, 30.0)
        if not got or proc.poll() is not None:
            code, out = stop(proc)
            pytest.fail(f'sim_node gave no joint_states (exit code {code}):\n{out}')
        # The command publisher must be matched before the test sends anything.
        assert harness.spin_until(lambda: harness.probe.cmd_pub.get_subscription_count() > 0,
                                  30.0), 'sim_node never subscribed to the commands'
        return proc

    try:
        yield start
    finally:
        for proc in procs:
            if proc.returncode is None:
                stop(proc)


def joint_index(name: str) -> int:
    return JOINT_NAMES.index(name)


def fit_slope(samples: Sequence[Sample], j: int) -> float:
    t = np.array([s.t for s in samples])
    q = np.array([s.q[j] for s in samples])
    return float(np.polyfit(t - t[0], q, 1)[0])


def moving_runs(samples: Sequence[Sample], j: int) -> list[list[Sample]]:
    """Runs of consecutive samples in which joint j moves (a stall of the test's publisher
    beyond command_timeout on this shared machine would split a run)."""
    runs: list[list[Sample]] = [[]]
    for s in samples:
        if s.qd[j] != 0.0:
            runs[-1].append(s)
        elif runs[-1]:
            runs.append([])
    return [r for r in runs if r]


def test_joint_states_names_positions_stamps_and_rate(
        harness: Harness, sim_factory: Callable[..., subprocess.Popen[str]]) -> None:
    rate = 250.0
    sim_factory(f'rate_hz:={rate}', f'initial_positions:={list_param(Q0)}')
    n0 = len(harness.probe.samples)
    harness.spin_for(2.0)
    samples = harness.probe.samples
    assert len(samples) - n0 > 10
    for s in samples:
        assert s.name == list(JOINT_NAMES)
        np.testing.assert_array_equal(s.q, Q0)  # no command: it holds exactly still
        np.testing.assert_array_equal(s.qd, np.zeros(6))
    t = np.array([s.t for s in samples])
    assert np.all(np.diff(t) > 0), 'joint_states stamps must increase'
    measured = (len(t) - 1) / (t[-1] - t[0])
    print(f'\n[sim_node] joint_states rate: {measured:.1f} Hz (nominal {rate:g} Hz), '
          f'median interval {np.median(np.diff(t)) * 1e3:.2f} ms, '
          f'max {np.max(np.diff(t)) * 1e3:.1f} ms over {len(t)} messages')
    assert measured > 0.5 * rate
    # /diagnostics: OK, nothing refused, the model named.
    assert harness.spin_until(lambda: len(harness.probe.statuses()) > 0, 5.0)
    level, message, values = harness.probe.statuses()[-1]
    assert level == 0, message
    assert values['commands_refused'] == '0' and values['model'] == 'ur'


def test_constant_command_moves_at_that_speed_and_times_out(
        harness: Harness, sim_factory: Callable[..., subprocess.Popen[str]]) -> None:
    timeout = 0.1
    sim_factory('rate_hz:=250.0', f'command_timeout:={timeout}',
                f'initial_positions:={list_param(Q0)}')
    j = joint_index('elbow_joint')
    cmd = np.zeros(6)
    cmd[j] = 0.1
    t_start = harness.probe.samples[-1].t
    harness.drive(cmd, 1.5)
    t_last_cmd = harness.probe.last_send
    harness.spin_for(1.0)
    samples = harness.since(t_start)
    moving = [s for s in samples if s.qd[j] != 0.0]
    assert len(moving) > 50, 'the commanded joint did not move'
    for s in moving:
        assert s.qd[j] == pytest.approx(0.1, abs=1e-12)
    for s in samples:  # the other joints never move
        np.testing.assert_array_equal(np.delete(s.q, j), np.delete(np.array(Q0), j))
    runs = moving_runs(samples, j)
    slope = fit_slope(max(runs, key=len), j)
    print(f'\n[sim_node] commanded 0.1 rad/s: slope of position vs stamp {slope:.6f} rad/s '
          f'over {len(max(runs, key=len))} samples ({len(runs)} run(s) of motion)')
    assert slope == pytest.approx(0.1, rel=0.05)
    # Command timeout: after the last command the joint stops and stays put.
    q_final = samples[-1].q[j]
    rest = [s for s in samples if s.t > t_last_cmd + timeout + 0.5]
    assert len(rest) > 20
    for s in rest:
        assert s.q[j] == q_final and s.qd[j] == 0.0
    # Stop time from the stamps: extrapolate the last moving sample at 0.1 rad/s to q_final
    # (exact: the integrator stops at command time + timeout), and the first sample at rest.
    last_moving = moving[-1]
    t_stop = last_moving.t + (q_final - last_moving.q[j]) / 0.1
    first_rest = next(s for s in samples if s.t > last_moving.t)
    delay = t_stop - t_last_cmd
    print(f'[sim_node] command_timeout {timeout} s: stop {delay * 1e3:.1f} ms after the last '
          f'command was sent (first joint state at rest '
          f'{(first_rest.t - t_last_cmd) * 1e3:.1f} ms after it)')
    assert first_rest.qd[j] == 0.0 and first_rest.q[j] == q_final
    # Causality, not speed: it cannot stop before the last command was received + timeout.
    assert delay >= timeout - 1e-3
    assert delay < timeout + 0.5


def test_bad_commands_are_refused(harness: Harness,
                                  sim_factory: Callable[..., subprocess.Popen[str]]) -> None:
    # Which commands are refused is test_runtime.py's and test_simulator.py's; here: the arm
    # stays put and /diagnostics says why.
    bad = [0.1, float('nan'), 0.0, 0.0, 0.0, 0.0]
    sim_factory('rate_hz:=200.0', 'command_timeout:=0.5',
                f'initial_positions:={list_param(Q0)}')
    t_start = harness.probe.samples[-1].t
    harness.drive(bad, 0.5)
    harness.spin_for(0.3)
    samples = harness.since(t_start)
    assert len(samples) > 20
    for s in samples:  # the arm never moved from them
        np.testing.assert_array_equal(s.q, Q0)
        np.testing.assert_array_equal(s.qd, np.zeros(6))
    # An ERROR status on /diagnostics mentions the refusal.
    n = len(harness.probe.statuses())
    assert harness.spin_until(lambda: any(level == 2 for level, _, _ in
                                          harness.probe.statuses()[n:]), 5.0), \
        f'no ERROR status: {harness.probe.statuses()}'
    level, message, values = next(st for st in harness.probe.statuses()[n:] if st[0] == 2)
    print(f'\n[sim_node] refused {bad}: /diagnostics ERROR {message!r}')
    assert 'refused' in message
    assert 'NaN or inf' in message
    assert int(values['commands_refused']) > 10
    assert values['commands_accepted'] == '0'


def test_refused_command_stops_a_moving_arm(
        harness: Harness, sim_factory: Callable[..., subprocess.Popen[str]]) -> None:
    sim_factory('rate_hz:=200.0', 'command_timeout:=2.0', f'initial_positions:={list_param(Q0)}')
    j = joint_index('wrist_1_joint')
    cmd = np.zeros(6)
    cmd[j] = 0.2
    harness.drive(cmd, 0.5)
    assert harness.spin_until(lambda: harness.probe.samples[-1].qd[j] == 0.2, 2.0)
    harness.probe.send([float('nan')] * 6)
    t_bad = harness.probe.last_send
    # Timeout is 2 s: only the refusal can stop it now.
    harness.spin_for(0.8)
    after = [s for s in harness.since(t_bad + 0.3)]
    assert len(after) > 20
    q_stop = after[0].q[j]
    assert q_stop > Q0[j] + 0.05
    for s in after:
        assert s.qd[j] == 0.0 and s.q[j] == q_stop


def test_initial_tool_pose_starts_at_the_closest_ik_solution(
        harness: Harness, sim_factory: Callable[..., subprocess.Popen[str]]) -> None:
    # The branch choice for other references and conventions is test_runtime.py's.
    convention, euler, reference, position = 'xyz_intrinsic', X0_EULER, X0_BRANCH, X0_POSITION
    # The references are in the report's convention.
    sim_factory('model:=report', 'rate_hz:=100.0',
                f'initial_tool_position:={list_param(position)}',
                f'initial_tool_euler:={list_param(euler)}',
                f'initial_tool_euler_convention:={convention}',
                f'initial_branch_reference:={list_param(reference)}')
    q_start = harness.probe.samples[-1].q
    T = np.eye(4)
    T[:3, :3] = rotation_from_euler_xyz_intrinsic(*euler)
    T[:3, 3] = position
    q_expected = closest_inverse_kinematics(T, reference, 'report')
    print(f'\n[sim_node] {convention} start pose, reference {reference}: q = '
          f'{np.round(q_start, 6).tolist()}')
    np.testing.assert_allclose(q_start, q_expected, atol=1e-9)
    np.testing.assert_allclose(forward_kinematics(q_start, 'report'), T, atol=1e-9)


@pytest.mark.parametrize('params,needle', [
    pytest.param(['model:=foo'], 'foo', id='unknown-model'),
    pytest.param(['initial_tool_position:=[5.0, 0.0, 0.0]',
                  'initial_tool_euler:=[0.0, 0.0, 0.0]'], 'reaches position [5.0, 0.0, 0.0]',
                 id='unreachable-tool-position'),
])
def test_bad_parameters_refuse_to_start(params: list[str], needle: str) -> None:
    # Which values are refused is test_runtime.py's; here: exit 2 and one ROS log line.
    proc = start_sim(*params)
    try:
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            stop(proc)
    text = out + err
    assert proc.returncode == 2, text
    lines = [ln for ln in text.splitlines() if 'refusing to start' in ln]
    assert len(lines) == 1, text
    assert needle in lines[0], text
    print(f'\n[sim_node] {params}: {lines[0]}')


def test_lockstep_steps_with_the_answers_command(harness: Harness,
                                               sim_factory: Callable[..., subprocess.Popen[str]]
                                               ) -> None:
    """Lockstep: one 2 ms step per answer, with the answer's own command, whatever the
    commands topic says meanwhile (the two topics may arrive in either order)."""
    from ur10_ros.wire import encode_joint_state
    answer_pub = harness.probe.create_publisher(JointState, 'lockstep_answer',
                                                QoSProfile(depth=10,
                                                           reliability=ReliabilityPolicy.RELIABLE))
    sim_factory('lockstep:=true', f'initial_positions:={list_param(Q0)}')
    assert harness.spin_until(lambda: answer_pub.get_subscription_count() > 0, 30.0)
    wanted = np.array([0.1, -0.2, 0.3, -0.1, 0.05, 0.2])
    for k in range(5):
        last = harness.probe.samples[-1]
        stamp_ns = int(round(last.t * 1e9))
        # A different command on the commands topic, sent after the answer: not applied.
        answer_pub.publish(encode_joint_state(stamp_ns, JOINT_NAMES, (), wanted * (k + 1)))
        harness.probe.send(np.full(6, 0.7))
        n = len(harness.probe.samples)
        assert harness.spin_until(lambda n=n, t_last=last.t: len(harness.probe.samples) > n and
                                  harness.probe.samples[-1].t > t_last + 1e-4, 10.0)
        nxt = harness.probe.samples[-1]
        assert round((nxt.t - last.t) * 1e9) == 2_000_000, 'not one 2 ms step of sim time'
        np.testing.assert_array_equal(nxt.qd, wanted * (k + 1))
        np.testing.assert_allclose(nxt.q - last.q, wanted * (k + 1) * 0.002, atol=1e-15)


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_default_start_and_clean_exit_on_signal(harness: Harness,
                              sim_factory: Callable[..., subprocess.Popen[str]],
                              sig: int) -> None:
    proc = sim_factory('rate_hz:=100.0')
    # No initial_positions: the default start pose (unset arrays reach the config as unset).
    np.testing.assert_array_equal(harness.probe.samples[-1].q, DEFAULT_Q0)
    code, out = stop(proc, sig)
    print(f'\n[sim_node] {signal.Signals(sig).name}: exit code {code}')
    assert code == 0, out
    assert 'Traceback' not in out, out



def test_a_stalled_sim_skips_ahead_to_now_without_a_burst(
        harness: Harness, sim_factory: Callable[..., subprocess.Popen[str]]) -> None:
    # The process stopped (SIGSTOP) for whole periods: on SIGCONT it publishes the state of
    # now once, integrated over the whole stall on the command in force, and goes on on its
    # grid; the periods it missed are counted, never published late.
    rate, stall = 250.0, 0.3
    proc = sim_factory(f'rate_hz:={rate}', 'command_timeout:=2.0',
                       f'initial_positions:={list_param(Q0)}')
    j = joint_index('elbow_joint')
    cmd = np.zeros(6)
    cmd[j] = 0.1
    harness.drive(cmd, 0.5)
    os.kill(proc.pid, signal.SIGSTOP)
    try:
        harness.drive(cmd, stall)
    finally:
        os.kill(proc.pid, signal.SIGCONT)
    harness.drive(cmd, 0.5)
    s = [x for x in harness.probe.samples if x.qd[j] != 0.0]
    t = np.array([x.t for x in s])
    gaps = np.diff(t)
    k = int(np.argmax(gaps))
    after = gaps[k + 1:k + 20]
    dq = s[k + 1].q[j] - s[k].q[j]
    assert harness.spin_until(lambda: any(int(v.get('missed_ticks', '0')) > 0
                                          for _, _, v in harness.probe.statuses()), 5.0)
    missed = max(int(v.get('missed_ticks', '0')) for _, _, v in harness.probe.statuses())
    print(f'\n[sim_node] stalled {stall} s: stamp gap {gaps[k] * 1e3:.1f} ms, joint moved '
          f'{dq:.6f} rad over it (0.1 rad/s x gap = {0.1 * gaps[k]:.6f}), next intervals '
          f'{np.median(after) * 1e3:.2f} ms (median of {len(after)}), missed_ticks {missed}')
    assert gaps[k] >= 0.8 * stall
    # The whole stall integrated (stamps as float s since 1970 resolve 2.4e-7 s).
    assert dq == pytest.approx(0.1 * gaps[k], abs=1e-7)
    # No burst: the states after the stall are a period apart, none stamped inside the gap.
    assert len(after) > 10 and np.min(after) > 0.25 / rate
    assert missed >= int(0.5 * stall * rate)

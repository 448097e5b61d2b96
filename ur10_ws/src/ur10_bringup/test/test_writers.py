"""One writer per loop topic over real DDS: a second commander, planner or arm stops the arm.

One module fixture starts the installed sim_node, controller_node and planner_node as real
processes in real time (the domain of test_execute_motion, which runs before this module;
the UR convention). Each test adds an intruder, a node of this process (its own DDS
participant) publishing on a loop topic, and checks from /diagnostics, the commands and the
joint states what the loop does: the nodes that watch that topic report ERROR naming it within
1 s, a running goal ends CONTROLLER_FAULT, the controller's commands are zero, the arm stands
still; once the intruder is gone the loop resumes and a goal succeeds. The last test kills
the controller with SIGKILL and restarts it at once: its dead predecessor stays in discovery
until its lease expires (ur10_bringup/config/fastdds_lease.xml); the sim, which knew it,
stands still until a lease plus 1 s after the kill at the latest, and the restarted
controller then drives a goal to success.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
import math
from pathlib import Path
import signal
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped
from graph_harness import (
    lease_s,
    Processes,
    ros_env,
    wait_for_action_graph,
    wait_until,
    write_ur_params,
)
import numpy as np
import pytest
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from test_execute_motion import Client, CODES, DOMAIN, lin, Q_START

from ur10_msgs.msg import ControllerState
from ur10_ros.topics import CONTROLLER_STATE
from ur10_ros.wire import stamp_to_ns

COMMANDS = 'forward_velocity_controller/commands'
INTRUDER_COMMAND = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0123]  # rad/s: tells its commands from ours
DETECTION_S = 1.0  # the bound from the second writer's appearance to the ERROR


@dataclass(frozen=True)
class Reported:
    """How a node reported a second writer on /diagnostics.

    ``after_s``: s from the intruder's start to the node's first writer_conflict ERROR;
    ``message``: its first such report that names the intruder; ``stamp``: s, the header
    stamp (the node's clock) of the first report.
    """

    after_s: float
    message: str
    stamp: float


class Watcher(Client):
    """The action client plus what the tests read: /diagnostics, joint states and the
    controller's states (each with the command it sent)."""

    def __init__(self) -> None:
        super().__init__()
        self.statuses: list[tuple[float, str, int, str]] = []  # (wall s, node, level, msg)
        self.js: list[tuple[float, np.ndarray, np.ndarray]] = []  # (wall s, q, q_dot)
        self.js_stamps: list[float] = []  # s, each joint state's header stamp
        self.status_stamps: list[float] = []  # s, the header stamp of each status's array
        # (wall s, |ep| m, status, stamp s, command rad/s) of each controller_state (|ep|
        # NaN: its law did not run; stamp: the joint state it answers)
        self.states: list[tuple[float, float, str, float, np.ndarray]] = []
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 100)
        self.node.create_subscription(JointState, 'joint_states', self._on_state, 1000)
        self.node.create_subscription(ControllerState, CONTROLLER_STATE, self._on_controller,
                                      1000)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        now = time.time()
        with self.lock:
            for s in msg.status:
                node = s.name.split(':', 1)[0].rsplit('/', 1)[-1]
                self.statuses.append((now, node, int.from_bytes(s.level, 'little')
                                      if isinstance(s.level, bytes) else int(s.level),
                                      s.message))
                self.status_stamps.append(_seconds(msg.header.stamp))

    def _on_state(self, msg: JointState) -> None:
        with self.lock:
            self.js.append((time.time(), np.array(msg.position), np.array(msg.velocity)))
            self.js_stamps.append(_seconds(msg.header.stamp))

    def _on_controller(self, msg: ControllerState) -> None:
        v = msg.position_error
        with self.lock:
            self.states.append((time.time(), math.sqrt(v.x ** 2 + v.y ** 2 + v.z ** 2),
                                msg.status, _seconds(msg.header.stamp), np.array(msg.command)))

    def answers_stamped_after(self, stamp: float) -> tuple[np.ndarray, set[str]]:
        """The commands (rad/s) and the statuses of the controller_states that answer joint
        states stamped after ``stamp`` (s): each state carries the command sent with it.

        Waits (up to 10 s) until more than 50 have arrived: this process's reader can lag the
        500 Hz stream under load.
        """
        deadline = time.monotonic() + 10.0
        while True:
            with self.lock:
                chosen = [(c, status) for _, _, status, ts, c in self.states if ts > stamp]
            if len(chosen) > 50 or time.monotonic() > deadline:
                return np.array([c for c, _ in chosen]).reshape(-1, 6), {st for _, st in chosen}
            time.sleep(0.05)

    def status_since(self, node: str, since: float, timeout: float,
                     match: Callable[[int, str], bool]) -> tuple[float, str]:
        """(wall s, message) of the first status of ``node`` after ``since`` that matches."""
        def found() -> tuple[float, str] | None:
            with self.lock:
                return next(((t, m) for t, n, level, m in self.statuses
                             if n == node and t > since and match(level, m)), None)
        return wait_until(found, timeout, f'a matching status of {node}')

    def conflict_stamp(self, node: str, since: float) -> float:
        """s, the header stamp (the node's clock) of its first writer_conflict ERROR after
        ``since`` (wall s)."""
        self.conflict(node, since)
        with self.lock:
            return next(stamp for (t, n, level, m), stamp in zip(self.statuses,
                                                                 self.status_stamps)
                        if n == node and t > since and level == 2 and 'writer_conflict' in m)

    def conflict(self, node: str, since: float) -> tuple[float, str]:
        """The first writer_conflict ERROR of ``node`` after ``since``."""
        return self.status_since(node, since, 10.0,
                                 lambda level, m: level == 2 and 'writer_conflict' in m)

    def conflict_naming(self, node: str, since: float, who: str = 'intruder') -> str:
        """The first writer_conflict ERROR of ``node`` after ``since`` that names ``who``.

        A node's first report can name a writer '(node unknown)': the graph may know a new
        endpoint before its node's name. The node reports again once it knows the name.
        """
        return self.status_since(node, since, 10.0, lambda level, m: (
            level == 2 and 'writer_conflict' in m and who in m))[1]

    def reported(self, node: str, intruder: Intruder) -> Reported:
        """How ``node`` reported the intruder (waits for its reports, 10 s at most)."""
        t, _ = self.conflict(node, intruder.started)
        return Reported(t - intruder.started, self.conflict_naming(node, intruder.started),
                        self.conflict_stamp(node, intruder.started))

    def cleared(self, node: str, since: float, timeout: float = 10.0) -> tuple[float, str]:
        """The first status of ``node`` after ``since`` without a writer conflict."""
        return self.status_since(node, since, timeout,
                                 lambda level, m: 'writer_conflict' not in m)


def _seconds(stamp: Any) -> float:
    """A builtin_interfaces/Time as float s."""
    return stamp_to_ns(stamp.sec, stamp.nanosec) * 1e-9


class Intruder:
    """A node of this process (its own participant: context of the watcher's) publishing
    ``make()``'s messages on ``topics`` at 100 Hz until :meth:`close` (at the latest when its
    test ends: :func:`no_intruder_left`)."""

    open: list[Intruder] = []
    """The intruders not closed yet."""

    def __init__(self, watcher: Watcher, topics: dict[str, type],
                 make: Callable[[str], Any]) -> None:
        Intruder.open.append(self)
        self.watcher = watcher
        self.node = Node('intruder', context=watcher.context)
        self.pubs = {t: self.node.create_publisher(typ, t, 10) for t, typ in topics.items()}
        self.make = make
        self.started = time.time()
        self.node.create_timer(0.01, self._tick)
        watcher.executor.add_node(self.node)

    def _tick(self) -> None:
        for topic, pub in self.pubs.items():
            pub.publish(self.make(topic))

    def close(self) -> float:
        """Remove it from the graph; the wall time it was gone."""
        if self in Intruder.open:
            Intruder.open.remove(self)
            self.watcher.on_spin_thread(lambda: self.watcher.executor.remove_node(self.node))
            self.node.destroy_node()
        return time.time()


@pytest.fixture(autouse=True)
def no_intruder_left() -> Iterator[None]:
    """Close the intruders a failed test left: a node that is not destroyed keeps its
    participant (and its publishers) in the domain for the modules that come after."""
    yield
    for intruder in list(Intruder.open):
        intruder.close()


@pytest.fixture(scope='module')
def graph(tmp_path_factory: pytest.TempPathFactory
          ) -> Iterator[tuple[Processes, Watcher, Path]]:
    out = tmp_path_factory.mktemp('writers')
    params = write_ur_params(out / 'params.yaml', {
        'sim_node': {'rate_hz': 500.0, 'command_timeout': 0.1, 'initial_positions': Q_START},
        'controller_node': {'kp': [2.0] * 3, 'ko': [2.0] * 3}})
    with Processes(out, ros_env(DOMAIN)) as procs:
        nodes = [procs.node(exe, params=params)
                 for exe in ('sim_node', 'controller_node', 'planner_node')]
        watcher = Watcher()
        try:
            wait_for_action_graph(watcher.action, lambda: len(watcher.js), nodes[2], nodes)
            yield procs, watcher, params
        finally:
            watcher.close()


def still_stamped_after(w: Watcher, stamp: float) -> tuple[int, float]:
    """(joint states, largest |q - q_first| rad) of the joint states stamped (the sim's
    clock) after ``stamp`` plus one 2 ms step; asserts each has zero velocity.

    By stamp, not by arrival: a state stepped just before ``stamp`` can reach this process
    after the report that carries it. It waits (up to 10 s) until more than 50 such joint
    states have arrived: this process's reader can lag the 500 Hz stream under load.
    """
    def stamped_after() -> list[tuple[np.ndarray, np.ndarray]] | None:
        with w.lock:
            after = [(q, qd) for (_, q, qd), ts in zip(w.js, w.js_stamps)
                     if ts > stamp + 0.002]
        return after if len(after) > 50 else None
    after = wait_until(stamped_after, 10.0, 'more than 50 joint states stamped after the stop')
    moving = [k for k, (_, qd) in enumerate(after) if np.any(qd != 0.0)]
    assert not moving, (f'the arm moved after the stop: {len(moving)} of {len(after)} joint '
                        f'states, e.g. #{moving[0]}: {after[moving[0]][1].tolist()}')
    return len(after), float(np.max(np.abs(np.array([q for q, _ in after]) - after[0][0])))


def cruising(graph: tuple[Processes, Watcher, Path]) -> tuple[Watcher, Any]:
    """Send a 0.3 m lin to the graph; its watcher and the goal's handle 1 s later, the tool
    cruising."""
    w = graph[1]
    handle = w.send([lin(0.0, 0.3)])
    time.sleep(1.0)
    return w, handle


def wait_settled(w: Watcher, after: float) -> None:
    """Wait until the controller's |ep|, in a controller_state received after ``after`` (wall
    s), is below 1 mm: the arm is back at the planner's held pose."""
    def settled() -> bool | None:
        with w.lock:
            return bool(w.states) and w.states[-1][0] > after and w.states[-1][1] < 1e-3 or None
    wait_until(settled, 30.0, 'the arm at the held pose')


def resume_and_succeed(w: Watcher, intruder: Intruder, nodes: tuple[str, ...]) -> None:
    """Remove the intruder, wait until ``nodes`` report no conflict and the arm is back at
    the planner's held pose (the controller brings it there, as after a restart); a goal
    then succeeds. Prints the s from the intruder's removal to the last of those statuses.
    """
    gone = intruder.close()
    last = max(w.cleared(n, gone)[0] for n in nodes)
    print(f'[writers] resumed {last - gone:.3f} s after the intruder left')
    wait_settled(w, last)
    result = w.result(w.send([lin(0.0)]))  # back to the start pose
    assert result.error_code == CODES['SUCCEEDED'], result.message


def test_a_second_commander_stops_the_arm_until_it_is_gone(
        graph: tuple[Processes, Watcher, Path]) -> None:
    w, handle = cruising(graph)
    intruder = Intruder(w, {COMMANDS: Float64MultiArray},
                        lambda _: Float64MultiArray(data=INTRUDER_COMMAND))
    ctrl, sim = w.reported('controller_node', intruder), w.reported('sim_node', intruder)
    result = w.result(handle)
    time.sleep(0.5)
    n, moved = still_stamped_after(w, sim.stamp)
    # Every answer to a joint state stamped after the controller's report is a zero command.
    cmds, statuses = w.answers_stamped_after(ctrl.stamp)
    print(f'\n[writers] second commander: controller ERROR after {ctrl.after_s:.3f} s, sim '
          f'after {sim.after_s:.3f} s; {n} joint states after it at rest (moved {moved:.1e} '
          f'rad); {len(cmds)} of our commands, all zero; goal {result.error_code}: '
          f'{result.message}')
    assert 'intruder' in ctrl.message and 'intruder' in sim.message
    assert COMMANDS in ctrl.message
    assert ctrl.after_s < DETECTION_S and sim.after_s < DETECTION_S
    assert result.error_code == CODES['CONTROLLER_FAULT'], result.message
    # The planner names what the controller's state says (not only its silence).
    assert 'writer_conflict' in result.message, result.message
    assert moved == 0.0
    assert len(cmds) > 50 and np.all(cmds == 0.0)
    assert statuses == {'writer_conflict'}
    resume_and_succeed(w, intruder, ('controller_node', 'sim_node'))


def test_a_second_planner_stops_the_stream_and_the_commands(
        graph: tuple[Processes, Watcher, Path]) -> None:
    w, handle = cruising(graph)
    with w.lock:
        held = w.desired[-1].copy()

    def sample(topic: str) -> Any:  # where our planner was: the other planner's "hold"
        if topic == 'desired_pose':
            msg = PoseStamped()
            msg.header.frame_id = 'base'
            p, o = msg.pose.position, msg.pose.orientation
            p.x, p.y, p.z, o.x, o.y, o.z, o.w = (float(v) for v in held)
        else:
            msg = TwistStamped()
            msg.header.frame_id = 'base'
        msg.header.stamp = w.node.get_clock().now().to_msg()
        return msg

    intruder = Intruder(w, {'desired_pose': PoseStamped, 'desired_twist': TwistStamped}, sample)
    planner = w.reported('planner_node', intruder)
    ctrl = w.reported('controller_node', intruder)
    result = w.result(handle)
    time.sleep(0.5)
    cmds, _ = w.answers_stamped_after(ctrl.stamp)
    # The controller's zero commands reach the sim, or its command_timeout (0.1 s) stops the
    # arm: on the sim's clock, at rest from then on.
    n, moved = still_stamped_after(w, ctrl.stamp + 0.1)
    print(f'\n[writers] second planner: planner ERROR after '
          f'{planner.after_s:.3f} s, controller after {ctrl.after_s:.3f} s; {len(cmds)} '
          f'commands after it, all zero; goal {result.error_code}: {result.message}')
    assert 'intruder' in planner.message and 'intruder' in ctrl.message
    assert planner.after_s < DETECTION_S and ctrl.after_s < DETECTION_S
    assert result.error_code == CODES['CONTROLLER_FAULT'], result.message
    assert len(cmds) > 50 and np.all(cmds == 0.0) and moved == 0.0
    # A goal sent while the other planner is still there ends at once; nothing moves.
    during = w.result(w.send([lin(0.0, -0.1)]), timeout=10.0)
    assert during.error_code == CODES['CONTROLLER_FAULT'], during.message
    assert 'another publisher of the desired stream' in during.message
    resume_and_succeed(w, intruder, ('controller_node', 'planner_node'))


def test_a_second_joint_state_source_stops_the_commands(
        graph: tuple[Processes, Watcher, Path]) -> None:
    w, handle = cruising(graph)
    with w.lock:
        q = w.js[-1][1].copy()
    names = ['shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
             'wrist_2_joint', 'wrist_3_joint']

    def state(_: str) -> JointState:  # another arm standing where ours is
        msg = JointState(name=names, position=q.tolist(), velocity=[0.0] * 6)
        msg.header.stamp = w.node.get_clock().now().to_msg()
        return msg

    intruder = Intruder(w, {'joint_states': JointState}, state)
    ctrl = w.reported('controller_node', intruder)
    result = w.result(handle)
    time.sleep(0.5)
    cmds, statuses = w.answers_stamped_after(ctrl.stamp)
    print(f'\n[writers] second joint-state source: controller ERROR after '
          f'{ctrl.after_s:.3f} s; {len(cmds)} commands after it, all zero; '
          f'goal {result.error_code}')
    assert 'intruder' in ctrl.message and 'joint_states' in ctrl.message
    assert ctrl.after_s < DETECTION_S
    assert result.error_code == CODES['CONTROLLER_FAULT'], result.message
    assert 'writer_conflict' in result.message, result.message
    assert len(cmds) > 50 and np.all(cmds == 0.0)
    assert statuses == {'writer_conflict'}
    resume_and_succeed(w, intruder, ('controller_node',))


def test_a_second_controller_from_another_terminal_stops_both_until_it_is_stopped(
        graph: tuple[Processes, Watcher, Path]) -> None:
    # The classic case: the same executable started twice (the same node name). Both see two
    # commanders and command zero, and a goal sent meanwhile ends CONTROLLER_FAULT with the
    # arm standing still; the second one stopped with Ctrl-C, its last report (a conflict)
    # expires and the loop goes on.
    procs, w, params = graph
    second = procs.node('controller_node', params=params)
    try:
        t_conflict, message = w.conflict('controller_node', second.started)
        stopped_at = w.conflict_stamp('sim_node', second.started)
        result = w.result(w.send([lin(0.0, 0.1)]))
        n, moved = still_stamped_after(w, stopped_at)
        assert result.error_code == CODES['CONTROLLER_FAULT'], result.message
        assert moved == 0.0 and f'2 publishers of /{COMMANDS}' in message
    finally:
        stopped = second.stop(signal.SIGINT)
    gone = time.time()
    assert stopped.code == 0, stopped.output[-2000:]
    # Our controller resumes once the second one's last report has expired.
    t_resumed, _ = w.status_since(
        'controller_node', gone, 15.0, lambda level, m: 'writer_conflict' not in m)
    print(f'\n[writers] second controller_node: both in conflict {t_conflict - second.started:.2f}'
          f' s after its start; {n} joint states at rest; after its Ctrl-C a controller '
          f'without conflict reported {t_resumed - gone:.2f} s later')
    wait_settled(w, t_resumed)
    result = w.result(w.send([lin(0.0)]))
    assert result.error_code == CODES['SUCCEEDED'], result.message


def test_a_controller_restarted_after_sigkill_commands_within_the_lease(
        graph: tuple[Processes, Watcher, Path]) -> None:
    procs, w, params = graph
    old = next(p for p in procs.procs if p.name == 'controller_node' and p.alive())
    killed = old.signal_and_wait(signal.SIGKILL)
    new = procs.node('controller_node', params=params)
    up = new.wait_log('model ', 40.0)  # its constructor's last line: it polls from here

    def first_answer() -> float | None:
        with w.lock:
            # (its first eq 52 answer: the zero answers while it follows the sim's report
            # run no law)
            return next((t for t, ep, *_ in w.states if t > up and math.isfinite(ep)), None)
    answered = wait_until(first_answer, 30.0, 'an answer of the restarted controller',
                          alive=[new])
    # The sim knew the dead controller: it sees two writers of the commands (the dead one
    # and the restarted one) until the dead one's lease expires, and stands still meanwhile.
    # (The restarted controller never learns of the dead one: a dead participant announces
    # nothing.)
    t_conflict, message = w.conflict('sim_node', killed)
    t_clear, _ = w.cleared('sim_node', t_conflict)
    lease = lease_s()
    print(f'\n[writers] controller SIGKILLed and restarted: up {up - killed:.2f} s after the '
          f'kill, first answer {answered - killed:.2f} s; the sim saw two commanders '
          f'{t_conflict - killed:.2f} - {t_clear - killed:.2f} s after the kill (lease '
          f'{lease:g} s): {message!r}')
    assert f'2 publishers of /{COMMANDS}' in message
    # The restarted controller follows the sim's report: zero commands meanwhile, then a
    # ramp from rest (max_joint_acceleration 10 rad/s^2: 0.1 rad/s per 10 ms at most), never
    # a command that grew while the arm stood still.
    def moving_after_clear() -> tuple[np.ndarray] | None:
        with w.lock:
            return next(((qd,) for t, _, qd in w.js if t > t_clear and np.any(qd != 0.0)),
                        None)
    # (Up to 10 s: this process's reader can lag the 500 Hz stream under load.)
    first_moving, = wait_until(moving_after_clear, 10.0,
                               'a joint velocity after the sim resumed')
    print(f'[writers] first joint velocity after the sim resumed: '
          f'{np.max(np.abs(first_moving)):.4f} rad/s')
    assert np.max(np.abs(first_moving)) <= 0.1
    # The dead one's writer is gone at the latest a lease after the kill; then
    # writer_clear_time (0.5 s) and a poll. (When the restarted controller first answers
    # depends on DDS matching it again after a SIGKILL, 2.5 - 3.5 s in a bare two-process
    # rclpy probe whatever the lease; docs/security.md.)
    assert t_clear - killed <= lease + 1.0

    wait_settled(w, t_clear)
    result = w.result(w.send([lin(0.0, 0.05)]))
    assert result.error_code == CODES['SUCCEEDED'], result.message

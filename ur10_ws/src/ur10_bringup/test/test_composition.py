"""The composed loop (loop_container) over real DDS: one process, the same graph from outside.

The installed ``loop_container`` runs sim_node, controller_node and planner_node in one
process with the report's 4.3 scenario (real time, motion shortened); a probe node in this
process (its own rclpy context, raw subscriptions) records the graph's topics. The tests
assert what composition promises: the three nodes and all their topics are visible from
outside as with separate processes; every joint state is answered by exactly one command
before the next one is due (the direct path: the sim's next joint state already carries the
answer's velocity); the planner's finish leaves the loop holding; SIGINT exits 0. Each node
keeps its own parameters: a params file section per node name. The process is started and
stopped by graph_harness.Processes, on ROS domain ``ros_domain('composition')``.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
import signal
import time

from graph_harness import ContextNode, EXES, poll_until, Processes, ros_domain, ros_env
import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PoseStamped, TwistStamped  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from ur10_kinematics import get_model, JOINT_NAMES  # noqa: E402
from ur10_msgs.msg import ControllerState  # noqa: E402
from ur10_ros.wire import (  # noqa: E402
    decode_controller_state,
    decode_float64_array,
    decode_pose_stamped,
    decode_twist_stamped,
    JointStateDecoder,
)

EXE = EXES['loop_container']
DOMAIN = ros_domain('composition')
VMAX = get_model('report').velocity_limits
TOPICS = {
    'joint_states': JointState, 'forward_velocity_controller/commands': Float64MultiArray,
    'controller_node/controller_state': ControllerState, 'tcp_pose': PoseStamped,
    'desired_pose': PoseStamped, 'desired_twist': TwistStamped,
}


class Probe:
    """Raw subscriptions to the graph's topics in a context of its own, spun by a thread."""

    def __init__(self) -> None:
        self.ros = ContextNode('composition_probe', DOMAIN)
        self.node = self.ros.node
        qos = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
        self.raw: dict[str, list[bytes]] = {t: [] for t in TOPICS}
        self.subs = {t: self.node.create_subscription(m, t, self.raw[t].append, qos, raw=True)
                     for t, m in TOPICS.items()}
        self.diag_names: set[str] = set()
        self.conflicts: list[str] = []  # 'name: message' of every writer_conflict status
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 100)
        self.ros.start()

    def _on_diag(self, arr: DiagnosticArray) -> None:
        self.diag_names.update(s.name for s in arr.status)
        self.conflicts += [f'{s.name}: {s.message}' for s in arr.status
                           if 'writer_conflict' in s.message]

    def close(self) -> None:
        self.ros.close()


@pytest.fixture(scope='module')
def run(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict]:
    assert EXE.is_file(), f'{EXE} missing: build the workspace (ur10_env)'
    out = tmp_path_factory.mktemp('composition')
    overrides = out / 'overrides.yaml'
    # A 3 s motion, and the planner exits 0.5 s after it (the loop holds on).
    overrides.write_text('planner_node:\n  ros__parameters:\n    duration: 3.0\n'
                         '    start_delay: 0.5\n    exit_when_done: true\n'
                         '    hold_time: 0.5\n    wait_for_subscribers: 1\n')
    probe = Probe()
    nodes = {'sim_node', 'controller_node', 'planner_node'}
    try:
        with Processes(out, ros_env(DOMAIN)) as procs:
            proc = procs.node('loop_container', '--params-file', str(overrides))
            poll_until(lambda: nodes <= set(probe.node.get_node_names()), 30.0)
            node_names = set(probe.node.get_node_names())
            finished = poll_until(lambda: 'finished; the other nodes' in proc.text(), 60.0)
            time.sleep(1.0)  # the loop goes on holding
            alive_after_planner = proc.alive()
            names_after = set(probe.node.get_node_names())
            stopped = proc.stop(signal.SIGINT, timeout=20.0)
    finally:
        probe.close()
    yield {'finished': finished, 'alive_after_planner': alive_after_planner,
           'code': stopped.code, 'stopped_by': stopped.by, 'log': stopped.output,
           'raw': probe.raw, 'nodes': node_names, 'nodes_after': names_after,
           'diag_names': probe.diag_names, 'conflicts': probe.conflicts}


def test_the_three_nodes_and_their_topics_are_visible_from_outside(run: dict) -> None:
    assert {'sim_node', 'controller_node', 'planner_node'} <= run['nodes'], run['nodes']
    for topic, data in run['raw'].items():
        assert data, f'nothing received on {topic}'
    assert {'/sim_node: simulator', '/controller_node: eq 52 pose control',
            '/planner_node: state'} <= run['diag_names'], run['diag_names']


def test_three_nodes_in_one_process_are_one_writer_each(run: dict) -> None:
    # One participant for the three nodes: each loop topic still has one publisher.
    assert run['conflicts'] == []
    assert 'a second writer on a loop topic' not in run['log']


def test_planner_finishes_the_loop_holds_and_sigint_exits_0(run: dict) -> None:
    assert run['finished'], run['log'][-3000:]
    assert run['alive_after_planner'], 'the process ended with its planner'
    assert {'sim_node', 'controller_node'} <= run['nodes_after']
    assert run['code'] == 0 and run['stopped_by'] == 'SIGINT', run['log'][-3000:]
    assert 'Traceback' not in run['log'] and '[FATAL]' not in run['log'], run['log'][-3000:]


def test_every_joint_state_is_answered_once_before_the_next_is_due(run: dict) -> None:
    decoder = JointStateDecoder(JOINT_NAMES)
    js = [decoder.decode(d) for d in run['raw']['joint_states']]
    stamps = np.array([s for s, _, _, _ in js])
    qd = np.array([v for _, _, v, _ in js])
    states = [decode_controller_state(d)
              for d in run['raw']['controller_node/controller_state']]
    answered = np.array([s.stamp_ns for s in states if s.answers_joint_state
                         and np.all(np.isfinite(s.ep))])
    cmds = np.array([decode_float64_array(d) for d in run['raw']['forward_velocity_controller/'
                                                               'commands']])
    assert np.all(np.isfinite(cmds)) and np.all(np.abs(cmds) <= VMAX)
    # Each command has its controller_state, in the same order, with the same values.
    assert len(states) == len(cmds), (len(states), len(cmds))
    np.testing.assert_array_equal(np.array([s.command for s in states]), cmds)
    # Once the controller has a desired pose, each joint state's stamp is in controller_state
    # exactly once with its law run (before: zero commands, no desired pose yet).
    window = (stamps >= answered.min()) & (stamps <= answered.max())
    values, counts = np.unique(answered, return_counts=True)
    assert np.all(counts == 1), 'a joint state answered twice'
    missing = np.setdiff1d(stamps[window], values)
    print(f'\n[composition] {int(window.sum())} joint states while controlling, '
          f'{len(missing)} without an answer; {len(cmds)} commands')
    assert len(missing) == 0
    # The direct path: the command answering joint state k is in force during step k -> k+1,
    # so joint state k + 1 reports exactly the velocity of the answer to k (the whole motion,
    # well inside the speed limits). Over DDS between processes it would often still be the
    # one before.
    moving = np.flatnonzero(np.abs(qd).max(axis=1) > 1e-3)
    assert len(moving) > 500
    # Each moving joint state's velocity is the answer to the one just before it: in the
    # commands (in order), the velocities of consecutive joint states are consecutive.
    # (Over the pairs this probe received both of: it is a Python subscriber on a busy
    # machine, and must have missed almost nothing.)
    pos = {c: i for i, c in enumerate(map(tuple, cmds))}
    index = [pos.get(tuple(qd[k])) for k in moving]
    pairs = [(a, b) for a, b, ka, kb in zip(index, index[1:], moving, moving[1:])
             if a is not None and b is not None and kb == ka + 1]
    print(f'[composition] {len(pairs)} consecutive moving joint states with both answers '
          f'received, of {len(moving) - 1}')
    assert len(pairs) >= 0.95 * (len(moving) - 1)
    steps = np.array([b - a for a, b in pairs])
    assert np.all(steps == 1), 'a joint state missed the answer to its predecessor'


def test_desired_samples_at_the_planner_rate_and_tcp_pose_at_its_own(run: dict) -> None:
    poses = np.array([decode_pose_stamped(d)[0] for d in run['raw']['desired_pose']])
    twists = np.array([decode_twist_stamped(d)[0] for d in run['raw']['desired_twist']])
    tcp = np.array([decode_pose_stamped(d)[0] for d in run['raw']['tcp_pose']])
    js = len(run['raw']['joint_states'])
    assert np.array_equal(np.sort(poses), np.sort(twists))  # in pairs, one stamp each
    period = np.median(np.diff(np.sort(poses))) * 1e-9
    print(f'\n[composition] desired every {period * 1e3:.2f} ms, {len(tcp)} tcp_pose for '
          f'{js} joint states')
    assert period == pytest.approx(0.01, rel=0.05)  # planner_node rate_hz 100
    assert np.all(np.diff(np.sort(tcp)) >= 0.02e9 - 1e3)  # state_publish_rate 50 Hz
    assert len(tcp) < js / 5


@pytest.mark.parametrize(('override', 'named'), [
    # joint_states cannot show which convention they are in: the container compares its
    # nodes' model parameters and refuses to start rather than move the arm to wrong poses.
    ('controller_node:model:=report',
     "parameter model): sim_node 'ur', controller_node 'report', planner_node 'ur'"),
    # The controller would refuse every joint state of a sim with another prefix: nothing
    # would move, so the container refuses to start and names each node's prefix.
    ('sim_node:tf_prefix:=arm1_',
     "parameter tf_prefix): sim_node 'arm1_', controller_node '', planner_node ''"),
], ids=['model', 'tf_prefix'])
def test_nodes_that_disagree_on_an_arm_parameter_refuse_to_start(
        tmp_path: Path, override: str, named: str) -> None:
    with Processes(tmp_path, ros_env(DOMAIN)) as procs:
        proc = procs.node('loop_container', '-p', override)
        code = proc.wait_exit(timeout=60)
    out = proc.text()
    assert code == 2, out
    lines = [ln for ln in out.splitlines() if 'refusing to start' in ln]
    assert len(lines) == 1, out
    assert named in lines[0], lines[0]
    assert 'Traceback' not in out, out
    print(f'\n[composition] {lines[0]}')

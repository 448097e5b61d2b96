"""Closed loop over real DDS: sim_node + controller_node + planner_node as real processes.

The graph script (ur10_bringup run_graph.sh --separate) starts the three nodes, each a process
of its own, with the report's section 4.3 scenario in real time, but for the gains: Kp = Ko =
GAIN, four times the report's Kp, so that the error settles in a quarter of the time. This
test listens on the graph's topics with its own rclpy node and asserts what must hold however
slow or busy the machine is: clean exits, every command finite, within the speed limits and
within the acceleration limit's step, and convergence after the settle time. How well it
tracks in real time depends on the machine; that is measured by benchmarks/bench_budget.py,
and the strict bounds are asserted where they are deterministic (offline, lockstep).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import threading
import time

import numpy as np
import pytest
import yaml

rclpy = pytest.importorskip('rclpy')

from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from ur10_kinematics import convert_joint_positions, JOINT_NAMES  # noqa: E402
from ur10_msgs.msg import ControllerState  # noqa: E402
from ur10_ros.ros_node import make_executor  # noqa: E402
from ur10_ros.topics import CONTROLLER_STATE  # noqa: E402
from ur10_ros.wire import (  # noqa: E402
    decode_controller_state,
    decode_float64_array,
    JointStateDecoder,
)

GAIN = 2.0  # 1/s, Kp and Ko
SETTLE = 4.0

# After the motion the error decays as exp(-K t): over the settle time at least by
# exp(-GAIN * SETTLE) = 3.4e-4, whatever the error was when the motion ended.
DECAY = 1e-3
MAX_COMMAND_STEP = 10.0 * 0.01  # rad/s: max_joint_acceleration x the longest gap it counts


def _installed(relative: str) -> Path:
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        p = Path(prefix) / relative
        if p.is_file():
            return p
    pytest.fail(f'{relative} not installed: build the workspace (scripts/env.sh)')


def _stiff_scenario(out: Path) -> Path:
    """report_4_3.yaml with Kp = Ko = GAIN; the file written in ``out``."""
    doc = yaml.safe_load(
        _installed('share/ur10_bringup/config/scenarios/report_4_3.yaml').read_text())
    doc['controller_node']['ros__parameters'].update(kp=[GAIN] * 3, ko=[GAIN] * 3)
    path = out / 'report_4_3_stiff.yaml'
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


@pytest.fixture(scope='module')
def graph_run(tmp_path_factory):
    domain = str(150 + os.getpid() % 50)
    env = dict(os.environ, ROS_DOMAIN_ID=domain, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    os.environ['ROS_DOMAIN_ID'] = domain
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    out = tmp_path_factory.mktemp('closed_loop')
    rclpy.init()
    node = rclpy.create_node('closed_loop_listener')
    # Raw subscriptions that only keep the bytes (decoded after the run): the listener must
    # not load the machine it measures, nor drop messages (deep, reliable queues).
    raw: dict[str, list[bytes]] = {'err': [], 'js': [], 'cmd': []}
    qos = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
    for key, msg_type, topic in (('err', ControllerState, CONTROLLER_STATE),
                                 ('js', JointState, 'joint_states'),
                                 ('cmd', Float64MultiArray,
                                  'forward_velocity_controller/commands')):
        node.create_subscription(msg_type, topic, raw[key].append, qos, raw=True)
    # The nodes' own executor (events by default): a listener that costs more per message
    # than the nodes falls behind on a slow machine and misses the end of the run.
    executor = make_executor()
    executor.add_node(node)
    stop = threading.Event()
    spinner = threading.Thread(target=lambda: [executor.spin_once(0.05)
                                               for _ in iter(stop.is_set, True)])
    spinner.start()
    time.sleep(1.0)  # let the listener's endpoints be discovered first
    try:
        proc = subprocess.run(
            [str(_installed('lib/ur10_bringup/run_graph.sh')), '--scenario',
             str(_stiff_scenario(tmp_path_factory.mktemp('scenario'))), '--output-dir', str(out),
             '--no-record', '--settle-time', str(SETTLE), '--separate'],
            env=env, capture_output=True, text=True, timeout=180)
    finally:
        stop.set()
        spinner.join()
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()
    decoder = JointStateDecoder(JOINT_NAMES)
    rec = {
        # The controller's own errors, where its law ran (before the first desired pose and
        # in its stops they are NaN).
        'err': np.array([(s.stamp_ns * 1e-9, *s.ep, *s.eo) for s in
                         map(decode_controller_state, raw['err'])
                         if np.all(np.isfinite(s.ep))]),
        'js': np.array([(stamp * 1e-9, *q, *qd) for stamp, q, qd, _ in
                        map(decoder.decode, raw['js'])]),
        'cmd': np.array([(0.0, *decode_float64_array(d)) for d in raw['cmd']]),
    }
    return proc, rec, out


def test_graph_exits_cleanly(graph_run):
    proc, _, out = graph_run
    assert proc.returncode == 0, proc.stderr[-3000:]
    graph = json.loads((out / 'graph.json').read_text())
    assert graph['mode'] == 'separate'
    assert graph['exit_codes'] == {'sim_node': 0, 'controller_node': 0, 'planner_node': 0}


def test_converges(graph_run):
    _, rec, _ = graph_run
    err = rec['err']
    assert len(err) > 100 * 10, f'only {len(err)} controller states with errors'
    ep = np.linalg.norm(err[:, 1:4], axis=1)
    eo = np.linalg.norm(err[:, 4:7], axis=1)
    print(f'\nreal-time closed loop (separate processes): max |ep| {ep.max() * 1e3:.3f} mm, '
          f'max |eo| {eo.max() * 1e3:.3f} mrad, final {ep[-1]:.2e} m / {eo[-1]:.2e} rad')
    assert ep[-1] <= max(1e-6, DECAY * ep.max()), f'final position error {ep[-1]:.3e} m'
    assert eo[-1] <= max(1e-6, DECAY * eo.max()), f'final orientation error {eo[-1]:.3e} rad'


def test_joint_velocities_within_limits_and_ramped(graph_run):
    _, rec, _ = graph_run
    cmd = rec['cmd'][:, 1:]
    limits = np.array([2.094, 2.094, np.pi, np.pi, np.pi, np.pi])
    assert np.all(np.isfinite(cmd))
    assert np.all(np.abs(cmd) <= limits + 1e-9)
    # No jump: a command differs from the one before by at most what the acceleration limit
    # allows for the longest gap it counts, unless it is a stop (zero, sent at once).
    jumps = np.abs(np.diff(cmd, axis=0)).max(axis=1)
    stops = np.all(cmd[1:] == 0.0, axis=1)
    print(f'\nlargest change between commands {jumps.max():.4f} rad/s, '
          f'{int(stops.sum())} zero commands')
    assert np.all(jumps[~stops] <= MAX_COMMAND_STEP + 1e-9), jumps[~stops].max()


def test_reaches_the_goal_configuration_branch(graph_run):
    _, rec, _ = graph_run
    q_final = rec['js'][-1, 1:7]
    # Xf in the branch the start chose (report convention: shoulder q1 ~ -0.27 rad, elbow
    # q3 ~ +0.57 rad), in UR's, which the scenario's nodes use.
    q_goal_report = [-0.265757, -0.179090, 0.568444, -0.369550, 0.280750, -1.234647]
    np.testing.assert_allclose(q_final, convert_joint_positions(q_goal_report, 'report', 'ur'),
                               atol=1e-3)

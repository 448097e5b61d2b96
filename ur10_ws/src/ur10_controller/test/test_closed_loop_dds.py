"""Closed loop over real DDS: sim_node + controller_node + planner_node as real processes.

The graph script (ur10_bringup run_graph.sh) starts the three nodes with the report's section
4.3 scenario; this test listens on the graph's topics with its own rclpy node and asserts the
experiment converges from what it receives.
"""

from __future__ import annotations

import os
from pathlib import Path
import subprocess
import threading
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from geometry_msgs.msg import TwistStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

SETTLE = 15.0

# Real time on a shared 2-core machine: the controller's own view (tracking_error: the desired
# sample it had against the joint state it answers) includes scheduling delays; measured here
# 0.3-1.3 mm, and up to ~90 mm when other test suites load both cores. The strict 1 mm /
# 1 mrad bound of the closed-loop issue is asserted where it is deterministic: offline
# (test_offline.py) and in lockstep (ur10_bringup test_end_to_end.py).
MAX_POSITION_ERROR_REAL_TIME = 3e-3  # m
MAX_ORIENTATION_ERROR_REAL_TIME = 3e-3  # rad


def _graph_script() -> Path:
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        p = Path(prefix) / 'lib/ur10_bringup/run_graph.sh'
        if p.is_file():
            return p
    pytest.fail('run_graph.sh not installed: build the workspace (scripts/env.sh)')


@pytest.fixture(scope='module')
def graph_run(tmp_path_factory):
    domain = str(150 + os.getpid() % 50)
    env = dict(os.environ, ROS_DOMAIN_ID=domain, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    os.environ['ROS_DOMAIN_ID'] = domain
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    out = tmp_path_factory.mktemp('closed_loop')
    rclpy.init()
    node = rclpy.create_node('closed_loop_listener')
    rec = {'err': [], 'js': [], 'cmd': []}
    node.create_subscription(
        TwistStamped, 'tracking_error',
        lambda m: rec['err'].append((m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec,
                                     m.twist.linear.x, m.twist.linear.y, m.twist.linear.z,
                                     m.twist.angular.x, m.twist.angular.y,
                                     m.twist.angular.z)), 100)
    node.create_subscription(
        JointState, 'joint_states',
        lambda m: rec['js'].append((time.monotonic(), *m.position, *m.velocity)), 100)
    node.create_subscription(Float64MultiArray, 'forward_velocity_controller/commands',
                             lambda m: rec['cmd'].append((time.monotonic(), *m.data)), 100)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    stop = threading.Event()
    spinner = threading.Thread(target=lambda: [executor.spin_once(0.05)
                                               for _ in iter(stop.is_set, True)])
    spinner.start()
    time.sleep(1.0)  # let the listener's endpoints be discovered first
    try:
        proc = subprocess.run(
            [str(_graph_script()), '--scenario', 'report_4_3', '--output-dir', str(out),
             '--no-record', '--settle-time', str(SETTLE)],
            env=env, capture_output=True, text=True, timeout=180)
    finally:
        stop.set()
        spinner.join()
        node.destroy_node()
        rclpy.try_shutdown()
    return proc, {k: np.array(v) for k, v in rec.items()}, out


def test_graph_exits_cleanly(graph_run):
    proc, _, out = graph_run
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert '"sim_node": 0' in (out / 'graph.json').read_text()


def test_converges_and_tracks(graph_run):
    _, rec, _ = graph_run
    err = rec['err']
    assert len(err) > 500 * 10, f'only {len(err)} tracking_error messages'
    ep = np.linalg.norm(err[:, 1:4], axis=1)
    eo = np.linalg.norm(err[:, 4:7], axis=1)
    print(f'\nreal-time closed loop: max |ep| {ep.max() * 1e3:.3f} mm, max |eo| '
          f'{eo.max() * 1e3:.3f} mrad, final {ep[-1]:.2e} m / {eo[-1]:.2e} rad')
    assert ep.max() < MAX_POSITION_ERROR_REAL_TIME, f'max position error {ep.max():.3e} m'
    assert eo.max() < MAX_ORIENTATION_ERROR_REAL_TIME, f'max orientation error {eo.max():.3e}'
    assert ep[-1] < 1e-6, f'final position error {ep[-1]:.3e} m'
    assert eo[-1] < 1e-6, f'final orientation error {eo[-1]:.3e} rad'


def test_joint_velocities_within_limits_and_smooth(graph_run):
    _, rec, _ = graph_run
    cmd = rec['cmd'][:, 1:]
    limits = np.array([2.094, 2.094, np.pi, np.pi, np.pi, np.pi])
    assert np.all(np.abs(cmd) <= limits + 1e-9)
    # No chattering: the command changes by a small fraction of the limit between cycles.
    jumps = np.abs(np.diff(cmd, axis=0)).max(axis=0)
    assert np.all(jumps < 0.02 * limits), f'largest step-to-step change {jumps}'


def test_reaches_the_goal_configuration_branch(graph_run):
    _, rec, _ = graph_run
    q_final = rec['js'][-1, 1:7]
    # Xf in the branch the start chose (shoulder q1 ~ -0.27 rad, elbow q3 ~ +0.57 rad).
    np.testing.assert_allclose(q_final, [-0.265757, -0.179090, 0.568444, -0.369550,
                                         0.280750, -1.234647], atol=1e-4)

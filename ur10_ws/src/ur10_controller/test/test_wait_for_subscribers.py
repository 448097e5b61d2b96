"""controller_node's wait_for_subscribers over real DDS: no motion until the recorder listens.

The installed executable runs with ``wait_for_subscribers:=2``. A test node plays the sim and
the planner and subscribes to commands, tcp_pose and tracking_error (one subscriber each):
every joint state is answered with zero velocity and a 'waiting for subscribers' status. A
second subscription on commands (the recorder's) makes the counts 2 / 1 / 1: from then on the
controller answers with eq 52 (the reference of test_control_law.py, via
test_controller_node.py), and it keeps doing so when that subscription goes away again.
"""

from __future__ import annotations

from collections.abc import Iterator
import os
from pathlib import Path
import sys
import threading
import time

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import Float64MultiArray

from ur10_kinematics import forward_kinematics

sys.path.insert(0, str(Path(__file__).parent))
from test_controller_node import (  # noqa: E402
    DOMAIN,
    eq52_reference,
    Harness,
    Peer,
    Q,
    RELIABLE,
    start_controller,
    stop,
    wait_for,
)


@pytest.fixture()
def waiting() -> Iterator[Harness]:
    # test_controller_node.py's module fixture (same domain) has stopped its controller.
    saved = {k: os.environ.get(k) for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')}
    os.environ['ROS_DOMAIN_ID'] = DOMAIN
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    rclpy.init()
    peer = Peer()
    executor = SingleThreadedExecutor()
    executor.add_node(peer)
    stop_spin = threading.Event()

    def spin() -> None:
        while not stop_spin.is_set():
            executor.spin_once(timeout_sec=0.02)

    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()
    proc = start_controller('joint_state_timeout:=10.0', 'desired_timeout:=5.0',
                            'max_joint_acceleration:=.inf', 'wait_for_subscribers:=2')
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
        yield Harness(peer, proc)
    finally:
        code, out = stop(proc)
        stop_spin.set()
        spinner.join()
        executor.shutdown()
        peer.destroy_node()
        rclpy.try_shutdown()
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        assert code == 0, out


def test_zero_velocity_until_the_recorder_subscribes(waiting: Harness) -> None:
    h, peer = waiting, waiting.peer
    T_des = forward_kinematics(Q)
    T_des[:3, 3] += [0.0, 0.0, 0.01]
    ref, _, _ = eq52_reference(Q, T_des)
    assert np.abs(ref).max() > 1e-3
    peer.send_desired(T_des)
    assert wait_for(lambda: bool(h.burst(peer.joint_state(), n=1, settle=0.05)), 10.0)
    cmds = h.burst(peer.joint_state(), n=30, settle=0.6)  # 0.6 s: one 2 Hz diagnostic
    with peer.lock:
        diags, n_err = list(peer.diags), len(peer.err)
    print(f'\n[wait_for_subscribers] 1 subscriber of commands: {len(cmds)} commands, max |q_dot|'
          f' {np.abs(cmds).max():.1e}; status {diags[-1][2]["status"] if diags else None}: '
          f'{diags[-1][1] if diags else None!r}')
    assert len(cmds) == 30
    assert all(np.array_equal(c, np.zeros(6)) for c in cmds), 'moved while waiting'
    assert n_err == 0, 'tracking_error while waiting'
    assert diags and all(d[2]['status'] == 'no_desired' for d in diags), diags
    assert 'commands 1/2, tcp_pose 1/1, tracking_error 1/1' in diags[-1][1], diags[-1][1]

    recorder = peer.create_subscription(Float64MultiArray, 'forward_velocity_controller/commands',
                                        lambda m: None, RELIABLE)
    ok = wait_for(lambda: np.allclose(h.burst(peer.joint_state(), n=1, settle=0.0)[-1:] or
                                      np.zeros(6), ref, atol=1e-9, rtol=0), 10.0)
    assert ok, 'still zero with 2 subscribers of commands'
    cmds = h.burst(peer.joint_state(), n=10)
    assert len(cmds) == 10 and all(np.allclose(c, ref, atol=1e-9, rtol=0) for c in cmds)
    # Met once is enough: the recorder going away does not stop the arm.
    peer.destroy_subscription(recorder)
    assert wait_for(lambda: peer.count_subscribers('forward_velocity_controller/commands') == 1,
                    5.0)
    time.sleep(1.0)  # the controller has seen it go too
    cmds = h.burst(peer.joint_state(), n=10)
    assert len(cmds) == 10 and all(np.allclose(c, ref, atol=1e-9, rtol=0) for c in cmds)

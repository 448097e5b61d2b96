"""controller_node's wait_for_subscribers over real DDS: no motion until the recorder listens.

The installed executable runs with ``wait_for_subscribers:=2``. A test node plays the sim and
the planner and subscribes to commands, tcp_pose and controller_state (one subscriber each):
every joint state is answered with zero velocity and a 'waiting for subscribers' status
(and a controller_state that says no_desired, its law not run). A
second subscription on commands (the recorder's) makes the counts 2 / 1 / 1: from then on the
controller answers with eq 52 (the reference of test_control_law.py, via
test_controller_node.py), and it keeps doing so when that subscription goes away again.
"""

from __future__ import annotations

from collections.abc import Iterator
import math
from pathlib import Path
import sys
import time

import numpy as np
import pytest
from std_msgs.msg import Float64MultiArray

from ur10_kinematics import forward_kinematics

sys.path.insert(0, str(Path(__file__).parent))
from test_controller_node import (  # noqa: E402
    controller_with_peer,
    eq52_reference,
    Harness,
    Q,
    RELIABLE,
    stop,
    wait_for,
)


@pytest.fixture()
def waiting() -> Iterator[Harness]:
    # test_controller_node.py's module fixture (same domain) has stopped its controller.
    with controller_with_peer('joint_state_timeout:=10.0', 'desired_timeout:=5.0',
                              'max_joint_acceleration:=.inf', 'wait_for_subscribers:=2'
                              ) as (peer, proc):
        yield Harness(peer, proc)
        code, out = stop(proc)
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
        diags, states = list(peer.diags), list(peer.err)
    print(f'\n[wait_for_subscribers] 1 subscriber of commands: {len(cmds)} commands, max |q_dot|'
          f' {np.abs(cmds).max():.1e}; status {diags[-1][2]["status"] if diags else None}: '
          f'{diags[-1][1] if diags else None!r}')
    assert len(cmds) == 30
    assert all(np.array_equal(c, np.zeros(6)) for c in cmds), 'moved while waiting'
    assert states and {m.status for m in states} == {'no_desired'}
    assert all(math.isnan(m.position_error.x) and not any(m.command) for m in states)
    assert diags and all(d[2]['status'] == 'no_desired' for d in diags), diags
    assert 'commands 1/2, tcp_pose 1/1, controller_state 1/1' in diags[-1][1], diags[-1][1]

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

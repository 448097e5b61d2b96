"""controller_node's state_publish_rate over real DDS: tcp_pose at its own rate.

The installed executable runs with ``state_publish_rate:=50.0`` (its default); a test node
plays the sim (joint states 10 ms apart) and the planner: every joint state gets a command and
a tracking_error (the receipt of the answer), only every other one a tcp_pose.
"""

from __future__ import annotations

from pathlib import Path
import sys

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from test_controller_node import (  # noqa: E402
    controller_with_peer,
    desired_1cm,
    Harness,
    N,
)


def test_tcp_pose_keeps_its_own_rate() -> None:
    # 50 Hz on the joint-state stamps: joint states 10 ms apart give every other one a tcp_pose
    # and every one a tracking_error. (test_controller_node.py's module fixture, same domain,
    # has stopped its controller.)
    with controller_with_peer('state_publish_rate:=50.0', 'desired_timeout:=5.0',
                              'joint_state_timeout:=10.0') as (peer, proc):
        h = Harness(peer, proc)
        h.set_desired(desired_1cm())
        cmds = h.burst(peer.joint_state(), n=N)
        with peer.lock:
            tcp, err = list(peer.tcp), list(peer.err)
    assert len(cmds) == N and len(err) == N
    stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in tcp])
    print(f'\n{len(tcp)} tcp_pose for {N} joint states 10 ms apart')
    assert 0.3 * N <= len(tcp) <= 0.6 * N
    assert np.all(np.diff(stamps) >= 0.02 - 1e-6)  # never closer than the state period

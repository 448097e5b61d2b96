"""controller_node's live parameters over real DDS: ``ros2 param set`` while it answers.

The installed executable runs; a test node plays the sim and the planner (a fixed desired pose
9.8 mm away) and changes parameters through the node's parameter services with rclpy's
AsyncParameterClient, the client ``ros2 param set`` uses. A valid change shows in the next
commands (eq 52 with the new gains; velocity_scale bounds the peak joint speed); an invalid
one is refused with its reason and the commands and the value in force stay as they were.
"""

from __future__ import annotations

from pathlib import Path
import sys
import time

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient

from ur10_kinematics import get_model

sys.path.insert(0, str(Path(__file__).parent))
from test_controller_node import (  # noqa: E402
    controller_with_peer,
    desired_1cm,
    eq52_reference,
    Harness,
    Q,
)

VMAX = get_model('report').velocity_limits


def wait_future(future: object, timeout: float = 10.0) -> bool:
    """Wait (the peer spins in its own thread) until ``future`` is done; return whether it is."""
    deadline = time.monotonic() + timeout
    while not future.done() and time.monotonic() < deadline:  # type: ignore[attr-defined]
        time.sleep(0.01)
    return bool(future.done())  # type: ignore[attr-defined]


def set_params(client: AsyncParameterClient, **values: object) -> list[SetParametersResult]:
    """Set parameters on the controller (one request, each value on its own, as ``ros2 param
    set``); return the per-value results."""
    future = client.set_parameters([Parameter(k, value=v) for k, v in values.items()])
    assert wait_future(future), 'no answer from /controller_node/set_parameters'
    return list(future.result().results)


def get_param(client: AsyncParameterClient, name: str) -> object:
    future = client.get_parameters([name])
    assert wait_future(future), 'no answer from /controller_node/get_parameters'
    return parameter_value_to_python(future.result().values[0])


def test_gains_and_velocity_scale_change_live_and_bad_values_are_refused() -> None:
    with controller_with_peer('joint_state_timeout:=10.0', 'desired_timeout:=5.0',
                              'max_joint_acceleration:=.inf') as (peer, proc):
        h = Harness(peer, proc)
        T_des = desired_1cm()
        h.set_desired(T_des)
        client = AsyncParameterClient(peer, 'controller_node')
        assert client.wait_for_services(timeout_sec=10.0)
        js = peer.joint_state()
        before = h.burst(js, n=5)
        ref, _, _ = eq52_reference(Q, T_des)
        np.testing.assert_allclose(before[-1], ref, rtol=0, atol=1e-9)

        # Gains: the commands are eq 52 with the new ones (scalar and per-axis forms).
        results = set_params(client, kp=1.5, ko=[2.0, 1.0, 0.5])
        assert all(r.successful for r in results), [r.reason for r in results]
        cmds = h.burst(js, n=5)
        ref_new, _, _ = eq52_reference(Q, T_des, Kp=1.5, Ko=np.array([2.0, 1.0, 0.5]))
        assert np.abs(ref_new - ref).max() > 1e-3  # the change is visible
        for c in cmds:
            np.testing.assert_allclose(c, ref_new, rtol=0, atol=1e-9)
        print(f'\n[live] kp 0.5 -> 1.5, ko 1 -> [2, 1, 0.5]: command {np.round(ref, 5)} -> '
              f'{np.round(cmds[-1], 5)} rad/s')

        # A negative gain: refused with the reason, nothing changes.
        results = set_params(client, kp=-1.0)
        assert len(results) == 1 and not results[0].successful
        assert 'Kp' in results[0].reason, results[0].reason
        print(f'[live] kp -1.0 refused: {results[0].reason!r}')
        assert get_param(client, 'kp') == 1.5
        for c in h.burst(js, n=5):
            np.testing.assert_allclose(c, ref_new, rtol=0, atol=1e-9)
        # One bad value in an atomic request refuses the whole request.
        future = client.set_parameters_atomically([Parameter('kp', value=0.7),
                                                   Parameter('ko', value=-2.0)])
        assert wait_future(future), 'no answer from set_parameters_atomically'
        assert not future.result().result.successful
        assert 'Ko' in future.result().result.reason, future.result().result.reason
        assert get_param(client, 'kp') == 1.5
        # Out of the declared range: rclpy refuses it before the node sees it.
        results = set_params(client, velocity_scale=1.5)
        assert not results[0].successful
        # Read-only parameters stay read-only.
        results = set_params(client, model='ur')
        assert not results[0].successful and 'read-only' in results[0].reason.lower(), \
            results[0].reason

        # velocity_scale: the peak joint speed is bounded by the new fraction of the limits.
        results = set_params(client, velocity_scale=0.001)
        assert results[0].successful, results[0].reason
        cmds = h.burst(js, n=5)
        ratio = np.abs(cmds[-1]) / VMAX
        print(f'[live] velocity_scale 0.001: peak |q_dot| / limit {ratio.max():.6f}')
        assert ratio.max() <= 0.001 * (1 + 1e-9)
        assert ratio.max() >= 0.001 * (1 - 1e-9)  # scaled down to the bound, not zeroed
        np.testing.assert_allclose(cmds[-1] / np.abs(cmds[-1]).max(),
                                   ref_new / np.abs(ref_new).max(), atol=1e-9)

"""Two namespaced graphs on one domain each serve their own ``execute_motion`` action.

Two installed ``loop_container`` processes (sim + controller + planner each, real time, the UR
convention) run at once as ``/arm1`` and ``/arm2``, with tf_prefix ``arm1_`` and ``arm2_`` as
a two-arm cell's drivers have, on ``ros_domain('namespaces')`` (shared
with the modules of the same purpose, which run one after another), idle at the same start
joints and waiting for goals. An rclpy client in this process sends a goal to
``/arm1/execute_motion`` and then one to ``/arm2/execute_motion``, and records both arms'
``joint_states``. Checked: each goal is served by its own arm's planner (its result's final
pose is that goal's target, in that arm's frame ``arm1_base``) and moves its own arm only
(the other arm's joints move less than 1e-3 rad, the rest of its own convergence, against
0.07-0.08 rad for the goal's arm); no server answers on the un-namespaced ``execute_motion``;
both processes exit 0 on SIGINT.
"""

from __future__ import annotations

from collections.abc import Iterator
import signal
import threading
import time
from typing import Any

from graph_harness import (
    future_result,
    Processes,
    ros_domain,
    ros_env,
    wait_for_action_graph,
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

from ur10_kinematics import forward_kinematics, quaternion_from_rotation
from ur10_msgs.action import ExecuteMotion
from ur10_msgs.msg import MotionPrimitive

DOMAIN = ros_domain('namespaces')
ARMS = ('arm1', 'arm2')
Q_START = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]
T_START = forward_kinematics(np.array(Q_START), 'ur')
TARGETS = {'arm1': T_START[:3, 3] + [0.05, 0.0, 0.0], 'arm2': T_START[:3, 3] + [0.0, 0.05, 0.0]}


class Client:
    """Action clients for both arms and the root name, and both arms' joint states."""

    def __init__(self) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=DOMAIN)
        self.node = Node('namespaced_actions_test', context=self.context)
        self.actions = {ns: ActionClient(self.node, ExecuteMotion, f'{ns}/execute_motion')
                        for ns in ('/arm1', '/arm2', '')}
        self.lock = threading.Lock()
        self.q: dict[str, list[np.ndarray]] = {arm: [] for arm in ARMS}
        for arm in ARMS:
            self.node.create_subscription(
                JointState, f'/{arm}/joint_states',
                lambda m, a=arm: self._add(a, np.array(m.position)), 100)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _add(self, arm: str, q: np.ndarray) -> None:
        with self.lock:
            self.q[arm].append(q)

    def joints(self, arm: str) -> np.ndarray:
        with self.lock:
            return np.array(self.q[arm])

    def run_goal(self, arm: str, target: np.ndarray) -> Any:
        """Send a one-lin goal to ``arm``'s action and wait for its result.

        The requests go through the executor's thread (rclpy issue 1123: a request sent from
        another thread can lose its answer).
        """
        goal = ExecuteMotion.Goal(motions=[MotionPrimitive(
            type='lin', position=[float(v) for v in target],
            orientation_xyzw=quaternion_from_rotation(T_START[:3, :3]).tolist())])
        action = self.actions[f'/{arm}']
        sent = self.executor.create_task(lambda: action.send_goal_async(goal))
        handle = future_result(future_result(sent, 10.0, 'send_goal'), 20.0,
                               f'{arm} goal response')
        assert handle.accepted
        asked = self.executor.create_task(handle.get_result_async)
        return future_result(future_result(asked, 10.0, 'get_result'), 60.0,
                             f'{arm} result').result

    def close(self) -> None:
        self.executor.shutdown()
        for action in self.actions.values():
            action.destroy()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture(scope='module')
def run(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    out = tmp_path_factory.mktemp('namespaced_actions')
    sections: dict[str, dict[str, Any]] = {}
    for arm in ARMS:
        for node in ('sim_node', 'controller_node', 'planner_node'):
            sections[f'/{arm}/{node}'] = {'tf_prefix': f'{arm}_'}
        sections[f'/{arm}/sim_node']['initial_positions'] = list(Q_START)
        sections[f'/{arm}/controller_node'].update(kp=[2.0] * 3, ko=[2.0] * 3)
    params = write_ur_params(out / 'params.yaml', sections)
    result: dict[str, Any] = {}
    with Processes(out, ros_env(DOMAIN)) as procs:
        graphs = {arm: procs.node('loop_container', '-r', f'__ns:=/{arm}', params=params)
                  for arm in ARMS}
        client = Client()
        try:
            for arm in ARMS:
                wait_for_action_graph(client.actions[f'/{arm}'],
                                      lambda a=arm: len(client.joints(a)),
                                      graphs[arm], graphs.values(), f'/{arm} ')
            result['root_server'] = client.actions[''].wait_for_server(timeout_sec=2.0)
            for arm in ARMS:
                other = next(a for a in ARMS if a != arm)
                n_mine, n_other = len(client.joints(arm)), len(client.joints(other))
                result[arm] = client.run_goal(arm, TARGETS[arm])
                time.sleep(0.5)  # the arm settles on its last desired pose
                result[f'{arm}_q'] = client.joints(arm)[n_mine:]
                result[f'{arm}_other_q'] = client.joints(other)[n_other:]
        finally:
            client.close()
        result['codes'] = {a: g.stop(signal.SIGINT, timeout=20.0).code
                           for a, g in graphs.items()}
    yield result


def test_each_arms_goal_is_served_by_its_own_planner(run: dict[str, Any]) -> None:
    for arm in ARMS:
        result = run[arm]
        assert result.error_code == ExecuteMotion.Result.SUCCEEDED, (arm, result.message)
        assert result.final_desired_pose.header.frame_id == f'{arm}_base'
        p = result.final_desired_pose.pose.position
        print(f'\n[namespaced actions] {arm}: {result.message}; final |ep| '
              f'{result.final_position_error * 1e3:.3f} mm')
        np.testing.assert_allclose([p.x, p.y, p.z], TARGETS[arm], atol=1e-9)


def test_a_goal_moves_its_own_arm_only(run: dict[str, Any]) -> None:
    for arm in ARMS:
        mine, other = run[f'{arm}_q'], run[f'{arm}_other_q']
        assert len(mine) > 100 and len(other) > 100, (len(mine), len(other))
        moved = np.abs(mine - mine[0]).max()
        still = np.abs(other - other[0]).max()
        print(f'\n[namespaced actions] goal to {arm}: its joints moved {moved:.4f} rad, the '
              f"other arm's {still:.1e} rad")
        assert moved > 0.01
        # The other arm only finishes converging on its own last goal (about 0.1 mm left when
        # that goal succeeded): had it taken this goal, it would move as far as this one.
        assert still < 1e-3 < moved / 50, f"the other arm moved by {still} rad during {arm}'s goal"


def test_no_server_on_the_root_name_and_both_exit_0(run: dict[str, Any]) -> None:
    assert run['root_server'] is False, 'a server answers on the un-namespaced execute_motion'
    assert run['codes'] == {'arm1': 0, 'arm2': 0}, run['codes']

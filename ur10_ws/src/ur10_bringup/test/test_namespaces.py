"""Two graphs in two namespaces on one ROS domain: no cross-talk, both converge, statuses apart.

Two installed ``loop_container`` processes (sim + controller + planner each, real time) run
at once with ``--ros-args -r __ns:=/arm1`` and ``-r __ns:=/arm2`` on the same domain, from the
report's 4.3 scenario with a 3 s motion; arm2's goal is 7 cm away from arm1's, and the gains are
2 /s. A probe node
in this process checks, over DDS:

* every loop topic exists under each namespace, published by that namespace's nodes only, and
  nothing is published on the un-namespaced names;
* each arm converges to its own goal (the last tcp_pose of each within 1 mm of its goal, and
  7 cm from the other's): had one controller taken the other graph's desired poses, it would
  have gone to the wrong goal;
* /diagnostics carries six statuses told apart by name (``/arm1/controller_node: ...``) and by
  hardware_id (``ur10_arm1``, ``ur10_arm2``, set per graph by the parameter);
* both processes exit 0 on SIGINT.

The scenario's sections are keyed by node name (``sim_node:``), which a params file applies to
the node of that name in the root namespace only; the test writes each graph's file with the
fully qualified names (``/arm1/sim_node:``), as a user running namespaced graphs does. The
processes are started and stopped by graph_harness.Processes, on ROS domain
``ros_domain('namespaces')``.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
import signal
import threading
import time

from graph_harness import ContextNode, poll_until, Processes, ros_domain, ros_env, SCENARIO
import numpy as np
import pytest
import yaml

rclpy = pytest.importorskip('rclpy')

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402

DOMAIN = ros_domain('namespaces')
ARMS = ('arm1', 'arm2')
GOAL_SHIFT = np.array([0.04, 0.04, -0.04])  # m, arm2's goal from arm1's (6.9 cm)
UNKNOWN = '_NODE_NAMESPACE_UNKNOWN_'  # rmw's namespace of a node not discovered yet
LOOP_TOPICS = ('joint_states', 'forward_velocity_controller/commands', 'desired_pose',
               'desired_twist', 'tcp_pose', 'controller_node/controller_state')


def params_file(arm: str, goal: np.ndarray, out: Path) -> Path:
    """The scenario's node sections re-keyed to /<arm>/<node>, with a short motion to goal."""
    doc = yaml.safe_load(SCENARIO.read_text())
    sections = {}
    for key, section in doc.items():
        if key == 'ur10_scenario':
            continue  # read by the graph scripts, not by a node
        sections[key if key.startswith('/') else f'/{arm}/{key}'] = section
    planner = sections[f'/{arm}/planner_node']['ros__parameters']
    planner.update({'goal_position': [float(v) for v in goal], 'duration': 3.0,
                    'start_delay': 0.5, 'exit_when_done': True, 'hold_time': 0.5})
    # Gains of 2 /s: the error left by the short motion decays within the test's seconds.
    sections[f'/{arm}/controller_node']['ros__parameters'].update(
        {'kp': [2.0, 2.0, 2.0], 'ko': [2.0, 2.0, 2.0]})
    sections.setdefault('/**', {'ros__parameters': {}})['ros__parameters']['hardware_id'] = \
        f'ur10_{arm}'
    path = out / f'{arm}.yaml'
    path.write_text(yaml.safe_dump(sections))
    return path


class Probe:
    """tcp_pose of both arms and /diagnostics, in a context of its own, spun by a thread."""

    def __init__(self) -> None:
        self.ros = ContextNode('namespaces_probe', DOMAIN)
        self.node = self.ros.node
        qos = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
        self.lock = threading.Lock()
        self.tcp: dict[str, list[np.ndarray]] = {a: [] for a in ARMS}
        for arm in ARMS:
            self.node.create_subscription(
                PoseStamped, f'/{arm}/tcp_pose',
                lambda m, arm=arm: self._add(arm, m), qos)
        self.statuses: dict[str, set[str]] = {}  # status name -> hardware_ids
        self.conflicts: list[str] = []  # 'name: message' of every writer_conflict status
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 100)
        self.ros.start()

    def _add(self, arm: str, msg: PoseStamped) -> None:
        p = msg.pose.position
        with self.lock:
            self.tcp[arm].append(np.array([p.x, p.y, p.z]))

    def _on_diag(self, arr: DiagnosticArray) -> None:
        with self.lock:
            for st in arr.status:
                self.statuses.setdefault(st.name, set()).add(st.hardware_id)
                if 'writer_conflict' in st.message:
                    self.conflicts.append(f'{st.name}: {st.message}')

    def endpoints(self, topic: str) -> tuple[list[str], list[str]]:
        """Namespaces of the publishers and of the subscribers of ``topic`` (this probe's
        own subscriptions excluded)."""
        pubs = [i.node_namespace for i in self.node.get_publishers_info_by_topic(topic)]
        subs = [i.node_namespace for i in self.node.get_subscriptions_info_by_topic(topic)
                if i.node_name != 'namespaces_probe']
        return pubs, subs

    def discovered(self, topic: str) -> bool:
        """True once ``topic`` has publishers whose nodes are known (rmw names a node's
        namespace only after its graph information has arrived)."""
        pubs, subs = self.endpoints(topic)
        return bool(pubs) and UNKNOWN not in pubs + subs

    def close(self) -> None:
        self.ros.close()


@pytest.fixture(scope='module')
def run(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict]:
    out = tmp_path_factory.mktemp('namespaces')
    goal1 = np.array(yaml.safe_load(SCENARIO.read_text())['planner_node']['ros__parameters']
                     ['goal_position'])
    goals = {'arm1': goal1, 'arm2': goal1 + GOAL_SHIFT}
    probe = Probe()
    result: dict = {'goals': goals}
    try:
        with Processes(out, ros_env(DOMAIN)) as procs:
            arms = {arm: procs.node('loop_container', '-r', f'__ns:=/{arm}',
                                    params=params_file(arm, goals[arm], out))
                    for arm in ARMS}
            # The graph while both arms move (the planners are gone once they finish).
            result['moving'] = poll_until(lambda: all(
                'moving to parameter goal' in p.text() for p in arms.values()), 60.0)
            poll_until(lambda: all(probe.discovered(f'/{a}/{t}') for a in ARMS
                                   for t in LOOP_TOPICS), 10.0)
            result['endpoints'] = {t: {ns: probe.endpoints(f'{ns}/{t}')
                                       for ns in ('', '/arm1', '/arm2')}
                                   for t in LOOP_TOPICS}
            result['finished'] = poll_until(lambda: all(
                'finished; the other nodes' in p.text() for p in arms.values()), 90.0)
            # The loops go on holding the last desired pose: let them settle a little.
            time.sleep(2.0)
            result['alive'] = {a: p.alive() for a, p in arms.items()}
            stopped = {a: p.stop(signal.SIGINT, timeout=20.0) for a, p in arms.items()}
    finally:
        probe.close()
    with probe.lock:
        result['tcp'] = {a: list(v) for a, v in probe.tcp.items()}
        result['statuses'] = dict(probe.statuses)
        result['conflicts'] = list(probe.conflicts)
    result['codes'] = {a: s.code for a, s in stopped.items()}
    result['log_text'] = {a: s.output for a, s in stopped.items()}
    yield result


def test_both_graphs_ran_and_exit_0(run: dict) -> None:
    assert run['finished'], {a: t[-2000:] for a, t in run['log_text'].items()}
    assert all(run['alive'].values()), run['log_text']
    assert run['codes'] == {'arm1': 0, 'arm2': 0}, run['log_text']
    for text in run['log_text'].values():
        assert 'Traceback' not in text and '[FATAL]' not in text, text[-3000:]


def test_no_cross_talk_on_the_loop_topics(run: dict) -> None:
    assert run['moving'], {a: t[-2000:] for a, t in run['log_text'].items()}
    for topic, by_ns in run['endpoints'].items():
        assert by_ns[''] == ([], []), f'/{topic} is in use: {by_ns[""]}'
        for ns in ('/arm1', '/arm2'):
            pubs, subs = by_ns[ns]
            assert pubs, f'{ns}/{topic} has no publisher'
            assert set(pubs) == {ns}, f'{ns}/{topic} published from {pubs}'
            assert set(subs) <= {ns}, f'{ns}/{topic} taken by {subs}'
    print('\n[namespaces] publishers per loop topic: ' + ', '.join(
        f'{t}: {len(v["/arm1"][0])} + {len(v["/arm2"][0])}' for t, v in run['endpoints'].items()))


def test_each_arm_converges_to_its_own_goal(run: dict) -> None:
    goals = run['goals']
    for arm, other in (('arm1', 'arm2'), ('arm2', 'arm1')):
        assert len(run['tcp'][arm]) > 100, f'few tcp_pose from {arm}'
        last = run['tcp'][arm][-1]
        own = float(np.linalg.norm(last - goals[arm]))
        far = float(np.linalg.norm(last - goals[other]))
        print(f'\n[namespaces] {arm}: last tcp_pose {own * 1e3:.4f} mm from its goal, '
              f"{far * 1e3:.1f} mm from the other arm's")
        assert own < 1e-3
        assert far > 0.05


def test_statuses_are_told_apart_by_name_and_hardware_id(run: dict) -> None:
    statuses = run['statuses']
    for arm in ARMS:
        for name in (f'/{arm}/sim_node: simulator', f'/{arm}/controller_node: eq 52 pose control',
                     f'/{arm}/planner_node: state'):
            assert statuses.get(name) == {f'ur10_{arm}'}, (name, sorted(statuses.items()))


def test_no_node_sees_the_other_arms_writers(run: dict) -> None:
    # Each arm's loop topics are namespaced: the one-writer check counts only its own.
    assert run['conflicts'] == []

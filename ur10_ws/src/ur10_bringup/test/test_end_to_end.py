"""End to end: run_graph.sh runs the report's 4.3 experiment; the bag is read back and checked.

The issue: "End to end in CI: the graph script runs the report's experiment; the test reads the
bag and asserts convergence (thresholds of the closed-loop issue), the topic list and types,
and that the bag reads back with rosbags and with the mcap + mcap-ros2-support readers."

One recorded run of the installed ``run_graph.sh --scenario report_4_3`` per module (fixture),
then the installed ``analyze_bag``, both started by graph_harness.Processes. The bag is read
with ur10_analysis's reader (graph_harness.read_bag) and cross-checked, message by message,
with a reader of its own (mcap + mcap_ros2); the tracking error is computed here (desired_pose
interpolated at the joint_states stamps against forward kinematics of joint_states), apart
from ur10_analysis's metrics, and compared with its metrics.json. Two more tests run the graph
without recording and check that every process is stopped when a node dies (SIGKILL) and when
the script itself gets SIGINT. Measured numbers are printed (``pytest -s``); timing is never
asserted. ROS domains: ``ros_domain('end_to_end', 0..2)``.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass
import json
import os
from pathlib import Path
import signal
import time
from typing import Any

from graph_harness import (
    Bag,
    block_in,
    EXES,
    offline_steps,
    pid_alive,
    Proc,
    Processes,
    processes_in_groups,
    read_bag,
    ros_domain,
    ros_env,
    SCENARIO_MODEL,
    siciliano_eo,
    wait_until,
)
from graph_harness import fk_tracking_error as fk_tracking_error_in
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from scipy.spatial.transform import Rotation
import yaml

from ur10_kinematics import (
    forward_kinematics,
    get_model,
    JOINT_NAMES,
    rotation_from_euler_xyz_intrinsic,
)

DOMAIN_BASE = ros_domain('end_to_end')  # and the next two, for the cleanup tests
SETTLE = 15.0

# requirements section 5: X0 and Xf (position m, Euler xyz intrinsic rad: R = Rx Ry Rz).
X0 = ([1.06034935, 0.53317201, 0.56651503],
      [0.30910149216651917, -0.4955812096595764, 0.5295810699462891])
XF = ([-0.22134912, 0.14831257, 1.37516093],
      [1.218836784362793, -1.554880142211914, 1.5740549564361572])

# The closed-loop issue's thresholds.
MAX_POSITION_ERROR = 1e-3  # m, during the motion
MAX_ORIENTATION_ERROR = 1e-3  # rad, |eo|
FINAL_POSITION_ERROR = 1e-6  # m
FINAL_ORIENTATION_ERROR = 1e-6  # rad

EXPECTED_TOPICS = {
    '/joint_states': 'sensor_msgs/msg/JointState',
    '/forward_velocity_controller/commands': 'std_msgs/msg/Float64MultiArray',
    '/desired_pose': 'geometry_msgs/msg/PoseStamped',
    '/desired_twist': 'geometry_msgs/msg/TwistStamped',
    '/planned_path': 'nav_msgs/msg/Path',
    '/tcp_pose': 'geometry_msgs/msg/PoseStamped',
    '/controller_node/controller_state': 'ur10_msgs/msg/ControllerState',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
    '/execute_motion/_action/status': 'action_msgs/msg/GoalStatusArray',
    '/execute_motion/_action/feedback': 'ur10_msgs/action/ExecuteMotion_FeedbackMessage',
}
"""Every topic of the graph that has a publisher in report_4_3. goal_pose and the speed
scaling topic have none there; the recorder adds a topic to the bag only when a publisher is
discovered (or at its first message), so they are not in the bag (checked below)."""
SILENT_TOPICS = {'/execute_motion/_action/status', '/execute_motion/_action/feedback'}
"""Topics with a publisher but no message in report_4_3: no action goal is sent."""


# ---------------------------------------------------------------------------------------------
# The recorded run


@dataclass
class Run:
    out: Path
    stderr: str
    graph_seconds: float
    analysis_seconds: float
    metrics: dict[str, Any]


@pytest.fixture(scope='module')
def run(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Run]:
    out = tmp_path_factory.mktemp('e2e')
    env = ros_env(DOMAIN_BASE)
    with Processes(out / 'harness', env) as procs:
        t0 = time.monotonic()
        graph = procs.run_graph('--scenario', 'report_4_3', '--output-dir', str(out / 'graph'),
                                '--settle-time', f'{SETTLE:g}', '--lockstep')
        code = graph.wait_exit(timeout=300)
        graph_seconds = time.monotonic() - t0
        assert code == 0, f'run_graph.sh failed ({code}):\n{graph.text()}'
        t1 = time.monotonic()
        ana = procs.start('analyze_bag', [str(EXES['analyze_bag']), str(out / 'graph' / 'bag'),
                                          '--output-dir', str(out / 'analysis'),
                                          '--no-animation'])
        assert ana.wait_exit(timeout=300) == 0, f'analyze_bag failed:\n{ana.text()}'
        analysis_seconds = time.monotonic() - t1
    metrics = json.loads((out / 'analysis' / 'metrics.json').read_text())
    print(f'\n[e2e] run_graph.sh {graph_seconds:.1f} s, analyze_bag {analysis_seconds:.1f} s')
    yield Run(out / 'graph', graph.text(), graph_seconds, analysis_seconds, metrics)


@pytest.fixture(scope='module')
def bag(run: Run) -> Bag:
    """Every message of the bag, read with ur10_analysis's reader."""
    b = read_bag(run.out / 'bag')
    assert sum(b.counts.values()), 'empty bag'
    return b


def pose(position: list[float], euler: list[float]) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rotation_from_euler_xyz_intrinsic(*euler)
    T[:3, 3] = position
    return T


def fk_tracking_error(b: Bag) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """|ep| (m) and |eo| (rad) at the joint_states stamps within the desired_pose span."""
    return fk_tracking_error_in(b, -np.inf, np.inf)
def test_graph_ran_and_every_node_exited_0(run: Run) -> None:
    graph = json.loads((run.out / 'graph.json').read_text())
    # The default: the loop's three nodes composed in one process.
    assert graph['exit_codes'] == {'recorder_node': 0, 'loop_container': 0}
    assert graph['mode'] == 'composed' and graph['lockstep'] is True
    assert set(graph['cpu_s']) == {'recorder_node', 'loop_container'}
    assert all(cpu > 0.0 for cpu in graph['cpu_s'].values())
    assert graph['scenario'].endswith('report_4_3.yaml')
    assert float(graph['settle_time_s']) == SETTLE
    assert graph['ros_domain_id'] == DOMAIN_BASE
    assert 'all nodes exited cleanly' in run.stderr
    for exe in ('recorder_node', 'loop_container'):
        log = (run.out / 'logs' / f'{exe}.log').read_text()
        assert 'Traceback' not in log, f'{exe}:\n{log}'
    log = (run.out / 'logs' / 'loop_container.log').read_text()
    for node in ('sim_node', 'controller_node', 'planner_node'):
        assert f'[{node}]' in log, f'{node} did not run in the container:\n{log}'
    assert '[planner_node]: finished; the other nodes of this process go on' in log


def test_convergence_fk_tracking_error(run: Run, bag: Bag) -> None:
    t, ep, eo = fk_tracking_error(bag)
    assert len(t) > 1000, f'only {len(t)} joint states during the motion'
    i_p, i_o = int(np.argmax(ep)), int(np.argmax(eo))
    T_final = forward_kinematics(bag.js_q[-1], SCENARIO_MODEL)
    R_des_final = Rotation.from_quat(bag.des_quat[-1]).as_matrix()
    ep_final = float(np.linalg.norm(bag.des_p[-1] - T_final[:3, 3]))
    eo_final = float(np.linalg.norm(siciliano_eo(R_des_final, T_final[:3, :3])))
    fk = run.metrics['tracking_error_fk']
    print(f'\n[e2e] FK tracking error over {len(t)} joint states ({t[-1] - t[0]:.2f} s of '
          f'desired_pose): max |ep| {ep[i_p] * 1e3:.4f} mm at +{t[i_p] - t[0]:.2f} s, '
          f'max |eo| {eo[i_o] * 1e3:.4f} mrad at +{t[i_o] - t[0]:.2f} s, RMS |ep| '
          f'{np.sqrt(np.mean(ep ** 2)) * 1e3:.4f} mm')
    print(f'[e2e] final (last joint state vs last desired pose): |ep| {ep_final:.3e} m, '
          f'|eo| {eo_final:.3e} rad')
    print(f'[e2e] metrics.json tracking_error_fk: max {fk["position_m"]["max"] * 1e3:.4f} mm, '
          f'{fk["orientation_eo_rad"]["max"] * 1e3:.4f} mrad, final '
          f'{fk["position_m"]["final"]:.3e} m, {fk["orientation_eo_rad"]["final"]:.3e} rad')
    assert ep.max() < MAX_POSITION_ERROR, f'max |ep| {ep.max():.3e} m'
    assert eo.max() < MAX_ORIENTATION_ERROR, f'max |eo| {eo.max():.3e} rad'
    assert ep_final < FINAL_POSITION_ERROR
    assert eo_final < FINAL_ORIENTATION_ERROR
    # The analysis (its own interpolation, held after the last desired pose) agrees.
    assert fk['samples'] >= len(t)
    assert fk['position_m']['max'] == pytest.approx(ep.max(), rel=1e-3, abs=1e-7)
    assert fk['orientation_eo_rad']['max'] == pytest.approx(eo.max(), rel=1e-3, abs=1e-7)
    assert fk['position_m']['final'] == pytest.approx(ep_final, abs=1e-9)
    assert fk['orientation_eo_rad']['final'] == pytest.approx(eo_final, abs=1e-9)
    # The controller's own view (controller_state: the desired sample it used, carried to the
    # joint state it answers) is reported, not asserted: a late desired_pose on a loaded
    # machine shows there as error.
    te = run.metrics['tracking_error']
    assert te['source'] == 'controller_state topic'
    print(f'[e2e] controller_state (controller view): max {te["position_m"]["max"] * 1e3:.4f}'
          f' mm, {te["orientation_eo_rad"]["max"] * 1e3:.4f} mrad; final '
          f'{te["position_m"]["final"]:.3e} m')
    assert te['position_m']['final'] < FINAL_POSITION_ERROR


def test_measured_timing_numbers(run: Run) -> None:
    """Print what the analysis measured (answered fraction, latencies, rates); no timing
    assertions, only that the numbers exist and are sane; in lockstep every joint state is
    answered exactly once."""
    m = run.metrics
    ans, lat = m['joint_states_answered'], m['command_latency_ms']
    js = m['joint_states_timing']['stamp']
    print(f'\n[e2e] joint_states {js["rate_hz"]:.1f} Hz (stamps), max interval '
          f'{js["max_interval_ms"]:.1f} ms; answered exactly once {ans["exactly_one"]:.4f} '
          f'({ans["missing"]} missing, {ans["more_than_one"]} more than once of '
          f'{ans["joint_states"]}); answer latency p50 {ans["latency_ms"]["p50"]:.2f} ms, '
          f'p99 {ans["latency_ms"]["p99"]:.2f} ms; command latency p50 {lat["p50"]:.2f} ms, '
          f'p99 {lat["p99"]:.2f} ms, max {lat["max"]:.1f} ms')
    print('[e2e] topic rates (Hz): ' + ', '.join(
        f'{k} {v.get("rate_hz", float("nan")):.1f}' for k, v in sorted(m['topics'].items())))
    # Lockstep: every joint state is answered exactly once, by construction and measurement
    # (latencies are on sim time there, so they are printed, not judged).
    assert ans['exactly_one'] == 1.0 and ans['missing'] == 0 and ans['more_than_one'] == 0
    assert ans['joint_states'] > 1000
    assert lat['count'] > 1000 and lat['p50'] <= lat['p99'] <= lat['max']
    assert m['warnings'] == []


def test_joint_states_are_in_ur_convention_and_give_tcp_pose(run: Run, bag: Bag) -> None:
    """The main job's joint_states are UR's joint angles: what ur10.urdf (and ur_description)
    takes. FK in UR's convention of each recorded joint state equals the controller's tcp_pose
    of its stamp (test_urdf.py shows ur10.urdf's base -> tool0 equals that FK, with a parser
    of its own), and the sim reported model 'ur'."""
    assert SCENARIO_MODEL == 'ur'
    by_stamp = {int(s): i for i, s in enumerate(bag.js_ns)}
    pairs = [(by_stamp[int(s)], k) for k, s in enumerate(bag.tcp_ns) if int(s) in by_stamp]
    assert len(pairs) > 100, f'{len(pairs)} tcp_pose with their joint state in the bag'
    js_i, tcp_i = (np.array(x) for x in zip(*pairs))
    T = forward_kinematics(bag.js_q[js_i], 'ur')
    dp = np.abs(T[:, :3, 3] - bag.tcp_p[tcp_i]).max()
    dR = np.abs(T[:, :3, :3] - Rotation.from_quat(bag.tcp_quat[tcp_i]).as_matrix()).max()
    print(f'\n[e2e] tcp_pose vs FK(joint_states, ur) over {len(pairs)} stamps: {dp:.1e} m, '
          f'{dR:.1e} (rotation entries)')
    assert dp < 1e-12 and dR < 1e-9
    # The same angles read in the report's convention give another pose: the check can fail.
    T_report = forward_kinematics(bag.js_q[js_i[:1]], 'report')
    assert np.abs(T_report[0, :3, 3] - bag.tcp_p[tcp_i[0]]).max() > 0.1
    models = run.metrics['reported_models']
    assert run.metrics['model'] == 'ur'  # the analysis read them as the sim reported
    assert models.get('sim_node') == 'ur' and models.get('controller_node') == 'ur', models


def test_joint_velocities_within_limits(run: Run, bag: Bag) -> None:
    vmax = get_model('report').velocity_limits
    assert bag.js_qd.shape[1] == 6 and bag.cmd.shape[1] == 6
    peak_js = np.max(np.abs(bag.js_qd), axis=0)
    peak_cmd = np.max(np.abs(bag.cmd), axis=0)
    print(f'\n[e2e] peak |q_dot| joint_states {np.round(peak_js, 4).tolist()} rad/s, commands '
          f'{np.round(peak_cmd, 4).tolist()} rad/s, limits {np.round(vmax, 3).tolist()}')
    assert np.all(peak_js <= vmax * (1 + 1e-12))
    assert np.all(peak_cmd <= vmax * (1 + 1e-12))
    assert np.all(np.isfinite(bag.cmd))
    assert np.max(peak_js) > 0.05  # it did move
    jv = run.metrics['joint_velocity']
    np.testing.assert_allclose(jv['max_abs_joint_states_rad_s'], peak_js, rtol=1e-12)
    np.testing.assert_allclose(jv['max_abs_command_rad_s'], peak_cmd, rtol=1e-12)


def test_topic_list_and_types(run: Run, bag: Bag) -> None:
    print(f'\n[e2e] topics: {dict(sorted(bag.counts.items()))}')
    present = 'goal_pose' in ' '.join(bag.types)
    print(f'[e2e] goal_pose in the bag: {present} (no publisher in report_4_3)')
    assert bag.types == EXPECTED_TOPICS
    assert all(bag.counts[t] > 0 for t in set(EXPECTED_TOPICS) - SILENT_TOPICS)
    assert all(bag.counts[t] == 0 for t in SILENT_TOPICS)
    assert bag.counts['/planned_path'] == 1
    topics = run.metrics['topics']
    assert {v['name']: v['type'] for v in topics.values()} == EXPECTED_TOPICS
    assert {v['name']: v['count'] for v in topics.values()} == dict(bag.counts)


def test_metadata_yaml_matches_the_bag(run: Run, bag: Bag) -> None:
    info = yaml.safe_load((run.out / 'bag' / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']
    assert info['version'] == 9  # rosbag2 of Jazzy
    assert info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == ['bag.mcap']
    assert (run.out / 'bag' / 'bag.mcap').stat().st_size > 0
    per_topic = {e['topic_metadata']['name']: e for e in info['topics_with_message_count']}
    assert {k: e['topic_metadata']['type'] for k, e in per_topic.items()} == EXPECTED_TOPICS
    assert {k: e['message_count'] for k, e in per_topic.items()} == dict(bag.counts)
    assert all(e['topic_metadata']['serialization_format'] == 'cdr'
               for e in per_topic.values())
    durability = {k: e['topic_metadata']['offered_qos_profiles'][0]['durability']
                  for k, e in per_topic.items()}
    assert durability['/planned_path'] == 'transient_local'
    assert info['message_count'] == sum(bag.counts.values())
    assert sum(f['message_count'] for f in info['files']) == info['message_count']
    assert info['starting_time']['nanoseconds_since_epoch'] == bag.first_log_ns
    assert info['duration']['nanoseconds'] == bag.last_log_ns - bag.first_log_ns
    assert bag.data.t0_ns == bag.first_log_ns


def test_bag_decodes_with_mcap_ros2_and_matches_rosbags(run: Run, bag: Bag) -> None:
    counts: Counter[str] = Counter()
    js_q: list[list[float]] = []
    js_ns: list[int] = []
    js_log: list[int] = []
    state_ns: list[int] = []
    state_cmd: list[list[float]] = []
    cmd: list[list[float]] = []
    des_p: list[list[float]] = []
    with open(run.out / 'bag' / 'bag.mcap', 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None
        types = {ch.topic: summary.schemas[ch.schema_id].name
                 for ch in summary.channels.values()}
        assert types == EXPECTED_TOPICS
        assert all(ch.message_encoding == 'cdr' for ch in summary.channels.values())
        assert all(s.encoding == 'ros2msg' for s in summary.schemas.values())
        for _, channel, message, msg in reader.iter_decoded_messages(log_time_order=True):
            counts[channel.topic] += 1
            if channel.topic == '/joint_states':
                idx = [list(msg.name).index(n) for n in JOINT_NAMES]
                js_q.append([msg.position[i] for i in idx])
                js_ns.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
                js_log.append(message.log_time)
            elif channel.topic == '/forward_velocity_controller/commands':
                cmd.append(list(msg.data))
            elif channel.topic == '/controller_node/controller_state':
                state_ns.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
                state_cmd.append(list(msg.command))
            elif channel.topic == '/desired_pose':
                p = msg.pose.position
                des_p.append([p.x, p.y, p.z])
        stats = summary.statistics
    assert counts == Counter(bag.counts)
    assert stats is not None and stats.message_count == sum(bag.counts.values())
    # Same values, stamps and log times as ur10_analysis's reader decoded (its series of
    # stamped topics are sorted by stamp: compare in that order).
    order = np.lexsort((js_log, js_ns))
    np.testing.assert_array_equal(np.array(js_ns)[order], bag.js_ns)
    np.testing.assert_array_equal(np.array(js_log)[order], bag.js_log_ns)
    np.testing.assert_array_equal(np.array(js_q)[order], bag.js_q)
    np.testing.assert_array_equal(np.array(cmd), bag.cmd)
    cs = bag.data.controller_state
    assert cs is not None
    np.testing.assert_array_equal(np.array(state_ns), cs.t_stamp_ns)
    np.testing.assert_array_equal(np.array(state_cmd), cs.command)
    # One state per command, with that command: the states' commands are, in order, a run of
    # the recorded commands (the recorder may match one of the two topics a little later).
    # (block_in fails unless it finds them, at most 100 states at the head unmatched)
    head, start = block_in(np.array(cmd), np.array(state_cmd))
    print(f'\n[e2e] {len(state_cmd)} controller_states: their commands are recorded commands '
          f'{start} - {start + len(state_cmd) - head - 1} of {len(cmd)} (the first {head} '
          'states before the recorder had matched the commands)')
    np.testing.assert_array_equal(np.sort(np.array(des_p), axis=0), np.sort(bag.des_p, axis=0))
    print(f'\n[e2e] mcap + mcap_ros2 decoded {sum(counts.values())} messages on '
          f'{len(counts)} topics: the same counts, stamps, log times and values as '
          f'ur10_analysis.bag_reader')


def test_bag_holds_the_whole_motion(bag: Bag) -> None:
    T0, Tf = pose(*X0), pose(*XF)
    R_first = Rotation.from_quat(bag.des_quat[0]).as_matrix()
    R_last = Rotation.from_quat(bag.des_quat[-1]).as_matrix()
    np.testing.assert_allclose(bag.des_p[0], T0[:3, 3], atol=1e-6)
    np.testing.assert_allclose(R_first, T0[:3, :3], atol=1e-6)
    np.testing.assert_allclose(bag.des_p[-1], Tf[:3, 3], atol=1e-9)
    np.testing.assert_allclose(R_last, Tf[:3, :3], atol=1e-9)
    # joint_states cover desired_pose from before its start to its end; in lockstep the
    # settle time is simulated time: the planner holds the goal through it.
    assert bag.js_t[0] <= bag.des_t[0] and bag.js_t[-1] >= bag.des_t[-1] - 0.05
    span = bag.des_t[-1] - bag.des_t[0]
    print(f'\n[e2e] desired_pose spans {span:.3f} s, {len(bag.des_t)} poses; joint_states '
          f'{bag.js_t[-1] - bag.js_t[0]:.3f} s, {len(bag.js_t)} states')
    # motion 10 s + hold 1 s + settle, in sim time (the start delay may be cut by the
    # recorder's first sample)
    assert span >= 10.0 + 1.0 + SETTLE - 0.05, span


# ---------------------------------------------------------------------------------------------
# Cleanup: every process the script started is stopped


@dataclass
class Script:
    """run_graph.sh without recording, started by the harness (its log: stdout + stderr)."""

    proc: Proc
    out: Path  # its --output-dir
    separate: bool

    @property
    def loop_nodes(self) -> tuple[str, ...]:
        return LOOP if self.separate else ('loop_container',)

    @property
    def pids(self) -> dict[str, int]:
        """The processes it reported starting: exe -> pid (= its process group)."""
        return self.proc.started_nodes()

    @property
    def stderr(self) -> str:
        return self.proc.text()

    def wait_until_moving(self, timeout: float = 60.0) -> None:
        """Until the nodes run and the planner has its start pose (the graph is up)."""
        log = self.out / 'logs' / ('planner_node.log' if self.separate else 'loop_container.log')
        wait_until(lambda: set(self.loop_nodes) <= set(self.pids) and log.exists()
                   and 'start pose' in log.read_text(), timeout, 'the graph up (start pose)',
                   alive=[self.proc])
        for exe, pid in self.pids.items():
            assert pid_alive(pid), f'{exe} (pid {pid}) is not running'
            cmdline = Path(f'/proc/{pid}/cmdline').read_text().split('\0')
            assert any(part == str(EXES[exe]) for part in cmdline), cmdline


LOOP = ('sim_node', 'controller_node', 'planner_node')


@pytest.fixture
def script_factory(tmp_path: Path) -> Iterator[Callable[..., Script]]:
    """Starts run_graph.sh scripts; whatever is left of them is stopped at the end (their
    own process groups and those of the nodes they reported, by id)."""
    with Processes(tmp_path / 'harness') as procs:
        def start(domain: int, separate: bool = False) -> Script:
            out = tmp_path / f'out{len(procs.procs)}'
            proc = procs.run_graph('--scenario', 'report_4_3', '--output-dir', str(out),
                                   '--no-record', '--settle-time', '30',
                                   *(['--separate'] if separate else []),
                                   env=ros_env(domain))
            return Script(proc, out, separate)

        yield start


def assert_all_gone(script: Script) -> None:
    left = processes_in_groups(script.pids.values())
    assert not left, f'processes left behind: {left}'
    for exe, pid in script.pids.items():
        assert not pid_alive(pid), f'{exe} (pid {pid}) still alive'


@pytest.mark.parametrize('separate', [False, True], ids=['composed', 'separate'])
def test_a_dying_node_stops_the_graph(script_factory: Callable[..., Script],
                                      separate: bool) -> None:
    script = script_factory(DOMAIN_BASE + 1, separate)
    script.wait_until_moving()
    victim = 'controller_node' if separate else 'loop_container'
    os.kill(script.pids[victim], signal.SIGKILL)  # (a process of the script's, by its pid)
    t_kill = time.monotonic()
    code = script.proc.wait_exit(timeout=30)
    elapsed = time.monotonic() - t_kill
    print(f'\n[e2e] {victim} SIGKILLed: run_graph.sh exited {code} after '
          f'{elapsed:.1f} s; pids {script.pids}')
    assert code != 0, script.stderr
    assert f'{victim} exited early' in script.stderr
    assert_all_gone(script)


@pytest.mark.parametrize('separate', [False, True], ids=['composed', 'separate'])
def test_sigint_to_the_script_stops_every_node(script_factory: Callable[..., Script],
                                               separate: bool) -> None:
    script = script_factory(DOMAIN_BASE + 2, separate)
    script.wait_until_moving()
    script.proc.send(signal.SIGINT, group=False)  # the script only: its trap does the rest
    t_int = time.monotonic()
    code = script.proc.wait_exit(timeout=30)
    elapsed = time.monotonic() - t_int
    print(f'\n[e2e] SIGINT to run_graph.sh: exit code {code} after {elapsed:.1f} s')
    assert code == 130, script.stderr
    assert 'interrupted: stopping every node' in script.stderr
    assert_all_gone(script)
    for exe in script.pids:  # each node got SIGINT and shut down by itself, no traceback
        log = (script.out / 'logs' / f'{exe}.log').read_text()
        assert 'Traceback' not in log, f'{exe}:\n{log}'


def test_graph_equals_offline_simulation(run: Run, bag: Bag) -> None:
    """Lockstep (issue: deterministic mode): the recorded joint trajectory equals the offline
    closed-loop simulation of the same scenario (ur10_bringup.offline) to 1e-9 rad."""
    from ur10_bringup.offline import motion_start, simulate
    from ur10_bringup.scenario import load_scenario
    assert bag.path_starts_ns and len(bag.err_ns), 'no planned_path or controller_state'
    path_start = bag.path_starts_ns[-1]  # = the plan's start time
    last_answer = int(bag.err_ns.max())
    scenario = load_scenario(run.out / 'scenario.yaml')
    # Offline step k is at t = k dt with the motion from start_delay on; the graph's motion
    # starts at the planned path's first stamp (stamps on the step grid, exactly). Compare
    # while the controller was answering.
    stamps = bag.js_ns
    k = offline_steps(stamps, path_start, scenario.sim.rate_hz,
                      int(round(motion_start(scenario) * scenario.sim.rate_hz)))
    use = (k >= 0) & (stamps <= last_answer)
    res = simulate(scenario, total_time=(int(k[use].max()) + 1) / scenario.sim.rate_hz)
    diff = float(np.abs(bag.js_q[use] - res.q[k[use]]).max())
    steps = int(use.sum())
    log = (run.out / 'logs/loop_container.log').read_text().splitlines()

    def wall(line: str) -> float:  # '[INFO] [1797215767.840232207] [planner_node]: ...'
        return float(line.split('] [', 1)[1].split(']', 1)[0])

    moving = next(wall(x) for x in log if 'moving to' in x)
    done = next(wall(x) for x in log if 'motion done' in x)
    print(f'\n[e2e] lockstep vs offline: {steps} steps, max |q_graph - q_offline| = '
          f'{diff:.3e} rad; the {scenario.planner.duration:g} s motion took '
          f'{done - moving:.2f} s of wall time '
          f'({scenario.planner.duration / (done - moving):.2f}x real time)')
    assert steps > (scenario.planner.duration + scenario.planner.hold_time) * scenario.sim.rate_hz
    assert diff <= 1e-9

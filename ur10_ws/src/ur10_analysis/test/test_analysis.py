"""Replay analysis on synthetic bags with known errors, timing and singularities."""

from __future__ import annotations

import json
from pathlib import Path
import re
import subprocess
import sys

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores

from ur10_analysis.analyze import analyze
from ur10_analysis.bag_reader import _bag_tf_prefix, read_bag
from ur10_analysis.bag_writer import BagRecorder
from ur10_analysis.compare import compare_series, motion_start, read_csv, TimeSeries, write_csv
from ur10_analysis.errors import BagReadError
from ur10_analysis.metrics import compute_metrics
from ur10_analysis.recorder_params import TF_PREFIX_KEY
from ur10_analysis.run_metrics import RunMetrics
from ur10_analysis.so3 import interpolate_poses, log_so3
from ur10_analysis.verdict import verdicts
from ur10_kinematics import (
    forward_kinematics,
    rotation_from_axis_angle,
    rotation_from_rotation_vector,
)

sys.path.insert(0, str(Path(__file__).parent))
from synthetic import make_scenario, T0_NS, write_bag  # noqa: E402

REPO = Path(__file__).resolve().parents[4]
BIN = REPO / 'ur10_ws/install/ur10_analysis/lib/ur10_analysis'


@pytest.fixture(scope='module')
def scenario_bag(tmp_path_factory):
    sc = make_scenario()
    bag = write_bag(tmp_path_factory.mktemp('bags') / 'run', sc)
    return sc, bag


def _stats(x):
    return x[-1], np.max(x), np.sqrt(np.mean(x**2))


def test_read_bag_maps_joints_by_name(scenario_bag):
    sc, bag = scenario_bag
    data = read_bag(bag)
    assert data.joint_states.q == pytest.approx(sc.q, abs=1e-12)
    assert data.joint_states.t_stamp == pytest.approx(sc.t, abs=1e-9)
    assert data.joint_states.t_log - data.joint_states.t_stamp == pytest.approx(
        np.full(len(sc.t), 0.001), abs=1e-9)
    assert data.topics['joint_states'].count == len(sc.t)
    assert data.planned_path is not None and len(data.planned_path.p) == len(sc.t[::50])
    assert data.diagnostics[0].name == '/sim_node: simulator'


def test_read_bag_gives_every_time_as_the_integer_ns_stored(tmp_path):
    # The ns arrays are what the bag holds, checked against rosbags' own reader: the log time
    # of every message and the header stamp of every stamped one, in log order; the float
    # seconds are the same times relative to t0.
    sc = make_scenario(duration=1.0)
    bag = write_bag(tmp_path / 'ns', sc, with_controller_state=True)
    data = read_bag(bag)
    stored: dict[str, list[tuple[int, int | None]]] = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, t_log, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            header = getattr(msg, 'header', None)
            stamp = (None if header is None
                     else header.stamp.sec * 1_000_000_000 + header.stamp.nanosec)
            stored.setdefault(conn.topic.lstrip('/') if conn.topic != '/diagnostics'
                              else conn.topic, []).append((t_log, stamp))
    assert set(stored) == set(data.topics)
    for topic, rows in stored.items():
        log_ns = np.array([t for t, _ in rows], dtype=np.int64)
        np.testing.assert_array_equal(data.topics[topic].t_log_ns, log_ns)
        assert data.topics[topic].t_log_ns.dtype == np.int64
    series = {'joint_states': data.joint_states, 'desired_pose': data.desired_pose,
              'tcp_pose': data.tcp_pose, 'controller_node/controller_state': data.controller_state}
    for topic, s in series.items():
        log_ns = np.array([t for t, _ in stored[topic]], dtype=np.int64)
        stamp_ns = np.array([st for _, st in stored[topic]], dtype=np.int64)
        np.testing.assert_array_equal(s.t_log_ns, log_ns)
        np.testing.assert_array_equal(s.t_stamp_ns, stamp_ns)
        np.testing.assert_array_equal(s.t_log, (log_ns - data.t0_ns) * 1e-9)
        np.testing.assert_array_equal(s.t_stamp, (stamp_ns - data.t0_ns) * 1e-9)
    # The stamps are the ones written (T0 + t, exactly), not a float's rounding of them.
    np.testing.assert_array_equal(data.joint_states.t_stamp_ns,
                                  T0_NS + np.round(sc.t * 1e9).astype(np.int64))
    np.testing.assert_array_equal(data.commands.t_log_ns,
                                  [t for t, _ in stored['forward_velocity_controller/commands']])
    assert [(d.t_log_ns, d.t_stamp_ns) for d in data.diagnostics] == stored['/diagnostics']
    assert {d.hardware_id for d in data.diagnostics} == {'ur10'}
    assert [p.t_log_ns for p in data.planned_paths] == [t for t, _ in stored['planned_path']]
    assert data.planned_path is data.planned_paths[-1]
    np.testing.assert_array_equal(data.planned_path.t_stamp_ns,
                                  T0_NS + np.round(sc.t[::50] * 1e9).astype(np.int64))


def test_errors_equal_injected(scenario_bag):
    sc, bag = scenario_bag
    m = compute_metrics(read_bag(bag), 'report')
    v = m.values
    err = v['tracking_error']
    assert err['source'] == 'desired_pose vs tcp_pose'
    pos = np.linalg.norm(sc.pos_offset, axis=1)
    # the tcp_pose gap (60 samples) leaves those stamps out of the error series
    keep = np.array([not (400 <= i < 460) for i in range(len(sc.t))])
    for got, want in zip(err['position_m'].values(), _stats(pos[keep])):
        assert got == pytest.approx(want, abs=1e-9)
    for got, want in zip(err['orientation_angle_rad'].values(), _stats(sc.angle[keep])):
        assert got == pytest.approx(want, abs=1e-7)
    for got, want in zip(err['orientation_eo_rad'].values(), _stats(np.sin(sc.angle[keep]))):
        assert got == pytest.approx(want, abs=1e-7)
    fk = v['tracking_error_fk']
    assert fk['source'] == 'desired_pose vs FK(joint_states, report)'
    assert fk['samples'] == len(sc.t)
    for got, want in zip(fk['position_m'].values(), _stats(pos)):
        assert got == pytest.approx(want, abs=1e-9)
    assert v['tcp_pose_vs_fk']['position_max_m'] < 1e-9


def test_wrong_model_shows_in_tcp_vs_fk(scenario_bag):
    _sc, bag = scenario_bag
    v = compute_metrics(read_bag(bag), 'ur').values
    assert v['tcp_pose_vs_fk']['position_max_m'] > 0.1


def test_timing_saturation_singularity(scenario_bag):
    sc, bag = scenario_bag
    v = compute_metrics(read_bag(bag), 'report').values
    st = v['joint_states_timing']['stamp']
    assert st['rate_hz'] == pytest.approx(200.0, rel=1e-9)
    assert st['jitter_std_ms'] == pytest.approx(0.0, abs=1e-6)
    lat = np.array(sc.cmd_latency)
    cl = v['command_latency_ms']
    assert cl['count'] == len(lat)
    assert cl['p50'] == pytest.approx(np.percentile(lat, 50) * 1e3, abs=1e-6)
    assert cl['p99'] == pytest.approx(np.percentile(lat, 99) * 1e3, abs=1e-6)
    assert cl['max'] == pytest.approx(5.5, abs=1e-6)
    cpj = v['command_per_joint_state']
    assert cpj['intervals'] == sc.n_intervals
    assert cpj['exactly_one'] == pytest.approx(sc.n_exactly_one / sc.n_intervals)
    assert cpj['none'] == pytest.approx(1 / sc.n_intervals)
    assert v['saturation']['commands_saturated'] == sc.n_saturated == 49
    assert v['saturation']['time_saturated_s'] == pytest.approx(sc.saturated_time, abs=1e-9)
    assert v['joint_velocity']['max_abs_command_rad_s'][2] == pytest.approx(np.pi)
    # q5 crosses 0 (wrist singularity) at the middle sample
    mid = len(sc.t) // 2
    assert v['sigma_min']['min'] < 1e-9
    assert v['sigma_min']['t_s'] == pytest.approx(sc.t[mid])
    gap = v['topics']['tcp_pose']
    assert gap['largest_gap_ms'] == pytest.approx(61 * 5.0, abs=1e-3)
    assert gap['median_interval_ms'] == pytest.approx(5.0, abs=1e-3)
    assert v['topics']['joint_states']['count'] == len(sc.t)


def test_controller_state_errors_are_preferred_and_fk_fallback(tmp_path):
    sc = make_scenario(duration=1.0)
    bag = write_bag(tmp_path / 'te', sc, with_controller_state=True, with_tcp_pose=False,
                    namespace='/robot1')
    data = read_bag(bag, namespace='/robot1')
    assert data.topics['joint_states'].name == '/robot1/joint_states'
    v = compute_metrics(data).values
    assert v['tracking_error']['source'] == 'controller_state topic'
    # The watchdog's stop (no law run: NaN errors) is left out of the errors, and it answers
    # no joint state.
    assert len(data.controller_state.t_stamp) == len(sc.t) + 1
    assert len(data.tracking_error.t_stamp) == len(sc.t)
    assert v['joint_states_answered']['exactly_one'] == 1.0
    pos = np.linalg.norm(sc.pos_offset, axis=1)
    assert v['tracking_error']['position_m']['max'] == pytest.approx(pos.max())
    assert v['tracking_error']['orientation_eo_rad']['max'] == pytest.approx(sc.angle.max())
    # without tcp_pose the computed error is against FK(joint_states)
    comp = v['tracking_error_computed']
    assert comp['source'] == 'desired_pose vs FK(joint_states, report)'
    assert comp['orientation_angle_rad']['max'] == pytest.approx(sc.angle.max(), abs=1e-7)


def test_so3_helpers_match_kinematics():
    rng = np.random.default_rng(1)
    w = rng.normal(size=(50, 3))
    w[0] = 0
    w[1] = [np.pi - 1e-6, 0, 0]
    w[2] = [0, 1e-9, 0]
    R = rotation_from_rotation_vector(w)
    w2 = log_so3(R)
    assert rotation_from_rotation_vector(w2) == pytest.approx(R, abs=1e-7)
    inside = np.linalg.norm(w, axis=1) < np.pi
    assert w2[inside] == pytest.approx(w[inside], abs=1e-9)
    # geodesic interpolation half-way between I and Rx(1) is Rx(0.5)
    t = np.array([0.0, 1.0])
    Rs = np.stack([np.eye(3), rotation_from_axis_angle(np.array([1.0, 0, 0]), 1.0)])
    p, Ri, ok = interpolate_poses(t, np.zeros((2, 3)), Rs, np.array([-1.0, 0.5, 3.0]))
    assert list(ok) == [False, True, True]
    assert Ri[1] == pytest.approx(rotation_from_axis_angle(np.array([1.0, 0, 0]), 0.5))
    assert Ri[2] == pytest.approx(Rs[1])


def test_compare_series_aligns_motion_start():
    sc = make_scenario(duration=2.0)
    q = np.vstack([np.repeat(sc.q[:1], 40, axis=0), sc.q])  # 0.2 s still, then moves
    t = np.arange(len(q)) / 200.0
    T = forward_kinematics(q)
    run = TimeSeries(t, T[:, :3, 3], T[:, :3, :3], q)
    ref_q = sc.q.copy()
    ref_T = forward_kinematics(ref_q)
    ref = TimeSeries(sc.t + 5.0, ref_T[:, :3, 3] + [0.0, 0.0, 0.003], ref_T[:, :3, :3], ref_q)
    res = compare_series(run, ref)
    assert res['time_shift_s'] == pytest.approx(0.2 - 5.0 + 0.005 * 0, abs=0.006)
    assert res['position_m']['max'] == pytest.approx(0.003, abs=2e-4)
    assert res['orientation_rad']['max'] < 5e-3
    assert res['joints_rad']['max'] < 5e-3


def test_motion_start_is_interpolated_between_samples():
    # The same smooth motion sampled at 500 Hz with two phases: the aligned difference is a
    # small fraction of what one sample period of misalignment gives.
    q0 = np.array([0.3, -0.8, 1.2, -0.5, 1.0, 0.2])
    dq = np.array([0.4, 0.3, -0.2, 0.2, 0.1, 0.3])

    def series(t_start: float, phase: float) -> TimeSeries:
        t = np.arange(0.0, 3.0, 0.002) + phase
        tau = np.clip((t - t_start) / 2.0, 0.0, 1.0)
        q = q0 + np.outer(10 * tau**3 - 15 * tau**4 + 6 * tau**5, dq)
        T = forward_kinematics(q)
        return TimeSeries(t, T[:, :3, 3], T[:, :3, :3], q)

    run, ref = series(1.0, 0.0013), series(0.5, 0.0)
    res = compare_series(run, ref)
    assert res['time_shift_s'] == pytest.approx(0.5, abs=2e-5)
    # One period (2 ms) off at the peak tool speed would be about 1 mm here.
    assert res['position_m']['max'] < 5e-6
    assert motion_start(series(1.0, 0.0)) == pytest.approx(motion_start(series(1.0, 0.0013)),
                                                           abs=2e-5)


def test_csv_round_trip(tmp_path):
    sc = make_scenario(duration=0.5)
    T = forward_kinematics(sc.q)
    ts = TimeSeries(sc.t, T[:, :3, 3], T[:, :3, :3], sc.q)
    write_csv(ts, tmp_path / 's.csv')
    back = read_csv(tmp_path / 's.csv')
    assert back.t == pytest.approx(ts.t)
    assert back.R == pytest.approx(ts.R, abs=1e-7)
    assert back.q == pytest.approx(ts.q, abs=1e-8)
    assert compare_series(ts, back)['position_m']['max'] < 1e-7


def test_analyze_pipeline_writes_everything(scenario_bag, tmp_path):
    sc, bag = scenario_bag
    out = tmp_path / 'out'
    res = analyze(bag, out, max_frames=20)
    metrics = json.loads((out / 'metrics.json').read_text())
    assert metrics['tracking_error']['position_m']['final'] == pytest.approx(
        np.linalg.norm(sc.pos_offset[-1]))
    for name in ('position', 'orientation_rpy', 'position_error', 'orientation_error',
                 'joint_positions', 'joint_velocities', 'path_3d', 'latency_histogram',
                 'sigma_min'):
        png = out / f'{name}.png'
        assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n', name
    assert res.animation is not None and res.animation.read_bytes()[:6] == b'GIF89a'
    report = (out / 'report.md').read_text()
    assert 'position.png' in report and 'animation.gif' in report
    assert 'Rz(yaw) Ry(pitch) Rx(roll)' in report
    page = (out / 'report.html').read_text()
    assert '<img src="path_3d.png">' in page
    # The verdict table first, then the headline figures, then the numbers and the rest.
    order = [report.index(h) for h in ('## Verdict', '## Headline figures', '## Summary',
                                       '## Topics', '## More figures')]
    assert order == sorted(order)
    headline = report[order[1]:order[2]]
    assert 'position_error.png' in headline and 'path_3d.png' in headline
    assert headline.count('![') == 5 and 'sigma_min.png' in report[order[4]:]
    assert page.index('<h2>Verdict</h2>') < page.index('<h2>Summary</h2>')
    assert re.search(r'<td style="background:#(c6efce|ffc7ce);font-weight:bold">(PASS|FAIL)',
                     page)
    assert read_csv(out / 'series.csv').q == pytest.approx(sc.q, abs=1e-8)
    # metrics.json is the typed metrics written out: read back, they are the same run (NaN
    # is written as null, and the verdict is added at the edge).
    assert [v['criterion'] for v in metrics.pop('verdict')] == [
        v.criterion for v in verdicts(res.run)]
    again = RunMetrics.from_json(metrics)
    assert again.joint_states_answered == res.run.joint_states_answered
    assert again.topics == res.run.topics and again.program == res.run.program
    assert again.to_json() == metrics
    with pytest.raises(ValueError, match=r'metrics\.joint_velocity: expected a table'):
        RunMetrics.from_json({**metrics, 'joint_velocity': 3.0})


def test_joint_convention_from_the_bag_and_a_disagreement_is_reported(scenario_bag, tmp_path):
    _, bag = scenario_bag
    # The synthetic sim reported model 'report': without a model the analysis reads the joint
    # angles in that convention and has nothing to warn about.
    auto = analyze(bag, tmp_path / 'auto', animation=False)
    assert auto.run.model == 'report'
    assert auto.run.reported_models == {'sim_node': 'report'}
    assert not [w for w in auto.run.warnings if 'convention' in w]
    # Told another convention, it says that the sim disagrees (and the poses are then wrong).
    forced = analyze(bag, tmp_path / 'forced', model='ur', animation=False)
    warnings = [w for w in forced.run.warnings if 'convention' in w]
    assert len(warnings) == 1 and "sim_node reported 'report'" in warnings[0], warnings
    assert warnings[0] in (tmp_path / 'forced' / 'report.md').read_text()


def test_a_namespaced_bag_reads_its_own_graph_and_its_own_statuses(tmp_path):
    # Two arms in one domain: the recorder of /arm1 also keeps the ROS-wide /diagnostics,
    # which holds the statuses of /arm2's nodes (another joint convention). Without
    # --namespace the bag of one namespaced graph is read as that namespace, and only its
    # nodes' statuses decide the convention.
    sc = make_scenario(duration=3.0)
    bag = write_bag(tmp_path / 'arm1', sc, model='report', namespace='/arm1',
                    other_statuses=(('/arm2', 'ur'),))
    data = read_bag(bag)
    assert data.namespace == '/arm1'
    assert data.joint_states is not None and len(data.joint_states.t_stamp) == len(sc.t)
    assert {d.name for d in data.diagnostics} == {'/arm1/sim_node: simulator'}
    assert any('other namespaces too (/arm2)' in w for w in data.warnings), data.warnings
    v = compute_metrics(data).values
    assert v['model'] == 'report' and v['reported_models'] == {'sim_node': 'report'}
    assert v['tracking_error_fk']['position_m']['max'] == pytest.approx(
        np.linalg.norm(sc.pos_offset, axis=1).max(), rel=1e-6)
    # --namespace chooses, with or without its slash.
    assert read_bag(bag, namespace='arm1').namespace == '/arm1'
    # A root graph's bag keeps the root's statuses only.
    root = write_bag(tmp_path / 'root', sc, model='report', other_statuses=(('/arm2', 'ur'),))
    data = read_bag(root)
    assert data.namespace == '' and {d.name for d in data.diagnostics} == {
        '/sim_node: simulator'}


def test_the_tf_prefix_is_found_from_the_joint_names_or_given(tmp_path):
    # ur_robot_driver with tf_prefix arm1_ names its joints arm1_shoulder_pan_joint ...
    sc = make_scenario(duration=2.0)
    bag = write_bag(tmp_path / 'arm1', sc, model='report', tf_prefix='arm1_')
    data = read_bag(bag)
    assert data.tf_prefix == 'arm1_'
    assert data.joint_states is not None and len(data.joint_states.t_stamp) == len(sc.t)
    np.testing.assert_array_equal(data.joint_states.q, sc.q)
    assert compute_metrics(data).values['tf_prefix'] == 'arm1_'
    # A wrong --tf-prefix finds no joint of its arm: the joint states are skipped, and said so.
    wrong = read_bag(bag, tf_prefix='arm2_')
    assert wrong.joint_states is not None and len(wrong.joint_states.t_stamp) == 0
    assert any("lack a joint of ['arm2_shoulder_pan_joint'" in w for w in wrong.warnings)
    with pytest.raises(BagReadError, match="tf_prefix 'arm 2' may hold only"):
        read_bag(bag, tf_prefix='arm 2')
    # The joint names come first; without joint states the nodes' /diagnostics tell it.
    plain = write_bag(tmp_path / 'plain', sc, model='report', diag_tf_prefix='arm3_')
    data = read_bag(plain)
    assert data.tf_prefix == ''
    assert _bag_tf_prefix([], data.diagnostics, plain) == 'arm3_'
    assert _bag_tf_prefix([], [], plain) == ''  # a bag without metadata.yaml custom_data
    # Neither: the recorder's tf_prefix in metadata.yaml.
    rec = BagRecorder(tmp_path / 'recorded')
    rec.open({TF_PREFIX_KEY: 'arm4_'})
    rec.close()
    assert _bag_tf_prefix([], [], tmp_path / 'recorded') == 'arm4_'


def test_analyze_bag_cli_with_reference(scenario_bag, tmp_path):
    sc, bag = scenario_bag
    T = forward_kinematics(sc.q)
    ref = TimeSeries(sc.t, T[:, :3, 3] + [0.002, 0, 0], T[:, :3, :3], sc.q)
    write_csv(ref, tmp_path / 'ref.csv')
    out = tmp_path / 'cli'
    res = subprocess.run([str(BIN / 'analyze_bag'), str(bag), '--output-dir', str(out),
                          '--no-animation', '--reference-csv', str(tmp_path / 'ref.csv')],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert 'tracking error' in res.stdout and 'vs reference' in res.stdout
    metrics = json.loads((out / 'metrics.json').read_text())
    assert metrics['comparison']['position_m']['max'] == pytest.approx(0.002, abs=1e-6)
    assert not (out / 'animation.gif').exists()
    bad = subprocess.run([str(BIN / 'analyze_bag'), str(tmp_path / 'nope'), '-o',
                          str(tmp_path / 'x')], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 1 and 'cannot open bag' in bad.stderr


def test_core_does_not_import_rclpy():
    code = ('import sys\n'
            'import ur10_analysis, ur10_analysis.bag_reader, ur10_analysis.metrics, '
            'ur10_analysis.compare, ur10_analysis.plots, ur10_analysis.animation, '
            'ur10_analysis.report, ur10_analysis.analyze, ur10_analysis.salvage, '
            'ur10_analysis.bag_writer, ur10_ros.topics, ur10_analysis.cli, '
            'ur10_analysis.verdict\n'
            "assert 'rclpy' not in sys.modules, 'rclpy imported'\n")
    res = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr

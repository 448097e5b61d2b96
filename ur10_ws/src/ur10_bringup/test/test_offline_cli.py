"""The installed ``offline_experiment`` executable, run as a real process."""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path
import subprocess
import sys

import pytest
import yaml

PKG = Path(__file__).resolve().parent.parent
WS = PKG.parent.parent
EXE = WS / 'install' / 'ur10_bringup' / 'lib' / 'ur10_bringup' / 'offline_experiment'
SCENARIO = (PKG.parent / 'ur10_bringup/config/scenarios/report_4_3.yaml').resolve()
PNGS = ['position_error.png', 'orientation_error.png', 'joints.png', 'path_3d.png',
        'euler_vs_siciliano.png']


def run(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    assert EXE.is_file(), f'{EXE} missing: build the workspace (ur10_env)'
    env = dict(os.environ, MPLBACKEND='Agg')
    return subprocess.run([str(EXE), *args], capture_output=True, text=True, timeout=timeout,
                          env=env)


@pytest.fixture(scope='module')
def experiment(tmp_path_factory: pytest.TempPathFactory):
    out = tmp_path_factory.mktemp('offline')
    proc = run('--scenario', str(SCENARIO), '--output-dir', str(out), '--settle-time', '5')
    return proc, out


def test_exit_code_and_report(experiment) -> None:
    proc, out = experiment
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert 'simulated 17.0 s' in proc.stdout, proc.stdout
    for name in ['summary.json', 'timeseries.csv', *PNGS]:
        assert f'wrote {out / name}' in proc.stdout


def test_summary_numbers_are_sane(experiment) -> None:
    proc, out = experiment
    assert proc.returncode == 0, proc.stderr[-3000:]
    s = json.loads((out / 'summary.json').read_text())
    assert s['samples'] == 17 * 500 + 1
    assert s['duration_s'] == pytest.approx(17.0) and s['simulated_s'] == pytest.approx(17.0)
    assert 1e-6 < s['max_position_error_during_motion_m'] < 1e-3
    assert 1e-7 < s['max_orientation_error_during_motion_rad'] < 1e-3
    assert s['final_position_error_m'] < 1e-4  # only 5 s of settling (Kp = 0.5)
    assert s['final_orientation_error_rad'] < 1e-4
    assert 0.0 < s['rms_position_error_during_motion_m'] <= s['max_position_error_m']
    assert len(s['max_joint_speed_rad_s']) == 6
    assert 0.0 < s['max_speed_over_limit'] <= 1.0
    assert 0.0 < s['min_sigma'] < 1.0
    assert s['status_counts'] == {'ok': s['samples']}
    assert Path(s['scenario']).resolve() == SCENARIO
    assert s['wall_time_s'] > 0.0
    naive = s['euler_naive']
    assert naive['max_orientation_error_during_motion_rad'] > \
        100.0 * s['max_orientation_error_during_motion_rad']


def test_timeseries_csv(experiment) -> None:
    proc, out = experiment
    assert proc.returncode == 0, proc.stderr[-3000:]
    with (out / 'timeseries.csv').open() as f:
        rows = list(csv.reader(f))
    assert rows[0] == ['t', 'x', 'y', 'z', 'qx', 'qy', 'qz', 'qw',
                       'q1', 'q2', 'q3', 'q4', 'q5', 'q6']
    data = [[float(v) for v in r] for r in rows[1:]]
    assert len(data) == 17 * 500 + 1
    assert data[0][0] == 0.0 and data[-1][0] == pytest.approx(17.0)
    assert data[0][1:4] == pytest.approx([1.06034935, 0.53317201, 0.56651503], abs=1e-8)
    assert data[-1][1:4] == pytest.approx([-0.22134912, 0.14831257, 1.37516093], abs=1e-4)
    for r in data[:: 500]:
        assert sum(v * v for v in r[4:8]) == pytest.approx(1.0, abs=1e-9)


def test_plots_are_pngs(experiment) -> None:
    proc, out = experiment
    assert proc.returncode == 0, proc.stderr[-3000:]
    for name in PNGS:
        data = (out / name).read_bytes()
        assert data[:8] == b'\x89PNG\r\n\x1a\n', name
        assert len(data) > 10_000, name


@pytest.mark.parametrize('scenario', ['missing.yaml', 'not_a_mapping.yaml'])
def test_bad_scenario_exits_2_with_an_error_line(tmp_path: Path, scenario: str) -> None:
    (tmp_path / 'not_a_mapping.yaml').write_text('- 1\n')
    proc = run('--scenario', str(tmp_path / scenario), '--output-dir', str(tmp_path / 'out'),
               '--no-plots', timeout=60)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert lines and lines[-1].startswith('offline_experiment: error:'), proc.stderr
    assert scenario in lines[-1]
    assert 'Traceback' not in proc.stderr
    assert not (tmp_path / 'out' / 'summary.json').exists()


def test_a_goal_the_planner_rejects_exits_2_with_its_message(tmp_path: Path) -> None:
    # Xf replaced by X0 mirrored through the base axis: planner_node rejects this parameter
    # goal (the straight path passes the base axis closer than d4), so the offline run must
    # not simulate a motion the graph never makes.
    doc = yaml.safe_load(SCENARIO.read_text())
    start = doc['sim_node']['ros__parameters']
    x, y, z = start['initial_tool_position']
    doc['planner_node']['ros__parameters'].update(goal_position=[-x, -y, z],
                                                   goal_euler=start['initial_tool_euler'])
    scenario = tmp_path / 'mirrored.yaml'
    scenario.write_text(yaml.safe_dump(doc))
    proc = run('--scenario', str(scenario), '--output-dir', str(tmp_path / 'out'),
               '--no-plots', timeout=60)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert lines and lines[-1].startswith(
        f'offline_experiment: error: {scenario}: planner_node: parameter goal '
        '[-1.0603, -0.5332, 0.5665] m rejected: the path is unreachable at t = '), proc.stderr
    assert 'Traceback' not in proc.stderr
    assert not (tmp_path / 'out' / 'summary.json').exists()


def test_no_plots_no_comparison(tmp_path: Path) -> None:
    proc = run('--scenario', str(SCENARIO), '--output-dir', str(tmp_path), '--settle-time',
               '0', '--no-plots', '--no-comparison')
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert sorted(p.name for p in tmp_path.iterdir()) == ['summary.json', 'timeseries.csv']
    assert 'euler_naive' not in json.loads((tmp_path / 'summary.json').read_text())


def test_help() -> None:
    proc = subprocess.run([sys.executable, str(EXE), '--help'], capture_output=True, text=True,
                          timeout=60, env=dict(os.environ))
    assert proc.returncode == 0 and '--settle-time' in proc.stdout


def test_a_goal_winding_the_shoulder_past_its_limit_exits_2_naming_the_joint(
        tmp_path: Path) -> None:
    # Every pose of this straight line has an IK solution within the limits, but following
    # the line from the start takes the shoulder pan joint past +2 pi: refused before any
    # motion, with the joint, its limit and where on the path.
    import numpy as np

    from ur10_kinematics import forward_kinematics, quaternion_from_rotation
    q0 = [2 * np.pi - 0.05, -1.3, 1.4, -1.6, -1.5, 0.3]
    T0 = forward_kinematics(np.array(q0), 'ur')
    c, s = np.cos(0.2), np.sin(0.2)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    doc = yaml.safe_load(SCENARIO.read_text())
    sim = doc['sim_node']['ros__parameters']
    for key in ('initial_tool_position', 'initial_tool_euler', 'initial_tool_euler_convention',
                'initial_branch_reference'):
        sim.pop(key, None)
    sim['initial_positions'] = q0
    planner = doc['planner_node']['ros__parameters']
    planner.pop('goal_euler')
    planner.update(goal_position=(Rz @ T0[:3, 3]).tolist(), duration=3.0,
                   goal_orientation_xyzw=quaternion_from_rotation(Rz @ T0[:3, :3]).tolist())
    scenario = tmp_path / 'wind.yaml'
    scenario.write_text(yaml.safe_dump(doc))
    proc = run('--scenario', str(scenario), '--output-dir', str(tmp_path / 'out'),
               '--no-plots', timeout=60)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    last = proc.stderr.strip().splitlines()[-1]
    assert 'rejected: the path: shoulder_pan_joint would pass its limit +6.2832 rad' in last
    assert 'at t = ' in last and 'following the path continuously' in last
    assert not (tmp_path / 'out' / 'summary.json').exists()

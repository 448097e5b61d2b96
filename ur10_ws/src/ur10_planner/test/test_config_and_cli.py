"""The node's YAML builds a valid core config; bad settings are refused; the CLI writes files."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
import yaml

from ur10_planner.cli import CSV_COLUMNS, report_test_main
from ur10_planner.config import build_planner_settings, goal_pose_from_values, time_segment
from ur10_planner.errors import InvalidConfigError

YAML = Path(__file__).resolve().parent.parent / 'config' / 'planner_node.yaml'


def yaml_params() -> dict:
    data = yaml.safe_load(YAML.read_text())
    return dict(data['planner_node']['ros__parameters'])


def test_yaml_builds_config() -> None:
    cfg = build_planner_settings(yaml_params())
    assert cfg.rate_hz == 100.0 and cfg.frame_id == 'base' and cfg.model == 'ur'
    assert cfg.goal_T_base_tool is None and cfg.duration == 0.0
    T0 = np.eye(4)
    T0[:3, 3] = (0.5, 0.2, 0.6)
    T1 = T0.copy()
    T1[:3, 3] = (0.3, 0.2, 0.6)
    seg = time_segment(T0, T1, cfg)
    assert seg.peak_linear_speed <= cfg.max_linear_speed + 1e-12


def test_report_goal_euler_xyz_intrinsic() -> None:
    params = yaml_params()
    params.update(goal_position=[-0.22134912, 0.14831257, 1.37516093],
                  goal_euler=[1.218836784362793, -1.554880142211914, 1.5740549564361572])
    cfg = build_planner_settings(params)
    assert cfg.goal_T_base_tool is not None
    np.testing.assert_allclose(cfg.goal_T_base_tool[:3, 3], params['goal_position'])
    R_rpy = goal_pose_from_values([0, 0, 0], euler=[0.1, 0.2, 0.3], euler_convention='rpy')
    R_xyz = goal_pose_from_values([0, 0, 0], euler=[0.1, 0.2, 0.3])
    assert not np.allclose(R_rpy, R_xyz)


@pytest.mark.parametrize('change, match', [
    (dict(goal_position=[0.5, 0.2, 0.6], goal_orientation_xyzw=[0.0, 0.0, 0.0, 0.0]), 'zero'),
    (dict(goal_position=[0.5, float('nan'), 0.6], goal_orientation_xyzw=[1.0, 0, 0, 0]),
     'finite'),
    (dict(goal_position=[5.0, 0.2, 0.6], goal_orientation_xyzw=[1.0, 0, 0, 0]), 'unreachable'),
    (dict(goal_position=[0.5, 0.2, 0.6]), 'neither'),
    (dict(goal_position=[0.5, 0.2, 0.6], goal_orientation_xyzw=[1.0, 0, 0, 0],
          goal_euler=[0.0, 0.0, 0.0]), 'not both'),
    (dict(goal_euler_convention='zyx'), 'convention'),
    (dict(model='ur5'), 'model'),
    (dict(rate_hz=0.0), 'rate_hz'),
    (dict(duration=0.0, max_angular_speed=0.0, max_angular_acceleration=0.0), 'angular'),
    (dict(duration=0.0, max_linear_acceleration=0.0), 'but max_linear_acceleration is 0'),
    (dict(typo_param=1.0), 'unknown'),
])
def test_bad_settings_are_refused(change: dict, match: str) -> None:
    params = yaml_params()
    params.update(change)
    with pytest.raises(InvalidConfigError, match=match):
        build_planner_settings(params)


def test_cli_writes_csv_and_plots(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / 'out'
    assert report_test_main(['--output-dir', str(out)]) == 0
    printed = capsys.readouterr().out
    files = sorted(p.name for p in out.iterdir())
    assert files == ['report_test_orientation.png', 'report_test_path_3d.png',
                     'report_test_position.png', 'report_test_samples.csv']
    for name in files:
        assert str((out / name).resolve()) in printed
        assert (out / name).stat().st_size > 1000
    with (out / 'report_test_samples.csv').open() as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == CSV_COLUMNS and len(rows) == 101
    last = dict(zip(rows[0], map(float, rows[-1])))
    assert (last['t'], last['x'], last['y'], last['z']) == pytest.approx((20.0, 0.2, 0.1, 0.5))
    assert (last['vx'], last['wz']) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert (out / 'report_test_position.png').read_bytes()[:4] == b'\x89PNG'

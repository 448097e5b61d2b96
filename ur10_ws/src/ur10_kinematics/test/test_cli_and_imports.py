"""The installed ``fk`` and ``ik`` executables as real processes, and ROS-free core imports."""

from __future__ import annotations

import os
from pathlib import Path
import re
import subprocess
import sys

import numpy as np
import pytest

from ur10_kinematics import forward_kinematics, rotation_from_euler_xyz_intrinsic

# test/ -> ur10_kinematics (pkg) -> src -> ur10_ws
WS = Path(__file__).resolve().parents[3]
EXE_DIR = WS / 'install' / 'ur10_kinematics' / 'lib' / 'ur10_kinematics'
X0 = (1.06034935, 0.53317201, 0.56651503,
      0.30910149216651917, -0.4955812096595764, 0.5295810699462891)
# Every module of the package: ur10_kinematics depends on numpy only (package.xml).
CORE_MODULES = tuple(sorted(p.stem for p in (Path(__file__).resolve().parents[1]
                                             / 'ur10_kinematics').glob('[a-z]*.py')))


def run(exe: str, *args: str) -> subprocess.CompletedProcess[str]:
    path = EXE_DIR / exe
    if not path.exists():
        pytest.fail(f'{path} is missing: run `colcon build` in {WS} (scripts/env.sh ur10_env)')
    return subprocess.run([str(path), *args], capture_output=True, text=True, timeout=60,
                          env=dict(os.environ))


def parse_matrices(text: str) -> dict[str, np.ndarray]:
    """Every 'NAME =\\n[[...]]' block of the fk output as an array."""
    out = {}
    for name, body in re.findall(r'(0T\d|0R6) =\n(\[\[.*?\]\])', text, flags=re.S):
        rows = re.findall(r'\[([^\[\]]+)\]', body)
        out[name] = np.array([[float(x) for x in row.split()] for row in rows])
    return out


def test_fk_at_zero_prints_spec_section_1() -> None:
    proc = run('fk')
    assert proc.returncode == 0, proc.stderr
    mats = parse_matrices(proc.stdout)
    assert sorted(mats) == ['0R6', '0T1', '0T2', '0T3', '0T4', '0T5', '0T6']
    spec = {
        '0T1': [[0, 1, 0, 0], [-1, 0, 0, 0], [0, 0, 1, 0.1273], [0, 0, 0, 1]],
        '0T2': [[0, 0, -1, -0.1639], [0, -1, 0, 0], [-1, 0, 0, 0.1273], [0, 0, 0, 1]],
        '0T3': [[0, 0, -1, -0.1639], [0, -1, 0, 0], [-1, 0, 0, 0.7393], [0, 0, 0, 1]],
        '0T4': [[0, 0, -1, -0.1639], [1, 0, 0, 0], [0, -1, 0, 1.3116], [0, 0, 0, 1]],
        '0T5': [[0, -1, 0, -0.1639], [1, 0, 0, 0], [0, 0, 1, 1.4273], [0, 0, 0, 1]],
        '0T6': [[0, 0, -1, -0.1639], [1, 0, 0, 0], [0, -1, 0, 1.4273], [0, 0, 0, 1]],
        '0R6': [[0, 0, -1], [1, 0, 0], [0, -1, 0]],
    }
    for name, expected in spec.items():
        np.testing.assert_array_equal(mats[name], np.array(expected, dtype=float), err_msg=name)
    tool = re.search(r'tool point \(base frame, m\) = \[([^\]]+)\]', proc.stdout)
    assert tool is not None, proc.stdout
    np.testing.assert_array_equal([float(x) for x in tool.group(1).split()],
                                  [-0.2561, 0.0, 1.4273])
    assert '-0.0000' not in proc.stdout  # no negative zeros in the printed matrices


def test_fk_with_angles_matches_the_library() -> None:
    # '--' ends the options: '-pi/4' would otherwise be read as an option (argparse only
    # recognizes plain negative numbers such as '-0.2').
    proc = run('fk', '--decimals', '6', '--', '0.1', '-pi/4', '0.5', '0', 'pi/3', '-0.2')
    assert proc.returncode == 0, proc.stderr
    tool = re.search(r'tool point \(base frame, m\) = \[([^\]]+)\]', proc.stdout)
    assert tool is not None
    q = np.array([0.1, -np.pi / 4, 0.5, 0.0, np.pi / 3, -0.2])
    np.testing.assert_allclose([float(x) for x in tool.group(1).split()],
                               forward_kinematics(q)[:3, 3], atol=1e-6)


def test_ik_of_report_x0_prints_its_solutions() -> None:
    proc = run('ik', *map(repr, X0[:3]), '--euler-xyz-intrinsic', *map(repr, X0[3:]))
    assert proc.returncode == 0, proc.stderr
    assert '4 solution(s)' in proc.stdout
    rows = re.findall(r'^\s+\d+: \[([^\]]+)\]', proc.stdout, flags=re.M)
    assert len(rows) == 4
    T_expected = np.eye(4)
    T_expected[:3, :3] = rotation_from_euler_xyz_intrinsic(*X0[3:])
    T_expected[:3, 3] = X0[:3]
    for row in rows:
        q = np.array([float(x) for x in row.split()])
        np.testing.assert_allclose(forward_kinematics(q), T_expected, atol=1e-5)  # 6 decimals


@pytest.mark.parametrize('exe,args,message', [
    ('fk', ['0', '0', '0'], 'expected 6 joint angles'),
    ('fk', ['0', '0', '0', '0', '0', '1e400'], 'not a finite angle'),
    ('fk', ['0', '0', '0', '0', '0', 'nan'], 'not an angle'),
    ('fk', ['0', '0', '0', '0', '0', 'banana'], 'not an angle'),
    ('fk', ['--model', 'ur10e'], 'invalid choice'),
    ('ik', ['3', '0', '0', '--quaternion', '0', '0', '0', '1'], 'ik: error: no joint'),
    ('ik', ['0.5', '0.2', '0.3', '--quaternion', '0', '0', '0', '0'], 'ik: error: quaternion'),
    ('ik', ['0.5', '0.2', '0.3'], 'one of the arguments'),
])
def test_bad_input_exits_non_zero_with_an_error_line(exe: str, args: list[str],
                                                     message: str) -> None:
    proc = run(exe, *args)
    assert proc.returncode != 0
    assert message in proc.stderr
    assert 'Traceback' not in proc.stderr
    assert proc.stdout == ''


def test_cores_do_not_import_rclpy() -> None:
    code = '\n'.join([
        'import sys',
        'import ur10_kinematics',
        *[f'import ur10_kinematics.{name}' for name in CORE_MODULES],
        "ros = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rosidl_runtime_py')",
        "       or m.split('.')[0].endswith('_msgs')]",
        'assert not ros, ros',
        "print('ok', ur10_kinematics.__file__)",
    ])
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=60, env=dict(os.environ))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith('ok ')

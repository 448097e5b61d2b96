"""The installed ``plan_program`` executable, run as a real process."""

from __future__ import annotations

import math
from pathlib import Path
import subprocess

import numpy as np
import pytest

from ur10_kinematics import forward_kinematics, quaternion_from_rotation

WS = Path(__file__).resolve().parents[3]
EXE = WS / 'install' / 'ur10_planner' / 'lib' / 'ur10_planner' / 'plan_program'
BRINGUP = WS / 'src' / 'ur10_bringup' / 'config'
HOME = ['0', '-1.57', '1.57', '-1.57', '-1.57', '0']


def run(*args: str) -> subprocess.CompletedProcess[str]:
    assert EXE.is_file(), f'{EXE} missing: build the workspace (ur10_env)'
    return subprocess.run([str(EXE), *args], capture_output=True, text=True, timeout=120)


def test_prints_the_timing_table() -> None:
    proc = run(str(BRINGUP / 'programs' / 'pick_and_place.yaml'), '--joints', *HOME)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    head = next(i for i, line in enumerate(lines) if 'peak TCP m/s' in line)
    rows = lines[head + 1:head + 6]
    assert [r.split()[1] for r in rows] == ['ptp', 'lin', 'lin', 'circ', 'lin']
    assert 'stretched' in lines[head] and 'total' in lines[head + 6]
    assert '2 blend(s)' in lines[head + 6]


def test_takes_the_program_and_joints_of_a_scenario() -> None:
    proc = run('--params', str(BRINGUP / 'scenarios' / 'program_rounded_square.yaml'))
    assert proc.returncode == 0, proc.stderr
    assert 'rounded_square.yaml: 5 motions' in proc.stdout
    assert '3 blend(s)' in proc.stdout


def test_a_path_winding_the_shoulder_past_its_limit_is_refused(tmp_path: Path) -> None:
    q0 = np.array([2 * math.pi - 0.05, -1.3, 1.4, -1.6, -1.5, 0.3])
    T0 = forward_kinematics(q0, 'ur')
    c, s = math.cos(0.2), math.sin(0.2)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    p = (Rz @ T0[:3, 3]).tolist()
    q = quaternion_from_rotation(Rz @ T0[:3, :3]).tolist()
    program = tmp_path / 'wind.yaml'
    program.write_text(f'motions:\n  - {{type: lin, position: {p}, orientation_xyzw: {q}}}\n')
    proc = run(str(program), '--joints', *(str(x) for x in q0))
    assert proc.returncode == 1, proc.stdout
    assert 'shoulder_pan_joint would pass its limit +6.2832 rad' in proc.stderr
    assert 'mm in' in proc.stderr  # where on the path


@pytest.mark.parametrize('text, words', [
    ('motions:\n  - {type: lin, position: [1, 2, 3], speed: 2}\n', ":2: motions[0] (lin): "
     "unknown key 'speed'"),
    ('motions:\n  - {type: lin, position: [-0.7, -0.16, 0.65]}\n'
     '  - {type: circ, interim_position: [-0.6, -0.16, 0.65], position: [-0.5, -0.16, 0.65]}\n',
     'motion 1 (circ, line 3): circ: start [-0.7, -0.16, 0.65], interim_position'),
])
def test_bad_programs_are_refused_with_the_reason(tmp_path: Path, text: str, words: str) -> None:
    program = tmp_path / 'bad.yaml'
    program.write_text(text)
    proc = run(str(program), '--joints', *HOME)
    assert proc.returncode == 1 and words in proc.stderr, proc.stderr


def test_usage_errors_exit_2() -> None:
    proc = run(str(BRINGUP / 'programs' / 'pick_and_place.yaml'))
    assert proc.returncode == 2 and '--joints' in proc.stderr

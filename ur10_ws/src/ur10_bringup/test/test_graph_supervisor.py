"""ur10_bringup.run_graph, the graph supervisor: its checks and the files it writes, before any
node starts (the graph tests run it with nodes: test_end_to_end, test_two_arms, ...)."""

from __future__ import annotations

import os
from pathlib import Path
import subprocess
import sys

import pytest
import yaml

from ur10_bringup.run_graph import namespaced, Options, parse_args, prepare

SCENARIOS = Path(__file__).resolve().parents[1] / 'config' / 'scenarios'


def supervise(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, '-m', 'ur10_bringup.run_graph', *args],
                          capture_output=True, text=True, timeout=60, env=env)


@pytest.mark.parametrize('args, words', [
    (['--scenario', 'no_such_scenario'], "no scenario 'no_such_scenario'"),
    (['--scenario', 'report_4_3', '--namespace', '9arm'], 'not a ROS namespace: 9arm'),
    (['--scenario', 'report_4_3', '--settle-time', '-1'], '--settle-time must be'),
    (['--scenario', 'report_4_3', '--settle-time', 'nan'], '--settle-time must be'),
], ids=['scenario', 'namespace', 'negative_settle', 'nan_settle'])
def test_bad_arguments_exit_2_with_the_reason(tmp_path: Path, args: list[str],
                                              words: str) -> None:
    got = supervise(*args, '--output-dir', str(tmp_path / 'run'))
    assert got.returncode == 2 and words in got.stderr, got.stderr
    assert not (tmp_path / 'run' / 'logs').exists() or not any((tmp_path / 'run' / 'logs')
                                                               .iterdir())


@pytest.mark.parametrize('domain', ['abc', '233', '-1'])
def test_a_bad_ros_domain_id_exits_2_before_any_node(tmp_path: Path, domain: str) -> None:
    got = supervise('--scenario', 'report_4_3', '--output-dir', str(tmp_path / 'run'),
                    env=dict(os.environ, ROS_DOMAIN_ID=domain))
    assert got.returncode == 2, got.stderr
    assert f"ROS_DOMAIN_ID must be an integer from 0 to 232, got '{domain}'" in got.stderr
    assert 'started' not in got.stderr and not (tmp_path / 'run').exists()


def test_an_existing_bag_is_never_overwritten(tmp_path: Path) -> None:
    (tmp_path / 'bag').mkdir()
    (tmp_path / 'bag' / 'keep').write_text('recorded before')
    got = supervise('--scenario', str(SCENARIOS / 'report_4_3.yaml'), '--output-dir',
                    str(tmp_path))
    assert got.returncode == 2 and 'exists already' in got.stderr, got.stderr
    assert (tmp_path / 'bag' / 'keep').read_text() == 'recorded before'


def test_missing_executables_are_named_and_nothing_is_left(tmp_path: Path) -> None:
    env = dict(os.environ, AMENT_PREFIX_PATH=str(tmp_path / 'empty_prefix'),
               PATH=str(Path(sys.executable).parent) + ':/usr/bin:/bin')
    got = supervise('--scenario', str(SCENARIOS / 'report_4_3.yaml'), '--output-dir',
                    str(tmp_path / 'run'), env=env)
    assert got.returncode == 2, got.stderr
    assert 'executable ur10_analysis/recorder_node not found' in got.stderr
    assert 'started' not in got.stderr


def test_lockstep_in_a_namespace_writes_its_overrides(tmp_path: Path) -> None:
    opt = parse_args(['--scenario', str(SCENARIOS / 'report_4_3.yaml'), '--output-dir',
                      str(tmp_path), '--lockstep', '--namespace', '/arm1/', '--settle-time',
                      '2.5'])
    assert opt == Options(str(SCENARIOS / 'report_4_3.yaml'), tmp_path, 2.5, True, 300.0,
                          True, True, '/arm1')
    given, used, overrides, settle, hold = prepare(opt)
    assert given == SCENARIOS / 'report_4_3.yaml' and settle == 2.5
    assert used == tmp_path / 'scenario_ns.yaml'
    assert (tmp_path / 'scenario.yaml').read_text() == given.read_text()
    doc = yaml.safe_load(used.read_text())
    assert doc == namespaced(yaml.safe_load(given.read_text()), '/arm1')
    assert {'/arm1/sim_node', '/arm1/controller_node', '/arm1/planner_node'} <= set(doc)
    extra = yaml.safe_load(overrides.read_text())
    planner = extra['/arm1/planner_node']['ros__parameters']
    # The settle time is the planner's hold on the sim clock; a fractional one is kept whole.
    assert planner == {'exit_when_done': True, 'wait_for_subscribers': 1,
                       'hold_time': hold + 2.5, 'use_sim_time': True, 'lockstep': True}
    assert extra['/arm1/controller_node']['ros__parameters'] == {'use_sim_time': True,
                                                                 'lockstep': True}
    assert extra['/arm1/sim_node']['ros__parameters'] == {'lockstep': True}


def test_namespaced_keeps_shared_sections() -> None:
    doc = {'/**': {'ros__parameters': {'model': 'ur'}}, 'ur10_scenario': {}, 'sim_node': {},
           '/planner_node': {}, '/arm2/controller_node': {}}
    assert list(namespaced(doc, '/arm2')) == ['/**', 'ur10_scenario', '/arm2/sim_node',
                                              '/arm2/planner_node', '/arm2/controller_node']

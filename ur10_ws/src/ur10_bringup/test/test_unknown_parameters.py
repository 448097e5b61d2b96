"""No parameter is ignored in silence: the installed nodes, run as real processes.

A parameter a node does not declare, given to it by ``-p`` or by a params file section keyed
by its name, makes it refuse to start (exit 2) naming the parameter and the closest known one;
a section for another node, or a ``/**`` section (shared by the whole graph), does not trouble
it. The scenario loader (and so the offline run) applies the same check, and refuses a ``/**``
name that no node of the graph declares. Processes run on ROS domain ``ros_domain('programs')``
(no graph runs there while this module does).
"""

from __future__ import annotations

from pathlib import Path
import signal
import subprocess
import time

from graph_harness import EXES, INSTALL, ros_domain, ros_env, SCENARIO
import pytest
import yaml

from ur10_bringup.scenario import InvalidScenarioError, load_scenario

DOMAIN = ros_domain('programs')
SIM = INSTALL / 'ur10_sim' / 'lib' / 'ur10_sim' / 'sim_node'
CONTROLLER = INSTALL / 'ur10_controller' / 'lib' / 'ur10_controller' / 'controller_node'


def run(exe: Path, *args: str, ready: str = '', timeout: float = 30.0) -> tuple[int, str]:
    """Run a node; when ``ready`` is given, SIGINT it once that text is in its output."""
    proc = subprocess.Popen([str(exe), '--ros-args', *args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=ros_env(DOMAIN))
    out: list[str] = []
    deadline = time.monotonic() + timeout
    try:
        assert proc.stdout is not None
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            out.append(line)
            if ready and ready in line:
                proc.send_signal(signal.SIGINT)
                ready = ''
        return proc.wait(timeout=10), ''.join(out)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def params(tmp_path: Path, doc: dict) -> str:
    path = tmp_path / 'params.yaml'
    path.write_text(yaml.safe_dump(doc))
    return str(path)


def test_a_typo_given_by_p_refuses_to_start_naming_the_closest(tmp_path: Path) -> None:
    code, out = run(SIM, '-p', 'rate_hzz:=500.0')
    assert code == 2, out
    assert "refusing to start: sim_node: unknown parameter(s) 'rate_hzz' (did you mean " \
           "'rate_hz'?)" in out


def test_a_typo_in_the_nodes_own_section_refuses_to_start(tmp_path: Path) -> None:
    for key in ('controller_node', '/controller_node'):
        code, out = run(CONTROLLER, '--params-file', params(tmp_path, {
            key: {'ros__parameters': {'kp_typo': 1.0, 'velocity_scal': 0.5}}}))
        assert code == 2, out
        assert "unknown parameter(s) 'kp_typo' (did you mean 'kp'?), 'velocity_scal' " \
               "(did you mean 'velocity_scale'?)" in out, out


def test_other_nodes_sections_and_the_shared_section_do_not_trouble_it(tmp_path: Path) -> None:
    code, out = run(CONTROLLER, '--params-file', params(tmp_path, {
        '/**': {'ros__parameters': {'model': 'ur', 'goal_position': [0.5, 0.2, 0.6]}},
        'planner_node': {'ros__parameters': {'duration': 3.0}},
        'controller_node': {'ros__parameters': {'kp': 2.0}}}), ready='Kp = [2.0')
    assert code == 0, out
    assert 'refusing' not in out


def test_a_composed_process_refuses_a_typo_addressed_to_one_of_its_nodes() -> None:
    code, out = run(EXES['loop_container'], '--params-file', str(SCENARIO), '-p',
                    'controller_node:kp_typo:=1.0')
    assert code == 2, out
    assert "controller_node: unknown parameter(s) 'kp_typo' (did you mean 'kp'?)" in out


def test_the_scenario_loader_applies_the_same_check(tmp_path: Path) -> None:
    doc = yaml.safe_load(SCENARIO.read_text())
    doc['controller_node']['ros__parameters']['kp_typo'] = 1.0
    with pytest.raises(InvalidScenarioError, match=r"unknown parameter\(s\) 'kp_typo' \(did "
                                                   r"you mean 'kp'\?\)"):
        load_scenario(params(tmp_path, doc))
    doc = yaml.safe_load(SCENARIO.read_text())
    doc['/**']['ros__parameters']['modle'] = 'ur'
    with pytest.raises(InvalidScenarioError, match=r"/\*\* \(shared by every node\): no node "
                                                   r"declares 'modle' \(did you mean 'model'"):
        load_scenario(params(tmp_path, doc))

"""Scenario files: the report's one loads; broken ones raise InvalidScenarioError, named."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from ur10_bringup.scenario import InvalidScenarioError, load_scenario
from ur10_kinematics import forward_kinematics
from ur10_planner.config import build_planner_settings
from ur10_planner.runtime import PlannerRuntime

SCENARIO = (Path(__file__).resolve().parent / '../../ur10_bringup/config/scenarios/'
            'report_4_3.yaml').resolve()
BASE: dict[str, Any] = yaml.safe_load(SCENARIO.read_text())


def write(tmp_path: Path, doc: Any, name: str = 'scenario.yaml') -> Path:
    p = tmp_path / name
    p.write_text(doc if isinstance(doc, str) else yaml.safe_dump(doc))
    return p


def edited(**sections: dict[str, Any]) -> dict[str, Any]:
    """BASE with keys of node sections replaced (value None deletes the key)."""
    doc = copy.deepcopy(BASE)
    for node, params in sections.items():
        target = doc.setdefault(node, {'ros__parameters': {}})['ros__parameters']
        for k, v in params.items():
            if v is None:
                target.pop(k, None)
            else:
                target[k] = v
    return doc


def test_report_scenario_loads(tmp_path: Path) -> None:
    sc = load_scenario(write(tmp_path, BASE))
    assert sc.name == 'scenario' and sc.settle_time == 15.0
    assert sc.controller.desired_timeout == 0.1
    np.testing.assert_array_equal(sc.controller.law.Kp, 0.5 * np.eye(3))
    assert sc.planner.hold_time == 1.0 and sc.planner.exit_when_done
    np.testing.assert_allclose(forward_kinematics(sc.sim.q_start, sc.model)[:3, 3],
                               [1.06034935, 0.53317201, 0.56651503], atol=1e-9)
    assert load_scenario(SCENARIO, settle_time=0.0).settle_time == 0.0


def test_initial_positions_instead_of_a_tool_pose(tmp_path: Path) -> None:
    q = [0.3, -0.8, 1.2, -0.5, 1.0, 0.2]
    doc = edited(sim_node={'initial_tool_position': None, 'initial_tool_euler': None,
                           'initial_positions': q})
    np.testing.assert_array_equal(load_scenario(write(tmp_path, doc)).sim.q_start, q)


def test_goal_as_quaternion(tmp_path: Path) -> None:
    doc = edited(planner_node={'goal_euler': None, 'goal_orientation_xyzw': [0, 0, 0, 1]})
    np.testing.assert_allclose(load_scenario(write(tmp_path, doc)).T_base_goal[:3, :3],
                               np.eye(3), atol=1e-15)


X0 = BASE['sim_node']['ros__parameters']
# X0 mirrored through the base axis, same orientation: reachable, but the straight line to it
# passes the base axis closer than the shoulder offset d4.
MIRRORED_GOAL = {'goal_position': [-X0['initial_tool_position'][0],
                                   -X0['initial_tool_position'][1],
                                   X0['initial_tool_position'][2]],
                 'goal_euler': X0['initial_tool_euler']}

CASES = {
    'missing_goal': (edited(planner_node={'goal_position': None}), 'goal_position'),
    'goal_without_orientation': (edited(planner_node={'goal_euler': None}), 'goal_'),
    'bad_goal_quaternion': (
        edited(planner_node={'goal_euler': None, 'goal_orientation_xyzw': [0, 0, 0, 0]}),
        'goal'),
    'bad_euler_convention': (edited(planner_node={'goal_euler_convention': 'abc'}), 'goal'),
    'orientation_without_start_position': (edited(sim_node={'initial_tool_position': None}),
                                           'sim_node: an initial tool orientation is set'),
    'unreachable_start': (edited(sim_node={'initial_tool_position': [3.0, 2.0, 1.0]}),
                          "sim_node: no joint configuration of model 'ur' reaches"),
    'unknown_model': (edited(**{'/**': {'model': 'foo'}}), 'foo'),
    'negative_settle_time': (edited(ur10_scenario={'settle_time': -1.0}), 'settle_time'),
    'nan_settle_time': (edited(ur10_scenario={'settle_time': float('nan')}), 'settle_time'),
    'text_settle_time': (edited(ur10_scenario={'settle_time': 'soon'}), 'settle_time'),
    'zero_rate_hz': (edited(sim_node={'rate_hz': 0.0}), 'rate_hz'),
    'text_rate_hz': (edited(sim_node={'rate_hz': 'fast'}), 'rate_hz'),
    # Desired samples 0.1 s apart would go stale at the controller's desired_timeout.
    'planner_too_slow': (edited(planner_node={'rate_hz': 10.0}), 'desired_timeout'),
    'timeout_too_short': (edited(controller_node={'desired_timeout': 0.01}), 'rate_hz'),
    # What planner_node refuses (to start, or its parameter goal) the offline run refuses.
    'unreachable_goal': (edited(planner_node={'goal_position': [3.0, 0.0, 0.5]}),
                         'planner_node: goal is unreachable'),
    'goal_path_through_the_base_axis': (edited(planner_node=MIRRORED_GOAL),
                                        'planner_node: parameter goal [-1.0603, -0.5332, '
                                        '0.5665] m rejected: the path is unreachable'),
    'planner_parameter_refused': (edited(planner_node={'reachability_samples': -1}),
                                  "planner_node: parameter 'reachability_samples'"),
    # The controller would refuse every joint state of a sim with another prefix.
    'prefixes_disagree': (edited(sim_node={'tf_prefix': 'arm1_'}),
                          "the nodes disagree on tf_prefix: {'sim_node': 'arm1_', "
                          "'planner_node': '', 'controller_node': ''}"),
    'bad_tf_prefix': (edited(**{'/**': {'tf_prefix': 'arm 1'}}),
                      "sim_node: tf_prefix 'arm 1' may hold only letters"),
    'list_yaml': ('- 1\n- 2\n', 'not a YAML mapping'),
    'scalar_yaml': ('just text\n', 'not a YAML mapping'),
    'empty_yaml': ('', 'not a YAML mapping'),
    'broken_yaml': ('sim_node: [1, 2\n', 'cannot read scenario'),
}


@pytest.mark.parametrize('case', list(CASES))
def test_invalid_scenarios_are_named(tmp_path: Path, case: str) -> None:
    doc, words = CASES[case]
    path = write(tmp_path, doc)
    with pytest.raises(InvalidScenarioError) as info:
        load_scenario(path)
    assert words in str(info.value), str(info.value)
    assert str(path) in str(info.value) or 'YAML' in str(info.value), str(info.value)


@pytest.mark.parametrize('settle', [-0.5, float('nan'), float('inf')])
def test_bad_settle_time_override(settle: float) -> None:
    with pytest.raises(InvalidScenarioError, match='settle_time'):
        load_scenario(SCENARIO, settle_time=settle)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InvalidScenarioError, match='cannot read scenario'):
        load_scenario(tmp_path / 'nope.yaml')


def test_a_refused_goal_has_the_planner_runtimes_message(tmp_path: Path) -> None:
    doc = edited(planner_node=MIRRORED_GOAL)
    path = write(tmp_path, doc)
    with pytest.raises(InvalidScenarioError) as info:
        load_scenario(path)
    # The planner itself, given the same parameters and the sim's first joint state.
    q_start = load_scenario(write(tmp_path, BASE, 'base.yaml')).sim.q_start
    params = {**doc['/**']['ros__parameters'], **doc['planner_node']['ros__parameters']}
    rt = PlannerRuntime(build_planner_settings(params))
    rt.on_joint_state(0, q_start, now_ns=0)
    (message,) = rt.on_tick(int(rt.cfg.start_delay * 1e9)).rejections
    assert str(info.value) == f'{path}: planner_node: {message}'
    assert rt.exit is not None and rt.exit.code == 1  # exit_when_done: the node exits 1

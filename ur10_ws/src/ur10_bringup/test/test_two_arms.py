"""Two arms in one ROS domain, each recorded and analysed as its own graph.

The fixture runs the installed ``run_graph.sh --namespace arm1`` and ``--namespace arm2`` at
the same time on one domain (``ros_domain('namespaces')``, which test_namespaces.py uses for
the same purpose; the modules run one after the other), first in lockstep, then in real time,
and the installed ``analyze_bag`` on each bag with neither ``--model`` nor ``--namespace``.
The arms differ in their joint convention (arm1 ``ur``, arm2 ``report``), their tf_prefix
(``arm1_``, ``arm2_``: ur_robot_driver's joint and frame names of a two-arm cell) and their
goal (7 cm apart); the motion is the report's X0 -> Xf in 3 s with gains of 2 /s. In lockstep
a third graph, ``/arm0``, runs arm1's scenario without a prefix. Checked:

* each bag holds only its own graph's topics, and the analysis only its own nodes' statuses
  (it says that /diagnostics held the other arms' too), so each finds its own convention and
  its own tf_prefix, and its verdict passes;
* every joint name and frame id in a prefixed bag carries the arm's prefix;
* in lockstep each graph steps on its own sim clock (``/arm1/clock``), so each run equals its
  own offline simulation to 1e-9 rad although the graphs ran at once, and arm1 equals the
  unprefixed arm0 to 1e-12 rad: the prefix changes names, not motion;
* in real time both reach their own goals (within 1e-6 m / rad after settling); the tracking
  error during the motion and the loop-health part of the verdict depend on the machine and
  are printed, not asserted.
"""

from __future__ import annotations

from collections.abc import Iterator
import json
from pathlib import Path
import time
from typing import Any

from graph_harness import (
    EXES,
    lockstep_vs_offline,
    offline_steps,
    Processes,
    read_bag,
    ros_domain,
    ros_env,
    SCENARIO,
)
import numpy as np
import pytest
from rosbags.highlevel import AnyReader
import yaml

from ur10_analysis.bag_reader import read_bag as read_bag_data
from ur10_bringup.scenario import load_scenario
from ur10_kinematics import convert_joint_positions, JOINT_NAMES

DOMAIN = ros_domain('namespaces')
ARMS = {'arm1': 'ur', 'arm2': 'report'}
PREFIXES = {'arm1': 'arm1_', 'arm2': 'arm2_', 'arm0': ''}
UNPREFIXED = 'arm0'  # lockstep only: arm1's scenario without a tf_prefix
GOAL_SHIFT = np.array([0.04, 0.04, -0.04])  # m, arm2's goal from arm1's
EQUALITY = 1e-9  # rad
PREFIX_EQUALITY = 1e-12  # rad, arm1 (prefixed) vs arm0 (not), both in lockstep
HEADER_TOPICS = ('desired_pose', 'desired_twist', 'tcp_pose', 'controller_node/controller_state',
                 'planned_path')


def scenario_file(arm: str, out: Path) -> Path:
    """report_4_3 with a 3 s motion, gains of 2 /s, the arm's convention, prefix and goal."""
    doc = yaml.safe_load(SCENARIO.read_text())
    model = ARMS.get(arm, ARMS['arm1'])
    doc['/**']['ros__parameters'].update(model=model, hardware_id=f'ur10_{arm}',
                                         tf_prefix=PREFIXES[arm])
    sim = doc['sim_node']['ros__parameters']
    sim['initial_branch_reference'] = [float(v) for v in convert_joint_positions(
        sim['initial_branch_reference'], 'ur', model)]
    planner = doc['planner_node']['ros__parameters']
    goal = np.array(planner['goal_position']) + (GOAL_SHIFT if arm == 'arm2' else 0.0)
    planner.update(goal_position=[float(v) for v in goal], duration=3.0, start_delay=0.5,
                   hold_time=0.5)
    doc['controller_node']['ros__parameters'].update(kp=[2.0, 2.0, 2.0], ko=[2.0, 2.0, 2.0])
    doc['ur10_scenario']['ros__parameters']['settle_time'] = 6.0
    path = out / f'{arm}.yaml'
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.fixture(scope='module')
def runs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, dict[str, Any]]]:
    root = tmp_path_factory.mktemp('two_arms')
    files = {arm: scenario_file(arm, root) for arm in PREFIXES}
    result: dict[str, dict[str, Any]] = {}
    with Processes(root / 'harness', ros_env(DOMAIN)) as procs:
        for mode in ('lockstep', 'real_time'):
            t0 = time.monotonic()
            arms = [*ARMS, UNPREFIXED] if mode == 'lockstep' else list(ARMS)
            graphs = {arm: procs.run_graph(
                '--scenario', str(files[arm]), '--output-dir', str(root / mode / arm),
                '--namespace', arm, *(['--lockstep'] if mode == 'lockstep' else []),
                name=f'run_graph_{mode}_{arm}') for arm in arms}
            codes = {arm: g.wait_exit(timeout=300) for arm, g in graphs.items()}
            for arm, code in codes.items():
                assert code == 0, (f'{mode} {arm}: run_graph.sh exited {code}:\n'
                                   f'{graphs[arm].text()[-3000:]}')
            wall = time.monotonic() - t0
            analyses = {arm: procs.start(f'analyze_{mode}_{arm}', [  # at once: bags read only
                str(EXES['analyze_bag']), str(root / mode / arm / 'bag'), '--output-dir',
                str(root / mode / arm / 'analysis'), '--no-animation']) for arm in arms}
            for arm, ana in analyses.items():
                out = root / mode / arm
                assert ana.wait_exit(timeout=300) == 0, f'analyze_bag failed:\n{ana.text()}'
                result.setdefault(mode, {})[arm] = {
                    'out': out,
                    'metrics': json.loads((out / 'analysis' / 'metrics.json').read_text()),
                    'verdict': (out / 'analysis' / 'verdict.txt').read_text()}
            print(f'\n[two arms] {mode}: both graphs at once in {wall:.1f} s')
        yield result


@pytest.mark.parametrize('mode', ['lockstep', 'real_time'])
def test_each_bag_holds_its_own_graph_and_finds_its_own_convention(
        mode: str, runs: dict[str, dict[str, Any]]) -> None:
    for arm, model in ARMS.items():
        run = runs[mode][arm]
        graph = json.loads((run['out'] / 'graph.json').read_text())
        assert graph['namespace'] == f'/{arm}' and graph['lockstep'] == (mode == 'lockstep')
        data = read_bag_data(run['out'] / 'bag')
        assert data.namespace == f'/{arm}'
        names = {t.name for t in data.topics.values()}
        assert all(n.startswith(f'/{arm}/') or n == '/diagnostics' for n in names), names
        assert data.joint_states is not None and len(data.joint_states.t_stamp) > 1000
        assert {d.name.split(':')[0] for d in data.diagnostics} == {
            f'/{arm}/sim_node', f'/{arm}/controller_node', f'/{arm}/planner_node',
            f'/{arm}/recorder_node'}
        other = next(a for a in ARMS if a != arm)
        assert any('other namespaces too (' in w and f'/{other}' in w
                   for w in data.warnings), data.warnings
        v = run['metrics']
        assert v['model'] == model, (arm, v['model'], v['reported_models'])
        assert set(v['reported_models'].values()) == {model}
        assert v['tf_prefix'] == PREFIXES[arm], (arm, v['tf_prefix'])
        print(f'\n[two arms] {mode} {arm} ({model}): '
              + ' | '.join(line.strip() for line in run['verdict'].splitlines()
                           if line.strip().startswith(('PASS', 'FAIL'))))


def names_in_bag(bag: Path) -> tuple[dict[str, set[str]], set[str]]:
    """Every header frame id per topic (relative name; planned_path's poses too) and every
    joint name of joint_states, read with rosbags directly (not through the analysis)."""
    frames: dict[str, set[str]] = {}
    joints: set[str] = set()
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            rel = conn.topic.split('/', 2)[-1]
            if rel not in (*HEADER_TOPICS, 'joint_states'):
                continue
            msg = reader.deserialize(raw, conn.msgtype)
            found = frames.setdefault(rel, set())
            found.add(msg.header.frame_id)
            if rel == 'planned_path':
                found.update(p.header.frame_id for p in msg.poses)
            if rel == 'joint_states':
                joints.update(msg.name)
    return frames, joints


def test_every_name_carries_the_arms_prefix_and_the_verdict_passes(
        runs: dict[str, dict[str, Any]]) -> None:
    for arm in [*ARMS, UNPREFIXED]:
        prefix = PREFIXES[arm]
        run = runs['lockstep'][arm]
        frames, joints = names_in_bag(run['out'] / 'bag')
        print(f'\n[two arms] lockstep {arm}: frame ids {frames}; joint names {sorted(joints)}')
        assert joints == {prefix + n for n in JOINT_NAMES}, joints
        for topic in HEADER_TOPICS:
            assert frames.get(topic) == {prefix + 'base'}, (arm, topic, frames.get(topic))
        assert frames['joint_states'] == {''}  # ur_robot_driver's empty joint_states frame
        verdict = run['verdict']
        assert verdict.splitlines() and 'verdict: PASS' in verdict, verdict


def test_the_prefix_changes_names_not_motion(runs: dict[str, dict[str, Any]]) -> None:
    q = {}
    for arm in ('arm1', UNPREFIXED):
        out = runs['lockstep'][arm]['out']
        bag = read_bag(out / 'bag', namespace=f'/{arm}')
        sc = load_scenario(out / 'scenario.yaml')
        k = offline_steps(bag.js_ns, bag.path_starts_ns[0], sc.sim.rate_hz, 0)
        q[arm] = dict(zip(k.tolist(), bag.js_q))
    common = sorted(set(q['arm1']) & set(q[UNPREFIXED]))
    assert len(common) > 1000, len(common)
    diff = max(float(np.abs(q['arm1'][k] - q[UNPREFIXED][k]).max()) for k in common)
    print(f'\n[two arms] lockstep arm1 (tf_prefix arm1_) vs arm0 (none): {len(common)} steps, '
          f'max |q1 - q0| = {diff:.3e} rad')
    assert diff <= PREFIX_EQUALITY


def test_each_lockstep_graph_equals_its_own_offline_run(runs: dict[str, dict[str, Any]]) -> None:
    for arm in [*ARMS, UNPREFIXED]:
        sc, steps, diff = lockstep_vs_offline(runs['lockstep'][arm]['out'], f'/{arm}')
        print(f'\n[two arms] lockstep {arm}: {steps} steps, max |q_graph - q_offline| '
              f'= {diff:.3e} rad')
        assert steps > (sc.planner.duration + sc.planner.hold_time) * sc.sim.rate_hz
        assert diff <= EQUALITY


def test_both_arms_reach_their_own_goals_in_real_time(runs: dict[str, dict[str, Any]]) -> None:
    goals = {}
    for arm in ARMS:
        v = runs['real_time'][arm]['metrics']
        motion = v['tracking_error_fk_motion']
        print(f"\n[two arms] real time {arm}: max |ep| during the motion "
              f"{motion['position_m']['max'] * 1e3:.3f} mm, |eo| "
              f"{motion['orientation_eo_rad']['max'] * 1e3:.3f} mrad (not asserted: it grows "
              "with the machine's latency at this 3 s motion's speed)")
        final = v['tracking_error_fk']
        assert final['position_m']['final'] <= 1e-6, (arm, final)
        assert final['orientation_eo_rad']['final'] <= 1e-6, (arm, final)
        goals[arm] = load_scenario(runs['real_time'][arm]['out'] / 'scenario.yaml').T_base_goal
    # The goals are 7 cm apart: an arm that had tracked the other's desired poses would end
    # far from its own goal, which the final errors above rule out.
    assert np.linalg.norm(goals['arm1'][:3, 3] - goals['arm2'][:3, 3]) > 0.06

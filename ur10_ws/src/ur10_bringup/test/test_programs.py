"""The example motion programs through the whole graph, in lockstep, and their analysis.

The fixture runs the installed ``run_graph.sh --lockstep`` on ``program_pick_and_place`` and
``program_rounded_square`` one after the other (ROS domain ``ros_domain('programs')``), then
the installed ``analyze_bag`` on each bag. Checked: the recorded joint trajectory equals the
offline simulation of the same scenario (1e-9 rad), the offline run tracks the program within
1 mm / 1 mrad while it moves and ends within 1e-6 m / rad of its goal, the bag carries the
planner's timing table, and the analysis reports the errors per primitive and plots the TCP
speed against its limit with the waypoints and blend zones on the 3D path.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
import json
from pathlib import Path
import time
from typing import Any

from graph_harness import (
    EXES,
    lockstep_vs_offline,
    Processes,
    ros_domain,
    ros_env,
)
import numpy as np
import pytest

from ur10_bringup.offline import plan_for, simulate
from ur10_bringup.scenario import load_scenario, Scenario
from ur10_kinematics import forward_kinematics, orientation_error

DOMAIN = ros_domain('programs')
NAMES = ('pick_and_place', 'rounded_square')
EQUALITY = 1e-9  # rad: lockstep graph vs offline simulation
GRAPH_TIMEOUT = 300.0  # s per run


@dataclass
class Run:
    out: Path
    code: int | None
    text: str
    metrics: dict[str, Any]


@pytest.fixture(scope='module')
def runs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Run]]:
    root = tmp_path_factory.mktemp('programs')
    result = {}
    with Processes(root / 'harness', ros_env(DOMAIN)) as procs:
        for name in NAMES:
            t0 = time.monotonic()
            graph = procs.run_graph('--lockstep', '--scenario', f'program_{name}',
                                    '--output-dir', str(root / name), name=f'run_graph_{name}')
            code = graph.wait_exit(timeout=GRAPH_TIMEOUT)
            metrics: dict[str, Any] = {}
            if code == 0:
                ana = procs.start(f'analyze_{name}', [
                    str(EXES['analyze_bag']), str(root / name / 'bag'), '--output-dir',
                    str(root / name / 'analysis'), '--no-animation'])
                assert ana.wait_exit(timeout=300) == 0, f'analyze_bag failed:\n{ana.text()}'
                metrics = json.loads((root / name / 'analysis' / 'metrics.json').read_text())
            print(f'\n[programs] {name}: run_graph.sh --lockstep {time.monotonic() - t0:.1f} s '
                  f'(exit {code})')
            result[name] = Run(root / name, code, graph.text(), metrics)
        yield result


def scenario(name: str) -> Scenario:
    return load_scenario(Path(__file__).resolve().parents[1] / 'config' / 'scenarios'
                         / f'program_{name}.yaml')


@pytest.mark.parametrize('name', NAMES)
def test_offline_tracks_the_program_and_ends_at_its_goal(name: str) -> None:
    sc = scenario(name)
    plan = plan_for(sc)
    res = simulate(sc)
    ep = np.linalg.norm(res.ep, axis=1)
    eo = np.linalg.norm(res.eo, axis=1)
    moving = (res.t >= res.motion_start) & (res.t <= res.motion_end)
    T = forward_kinematics(res.q[-1], sc.model)
    final_p = float(np.linalg.norm(T[:3, 3] - plan.T_goal[:3, 3]))
    final_o = float(np.linalg.norm(orientation_error(plan.T_goal[:3, :3], T[:3, :3])))
    print(f'\n[programs:{name}] offline: {len(plan.primitives)} primitives, '
          f'{plan.duration:.3f} s; during motion max |ep| {ep[moving].max() * 1e3:.3f} mm, '
          f'|eo| {eo[moving].max() * 1e3:.3f} mrad; final {final_p:.2e} m, {final_o:.2e} rad')
    assert res.motion_end - res.motion_start == pytest.approx(plan.duration)
    assert ep[moving].max() <= 1e-3 and eo[moving].max() <= 1e-3
    assert final_p <= 1e-6 and final_o <= 1e-6
    assert set(res.status) == {'ok'}


@pytest.mark.parametrize('name', NAMES)
def test_lockstep_graph_equals_offline_simulation(name: str, runs: dict[str, Run]) -> None:
    run = runs[name]
    assert run.code == 0, f'run_graph.sh ({name}) exited {run.code}:\n{run.text[-3000:]}'
    for log in (run.out / 'logs').glob('*.log'):
        assert 'Traceback' not in log.read_text(), f'{log.name}:\n{log.read_text()}'
    sc, steps, diff = lockstep_vs_offline(run.out)
    print(f'\n[programs:{name}] lockstep vs offline: {steps} steps, max |q_graph - '
          f'q_offline| = {diff:.3e} rad')
    assert steps > plan_for(sc).duration * sc.sim.rate_hz
    assert diff <= EQUALITY


@pytest.mark.parametrize('name', NAMES)
def test_analysis_reports_the_program_per_primitive(name: str, runs: dict[str, Run]) -> None:
    run = runs[name]
    assert run.code == 0, f'run_graph.sh ({name}) exited {run.code}'
    program = run.metrics['program']
    plan = plan_for(scenario(name))
    assert program['source'].endswith(f'{name}.yaml')
    assert [p['kind'] for p in program['primitives']] == [p.kind for p in plan.primitives]
    assert len(program['blends']) == len(plan.blends)
    for p, planned in zip(program['primitives'], plan.primitives):
        assert p['samples'] > 0
        assert p['t_end_s'] - p['t_start_s'] == pytest.approx(planned.duration, abs=1e-6)
        assert p['position_max_m'] <= 1e-3 and p['orientation_max_rad'] <= 1e-3
        if p['linear_speed_limit_m_s'] is not None:
            # the actual TCP speed (differences of FK at 500 Hz) within 2 % of its limit
            assert p['peak_tcp_speed_m_s'] <= 1.02 * p['linear_speed_limit_m_s']
    analysis = run.out / 'analysis'
    assert (analysis / 'tcp_speed.png').stat().st_size > 10_000
    assert (analysis / 'path_3d.png').stat().st_size > 10_000
    report = (analysis / 'report.md').read_text()
    assert 'errors per primitive' in report
    assert plan.primitives[1].label in report

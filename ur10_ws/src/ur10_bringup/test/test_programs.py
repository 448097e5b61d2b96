"""The example motion programs and the example timeline through the whole graph, in lockstep.

The fixture runs the installed ``run_graph.sh --lockstep`` on ``program_pick_and_place``,
``program_rounded_square`` and ``timeline_replace_cancel_scale`` one after the other (ROS
domain ``ros_domain('programs')``), then the installed ``analyze_bag`` on each bag. Checked:
the recorded joint trajectory equals the offline simulation of the same scenario (1e-9 rad),
the offline run tracks the program within 1 mm / 1 mrad while it moves and ends within
1e-6 m / rad of its goal, the bag carries the planner's timing table, and the analysis
reports the errors per primitive and plots the TCP speed against its limit with the
waypoints and blend zones on the 3D path. The timeline's run (a speed change, a replace, a
queue, a cancel and a last goal at set times) is checked against the offline run, and its
desired motion in the bag for each event: half speed, a replace that takes over the old
motion's samples with no step in twist or acceleration, a cancel that stops on the path,
and the last goal reached within 1e-6 m / rad.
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
    read_bag,
    ros_domain,
    ros_env,
)
import numpy as np
import pytest

from ur10_bringup.offline import plan_for, simulate
from ur10_bringup.scenario import load_scenario, Scenario
from ur10_kinematics import forward_kinematics, orientation_error
from ur10_kinematics.rotations import rotation_from_quaternion

DOMAIN = ros_domain('programs')
NAMES = ('pick_and_place', 'rounded_square')
TIMELINE = 'timeline_replace_cancel_scale'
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
        analyses = {}
        # Each bag is analysed while the next graph runs (a lockstep graph moves on its own
        # sim clock; its recorder drains what it lags behind at the stop).
        for name in (*NAMES, TIMELINE):
            t0 = time.monotonic()
            # A program's checks end with its motion: 1 s of sim time after it is enough.
            settle = () if name == TIMELINE else ('--settle-time', '1')
            graph = procs.run_graph('--lockstep', '--scenario',
                                    name if name == TIMELINE else f'program_{name}', *settle,
                                    '--output-dir', str(root / name), name=f'run_graph_{name}')
            code = graph.wait_exit(timeout=GRAPH_TIMEOUT)
            if code == 0:
                analyses[name] = procs.start(f'analyze_{name}', [
                    str(EXES['analyze_bag']), str(root / name / 'bag'), '--output-dir',
                    str(root / name / 'analysis'), '--no-animation'])
            print(f'\n[programs] {name}: run_graph.sh --lockstep {time.monotonic() - t0:.1f} s '
                  f'(exit {code})')
            result[name] = Run(root / name, code, graph.text(), {})
        for name, ana in analyses.items():
            assert ana.wait_exit(timeout=300) == 0, f'analyze_bag failed:\n{ana.text()}'
            result[name].metrics.update(
                json.loads((root / name / 'analysis' / 'metrics.json').read_text()))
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


# --- the timeline -----------------------------------------------------------------------------


def timeline_scenario() -> Scenario:
    return load_scenario(Path(__file__).resolve().parents[1] / 'config' / 'scenarios'
                         / f'{TIMELINE}.yaml')


def timeline_run(runs: dict[str, Run]) -> tuple[Run, Any]:
    run = runs[TIMELINE]
    assert run.code == 0, f'run_graph.sh ({TIMELINE}) exited {run.code}:\n{run.text[-3000:]}'
    return run, read_bag(run.out / 'bag')


def test_timeline_lockstep_graph_equals_offline_simulation(runs: dict[str, Run]) -> None:
    run, _ = timeline_run(runs)
    for log in (run.out / 'logs').glob('*.log'):
        assert 'Traceback' not in log.read_text(), f'{log.name}:\n{log.read_text()}'
    sc, steps, diff = lockstep_vs_offline(run.out)
    res = simulate(sc)
    print(f'\n[programs:timeline] lockstep vs offline: {steps} steps, max |q_graph - '
          f'q_offline| = {diff:.3e} rad (offline: motion {res.motion_start:.2f} - '
          f'{res.motion_end:.2f} s)')
    assert steps >= (res.motion_end - res.motion_start) * sc.sim.rate_hz
    assert diff <= EQUALITY


def planner_alone(sc: Scenario, events: int, stamps_ns: np.ndarray, q0: np.ndarray) -> Any:
    """The lockstep planner of the scenario with its first ``events`` events only, fed joint
    states at the stamps (its first one the timeline's origin): its desired samples by
    stamp."""
    from dataclasses import replace

    from ur10_planner.runtime import PlannerRuntime
    cfg = replace(sc.planner, lockstep=True, exit_when_done=False, wait_for_subscribers=0,
                  timeline=sc.planner.timeline[:events])
    rt = PlannerRuntime(cfg)
    out = {}
    for k, stamp in enumerate(stamps_ns.tolist()):
        for s in rt.on_joint_state(stamp, q0 if k == 0 else None, stamp).samples:
            out[s.stamp_ns] = s
    return out


def test_timeline_events_act_on_the_desired_motion(runs: dict[str, Run]) -> None:
    _, bag = timeline_run(runs)
    sc = timeline_scenario()
    events = sc.planner.timeline
    # The timeline's origin: the parameter goal starts start_delay after it (on the 10 ms
    # grid, as every event here).
    t0 = bag.path_starts_ns[0] - int(sc.planner.start_delay * 1e9)
    at = {e.index: t0 + int(e.t * 1e9) for e in events}  # due (ns)
    speed = np.linalg.norm(bag.tw[:, :3], axis=1)
    dt = 1.0 / sc.planner.rate_hz
    # 1: half speed. The line cruises at its 0.2 m/s limit, scaled to 0.1 m/s once the
    # rate has ramped down (0.5 s later) and until the replace.
    half = (bag.tw_ns >= at[1] + 500_000_000) & (bag.tw_ns < at[2])
    assert half.sum() >= 40
    np.testing.assert_allclose(speed[half], 0.1, atol=1e-9)
    # 2: the replace. Up to and including its tick the desired samples are the old motion's
    # (the same planner without events 2..), to 1e-9; then no step in the desired twist nor
    # in its rate of change larger than the path's own elsewhere.
    (send,) = [e for e in events if e.kind == 'send' and e.mode == 'replace' and e.index == 2]
    # Fed from the graph's timeline origin on the sim's step grid (the arm holds its start
    # until the parameter goal; the bag may lack early joint states on a loaded machine).
    step_ns = int(round(1e9 / sc.sim.rate_hz))
    old = planner_alone(sc, [e.index for e in events].index(send.index),
                        np.arange(t0, int(bag.js_ns[-1]), step_ns), bag.js_q[0])
    k_r = int(np.searchsorted(bag.tw_ns, at[send.index]))
    assert bag.tw_ns[k_r] == at[send.index]
    des_at = {int(t): k for k, t in enumerate(bag.des_ns.tolist())}
    for k in range(k_r - 50, k_r + 1):
        ref = old[int(bag.tw_ns[k])]
        np.testing.assert_allclose(bag.tw[k], ref.twist, atol=1e-9)
        np.testing.assert_allclose(bag.des_p[des_at[int(bag.tw_ns[k])]], ref.T_base_tool[:3, 3],
                                   atol=1e-9)
    acc = np.diff(bag.tw[:, :3], axis=0) / dt
    jerk = np.linalg.norm(np.diff(acc, axis=0), axis=1) / dt
    around = jerk[k_r - 2:k_r + 2]
    assert float(np.max(speed[k_r - 1:k_r + 2])) > 0.09  # it was moving at the takeover
    assert np.max(around) <= np.max(np.delete(jerk, np.s_[k_r - 5:k_r + 5])) + 1e-9
    # 5: the cancel stops on the path of the queued motion (4), short of its target, at rest.
    k_c = int(np.searchsorted(bag.tw_ns, at[5]))
    rest = k_c + int(np.argmax(speed[k_c:] < 1e-12))
    assert rest > k_c + 5 and speed[k_c] > 0.05
    stopping = [bag.des_p[des_at[int(t)]] for t in bag.tw_ns[k_c:rest + 1].tolist()]
    a, b = stopping[0], np.array(events[[e.index for e in events].index(4)].program
                                 .motions[0].position)
    line = (b - a) / np.linalg.norm(b - a)
    for p in stopping:
        d = p - a
        assert np.linalg.norm(d - (d @ line) * line) < 1e-9
    assert 0.0 < (stopping[-1] - a) @ line < np.linalg.norm(b - a) - 0.01
    # 6: the last goal, reached by the arm within 1e-6 m / rad after settling.
    home = events[-1].program.motions[0]
    T = forward_kinematics(bag.js_q[-1], sc.model)
    R_goal = rotation_from_quaternion(home.orientation_xyzw)
    final_p = float(np.linalg.norm(T[:3, 3] - home.position))
    final_o = float(np.linalg.norm(orientation_error(R_goal, T[:3, :3])))
    print(f'\n[programs:timeline] half speed {speed[half].mean():.6f} m/s; replace at '
          f'{(at[2] - t0) * 1e-9:.2f} s, jerk around it {np.max(around):.3f} m/s^3 (largest '
          f'elsewhere {np.max(jerk):.3f}); cancel stopped {(rest - k_c) * dt:.2f} s later; '
          f'final {final_p:.2e} m, {final_o:.2e} rad')
    assert final_p <= 1e-6 and final_o <= 1e-6

"""Faults in the deterministic lockstep mode: the planner and the controller killed mid-motion.

In lockstep, sim_node advances one step only when the controller has answered the latest joint
state (or after ``lockstep_timeout`` wall seconds without an answer), so time itself stops
while a node is down. These tests check, from the recorded bag and in sim time (message
stamps, exact), that a fault does not break that clock or make anything unsafe:

1. planner_node SIGKILLed 3 s (wall) into the motion X0 -> Xf: the controller waits
   ``lockstep_wait`` once, then holds the last desired pose carried along its twist to
   ``desired_timeout`` (status holding); the sim never needs its lockstep timeout. The planner
   is started again and moves on to Xf from where the arm is.
2. controller_node SIGKILLed 2 s into that motion: the sim steps on its lockstep timeout
   (2 s here, 5 s by default) with the last command in force, and the arm stops exactly
   ``command_timeout`` of sim time (6 ms here, 3 steps) after that command, as it would in
   real time; the
   controller is started again after the arm stopped; until it is matched with the planner
   it holds every joint state up to ``lockstep_wait`` (0.5 s), so sim time almost stands
   still; then it ramps up (acceleration limit) and converges.

Up to the first fault the run equals the offline simulation (ur10_bringup.offline) to
1e-9 rad, as a run without faults does (test_end_to_end.py). Processes: installed
executables, one process group each (graph_harness.Processes), ROS domain
``ros_domain('lockstep_faults')``, localhost discovery; all stopped by process group id when
the fixture ends. The bag is read with ur10_analysis's reader: stamps are integer ns.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
import json
from pathlib import Path
import signal
import time

import graph_harness as gh
import numpy as np
import pytest

from ur10_bringup.offline import motion_start, simulate
from ur10_bringup.scenario import load_scenario
from ur10_controller import DEFAULT_MAX_JOINT_ACCELERATION, RAMP_MAX_DT
from ur10_kinematics import forward_kinematics, get_model

DOMAIN = gh.ros_domain('lockstep_faults')
RATE_HZ = 500.0  # report_4_3.yaml
DT_NS = 2_000_000
DESIRED_TIMEOUT = 0.1  # s, controller_node in report_4_3.yaml
COMMAND_TIMEOUT = 0.006  # s of sim time, set for sim_node here (3 steps; the scenario: 0.1)
LOCKSTEP_TIMEOUT = 2.0  # s (wall), set for sim_node here (default 5 s): well above the
# controller's lockstep_wait (0.5 s), so the sim steps without an answer only with no controller
VMAX = get_model('report').velocity_limits

LOCKSTEP = ('-p', 'use_sim_time:=true', '-p', 'lockstep:=true')
CONTROLLER = LOCKSTEP
PLANNER = (*LOCKSTEP, '-p', 'planner_node:exit_when_done:=false',
           '-p', 'planner_node:wait_for_subscribers:=2')


@dataclass
class Run:
    out: Path
    graph: gh.Processes
    events: dict[str, float]  # wall times, s
    bag: gh.Bag


@pytest.fixture(scope='module')
def run(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Run]:
    out = tmp_path_factory.mktemp('lockstep_faults')
    ev: dict[str, float] = {}
    t0 = time.monotonic()
    with gh.Processes(out, gh.ros_env(DOMAIN)) as g:
        g.nice = []  # lockstep is not real time: no priorities (as run_graph.sh --lockstep)
        # The recorder on wall time: its log times say when (wall) things happened.
        recorder = g.node('recorder_node', '-p', f'output_dir:={out / "bag"}',
                          '-p', 'queue_depth:=20000')
        recorder.wait_log('recording')
        sim = g.node('sim_node', '-p', 'lockstep:=true',
                     '-p', f'sim_node:lockstep_timeout:={LOCKSTEP_TIMEOUT}',
                     '-p', f'sim_node:command_timeout:={COMMAND_TIMEOUT}')
        recorder.wait_log('first message on /joint_states', alive=[sim])
        controller = g.node('controller_node', *CONTROLLER)
        recorder.wait_log('first message on /forward_velocity_controller/commands',
                          alive=[controller])
        planner = g.node('planner_node', *PLANNER)
        # Faults at given sim times (the joint states' stamps, read by a probe): the same
        # moments of the motion however fast this machine runs the loop.
        probe = gh.JointStateProbe(DOMAIN)
        try:
            ev['moving_1'] = planner.wait_log('moving to', timeout=40.0)
            wait_sim_time(probe, 3.0, [sim, controller, planner])
            ev['planner_kill'] = planner.signal_and_wait(signal.SIGKILL)
            wait_sim_time(probe, 3.0, [sim, controller])
            planner = g.node('planner_node', *PLANNER)
            ev['planner_restart'] = planner.started
            ev['moving_2'] = planner.wait_log('moving to', timeout=40.0)
            wait_sim_time(probe, 2.0, [sim, controller, planner])
        finally:
            probe.close()
        ev['controller_kill'] = controller.signal_and_wait(signal.SIGKILL)
        # The sim steps on its lockstep timeout until the command times out (3 steps).
        ev['sim_stopped'] = sim.wait_log('arm stopped', timeout=30.0)
        time.sleep(0.5)
        controller = g.node('controller_node', *CONTROLLER)
        ev['controller_restart'] = controller.started
        ev['motion_done'] = planner.wait_log('motion done', timeout=90.0)
        probe = gh.JointStateProbe(DOMAIN)
        try:
            wait_sim_time(probe, 7.0, [sim, controller, planner])  # settling
        finally:
            probe.close()
        for p in (planner, controller, sim, recorder):
            p.signal_and_wait(signal.SIGINT)
    (out / 'events.json').write_text(json.dumps(ev, indent=1))
    bag = gh.read_bag(out / 'bag')
    print(f'\n[lockstep faults] run {time.monotonic() - t0:.1f} s; events (wall s after the '
          f'first motion): ' + ', '.join(f'{k} {v - ev["moving_1"]:+.2f}' for k, v in ev.items()))
    yield Run(out, g, ev, bag)


def wait_sim_time(probe: gh.JointStateProbe, seconds: float, alive: list[gh.Proc],
                  timeout: float = 60.0) -> None:
    """Wait until the sim time (joint_states stamps) has advanced by ``seconds``."""
    probe.wait_for_messages(1)
    start = probe.stamp()
    gh.wait_until(lambda: probe.stamp() >= start + seconds, timeout,
               f'sim time {start + seconds:.3f} s (stuck at {probe.stamp():.3f} s?)', alive,
               period=0.02)


def sim_diagnostics(b: gh.Bag, key: str) -> list[tuple[float, float]]:
    """(log time, value) of one value of sim_node's /diagnostics."""
    return [(t, float(v[key])) for t, _, _, v in b.status('sim_node') if key in v]


def killed_controller_last_answer(r: Run) -> float:
    """Stamp (s) of the last joint state the killed controller answered (nothing answers
    until the new one starts; the recorder may log seconds late in lockstep)."""
    b, ev = r.bag, r.events
    return float(b.err_t[b.err_log < ev['controller_restart']].max())


def test_every_node_exited_as_planned(run: Run) -> None:
    procs = run.graph.procs
    codes = {f'{p.name}@{p.started - run.events["moving_1"]:+.1f}s': p.code for p in procs}
    print(f'\n[lockstep faults] exit codes: {codes}')
    first = {name: next(p for p in procs if p.name == name)
             for name in ('planner_node', 'controller_node')}
    for p in procs:
        killed = p is first.get(p.name)
        assert p.code == (-signal.SIGKILL if killed else 0), (p.name, p.code, p.text()[-2000:])
    assert len(procs) == 6


def test_sim_time_advances_one_period_per_step(run: Run) -> None:
    # The sim re-offers the start state (same stamp) until a command comes; after that, every
    # joint state is one step later than the one before, through both faults.
    stamps = np.unique(run.bag.js_ns)
    steps = np.diff(stamps)
    print(f'\n[lockstep faults] {len(stamps)} sim steps ({len(stamps) / RATE_HZ:.2f} s of sim '
          f'time), all {DT_NS / 1e6:g} ms apart: {bool(np.all(steps == DT_NS))}')
    assert len(stamps) > 5000
    assert np.all(steps == DT_NS)
    counts = np.unique(run.bag.js_ns, return_counts=True)[1]
    assert np.all(counts[1:] == 1), 'a step was published twice'


def test_run_equals_offline_until_the_first_fault(run: Run) -> None:
    b, ev = run.bag, run.events
    first_planner = b.des_log < ev['planner_restart']
    last_sample = int(b.des_ns[first_planner].max())  # the killed planner's last sample
    path_start = b.path_starts_ns[0]  # the first plan's (log order: the killed planner's)
    scenario = load_scenario(gh.SCENARIO)
    # Offline step k is at k dt, the motion starting at start_delay; in the graph the motion
    # starts at the first plan's first stamp. Compare up to the last sample of that planner
    # (the next joint state already waited for a sample that never came).
    stamps = b.js_ns
    k = gh.offline_steps(stamps, path_start, RATE_HZ, int(round(motion_start(scenario) * RATE_HZ)))
    use = (k >= 0) & (stamps <= last_sample)
    res = simulate(scenario, total_time=(int(k[use].max()) + 1) / RATE_HZ)
    diff = float(np.abs(b.js_q[use] - res.q[k[use]]).max())
    moving = float(np.abs(b.js_q[use][-1] - b.js_q[use][0]).max())
    print(f'\n[lockstep faults] before the planner kill: {int(use.sum())} steps equal the '
          f'offline simulation to {diff:.2e} rad (the arm moved up to {moving:.3f} rad)')
    assert int(use.sum()) > 500 and moving > 0.05
    assert diff <= 1e-9


def test_planner_kill_controller_holds_without_lockstep_timeouts(run: Run) -> None:
    b, ev = run.bag, run.events
    first_planner = b.des_log < ev['planner_restart']
    s_last = float(b.des_t[first_planner].max())  # the last sample in the bag ...
    # ... not necessarily the last one the controller got: in lockstep the recorder lags
    # behind the loop, and what a SIGKILLed planner had sent but the recorder had not yet
    # received dies with it. So the hold pose is checked against the path itself: a sample
    # carried along its twist stays on the straight line X0 -> Xf.
    scenario = load_scenario(gh.SCENARIO)
    p0, p1 = scenario.T_base_start[:3, 3], scenario.T_base_goal[:3, 3]
    axis = (p1 - p0) / np.linalg.norm(p1 - p0)
    s_back = float(b.des_t[~first_planner].min())  # the restarted planner's first sample
    window = (b.js_t > s_last) & (b.js_t < s_back)
    p = forward_kinematics(b.js_q[window], gh.SCENARIO_MODEL)[:, :3, 3]
    off_line = np.linalg.norm(np.cross(p - p0, axis), axis=1)
    along = (p - p0) @ axis
    qd = np.abs(b.js_qd[window]).max(axis=1)
    status = [s for t, s, _, _ in b.status('controller_node')
              if ev['planner_kill'] <= t <= ev['planner_restart']]
    # The sim's count (on /diagnostics once a second, wall time): its last report before the
    # kill and its first after the restart.
    timeouts = sim_diagnostics(b, 'lockstep_timeouts')
    during = ([v for t, v in timeouts if t <= ev['planner_kill']][-1:]
              + [v for t, v in timeouts if t >= ev['planner_restart']][:1])
    i_last = int(np.flatnonzero(first_planner)[np.argmax(b.des_t[first_planner])])
    p_last = b.des_p[i_last]
    near = np.flatnonzero(b.tw_ns == b.des_ns[i_last])  # the twist of that sample's stamp
    carry = float(np.linalg.norm(b.tw[near[0], :3])) * DESIRED_TIMEOUT if len(near) else np.nan
    print(f'\n[lockstep faults] planner SIGKILL: last sample in the bag at sim t {s_last:.3f} s; '
          f'the arm rested {(along[-1] - (p_last - p0) @ axis) * 1e3:.1f} mm further along the '
          f'path (the hold carries the last sample desired_timeout along its twist: '
          f'{carry * 1e3:.1f} mm; the rest: samples the recorder did not get before the kill), '
          f'{off_line[-1] * 1e3:.3f} mm off the line, |q_dot| {qd[-1]:.1e} rad/s at the '
          f"restarted planner's first sample ({int(window.sum())} steps later); controller "
          f'statuses {sorted(set(status))}; sim lockstep timeouts while the planner was down: '
          f'{during[0] if during else "-"} -> {during[-1] if during else "-"}')
    assert 'holding' in status
    # The controller waits lockstep_wait once for the sample that does not come, then holds:
    # the sim did not have to step without an answer meanwhile.
    assert len(during) == 2 and during[-1] == during[0]
    assert int(window.sum()) > 500
    # At rest, on the path, between the last recorded sample and the goal.
    assert qd[-1] < 1e-2 and off_line[-1] < 1e-3
    assert (p_last - p0) @ axis - 1e-3 <= along[-1] <= np.linalg.norm(p1 - p0)
    # Feedback only: in the second half of the hold the arm does not drift off the path.
    half = len(off_line) // 2
    assert off_line[half:].max() <= off_line[half] + 1e-6


def test_controller_kill_stops_the_arm_after_the_command_timeout_in_sim_time(run: Run) -> None:
    b, ev = run.bag, run.events
    # The killed controller's last answer in the bag (its very last ones may be missing: the
    # recorder lags in lockstep, and a SIGKILLed writer's backlog dies with it). The sim's
    # own joint states are complete: they show the last command it got, held (zero-order
    # hold) for command_timeout of sim time, then exactly zero.
    t_a = killed_controller_last_answer(run)
    t_resume = restart_resumes_at(run)
    window = (b.js_t > t_a) & (b.js_t < t_resume)
    ts, qd = b.js_t[window], b.js_qd[window]
    zero = np.all(qd == 0.0, axis=1)
    i_z = int(np.argmax(zero))
    changes = np.flatnonzero(np.any(np.diff(qd[:i_z], axis=0) != 0.0, axis=1))
    c = int(changes[-1]) + 1 if len(changes) else 0  # start of the last command's block
    t_cmd = ts[c] - DT_NS * 1e-9  # the sim time the last command arrived (its step began)
    # The last step that moved the arm ends at t_cmd + command_timeout (a step crossing the
    # timeout integrates only up to it and reports zero velocity).
    q = b.js_q[window]
    # (more than rounding: the step that starts at the timeout may integrate ~1e-17 s)
    moved = np.flatnonzero(np.any(np.abs(np.diff(q, axis=0)) > 1e-12, axis=1))
    held = ts[int(moved[-1]) + 1] - t_cmd
    lost = int(round((ts[c] - t_a) / (DT_NS * 1e-9))) - 1
    timeouts = [v for tt, v in sim_diagnostics(b, 'lockstep_timeouts')
                if ev['controller_kill'] < tt < ev['controller_restart']]
    log_after = b.js_log[window][c:]
    print(f'\n[lockstep faults] controller SIGKILL: the last command reached the sim for its '
          f'step at sim t {t_cmd:.3f} s ({lost} answers after the last one in '
          f'the bag were lost with the killed writer); the arm moved with it for {held * 1e3:.1f} '
          f'ms of sim time (command_timeout {COMMAND_TIMEOUT * 1e3:.0f} ms), then zero velocity; '
          f'{int(window.sum()) - c} steps in {log_after[-1] - log_after[0]:.1f} s of wall time '
          f'on the lockstep timeout; sim lockstep_timeouts {timeouts[-1:] if timeouts else "-"}')
    assert zero[i_z] and np.all(zero[i_z:]), 'the arm moved again before the new controller'
    assert abs(held - COMMAND_TIMEOUT) < 1e-6
    assert np.abs(qd[c]).max() > 0.05, 'the arm was not moving at the kill'
    assert 0 <= lost < 100
    # Every step after the last command was taken on the sim's lockstep timeout (its count
    # on /diagnostics, once a second, lags behind).
    assert int(window.sum()) - c >= COMMAND_TIMEOUT * RATE_HZ
    assert timeouts and timeouts[-1] >= 1


def restart_resumes_at(r: Run) -> float:
    """Stamp (s) of the first joint state moved by the restarted controller's commands.

    Read from the sim's joint states (complete), not from the controller's topics: the
    recorder needs a moment to discover a restarted node, and lockstep does not wait for it,
    so the first answers of the new controller may be missing from the bag.
    """
    b = r.bag
    t_a = killed_controller_last_answer(r)
    after = b.js_t > t_a
    stopped = after & np.all(b.js_qd == 0.0, axis=1)
    i_stop = int(np.flatnonzero(stopped)[0])
    again = np.flatnonzero(np.any(b.js_qd[i_stop:] != 0.0, axis=1))
    return float(b.js_t[i_stop + int(again[0])])


def test_restarted_controller_ramps_and_converges(run: Run) -> None:
    b, ev = run.bag, run.events
    new = b.err_log > ev['controller_restart']
    answered = b.err_t[new]
    t_resume = restart_resumes_at(run)
    # The commands as the sim applied them (its joint_states velocity of the next step).
    applied = b.js_qd[b.js_t >= t_resume - DT_NS * 1e-9]
    steps = np.abs(np.diff(applied, axis=0)).max(axis=1)
    recorded = b.cmd[b.cmd_log > ev['controller_restart']]
    k0 = int(np.argmax(np.any(recorded != 0.0, axis=1)))
    zeros_first = k0  # 'no desired pose yet': zero commands until the planner is matched
    bound = DEFAULT_MAX_JOINT_ACCELERATION * min(DT_NS * 1e-9, RAMP_MAX_DT)
    cmds = recorded[k0:]
    t, ep, eo = gh.fk_tracking_error(b, t_resume, float(b.js_t.max()))
    # Every later step of the sim was caused by an answer: its lockstep timeouts stop rising
    # once the new controller has its desired input.
    timeouts = sim_diagnostics(b, 'lockstep_timeouts')
    t_first_answer = float(b.err_log[new].min())
    settled = [v for tt, v in timeouts if tt > t_first_answer + 1.0]
    last_2s = t >= t[-1] - 2.0
    print(f'\n[lockstep faults] restarted controller: moves the arm again from sim t '
          f'{t_resume:.3f} s; {zeros_first} zero commands recorded before its first eq 52 answer '
          f'in the bag; '
          f'{len(answered)} answers; largest change of the applied command from one step to the '
          f'next {steps.max():.4f} rad/s (bound {bound:.4f}); error at its first answer '
          f'{ep[0] * 1e3:.2f} mm, max {ep.max() * 1e3:.2f} mm, final {ep[-1]:.2e} m / '
          f'{eo[-1]:.2e} rad; sim lockstep timeouts from 1 s after its first answer: '
          f'{settled[0] if settled else "-"} -> {settled[-1] if settled else "-"}')
    assert settled and settled[-1] == settled[0], 'the sim stepped without an answer'
    assert steps.max() <= bound * (1 + 1e-9)
    assert np.all(np.abs(cmds) <= VMAX)
    # Converging: feedback (Kp = 0.5 1/s) removes the error accumulated while the controller
    # was down; at the end it is small and still falling.
    assert ep[-1] < 1e-4 and eo[-1] < 1e-4
    assert np.all(np.diff(ep[last_2s]) <= 1e-12)

"""The real-time graph at 1 kHz with a busy process on one core: what must hold under load.

The issue: "1 kHz rates; a second process busy on one core while the graph runs: report the
degradation (latency, missed cycles, tracking error) instead of hiding it."

One module fixture runs the installed ``run_graph.sh`` with scenario report_4_3_1khz (sim and
planner at 1000 Hz; Kp = Ko = GAIN, four times the report's Kp, so that it settles sooner) in
REAL TIME (not lockstep), ROS domain ``ros_domain('load')``, settle time 3 s, while a
``python3 -c 'while True: pass'`` started here (pinned to core 0 with taskset when it exists)
keeps one core busy; both are started by graph_harness.Processes and stopped by their process
group id when the fixture ends. The bag is then read back with
ur10_analysis's reader (exact integer ns stamps, and the metrics) and the tests assert what
must hold however late the processes are (safety, not timing):

* every command is finite and within the joint speed limits;
* the sim never moved on invalid or stale data: every velocity it reports is a recorded
  command, it moved exactly by its reported velocity times the elapsed time, it stood still
  while reporting zero velocity, and it never held one command longer than its
  command_timeout (a run of joint states showing one command starts after the sim received
  it, so its length is a lower bound of the command's age at the sim);
* the arm converges after the motion (final FK tracking error);
* the bag is complete: the recorder wrote what it says, no answered joint state and no
  command of the controller's / sim's / planner's own counts is missing, whenever the
  machine keeps up with the graph (an expected failure, with the numbers, where it does not).

The degradation (answer latency p50 / p99, missed cycles, sim cycles run vs expected, the
largest tracking error during the motion, ...) is printed (``pytest -s``) and written to
``load_test.json`` in the pytest tmp dir (benchmarks/bench_load.py measures it properly,
side by side and repeated). There is no
assertion on latency or on missed cycles: the machine is shared.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
import json
import math
import os
from pathlib import Path
import re
import shutil
import signal
import sys
import time
from typing import Any

from graph_harness import (
    Bag,
    cpu_seconds,
    Processes,
    read_bag,
    ros_domain,
    ros_env,
    SCENARIOS,
    stiff_scenario,
)
import numpy as np
import pytest

from ur10_analysis.metrics import compute_metrics
from ur10_kinematics import forward_kinematics, get_model, rotation_vector_from_rotation
from ur10_ros.topics import status_node_name

SCENARIO = SCENARIOS / 'report_4_3_1khz.yaml'
DOMAIN = ros_domain('load')
RATE_HZ = 1000.0  # sim_node and planner_node in report_4_3_1khz.yaml
COMMAND_TIMEOUT = 0.1  # s, sim_node in report_4_3_1khz.yaml
GAIN = 2.0  # 1/s, the controller's Kp and Ko here
SETTLE = 3.0  # s after the planner's 1 s hold: |ep| ~ exp(-GAIN t), 0.1 m -> < 0.04 mm
MODEL = 'ur'  # report_4_3_1khz.yaml: joint states in UR's convention
VMAX = get_model(MODEL).velocity_limits  # rad/s
FINAL_POSITION_ERROR = 2e-3  # m, |ep| at the end (about 0.05 mm on an idle machine)
FINAL_ORIENTATION_ERROR = 5e-3  # rad, |eo| at the end
KINEMATIC_TOLERANCE = 1e-12  # rad: q_i - q_(i-1) = qd_i * dt_i up to float rounding
COUNTER_TOLERANCE = 20  # messages: a counter is read at its /diagnostics, others in flight
KEEPS_UP = 0.9  # sim cycles run / expected: below it the machine does not keep up with the graph
WRITTEN = re.compile(r'^\s+(/\S+): (\d+)$')


@dataclass
class Run:
    out: Path
    stderr: str
    wall_s: float
    busy_cpu_s: float
    busy_alive_at_end: bool
    bag: Bag
    metrics: dict[str, Any]
    degradation: dict[str, Any]


def status_rows(bag: Bag, node: str) -> list[tuple[int, dict[str, str]]]:
    """(log time ns, values) of the /diagnostics statuses of the node named ``node`` (any
    namespace)."""
    return [(d.t_log_ns, d.values) for d in bag.data.diagnostics
            if status_node_name(d.name) == node]


def topic_log_ns(bag: Bag, topic: str) -> np.ndarray:
    """Receive times (ns) of a topic of the bag (resolved name); empty if absent."""
    return next((t.t_log_ns for t in bag.data.topics.values() if t.name == topic),
                np.zeros(0, dtype=np.int64))


def missing_against(rows: list[tuple[int, dict[str, str]]], key: str, log_ns: np.ndarray
                    ) -> int | None:
    """Messages a node counted (counter ``key`` of its /diagnostics) that the bag lacks.

    Counted between the node's first status after the bag's first message of the topic
    (what was sent before the recorder discovered the publisher is not a drop) and its last
    status; messages in flight at either status make it off by a few.
    """
    rows = [(t, int(v[key])) for t, v in rows if key in v]
    if len(log_ns) == 0:
        return rows[-1][1] if rows else None
    rows = [(t, n) for t, n in rows if t > log_ns.min()]
    if len(rows) < 2:
        return None
    (t0, n0), (t1, n1) = rows[0], rows[-1]
    return (n1 - n0) - int(np.sum((log_ns > t0) & (log_ns <= t1)))


def command_runs(bag: Bag) -> list[tuple[float, int]]:
    """Runs of consecutive joint states with one same non-zero velocity: (length s, copies of
    that velocity among the recorded commands)."""
    copies = Counter(row.tobytes() for row in bag.cmd)
    out, i, n = [], 0, len(bag.js_qd)
    while i < n:
        j = i
        while j + 1 < n and np.array_equal(bag.js_qd[j + 1], bag.js_qd[i]):
            j += 1
        if np.any(bag.js_qd[i] != 0.0):
            out.append(((bag.js_ns[j] - bag.js_ns[i]) * 1e-9, copies[bag.js_qd[i].tobytes()]))
        i = j + 1
    return out


def log_spans(bag: Bag) -> str:
    """Per loop topic: count and first / last receive time (s after the bag's first message),
    and the recorder's stop line: what a failure needs to tell a lost stretch from a late one."""
    t0 = bag.first_log_ns
    series = {'joint_states': bag.js_log_ns, 'commands': bag.cmd_log_ns,
              'controller_state': bag.err_log_ns, 'desired_pose': bag.des_log_ns}
    parts = [f'{name} {len(t)} in [{(t.min() - t0) * 1e-9:.2f}, {(t.max() - t0) * 1e-9:.2f}] s'
             if len(t) else f'{name} none' for name, t in series.items()]
    return '; '.join(parts)


def motion_window(desired_t: np.ndarray, desired_p: np.ndarray) -> tuple[float, float]:
    """First and last stamp (s since the bag's t0) at which the desired position changes."""
    idx = np.flatnonzero(np.linalg.norm(np.diff(desired_p, axis=0), axis=1) > 0.0)
    assert len(idx), 'the desired pose never moved'
    return float(desired_t[idx[0]]), float(desired_t[idx[-1] + 1])


def final_error_to_plan_end(bag: Bag) -> dict[str, float]:
    """|ep| (mm) and |eo| (rotation angle, mrad) of the last joint state's TCP (forward
    kinematics) against the last planned_path's end pose, base frame.

    The plan's end, not the last recorded desired pose: the plan is latched and recorded
    whole, while a desired pose missing from the bag (test_bag_is_complete) would make a
    converged arm look off.
    """
    plan = bag.data.planned_path
    assert plan is not None and len(plan.p), 'no planned_path in the bag'
    T = forward_kinematics(bag.js_q[-1], MODEL)
    angle = np.linalg.norm(rotation_vector_from_rotation(plan.R[-1] @ T[:3, :3].T))
    return {'final_ep_mm': float(np.linalg.norm(plan.p[-1] - T[:3, 3])) * 1e3,
            'final_eo_mrad': float(angle) * 1e3}


def degradation_numbers(bag: Bag, metrics: Any, wall_s: float, busy_cpu_s: float
                        ) -> dict[str, Any]:
    """The numbers this module reports (no assertion on them)."""
    v = metrics.values
    recorder_lag_ms = (bag.js_log_ns - bag.js_ns) * 1e-6
    # Each controller_state joined on its stamp with the joint state it answers.
    i_js = np.minimum(np.searchsorted(bag.js_ns, bag.err_ns), len(bag.js_ns) - 1)
    joined = bag.js_ns[i_js] == bag.err_ns
    net_ms = (bag.err_log_ns[joined] - bag.js_log_ns[i_js[joined]]) * 1e-6
    ans = v['joint_states_answered']
    err = metrics.error_fk
    assert err is not None and metrics.desired is not None
    t0, t1 = motion_window(metrics.desired.t, metrics.desired.p)
    during = (err.t >= t0) & (err.t <= t1)
    stamps = np.unique(np.concatenate([bag.js_ns, bag.err_ns]))
    span = (stamps[-1] - stamps[0]) * 1e-9
    runs = command_runs(bag)
    return {
        'latency_p50_ms': ans['latency_ms']['p50'], 'latency_p99_ms': ans['latency_ms']['p99'],
        'latency_max_ms': ans['latency_ms']['max'],
        'latency_definition': 'controller_state receive time (recorder) - stamp of the joint '
                              'state it answers; includes the recorder lag',
        'recorder_lag_p99_ms': float(np.percentile(recorder_lag_ms, 99)),
        'net_latency_p99_ms': float(np.percentile(net_ms, 99)),
        'net_latency_definition': 'controller_state receive time - receive time of the joint '
                                  'state it answers (both by the recorder)',
        'answered_exactly_one': ans['exactly_one'], 'missed_cycles': ans['missing'],
        'answered_window_joint_states': ans['joint_states'],
        'sim_cycles': int(len(stamps)), 'sim_cycles_expected': int(round(RATE_HZ * span)) + 1,
        'js_max_interval_ms': float(np.max(np.diff(bag.js_ns))) * 1e-6,
        'max_ep_motion_mm': float(np.max(err.position_norm[during])) * 1e3,
        'max_eo_motion_mrad': float(np.max(err.orientation_norm[during])) * 1e3,
        **final_error_to_plan_end(bag),
        'max_command_hold_ms': max((d for d, c in runs if c == 1), default=0.0) * 1e3,
        'wall_s': wall_s, 'busy_cpu_s': busy_cpu_s, 'load_average': os.getloadavg(),
    }


@pytest.fixture(scope='module')
def run(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Run]:
    out = tmp_path_factory.mktemp('load')
    busy_cmd = [sys.executable, '-c', 'while True: pass']
    pinned = shutil.which('taskset') is not None
    if pinned:
        busy_cmd = ['taskset', '-c', '0', *busy_cmd]
    with Processes(out / 'harness', ros_env(DOMAIN)) as procs:
        busy = procs.start('busy', busy_cmd)
        time.sleep(0.5)
        t0 = time.monotonic()
        scenario = stiff_scenario(SCENARIO, out / 'scenario.yaml', GAIN)
        graph = procs.run_graph('--scenario', str(scenario), '--output-dir', str(out / 'graph'),
                                '--settle-time', f'{SETTLE:g}', '--timeout', '120')
        code = graph.wait_exit(timeout=200)  # (else stopped: its trap stops every node)
        wall_s = time.monotonic() - t0
        alive = busy.alive()
        busy_cpu_s = cpu_seconds(busy.pid) if alive else float('nan')
        busy.stop(signal.SIGKILL)
    stderr = graph.text()
    assert code == 0, f'run_graph.sh failed ({code}):\n{stderr}'
    bag = read_bag(out / 'graph' / 'bag')
    data = bag.data
    m = compute_metrics(data)
    assert data.joint_states is not None and data.tracking_error is not None
    numbers = degradation_numbers(bag, m, wall_s, busy_cpu_s)
    numbers['condition'] = ('1000 Hz, real time, busy process '
                            + ('pinned to core 0' if pinned else 'not pinned (no taskset)'))
    # Answers to joint states the recorder could have had: from its first one on (one
    # publisher sends them in stamp order; those before it came before it matched the sim).
    recordable = bag.err_ns >= bag.js_ns.min()
    numbers['drops_joint_states'] = int(np.sum(~np.isin(bag.err_ns[recordable], bag.js_ns)))
    numbers['drops_commands_vs_controller'] = missing_against(
        status_rows(bag, 'controller_node'), 'cycles', bag.cmd_log_ns)
    numbers['drops_commands_vs_sim_accepted'] = missing_against(
        status_rows(bag, 'sim_node'), 'commands_accepted', bag.cmd_log_ns)
    print('\n[load] ' + json.dumps(numbers, indent=1))
    (out / 'load_test.json').write_text(json.dumps(numbers, indent=2))
    yield Run(out / 'graph', stderr, wall_s, busy_cpu_s, alive, bag, m.values, numbers)


def test_graph_ran_with_the_busy_process(run: Run) -> None:
    assert run.busy_alive_at_end, 'the busy process died during the run'
    assert run.busy_cpu_s > 0.0
    graph = json.loads((run.out / 'graph.json').read_text())
    assert set(graph['exit_codes'].values()) == {0}, graph
    assert graph['ros_domain_id'] == DOMAIN
    print(f'\n[load] busy process: {run.busy_cpu_s:.1f} CPU s during {run.wall_s:.1f} s')


def test_commands_finite_and_within_speed_limits(run: Run) -> None:
    b = run.bag
    assert b.data.commands is not None and b.data.commands.malformed == 0
    assert len(b.cmd) > 1000
    assert np.all(np.isfinite(b.cmd))
    ratio = np.max(np.abs(b.cmd) / VMAX, axis=0)
    print(f'\n[load] largest |command| / limit per joint: {np.round(ratio, 4).tolist()}')
    assert np.all(ratio <= 1.0), f'commands above the joint speed limits: {ratio}'
    assert np.all(np.abs(b.js_qd) <= VMAX), 'the sim reported a speed above the limits'
    sim = status_rows(b, 'sim_node')
    assert sim, 'no sim_node diagnostics in the bag'
    assert sim[-1][1]['commands_refused'] == '0'


def test_sim_moves_only_on_fresh_recorded_commands(run: Run) -> None:
    b = run.bag
    # 1. Every velocity the sim reports is a command the controller sent (or zero). A command
    #    the bag lacks explains one at most. The sim moves only on commands it accepted, so its
    #    own count of them bounds what the bag lacks (a recorder drop, see test_bag_is_complete);
    #    the counters are read at their statuses, with commands in flight on either side.
    recorded = {row.tobytes() for row in b.cmd}
    moving = np.any(b.js_qd != 0.0, axis=1)
    unexplained = {row.tobytes() for row in b.js_qd[moving]} - recorded
    dropped = max(0, run.degradation['drops_commands_vs_controller'] or 0,
                  run.degradation['drops_commands_vs_sim_accepted'] or 0)
    # 2. Kinematics: between consecutive cycles (dt <= 1.5 periods) the sim moved exactly by
    #    its reported velocity times dt, and not at all while it reported zero in both.
    dt = np.diff(b.js_ns) * 1e-9
    dq = np.diff(b.js_q, axis=0)
    close = dt <= 1.5 / RATE_HZ
    moved = np.any(b.js_qd[1:] != 0.0, axis=1)
    mismatch = np.max(np.abs(dq - b.js_qd[1:] * dt[:, None]), axis=1)
    bad_motion = close & moved & (mismatch > KINEMATIC_TOLERANCE)
    still = close & ~moved & np.all(b.js_qd[:-1] == 0.0, axis=1)
    moved_while_still = still & np.any(dq != 0.0, axis=1)
    # 3. Staleness: a command sent once is shown for at most command_timeout; one sent k
    #    times (the zero-error start) for at most k command_timeouts.
    runs = command_runs(b)
    once = [d for d, c in runs if c == 1]
    repeated_bad = [(d, c) for d, c in runs if c > 1 and d > c * COMMAND_TIMEOUT]
    longest = max(once, default=0.0)
    print(f'\n[load] {int(np.sum(close & moved))} moving and {int(np.sum(still))} standing '
          f'cycle pairs checked; largest |dq - qd dt| {np.max(mismatch[close & moved]):.2e} '
          f'rad; longest hold of one command {longest * 1e3:.1f} ms (timeout '
          f'{COMMAND_TIMEOUT * 1e3:.0f} ms); {len(unexplained)} velocities no recorded command '
          f'explains ({dropped} commands dropped)')
    assert len(unexplained) <= dropped + COUNTER_TOLERANCE, (
        'the sim moved with a velocity nobody commanded')
    assert int(np.sum(bad_motion)) <= run.degradation['drops_joint_states'], (
        f'the sim moved other than by its velocity: {np.flatnonzero(bad_motion)[:5]}')
    assert not moved_while_still.any(), 'the sim moved while reporting zero velocity'
    assert longest <= COMMAND_TIMEOUT + 1e-9, (
        f'the sim kept moving {longest:.3f} s on one command (timeout {COMMAND_TIMEOUT} s)')
    assert not repeated_bad, f'repeated command held too long: {repeated_bad[:3]}'


def test_arm_converges_after_the_motion(run: Run) -> None:
    n = run.degradation
    print(f'\n[load] max |ep| during the motion {n["max_ep_motion_mm"]:.3f} mm, final '
          f'{n["final_ep_mm"]:.4f} mm; max |eo| {n["max_eo_motion_mrad"]:.3f} mrad, final '
          f'{n["final_eo_mrad"]:.4f} mrad')
    assert n['final_ep_mm'] * 1e-3 <= FINAL_POSITION_ERROR, log_spans(run.bag)
    assert n['final_eo_mrad'] * 1e-3 <= FINAL_ORIENTATION_ERROR, log_spans(run.bag)
    assert n['final_ep_mm'] < n['max_ep_motion_mm']
    te = run.metrics['tracking_error']  # the controller's own view
    assert te['position_m']['final'] <= FINAL_POSITION_ERROR


def sim_rate_fraction(bag: Bag) -> float:
    """Cycles the sim ran between its first and last status (its own ``cycles`` counter) over
    RATE_HZ times the time between their stamps: how well the machine kept up, independent of
    what the recorder got or when it logged it."""
    rows = [(d.t_stamp_ns, int(d.values['cycles'])) for d in bag.data.diagnostics
            if status_node_name(d.name) == 'sim_node' and 'cycles' in d.values]
    assert len(rows) >= 2, 'fewer than two sim_node statuses in the bag'
    (t0, c0), (t1, c1) = rows[0], rows[-1]
    return (c1 - c0) / (RATE_HZ * (t1 - t0) * 1e-9)


def test_bag_is_complete(run: Run) -> None:
    """The bag holds every loop message, whenever the machine keeps up with the graph.

    The recorder wrote what it says and no joint state is in it twice. The loop topics are
    complete when the sim ran at least KEEPS_UP of its cycles (by its own counter): then no
    answered joint state and no message of the controller's / sim's / planner's own counts
    may be missing. A machine that runs the graph further behind its rates starves the recorder as
    well, and a Python recorder then loses messages there (a known limit, RELIABILITY.md,
    "Recording under load"): the test reports that as an expected failure with the numbers,
    not as a pass.
    """
    b = run.bag
    text = (run.out / 'logs' / 'recorder_node.log').read_text(errors='replace')
    written = {m.group(1): int(m.group(2)) for m in map(WRITTEN.match, text.splitlines()) if m}
    in_bag = dict(b.counts)
    assert written == in_bag, f'recorder wrote {written}, the bag holds {in_bag}'
    assert len(np.unique(b.js_ns)) == len(b.js_ns), 'duplicate joint_states stamps'
    missing = {
        'joint_states answered but not in the bag': run.degradation['drops_joint_states'],
        'commands vs controller cycles': run.degradation['drops_commands_vs_controller'],
        'commands vs sim accepted': run.degradation['drops_commands_vs_sim_accepted'],
        'desired_pose vs planner published': missing_against(
            status_rows(b, 'planner_node'), 'published', topic_log_ns(b, '/desired_pose')),
    }
    assert 'cycles' in status_rows(b, 'sim_node')[-1][1], 'sim_node reports no cycle count'
    missing['joint_states vs sim cycles'] = missing_against(
        status_rows(b, 'sim_node'), 'cycles', topic_log_ns(b, '/joint_states'))
    n = run.degradation
    kept_up = sim_rate_fraction(b)
    drained = re.search(r'recorded \d+ messages still queued at the stop', text)
    print(f'\n[load] missing from the bag: {missing}; joint_states {len(b.js_ns)}, sim cycles '
          f'seen {n["sim_cycles"]} of {n["sim_cycles_expected"]} expected (rate x span, '
          f'{kept_up:.0%}); recorder: {drained.group(0) if drained else "no backlog at the stop"}')
    for what, count in missing.items():
        assert count is not None, f'{what}: no counter in /diagnostics'
    lost = {what: count for what, count in missing.items()
            if count is not None and (count > COUNTER_TOLERANCE or (
                what.startswith('joint_states answered') and count > 0))}
    if lost and kept_up < KEEPS_UP:
        pytest.xfail(f'the graph ran at {kept_up:.0%} of its cycles and the bag lacks '
                     f'messages: {lost} ({log_spans(b)})')
    assert not lost, f'messages missing from the bag: {lost} ({log_spans(b)})'
    for what, count in missing.items():  # (a lagging recorder's late log times skew these)
        assert count >= -COUNTER_TOLERANCE, f'{what}: {count} messages ({missing})'


def test_degradation_is_reported(run: Run) -> None:
    n = run.degradation
    for key in ('latency_p50_ms', 'latency_p99_ms', 'missed_cycles', 'max_ep_motion_mm',
                'sim_cycles', 'sim_cycles_expected'):
        assert n[key] is not None and math.isfinite(n[key]), (key, n[key])
    assert 0 < n['sim_cycles'] <= n['sim_cycles_expected'] + 1
    assert 0.0 < n['answered_exactly_one'] <= 1.0
    saved = json.loads((run.out.parent / 'load_test.json').read_text())
    assert saved['missed_cycles'] == n['missed_cycles']

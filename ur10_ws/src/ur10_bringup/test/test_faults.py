"""Fault injection on the real node graph: nodes killed and restarted while the arm moves.

The issue: "Controller killed with SIGKILL mid-motion: the sim's velocity is zero within its
command timeout (measured from the bag); the controller restarted: it resumes tracking without
a jump. Planner killed: the controller holds the pose. Sim restarted: the controller waits and
resumes. Recorder killed: salvage recovers the bag up to about the last second."

One module fixture starts the installed executables (sim_node, controller_node, planner_node
with ``exit_when_done:=false``, recorder_node) with the scenario file report_4_3.yaml, each in
a process group of its own (graph_harness.Processes; ROS domain ``ros_domain('faults')``,
discovery on localhost only), and performs the faults in sequence on that one graph, in real
time:

1. planner_node SIGKILLed 3 s into the motion X0 -> Xf; the controller holds; 5 s later, or
   once the arm is at rest under control if that is later, the planner is started again (it
   starts from the actual pose and moves on to Xf: motion 2);
2. controller_node SIGKILLed 3 s into motion 2 and started again once its DDS lease (3 s) is
   over, with gains 1.5 times the report's (RESTART_KP, RESTART_KO: it settles in two thirds
   of the time; the test asserts that it never saturates); it converges;
3. sim_node stopped with SIGINT, started again 1 s later at the last joint positions it
   published (read by a probe subscriber in this process);
4. the recorder is stopped with SIGINT (its bag is the measurement of 1-3); a second recorder
   records the still running graph for 3.5 s and is SIGKILLed; salvage_bag recovers its bag.

A restarted controller resumes without a velocity step: its acceleration limit
(max_joint_acceleration, 10 rad/s^2 by default) ramps the joints from rest (the sim stopped
them) to what eq 52 asks on the error accumulated meanwhile.

The tests then assert on the recorded bag (ur10_analysis's reader), printing the measured
numbers (``pytest -s``). The restarted controller's answers are read from its own
controller_state (graph_harness.controller_states): each is joined on its stamp with the
joint state it answers, the desired input it reports is checked against the bag's samples,
and its command is, to 1e-9 rad/s, eq 52 on that input, a step of the acceleration ramp
towards it, a ramp's start or a stop; the commands topic holds those commands in order.
Everything the fixture started is stopped when it ends (SIGINT to the process group, then
SIGTERM, SIGKILL), by process group id, nothing else.
"""

from __future__ import annotations

import bisect
from collections.abc import Iterator
from dataclasses import dataclass, field
import json
from pathlib import Path
import signal
import subprocess
import time
from typing import Any

from graph_harness import (
    Answers,
    Bag,
    block_in,
    controller_states,
    EXACT,
    EXES,
    fk_tracking_error,
    JointStateProbe,
    lease_s,
    Proc,
    Processes,
    read_bag,
    ros_domain,
    ros_env,
    SCENARIO,
    SCENARIO_MODEL,
    wait_until,
)
import numpy as np
import pytest
import yaml

from ur10_controller import ControllerConfig, RAMP_MAX_DT
from ur10_controller import (
    DEFAULT_MAX_JOINT_ACCELERATION as ACCELERATION,  # rad/s^2, report_4_3.yaml sets none
)
from ur10_controller.rate_limiter import RAMP_RESTART_GAP
from ur10_kinematics import forward_kinematics, geometric_jacobian, get_model, JOINT_NAMES

DOMAIN = ros_domain('faults')

RATE_HZ = 500.0
COMMAND_TIMEOUT = 0.1  # s, sim_node in report_4_3.yaml
DESIRED_TIMEOUT = 0.1  # s, controller_node in report_4_3.yaml
JS_TIMEOUT = 0.1  # s, controller_node's joint_state_timeout (its default)
RESTART_KP, RESTART_KO = 0.75, 1.5  # 1/s, the restarted controller's (report_4_3.yaml: 0.5, 1)
SCHEDULING_MARGIN = 0.05  # s
VMAX = get_model('report').velocity_limits  # rad/s
NS = 1_000_000_000

# Timeline (s)
KILL_AFTER_MOVING = 3.0  # the planner's 'moving to' line -> the SIGKILL
PLANNER_DOWN = 5.0  # the planner's SIGKILL -> its restart (the arm comes to rest)
REST_TIMEOUT = 10.0  # s after PLANNER_DOWN for the arm to come to rest, if it has not
CONTROLLER_SETTLE = 15.0  # the restarted controller's first motion -> the sim fault
SIM_DOWN = 1.0  # the sim's exit -> its restart
SIM_UP = 5.0  # the sim's restart -> the recorder's SIGINT
RECORD_BEFORE_KILL = 3.5  # the second recorder's first joint_states -> its SIGKILL


@dataclass
class Faults:
    out: Path
    graph: Processes
    events: dict[str, float]
    bag: Bag
    salvage_stdout: str
    salvage_code: int
    restart_q: np.ndarray  # rad, initial_positions of the restarted sim
    runtime: float
    cache: dict[str, object] = field(default_factory=dict)


@pytest.fixture(scope='module')
def faults(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Faults]:
    out = tmp_path_factory.mktemp('faults')
    ev: dict[str, float] = {}
    t_start = time.monotonic()
    with Processes(out, ros_env(DOMAIN)) as g:
        recorder = g.node('recorder_node', '-p', f'output_dir:={out / "bag"}')
        recorder.wait_log('recording')
        sim = g.node('sim_node')
        recorder.wait_log('first message on /joint_states', alive=[sim])
        controller = g.node('controller_node')
        recorder.wait_log('first message on /forward_velocity_controller/commands',
                          alive=[controller])
        # Node-qualified: a plain '-p name:=value' is a wildcard override, and ROS 2 lets the
        # params file's planner_node section win over wildcards (exit_when_done: true there).
        planner_args = ('-p', 'planner_node:exit_when_done:=false',
                        '-p', 'planner_node:wait_for_subscribers:=2')
        planner = g.node('planner_node', *planner_args)
        ev['moving_1'] = planner.wait_log('moving to', timeout=40.0)

        # 1. The planner dies mid-motion; the controller holds; the planner comes back.
        time.sleep(max(0.0, ev['moving_1'] + KILL_AFTER_MOVING - time.time()))
        ev['planner_kill'] = planner.signal_and_wait(signal.SIGKILL)
        # The planner comes back PLANNER_DOWN after the kill, or later if the arm is not at
        # rest under control by then (see held_at_rest): the controller can stall for seconds
        # after a reader's SIGKILL (RELIABILITY.md, "Not covered yet"), and the arm converges
        # to the held pose only after that.
        probe = JointStateProbe(DOMAIN)
        try:
            time.sleep(max(0.0, ev['planner_kill'] + PLANNER_DOWN - time.time()))
            wait_until(lambda: held_at_rest(probe.last), REST_TIMEOUT,
                       'the arm at rest at the held pose', alive=[controller, sim])
        finally:
            probe.close()
        planner = g.node('planner_node', *planner_args)
        ev['planner_restart'] = planner.started
        ev['moving_2'] = planner.wait_log('moving to', timeout=40.0)

        # 2. The controller dies mid-motion and is started again.
        time.sleep(max(0.0, ev['moving_2'] + KILL_AFTER_MOVING - time.time()))
        ev['controller_kill'] = controller.signal_and_wait(signal.SIGKILL)
        # Started again once the dead one's lease is over: before that the sim, which still
        # counts its writer, sees two commanders and ignores the commands (the immediate
        # restart is test_writers.py's case); this test follows the restarted one's tracking.
        time.sleep(lease_s() + 0.5)
        # It moves nothing before the recorder is matched (sim_node + recorder = 2): a new
        # process can be heard by one peer seconds before another, and the bag must hold its
        # first commands and tracking errors. It refuses joint states stamped more than
        # max_joint_state_age (0.5 s, its default) ago: its first ones can be a burst of 1-2 s
        # old ones (seen under load: sim_node's reliable writer resends its history to a
        # reader that it matched before the data reached it).
        controller = g.node('controller_node', '-p', 'controller_node:wait_for_subscribers:=2',
                            '-p', f'controller_node:kp:={[RESTART_KP] * 3}',
                            '-p', f'controller_node:ko:={[RESTART_KO] * 3}')
        ev['controller_restart'] = controller.started
        controller.wait_log('desired_timeout')  # constructed
        # Settling is counted from the restarted controller's first motion of the arm (its
        # discovery took 0.5-5.5 s): the sim's joint states show a velocity again.
        probe = JointStateProbe(DOMAIN)
        try:
            ev['controller_moves'] = wait_until_moving(probe, controller)
        finally:
            probe.close()
        ev['controller_subscribers'] = controller.wait_log(': controlling', timeout=1.0)
        time.sleep(max(0.0, ev['controller_moves'] + CONTROLLER_SETTLE - time.time()))
        assert planner.wait_log('motion done', timeout=1.0) > ev['moving_2']

        # 3. The sim stops (SIGINT) and starts again 1 s later where it was.
        probe = JointStateProbe(DOMAIN)
        try:
            probe.wait_for_messages(50)
            ev['sim_stop'] = sim.signal_and_wait(signal.SIGINT)
            time.sleep(0.3)  # whatever was in flight has arrived
            last = probe.last
        finally:
            probe.close()
        idx = [list(last.name).index(n) for n in JOINT_NAMES]
        restart_q = np.asarray(last.position, dtype=float)[idx]
        doc = yaml.safe_load(SCENARIO.read_text())
        sim_params = doc['sim_node']['ros__parameters']
        for key in list(sim_params):
            if key.startswith('initial_'):
                del sim_params[key]
        sim_params['initial_positions'] = [float(x) for x in last.position]
        restart_yaml = out / 'sim_restart.yaml'
        restart_yaml.write_text(yaml.safe_dump(doc, sort_keys=False))
        ev['sim_exit'] = time.time()
        time.sleep(SIM_DOWN)
        sim = g.node('sim_node', params=restart_yaml)
        ev['sim_restart'] = sim.started
        sim.wait_log('start q')
        time.sleep(SIM_UP)

        # 4. The main recorder stops cleanly; a second one is SIGKILLed after 5 s.
        ev['recorder_stop'] = recorder.signal_and_wait(signal.SIGINT)
        recorder2 = g.node('recorder_node', '-p', f'output_dir:={out / "killed_bag"}')
        ev['recorder2_recording'] = recorder2.wait_log('recording')
        ev['recorder2_first'] = recorder2.wait_log('first message on /joint_states')
        time.sleep(max(0.0, ev['recorder2_first'] + RECORD_BEFORE_KILL - time.time()))
        ev['recorder2_kill'] = recorder2.signal_and_wait(signal.SIGKILL)
        for p in (planner, controller, sim):
            p.signal_and_wait(signal.SIGINT)
    salvage = subprocess.run([str(EXES['salvage_bag']), str(out / 'killed_bag'), '--output',
                              str(out / 'salvaged')], env=g.env, capture_output=True, text=True,
                             timeout=120)
    (out / 'events.json').write_text(json.dumps(ev, indent=1))
    bag = read_bag(out / 'bag')
    runtime = time.monotonic() - t_start
    print(f'\n[faults] graph + faults + bag read: {runtime:.1f} s; events (s after the first '
          f'motion started): ' + ', '.join(f'{k} {v - ev["moving_1"]:+.2f}'
                                           for k, v in ev.items()))
    yield Faults(out, g, ev, bag, salvage.stdout + salvage.stderr, salvage.returncode,
                 restart_q, runtime)


def held_at_rest(msg: Any) -> bool:
    """Whether a joint state shows the arm at rest under control: every |q_dot| < 1e-3 rad/s,
    not all exactly 0 (the sim stopped on its command timeout, the controller silent)."""
    return msg is not None and all(abs(v) < 1e-3 for v in msg.velocity) and any(
        v != 0.0 for v in msg.velocity)


def longest_pause(t: np.ndarray, start: float, end: float) -> float:
    """s, the longest interval between consecutive times of ``t`` (s) that starts within
    [start, end] (0: none starts there)."""
    starts = (t[:-1] >= start) & (t[:-1] <= end)
    return float(np.diff(t)[starts].max()) if starts.any() else 0.0


def paused(t: np.ndarray, start: float, end: float, longer_than: float) -> float:
    """s, the sum of the intervals between consecutive times of ``t`` (s) longer than
    ``longer_than`` that start within [start, end]."""
    gaps = np.diff(t)
    use = (t[:-1] >= start) & (t[:-1] <= end) & (gaps > longer_than)
    return float(gaps[use].sum())


def wait_until_moving(probe: JointStateProbe, controller: Proc, timeout: float = 30.0
                      ) -> float:
    """Wall time at which the probe first sees a joint state with a velocity (the restarted
    controller moves the arm); fails if the controller exits meanwhile."""
    wait_until(lambda: probe.last is not None and any(v != 0.0 for v in probe.last.velocity),
               timeout, 'a joint state with a velocity', alive=[controller])
    return time.time()


# ---------------------------------------------------------------------------------------------
# The tests


def test_every_fault_happened_and_nothing_is_left(faults: Faults) -> None:
    ev, g = faults.events, faults.graph
    assert ev['moving_1'] < ev['planner_kill'] < ev['planner_restart'] < ev['moving_2'] < \
        ev['controller_kill'] < ev['controller_restart'] < ev['sim_stop'] < ev['sim_restart'] < \
        ev['recorder_stop'] < ev['recorder2_kill']
    codes = {f'{p.name}@{p.started - ev["moving_1"]:+.1f}s': p.code for p in g.procs}
    print(f'\n[faults] exit codes: {codes}')
    assert all(not p.alive() for p in g.procs)
    killed = {('planner_node', 0), ('controller_node', 0), ('recorder_node', 1)}
    seen: dict[str, int] = {}
    for p in g.procs:
        k = seen.get(p.name, 0)
        seen[p.name] = k + 1
        if (p.name, k) in killed:
            assert p.code == -signal.SIGKILL, (p.name, k, p.code)
        else:
            # Stopped with SIGINT: exit 0, and no traceback in the log.
            assert p.code == 0, f'{p.name} #{k} exited {p.code}:\n{p.text()}'
            assert 'Traceback' not in p.text(), p.text()
    assert seen == {'recorder_node': 2, 'sim_node': 2, 'controller_node': 2, 'planner_node': 2}
    print(f'[faults] module fixture runtime {faults.runtime:.1f} s')


def test_no_nan_anywhere(faults: Faults) -> None:
    b = faults.bag
    print(f'\n[faults] bag: {dict(sorted(b.counts.items()))}')
    for name in ('js_q', 'js_qd', 'cmd', 'des_p', 'des_quat', 'tw', 'err', 'tcp'):
        arr = getattr(b, name)
        assert arr.size > 0 and np.all(np.isfinite(arr)), name
    for _, name, _, values, _ in b.diag:
        for key in ('position_error_m', 'orientation_error'):
            if key in values:
                assert values[key] not in ('nan', 'inf', '-inf'), (name, values)
    assert np.all(np.abs(b.cmd) <= VMAX * (1 + 1e-12))
    assert np.all(np.abs(b.js_qd) <= VMAX * (1 + 1e-12))


def test_controller_sigkill_stops_the_arm_within_the_command_timeout(faults: Faults) -> None:
    b, ev = faults.bag, faults.events
    t_kill = ev['controller_kill']
    # The last command of the killed controller: it is received within ms; the restarted one
    # needs > 0.3 s to start (its first command is a watchdog zero: no joint_states yet).
    t_last = float(b.cmd_log[b.cmd_log <= t_kill + 0.1].max())
    later = b.cmd_log[b.cmd_log > t_last]
    assert later[0] - t_last > 0.3, 'commands went on after the kill'
    moving = np.max(np.abs(b.js_qd[(b.js_log > t_last - 0.2) & (b.js_log <= t_last)]), axis=1)
    assert len(moving) > 10 and np.all(moving > 1e-2), (
        f'the arm was not moving at the kill: {len(moving)} joint states in the 0.2 s before, '
        f'max |q_dot| {np.round(moving, 4).tolist()} rad/s')
    after = np.flatnonzero((b.js_log > t_last) & np.all(b.js_qd == 0.0, axis=1))
    assert len(after) > 0, 'the sim never stopped'
    i = int(after[0])
    delay_log = b.js_log[i] - t_last
    delay_stamp = b.js_t[i] - t_last
    # From then on the arm stands still until the restarted controller's first eq 52 answer:
    # on the sim's own clock (stamps), every joint state up to the one it answers first (the
    # stamp of its first controller_state with its law run; wait_for_subscribers makes the
    # bag hold it) has zero velocity, and the first one that moves comes after it, at the
    # ramp's first step.
    t_answer = float(b.err_t[b.err_t > ev['controller_restart']].min())
    moves = np.flatnonzero((b.js_t > b.js_t[i]) & np.any(b.js_qd != 0.0, axis=1))
    assert len(moves), 'the arm never moved again'
    j = int(moves[0])
    still = (b.js_t > b.js_t[i]) & (b.js_t <= t_answer)
    bound = COMMAND_TIMEOUT + 3.0 / RATE_HZ + SCHEDULING_MARGIN
    pause = b.js_t[i] - b.js_t[i - 1]
    first_step = float(np.abs(b.js_qd[j]).max())
    # Its own counters, in its last report before the sim fault: joint states it refused as
    # older than max_joint_state_age (with the watchdog's zeros).
    reports = [v for stamp, _, _, v in b.status('controller_node', by_stamp=True)
               if ev['controller_restart'] < stamp < ev['sim_stop']]
    refused = reports[-1].get('cycles_input_stale', '0') if reports else '?'
    print(f'\n[faults] controller SIGKILL: last command at kill {t_last - t_kill:+.3f} s; first '
          f'joint_states with all velocities 0 after it: stamp +{delay_stamp * 1e3:.1f} ms, '
          f'received +{delay_log * 1e3:.1f} ms (command_timeout {COMMAND_TIMEOUT * 1e3:.0f} ms, '
          f'bound {bound * 1e3:.0f} ms); last moving state +'
          f'{(b.js_t[i - 1] - t_last) * 1e3:.1f} ms; standing still for '
          f'{b.js_t[j] - b.js_t[i]:.2f} s ({int(still.sum())} states) until the restarted '
          f'controller moves it ({b.js_t[j] - t_answer:+.4f} s after the stamp of its first '
          f'answer, max |q_dot| {first_step:.4f} rad/s); it waited '
          f'{ev["controller_subscribers"] - ev["controller_restart"]:.2f} s for its subscribers '
          f'and answered {refused} joint states (or none: watchdog) with input_stale')
    assert np.all(b.js_qd[still] == 0.0), 'the arm moved before the restarted controller answered'
    assert int(still.sum()) > 50
    # It moved on a command of the restarted controller's ramp (the sim takes the newest
    # command it has: when commands reach it in a burst, it skips some, see the next tests).
    k_cmd = command_indices(b, ev['controller_restart'], b.js_qd[j])[0]
    print(f'[faults] the first motion ran its {k_cmd}-th non-zero command')
    if b.js_t[i - 1] - t_last < COMMAND_TIMEOUT - SCHEDULING_MARGIN and pause > bound:
        # The sim published nothing for a while right after the kill (its publisher blocked,
        # seen once: 1 s): then the positions tell when it stopped. It moves on the last
        # command only until the command is command_timeout old, however long the step.
        moved = b.js_q[i] - b.js_q[i - 1]
        active = max(0.0, t_last + COMMAND_TIMEOUT - b.js_t[i - 1])
        expected = b.js_qd[i - 1] * active
        print(f'[faults] joint_states paused {pause:.3f} s after the kill: the arm moved '
              f'{np.abs(moved).max():.4f} rad meanwhile (on the last command for the rest of '
              f'the timeout: {np.abs(expected).max():.4f} rad; for the whole pause it would be '
              f'{np.abs(b.js_qd[i - 1] * pause).max():.4f} rad)')
        assert np.all(np.abs(moved - expected)
                      <= np.abs(b.js_qd[i - 1]) * SCHEDULING_MARGIN + 1e-9)
        return
    assert delay_stamp <= bound, f'{delay_stamp:.3f} s'
    assert delay_log <= bound + SCHEDULING_MARGIN, f'{delay_log:.3f} s'
    # It is the timeout, not an accident: the arm moved on the last command until about then.
    assert b.js_t[i - 1] - t_last >= COMMAND_TIMEOUT - SCHEDULING_MARGIN


def command_indices(b: Bag, t_after: float, q_dot: np.ndarray) -> list[int]:
    """Which command sim_node ran at each of its states (rows of q_dot, its joint velocities,
    rad/s: the command it runs, bit for bit): for each row, the index (from 1) among the
    non-zero commands received after t_after (log time) of the first one equal to it that is
    not older than the previous row's; 0 for zero velocity. Fails if there is none: the sim
    ran a command nobody sent, or went back to an older one."""
    after = b.cmd[b.cmd_log > t_after]
    where: dict[bytes, list[int]] = {}
    for k, row in enumerate(after[np.any(after != 0.0, axis=1)]):
        where.setdefault(row.tobytes(), []).append(k + 1)
    out, last = [], 0
    for row in np.atleast_2d(q_dot):
        if not np.any(row != 0.0):
            out.append(0)
            continue
        ks = where.get(row.tobytes(), [])
        i = bisect.bisect_left(ks, last)
        assert i < len(ks), (f'sim_node ran {row.tolist()}, which is no recorded command '
                             f'(or only an older one than the command before)')
        last = ks[i]
        out.append(last)
    return out


@dataclass
class Restart:
    """Every answer of the restarted controller up to the sim fault, as it reported them.

    ``answers`` are its controller_states (graph_harness.controller_states: each joined on
    its stamp with the joint state it answers, its reported desired input checked against
    the bag's samples, eq 52 evaluated on that input). Per state: ``relation`` says what its
    command is, ``prev`` the command before it (where a ramp step starts: the state before,
    or the measured velocity where a ramp starts again), the step ``|cmd - prev|`` and its
    bound ``a min(dt, 10 ms)`` (dt between the stamps of two answers; 10 ms after a stop).
    A stop itself has no bound (inf): the controller sends it as it is, never ramped, since
    stopping is the safe action (the watchdog's stop carries the stamp of the last answer,
    so its dt is 0).
    """

    answers: Answers
    relation: list[str]  # 'eq 52', 'held', 'ramp', 'ramp to held', 'restart', 'stop' or ''
    cmd: np.ndarray  # (N, 6) rad/s, each state's command
    prev: np.ndarray  # (N, 6)
    step: np.ndarray  # (N,) rad/s
    bound: np.ndarray  # (N,) rad/s
    commands: np.ndarray  # every command of the restarted controller up to the sim fault
    head: int  # leading states whose commands the bag's commands topic lacks
    t_first: float  # log time of its first command (maybe a zero), s
    t_run_end: float  # stamp of the last answer before its first stop or hold (or the fault)
    runs: int  # runs of answers between stops (> 1: a stop came in between)
    ep0: float  # m, accumulated position error at its first answer (its own report)
    eo0: float  # rad
    qd_bound: float  # rad/s, (|v_des| + Kp |ep|, |w_des| + Ko |eo|) through J^-1

    @property
    def stamps(self) -> np.ndarray:
        """Stamps of the answered joint states, s."""
        return self.answers.stamps_ns * 1e-9

    @property
    def t_answer(self) -> float:
        """Stamp of the first joint state answered with eq 52, s."""
        return float(self.stamps[np.flatnonzero(self.answers.law_ran)[0]])

    @property
    def ramped_steps(self) -> np.ndarray:
        """The steps (rad/s) of the commands the acceleration limit applies to (no stops)."""
        return self.step[~self.relation_is('stop')]

    def relation_is(self, *names: str) -> np.ndarray:
        """bool per state: its command is one of ``names``."""
        return np.isin(np.array(self.relation), names)


def _relation(cmd: np.ndarray, prev: np.ndarray, u: np.ndarray, held: bool, limited: bool,
              ramp_start: np.ndarray | None) -> str:
    """What a command is: a stop, eq 52 on its input, a ramp step towards it, a ramp's start."""
    if not np.all(np.isfinite(u)):
        return 'stop' if not np.any(cmd) else ''  # (the law did not run: a zero command)
    if ramp_start is not None and np.abs(cmd - ramp_start).max() <= EXACT:
        return 'restart'  # (after a stop the ramp starts from the measured velocity)
    if not limited:
        return ('held' if held else 'eq 52') if np.abs(cmd - u).max() <= EXACT else ''
    step, aim = cmd - prev, u - prev
    lam = float(step @ aim) / max(float(aim @ aim), 1e-300)
    if 0.0 < lam < 1.0 and np.abs(step - lam * aim).max() <= EXACT:
        return 'ramp to held' if held else 'ramp'
    return ''


def restart_of(faults: Faults) -> Restart:
    """The restarted controller's answers, each with its command (cached per module).

    Its answers are the controller_states stamped after the kill (the killed controller
    answered nothing later) up to the stopped sim's last joint state in the bag; its commands
    are those logged from 0.1 s after the kill on (the killed one's last ones are in by then;
    the restarted one needs > 0.3 s to start): the states' commands are a run of them.
    """
    if 'restart' in faults.cache:
        return faults.cache['restart']  # type: ignore[return-value]
    b, ev = faults.bag, faults.events
    t_kill, t_end = ev['controller_kill'], ev['sim_stop']
    config = ControllerConfig.create(RESTART_KP, RESTART_KO, SCENARIO_MODEL)
    # Up to the stopped sim's last joint state in the bag: what it had sent but the recorder,
    # lagging under load, had not received yet died with it (its answers have no input here).
    last_js_ns = b.js_ns[b.js_ns < t_end * NS].max()
    cs = b.states
    rows = np.flatnonzero((cs.t_stamp_ns > t_kill * NS) & (cs.t_stamp_ns <= last_js_ns))
    assert len(rows) > 1000, 'the restarted controller answered (almost) nothing'
    a = controller_states(b, rows, config, DESIRED_TIMEOUT)
    mine = (b.cmd_log > t_kill + 0.1) & (b.cmd_log < t_end + 1.0)
    commands = b.cmd[mine]
    assert np.any(commands != 0.0, axis=1).sum() > 1000, 'no (non-zero) commands'
    head, _ = block_in(commands, a.command)
    n = len(rows)
    cmd = a.command
    prev = np.vstack([np.zeros((1, 6)), cmd[:-1]])
    # After a stop (the watchdog's, or an answer that ran no law) or RAMP_RESTART_GAP without
    # a command, the ramp starts again from the measured joint velocity, clipped to the limits.
    stop_before = np.r_[True, ~a.law_ran[:-1]]
    gap = np.r_[np.inf, np.diff(a.stamps_ns) * 1e-9]
    restarts = stop_before | (gap >= RAMP_RESTART_GAP)
    measured = np.where(a.js[:, None] >= 0, b.js_qd[np.maximum(a.js, 0)], np.nan)
    starts = np.clip(measured, -VMAX, VMAX)
    relation = [_relation(cmd[i], prev[i], a.u[i], a.status[i] == 'holding',
                          bool(a.limited[i]), starts[i] if restarts[i] else None)
                for i in range(n)]
    prev = np.where(np.array(relation)[:, None] == 'restart', starts, prev)
    step = np.abs(cmd - prev).max(axis=1)
    # (Stamps are integer ns: dt is exact; 1e-6 s of slack for the controller's float
    # seconds.)
    dt = np.where(stop_before, RAMP_MAX_DT, np.minimum(gap, RAMP_MAX_DT)) + 1e-6
    answered = a.law_ran
    runs = int(np.sum(np.array(relation)[answered] == 'restart'))
    held = np.isin(relation, ('held', 'ramp to held'))
    first = int(np.flatnonzero(answered)[0])
    ends = np.flatnonzero((stop_before | held) & (np.arange(n) > first))
    last = int(ends[0]) - 1 if len(ends) else n - 1
    ep0, eo0 = (float(np.linalg.norm(x)) for x in (a.ep[first], a.eo[first]))
    v0, w0 = a.twist[first, :3], a.twist[first, 3:]
    J = geometric_jacobian(b.js_q[a.js[first]], 'report')
    qd_bound = float(np.hypot(np.linalg.norm(v0) + RESTART_KP * ep0,
                              np.linalg.norm(w0) + RESTART_KO * eo0)
                     / np.linalg.svd(J, compute_uv=False)[-1])
    bound = np.where(np.array(relation) == 'stop', np.inf, ACCELERATION * dt)
    restart = Restart(a, relation, cmd, prev, step, bound, commands, head,
                      float(b.cmd_log[mine].min()), float(a.stamps_ns[last] * 1e-9), runs,
                      ep0, eo0, qd_bound)
    faults.cache['restart'] = restart
    return restart


def test_restarted_controller_resumes_tracking(faults: Faults) -> None:
    b, ev = faults.bag, faults.events
    r = restart_of(faults)
    a = r.answers
    samples = {k: a.sample.count(k) for k in sorted(set(a.sample))}
    relations = {k: r.relation.count(k) for k in sorted(set(r.relation))}
    print(f'\n[faults] controller restart: {len(a.sample)} controller_states up to the sim '
          f'fault; the desired sample each used, against the bag: {samples}; its command: '
          f'{relations}; the commands topic holds them in order (the first {r.head} before '
          f'the recorder matched it)')
    # Every answer is what the controller says it computed: the desired input it reports is
    # the sample it names, carried by the second-order hold to the joint state's stamp (or
    # held) along the twist and the twist rate of the samples it names, all as the planner
    # sent them, and its command is eq 52 on that input (with the feed-forward twist; on a
    # held pose without), a step of the acceleration ramp towards it (exactly parallel), the
    # start of a ramp (the measured velocity) or a stop. A sample the controller used may,
    # rarely, be missing from the bag: at most one answer in a thousand may be left
    # unchecked, counted.
    unknown = samples.get('not in the bag', 0)
    assert unknown <= max(1, len(a.sample) // 1000), f'answers without their input: {samples}'
    wrong = [i for i, x in enumerate(a.sample) if x.startswith('mismatch')]
    assert not wrong, (
        f'reported desired inputs that are not the samples of the bag carried: {samples}, the '
        f'first at stamp {r.stamps[wrong[0]]:.4f} s')
    assert all(r.relation), (
        f'{r.relation.count("")} answers have no command that is eq 52 on their input or a '
        f'ramp step towards it, the first at stamp {r.stamps[r.relation.index("")]:.4f} s')
    assert r.head <= 50
    is_ff = r.relation_is('eq 52')
    is_ramp = r.relation_is('ramp', 'ramp to held', 'restart')
    assert np.any(is_ff), 'no answer is eq 52 with the desired twist'
    k_ff = int(np.flatnonzero(is_ff)[0])  # the ramp has reached eq 52 with the twist
    peak = np.abs(r.commands).max(axis=0)
    t, ep, eo = fk_tracking_error(b, r.t_answer, ev['sim_stop'])
    above = np.flatnonzero(ep >= 1e-4)
    t_conv = t[above[-1] + 1] - t[0] if len(above) and above[-1] + 1 < len(t) else float('nan')
    # The law's own envelope: |ep| decays like exp(-Kp t) (feed-forward cancels the motion),
    # after the ramp (while the joints ramp up, the planner's motion goes on: the error
    # grows by at most |v_des| x the ramp time).
    t_ramp = float(r.stamps[k_ff] - r.t_answer)
    v_des = float(np.abs(np.linalg.norm(b.tw[:, :3], axis=1)).max())
    envelope = (1.2 * (r.ep0 + v_des * t_ramp) * np.exp(-0.9 * RESTART_KP * np.maximum(
        t - t[0] - t_ramp, 0.0)) + 1e-3)
    after_ramp = slice(k_ff, None)
    print(f'[faults] controller restart: first command {r.t_first - ev["controller_kill"]:.2f} s'
          f' after the kill, first eq 52 answer {r.t_answer - ev["controller_kill"]:.2f} s after '
          f'it (stamp); accumulated error |ep| {r.ep0 * 1e3:.1f} mm, |eo| {r.eo0 * 1e3:.1f} mrad; '
          f'{int(is_ramp[:k_ff].sum())} ramp answers ({t_ramp * 1e3:.0f} ms) up to eq 52 '
          f'{np.round(a.u[k_ff], 3).tolist()} rad/s; after that '
          f'{int(is_ff[after_ramp].sum())} of {int(a.law_ran[after_ramp].sum())} answers eq 52 '
          f'with the twist '
          f'({int(r.relation_is("held")[after_ramp].sum())} on a held pose: the planner late)')
    print(f'[faults] max |q_dot| after restart {peak.max():.4f} rad/s = '
          f'{peak.max() / VMAX.min() * 100:.1f} % of the smallest limit (bound {r.qd_bound:.3f}); '
          f'largest step-to-step change but for stops {np.nanmax(r.ramped_steps):.4f} rad/s '
          f'(bound a min(dt, 10 ms): {r.bound[r.step == np.nanmax(r.ramped_steps)].min():.4f})')
    print(f'[faults] FK tracking error after restart: start {ep[0] * 1e3:.2f} mm, max '
          f'{ep.max() * 1e3:.2f} mm, final {ep[-1]:.2e} m / {eo[-1]:.2e} rad after '
          f'{t[-1] - t[0]:.1f} s; below 1e-4 m for good after {t_conv:.1f} s; envelope checked '
          f'for {r.t_run_end - r.t_answer:.1f} s (up to the first stop or hold; runs between '
          f'stops: {r.runs})')
    assert np.all(np.isfinite(r.commands))
    over = np.flatnonzero(r.step > r.bound * (1 + 1e-6) + 1e-12)
    assert not len(over), (f'steps above the acceleration bound at answers {over.tolist()}: '
                           f'{r.step[over].tolist()} > {r.bound[over].tolist()} (stamps '
                           f'{[round(float(x), 4) for x in r.stamps[over]]})')
    # After the ramp, eq 52 with the twist, but for holds while the planner's samples were
    # late (the controller's input was stale: it held the pose, exactly so, see above).
    answered = a.law_ran[after_ramp]
    assert is_ff[after_ramp][answered].mean() >= 0.9, (
        'the answers after the ramp are not eq 52 with the twist')
    # The ramp takes about what the acceleration limit needs (slack: the target moves, and a
    # late joint state counts as at most 10 ms).
    need = float(np.abs(a.u[k_ff]).max()) / ACCELERATION
    assert t_ramp <= 4.0 * need + 0.2, f'ramp {t_ramp:.3f} s for a {need:.3f} s change'
    assert np.max(np.linalg.norm(r.commands, axis=1)) <= r.qd_bound * 1.05
    assert np.all(peak <= VMAX)  # never saturated
    # (Until a stop or a hold: a pause of joint_states makes the watchdog stop the arm, late
    # desired samples make it hold, and the error grows meanwhile; it converges after that
    # all the same.)
    within = t <= r.t_run_end
    assert np.all(ep[within] <= envelope[within]), 'the error did not decay like exp(-Kp t)'
    assert ep[-1] < 1e-4 and eo[-1] < 1e-4


def test_restarted_controller_starts_without_a_velocity_step(faults: Faults) -> None:
    # The arm stood still (the sim's command timeout) until the restarted controller's
    # first answer; it ramps from zero at max_joint_acceleration (10 rad/s^2, 2 ms cycles:
    # 0.02 rad/s a cycle), also when desired_twist is matched after desired_pose.
    r = restart_of(faults)
    is_ff = r.relation_is('eq 52')
    wanted = float(np.abs(r.answers.u[int(np.flatnonzero(is_ff)[0])]).max())
    # On the arm: the sim's joint velocity is, at every step, one of the controller's
    # commands, exactly, the newest it has received; so the arm's steps are the ramp's unless
    # commands reach it in a burst. That happens right after a restart (seen: 8 ramp steps at
    # once, 0.24 rad/s, under load: DDS delivered the new controller's first commands late),
    # and it is measured here, not asserted away: what the controller can bound is its own
    # command.
    b = faults.bag
    run = np.flatnonzero((b.js_t >= r.t_answer) & (b.js_t <= min(r.t_run_end, r.t_answer + 0.5)))
    ks = command_indices(b, faults.events['controller_restart'], b.js_qd[run])
    arm_step = float(np.abs(np.diff(b.js_qd[run], axis=0)).max())
    moving = [k for k in ks if k > 0]
    skipped = int(np.max(np.diff(moving))) - 1 if len(moving) > 1 else 0
    print(f'\n[faults] restarted controller: eq 52 asked {wanted:.3f} rad/s at once; largest '
          f'change from one command to the next (stops aside) {np.nanmax(r.ramped_steps):.4f} '
          f'rad/s ({np.nanmax(r.ramped_steps) / VMAX.min() * 100:.2f} % of the smallest limit); '
          f'of the joint '
          f'velocities of sim_node from one joint state to the next {arm_step:.4f} rad/s '
          f'({arm_step / wanted * 100:.0f} % of the step; most commands skipped between two '
          f'steps of the sim: {skipped})')
    assert wanted > 0.2  # what a step would have been
    # Every step is known: each command has its controller_state, the one before it too.
    assert not np.any(np.isnan(r.step))
    assert np.nanmax(r.ramped_steps) <= ACCELERATION * RAMP_MAX_DT * (1 + 1e-6)  # 0.1 rad/s
    assert len({k for k in ks if k > 0}) >= 10, 'the sim ran fewer than 10 of its commands'


def test_planner_sigkill_controller_holds_the_pose(faults: Faults) -> None:
    b, ev = faults.bag, faults.events
    t_kill, t_back = ev['planner_kill'], ev['planner_restart']
    last = int(np.flatnonzero(b.des_log <= t_kill + 0.5)[-1])
    assert b.des_log[last] <= t_kill + 0.1, 'desired_pose went on after the kill'
    p_last = b.des_p[last]
    # Its twist (the kill may fall between the pose and the twist of one tick: the controller
    # then keeps the previous twist, and so does this). That one is a tick earlier: one 10 ms
    # period of the planner's timer, give or take its jitter, so the bound is 1.5 periods.
    i_tw = int(np.flatnonzero(b.tw_t <= b.des_t[last])[-1])
    assert b.des_t[last] - b.tw_t[i_tw] < 0.015, 'no desired_twist near the last pose'
    v_last = b.tw[i_tw, :3]
    p_hold = p_last + v_last * DESIRED_TIMEOUT
    # On the controller's clock (the stamps of its reports): the recorder may lag. Holding
    # shows within desired_timeout + one 2 Hz report + a margin, plus any pause of the loop
    # (joint states not published, or not answered: seen after a SIGKILL, RELIABILITY.md);
    # a pause longer than joint_state_timeout makes the watchdog report input_stale.
    status = [(t, s, m) for t, s, m, _ in b.status('controller_node', by_stamp=True)
              if t_kill <= t <= t_back]
    holding = [t for t, s, _ in status if s == 'holding']
    pause = max(longest_pause(b.js_t, t_kill - 0.1, t_kill + 3.0),
                longest_pause(b.err_t, t_kill - 0.1, t_kill + 3.0))
    allowed = {'holding', 'ok', 'damped', 'saturated', 'acceleration_limited'}
    if pause > JS_TIMEOUT - 10.0 / RATE_HZ - SCHEDULING_MARGIN:  # the watchdog counts on
        allowed.add('input_stale')                              # reception, not stamps
    # The arm comes to rest before the planner restarts.
    window = (b.js_log > t_kill) & (b.js_log < t_back)
    qd = np.abs(b.js_qd[window]).max(axis=1)
    moving = np.flatnonzero(qd >= 1e-3)
    assert len(moving) < len(qd) and (not len(moving) or moving[-1] + 1 < len(qd)), (
        f'the arm did not come to rest: max |q_dot| {qd[-1]:.2e} rad/s at the restart '
        f'(after {len(qd)} joint states)')
    t_rest = b.js_log[window][moving[-1] + 1] if len(moving) else b.js_log[window][0]
    i_final = int(np.flatnonzero(window)[-1])
    p_final = forward_kinematics(b.js_q[i_final], SCENARIO_MODEL)[:3, 3]
    d_last = float(np.linalg.norm(p_final - p_last))
    d_hold = float(np.linalg.norm(p_final - p_hold))
    # The restarted planner starts from the actual pose: its first desired pose is where the
    # arm is (no jump).
    first2 = int(np.flatnonzero(b.des_log > t_back)[0])
    i_js = min(int(np.searchsorted(b.js_t, b.des_t[first2])), len(b.js_t) - 1)
    jump = float(np.linalg.norm(b.des_p[first2]
                                - forward_kinematics(b.js_q[i_js], SCENARIO_MODEL)[:3, 3]))
    print(f'\n[faults] planner SIGKILL: controller status holding at +'
          f'{holding[0] - t_kill if holding else float("nan"):.2f} s (its clock; longest pause '
          f'of joint states or answers {pause:.3f} s); |v_last| '
          f'{np.linalg.norm(v_last):.4f} m/s; arm at rest (all |q_dot| < 1e-3 rad/s) '
          f'{t_rest - t_kill:.2f} s after the kill; final pose {d_last * 1e3:.2f} mm from the '
          f'last desired pose (bound {(np.linalg.norm(v_last) * DESIRED_TIMEOUT + 1e-3) * 1e3:.2f}'
          f' mm), {d_hold * 1e3:.3f} mm from it carried {DESIRED_TIMEOUT} s along its twist')
    print(f'[faults] restarted planner: first desired pose {jump * 1e3:.3f} mm from the arm')
    assert holding, f'no holding status after the planner died: {status}'
    assert holding[0] - t_kill < DESIRED_TIMEOUT + 0.5 + pause + 0.5
    assert all(s in allowed for _, s, _ in status), status
    # (Every pause of the answers after the kill postpones the convergence by its length.)
    assert t_rest - t_kill < PLANNER_DOWN - 0.5 + paused(b.err_t, t_kill - 0.1, t_kill + 3.0,
                                                         JS_TIMEOUT)
    assert d_last <= np.linalg.norm(v_last) * DESIRED_TIMEOUT + 1e-3
    assert d_hold <= 1e-3, 'the arm did not settle at the carried pose'
    assert jump < 1e-3


def test_sim_restart_controller_waits_and_resumes(faults: Faults) -> None:
    b, ev = faults.bag, faults.events
    t_stop, t_restart = ev['sim_stop'], ev['sim_restart']
    # Stamps tell the two sims apart (the new one cannot stamp before it was started); the
    # recorder or the controller may each discover the new sim first.
    old = int(np.flatnonzero(b.js_t < t_restart)[-1])  # the old sim's last joint state
    new = np.flatnonzero(b.js_t > t_restart)
    assert len(new) > 200, f'{len(new)} joint_states after the sim restart'
    new0 = int(new[0])
    answered_ns = b.err_ns[b.err_ns > t_restart * NS]  # stamps of the answered joint states
    answered = answered_ns * 1e-9
    assert len(answered) > 0, 'the controller never answered the restarted sim'
    t_answer = float(answered[0])
    gap = min(b.js_t[new0], t_answer) - b.js_t[old]
    # While it was down: in the order of the commands (one writer, one topic: the log keeps
    # it; log times of two topics may not, under load the recorder lags one of them by tens
    # of ms), the first exact zero after the SIGINT (the watchdog; the answers to the old
    # sim, holding the pose, are tiny but not zero) and the zeros after it, up to the first
    # non-zero command, the first of the ramp on the new sim.
    zero = np.all(b.cmd == 0.0, axis=1)
    first_zero = np.flatnonzero(zero & (b.cmd_log > t_stop))
    down = np.array([], dtype=int)
    first_nonzero_log = float('nan')
    if len(first_zero):
        k0 = int(first_zero[0])
        k1 = k0 + int(np.argmin(zero[k0:])) if not np.all(zero[k0:]) else len(zero)
        down = np.arange(k0, k1)
        first_nonzero_log = float(b.cmd_log[k1]) if k1 < len(zero) else float('nan')
    status = [(t, s, m) for t, s, m, _ in b.status('controller_node')
              if t_stop <= t <= t_restart + 0.5]
    stale = [(t, m) for t, s, m in status if s == 'input_stale']
    js_after = b.js_ns[b.js_ns >= answered_ns[0]]
    answered_fraction = len(np.intersect1d(answered_ns, js_after)) / len(js_after)
    jump = float(np.abs(b.js_q[new0] - b.js_q[old]).max())
    t, ep, eo = fk_tracking_error(b, b.js_t[new0], b.js_t[-1])
    _, ep_b, _ = fk_tracking_error(b, b.js_t[old] - 1.0, b.js_t[old])
    last_down = np.round(b.cmd[down[-1]], 6).tolist() if len(down) else None
    stale_at = stale[0][0] - t_stop if stale else float('nan')
    print(f'\n[faults] sim SIGINT -> restart: no joint_states for {gap:.2f} s; commands while '
          f'it was down: {len(down)}, the last {last_down}; controller status input_stale at '
          f'+{stale_at:.2f} s ({stale[0][1] if stale else "-"!r}); restarted at the last '
          f'position (max |dq| {jump:.1e} rad); the controller answers it '
          f'{t_answer - t_restart:.2f} s after the restart (recorder: '
          f'{b.js_t[new0] - t_restart:.2f} s), then {answered_fraction * 100:.1f} % of '
          f'{len(js_after)} joint_states; |ep| max {ep.max():.2e} m after (before the stop '
          f'{ep_b.max():.2e} m), |eo| max {eo.max():.2e} rad')
    # While the sim is down the controller waits: its watchdog sends zero, and the only
    # non-zero commands are answers to the old sim's joint states that a stalled delivery
    # brought after the watchdog's zero (one controller_state each); the last one is zero.
    assert len(down) >= 1, 'no watchdog command while the sim was down'
    assert b.cmd_log[down[0]] < t_restart, 'the first zero after the stop is no watchdog stop'
    window = (b.cmd_log > t_stop) & (b.cmd_log < t_restart)
    # (answers to the old sim: stamped before the restart, whether or not the recorder got
    # the joint state itself before that sim exited)
    late_answers = np.count_nonzero((b.err_log > t_stop) & (b.err_log < t_restart)
                                    & (b.err_ns < t_restart * NS))
    nonzero_down = np.count_nonzero(window & ~zero)
    print(f'[faults] non-zero commands while the sim was down: {nonzero_down}, answers to its '
          f'joint states logged then: {late_answers}; first non-zero after the watchdog '
          f'{first_nonzero_log - t_restart:+.3f} s from the restart')
    assert nonzero_down <= late_answers, 'a non-zero command while the sim was down'
    assert zero[np.flatnonzero(window)[-1]], 'the last command before the restart is not zero'
    assert stale, f'no input_stale status: {status}'
    assert 'no joint_states' in stale[0][1]
    # The new sim starts where the old one stopped (initial_positions from the probe: equal
    # to the bag's last state to 1e-12 on a quiet machine; with a core kept busy the probe
    # in this process lagged and took a state 4e-6 rad older, once).
    np.testing.assert_allclose(faults.restart_q, b.js_q[old], atol=1e-4)
    assert jump < 1e-3  # (it may move a little before the recorder hears the new sim)
    # The controller answers the new sim (one command per joint state: 99.5-100 % on a quiet
    # machine; 84 % in one run with a core kept busy, where it could not keep up at 500 Hz)
    # and stays on the pose.
    assert t_answer - t_restart < 10.0
    assert len(js_after) > 200 and answered_fraction >= 0.5
    assert ep.max() < 1e-3 and eo.max() < 1e-3


def test_recorder_sigkill_salvage_recovers_the_bag(faults: Faults) -> None:
    out, ev = faults.out, faults.events
    killed = out / 'killed_bag'
    assert not (killed / 'metadata.yaml').exists(), 'the killed recorder finished its bag'
    assert faults.salvage_code == 0, faults.salvage_stdout
    salvaged = read_bag(out / 'salvaged')  # every message decoded
    counts, js_log = salvaged.counts, salvaged.js_log.tolist()
    assert js_log, f'no joint_states salvaged: {counts}'
    loss = ev['recorder2_kill'] - max(js_log)
    span = max(js_log) - min(js_log)
    rate = (len(js_log) - 1) / span if span > 0 else 0.0
    recorded = ev['recorder2_kill'] - ev['recorder2_first']
    print(f'\n[faults] recorder SIGKILL after {recorded:.1f} s of recording: salvage_bag: '
          f'{faults.salvage_stdout.splitlines()[0]}')
    print(f'[faults] salvaged {len(js_log)} joint_states over {span:.2f} s ({rate:.0f} Hz); '
          f'last one {loss:.2f} s before the kill (lost); topics {dict(sorted(counts.items()))}')
    assert 'truncated' in faults.salvage_stdout
    assert loss <= 1.5
    assert span >= RECORD_BEFORE_KILL - 1.5
    assert rate > 0.8 * RATE_HZ
    # Every topic of the graph is in it (each recorded from its discovery on).
    for topic in ('/forward_velocity_controller/commands', '/desired_pose', '/desired_twist',
                  '/tcp_pose', '/controller_node/controller_state', '/diagnostics'):
        assert counts.get(topic, 0) > 0, f'{topic} missing: {counts}'

"""Singularities: the real graph drives straight lines through or next to the wrist, elbow and
shoulder singularities; the recorded bag is checked, and the undamped eq 52 is run on the same
scenario to show what the damping prevents.

The issue: "Scenarios whose paths pass through or next to the wrist (q5 = 0), elbow (arm
stretched, q3 = 0) and shoulder singularities: joint velocities stay within limits, the status
reports the singularity, the error stays bounded and recovers after it. Show in the same test
that the undamped eq 52 blows up there (that is what the damping is for)."

The scenarios are config/scenarios/singular_{wrist,elbow,shoulder}.yaml of ur10_bringup (their
header comments say how each line was built and what its exact joint path does). A module
fixture runs the installed ``run_graph.sh --lockstep`` for all three at once
(graph_harness.Processes), each on a ROS domain of its own (``ros_domain('singularities', k)``:
225 wrist, 226 elbow, 227 shoulder; lockstep makes every run deterministic and independent of
the load). Per scenario, from the bag (ur10_analysis's reader, integer ns stamps):

* every command on forward_velocity_controller/commands (and every joint_states velocity) is
  within the joint speed limits, and the commands change by at most the controller's
  acceleration limit;
* sigma_min of J (our own SVD of geometric_jacobian at every recorded joint state) falls below
  the damping threshold -- the arm really got there -- and how close it got (min |q5|, |q3| or
  the shoulder distance) is measured;
* /diagnostics reports ``damped`` during the pass (its sigma_min below the threshold, damping
  > 0), and only there, and its damped-cycle count equals the recorded states below the
  threshold;
* the tracking error (FK of joint_states against desired_pose of the same stamp, which equals
  the controller's controller_state topic) stays within a bound during the motion, is below
  1e-4 m / rad at the end of the planner's hold and still falling at the end of the run;
* in the same test, the plain (undamped, unlimited) eq 52: closed loop on the same scenario
  (ur10_bringup.offline.simulate) and evaluated at the recorded states and desired samples.

A second test checks that the lockstep graph equals offline.simulate of the same scenario
(joint positions to 1e-9 rad), as test_end_to_end does for report_4_3.

What the undamped law does is not the same at the three singularities, and the test asserts
what was measured: the wrist singularity is inside the workspace, a line passing it by a few
mrad asks for a wrist flip, and the plain inverse commands hundreds of times the speed limits.
The elbow and shoulder singularities lie on the boundary of the reachable poses (full stretch;
wrist centre at the shoulder offset d4 from joint 1's axis), so a reachable line can only touch
them tangentially and its exact joint path has bounded joint speeds: there the plain law
steps its command at many times the acceleration limit (shoulder: and exceeds the speed limits
too), while at the elbow it stays within the speed limits.

Numbers are printed (``pytest -s``); nothing here is timed.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
import json
from pathlib import Path
import time

from graph_harness import (
    Bag,
    desired_in_force,
    desired_samples,
    DesiredSamples,
    offline_steps,
    Processes,
    ros_domain,
    ros_env,
    siciliano_eo,
)
from graph_harness import read_bag as read_graph_bag
import numpy as np
import pytest

from ur10_bringup.offline import motion_start, simulate
from ur10_bringup.scenario import load_scenario, Scenario
from ur10_controller import (
    ControllerConfig,
    DEFAULT_MAX_JOINT_ACCELERATION,
    pose_control_law,
)
from ur10_kinematics import (
    DEFAULT_SIGMA_THRESHOLD,
    forward_kinematics,
    forward_kinematics_and_jacobian,
    get_model,
)
from ur10_ros.topics import status_node_name

MODEL = get_model('report')
VMAX = MODEL.velocity_limits  # rad/s
GEOMETRY = MODEL.ur_geometry
assert GEOMETRY is not None
D4, D6 = GEOMETRY.d4, GEOMETRY.d6  # m: shoulder offset, wrist 3 -> tool
GRAPH_TIMEOUT = 240.0  # s, wall, for the three graphs together (they take ~30 s)


@dataclass(frozen=True)
class Case:
    """One scenario and what is asserted about it (bounds from the measurements, see below)."""

    name: str
    domain: int
    distance_label: str
    distance_bound: float  # the recorded arm came at least this close (rad or m)
    sigma_bound: float  # min sigma_min of the recorded states below this (< threshold)
    max_ep: float  # m, |ep| during the motion
    max_eo: float  # rad, |eo| during the motion
    # The undamped, unlimited eq 52 in closed loop on the same scenario (offline): its peak
    # |q_dot| / speed limit is at least min_speed_factor (or at most max_speed_factor), its
    # peak |d q_dot / dt| / DEFAULT_MAX_JOINT_ACCELERATION at least min_accel_factor.
    min_speed_factor: float | None
    max_speed_factor: float | None
    min_accel_factor: float
    # The undamped law at the graph's recorded states, peak |q_dot| / limit at least this.
    min_speed_factor_at_states: float | None


# Bounds. In lockstep the graph equals the offline simulation to ~1e-15 rad (test below), so
# the measured numbers reproduce exactly, on any load; the bounds keep a margin of 1.3x (the
# sigma bounds of elbow and shoulder) to 2x or more (errors: 2x; blow-up factors: at most half
# the measurement), so that only a real change of the controller (damping, ramp, gains) trips
# them. Measured (2026-12-14, with the 10 rad/s^2 acceleration limit):
#   wrist:    min |q5| 0.15 mrad (q5 changes sign), sigma_min 7.0e-5, |ep| 2.51 mm, |eo| 2.55
#             mrad; undamped closed loop 285x the speed limit, 5.9e4x the acceleration limit,
#             at the recorded states 60x.
#   elbow:    min |q3| 0.084 rad, sigma_min 0.0198, |ep| 1.09 mm, |eo| 0.54 mrad; undamped
#             0.40x the speed limit, 8.2x the acceleration limit, at the states 0.40x.
#   shoulder: min distance 3.4 cm, sigma_min 0.0233, |ep| 3.78 mm, |eo| 0.31 mrad; undamped
#             5.4x the speed limit, 620x the acceleration limit, at the states 0.62x.
# The pass error is what the damped inverse leaves out: near sigma = lambda the component of
# the twist along the lost direction is attenuated, so the arm lags (wrist) or cuts the corner
# (elbow, shoulder: it cannot follow the joint-space bounce) by a few mm, and eq 52's feedback
# (Kp = Ko = 2 /s) pulls it back after the pass.
# The elbow's max_speed_factor is the finding, asserted as such: the plain law does not exceed
# the speed limits on this path (its trouble there is the acceleration).
DOMAINS = [ros_domain('singularities', k) for k in range(3)]  # wrist, elbow, shoulder
CASES = {
    'wrist': Case('wrist', DOMAINS[0], 'min |q5| (rad)', 1e-3, 2e-4, 5e-3, 5e-3,
                  min_speed_factor=50.0, max_speed_factor=None, min_accel_factor=1e3,
                  min_speed_factor_at_states=10.0),
    'elbow': Case('elbow', DOMAINS[1], 'min |q3| (rad)', 0.12, 0.03, 2.5e-3, 1.5e-3,
                  min_speed_factor=None, max_speed_factor=1.0, min_accel_factor=4.0,
                  min_speed_factor_at_states=None),
    'shoulder': Case('shoulder', DOMAINS[2], 'min distance of o5 from the singular plane (m)',
                     0.06, 0.03, 7.5e-3, 1e-3, min_speed_factor=2.0, max_speed_factor=None,
                     min_accel_factor=100.0, min_speed_factor_at_states=None),
}

FINAL_ERROR = 1e-4  # m and rad: at the end of the planner's hold, and at the last state
# (measured ~1e-5 at the end of the hold, 1.5 s of sim time after the motion, deterministic;
# the settling after it is wall time, so its sim time varies with the load: there the error
# only has to keep falling)
EQUALITY = 1e-9  # rad: lockstep graph vs offline simulation


def shoulder_distance(q: np.ndarray) -> np.ndarray:
    """x = sqrt(r^2 - d4^2) (m): distance of the wrist centre o5 = p - d6 z6 from the plane of
    the axes of joints 1 and 2 (r: distance of o5 from joint 1's axis); 0 = shoulder
    singularity."""
    T = forward_kinematics(q, MODEL)
    o5 = T[..., :3, 3] - D6 * T[..., :3, 2]
    r2 = o5[..., 0] ** 2 + o5[..., 1] ** 2
    return np.sqrt(np.maximum(r2 - D4 ** 2, 0.0))


def distance(name: str, q: np.ndarray) -> np.ndarray:
    """Distance of each configuration from the scenario's singularity (rad or m)."""
    if name == 'wrist':
        return np.abs(q[:, 4])
    if name == 'elbow':
        return np.abs(q[:, 2])
    return shoulder_distance(q)


def sigma_min(q: np.ndarray) -> np.ndarray:
    """Smallest singular value of the geometric Jacobian at each configuration (N,)."""
    _, J = forward_kinematics_and_jacobian(q, MODEL)
    return np.linalg.svd(J, compute_uv=False)[:, -1]


# ---------------------------------------------------------------------------------------------
# The three graph runs


@dataclass
class Run:
    case: Case
    out: Path
    returncode: int | None
    stderr: str
    wall_s: float


@pytest.fixture(scope='module')
def runs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Run]]:
    root = tmp_path_factory.mktemp('singularities')
    with Processes(root / 'harness') as procs:
        started = {name: (procs.run_graph('--lockstep', '--scenario', f'singular_{name}',
                                          '--output-dir', str(root / name),
                                          env=ros_env(case.domain), name=f'run_graph_{name}'),
                          time.monotonic())
                   for name, case in CASES.items()}
        deadline = time.monotonic() + GRAPH_TIMEOUT
        result = {}
        for name, (proc, t0) in started.items():
            while proc.alive() and time.monotonic() < deadline:
                time.sleep(0.1)
            result[name] = Run(CASES[name], root / name, proc.code, proc.text(),
                               time.monotonic() - t0)
        print('\n[singularities] graph runs (in parallel, lockstep): '
              + ', '.join(f'{n} {r.wall_s:.1f} s (exit {r.returncode})'
                          for n, r in result.items()))
        yield result


# ---------------------------------------------------------------------------------------------
# The bag


@dataclass
class SingularBag:
    """What the checks use of a run's bag (ur10_analysis's reader, integer ns stamps)."""

    bag: Bag
    samples: DesiredSamples  # the complete desired samples (pose and twist of one stamp)
    te_ns: np.ndarray  # controller_state stamps where its law ran, sorted
    te: np.ndarray  # (K, 6) [ep; eo], in that order
    diag: list[tuple[int, dict[str, str]]]  # controller_node status: (stamp ns, values)
    path_start_ns: int  # the planned path's first stamp (= the motion's start)

    js_ns = property(lambda self: self.bag.js_ns)
    js_q = property(lambda self: self.bag.js_q)
    js_qd = property(lambda self: self.bag.js_qd)
    js_t = property(lambda self: self.bag.js_t)
    cmd = property(lambda self: self.bag.cmd)


def read_bag(out: Path) -> SingularBag:
    b = read_graph_bag(out / 'bag')
    diag = sorted((d.t_stamp_ns, d.values) for d in b.data.diagnostics
                  if status_node_name(d.name) == 'controller_node')
    assert len(b.js_ns) and len(b.cmd) and len(b.des_ns) and len(b.err_ns) and diag, \
        f'incomplete bag in {out}'
    assert b.path_starts_ns, 'no planned_path in the bag'
    order = np.argsort(b.err_ns, kind='stable')
    return SingularBag(b, desired_samples(b), b.err_ns[order], b.err[order], diag,
                       b.path_starts_ns[0])


@dataclass
class Recorded:
    """The bag of one run, with what is derived from it."""

    run: Run
    scenario: Scenario
    bag: SingularBag


@pytest.fixture(scope='module')
def recorded() -> dict[str, Recorded]:
    """Cache of the bags read (each is read once per module, by the first test needing it)."""
    return {}


def get_recorded(name: str, runs: dict[str, Run], cache: dict[str, Recorded]) -> Recorded:
    if name not in cache:
        run = runs[name]
        assert run.returncode == 0, (f'run_graph.sh ({name}) exited {run.returncode} after '
                                     f'{run.wall_s:.0f} s:\n{run.stderr[-3000:]}')
        graph = json.loads((run.out / 'graph.json').read_text())
        assert graph['exit_codes'] == {'recorder_node': 0, 'loop_container': 0}
        assert graph['ros_domain_id'] == run.case.domain
        assert graph['scenario'].endswith(f'singular_{name}.yaml')
        for log in (run.out / 'logs').glob('*.log'):
            assert 'Traceback' not in log.read_text(), f'{log.name}:\n{log.read_text()}'
        cache[name] = Recorded(run, load_scenario(run.out / 'scenario.yaml'),
                               read_bag(run.out))
    return cache[name]


def desired_at(bag: SingularBag, stamps_ns: np.ndarray, timeout: float = 0.1
               ) -> tuple[np.ndarray, ...]:
    """The desired pose and twist the controller uses at each stamp, from the definitions:
    (p (N,3), R (N,3,3), v (N,3), w (N,3)). In lockstep the planner's samples (100 Hz) are
    all there before the joint states they serve; each joint state takes the newest sample
    stamped at or before it and carries it tau = stamp difference on (second order: the
    twist's rate from the sample before, when that one is at most desired_timeout older)."""
    assert np.all(stamps_ns >= bag.samples.ns[0]), 'joint states before the first desired sample'
    return desired_in_force(bag.samples, stamps_ns, timeout)[:4]


# ---------------------------------------------------------------------------------------------
# The checks


def undamped_config(scenario: Scenario) -> ControllerConfig:
    """The plain eq 52: J^-1 without damping, no speed limit, no ramp."""
    law = scenario.controller.law
    return ControllerConfig.create(law.Kp, law.Ko, scenario.model, use_damping=False,
                                   enforce_velocity_limits=False)


@pytest.mark.parametrize('name', list(CASES))
def test_singularity_pass(name: str, runs: dict[str, Run], recorded: dict[str, Recorded]
                          ) -> None:
    rec = get_recorded(name, runs, recorded)
    case, sc, bag = rec.run.case, rec.scenario, rec.bag
    tag = f'[singularities:{name}]'
    dt = 1.0 / sc.sim.rate_hz
    print(f'\n{tag} {len(bag.js_ns)} joint states, {len(bag.cmd)} commands, '
          f'{len(bag.bag.des_ns)} desired poses, {len(bag.diag)} controller diagnostics; graph '
          f'{rec.run.wall_s:.1f} s wall')

    # --- joint speeds (and the command ramp) from the bag
    cmd_ratio = np.abs(bag.cmd) / VMAX
    js_ratio = np.abs(bag.js_qd) / VMAX
    cmd_accel = np.abs(np.diff(bag.cmd, axis=0)).max() / dt
    print(f'{tag} peak |q_dot| / limit: commands {cmd_ratio.max():.3f} (joint '
          f'{cmd_ratio.max(axis=0).argmax() + 1}), joint_states {js_ratio.max():.3f}; peak '
          f'command change {cmd_accel:.2f} rad/s^2 (limit {DEFAULT_MAX_JOINT_ACCELERATION:g})')

    # --- how close the arm came (our own SVD of J at every recorded state)
    sig = sigma_min(bag.js_q)
    dist = distance(name, bag.js_q)
    k_min = int(np.argmin(sig))
    below = sig < DEFAULT_SIGMA_THRESHOLD
    t_in, t_out = bag.js_t[below].min(), bag.js_t[below].max()
    t_motion = bag.path_start_ns * 1e-9
    print(f'{tag} min sigma_min {sig.min():.3e} at motion +{bag.js_t[k_min] - t_motion:.3f} s '
          f'(q = {np.round(bag.js_q[k_min], 4).tolist()}); {case.distance_label} '
          f'{dist.min():.3e}; below the damping threshold {DEFAULT_SIGMA_THRESHOLD:g} for '
          f'{int(below.sum())} states, motion +{t_in - t_motion:.3f} .. '
          f'+{t_out - t_motion:.3f} s')

    # --- what the controller reported on /diagnostics
    diag_t = np.array([s for s, _ in bag.diag]) * 1e-9
    status = [v['status'] for _, v in bag.diag]
    singular = [i for i, s in enumerate(status) if s in ('damped', 'saturated')]
    dtol = 0.05  # s: a report is stamped on the node's clock, next to the cycle's stamp
    for i in singular:
        print(f'{tag} /diagnostics at motion +{diag_t[i] - t_motion:.3f} s: status '
              f'{status[i]}, sigma_min {bag.diag[i][1]["sigma_min"]}, damping '
              f'{bag.diag[i][1]["damping"]}')
    last = bag.diag[-1][1]
    damped_cycles = int(last.get('cycles_damped', 0))
    print(f'{tag} last report: cycles {last["cycles"]}, damped {damped_cycles}, counts '
          f'{ {k: v for k, v in last.items() if k.startswith("cycles_")} }')

    # --- tracking error: FK of the recorded states against the desired pose the controller
    # uses at their stamp
    # (Over the span of complete pose + twist pairs: before planner_node waited for its last
    # samples to be acknowledged at exit, a bag once lacked the final twist.)
    des_ns = bag.samples.ns
    # (Up to the last answer: the planner sends its samples two periods ahead, and the
    # graph is stopped with a joint state or two unanswered.)
    moving = (bag.js_ns >= des_ns[0]) & (bag.js_ns <= min(des_ns[-1], bag.te_ns.max()))
    s_ns = bag.js_ns[moving]
    p_des, R_des, v_des, w_des = desired_at(bag, s_ns)
    T_act = forward_kinematics(bag.js_q[moving], MODEL)
    ep = p_des - T_act[:, :3, 3]
    eo = siciliano_eo(R_des, T_act[:, :3, :3])
    ep_n, eo_n = np.linalg.norm(ep, axis=1), np.linalg.norm(eo, axis=1)
    t_s = s_ns * 1e-9
    in_pass = (t_s >= t_in) & (t_s <= t_out)
    # The controller's own errors (controller_state, stamped with the joint state it answers)
    # are the same error: compare where both exist.
    te_index = {int(s): i for i, s in enumerate(bag.te_ns)}
    both = [i for i, s in enumerate(s_ns) if int(s) in te_index]
    te = bag.te[[te_index[int(s_ns[i])] for i in both]]
    te_diff = max(np.abs(te[:, :3] - ep[both]).max(), np.abs(te[:, 3:] - eo[both]).max())
    # Recovery: at the end of the planner's hold (its last sample) and at the last state.
    hold_end = min(int(np.searchsorted(s_ns, des_ns[-1])), len(s_ns) - 1)
    p_last, R_last = bag.samples.p[-1], bag.samples.R[-1]
    T_final = forward_kinematics(bag.js_q[-1], MODEL)
    ep_final = float(np.linalg.norm(p_last - T_final[:3, 3]))
    eo_final = float(np.linalg.norm(siciliano_eo(R_last, T_final[:3, :3])))
    print(f'{tag} tracking error: max |ep| {ep_n.max() * 1e3:.3f} mm (in the pass '
          f'{ep_n[in_pass].max() * 1e3:.3f} mm), max |eo| {eo_n.max() * 1e3:.3f} mrad (in the '
          f'pass {eo_n[in_pass].max() * 1e3:.3f} mrad); bounds {case.max_ep * 1e3:g} mm, '
          f'{case.max_eo * 1e3:g} mrad; controller_state vs FK: {te_diff:.1e} over '
          f'{len(both)} states')
    print(f'{tag} recovery: end of hold |ep| {ep_n[hold_end]:.2e} m, |eo| {eo_n[hold_end]:.2e} '
          f'rad; last state (+{bag.js_t[-1] - des_ns[-1] * 1e-9:.2f} s) |ep| {ep_final:.2e} m, '
          f'|eo| {eo_final:.2e} rad')

    # --- the undamped eq 52: closed loop on the same scenario, and at the recorded states
    ucfg = undamped_config(sc)
    t_end = sc.planner.start_delay + sc.planner.duration + 0.5
    und = simulate(sc, ucfg, total_time=t_end)
    und_speed = float((np.abs(und.q_dot) / VMAX).max())
    und_joint = int((np.abs(und.q_dot) / VMAX).max(axis=0).argmax()) + 1
    und_accel = float(np.abs(np.diff(und.q_dot, axis=0)).max() / dt)
    und_sigma = sigma_min(und.q)
    und_ep = float(np.linalg.norm(und.ep, axis=1).max())
    und_eo = float(np.linalg.norm(und.eo, axis=1).max())
    at_states = np.array([
        pose_control_law(q, p, R, v, w, ucfg).q_dot
        for q, p, R, v, w in zip(bag.js_q[moving], p_des, R_des, v_des, w_des)])
    at_ratio = np.abs(at_states) / VMAX
    k_at = int(at_ratio.max(axis=1).argmax())
    print(f'{tag} undamped eq 52 closed loop (offline): peak |q_dot| {und_speed:.3g}x the '
          f'speed limit (joint {und_joint}), peak command change {und_accel:.3g} rad/s^2 = '
          f'{und_accel / DEFAULT_MAX_JOINT_ACCELERATION:.3g}x the acceleration limit, min '
          f'sigma_min {und_sigma.min():.2e}, max |ep| {und_ep * 1e3:.3f} mm, |eo| '
          f'{und_eo * 1e3:.3f} mrad')
    print(f'{tag} undamped eq 52 at the recorded states and desired samples: peak |q_dot| '
          f'{at_ratio.max():.3g}x the speed limit (motion +{t_s[k_at] - t_motion:.3f} s, '
          f'sigma_min there {sigma_min(bag.js_q[moving][k_at:k_at + 1])[0]:.2e}); the damped '
          f'graph: {cmd_ratio.max():.3f}x')

    # --- assertions (all measured above)
    assert np.all(np.isfinite(bag.cmd))
    assert cmd_ratio.max() <= 1.0 + 1e-12
    assert js_ratio.max() <= 1.0 + 1e-12
    assert cmd_accel <= DEFAULT_MAX_JOINT_ACCELERATION * (1.0 + 1e-9)
    assert sig.min() < case.sigma_bound < DEFAULT_SIGMA_THRESHOLD
    assert dist.min() < case.distance_bound
    if name == 'wrist':  # through: q5 changes sign, the damped arm does not flip the wrist
        assert bag.js_q[0, 4] > 0.2 and bag.js_q[-1, 4] < -0.2
    # /diagnostics: damped during the pass (reported at once when it starts), only there.
    assert singular, f'no damped / saturated status on /diagnostics: {sorted(set(status))}'
    assert abs(diag_t[singular[0]] - t_in) <= dtol
    for i in singular:
        assert t_in - dtol <= diag_t[i] <= t_out + dtol
        assert float(bag.diag[i][1]['sigma_min']) < DEFAULT_SIGMA_THRESHOLD
        if status[i] == 'damped':
            assert float(bag.diag[i][1]['damping']) > 0.0
    assert damped_cycles == int(below.sum())
    # Tracking error bounded during the motion, gone after it.
    assert te_diff < 1e-12
    # (every state from the motion's start on; the first one or two holding states may come
    # before the controller's first desired sample)
    assert set(range(int(np.searchsorted(s_ns, bag.path_start_ns)), len(s_ns))) <= set(both)
    assert ep_n.max() < case.max_ep and eo_n.max() < case.max_eo
    assert ep_n[hold_end] < FINAL_ERROR and eo_n[hold_end] < FINAL_ERROR
    assert ep_final <= ep_n[hold_end] * (1 + 1e-3) + 1e-12
    assert eo_final <= eo_n[hold_end] * (1 + 1e-3) + 1e-12
    # The undamped law, same scenario.
    if case.min_speed_factor is not None:
        assert und_speed > case.min_speed_factor
    if case.max_speed_factor is not None:
        assert und_speed < case.max_speed_factor
    assert und_accel / DEFAULT_MAX_JOINT_ACCELERATION > case.min_accel_factor
    if case.min_speed_factor_at_states is not None:
        assert at_ratio.max() > case.min_speed_factor_at_states


@pytest.mark.parametrize('name', list(CASES))
def test_lockstep_graph_equals_offline_simulation(name: str, runs: dict[str, Run],
                                                  recorded: dict[str, Recorded]) -> None:
    """The recorded joint trajectory equals offline.simulate of the same scenario (as in
    test_end_to_end for report_4_3)."""
    rec = get_recorded(name, runs, recorded)
    sc, bag = rec.scenario, rec.bag
    k = offline_steps(bag.js_ns, bag.path_start_ns, sc.sim.rate_hz,
                      int(round(motion_start(sc) * sc.sim.rate_hz)))
    use = (k >= 0) & (bag.js_ns <= bag.te_ns[-1])  # while the controller answered
    res = simulate(sc, total_time=(int(k[use].max()) + 1) / sc.sim.rate_hz)
    diff = float(np.abs(bag.js_q[use] - res.q[k[use]]).max())
    print(f'\n[singularities:{name}] lockstep vs offline: {int(use.sum())} steps '
          f'({int(use.sum()) / sc.sim.rate_hz:.2f} s of sim time), max |q_graph - q_offline| = '
          f'{diff:.3e} rad')
    assert use.sum() > (sc.planner.duration + sc.planner.hold_time) * sc.sim.rate_hz
    assert diff <= EQUALITY

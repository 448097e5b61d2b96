"""Offline closed loop: the planner, controller and sim runtimes stepped as the graph does.

No ROS: :func:`simulate` steps the very runtimes the nodes run (:class:`PlannerRuntime`,
:class:`ControllerRuntime`, :class:`SimRuntime`) through the lockstep protocol, with the
configurations the scenario's node sections give: the sim offers a joint state, the planner
publishes the desired samples of its grid up to two periods ahead, the controller answers the
joint state with the sample in force carried to its stamp, and the sim steps one period with
that answer's command (zero-order hold, like a velocity-controlled UR). A lockstep graph run
therefore equals this one, and this is the reference a real-time run is compared with.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ur10_bringup.scenario import Scenario
from ur10_controller.controller_config import ControllerConfig
from ur10_controller.law import ControlOutput, CycleStatus
from ur10_controller.runtime import ControllerRuntime
from ur10_kinematics import (
    euler_xyz_intrinsic_from_rotation,
    forward_kinematics_and_jacobian,
    KinematicSimulator,
    orientation_error,
)
from ur10_kinematics.differential import damped_solve
from ur10_planner.motion_plan import MotionPlan
from ur10_planner.runtime import PlannerRuntime
from ur10_sim.runtime import SimRuntime

ORIENTATION_ERROR_MODES = ('siciliano', 'euler_naive')
"""``siciliano``: eq 52 as specified. ``euler_naive``: the likely mistake of the report: the
orientation handled in X-Y-Z Euler angles (as CoppeliaSim reports them and as the report plots
them) -- error = difference of Euler angles, feed-forward = time derivative of the desired
Euler angles -- and fed to the geometric Jacobian as if they were angular velocities. Kept
only to show the difference."""


@dataclass
class SimulationResult:
    """Time series of one offline run (row k = time t[k], before the step's command acts).

    Attributes:
        t: (N,) s since the start of the run.
        motion_start: s, when the planner started moving (start_delay).
        motion_end: s, when the planned motion ended.
        q: (N, 6) joint positions, rad; q_dot: (N, 6) joint velocity commands, rad/s.
        p_des, p_act: (N, 3) desired and actual tool positions, m, base frame.
        R_des, R_act: (N, 3, 3) desired and actual tool orientations.
        ep: (N, 3) position error, m; eo: (N, 3) Siciliano orientation error.
        sigma_min: (N,) smallest singular value of J.
        status: (N,) CycleStatus values.
    """

    t: NDArray[np.float64]
    motion_start: float
    motion_end: float
    q: NDArray[np.float64]
    q_dot: NDArray[np.float64]
    p_des: NDArray[np.float64]
    R_des: NDArray[np.float64]
    p_act: NDArray[np.float64]
    R_act: NDArray[np.float64]
    ep: NDArray[np.float64]
    eo: NDArray[np.float64]
    sigma_min: NDArray[np.float64]
    status: list[str] = field(default_factory=list)

    def summary(self, velocity_limits: NDArray[np.float64] | None = None) -> dict[str, Any]:
        """Return the headline numbers (m, rad, rad/s) of the run as a JSON-able dict."""
        ep_n = np.linalg.norm(self.ep, axis=1)
        eo_n = np.linalg.norm(self.eo, axis=1)
        moving = (self.t >= self.motion_start) & (self.t <= self.motion_end)
        out: dict[str, Any] = {
            'samples': int(self.t.size),
            'duration_s': float(self.t[-1] - self.t[0]) if self.t.size else 0.0,
            'max_position_error_during_motion_m': float(ep_n[moving].max()),
            'max_orientation_error_during_motion_rad': float(eo_n[moving].max()),
            'max_position_error_m': float(ep_n.max()),
            'max_orientation_error_rad': float(eo_n.max()),
            'final_position_error_m': float(ep_n[-1]),
            'final_orientation_error_rad': float(eo_n[-1]),
            'rms_position_error_during_motion_m': float(np.sqrt(np.mean(ep_n[moving] ** 2))),
            'max_joint_speed_rad_s': np.abs(self.q_dot).max(axis=0).tolist(),
            'min_sigma': float(np.nanmin(self.sigma_min)),
            'status_counts': {s: self.status.count(s) for s in sorted(set(self.status))},
        }
        if velocity_limits is not None:
            out['max_speed_over_limit'] = float(
                (np.abs(self.q_dot) / velocity_limits).max())
        return out


def _naive_euler_law(q: NDArray[np.float64], p_des: NDArray[np.float64],
                     R_des: NDArray[np.float64], v_des: NDArray[np.float64],
                     w_des: NDArray[np.float64], config: ControllerConfig) -> ControlOutput:
    """Eq 52's shape with the Euler-angle difference in place of eo and no L (a mistake)."""
    T, J = forward_kinematics_and_jacobian(q, config.model)
    ep = p_des - T[:3, 3]
    d_euler = (euler_xyz_intrinsic_from_rotation(R_des)
               - euler_xyz_intrinsic_from_rotation(T[:3, :3]) + np.pi) % (2 * np.pi) - np.pi
    twist = np.concatenate((v_des + config.Kp @ ep, w_des + config.Ko @ d_euler))
    q_dot, s, lam = damped_solve(J, twist, config.sigma_threshold, config.max_damping)
    limits = config.model.velocity_limits
    peak = float(np.max(np.abs(q_dot) / limits))
    if peak > 1.0:
        q_dot = q_dot / peak
    # Report the true (Siciliano) error so both runs are measured the same way.
    eo = orientation_error(R_des, T[:3, :3])
    return ControlOutput(q_dot=q_dot, status=CycleStatus.OK, T_base_tool=T, ep=ep, eo=eo,
                         sigma_min=float(s[-1]), damping=lam, p_des=p_des, R_des=R_des)


def plan_for(scenario: Scenario) -> MotionPlan:
    """Return the planner's plan of a scenario from the sim's start, as planner_node plans it.

    Raises:
        GoalRejectedError: the planner refuses it (load_scenario checks this already).
    """
    return scenario.plan()


def motion_start(scenario: Scenario) -> float:
    """Return when the planner starts the motion, s after the first joint state.

    That is its first desired sample at or after ``start_delay``: the samples lie on a grid
    of 1 / its rate_hz from the first joint state.
    """
    planner = scenario.planner
    period_ns = int(round(1e9 / planner.rate_hz))
    return float(-(-int(round(planner.start_delay * 1e9)) // period_ns) * period_ns) * 1e-9


def simulate(scenario: Scenario, config: ControllerConfig | None = None,
             orientation_error_mode: str = 'siciliano',
             total_time: float | None = None) -> SimulationResult:
    """Run a scenario in closed loop, offline.

    Args:
        scenario: the nodes' configurations (see :func:`load_scenario`).
        config: the law's configuration instead of the scenario's controller section (for
            studies: other gains, no velocity limits, ...).
        orientation_error_mode: one of ORIENTATION_ERROR_MODES ('euler_naive' replays the
            report's mistake: desired sampled at every step, no ramp).
        total_time: s; default start_delay + motion + hold_time + settle_time. With a
            timeline (events_file) the default is until the planner has nothing more to do,
            then hold_time + settle_time.

    Returns:
        The :class:`SimulationResult` (p_des / R_des: the desired pose the controller used
        at each step, carried to t_k).

    Raises:
        ValueError: an unknown orientation_error_mode, or 'euler_naive' with a timeline.
        RuntimeError: a joint state left unanswered (the planner published no sample after
            it), which the lockstep protocol rules out.
    """
    if orientation_error_mode not in ORIENTATION_ERROR_MODES:
        raise ValueError(f'orientation_error_mode must be one of {ORIENTATION_ERROR_MODES}')
    cfg = config or scenario.controller.law
    if scenario.has_timeline:
        if orientation_error_mode != 'siciliano':
            raise ValueError('a timeline runs with the siciliano orientation error only')
        return _simulate_timeline(scenario, cfg, total_time)
    segment = plan_for(scenario)
    dt_ns = int(round(1e9 / scenario.sim.rate_hz))
    start_ns = int(round(motion_start(scenario) * 1e9))
    t_end = total_time if total_time is not None else (
        start_ns * 1e-9 + segment.duration + scenario.planner.hold_time + scenario.settle_time)
    n = int(round(t_end / (dt_ns * 1e-9))) + 1
    log = _Log(n)
    if orientation_error_mode == 'euler_naive':
        t = np.asarray(np.arange(n, dtype=np.int64) * dt_ns * 1e-9, dtype=np.float64)
        sim = KinematicSimulator.from_joint_positions(scenario.sim.q_start, scenario.model)
        _simulate_naive(scenario, cfg, segment, sim, t, log)
    else:
        t = _step_runtimes(scenario, cfg, n, log)
    return SimulationResult(t=t, motion_start=start_ns * 1e-9,
                            motion_end=start_ns * 1e-9 + segment.duration, q=log.q,
                            q_dot=log.q_dot, p_des=log.p_des, R_des=log.R_des,
                            p_act=log.p_act, R_act=log.R_act, ep=log.ep, eo=log.eo,
                            sigma_min=log.sigma, status=log.status)


TIMELINE_GIVE_UP_S = 600.0
"""s of simulated time after a timeline's last event after which the offline run stops with
an error (its planner still had something to do)."""


def _simulate_timeline(scenario: Scenario, cfg: ControllerConfig,
                       total_time: float | None) -> SimulationResult:
    """A scenario with a timeline: stepped until its planner is done, then hold + settle."""
    dt = 1.0 / scenario.sim.rate_hz
    extra = scenario.planner.hold_time + scenario.settle_time
    chunk = int(round(60.0 / dt))  # steps per pass: the planner's end is not known ahead
    fixed = None if total_time is None else int(round(total_time / dt)) + 1
    log = _Log(fixed or chunk)
    runner = _Stepper(scenario, cfg)
    start: float | None = None
    end: float | None = None
    give_up = scenario.planner.timeline[-1].t + TIMELINE_GIVE_UP_S
    k = 0
    while fixed is None or k < fixed:
        if k == log.n:
            if fixed is None and runner.t(k - 1) > give_up:
                raise RuntimeError(f'the planner had not finished {TIMELINE_GIVE_UP_S:g} s '
                                   'after the last timeline event (a goal that never ends?)')
            log.grow(chunk)
        runner.step(k, log)
        planner = runner.planner
        if start is None and planner.plan_start_ns is not None:
            start = (planner.plan_start_ns - runner.first_ns) * 1e-9
        k += 1
        done = planner.finished_ns
        end = None if done is None else (done - runner.first_ns) * 1e-9
        if fixed is None and end is not None and runner.t(k - 1) >= end + extra:
            break
    log.trim(k)
    t = np.asarray([runner.t(i) for i in range(k)], dtype=np.float64)
    last = float(t[-1]) if k else 0.0
    return SimulationResult(t=t, motion_start=start if start is not None else last,
                            motion_end=end if end is not None else last, q=log.q,
                            q_dot=log.q_dot, p_des=log.p_des, R_des=log.R_des,
                            p_act=log.p_act, R_act=log.R_act, ep=log.ep, eo=log.eo,
                            sigma_min=log.sigma, status=log.status)


def _ignore(severity: int, text: str) -> None:
    """The runtimes' log lines: an offline run reports through its result instead."""


class _Stepper:
    """The three runtimes in lockstep, one joint state per :meth:`step`."""

    def __init__(self, scenario: Scenario, law: ControllerConfig) -> None:
        self.sim = SimRuntime(replace(scenario.sim, lockstep=True), _ignore)
        # The planner keeps holding its goal (a graph's exits after hold_time; the controller
        # then holds the last sample, which commands the same).
        self.planner = PlannerRuntime(replace(scenario.planner, lockstep=True,
                                              exit_when_done=False, wait_for_subscribers=0))
        settings = replace(scenario.controller, law=law, lockstep=True, wait_for_subscribers=0)
        self.first_ns = self.sim.sim_ns
        self.controller = ControllerRuntime(settings, lambda: (1, 1, 1), _ignore,
                                            self.first_ns)
        self.state = self.sim.joint_state(self.first_ns)
        self.stamps: list[int] = []

    def t(self, k: int) -> float:
        """S since the first joint state of step k (taken already)."""
        return (self.stamps[k] - self.first_ns) * 1e-9

    def step(self, k: int, log: _Log) -> None:
        """Offer joint state k, answer it, step the sim one period; row k of log."""
        state = self.state
        q, q_dot = np.array(state.q), np.array(state.q_dot)
        for sample in self.planner.on_joint_state(state.stamp_ns, q, state.stamp_ns).samples:
            self.controller.on_desired_pose(sample.stamp_ns, sample.T_base_tool, 0)
            self.controller.on_desired_twist(sample.stamp_ns, sample.twist)
        answers = self.controller.on_joint_state(state.stamp_ns, q, q_dot, 0, None, 0)
        if len(answers) != 1:
            raise RuntimeError(f'joint state {k} at {state.stamp_ns} ns was not answered')
        out = answers[0].output
        self.stamps.append(state.stamp_ns)
        log.record(k, q, out)
        self.sim.on_command(out.q_dot, 0)  # lockstep: it counts on sim time
        self.sim.on_answer(state.stamp_ns, out.q_dot)
        self.state, _ = self.sim.lockstep_step()


def _step_runtimes(scenario: Scenario, law: ControllerConfig, n: int,
                   log: _Log) -> NDArray[np.float64]:
    """N joint states through the three runtimes in lockstep; returns their times (s)."""
    runner = _Stepper(scenario, law)
    for k in range(n):
        runner.step(k, log)
    return np.asarray([runner.t(k) for k in range(n)], dtype=np.float64)


class _Log:
    """Per-step arrays of a run (see :class:`SimulationResult`)."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.q = np.empty((n, 6))
        self.q_dot = np.empty((n, 6))
        self.p_des = np.empty((n, 3))
        self.R_des = np.empty((n, 3, 3))
        self.p_act = np.empty((n, 3))
        self.R_act = np.empty((n, 3, 3))
        self.ep = np.empty((n, 3))
        self.eo = np.empty((n, 3))
        self.sigma = np.empty(n)
        self.status: list[str] = []

    _ARRAYS = ('q', 'q_dot', 'p_des', 'R_des', 'p_act', 'R_act', 'ep', 'eo', 'sigma')

    def grow(self, more: int) -> None:
        """Room for ``more`` rows after the present ones."""
        for name in self._ARRAYS:
            a = getattr(self, name)
            setattr(self, name, np.concatenate([a, np.empty((more,) + a.shape[1:])]))
        self.n += more

    def trim(self, n: int) -> None:
        """Keep the first n rows."""
        for name in self._ARRAYS:
            setattr(self, name, getattr(self, name)[:n])
        self.n = n

    def record(self, k: int, q: NDArray[np.float64], out: ControlOutput) -> None:
        assert out.T_base_tool is not None
        self.q[k] = q
        self.q_dot[k] = out.q_dot
        self.p_act[k] = out.T_base_tool[:3, 3]
        self.R_act[k] = out.T_base_tool[:3, :3]
        self.ep[k] = out.ep
        self.eo[k] = out.eo
        assert out.p_des is not None and out.R_des is not None
        self.p_des[k] = out.p_des
        self.R_des[k] = out.R_des
        self.sigma[k] = out.sigma_min
        self.status.append(out.status.value)


def _simulate_naive(scenario: Scenario, cfg: ControllerConfig, segment: MotionPlan,
                    sim: KinematicSimulator, t: NDArray[np.float64], log: _Log) -> None:
    """The report's controller as it was: Euler-angle error and rates, every step, no ramp."""
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0 / scenario.sim.rate_hz
    desired = segment.sample(np.clip(t - scenario.planner.start_delay, 0.0, segment.duration))
    euler = np.unwrap(np.array([euler_xyz_intrinsic_from_rotation(R)
                                for R in desired.rotation]), axis=0)
    w_des = np.gradient(euler, dt, axis=0)  # Euler rates, not an angular velocity
    for k in range(len(t)):
        out = _naive_euler_law(sim.q, desired.position[k], desired.rotation[k],
                               desired.linear_velocity[k], w_des[k], cfg)
        log.record(k, sim.q, out)
        sim.set_command(out.q_dot, t[k])
        sim.step(t[k], dt)

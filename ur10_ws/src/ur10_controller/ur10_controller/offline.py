"""Offline closed-loop simulation: planner core + eq 52 controller core + simulator core.

No ROS: the three cores are stepped exactly as the node graph runs them. The planner's
desired samples come at its own rate (``planner_node`` ``rate_hz``, on a grid from the first
joint state, the motion starting at the first grid point after ``start_delay``); at step k
of the sim rate the simulator's joint positions q_k are measured, the controller
(:class:`PoseController`, as controller_node runs it) takes the newest desired sample stamped
at or before t_k, carries it along its twist to t_k and computes the command, and the
simulator holds that command for dt (zero-order hold, like a velocity-controlled UR). This is
the reference a graph run is compared with (a lockstep run equals it).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ur10_controller.controller_config import ControllerConfig
from ur10_controller.law import ControlOutput, CycleStatus
from ur10_controller.pose_controller import PoseController
from ur10_controller.scenario import Scenario
from ur10_kinematics import (
    euler_xyz_intrinsic_from_rotation,
    forward_kinematics_and_jacobian,
    KinematicSimulator,
    orientation_error,
)
from ur10_kinematics.differential import damped_solve
from ur10_planner import CartesianPlan, CartesianSegment
from ur10_planner.config import PlannerConfig, time_segment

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


def plan_for(scenario: Scenario) -> CartesianSegment:
    """Return the planner segment of a scenario, timed as planner_node times it.

    By the scenario's duration, else by its limits (planner_node's defaults for those it does
    not set): :func:`ur10_planner.config.time_segment`.
    """
    limits: dict[str, Any] = dict(scenario.limits)  # names of PlannerConfig's fields
    timing = PlannerConfig(duration=scenario.duration, **limits)
    return time_segment(scenario.T_base_start, scenario.T_base_goal, timing)


def motion_start(scenario: Scenario) -> float:
    """Return when the planner starts the motion, s after the first joint state.

    That is its first desired sample at or after ``start_delay``: the samples lie on a grid
    of 1 / its rate_hz from the first joint state.
    """
    period_ns = int(round(1e9 / scenario.desired_rate_hz))
    return float(-(-int(round(scenario.start_delay * 1e9)) // period_ns) * period_ns) * 1e-9


def simulate(scenario: Scenario, config: ControllerConfig | None = None,
             orientation_error_mode: str = 'siciliano',
             total_time: float | None = None) -> SimulationResult:
    """Run a scenario in closed loop, offline.

    Args:
        scenario: start, goal, timing and gains (see :func:`load_scenario`).
        config: controller configuration; default from the scenario's gains and limits
            (the command is ramped at its max_joint_acceleration as PoseController does,
            unless enforce_velocity_limits is False).
        orientation_error_mode: one of ORIENTATION_ERROR_MODES ('euler_naive' replays the
            report's mistake: desired sampled at every step, no ramp).
        total_time: s; default start_delay + motion + hold_time + settle_time.

    Returns:
        The :class:`SimulationResult` (p_des / R_des: the desired pose the controller used
        at each step, carried to t_k).
    """
    if orientation_error_mode not in ORIENTATION_ERROR_MODES:
        raise ValueError(f'orientation_error_mode must be one of {ORIENTATION_ERROR_MODES}')
    cfg = config or ControllerConfig.create(
        scenario.kp, scenario.ko, scenario.model,
        **{k: scenario.controller[k] for k in ('sigma_threshold', 'max_damping',
                                               'velocity_scale', 'max_joint_acceleration')
           if k in scenario.controller})
    segment = plan_for(scenario)
    dt_ns = int(round(1e9 / scenario.rate_hz))
    dt = dt_ns * 1e-9
    period_ns = int(round(1e9 / scenario.desired_rate_hz))
    start_ns = int(round(motion_start(scenario) * 1e9))
    t_end = total_time if total_time is not None else (
        start_ns * 1e-9 + segment.duration + scenario.hold_time + scenario.settle_time)
    n = int(round(t_end / dt)) + 1
    # Times from integer nanoseconds, as the graph's stamps: a joint state and a desired
    # sample of the same instant then compare equal (which sample is in force must not
    # depend on rounding).
    t: NDArray[np.float64] = np.asarray(np.arange(n, dtype=np.int64) * dt_ns * 1e-9,
                                        dtype=np.float64)
    sim = KinematicSimulator.from_joint_positions(scenario.q_start, scenario.model)
    log = _Log(n)
    if orientation_error_mode == 'euler_naive':
        _simulate_naive(scenario, cfg, segment, sim, t, log)
    else:
        plan = CartesianPlan(scenario.T_base_start, [segment.T_goal],
                             durations=[segment.duration])
        controller = PoseController(cfg, float(scenario.controller.get('desired_timeout',
                                                                       0.1)))
        T_hold = scenario.T_base_start
        next_ns = 0
        for k in range(n):
            t_ns = k * dt_ns
            while next_ns <= t_ns:  # the planner's samples published by now
                if next_ns < start_ns:
                    controller.set_desired(next_ns * 1e-9, T_hold, None, stamp=next_ns * 1e-9)
                else:
                    tp = (next_ns - start_ns) * 1e-9
                    if tp <= plan.duration:
                        s = plan.sample(tp)
                        controller.set_desired(next_ns * 1e-9, s.T_base_tool, s.twist,
                                               stamp=next_ns * 1e-9)
                    else:  # after the motion the planner holds its goal
                        controller.set_desired(next_ns * 1e-9, plan.T_goal, None,
                                               stamp=next_ns * 1e-9)
                next_ns += period_ns
            out = controller.update(float(t[k]), sim.q, stamp=float(t[k]),
                                    q_dot_measured=sim.q_dot)
            log.record(k, sim.q, out)
            sim.set_command(out.q_dot, t[k])
            sim.step(t[k], dt)
    return SimulationResult(t=t, motion_start=start_ns * 1e-9,
                            motion_end=start_ns * 1e-9 + segment.duration, q=log.q,
                            q_dot=log.q_dot, p_des=log.p_des, R_des=log.R_des,
                            p_act=log.p_act, R_act=log.R_act, ep=log.ep, eo=log.eo,
                            sigma_min=log.sigma, status=log.status)


class _Log:
    """Per-step arrays of a run (see :class:`SimulationResult`)."""

    def __init__(self, n: int) -> None:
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


def _simulate_naive(scenario: Scenario, cfg: ControllerConfig, segment: CartesianSegment,
                    sim: KinematicSimulator, t: NDArray[np.float64], log: _Log) -> None:
    """The report's controller as it was: Euler-angle error and rates, every step, no ramp."""
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0 / scenario.rate_hz
    desired = segment.sample(np.clip(t - scenario.start_delay, 0.0, segment.duration))
    euler = np.unwrap(np.array([euler_xyz_intrinsic_from_rotation(R)
                                for R in desired.rotation]), axis=0)
    w_des = np.gradient(euler, dt, axis=0)  # Euler rates, not an angular velocity
    for k in range(len(t)):
        out = _naive_euler_law(sim.q, desired.position[k], desired.rotation[k],
                               desired.linear_velocity[k], w_des[k], cfg)
        log.record(k, sim.q, out)
        sim.set_command(out.q_dot, t[k])
        sim.step(t[k], dt)

"""Offline closed-loop simulation: planner core + eq 52 controller core + simulator core.

No ROS: the three cores are stepped at the sim rate exactly as the node graph runs them. At
step k the simulator's joint positions q_k are measured, the controller computes the command
from the desired sample at t_k, and the simulator holds that command for dt (zero-order hold,
like a velocity-controlled UR). This is the reference a graph run is compared with.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ur10_controller.control_law import (
    AccelerationLimiter,
    ControllerConfig,
    ControlOutput,
    CycleStatus,
    limit_acceleration,
    pose_control_law,
)
from ur10_controller.scenario import Scenario
from ur10_kinematics import (
    euler_xyz_intrinsic_from_rotation,
    forward_kinematics_and_jacobian,
    KinematicSimulator,
)
from ur10_kinematics.differential import damped_solve
from ur10_planner import CartesianSegment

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
    M = R_des @ T[:3, :3].T
    eo = 0.5 * np.array([M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1]])
    return ControlOutput(q_dot=q_dot, status=CycleStatus.OK, T_base_tool=T, ep=ep, eo=eo,
                         sigma_min=float(s[-1]), damping=lam)


def plan_for(scenario: Scenario) -> CartesianSegment:
    """Return the planner segment of a scenario (duration given or from its limits)."""
    if scenario.duration > 0.0:
        return CartesianSegment(scenario.T_base_start, scenario.T_base_goal,
                                duration=scenario.duration)
    return CartesianSegment.with_limits(scenario.T_base_start, scenario.T_base_goal,
                                        **scenario.limits)


def simulate(scenario: Scenario, config: ControllerConfig | None = None,
             orientation_error_mode: str = 'siciliano',
             total_time: float | None = None) -> SimulationResult:
    """Run a scenario in closed loop, offline.

    Args:
        scenario: start, goal, timing and gains (see :func:`load_scenario`).
        config: controller configuration; default from the scenario's gains and limits
            (the command is ramped at its max_joint_acceleration as PoseController does,
            unless enforce_velocity_limits is False or the mode is 'euler_naive').
        orientation_error_mode: one of ORIENTATION_ERROR_MODES.
        total_time: s; default start_delay + motion + hold_time + settle_time.

    Returns:
        The :class:`SimulationResult`.
    """
    if orientation_error_mode not in ORIENTATION_ERROR_MODES:
        raise ValueError(f'orientation_error_mode must be one of {ORIENTATION_ERROR_MODES}')
    cfg = config or ControllerConfig.create(
        scenario.kp, scenario.ko, scenario.model,
        **{k: scenario.controller[k] for k in ('sigma_threshold', 'max_damping',
                                               'velocity_scale', 'max_joint_acceleration')
           if k in scenario.controller})
    segment = plan_for(scenario)
    dt = 1.0 / scenario.rate_hz
    t_end = total_time if total_time is not None else (
        scenario.start_delay + segment.duration + scenario.hold_time + scenario.settle_time)
    n = int(round(t_end / dt)) + 1
    t: NDArray[np.float64] = np.arange(n, dtype=np.float64) * dt
    desired = segment.sample(np.clip(t - scenario.start_delay, 0.0, segment.duration))
    sim = KinematicSimulator.from_joint_positions(scenario.q_start, scenario.model)
    law = pose_control_law if orientation_error_mode == 'siciliano' else _naive_euler_law
    q_log = np.empty((n, 6))
    qd_log = np.empty((n, 6))
    p_act = np.empty((n, 3))
    R_act = np.empty((n, 3, 3))
    ep = np.empty((n, 3))
    eo = np.empty((n, 3))
    sig = np.empty(n)
    status: list[str] = []
    p_des, R_des = desired.position, desired.rotation
    v_des, w_des = desired.linear_velocity, desired.angular_velocity
    if orientation_error_mode == 'euler_naive':
        euler = np.unwrap(np.array([euler_xyz_intrinsic_from_rotation(R) for R in R_des]),
                          axis=0)
        w_des = np.gradient(euler, dt, axis=0)  # Euler rates, not an angular velocity
    # The naive mode replays the report's controller as it was: without a ramp.
    ramp = cfg.enforce_velocity_limits and orientation_error_mode == 'siciliano'
    limiter = AccelerationLimiter(cfg.max_joint_acceleration,
                                  cfg.model.velocity_limits * cfg.velocity_scale)
    for k in range(n):
        q_log[k] = sim.q
        out = law(sim.q, p_des[k], R_des[k], v_des[k], w_des[k], cfg)
        if ramp:  # the acceleration limit, as PoseController does
            out = limit_acceleration(out, limiter, float(t[k]), sim.q_dot)
        assert out.T_base_tool is not None
        qd_log[k] = out.q_dot
        p_act[k] = out.T_base_tool[:3, 3]
        R_act[k] = out.T_base_tool[:3, :3]
        ep[k] = out.ep
        eo[k] = out.eo
        sig[k] = out.sigma_min
        status.append(out.status.value)
        sim.set_command(out.q_dot, t[k])
        sim.step(t[k], dt)
    return SimulationResult(t=t, motion_start=scenario.start_delay,
                            motion_end=scenario.start_delay + segment.duration, q=q_log,
                            q_dot=qd_log, p_des=np.array(p_des), R_des=np.array(R_des),
                            p_act=p_act, R_act=R_act, ep=ep, eo=eo, sigma_min=sig,
                            status=status)

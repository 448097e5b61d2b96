"""A stop or a replace of the running plan: where it comes to rest, and what replaces it.

:class:`ReplaceJob` plans the replacing program from there, in a thread of the node's (real
time) or at once (lockstep, offline).

Times are s on the running plan's wall axis (``t``) or its plan axis (``tau``); poses are in
the planner's ``frame_id`` (m); joints in rad, the model's convention.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ur10_kinematics import (
    continuous_inverse_kinematics_along,
    get_model,
    inverse_kinematics,
    KinematicsError,
)
from ur10_planner.config import PlannerSettings
from ur10_planner.errors import GoalRejectedError
from ur10_planner.goal_checks import check_program
from ur10_planner.goals import goal_source
from ur10_planner.motion_plan import MotionPlan
from ur10_planner.program import MotionProgram
from ur10_planner.replace import replace_plan, ReplacedPlan, stop_on_new_axis
from ur10_planner.stopping import RateRamp, stop_duration

DEFAULT_STOP_LINEAR_ACCELERATION = 0.5
"""m/s^2: the deceleration of a stop when max_linear_acceleration is 0 (duration-timed)."""
DEFAULT_STOP_ANGULAR_ACCELERATION = 1.0
"""rad/s^2: the same for max_angular_acceleration."""
STOP_IK_SAMPLES_PER_S = 200.0
"""Poses per second of plan time followed by IK to the joints where a stop ends."""


def stop_ramp_at(plan: MotionPlan, ramp: RateRamp | None, t: float,
                 cfg: PlannerSettings) -> RateRamp:
    """Return the ramp that brings ``plan`` to rest on its path from wall plan time t (s).

    Args:
        plan: the running plan.
        ramp: its rate (None: 1).
        t: s since the plan started (>= 0).
        cfg: the planner's acceleration limits and rate.
    """
    tau, rate = (t, 1.0) if ramp is None else ramp.warp(t)
    s = plan.sample(tau)
    T = stop_duration(rate * float(np.linalg.norm(s.twist[:3])),
                      rate * float(np.linalg.norm(s.twist[3:])),
                      cfg.max_linear_acceleration or DEFAULT_STOP_LINEAR_ACCELERATION,
                      cfg.max_angular_acceleration or DEFAULT_STOP_ANGULAR_ACCELERATION,
                      2.0 / cfg.rate_hz,
                      rate * rate * float(np.linalg.norm(s.linear_acceleration)),
                      rate * rate * float(np.linalg.norm(s.angular_acceleration)))
    return RateRamp(t, tau, rate, 0.0, T)


def joints_along(plan: MotionPlan, starts: Sequence[tuple[float, NDArray[np.float64]]],
                 q_ref: NDArray[np.float64], taus: Sequence[float],
                 model: str) -> list[NDArray[np.float64]]:
    """Return the joints (6,) rad ``plan`` has at each plan time of ``taus`` (ascending).

    Followed by IK from the start of the program they are in (``starts``: (plan time, joints)
    per program; before the first, ``q_ref``), so they are on the arm's branch (never a
    turn-shifted solution). One IK pass covers every time of one program.
    """
    out: list[NDArray[np.float64]] = []
    last = taus[-1]
    t_b, q_b = next(((t, q) for t, q in reversed(starts) if t <= taus[0]), (0.0, q_ref))
    n = int(min(max(np.ceil((last - t_b) * STOP_IK_SAMPLES_PER_S), 2), 20000))
    grid = np.union1d(np.linspace(t_b, last, n), np.asarray(taus, dtype=np.float64))
    T = plan.sample(grid).T_base_tool
    try:
        path = continuous_inverse_kinematics_along(T, q_b, model)
        for tau in taus:
            out.append(np.array(path[int(np.searchsorted(grid, tau))], dtype=np.float64))
    except KinematicsError:
        for tau in taus:
            k = int(np.searchsorted(grid, tau))
            out.append(np.array(inverse_kinematics(T[k], model, q_ref=q_b)[0],
                                dtype=np.float64))
    return out


ReplaceResult = tuple['MotionPlan | GoalRejectedError', 'ReplacedPlan | None',
                      NDArray[np.float64]]
"""What :meth:`ReplaceJob.compute` returns (see there)."""

REPLACE_LEAD_S = 0.3
"""s between a replace and its takeover in real time: the replacement is planned meanwhile
in a thread (tens of ms, more on a slow machine) while the running motion goes on."""


@dataclass(frozen=True)
class ReplaceJob:
    """A replace to plan: the running plan as it is when the new program takes over.

    The runtime returns one (an output) in real time (``defer_replace``); the node runs
    :meth:`compute` in a thread (it reads only these fields) and hands the result back with
    :meth:`PlannerRuntime.on_replace_planned`. In lockstep and offline the runtime computes
    it at once.

    Attributes:
        key, program: the new goal.
        takeover_ns: when the new program takes over (node clock, ns).
        plan, ramp, plan_start_ns, starts, q_ref: the running plan and its rate, start and
            joints (the runtime's, at the time of the replace).
        factor: the speed factor the new plan runs at.
        blend: the running motion may be taken over without a stop (steady rate > 0).
        cfg: the planner settings.
    """

    key: str
    program: MotionProgram
    takeover_ns: int
    plan: MotionPlan
    ramp: RateRamp | None
    plan_start_ns: int
    starts: tuple[tuple[float, NDArray[np.float64]], ...]
    q_ref: NDArray[np.float64]
    factor: float
    blend: bool
    cfg: PlannerSettings = field(repr=False)

    def compute(self) -> ReplaceResult:
        """Plan it, from the running plan's state at the takeover.

        The new program is planned on its own path as any goal is (IK, the joint position
        limits, its timing stretched for the joint speed and acceleration limits:
        :func:`check_program`); the sum with the braking only needs joints that follow it
        continuously within the position limits, else the running motion stops first and the
        new one starts from rest.

        Returns:
            (the new plan from where the stop rests, or its refusal; the replaced plan, or
            None where it must stop first; the joints (6,) rad at the takeover).
        """
        cfg = self.cfg
        t = max((self.takeover_ns - self.plan_start_ns) * 1e-9, 0.0)
        stop = stop_ramp_at(self.plan, self.ramp, t, cfg)
        q_now, q_A = joints_along(self.plan, self.starts, self.q_ref,
                                  [stop.tau_begin, stop.tau_end], cfg.model)
        T_A = self.plan.sample(stop.tau_end).T_base_tool
        try:
            new = check_program(self.program, T_A, q_A, cfg, goal_source(self.key))
        except GoalRejectedError as err:
            return err, None, q_now
        f = self.factor
        if not (self.blend and f > 0.0 and stop.rate_from == f):
            return new, None, q_now
        try:
            blended = replace_plan(
                new, self.plan, stop_on_new_axis(stop, f),
                (cfg.max_linear_acceleration or DEFAULT_STOP_LINEAR_ACCELERATION) / (f * f),
                (cfg.max_angular_acceleration or DEFAULT_STOP_ANGULAR_ACCELERATION) / (f * f),
                STOP_IK_SAMPLES_PER_S, max_linear_speed=(cfg.max_linear_speed / f) or None,
                max_angular_speed=(cfg.max_angular_speed / f) or None)
            n = max(int(np.ceil(blended.stop.t_end * STOP_IK_SAMPLES_PER_S)), 2)
            T = blended.sample(np.linspace(0.0, blended.stop.t_end, n)).T_base_tool
            q = continuous_inverse_kinematics_along(T, q_now, cfg.model)
        except (KinematicsError, ValueError):
            return new, None, q_now  # the joints cannot follow the sum: stop first
        model = get_model(cfg.model)
        if np.any(q < model.lower_limits) or np.any(q > model.upper_limits):
            return new, None, q_now  # the sum passes a joint limit (each part alone does not)
        return new, blended, q_now

r"""A replace without a stop: the new program starts while the old motion brakes on its path.

When a goal replaces a running motion, the old motion is brought to rest on its own path by
the stop of :mod:`ur10_planner.stopping` (its rate ramps from the rate in force to 0), ending
at the pose A. The new program is planned from A, from rest. Both then run at once, the new
program's motion added to what is left of the stop (all vectors in the planner frame):

    p(t) = p_new(t) + (p_stop(t) - p_A)
    R(t) = D(t) R_stop(t),  D(t) = R_new(t) R_A^T      (the new program's turn since A)
    v = v_new + v_stop,  w = w_new + D w_stop
    a = a_new + a_stop,  alpha = alpha_new + w_new x (D w_stop) + D alpha_stop

At the replace (t = 0) the new program is at A at rest with zero acceleration (its time law
starts from rest), so pose, twist and acceleration are the old motion's: continuous to second
order. When the stop ends (p_stop = p_A, at rest) the sum is the new program: from then on
the tool follows the new path exactly and reaches its goal.

During the overlap the acceleration is the sum of a braking and a starting one, each within
the limits alone; where the two add up beyond them (the new motion heading back against the
old one), the new program's start is delayed (it waits at A, at rest, in the sum) until the
sum's peak is no larger than the limits or the larger part's peak (:func:`replace_plan`). A
delay as long as the stop is no overlap at all: the old motion brakes to rest and the new one
starts from there at once.

Times here are on the new plan's axis (s); the stop's ramp is expressed on that axis too
(:func:`stop_on_new_axis`), so speed scaling of the new plan scales the rest of the stop with
it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ur10_kinematics.rotations import quaternion_multiply
from ur10_planner.motion_plan import MotionPlan
from ur10_planner.sections import RestSection
from ur10_planner.segment import PlanSample, sample_rows, SAMPLE_WIDTH
from ur10_planner.stopping import RateRamp

Array = NDArray[np.float64]


def stop_on_new_axis(stop: RateRamp, new_rate: float) -> RateRamp:
    """Return ``stop`` (a ramp to rest on the wall axis) on the axis of a plan run at new_rate.

    A plan run at the steady rate f has time tau = f t, so the stop's rate per unit of tau is
    its rate per s over f and it lasts f times as long.

    Args:
        stop: the old plan's stop, begun at wall plan time ``stop.t_begin`` (s).
        new_rate: the new plan's steady rate f (> 0).
    """
    if not new_rate > 0.0:
        raise ValueError(f'the new plan must run (rate > 0), got {new_rate!r}')
    return RateRamp(0.0, stop.tau_begin, stop.rate_from / new_rate, stop.rate_to / new_rate,
                    stop.duration * new_rate)


def _warp_rows(ramp: RateRamp, t: Array) -> tuple[Array, Array, Array]:
    """(tau, r, dr/dt) of ``ramp`` at the times t (s), (K,) each (vectorized warp)."""
    T = ramp.duration
    u = np.clip(t / T, 0.0, 1.0) if T > 0.0 else np.ones_like(t)
    u3 = u ** 3
    h = u3 * (10.0 - 15.0 * u + 6.0 * u * u)
    integral = u3 * u * (2.5 - 3.0 * u + u * u)
    step = ramp.rate_to - ramp.rate_from
    tau = ramp.tau_begin + T * (ramp.rate_from * u + step * integral)
    rate = ramp.rate_from + step * h
    slope = step * 30.0 * u * u * (1.0 - u) ** 2 / T if T > 0.0 else np.zeros_like(t)
    return tau, rate, slope


def delayed(plan: MotionPlan, delay: float) -> MotionPlan:
    """Return ``plan`` starting ``delay`` s later, at rest at its start pose until then."""
    if delay <= 0.0:
        return plan
    rest = MotionPlan([RestSection(plan.sample(0.0).data, delay)], plan.T_start, plan.q_goal,
                      [], [], source=plan.source)
    return rest.then(plan)


def _peaks(sample: PlanSample) -> tuple[float, float, float, float]:
    """Largest |linear| (m/s^2), |angular| (rad/s^2) acceleration, |v| (m/s), |w| (rad/s)."""
    return (float(np.max(np.linalg.norm(sample.linear_acceleration, axis=-1))),
            float(np.max(np.linalg.norm(sample.angular_acceleration, axis=-1))),
            float(np.max(np.linalg.norm(sample.linear_velocity, axis=-1))),
            float(np.max(np.linalg.norm(sample.angular_velocity, axis=-1))))


def replace_plan(new: MotionPlan, old: MotionPlan, stop: RateRamp, max_linear_acceleration: float,
                 max_angular_acceleration: float, samples_per_s: float = 200.0,
                 steps: int = 8, max_linear_speed: float | None = None,
                 max_angular_speed: float | None = None) -> ReplacedPlan:
    """Return the least-delayed :class:`ReplacedPlan` whose overlap keeps the limits.

    Delays of k / steps of the stop (k = 0 .. steps) are tried in turn; one is taken when,
    over the overlap sampled at ``samples_per_s`` per s of plan time, the sum's peak linear
    and angular accelerations and speeds are no larger than the limits or than the larger of
    its two parts' peaks (a stop begun while the plan itself brakes may exceed the
    acceleration limits a little on its own, :func:`ur10_planner.stopping.stop_duration`),
    and the delayed new plan lasts at least as long as the stop. The delay of the whole stop
    always is taken.

    Args:
        new: the new program's plan from where the stop ends, at rest (new plan's axis).
        old: the running plan.
        stop: its stop on the new plan's axis (:func:`stop_on_new_axis`).
        max_linear_acceleration: m/s^2 per (s of plan time)^2 (the wall limit over the new
            plan's rate squared).
        max_angular_acceleration: rad/s^2, the same.
        max_linear_speed: m/s per s of plan time (None: only the parts' peaks bound it).
        max_angular_speed: rad/s, the same.
        samples_per_s: samples of the overlap per s of plan time, for its peaks.
        steps: the delays tried are k / steps of the stop.
    """
    T = stop.t_end
    times = np.linspace(0.0, T, max(int(np.ceil(T * samples_per_s)), 2))
    stop_alone = _peaks(ReplacedPlan(new, old, stop, T).sample(times))
    limits = (max_linear_acceleration, max_angular_acceleration,
              max_linear_speed or 0.0, max_angular_speed or 0.0)
    for k in range(steps):
        delay = T * k / steps
        if new.duration + delay < T:
            continue  # it would end before the stop does, off its goal
        plan = ReplacedPlan(new, old, stop, delay)
        new_alone = _peaks(plan.new.sample(times))
        summed = _peaks(plan.sample(times))
        bounds = [max(limit, a, b) for limit, a, b in zip(limits, stop_alone, new_alone)]
        if all(x <= b * (1.0 + 1e-9) + 1e-12 for x, b in zip(summed, bounds)):
            return plan
    return ReplacedPlan(new, old, stop, T)


class ReplacedPlan(MotionPlan):
    """A new plan that took over from a running one without stopping (see the module).

    It samples as ``new`` (started ``delay`` s late) plus the rest of ``old``'s stop while
    that lasts, as ``new`` after; the timing table, goal and joints are ``new``'s. Queued
    programs follow it as they follow any plan (:meth:`then`).

    Args:
        new: the new program's plan, from the pose where the stop ends, at rest.
        old: the plan that was running (its own time axis).
        stop: the old plan's ramp to rest on the new plan's axis (:func:`stop_on_new_axis`),
            beginning at 0.
        delay: s the new program waits at rest before it starts.

    Attributes:
        new: ``new`` delayed (:func:`delayed`): the part this plan adds the stop to.
        delay: s.

    Raises:
        ValueError: the delayed new plan is shorter than the stop (the sum would end off
            its goal).
    """

    def __init__(self, new: MotionPlan, old: MotionPlan, stop: RateRamp,
                 delay: float = 0.0) -> None:
        new = delayed(new, delay)
        if new.duration < stop.t_end:
            raise ValueError(f'the new plan ({new.duration:.3f} s) is shorter than the stop '
                             f'it overlaps ({stop.t_end:.3f} s)')
        self.new, self.old, self.stop, self.delay = new, old, stop, delay
        end = old.sample(stop.tau_end)
        self._p_A = end.position.copy()
        self._R_A = end.rotation.copy()
        q_new_A = new.sample(0.0).quaternion_xyzw.copy()
        # The sum's quaternion q_new conj(q_new(0)) q_stop is the old plan's at t = 0; at the
        # stop's end it is +-q_new (q_stop there is the old plan's quaternion of A, of either
        # sign): after the stop the new plan's quaternions are given that sign too, so the
        # published quaternion never flips.
        self._q_A_inv = np.concatenate([-q_new_A[:3], q_new_A[3:]])
        self._flip = float(q_new_A @ end.quaternion_xyzw) < 0.0
        T_start = old.sample(stop.tau_begin).T_base_tool
        super().__init__(new.sections, T_start, new.q_goal, new.primitives, new.blends,
                         new.notes, new.source)

    def then(self, other: MotionPlan) -> MotionPlan:
        """Return this plan followed by ``other`` (from this one's goal, at rest)."""
        plan = ReplacedPlan(self.new.then(other), self.old, self.stop)
        plan.delay = self.delay
        return plan

    def sample(self, t: float | ArrayLike) -> PlanSample:
        """Return the desired pose, twist and acceleration at plan time(s) t (clamped).

        As :meth:`MotionPlan.sample`: a float gives scalar fields, an (N,) array a leading
        N axis; base-frame vectors, m, rad, s.
        """
        s = super().sample(t)
        times = np.atleast_1d(np.asarray(s.time, dtype=np.float64))
        inside = times < self.stop.t_end
        if not inside.any() and not self._flip:
            return s
        data = np.array(s.data, dtype=np.float64).reshape(-1, SAMPLE_WIDTH)
        if self._flip:
            data[~inside, 24:28] *= -1.0
        if inside.any():
            data[inside] = self._overlay(data[inside], times[inside])
        return PlanSample(s.time, data.reshape(np.shape(s.data)))

    def _overlay(self, rows: Array, t: Array) -> Array:
        """The new plan's rows at times t (s) with the rest of the stop added (see module)."""
        tau, r, dr = _warp_rows(self.stop, t)
        o = self.old.sample(tau)
        rc, drc = r[:, None], dr[:, None]
        v_stop = o.linear_velocity * rc
        a_stop = o.linear_acceleration * rc * rc + o.linear_velocity * drc
        w_stop = o.angular_velocity * rc
        al_stop = o.angular_acceleration * rc * rc + o.angular_velocity * drc
        n = PlanSample(t, rows)
        R_new = n.rotation
        D = R_new @ self._R_A.T
        Dw = np.einsum('kij,kj->ki', D, w_stop)
        q = quaternion_multiply(quaternion_multiply(n.quaternion_xyzw, self._q_A_inv),
                                o.quaternion_xyzw)
        return sample_rows(
            n.position + o.position - self._p_A, D @ o.rotation,
            n.linear_velocity + v_stop, n.angular_velocity + Dw,
            n.linear_acceleration + a_stop,
            n.angular_acceleration + np.cross(n.angular_velocity, Dw)
            + np.einsum('kij,kj->ki', D, al_stop),
            q / np.linalg.norm(q, axis=1, keepdims=True))

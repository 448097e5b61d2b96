"""A replace without a stop (ur10_planner.replace): continuity, derivatives, goal, limits."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from ur10_kinematics import forward_kinematics, quaternion_from_rotation
from ur10_kinematics.rotations import rotation_from_axis_angle
from ur10_planner.config import build_planner_settings
from ur10_planner.goal_checks import check_program
from ur10_planner.goals import program_document
from ur10_planner.motion_plan import MotionPlan
from ur10_planner.program import program_from_mapping
from ur10_planner.replace import delayed, replace_plan, ReplacedPlan, stop_on_new_axis
from ur10_planner.stopping import RateRamp, stop_duration

Q0 = np.array([0.0, -1.2, 1.4, -1.7, -1.57, 0.0])
T0 = forward_kinematics(Q0)
CFG = build_planner_settings({'model': 'report', 'rate_hz': 100.0, 'duration': 0.0,
                    'max_linear_speed': 0.2, 'max_angular_speed': 0.5,
                    'max_linear_acceleration': 0.5, 'max_angular_acceleration': 1.0})


def target(T_from: np.ndarray, dp: list[float], axis: list[float], angle: float) -> dict[str, Any]:
    R = rotation_from_axis_angle(np.array(axis) / np.linalg.norm(axis), angle) @ T_from[:3, :3]
    return {'type': 'lin', 'position': (T_from[:3, 3] + dp).tolist(),
            'orientation_xyzw': quaternion_from_rotation(R).tolist()}


def plan(T_from: np.ndarray, q_from: np.ndarray, *motions: dict[str, Any]) -> MotionPlan:
    program = program_from_mapping(program_document('', list(motions)), 'test')
    return check_program(program, T_from, q_from, CFG)


def pieces(tau_now: float, dp: list[float]) -> tuple[MotionPlan, MotionPlan, RateRamp]:
    """(new, old, stop): the old plan (a lin with a turn) stopped from its time tau_now, and
    a lin by dp (turning about x) planned from where that stop rests."""
    old = plan(T0, Q0, target(T0, [-0.2, -0.1, -0.05], [0, 0, 1], 0.4))
    s = old.sample(tau_now)
    T = stop_duration(float(np.linalg.norm(s.linear_velocity)),
                      float(np.linalg.norm(s.angular_velocity)), 0.5, 1.0, 0.02,
                      float(np.linalg.norm(s.linear_acceleration)),
                      float(np.linalg.norm(s.angular_acceleration)))
    stop = stop_on_new_axis(RateRamp(tau_now, tau_now, 1.0, 0.0, T), 1.0)
    T_A = old.sample(stop.tau_end).T_base_tool
    return plan(T_A, Q0, target(T_A, dp, [1, 0, 0], -0.3)), old, stop


def replaced(tau_now: float, dp: list[float], delay: float | None = None) -> ReplacedPlan:
    """The replace of :func:`pieces`, its delay chosen (None) or given."""
    new, old, stop = pieces(tau_now, dp)
    if delay is None:
        return replace_plan(new, old, stop, 0.5, 1.0, max_linear_speed=0.2,
                            max_angular_speed=0.5)
    return ReplacedPlan(new, old, stop, delay)


@pytest.mark.parametrize('delay', [0.0, 0.2])
def test_pose_twist_and_acceleration_continue_the_old_motion(delay: float) -> None:
    p = replaced(1.0, [0.1, -0.1, 0.05], delay)
    s0, o = p.sample(0.0), p.old.sample(1.0)
    for name in ('position', 'rotation', 'quaternion_xyzw', 'twist', 'linear_acceleration',
                 'angular_acceleration'):
        np.testing.assert_allclose(getattr(s0, name), getattr(o, name), atol=1e-9,
                                   err_msg=name)
    assert np.linalg.norm(s0.linear_velocity) > 0.05  # it was moving


@pytest.mark.parametrize('delay', [0.0, 0.2])
def test_twist_and_acceleration_are_the_derivatives_of_the_sum(delay: float) -> None:
    p = replaced(1.0, [0.1, -0.1, 0.05], delay)
    h = 1e-5
    t = np.linspace(0.0, p.stop.t_end, 41)[1:-1]
    s, ahead, back = p.sample(t), p.sample(t + h), p.sample(t - h)
    v_fd = (ahead.position - back.position) / (2 * h)
    np.testing.assert_allclose(v_fd, s.linear_velocity, atol=1e-6)
    a_fd = (ahead.linear_velocity - back.linear_velocity) / (2 * h)
    np.testing.assert_allclose(a_fd, s.linear_acceleration, atol=1e-5)
    dR = (ahead.rotation - back.rotation) / (2 * h)
    w_fd = np.array([[W[2, 1], W[0, 2], W[1, 0]] for W in dR @ np.transpose(s.rotation,
                                                                             (0, 2, 1))])
    np.testing.assert_allclose(w_fd, s.angular_velocity, atol=1e-6)
    al_fd = (ahead.angular_velocity - back.angular_velocity) / (2 * h)
    np.testing.assert_allclose(al_fd, s.angular_acceleration, atol=1e-5)
    # The quaternion is the rotation's, and continuous.
    for q, R in zip(s.quaternion_xyzw, s.rotation):
        assert np.linalg.norm(q) == pytest.approx(1.0)
        assert abs(abs(q @ quaternion_from_rotation(R)) - 1.0) < 1e-12
    assert np.max(np.abs(np.diff(s.quaternion_xyzw, axis=0))) < 0.05


def test_after_the_stop_it_is_the_new_plan_and_ends_at_its_goal() -> None:
    p = replaced(1.0, [0.1, -0.1, 0.05], 0.1)
    t = np.linspace(p.stop.t_end, p.duration, 50)
    np.testing.assert_array_equal(p.sample(t).data, p.new.sample(t).data)
    np.testing.assert_allclose(p.T_goal, p.new.T_goal, atol=1e-15)
    assert p.duration == pytest.approx(p.new.duration) and p.delay == 0.1
    # Scalar and vectorized samples agree inside the overlap too.
    tt = np.linspace(0.0, p.stop.t_end, 7)
    rows = p.sample(tt).data
    for k, ti in enumerate(tt.tolist()):
        np.testing.assert_allclose(p.sample(ti).data, rows[k], atol=1e-12)


def test_a_new_motion_against_the_old_one_is_delayed_to_keep_the_acceleration_limit() -> None:
    back = replaced(1.0, [0.2, 0.1, 0.05])   # heading back along the old motion
    on = replaced(1.0, [-0.15, -0.08, -0.04])   # carrying on its way
    assert back.delay > on.delay
    for p in (back, on):
        t = np.linspace(0.0, p.stop.t_end, 400)
        a = np.linalg.norm(p.sample(t).linear_acceleration, axis=1)
        alone = max(np.max(np.linalg.norm(p.new.sample(t).linear_acceleration, axis=1)),
                    np.max(np.linalg.norm(ReplacedPlan(p.new, p.old, p.stop, p.stop.t_end)
                                          .sample(t).linear_acceleration, axis=1)), 0.5)
        assert np.max(a) <= alone * (1 + 1e-6) + 1e-9


def test_a_queued_program_follows_a_replaced_plan() -> None:
    p = replaced(1.0, [0.1, -0.1, 0.05], 0.1)
    after = plan(p.T_goal, p.q_goal, target(p.T_goal, [0.0, 0.0, 0.05], [0, 0, 1], 0.0))
    both = p.then(after)
    assert isinstance(both, ReplacedPlan) and both.delay == 0.1
    assert both.duration == pytest.approx(p.duration + after.duration)
    np.testing.assert_array_equal(both.sample(0.05).data, p.sample(0.05).data)
    np.testing.assert_allclose(both.T_goal, after.T_goal, atol=1e-12)


def test_delayed_waits_at_rest_and_shifts_the_timing_table() -> None:
    new = plan(T0, Q0, target(T0, [0.1, 0.0, 0.0], [0, 0, 1], 0.0))
    d = delayed(new, 0.5)
    assert d.duration == pytest.approx(new.duration + 0.5)
    s = d.sample(0.25)
    np.testing.assert_allclose(s.T_base_tool, T0, atol=1e-12)
    assert not np.any(s.twist) and not np.any(s.linear_acceleration)
    assert d.primitives[0].t_start == pytest.approx(new.primitives[0].t_start + 0.5)
    np.testing.assert_allclose(d.sample(0.5 + 0.3).data, new.sample(0.3).data, atol=1e-12)
    assert delayed(new, 0.0) is new


def test_stop_on_the_new_axis_scales_with_the_new_rate() -> None:
    stop = RateRamp(2.0, 1.5, 0.5, 0.0, 0.8)
    on_new = stop_on_new_axis(stop, 0.5)
    assert (on_new.t_begin, on_new.rate_from, on_new.duration) == (0.0, 1.0, 0.4)
    assert on_new.tau_end == pytest.approx(stop.tau_end)
    with pytest.raises(ValueError, match='rate > 0'):
        stop_on_new_axis(stop, 0.0)


def test_a_new_plan_shorter_than_the_stop_is_delayed_until_it_ends_after_it() -> None:
    old = plan(T0, Q0, target(T0, [-0.2, -0.1, -0.05], [0, 0, 1], 0.4))
    s = old.sample(1.0)
    T = stop_duration(float(np.linalg.norm(s.linear_velocity)),
                      float(np.linalg.norm(s.angular_velocity)), 0.5, 1.0, 0.02,
                      float(np.linalg.norm(s.linear_acceleration)),
                      float(np.linalg.norm(s.angular_acceleration)))
    stop = stop_on_new_axis(RateRamp(1.0, 1.0, 1.0, 0.0, T), 1.0)
    T_A = old.sample(stop.tau_end).T_base_tool
    short = plan(T_A, Q0, target(T_A, [0.005, 0.0, 0.0], [0, 0, 1], 0.0))
    assert short.duration < stop.t_end  # a 5 mm move: shorter than the stop
    p = replace_plan(short, old, stop, 0.5, 1.0)
    assert p.duration >= stop.t_end and p.delay + short.duration >= stop.t_end
    np.testing.assert_allclose(p.T_goal, short.T_goal, atol=1e-15)
    np.testing.assert_allclose(p.sample(0.0).twist, old.sample(1.0).twist, atol=1e-9)


def test_the_sum_keeps_the_speed_limit_where_the_new_motion_carries_on() -> None:
    # The old line (no turn) cruises at its 0.2 m/s limit; the new one carries on the same
    # way: the braking and the start cancel in acceleration, not in speed.
    old = plan(T0, Q0, target(T0, [-0.2, -0.1, -0.05], [0, 0, 1], 0.0))
    v = old.sample(1.0).linear_velocity
    stop = stop_on_new_axis(RateRamp(1.0, 1.0, 1.0, 0.0,
                                     stop_duration(float(np.linalg.norm(v)), 0.0, 0.5, 1.0,
                                                   0.02)), 1.0)
    T_A = old.sample(stop.tau_end).T_base_tool
    new = plan(T_A, Q0, target(T_A, (0.2 * v / np.linalg.norm(v)).tolist(), [0, 0, 1], 0.0))
    t = np.linspace(0.0, stop.t_end, 400)
    limited = replace_plan(new, old, stop, 0.5, 1.0, max_linear_speed=0.2)
    peak = np.max(np.linalg.norm(limited.sample(t).linear_velocity, axis=1))
    print(f'\n[replace] carrying on: peak speed {peak:.4f} m/s over the overlap (delay '
          f'{limited.delay:.3f} s)')
    assert limited.delay == 0.0  # the whole overlap: both motions at once from the start
    assert peak <= 0.2 * (1 + 1e-6)


def test_the_quaternion_is_continuous_through_the_end_of_the_stop() -> None:
    p = replaced(1.0, [0.1, -0.1, 0.05], 0.2)
    eps = 1e-6
    a, b = p.sample(p.stop.t_end - eps), p.sample(p.stop.t_end + eps)
    assert np.linalg.norm(a.quaternion_xyzw - b.quaternion_xyzw) < 1e-4

"""Motion programs: arcs, blends, timing limits, joint stretching, ptp, refusals (no ROS).

Each property is checked against an independent formula or a dense sample of the planned
motion, not against the planner's own intermediate numbers.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from ur10_kinematics import (
    continuous_inverse_kinematics_along,
    forward_kinematics,
    get_model,
    ik_branch,
)
from ur10_planner.errors import InvalidPoseError, JointLimitPathError, PlannerError
from ur10_planner.paths import arc_about, arc_through, PrimitivePath
from ur10_planner.planning import plan_program, PlanningSettings
from ur10_planner.program import load_program, parse_program, ProgramError
from ur10_planner.sections import PathSection, PtpSection
from ur10_planner.segment import CartesianSegment

MODEL = get_model('ur')
Q_HOME = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
DOWN = [0.70710678, 0.70710678, 0.0, 0.0]
LIMITS = {'max_linear_speed': 0.25, 'max_linear_acceleration': 1.0, 'max_linear_jerk': 5.0,
          'max_angular_speed': 0.5, 'max_angular_acceleration': 1.0, 'max_angular_jerk': 10.0,
          'max_joint_speed': (1.6, 1.6, 2.4, 2.4, 2.4, 2.4), 'max_joint_acceleration': (5.0,) * 6}
SETTINGS = PlanningSettings(model='ur', limits=LIMITS, min_duration=0.5)
PROGRAMS = Path(__file__).resolve().parents[2] / 'ur10_bringup' / 'config' / 'programs'


def program(text: str):
    return parse_program(text, 'test.yaml')


def square(blend: float = 0.05, speed: float = 0.2, extra: str = '') -> str:
    return f"""
motions:
  - {{type: ptp, position: [-0.60, -0.30, 0.50], orientation_xyzw: {DOWN}}}
  - {{type: lin, position: [-0.90, -0.30, 0.50], blend_radius: {blend}, {extra}}}
  - {{type: lin, position: [-0.90, 0.00, 0.50], blend_radius: {blend}, {extra}}}
  - {{type: circ, interim_position: [-0.75, 0.10, 0.45], position: [-0.60, 0.00, 0.50],
     euler: [3.0, 0.1, 0.3], blend_radius: {blend}, {extra}}}
  - {{type: lin, position: [-0.60, -0.30, 0.50], {extra}}}
defaults: {{max_linear_speed: {speed}}}
"""


def dense(plan, dt: float = 1e-3):
    t = np.arange(0.0, plan.duration, dt)
    return t, plan.sample(t)


# -- arcs ----------------------------------------------------------------------------------


def circumcenter(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The centre of the circle through three points, by a 3x3 linear solve."""
    n = np.cross(b - a, c - a)
    M = np.array([b - a, c - a, n])
    rhs = np.array([0.5 * (b @ b - a @ a), 0.5 * (c @ c - a @ a), n @ a])
    return np.linalg.solve(M, rhs)


def test_arc_through_interim_lies_on_the_circle_and_passes_the_interim_point() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        a, m, b = (rng.uniform(-1.0, 1.0, 3) for _ in range(3))
        center, normal, sweep = arc_through(a, m, b)
        np.testing.assert_allclose(center, circumcenter(a, m, b), atol=1e-9)
        radius = np.linalg.norm(a - center)
        path = PrimitivePath(a, b, [0, 0, 0, 1], [1, 0, 0], 0.0, center, normal, sweep)
        s = np.linspace(0.0, path.length, 2001)
        p = path.evaluate(s).p
        assert np.max(np.abs(np.linalg.norm(p - center, axis=1) - radius)) < 1e-9
        np.testing.assert_allclose(p[-1], b, atol=1e-9)
        # The interim point: at its angle about the centre, the path is there.
        e1 = (a - center) / radius
        e2 = np.cross(normal, e1)
        phi = math.atan2((m - center) @ e2, (m - center) @ e1) % (2 * math.pi)
        assert 0.0 < phi < sweep
        np.testing.assert_allclose(path.evaluate(np.array([phi * radius])).p[0], m, atol=1e-9)


def test_arc_about_center_keeps_the_radius() -> None:
    a, b, c = np.array([0.5, 0.0, 0.3]), np.array([0.0, 0.5, 0.3]), np.array([0.0, 0.0, 0.3])
    center, normal, sweep = arc_about(a, c, b)
    assert sweep == pytest.approx(math.pi / 2, abs=1e-12)
    path = PrimitivePath(a, b, [0, 0, 0, 1], [1, 0, 0], 0.0, center, normal, sweep)
    p = path.evaluate(np.linspace(0.0, path.length, 500)).p
    assert np.max(np.abs(np.linalg.norm(p - c, axis=1) - 0.5)) < 1e-9


def test_collinear_and_off_centre_circs_are_refused_with_the_numbers() -> None:
    a, b = np.array([0.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])
    with pytest.raises(InvalidPoseError, match=r'collinear .* from the line'):
        arc_through(a, np.array([0.5, 1e-8, 0.0]), b)
    with pytest.raises(InvalidPoseError, match=r'0\.500000 m from the start and 0\.600000 m'):
        arc_about(np.array([0.5, 0.0, 0.0]), np.zeros(3), np.array([0.0, 0.6, 0.0]))


# -- blends and limits ---------------------------------------------------------------------


def test_velocity_is_continuous_across_every_blend() -> None:
    plan = plan_program(program(square()), Q_HOME, SETTINGS)
    assert len(plan.blends) == 3
    h = 1e-10
    for b in plan.blends:
        for t in (b.t_start, b.t_end):
            before, after = plan.sample(t - h), plan.sample(t + h)
            assert np.max(np.abs(after.twist - before.twist)) < 1e-9
    # Everywhere: no step in the velocity between dense samples beyond what the acceleration
    # limit allows, and the velocity is the derivative of the position.
    t, s = dense(plan, 1e-4)
    dv = np.linalg.norm(np.diff(s.linear_velocity, axis=0), axis=1)
    ptp_end = plan.primitives[0].t_end
    run = t[1:] > ptp_end
    assert dv[run].max() <= 1.0 * 1e-4 * (1 + 1e-6) + 1e-9
    fd = np.diff(s.position, axis=0) / 1e-4
    mid = 0.5 * (s.linear_velocity[1:] + s.linear_velocity[:-1])
    assert np.max(np.abs(fd - mid)) < 1e-6


def test_tcp_speed_and_acceleration_within_their_limits() -> None:
    plan = plan_program(program(square(extra='max_angular_speed: 0.4')), Q_HOME, SETTINGS)
    t, s = dense(plan, 5e-4)
    run = t > plan.primitives[0].t_end
    v = np.linalg.norm(s.linear_velocity[run], axis=1)
    a = np.linalg.norm(s.linear_acceleration[run], axis=1)
    w = np.linalg.norm(s.angular_velocity[run], axis=1)
    alpha = np.linalg.norm(s.angular_acceleration[run], axis=1)
    assert v.max() <= 0.2 + 1e-9
    assert v.max() > 0.19  # it does reach the speed limit on the straight lines
    assert a.max() <= 1.0 + 1e-9
    assert w.max() <= 0.4 + 1e-9
    assert alpha.max() <= 1.0 + 1e-9
    # The blends do not stop the tool.
    for b in plan.blends:
        tb = np.linspace(b.t_start, b.t_end, 200)
        assert np.linalg.norm(plan.sample(tb).linear_velocity, axis=1).min() > 0.02


def test_per_motion_speed_limits_hold_on_their_spans() -> None:
    prog = load_program(PROGRAMS / 'pick_and_place.yaml')
    plan = plan_program(prog, Q_HOME, SETTINGS)
    for p in plan.primitives[1:]:
        tt = np.linspace(p.t_start, p.t_end, 2000)
        v = np.linalg.norm(plan.sample(tt).linear_velocity, axis=1)
        assert p.linear_speed_limit is not None
        assert v.max() <= p.linear_speed_limit + 1e-9, p.label
    assert [p.linear_speed_limit for p in plan.primitives[1:]] == [0.1, 0.25, 0.25, 0.1]
    np.testing.assert_allclose(plan.T_goal[:3, 3], [-0.70, 0.20, 0.40], atol=1e-12)


def test_joint_speed_limits_stretch_the_timing_and_hold_along_the_path() -> None:
    slow = {**LIMITS, 'max_joint_speed': (0.15,) * 6, 'max_joint_acceleration': (0.5,) * 6}
    settings = PlanningSettings(model='ur', limits=slow, min_duration=0.5)
    text = f"""
motions:
  - {{type: lin, position: [-0.90, -0.30, 0.50], orientation_xyzw: {DOWN}, blend_radius: 0.05}}
  - {{type: lin, position: [-0.90, 0.10, 0.50]}}
"""
    fast = plan_program(program(text), Q_HOME, SETTINGS)
    plan = plan_program(program(text), Q_HOME, settings)
    assert plan.duration > 1.5 * fast.duration
    assert any('slowed' in n and 'limit' in n for n in plan.notes), plan.notes
    assert max(p.stretch or 1.0 for p in plan.primitives) > 1.5
    # Independently: the joints along a dense sample of the plan, by IK and differences.
    dt = 2e-3
    t = np.arange(0.0, plan.duration, dt)
    Q = continuous_inverse_kinematics_along(plan.sample(t).T_base_tool, Q_HOME, MODEL)
    qd = np.diff(Q, axis=0) / dt
    assert np.abs(qd).max() <= 0.15
    qdd = np.diff(qd, axis=0) / dt
    assert np.abs(qdd).max() <= 0.5


def test_ptp_joints_start_and_end_together() -> None:
    q1 = Q_HOME + np.array([0.4, -0.2, 0.3, 0.1, -0.5, 0.9])
    text = f'motions:\n  - {{type: ptp, joints: {q1.tolist()}}}\n'
    plan = plan_program(program(text), Q_HOME, SETTINGS)
    (section,) = plan.sections
    assert isinstance(section, PtpSection)
    t = np.linspace(0.0, section.duration, 201)
    q, qd, _ = section.joints(t)
    progress = (q - Q_HOME) / (q1 - Q_HOME)
    assert np.max(np.abs(progress - progress[:, :1])) < 1e-12
    np.testing.assert_allclose(q[0], Q_HOME, atol=0)
    np.testing.assert_allclose(q[-1], q1, atol=1e-15)
    assert np.abs(qd[0]).max() == 0.0 and np.abs(qd[-1]).max() < 1e-12
    assert (np.abs(qd) / np.array(LIMITS['max_joint_speed'])).max() <= 1.0 + 1e-9
    # The pose streamed is the forward kinematics of the joint path.
    T = plan.sample(t).T_base_tool
    np.testing.assert_allclose(T, forward_kinematics(q, MODEL), atol=1e-12)


def test_ptp_to_a_pose_stays_on_the_start_branch() -> None:
    text = f"""
motions:
  - {{type: ptp, position: [-0.70, -0.20, 0.60], orientation_xyzw: {DOWN}}}
"""
    plan = plan_program(program(text), Q_HOME, SETTINGS)
    assert ik_branch(plan.q_goal, MODEL) == ik_branch(Q_HOME, MODEL)
    np.testing.assert_allclose(forward_kinematics(plan.q_goal, MODEL)[:3, 3],
                               [-0.70, -0.20, 0.60], atol=1e-9)


def test_a_blend_above_half_a_segment_is_refused_naming_the_waypoint() -> None:
    text = f"""
motions:
  - {{type: lin, position: [-0.80, -0.16, 0.65], orientation_xyzw: {DOWN}, blend_radius: 0.08}}
  - {{type: lin, position: [-0.80, 0.20, 0.65]}}
"""
    with pytest.raises(InvalidPoseError, match=r'blend_radius 0.08 m at waypoint 0 .* above '
                                               r'half of its own length'):
        plan_program(program(text), Q_HOME, SETTINGS)


def test_the_shoulder_winding_past_its_limit_is_refused_before_anything_moves() -> None:
    # q1 just below +2 pi; the goal is the start pose turned 0.2 rad about the base z axis.
    # Each pose on the way has an IK solution within the limits (q1 - 2 pi), but the arm
    # following the line continuously would take q1 past 2 pi.
    q0 = Q_HOME.copy()
    q0[0] = 2 * math.pi - 0.05
    T0 = forward_kinematics(q0, MODEL)
    c, s = math.cos(0.2), math.sin(0.2)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    T1 = T0.copy()
    T1[:3, :3] = Rz @ T0[:3, :3]
    T1[:3, 3] = Rz @ T0[:3, 3]
    from ur10_planner.program import single_lin_pose_program
    with pytest.raises(JointLimitPathError, match=r'shoulder_pan_joint would pass its limit '
                                                  r'\+6\.2832 rad .* mm in the path'):
        plan_program(single_lin_pose_program(T1, None, 'test'), q0, SETTINGS)


def test_report_duration_mode_is_todays_segment_exactly() -> None:
    T0 = forward_kinematics(Q_HOME, MODEL)
    T1 = T0.copy()
    T1[:3, 3] += [0.1, -0.05, 0.08]
    from ur10_planner.program import single_lin_pose_program
    plan = plan_program(single_lin_pose_program(T1, 10.0, 'test'), Q_HOME, SETTINGS)
    seg = CartesianSegment(T0, T1, 10.0)
    t = np.linspace(0.0, 10.0, 1001)
    assert np.array_equal(plan.sample(t).data, seg.sample(t).data)
    assert plan.duration == 10.0


def test_a_circ_with_a_duration_uses_the_quintic_law() -> None:
    text = f"""
motions:
  - {{type: circ, center: [-0.688, 0.0, 0.647], position: [-0.524, 0.0, 0.647], duration: 4.0,
     orientation_xyzw: {DOWN}}}
"""
    plan = plan_program(program(text), Q_HOME, SETTINGS)
    (section,) = plan.sections
    assert isinstance(section, PathSection)
    assert plan.duration == 4.0
    s = plan.sample(np.array([0.0, 4.0]))
    assert np.abs(s.twist).max() == 0.0


def test_queued_plans_join_at_rest() -> None:
    a = plan_program(program(square()), Q_HOME, SETTINGS)
    b = plan_program(program('motions:\n  - {type: lin, position: [-0.7, -0.2, 0.6]}\n'),
                     a.q_goal, SETTINGS, T_start=a.T_goal)
    both = a.then(b)
    assert both.duration == pytest.approx(a.duration + b.duration)
    assert [p.index for p in both.primitives] == list(range(6))
    np.testing.assert_allclose(both.sample(a.duration).position, a.T_goal[:3, 3], atol=1e-12)


def test_a_program_in_base_link_is_turned_into_base() -> None:
    text = """
frame_id: base_link
motions:
  - {type: lin, position: [0.70, 0.20, 0.60]}
"""
    plan = plan_program(program(text), Q_HOME, SETTINGS)
    np.testing.assert_allclose(plan.T_goal[:3, 3], [-0.70, -0.20, 0.60], atol=1e-12)
    with pytest.raises(InvalidPoseError, match="frame 'tool0'"):
        plan_program(program(text.replace('base_link', 'tool0')), Q_HOME, SETTINGS)


def test_unknown_keys_bad_numbers_and_missing_targets_name_the_line() -> None:
    bad = {
        'motions:\n  - {type: lin, positon: [1, 2, 3]}\n': r"test.yaml:2: .*unknown key "
                                                            r"'positon'.*did you mean 'position'",
        'motions:\n  - {type: lin}\n': r'test.yaml:2: .*a lin needs a position',
        'motions:\n  - {type: lin, position: [1, .nan, 3]}\n': r'test.yaml:2: .*finite',
        'motions:\n  - {type: circ, position: [1, 2, 3]}\n': r'interim_position or center',
        'motions:\n  - {type: lin, position: [1, 2, 3], blend_radius: 0.1}\n':
            r'last motion cannot blend',
        'motions:\n  - {type: ptp, joints: [0, 0, 0]}\n': r'joints must have 6 numbers',
        'frame_id: base\nspeed: 3\nmotions: []\n': r"test.yaml:2: unknown key 'speed'",
        'motions:\n  - {type: lin, position: [1, 2, 3], max_linear_speed: -1}\n': r'> 0',
    }
    for text, pattern in bad.items():
        with pytest.raises(ProgramError, match=pattern):
            parse_program(text, 'test.yaml')


def test_an_unreachable_target_is_refused_naming_the_motion() -> None:
    text = f"""
motions:
  - {{type: lin, position: [-0.70, -0.20, 0.60], orientation_xyzw: {DOWN}}}
  - {{type: lin, position: [-2.5, -0.20, 0.60], name: too far}}
"""
    with pytest.raises(PlannerError, match=r"motion 1 \(lin 'too far', line 4\) is unreachable"):
        plan_program(program(text), Q_HOME, SETTINGS)


def test_example_programs_plan() -> None:
    for name in ('pick_and_place', 'rounded_square'):
        plan = plan_program(load_program(PROGRAMS / f'{name}.yaml'), Q_HOME, SETTINGS)
        assert plan.duration > 3.0
        table = plan.table()
        assert 'peak TCP' in table and 'stretched' in table


def test_the_node_timers_scalar_sample_equals_the_vectorized_one() -> None:
    for name in ('pick_and_place', 'rounded_square'):
        plan = plan_program(load_program(PROGRAMS / f'{name}.yaml'), Q_HOME, SETTINGS)
        t = np.linspace(-0.1, plan.duration + 0.1, 1501)
        vector = plan.sample(t).data
        scalar = np.array([plan.sample(float(x)).data for x in t])
        assert np.max(np.abs(vector - scalar)) < 1e-12


def test_blend_arc_length_is_the_path_length() -> None:
    # The blend is traversed by its arc length: |dp/ds| = 1, and the distance between dense
    # points adds up to its length.
    plan = plan_program(program(square()), Q_HOME, SETTINGS)
    from ur10_planner.paths import Blend
    blends = [p for sec in plan.sections if isinstance(sec, PathSection) for p in sec.pieces
              if isinstance(p, Blend)]
    assert len(blends) == 3
    for b in blends:
        s = np.linspace(0.0, b.length, 20001)
        pts = b.evaluate(s)
        np.testing.assert_allclose(np.linalg.norm(pts.p_s, axis=1), 1.0, atol=1e-12)
        chord = np.sum(np.linalg.norm(np.diff(pts.p, axis=0), axis=1))
        assert chord == pytest.approx(b.length, rel=1e-8)


def test_large_blends_keep_the_fast_sample() -> None:
    # The Hermite table of a blend's arc length is accepted relative to its size, so a large
    # radius keeps the node timer's fast sample (and the same accuracy relative to it).
    from ur10_planner.paths import Blend
    text = f"""
motions:
  - {{type: lin, position: [-0.60, -0.30, 0.50], orientation_xyzw: {DOWN}}}
  - {{type: lin, position: [-0.90, -0.30, 0.50], blend_radius: 0.15}}
  - {{type: lin, position: [-0.90, 0.10, 0.50]}}
"""
    plan = plan_program(program(text), Q_HOME, SETTINGS)
    blends = [p for sec in plan.sections if isinstance(sec, PathSection) for p in sec.pieces
              if isinstance(p, Blend)]
    assert len(blends) == 1 and blends[0]._hermite is not None
    t = np.linspace(plan.blends[0].t_start, plan.blends[0].t_end, 200)
    scalar = np.array([plan.sample(float(x)).data for x in t])
    assert np.max(np.abs(plan.sample(t).data - scalar)) < 1e-12


def test_a_ptp_duration_beyond_the_acceleration_limit_says_so() -> None:
    text = ('defaults: {max_joint_acceleration: 1.0}\nmotions:\n'
            f'  - {{type: ptp, joints: {(Q_HOME + [1.0, 0, 0, 0, 0, 0]).tolist()}, '
            'duration: 2.0}\n')
    plan = plan_program(program(text), Q_HOME, SETTINGS)
    (note,) = plan.notes
    assert 'shoulder_pan_joint to 1.443 rad/s^2, above its acceleration limit 1 rad/s^2' in note
    assert '2.403 s would keep within the limits' in note
    assert plan.duration == 2.0  # a duration is never stretched

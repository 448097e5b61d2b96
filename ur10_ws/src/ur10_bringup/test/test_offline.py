"""The offline closed loop (planner + eq 52 + simulator cores) on the report's section 4.3 run.

Issue: "The report's experiment converges: after settling, position error < 1e-6 m and
orientation error < 1e-6 rad; during the motion, at 500 Hz, the position error stays under
1 mm and the orientation error under 1 mrad; joint velocities within limits and smooth (no
chattering)".
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from ur10_bringup.offline import simulate, SimulationResult
from ur10_bringup.scenario import load_scenario, Scenario
from ur10_kinematics import (
    closest_inverse_kinematics,
    convert_joint_positions,
    forward_kinematics,
    inverse_kinematics,
    orientation_error,
    wrap_to_pi,
)
from ur10_planner.errors import GoalRejectedError
from ur10_planner.goal_checks import check_program

SCENARIO = (Path(__file__).resolve().parent / '../../ur10_bringup/config/scenarios/'
            'report_4_3.yaml').resolve()
SETTLE = 10.0  # s after the planner's hold: enough for exp(-Kp t) to pass 1e-6
# Joint values in the report's convention (converted to the scenario's where used).
OTHER_BRANCH_REFERENCE = [2.17, -1.15, -0.33, 0.49, -1.6, -1.7]
# Xf on the branch the report's start reaches (shoulder q1 ~ -0.27, elbow q3 ~ +0.57).
Q_GOAL_BRANCH = [-0.265757, -0.179090, 0.568444, -0.369550, 0.280750, -1.234647]


@pytest.fixture(scope='module')
def scenario() -> Scenario:
    return load_scenario(SCENARIO, settle_time=SETTLE)


@pytest.fixture(scope='module')
def run(scenario: Scenario) -> SimulationResult:
    return simulate(scenario)


def norms(res: SimulationResult) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    moving = (res.t >= res.motion_start) & (res.t <= res.motion_end)
    return np.linalg.norm(res.ep, axis=1), np.linalg.norm(res.eo, axis=1), moving


def test_scenario_is_the_report_experiment(scenario: Scenario) -> None:
    assert scenario.sim.rate_hz == 500.0
    assert scenario.planner.duration == 10.0 and scenario.planner.start_delay == 1.0
    assert scenario.model.name == 'ur'  # UR's joint convention, as a real arm's
    np.testing.assert_allclose(scenario.T_base_start[:3, 3],
                               [1.06034935, 0.53317201, 0.56651503], atol=1e-9)
    np.testing.assert_allclose(scenario.T_base_goal[:3, 3],
                               [-0.22134912, 0.14831257, 1.37516093], atol=1e-12)
    np.testing.assert_array_equal(scenario.controller.law.Kp, 0.5 * np.eye(3))
    np.testing.assert_array_equal(scenario.controller.law.Ko, np.eye(3))
    assert scenario.settle_time == SETTLE


def test_runs_at_500_hz_for_the_whole_experiment(run: SimulationResult,
                                                 scenario: Scenario) -> None:
    np.testing.assert_allclose(np.diff(run.t), 0.002, rtol=0, atol=1e-12)
    assert run.t[-1] == pytest.approx(1.0 + 10.0 + 1.0 + SETTLE)
    assert run.motion_start == 1.0 and run.motion_end == 11.0
    for a in (run.q, run.q_dot, run.ep, run.eo, run.p_act):
        assert np.all(np.isfinite(a))
    np.testing.assert_allclose(run.q[0], scenario.sim.q_start, atol=0)


def test_tracks_under_1mm_and_1mrad_during_the_motion(run: SimulationResult) -> None:
    ep, eo, moving = norms(run)
    print(f'max |ep| during motion {ep[moving].max():.3e} m, max |eo| {eo[moving].max():.3e}')
    assert ep[moving].max() < 1e-3
    assert eo[moving].max() < 1e-3
    assert ep.max() < 1e-3 and eo.max() < 1e-3  # also before and after the motion
    assert ep[moving].max() > 1e-6  # it is a real motion, not a trivial run


def test_converges_after_settling(run: SimulationResult, scenario: Scenario) -> None:
    ep, eo, _ = norms(run)
    print(f'final |ep| {ep[-1]:.3e} m, |eo| {eo[-1]:.3e} rad')
    assert ep[-1] < 1e-6
    assert eo[-1] < 1e-6
    # ... and the last second is monotone: settling, not wandering.
    tail = run.t >= run.t[-1] - 1.0
    assert np.all(np.diff(ep[tail]) <= 1e-15)
    # The actual pose is the goal (independent check with the kinematics).
    T = forward_kinematics(run.q[-1], scenario.model)
    assert np.linalg.norm(T[:3, 3] - scenario.T_base_goal[:3, 3]) < 1.1e-6
    assert np.linalg.norm(orientation_error(scenario.T_base_goal[:3, :3], T[:3, :3])) < 1e-6


def test_joint_velocities_within_limits_and_no_chattering(run: SimulationResult,
                                                          scenario: Scenario) -> None:
    limits = scenario.model.velocity_limits
    qd = run.q_dot
    assert np.all(np.abs(qd) <= limits)
    assert set(run.status) == {'ok'}  # never damped nor saturated on this branch
    # No chattering, concretely: (1) between two 2 ms cycles the command changes by less
    # than 0.2 % of a joint's limit (a bang-bang or oscillating law changes by a large
    # fraction of its amplitude every cycle) ...
    step = np.abs(np.diff(qd, axis=0)) / limits
    print(f'largest step-to-step change / limit per joint: {step.max(axis=0)}')
    assert step.max() < 2e-3
    # (2) ... no sign oscillation: each joint's velocity changes sign at most 3 times over
    # the run (ignoring values below 0.1 % of the limit), and its rate of change (the sign
    # of the change over one period of the desired samples, which is how often the
    # reference gets new information) at most 6 times (a quintic motion plus settling has
    # a few extrema).
    per_sample = int(round(scenario.sim.rate_hz / scenario.planner.rate_hz))
    for j in range(6):
        x = qd[:, j][np.abs(qd[:, j]) > 1e-3 * limits[j]]
        assert np.count_nonzero(np.diff(np.sign(x))) <= 3, f'joint {j + 1} velocity sign'
        d = np.diff(qd[::per_sample, j])
        d = d[np.abs(d) > 1e-6 * limits[j]]
        assert np.count_nonzero(np.diff(np.sign(d))) <= 6, f'joint {j + 1} acceleration sign'


def test_lands_on_the_start_branch_of_xf(run: SimulationResult, scenario: Scenario) -> None:
    np.testing.assert_allclose(
        run.q[-1], convert_joint_positions(Q_GOAL_BRANCH, 'report', scenario.model), atol=1e-4)


def test_euler_naive_mode_is_clearly_worse_in_orientation(run: SimulationResult,
                                                          scenario: Scenario) -> None:
    # Through the motion and the hold only (12 s): the difference shows during the motion.
    naive = simulate(scenario, orientation_error_mode='euler_naive', total_time=12.0)
    _, eo_right, moving = norms(run)
    _, eo_naive, moving_n = norms(naive)
    worst_right = eo_right[moving].max()
    worst_naive = eo_naive[moving_n].max()
    print(f'max |eo| during motion: siciliano {worst_right:.3e}, euler_naive {worst_naive:.3e} '
          f'(factor {worst_naive / worst_right:.0f})')
    assert worst_naive > 100.0 * worst_right
    assert worst_naive > 0.1  # tenths of a radian: the report's "going crazy"


def test_unknown_orientation_error_mode(scenario: Scenario) -> None:
    with pytest.raises(ValueError, match='orientation_error_mode'):
        simulate(scenario, orientation_error_mode='quaternion', total_time=0.1)


# --- the other shoulder branch: through the elbow singularity --------------------------------
def test_other_branch_start_is_refused_before_anything_moves(scenario: Scenario) -> None:
    # From the other shoulder branch (q5 < 0) every IK solution of Xf has q5 > 0, so the
    # straight line cannot be followed without crossing the elbow and wrist singularities:
    # the damped controller would stop stretched at the elbow one, far from Xf. The planner
    # follows the joint path continuously from the start and refuses it before any motion.
    reference = convert_joint_positions(OTHER_BRANCH_REFERENCE, 'report', scenario.model)
    q0 = closest_inverse_kinematics(scenario.T_base_start, reference, scenario.model)
    sc = dataclasses.replace(scenario, sim=dataclasses.replace(scenario.sim, q_start=q0))
    np.testing.assert_allclose(forward_kinematics(q0, sc.model), scenario.T_base_start,
                               atol=1e-9)
    assert abs(wrap_to_pi(q0[0] - scenario.sim.q_start[0])) > 2.0  # shoulder branch
    assert q0[2] < 0.0 < scenario.sim.q_start[2]  # elbow branch
    branches = inverse_kinematics(sc.T_base_goal, sc.model)
    assert np.all(branches[:, 4] > 0.0) and q0[4] < 0.0  # the wrist sign is the obstacle
    with pytest.raises(GoalRejectedError, match=r'parameter goal .* rejected: the path: '
                                                r'(\w+_joint would pass its limit|.*singularity)'):
        simulate(sc)


@pytest.mark.parametrize('name, lost_mm', [('wrist', 8.46), ('elbow', 3.83), ('shoulder', 7.32)])
def test_singular_passes_the_damping_rides_through_are_accepted(name: str,
                                                                 lost_mm: float) -> None:
    # The planner estimates how far the damped feed-forward falls behind along each pass
    # through a singularity; the three singular scenarios (tracked within a few mm by the
    # graph, test_singularities.py) are accepted with the default tolerance (20 mm), and
    # refused, naming the pass and the amount, with a tolerance below it.
    sc = load_scenario(SCENARIO.parent / f'singular_{name}.yaml')
    plan = check_program(sc.planner.program, sc.T_base_start, sc.sim.q_start, sc.planner)
    assert plan.duration == sc.planner.duration
    strict = dataclasses.replace(sc.planner, singular_position_tolerance=lost_mm * 0.9e-3)
    with pytest.raises(GoalRejectedError, match=rf'passes a singularity .* would fall '
                                                rf'{lost_mm:.2f} mm / .* behind the path'):
        check_program(sc.planner.program, sc.T_base_start, sc.sim.q_start, strict)

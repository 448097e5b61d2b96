"""PoseController: eq 52 with a real controller's input handling (missing, stale, invalid)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ur10_controller import (
    AccelerationLimiter,
    ControllerConfig,
    CycleStatus,
    InvalidGainError,
    pose_control_law,
    PoseController,
)
from ur10_controller.rate_limiter import RAMP_MAX_DT, RAMP_RESTART_GAP
from ur10_kinematics import forward_kinematics, KinematicsError, NotOrthonormalError

Q = np.array([0.3, -0.8, 1.2, -0.5, 1.0, 0.2])
CONFIG = ControllerConfig.create(Kp=0.5, Ko=1.0, max_joint_acceleration=np.inf)
"""Without the acceleration limit: these tests compare commands with eq 52 itself."""
RAMPED = ControllerConfig.create(Kp=0.5, Ko=1.0, max_joint_acceleration=10.0)
TWIST = np.array([0.02, -0.01, 0.03, 0.05, -0.02, 0.04])


def desired_pose() -> np.ndarray:
    T = forward_kinematics(Q)
    T[:3, 3] += [0.01, -0.004, 0.006]
    T[:3, :3] = Rotation.from_rotvec([0.01, 0.02, -0.015]).as_matrix() @ T[:3, :3]
    return T


def law(T: np.ndarray, twist: np.ndarray, q: np.ndarray = Q):
    return pose_control_law(q, T[:3, 3], T[:3, :3], twist[:3], twist[3:], CONFIG)


def test_no_desired_gives_zero_velocity() -> None:
    c = PoseController(CONFIG)
    assert not c.has_desired
    out = c.update(0.0, Q)
    assert out.status is CycleStatus.NO_DESIRED
    np.testing.assert_array_equal(out.q_dot, np.zeros(6))


def test_fresh_desired_is_eq52_with_the_twist() -> None:
    c = PoseController(CONFIG, desired_timeout=0.1)
    T = desired_pose()
    c.set_desired(1.0, T, TWIST)
    assert c.has_desired
    np.testing.assert_array_equal(c.twist_des, TWIST)
    out = c.update(1.05, Q)
    assert out.status is CycleStatus.OK
    np.testing.assert_array_equal(out.q_dot, law(T, TWIST).q_dot)
    # twist_des returns a copy: mutating it does not change the controller.
    c.twist_des[:] = 0.0
    np.testing.assert_array_equal(c.twist_des, TWIST)


def test_stale_desired_at_rest_holds_that_pose_with_feedback_only() -> None:
    c = PoseController(CONFIG, desired_timeout=0.1)
    T = desired_pose()
    c.set_desired(1.0, T)  # the planner's final sample: zero twist
    out = c.update(1.2, Q)
    assert out.status is CycleStatus.HOLDING
    np.testing.assert_array_equal(out.q_dot, law(T, np.zeros(6)).q_dot)
    assert np.any(out.q_dot != 0.0)


def test_stale_desired_holds_the_pose_carried_to_the_timeout() -> None:
    # A stalled stream: hold the desired pose carried along its twist to desired_timeout
    # (no further), with zero feed-forward twist: feedback only.
    c = PoseController(CONFIG, desired_timeout=0.1)
    T = desired_pose()
    c.set_desired(1.0, T, TWIST)
    held = law(carried(T, TWIST, 0.1), np.zeros(6)).q_dot
    for t in (1.2, 1.5, 10.0):
        out = c.update(t, Q)
        assert out.status is CycleStatus.HOLDING
        np.testing.assert_allclose(out.q_dot, held, rtol=1e-12, atol=1e-15)
    assert not np.allclose(held, law(T, TWIST).q_dot)
    # A new desired sample ends the hold.
    c.set_desired(10.05, T, TWIST)
    out = c.update(10.06, Q)
    assert out.status is CycleStatus.OK
    np.testing.assert_array_equal(out.q_dot, law(T, TWIST).q_dot)


@pytest.mark.parametrize('q', [
    [np.nan, -0.8, 1.2, -0.5, 1.0, 0.2], [0.3, np.inf, 1.2, -0.5, 1.0, 0.2],
    [0.3, -0.8, 1.2, -0.5, 1.0], [0.3, -0.8, 1.2, -0.5, 1.0, 0.2, 0.0], [], 'q',
    np.zeros((2, 6)),
], ids=['nan', 'inf', 'len5', 'len7', 'empty', 'string', '2x6'])
@pytest.mark.parametrize('with_desired', [False, True])
def test_invalid_joint_positions_give_zero(q: object, with_desired: bool) -> None:
    c = PoseController(CONFIG)
    if with_desired:
        c.set_desired(0.0, desired_pose(), TWIST)
    out = c.update(0.01, q)
    assert out.status is CycleStatus.INPUT_INVALID
    assert out.message
    np.testing.assert_array_equal(out.q_dot, np.zeros(6))
    assert out.T_base_tool is None
    # The controller recovers at the next valid measurement.
    assert np.all(np.isfinite(c.update(0.02, Q).q_dot))


def _bad_poses() -> list[tuple[str, np.ndarray, type[Exception]]]:
    T = desired_pose()
    nan_p = T.copy()
    nan_p[1, 3] = np.nan
    nan_R = T.copy()
    nan_R[0, 0] = np.nan
    scaled = T.copy()
    scaled[:3, :3] *= 1.01
    sheared = T.copy()
    sheared[:3, 0] += 0.01 * sheared[:3, 1]
    mirrored = T.copy()
    mirrored[:3, 0] *= -1.0  # det = -1: orthogonal but not a rotation
    return [('nan_position', nan_p, KinematicsError), ('nan_rotation', nan_R, KinematicsError),
            ('scaled', scaled, NotOrthonormalError), ('sheared', sheared, NotOrthonormalError),
            ('mirrored', mirrored, KinematicsError),
            ('shape', T[:3, :], KinematicsError)]


@pytest.mark.parametrize('name, bad, error', _bad_poses(), ids=[b[0] for b in _bad_poses()])
def test_invalid_desired_pose_raises_and_keeps_the_previous(name: str, bad: np.ndarray,
                                                          error: type[Exception]) -> None:
    c = PoseController(CONFIG)
    T = desired_pose()
    c.set_desired(0.0, T, TWIST)
    before = c.update(0.01, Q).q_dot
    with pytest.raises(error):
        c.set_desired(0.005, bad, np.zeros(6))
    np.testing.assert_array_equal(c.twist_des, TWIST)
    np.testing.assert_array_equal(c.update(0.01, Q).q_dot, before)


@pytest.mark.parametrize('twist', [[np.nan, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, np.inf], [0.1] * 5])
def test_invalid_desired_twist_raises_and_keeps_the_previous(twist: list[float]) -> None:
    c = PoseController(CONFIG)
    c.set_desired(0.0, desired_pose(), TWIST)
    before = c.update(0.01, Q).q_dot
    with pytest.raises(KinematicsError):
        c.set_desired(0.005, desired_pose(), twist)
    with pytest.raises(KinematicsError):
        c.attach_twist(twist)
    np.testing.assert_array_equal(c.twist_des, TWIST)
    np.testing.assert_array_equal(c.update(0.01, Q).q_dot, before)


def test_attach_twist_replaces_the_feed_forward() -> None:
    c = PoseController(CONFIG)
    T = desired_pose()
    c.set_desired(0.0, T)
    np.testing.assert_array_equal(c.twist_des, np.zeros(6))
    c.attach_twist(TWIST)
    np.testing.assert_array_equal(c.update(0.01, Q).q_dot, law(T, TWIST).q_dot)


def carried(T: np.ndarray, twist: np.ndarray, tau: float) -> np.ndarray:
    """The desired pose carried along its twist for tau s: p + v tau, rot(w tau) R."""
    out = T.copy()
    out[:3, 3] = T[:3, 3] + twist[:3] * tau
    out[:3, :3] = Rotation.from_rotvec(twist[3:] * tau).as_matrix() @ T[:3, :3]
    return out


@pytest.mark.parametrize('tau', [0.001, 0.002, 0.0137, 0.06])
def test_stamp_extrapolation_carries_the_pose_along_the_twist(tau: float) -> None:
    c = PoseController(CONFIG, desired_timeout=0.1)
    T = desired_pose()
    twist = TWIST * 10.0  # large, so that the carried pose differs clearly
    c.set_desired(50.0, T, twist, stamp=100.0)
    out = c.update(50.01, Q, stamp=100.0 + tau)
    assert out.status is CycleStatus.OK
    ref = law(carried(T, twist, tau), twist)
    np.testing.assert_allclose(out.q_dot, ref.q_dot, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(out.ep, ref.ep, rtol=0, atol=1e-13)
    assert not np.allclose(out.q_dot, law(T, twist).q_dot, atol=1e-6)


@pytest.mark.parametrize('stamp, tau', [(99.9, -0.1), (99.97, -0.03), (100.0, 0.0), (100.5, 0.1),
                                        (1e4, 0.1), (-1e4, -0.1)])
def test_stamp_extrapolation_is_clipped(stamp: float, tau: float) -> None:
    c = PoseController(CONFIG, desired_timeout=0.1)
    T = desired_pose()
    twist = TWIST * 10.0
    c.set_desired(50.0, T, twist, stamp=100.0)
    out = c.update(50.01, Q, stamp=stamp)  # fresh on the reception clock
    assert out.status is CycleStatus.OK
    np.testing.assert_allclose(out.q_dot, law(carried(T, twist, tau), twist).q_dot,
                               rtol=1e-12, atol=1e-14)


def test_no_extrapolation_without_both_stamps() -> None:
    T = desired_pose()
    ref = law(T, TWIST).q_dot
    c = PoseController(CONFIG)
    c.set_desired(0.0, T, TWIST, stamp=10.0)
    np.testing.assert_array_equal(c.update(0.01, Q).q_dot, ref)
    c = PoseController(CONFIG)
    c.set_desired(0.0, T, TWIST)
    np.testing.assert_array_equal(c.update(0.01, Q, stamp=10.05).q_dot, ref)


def carried_2nd(T: np.ndarray, twist: np.ndarray, accel: np.ndarray, tau: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """Second-order hold, from the definitions: pose and twist tau s after the sample."""
    moved = twist * tau + 0.5 * accel * tau * tau
    out = T.copy()
    out[:3, 3] = T[:3, 3] + moved[:3]
    out[:3, :3] = Rotation.from_rotvec(moved[3:]).as_matrix() @ T[:3, :3]
    return out, twist + accel * tau


def test_second_order_hold_uses_the_twist_rate_of_the_last_two_samples() -> None:
    c = PoseController(CONFIG, desired_timeout=0.1)
    T0, T1 = desired_pose(), desired_pose()
    T1[:3, 3] += [0.001, 0.0, -0.002]
    tw0, tw1 = TWIST, TWIST * 1.5
    c.set_desired(10.0, T0, tw0, stamp=10.0)
    c.set_desired(10.01, T1, tw1, stamp=10.01)
    accel = (tw1 - tw0) / 0.01
    for tau in (0.0, 0.002, 0.0099):
        out = c.update(10.01 + tau, Q, stamp=10.01 + tau)
        T_ref, tw_ref = carried_2nd(T1, tw1, accel, tau)
        np.testing.assert_allclose(out.q_dot, law(T_ref, tw_ref).q_dot, rtol=1e-10,
                                   atol=1e-13)
    # With a gap above desired_timeout between them, no rate is estimated (a new stream).
    c = PoseController(CONFIG, desired_timeout=0.1)
    c.set_desired(10.0, T0, tw0, stamp=10.0)
    c.set_desired(10.5, T1, tw1, stamp=10.5)
    out = c.update(10.505, Q, stamp=10.505)
    np.testing.assert_allclose(out.q_dot, law(carried(T1, tw1, 0.005), tw1).q_dot,
                               rtol=1e-10, atol=1e-13)


def test_each_measurement_takes_the_newest_sample_stamped_before_it() -> None:
    c = PoseController(CONFIG, desired_timeout=0.1)
    poses = {}
    for k in range(4):  # samples at 1.00, 1.01, 1.02, 1.03 s, all received at once
        T = desired_pose()
        T[:3, 3] += [0.002 * k, 0.0, 0.0]
        poses[k] = T
        c.set_desired(1.0, T, np.zeros(6), stamp=1.0 + 0.01 * k)
    # A measurement at 1.015 s: sample 1.01 (the newer ones are not due yet), at rest.
    np.testing.assert_allclose(c.update(1.0, Q, stamp=1.015).q_dot,
                               law(poses[1], np.zeros(6)).q_dot, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(c.update(1.0, Q, stamp=1.05).q_dot,
                               law(poses[3], np.zeros(6)).q_dot, rtol=1e-12, atol=1e-14)
    assert c.newest_desired_stamp == pytest.approx(1.03)


def test_a_measurement_before_every_sample_takes_the_oldest_carried_back() -> None:
    c = PoseController(CONFIG, desired_timeout=0.1)
    T = desired_pose()
    twist = TWIST * 10.0
    c.set_desired(1.0, T, twist, stamp=1.01)
    c.set_desired(1.0, T, twist, stamp=1.02)
    out = c.update(1.0, Q, stamp=1.004)
    np.testing.assert_allclose(out.q_dot, law(carried(T, twist, -0.006), twist).q_dot,
                               rtol=1e-10, atol=1e-13)


def test_a_late_twist_still_gets_the_rate_from_the_sample_before() -> None:
    # Pose and twist are two topics: the twist of the sample in force may come after a joint
    # state has already used that sample (and dropped the samples before the previous one).
    c = PoseController(CONFIG, desired_timeout=0.1)
    T = desired_pose()
    tw0, tw1 = TWIST, TWIST * 1.5
    c.set_desired(2.0, T, np.zeros(6), stamp=1.99)
    c.set_desired(2.0, T, tw0, stamp=2.0)
    c.set_desired(2.01, T, tw0, stamp=2.01)  # its twist (tw1) not in yet: a placeholder
    c.update(2.012, Q, stamp=2.012)
    assert c.attach_twist(tw1, stamp=2.01)
    assert not c.attach_twist(tw1, stamp=2.5)  # no pose of that stamp
    out = c.update(2.015, Q, stamp=2.015)
    T_ref, tw_ref = carried_2nd(T, tw1, (tw1 - tw0) / 0.01, 0.005)
    np.testing.assert_allclose(out.q_dot, law(T_ref, tw_ref).q_dot, rtol=1e-9, atol=1e-12)


def test_a_sample_arriving_out_of_order_or_twice_is_kept_in_stamp_order() -> None:
    c = PoseController(CONFIG, desired_timeout=0.1)
    A, B = desired_pose(), desired_pose()
    B[:3, 3] += [0.003, 0.0, 0.0]
    c.set_desired(0.0, B, np.zeros(6), stamp=2.0)
    c.set_desired(0.0, A, np.zeros(6), stamp=1.0)  # older, arrives late
    assert c.newest_desired_stamp == 2.0
    np.testing.assert_allclose(c.update(0.0, Q, stamp=1.5).q_dot, law(A, np.zeros(6)).q_dot,
                               rtol=1e-12, atol=1e-14)
    c.set_desired(0.0, A, np.zeros(6), stamp=2.0)  # the same stamp again replaces it
    np.testing.assert_allclose(c.update(0.0, Q, stamp=2.5).q_dot, law(A, np.zeros(6)).q_dot,
                               rtol=1e-12, atol=1e-14)


def test_a_twist_attaches_to_the_pose_of_its_stamp() -> None:
    c = PoseController(CONFIG, desired_timeout=0.1)
    T = desired_pose()
    c.set_desired(0.0, T, np.zeros(6), stamp=5.0)
    c.set_desired(0.0, T, np.zeros(6), stamp=5.01)
    c.attach_twist(TWIST, stamp=5.0)  # the older pose's twist, after the newer pose
    out = c.update(0.0, Q, stamp=5.0)
    np.testing.assert_allclose(out.q_dot, law(T, TWIST).q_dot, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize('timeout', [0.0, -0.1, float('nan'), float('inf')])
def test_bad_desired_timeout(timeout: float) -> None:
    with pytest.raises(InvalidGainError, match='desired_timeout'):
        PoseController(CONFIG, desired_timeout=timeout)


# --- acceleration limit ----------------------------------------------------------------------
def far_pose() -> np.ndarray:
    """A desired pose 0.2 m and 0.2 rad away: eq 52 asks for a fast start."""
    T = forward_kinematics(Q)
    T[:3, 3] += [0.12, -0.1, 0.12]
    T[:3, :3] = Rotation.from_rotvec([0.1, -0.1, 0.12]).as_matrix() @ T[:3, :3]
    return T


def test_first_command_continues_the_measured_velocity_then_ramps() -> None:
    dt, a = 0.002, 10.0
    c = PoseController(RAMPED, desired_timeout=10.0)
    T = far_pose()
    c.set_desired(0.0, T, TWIST)
    wanted = law(T, TWIST).q_dot
    assert np.abs(wanted).max() > 0.2  # a step of this size is what the limit prevents
    measured = np.array([0.01, -0.02, 0.0, 0.03, 0.0, -0.01])
    out = c.update(0.0, Q, stamp=0.0, q_dot_measured=measured)
    np.testing.assert_array_equal(out.q_dot, measured)
    assert out.acceleration_limited and out.status is CycleStatus.ACCELERATION_LIMITED
    previous = out.q_dot
    for k in range(1, 400):
        out = c.update(k * dt, Q, stamp=k * dt, q_dot_measured=previous)
        step = out.q_dot - previous
        assert np.abs(step).max() <= a * dt * (1 + 1e-12)
        # Uniform scaling: the step points at the unlimited command.
        direction = wanted - previous
        assert np.linalg.norm(np.cross(step[:3], direction[:3])) <= 1e-9 * np.linalg.norm(
            direction[:3]) + 1e-15
        previous = out.q_dot
        if not out.acceleration_limited:
            break
    np.testing.assert_allclose(out.q_dot, wanted, rtol=0, atol=1e-15)
    assert out.status is CycleStatus.OK
    ramp_time = k * dt
    expected = np.abs(wanted - measured).max() / a
    assert expected - dt <= ramp_time <= expected + dt


def test_ramp_starts_from_zero_without_a_measured_velocity_and_after_a_stop() -> None:
    c = PoseController(RAMPED, desired_timeout=10.0)
    T = far_pose()
    c.set_desired(0.0, T, TWIST)
    np.testing.assert_array_equal(c.update(0.0, Q, stamp=0.0).q_dot, np.zeros(6))
    for k in range(1, 200):
        out = c.update(k * 0.002, Q, stamp=k * 0.002)
    assert not out.acceleration_limited
    # Invalid joint states stop the arm at once (no ramp down: a stop is the safe action) ...
    bad = c.update(0.4, [np.nan] * 6, stamp=0.4)
    np.testing.assert_array_equal(bad.q_dot, np.zeros(6))
    # ... and the next motion ramps up from zero.
    out = c.update(0.402, Q, stamp=0.402, q_dot_measured=law(T, TWIST).q_dot)
    assert out.acceleration_limited
    np.testing.assert_allclose(np.abs(out.q_dot).max(), 10.0 * 0.002, rtol=1e-12)
    # A watchdog stop told through stopped() does the same.
    for k in range(202, 400):
        c.update(k * 0.002, Q, stamp=k * 0.002)
    c.stopped(0.8)
    out = c.update(0.802, Q, stamp=0.802)
    np.testing.assert_allclose(np.abs(out.q_dot).max(), 10.0 * 0.002, rtol=1e-12)


@pytest.mark.parametrize('dt, expected', [
    (0.002, 10.0 * 0.002),   # the step grows with dt ...
    (0.005, 10.0 * 0.005),
    (0.05, 10.0 * RAMP_MAX_DT),  # ... up to RAMP_MAX_DT (the arm ran the old command meanwhile)
    (RAMP_RESTART_GAP, 0.0),  # a gap: restart from the measured velocity
    (-0.001, 0.0),           # a clock gone back: restart too
])
def test_late_joint_states_never_allow_a_bigger_step(dt: float, expected: float) -> None:
    lim = AccelerationLimiter(np.full(6, 10.0))
    for _ in range(5):
        lim.limit(np.zeros(6), 0.002)
    out, changed = lim.limit(np.full(6, 1.0), dt, q_dot_measured=np.zeros(6))
    assert changed
    np.testing.assert_allclose(out, np.full(6, expected), rtol=1e-12, atol=1e-15)


def test_late_joint_states_count_their_stamps_up_to_ramp_max_dt() -> None:
    # The same through PoseController: dt is the interval between the joint states' stamps.
    a = 10.0
    c = PoseController(RAMPED, desired_timeout=10.0)
    T = far_pose()
    c.set_desired(0.0, T, TWIST)
    previous = c.update(0.0, Q, stamp=0.0).q_dot
    for stamp, dt in ((0.002, 0.002), (0.007, 0.005), (0.057, RAMP_MAX_DT)):
        out = c.update(stamp, Q, stamp=stamp)
        assert np.abs(out.q_dot - previous).max() == pytest.approx(a * dt, rel=1e-9)
        previous = out.q_dot


def test_a_burst_of_late_answers_is_limited_by_the_time_between_sends() -> None:
    # A controller that catches up answers joint states stamped 2 ms apart within 0.1 ms:
    # the arm follows the newest command, so the ramp must follow the send times.
    a, stamp_dt, send_dt = 10.0, 0.002, 0.0001
    c = PoseController(RAMPED, desired_timeout=10.0)
    T = far_pose()
    c.set_desired(0.0, T, TWIST)
    previous = c.update(0.0, Q, stamp=0.0).q_dot  # the first: from rest
    for k in range(1, 11):  # the burst, 50 ms after the first answer
        out = c.update(0.05 + k * send_dt, Q, stamp=k * stamp_dt)
        expected = a * (stamp_dt if k == 1 else send_dt)
        assert np.abs(out.q_dot - previous).max() == pytest.approx(expected, rel=1e-9)
        previous = out.q_dot
    # 2 ms + 9 x 0.1 ms of ramp, not 10 x 2 ms
    assert np.abs(previous).max() == pytest.approx(a * (stamp_dt + 9 * send_dt), rel=1e-9)
    # Caught up: sends 2 ms apart again, steps of a * 2 ms.
    for k in range(11, 14):
        out = c.update(0.05 + 10 * send_dt + (k - 10) * stamp_dt, Q, stamp=k * stamp_dt)
        assert np.abs(out.q_dot - previous).max() == pytest.approx(a * stamp_dt, rel=1e-9)
        previous = out.q_dot
    # Without send times (no stamp: t counts) the times alone count.
    c = PoseController(RAMPED, desired_timeout=10.0)
    c.set_desired(0.0, T, TWIST)
    previous = c.update(0.0, Q).q_dot
    out = c.update(stamp_dt, Q).q_dot
    assert np.abs(out - previous).max() == pytest.approx(a * stamp_dt, rel=1e-9)
    previous = out
    out = c.update(2 * stamp_dt, Q, t_sent=5.0).q_dot  # no previous send time: times
    assert np.abs(out - previous).max() == pytest.approx(a * stamp_dt, rel=1e-9)
    previous = out
    out = c.update(3 * stamp_dt, Q, t_sent=5.0).q_dot  # sent at the same instant: no step
    np.testing.assert_array_equal(out, previous)


def test_a_late_joint_state_answered_soon_after_the_previous_command_continues_the_ramp(
        ) -> None:
    # Stamps 0.2 s apart but commands 5 ms apart: the arm has not timed out between them,
    # so the ramp goes on from the previous command, by the 5 ms.
    a = 10.0
    c = PoseController(RAMPED, desired_timeout=10.0)
    c.set_desired(0.0, far_pose(), TWIST)
    previous = c.update(0.0, Q, stamp=0.0, t_sent=100.0).q_dot
    previous = c.update(0.0, Q, stamp=0.002, t_sent=100.002).q_dot
    out = c.update(0.0, Q, stamp=0.202, t_sent=100.007)
    assert out.acceleration_limited
    assert np.abs(out.q_dot - previous).max() == pytest.approx(a * 0.005, rel=1e-9)
    # Sent 0.1 s or more after the previous command: a new ramp, from the measured velocity.
    measured = np.full(6, 0.01)
    out = c.update(0.0, Q, stamp=0.4, t_sent=100.2, q_dot_measured=measured)
    np.testing.assert_array_equal(out.q_dot, measured)


def test_a_single_long_interval_is_no_command_period() -> None:
    # A restarted controller under load: its first command, then a 0.7 s stall. The arm's
    # command timeout has stopped it meanwhile, so the ramp restarts from the measured
    # velocity (counted as a step, the interval would allow a x 0.7 s = 7 rad/s).
    a = 10.0
    lim = AccelerationLimiter(np.full(6, a))
    lim.limit(np.zeros(6), math.inf)
    out, changed = lim.limit(np.full(6, 0.5), 0.7, q_dot_measured=np.zeros(6))
    assert changed
    np.testing.assert_array_equal(out, np.zeros(6))
    out, _ = lim.limit(np.full(6, 0.5), 0.002, q_dot_measured=np.zeros(6))
    np.testing.assert_allclose(out, np.full(6, a * 0.002), rtol=1e-9)
    # After stops, too.
    lim = AccelerationLimiter(np.full(6, a))
    for _ in range(5):
        lim.stopped()
    out, _ = lim.limit(np.full(6, 0.5), 0.3, q_dot_measured=np.zeros(6))
    np.testing.assert_array_equal(out, np.zeros(6))


def test_per_joint_limits_and_unlimited_joints() -> None:
    lim = AccelerationLimiter([1.0, 2.0, 4.0, np.inf, np.inf, np.inf])
    lim.limit(np.zeros(6), math.inf)
    out, changed = lim.limit(np.array([0.0, 0.0, 0.0, 5.0, 0.0, 0.0]), 0.01)
    assert not changed  # only unlimited joints change
    np.testing.assert_array_equal(out, [0.0, 0.0, 0.0, 5.0, 0.0, 0.0])
    out, changed = lim.limit(np.array([0.0, 1.0, 1.0, 5.0, 0.0, 0.0]), 0.01)
    assert changed  # joint 2 (2 rad/s^2 x 10 ms = 0.02) binds: scale 0.02
    np.testing.assert_allclose(out, [0.0, 0.02, 0.02, 5.0, 0.0, 0.0], rtol=1e-12)


def test_measured_velocity_beyond_the_limits_is_clipped_where_a_ramp_starts() -> None:
    vmax = np.full(6, 2.0)
    lim = AccelerationLimiter(np.full(6, 10.0), vmax)
    out, _ = lim.limit(np.zeros(6), math.inf, q_dot_measured=[5.0, -5.0, 0.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(out, [2.0, -2.0, 0.0, 0.0, 0.0, 0.0])
    out, _ = lim.limit(np.zeros(6), 0.5, q_dot_measured=[np.nan] * 6)  # not trusted: zero
    np.testing.assert_array_equal(out, np.zeros(6))


@pytest.mark.parametrize('bad', [0.0, -1.0, np.nan, [1.0, 2.0], 'fast'])
def test_bad_max_joint_acceleration(bad: object) -> None:
    with pytest.raises(InvalidGainError, match='max_joint_acceleration'):
        ControllerConfig.create(max_joint_acceleration=bad)  # type: ignore[arg-type]


def test_raw_law_config_is_not_ramped() -> None:
    raw = ControllerConfig.create(Kp=0.5, Ko=1.0, enforce_velocity_limits=False)
    c = PoseController(raw)
    T = far_pose()
    c.set_desired(0.0, T, TWIST)
    out = c.update(0.0, Q, stamp=0.0)
    np.testing.assert_array_equal(
        out.q_dot, pose_control_law(Q, T[:3, 3], T[:3, :3], TWIST[:3], TWIST[3:], raw).q_dot)


@pytest.mark.parametrize('rate_hz', [5.0, 50.0, 100.0, 125.0, 500.0, 1000.0])
def test_ramp_at_low_command_rates(rate_hz: float) -> None:
    # From 100 Hz up the ramp reaches the wanted command at a dt per period; below it counts
    # at most RAMP_MAX_DT per step, and below 10 Hz every command starts a ramp (the arm's
    # command timeout stops it between commands): the command stays where the arm is.
    a, dt = 10.0, 1.0 / rate_hz
    step = a * min(dt, RAMP_MAX_DT)
    c = PoseController(RAMPED, desired_timeout=10.0)
    c.set_desired(0.0, far_pose(), TWIST)
    wanted = law(far_pose(), TWIST).q_dot
    out = c.update(0.0, Q, stamp=0.0, q_dot_measured=np.zeros(6)).q_dot
    np.testing.assert_array_equal(out, np.zeros(6))  # the first: where the arm is
    steps = []
    for k in range(1, 1000):
        previous = out
        result = c.update(k * dt, Q, stamp=k * dt, q_dot_measured=previous)
        out = result.q_dot
        steps.append(float(np.abs(out - previous).max()))
        if not result.acceleration_limited or k * dt > 5.0:
            break
    if dt >= RAMP_RESTART_GAP:
        assert max(steps) == 0.0
        return
    np.testing.assert_allclose(out, wanted, rtol=0, atol=1e-15)
    assert max(steps) <= step * (1 + 1e-12)
    assert len(steps) <= int(np.ceil(np.abs(wanted).max() / step)) + 1


def test_time_going_backwards_restarts_the_ramp() -> None:
    c = PoseController(RAMPED, desired_timeout=100.0)
    c.set_desired(0.0, far_pose(), TWIST)
    for k in range(10):
        c.update(5.0 + 0.002 * k, Q, stamp=5.0 + 0.002 * k)
    # A sim restarted with a reset clock: start again from the measured velocity.
    measured = np.full(6, 0.01)
    out = c.update(1.0, Q, stamp=1.0, q_dot_measured=measured)
    assert out.acceleration_limited
    np.testing.assert_array_equal(out.q_dot, measured)


def test_non_finite_law_output_becomes_a_stop() -> None:
    from ur10_controller import limit_acceleration
    lim = AccelerationLimiter(np.full(6, 10.0))
    out = law(desired_pose(), TWIST)
    bad = limit_acceleration(type(out)(**{**out.__dict__, 'q_dot': np.array(
        [np.nan, 0, 0, 0, 0, 0])}), lim, math.inf)
    np.testing.assert_array_equal(bad.q_dot, np.zeros(6))
    assert bad.status is CycleStatus.INPUT_INVALID and 'non-finite' in bad.message
    # and the next command ramps from that stop
    nxt = limit_acceleration(out, lim, 0.002)
    assert np.abs(nxt.q_dot).max() <= 10.0 * 0.002 * (1 + 1e-12)


@pytest.mark.parametrize('bad', [0.0, -1.0, np.nan, [1.0, 2.0]])
def test_limiter_refuses_bad_bounds(bad: object) -> None:
    with pytest.raises(InvalidGainError, match='max_joint_acceleration'):
        AccelerationLimiter(bad)  # type: ignore[arg-type]


def test_a_pose_before_its_twist_is_carried_by_the_newest_twist_without_a_rate() -> None:
    c = PoseController(CONFIG, desired_timeout=0.1)
    T = desired_pose()
    with pytest.raises(ValueError, match='twist_pending'):
        c.set_desired(0.0, T, TWIST, stamp=0.0, twist_pending=True)
    c.set_desired(0.0, T, TWIST, stamp=0.0)
    c.set_desired(0.01, T, stamp=0.01, twist_pending=True)
    out = c.update(0.015, Q, stamp=0.015)
    used = c.used
    assert used is not None and not used.own_twist
    assert (used.stamp, used.twist_stamp, used.accel_from) == (0.01, 0.0, None)
    np.testing.assert_allclose(out.q_dot, law(carried(T, TWIST, 0.005), TWIST).q_dot,
                               rtol=1e-12, atol=1e-15)
    assert c.attach_twist(2 * TWIST, 0.01)
    c.update(0.016, Q, stamp=0.016)
    used = c.used
    assert used is not None and used.own_twist and used.accel_from == 0.0
    np.testing.assert_allclose(used.accel, TWIST / 0.01, rtol=1e-12)

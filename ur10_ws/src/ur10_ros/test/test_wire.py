"""The loop's CDR codec against rclpy's own serialization, field by field and byte by byte."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from ur10_kinematics import InvalidInputError, JOINT_NAMES
from ur10_ros.wire import (
    ControllerStateEncoder,
    decode_controller_state,
    decode_float64_array,
    decode_header,
    decode_joint_state,
    decode_pose_stamped,
    decode_twist_stamped,
    encode_float64_array,
    encode_header,
    encode_joint_state,
    encode_path,
    encode_pose_stamped,
    encode_twist_stamped,
    JointStateDecoder,
    JointStateEncoder,
    peek_stamp,
    TwistStampedEncoder,
    WireFormatError,
)

serialization = pytest.importorskip('rclpy.serialization')
from geometry_msgs.msg import PoseStamped, TwistStamped  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray, Header, MultiArrayDimension  # noqa: E402

RNG = np.random.default_rng(7)
# Odd and even name and frame lengths, so that every padding case occurs.
NAME_SETS = [list(JOINT_NAMES), ['a', 'bb', 'ccc', 'dddd', 'eeeee'], ['j'], [],
             ['schulter_\u00fc', 'x' * 37]]
FRAMES = ['', 'b', 'base', 'base_link_', 'tool0\u00e9']
STAMPS = [0, 1, 999_999_999, 1_000_000_000, 1_797_486_670_700_338_488]


def _assert_same_bytes(ours: bytes, msg: object) -> None:
    theirs = serialization.serialize_message(msg)
    # rclpy sizes its buffer by an estimate: it can be longer than the message (junk tail).
    assert len(ours) <= len(theirs) <= len(ours) + 16, (len(ours), len(theirs))
    a = np.frombuffer(ours, np.uint8)
    b = np.frombuffer(theirs[:len(ours)], np.uint8)
    differ = np.flatnonzero(a != b)
    # Where they differ, ours must be a zero padding byte: a byte that the message's
    # decoding does not depend on (checked by flipping it in rclpy's input).
    for i in differ:
        assert a[i] == 0, f'byte {i} differs: ours {a[i]}, rclpy {b[i]}'
        flipped = bytearray(ours)
        flipped[i] = 0xA5
        again = serialization.deserialize_message(bytes(flipped), type(msg))
        assert again == serialization.deserialize_message(ours, type(msg)), (
            f'byte {i} is data, not padding, and differs from rclpy')


@pytest.mark.parametrize('names', NAME_SETS)
@pytest.mark.parametrize('frame', FRAMES)
def test_joint_state_bytes_and_fields_equal_rclpy(names, frame):
    for stamp in STAMPS:
        n = len(names)
        for with_velocity, with_effort in ((True, False), (False, False), (True, True),
                                           (False, True)):
            pos = RNG.normal(size=n)
            vel = RNG.normal(size=n) if with_velocity else np.zeros(0)
            eff = RNG.normal(size=n) if with_effort else np.zeros(0)
            msg = JointState()
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 10 ** 9)
            msg.header.frame_id = frame
            msg.name = names
            msg.position, msg.velocity, msg.effort = pos.tolist(), vel.tolist(), eff.tolist()
            ours = encode_joint_state(stamp, names, pos, vel, eff, frame)
            _assert_same_bytes(ours, msg)
            back = serialization.deserialize_message(ours, JointState)
            assert back == msg
            got = decode_joint_state(serialization.serialize_message(msg))
            assert got.stamp_ns == stamp and got.frame_id == frame
            assert list(got.name) == names
            np.testing.assert_array_equal(got.position, pos)
            np.testing.assert_array_equal(got.velocity, vel)
            np.testing.assert_array_equal(got.effort, eff)


def test_fixed_layout_encoder_equals_the_general_one():
    enc = JointStateEncoder(JOINT_NAMES, 'base')
    for stamp in STAMPS:
        q, qd = RNG.normal(size=6), RNG.normal(size=6)
        assert enc.encode(stamp, q, qd) == encode_joint_state(stamp, JOINT_NAMES, q, qd,
                                                               frame_id='base')
    with pytest.raises(WireFormatError, match='at least one'):
        JointStateEncoder([])


def test_decoder_maps_by_name_and_keeps_up_with_a_changing_layout():
    dec = JointStateDecoder(JOINT_NAMES)
    q = np.arange(6) * 0.1
    order = [3, 0, 5, 1, 4, 2]
    names = [JOINT_NAMES[i] for i in order] + ['gripper_joint']
    for _ in range(2):  # the second pass takes the cached layout
        stamp, q_got, qd_got, frame = dec.decode(
            encode_joint_state(5, names, [*q[order], 9.0], [*(q[order] * 2), 9.0]))
        assert stamp == 5 and frame == ''
        np.testing.assert_array_equal(q_got, q)
        np.testing.assert_array_equal(qd_got, 2 * q)
    # Another layout (no gripper, no velocities) is learned anew.
    stamp, q_got, qd_got, _ = dec.decode(encode_joint_state(6, JOINT_NAMES, q))
    np.testing.assert_array_equal(q_got, q)
    assert qd_got is None
    # And the decoder agrees with rclpy's message for rclpy's own bytes (junk padding).
    msg = JointState(name=names, position=[*q[order], 9.0], velocity=[*q[order], 9.0])
    for _ in range(2):
        _, q_got, qd_got, _ = dec.decode(serialization.serialize_message(msg))
        np.testing.assert_array_equal(q_got, q)
        np.testing.assert_array_equal(qd_got, q)


@pytest.mark.parametrize('names, pos, vel, match', [
    (JOINT_NAMES[:5], [0.0] * 5, [], 'lacks'),
    ([*JOINT_NAMES, 'elbow_joint'], [0.0] * 7, [], 'twice'),
    (JOINT_NAMES, [0.0] * 5, [], '6 names but 5 positions'),
    (JOINT_NAMES, [0.0] * 6, [0.0] * 3, '6 names but 3 velocities'),
    (JOINT_NAMES, [0.0, float('nan'), 0, 0, 0, 0], [], 'NaN'),
    (JOINT_NAMES, [0.0] * 6, [0.0, 0, float('inf'), 0, 0, 0], 'NaN or inf'),
])
def test_decoder_refuses_bad_joint_states(names, pos, vel, match):
    dec = JointStateDecoder(JOINT_NAMES)
    for _ in range(2):  # fresh, and after a good message taught it a layout
        with pytest.raises(InvalidInputError, match=match):
            dec.decode(encode_joint_state(1, names, pos, vel))
        dec.decode(encode_joint_state(1, JOINT_NAMES, [0.0] * 6, [0.0] * 6))


def test_truncated_and_garbled_bytes_are_refused_with_the_field():
    good = encode_joint_state(1, JOINT_NAMES, np.zeros(6), np.zeros(6))
    dec = JointStateDecoder(JOINT_NAMES)
    for cut in (0, 3, 10, 40, len(good) - 60, len(good) - 10, len(good) - 1):
        with pytest.raises(WireFormatError, match='joint_states'):
            decode_joint_state(good[:cut])
    with pytest.raises(WireFormatError, match='encapsulation'):
        decode_joint_state(b'\x07\x01\x00\x00' + good[4:])
    huge = bytearray(good)
    struct.pack_into('<I', huge, 20, 10 ** 6)  # name count (after the empty frame_id)
    with pytest.raises(WireFormatError, match='name'):
        decode_joint_state(bytes(huge))
    dec.decode(good)
    with pytest.raises(WireFormatError, match='velocity'):
        dec.decode(good[:-20])  # the cached layout still checks the length


def test_big_endian_payload_decodes():
    stamp, frame = 123_000_000_456, 'base'
    payload = struct.pack('>iI', 123, 456) + struct.pack('>I', 5) + b'base\x00'
    assert decode_header(b'\x00\x00\x00\x00' + payload) == (stamp, frame)
    assert peek_stamp(b'\x00\x00\x00\x00' + payload) == stamp
    # A whole JointState, big endian, built field by field: decoded, also by the decoder
    # (which only caches little-endian layouts).
    names = ['b', 'a']
    be = struct.pack('>iI', 1, 2) + struct.pack('>I', 1) + b'\x00' + b'\x00' * 3
    be += struct.pack('>I', 2) + struct.pack('>I', 2) + b'b\x00' + b'\x00' * 2
    be += struct.pack('>I', 2) + b'a\x00' + b'\x00' * 2
    be += struct.pack('>I', 2) + struct.pack('>2d', 0.25, -0.5)  # doubles at offset 40
    be += struct.pack('>I', 0) + struct.pack('>I', 0)
    msg = decode_joint_state(b'\x00\x00\x00\x00' + be)
    assert msg.stamp_ns == 1_000_000_002 and list(msg.name) == names
    np.testing.assert_array_equal(msg.position, [0.25, -0.5])
    dec = JointStateDecoder(['a', 'b'])
    for _ in range(2):
        _, q, qd, _ = dec.decode(b'\x00\x00\x00\x00' + be)
        np.testing.assert_array_equal(q, [-0.5, 0.25])
        assert qd is None
    assert peek_stamp(b'\x07\x01\x00\x00' + be) == 0  # no CDR: no stamp


def test_the_cached_layout_still_checks_every_length():
    dec = JointStateDecoder(JOINT_NAMES)
    good = encode_joint_state(1, JOINT_NAMES, np.zeros(6), np.zeros(6))
    no_vel = encode_joint_state(1, JOINT_NAMES, np.zeros(6))
    dec.decode(good)  # learn the layout
    for data, field in ((good[:-4], 'effort count'), (no_vel[:-4], 'effort count'),
                        (good[:-30], 'velocity')):
        with pytest.raises(WireFormatError, match=field):
            dec.decode(data)
    with_effort = encode_joint_state(1, JOINT_NAMES, np.zeros(6), np.zeros(6), np.ones(6))
    dec.decode(with_effort)
    with pytest.raises(WireFormatError, match='effort'):
        dec.decode(with_effort[:-8])


@pytest.mark.parametrize('n', [0, 1, 6, 7])
def test_float64_array_equals_rclpy(n):
    values = RNG.normal(size=n)
    msg = Float64MultiArray(data=values.tolist())
    ours = encode_float64_array(values)
    _assert_same_bytes(ours, msg)
    assert serialization.deserialize_message(ours, Float64MultiArray) == msg
    np.testing.assert_array_equal(decode_float64_array(serialization.serialize_message(msg)),
                                  values)
    # A sender that fills the layout: it is skipped, the data kept.
    msg.layout.dim = [MultiArrayDimension(label='joints', size=n, stride=n),
                      MultiArrayDimension(label='x', size=1, stride=1)]
    msg.layout.data_offset = 0
    np.testing.assert_array_equal(decode_float64_array(serialization.serialize_message(msg)),
                                  values)
    with pytest.raises(WireFormatError, match='Float64MultiArray'):
        decode_float64_array(ours[:-1] if n else ours[:10])


@pytest.mark.parametrize('frame', FRAMES)
def test_header_pose_and_twist_equal_rclpy(frame):
    for stamp in STAMPS:
        sec, nanosec = divmod(stamp, 10 ** 9)
        header = Header(frame_id=frame)
        header.stamp.sec, header.stamp.nanosec = sec, nanosec
        ours = encode_header(stamp, frame)
        _assert_same_bytes(ours, header)
        assert decode_header(serialization.serialize_message(header)) == (stamp, frame)

        p, quat = RNG.normal(size=3), RNG.normal(size=4)
        pose = PoseStamped(header=header)
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = p.tolist()
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = quat.tolist()
        ours = encode_pose_stamped(stamp, frame, p, quat)
        _assert_same_bytes(ours, pose)
        assert serialization.deserialize_message(ours, PoseStamped) == pose
        s, f, p_got, q_got = decode_pose_stamped(serialization.serialize_message(pose))
        assert (s, f) == (stamp, frame)
        np.testing.assert_array_equal(p_got, p)
        np.testing.assert_array_equal(q_got, quat)

        tw = RNG.normal(size=6)
        twist = TwistStamped(header=header)
        lin, ang = twist.twist.linear, twist.twist.angular
        lin.x, lin.y, lin.z, ang.x, ang.y, ang.z = tw.tolist()
        ours = encode_twist_stamped(stamp, frame, tw)
        _assert_same_bytes(ours, twist)
        assert serialization.deserialize_message(ours, TwistStamped) == twist
        s, f, tw_got = decode_twist_stamped(serialization.serialize_message(twist))
        assert (s, f) == (stamp, frame)
        np.testing.assert_array_equal(tw_got, tw)
        with pytest.raises(WireFormatError, match='TwistStamped'):
            decode_twist_stamped(ours[:-8])


def test_stamps_out_of_range_are_refused():
    with pytest.raises(WireFormatError, match='stamp'):
        encode_header(2 ** 31 * 10 ** 9)
    bad = bytearray(encode_header(5))
    struct.pack_into('<I', bad, 8, 10 ** 9)  # nanosec
    with pytest.raises(WireFormatError, match='nanosec'):
        decode_header(bytes(bad))


@pytest.mark.parametrize('frame', FRAMES)
def test_fixed_layout_twist_encoder_and_peek_stamp(frame):
    enc = TwistStampedEncoder(frame)
    for stamp in STAMPS:
        tw = RNG.normal(size=6)
        data = enc.encode(stamp, tw[:3].tolist(), tw[3:].tolist())
        assert data == encode_twist_stamped(stamp, frame, tw)
        assert peek_stamp(data) == stamp
    assert peek_stamp(b'\x00\x01\x00') == 0


STATUSES = ['ok', 'acceleration_limited', 'input_invalid', 'writer_conflict', '']


@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('status', STATUSES)
def test_controller_state_bytes_and_fields_equal_rclpy(frame, status):
    controller_state = pytest.importorskip('ur10_msgs.msg')
    encoder = ControllerStateEncoder(frame)
    for stamp in STAMPS:
        for answers, limited, damped in ((True, False, True), (False, True, False)):
            v = RNG.normal(size=35)
            at = STAMPS.index(stamp)
            desired = tuple(STAMPS[(at + k) % len(STAMPS)] for k in (1, 2, 3))
            ours = encoder.encode(stamp, status, answers, desired, v[0], v[1:8], v[8:14],
                                  v[14:20], v[20:23], v[23:26], v[26:32], v[32], v[33], v[34],
                                  limited, damped)
            msg = controller_state.ControllerState()
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 10 ** 9)
            msg.header.frame_id = frame
            msg.status, msg.answers_joint_state = status, answers
            for field, ns in zip((msg.desired_stamp, msg.desired_twist_stamp,
                                  msg.desired_twist_rate_from), desired):
                field.sec, field.nanosec = divmod(ns, 10 ** 9)
            msg.desired_carry = v[0]
            p, o = msg.desired_pose.position, msg.desired_pose.orientation
            p.x, p.y, p.z, o.x, o.y, o.z, o.w = v[1:8].tolist()
            tw = msg.desired_twist
            (tw.linear.x, tw.linear.y, tw.linear.z, tw.angular.x, tw.angular.y,
             tw.angular.z) = v[8:14].tolist()
            a = msg.desired_twist_rate
            (a.linear.x, a.linear.y, a.linear.z, a.angular.x, a.angular.y,
             a.angular.z) = v[14:20].tolist()
            e, f = msg.position_error, msg.orientation_error
            e.x, e.y, e.z, f.x, f.y, f.z = v[20:26].tolist()
            msg.command = v[26:32].tolist()
            msg.velocity_scale, msg.sigma_min, msg.damping = v[32:35].tolist()
            msg.acceleration_limited, msg.orientation_damped = limited, damped
            _assert_same_bytes(ours, msg)
            got = decode_controller_state(serialization.serialize_message(msg))
            assert (got.stamp_ns, got.frame_id, got.status, got.answers_joint_state,
                    got.desired_stamp_ns, got.desired_twist_stamp_ns,
                    got.desired_twist_rate_from_ns) == (stamp, frame, status, answers, *desired)
            np.testing.assert_array_equal(np.r_[
                got.desired_carry_s, got.desired_position, got.desired_quaternion,
                got.desired_twist, got.desired_twist_rate, got.ep, got.eo, got.command,
                got.velocity_scale, got.sigma_min, got.damping], v)
            assert (got.acceleration_limited, got.orientation_damped) == (limited, damped)


def test_controller_state_keeps_nan_and_refuses_truncated_bytes_and_bad_bools():
    nan3 = [np.nan] * 3  # the law did not run: NaN travels as a value
    data = ControllerStateEncoder('base').encode(
        5, 'input_invalid', True, (3, 0, 0), 0.0, [np.nan] * 7, np.zeros(6), np.zeros(6),
        nan3, nan3,
        np.zeros(6), 1.0, 0.1, 0.0, False, False)
    got = decode_controller_state(data)
    assert np.all(np.isnan(np.r_[got.desired_position, got.desired_quaternion, got.ep, got.eo]))
    assert got.status == 'input_invalid' and got.desired_stamp_ns == 3
    with pytest.raises(WireFormatError, match='truncated in orientation_damped'):
        decode_controller_state(data[:-1])
    with pytest.raises(WireFormatError, match='acceleration_limited is 7'):
        decode_controller_state(data[:-2] + b'\x07\x00')


@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('n', [0, 1, 2, 7])
def test_path_equals_rclpy(frame, n):
    stamps = [STAMPS[k % len(STAMPS)] + k for k in range(n)]
    p, quat = RNG.normal(size=(n, 3)), RNG.normal(size=(n, 4))
    msg = Path()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(STAMPS[-1], 10 ** 9)
    msg.header.frame_id = frame
    for k in range(n):
        pose = PoseStamped()
        pose.header.stamp.sec, pose.header.stamp.nanosec = divmod(stamps[k], 10 ** 9)
        pose.header.frame_id = frame
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = p[k].tolist()
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = quat[k].tolist()
        msg.poses.append(pose)
    ours = encode_path(STAMPS[-1], frame, stamps, p, quat)
    _assert_same_bytes(ours, msg)
    assert serialization.deserialize_message(ours, Path) == msg


def test_path_refuses_arrays_of_other_lengths():
    with pytest.raises(WireFormatError, match='Path: 2 stamps'):
        encode_path(0, 'base', [0, 1], np.zeros((3, 3)), np.zeros((2, 4)))

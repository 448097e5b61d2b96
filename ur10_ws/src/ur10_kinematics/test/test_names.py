"""Joint and frame names with ur_robot_driver's tf_prefix (ur10_kinematics.names)."""

from __future__ import annotations

import pytest

from ur10_kinematics import (
    arm_frame_prefix,
    check_tf_prefix,
    get_model,
    InvalidInputError,
    JOINT_NAMES,
    prefixed_frame,
    prefixed_joint_names,
    tf_prefix_of_joint_names,
    with_tf_prefix,
)


def test_prefixed_names_are_the_drivers() -> None:
    assert prefixed_joint_names('arm1_') == (
        'arm1_shoulder_pan_joint', 'arm1_shoulder_lift_joint', 'arm1_elbow_joint',
        'arm1_wrist_1_joint', 'arm1_wrist_2_joint', 'arm1_wrist_3_joint')
    assert prefixed_joint_names('') == JOINT_NAMES
    assert prefixed_frame('arm1_', 'base') == 'arm1_base'
    assert prefixed_frame('arm1_', '') == ''  # ur_robot_driver's empty joint_states frame
    assert prefixed_frame('', 'base_link') == 'base_link'


@pytest.mark.parametrize('bad', ['arm 1', 'arm1/', '/arm1_', 'ärm', 'a-b'])
def test_a_prefix_that_cannot_start_a_name_is_refused(bad: str) -> None:
    with pytest.raises(InvalidInputError, match=f'tf_prefix {bad!r} may hold only letters'):
        check_tf_prefix(bad)


def test_a_frame_id_that_already_has_the_prefix_is_refused() -> None:
    with pytest.raises(InvalidInputError, match="give it without the prefix \\('base'\\)"):
        prefixed_frame('arm1_', 'arm1_base')


def test_the_model_keeps_its_table_and_gets_prefixed_names() -> None:
    model = get_model('ur')
    prefixed = with_tf_prefix(model, 'arm2_')
    assert prefixed.joint_names == prefixed_joint_names('arm2_')
    assert (prefixed.a, prefixed.d, prefixed.alpha, prefixed.q_min, prefixed.qd_max) == (
        model.a, model.d, model.alpha, model.q_min, model.qd_max)
    assert prefixed.name == 'ur'
    assert with_tf_prefix(model, '') is model


@pytest.mark.parametrize('names, prefix', [
    (list(JOINT_NAMES), ''),
    (list(prefixed_joint_names('arm1_'))[::-1] + ['arm1_gripper_joint'], 'arm1_'),
    (list(prefixed_joint_names('arm1_')) + list(prefixed_joint_names('a1_arm1_')), 'arm1_'),
    (list(JOINT_NAMES)[:5], None),
    (list(prefixed_joint_names('arm1_'))[:5] + ['arm2_wrist_3_joint'], None),
    ([], None),
])
def test_the_prefix_is_found_from_a_joint_name_list(names: list[str], prefix: str | None
                                                    ) -> None:
    assert tf_prefix_of_joint_names(names) == prefix


@pytest.mark.parametrize('frame, prefix', [
    ('arm2_base', 'arm2_'), ('arm2_base_link', 'arm2_'), ('arm2_tool0', 'arm2_'),
    ('base', ''), ('base_link', ''), ('world', None), ('arm2/base', None),
])
def test_an_arm_frame_names_its_prefix(frame: str, prefix: str | None) -> None:
    assert arm_frame_prefix(frame) == prefix

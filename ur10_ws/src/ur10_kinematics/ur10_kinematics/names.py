"""Joint and frame names of one arm with ur_robot_driver's ``tf_prefix``.

A cell with several UR arms runs each driver with its own ``tf_prefix`` (for example
``arm1_``); that driver names its joints ``arm1_shoulder_pan_joint`` ... ``arm1_wrist_3_joint``
and its frames ``arm1_base``, ``arm1_base_link`` and ``arm1_tool0``. Every name here is the
unprefixed one with the prefix in front, as the driver builds them, so one string tells a node
which arm's names to read and write.
"""

from __future__ import annotations

from collections.abc import Sequence
import dataclasses
import re

from ur10_kinematics.errors import InvalidInputError
from ur10_kinematics.model import DHModel, JOINT_NAMES

ARM_FRAMES: tuple[str, ...] = ('base', 'base_link', 'tool0')
"""The arm's frames a node names, unprefixed: UR's ``base`` (the DH base frame),
ur_description's ``base_link`` (half a turn about z from it) and the tool flange ``tool0``."""

BASE_FRAMES: tuple[str, ...] = ARM_FRAMES[:2]
"""The two base frames: a pose in one is a pose in the other by a fixed transform."""

_PREFIX = re.compile(r'[A-Za-z0-9_]*\Z')


def check_tf_prefix(tf_prefix: str) -> str:
    """Return ``tf_prefix`` when it can start a joint or frame name, else raise.

    Letters, digits and underscores only (``''``: no prefix): a slash would make a namespaced
    TF frame, which the driver does not publish.

    Raises:
        InvalidInputError: naming the prefix and what is accepted.
    """
    if not isinstance(tf_prefix, str) or not _PREFIX.match(tf_prefix):
        raise InvalidInputError(f'tf_prefix {tf_prefix!r} may hold only letters, digits and '
                                "underscores (as 'arm1_'); '' for none")
    return tf_prefix


def prefixed_joint_names(tf_prefix: str) -> tuple[str, ...]:
    """The six joint names in array order with ``tf_prefix`` in front of each.

    Raises:
        InvalidInputError: see :func:`check_tf_prefix`.
    """
    check_tf_prefix(tf_prefix)
    return tuple(tf_prefix + name for name in JOINT_NAMES)


def prefixed_frame(tf_prefix: str, frame_id: str, what: str = 'frame_id') -> str:
    """The frame ``tf_prefix + frame_id``; ``''`` (no frame) stays ``''``.

    Args:
        tf_prefix: the arm's prefix (``''``: none).
        frame_id: a frame named without the prefix, as a node's ``frame_id`` parameter.
        what: the parameter's name, for the message.

    Raises:
        InvalidInputError: a bad prefix, or a frame_id that is already one of the arm's frames
            with the prefix (it would be doubled).
    """
    check_tf_prefix(tf_prefix)
    if not frame_id:
        return ''
    if tf_prefix and frame_id.startswith(tf_prefix) and frame_id[len(tf_prefix):] in ARM_FRAMES:
        raise InvalidInputError(
            f'{what} {frame_id!r} already starts with tf_prefix {tf_prefix!r}: give it '
            f'without the prefix ({frame_id[len(tf_prefix):]!r}); the node adds it')
    return tf_prefix + frame_id


def with_tf_prefix(model: DHModel, tf_prefix: str) -> DHModel:
    """The same model with ``tf_prefix`` in front of each of its joint names.

    The table and limits are unchanged; ``''`` gives the model itself.

    Raises:
        InvalidInputError: see :func:`check_tf_prefix`.
    """
    if not check_tf_prefix(tf_prefix):
        return model
    return dataclasses.replace(model, joint_names=tuple(tf_prefix + n for n in model.joint_names))


def tf_prefix_of_joint_names(names: Sequence[str]) -> str | None:
    """The prefix that makes the six UR joint names all present in ``names``, or None.

    ``''`` when the names are unprefixed; the shortest prefix when several arms' joints are
    in one list.
    """
    present = set(names)
    last = JOINT_NAMES[0]
    candidates = sorted({n[:-len(last)] for n in names if n.endswith(last)}, key=len)
    for prefix in candidates:
        if _PREFIX.match(prefix) and all(prefix + n in present for n in JOINT_NAMES):
            return prefix
    return None


def arm_frame_prefix(frame_id: str) -> str | None:
    """The prefix of one of an arm's frames (``'arm2_base'`` -> ``'arm2_'``), else None.

    The frames are ``<prefix>base``, ``<prefix>base_link`` and ``<prefix>tool0``.
    """
    for frame in sorted(ARM_FRAMES, key=len, reverse=True):
        if frame_id.endswith(frame) and _PREFIX.match(frame_id[:-len(frame)]):
            return frame_id[:-len(frame)]
    return None

"""The arm's base frames: a goal in ``base`` or ``base_link`` is turned into the planner's.

ur_description's ``base_link`` is UR's ``base`` (the DH base frame) turned by half a turn about
z, so a target in one is the other's by a fixed transform; any other frame would need a TF
lookup, which the planner does not do, so it is refused. With a ``tf_prefix`` the arm's frames
are the prefixed ones (``arm1_base``, ``arm1_base_link``); a frame of another prefix is another
arm's and is refused by name, and so is an unprefixed one, since on a prefixed arm it names a
frame the arm does not have.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ur10_kinematics import arm_frame_prefix, BASE_FRAMES
from ur10_planner.errors import InvalidPoseError

T_BASE_LINK_BASE = np.diag([-1.0, -1.0, 1.0, 1.0])
"""Pose of ``base`` in ``base_link`` (and of base_link in base): a half turn about z, as in
ur_description."""


def frame_transform(frame_id: str, target_frame: str, tf_prefix: str = '',
                    what: str = 'goal_pose') -> NDArray[np.float64] | None:
    """Return the (4, 4) pose of ``frame_id`` in ``target_frame``; None when they are the same.

    Args:
        frame_id: the goal's frame; '' means target_frame.
        target_frame: the planner's frame (tf_prefix included).
        tf_prefix: the arm's prefix: its base frames are ``tf_prefix + 'base'`` and
            ``tf_prefix + 'base_link'``.
        what: what the frame belongs to, for the message.

    Raises:
        InvalidPoseError: frame_id is neither target_frame nor its base counterpart; the
            message names both frames, and the other arm's prefix when it has one.
    """
    if not frame_id or frame_id == target_frame:
        return None
    bases = tuple(tf_prefix + f for f in BASE_FRAMES)
    if frame_id in bases and target_frame in bases:
        return T_BASE_LINK_BASE
    other = arm_frame_prefix(frame_id)
    hint = ''
    if other is not None and other != tf_prefix:
        hint = (f": a frame of the arm with tf_prefix {other!r}, this planner's tf_prefix is "
                f'{tf_prefix!r}')
    raise InvalidPoseError(
        f'{what} is in frame {frame_id!r}, expected {target_frame!r} '
        f'(or {bases[0]!r} / {bases[1]!r}; no TF lookup here){hint}')


def goal_in_frame(T_goal: NDArray[np.float64], frame_id: str, target_frame: str,
                  tf_prefix: str = '') -> NDArray[np.float64]:
    """Return a (4, 4) goal given in ``frame_id`` as a pose in ``target_frame``.

    Raises:
        InvalidPoseError: see :func:`frame_transform`.
    """
    T = frame_transform(frame_id, target_frame, tf_prefix)
    return T_goal if T is None else T @ T_goal

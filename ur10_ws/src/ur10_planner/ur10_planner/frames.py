"""The arm's base frames: a goal in ``base`` or ``base_link`` is turned into the planner's.

ur_description's ``base_link`` is UR's ``base`` (the DH base frame) turned by half a turn about
z, so a target in one is the other's by a fixed transform; any other frame would need a TF
lookup, which the planner does not do, so it is refused.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ur10_planner.errors import InvalidPoseError

BASE_FRAMES = ('base', 'base_link')
"""The arm's two base frames: a goal in one is converted to the other (a fixed transform)."""

T_BASE_LINK_BASE = np.diag([-1.0, -1.0, 1.0, 1.0])
"""Pose of ``base`` in ``base_link`` (and of base_link in base): a half turn about z, as in
ur_description."""


def frame_transform(frame_id: str, target_frame: str, what: str = 'goal_pose'
                    ) -> NDArray[np.float64] | None:
    """Return the (4, 4) pose of ``frame_id`` in ``target_frame``; None when they are the same.

    An empty frame_id means target_frame.

    Raises:
        InvalidPoseError: frame_id is neither target_frame nor its base counterpart.
    """
    if not frame_id or frame_id == target_frame:
        return None
    if frame_id in BASE_FRAMES and target_frame in BASE_FRAMES:
        return T_BASE_LINK_BASE
    raise InvalidPoseError(
        f'{what} is in frame {frame_id!r}, expected {target_frame!r} '
        "(or 'base' / 'base_link'; no TF lookup here)")


def goal_in_frame(T_goal: NDArray[np.float64], frame_id: str,
                  target_frame: str) -> NDArray[np.float64]:
    """Return a (4, 4) goal given in ``frame_id`` as a pose in ``target_frame``.

    Raises:
        InvalidPoseError: see :func:`frame_transform`.
    """
    T = frame_transform(frame_id, target_frame)
    return T_goal if T is None else T @ T_goal

"""This repository's own message types (ur10_msgs) in a rosbags typestore, for bags.

The rosbags Jazzy typestore knows the standard messages only. The recorder records the
``execute_motion`` action's feedback (``ur10_msgs/action/ExecuteMotion_FeedbackMessage``),
so its definition is added from the installed ``ExecuteMotion.action`` (share/ur10_msgs on
AMENT_PREFIX_PATH, where colcon installs it); the bag then carries the definition, and any
rosbag2 reader decodes it without our packages. The definition written has the feedback's
fields in place of its nested struct (the same bytes; see :func:`register_own_types`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from rosbags.typesys import get_types_from_msg

FEEDBACK_MESSAGE = 'ur10_msgs/action/ExecuteMotion_FeedbackMessage'
"""The type of ``execute_motion/_action/feedback``: a goal id and the action's feedback."""


def action_file(name: str = 'ExecuteMotion') -> Path | None:
    """Return the installed ``ur10_msgs/action/<name>.action`` (None: not on AMENT_PREFIX_PATH)."""
    for prefix in filter(None, os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)):
        path = Path(prefix) / 'share' / 'ur10_msgs' / 'action' / f'{name}.action'
        if path.is_file():
            return path
    return None


def register_own_types(typestore: Any) -> list[str]:
    """Add the feedback message of ``execute_motion`` to ``typestore`` when installed.

    Returns:
        The types added (empty when ur10_msgs is not installed: nothing to record then).
    """
    path = action_file()
    if path is None:
        return []
    parts = path.read_text().split('\n---\n')
    if len(parts) != 3:
        raise ValueError(f'{path}: an action needs goal, result and feedback parts')
    # rosbags writes nested definitions of msg types only, so the feedback's fields follow the
    # goal id in place of the nested ExecuteMotion_Feedback: CDR lays a nested struct out as
    # its fields, so the bytes are the same.
    typestore.register(get_types_from_msg(
        f'unique_identifier_msgs/UUID goal_id\n{parts[2]}\n', FEEDBACK_MESSAGE))
    return [FEEDBACK_MESSAGE]

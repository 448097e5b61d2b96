"""This repository's own message types (ur10_msgs) in a rosbags typestore, for bags.

The rosbags Jazzy typestore knows the standard messages only. The recorder records
controller_node's ``~/controller_state`` (``ur10_msgs/msg/ControllerState``) and the
``execute_motion`` action's feedback (``ur10_msgs/action/ExecuteMotion_FeedbackMessage``),
so their definitions are added from the installed ``ControllerState.msg`` and
``ExecuteMotion.action`` (share/ur10_msgs on AMENT_PREFIX_PATH, where colcon installs them);
the bag then carries the definitions, and any rosbag2 reader decodes them without our
packages. The feedback's definition has its fields in place of its nested struct (the same
bytes; see :func:`register_own_types`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from rosbags.typesys import get_types_from_msg

FEEDBACK_MESSAGE = 'ur10_msgs/action/ExecuteMotion_FeedbackMessage'
"""The type of ``execute_motion/_action/feedback``: a goal id and the action's feedback."""
CONTROLLER_STATE_MESSAGE = 'ur10_msgs/msg/ControllerState'
"""The type of controller_node's ``~/controller_state``."""


def interface_file(kind: str, name: str) -> Path | None:
    """Return the installed ``ur10_msgs/<kind>/<name>.<kind>`` (None: not on AMENT_PREFIX_PATH).

    ``kind`` is ``'msg'`` or ``'action'``.
    """
    for prefix in filter(None, os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)):
        path = Path(prefix) / 'share' / 'ur10_msgs' / kind / f'{name}.{kind}'
        if path.is_file():
            return path
    return None


def register_own_types(typestore: Any) -> list[str]:
    """Add ControllerState and ``execute_motion``'s feedback to ``typestore`` when installed.

    Returns:
        The types added (empty when ur10_msgs is not installed: nothing to record then).
    """
    added: list[str] = []
    msg = interface_file('msg', 'ControllerState')
    if msg is not None:
        typestore.register(get_types_from_msg(msg.read_text(), CONTROLLER_STATE_MESSAGE))
        added.append(CONTROLLER_STATE_MESSAGE)
    path = interface_file('action', 'ExecuteMotion')
    if path is None:
        return added
    parts = path.read_text().split('\n---\n')
    if len(parts) != 3:
        raise ValueError(f'{path}: an action needs goal, result and feedback parts')
    # rosbags writes nested definitions of msg types only, so the feedback's fields follow the
    # goal id in place of the nested ExecuteMotion_Feedback: CDR lays a nested struct out as
    # its fields, so the bytes are the same.
    typestore.register(get_types_from_msg(
        f'unique_identifier_msgs/UUID goal_id\n{parts[2]}\n', FEEDBACK_MESSAGE))
    return [*added, FEEDBACK_MESSAGE]

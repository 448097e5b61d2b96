"""Goals sent through the ``execute_motion`` action, without ROS: modes, outcomes, feedback.

planner_node turns an ExecuteMotion goal into a :class:`~ur10_planner.program.MotionProgram`
(:func:`program_document`) and hands it to :meth:`PlannerRuntime.on_action_goal
<ur10_planner.runtime.PlannerRuntime.on_action_goal>` with a key of its own; the runtime
answers with a :class:`GoalOutcome` (in its outputs) when the goal ends, and
:meth:`~ur10_planner.runtime.PlannerRuntime.goal_feedback` gives its progress. The result
codes are the names of ExecuteMotion.Result's constants.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ur10_planner.motion_plan import MotionPlan
from ur10_planner.program import Motion, MotionProgram

TIMELINE_KEY = 'event#'
"""Key prefix of the goals a timeline sends (``event#1`` for its first event, ...)."""
GOAL_POSE_KEY = 'goal_pose#'
"""Key prefix of the goals that came as goal_pose messages (``goal_pose#1``, ...): the
outcomes of these have no action goal to go to."""


def goal_source(key: str) -> str:
    """Say where the goal of ``key`` came from: goal_pose, timeline or execute_motion."""
    if key.startswith(GOAL_POSE_KEY):
        return 'goal_pose'
    return 'timeline' if key.startswith(TIMELINE_KEY) else 'execute_motion'


MODES = ('replace', 'queue', 'reject')
"""What a goal does to a running motion (ExecuteMotion.Goal.mode 0, 1, 2)."""

RESULT_CODES = ('SUCCEEDED', 'INVALID_GOAL', 'UNREACHABLE', 'JOINT_LIMIT', 'SINGULAR',
                'PREEMPTED', 'CANCELED', 'CONTROLLER_FAULT', 'PATH_TOLERANCE', 'GOAL_TOLERANCE')
"""ExecuteMotion.Result.error_code by name; the value is the index."""

REJECTION_CODES = {'invalid': 'INVALID_GOAL', 'unreachable': 'UNREACHABLE',
                   'joint_limit': 'JOINT_LIMIT', 'singular': 'SINGULAR'}
"""The result code of each kind of planner refusal (GoalRejectedError.kind)."""

_NUMBER_KEYS = ('blend_radius', 'duration', 'max_linear_speed', 'max_linear_acceleration',
                'max_linear_jerk', 'max_angular_speed', 'max_angular_acceleration',
                'max_angular_jerk')
_VECTOR_KEYS = ('position', 'orientation_xyzw', 'interim_position', 'center', 'joints',
                'max_joint_speed', 'max_joint_acceleration')


def motion_document(fields: Mapping[str, Any]) -> dict[str, Any]:
    """Return the program-file mapping of one MotionPrimitive's fields.

    An empty array and a number equal to 0 are "not given" (the message has no optional
    fields); anything else, NaN and negative numbers included, is passed on for the program
    checks to refuse with their message.

    Args:
        fields: the primitive's field values by name (``type``, ``name``, the arrays and
            numbers of ur10_msgs/MotionPrimitive).
    """
    doc: dict[str, Any] = {'type': str(fields.get('type', ''))}
    if fields.get('name'):
        doc['name'] = str(fields['name'])
    for key in _VECTOR_KEYS:
        values = [float(v) for v in fields.get(key, ()) or ()]
        if values:
            doc[key] = values[0] if key.startswith('max_joint') and len(values) == 1 else values
    for key in _NUMBER_KEYS:
        value = float(fields.get(key, 0.0))
        if value != 0.0:
            doc[key] = value
    return doc


def program_document(frame_id: str, motions: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Return the program-file mapping of a goal: its frame and its motions."""
    doc: dict[str, Any] = {'motions': [motion_document(m) for m in motions]}
    if frame_id:
        doc['frame_id'] = frame_id
    return doc


def primitive_fields(motion: Motion, defaults: Mapping[str, Any]) -> dict[str, Any]:
    """Return the MotionPrimitive field values of a program's motion.

    The inverse of :func:`motion_document`. The program's defaults fill the limits a
    limit-timed motion does not set, since a goal has no defaults of its own.

    Args:
        motion: a validated motion.
        defaults: its program's defaults (limits by name).
    """
    fields: dict[str, Any] = {'type': motion.kind, 'name': motion.name}
    for key in ('position', 'orientation_xyzw', 'interim_position', 'center', 'joints'):
        value = getattr(motion, key)
        fields[key] = [float(v) for v in value] if value is not None else []
    fields['blend_radius'] = float(motion.blend_radius)
    fields['duration'] = float(motion.duration or 0.0)
    limits = dict(motion.limits) if motion.duration else {**defaults, **motion.limits}
    for key in _NUMBER_KEYS[2:]:
        fields[key] = float(limits.get(key, 0.0))
    for key in ('max_joint_speed', 'max_joint_acceleration'):
        value = limits.get(key)
        fields[key] = [float(v) for v in value] if value is not None else []
    return fields


@dataclass
class ActionGoal:
    """An accepted goal: where its program lies on the plan's time axis.

    Attributes:
        key: the node's name for it (the action goal id).
        program: the program it runs.
        t_begin, t_end: s on the plan's own time axis (its start and its rest at the end).
        first_primitive: the index in the plan's primitives of its first motion.
        plan_before: the plan as it was before this goal was appended (None: it started
            the plan), restored when the goal is cancelled before it starts.
        q_begin: (6,) rad, the joints it starts from.
    """

    key: str
    program: MotionProgram
    t_begin: float
    t_end: float
    first_primitive: int
    plan_before: MotionPlan | None
    q_begin: NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class GoalOutcome:
    """An action goal ended (or was refused).

    Attributes:
        key: the goal's key.
        code: one of :data:`RESULT_CODES`.
        message: what happened, for a person.
        T_final: (4, 4) the desired pose where it ended (m, frame_id); None when refused
            before it moved.
        stamp_ns: when it ended (ns, node clock or lockstep grid).
    """

    key: str
    code: str
    message: str
    T_final: NDArray[np.float64] | None
    stamp_ns: int


@dataclass(frozen=True, slots=True)
class GoalFeedback:
    """The progress of a running (or queued) goal.

    Attributes:
        primitive_index: its motion being run, from 0 (0 while queued).
        primitive_name: that motion's name, else its label.
        progress: 0..1 of its planned time.
        time_left: s of its planned time still to run (stretched by a stop in progress: 0
            once it is stopping).
        T_desired: (4, 4) the last desired pose (m, frame_id).
        speed_scaling: the rate the plan runs at (1; less while stopping).
    """

    primitive_index: int
    primitive_name: str
    progress: float
    time_left: float
    T_desired: NDArray[np.float64]
    speed_scaling: float


def code_value(code: str) -> int:
    """Return ExecuteMotion.Result.error_code for a result code name."""
    return RESULT_CODES.index(code)


def finite_or_nan(value: float | None) -> float:
    """Return value as a float, NaN for None or a non-finite value (unknown errors)."""
    return float(value) if value is not None and math.isfinite(value) else math.nan

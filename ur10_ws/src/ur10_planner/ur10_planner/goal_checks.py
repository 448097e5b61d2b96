"""The planner's checks of a goal or a program, before anything moves toward it.

A pose from message fields, and the plan of a program from a start pose, or its refusal
with the reason.

The planner accepts a program only when :func:`check_program` passes; the offline run, the
scenario loader and ``plan_program`` use the same function, so all of them refuse the same
programs with the same message.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ur10_kinematics.rotations import pose_from_position_and_orientation
from ur10_planner.config import goal_program, PlannerSettings
from ur10_planner.errors import GoalRejectedError, InvalidPoseError, PlannerError, rejection_kind
from ur10_planner.motion_plan import MotionPlan
from ur10_planner.planning import plan_program
from ur10_planner.program import MotionProgram


def pose_from_position_quaternion(position: Sequence[float] | NDArray[np.float64],
                                  quaternion_xyzw: Sequence[float] | NDArray[np.float64]
                                  ) -> NDArray[np.float64]:
    """Return the (4, 4) pose of a position (m) and a quaternion (x, y, z, w), checked.

    The fields of a PoseStamped are checked here, not trusted: the planner must never move
    toward a malformed goal.

    Raises:
        InvalidPoseError: NaN / inf in the position.
        KinematicsError: NaN, zero or non-unit quaternion (beyond 1e-3; a nearly unit one is
            normalized).
    """
    pos = np.asarray(position, dtype=np.float64)
    if pos.shape != (3,) or not np.all(np.isfinite(pos)):
        raise InvalidPoseError(f'pose position is not finite: {pos.tolist()}')
    return pose_from_position_and_orientation(pos, quaternion_xyzw, prefix='pose ')


def check_program(program: MotionProgram, T_from: NDArray[np.float64], q_ref: ArrayLike,
                  cfg: PlannerSettings, source: str = 'parameter') -> MotionPlan:
    """Plan a program from T_from / q_ref by ``cfg``, or refuse it with the reason.

    The planner accepts a program (or a goal: a one-lin program) only when this passes, and
    the offline run and the scenario loader refuse a scenario with the same check and
    message, so that all of them run the same experiment.

    Args:
        program: the motions.
        T_from: (4, 4) pose it starts at (m, frame_id): the start pose, or the last queued
            plan's goal.
        q_ref: (6,) joint positions (rad, cfg.model's convention) at T_from: the joint path
            is followed continuously from there.
        cfg: the planner settings (limits, model, damping).
        source: where it came from (``'parameter'``, ``'goal_pose'``), for the message.

    Returns:
        The :class:`MotionPlan`; its ``q_goal`` is the next q_ref.

    Raises:
        GoalRejectedError: ``'<source> goal [x, y, z] m rejected: <reason>'`` (a one-goal
            program) or ``'<source> program <file> rejected: <reason>'``, with the kind of
            refusal (invalid, unreachable, joint_limit, singular).
    """
    try:
        return plan_program(program, q_ref, cfg.planning_settings(), T_start=T_from)
    except PlannerError as err:
        raise GoalRejectedError(f'{_what(program, source)} rejected: {err}',
                                rejection_kind(err)) from err


def _what(program: MotionProgram, source: str) -> str:
    """How a rejection names a program: its goal for a one-goal program, else its file."""
    m = program.motions[0]
    if len(program.motions) == 1 and m.pose is not None and m.position is not None:
        what = f'goal {np.round(np.asarray(m.position), 4).tolist()} m'
    else:
        what = f'program {program.source or "(unnamed)"}'
    return f'{source} {what}' if source else what


def check_goal(T_from: NDArray[np.float64], T_goal: NDArray[np.float64], q_ref: ArrayLike,
               cfg: PlannerSettings, source: str = 'parameter') -> MotionPlan:
    """:func:`check_program` of the one-lin program T_from -> T_goal (cfg's duration or limits).

    Raises:
        GoalRejectedError: ``'<source> goal [x, y, z] m rejected: <reason>'``.
    """
    return check_program(goal_program(T_goal, cfg.duration or None, source), T_from, q_ref,
                         cfg, source)

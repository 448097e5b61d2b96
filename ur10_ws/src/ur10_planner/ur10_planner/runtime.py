r"""The planner node's decisions without ROS: goals, states, the lockstep grid, gating, exit.

Data flow (docs/design.md): planner_node turns each input message into numbers and calls one
method of :class:`PlannerRuntime`; the method returns an :class:`~ur10_planner.outputs.Outputs`
listing, in order, what to publish (desired samples on ``desired_pose`` / ``desired_twist``,
planned paths on ``planned_path``, statuses on ``/diagnostics``) and what to log; the node
encodes and publishes them. The method makes that Outputs and hands it, as the argument
``out``, to each private step that adds to it: nothing is collected in the runtime's state
between calls. Times are int nanoseconds of the node clock (in lockstep, of the
joint states' stamps); poses are (4, 4) tool poses in the configured ``frame_id`` (m);
twists ``[v; w]`` (m/s, rad/s) in its axes.

The parts it is built from, each ROS-free: the goal checks (:mod:`ur10_planner.goal_checks`),
the goals' modes, outcomes and feedback (:mod:`ur10_planner.goals`), the stop and the replace
of a running plan (:mod:`ur10_planner.replace_job`), the lockstep tick source
(:mod:`ur10_planner.lockstep_grid`) and the outputs (:mod:`ur10_planner.outputs`). This module
is the state machine that joins them.

Behaviour:

* The start pose is the forward kinematics of the first joint state, so the first desired
  pose equals the actual tool pose: no jump. From then on a sample is due at each tick
  (rate_hz); while idle it holds that pose with zero twist. Outside lockstep no later joint
  state matters (:attr:`PlannerRuntime.wants_joint_states`).
* A goal comes from the goal_* parameters (started start_delay s after the first joint state,
  and only once desired_pose and desired_twist have wait_for_subscribers subscribers) and/or
  from ``goal_pose`` messages at any time. A goal_pose is a one-motion ``execute_motion`` goal
  in mode ``replace``, through the same code: received while moving, the running motion is
  braked to rest on its path (within the acceleration limits) and the new program, planned
  from where that stop ends, starts at once, added to the stop
  (:mod:`ur10_planner.replace`): pose, twist and acceleration stay continuous. A goal
  received when idle or done starts at once from the last desired pose. A goal_pose before
  the first joint state waits for it.
* A goal_pose in ``base_link`` while frame_id is ``base`` (or the reverse) is turned by a half
  turn about z, since ur_description's base_link is base turned by pi about z; any other frame
  than frame_id is refused (no TF lookup here), another arm's (another tf_prefix) by name.
* Invalid goals (NaN, zero or non-unit quaternion, a wrong frame) and goals the planner
  refuses (:func:`~ur10_planner.goal_checks.check_program`: unreachable, a joint limit
  crossed along the continuous joint path, a singular pass the damping cannot follow) are
  rejected with an error line naming the problem and an ERROR status; nothing moves toward
  them. With exit_when_done a rejected parameter goal ends the node with exit code 1.
* After the motion the final pose is held with zero twist (the controller keeps converging);
  with exit_when_done the node exits with code 0 hold_time s after the motion ends, once its
  last samples are delivered (:attr:`PlannerRuntime.exit`).
* Another publisher of desired_pose / desired_twist (from the node's writer watch,
  :meth:`PlannerRuntime.on_writer_conflict`): the action goals end CONTROLLER_FAULT, a
  running motion (a parameter or program-file one too) is brought to rest on its path, and so
  is every goal or motion that starts while the conflict lasts; a parameter goal that waits
  for subscribers waits for its end; the status is ERROR naming the writers. The node
  publishes no sample meanwhile.
* Lockstep: the joint states are the plan's clock; which samples each one makes due, and
  how a backlog on the sim's clock is skipped, is :mod:`ur10_planner.lockstep_grid`'s rule.

Example::

    rt = PlannerRuntime(build_planner_settings({'model': 'report', 'duration': 2.0}))
    rt.on_joint_state(0, q0, now_ns=0)              # the start pose: FK(q0)
    out = rt.on_goal(T_goal, 'base', now_ns=10**8)  # out.paths[0]: the 2 s plan to T_goal
    out = rt.on_tick(3 * 10**8)                     # out.samples[0]: 0.2 s into the move
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
import dataclasses
from enum import Enum
import json
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ur10_kinematics import forward_kinematics, KinematicsError
from ur10_kinematics.rotations import quaternion_from_rotation_unchecked
from ur10_planner.config import goal_program, PlannerSettings
from ur10_planner.errors import GoalRejectedError, PlannerError
from ur10_planner.frames import goal_in_frame
from ur10_planner.goal_checks import check_program, pose_from_position_quaternion
from ur10_planner.goals import (
    ActionGoal,
    GOAL_POSE_KEY,
    goal_source,
    GoalFeedback,
    GoalOutcome,
    MODES,
    REJECTION_CODES,
)
from ur10_planner.lockstep_grid import LockstepGrid
from ur10_planner.motion_plan import MotionPlan
from ur10_planner.outputs import DesiredSample, Exit, Outputs, PlannedPath
from ur10_planner.program import MotionProgram
from ur10_planner.replace import ReplacedPlan
from ur10_planner.replace_job import (
    DEFAULT_STOP_ANGULAR_ACCELERATION,
    DEFAULT_STOP_LINEAR_ACCELERATION,
    joints_along,
    REPLACE_LEAD_S,
    ReplaceJob,
    ReplaceResult,
    stop_ramp_at,
)
from ur10_planner.segment import as_pose
from ur10_planner.stopping import ramp_duration, RateRamp
from ur10_planner.timeline import TimelineEvent
from ur10_ros.status import LogLine, Severity, Status
from ur10_ros.writers import CONFLICT_STATUS

Subscribers = int | Callable[[], int]
"""Subscribers of both desired_pose and desired_twist (the fewer), or a function returning it
(called only when the parameter goal is due and wait_for_subscribers > 0)."""

_ZERO_TWIST = np.zeros(6)
_ZERO_TWIST.flags.writeable = False


class PlannerState(Enum):
    """The planner's state, as ``/diagnostics`` reports it (its ``value``)."""

    IDLE = 'idle'
    """No goal accepted yet: holding the start pose (or waiting for it)."""
    MOVING = 'moving'
    """Following the plan (one or more queued segments)."""
    DONE = 'done'
    """The plan ended: holding its goal."""
    REJECTED = 'rejected'
    """The last goal was refused while not moving: holding the last pose."""


def _take_out(waiting: list[Any], key: str) -> bool:
    """Remove the entry of goal ``key`` (its first item) from a list of waiting goals."""
    for i, entry in enumerate(waiting):
        if entry[0] == key:
            del waiting[i]
            return True
    return False


class PlannerRuntime:
    """The planner node's logic: call it with stamps and arrays, publish what it returns.

    Not thread-safe: the node calls it under one lock. Every ``on_*`` method returns empty
    outputs once :attr:`exit` is set.

    Args:
        cfg: the validated settings (:func:`ur10_planner.config.build_planner_settings`).
        clock: the node clock (ns), read when a new plan starts outside lockstep; None: the
            time of the call that starts it.
        sim_clock: the node clock is the sim's /clock (use_sim_time); in lockstep, joint
            states far behind it are then skipped as a backlog
            (:data:`~ur10_planner.lockstep_grid.LOCKSTEP_BACKLOG_NS`).
        defer_replace: outside lockstep, a replace of a running motion is returned as a
            :class:`ReplaceJob` for the node to plan in a thread, taking over
            :data:`~ur10_planner.replace_job.REPLACE_LEAD_S` later, so that the samples go
            on meanwhile.
    """

    def __init__(self, cfg: PlannerSettings, clock: Callable[[], int] | None = None,
                 sim_clock: bool = False, defer_replace: bool = False) -> None:
        self.cfg = cfg
        self._clock = clock
        self.defer_replace = defer_replace and not cfg.lockstep
        """Real time: a replace is planned in the node's thread (:class:`ReplaceJob`)."""
        self._job: ReplaceJob | None = None     # a replace being planned in a thread
        # a planned replace waiting for its takeover: (job, replaced plan, joints there)
        self._switch: tuple[ReplaceJob, ReplacedPlan, NDArray[np.float64]] | None = None
        self._after_switch: list[tuple[str, MotionProgram]] = []  # queued meanwhile
        self.sim_clock = sim_clock
        """The node clock is the sim's /clock (use_sim_time): lockstep skips backlogs."""
        self.skipped_joint_states = 0
        """Lockstep: joint states skipped as a backlog (see
        :data:`~ur10_planner.lockstep_grid.LOCKSTEP_BACKLOG_NS`)."""
        self.state = PlannerState.IDLE
        """The current state."""
        self.detail = 'waiting for joint_states'
        """What the state is about (the status message after ``'<state>: '``)."""
        self.last_rejection = ''
        """The message of the last goal rejected since one was accepted ('' for none)."""
        self.exit: Exit | None = None
        """Set when the node should end (see :class:`Exit`)."""
        self.published = 0
        """Desired samples returned so far."""
        self.hold_T: NDArray[np.float64] | None = None
        """(4, 4) pose held when not moving (m, frame_id); None until the first joint state."""
        self.q_ref: NDArray[np.float64] | None = None
        """(6,) IK branch (rad) at the last queued goal."""
        self.plan: MotionPlan | None = None
        """The plan being followed (every queued program), None when not moving."""
        self.plan_start_ns: int | None = None
        """When the plan started (ns)."""
        self._hold_quat = np.array([0.0, 0.0, 0.0, 1.0])
        self.goals: list[ActionGoal] = []
        """The accepted action goals of the plan, in its order."""
        self._starts: list[tuple[float, NDArray[np.float64]]] = []  # (plan time, q) per program
        self._ramp: RateRamp | None = None      # the plan's rate (None: 1, the wall's)
        self._stopping = False                  # the ramp is a stop on the path
        self.speed_scaling = 1.0
        """The speed factor asked for (0..1): the rate the plan runs at once ramped to it."""
        self._stop_code = ''                    # the result code of the goals it ends
        self._stop_message = ''
        self._after_stop: list[tuple[str, MotionProgram]] = []  # goals waiting for the stop
        self._last_T: NDArray[np.float64] | None = None  # the last desired pose
        self._rate = 1.0                        # the plan's rate at the last sample
        # goals before the start pose (action goals and goal_poses), in arrival order
        self._pending_goals: list[tuple[str, MotionProgram, str]] = []
        self._goal_poses = 0  # goal_pose messages taken (their keys' numbers)
        self._start_pending = False  # real time: a new plan waits for start_plan
        self._param_goal_ns: int | None = None  # when the parameter goal is due
        self._timeline: list[tuple[int, TimelineEvent]] = []  # (due ns, event), in order
        self._last_event_ns: int | None = None  # when the last timeline event was applied
        self.writer_conflict = ''
        """Who else publishes the desired stream ('' : nobody; :meth:`on_writer_conflict`)."""
        self._origin_pending = False  # a timeline waits for its subscribers to start
        self._done_ns: int | None = None
        self._tick_ns: int | None = None        # the current tick (lockstep: the plan's clock)
        self._clock_ns = 0                      # the node clock at the current call
        self._grid = LockstepGrid(int(round(1e9 / cfg.rate_hz)), cfg.lockstep and sim_clock)

    # -- properties ---------------------------------------------------------------------------

    @property
    def started(self) -> bool:
        """True once the start pose is known (the first joint state arrived)."""
        return self.hold_T is not None

    @property
    def finished_ns(self) -> int | None:
        """When the last motion ended (ns), once nothing more is due; else None.

        Nothing more is due when the parameter goal and every timeline event have been taken
        and no goal waits or runs.
        """
        if (self._param_goal_ns is not None or self._timeline or self._origin_pending
                or self._pending_goals
                or self._after_stop or self.plan is not None
                or self._pending_replace() is not None):
            return None
        if self.state is PlannerState.DONE:
            return self._done_ns
        # A timeline whose last goals were refused (or that sent none) is over too.
        return self._last_event_ns if self.cfg.timeline else None

    @property
    def wants_joint_states(self) -> bool:
        """True while joint states matter: until the start pose, and always in lockstep."""
        return self.exit is None and (self.hold_T is None or self.cfg.lockstep)

    @property
    def joint_state_queue_depth(self) -> int:
        """Joint states the subscription queues: 1 in real time, 100 in lockstep.

        Outside lockstep only the first one matters; in lockstep each one is the clock, and
        they come in bursts as fast as the loop runs.
        """
        return 100 if self.cfg.lockstep else 1

    def describe(self) -> str:
        """Return the node's start-up line: model, rate, frame and goal (m)."""
        cfg = self.cfg
        goal = 'none (waiting for goal_pose)' if cfg.goal_T_base_tool is None else (
            f'{np.round(cfg.goal_T_base_tool[:3, 3], 4).tolist()} m')
        if cfg.program_file:
            goal = f'program {cfg.program_file}'
            if cfg.program is not None:
                goal += f' ({len(cfg.program.motions)} motions)'
        return (f'model {cfg.model!r}, {cfg.rate_hz:g} Hz, frame {cfg.frame_id!r}, '
                f'goal {goal}; waiting for joint_states')

    # -- inputs -------------------------------------------------------------------------------

    def on_joint_state(self, stamp_ns: int, q: ArrayLike | None, now_ns: int,
                       subscribers: Subscribers = 0) -> Outputs:
        """Take a joint state: the start pose from the first, and in lockstep the samples due.

        Args:
            stamp_ns: the joint state's stamp (ns).
            q: (6,) joint positions (rad, cfg.model's convention, UR joint order); needed
                until :attr:`started` (later ones may pass None).
            now_ns: the node clock (ns).
            subscribers: see :data:`Subscribers` (lockstep: for the parameter goal's gate).

        Returns:
            The start pose's log line and status (first call); in lockstep the samples on
            the grid up to two periods after stamp_ns (and what they start or finish).

        Raises:
            KinematicsError: the first joint state's q is not 6 finite values (nothing
                changes: the next one is taken instead).
        """
        out = self._begin(now_ns)
        if self.exit is not None:
            return out
        if self._backlog(now_ns - stamp_ns):
            self.skipped_joint_states += 1
            self._log(out, f'lockstep: skipping joint_states {(now_ns - stamp_ns) * 1e-9:.3f} s '
                      'behind the sim clock (a backlog)', Severity.WARN, throttle_s=1.0)
            return out
        if self.hold_T is None:
            if q is None:
                raise ValueError('the first joint state needs its positions q')
            self._start(out, stamp_ns, q)
        elif not self.cfg.lockstep:
            return out  # outside lockstep only the start pose comes from joint states
        if self.cfg.lockstep:
            self._lockstep_ticks(out, stamp_ns, subscribers)
        return out

    def on_invalid_joint_state(self, reason: str, now_ns: int) -> Outputs:
        """A joint state that could not be read: ignored (logged); the next one is taken."""
        out = self._begin(now_ns)
        self._log(out, f'ignoring joint_states: {reason}', Severity.WARN, throttle_s=2.0)
        return out

    def _backlog(self, lag_ns: int) -> bool:
        """Lockstep on the sim's clock: is a lag (ns of sim time) that of a backlog?"""
        return self._grid.is_backlog(lag_ns)

    def on_goal(self, T_goal: ArrayLike, frame_id: str, now_ns: int) -> Outputs:
        """Take a goal pose (a ``goal_pose`` message): start it, replace with it, or reject it.

        A replace stops the running motion on its path first.

        Args:
            T_goal: (4, 4) goal tool pose in ``frame_id`` (m).
            frame_id: its frame: cfg.frame_id, '' (the same), or the other base frame.
            now_ns: the node clock (ns); in lockstep the last tick's stamp is used instead.

        Returns:
            For an accepted goal its log line, the new planned path and a status; for a
            rejected one its error line and an ERROR status (``rejections`` has the message:
            ``'invalid goal_pose: ...'`` or ``'goal_pose goal [x, y, z] m rejected: ...'``).
        """
        out = self._begin(now_ns)
        if self.exit is not None:
            return out
        try:
            as_pose(T_goal, 'goal_pose')
            T = goal_in_frame(np.array(T_goal, dtype=np.float64), frame_id, self.cfg.frame_id,
                              self.cfg.tf_prefix)
        except (KinematicsError, PlannerError) as err:
            self._reject(out, f'invalid goal_pose: {err}', 'goal_pose')
            return out
        self._take_goal_pose(out, T)
        return out

    def on_goal_pose(self, position: Sequence[float] | NDArray[np.float64],
                     quaternion_xyzw: Sequence[float] | NDArray[np.float64], frame_id: str,
                     now_ns: int) -> Outputs:
        """As :meth:`on_goal`, for a goal given as a position (m) and a quaternion (x, y, z, w).

        The fields of a PoseStamped: NaN, zero or non-unit quaternions are rejected
        (``'invalid goal_pose: ...'``).
        """
        out = self._begin(now_ns)
        if self.exit is not None:
            return out
        try:
            T = goal_in_frame(pose_from_position_quaternion(position, quaternion_xyzw),
                              frame_id, self.cfg.frame_id, self.cfg.tf_prefix)
        except (KinematicsError, PlannerError) as err:
            self._reject(out, f'invalid goal_pose: {err}', 'goal_pose')
            return out
        self._take_goal_pose(out, T)
        return out

    def start_plan(self, now_ns: int) -> Outputs:
        """Start a new plan now (real time): the node calls it once it has encoded its path.

        Returns:
            The status announcing the plan with its timing table (``plan``); nothing when no
            plan waits for its start.
        """
        out = self._begin(now_ns)
        if self._start_pending and self.plan is not None:
            self._start_pending = False
            self.plan_start_ns = now_ns
            self._publish_status(out, with_plan=True)
        return out

    def on_action_goal(self, key: str, program: MotionProgram, mode: str,
                       now_ns: int) -> Outputs:
        """Take an ``execute_motion`` goal: start, queue or replace with it, or refuse it.

        The program is planned whole (IK along the path, limits, blends) before it is taken;
        a refused goal changes nothing. Modes, when a motion runs: ``queue`` appends it (it
        starts when the motion before it is at rest); ``reject`` refuses it; ``replace``
        ends the running goal and every goal queued after it PREEMPTED at once and starts
        this one without a stop (:meth:`_replace_running`): planned from where the running
        motion would come to rest on its path, it runs added to that stop, so pose, twist
        and acceleration are continuous. Where that cannot be (the plan's rate is changing
        or 0, the joints cannot follow the sum, or it passes a joint limit) the running
        motion is stopped on its path first and the new one starts from rest there. In real
        time (``defer_replace``) it is planned in the node's thread and takes over
        :data:`~ur10_planner.replace_job.REPLACE_LEAD_S` later; goals queued meanwhile run
        after it, and a cancel or a new replace before its takeover ends it CANCELED or
        PREEMPTED. When idle every mode starts it at once.

        Args:
            key: the node's name for the goal (its action goal id), in its outcome.
            program: the validated program (targets in program.frame_id).
            mode: one of :data:`ur10_planner.goals.MODES`.
            now_ns: the node clock (ns); in lockstep the last tick's stamp is used instead.

        A goal that comes before the first joint state waits for it (the start pose).

        Returns:
            For an accepted goal what :meth:`on_goal` returns for one; for a refused one a
            :class:`~ur10_planner.goals.GoalOutcome` (INVALID_GOAL, UNREACHABLE, JOINT_LIMIT
            or SINGULAR) with the reason, and the error line and status of a rejection.
        """
        out = self._begin(now_ns)
        self._take_action_goal(out, key, program, mode)
        return out

    def _take_action_goal(self, out: Outputs, key: str, program: MotionProgram, mode: str,
                          defer: bool = True) -> None:
        """The decision of :meth:`on_action_goal`, of a goal_pose and of a timeline's send.

        Into the outputs of the call in progress; ``defer``: a replace may be planned in a
        thread (see ``defer_replace``).
        """
        source = goal_source(key)
        pending = self._pending_replace()
        if pending is not None and mode == 'replace' and self.exit is None:
            self._drop_pending_replace(out, 'PREEMPTED',
                                       f'replaced by goal {key} before it started')
            pending = None
        if self.exit is not None:
            self._outcome(out, key, 'INVALID_GOAL', 'the planner is exiting', None)
        elif mode not in MODES:
            self._outcome(out, key, 'INVALID_GOAL', f'mode must be one of {list(MODES)}, got '
                          f'{mode!r}', None)
        elif self.hold_T is None:
            self._pending_goals.append((key, program, mode))
            self._log(out, f'{source} goal {key}: waits for the first joint_states')
        elif mode == 'reject' and (self.plan is not None or self._after_stop
                                   or pending is not None):
            self._outcome(out, key, 'INVALID_GOAL', 'mode reject: a motion is running', None)
        elif pending is not None:
            self._after_switch.append((key, program))
            self._log(out, f'{source} goal {key}: queued after goal {pending.key}, which is being '
                      'planned')
        elif self._stopping:
            if mode == 'replace':
                for other, _ in self._after_stop:
                    self._outcome(out, other, 'PREEMPTED', f'replaced by goal {key} before it '
                                  'started', None)
                self._after_stop = []
            self._after_stop.append((key, program))
            self._log(out, f'{source} goal {key}: starts once the tool is at rest')
        elif mode == 'replace' and self.plan is not None:
            self._replace_running(out, key, program, defer)
        else:
            self._add_action_program(out, key, program)

    def on_action_cancel(self, key: str, now_ns: int) -> tuple[bool, Outputs]:
        """Cancel an ``execute_motion`` goal.

        A running goal is stopped on its path: the plan's time is slowed to rest by a quintic
        step whose deceleration stays within max_linear_acceleration and
        max_angular_acceleration (:mod:`ur10_planner.stopping`), then the pose is held; the
        goal, and every goal queued after it (planned from its end), end CANCELED. A goal not
        started yet is taken out with the goals after it; the plan before it runs on. A goal
        still waiting for the first joint state ends CANCELED at once.

        Returns:
            (whether the goal was found and is being cancelled, the outputs).
        """
        out = self._begin(now_ns)
        return self._cancel(out, key), out

    def _cancel(self, out: Outputs, key: str) -> bool:
        """The cancel of :meth:`on_action_cancel`, into the outputs of the call in progress."""
        pending = self._pending_replace()
        if pending is not None and pending.key == key:
            self._drop_pending_replace(out, 'CANCELED', 'canceled before it started')
            return True
        if _take_out(self._after_switch, key) or _take_out(self._after_stop, key):
            self._outcome(out, key, 'CANCELED', 'canceled before it started', None)
            return True
        if _take_out(self._pending_goals, key):
            self._outcome(out, key, 'CANCELED',
                          'canceled while waiting for the first joint_states', None)
            return True
        index = next((i for i, g in enumerate(self.goals) if g.key == key), None)
        if index is None or self.plan is None:
            return False
        goal = self.goals[index]
        if self._stopping:
            self._stop_code, self._stop_message = 'CANCELED', 'canceled while stopping'
            return True
        tau = self._plan_time()[0]
        if self._start_pending or tau < goal.t_begin:
            later = self.goals[index:]
            self.goals = self.goals[:index]
            self._starts = [(t, q) for t, q in self._starts if t < goal.t_begin]
            self.plan = goal.plan_before
            self.q_ref = goal.q_begin
            for g in later:
                self._outcome(out, g.key, 'CANCELED', 'canceled before it started' if g is goal
                              else f'the goal before it ({key}) was canceled', None)
            if self.plan is None:
                self._start_pending = False
                self.state = PlannerState.DONE
                self.detail = 'canceled before it started'
            else:
                out.events.append(self._path())
            self._publish_status(out)
            return True
        self._begin_stop(out, 'CANCELED', 'canceled')
        return True

    def on_abort(self, code: str, reason: str, now_ns: int) -> Outputs:
        """Abort the action goals with ``code``, stopping on the path.

        For a controller that stopped answering (CONTROLLER_FAULT) or a tracking error beyond
        a path tolerance (PATH_TOLERANCE). Every action goal of the plan (and every goal
        waiting for a stop or for the first joint state) ends with ``code`` at once, with
        ``reason``; the desired motion is brought to rest on its path as for a cancel and the
        pose held there. Nothing else happens while no action goal runs.
        """
        out = self._begin(now_ns)
        self._abort(out, code, reason)
        return out

    def _abort(self, out: Outputs, code: str, reason: str) -> None:
        """:meth:`on_abort` within the current call."""
        if self._pending_replace() is not None:
            self._drop_pending_replace(out, code, reason)
        for other, _, _ in self._pending_goals:
            self._outcome(out, other, code, reason, None)
        self._pending_goals = []
        for other, _ in self._after_stop:
            self._outcome(out, other, code, reason, None)
        self._after_stop = []
        if self.goals and self.plan is not None:
            if not self._stopping:
                self._begin_stop(out, code, reason)
            for goal in self.goals:
                self._outcome(out, goal.key, code, reason, self._last_T)
            self.goals = []

    def on_writer_conflict(self, reason: str, now_ns: int) -> Outputs:
        """Another publisher of desired_pose / desired_twist (``reason`` names it), or ''.

        While it lasts, the action goals end CONTROLLER_FAULT as in :meth:`on_abort`, and a
        running parameter or program-file motion is brought to rest on its path as well, at
        once and at every tick: the node publishes nothing meanwhile, and when it resumes
        the desired pose is the rest pose, not a point further along a path nobody tracked.
        """
        out = self._begin(now_ns)
        self.writer_conflict = reason
        if reason:
            self._stop_for_conflict(out)
        self._publish_status(out)
        return out

    def _stop_for_conflict(self, out: Outputs) -> None:
        """End the goals and stop the motion for :attr:`writer_conflict` (see above)."""
        reason = f'another publisher of the desired stream: {self.writer_conflict}'
        self._abort(out, 'CONTROLLER_FAULT', reason)
        self._stop_running(out, 'CONTROLLER_FAULT', reason)

    def _stop_running(self, out: Outputs, code: str, message: str) -> None:
        """Bring a running plan to rest on its path (not one that waits for its start)."""
        if self.plan is not None and not self._stopping and not self._start_pending:
            self._begin_stop(out, code, message)

    def running_goal(self) -> str | None:
        """The key of the action goal the plan is running now (None: none, or only queued)."""
        if self.plan is None or not self.goals or self._start_pending:
            return None
        tau = self._plan_time()[0]
        goal = self.goals[0]
        return goal.key if goal.t_begin <= tau else None

    def goal_feedback(self, key: str) -> GoalFeedback | None:
        """Return the progress of an accepted goal (None when it is not in the plan)."""
        goal = next((g for g in self.goals if g.key == key), None)
        if goal is None or self.plan is None or self._last_T is None:
            pending = self._pending_replace()
            waiting = [k for k, _ in self._after_stop + self._after_switch]
            if pending is not None:
                waiting.append(pending.key)
            if key in waiting and self._last_T is not None:
                return GoalFeedback(0, '', 0.0, 0.0, self._last_T, self._rate)
            return None
        tau = self._plan_time()[0] if not self._start_pending else 0.0
        span = goal.t_end - goal.t_begin
        progress = min(max((tau - goal.t_begin) / span, 0.0), 1.0) if span > 0 else 1.0
        n = len(goal.program.motions)
        k = min(max(self.plan.primitive_at(tau) - goal.first_primitive, 0), n - 1)
        name = goal.program.motions[k].name or self.plan.primitives[
            goal.first_primitive + k].label
        left = max(goal.t_end - tau, 0.0)
        time_left = (0.0 if self._stopping or left == 0.0 else
                     left / self._rate if self._rate > 0.0 else math.inf)
        return GoalFeedback(k, name, progress, time_left, self._last_T, self._rate)

    def on_tick(self, now_ns: int, subscribers: Subscribers = 0) -> Outputs:
        """The rate_hz timer (outside lockstep): the sample for ``now_ns`` and what it causes.

        Args:
            now_ns: the node clock (ns): the sample's stamp.
            subscribers: see :data:`Subscribers` (the parameter goal's gate).

        Returns:
            One desired sample (none before the start pose), and with it the start of the
            parameter goal when it is due and the end of the motion (log line, status);
            :attr:`exit` is set when exit_when_done's hold is over.
        """
        out = self._begin(now_ns)
        if self.exit is None and self.hold_T is not None:
            self._tick(out, now_ns, subscribers)
        return out

    def status(self, now_ns: int, level: Severity | None = None,
               message: str | None = None) -> Status:
        """Return the current status (the 1 Hz ``/diagnostics`` publication).

        Its level is OK, or ERROR when rejected (or for the status of a rejection); its
        message ``'<state>: <detail>'`` or the rejection's text; its values: state, model,
        frame_id, rate_hz, published, queued_waypoints, and progress / duration while
        moving, last_rejection.

        Args:
            now_ns: the node clock (ns); in lockstep the last tick's stamp is used instead.
            level: None: ERROR when rejected, else OK.
            message: None: ``'<state>: <detail>'``.
        """
        self._clock_ns = now_ns
        return self._status(level, message)

    # -- the state machine --------------------------------------------------------------------

    def _begin(self, now_ns: int) -> Outputs:
        """Start a public call at the node clock ``now_ns`` (ns): the Outputs it returns."""
        self._clock_ns = now_ns
        return Outputs()

    def _now(self) -> int:
        """The time of the current tick in lockstep mode, else the node clock (ns)."""
        if self.cfg.lockstep and self._tick_ns is not None:
            return self._tick_ns
        return self._clock_ns

    def _log(self, out: Outputs, text: str, level: Severity = Severity.OK,
             throttle_s: float = 0.0) -> None:
        out.events.append(LogLine(level, text, throttle_s))

    def _publish_status(self, out: Outputs, level: Severity | None = None,
                        message: str | None = None,
                        with_plan: bool = False) -> None:
        status = self._status(level, message)
        if with_plan:
            status.values['plan'] = self._plan_json()
        out.events.append(status)

    def _hold(self, T: NDArray[np.float64]) -> None:
        self.hold_T = T
        self._hold_quat = quaternion_from_rotation_unchecked(T[:3, :3])

    def _start(self, out: Outputs, stamp_ns: int, q: ArrayLike) -> None:
        """The start pose from the first joint state; then the goals that waited for it."""
        q_start = np.array(q, dtype=np.float64)
        T = forward_kinematics(q_start, self.cfg.model)
        self._hold(T)
        self.q_ref = q_start
        if self.cfg.lockstep:
            self._tick_ns = stamp_ns
            self._grid.start(stamp_ns)
        now = self._now()
        self.detail = 'holding the start pose'
        self._log(out, f'start pose {np.round(T[:3, 3], 4).tolist()} m from joint_states')
        if self.cfg.timeline and self.cfg.wait_for_subscribers > 0:
            # The clock of a timeline (and of start_delay with it) starts at the first tick
            # with the subscribers there, so that waiting for them shifts every event alike.
            self._origin_pending = True
        else:
            self._arm(now)
        waiting, self._pending_goals = self._pending_goals, []
        for key, program, mode in waiting:
            self._take_action_goal(out, key, program, mode)
        self._publish_status(out)

    def _arm(self, origin_ns: int) -> None:
        """Set when the parameter goal and the timeline's events are due, from origin_ns."""
        if self.cfg.program is not None:
            # as rclpy's Duration(seconds=start_delay): truncated to whole ns
            self._param_goal_ns = origin_ns + int(self.cfg.start_delay * 1_000_000_000)
        self._timeline = [(origin_ns + int(e.t * 1_000_000_000), e) for e in self.cfg.timeline]

    def _take_goal_pose(self, out: Outputs, T_goal: NDArray[np.float64]) -> None:
        """A goal_pose: a one-lin goal in mode replace (waits for the first joint state).

        Args:
            out: what this call publishes (the goal's outcome, its path, log lines).
            T_goal: (4, 4) goal tool pose (m) in cfg.frame_id (tf_prefix included).
        """
        self._goal_poses += 1
        self._take_action_goal(out, f'{GOAL_POSE_KEY}{self._goal_poses}',
                               goal_program(T_goal, self.cfg.duration or None, 'goal_pose'),
                               'replace')

    def _add_program(self, out: Outputs, program: MotionProgram, source: str,
                     planned: MotionPlan | None = None,
                     start_ns: int | None = None) -> GoalRejectedError | None:
        """Append a checked program to the plan (a new plan when not moving), or reject it.

        Args:
            out: what this call publishes (the new path, or the rejection and its status).
            program: the program (targets in the planner frame).
            source: what it came from, for messages.
            planned: its plan, already checked, to start as a new plan (a replace).
            start_ns: when that plan starts (None: now).

        Returns:
            None when it was taken, else the refusal (already logged and reported).
        """
        assert self.hold_T is not None and self.q_ref is not None
        moving = self.plan is not None
        T_from = self.plan.T_goal if self.plan is not None else self.hold_T
        try:
            new = planned or check_program(program, T_from, self.q_ref, self.cfg, source)
        except GoalRejectedError as err:
            self._reject(out, str(err), source)
            return err
        self._starts.append((self.plan.duration if self.plan is not None else 0.0,
                             self.q_ref.copy()))
        if self.plan is None:
            # In real time the plan starts once the node has published it (planning and
            # encoding planned_path take a while on a slow machine), so that the first sample
            # published is its start and the next ones follow on time: see start_plan.
            # A replace starts now, where the motion it takes over from is.
            real_time = self._clock is not None and not self.cfg.lockstep and planned is None
            self.plan_start_ns = self._clock() if real_time and self._clock else (
                self._now() if start_ns is None else start_ns)
            self._start_pending = real_time
            self.plan = new
            self._ramp = self._steady_ramp()
        else:
            self.plan = self.plan.then(new)
        self.q_ref = new.q_goal
        self.state = PlannerState.MOVING
        self.last_rejection = ''
        self._done_ns = None
        goal = f'{np.round(new.T_goal[:3, 3], 4).tolist()} m'
        what = (f'{source} goal {goal}' if len(program.motions) == 1 else
                f'{source} program {program.source} ({len(program.motions)} motions, to {goal})')
        self.detail = (f'{"queued" if moving else "moving to"} {what} in '
                       f'{new.duration:.3f} s')
        self._log(out, self.detail)
        if len(program.motions) > 1:
            self._log(out, new.table())
        for note in new.notes:
            self._log(out, note, Severity.WARN)
        out.events.append(self._path())
        self._publish_status(out, with_plan=not self._start_pending)
        return None

    def _reject(self, out: Outputs, message: str, source: str) -> None:
        """Refuse a goal: say why, and keep doing what was done (moving or holding)."""
        self._log(out, message, Severity.ERROR)
        self.last_rejection = message
        out.rejections.append(message)
        if self.plan is None:
            self.state = PlannerState.REJECTED
            self.detail = message
        self._publish_status(out, Severity.ERROR, message)
        if source == 'parameter' and self.cfg.exit_when_done:
            self.exit = Exit(code=1, deliver=False, message='')

    def _outcome(self, out: Outputs, key: str, code: str, message: str,
                 T_final: NDArray[np.float64] | None, log: bool = True) -> None:
        out.events.append(GoalOutcome(key, code, message, T_final, self._now()))
        if code != 'SUCCEEDED' and log:
            self._log(out, f'{goal_source(key)} goal {key}: {code}: {message}',
                      Severity.OK if code in ('CANCELED', 'PREEMPTED') else Severity.WARN)

    def _add_action_program(self, out: Outputs, key: str, program: MotionProgram,
                            planned: MotionPlan | None = None,
                            start_ns: int | None = None) -> None:
        """Plan an action goal's program after the plan (or as a new plan), or refuse it.

        ``planned``: its plan, already checked, started at ``start_ns`` (None: now) as a new
        plan (a replace).
        """
        assert self.q_ref is not None
        source = goal_source(key)
        plan_before = self.plan
        t_begin = plan_before.duration if plan_before is not None else 0.0
        first = len(plan_before.primitives) if plan_before is not None else 0
        q_begin = self.q_ref.copy()
        err = self._add_program(out, program, source, planned, start_ns)
        if err is not None:  # (_add_program logged it)
            self._outcome(out, key, REJECTION_CODES.get(err.kind, 'INVALID_GOAL'), str(err), None,
                          log=source != 'goal_pose')
            return
        assert self.plan is not None
        self.goals.append(ActionGoal(key, program, t_begin, self.plan.duration, first,
                                     plan_before, q_begin))

    def _plan_time(self, t: float | None = None) -> tuple[float, float]:
        """(tau, rate) of the plan at wall plan time t (s since the plan start; None: now)."""
        if t is None:
            assert self.plan_start_ns is not None
            t = (self._now() - self.plan_start_ns) * 1e-9
        if self._ramp is None:
            return t, 1.0
        return self._ramp.warp(t)

    def _begin_stop(self, out: Outputs, code: str, message: str) -> None:
        """Slow the running plan to rest on its path; the goals end with ``code`` then."""
        assert self.plan is not None and self.plan_start_ns is not None
        self._ramp = self._stop_ramp()
        self._stopping = True
        self._stop_code, self._stop_message = code, message
        self.detail = f'stopping on the path ({message}) in {self._ramp.duration:.3f} s'
        self._log(out, self.detail)
        self._publish_status(out)

    def _stop_ramp(self) -> RateRamp:
        """The ramp that brings the running plan to rest from now (wall plan time axis)."""
        assert self.plan is not None and self.plan_start_ns is not None
        t = max((self._now() - self.plan_start_ns) * 1e-9, 0.0)
        return stop_ramp_at(self.plan, self._ramp, t, self.cfg)

    def _replace_running(self, out: Outputs, key: str, program: MotionProgram,
                         defer: bool) -> None:
        """Mode replace while a plan runs (not stopping): take over from it without a stop.

        The new program is checked from the pose where the running motion would come to rest
        on its path; refused, nothing changes (the running goal goes on). Accepted, the
        running goal and those queued after it end PREEMPTED and the new plan starts, added
        to the stop (:class:`ur10_planner.replace.ReplacedPlan`; its start delayed as far as
        the acceleration limits need, :func:`ur10_planner.replace.replace_plan`), when the
        plan runs at the steady speed factor (> 0) and the joints follow the sum
        continuously; otherwise the running motion stops on its path first (goals PREEMPTED
        then) and the new one starts from rest there. With ``defer_replace`` (and
        ``defer``) it is planned in a thread and takes over
        :data:`~ur10_planner.replace_job.REPLACE_LEAD_S` later; else now.
        """
        assert self.plan is not None and self.plan_start_ns is not None
        assert self.q_ref is not None
        now = self._now()
        job = ReplaceJob(key, program, now, self.plan, self._ramp, self.plan_start_ns,
                         tuple(self._starts), self.q_ref.copy(), self.speed_scaling,
                         not self._start_pending, self.cfg)
        if self.defer_replace and defer and job.blend:
            lead = int(REPLACE_LEAD_S * 1_000_000_000)
            self._job = dataclasses.replace(job, takeover_ns=now + lead)
            out.events.append(self._job)
            self._log(out, f'{goal_source(key)} goal {key}: planning the replacement; it takes '
                      f'over in {REPLACE_LEAD_S:g} s')
            return
        try:
            result: ReplaceResult | None = job.compute()
        except KinematicsError:  # no joints along the running plan: stop first
            result = None
        self._install_replace(out, job, result)

    def _install_replace(self, out: Outputs, job: ReplaceJob,
                         result: ReplaceResult | None) -> None:
        """Take a computed replace now (at its takeover): refuse it, stop first, or switch.

        ``result`` None (its planning failed): stop first, then plan it from rest.
        """
        key, program = job.key, job.program
        source = goal_source(key)
        new, blended, q_now = result if result is not None else (None, None, job.q_ref)
        if isinstance(new, GoalRejectedError):
            self._reject(out, str(new), source)
            self._outcome(out, key, REJECTION_CODES.get(new.kind, 'INVALID_GOAL'), str(new), None,
                          log=source != 'goal_pose')
            return
        if blended is None:
            self._begin_stop(out, 'PREEMPTED', f'replaced by goal {key}')
            self._after_stop = [(key, program)]
            return
        for goal in self.goals:
            self._outcome(out, goal.key, 'PREEMPTED', f'replaced by goal {key}', self._last_T)
        f = job.factor
        self._log(out, f'{source} goal {key} replaces the running motion without a stop: it '
                  f'brakes over {blended.stop.t_end / f:.3f} s, the new motion starts after '
                  f'{blended.delay / f:.3f} s')
        self.goals, self._starts = [], []
        self.plan, self._ramp = None, None
        self.q_ref = q_now
        self._add_action_program(out, key, program, planned=blended, start_ns=job.takeover_ns)

    def on_replace_planned(self, job: ReplaceJob, result: ReplaceResult | None,
                           now_ns: int) -> Outputs:
        """Take the result of a :class:`ReplaceJob` the node computed in a thread.

        When the running plan is still the job's and the takeover is still to come: a
        refusal is reported now (the running goal goes on), a replaced plan waits for its
        takeover (the first tick at or after ``job.takeover_ns``), and one the joints cannot
        follow stops the running motion first. ``result`` None (the planning failed) stops
        the running motion first too; the new program is then planned from rest. When the
        running plan has changed meanwhile (a cancel, a speed change, its end) or the result
        came after the takeover, the replace is decided again now, from the present, without
        a thread. A job that was cancelled or replaced is dropped.
        """
        out = self._begin(now_ns)
        if self._job is not job:
            return out
        self._job = None
        fresh = self._unchanged(job) and self._now() < job.takeover_ns
        if result is not None and fresh and result[1] is not None:
            self._switch = (job, result[1], result[2])
            return out
        if fresh or (result is None and self.plan is not None and not self._stopping):
            self._install_replace(out, job, result)
        else:
            self._take_action_goal(out, job.key, job.program, 'replace', defer=False)
        self._release_after_switch(out)
        return out

    def _unchanged(self, job: ReplaceJob) -> bool:
        """The running plan, its rate and start are still those of ``job``."""
        return (self.plan is job.plan and self._ramp is job.ramp and not self._stopping
                and self.plan_start_ns == job.plan_start_ns)

    def _pending_replace(self) -> ReplaceJob | None:
        """The replace being planned or waiting for its takeover (None: none)."""
        return self._job if self._job is not None else (
            self._switch[0] if self._switch is not None else None)

    def _drop_pending_replace(self, out: Outputs, code: str, message: str) -> None:
        """End the pending replace (and the goals queued after it) with ``code``."""
        pending = self._pending_replace()
        assert pending is not None
        self._job = self._switch = None
        self._outcome(out, pending.key, code, message, None)
        for key, _ in self._after_switch:
            self._outcome(out, key, code, f'the goal before it ({pending.key}): {message}', None)
        self._after_switch = []

    def _release_after_switch(self, out: Outputs) -> None:
        """The goals queued while a replace was planned: after it, as queued goals."""
        waiting, self._after_switch = self._after_switch, []
        for key, program in waiting:
            self._take_action_goal(out, key, program, 'queue')

    def on_speed_scaling(self, factor: float, now_ns: int) -> Outputs:
        """Run the plan at ``factor`` (0..1) of its planned speed, from now on.

        The rate goes there by a quintic step (:func:`ur10_planner.stopping.ramp_duration`:
        long enough for the linear and angular acceleration limits at the present speed), so
        the desired twist stays continuous; 0 pauses on the path (the pose is held, goals
        stay active), a factor above 0 resumes. A plan that starts later starts at the
        factor (from rest, so no step either). During a stop the factor is kept for later.

        Raises:
            ValueError: factor not a finite number in [0, 1] (nothing changes).
        """
        out = self._begin(now_ns)
        if not (math.isfinite(factor) and 0.0 <= factor <= 1.0):
            raise ValueError(f'speed scaling must be a number in [0, 1], got {factor!r}')
        self._scale(out, float(factor))
        return out

    def _scale(self, out: Outputs, factor: float) -> None:
        """The change of :meth:`on_speed_scaling`, into the outputs of the call in progress."""
        if factor == self.speed_scaling:
            return
        self.speed_scaling = factor
        self._log(out, f'speed scaling {factor:g}')
        if self.plan is None or self._stopping:
            return
        if self._start_pending or self.plan_start_ns is None:
            self._ramp = self._steady_ramp()
            return
        t = (self._now() - self.plan_start_ns) * 1e-9
        tau, rate = self._plan_time(t)
        s = self.plan.sample(tau)
        cfg = self.cfg
        T = ramp_duration(factor - rate, float(np.linalg.norm(s.twist[:3])),
                          float(np.linalg.norm(s.twist[3:])),
                          cfg.max_linear_acceleration or DEFAULT_STOP_LINEAR_ACCELERATION,
                          cfg.max_angular_acceleration or DEFAULT_STOP_ANGULAR_ACCELERATION,
                          2.0 / cfg.rate_hz)
        self._ramp = RateRamp(t, tau, rate, factor, T)
        self._publish_status(out)

    def _apply(self, out: Outputs, event: TimelineEvent) -> None:
        """Apply a timeline event now (at the tick it is due): see :mod:`ur10_planner.timeline`."""
        self._log(out, f'timeline event {event.index} at {event.t:g} s: {event.describe()}')
        self._last_event_ns = self._now()
        if event.kind == 'speed_scaling':
            self._scale(out, event.factor)
        elif event.kind == 'send':
            assert event.program is not None
            self._take_action_goal(out, event.key, event.program, event.mode)
        else:
            if self._pending_replace() is not None:
                self._drop_pending_replace(out, 'CANCELED', 'canceled by the timeline')
            for key in [k for k, _ in self._after_stop]:
                self._cancel(out, key)
            if self.goals:
                self._cancel(out, self.goals[0].key)
            self._stop_running(out, 'CANCELED', 'canceled by the timeline')

    def _steady_ramp(self) -> RateRamp | None:
        """The rate of a plan that starts now: the speed factor, constant (None for 1)."""
        f = self.speed_scaling
        return None if f == 1.0 else RateRamp(0.0, 0.0, f, f, 0.0)

    def _joints_at(self, tau: float) -> NDArray[np.float64]:
        """Return the joints (6,) rad the plan has at plan time tau (:func:`joints_along`)."""
        assert self.plan is not None and self.q_ref is not None
        return joints_along(self.plan, self._starts, self.q_ref, [tau], self.cfg.model)[0]

    def _stopped(self, out: Outputs, now_ns: int, T: NDArray[np.float64]) -> None:
        """The stop is over: hold where the tool rests, end the goals, start what waited."""
        assert self._ramp is not None
        q = self._joints_at(self._ramp.tau_end)
        code, message = self._stop_code, self._stop_message
        where = f'stopped on the path at {np.round(T[:3, 3], 4).tolist()} m'
        for i, goal in enumerate(self.goals):
            self._outcome(out, goal.key, code, f'{message}: {where}' if i == 0 else
                          f'{message}: the goal before it {where}', T)
        self.goals, self._starts = [], []
        self._hold(T)
        self.q_ref = q
        self.plan, self._ramp, self._stopping = None, None, False
        self.state = PlannerState.DONE
        self._done_ns = now_ns
        self.detail = f'stopped at {np.round(T[:3, 3], 4).tolist()} m ({message})'
        self._log(out, f'motion {self.detail}')
        self._publish_status(out)
        waiting, self._after_stop = self._after_stop, []
        for key, program in waiting:
            self._add_action_program(out, key, program)

    def _finish_goals(self, out: Outputs, tau: float, T: NDArray[np.float64]) -> None:
        """End SUCCEEDED the action goals whose planned end tau has reached."""
        while self.goals and tau >= self.goals[0].t_end:
            goal = self.goals.pop(0)
            self._outcome(out, goal.key, 'SUCCEEDED',
                          f'reached {np.round(T[:3, 3], 4).tolist()} m', T)

    def _lockstep_ticks(self, out: Outputs, stamp_ns: int, subscribers: Subscribers) -> None:
        """Lockstep: the grid samples up to two periods after this joint state."""
        grid = self._grid
        horizon = grid.horizon(stamp_ns)
        while grid.next_ns is not None and grid.next_ns <= horizon and self.exit is None:
            self._tick(out, grid.take(), subscribers)

    def _tick(self, out: Outputs, now_ns: int, subscribers: Subscribers) -> None:
        """The desired sample for ``now_ns`` (and start / finish motions, and exit)."""
        assert self.hold_T is not None
        self._tick_ns = now_ns
        if self.writer_conflict and (self.goals or self.plan is not None):
            self._stop_for_conflict(out)
        if self._origin_pending and self._subscribers_ready(out, subscribers):
            self._origin_pending = False
            self._arm(now_ns)
        if (self._param_goal_ns is not None and now_ns >= self._param_goal_ns
                and self._subscribers_ready(out, subscribers)):
            self._param_goal_ns = None
            assert self.cfg.program is not None
            self._add_program(out, self.cfg.program, 'parameter')
        if self._switch is not None and now_ns >= self._switch[0].takeover_ns:
            job, blended, q_now = self._switch
            self._switch = None
            if self._unchanged(job):
                self._install_replace(out, job, (blended, blended, q_now))
            else:
                self._take_action_goal(out, job.key, job.program, 'replace', defer=False)
            self._release_after_switch(out)
        while (self._timeline and now_ns >= self._timeline[0][0]
               and self._param_goal_ns is None and self._subscribers_ready(out, subscribers)):
            self._apply(out, self._timeline.pop(0)[1])
        if self.plan is not None and self.plan_start_ns is not None:
            t = (now_ns - self.plan_start_ns) * 1e-9
            tau, self._rate = self._plan_time(t)
            s = self.plan.sample(tau)
            twist = s.twist if self._ramp is None else s.twist * self._rate
            self._sample(out, now_ns, s.T_base_tool, twist, s.quaternion_xyzw)
            if self.goals:
                self._finish_goals(out, tau, s.T_base_tool)
            if self._stopping:
                assert self._ramp is not None
                if t >= self._ramp.t_end:
                    self._stopped(out, now_ns, s.T_base_tool)
            elif tau >= self.plan.duration:
                self._hold(self.plan.T_goal)
                self.plan, self._ramp = None, None
                self._starts = []
                self.state = PlannerState.DONE
                self._done_ns = now_ns
                self.detail = f'reached {np.round(self.hold_T[:3, 3], 4).tolist()} m'
                self._log(out, f'motion done: {self.detail}')
                self._publish_status(out)
        else:
            self._sample(out, now_ns, self.hold_T, _ZERO_TWIST, self._hold_quat)
        finished = self.finished_ns if self.cfg.exit_when_done else None
        if finished is not None and (now_ns - finished) * 1e-9 >= self.cfg.hold_time:
            self.exit = Exit(code=0, deliver=True, message='exit_when_done: exiting')

    def _subscribers_ready(self, out: Outputs, subscribers: Subscribers) -> bool:
        """True when desired_pose and desired_twist have wait_for_subscribers subscribers.

        DDS discovery between processes started together can take seconds; a graph script
        sets this (controller + recorder = 2) so that nobody misses the start of the motion.
        """
        need = self.cfg.wait_for_subscribers
        if need == 0:
            return True
        have = 0 if self.writer_conflict else (
            subscribers() if callable(subscribers) else int(subscribers))
        if have >= need:
            return True
        self._log(out, f'waiting for {need} subscribers of desired_pose / desired_twist '
                  f'(have {have})', throttle_s=1.0)
        return False

    def _sample(self, out: Outputs, stamp_ns: int, T_base_tool: NDArray[np.float64],
                twist: NDArray[np.float64], quaternion_xyzw: NDArray[np.float64]) -> None:
        out.events.append(DesiredSample(stamp_ns, T_base_tool, twist, quaternion_xyzw))
        self._last_T = T_base_tool
        self.published += 1

    def _path(self) -> PlannedPath:
        """The whole plan, path_samples poses per primitive, each stamped when desired."""
        assert self.plan is not None and self.plan_start_ns is not None
        times = self.plan.path_times(self.cfg.path_samples)
        sample = self.plan.sample(times)
        start_ns = self.plan_start_ns
        stamps = tuple(start_ns + int(round(t * 1e9)) for t in times.tolist())
        return PlannedPath(self._now(), stamps, sample.T_base_tool,
                           sample.quaternion_xyzw.reshape(-1, 4).copy(), start_ns,
                           self._start_pending)

    def _plan_json(self) -> str:
        """The plan's timing table as JSON, for the analysis of a recorded run.

        ``start_ns`` is when the plan started (the clock of the desired samples' stamps);
        each primitive's and blend's ``t_start`` / ``t_end`` are s after it.
        """
        assert self.plan is not None
        return json.dumps({
            'start_ns': self.plan_start_ns,
            'source': self.plan.source,
            'primitives': [{'index': p.index, 'kind': p.kind, 'label': p.label,
                            't_start': p.t_start, 't_end': p.t_end, 'length_m': p.length,
                            'target': list(p.target),
                            'linear_speed_limit': p.linear_speed_limit,
                            'peak_linear_speed': p.peak_linear_speed, 'stretch': p.stretch}
                           for p in self.plan.primitives],
            'blends': [{'after': b.after, 't_start': b.t_start, 't_end': b.t_end,
                        'waypoint': list(b.waypoint), 'radius': b.radius}
                       for b in self.plan.blends]})

    def _status(self, level: Severity | None, message: str | None) -> Status:
        if level is None:
            level = Severity.ERROR if self.state is PlannerState.REJECTED else Severity.OK
        now = self._now()
        values: dict[str, Any] = {
            'state': self.state.value, 'model': self.cfg.model, 'frame_id': self.cfg.frame_id,
            'tf_prefix': self.cfg.tf_prefix,
            'rate_hz': self.cfg.rate_hz, 'published': self.published,
            'queued_waypoints': len(self.plan.primitives) if self.plan is not None else 0,
        }
        if self.plan is not None and self.plan_start_ns is not None:
            t = (now - self.plan_start_ns) * 1e-9
            k = self.plan.primitive_at(t)
            values['primitive'] = k
            values['primitive_type'] = self.plan.primitives[k].kind if self.plan.primitives \
                else 'lin'
            values['progress'] = (min(max(t / self.plan.duration, 0.0), 1.0)
                                  if self.plan.duration else 1.0)
            values['duration'] = self.plan.duration
        values['speed_scaling'] = self._rate if self.plan is not None else self.speed_scaling
        if self.last_rejection:
            values['last_rejection'] = self.last_rejection
        text = message or f'{self.state.value}: {self.detail}'
        if self.writer_conflict:
            level = Severity.ERROR
            text = f'{CONFLICT_STATUS} (not publishing): {self.writer_conflict}'
        return Status(now, level, text, values)

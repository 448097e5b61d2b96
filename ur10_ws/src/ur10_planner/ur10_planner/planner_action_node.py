"""planner_node's ``execute_motion`` action server (ur10_msgs/action/ExecuteMotion).

Data flow (docs/design.md): an action client sends a motion program -> this module converts it to
a :class:`~ur10_planner.program.MotionProgram` (the program-file checks) -> the planner's
runtime plans it whole and accepts, queues, replaces or refuses it
(:meth:`~ur10_planner.runtime.PlannerRuntime.on_action_goal`) -> its outcome comes back as a
:class:`~ur10_planner.goals.GoalOutcome` among the runtime's outputs -> the goal's result.
Feedback is published at FEEDBACK_HZ from the runtime's progress and the controller's last
``controller_state``. The action name is relative, so a namespaced planner serves its own.

A goal the program checks or the planner refuse is accepted by the action protocol and ends
at once (aborted) with its error code and the reason, so that a client always gets a
result that says why. A cancel request is accepted for a goal the runtime holds and the
goal ends CANCELED once the tool is at rest on its path. While an action goal runs, a
controller that has not tracked for longer than CONTROLLER_SILENCE_S (no ``controller_state``
whose law ran: it is gone, or it commands zero, e.g. in a writer conflict) aborts it
(CONTROLLER_FAULT, naming its last status), and so does a tracking error beyond a path
tolerance for longer than path_tolerance_time (PATH_TOLERANCE); the planner then stops on
the path and holds. A goal whose plan reached its end is SUCCEEDED once the tracking error
is within its goal tolerances, GOAL_TOLERANCE if it is not goal_time_tolerance later.

Each goal's end is also published on ``/diagnostics`` (planner_node's status with a ``goal``
value: JSON with its id, result code, message, when it came and ended, final errors), so that
a recorded run lists its goals (ur10_analysis.program_timing.recorded_goals).

Outcomes may arise in a composed sim's loop thread (lockstep ticks): they are queued and
handed to their goals by a steady-clock timer in the executor's thread.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, replace
import math
import threading
import time
from typing import Any, Protocol

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.clock import Clock, ClockType
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.task import Future

from ur10_msgs.action import ExecuteMotion
from ur10_msgs.msg import ControllerState
from ur10_planner.config import PlannerSettings
from ur10_planner.goals import code_value, GoalOutcome, MODES, program_document
from ur10_planner.outputs import Outputs
from ur10_planner.program import program_from_mapping, ProgramError
from ur10_planner.runtime import PlannerRuntime
from ur10_ros import topics
from ur10_ros.ros_node import pose_to_msg, stamp_from_ns
from ur10_ros.wire import decode_controller_state, WireFormatError


class PlannerHost(Protocol):
    """What the server needs of its node: planner_node's PlannerNode, an rclpy Node."""

    runtime: PlannerRuntime
    cfg: PlannerSettings
    lock: threading.RLock

    def clock_ns(self) -> int:
        """The node clock (ns)."""

    def publish_outputs(self, out: Outputs) -> None:
        """Publish and log what the runtime returned."""

    def publish_goal_event(self, goal: dict[str, Any]) -> None:
        """Publish the planner's status with a ``goal`` value."""

    def get_parameter(self, name: str) -> Any:
        """A declared parameter (rclpy.Node's)."""

ACTION_NAME = 'execute_motion'
FEEDBACK_HZ = 10.0
"""Feedback messages per second of each running goal."""
FEEDBACK_PERIOD_S = 1.0 / FEEDBACK_HZ
POLL_HZ = 50.0
"""How often outcomes are handed to their goals and the controller is watched."""
CONTROLLER_SILENCE_S = 0.5
"""s without a ``controller_state`` whose law ran that abort a running goal (the controller
answers every joint state, hundreds a second)."""


TOLERANCES = ('path_position_tolerance', 'path_orientation_tolerance', 'path_tolerance_time',
              'goal_position_tolerance', 'goal_orientation_tolerance', 'goal_time_tolerance')
"""The goal's tolerance fields, each the planner parameter of the same name when 0."""


@dataclass(frozen=True)
class Tolerances:
    """A goal's tolerances (m, rad, s; see ExecuteMotion.Goal)."""

    path_position: float
    path_orientation: float
    path_time: float
    goal_position: float
    goal_orientation: float
    goal_time: float


def tolerances_of(request: Any, parameter: Any) -> Tolerances:
    """The tolerances of a goal: its own fields, the parameter of the same name for a 0.

    Args:
        request: the ExecuteMotion goal.
        parameter: name -> the planner's value.

    Raises:
        ProgramError: a field negative or not a finite number.
    """
    values = []
    for name in TOLERANCES:
        value = float(getattr(request, name))
        if not math.isfinite(value) or value < 0.0:
            raise ProgramError(f"{name} must be >= 0 (0: the planner's), got {value!r}")
        values.append(value if value > 0.0 else float(parameter(name)))
    return Tolerances(*values)


def _finite(value: float) -> float | None:
    """The value, None when it is not a finite number (JSON has no NaN)."""
    return value if math.isfinite(value) else None


def _fields(msg: Any) -> dict[str, Any]:
    """The field values of a ROS message by name."""
    return {name: getattr(msg, name) for name in msg.get_fields_and_field_types()}


class ExecuteMotionServer:
    """The ``execute_motion`` action of a planner node (see the module docstring).

    Args:
        node: the planner node (an rclpy Node that is a :class:`PlannerHost`); its runtime
            is called under its lock.
    """

    def __init__(self, node: Any) -> None:
        self.node: PlannerHost = node
        self._goals: dict[str, tuple[ServerGoalHandle, Future]] = {}
        self._tolerances: dict[str, Tolerances] = {}
        self._settling: dict[str, tuple[GoalOutcome, float]] = {}  # SUCCEEDED, deadline
        self._over_since: float | None = None  # the running goal is beyond a path tolerance
        # Outcomes are appended by any thread and taken by the poll timer (deque: atomic).
        self._outcomes: deque[GoalOutcome] = deque()
        # controller_state as raw bytes, decoded only when used: the 500 Hz callback in the
        # loop's process stores a reference and a time, nothing more.
        self._state_raw: bytes | None = None
        self._state_at = time.monotonic()
        self._error_at = self._state_at  # when the newest state read had run the law
        self._errors = (math.nan, math.nan)  # |ep| m, |eo| rad of that state (NaN: none yet)
        self._controller_status = ''
        # The newest state read ran the law: its errors are the arm's. A state that did not
        # (the controller commands zero: writer conflict, stale or invalid input) says
        # nothing of the path, and the last errors before it may come from a joint state of
        # another writer.
        self._tracking = False
        self._watch_since: float | None = None
        # Feedback is due by the steady clock, not by a count of polls: a poll the executor
        # runs late (rcl then skips the timer's missed periods) must not lower its rate.
        self._feedback_due = time.monotonic()
        # Best effort: only the newest error matters, and a reliable reader that dies (a killed
        # planner) leaves the controller's writer holding a backlog for it.
        node.create_subscription(ControllerState, topics.CONTROLLER_STATE, self._on_state,
                                 QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT),
                                 raw=True)
        self.server = ActionServer(node, ExecuteMotion, ACTION_NAME,
                                   execute_callback=self._execute,
                                   goal_callback=lambda _request: GoalResponse.ACCEPT,
                                   cancel_callback=self._cancel)
        node.create_timer(1.0 / POLL_HZ, self._poll, clock=Clock(clock_type=ClockType.STEADY_TIME))

    # -- from the runtime ---------------------------------------------------------------------

    def on_outcome(self, outcome: GoalOutcome) -> None:
        """Queue a goal's outcome (any thread); the poll timer hands it to the goal."""
        self._outcomes.append(outcome)

    # -- callbacks ----------------------------------------------------------------------------

    def _on_state(self, data: bytes) -> None:
        self._state_raw = data
        self._state_at = time.monotonic()

    def _read_state(self) -> None:
        """Decode the newest controller_state: its errors count when the law ran."""
        raw, self._state_raw = self._state_raw, None
        if raw is None:
            return
        try:
            state = decode_controller_state(raw)
        except WireFormatError:
            return
        self._controller_status = state.status
        ep, eo = state.ep.tolist(), state.eo.tolist()
        self._tracking = all(math.isfinite(x) for x in ep + eo)
        if self._tracking:
            self._errors = (math.hypot(*ep), math.hypot(*eo))
            self._error_at = self._state_at

    def _silence(self, seconds: float) -> str:
        """Why the controller counts as silent for ``seconds`` s (for CONTROLLER_FAULT)."""
        if time.monotonic() - self._state_at <= CONTROLLER_SILENCE_S:
            return (f'the controller has not tracked for {seconds:.2f} s (its status: '
                    f'{self._controller_status})')
        return f'no controller_state from the controller for {seconds:.2f} s'


    async def _execute(self, goal_handle: ServerGoalHandle) -> ExecuteMotion.Result:
        key = bytes(goal_handle.goal_id.uuid).hex()
        request = goal_handle.request
        accepted_ns = self.node.clock_ns()
        done: Future = Future()
        self._goals[key] = (goal_handle, done)
        try:
            if request.mode >= len(MODES):
                raise ProgramError(f'mode must be 0 (replace), 1 (queue) or 2 (reject), got '
                                   f'{request.mode}')
            program = program_from_mapping(
                program_document(request.frame_id, [_fields(m) for m in request.motions]),
                f'goal {key[:8]}')
            self._tolerances[key] = tolerances_of(
                request, lambda name: self.node.get_parameter(name).value)
        except ProgramError as err:
            self.on_outcome(GoalOutcome(key, 'INVALID_GOAL', str(err), None,
                                        self.node.clock_ns()))
        else:
            node = self.node
            with node.lock:
                node.publish_outputs(node.runtime.on_action_goal(
                    key, program, MODES[request.mode], node.clock_ns()))
            self._watch_since = time.monotonic()
        self._poll()
        outcome: GoalOutcome = await done
        return self._finish(goal_handle, outcome, accepted_ns)

    def _cancel(self, goal_handle: ServerGoalHandle) -> CancelResponse:
        key = bytes(goal_handle.goal_id.uuid).hex()
        node = self.node
        with node.lock:
            ok, out = node.runtime.on_action_cancel(key, node.clock_ns())
            node.publish_outputs(out)
        return CancelResponse.ACCEPT if ok else CancelResponse.REJECT

    def _poll(self) -> None:
        """Hand outcomes to goals, check tolerances, watch the controller, send feedback."""
        now = time.monotonic()
        while self._outcomes:
            outcome = self._outcomes.popleft()
            tol = self._tolerances.get(outcome.key)
            if outcome.code == 'SUCCEEDED' and tol is not None and outcome.key in self._goals:
                self._settling[outcome.key] = (outcome, now + tol.goal_time)
            else:
                self._resolve(outcome)
        if not self._goals:
            self._watch_since = None
            self._feedback_due = now
            return
        self._read_state()
        self._check_goal_tolerances(now)
        self._check_path_tolerance(now)
        node = self.node
        silent = now - max(self._error_at, self._watch_since or 0.0)
        if silent > CONTROLLER_SILENCE_S and node.runtime.goals:
            with node.lock:
                node.publish_outputs(node.runtime.on_abort(
                    'CONTROLLER_FAULT', self._silence(silent), node.clock_ns()))
            self._watch_since = now
        if now >= self._feedback_due:
            # Due one period after the last due time (catching up a late poll), never more
            # than one period behind now (no burst after a stall).
            self._feedback_due = max(self._feedback_due, now - FEEDBACK_PERIOD_S) + \
                FEEDBACK_PERIOD_S
            self._publish_feedback()

    def _resolve(self, outcome: GoalOutcome) -> None:
        """Give a goal its outcome (its execute callback then returns the result)."""
        self._settling.pop(outcome.key, None)
        self._tolerances.pop(outcome.key, None)
        entry = self._goals.pop(outcome.key, None)
        if entry is not None and not entry[1].done():
            entry[1].set_result(outcome)

    def _check_goal_tolerances(self, now: float) -> None:
        """End the goals past their planned end by the goal tolerances.

        SUCCEEDED once within them, else GOAL_TOLERANCE after goal_time_tolerance
        (CONTROLLER_FAULT if the errors stop coming).
        """
        ep, eo = self._errors
        fresh = now - self._error_at <= CONTROLLER_SILENCE_S
        for key, (outcome, deadline) in list(self._settling.items()):
            tol = self._tolerances[key]
            if (fresh and self._tracking and ep <= tol.goal_position
                    and eo <= tol.goal_orientation):
                self._resolve(outcome)
            elif not fresh:
                self._resolve(replace(outcome, code='CONTROLLER_FAULT', message=(
                    f'{self._silence(now - self._error_at)} after the planned end')))
            elif now >= deadline:
                self._resolve(replace(outcome, code='GOAL_TOLERANCE', message=(
                    f'{tol.goal_time:g} s after the planned end |ep| {ep * 1e3:.3f} mm, |eo| '
                    f'{eo * 1e3:.3f} mrad; goal tolerances {tol.goal_position * 1e3:g} mm, '
                    f'{tol.goal_orientation * 1e3:g} mrad')))

    def _check_path_tolerance(self, now: float) -> None:
        """Abort the running goal (PATH_TOLERANCE) beyond a path tolerance too long.

        Too long: the tracking error stayed beyond one for path_tolerance_time, while the
        controller tracked (a controller that commands zero ends the goal CONTROLLER_FAULT).
        """
        node = self.node
        with node.lock:
            key = node.runtime.running_goal()
        tol = self._tolerances.get(key) if key is not None else None
        ep, eo = self._errors
        if tol is None or not self._tracking or now - self._error_at > CONTROLLER_SILENCE_S or \
                not (ep > tol.path_position or eo > tol.path_orientation):
            self._over_since = None
            return
        self._over_since = self._over_since or now
        if now - self._over_since >= tol.path_time:
            self._over_since = None
            with node.lock:
                node.publish_outputs(node.runtime.on_abort(
                    'PATH_TOLERANCE', f'tracking error |ep| {ep * 1e3:.3f} mm, |eo| '
                    f'{eo * 1e3:.3f} mrad beyond the path tolerances '
                    f'{tol.path_position * 1e3:g} mm, {tol.path_orientation * 1e3:g} mrad for '
                    f'{tol.path_time:g} s', node.clock_ns()))

    def _publish_feedback(self) -> None:
        node = self.node
        for key, (goal_handle, _) in list(self._goals.items()):
            with node.lock:
                fb = node.runtime.goal_feedback(key)
            if fb is None or not goal_handle.is_active:
                continue
            msg = ExecuteMotion.Feedback()
            msg.primitive_index = fb.primitive_index
            msg.primitive_name = fb.primitive_name
            msg.progress = fb.progress
            msg.time_left = fb.time_left
            msg.desired_pose = pose_to_msg(fb.T_desired, stamp_from_ns(node.clock_ns()),
                                           node.cfg.frame_id)
            msg.position_error, msg.orientation_error = self._errors
            msg.speed_scaling = fb.speed_scaling
            goal_handle.publish_feedback(msg)

    def _finish(self, goal_handle: ServerGoalHandle, outcome: GoalOutcome,
                accepted_ns: int) -> ExecuteMotion.Result:
        """Set the goal's final state and return its result (accepted_ns: when it came, ns)."""
        result = ExecuteMotion.Result()
        result.error_code = code_value(outcome.code)
        result.message = outcome.message
        result.final_position_error, result.final_orientation_error = (
            self._errors if outcome.T_final is not None else (math.nan, math.nan))
        T = outcome.T_final if outcome.T_final is not None else self.node.runtime.hold_T
        if T is not None:
            result.final_desired_pose = pose_to_msg(T, stamp_from_ns(outcome.stamp_ns),
                                                    self.node.cfg.frame_id)
        self.node.publish_goal_event({
            'id': outcome.key, 'code': outcome.code, 'message': outcome.message,
            'accepted_ns': accepted_ns,
            'end_ns': self.node.clock_ns(), 'motions': len(goal_handle.request.motions),
            'final_position_error_m': _finite(result.final_position_error),
            'final_orientation_error_rad': _finite(result.final_orientation_error)})
        if not goal_handle.is_active:
            return result
        if outcome.code == 'SUCCEEDED':
            goal_handle.succeed()
        elif outcome.code == 'CANCELED' and goal_handle.is_cancel_requested:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        return result

"""The controller's decisions without ROS: what to answer to each joint state, and when.

:class:`ControllerRuntime` holds everything controller_node decides: pairing each desired
twist with the pose of its stamp, which gates a joint state passes (outputs subscribed, stamp
not too old), the lockstep wait for the desired sample after a joint state, the watchdog's
zero command, the severity of each cycle and the /diagnostics values. Its methods take stamps
(int ns) and arrays and return :class:`Answer` objects: the node only decodes, calls and
publishes, so unit tests drive every rule here without rclpy.

The rules, in the order a joint state meets them (every joint state taken gets exactly one
answer, and only a valid one under none of these gates runs the law):

* A joint state that could not be read (NaN, a missing joint, inconsistent arrays) is answered
  with a zero command (INPUT_INVALID, the reason logged), so no command is ever computed from
  NaN.
* While a loop topic has a second writer (:meth:`ControllerRuntime.set_writer_conflict`,
  decided by :class:`ur10_ros.writers.WriterWatch`), every answer is a zero command
  (WRITER_CONFLICT).
* With ``wait_for_subscribers`` N > 0, every answer is a zero command (NO_DESIRED, "waiting
  for subscribers") until the commands have N matched subscribers and tcp_pose and
  controller_state N - 1 (2: the arm or sim_node, and a recorder), because DDS discovery of a
  new process can take seconds and a restarted controller must move nothing the bag misses;
  once met it is not checked again.
* Outside lockstep, a joint state stamped more than ``max_joint_state_age`` (0.5 s) before the
  node's clock is answered with a zero command (INPUT_STALE, its age in the message), because
  DDS can hand a restarted controller a burst of seconds-old joint states from the writer's
  history; 0 turns the check off, for joint states from a machine whose clock is not
  synchronized with this one.
* Every other joint state is answered by
  :class:`~ur10_controller.pose_controller.PoseController` (eq 52 on the desired sample
  carried to its stamp, the rules for missing and stale desired input, the acceleration ramp).
* Outside lockstep, no joint state for ``joint_state_timeout`` gives one zero command from the
  watchdog (:meth:`ControllerRuntime.on_watchdog`).
* In lockstep a joint state waits for the desired sample after it
  (:meth:`ControllerRuntime.on_joint_state`, :meth:`ControllerRuntime.release_if_waited`);
  the joint-state subscription's depth is :attr:`ControllerRuntime.joint_state_queue_depth`.
* A desired pose or twist with NaN, a bad quaternion or another frame is refused and the
  previous one stays (:meth:`ControllerRuntime.on_desired_pose_fields`,
  :meth:`ControllerRuntime.wrong_frame`); a twist joins the pose of its stamp, whichever
  topic comes first (:meth:`ControllerRuntime.on_desired_twist`).
* A change of the live parameters is validated as at start and applied whole, or refused with
  the reason (:meth:`ControllerRuntime.set_live_parameters`).
* The /diagnostics severity of each cycle status is :data:`SEVERITY`; a status worse than the
  last one reported goes out at once (:attr:`Answer.report_now`).

Time bases: joint-state and desired stamps are integer nanoseconds (the messages' header
stamps); the law sees them as float seconds since an epoch, the whole second before the
first stamp (float seconds since 1970 resolve only 2.4e-7 s). ``now_ns`` is the node's clock
(the system clock, or sim time); ``sent_ns`` and ``monotonic_ns`` are a monotonic wall clock.
Every time the runtime takes is an integer of ns.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ur10_controller.controller_config import ControllerConfig
from ur10_controller.errors import ControllerError
from ur10_controller.law import ControlOutput, CycleStatus, zero_output
from ur10_controller.parameters import CONTROLLER_PARAMETERS, ControllerSettings, law_config
from ur10_controller.pose_controller import PoseController
from ur10_kinematics import KinematicsError
from ur10_kinematics.rotations import pose_from_position_and_orientation
from ur10_ros.status import Severity, Status

_OK, _WARN, _ERROR = Severity.OK, Severity.WARN, Severity.ERROR
SEVERITY = {
    CycleStatus.OK: _OK, CycleStatus.ACCELERATION_LIMITED: _OK, CycleStatus.HOLDING: _OK,
    CycleStatus.DAMPED: _WARN, CycleStatus.SATURATED: _WARN, CycleStatus.NO_DESIRED: _WARN,
    CycleStatus.INPUT_STALE: _ERROR, CycleStatus.INPUT_INVALID: _ERROR,
    CycleStatus.WRITER_CONFLICT: _ERROR,
}
"""Severity of each cycle status on /diagnostics."""

NS = 1_000_000_000
_ZERO6 = np.zeros(6)
_ZERO6.flags.writeable = False
PENDING_TWISTS = 32
"""Twists kept while waiting for the pose of their stamp (older ones: poses refused or lost)."""

Log = Callable[[Severity, str], None]
"""Called with (severity, text) for each event worth a log line."""
SubscriberCounts = Callable[[], tuple[int, int, int]]
"""Matched subscriptions of (commands, tcp_pose, ~/controller_state)."""


class LatencyHistogram:
    """Answer latencies (s) in 0.1 ms bins up to 1 s: p50 / p99 / max without storing them."""

    BIN_S = 1e-4
    BINS = 10_000

    def __init__(self) -> None:
        """Start empty."""
        self.counts = np.zeros(self.BINS + 1, dtype=np.int64)
        self.total = 0
        self.max_s = 0.0

    def add(self, latency_s: float) -> None:
        """Count one latency, s (negative ones, clock skew, count as 0)."""
        self.counts[min(max(int(latency_s / self.BIN_S), 0), self.BINS)] += 1
        self.total += 1
        self.max_s = max(self.max_s, latency_s)

    def percentile(self, fraction: float) -> float:
        """The latency (s, upper edge of its bin) below which ``fraction`` of them lie."""
        if not self.total:
            return math.nan
        k = int(np.searchsorted(np.cumsum(self.counts), fraction * self.total))
        return (k + 1) * self.BIN_S


@dataclass(frozen=True)
class DesiredInput:
    """The desired input one answer's law took: enough to recompute its desired pose exactly.

    The law's desired pose is the pose of sample ``stamp_ns`` carried ``carry_s`` to second
    order along the twist of sample ``twist_stamp_ns`` and the rate ``twist_rate`` (see
    :meth:`~ur10_controller.pose_controller.PoseController.update`), so a reader of the bag
    checks each answer against the samples it recorded, with no guess about which was used.

    Attributes:
        stamp_ns: the stamp of the desired sample used (0: the law did not run, or used none).
        carry_s: s that sample was carried to the joint state's stamp (holding:
            desired_timeout, the hold's carry).
        twist: (6,) the feed-forward twist the law took, ``[v; w]`` m/s and rad/s, base axes
            (zero while holding).
        twist_stamp_ns: the stamp of the sample whose twist was carried: ``stamp_ns`` once
            that sample's own twist had come, else the newest one before it (0: a zero twist
            of no sample).
        twist_rate: (6,) the twist's rate of change used in the carry, m/s^2 and rad/s^2.
        twist_rate_from_ns: the stamp of the sample the rate was estimated against (0: no
            rate, ``twist_rate`` is zero).
    """

    stamp_ns: int = 0
    carry_s: float = 0.0
    twist: NDArray[np.float64] = field(default_factory=lambda: _ZERO6)
    twist_stamp_ns: int = 0
    twist_rate: NDArray[np.float64] = field(default_factory=lambda: _ZERO6)
    twist_rate_from_ns: int = 0


NO_DESIRED_INPUT = DesiredInput()
"""The desired input of an answer whose law used no desired sample."""


@dataclass(frozen=True)
class Answer:
    """What to publish for one cycle.

    Attributes:
        stamp_ns: the stamp of the joint state it answers (ns); the watchdog's: the last one.
        output: the law's output; ``output.q_dot`` is the command (rad/s, model order).
        answers_joint_state: False for the watchdog's command (it answers no joint state).
        decoded: the joint state was valid (its stamp can be trusted for a latency).
        publish_tcp_pose: tcp_pose is due at this stamp (state_publish_rate).
        report_now: the status became worse than the last one reported, or than the cycle
            before (a warning seen between two reports is not hidden by an earlier one):
            publish /diagnostics now.
        desired: the desired input the law took (:class:`DesiredInput`), for
            ~/controller_state, published with every answer.
        publish_lockstep_answer: lockstep: send the answer (stamp + command) on
            lockstep_answer, after the command.
        measure_latency: real time and a valid stamp: count the stamp-to-sent latency.
    """

    stamp_ns: int
    output: ControlOutput
    answers_joint_state: bool = True
    decoded: bool = True
    publish_tcp_pose: bool = False
    report_now: bool = False
    desired: DesiredInput = NO_DESIRED_INPUT
    publish_lockstep_answer: bool = False
    measure_latency: bool = False


@dataclass(frozen=True)
class ParameterChange:
    """The outcome of a request to change live parameters (all of them, or none).

    Attributes:
        successful: the values are in force (or nothing changed).
        reason: why it was refused (empty when successful).
        changed: name -> new value of each parameter the request changed.
    """

    successful: bool
    reason: str = ''
    changed: dict[str, Any] = field(default_factory=dict)

    def describe(self) -> str:
        """One log line: what changed, or why nothing did."""
        if not self.successful:
            return f'parameter change refused: {self.reason}'
        return 'parameters changed: ' + ', '.join(
            f'{k} = {np.asarray(v).tolist()}' for k, v in self.changed.items())


@dataclass
class _JointState:
    stamp_ns: int
    q: NDArray[np.float64] | None  # None: invalid, ``error`` says why
    q_dot: NDArray[np.float64] | None
    error: str


class ControllerRuntime:
    """Every decision of controller_node, on stamps and arrays (see the module docstring).

    Args:
        settings: the validated node settings.
        subscriber_counts: the outputs' matched subscriptions (read until
            ``wait_for_subscribers`` is met once).
        log: receives the log lines (severity, text).
        now_ns: the node's clock at start, ns.
    """

    def __init__(self, settings: ControllerSettings, subscriber_counts: SubscriberCounts,
                 log: Log, now_ns: int) -> None:
        """Build the pose controller; the watchdog's first gap counts from ``now_ns``."""
        self.settings = settings
        self.controller = PoseController(settings.law, settings.desired_timeout)
        self._subscriber_counts = subscriber_counts
        self._log = log
        self._outputs_ready = settings.wait_for_subscribers == 0
        self._state_period_ns = (int(round(NS / settings.state_publish_rate))
                                 if settings.state_publish_rate > 0.0 else -1)
        self._last_state_ns = -(2 ** 62)
        self._epoch_ns: int | None = None
        self._pending_twists: dict[int, NDArray[np.float64]] = {}
        self._planner_alive = True       # lockstep: the planner has been sending samples
        self._newest_pair_ns = -1        # stamp of the newest complete pose + twist pair
        self._pending: _JointState | None = None  # lockstep: waiting for its sample
        self._pending_since_ns = 0
        self.lockstep_releases = 0
        """Lockstep: joint states answered after lockstep_wait without their sample."""
        self.prev_js_stamp_ns = 0
        """Stamp (ns) of the last valid joint state answered."""
        self._last_js_ns = now_ns
        self._watchdog_fired = False
        self.counts = {s: 0 for s in CycleStatus}
        """Cycles per status."""
        self.cycles = 0
        """Joint states answered."""
        self.latency = LatencyHistogram()
        """Joint-state stamp to command sent, s (the node adds them: real time only)."""
        self.last: ControlOutput = zero_output(CycleStatus.NO_DESIRED, 'no joint states yet')
        self._last_reported_severity = Severity.OK
        self.writer_conflict = ''
        """Why the loop's topics have a writer too many ('' : they do not); while set, every
        answer is a zero command (set by the node from :mod:`ur10_ros.writers`)."""
        self.writer_conflicts = 0
        """Writer conflicts that started."""

    @property
    def lockstep(self) -> bool:
        """Deterministic mode: times are the stamps, joint states wait for their sample."""
        return self.settings.lockstep

    @property
    def joint_state_queue_depth(self) -> int:
        """Joint states the subscription queues: 1 in real time, 10 in lockstep.

        A controller that fell behind answers the newest joint state, never a backlog; in
        lockstep every joint state is answered in order (the sim waits for each answer).
        """
        return 10 if self.lockstep else 1

    @property
    def watchdog_period_s(self) -> float:
        """Seconds between watchdog checks: joint_state_timeout, at most 50 ms."""
        return min(self.settings.joint_state_timeout, 0.05)

    @property
    def release_poll_period_s(self) -> float:
        """Lockstep: s between checks for a joint state that waited lockstep_wait."""
        return min(0.05, self.settings.lockstep_wait / 4)

    def reconfigure(self, config: ControllerConfig) -> None:
        """Use the law's new gains and limits from the next joint state (the ramp is kept)."""
        self.controller.reconfigure(config)

    def set_live_parameters(self, in_force: Mapping[str, Any],
                            requested: Mapping[str, Any]) -> ParameterChange:
        """Apply a change of the law's live parameters, all or none, validated as at start.

        Args:
            in_force: name -> value of every live parameter now (what ROS holds).
            requested: name -> value of the request; names that are not live are left out
                (ROS refuses a read-only parameter before this is asked).

        Returns:
            The change: refused (with the reason; the values in force stay) or applied from
            the next joint state; a request that changes no value succeeds and does nothing.
        """
        values = {name: in_force[name] for name in CONTROLLER_PARAMETERS.live_names}
        values.update((k, v) for k, v in requested.items() if k in values)
        changed = {k: v for k, v in values.items()
                   if not np.array_equal(np.asarray(v), np.asarray(in_force[k]))}
        if not changed:
            return ParameterChange(True)
        try:
            parsed = {k: CONTROLLER_PARAMETERS[k].parse(
                v if isinstance(v, (int, float)) else list(v)) for k, v in values.items()}
            self.reconfigure(law_config(parsed, self.controller.config.model))
        except (ControllerError, KinematicsError, TypeError, ValueError) as err:
            return ParameterChange(False, str(err))
        return ParameterChange(True, changed=changed)

    def status_stamp_ns(self, now_ns: int) -> int:
        """ns, the stamp of a /diagnostics status: ``now_ns`` (the node's clock).

        In lockstep, once a joint state was answered: that one's stamp, since the node's
        clock (/clock) may lag the stamps when the loop runs faster than real time.
        """
        if self.lockstep and self.prev_js_stamp_ns:
            return self.prev_js_stamp_ns
        return now_ns

    def seconds(self, stamp_ns: int) -> float:
        """A stamp (ns) as s since the epoch (the whole second before the first stamp)."""
        if self._epoch_ns is None:
            self._epoch_ns = stamp_ns - stamp_ns % NS
        return (stamp_ns - self._epoch_ns) * 1e-9

    def _ns(self, seconds: float | None) -> int:
        """The stamp (ns) of a time on :meth:`seconds`' scale (None or no epoch yet: 0)."""
        if seconds is None or self._epoch_ns is None:
            return 0
        return self._epoch_ns + int(round(seconds * 1e9))

    def set_writer_conflict(self, reason: str) -> None:
        """A second writer on a loop topic (``reason`` names it), or none any more ('').

        While it holds, every joint state is answered with a zero command (status
        WRITER_CONFLICT, ERROR): with two commanders, or commands computed from another
        arm's joint states or another planner's poses, no command of this one can be
        trusted. The acceleration ramp starts again from rest when it ends.
        """
        if reason and not self.writer_conflict:
            self.writer_conflicts += 1
        self.writer_conflict = reason

    # --- desired input ---------------------------------------------------------------------

    def refuse_desired(self, topic: str, reason: str) -> list[Answer]:
        """Refuse a desired sample that cannot be used (logged); the previous one stays."""
        self._log(_ERROR, f'refused {topic}: {reason}')
        return []

    def wrong_frame(self, frame_id: str) -> str:
        """Why a desired sample in ``frame_id`` cannot be used ('' : it can).

        The law takes poses and twists in its own frame (frame_id with tf_prefix); one in
        another frame (the other base frame, another arm's) would be tracked as if it were
        in this one, so it is refused. An empty frame_id means the controller's.
        """
        own = self.settings.frame_id
        if not frame_id or frame_id == own:
            return ''
        return (f'in frame {frame_id!r}, expected {own!r} (frame_id with tf_prefix '
                f'{self.settings.tf_prefix!r}); give planner_node and controller_node the same '
                'frame_id and tf_prefix')

    def on_desired_pose_fields(self, stamp_ns: int, position: NDArray[np.float64],
                               quaternion_xyzw: NDArray[np.float64],
                               now_ns: int, frame_id: str = '') -> list[Answer]:
        """Take a desired pose as a message carries it: position (m) and quaternion.

        ``now_ns`` is the node's clock (ns), ``frame_id`` the message's ('' = the controller's
        frame). A pose with NaN / inf,
        a quaternion that is not unit (beyond 1e-3) or another frame is refused.
        """
        wrong = self.wrong_frame(frame_id)
        if wrong:
            return self.refuse_desired('desired_pose', wrong)
        try:
            T = pose_from_position_and_orientation(position, quaternion_xyzw, prefix='pose ')
        except KinematicsError as err:
            return self.refuse_desired('desired_pose', str(err))
        return self.on_desired_pose(stamp_ns, T, now_ns)

    def on_desired_twist_fields(self, stamp_ns: int, twist: NDArray[np.float64],
                                frame_id: str = '') -> list[Answer]:
        """Take a desired twist [v; w] (m/s, rad/s) as a message carries it.

        Refused unless finite and in the controller's frame (``frame_id`` '' = its own).
        """
        wrong = self.wrong_frame(frame_id)
        if wrong:
            return self.refuse_desired('desired_twist', wrong)
        if not np.all(np.isfinite(twist)):
            return self.refuse_desired('desired_twist',
                                       f'twist is not finite: {np.asarray(twist).tolist()}')
        return self.on_desired_twist(stamp_ns, twist)

    def on_desired_pose(self, stamp_ns: int, T_base_des: NDArray[np.float64],
                        now_ns: int) -> list[Answer]:
        """Take a desired pose (base frame); returns the answers it releases (lockstep).

        ``now_ns`` is the node's clock, ns.

        Until the twist of its stamp arrives, the newest twist is kept with it (the desired
        twist changes smoothly); a twist that came first is attached at once.
        """
        stamp = self.seconds(stamp_ns)
        twist = self._pending_twists.pop(stamp_ns, None)
        try:
            self.controller.set_desired(stamp if self.lockstep else now_ns / NS, T_base_des,
                                        twist, stamp=stamp, twist_pending=twist is None)
        except KinematicsError as err:
            return self.refuse_desired('desired_pose', str(err))
        # Poses come in order: a twist still waiting for an older pose will not get it.
        for old in [k for k in self._pending_twists if k < stamp_ns]:
            del self._pending_twists[old]
        return self._pair_complete(stamp_ns) if twist is not None else []

    def on_desired_twist(self, stamp_ns: int, twist: NDArray[np.float64]) -> list[Answer]:
        """Take a desired twist [v; w] (m/s, rad/s, base axes); returns released answers.

        It belongs to the pose of its stamp, wherever that is in the buffer: pose and twist
        are two topics, so either may come first and a twist may come after the next pose.
        """
        if self.controller.attach_twist(twist, self.seconds(stamp_ns)):
            return self._pair_complete(stamp_ns)
        self._pending_twists[stamp_ns] = twist
        while len(self._pending_twists) > PENDING_TWISTS:
            del self._pending_twists[min(self._pending_twists)]
        return []

    def _pair_complete(self, stamp_ns: int) -> list[Answer]:
        # Pairs complete in stamp order (each topic is delivered in order): every sample up
        # to this one has its pose and its twist.
        self._newest_pair_ns = max(self._newest_pair_ns, stamp_ns)
        self._planner_alive = True
        if self._pending is not None and stamp_ns > self._pending.stamp_ns:
            pending, self._pending = self._pending, None
            return [self._answer(pending, None, None)]
        return []

    # --- joint states ----------------------------------------------------------------------

    def on_joint_state(self, stamp_ns: int, q: NDArray[np.float64] | None,
                       q_dot: NDArray[np.float64] | None, now_ns: int, sent_ns: int | None,
                       monotonic_ns: int, error: str = '') -> list[Answer]:
        """Answer one joint state, or (lockstep) hold it until its desired sample comes.

        Args:
            stamp_ns: its header stamp, ns.
            q: (6,) joint positions, rad, model order; None when it was invalid.
            q_dot: (6,) measured joint velocities, rad/s (None: not given).
            now_ns: ns, the node's clock.
            sent_ns: ns, monotonic wall time the command goes out (ignored in lockstep, where
                the ramp counts on the stamps only, for a deterministic run).
            monotonic_ns: ns, monotonic wall time now (the lockstep wait counts on it).
            error: why it was invalid (when ``q`` is None).

        Returns:
            The answers to publish, in order: none while it waits (lockstep), one, or two
            (a superseded waiting joint state is answered as it is, then this one waits).
        """
        self._last_js_ns = now_ns
        self._watchdog_fired = False
        if self.lockstep:
            sent_ns = None
        js = _JointState(stamp_ns, q, q_dot, error)
        if self.lockstep and (not self.controller.has_desired
                              or (self._planner_alive and self._newest_pair_ns <= stamp_ns)):
            # Wait for a complete sample stamped after this joint state (the planner sends
            # each one at least a step early, and pairs complete in order: the one in force
            # is then complete too), unless the planner seems gone; with no desired pose at
            # all yet (start, restart), wait at every joint state: sim time then advances by
            # at most a step per lockstep_wait until the planner is matched.
            answers = [self._answer(self._pending, None, None)] if self._pending else []
            self._pending, self._pending_since_ns = js, monotonic_ns
            return answers
        return [self._answer(js, now_ns, sent_ns)]

    def release_if_waited(self, monotonic_ns: int) -> list[Answer]:
        """Lockstep: answer a joint state that waited lockstep_wait for its sample.

        The wait counts on the monotonic clock (``monotonic_ns``, ns).

        The planner may have finished, stalled or not be matched yet; the run then depends on
        timing, so each release is counted and logged, and (once a desired pose exists) the
        next joint states no longer wait until a new sample comes. Keep lockstep_wait below
        sim_node's lockstep_timeout, so that a missing planner costs a release here and never
        a sim step without an answer, which would break the equality with the offline run.
        """
        pending = self._pending
        waited_s = (monotonic_ns - self._pending_since_ns) / NS
        if pending is None or waited_s < self.settings.lockstep_wait:
            return []
        self._pending = None
        self.lockstep_releases += 1
        if self.controller.has_desired:
            self._planner_alive = False
        self._log(_WARN, 'lockstep: no desired sample within lockstep_wait (planner done, stalled '
                     'or not matched yet): answering with the last one')
        return [self._answer(pending, None, None)]

    def _answer(self, js: _JointState, now_ns: int | None, sent_ns: int | None) -> Answer:
        """The command for one joint state (lockstep: now is its stamp, nothing sent)."""
        sent = None if sent_ns is None else sent_ns / NS
        if js.q is None:
            # No stamp to trust: the stop counts at the last valid joint state's time.
            out = zero_output(CycleStatus.INPUT_INVALID, f'invalid joint_states: {js.error}')
            self.controller.stopped(self._last_valid_time(), sent)
            return self._finish(Answer(js.stamp_ns, out, decoded=False))
        self.prev_js_stamp_ns = js.stamp_ns
        stamp = self.seconds(js.stamp_ns)
        if self.lockstep or now_ns is None:
            now, age = stamp, 0.0
        else:
            now, age = now_ns / NS, (now_ns - js.stamp_ns) / NS
        max_age = self.settings.max_joint_state_age
        if self.writer_conflict:
            out = zero_output(CycleStatus.WRITER_CONFLICT, self.writer_conflict)
            self.controller.stopped(stamp, sent)
        elif not self._outputs_ready and not self._subscribers_ready():
            out = zero_output(CycleStatus.NO_DESIRED, self._waiting_message())
            self.controller.stopped(stamp, sent)
        elif not self.lockstep and max_age > 0.0 and age > max_age:
            out = zero_output(CycleStatus.INPUT_STALE, f'joint_states stamp is {age:.3f} s old '
                                                       f'(max_joint_state_age {max_age} s)')
            self.controller.stopped(stamp, sent)
        else:
            out = self.controller.update(now, js.q, stamp, js.q_dot, t_sent=sent)
        desired = NO_DESIRED_INPUT
        used = self.controller.used
        if out.T_base_tool is not None and used is not None and used.stamp is not None:
            desired = DesiredInput(self._ns(used.stamp), self.controller.used_carry,
                                   self.controller.used_twist, self._ns(used.twist_stamp),
                                   used.accel, self._ns(used.accel_from))
        tcp_due = False
        if out.T_base_tool is not None and self._state_period_ns > 0 and not (
                0 <= js.stamp_ns - self._last_state_ns < self._state_period_ns):
            self._last_state_ns = js.stamp_ns
            tcp_due = True
        return self._finish(Answer(js.stamp_ns, out, publish_tcp_pose=tcp_due,
                                   desired=desired))

    def _last_valid_time(self) -> float:
        return self.seconds(self.prev_js_stamp_ns) if self._epoch_ns is not None else -math.inf

    def _subscribers_ready(self) -> bool:
        """True (and latched) once the outputs have wait_for_subscribers subscribers."""
        need = self.settings.wait_for_subscribers
        n_cmd, n_tcp, n_err = self._subscriber_counts()
        if n_cmd >= need and min(n_tcp, n_err) >= need - 1:
            self._outputs_ready = True
            self._log(_OK, f'{n_cmd} subscribers of commands, {n_tcp} of tcp_pose, {n_err} of '
                         'controller_state: controlling')
        return self._outputs_ready

    def _waiting_message(self) -> str:
        need = self.settings.wait_for_subscribers
        n_cmd, n_tcp, n_err = self._subscriber_counts()
        return (f'waiting for subscribers (wait_for_subscribers {need}): commands {n_cmd}/'
                f'{need}, tcp_pose {n_tcp}/{need - 1}, controller_state {n_err}/{need - 1}')

    def on_watchdog(self, now_ns: int, sent_ns: int) -> Answer | None:
        """A zero command when no joint state came for joint_state_timeout (once per gap).

        ``now_ns`` is the node's clock, ``sent_ns`` the monotonic time the stop goes out (ns).

        Not in lockstep: the lockstep sim waits for every answer and stops on its own after
        command_timeout of sim time, so no arm runs on an old command there.
        """
        timeout = self.settings.joint_state_timeout
        quiet_s = (now_ns - self._last_js_ns) / NS
        if self.lockstep or self._watchdog_fired or quiet_s <= timeout:
            return None
        self._watchdog_fired = True
        out = zero_output(CycleStatus.INPUT_STALE, f'no joint_states for {timeout} s')
        self.controller.stopped(self._last_valid_time(), sent_ns / NS)
        return self._finish(Answer(self.prev_js_stamp_ns, out, answers_joint_state=False))

    def _finish(self, answer: Answer) -> Answer:
        """Count the answer, log a new message, and decide what else goes out with it."""
        out = answer.output
        if answer.answers_joint_state:
            self.cycles += 1
        self.counts[out.status] += 1
        previous, self.last = self.last, out
        if out.message and out.message != previous.message:
            self._log(max(SEVERITY[out.status], Severity.WARN),
                      f'{out.status.value}: {out.message} -> zero velocity')
        js = answer.answers_joint_state
        return replace(
            answer, report_now=SEVERITY[out.status] > min(self._last_reported_severity,
                                                          SEVERITY[previous.status]),
            publish_lockstep_answer=js and self.lockstep,
            measure_latency=js and answer.decoded and not self.lockstep)

    # --- status ----------------------------------------------------------------------------

    def status(self, now_ns: int) -> Status:
        """The /diagnostics status, now reported (``now_ns``: the node's clock, ns)."""
        out = self.last
        severity = SEVERITY[out.status]
        message = out.message or out.status.value
        if self.writer_conflict:  # also while no joint state comes to be answered
            severity = _ERROR
            message = f'{CycleStatus.WRITER_CONFLICT.value}: {self.writer_conflict}'
        self._last_reported_severity = severity
        values: dict[str, object] = {
            'status': out.status.value, 'model': self.controller.config.model.name,
            'tf_prefix': self.settings.tf_prefix,
            'cycles': self.cycles, 'position_error_m': float(np.linalg.norm(out.ep)),
            'orientation_error': float(np.linalg.norm(out.eo)), 'sigma_min': out.sigma_min,
            'damping': out.damping, 'velocity_scale_applied': out.scale}
        values.update({f'cycles_{s.value}': n for s, n in self.counts.items() if n})
        if self.writer_conflicts:
            values['writer_conflicts'] = self.writer_conflicts
        if self.lockstep:
            values['lockstep_releases'] = self.lockstep_releases
        if self.latency.total:
            values['answer_latency_p50_ms'] = self.latency.percentile(0.5) * 1e3
            values['answer_latency_p99_ms'] = self.latency.percentile(0.99) * 1e3
            values['answer_latency_max_ms'] = self.latency.max_s * 1e3
        return Status(self.status_stamp_ns(now_ns), severity, message, values)

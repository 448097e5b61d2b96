"""The simulator's decisions without ROS: what to integrate, what to publish, and when.

:class:`SimRuntime` holds everything sim_node decides: which commands it takes (6 finite
values, else the arm stops), how far to integrate in real time, the skipping of missed
periods after a stall, the lockstep step (with the command of the answer to the latest joint
state, or on lockstep_timeout without one), when /clock is due, and the /diagnostics values.
Its methods take stamps (int ns) and arrays and return what to publish; the node owns the
thread, the lock and the publishers, so unit tests drive every rule here without rclpy.

The arm itself is :class:`~ur10_kinematics.simulator.KinematicSimulator`'s: it clamps each
command to the speed limits, stops a joint at its position limit, and stops the arm once the
command is older than ``command_timeout`` (0.1 s, as ur_robot_driver's
``robot_receive_timeout``), in real time and in sim time alike. The rules this class adds:
a refused command stops the arm (:meth:`SimRuntime.on_command`); real time integrates the
whole elapsed time (:meth:`SimRuntime.real_time_step`) and skips missed periods after a stall
(:func:`next_deadline`); a second writer of the commands stops the arm and every command is
ignored until it has gone (:meth:`SimRuntime.set_writer_conflict`); lockstep steps one period
per answer (:meth:`SimRuntime.lockstep_step`, with sim time starting at
:data:`LOCKSTEP_START_NS` and /clock due every :data:`CLOCK_PERIOD_NS`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ur10_kinematics.errors import KinematicsError
from ur10_kinematics.simulator import KinematicSimulator, StepReport
from ur10_ros.status import Severity, Status
from ur10_ros.writers import CONFLICT_STATUS
from ur10_sim.config import SimSettings

LOCKSTEP_START_NS = 1_000_000_000
"""Sim time of the first lockstep joint state: 1 s (0 means 'unset' to some ROS tools)."""
CLOCK_PERIOD_NS = 10_000_000
"""Lockstep: /clock is published each time sim time crosses a multiple of 10 ms."""
UNCOMMANDED_WAIT_S = 0.2
"""Lockstep: wall seconds between offers of the same joint state while nobody commands."""

_OK, _WARN, _ERROR = Severity.OK, Severity.WARN, Severity.ERROR
Log = Callable[[Severity, str], None]
"""Called with (severity, text) for each event worth a log line."""


@dataclass(frozen=True)
class JointSample:
    """A joint state to publish: stamp (ns), positions (rad) and velocities (rad/s)."""

    stamp_ns: int
    q: list[float]
    q_dot: list[float]


def next_deadline(deadline_ns: int, now_ns: int, period_ns: int,
                  stepped_ns: int | None = None) -> tuple[int, int, int]:
    """The real-time loop's next deadline on absolute times (ns, monotonic clock).

    Args:
        deadline_ns: the deadline just passed.
        now_ns: now.
        period_ns: the loop period.
        stepped_ns: when the last state was taken (None: unknown).

    Returns:
        ``(sleep_ns, deadline_ns, missed)``: how long to sleep (>= 0), the new deadline, and
        the whole periods skipped. After a stall of whole periods the state of now is
        published once and the grid is kept: a burst of stale states would only cost a late
        loop more. When the stall came while sleeping, the state taken on waking (less than a
        period ago) was that one: the grid then goes on a period after it.
    """
    deadline_ns += period_ns
    delay = deadline_ns - now_ns
    if delay > 0:
        return delay, deadline_ns, 0
    missed = -delay // period_ns if delay < -period_ns else 0
    if missed and stepped_ns is not None and now_ns - stepped_ns < period_ns:
        return stepped_ns + period_ns - now_ns, stepped_ns + period_ns, missed
    return 0, deadline_ns + missed * period_ns, missed


class SimRuntime:
    """Every decision of sim_node, on stamps and arrays (see the module docstring).

    Args:
        config: the validated settings.
        log: receives the log lines (severity, text).
    """

    def __init__(self, config: SimSettings, log: Log) -> None:
        """Start at ``config.q_start``, at rest, with no command."""
        self.config = config
        self.sim = KinematicSimulator.from_joint_positions(config.q_start, config.model,
                                                           config.command_timeout)
        self._log = log
        self.period_ns = int(round(1e9 / config.rate_hz))
        """Integration and joint_states period, ns."""
        self.refused = 0
        self.accepted = 0
        self.published = 0
        self.timeouts = 0
        self.velocity_clamps = 0
        self.position_clamps = 0
        self.missed_ticks = 0
        self.lockstep_timeouts = 0
        self.last_refusal = ''
        self._was_timed_out = True
        self._last_ns: int | None = None
        self.sim_ns = LOCKSTEP_START_NS
        """Lockstep: sim time of the latest joint state, ns."""
        self._answered_ns = -1
        self._answer_command: NDArray[np.float64] | None = None
        self._held: tuple[str, ...] = ()  # joints the last step stopped at a position limit
        self._held_mask = np.zeros(6, dtype=bool)  # the same, as a mask (model order)
        self.writer_conflict = ''
        """Why the commands have a writer too many ('' : they do not); while set, the arm
        stands still and every command is ignored."""
        self.writer_conflicts = 0
        self.ignored = 0

    def joint_state(self, stamp_ns: int) -> JointSample:
        """The joint state of now, stamped ``stamp_ns``, counted as published."""
        self.published += 1
        return JointSample(stamp_ns, self.sim.q.tolist(), self.sim.q_dot.tolist())

    # --- commands --------------------------------------------------------------------------

    def _command_s(self, now_ns: int) -> float:
        """s, the time a command counts from: sim time in lockstep, else ``now_ns``."""
        return (self.sim_ns if self.config.lockstep else now_ns) * 1e-9

    def set_writer_conflict(self, reason: str, now_ns: int) -> None:
        """A second publisher of the commands (``reason`` names them), or none any more ('').

        From ``now_ns`` (the node's clock, ns; sim time in lockstep) the arm stands still and
        every command is ignored until the conflict ends: two commanders' commands mixed are
        nobody's. A real
        driver does not do this (ur_robot_driver takes whatever arrives); the controller
        stops commanding as well
        (:meth:`ur10_controller.runtime.ControllerRuntime.set_writer_conflict`).
        """
        if reason and not self.writer_conflict:
            self.writer_conflicts += 1
            self.sim.set_command(np.zeros(6), self._command_s(now_ns))
        self.writer_conflict = reason

    def on_command(self, values: ArrayLike | None, now_ns: int, error: str = '') -> bool:
        """Take a velocity command (rad/s, model order) received at ``now_ns``.

        ``now_ns`` is the node's clock (ns); in lockstep the command counts from sim time.

        A command that is not 6 finite values (or that could not be decoded: ``values`` None
        and ``error`` saying why) is refused, counted and logged, and stops the arm: a sender
        that emits garbage is not trusted.

        Returns:
            True when it was accepted (never while two writers publish commands).
        """
        if self.writer_conflict:
            self.ignored += 1
            return False
        t = self._command_s(now_ns)
        try:
            if values is None:
                raise KinematicsError(error)
            self.sim.set_command(values, t)
            self.accepted += 1
            return True
        except KinematicsError as err:
            self.refused += 1
            self.last_refusal = str(err)
            self.sim.set_command(np.zeros(6), t)
            self._log(_ERROR, f'refused command (arm stopped): {err}')
            return False

    # --- real time -------------------------------------------------------------------------

    def real_time_step(self, now_ns: int) -> JointSample:
        """Integrate up to ``now_ns`` (system clock, ns) and return the state to publish.

        The whole elapsed time is integrated, as a real arm keeps moving while this process
        is delayed; the command timeout still stops it (the core splits the step there). A
        clock that stepped back integrates nothing; the stamps follow it.
        """
        if self._last_ns is not None and now_ns > self._last_ns:
            self._record(self.sim.step(self._last_ns * 1e-9, (now_ns - self._last_ns) * 1e-9))
        self._last_ns = now_ns
        return self.joint_state(now_ns)

    # --- lockstep --------------------------------------------------------------------------

    def on_answer(self, stamp_ns: int, command: ArrayLike | None = None) -> None:
        """Lockstep: the controller answered the joint state of ``stamp_ns`` (ns).

        ``command`` (rad/s, model order) is the answer's command: the step runs with it,
        whatever order the commands topic and the answer arrive in. None: the command in
        force.

        Raises:
            InvalidInputError: the command is not 6 finite values (the answer is ignored).
        """
        checked = None if command is None else self.sim.validate_command(command).copy()
        if self.writer_conflict:
            checked = np.zeros(6)  # the step runs on, the arm standing still
        self._answered_ns = int(stamp_ns)
        self._answer_command = checked

    def on_answer_by_name(self, stamp_ns: int, names: Sequence[str],
                          velocity: ArrayLike) -> bool:
        """Lockstep: take an answer as lockstep_answer carries it: velocities by joint name.

        Args:
            stamp_ns: the stamp of the joint state it answers, ns.
            names: joint names, in message order (any order; extra joints are ignored).
            velocity: the command, rad/s, in the order of ``names``.

        Returns:
            True when taken; an answer without a finite velocity for each joint of the
            model is ignored and logged (the step waits for a valid one or times out).
        """
        joint_names = self.config.model.joint_names
        index = {n: i for i, n in enumerate(names)}
        v = np.asarray(velocity, dtype=float).ravel()
        try:
            if len(v) != len(names) or not all(n in index for n in joint_names):
                raise KinematicsError(f'an answer needs a velocity for each joint of '
                                      f'{list(joint_names)}, got {list(names)} '
                                      f'with {len(v)} velocities')
            self.on_answer(stamp_ns, v[[index[n] for n in joint_names]])
        except KinematicsError as err:
            self.refuse_answer(str(err))
            return False
        return True

    def refuse_answer(self, reason: str) -> None:
        """Lockstep: ignore an answer that cannot be used (logged)."""
        self._log(_ERROR, f'ignoring lockstep_answer: {reason}')

    def status_stamp_ns(self, now_ns: int) -> int:
        """ns, the stamp of a /diagnostics status: sim time in lockstep, else ``now_ns``."""
        return self.sim_ns if self.config.lockstep else now_ns

    @property
    def answered(self) -> bool:
        """Lockstep: the latest joint state has its answer."""
        return self._answered_ns == self.sim_ns

    def lockstep_wait_s(self) -> float:
        """Lockstep: wall seconds to wait for the answer before :meth:`lockstep_step`."""
        return self.config.lockstep_timeout if self.accepted else UNCOMMANDED_WAIT_S

    def lockstep_step(self) -> tuple[JointSample, bool]:
        """Lockstep: one step after the wait for the answer (it came, or the wait ended).

        While nobody has commanded yet, time stands still and the same state is offered
        again (every :data:`UNCOMMANDED_WAIT_S` wall seconds). Without the answer within
        lockstep_timeout, the step runs on (counted, logged) with the command in force, which
        then stops the arm after command_timeout of sim time as in real time: a stalled
        controller cannot stop the sim forever. Such a step breaks the equality with the
        offline simulation, so lockstep_timeout (5 s by default) is kept long, above the
        controller's lockstep_wait.

        Returns:
            The joint state to publish, and whether /clock is due (sim time crossed a 10 ms
            boundary).
        """
        if not self.answered and not self.accepted:
            return self.joint_state(self.sim_ns), False
        if not self.answered:
            self.lockstep_timeouts += 1
            self._log(_WARN, f'lockstep: no command for {self.config.lockstep_timeout} s; '
                         'stepping without one')
        elif self._answer_command is not None:
            self.sim.set_command(self._answer_command, self.sim_ns * 1e-9)
        self._answer_command = None
        self._record(self.sim.step(self.sim_ns * 1e-9, self.period_ns * 1e-9))
        previous, self.sim_ns = self.sim_ns, self.sim_ns + self.period_ns
        clock_due = self.sim_ns // CLOCK_PERIOD_NS != previous // CLOCK_PERIOD_NS
        return self.joint_state(self.sim_ns), clock_due

    # --- status ----------------------------------------------------------------------------

    def _record(self, report: StepReport) -> None:
        """Count and log what a step reports."""
        if report.timed_out and not self._was_timed_out and self.accepted:
            self.timeouts += 1
            self._log(_WARN, 'no command for command_timeout: arm stopped')
        self._was_timed_out = report.timed_out
        if report.velocity_clamped.any():
            self.velocity_clamps += 1
        clamped = report.position_clamped
        if clamped.any():
            self.position_clamps += 1
        elif not self._held:
            return  # the usual step: nothing at a limit, before or now
        if np.array_equal(clamped, self._held_mask):
            return  # the same joints as the step before (names are made on a change only)
        self._held_mask = clamped.copy()
        held = self._joints_at_limit(clamped)
        # The joints first: the node's log keeps one line per text before ':' a second.
        if held:
            self._log(_WARN, f'{", ".join(held)}: held at its position limit')
        else:
            self._log(_OK, f'{", ".join(self._held)}: no longer pushed into its position limit')
        self._held = held

    def _joints_at_limit(self, clamped: NDArray[np.bool_]) -> tuple[str, ...]:
        """'name (lower|upper limit q rad)' of each joint in ``clamped`` (model order)."""
        model, q = self.config.model, self.sim.q
        names = model.joint_names
        out = []
        for i in np.flatnonzero(clamped):
            upper = q[i] >= 0.5 * (model.lower_limits[i] + model.upper_limits[i])
            limit = model.upper_limits[i] if upper else model.lower_limits[i]
            out.append(f'{names[i]} ({"upper" if upper else "lower"} limit '
                       f'{limit:.4f} rad)')
        return tuple(out)

    def status(self, now_ns: int) -> Status:
        """The /diagnostics status now (``now_ns``: the node's clock, see status_stamp_ns).

        ERROR while two writers publish commands or once a command was refused; WARN while a
        joint is held at its position limit (named, with the limit, in the message and in
        ``joints_at_limit``), because an arm pinned there is short of its goal while every
        command is valid, and once any limit was reached; OK otherwise.
        """
        severity, message = _OK, 'running'
        if self.writer_conflict:
            severity, message = _ERROR, f'{CONFLICT_STATUS} (arm stopped): {self.writer_conflict}'
        elif self.refused:
            severity, message = _ERROR, f'{self.refused} command(s) refused: {self.last_refusal}'
        elif self._held:
            # A joint pinned at its limit leaves the tool short of the goal while every
            # command is valid: the status names it while the command pushes it there.
            severity, message = _WARN, f'held at its position limit: {", ".join(self._held)}'
        elif self.position_clamps or self.velocity_clamps:
            severity, message = _WARN, 'limits reached (see values)'
        elif self._was_timed_out:
            message = 'no recent command: holding still'
        values: dict[str, object] = {
            'cycles': self.published,  # joint_states published
            'rate_hz': 1e9 / self.period_ns,
            'commands_accepted': self.accepted, 'commands_refused': self.refused,
            'commands_ignored': self.ignored, 'writer_conflicts': self.writer_conflicts,
            'command_timeouts': self.timeouts, 'velocity_clamp_steps': self.velocity_clamps,
            'position_clamp_steps': self.position_clamps, 'model': self.config.model.name,
            'tf_prefix': self.config.tf_prefix, 'joints_at_limit': list(self._held),
            'q': np.round(self.sim.q, 6).tolist(),
        }
        if self.config.lockstep:
            values['lockstep_sim_time_s'] = self.sim_ns * 1e-9
            values['lockstep_timeouts'] = self.lockstep_timeouts
        else:
            values['missed_ticks'] = self.missed_ticks
        return Status(self.status_stamp_ns(now_ns), severity, message, values)

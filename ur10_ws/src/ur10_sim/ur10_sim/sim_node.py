"""sim_node: a kinematic UR10 that stands in for ur_robot_driver.

Data flow: subscribes ``forward_velocity_controller/commands`` (std_msgs/Float64MultiArray,
six joint velocities in rad/s, joint order of the model: the interface of ur_robot_driver's
forward_velocity_controller), integrates them with :class:`KinematicSimulator` and publishes
``joint_states`` (sensor_msgs/JointState: names, positions, velocities, stamp) at ``rate_hz``.
Status on ``/diagnostics`` once a second.

The loop runs in a thread of its own that sleeps to absolute deadlines on the monotonic
clock, so the rate does not depend on the executor (an rclpy timer skips a period whenever a
callback starts late). When the process was stalled for whole periods, it publishes the
state of now once and skips the periods it missed (counted as ``missed_ticks`` on
/diagnostics): never a burst of stale states. Messages are
published and taken as CDR bytes (:mod:`ur10_ros.wire`); the command subscription
keeps only the newest command, as a velocity interface does.

Parameters: :data:`ur10_sim.config.SIM_PARAMETERS` (types, defaults, units, ranges; generated
reference in docs/parameters.md, defaults in config/sim_node.yaml), all read once at start.
In lockstep the node publishes ``/clock`` (sim time, starting at 1 s, every 10 ms of sim time)
and advances one step only when the answer to the latest joint_states has arrived
(controller_node in lockstep sends each answer on ``lockstep_answer``: a
sensor_msgs/JointState stamped with the joint state it answers whose velocity is the command;
the step runs with that command, whatever order the two topics arrive in), or after
``lockstep_timeout`` wall seconds without one (which breaks the exact equality with the
offline simulation). The other nodes run with ``use_sim_time:=true``; the graph then runs as
fast as it can.

Refused commands (not 6 values, NaN or inf, bytes that are no Float64MultiArray) are logged
(throttled), counted on /diagnostics, and stop the arm (the velocity becomes zero): a sender
that emits garbage is not trusted.

In a composed process (``ur10_bringup`` loop_container) the controller's commands and answers
come by direct calls (:meth:`SimNode.on_command_bytes`, :meth:`SimNode.on_lockstep_answer`)
instead of subscriptions, and every joint state is handed to ``joint_state_sinks`` right after
it is published, in the loop thread.
"""

from __future__ import annotations

from collections.abc import Callable
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ur10_kinematics.errors import KinematicsError
from ur10_kinematics.simulator import KinematicSimulator, StepReport
from ur10_ros.node import (
    ConfigurationError,
    declare_schema,
    diagnostic_array,
    ERROR,
    loop_publisher_qos,
    OK,
    run_node,
    WARN,
)
from ur10_ros.wire import decode_float64_array, decode_joint_state, JointStateEncoder
from ur10_sim.config import build_sim_config, SIM_PARAMETERS

CLOCK_PERIOD_NS = 10_000_000
"""ns of sim time between two /clock messages in lockstep: the nodes' timers and the
recorder's log times need no finer clock, and each /clock costs every node a callback."""


class SimNode(Node):
    """Kinematic simulator node (see the module docstring)."""

    def __init__(self, local_commands: bool = False, start: bool = True) -> None:
        """Declare the parameters, build the simulator and start the loop thread.

        Args:
            local_commands: True in a composed process: commands and lockstep answers come
                by direct calls, not by subscriptions.
            start: start the loop thread now; False leaves it to :meth:`start` (a composed
                process connects the sinks first).

        Raises:
            ConfigurationError: a parameter is invalid (the node refuses to start).
        """
        super().__init__('sim_node')
        try:
            cfg = build_sim_config(declare_schema(self, SIM_PARAMETERS))
            self._sim = KinematicSimulator.from_joint_positions(cfg.q_start, cfg.model,
                                                                cfg.command_timeout)
        except (ValueError, KinematicsError) as err:
            raise ConfigurationError(str(err)) from err
        model, rate = cfg.model, cfg.rate_hz
        self._frame_id, self._hardware_id = cfg.frame_id, cfg.hardware_id
        self._diag_name = f'{self.get_fully_qualified_name()}: simulator'
        self._lockstep, self._lockstep_timeout = cfg.lockstep, cfg.lockstep_timeout
        self._model = model
        self._period_ns = int(round(1e9 / rate))
        self._encoder = JointStateEncoder(model.joint_names, self._frame_id)
        self.joint_state_sinks: list[Callable[[bytes], None]] = []
        """Called with each joint state's bytes right after it is published (composition)."""
        self._refused = 0
        self._accepted = 0
        self._published = 0
        self._timeouts = 0
        self._velocity_clamps = 0
        self._position_clamps = 0
        self._missed_ticks = 0
        self._last_refusal = ''
        self._was_timed_out = True
        # The loop thread steps the simulator; command callbacks (executor thread or direct
        # calls) only store the command. Both hold this lock.
        self._cond = threading.Condition()
        self._stop = threading.Event()
        # Published reliable with a deep history: a KEEP_LAST writer drops what a lagging
        # reader (the recorder) has not taken yet (see PUBLISHER_HISTORY_DEPTH). Commands are
        # taken newest first: a late sim applies the newest command, never a backlog.
        pub_qos = loop_publisher_qos(self._lockstep)
        self._js_pub = self.create_publisher(JointState, 'joint_states', pub_qos)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        if not local_commands:
            self.create_subscription(
                Float64MultiArray, 'forward_velocity_controller/commands',
                self.on_command_bytes,
                QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE), raw=True)
        self.create_timer(1.0, self._publish_diagnostics)
        if self._lockstep:
            # Sim time starts at 1 s (0 means 'unset' to some ROS tools) and advances by
            # exactly one period per step, in integer nanoseconds.
            self._clock_pub = self.create_publisher(Clock, '/clock', 10)
            if not local_commands:
                # controller_node (lockstep) sends each answer here, stamped with the joint
                # state it answers: only the answer to the latest joint state advances the sim.
                self.create_subscription(JointState, 'lockstep_answer', self._on_answer_bytes,
                                         QoSProfile(depth=10,
                                                    reliability=ReliabilityPolicy.RELIABLE),
                                         raw=True)
            self._answered_ns = -1
            self._answer_command: np.ndarray | None = None
            self._sim_ns = 1_000_000_000
            self._lockstep_timeouts = 0
            target = self._run_lockstep
        else:
            target = self._run_real_time
        mode = ' lockstep (publishes /clock)' if self._lockstep else ''
        self.get_logger().info(
            f'model {model.name}, {rate:g} Hz{mode}, start q = '
            f'{np.round(self._sim.q, 6).tolist()} rad')
        self._thread = threading.Thread(target=self._run, args=(target,), name='sim_loop',
                                        daemon=True)
        if start:
            self._thread.start()

    def start(self) -> None:
        """Start the loop thread (once; the constructor does it unless told not to)."""
        if not self._thread.is_alive():
            self._thread.start()

    # --- the loop thread --------------------------------------------------------------------

    def _run(self, target: Callable[[], None]) -> None:
        try:
            target()
        except Exception as err:  # noqa: BLE001 - reported, and the node stops
            if self.context.ok() and not self._stop.is_set():
                self.get_logger().fatal(f'simulation loop failed: {err!r}')
                self.exit_code = 1
                self.finished = True

    def _run_real_time(self) -> None:
        """Step at rate_hz on absolute deadlines (monotonic clock) until the node stops."""
        period = self._period_ns * 1e-9
        self._last_ns = self._now_ns()
        self._publish_joint_states(self._last_ns)
        deadline = time.monotonic()
        while not self._stop.is_set():
            deadline += period
            delay = deadline - time.monotonic()
            if delay > 0.0:
                time.sleep(delay)
            elif delay < -period:
                # Whole periods missed (the process was stalled): skip them, publish the
                # state of now once, and keep the grid. A burst of stale states would only
                # cost the loop more work when it is already late.
                missed = int(-delay // period)
                self._missed_ticks += missed
                deadline += missed * period
            now_ns = self._now_ns()
            with self._cond:
                dt = (now_ns - self._last_ns) * 1e-9
                if dt > 0.0:
                    # The whole elapsed time is integrated, as a real arm keeps moving while
                    # this process is delayed; the command timeout still stops it (the core
                    # splits the step there).
                    self._record(self._sim.step(self._last_ns * 1e-9, dt))
                # (A system clock that stepped back: no integration, the stamps follow it.)
                self._last_ns = now_ns
            self._publish_joint_states(now_ns)

    def _run_lockstep(self) -> None:
        """Publish, wait for the answer (or lockstep_timeout), step one period; repeat."""
        self._publish_joint_states(self._sim_ns)
        self._publish_clock()
        while not self._stop.is_set():
            with self._cond:
                answered = self._cond.wait_for(
                    lambda: self._stop.is_set() or self._answered_ns == self._sim_ns,
                    timeout=0.2 if not self._accepted else self._lockstep_timeout)
                if self._stop.is_set():
                    return
                if not answered and not self._accepted:
                    # Nobody is commanding yet: offer the same state again, time stands still.
                    pass
                else:
                    if not answered:
                        self._lockstep_timeouts += 1
                        self.get_logger().warning(
                            f'lockstep: no command for {self._lockstep_timeout} s; stepping '
                            'without one', throttle_duration_sec=5.0)
                    elif self._answer_command is not None:
                        # The step runs with the answer's own command (the commands topic
                        # may deliver it before or after the answer).
                        self._sim.set_command(self._answer_command, self._sim_ns * 1e-9)
                    self._answer_command = None
                    self._record(self._sim.step(self._sim_ns * 1e-9, self._period_ns * 1e-9))
                    previous = self._sim_ns
                    self._sim_ns += self._period_ns
                    if self._sim_ns // CLOCK_PERIOD_NS != previous // CLOCK_PERIOD_NS:
                        self._publish_clock()
                stamp = self._sim_ns
            self._publish_joint_states(stamp)

    def _now_ns(self) -> int:
        return int(self.get_clock().now().nanoseconds)

    def _publish_clock(self) -> None:
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = divmod(self._sim_ns, 1_000_000_000)
        self._clock_pub.publish(clock)

    def _publish_joint_states(self, stamp_ns: int) -> None:
        with self._cond:
            data = self._encoder.encode(stamp_ns, self._sim.q.tolist(),
                                        self._sim.q_dot.tolist())
        self._js_pub.publish(data)
        self._published += 1
        for sink in self.joint_state_sinks:
            sink(data)

    @property
    def model_name(self) -> str:
        """The joint convention (DH preset) of the published angles."""
        return self._model.name

    # --- inputs -------------------------------------------------------------------------------

    def on_command_bytes(self, data: bytes) -> None:
        """Take a serialized Float64MultiArray: the velocity command, rad/s, model order.

        A command that is not 6 finite values is refused, counted and logged, and stops the
        arm. Thread-safe (executor thread or a composed controller's loop).
        """
        try:
            values = decode_float64_array(data)
        except KinematicsError as err:
            values, error = None, err
        with self._cond:
            now = self._sim_ns * 1e-9 if self._lockstep else self._now_ns() * 1e-9
            try:
                if values is None:
                    raise error
                self._sim.set_command(values, now)
                self._accepted += 1
            except KinematicsError as err:
                self._refused += 1
                self._last_refusal = str(err)
                self._sim.set_command(np.zeros(6), now)
                self.get_logger().error(f'refused command (arm stopped): {err}',
                                        throttle_duration_sec=1.0)

    def on_lockstep_answer(self, stamp_ns: int, command: np.ndarray | None = None) -> None:
        """Lockstep: the controller answered the joint state of ``stamp_ns`` (ns).

        ``command`` (rad/s, model order) is the answer's command: the step runs with it.
        None: with the command in force (the newest one received).

        Raises:
            InvalidInputError: the command is not 6 finite values (the answer is ignored).
        """
        checked = None if command is None else self._sim.validate_command(command).copy()
        with self._cond:
            self._answered_ns = int(stamp_ns)
            self._answer_command = checked
            self._cond.notify_all()

    def _on_answer_bytes(self, data: bytes) -> None:
        try:
            # The answer's stamp and its command (velocity, by joint name; no positions).
            msg = decode_joint_state(data)
            index = {n: i for i, n in enumerate(msg.name)}
            if len(msg.velocity) != len(msg.name) or not all(
                    n in index for n in self._model.joint_names):
                raise KinematicsError(f'an answer needs a velocity for each joint of '
                                      f'{list(self._model.joint_names)}, got {list(msg.name)} '
                                      f'with {len(msg.velocity)} velocities')
            command = msg.velocity[[index[n] for n in self._model.joint_names]]
            self.on_lockstep_answer(msg.stamp_ns, command)
        except KinematicsError as err:
            self.get_logger().error(f'ignoring lockstep_answer: {err}',
                                    throttle_duration_sec=1.0)

    # --- status -------------------------------------------------------------------------------

    def _record(self, report: StepReport) -> None:
        """Count and log what the step reports."""
        if report.timed_out and not self._was_timed_out and self._accepted:
            self._timeouts += 1
            self.get_logger().warning('no command for command_timeout: arm stopped')
        self._was_timed_out = report.timed_out
        if report.velocity_clamped.any():
            self._velocity_clamps += 1
        if report.position_clamped.any():
            self._position_clamps += 1
            self.get_logger().warning('joint position limit reached', throttle_duration_sec=1.0)

    def _publish_diagnostics(self) -> None:
        level, message = OK, 'running'
        if self._refused:
            level, message = ERROR, f'{self._refused} command(s) refused: {self._last_refusal}'
        elif self._position_clamps or self._velocity_clamps:
            level, message = WARN, 'limits reached (see values)'
        elif self._was_timed_out:
            message = 'no recent command: holding still'
        with self._cond:
            q = np.round(self._sim.q, 6).tolist()
            sim_ns = self._sim_ns if self._lockstep else 0
        values = {
            'cycles': self._published,  # joint_states published
            'rate_hz': 1e9 / self._period_ns,
            'commands_accepted': self._accepted, 'commands_refused': self._refused,
            'command_timeouts': self._timeouts, 'velocity_clamp_steps': self._velocity_clamps,
            'position_clamp_steps': self._position_clamps, 'model': self._model.name,
            'q': q,
        }
        if self._lockstep:
            values['lockstep_sim_time_s'] = sim_ns * 1e-9
            values['lockstep_timeouts'] = self._lockstep_timeouts
        else:
            values['missed_ticks'] = self._missed_ticks
        stamp = (Time(nanoseconds=sim_ns, clock_type=ClockType.ROS_TIME).to_msg()
                 if self._lockstep else self.get_clock().now().to_msg())
        self._diag_pub.publish(diagnostic_array(stamp, self._diag_name, level, message,
                                                values, hardware_id=self._hardware_id))

    def destroy_node(self) -> None:
        """Stop the loop thread, then destroy the node."""
        self._stop.set()
        with self._cond:
            self._cond.notify_all()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            # The loop may be waiting for this executor's thread: give it the join time.
            self._thread.join(timeout=2.0)
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Run sim_node until SIGINT / SIGTERM; return the exit code."""
    return run_node(SimNode, args)


if __name__ == '__main__':
    raise SystemExit(main())

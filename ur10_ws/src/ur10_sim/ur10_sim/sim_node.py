"""sim_node: a kinematic UR10 that stands in for ur_robot_driver.

Data flow: subscribes ``forward_velocity_controller/commands`` (std_msgs/Float64MultiArray,
six joint velocities in rad/s, joint order of the model: the interface of ur_robot_driver's
forward_velocity_controller), integrates them and publishes ``joint_states``
(sensor_msgs/JointState: names, positions, velocities, stamp) at ``rate_hz``. Status on
``/diagnostics`` once a second (``'<node>: simulator'``). Every decision (which commands it
takes, the command timeout and limits, the skip after a stall, the lockstep step, the
/diagnostics values) is :class:`ur10_sim.runtime.SimRuntime`'s, whose docstring states the
rules; this module declares the parameters, owns the loop thread and the publishers.

The loop runs in a thread of its own that sleeps to absolute deadlines on the monotonic
clock (:func:`ur10_sim.runtime.next_deadline`), so the rate does not depend on the executor
(an rclpy timer skips a period whenever a callback starts late). Messages are published and
taken as CDR bytes (:mod:`ur10_ros.wire`); the command subscription keeps only the newest
command (reliable, depth 1), as a velocity interface does, and ``joint_states`` is published
reliable with the deep history of :func:`ur10_ros.ros_node.loop_publisher_qos`.

Parameters: :data:`ur10_sim.config.SIM_PARAMETERS` (types, defaults, units, ranges; generated
reference in docs/parameters.md, defaults in config/sim_node.yaml), all read once at start;
the start pose is resolved by :func:`ur10_sim.config.build_sim_settings`. In lockstep the node
publishes ``/clock`` and subscribes ``lockstep_answer`` (sensor_msgs/JointState from
controller_node, stamped with the joint state it answers, velocity = the command); the other
nodes run with ``use_sim_time:=true`` and the graph runs as fast as it can.

The publishers of the commands are counted by :class:`ur10_ros.writers.WriterGuard` (one
allowed: the controller); while there are more, the status is repeated every
:data:`ur10_ros.writers.CONFLICT_REPORT_PERIOD_S`, so that a controller restarted after a
SIGKILL, which cannot see its dead predecessor, learns that its commands are ignored. A real
driver does not check this; the stand-in does, so that the graph's tests see a second
commander stop the arm.

In a composed process (``ur10_bringup`` loop_container) the controller's commands and answers
come by direct calls (:meth:`SimNode.on_command_bytes`, :meth:`SimNode.on_lockstep_answer`)
instead of subscriptions, and every joint state is handed to ``joint_state_sinks`` right after
it is published, in the loop thread.
"""

from __future__ import annotations

from collections.abc import Callable
import threading
import time

import numpy as np
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ur10_kinematics.errors import KinematicsError
from ur10_ros import ros_node
from ur10_ros.ros_node import ConfigurationError, RuntimeNode
from ur10_ros.topics import CLOCK, COMMANDS, JOINT_STATES, LOCKSTEP_ANSWER
from ur10_ros.wire import decode_float64_array, decode_joint_state, JointStateEncoder
from ur10_ros.writers import CONFLICT_REPORT_PERIOD_S, WriterGuard
from ur10_sim.config import build_sim_settings, SIM_PARAMETERS
from ur10_sim.runtime import JointSample, next_deadline, SimRuntime

STATUS_PERIOD_NS = 1_000_000_000
"""ns of wall time between the /diagnostics statuses."""


class SimNode(RuntimeNode):
    """Kinematic simulator node (see the module docstring)."""

    def __init__(self, local_commands: bool = False) -> None:
        """Declare the parameters and build the simulator; :meth:`start_loop` starts it.

        Args:
            local_commands: True in a composed process: commands and lockstep answers come
                by direct calls, not by subscriptions.

        Raises:
            ConfigurationError: a parameter is invalid (the node refuses to start).
        """
        super().__init__('sim_node')
        try:
            cfg = build_sim_settings(ros_node.declare_schema(self, SIM_PARAMETERS))
            self.runtime = SimRuntime(cfg, self.runtime_log)
            """Every decision of the node (:class:`SimRuntime`); call it under ``_cond``."""
        except (ValueError, KinematicsError) as err:
            raise ConfigurationError(str(err)) from err
        self._lockstep = cfg.lockstep
        self.start_status('simulator', cfg.hardware_id)
        self._encoder = JointStateEncoder(cfg.model.joint_names, cfg.frame_id)
        self.joint_state_sinks: list[Callable[[bytes], None]] = []
        """Called with each joint state's bytes right after it is published (composition)."""
        # The loop thread steps the simulator; command callbacks (executor thread or direct
        # calls) only store the command. Both hold this lock.
        self._cond = threading.Condition()
        self._stop = threading.Event()
        # Published reliable with a deep history: a KEEP_LAST writer drops what a lagging
        # reader (the recorder) has not taken yet (see PUBLISHER_HISTORY_DEPTH). Commands are
        # taken newest first: a late sim applies the newest command, never a backlog.
        pub_qos = ros_node.loop_publisher_qos(self._lockstep)
        self._js_pub = self.create_publisher(JointState, JOINT_STATES, pub_qos)
        if not local_commands:
            self.create_subscription(
                Float64MultiArray, COMMANDS, self.on_command_bytes,
                QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE), raw=True)
        # In lockstep the loop thread publishes the status (see _status_if_due); in real time a
        # timer does, so that no /diagnostics send can hold up a joint state.
        self._status_due_ns = 0
        if not self._lockstep:
            self.create_timer(STATUS_PERIOD_NS * 1e-9, self._publish_diagnostics)
        self.writers = WriterGuard(self, {COMMANDS: 1}, cfg.writer_clear_time, self._on_writers)
        """Counts the publishers of the commands (one: the controller)."""
        # While the commands have two writers the status is repeated ten times a second: a
        # controller restarted meanwhile learns from it that its commands are ignored.
        self.create_timer(CONFLICT_REPORT_PERIOD_S, self._repeat_conflict_status)
        if self._lockstep:
            self._clock_pub = self.create_publisher(Clock, CLOCK, 10)
            if not local_commands:
                # controller_node (lockstep) sends each answer here, stamped with the joint
                # state it answers: only the answer to the latest joint state advances the sim.
                self.create_subscription(JointState, LOCKSTEP_ANSWER, self._on_answer_bytes,
                                         QoSProfile(depth=10,
                                                    reliability=ReliabilityPolicy.RELIABLE),
                                         raw=True)
            target = self._run_lockstep
        else:
            target = self._run_real_time
        mode = ' lockstep (publishes /clock)' if self._lockstep else ''
        self.get_logger().info(
            f'model {cfg.model.name}, {cfg.rate_hz:g} Hz{mode}, start q = '
            f'{np.round(self.runtime.sim.q, 6).tolist()} rad')
        self._thread = threading.Thread(target=self._run, args=(target,), name='sim_loop',
                                        daemon=True)

    def start_loop(self) -> None:
        """Start the loop thread (once).

        :func:`ur10_ros.ros_node.run_nodes` calls it once the process is set up (executor,
        frozen start-up objects), so that no set-up work holds the GIL while the loop runs.
        """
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
        ros_node.raise_thread_priority()
        period_ns = self.runtime.period_ns
        with self._cond:
            sample = self.runtime.real_time_step(self._now_ns())
        self._publish_joint_states(sample)
        deadline_ns = stepped_ns = time.monotonic_ns()
        while not self._stop.is_set():
            delay_ns, deadline_ns, missed = next_deadline(deadline_ns, time.monotonic_ns(),
                                                          period_ns, stepped_ns)
            if delay_ns > 0:
                time.sleep(delay_ns / 1e9)
            stepped_ns = time.monotonic_ns()
            with self._cond:
                self.runtime.missed_ticks += missed
                sample = self.runtime.real_time_step(self._now_ns())
            self._publish_joint_states(sample)

    def _run_lockstep(self) -> None:
        """Publish, wait for the answer (or lockstep_timeout), step one period; repeat."""
        with self._cond:
            sample = self.runtime.joint_state(self.runtime.sim_ns)
        self._publish_joint_states(sample)
        self._publish_clock(sample.stamp_ns)
        while not self._stop.is_set():
            with self._cond:
                self._cond.wait_for(lambda: self._stop.is_set() or self.runtime.answered,
                                    timeout=self.runtime.lockstep_wait_s())
                if self._stop.is_set():
                    return
                sample, clock_due = self.runtime.lockstep_step()
            if clock_due:
                self._publish_clock(sample.stamp_ns)
            self._publish_joint_states(sample)
            self._status_if_due()

    def _status_if_due(self) -> None:
        """Lockstep: publish the /diagnostics status when STATUS_PERIOD_NS (wall time) has passed.

        In lockstep the loop thread publishes it, not an executor timer: in a composed lockstep
        graph the loop runs flat out and starves the executor's timers, so a timer could let a
        whole run pass without a status (and its bag without the model the sim reports).
        """
        now_ns = time.monotonic_ns()
        if now_ns >= self._status_due_ns:
            self._status_due_ns = now_ns + STATUS_PERIOD_NS
            self._publish_diagnostics()

    def _now_ns(self) -> int:
        return int(self.get_clock().now().nanoseconds)

    def _publish_clock(self, sim_ns: int) -> None:
        self._clock_pub.publish(Clock(clock=ros_node.stamp_from_ns(sim_ns)))

    def _publish_joint_states(self, sample: JointSample) -> None:
        data = self._encoder.encode(sample.stamp_ns, sample.q, sample.q_dot)
        self._js_pub.publish(data)
        for sink in self.joint_state_sinks:
            sink(data)

    @property
    def model_name(self) -> str:
        """The joint convention (DH preset) of the published angles."""
        return self.runtime.config.model.name

    # --- inputs -------------------------------------------------------------------------------

    def on_command_bytes(self, data: bytes) -> None:
        """Take a serialized Float64MultiArray: the velocity command, rad/s, model order.

        A command that is not 6 finite values is refused, counted and logged, and stops the
        arm. Thread-safe (executor thread or a composed controller's loop).
        """
        try:
            values, error = decode_float64_array(data), ''
        except KinematicsError as err:
            values, error = None, str(err)
        with self._cond:
            # The clock is read only where the runtime counts on it (lockstep: sim time).
            now_ns = 0 if self._lockstep else self._now_ns()
            self.runtime.on_command(values, now_ns, error)

    def on_lockstep_answer(self, stamp_ns: int, command: np.ndarray | None = None) -> None:
        """Lockstep: the controller answered the joint state of ``stamp_ns`` (ns).

        ``command`` (rad/s, model order) is the answer's command: the step runs with it.
        None: with the command in force (the newest one received).

        Raises:
            InvalidInputError: the command is not 6 finite values (the answer is ignored).
        """
        with self._cond:
            self.runtime.on_answer(stamp_ns, command)
            self._cond.notify_all()

    def _on_answer_bytes(self, data: bytes) -> None:
        try:
            msg = decode_joint_state(data)
        except KinematicsError as err:
            with self._cond:
                self.runtime.refuse_answer(str(err))
            return
        with self._cond:
            if self.runtime.on_answer_by_name(msg.stamp_ns, msg.name, msg.velocity):
                self._cond.notify_all()

    # --- status -------------------------------------------------------------------------------

    def _on_writers(self, blocked: bool, reason: str, line: tuple[int, str]) -> None:
        """A second commander appeared (the arm stops) or has been gone long enough."""
        with self._cond:
            now_ns = 0 if self._lockstep else self._now_ns()
            self.runtime.set_writer_conflict(reason if blocked else '', now_ns)
        ros_node.log_line(self.get_logger(), *line)
        self._publish_diagnostics()

    def _repeat_conflict_status(self) -> None:
        if self.runtime.writer_conflict:
            self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        with self._cond:
            status = self.runtime.status(self._now_ns())
        self.publish_status(status)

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
    return ros_node.run_node(SimNode, args)


if __name__ == '__main__':
    raise SystemExit(main())

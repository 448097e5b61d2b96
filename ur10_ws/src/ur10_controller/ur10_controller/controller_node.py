"""controller_node: the eq 52 pose controller between the planner and the arm (or sim_node).

Data flow: every ``joint_states`` message it takes (sensor_msgs/JointState, joints mapped by
name) produces exactly one command on ``forward_velocity_controller/commands``
(std_msgs/Float64MultiArray: six joint velocities, rad/s, in the order shoulder_pan_joint ...
wrist_3_joint, what ur_robot_driver's forward_velocity_controller accepts), computed from the
``desired_pose`` (PoseStamped) and ``desired_twist`` (TwistStamped, base axes) samples. With
every command it publishes ``~/controller_state`` (ur10_msgs/ControllerState: the joint state
answered, the desired sample used and how far it was carried, ep / eo, the command, which
limits acted, the status), in the commands' order, so that a reader joins each command with
its inputs without guessing (the planner's goal checks, the analysis, the tests). It also
publishes ``tcp_pose``
(PoseStamped, the actual tool pose from forward kinematics) at ``state_publish_rate`` and a
status on ``/diagnostics`` (twice a second, and at once when the status becomes worse).

The loop's budget: the joint-state subscription keeps only the newest message in real time
(its depth is :attr:`ur10_controller.runtime.ControllerRuntime.joint_state_queue_depth`), the
outputs are published reliable with the deep history of
:func:`ur10_ros.ros_node.loop_publisher_qos`, and the loop's messages are taken and published
as CDR bytes (:mod:`ur10_ros.wire`).

Every decision is :class:`ur10_controller.runtime.ControllerRuntime`'s, whose docstring
states the rules (the gates on a joint state: invalid, writer conflict, waiting for
subscribers, too old; the watchdog; the lockstep wait; refused desired samples), and the
pose control itself :class:`ur10_controller.pose_controller.PoseController`'s (the desired
sample carried to each stamp, missing and stale desired input, the acceleration ramp). This
module declares the parameters, decodes the messages, calls the runtime under one lock and
publishes what it returns. The publishers of the commands, of ``joint_states`` and of the
desired stream are counted by :class:`ur10_ros.writers.WriterGuard`; the node also follows
another node's report of two writers of its commands on /diagnostics
(:class:`ur10_ros.writers.PeerReports`), since a node restarted after a SIGKILL cannot see
the dead predecessor that the others still count.

Parameters: :data:`ur10_controller.parameters.CONTROLLER_PARAMETERS` (generated reference in
docs/parameters.md, defaults in config/controller_node.yaml). Invalid values refuse to start
with exit code 2. The live ones can be changed with ``ros2 param set`` while running
(:meth:`ur10_controller.runtime.ControllerRuntime.set_live_parameters`). In lockstep each
answer is also sent on ``lockstep_answer`` (sensor_msgs/JointState: the joint state's stamp,
velocity = the command) right after the command, and sim_node steps with it
(:meth:`ur10_sim.runtime.SimRuntime.on_answer`).
"""

from __future__ import annotations

from collections.abc import Callable
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ur10_controller.parameters import build_controller_settings, CONTROLLER_PARAMETERS
from ur10_controller.runtime import Answer, ControllerRuntime
from ur10_kinematics import KinematicsError
from ur10_kinematics.rotations import quaternion_from_rotation_unchecked
from ur10_msgs.msg import ControllerState
from ur10_ros import ros_node
from ur10_ros.ros_node import ConfigurationError, RuntimeNode
from ur10_ros.topics import (
    COMMANDS,
    CONTROLLER_STATE_PRIVATE,
    DESIRED_POSE,
    DESIRED_TWIST,
    DIAGNOSTICS,
    JOINT_STATES,
    LOCKSTEP_ANSWER,
    TCP_POSE,
)
from ur10_ros.wire import (
    ControllerStateEncoder,
    decode_pose_stamped,
    decode_twist_stamped,
    encode_float64_array,
    encode_joint_state,
    encode_pose_stamped,
    JointStateDecoder,
    peek_stamp,
)
from ur10_ros.writers import PeerReports, WriterGuard

_NAN3 = [float('nan')] * 3
_NAN7 = [float('nan')] * 7


class ControllerNode(RuntimeNode):
    """Event-driven eq 52 controller (see the module docstring)."""

    def __init__(self, local_inputs: bool = False) -> None:
        """Declare the parameters, build the controller, create the topics.

        Args:
            local_inputs: True in a composed process: joint states and desired samples come
                by direct calls (:meth:`on_joint_state_bytes`, :meth:`on_desired_bytes`),
                not by subscriptions.

        Raises:
            ConfigurationError: a parameter is invalid (the node refuses to start).
        """
        super().__init__('controller_node')
        self._system_clock = not self.get_parameter('use_sim_time').value
        try:
            values = ros_node.declare_schema(self, CONTROLLER_PARAMETERS)
            settings = build_controller_settings(values)
        except ValueError as err:
            raise ConfigurationError(str(err)) from err
        self._lockstep = settings.lockstep
        self._frame_id = settings.frame_id
        self.start_status('eq 52 pose control', settings.hardware_id)
        self._joint_names = tuple(settings.law.model.joint_names)
        self._decoder = JointStateDecoder(self._joint_names)
        self._state_encoder = ControllerStateEncoder(self._frame_id)
        self.command_sinks: list[Callable[[bytes], None]] = []
        """Called with each command's bytes right after it is published (composition)."""
        self.answer_sinks: list[Callable[[int, np.ndarray], None]] = []
        """Lockstep: called with the stamp (ns) of each answered joint state and its command
        (rad/s), after the command (composition)."""
        # Published reliable with a deep history: a KEEP_LAST writer drops what a lagging
        # reader (the recorder) has not taken yet (see PUBLISHER_HISTORY_DEPTH).
        pub_qos = ros_node.loop_publisher_qos(self._lockstep)
        self._cmd_pub = self.create_publisher(
            Float64MultiArray, COMMANDS, pub_qos)
        self._tcp_pub = self.create_publisher(PoseStamped, TCP_POSE, pub_qos)
        self._state_pub = self.create_publisher(ControllerState, CONTROLLER_STATE_PRIVATE,
                                                pub_qos)
        self.runtime = ControllerRuntime(settings, self._subscriber_counts, self.runtime_log,
                                         self._now_ns())
        """Every decision of the node (:class:`ControllerRuntime`); call it under the lock."""
        if not local_inputs:
            self.create_subscription(
                JointState, JOINT_STATES, self.on_joint_state_bytes,
                QoSProfile(depth=self.runtime.joint_state_queue_depth,
                           reliability=ReliabilityPolicy.RELIABLE), raw=True)
            desired_qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
            self.create_subscription(PoseStamped, DESIRED_POSE, self._on_pose_bytes,
                                     desired_qos, raw=True)
            self.create_subscription(TwistStamped, DESIRED_TWIST, self._on_twist_bytes,
                                     desired_qos, raw=True)
        self._lock = threading.RLock()
        if self._lockstep:
            self._answer_pub = self.create_publisher(
                JointState, LOCKSTEP_ANSWER,
                QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.create_timer(self.runtime.watchdog_period_s, self._watchdog)
        self.create_timer(0.5, self._publish_diagnostics)
        if self._lockstep:
            # The release of a waiting joint state runs in a thread of its own: this node's
            # timers run on sim time, which stands still while a joint state waits here, and
            # rclpy's EventsExecutor takes neither steady-clock timers nor guard conditions.
            threading.Thread(target=self._lockstep_release_loop, daemon=True).start()
        law = settings.law
        self.get_logger().info(
            f'model {law.model.name}, Kp = {np.diag(law.Kp).tolist()}, '
            f'Ko = {np.diag(law.Ko).tolist()} (diagonals), desired_timeout '
            f'{settings.desired_timeout} s')
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.writers = WriterGuard(
            self, {COMMANDS: 1, JOINT_STATES: 1, DESIRED_POSE: 1, DESIRED_TWIST: 1},
            values['writer_clear_time'], self._on_writers)
        """Counts the publishers of the loop's topics (one each: the sim, the planner, us)."""
        self._own_conflict = ''
        self.peer_reports = PeerReports(self._cmd_pub.topic_name, self._status_name)
        """Conflicts on the commands that other nodes (the sim) report on /diagnostics."""
        self.create_subscription(DiagnosticArray, DIAGNOSTICS, self._on_diagnostics, 50)

    @property
    def model_name(self) -> str:
        """The joint convention (DH preset) it reads joint_states in."""
        return self.runtime.controller.config.model.name

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Apply live changes of the law's parameters (the runtime decides, all or none).

        A refused request changes nothing and says why (``ros2 param set`` prints it). Every
        other parameter is read-only (rclpy refuses it first).
        """
        in_force = {name: self.get_parameter(name).value
                    for name in CONTROLLER_PARAMETERS.live_names}
        with self._lock:
            change = self.runtime.set_live_parameters(
                in_force, {p.name: p.value for p in params})
        if change.changed or not change.successful:
            ros_node.log_line(self.get_logger(), 0 if change.successful else 1,
                              change.describe())
        return SetParametersResult(successful=change.successful, reason=change.reason)

    def _now_ns(self) -> int:
        """ns, on the node's clock (sim time with use_sim_time, else the system clock)."""
        if self._system_clock:
            return time.time_ns()  # what the ROS clock reads without sim time, 20x cheaper
        return int(self.get_clock().now().nanoseconds)

    # --- desired input -------------------------------------------------------------------

    def _take_pose(self, data: bytes) -> list[Answer]:
        """Decode a serialized desired_pose and hand it to the runtime (under the lock)."""
        try:
            stamp_ns, frame, position, quaternion = decode_pose_stamped(data)
        except KinematicsError as err:
            return self.runtime.refuse_desired(DESIRED_POSE, str(err))
        return self.runtime.on_desired_pose_fields(stamp_ns, position, quaternion,
                                                   self._now_ns(), frame)

    def _take_twist(self, data: bytes) -> list[Answer]:
        """Decode a serialized desired_twist and hand it to the runtime (under the lock)."""
        try:
            stamp_ns, frame, twist = decode_twist_stamped(data)
        except KinematicsError as err:
            return self.runtime.refuse_desired(DESIRED_TWIST, str(err))
        return self.runtime.on_desired_twist_fields(stamp_ns, twist, frame)

    def _on_pose_bytes(self, data: bytes) -> None:
        with self._lock:
            self._publish(self._take_pose(data))

    def _on_twist_bytes(self, data: bytes) -> None:
        with self._lock:
            self._publish(self._take_twist(data))

    def on_desired_bytes(self, pose: bytes, twist: bytes) -> None:
        """Take one desired sample (serialized PoseStamped and TwistStamped of one stamp).

        The direct path of a composed process: the same checks as the subscriptions, and
        both halves under one lock (no joint state is answered between them).
        """
        with self._lock:
            self._publish(self._take_pose(pose))
            self._publish(self._take_twist(twist))

    def _lockstep_release_loop(self) -> None:
        """Answer a joint state whose desired sample did not come within lockstep_wait.

        A thread of its own: this node's timers run on sim time, which stands still while a
        joint state waits here, and rclpy's EventsExecutor takes neither steady-clock timers
        nor guard conditions.
        """
        period = self.runtime.release_poll_period_s
        while self.context.ok():
            time.sleep(period)
            with self._lock:
                self._publish(self.runtime.release_if_waited(time.monotonic_ns()))

    # --- joint states ----------------------------------------------------------------------

    def on_joint_state_bytes(self, data: bytes) -> None:
        """Answer one serialized sensor_msgs/JointState with a command (thread-safe).

        The subscription's callback, and the direct path of a composed process.
        """
        try:
            stamp_ns, q, q_dot, _ = self._decoder.decode(data)
            error = ''
        except KinematicsError as err:
            stamp_ns, q, q_dot, error = peek_stamp(data), None, None, str(err)
        with self._lock:
            # When the command goes out, on the wall's monotonic clock (the arm takes the
            # newest command when it arrives, whatever the ROS clock says).
            monotonic_ns = time.monotonic_ns()
            self._publish(self.runtime.on_joint_state(
                stamp_ns, q, q_dot, self._now_ns(), monotonic_ns, monotonic_ns, error))

    def _publish(self, answers: list[Answer]) -> None:
        """Publish the command and its controller_state (and lockstep answer, tcp_pose) of each."""
        for answer in answers:
            out, stamp_ns = answer.output, answer.stamp_ns
            data = encode_float64_array(out.q_dot)
            self._cmd_pub.publish(data)
            for sink in self.command_sinks:
                sink(data)
            if answer.report_now:
                self._publish_diagnostics()
            if answer.publish_lockstep_answer:
                self._answer_pub.publish(encode_joint_state(stamp_ns, self._joint_names, (),
                                                            out.q_dot))
                for answered in self.answer_sinks:
                    answered(stamp_ns, out.q_dot)
            if answer.measure_latency:
                self.runtime.latency.add(time.time() - stamp_ns * 1e-9)
            self._publish_state(answer)
            if answer.publish_tcp_pose and out.T_base_tool is not None:
                T = out.T_base_tool
                self._tcp_pub.publish(encode_pose_stamped(
                    stamp_ns, self._frame_id, T[:3, 3],
                    quaternion_from_rotation_unchecked(T[:3, :3])))

    def _publish_state(self, answer: Answer) -> None:
        """Publish ~/controller_state of one answer (NaN pose and errors: the law did not run)."""
        out, d = answer.output, answer.desired
        if out.T_base_tool is not None and out.p_des is not None and out.R_des is not None:
            pose = [*out.p_des.tolist(), *quaternion_from_rotation_unchecked(out.R_des)]
            ep, eo = out.ep.tolist(), out.eo.tolist()
        else:
            pose, ep, eo = _NAN7, _NAN3, _NAN3
        self._state_pub.publish(self._state_encoder.encode(
            answer.stamp_ns, out.status.value, answer.answers_joint_state,
            (d.stamp_ns, d.twist_stamp_ns, d.twist_rate_from_ns), d.carry_s, pose,
            d.twist.tolist(), d.twist_rate.tolist(), ep, eo, out.q_dot.tolist(), out.scale,
            out.sigma_min, out.damping, out.acceleration_limited, out.L_damped))

    def _subscriber_counts(self) -> tuple[int, int, int]:
        return (self._cmd_pub.get_subscription_count(), self._tcp_pub.get_subscription_count(),
                self._state_pub.get_subscription_count())

    def _watchdog(self) -> None:
        with self._lock:
            answer = self.runtime.on_watchdog(self._now_ns(), time.monotonic_ns())
            if answer is not None:
                self._publish([answer])

    def _on_writers(self, blocked: bool, reason: str, line: tuple[int, str]) -> None:
        """A second writer appeared on a loop topic (zero commands) or has been gone a while."""
        self._own_conflict = reason if blocked else ''
        ros_node.log_line(self.get_logger(), *line)
        self._apply_conflicts()

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        """Follow another node's report of two writers of the commands (see PeerReports)."""
        changed, now = False, time.monotonic()
        for status in msg.status:
            changed = self.peer_reports.update(status.name, status.message, now) or changed
        if changed:
            reason = self.peer_reports.reason
            ros_node.log_line(self.get_logger(), 2 if reason else 0,
                              f'{reason}: commanding zero' if reason else
                              'no node reports two writers of the commands any more')
            self._apply_conflicts()

    def _apply_conflicts(self) -> None:
        reason = '; '.join(r for r in (self._own_conflict, self.peer_reports.reason) if r)
        with self._lock:
            if reason == self.runtime.writer_conflict:
                return
            self.runtime.set_writer_conflict(reason)
        self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        with self._lock:
            status = self.runtime.status(self.get_clock().now().nanoseconds)
        self.publish_status(status)


def main(args: list[str] | None = None) -> int:
    """Run controller_node until SIGINT / SIGTERM; return the exit code."""
    return ros_node.run_node(ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())

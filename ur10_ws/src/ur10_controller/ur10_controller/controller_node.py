"""controller_node: the eq 52 pose controller between the planner and the arm (or sim_node).

Data flow: every ``joint_states`` message it takes (sensor_msgs/JointState, joints mapped by
name) produces exactly one command on ``forward_velocity_controller/commands``
(std_msgs/Float64MultiArray: six joint velocities, rad/s, in the order shoulder_pan_joint ...
wrist_3_joint, what ur_robot_driver's forward_velocity_controller accepts), computed from the
``desired_pose`` (PoseStamped) and ``desired_twist`` (TwistStamped, base axes) samples, and a
``tracking_error`` (TwistStamped: linear = ep in m, angular = eo, base axes; stamped with the
joint state it answers: the receipt of each answer). It also publishes ``tcp_pose``
(PoseStamped, the actual tool pose from forward kinematics) at ``state_publish_rate`` and a
status on ``/diagnostics`` (twice a second, and at once when the status becomes worse).

The loop's budget: the joint-state subscription keeps only the newest message (a controller
that fell behind answers the newest state, never a backlog), and the loop's messages are
taken and published as CDR bytes (:mod:`ur10_ros.wire`). The desired stream may be
slower than the joint states (planner_node: 100 Hz): each joint state takes the newest
desired sample stamped at or before it and carries it to its stamp (second-order hold, see
:class:`ur10_controller.pose_controller.PoseController`).

Every decision (pairing, gates, lockstep wait, watchdog, severities, diagnostics values) is
:class:`ur10_controller.runtime.ControllerRuntime`'s; this module declares the parameters,
decodes the messages, calls the runtime under one lock and publishes what it returns.

Input failures: no desired pose yet -> zero velocity; desired input older than
``desired_timeout`` -> hold the last desired pose, feedback only; joint states invalid (NaN,
missing joint, inconsistent arrays) or older than ``max_joint_state_age`` -> zero velocity and
a logged reason; no joint states for ``joint_state_timeout`` -> a zero command from the
watchdog. A desired pose or twist with NaN or a bad quaternion is refused; the previous one
stays.

Parameters: :data:`ur10_controller.parameters.CONTROLLER_PARAMETERS` (generated reference in
docs/parameters.md, defaults in config/controller_node.yaml). Invalid values refuse to start
with exit code 2. The live ones (kp, ko, max_joint_acceleration, sigma_threshold, max_damping,
velocity_scale) can be changed with ``ros2 param set`` while running, validated the same way:
a refused request changes nothing and says why. In lockstep each answer is also sent on
``lockstep_answer`` (sensor_msgs/JointState: the joint state's stamp, velocity = the command)
right after the command, and sim_node steps with it (docs/design.md, the lockstep protocol).
"""

from __future__ import annotations

from collections.abc import Callable
import threading
import time

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ur10_controller.errors import ControllerError
from ur10_controller.parameters import (
    build_controller_settings,
    CONTROLLER_PARAMETERS,
    law_config,
)
from ur10_controller.runtime import Answer, ControllerRuntime, NS
from ur10_kinematics import KinematicsError
from ur10_kinematics.rotations import (
    pose_from_position_and_orientation,
    quaternion_from_rotation_unchecked,
)
from ur10_ros.ros_node import (
    ConfigurationError,
    declare_schema,
    diagnostic_array,
    log_line,
    loop_publisher_qos,
    run_node,
)
from ur10_ros.topics import (
    COMMANDS,
    DESIRED_POSE,
    DESIRED_TWIST,
    DIAGNOSTICS,
    JOINT_STATES,
    LOCKSTEP_ANSWER,
    TCP_POSE,
    TRACKING_ERROR,
)
from ur10_ros.wire import (
    decode_pose_stamped,
    decode_twist_stamped,
    encode_float64_array,
    encode_joint_state,
    encode_pose_stamped,
    JointStateDecoder,
    peek_stamp,
    TwistStampedEncoder,
)


class ControllerNode(Node):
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
            settings = build_controller_settings(declare_schema(self, CONTROLLER_PARAMETERS))
        except ValueError as err:
            raise ConfigurationError(str(err)) from err
        self._lockstep = settings.lockstep
        self._hardware_id, self._frame_id = settings.hardware_id, settings.frame_id
        self._diag_name = f'{self.get_fully_qualified_name()}: eq 52 pose control'
        self._joint_names = tuple(settings.law.model.joint_names)
        self._decoder = JointStateDecoder(self._joint_names)
        self._err_encoder = TwistStampedEncoder(self._frame_id)
        self.command_sinks: list[Callable[[bytes], None]] = []
        """Called with each command's bytes right after it is published (composition)."""
        self.answer_sinks: list[Callable[[int, np.ndarray], None]] = []
        """Lockstep: called with the stamp (ns) of each answered joint state and its command
        (rad/s), after the command (composition)."""
        # Published reliable with a deep history: a KEEP_LAST writer drops what a lagging
        # reader (the recorder) has not taken yet (see PUBLISHER_HISTORY_DEPTH).
        pub_qos = loop_publisher_qos(self._lockstep)
        self._cmd_pub = self.create_publisher(
            Float64MultiArray, COMMANDS, pub_qos)
        self._tcp_pub = self.create_publisher(PoseStamped, TCP_POSE, pub_qos)
        self._err_pub = self.create_publisher(TwistStamped, TRACKING_ERROR, pub_qos)
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS, 10)
        if not local_inputs:
            # Depth 1: a controller that fell behind answers the newest joint state. In
            # lockstep every joint state is answered in order (the sim waits for it).
            js_depth = 10 if self._lockstep else 1
            self.create_subscription(
                JointState, JOINT_STATES, self.on_joint_state_bytes,
                QoSProfile(depth=js_depth, reliability=ReliabilityPolicy.RELIABLE), raw=True)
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
        self.runtime = ControllerRuntime(settings, self._subscriber_counts, self._log,
                                         self._now())
        """Every decision of the node (:class:`ControllerRuntime`); call it under the lock."""
        self.create_timer(min(settings.joint_state_timeout, 0.05), self._watchdog)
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

    @property
    def model_name(self) -> str:
        """The joint convention (DH preset) it reads joint_states in."""
        return self.runtime.controller.config.model.name

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Apply live changes of the law's parameters, all or none, validated as at start.

        An invalid value is refused with the reason (``ros2 param set`` prints it) and the
        values in force stay. Every other parameter is read-only (rclpy refuses it first).
        """
        live = CONTROLLER_PARAMETERS.live_names
        in_force = {name: self.get_parameter(name).value for name in live}
        values = dict(in_force)
        values.update((p.name, p.value) for p in params if p.name in in_force)
        changed = {k: v for k, v in values.items()
                   if not np.array_equal(np.asarray(v), np.asarray(in_force[k]))}
        if not changed:
            return SetParametersResult(successful=True)
        with self._lock:
            try:
                parsed = {k: CONTROLLER_PARAMETERS[k].parse(
                    v if isinstance(v, (int, float)) else list(v)) for k, v in values.items()}
                self.runtime.reconfigure(law_config(parsed, self.model_name))
            except (ControllerError, KinematicsError, TypeError, ValueError) as err:
                self.get_logger().warning(f'parameter change refused: {err}')
                return SetParametersResult(successful=False, reason=str(err))
        self.get_logger().info('parameters changed: ' + ', '.join(
            f'{k} = {np.asarray(v).tolist()}' for k, v in changed.items()))
        return SetParametersResult(successful=True)

    def _now(self) -> float:
        """s, on the node's clock (sim time with use_sim_time, else the system clock)."""
        if self._system_clock:
            return time.time()  # what the ROS clock reads without sim time, 20x cheaper
        return self.get_clock().now().nanoseconds * 1e-9

    # --- desired input -------------------------------------------------------------------

    def _decode_pose(self, data: bytes) -> tuple[int, np.ndarray] | None:
        """(stamp ns, (4, 4) pose) of a serialized desired_pose; None (logged) if invalid."""
        try:
            stamp, _, position, quat = decode_pose_stamped(data)
            T = pose_from_position_and_orientation(position, quat, prefix='pose ')
        except KinematicsError as err:
            self.get_logger().error(f'refused desired_pose: {err}', throttle_duration_sec=1.0)
            return None
        return stamp, T

    def _decode_twist(self, data: bytes) -> tuple[int, np.ndarray] | None:
        """(stamp ns, [v; w]) of a serialized desired_twist; None (logged) if invalid."""
        try:
            stamp, _, twist = decode_twist_stamped(data)
            if not np.all(np.isfinite(twist)):
                raise KinematicsError(f'twist is not finite: {twist.tolist()}')
        except KinematicsError as err:
            self.get_logger().error(f'refused desired_twist: {err}', throttle_duration_sec=1.0)
            return None
        return stamp, twist

    def _log(self, severity: int, text: str) -> None:
        """The runtime's log lines, repeated ones at most once a second."""
        log_line(self.get_logger(), severity, text, 1.0)

    def _on_pose_bytes(self, data: bytes) -> None:
        pose = self._decode_pose(data)
        if pose is not None:
            with self._lock:
                self._publish(self.runtime.on_desired_pose(*pose, self._now()))

    def _on_twist_bytes(self, data: bytes) -> None:
        twist = self._decode_twist(data)
        if twist is not None:
            with self._lock:
                self._publish(self.runtime.on_desired_twist(*twist))

    def on_desired_bytes(self, pose: bytes, twist: bytes) -> None:
        """Take one desired sample (serialized PoseStamped and TwistStamped of one stamp).

        The direct path of a composed process: the same checks as the subscriptions, and
        both halves under one lock (no joint state is answered between them).
        """
        pose_in, twist_in = self._decode_pose(pose), self._decode_twist(twist)
        with self._lock:
            if pose_in is not None:
                self._publish(self.runtime.on_desired_pose(*pose_in, self._now()))
            if twist_in is not None:
                self._publish(self.runtime.on_desired_twist(*twist_in))

    def _lockstep_release_loop(self) -> None:
        """Answer a joint state whose desired sample did not come within lockstep_wait.

        A thread of its own: this node's timers run on sim time, which stands still while a
        joint state waits here, and rclpy's EventsExecutor takes neither steady-clock timers
        nor guard conditions.
        """
        period = min(0.05, self.runtime.settings.lockstep_wait / 4)
        while self.context.ok():
            time.sleep(period)
            with self._lock:
                self._publish(self.runtime.release_if_waited(time.monotonic()))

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
            # newest command when it arrives, whatever the ROS clock says); lockstep: stamps.
            monotonic = time.monotonic()
            self._publish(self.runtime.on_joint_state(
                stamp_ns, q, q_dot, self._now(), None if self._lockstep else monotonic,
                monotonic, error))

    def _publish(self, answers: list[Answer]) -> None:
        """Publish the command (and lockstep answer, tracking_error, tcp_pose) of each answer."""
        for answer in answers:
            out, stamp_ns = answer.output, answer.stamp_ns
            data = encode_float64_array(out.q_dot)
            self._cmd_pub.publish(data)
            for sink in self.command_sinks:
                sink(data)
            if answer.report_now:
                self._publish_diagnostics()
            if not answer.answers_joint_state:
                continue
            if self._lockstep:
                # After the command; the answer carries it (the sim steps with it).
                self._answer_pub.publish(encode_joint_state(stamp_ns, self._joint_names, (),
                                                            out.q_dot))
                for answered in self.answer_sinks:
                    answered(stamp_ns, out.q_dot)
            elif answer.decoded:
                self.runtime.latency.add(time.time() - stamp_ns * 1e-9)
            if out.T_base_tool is not None:
                # The receipt of this answer, stamped with the joint state it answers.
                self._err_pub.publish(self._err_encoder.encode(stamp_ns, out.ep.tolist(),
                                                               out.eo.tolist()))
                if answer.publish_tcp_pose:
                    T = out.T_base_tool
                    self._tcp_pub.publish(encode_pose_stamped(
                        stamp_ns, self._frame_id, T[:3, 3],
                        quaternion_from_rotation_unchecked(T[:3, :3])))

    def _subscriber_counts(self) -> tuple[int, int, int]:
        return (self._cmd_pub.get_subscription_count(), self._tcp_pub.get_subscription_count(),
                self._err_pub.get_subscription_count())

    def _watchdog(self) -> None:
        with self._lock:
            answer = self.runtime.on_watchdog(self._now(), time.monotonic())
            if answer is not None:
                self._publish([answer])

    def _publish_diagnostics(self) -> None:
        with self._lock:
            severity, message, values = self.runtime.status()
            last_ns = self.runtime.prev_js_stamp_ns
        if self._lockstep and last_ns:
            # The stamp of the last joint state answered: this node's clock (/clock) may lag
            # the stamps in lockstep, which runs as fast as the loop can.
            stamp = TimeMsg(sec=last_ns // NS, nanosec=last_ns % NS)
        else:
            stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(diagnostic_array(stamp, self._diag_name, severity,
                                                message, values,
                                                hardware_id=self._hardware_id))


def main(args: list[str] | None = None) -> int:
    """Run controller_node until SIGINT / SIGTERM; return the exit code."""
    return run_node(ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())

"""controller_node: the eq 52 pose controller between the planner and the arm (or sim_node).

Data flow: every ``joint_states`` message (sensor_msgs/JointState, joints mapped by name)
produces exactly one command on ``forward_velocity_controller/commands``
(std_msgs/Float64MultiArray: six joint velocities, rad/s, in the order shoulder_pan_joint ...
wrist_3_joint, what ur_robot_driver's forward_velocity_controller accepts), computed from the
latest ``desired_pose`` (PoseStamped) and ``desired_twist`` (TwistStamped, base axes). It also
publishes ``tcp_pose`` (PoseStamped, the actual tool pose from forward kinematics),
``tracking_error`` (TwistStamped: linear = ep in m, angular = eo, base axes; stamped with the
joint state's stamp) and a status on ``/diagnostics`` (twice a second, and at once when the
status becomes worse).

Input failures (see :class:`ur10_controller.control_law.PoseController`):
    no desired pose yet -> zero velocity; desired input older than ``desired_timeout`` ->
    hold the last desired pose, feedback only; joint states invalid (NaN, missing joint,
    inconsistent arrays) or older than ``max_joint_state_age`` -> zero velocity and a logged
    reason; no joint states for ``joint_state_timeout`` -> a zero command is sent by a watchdog.
    A desired pose or twist with NaN / bad quaternion is refused; the previous one stays.
    desired_twist is paired with the desired_pose of the same stamp (planner_node publishes
    them in pairs); until a pose's twist arrives the previous twist is kept. The desired pose
    is carried forward along the twist from its stamp to the joint state's stamp (at most
    desired_timeout), so the planner's timer phase adds no lag.

Parameters (read once at start; invalid values refuse to start with exit code 2):
    model (string, 'report'): 'report' or 'ur' (use 'ur' with a real UR / ur_robot_driver).
    kp (double or double[3] or double[9], 0.5): position gain Kp, 1/s, >= 0.
    ko (double or double[3] or double[9], 1.0): orientation gain Ko, 1/s, >= 0.
    max_joint_acceleration (double or double[6], 10.0 rad/s^2, > 0; .inf: none): the command
        changes by at most this times the time since the previous command (on the joint
        states' stamps, counted as at most max(10 ms, 1.5 command periods; the period is an
        interval confirmed by the one before it), and as at most the time since the previous
        command was sent), scaled uniformly; a ramp starts from the
        measured joint velocity of joint_states at start and after max(0.1 s, 3 periods)
        without a command, and from zero after a zero-velocity stop. Status
        acceleration_limited while it acts.
    sigma_threshold (double, 0.04, (0, 1]): smallest singular value of J where damping starts.
    max_damping (double, 0.04, [0, 1]): damping at an exact singularity.
    velocity_scale (double, 1.0, (0, 1]): fraction of the joint speed limits allowed.
    desired_timeout (double, 0.1 s, (0, 10]): desired input older than this is stale.
    joint_state_timeout (double, 0.1 s, (0, 10]): watchdog period without joint states.
    max_joint_state_age (double, 0.5 s, [0, 10]): refuse joint states whose stamp is older
        than this on our clock (zero velocity, status input_stale): a (re)started controller
        can be handed a burst of seconds-old ones that DDS resends from the writer's history.
        0 disables it; do that if the joint states come from a machine whose clock is not
        synchronized with this one's. Not checked in lockstep (the handshake rules out late
        joint states, and time is the stamps').
    frame_id (string, 'base'): frame of tcp_pose and tracking_error (the DH base frame, UR's
        ``base``).
    lockstep (bool, false): deterministic mode, with use_sim_time and sim_node's lockstep:
        every time is a message stamp, and while the planner answers every joint state a
        joint state waits (at most lockstep_wait wall seconds) for the desired sample of its
        own stamp, so that the run equals the offline simulation; so does every joint state
        while no desired pose has been received at all (a (re)started controller does not
        let sim time run on before it is matched with the planner). Each answer is confirmed
        on ``lockstep_answer`` (std_msgs/Header, the joint state's stamp) right after its
        command.
    lockstep_wait (double, 0.5 s): see lockstep; keep it below sim_node's lockstep_timeout.
    wait_for_subscribers (int, 0): answer every joint state with zero velocity (status
        no_desired, 'waiting for subscribers') until forward_velocity_controller/commands has
        this many matched subscriptions and tcp_pose and tracking_error have this many minus
        one (N counts the arm or sim_node, which reads commands only, and the recorders);
        checked until it is met once. With 2 (sim_node + a recorder), a (re)started
        controller moves nothing that the recorder does not see from its first command:
        DDS discovery of a new process can take seconds, and one peer may hear it long
        before another.
"""

from __future__ import annotations

import contextlib
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped
import numpy as np
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header

from ur10_controller.control_law import (
    ControllerConfig,
    ControlOutput,
    CycleStatus,
    DEFAULT_MAX_JOINT_ACCELERATION,
    PoseController,
    zero_output,
)
from ur10_controller.errors import ControllerError
from ur10_kinematics import KinematicsError
from ur10_kinematics.ros_node import (
    ConfigurationError,
    declare,
    diagnostic_array,
    ERROR,
    joint_state_to_arrays,
    OK,
    pose_from_msg,
    pose_to_msg,
    PUBLISHER_HISTORY_DEPTH,
    run_node,
    stamp_to_seconds,
    twist_from_msg,
    WARN,
)

_SEVERITY = {
    CycleStatus.OK: 0, CycleStatus.ACCELERATION_LIMITED: 0, CycleStatus.HOLDING: 0,
    CycleStatus.DAMPED: 1, CycleStatus.SATURATED: 1,
    CycleStatus.NO_DESIRED: 1, CycleStatus.INPUT_STALE: 2, CycleStatus.INPUT_INVALID: 2,
}
_LEVEL = {0: OK, 1: WARN, 2: ERROR}


class ControllerNode(Node):
    """Event-driven eq 52 controller (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__('controller_node')
        model = declare(self, 'model', 'report', "DH preset: 'report' or 'ur'")
        gains = {}
        for name, default, what in (
                ('kp', 0.5, 'position gain Kp, 1/s: a scalar, 3 diagonal values or a row-major '
                 '3x3 matrix'),
                ('ko', 1.0, 'orientation gain Ko, 1/s: a scalar, 3 diagonal values or a '
                 'row-major 3x3 matrix'),
                ('max_joint_acceleration', DEFAULT_MAX_JOINT_ACCELERATION,
                 'rad/s^2, bound on the change of the command (1 or 6 values > 0, .inf: none)')):
            desc = ParameterDescriptor(name=name, read_only=True, dynamic_typing=True,
                                       description=what)
            try:
                gains[name] = self.declare_parameter(name, default, desc).value
            except Exception as err:
                raise ConfigurationError(f'parameter {name!r}: {err}') from err
        sigma = declare(self, 'sigma_threshold', 0.04,
                        'smallest singular value of J where damping starts', 1e-6, 1.0)
        damping = declare(self, 'max_damping', 0.04, 'damping at an exact singularity', 0.0,
                          1.0)
        vscale = declare(self, 'velocity_scale', 1.0, 'fraction of the joint speed limits',
                         1e-3, 1.0)
        desired_timeout = declare(self, 'desired_timeout', 0.1,
                                  'desired input older than this (s) is stale', 1e-3, 10.0)
        js_timeout = declare(self, 'joint_state_timeout', 0.1,
                             'watchdog: zero command after this long without joint states, s',
                             1e-3, 10.0)
        self._max_js_age = declare(self, 'max_joint_state_age', 0.5,
                                   'refuse joint states older than this, s (0: off)', 0.0,
                                   10.0)
        self._frame_id = declare(self, 'frame_id', 'base',
                                 'frame of tcp_pose and tracking_error')
        self._lockstep = declare(self, 'lockstep', False,
                                 'deterministic mode (with use_sim_time): times are message '
                                 'stamps, and a joint state waits for the desired sample of '
                                 'its own stamp while the planner is publishing')
        self._lockstep_wait = declare(self, 'lockstep_wait', 0.5,
                                      'lockstep: wall seconds a joint state waits for its '
                                      'desired sample (the planner may have exited)', 1e-3,
                                      60.0)
        self._wait_for_subscribers = declare(
            self, 'wait_for_subscribers', 0,
            'zero velocity until commands has this many subscribers and tcp_pose and '
            'tracking_error this many minus one (0: do not wait)', 0, 100)
        self._outputs_ready = self._wait_for_subscribers == 0
        try:
            config = ControllerConfig.create(
                gains['kp'], gains['ko'], model, sigma, damping, vscale,
                max_joint_acceleration=gains['max_joint_acceleration'])
            self._controller = PoseController(config, desired_timeout)
        except (ControllerError, KinematicsError) as err:
            raise ConfigurationError(str(err)) from err
        self._joint_names = list(config.model.joint_names)
        self._js_timeout = js_timeout
        # Published reliable with a deep history: a KEEP_LAST writer drops what a lagging
        # reader (the recorder) has not taken yet (see PUBLISHER_HISTORY_DEPTH). Subscribed
        # with a shallow one: a late controller answers the newest joint states, not a
        # backlog of stale ones.
        pub_qos = QoSProfile(depth=PUBLISHER_HISTORY_DEPTH,
                             reliability=ReliabilityPolicy.RELIABLE)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self._cmd_pub = self.create_publisher(
            Float64MultiArray, 'forward_velocity_controller/commands', pub_qos)
        self._tcp_pub = self.create_publisher(PoseStamped, 'tcp_pose', pub_qos)
        self._err_pub = self.create_publisher(TwistStamped, 'tracking_error', pub_qos)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(JointState, 'joint_states', self._on_joint_state, qos)
        self.create_subscription(PoseStamped, 'desired_pose', self._on_desired_pose, qos)
        self.create_subscription(TwistStamped, 'desired_twist', self._on_desired_twist, qos)
        self._pending_twists: dict[tuple[int, int], np.ndarray] = {}
        self._last_pose_stamp: tuple[int, int] | None = None
        self._pair_stamp = -float('inf')     # stamp of the last complete pose + twist pair
        self._prev_js_stamp = -float('inf')  # stamp of the last joint state answered
        self._pending_js: JointState | None = None
        self._pending_since = 0.0
        self._lock = threading.Lock() if self._lockstep else contextlib.nullcontext()
        if self._lockstep:
            self._answer_pub = self.create_publisher(Header, 'lockstep_answer', qos)
        self._cmd = Float64MultiArray()
        self._tcp_msg = PoseStamped()
        self._err_msg = TwistStamped()
        self._err_msg.header.frame_id = self._frame_id
        self._counts = {s: 0 for s in CycleStatus}
        self._cycles = 0
        self._last: ControlOutput = zero_output(CycleStatus.NO_DESIRED, 'no joint states yet')
        self._last_reported_severity = 0
        self._last_js_time = self._now()
        self._watchdog_fired = False
        self.create_timer(min(js_timeout, 0.05), self._watchdog)
        self.create_timer(0.5, self._publish_diagnostics)
        if self._lockstep:
            # The release of a waiting joint state runs in a thread of its own: this node's
            # timers run on sim time, which stands still while a joint state waits here, and
            # rclpy's EventsExecutor takes neither steady-clock timers nor guard conditions.
            threading.Thread(target=self._lockstep_release_loop, daemon=True).start()
        self.get_logger().info(
            f'model {config.model.name}, Kp = {np.diag(config.Kp).tolist()}, '
            f'Ko = {np.diag(config.Ko).tolist()} (diagonals), desired_timeout {desired_timeout} s')

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # --- desired input -------------------------------------------------------------------
    def _on_desired_pose(self, msg: PoseStamped) -> None:
        with self._lock:
            self._desired_pose(msg)

    def _desired_pose(self, msg: PoseStamped) -> None:
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        stamp = stamp_to_seconds(msg.header.stamp)
        try:
            T = pose_from_msg(msg)
            twist = self._pending_twists.pop(key, None)
            # Until this pose's twist arrives, keep the previous one (it changes smoothly).
            self._controller.set_desired(stamp if self._lockstep else self._now(), T,
                                         twist if twist is not None
                                         else self._controller.twist_des, stamp=stamp)
            self._last_pose_stamp = key
            if twist is not None:
                self._pair_complete(stamp)
        except KinematicsError as err:
            self.get_logger().error(f'refused desired_pose: {err}', throttle_duration_sec=1.0)
        self._pending_twists.clear()

    def _on_desired_twist(self, msg: TwistStamped) -> None:
        with self._lock:
            self._desired_twist(msg)

    def _desired_twist(self, msg: TwistStamped) -> None:
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        try:
            twist = twist_from_msg(msg)
        except KinematicsError as err:
            self.get_logger().error(f'refused desired_twist: {err}', throttle_duration_sec=1.0)
            return
        if key == self._last_pose_stamp:
            # The pose of this pair arrived first: attach the twist to it.
            self._controller.attach_twist(twist)
            self._pair_complete(stamp_to_seconds(msg.header.stamp))
        else:
            self._pending_twists[key] = twist

    def _pair_complete(self, stamp: float) -> None:
        self._pair_stamp = stamp
        pending = self._pending_js
        if pending is not None and stamp >= stamp_to_seconds(pending.header.stamp):
            self._pending_js = None
            self._answer(pending)

    def _lockstep_release_loop(self) -> None:
        """Answer a joint state whose desired sample did not come within lockstep_wait."""
        while self.context.ok():
            time.sleep(min(0.05, self._lockstep_wait / 4))
            with self._lock:
                pending = self._pending_js
                if pending is None or time.monotonic() - self._pending_since < self._lockstep_wait:
                    continue
                self._pending_js = None
                self.get_logger().info('lockstep: no desired sample within lockstep_wait '
                                       '(planner done or not matched yet): answering with the '
                                       'last one', throttle_duration_sec=5.0)
                self._answer(pending)

    def _on_joint_state(self, msg: JointState) -> None:
        with self._lock:
            self._joint_state(msg)

    def _joint_state(self, msg: JointState) -> None:
        self._last_js_time = self._now()
        self._watchdog_fired = False
        if self._lockstep:
            stamp = stamp_to_seconds(msg.header.stamp)
            # While the planner answers every joint state, wait for the sample of this one
            # (at most lockstep_wait: the planner may have exited); with no desired pose at
            # all yet (start, restart), wait for one at every joint state: sim time then
            # stands nearly still until the planner is matched, instead of running on with
            # the arm at rest while the planner's motion goes on.
            if (self._prev_js_stamp <= self._pair_stamp < stamp
                    or not self._controller.has_desired):
                if self._pending_js is not None:
                    self._answer(self._pending_js)  # superseded: answer it as it is
                self._pending_js = msg
                self._pending_since = time.monotonic()
                return
        self._answer(msg)

    def _answer(self, msg: JointState) -> None:
        """Compute and publish the command (and tcp_pose, tracking_error) for one joint state."""
        stamp = stamp_to_seconds(msg.header.stamp)
        now = stamp if self._lockstep else self._now()
        # When the command goes out, on the wall's monotonic clock (the arm takes the newest
        # command when it arrives, whatever the ROS clock says); lockstep: on the stamps.
        sent = None if self._lockstep else time.monotonic()
        self._prev_js_stamp = stamp
        try:
            q, q_dot = joint_state_to_arrays(msg, self._joint_names)
            age = self._now() - stamp
            if not self._outputs_ready and not self._subscribers_ready():
                out = zero_output(CycleStatus.NO_DESIRED, self._waiting_message())
                self._controller.stopped(stamp, sent)
            elif not self._lockstep and self._max_js_age > 0.0 and age > self._max_js_age:
                out = zero_output(CycleStatus.INPUT_STALE,
                                  f'joint_states stamp is {age:.3f} s old '
                                  f'(max_joint_state_age {self._max_js_age} s)')
                self._controller.stopped(stamp, sent)
            else:
                out = self._controller.update(now, q, stamp, q_dot, t_sent=sent)
        except KinematicsError as err:
            out = zero_output(CycleStatus.INPUT_INVALID, f'invalid joint_states: {err}')
            self._controller.stopped(stamp, sent)
        self._publish_command(out)
        if self._lockstep:
            answer = Header()
            answer.stamp = msg.header.stamp
            self._answer_pub.publish(answer)  # after the command: sim_node may step now
        if out.T_base_tool is not None:
            # Filled in place: allocating messages every cycle costs more than the law itself.
            self._tcp_pub.publish(pose_to_msg(out.T_base_tool, msg.header.stamp, self._frame_id,
                                              self._tcp_msg, trusted=True))
            err_msg = self._err_msg
            err_msg.header.stamp = msg.header.stamp
            lin, ang = err_msg.twist.linear, err_msg.twist.angular
            lin.x, lin.y, lin.z = out.ep.tolist()
            ang.x, ang.y, ang.z = out.eo.tolist()
            self._err_pub.publish(err_msg)

    def _subscriber_counts(self) -> tuple[int, int, int]:
        return (self._cmd_pub.get_subscription_count(), self._tcp_pub.get_subscription_count(),
                self._err_pub.get_subscription_count())

    def _subscribers_ready(self) -> bool:
        """True (and latched) once the outputs have wait_for_subscribers subscribers."""
        need = self._wait_for_subscribers
        n_cmd, n_tcp, n_err = self._subscriber_counts()
        if n_cmd >= need and min(n_tcp, n_err) >= need - 1:
            self._outputs_ready = True
            self.get_logger().info(f'{n_cmd} subscribers of commands, {n_tcp} of tcp_pose, '
                                   f'{n_err} of tracking_error: controlling')
        return self._outputs_ready

    def _waiting_message(self) -> str:
        need = self._wait_for_subscribers
        n_cmd, n_tcp, n_err = self._subscriber_counts()
        return (f'waiting for subscribers (wait_for_subscribers {need}): commands {n_cmd}/'
                f'{need}, tcp_pose {n_tcp}/{need - 1}, tracking_error {n_err}/{need - 1}')

    def _publish_command(self, out: ControlOutput) -> None:
        self._cmd.data = out.q_dot.tolist()
        self._cmd_pub.publish(self._cmd)
        self._cycles += 1
        self._counts[out.status] += 1
        previous = self._last
        self._last = out
        if out.message and out.message != previous.message:
            # One call site per severity: rclpy's throttling refuses a changing severity.
            text = f'{out.status.value}: {out.message} -> zero velocity'
            if _SEVERITY[out.status] >= 2:
                self.get_logger().error(text, throttle_duration_sec=1.0)
            else:
                self.get_logger().warning(text, throttle_duration_sec=1.0)
        if _SEVERITY[out.status] > self._last_reported_severity:
            self._publish_diagnostics()

    def _watchdog(self) -> None:
        if self._watchdog_fired or self._now() - self._last_js_time <= self._js_timeout:
            return
        self._watchdog_fired = True
        out = zero_output(CycleStatus.INPUT_STALE,
                          f'no joint_states for {self._js_timeout} s')
        # On the joint states' time base (their stamps), which the ramp counts in; the send
        # time on the monotonic clock (in lockstep sends are counted on the stamps).
        self._controller.stopped(self._prev_js_stamp,
                                 None if self._lockstep else time.monotonic())
        self._publish_command(out)
        self._cycles -= 1  # a watchdog command answers no joint state

    def _publish_diagnostics(self) -> None:
        out = self._last
        severity = _SEVERITY[out.status]
        self._last_reported_severity = severity
        values = {'status': out.status.value, 'cycles': self._cycles,
                  'position_error_m': float(np.linalg.norm(out.ep)),
                  'orientation_error': float(np.linalg.norm(out.eo)),
                  'sigma_min': out.sigma_min, 'damping': out.damping,
                  'velocity_scale_applied': out.scale}
        values.update({f'cycles_{s.value}': n for s, n in self._counts.items() if n})
        message = out.message or out.status.value
        self._diag_pub.publish(diagnostic_array(self.get_clock().now().to_msg(),
                                                'controller_node: eq 52 pose control',
                                                _LEVEL[severity], message, values))


def main(args: list[str] | None = None) -> int:
    """Run controller_node until SIGINT / SIGTERM; return the exit code."""
    return run_node(ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())

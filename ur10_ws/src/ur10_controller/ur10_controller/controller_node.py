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

Input failures (see :class:`ur10_controller.pose_controller.PoseController`):
    no desired pose yet -> zero velocity; desired input older than ``desired_timeout`` ->
    hold the last desired pose, feedback only; joint states invalid (NaN, missing joint,
    inconsistent arrays) or older than ``max_joint_state_age`` -> zero velocity and a logged
    reason; no joint states for ``joint_state_timeout`` -> a zero command is sent by a watchdog.
    A desired pose or twist with NaN / bad quaternion is refused; the previous one stays.
    desired_twist is paired with the desired_pose of the same stamp (planner_node publishes
    them in pairs, on two topics: either may come first); until a pose's twist arrives the
    newest twist is kept. The desired
    sample is carried from its stamp to the joint state's stamp (at most desired_timeout),
    so neither the planner's rate nor its timer phase adds lag.

Parameters (invalid values refuse to start with exit code 2; read once at start except the
live ones, kp, ko, max_joint_acceleration, sigma_threshold, max_damping and velocity_scale,
which ``ros2 param set`` changes while running, validated the same way: a refused request
changes nothing and says why):
    model (string, 'ur'): joint convention of joint_states, 'ur' (Universal Robots', as
        ur_robot_driver publishes) or 'report' (the report's; every node of a graph must agree).
    kp (double or double[3] or double[9], 0.5): position gain Kp, 1/s, >= 0.
    ko (double or double[3] or double[9], 1.0): orientation gain Ko, 1/s, >= 0.
    max_joint_acceleration (double or double[6], 10.0 rad/s^2, > 0; .inf: none): bound on
        the change of the command per second, per joint (the rules:
        :class:`ur10_controller.rate_limiter.AccelerationLimiter`, with dt counted by
        :meth:`ur10_controller.pose_controller.PoseController.update` from the joint states'
        stamps and the send times; a ramp starts from the joint_states velocity). Status
        acceleration_limited while it acts.
    sigma_threshold (double, 0.04, (0, 1]): smallest singular value of J where damping starts.
    max_damping (double, 0.04, [0, 1]): damping at an exact singularity.
    velocity_scale (double, 1.0, (0, 1]): fraction of the joint speed limits allowed.
    hardware_id (string, 'ur10'): hardware_id of the /diagnostics status, which is named
        '<fully qualified node name>: eq 52 pose control'.
    desired_timeout (double, 0.1 s, (0, 10]): desired input older than this is stale.
    joint_state_timeout (double, 0.1 s, (0, 10]): watchdog period without joint states (not
        in lockstep, where the sim waits for every answer).
    max_joint_state_age (double, 0.5 s, [0, 10]): refuse joint states whose stamp is older
        than this on our clock (zero velocity, status input_stale): a (re)started controller
        can be handed a burst of seconds-old ones that DDS resends from the writer's history.
        0 disables it; do that if the joint states come from a machine whose clock is not
        synchronized with this one's. Not checked in lockstep (the handshake rules out late
        joint states, and time is the stamps').
    frame_id (string, 'base'): frame of tcp_pose and tracking_error (the DH base frame, UR's
        ``base``).
    state_publish_rate (double, 50.0 Hz, [0, 10000]): highest rate of tcp_pose, on the joint
        states' stamps (0: never; at or above the joint-state rate: with every answer).
    lockstep (bool, false): deterministic mode, with use_sim_time and sim_node's lockstep:
        every time is a message stamp. planner_node (lockstep) publishes each desired sample
        at least one step before it is due; a joint state is answered once a complete pose +
        twist pair stamped after it has arrived (pairs complete in stamp order, so the one in
        force is complete too), waiting at most lockstep_wait wall seconds (the planner may
        have finished: after one such wait it no longer waits, until a new sample comes; each
        such release is logged and counted, ``lockstep_releases``, since the run then depends
        on timing); and while no desired pose has been received at all, every joint state
        waits (a (re)started controller lets sim time advance by at most one step per
        lockstep_wait until it is matched with the planner). The run then equals the offline
        simulation. Each answer is also sent on ``lockstep_answer`` (sensor_msgs/JointState:
        the joint state's stamp, velocity = the command) right after the command: sim_node
        steps with it, so the order in which the two topics arrive does not matter.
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

from collections.abc import Callable
import math
import threading
import time
from typing import Any

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped
import numpy as np
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ur10_controller.controller_config import ControllerConfig, DEFAULT_MAX_JOINT_ACCELERATION
from ur10_controller.errors import ControllerError
from ur10_controller.law import ControlOutput, CycleStatus, zero_output
from ur10_controller.pose_controller import PoseController
from ur10_kinematics import DHModel, KinematicsError
from ur10_kinematics.rotations import (
    quaternion_from_rotation_unchecked,
    rotation_from_quaternion,
)
from ur10_ros.node import (
    ConfigurationError,
    declare,
    diagnostic_array,
    ERROR,
    loop_publisher_qos,
    OK,
    run_node,
    WARN,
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

_SEVERITY = {
    CycleStatus.OK: 0, CycleStatus.ACCELERATION_LIMITED: 0, CycleStatus.HOLDING: 0,
    CycleStatus.DAMPED: 1, CycleStatus.SATURATED: 1,
    CycleStatus.NO_DESIRED: 1, CycleStatus.INPUT_STALE: 2, CycleStatus.INPUT_INVALID: 2,
}
_LEVEL = {0: OK, 1: WARN, 2: ERROR}
_NS = 1_000_000_000


LIVE_PARAMETERS = ('kp', 'ko', 'sigma_threshold', 'max_damping', 'velocity_scale',
                   'max_joint_acceleration')
"""The parameters ``ros2 param set`` may change while the controller runs."""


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
        model = declare(self, 'model', 'ur',
                        "joint convention (DH preset) of joint_states: 'ur' (UR's, as "
                        "ur_robot_driver) or 'report'")
        gains = {}
        for name, default, what in (
                ('kp', 0.5, 'position gain Kp, 1/s: a scalar, 3 diagonal values or a row-major '
                 '3x3 matrix'),
                ('ko', 1.0, 'orientation gain Ko, 1/s: a scalar, 3 diagonal values or a '
                 'row-major 3x3 matrix'),
                ('max_joint_acceleration', DEFAULT_MAX_JOINT_ACCELERATION,
                 'rad/s^2, bound on the change of the command (1 or 6 values > 0, .inf: none)')):
            desc = ParameterDescriptor(name=name, read_only=False, dynamic_typing=True,
                                       description=what + ' (live)')
            try:
                gains[name] = self.declare_parameter(name, default, desc).value
            except Exception as err:
                raise ConfigurationError(f'parameter {name!r}: {err}') from err
        sigma = declare(self, 'sigma_threshold', 0.04,
                        'smallest singular value of J where damping starts (live)', 1e-6, 1.0,
                        read_only=False)
        damping = declare(self, 'max_damping', 0.04, 'damping at an exact singularity (live)',
                          0.0, 1.0, read_only=False)
        vscale = declare(self, 'velocity_scale', 1.0,
                         'fraction of the joint speed limits (live)', 1e-3, 1.0,
                         read_only=False)
        desired_timeout = declare(self, 'desired_timeout', 0.1,
                                  'desired input older than this (s) is stale', 1e-3, 10.0)
        js_timeout = declare(self, 'joint_state_timeout', 0.1,
                             'watchdog: zero command after this long without joint states, s',
                             1e-3, 10.0)
        self._max_js_age = declare(self, 'max_joint_state_age', 0.5,
                                   'refuse joint states older than this, s (0: off)', 0.0,
                                   10.0)
        self._hardware_id = declare(self, 'hardware_id', 'ur10',
                                    'hardware_id of the /diagnostics status (the arm controlled)')
        self._diag_name = f'{self.get_fully_qualified_name()}: eq 52 pose control'
        self._frame_id = declare(self, 'frame_id', 'base',
                                 'frame of tcp_pose and tracking_error')
        state_rate = declare(self, 'state_publish_rate', 50.0,
                             'highest tcp_pose rate, Hz, on the joint-state stamps (0: never)',
                             0.0, 10000.0)
        self._lockstep = declare(self, 'lockstep', False,
                                 'deterministic mode (with use_sim_time): times are message '
                                 'stamps, and a joint state waits until the planner has sent a '
                                 'desired sample stamped after it')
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
            config = self._config_from(
                {'kp': gains['kp'], 'ko': gains['ko'], 'sigma_threshold': sigma,
                 'max_damping': damping, 'velocity_scale': vscale,
                 'max_joint_acceleration': gains['max_joint_acceleration']}, model)
            self._controller = PoseController(config, desired_timeout)
        except (ControllerError, KinematicsError) as err:
            raise ConfigurationError(str(err)) from err
        self._joint_names = tuple(config.model.joint_names)
        self._decoder = JointStateDecoder(self._joint_names)
        self._err_encoder = TwistStampedEncoder(self._frame_id)
        self._js_timeout = js_timeout
        self._state_period_ns = int(round(_NS / state_rate)) if state_rate > 0.0 else -1
        self._last_state_ns = -(2 ** 62)
        self.command_sinks: list[Callable[[bytes], None]] = []
        """Called with each command's bytes right after it is published (composition)."""
        self.answer_sinks: list[Callable[[int, np.ndarray], None]] = []
        """Lockstep: called with the stamp (ns) of each answered joint state and its command
        (rad/s), after the command (composition)."""
        # Published reliable with a deep history: a KEEP_LAST writer drops what a lagging
        # reader (the recorder) has not taken yet (see PUBLISHER_HISTORY_DEPTH).
        pub_qos = loop_publisher_qos(self._lockstep)
        self._cmd_pub = self.create_publisher(
            Float64MultiArray, 'forward_velocity_controller/commands', pub_qos)
        self._tcp_pub = self.create_publisher(PoseStamped, 'tcp_pose', pub_qos)
        self._err_pub = self.create_publisher(TwistStamped, 'tracking_error', pub_qos)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        if not local_inputs:
            # Depth 1: a controller that fell behind answers the newest joint state. In
            # lockstep every joint state is answered in order (the sim waits for it).
            js_depth = 10 if self._lockstep else 1
            self.create_subscription(
                JointState, 'joint_states', self.on_joint_state_bytes,
                QoSProfile(depth=js_depth, reliability=ReliabilityPolicy.RELIABLE), raw=True)
            desired_qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
            self.create_subscription(PoseStamped, 'desired_pose', self._on_pose_bytes,
                                     desired_qos, raw=True)
            self.create_subscription(TwistStamped, 'desired_twist', self._on_twist_bytes,
                                     desired_qos, raw=True)
        self._pending_twists: dict[int, np.ndarray] = {}  # stamp ns -> twist before its pose
        self._planner_alive = True       # lockstep: the planner has been sending samples
        self._newest_pair_ns = -1        # stamp of the newest complete pose + twist pair
        self._lockstep_releases = 0      # lockstep: joint states answered on lockstep_wait
        self._prev_js_stamp = 0           # ns, stamp of the last joint state answered
        self._epoch_ns: int | None = None  # see _seconds
        self._pending_js: bytes | None = None
        self._pending_stamp = 0
        self._pending_since = 0.0
        self._lock = threading.RLock()
        if self._lockstep:
            self._answer_pub = self.create_publisher(
                JointState, 'lockstep_answer',
                QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self._counts = {s: 0 for s in CycleStatus}
        self._cycles = 0
        self._latency = LatencyHistogram()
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
        self.add_on_set_parameters_callback(self._on_set_parameters)

    @property
    def model_name(self) -> str:
        """The joint convention (DH preset) it reads joint_states in."""
        return self._controller.config.model.name

    @staticmethod
    def _config_from(values: dict[str, Any], model: str | DHModel) -> ControllerConfig:
        """The law's configuration from the live parameters' values (validated).

        Raises:
            ControllerError, KinematicsError: a value is invalid.
        """
        return ControllerConfig.create(
            values['kp'], values['ko'], model, values['sigma_threshold'],
            values['max_damping'], values['velocity_scale'],
            max_joint_acceleration=values['max_joint_acceleration'])

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Apply live changes of the law's parameters, all or none, validated as at start.

        An invalid value is refused with the reason (``ros2 param set`` prints it) and the
        values in force stay. Every other parameter is read-only (rclpy refuses it first).
        """
        in_force = {name: self.get_parameter(name).value for name in LIVE_PARAMETERS}
        values = dict(in_force)
        values.update((p.name, p.value) for p in params if p.name in in_force)
        changed = {k: v for k, v in values.items()
                   if not np.array_equal(np.asarray(v), np.asarray(in_force[k]))}
        if not changed:
            return SetParametersResult(successful=True)
        with self._lock:
            try:
                config = self._config_from(values, self._controller.config.model)
                self._controller.reconfigure(config)
            except (ControllerError, KinematicsError, TypeError, ValueError) as err:
                self.get_logger().warning(f'parameter change refused: {err}')
                return SetParametersResult(successful=False, reason=str(err))
        self.get_logger().info('parameters changed: ' + ', '.join(
            f'{k} = {np.asarray(v).tolist()}' for k, v in changed.items()))
        return SetParametersResult(successful=True)

    def _seconds(self, stamp_ns: int) -> float:
        """A stamp (ns) as s since this node's epoch (the whole second before the first stamp).

        Float seconds since 1970 resolve only 2.4e-7 s; the controller's stamp arithmetic
        (which sample is in force, how far to carry it, the ramp's dt) needs better.
        """
        if self._epoch_ns is None:
            self._epoch_ns = stamp_ns - stamp_ns % _NS
        return (stamp_ns - self._epoch_ns) * 1e-9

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
            if not np.all(np.isfinite(position)):
                raise KinematicsError(f'pose position is not finite: {position.tolist()}')
            T = np.eye(4)
            T[:3, :3] = rotation_from_quaternion(quat)
            T[:3, 3] = position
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

    def _on_pose_bytes(self, data: bytes) -> None:
        pose = self._decode_pose(data)
        if pose is not None:
            with self._lock:
                self._desired_pose(*pose)

    def _on_twist_bytes(self, data: bytes) -> None:
        twist = self._decode_twist(data)
        if twist is not None:
            with self._lock:
                self._desired_twist(*twist)

    def on_desired_bytes(self, pose: bytes, twist: bytes) -> None:
        """Take one desired sample (serialized PoseStamped and TwistStamped of one stamp).

        The direct path of a composed process: the same checks as the subscriptions, and
        both halves under one lock (no joint state is answered between them).
        """
        pose_in, twist_in = self._decode_pose(pose), self._decode_twist(twist)
        with self._lock:
            if pose_in is not None:
                self._desired_pose(*pose_in)
            if twist_in is not None:
                self._desired_twist(*twist_in)

    def _desired_pose(self, stamp_ns: int, T: np.ndarray) -> None:
        stamp = self._seconds(stamp_ns)
        twist = self._pending_twists.pop(stamp_ns, None)
        try:
            # Until this pose's twist arrives, keep the newest one (it changes smoothly).
            self._controller.set_desired(stamp if self._lockstep else self._now(), T,
                                         twist if twist is not None
                                         else self._controller.twist_des, stamp=stamp)
        except KinematicsError as err:
            self.get_logger().error(f'refused desired_pose: {err}', throttle_duration_sec=1.0)
            return
        if twist is not None:
            self._pair_complete(stamp_ns)
        # Poses come in order: a twist still waiting for an older pose will not get it.
        for old in [k for k in self._pending_twists if k < stamp_ns]:
            del self._pending_twists[old]

    def _desired_twist(self, stamp_ns: int, twist: np.ndarray) -> None:
        # Pose and twist are two topics: either may come first, and a twist may come after
        # the next pose; it belongs to the pose of its stamp.
        if self._controller.attach_twist(twist, self._seconds(stamp_ns)):
            self._pair_complete(stamp_ns)
        else:
            self._pending_twists[stamp_ns] = twist
            while len(self._pending_twists) > 32:  # twists whose poses were refused or lost
                del self._pending_twists[min(self._pending_twists)]

    def _pair_complete(self, stamp_ns: int) -> None:
        # Pairs complete in stamp order (each topic is delivered in order): every sample up
        # to this one has its pose and its twist.
        self._newest_pair_ns = max(self._newest_pair_ns, stamp_ns)
        self._planner_alive = True
        if self._pending_js is not None and stamp_ns > self._pending_stamp:
            pending, self._pending_js = self._pending_js, None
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
                self._lockstep_releases += 1
                if self._controller.has_desired:
                    self._planner_alive = False  # do not wait again before a new sample
                # The run is then no longer the offline simulation's (unless the planner
                # has finished and holds its goal): say so.
                self.get_logger().warning('lockstep: no desired sample within lockstep_wait '
                                          '(planner done, stalled or not matched yet): '
                                          'answering with the last one',
                                          throttle_duration_sec=5.0)
                self._answer(pending)

    # --- joint states ----------------------------------------------------------------------

    def on_joint_state_bytes(self, data: bytes) -> None:
        """Answer one serialized sensor_msgs/JointState with a command (thread-safe).

        The subscription's callback, and the direct path of a composed process.
        """
        with self._lock:
            self._last_js_time = self._now()
            self._watchdog_fired = False
            if self._lockstep:
                stamp = peek_stamp(data)
                # Wait for a complete sample stamped after this joint state (the planner
                # sends each one at least a step early, and pairs complete in order: the one
                # in force is then complete too), unless the planner seems gone; with no
                # desired pose at all yet (start, restart), wait at every joint state: sim
                # time then advances by at most a step per lockstep_wait until the planner
                # is matched.
                if (not self._controller.has_desired
                        or (self._planner_alive and self._newest_pair_ns <= stamp)):
                    if self._pending_js is not None:
                        self._answer(self._pending_js)  # superseded: answer it as it is
                    self._pending_js = data
                    self._pending_stamp = stamp
                    self._pending_since = time.monotonic()
                    return
            self._answer(data)

    def _answer(self, data: bytes) -> None:
        """Compute and publish the command (and tcp_pose, tracking_error) for one joint state."""
        # When the command goes out, on the wall's monotonic clock (the arm takes the newest
        # command when it arrives, whatever the ROS clock says); lockstep: on the stamps.
        sent = None if self._lockstep else time.monotonic()
        valid = False
        try:
            stamp_ns, q, q_dot, _ = self._decoder.decode(data)
            valid = True
        except KinematicsError as err:
            # No stamp to trust: the stop counts at the last valid joint state's time.
            stamp_ns = peek_stamp(data)
            out = zero_output(CycleStatus.INPUT_INVALID, f'invalid joint_states: {err}')
            self._controller.stopped(self._seconds(self._prev_js_stamp)
                                     if self._epoch_ns is not None else -math.inf, sent)
        else:
            self._prev_js_stamp = stamp_ns
            stamp = self._seconds(stamp_ns)
            now = stamp if self._lockstep else self._now()
            age = now - stamp_ns * 1e-9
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
        self._publish_command(out)
        if self._lockstep:
            # After the command; the answer carries it (the sim steps with it).
            self._answer_pub.publish(encode_joint_state(stamp_ns, self._joint_names, (),
                                                        out.q_dot))
            for answered in self.answer_sinks:
                answered(stamp_ns, out.q_dot)
        elif valid:
            self._latency.add(time.time() - stamp_ns * 1e-9)
        if out.T_base_tool is not None:
            # The receipt of this answer, stamped with the joint state it answers.
            self._err_pub.publish(self._err_encoder.encode(stamp_ns, out.ep.tolist(),
                                                           out.eo.tolist()))
            if (self._state_period_ns > 0
                    and not 0 <= stamp_ns - self._last_state_ns < self._state_period_ns):
                self._last_state_ns = stamp_ns
                T = out.T_base_tool
                self._tcp_pub.publish(encode_pose_stamped(
                    stamp_ns, self._frame_id, T[:3, 3],
                    quaternion_from_rotation_unchecked(T[:3, :3])))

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
        data = encode_float64_array(out.q_dot)
        self._cmd_pub.publish(data)
        for sink in self.command_sinks:
            sink(data)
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
        if self._lockstep:
            # The lockstep sim waits for every answer (and steps on its own timeout with
            # zero velocity after command_timeout of sim time): no arm runs on an old
            # command. And this node's clock (/clock) may lag the stamps it answers.
            return
        with self._lock:
            if self._watchdog_fired or self._now() - self._last_js_time <= self._js_timeout:
                return
            self._watchdog_fired = True
            out = zero_output(CycleStatus.INPUT_STALE,
                              f'no joint_states for {self._js_timeout} s')
            # On the joint states' time base (their stamps), which the ramp counts in; the
            # send time on the monotonic clock (in lockstep sends are counted on the stamps).
            self._controller.stopped(self._seconds(self._prev_js_stamp)
                                     if self._epoch_ns is not None else -math.inf,
                                     None if self._lockstep else time.monotonic())
            self._publish_command(out)
            self._cycles -= 1  # a watchdog command answers no joint state

    def _publish_diagnostics(self) -> None:
        out = self._last
        severity = _SEVERITY[out.status]
        self._last_reported_severity = severity
        values = {'status': out.status.value, 'model': self._controller.config.model.name,
                  'cycles': self._cycles,
                  'position_error_m': float(np.linalg.norm(out.ep)),
                  'orientation_error': float(np.linalg.norm(out.eo)),
                  'sigma_min': out.sigma_min, 'damping': out.damping,
                  'velocity_scale_applied': out.scale}
        values.update({f'cycles_{s.value}': n for s, n in self._counts.items() if n})
        if self._lockstep:
            values['lockstep_releases'] = self._lockstep_releases
        if self._latency.total:
            # Joint-state stamp to command sent, on this machine's clock (real time only).
            values['answer_latency_p50_ms'] = self._latency.percentile(0.5) * 1e3
            values['answer_latency_p99_ms'] = self._latency.percentile(0.99) * 1e3
            values['answer_latency_max_ms'] = self._latency.max_s * 1e3
        message = out.message or out.status.value
        if self._lockstep and self._epoch_ns is not None:
            # The stamp of the last joint state answered: this node's clock (/clock) may lag
            # the stamps in lockstep, which runs as fast as the loop can.
            stamp = TimeMsg(sec=self._prev_js_stamp // _NS, nanosec=self._prev_js_stamp % _NS)
        else:
            stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(diagnostic_array(stamp,
                                                self._diag_name,
                                                _LEVEL[severity], message, values,
                                                hardware_id=self._hardware_id))


def main(args: list[str] | None = None) -> int:
    """Run controller_node until SIGINT / SIGTERM; return the exit code."""
    return run_node(ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())

r"""planner_node: publishes the desired tool pose and twist of a quintic Cartesian plan.

Data flow (docs/design.md): ``joint_states`` -> (start pose by forward kinematics) -> plan ->
``desired_pose`` / ``desired_twist`` at rate_hz -> controller_node. Every decision (goal
queue, states, base / base_link, the lockstep grid, start_delay and wait_for_subscribers,
exit_when_done) is :class:`ur10_planner.runtime.PlannerRuntime`'s, whose docstring states the
behaviour; this module declares the parameters, converts messages, owns the timers and
publishes what the runtime returns. Times and stamps come from the node clock
(``use_sim_time`` works; in lockstep from the joint states' stamps); ``desired_pose`` and
``desired_twist`` of one tick carry the same stamp. With exit_when_done the node exits with
code 0 when done, or 1 when its parameter goal is rejected; an invalid parameter makes it
refuse to start (code 2).

Topics: subscribes ``joint_states`` (sensor_msgs/JointState, until the start pose is known;
in lockstep all of them), ``goal_pose`` (geometry_msgs/PoseStamped),
``controller_node/controller_state`` (ur10_msgs/ControllerState, for the action's feedback and
goal checks) and
``speed_scaling_state_broadcaster/speed_scaling`` (std_msgs/Float64, 0..1: the plan runs at
that factor times the live ``speed_scaling`` parameter, as
:meth:`ur10_planner.runtime.PlannerRuntime.on_speed_scaling` states; a value outside [0, 1]
is ignored with a warning); serves the action
``execute_motion`` (ur10_msgs/action/ExecuteMotion, :mod:`ur10_planner.planner_action_node`);
publishes ``desired_pose`` (geometry_msgs/PoseStamped), ``desired_twist``
(geometry_msgs/TwistStamped, base axes), ``planned_path`` (nav_msgs/Path, transient-local,
reliable, depth 1: the whole queued plan, each pose stamped with the time it is desired at),
``/diagnostics`` (state idle / moving / done / rejected, on change and at 1 Hz).

Another publisher of ``desired_pose`` / ``desired_twist`` (a second planner, seen by the
writer watch of :mod:`ur10_ros.writers`): no sample is published until it has been gone for
``writer_clear_time``; what the plan does meanwhile is the runtime's (its docstring).

Parameters: :data:`ur10_planner.config.PLANNER_PARAMETERS` (types, defaults, units, ranges;
generated reference in docs/parameters.md, defaults in config/planner_node.yaml). The desired
stream need not run at the loop rate, since the controller carries each sample to the
joint-state stamps (:class:`ur10_controller.pose_controller.PoseController`). In lockstep the
joint states are the planner's clock (:mod:`ur10_planner.lockstep_grid`).

Example::

    planner_node --ros-args --params-file config/planner_node.yaml \
        -p goal_position:='[0.5, 0.3, 0.8]' -p goal_euler:='[3.14159, 0.0, 0.0]'
"""

from __future__ import annotations

from collections.abc import Callable
import json
import math
import threading
import time
from typing import Any

from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Path
from rcl_interfaces.msg import SetParametersResult
from rclpy.duration import Duration
from rclpy.parameter import Parameter
from rclpy.qos import (
    DurabilityPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ur10_kinematics import KinematicsError, prefixed_joint_names
from ur10_planner.config import build_planner_settings, PLANNER_PARAMETERS
from ur10_planner.errors import PlannerError
from ur10_planner.goals import GoalOutcome
from ur10_planner.outputs import DesiredSample, Outputs, PlannedPath
from ur10_planner.planner_action_node import ExecuteMotionServer
from ur10_planner.replace_job import ReplaceJob, ReplaceResult
from ur10_planner.runtime import PlannerRuntime
from ur10_ros import topics
from ur10_ros.params import ParameterError
from ur10_ros.ros_node import (
    ConfigurationError,
    declare_schema,
    log_line,
    loop_publisher_qos,
    run_node,
    RuntimeNode,
)
from ur10_ros.status import LogLine, Severity, Status
from ur10_ros.wire import (
    encode_path,
    encode_pose_stamped,
    encode_twist_stamped,
    JointStateDecoder,
    peek_stamp,
)
from ur10_ros.writers import WriterGuard

NODE_NAME = 'planner_node'


class PlannerNode(RuntimeNode):
    """ROS shell around :class:`PlannerRuntime`: joint_states in, desired pose / twist out."""

    finish_keeps_process = False
    """True in a composed process: when this node finishes (exit_when_done) with code 0, the
    other nodes of the process go on (see :func:`ur10_ros.ros_node.run_nodes`)."""

    def __init__(self, local_joint_states: bool = False) -> None:
        """Declare the parameters and create the topics.

        Args:
            local_joint_states: True in a composed process: joint states come by direct
                calls (:meth:`on_joint_state_bytes`), and each desired sample is also handed
                to ``desired_sinks``.

        Raises:
            ConfigurationError: a parameter is invalid (the node refuses to start).
        """
        super().__init__(NODE_NAME)
        try:
            self.cfg = build_planner_settings(declare_schema(self, PLANNER_PARAMETERS))
        except PlannerError as err:
            raise ConfigurationError(str(err)) from err
        self.runtime = PlannerRuntime(self.cfg, self.clock_ns,
                                      sim_clock=bool(self.get_parameter('use_sim_time').value),
                                      defer_replace=True)
        """The planner's logic; called under ``lock``."""
        self.start_status('state', self.cfg.hardware_id)
        self.finished = False
        self.exit_code = 0
        self.desired_sinks: list[Callable[[bytes, bytes], None]] = []
        """Called with each desired sample (pose bytes, twist bytes) after it is published."""
        # Joint states may come from a composed sim's loop thread while timers run on the
        # executor's: one lock around the runtime.
        self.lock = threading.RLock()
        """Held around every call of the runtime."""

        path_qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                              reliability=ReliabilityPolicy.RELIABLE)
        self.path_pub = self.create_publisher(Path, topics.PLANNED_PATH, path_qos)
        self.lockstep = self.cfg.lockstep
        # Reliable with a deep history: a KEEP_LAST writer drops what a lagging reader (the
        # recorder) has not taken yet (see PUBLISHER_HISTORY_DEPTH).
        pub_qos = loop_publisher_qos(self.lockstep)
        self.pose_pub = self.create_publisher(PoseStamped, topics.DESIRED_POSE, pub_qos)
        self.twist_pub = self.create_publisher(TwistStamped, topics.DESIRED_TWIST, pub_qos)
        self._decoder = JointStateDecoder(prefixed_joint_names(self.cfg.tf_prefix))
        self._js_sub = None
        if not local_joint_states:
            self._js_sub = self.create_subscription(
                JointState, topics.JOINT_STATES, self.on_joint_state_bytes,
                QoSProfile(depth=self.runtime.joint_state_queue_depth,
                           reliability=ReliabilityPolicy.RELIABLE), raw=True)
        self.create_subscription(PoseStamped, topics.GOAL_POSE, self._on_goal_pose, 10)
        self.timer = (None if self.lockstep
                      else self.create_timer(1.0 / self.cfg.rate_hz, self._on_timer))
        self.diag_timer = self.create_timer(1.0, self._on_diag_timer)
        self.action = ExecuteMotionServer(self)
        """The ``execute_motion`` action server."""
        self._scaling_parameter = float(self.get_parameter('speed_scaling').value)
        self._scaling_topic = 1.0
        self.create_subscription(Float64, topics.SPEED_SCALING, self._on_speed_scaling, 10)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._apply_speed_scaling()
        self.writers = WriterGuard(
            self, {topics.DESIRED_POSE: 1, topics.DESIRED_TWIST: 1},
            float(self.get_parameter('writer_clear_time').value), self._on_writers)
        """Counts the publishers of the desired stream (one each: this node)."""
        self.get_logger().info(self.runtime.describe())

    # -- inputs -------------------------------------------------------------------------------

    def on_joint_state_bytes(self, data: bytes) -> None:
        """Take a serialized joint state: the start pose, and in lockstep the clock of the plan.

        The subscription's callback, and the direct path of a composed process.
        """
        rt = self.runtime
        if self.finished or not rt.wants_joint_states:
            return  # outside lockstep only the first joint state matters (no lock: no wait)
        with self.lock:
            try:
                if rt.started:  # only the stamp is needed now
                    stamp_ns, q = peek_stamp(data), None
                else:
                    stamp_ns, q, _, _ = self._decoder.decode(data)
            except KinematicsError as err:
                self.publish_outputs(rt.on_invalid_joint_state(str(err), self.clock_ns()))
                return
            self.publish_outputs(rt.on_joint_state(stamp_ns, q, self.clock_ns(),
                                                   self._subscribers))
        self._finish_if_exiting()

    def _on_goal_pose(self, msg: PoseStamped) -> None:
        p, o = msg.pose.position, msg.pose.orientation
        with self.lock:
            if not self.finished:
                self.publish_outputs(self.runtime.on_goal_pose(
                    (p.x, p.y, p.z), (o.x, o.y, o.z, o.w), msg.header.frame_id,
                    self.clock_ns()))
        self._finish_if_exiting()

    def _on_speed_scaling(self, msg: Float64) -> None:
        """The robot's speed slider (ur_robot_driver's speed_scaling_state_broadcaster)."""
        value = float(msg.data)
        if not (math.isfinite(value) and 0.0 <= value <= 1.0):
            self.get_logger().warning(
                f'ignoring {topics.SPEED_SCALING} {value!r}: not a number in [0, 1]',
                throttle_duration_sec=2.0)
            return
        self._scaling_topic = value
        self._apply_speed_scaling()

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Take a new speed_scaling (the only live parameter; rclpy refuses the others)."""
        for p in params:
            if p.name == 'speed_scaling':
                try:
                    value = float(PLANNER_PARAMETERS.parse({'speed_scaling': p.value})[
                        'speed_scaling'])
                except (ParameterError, TypeError, ValueError) as err:
                    return SetParametersResult(successful=False, reason=str(err))
                self._scaling_parameter = value
                self._apply_speed_scaling()
        return SetParametersResult(successful=True)

    def _apply_speed_scaling(self) -> None:
        with self.lock:
            if not self.finished:
                self.publish_outputs(self.runtime.on_speed_scaling(
                    self._scaling_topic * self._scaling_parameter, self.clock_ns()))

    def _on_timer(self) -> None:
        with self.lock:
            if self.finished:
                return
            self.publish_outputs(self.runtime.on_tick(self.clock_ns(), self._subscribers))
            if self._js_sub is not None and not self.runtime.wants_joint_states:
                # Only the start pose was needed: stop taking joint states (here, not in the
                # subscription's own callback).
                self.destroy_subscription(self._js_sub)
                self._js_sub = None
        self._finish_if_exiting()

    def _on_writers(self, blocked: bool, reason: str, line: tuple[Severity, str]) -> None:
        """Another planner appeared (goals abort, no samples) or has been gone a while."""
        log_line(self.get_logger(), *line)
        with self.lock:
            if not self.finished:
                self.publish_outputs(self.runtime.on_writer_conflict(
                    reason if blocked else '', self.clock_ns()))

    def _on_diag_timer(self) -> None:
        self._publish_current_status()

    def _publish_current_status(self, extra: dict[str, str] | None = None) -> None:
        """Publish the runtime's status now, with ``extra`` values added."""
        # A finished node is being destroyed; an executor may still deliver an event it had
        # queued for it (its publishers are gone).
        with self.lock:  # a composed sim's thread may be ticking the plan meanwhile
            if not self.finished:
                status = self.runtime.status(self.clock_ns())
                status.values.update(extra or {})
                self._publish_status(status)

    def clock_ns(self) -> int:
        """The node clock (ns)."""
        return int(self.get_clock().now().nanoseconds)

    def _subscribers(self) -> int:
        """Subscribers of both desired_pose and desired_twist (the fewer)."""
        return min(self.pose_pub.get_subscription_count(),
                   self.twist_pub.get_subscription_count())

    # -- outputs ------------------------------------------------------------------------------

    def publish_outputs(self, out: Outputs) -> None:
        """Publish and log what the runtime returned, in its order."""
        for event in out.events:
            if isinstance(event, DesiredSample):
                self._publish_sample(event)
            elif isinstance(event, Status):
                self._publish_status(event)
            elif isinstance(event, PlannedPath):
                self._publish_path(event)
            elif isinstance(event, GoalOutcome):
                self.action.on_outcome(event)
            elif isinstance(event, ReplaceJob):
                threading.Thread(target=self._plan_replace, args=(event,), daemon=True,
                                 name='planner_replace').start()
            else:
                self._log(event)

    def _plan_replace(self, job: ReplaceJob) -> None:
        """Plan a replace outside the lock (the samples go on meanwhile), then hand it back.

        A planning that fails is handed back as None (the runtime then stops first), so the
        goal always gets its outcome.
        """
        try:
            result: ReplaceResult | None = job.compute()
        except Exception as err:  # noqa: BLE001 (any failure: the goal must still end)
            self.get_logger().error(f'planning the replacement {job.key} failed: {err!r}')
            result = None
        with self.lock:
            if not self.finished:
                self.publish_outputs(self.runtime.on_replace_planned(job, result,
                                                                     self.clock_ns()))

    def _publish_sample(self, s: DesiredSample) -> None:
        if self.runtime.writer_conflict:
            return  # two streams mixed are nobody's: none of ours until the other is gone
        pose = encode_pose_stamped(s.stamp_ns, self.cfg.frame_id, s.T_base_tool[:3, 3],
                                   s.quaternion_xyzw)
        twist = encode_twist_stamped(s.stamp_ns, self.cfg.frame_id, s.twist)
        self.pose_pub.publish(pose)
        self.twist_pub.publish(twist)
        for sink in self.desired_sinks:
            sink(pose, twist)

    def _publish_path(self, path: PlannedPath) -> None:
        """Publish ``planned_path``; a plan that starts only now starts just before (real time).

        Such a plan's stamps move with its start; the path is encoded to CDR and sent right
        after (about 2 us a pose), so that its first samples follow at once. The encoding is
        :func:`ur10_ros.wire.encode_path`, pose by pose: rclpy's conversion of a Path message
        holds the GIL in one call for the whole path, which a composed sim's loop thread
        would wait for.
        """
        started = None
        header_ns, stamps_ns = path.stamp_ns, list(path.stamps_ns)
        if path.start_pending:
            started = self.runtime.start_plan(self.clock_ns())
            start_ns = self.runtime.plan_start_ns
            assert start_ns is not None
            shift = start_ns - path.start_ns
            header_ns, stamps_ns = start_ns, [s + shift for s in stamps_ns]
        self.path_pub.publish(encode_path(header_ns, self.cfg.frame_id, stamps_ns,
                                          path.T_base_tool[:, :3, 3].reshape(-1, 3),
                                          path.quaternions_xyzw))
        if started is not None:
            self.publish_outputs(started)

    def publish_goal_event(self, goal: dict[str, Any]) -> None:
        """Publish the planner's status with a ``goal`` value: an action goal's end (JSON)."""
        self._publish_current_status({'goal': json.dumps(goal)})

    def _publish_status(self, status: Status) -> None:
        self.publish_status(status)

    def _log(self, line: LogLine) -> None:
        log_line(self.get_logger(), int(line.level), line.text, line.throttle_s)

    def _finish_if_exiting(self) -> None:
        """Once the runtime asks to exit: deliver if it says so (outside the lock), finish."""
        request = self.runtime.exit
        if request is None or self.finished:
            return
        if request.deliver:
            self._wait_until_delivered()
        if request.message:
            self.get_logger().info(request.message)
        self.exit_code = request.code
        self.finished = True

    def _wait_until_delivered(self, timeout_s: float = 1.0) -> None:
        """Before exiting: give the desired poses and twists sent so far time to be delivered.

        Waits at most ``timeout_s`` (s) for every reliable subscriber to acknowledge them;
        without it the last pose / twist pair can die with the process before a recorder
        has it. Fast DDS confirms deliveries at its writers' heartbeats (every 0.1 s with the
        project's profile, config/fastdds_lease.xml; 3 s without it, when the wait ends at the
        timeout with the data long delivered: that is logged, not warned). It polls in 1 ms
        waits: rclpy holds the GIL while it waits, and in a
        composed process the sim's loop thread must go on meanwhile.
        """
        deadline = time.monotonic() + timeout_s
        poll = Duration(nanoseconds=1_000_000)
        for pub in (self.pose_pub, self.twist_pub):
            while not pub.wait_for_all_acked(poll):
                if time.monotonic() >= deadline:
                    self.get_logger().info(f'{pub.topic_name}: delivery of the last samples not '
                                           f'confirmed within {timeout_s} s (DDS confirms at '
                                           'its heartbeats)')
                    return
                time.sleep(0.01)


def main(args: list[str] | None = None) -> int:
    """Run the planner node (console script ``planner_node``); returns the exit code."""
    return run_node(PlannerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())

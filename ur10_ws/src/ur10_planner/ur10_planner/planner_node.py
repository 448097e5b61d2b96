r"""planner_node: publishes the desired tool pose and twist of a quintic Cartesian plan.

Data flow (DESIGN.md): ``joint_states`` -> (start pose by forward kinematics) -> plan ->
``desired_pose`` / ``desired_twist`` at rate_hz -> controller_node. The math is the ROS-free
core (:mod:`ur10_planner.segment`, :mod:`ur10_planner.plan`, :mod:`ur10_planner.config`).

Behaviour:

* The start pose is the forward kinematics of the first ``joint_states`` (joints mapped by
  name), so the first desired pose equals the actual tool pose: no jump. From then on the node
  publishes at rate_hz; while idle it holds that pose with zero twist.
* A goal comes from the goal_* parameters (started start_delay s after the first joint_states)
  and/or from ``goal_pose`` messages at any time. A goal received while moving is QUEUED: it
  becomes the next waypoint and its segment starts when the current motion reaches rest, so
  the velocity stays continuous (no preemption). A goal received when idle or done starts at
  once from the last desired pose.
* Invalid goals (NaN, zero or non-unit quaternion, a frame other than frame_id) and
  unreachable ones (no IK solution at the goal or at one of reachability_samples points along
  the straight path) are rejected with an error log naming the problem and an ERROR status on
  ``/diagnostics``; the node never moves toward them.
* After the motion it keeps publishing the final pose with zero twist (the controller keeps
  converging); with exit_when_done it exits (code 0) hold_time s after the motion ends (once
  every reliable subscriber has acknowledged its last samples, or 1 s later), or with code 1
  when its parameter goal is rejected.
* Times and stamps come from the node clock (``use_sim_time`` works); ``desired_pose`` and
  ``desired_twist`` of one tick carry the same stamp.

Topics: subscribes ``joint_states`` (sensor_msgs/JointState, until the start pose is known;
in lockstep all of them), ``goal_pose``
(geometry_msgs/PoseStamped); publishes ``desired_pose`` (geometry_msgs/PoseStamped),
``desired_twist`` (geometry_msgs/TwistStamped, base axes), ``planned_path`` (nav_msgs/Path,
transient-local, reliable, depth 1: the whole queued plan, each pose stamped with the time it is
desired at), ``/diagnostics`` (state idle / moving / done / rejected, on change and at 1 Hz).

Parameters: :data:`ur10_planner.config.PLANNER_PARAMETERS` (types, defaults, units, ranges;
generated reference in docs/parameters.md, defaults in config/planner_node.yaml). The desired
stream need not run at the loop rate: the controller carries each sample to the joint-state
stamps (second-order hold). In lockstep the samples lie on a grid of 1 / rate_hz from the first
joint state's stamp, and each joint state triggers those up to two periods (of the grid or of
the joint states, whichever is longer) after its stamp, so that the controller has the sample
in force and the one after it before it answers.

Example::

    planner_node --ros-args --params-file config/planner_node.yaml \
        -p goal_position:='[0.5, 0.3, 0.8]' -p goal_euler:='[3.14159, 0.0, 0.0]'
"""

from __future__ import annotations

from collections.abc import Callable
import threading
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Path
import numpy as np
from numpy.typing import NDArray
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rclpy.time import Time
from sensor_msgs.msg import JointState

from ur10_kinematics import forward_kinematics, JOINT_NAMES, KinematicsError
from ur10_kinematics.rotations import quaternion_from_rotation_unchecked
from ur10_planner.config import (
    build_config,
    check_reachable,
    PLANNER_PARAMETERS,
    time_segment,
)
from ur10_planner.errors import InvalidPoseError, PlannerError
from ur10_planner.plan import CartesianPlan
from ur10_ros.node import (
    ConfigurationError,
    declare_schema,
    diagnostic_array,
    ERROR,
    loop_publisher_qos,
    OK,
    pose_from_msg,
    pose_to_msg,
    run_node,
)
from ur10_ros.wire import (
    encode_pose_stamped,
    encode_twist_stamped,
    JointStateDecoder,
    peek_stamp,
)

NODE_NAME = 'planner_node'
_BASE_FRAMES = ('base', 'base_link')
_HALF_TURN_Z = np.diag([-1.0, -1.0, 1.0, 1.0])
"""Pose of ``base`` in ``base_link`` (and back): a half turn about z, as in ur_description."""
_ZERO_TWIST = np.zeros(6)


class PlannerNode(Node):
    """ROS shell around :class:`CartesianPlan`: joint_states in, desired pose / twist out."""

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
            self.cfg = build_config(declare_schema(self, PLANNER_PARAMETERS))
        except PlannerError as err:
            raise ConfigurationError(str(err)) from err
        self._diag_name = f'{self.get_fully_qualified_name()}: state'
        self.finished = False
        self.exit_code = 0
        self.state = 'idle'
        self.detail = 'waiting for joint_states'
        self.last_rejection = ''
        self.hold_T: NDArray[np.float64] | None = None  # pose held when not moving
        self.q_ref: NDArray[np.float64] | None = None   # IK branch at the last queued goal
        self.plan: CartesianPlan | None = None
        self.plan_start: Time | None = None
        self.waypoints: list[NDArray[np.float64]] = []
        self.durations: list[float] = []
        self.pending: list[tuple[NDArray[np.float64], str]] = []
        self.param_goal_at: Time | None = None
        self.done_at: Time | None = None
        self.ticks = 0
        self.desired_sinks: list[Callable[[bytes, bytes], None]] = []
        """Called with each desired sample (pose bytes, twist bytes) after it is published."""
        # Joint states may come from a composed sim's loop thread while timers run on the
        # executor's: one lock around the planner's state.
        self._lock = threading.RLock()
        self._exiting = False

        path_qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                              reliability=ReliabilityPolicy.RELIABLE)
        self.path_pub = self.create_publisher(Path, 'planned_path', path_qos)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.lockstep = self.cfg.lockstep
        # Reliable with a deep history: a KEEP_LAST writer drops what a lagging reader (the
        # recorder) has not taken yet (see PUBLISHER_HISTORY_DEPTH).
        pub_qos = loop_publisher_qos(self.lockstep)
        self.pose_pub = self.create_publisher(PoseStamped, 'desired_pose', pub_qos)
        self.twist_pub = self.create_publisher(TwistStamped, 'desired_twist', pub_qos)
        self._tick_time: Time | None = None
        self._period_ns = int(round(1e9 / self.cfg.rate_hz))
        self._next_grid_ns: int | None = None  # lockstep: the next sample's stamp
        self._js_period_ns = 0                  # lockstep: the joint states' period
        self._last_js_ns: int | None = None
        self._decoder = JointStateDecoder(JOINT_NAMES)
        self._js_sub = None
        if not local_joint_states:
            self._js_sub = self.create_subscription(
                JointState, 'joint_states', self.on_joint_state_bytes,
                QoSProfile(depth=100 if self.lockstep else 1,
                           reliability=ReliabilityPolicy.RELIABLE), raw=True)
        self.create_subscription(PoseStamped, 'goal_pose', self._on_goal_pose, 10)
        self.timer = (None if self.lockstep
                      else self.create_timer(1.0 / self.cfg.rate_hz, self._on_timer))
        self.diag_timer = self.create_timer(1.0, self._on_diag_timer)
        goal = 'none (waiting for goal_pose)' if self.cfg.goal_T_base_tool is None else (
            f'{np.round(self.cfg.goal_T_base_tool[:3, 3], 4).tolist()} m')
        self.get_logger().info(
            f'model {self.cfg.model!r}, {self.cfg.rate_hz:g} Hz, frame {self.cfg.frame_id!r}, '
            f'goal {goal}; waiting for joint_states')

    # -- inputs -------------------------------------------------------------------------------

    def on_joint_state_bytes(self, data: bytes) -> None:
        """Take a serialized joint state: the start pose, and in lockstep the clock of the plan.

        The subscription's callback, and the direct path of a composed process.
        """
        if self.finished or (self.hold_T is not None and not self.lockstep):
            return  # outside lockstep only the first joint state matters (no lock: no wait)
        with self._lock:
            self._take_joint_state(data)
        self._finish_if_exiting()

    def _take_joint_state(self, data: bytes) -> None:
        """The start pose from the first joint state; in lockstep, the samples each one needs."""
        if self.hold_T is not None:
            self._lockstep_ticks(data)
            return
        try:
            stamp_ns, q, _, _ = self._decoder.decode(data)
            T = forward_kinematics(q, self.cfg.model)
        except KinematicsError as err:
            self.get_logger().warning(f'ignoring joint_states: {err}',
                                      throttle_duration_sec=2.0)
            return
        self.hold_T = T
        self.q_ref = q
        if self.lockstep:
            self._tick_time = Time(nanoseconds=stamp_ns,
                                   clock_type=self.get_clock().clock_type)
            self._next_grid_ns = stamp_ns
        now = self._now()
        self.detail = 'holding the start pose'
        self.get_logger().info(
            f'start pose {np.round(T[:3, 3], 4).tolist()} m from joint_states')
        if self.cfg.goal_T_base_tool is not None:
            self.param_goal_at = now + Duration(seconds=self.cfg.start_delay)
        pending, self.pending = self.pending, []
        for T_goal, source in pending:
            self._add_goal(T_goal, source)
        self._publish_diagnostics()
        if self.lockstep:
            self._lockstep_ticks(data)

    def _lockstep_ticks(self, data: bytes) -> None:
        """Lockstep: publish the grid samples up to two periods after this joint state."""
        stamp_ns = peek_stamp(data)
        if self._last_js_ns is not None and stamp_ns > self._last_js_ns:
            self._js_period_ns = stamp_ns - self._last_js_ns
        self._last_js_ns = stamp_ns
        assert self._next_grid_ns is not None
        horizon = stamp_ns + 2 * max(self._period_ns, self._js_period_ns)
        clock_type = self.get_clock().clock_type
        while self._next_grid_ns <= horizon and not self._exiting:
            self._tick(Time(nanoseconds=self._next_grid_ns, clock_type=clock_type))
            self._next_grid_ns += self._period_ns

    def _on_goal_pose(self, msg: PoseStamped) -> None:
        with self._lock:
            if not self.finished:
                self._goal_pose(msg)

    def _goal_pose(self, msg: PoseStamped) -> None:
        frame = msg.header.frame_id
        try:
            T_goal = pose_from_msg(msg)
            if frame in _BASE_FRAMES and self.cfg.frame_id in _BASE_FRAMES:
                # base_link and base differ by a fixed half turn about z (ur_description).
                if frame != self.cfg.frame_id:
                    T_goal = _HALF_TURN_Z @ T_goal
            elif frame and frame != self.cfg.frame_id:
                raise InvalidPoseError(
                    f'goal_pose is in frame {frame!r}, expected {self.cfg.frame_id!r} '
                    "(or 'base' / 'base_link'; no TF lookup here)")
        except (KinematicsError, PlannerError) as err:
            self._reject(f'invalid goal_pose: {err}', 'goal_pose')
            return
        if self.hold_T is None:
            self.pending.append((T_goal, 'goal_pose'))
            self.get_logger().info('goal_pose queued until the first joint_states')
            return
        self._add_goal(T_goal, 'goal_pose')

    # -- planning -----------------------------------------------------------------------------

    def _add_goal(self, T_goal: NDArray[np.float64], source: str) -> None:
        assert self.hold_T is not None and self.q_ref is not None
        moving = self.plan is not None
        T_from = self.plan.T_goal if self.plan is not None else self.hold_T
        try:
            seg = time_segment(T_from, T_goal, self.cfg)
            q_goal = check_reachable(seg, self.q_ref, self.cfg.model,
                                     self.cfg.reachability_samples)
        except PlannerError as err:
            self._reject(f'{source} goal {np.round(T_goal[:3, 3], 4).tolist()} m rejected: '
                         f'{err}', source)
            return
        now = self._now()
        if self.plan is None:
            self.waypoints, self.durations = [], []
            self.plan_start = now
            T_plan_start = self.hold_T
        else:
            T_plan_start = self.plan.T_start
        self.waypoints.append(seg.T_goal)
        self.durations.append(seg.duration)
        self.plan = CartesianPlan(T_plan_start, self.waypoints, durations=self.durations)
        self.q_ref = q_goal
        self.state = 'moving'
        self.last_rejection = ''
        self.done_at = None
        self.detail = (f'{"queued" if moving else "moving to"} {source} goal '
                       f'{np.round(seg.T_goal[:3, 3], 4).tolist()} m in {seg.duration:.3f} s')
        self.get_logger().info(self.detail)
        self._publish_path()
        self._publish_diagnostics()

    def _reject(self, message: str, source: str) -> None:
        self.get_logger().error(message)
        self.last_rejection = message
        if self.plan is None:
            self.state = 'rejected'
            self.detail = message
        self._publish_diagnostics(level=ERROR, message=message)
        if source == 'parameter' and self.cfg.exit_when_done:
            self.exit_code = 1
            self.finished = True

    # -- outputs ------------------------------------------------------------------------------

    def _on_timer(self) -> None:
        with self._lock:
            if self.hold_T is None or self._exiting or self.finished:
                return
            if self._js_sub is not None:
                # Outside lockstep only the start pose is needed: stop taking joint states
                # (here, not in the subscription's own callback).
                self.destroy_subscription(self._js_sub)
                self._js_sub = None
            self._tick(self.get_clock().now())
        self._finish_if_exiting()

    def _now(self) -> Time:
        """The time of the current tick in lockstep mode, else the node clock."""
        if self.lockstep and self._tick_time is not None:
            return self._tick_time
        return self.get_clock().now()

    def _tick(self, now: Time) -> None:
        """Publish the desired sample for time ``now`` (and start / finish motions)."""
        self._tick_time = now
        if (self.param_goal_at is not None and now >= self.param_goal_at
                and self._subscribers_ready()):
            self.param_goal_at = None
            assert self.cfg.goal_T_base_tool is not None
            self._add_goal(self.cfg.goal_T_base_tool, 'parameter')
        stamp = now.nanoseconds
        if self.plan is not None and self.plan_start is not None:
            t = (now - self.plan_start).nanoseconds * 1e-9
            s = self.plan.sample(t)
            self._publish_pose(s.T_base_tool, s.twist, stamp, s.quaternion_xyzw)
            if t >= self.plan.duration:
                self.hold_T = self.plan.T_goal
                self.plan = None
                self.state = 'done'
                self.done_at = now
                self.detail = f'reached {np.round(self.hold_T[:3, 3], 4).tolist()} m'
                self.get_logger().info(f'motion done: {self.detail}')
                self._publish_diagnostics()
        else:
            self._publish_pose(self.hold_T, _ZERO_TWIST, stamp)
        if (self.cfg.exit_when_done and self.state == 'done' and self.done_at is not None
                and self.param_goal_at is None and not self.pending
                and (now - self.done_at).nanoseconds * 1e-9 >= self.cfg.hold_time):
            self._exiting = True  # the caller finishes, outside the lock (it may wait 1 s)

    def _finish_if_exiting(self) -> None:
        """After a tick that ended the hold of exit_when_done: deliver, then finish."""
        if self._exiting and not self.finished:
            self._wait_until_delivered()
            self.get_logger().info('exit_when_done: exiting')
            self.finished = True

    def _wait_until_delivered(self, timeout_s: float = 1.0) -> None:
        """Before exiting: give the desired poses and twists sent so far time to be delivered.

        Waits at most ``timeout_s`` (s) for every reliable subscriber to acknowledge them;
        without it the last pose / twist pair can die with the process before a recorder
        has it. Fast DDS confirms deliveries at its writers' heartbeats (every 3 s), so the
        wait often ends at the timeout with the data long delivered: that is logged, not
        warned. It polls in 1 ms waits: rclpy holds the GIL while it waits, and in a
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

    def _subscribers_ready(self) -> bool:
        """True when desired_pose and desired_twist have wait_for_subscribers subscribers.

        DDS discovery between processes started together can take seconds; a graph script
        sets this (controller + recorder = 2) so that nobody misses the start of the motion.
        """
        need = self.cfg.wait_for_subscribers
        have = min(self.pose_pub.get_subscription_count(),
                   self.twist_pub.get_subscription_count())
        if have >= need:
            return True
        self.get_logger().info(f'waiting for {need} subscribers of desired_pose / desired_twist '
                               f'(have {have})', throttle_duration_sec=1.0)
        return False

    def _publish_pose(self, T_base_tool: NDArray[np.float64], twist: NDArray[np.float64],
                      stamp_ns: int, quaternion_xyzw: NDArray[np.float64] | None = None) -> None:
        """Publish one desired sample (the planner's own poses: exact rotations, no check)."""
        if quaternion_xyzw is None:
            quaternion_xyzw = quaternion_from_rotation_unchecked(T_base_tool[:3, :3])
        pose = encode_pose_stamped(stamp_ns, self.cfg.frame_id, T_base_tool[:3, 3],
                                   quaternion_xyzw)
        twist_bytes = encode_twist_stamped(stamp_ns, self.cfg.frame_id, twist)
        self.pose_pub.publish(pose)
        self.twist_pub.publish(twist_bytes)
        for sink in self.desired_sinks:
            sink(pose, twist_bytes)
        self.ticks += 1

    def _publish_path(self) -> None:
        assert self.plan is not None and self.plan_start is not None
        times = np.concatenate([
            start + np.linspace(0.0, seg.duration, self.cfg.path_samples)
            for start, seg in zip(self.plan.start_times, self.plan.segments)])
        T_all = self.plan.sample(times).T_base_tool
        path = Path()
        path.header.stamp = self._now().to_msg()
        path.header.frame_id = self.cfg.frame_id
        for t, T in zip(times, T_all):
            stamp = (self.plan_start + Duration(nanoseconds=int(round(t * 1e9)))).to_msg()
            path.poses.append(pose_to_msg(T, stamp, self.cfg.frame_id))
        self.path_pub.publish(path)

    def _on_diag_timer(self) -> None:
        # A finished node is being destroyed; an executor may still deliver an event it had
        # queued for it (its publishers are gone).
        with self._lock:  # a composed sim's thread may be ticking the plan meanwhile
            if not self.finished:
                self._publish_diagnostics()

    def _publish_diagnostics(self, level: int | None = None, message: str | None = None) -> None:
        if level is None:
            level = ERROR if self.state == 'rejected' else OK
        values: dict[str, Any] = {
            'state': self.state, 'model': self.cfg.model, 'frame_id': self.cfg.frame_id,
            'rate_hz': self.cfg.rate_hz, 'published': self.ticks,
            'queued_waypoints': len(self.waypoints) if self.plan is not None else 0,
        }
        if self.plan is not None and self.plan_start is not None:
            t = (self._now() - self.plan_start).nanoseconds * 1e-9
            values['progress'] = min(t / self.plan.duration, 1.0) if self.plan.duration else 1.0
            values['duration'] = self.plan.duration
        if self.last_rejection:
            values['last_rejection'] = self.last_rejection
        text = message or f'{self.state}: {self.detail}'
        self.diag_pub.publish(diagnostic_array(self._now().to_msg(),
                                               self._diag_name, level, text, values,
                                               hardware_id=self.cfg.hardware_id))


def main(args: list[str] | None = None) -> int:
    """Run the planner node (console script ``planner_node``); returns the exit code."""
    return run_node(PlannerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())

"""sim_node: a kinematic UR10 that stands in for ur_robot_driver.

Data flow: subscribes ``forward_velocity_controller/commands`` (std_msgs/Float64MultiArray,
six joint velocities in rad/s, joint order of the model: the interface of ur_robot_driver's
forward_velocity_controller), integrates them with :class:`KinematicSimulator` and publishes
``joint_states`` (sensor_msgs/JointState: names, positions, velocities, stamp) at ``rate_hz``.
Status on ``/diagnostics`` once a second.

Parameters (all read once at start):
    model (string, 'report'): DH preset, 'report' or 'ur' (the joint angles it publishes).
    rate_hz (double, 500.0, [1, 5000]): joint_states rate and integration rate, Hz.
    command_timeout (double, 0.1, (0, 10] s): after this without a command the arm stops.
    initial_positions (double[6], see below): start configuration, rad, model convention.
    initial_tool_position (double[3], empty): start from this tool position (m, base
        frame) instead, through inverse kinematics ...
    initial_tool_orientation_xyzw (double[4], empty) / initial_tool_euler (double[3], empty)
        + initial_tool_euler_convention ('xyz_intrinsic' or 'rpy'): ... with this orientation,
    initial_branch_reference (double[6], = initial_positions): ... choosing the IK solution
        closest to this configuration (the branch: shoulder, elbow, wrist).
    frame_id (string, ''): header frame of joint_states (empty, as ur_robot_driver).
    lockstep (bool, false): deterministic mode. The node publishes ``/clock`` (sim time,
        starting at 1 s, one period per step) and advances one step only when the command
        answering the latest joint_states has arrived (controller_node in lockstep mode
        confirms each answer on ``lockstep_answer``, std_msgs/Header stamped with the joint
        state it answers), or after ``lockstep_timeout`` wall seconds without one. The other
        nodes run with ``use_sim_time:=true``; the graph then runs as fast as it can compute.
    lockstep_timeout (double, 5.0 s): see lockstep (long: a step taken on this timeout
        breaks the exact equality with the offline simulation).

Refused commands (not 6 values, NaN or inf) are logged (throttled), counted on /diagnostics,
and stop the arm (the velocity becomes zero): a sender that emits garbage is not trusted.
"""

from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header

from ur10_kinematics.errors import KinematicsError
from ur10_kinematics.model import get_model
from ur10_kinematics.ros_node import (
    ConfigurationError,
    declare,
    diagnostic_array,
    ERROR,
    OK,
    PUBLISHER_HISTORY_DEPTH,
    require,
    run_node,
    WARN,
)
from ur10_kinematics.rotations import rotation_from_euler, rotation_from_quaternion
from ur10_kinematics.simulator import KinematicSimulator, StepReport

DEFAULT_INITIAL_POSITIONS = [0.0, 0.5, 1.2, -0.3, 1.5707963267948966, 0.0]
"""rad, report convention: an elbow-bent pose well away from singularities."""


class SimNode(Node):
    """Kinematic simulator node (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__('sim_node')
        model_name = declare(self, 'model', 'report', "DH preset: 'report' or 'ur'")
        rate = declare(self, 'rate_hz', 500.0, 'joint_states and integration rate, Hz', 1.0,
                       5000.0)
        timeout = declare(self, 'command_timeout', 0.1,
                          'seconds without a command after which the arm stops', 1e-3, 10.0)
        q0 = declare(self, 'initial_positions', list(DEFAULT_INITIAL_POSITIONS),
                     'initial joint positions, rad, model convention (6 values)')
        position = declare(self, 'initial_tool_position', [float('nan')],
                           'start at this tool position (m, base frame) via IK; [nan] = unused')
        quat = declare(self, 'initial_tool_orientation_xyzw', [float('nan')],
                       'orientation (x, y, z, w) of the initial tool pose; [nan] = unused')
        euler = declare(self, 'initial_tool_euler', [float('nan')],
                        'orientation of the initial tool pose as Euler angles, rad')
        convention = declare(self, 'initial_tool_euler_convention', 'xyz_intrinsic',
                             "convention of initial_tool_euler: 'xyz_intrinsic' (Rx Ry Rz) or "
                             "'rpy' (Rz Ry Rx)")
        branch = declare(self, 'initial_branch_reference', [float('nan')],
                         'IK branch: the solution closest to this configuration (rad, 6 '
                         'values); [nan] = initial_positions')
        self._frame_id = declare(self, 'frame_id', '', 'header frame_id of joint_states')
        self._lockstep = declare(self, 'lockstep', False,
                                 'deterministic mode: publish /clock and step only when the '
                                 'command answering the last joint_states has arrived')
        self._lockstep_timeout = declare(self, 'lockstep_timeout', 5.0,
                                         'lockstep: wall seconds to wait for a command before '
                                         'stepping without one', 1e-3, 60.0)
        try:
            model = get_model(model_name)
            require(len(q0) == 6, f'initial_positions needs 6 values, got {len(q0)}')
            if _given(position):
                require(len(position) == 3,
                        f'initial_tool_position needs 3 values, got {len(position)}')
                T = np.eye(4)
                T[:3, 3] = position
                if _given(quat):
                    T[:3, :3] = rotation_from_quaternion(quat)
                elif _given(euler):
                    T[:3, :3] = rotation_from_euler(euler, convention)
                else:
                    raise ConfigurationError('initial_tool_position needs '
                                             'initial_tool_orientation_xyzw or initial_tool_euler')
                ref = branch if _given(branch) else q0
                require(len(ref) == 6, 'initial_branch_reference needs 6 values')
                self._sim = KinematicSimulator.from_tool_pose(T, ref, model, timeout)
            else:
                self._sim = KinematicSimulator.from_joint_positions(q0, model, timeout)
        except KinematicsError as err:
            raise ConfigurationError(str(err)) from err
        self._model = model
        self._dt_nominal = 1.0 / rate
        self._refused = 0
        self._accepted = 0
        self._published = 0
        self._timeouts = 0
        self._velocity_clamps = 0
        self._position_clamps = 0
        self._last_refusal = ''
        self._was_timed_out = True
        # Published reliable with a deep history: a KEEP_LAST writer drops what a lagging
        # reader (the recorder) has not taken yet (see PUBLISHER_HISTORY_DEPTH). Subscribed
        # with a shallow one: a late sim applies the newest commands, not a backlog.
        pub_qos = QoSProfile(depth=PUBLISHER_HISTORY_DEPTH,
                             reliability=ReliabilityPolicy.RELIABLE)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self._js_pub = self.create_publisher(JointState, 'joint_states', pub_qos)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(Float64MultiArray, 'forward_velocity_controller/commands',
                                 self._on_command, qos)
        self._js = JointState()
        self._js.name = list(model.joint_names)
        self._last_step = self.get_clock().now()
        self.create_timer(1.0, self._publish_diagnostics)
        if self._lockstep:
            # Sim time starts at 1 s (0 means 'unset' to some ROS tools) and advances by
            # exactly one period per step, in integer nanoseconds.
            self._clock_pub = self.create_publisher(Clock, '/clock', 10)
            # controller_node (lockstep) stamps each answer here with the joint state it
            # answers: only the answer to the latest joint state advances the sim.
            self.create_subscription(Header, 'lockstep_answer', self._on_answer, qos)
            self._answered_ns = -1
            self._command_since_step = False
            self._dt_ns = int(round(1e9 / rate))
            self._sim_ns = 1_000_000_000
            self._lockstep_timeouts = 0
            self._waiting_since = time.monotonic()
            self.create_timer(0.05, self._lockstep_watchdog)
        else:
            self.create_timer(self._dt_nominal, self._on_timer)
        mode = ' lockstep (publishes /clock)' if self._lockstep else ''
        self.get_logger().info(
            f'model {model.name}, {rate:g} Hz{mode}, start q = '
            f'{np.round(self._sim.q, 6).tolist()} rad')
        self._publish_joint_states(self._now_time())

    def _now_time(self) -> Time:
        """Sim time in lockstep mode, else the node clock."""
        if self._lockstep:
            return Time(nanoseconds=self._sim_ns, clock_type=ClockType.ROS_TIME)
        return self.get_clock().now()

    def _lockstep_advance(self) -> None:
        """Integrate one period with the command in force, then publish /clock and joint_states."""
        t = self._sim_ns * 1e-9
        self._record(self._sim.step(t, self._dt_ns * 1e-9))
        self._sim_ns += self._dt_ns
        clock = Clock()
        clock.clock = self._now_time().to_msg()
        self._clock_pub.publish(clock)
        self._command_since_step = False
        self._publish_joint_states(self._now_time())
        self._waiting_since = time.monotonic()

    def _lockstep_watchdog(self) -> None:
        waited = time.monotonic() - self._waiting_since
        if not self._accepted and waited >= 0.2:
            # Nobody is commanding yet: offer the same state again, time stands still.
            self._publish_joint_states(self._now_time())
            self._waiting_since = time.monotonic()
            return
        if waited < self._lockstep_timeout:
            return
        if self._accepted:
            self._lockstep_timeouts += 1
            self.get_logger().warning(
                f'lockstep: no command for {self._lockstep_timeout} s; stepping without one',
                throttle_duration_sec=5.0)
            self._lockstep_advance()

    def _on_command(self, msg: Float64MultiArray) -> None:
        now = self._now_time().nanoseconds * 1e-9
        try:
            self._sim.set_command(msg.data, now)
            self._accepted += 1
        except KinematicsError as err:
            self._refused += 1
            self._last_refusal = str(err)
            self._sim.set_command(np.zeros(6), now)
            self.get_logger().error(f'refused command (arm stopped): {err}',
                                    throttle_duration_sec=1.0)
        if self._lockstep:
            self._command_since_step = True
            self._maybe_advance()

    def _on_answer(self, msg: Header) -> None:
        self._answered_ns = msg.stamp.sec * 1_000_000_000 + msg.stamp.nanosec
        self._maybe_advance()

    def _maybe_advance(self) -> None:
        """Lockstep: step once the command answering the latest joint state is in."""
        if self._command_since_step and self._answered_ns == self._sim_ns:
            self._lockstep_advance()

    def _on_timer(self) -> None:
        now = self.get_clock().now()
        dt = (now - self._last_step).nanoseconds * 1e-9
        self._last_step = now
        if dt <= 0.0:
            return
        # The whole elapsed time is integrated, as a real arm keeps moving while this process
        # is delayed; the command timeout still stops it (the core splits the step there).
        self._record(self._sim.step(now.nanoseconds * 1e-9 - dt, dt))
        self._publish_joint_states(now)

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

    def _publish_joint_states(self, now: Time) -> None:
        js = self._js
        js.header.stamp = now.to_msg()
        js.header.frame_id = self._frame_id
        js.position = self._sim.q.tolist()
        js.velocity = self._sim.q_dot.tolist()
        self._js_pub.publish(js)
        self._published += 1

    def _publish_diagnostics(self) -> None:
        level, message = OK, 'running'
        if self._refused:
            level, message = ERROR, f'{self._refused} command(s) refused: {self._last_refusal}'
        elif self._position_clamps or self._velocity_clamps:
            level, message = WARN, 'limits reached (see values)'
        elif self._was_timed_out:
            message = 'no recent command: holding still'
        values = {
            'cycles': self._published,  # joint_states published
            'commands_accepted': self._accepted, 'commands_refused': self._refused,
            'command_timeouts': self._timeouts, 'velocity_clamp_steps': self._velocity_clamps,
            'position_clamp_steps': self._position_clamps, 'model': self._model.name,
            'q': np.round(self._sim.q, 6).tolist(),
        }
        if self._lockstep:
            values['lockstep_sim_time_s'] = self._sim_ns * 1e-9
            values['lockstep_timeouts'] = self._lockstep_timeouts
        self._diag_pub.publish(diagnostic_array(self._now_time().to_msg(),
                                                'sim_node: simulator', level, message, values))


def _given(values: list[float]) -> bool:
    return len(values) > 0 and not all(math.isnan(v) for v in values)


def main(args: list[str] | None = None) -> int:
    """Run sim_node until SIGINT / SIGTERM; return the exit code."""
    return run_node(SimNode, args)


if __name__ == '__main__':
    raise SystemExit(main())

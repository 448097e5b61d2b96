"""Kinematic simulator core: integrates commanded joint velocities like a perfect UR arm.

This is what ``sim_node`` runs in place of ``ur_robot_driver``: it holds the joint state,
accepts velocity commands (rad/s, joint order of the model), clamps them to the model's speed
limits, stops at the position limits, and zeroes the velocity when no command arrived within
the command timeout (like the driver's ``robot_receive_timeout``). Time is passed in
explicitly (seconds), so the same core runs on wall time, ROS time or a lockstep clock.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ur10_kinematics.errors import InvalidInputError, JointLimitError
from ur10_kinematics.forward import ModelLike
from ur10_kinematics.inverse import closest_inverse_kinematics
from ur10_kinematics.model import DHModel, get_model
from ur10_kinematics.validation import as_finite_array

DEFAULT_COMMAND_TIMEOUT = 0.1
"""s: a command older than this no longer moves the arm (ur_robot_driver's default)."""


@dataclass
class StepReport:
    """What happened in one integration step.

    Attributes:
        q: joint positions after the step, rad.
        q_dot: joint velocities applied during the step, rad/s.
        velocity_clamped: joints whose command exceeded the speed limit.
        position_clamped: joints stopped at a position limit.
        timed_out: True when the command reached its timeout before the end of the step (or
            there was none): the velocity is zero at the end of the step.
    """

    q: NDArray[np.float64]
    q_dot: NDArray[np.float64]
    velocity_clamped: NDArray[np.bool_]
    position_clamped: NDArray[np.bool_]
    timed_out: bool


@dataclass
class KinematicSimulator:
    """State and integrator of a velocity-controlled arm.

    Attributes:
        model: the arm (limits and joint order).
        q: joint positions, rad, shape (6,).
        command_timeout: s; after this without a command the velocity is zero.
    """

    model: DHModel
    q: NDArray[np.float64]
    command_timeout: float = DEFAULT_COMMAND_TIMEOUT
    _command: NDArray[np.float64] = field(default_factory=lambda: np.zeros(6))
    _command_time: float | None = None
    q_dot: NDArray[np.float64] = field(default_factory=lambda: np.zeros(6))

    @classmethod
    def from_joint_positions(cls, q0: ArrayLike, model: ModelLike = 'report',
                             command_timeout: float = DEFAULT_COMMAND_TIMEOUT
                             ) -> KinematicSimulator:
        """Start at joint positions ``q0`` (rad, model convention).

        Raises:
            InvalidInputError: q0 not 6 finite numbers, or timeout not > 0.
            JointLimitError: q0 outside the model's position limits.
        """
        m = get_model(model)
        q = as_finite_array(q0, 'initial joint positions', shape=(6,)).copy()
        if not command_timeout > 0.0:
            raise InvalidInputError(f'command_timeout must be > 0 s, got {command_timeout}')
        lo, hi = m.lower_limits, m.upper_limits
        outside = (q < lo) | (q > hi)
        if outside.any():
            names = [m.joint_names[i] for i in np.flatnonzero(outside)]
            raise JointLimitError(f'initial joint positions outside the limits for {names}: '
                                  f'{q.tolist()}')
        return cls(model=m, q=q, command_timeout=command_timeout)

    @classmethod
    def from_tool_pose(cls, T_base_tool: ArrayLike, q_ref: ArrayLike,
                       model: ModelLike = 'report',
                       command_timeout: float = DEFAULT_COMMAND_TIMEOUT) -> KinematicSimulator:
        """Start at the IK solution of ``T_base_tool`` closest to ``q_ref`` (the branch).

        Raises:
            UnreachablePoseError: the pose has no IK solution.
        """
        m = get_model(model)
        q0 = closest_inverse_kinematics(T_base_tool, q_ref, m)
        return cls.from_joint_positions(q0, m, command_timeout)

    def validate_command(self, q_dot_cmd: ArrayLike) -> NDArray[np.float64]:
        """Return the command as a (6,) array, or raise without touching the state.

        Raises:
            InvalidInputError: not 6 values, or NaN / inf among them.
        """
        try:
            arr = np.asarray(q_dot_cmd, dtype=np.float64).ravel()
        except (TypeError, ValueError) as err:
            raise InvalidInputError(f'velocity command must be numeric: {err}') from err
        if arr.shape != (6,):
            raise InvalidInputError(
                f'velocity command must hold 6 values (one per joint: '
                f'{", ".join(self.model.joint_names)}), got {arr.shape[0]}')
        return as_finite_array(arr, 'velocity command', shape=(6,))

    def set_command(self, q_dot_cmd: ArrayLike, t: float) -> None:
        """Accept a velocity command (rad/s) received at time ``t`` (s).

        Raises:
            InvalidInputError: see :meth:`validate_command`; the previous command stays.
        """
        self._command = self.validate_command(q_dot_cmd).copy()
        self._command_time = float(t)

    def step(self, t: float, dt: float) -> StepReport:
        """Advance by ``dt`` seconds from time ``t`` holding the current command constant.

        The command acts until it is ``command_timeout`` old, so a step that crosses the
        timeout integrates only the part before it (then the arm stands still), exactly as a
        long step made of many short ones would.

        Args:
            t: s, the time at the start of the step.
            dt: s, > 0.

        Returns:
            A :class:`StepReport`; its q_dot is the velocity at the end of the step.
        """
        if not dt > 0.0:
            raise InvalidInputError(f'dt must be > 0 s, got {dt}')
        if self._command_time is None:
            active = 0.0
        else:
            active = min(dt, max(0.0, self._command_time + self.command_timeout - t))
        timed_out = active < dt
        m = self.model
        # Six joints in plain floats: numpy's per-call overhead would cost more than the
        # arithmetic, and this runs at the sim rate.
        q_new, q_dot, v_clamped, p_clamped = [], [], [], []
        for q_i, c_i, v_max, lo, hi in zip(self.q.tolist(), self._command.tolist(),
                                           m.qd_max, m.q_min, m.q_max):
            v_clamped.append(abs(c_i) > v_max and active > 0.0)
            v = min(max(c_i, -v_max), v_max) if active > 0.0 else 0.0
            x = q_i + v * active
            stop = x < lo or x > hi
            if stop:  # stopped at the limit
                x, v = min(max(x, lo), hi), 0.0
            p_clamped.append(stop)
            q_new.append(x)
            q_dot.append(0.0 if timed_out else v)
        self.q = np.array(q_new)
        self.q_dot = np.array(q_dot)
        return StepReport(q=self.q.copy(), q_dot=self.q_dot.copy(),
                          velocity_clamped=np.array(v_clamped),
                          position_clamped=np.array(p_clamped), timed_out=bool(timed_out))

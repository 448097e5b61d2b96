"""sim_node's parameters, described once, and the validated start of the simulated arm.

:data:`SIM_PARAMETERS` is the only description of sim_node's parameters (the node declares
them, the scenario loader and the tests parse plain mappings with it); :func:`build_sim_settings`
turns their values into a :class:`SimSettings` with the start configuration resolved, without
ROS.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ur10_kinematics.errors import KinematicsError
from ur10_kinematics.inverse import closest_inverse_kinematics
from ur10_kinematics.model import convert_joint_positions, DHModel, get_model
from ur10_kinematics.names import prefixed_frame, with_tf_prefix
from ur10_kinematics.rotations import pose_from_position_and_orientation
from ur10_ros.params import (
    loop_node_params,
    Param,
    ParameterError,
    ParameterSchema,
    WRITER_CLEAR_TIME_S,
)

DEFAULT_INITIAL_POSITIONS = (0.0, 0.5, 1.2, -0.3, 1.5707963267948966, 0.0)
"""rad, report convention: an elbow-bent pose well away from singularities. An unset
initial_positions is this pose in the node's convention (the same arm pose in both)."""

SIM_PARAMETERS = ParameterSchema('sim_node', 'ur10_sim', [
    *loop_node_params('the joint states it publishes', 'simulated'),
    Param('rate_hz', 500.0, 'Hz', 'joint_states and integration rate', low=1.0, high=5000.0),
    Param('command_timeout', 0.1, 's', 'the arm stops after this long without a command',
          low=1e-3, high=10.0),
    Param('initial_positions', (), 'rad', 'start configuration in the model convention; unset: '
          "the report's [0, 0.5, 1.2, -0.3, pi/2, 0] in the model convention", kind='float[]',
          lengths=(0, 6)),
    Param('initial_tool_position', (), 'm', 'start at this tool position (base frame) instead, '
          'by inverse kinematics', kind='float[]', lengths=(0, 3)),
    Param('initial_tool_orientation_xyzw', (), '', 'orientation of that start pose as a unit '
          'quaternion [x, y, z, w] (or give initial_tool_euler)', kind='float[]',
          lengths=(0, 4)),
    Param('initial_tool_euler', (), 'rad', 'orientation of that start pose as Euler angles in '
          'initial_tool_euler_convention', kind='float[]', lengths=(0, 3)),
    Param('initial_tool_euler_convention', 'xyz_intrinsic', '', "'xyz_intrinsic' (Rx Ry Rz) or "
          "'rpy' (Rz Ry Rx)", choices=('xyz_intrinsic', 'rpy')),
    Param('initial_branch_reference', (), 'rad', 'IK branch of the start pose: the solution '
          'closest to this configuration; unset: initial_positions', kind='float[]',
          lengths=(0, 6)),
    Param('frame_id', '', '', 'header frame_id of joint_states, without tf_prefix (empty, as '
          'ur_robot_driver)'),
    Param('lockstep', False, '', 'deterministic mode: publish /clock and step only when the '
          'command answering the last joint_states has arrived'),
    Param('lockstep_timeout', 5.0, 's', 'lockstep: wall seconds to wait for that command before '
          'stepping without one', low=1e-3, high=60.0),
])
"""Every sim_node parameter: the node declares these, :func:`build_sim_settings` parses them."""


@dataclass(frozen=True)
class SimSettings:
    """Validated sim_node settings (SI units, rad, the model's joint convention).

    Attributes:
        model: the DH preset whose joint convention it publishes, its joint names prefixed
            with tf_prefix.
        q_start: (6,) start configuration, rad.
        rate_hz: joint_states and integration rate, Hz.
        command_timeout: s without a command after which the arm stops.
        frame_id: header frame of joint_states (tf_prefix included; '' stays '').
        tf_prefix: the prefix of the joint and frame names.
        hardware_id: hardware_id of the /diagnostics status.
        lockstep: step on the controller's answers and publish /clock.
        lockstep_timeout: lockstep: wall seconds to wait for an answer.
        writer_clear_time: s a second commander must be gone before commands count again.
    """

    model: DHModel
    q_start: NDArray[np.float64] = field(compare=False)
    rate_hz: float
    command_timeout: float
    frame_id: str
    hardware_id: str
    lockstep: bool
    lockstep_timeout: float
    tf_prefix: str = ''
    writer_clear_time: float = WRITER_CLEAR_TIME_S


def build_sim_settings(params: Mapping[str, Any]) -> SimSettings:
    """Return the :class:`SimSettings` of a parameter-name -> value mapping.

    The start is ``initial_tool_position`` + one orientation through inverse kinematics (the
    solution closest to ``initial_branch_reference``) when given, else ``initial_positions``.

    Raises:
        ValueError: a bad or unknown parameter, an orientation missing or given twice, or an
            unreachable start pose (the message names it).
    """
    try:
        v = SIM_PARAMETERS.parse(params)
        model = with_tf_prefix(get_model(v['model']), v['tf_prefix'])
        frame_id = prefixed_frame(v['tf_prefix'], v['frame_id'])
        q0 = np.asarray(v['initial_positions'] or convert_joint_positions(
            np.asarray(DEFAULT_INITIAL_POSITIONS), 'report', model.name), dtype=np.float64)
        position = v['initial_tool_position']
        quat, euler = v['initial_tool_orientation_xyzw'], v['initial_tool_euler']
        if position:
            T = pose_from_position_and_orientation(position, quat, euler,
                                                   v['initial_tool_euler_convention'],
                                                   prefix='initial_tool_')
            ref = np.asarray(v['initial_branch_reference'] or q0, dtype=np.float64)
            q0 = closest_inverse_kinematics(T, ref, model)
        elif quat or euler:
            raise ValueError('an initial tool orientation is set but initial_tool_position '
                             'is not')
    except (ParameterError, KinematicsError) as err:
        raise ValueError(str(err)) from err
    return SimSettings(model=model, q_start=q0, rate_hz=v['rate_hz'],
                     command_timeout=v['command_timeout'], frame_id=frame_id,
                     hardware_id=v['hardware_id'], lockstep=v['lockstep'],
                     lockstep_timeout=v['lockstep_timeout'], tf_prefix=v['tf_prefix'],
                     writer_clear_time=v['writer_clear_time'])

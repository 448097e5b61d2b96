"""controller_node's parameters, described once, and the validated settings they give.

:data:`CONTROLLER_PARAMETERS` is the only description of controller_node's parameters: the
node declares them from it, and :func:`build_controller_settings` turns a plain mapping (the
declared values, a scenario's controller section, a test's dict) into the law's
:class:`~ur10_controller.controller_config.ControllerConfig` and the node's other settings, without
ROS.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ur10_controller.controller_config import ControllerConfig, DEFAULT_MAX_JOINT_ACCELERATION
from ur10_controller.errors import ControllerError
from ur10_kinematics import DHModel, get_model, KinematicsError, prefixed_frame, with_tf_prefix
from ur10_ros.params import loop_node_params, Param, ParameterError, ParameterSchema

CONTROLLER_PARAMETERS = ParameterSchema('controller_node', 'ur10_controller', [
    *loop_node_params('joint_states', 'controlled'),
    Param('kp', 0.5, '1/s', 'position gain Kp: a scalar, 3 diagonal values or a row-major 3x3 '
          'matrix, positive (semi-)definite', kind='float|float[]', lengths=(1, 3, 9), live=True),
    Param('ko', 1.0, '1/s', 'orientation gain Ko: a scalar, 3 diagonal values or a row-major '
          '3x3 matrix, positive (semi-)definite', kind='float|float[]', lengths=(1, 3, 9),
          live=True),
    Param('max_joint_acceleration', DEFAULT_MAX_JOINT_ACCELERATION, 'rad/s^2', 'bound on the '
          'change of the command per second, 1 or 6 values > 0 (.inf: none)',
          kind='float|float[]', lengths=(1, 6), live=True),
    Param('sigma_threshold', 0.04, '', 'smallest singular value of J where damping starts',
          low=1e-6, high=1.0, live=True),
    Param('max_damping', 0.04, '', 'damping at an exact singularity', low=0.0, high=1.0,
          live=True),
    Param('velocity_scale', 1.0, '', 'fraction of the joint speed limits the command may use',
          low=1e-3, high=1.0, live=True),
    Param('desired_timeout', 0.1, 's', 'desired input older than this is stale (the last '
          'desired pose is held, feedback only)', low=1e-3, high=10.0),
    Param('joint_state_timeout', 0.1, 's', 'watchdog: a zero command after this long without '
          'joint states (not in lockstep)', low=1e-3, high=10.0),
    Param('max_joint_state_age', 0.5, 's', 'refuse joint states stamped longer ago than this '
          'on our clock (0: off, for unsynchronized clocks; not in lockstep)', low=0.0,
          high=10.0),
    Param('frame_id', 'base', '', "frame of tcp_pose and controller_state, without tf_prefix "
          "(the DH base frame, UR's base)"),
    Param('state_publish_rate', 50.0, 'Hz', 'highest rate of tcp_pose, on the joint-state '
          'stamps (0: never)', low=0.0, high=10000.0),
    Param('lockstep', False, '', 'deterministic mode (with use_sim_time and sim_node lockstep): '
          'times are message stamps, and a joint state is answered once a complete desired '
          'pose + twist pair stamped after it has arrived'),
    Param('lockstep_wait', 0.5, 's', "lockstep: wall seconds a joint state waits for its "
          "desired sample (the planner may have exited); keep it below sim_node's "
          'lockstep_timeout', low=1e-3, high=60.0),
    Param('wait_for_subscribers', 0, '', 'zero velocity until commands has this many '
          'subscribers and tcp_pose and controller_state this many minus one (0: do not wait)',
          low=0, high=100),
])
"""Every controller_node parameter: the node declares these, the settings parse them."""


@dataclass(frozen=True)
class ControllerSettings:
    """Validated controller_node settings (SI units).

    Attributes:
        law: the eq 52 law's configuration (the live parameters and the model, its joint
            names prefixed with tf_prefix).
        desired_timeout: s; older desired input is stale.
        joint_state_timeout: s without joint states before the watchdog's zero command.
        max_joint_state_age: s; older joint states are refused (0: off).
        hardware_id: hardware_id of the /diagnostics status.
        frame_id: frame of tcp_pose and controller_state (tf_prefix included).
        tf_prefix: the prefix of the joint and frame names.
        state_publish_rate: Hz, highest tcp_pose rate (0: never).
        lockstep: deterministic mode.
        lockstep_wait: wall s a joint state waits for its desired sample in lockstep.
        wait_for_subscribers: subscribers commands needs before the first motion.
    """

    law: ControllerConfig
    desired_timeout: float
    joint_state_timeout: float
    max_joint_state_age: float
    hardware_id: str
    frame_id: str
    state_publish_rate: float
    lockstep: bool
    lockstep_wait: float
    wait_for_subscribers: int
    tf_prefix: str = ''


def law_config(values: Mapping[str, Any], model: str | DHModel) -> ControllerConfig:
    """The law's configuration from the live parameters' values (parsed).

    Raises:
        ControllerError, KinematicsError: a value the law refuses (e.g. a negative gain).
    """
    return ControllerConfig.create(
        values['kp'], values['ko'], model, values['sigma_threshold'], values['max_damping'],
        values['velocity_scale'], max_joint_acceleration=values['max_joint_acceleration'])


def build_controller_settings(params: Mapping[str, Any]) -> ControllerSettings:
    """Return the :class:`ControllerSettings` of a parameter-name -> value mapping.

    Missing names take their defaults (:data:`CONTROLLER_PARAMETERS`).

    Raises:
        ValueError: an unknown name or a bad value, naming the parameter.
    """
    try:
        v = CONTROLLER_PARAMETERS.parse(params)
        law = law_config(v, with_tf_prefix(get_model(v['model']), v['tf_prefix']))
        frame_id = prefixed_frame(v['tf_prefix'], v['frame_id'])
    except (ParameterError, ControllerError, KinematicsError) as err:
        raise ValueError(str(err)) from err
    return ControllerSettings(
        law=law, frame_id=frame_id, **{k: v[k] for k in (
            'desired_timeout', 'joint_state_timeout', 'max_joint_state_age', 'hardware_id',
            'state_publish_rate', 'lockstep', 'lockstep_wait', 'wait_for_subscribers',
            'tf_prefix')})

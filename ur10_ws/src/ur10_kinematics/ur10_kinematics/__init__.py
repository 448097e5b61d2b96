"""ur10_kinematics: the UR10 model, kinematics and kinematic simulator (numpy only, no ROS).

Public API (SI units, rad; poses are frames in the robot base frame, UR's ``base``)::

    from ur10_kinematics import forward_kinematics, geometric_jacobian, inverse_kinematics
    T_base_tool = forward_kinematics(q)               # (4, 4), or (N, 4, 4) for q (N, 6)
    J_base = geometric_jacobian(q)                    # (6, 6): [v; w] of the tool, base axes
    Q = inverse_kinematics(T_base_tool, q_ref=q)      # (k, 6), closest to q_ref first

The default model is the report's modified-DH UR10 (``'report'``); ``'ur'`` is Universal
Robots' own convention, the angles a real UR controller publishes.
"""

from ur10_kinematics.differential import (
    damping_for,
    DEFAULT_MAX_DAMPING,
    DEFAULT_SIGMA_THRESHOLD,
    DifferentialSolution,
    solve_inverse_differential,
)
from ur10_kinematics.errors import (
    InvalidInputError,
    InvalidQuaternionError,
    JointLimitError,
    KinematicsError,
    NotOrthonormalError,
    UnknownModelError,
    UnreachablePathError,
    UnreachablePoseError,
)
from ur10_kinematics.forward import (
    forward_kinematics,
    forward_kinematics_and_jacobian,
    generic_forward_kinematics_and_jacobian,
    geometric_jacobian,
    link_transforms,
)
from ur10_kinematics.inverse import (
    closest_inverse_kinematics,
    closest_inverse_kinematics_along,
    continuous_inverse_kinematics_along,
    ik_branch,
    inverse_kinematics,
)
from ur10_kinematics.model import (
    CB3_UR10,
    convert_joint_positions,
    DHModel,
    get_model,
    JOINT_NAMES,
    MODEL_PRESETS,
    REPORT_MODEL,
    UR_FROM_REPORT_OFFSET,
    UR_MODEL,
    URGeometry,
    wrap_to_pi,
)
from ur10_kinematics.rotations import (
    axis_angle_from_rotation,
    EULER_CONVENTIONS,
    euler_from_rotation,
    euler_xyz_intrinsic_from_rotation,
    normalize_quaternion,
    orientation_error,
    orientation_error_matrix_L,
    orthonormalize_rotation,
    pose_from_position_and_orientation,
    quaternion_from_rotation,
    quaternion_multiply,
    rotation_from_axis_angle,
    rotation_from_euler,
    rotation_from_euler_xyz_intrinsic,
    rotation_from_quaternion,
    rotation_from_rotation_vector,
    rotation_from_rpy,
    rotation_vector_from_rotation,
    rotations_from_unit_quaternions,
    rpy_from_rotation,
    skew,
    validate_rotation,
)
from ur10_kinematics.simulator import DEFAULT_COMMAND_TIMEOUT, KinematicSimulator, StepReport

__all__ = [
    'axis_angle_from_rotation',
    'CB3_UR10',
    'closest_inverse_kinematics',
    'closest_inverse_kinematics_along',
    'continuous_inverse_kinematics_along',
    'convert_joint_positions',
    'damping_for',
    'DEFAULT_COMMAND_TIMEOUT',
    'DEFAULT_MAX_DAMPING',
    'DEFAULT_SIGMA_THRESHOLD',
    'DHModel',
    'DifferentialSolution',
    'euler_from_rotation',
    'EULER_CONVENTIONS',
    'euler_xyz_intrinsic_from_rotation',
    'forward_kinematics',
    'forward_kinematics_and_jacobian',
    'generic_forward_kinematics_and_jacobian',
    'geometric_jacobian',
    'get_model',
    'InvalidInputError',
    'InvalidQuaternionError',
    'ik_branch',
    'inverse_kinematics',
    'JOINT_NAMES',
    'JointLimitError',
    'KinematicSimulator',
    'KinematicsError',
    'link_transforms',
    'MODEL_PRESETS',
    'normalize_quaternion',
    'NotOrthonormalError',
    'orientation_error',
    'orientation_error_matrix_L',
    'orthonormalize_rotation',
    'pose_from_position_and_orientation',
    'quaternion_from_rotation',
    'quaternion_multiply',
    'REPORT_MODEL',
    'rotation_from_axis_angle',
    'rotation_from_euler_xyz_intrinsic',
    'rotation_from_euler',
    'rotation_from_quaternion',
    'rotation_from_rotation_vector',
    'rotation_from_rpy',
    'rotation_vector_from_rotation',
    'rotations_from_unit_quaternions',
    'rpy_from_rotation',
    'skew',
    'solve_inverse_differential',
    'StepReport',
    'UnknownModelError',
    'UnreachablePathError',
    'UnreachablePoseError',
    'UR_FROM_REPORT_OFFSET',
    'UR_MODEL',
    'URGeometry',
    'validate_rotation',
    'wrap_to_pi',
]

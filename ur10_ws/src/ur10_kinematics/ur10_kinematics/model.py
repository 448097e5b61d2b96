"""Robot models as data: Denavit-Hartenberg tables, limits and the two UR10 presets.

A :class:`DHModel` is a frozen table of numbers. Two presets describe the same physical CB3
UR10 (same base frame, UR's ``base``; same tool frame, ``tool0``):

* ``'report'`` (the default): the report's modified (Craig) DH table, zero pose upright, as in
  CoppeliaSim (requirements section 1).
* ``'ur'``: Universal Robots' own standard DH convention, zero pose horizontal, which is what a
  real UR controller reports on ``/joint_states``.

They are related by ``q_ur = q_report + UR_FROM_REPORT_OFFSET``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np
from numpy.typing import NDArray

from ur10_kinematics.errors import InvalidInputError, UnknownModelError

JOINT_NAMES: tuple[str, ...] = (
    'shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint',
    'wrist_1_joint', 'wrist_2_joint', 'wrist_3_joint',
)
"""Universal Robots' joint names, in the order every array of this package uses."""

UR_FROM_REPORT_OFFSET: tuple[float, ...] = (-math.pi / 2, -math.pi / 2, 0.0, -math.pi / 2,
                                            0.0, 0.0)
"""``q_ur - q_report`` in rad: add it to report-model angles to get UR-convention angles."""

_PI2 = 2.0 * math.pi


@dataclass(frozen=True)
class URGeometry:
    """The six lengths (m) of a UR-type arm in UR's standard DH convention.

    ``a2`` and ``a3`` are negative on UR arms (the upper arm and forearm point along -x).
    Forward kinematics, Jacobian and the analytic inverse kinematics of this package use these
    numbers in closed form; the DH table of the model must describe the same arm (a test checks
    the two agree).
    """

    d1: float
    a2: float
    a3: float
    d4: float
    d5: float
    d6: float


@dataclass(frozen=True)
class DHModel:
    """A serial arm of six revolute joints described by a DH table.

    Attributes:
        name: preset name, e.g. ``'report'``.
        convention: ``'modified'`` (Craig: TransX(a_{i-1}) RotX(alpha_{i-1}) TransZ(d_i)
            RotZ(theta_i)) or ``'standard'`` (RotZ(theta_i) TransZ(d_i) TransX(a_i)
            RotX(alpha_i)).
        a: link lengths in m (a_{i-1} for modified, a_i for standard), shape (6,).
        alpha: link twists in rad, shape (6,).
        d: link offsets in m, shape (6,).
        theta_offset: rad; DH theta_i = q_i + theta_offset_i.
        T_flange_tool: (4, 4) pose of the tool point in the last DH frame (frame 6).
        joint_names: joint names in array order.
        q_min, q_max: joint position limits in rad.
        qd_max: joint speed limits in rad/s (symmetric).
        ur_geometry: closed-form lengths when the arm is of UR type, else None.
        q_offset_to_ur: rad; UR-convention angles are ``q + q_offset_to_ur``.
    """

    name: str
    convention: str
    a: tuple[float, ...]
    alpha: tuple[float, ...]
    d: tuple[float, ...]
    theta_offset: tuple[float, ...]
    T_flange_tool: tuple[tuple[float, ...], ...]
    joint_names: tuple[str, ...] = JOINT_NAMES
    q_min: tuple[float, ...] = (-_PI2, -_PI2, -math.pi, -_PI2, -_PI2, -_PI2)
    q_max: tuple[float, ...] = (_PI2, _PI2, math.pi, _PI2, _PI2, _PI2)
    qd_max: tuple[float, ...] = (2.094, 2.094, math.pi, math.pi, math.pi, math.pi)
    ur_geometry: URGeometry | None = None
    q_offset_to_ur: tuple[float, ...] = field(default=(0.0,) * 6)

    def __post_init__(self) -> None:
        """Check the table is complete and consistent."""
        if self.convention not in ('modified', 'standard'):
            raise InvalidInputError(
                f"convention must be 'modified' or 'standard', got {self.convention!r}")
        for attr in ('a', 'alpha', 'd', 'theta_offset', 'q_min', 'q_max', 'qd_max',
                     'q_offset_to_ur'):
            values = getattr(self, attr)
            if len(values) != 6 or not all(math.isfinite(v) for v in values):
                raise InvalidInputError(f'{attr} must hold 6 finite numbers, got {values!r}')
        if len(self.joint_names) != 6 or len(set(self.joint_names)) != 6:
            raise InvalidInputError(f'joint_names must be 6 unique names: {self.joint_names!r}')
        if any(lo >= hi for lo, hi in zip(self.q_min, self.q_max)):
            raise InvalidInputError('every q_min must be below its q_max')
        if any(v <= 0 for v in self.qd_max):
            raise InvalidInputError(f'qd_max must be positive, got {self.qd_max!r}')
        tool = np.asarray(self.T_flange_tool, dtype=float)
        if tool.shape != (4, 4):
            raise InvalidInputError(f'T_flange_tool must be 4x4, got shape {tool.shape}')

    @property
    def tool_matrix(self) -> NDArray[np.float64]:
        """The (4, 4) pose of the tool point in frame 6, as a new array."""
        return np.array(self.T_flange_tool, dtype=np.float64)

    @property
    def lower_limits(self) -> NDArray[np.float64]:
        """Joint position lower limits, rad, shape (6,)."""
        return np.array(self.q_min)

    @property
    def upper_limits(self) -> NDArray[np.float64]:
        """Joint position upper limits, rad, shape (6,)."""
        return np.array(self.q_max)

    @property
    def velocity_limits(self) -> NDArray[np.float64]:
        """Joint speed limits, rad/s, shape (6,)."""
        return np.array(self.qd_max)


def _translation_z(dz: float) -> tuple[tuple[float, ...], ...]:
    return ((1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, dz),
            (0.0, 0.0, 0.0, 1.0))


_IDENTITY = _translation_z(0.0)

CB3_UR10 = URGeometry(d1=0.1273, a2=-0.612, a3=-0.5723, d4=0.163941, d5=0.1157, d6=0.0922)
"""CB3 UR10 lengths in m (the UR10e differs, e.g. d1 = 0.1807)."""

REPORT_MODEL = DHModel(
    name='report',
    convention='modified',
    a=(0.0, 0.0, -0.612, -0.5723, 0.0, 0.0),
    alpha=(0.0, math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2),
    d=(0.1273, 0.163941, 0.0, 0.0, 0.1157, 0.0),
    theta_offset=(-math.pi / 2, -math.pi / 2, 0.0, -math.pi / 2, 0.0, 0.0),
    T_flange_tool=_translation_z(0.0922),
    ur_geometry=CB3_UR10,
    q_offset_to_ur=UR_FROM_REPORT_OFFSET,
)
"""The report's modified-DH UR10 (requirements section 1); zero pose upright."""

UR_MODEL = DHModel(
    name='ur',
    convention='standard',
    a=(0.0, -0.612, -0.5723, 0.0, 0.0, 0.0),
    alpha=(math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0),
    d=(0.1273, 0.0, 0.0, 0.163941, 0.1157, 0.0922),
    theta_offset=(0.0,) * 6,
    T_flange_tool=_IDENTITY,
    ur_geometry=CB3_UR10,
)
"""Universal Robots' standard-DH UR10; the angles a real UR controller reports."""

MODEL_PRESETS: dict[str, DHModel] = {'report': REPORT_MODEL, 'ur': UR_MODEL}
"""Every preset by name."""


def get_model(model: str | DHModel = 'report') -> DHModel:
    """Return a model from a preset name, or the model itself.

    Args:
        model: ``'report'``, ``'ur'`` or a :class:`DHModel`.

    Raises:
        UnknownModelError: the name is not a preset.
    """
    if isinstance(model, DHModel):
        return model
    try:
        return MODEL_PRESETS[model]
    except (KeyError, TypeError) as err:
        raise UnknownModelError(
            f'unknown model preset {model!r}; known presets: {sorted(MODEL_PRESETS)}') from err


def convert_joint_positions(q: NDArray[np.float64], from_model: str | DHModel,
                            to_model: str | DHModel) -> NDArray[np.float64]:
    """Convert joint angles (rad, (6,) or (N, 6)) between two UR-type models of the same arm.

    Example: ``convert_joint_positions(np.zeros(6), 'report', 'ur')`` gives
    ``[-pi/2, -pi/2, 0, -pi/2, 0, 0]`` (the upright pose in UR's convention).
    """
    src, dst = get_model(from_model), get_model(to_model)
    shift = np.array(src.q_offset_to_ur) - np.array(dst.q_offset_to_ur)
    out: NDArray[np.float64] = np.asarray(q, dtype=np.float64) + shift
    return out


def wrap_to_pi(angle: NDArray[np.float64] | float) -> NDArray[np.float64]:
    """Wrap angles (rad) into [-pi, pi)."""
    wrapped: NDArray[np.float64] = (np.asarray(angle, dtype=np.float64) + math.pi) % (
        2.0 * math.pi) - math.pi
    return wrapped

"""Input checks shared by the kinematics core: shapes and finiteness, with clear messages."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ur10_kinematics.errors import InvalidInputError


def as_finite_array(value: ArrayLike, name: str, shape: tuple[int, ...] | None = None,
                    trailing: tuple[int, ...] | None = None) -> NDArray[np.float64]:
    """Convert ``value`` to a float64 array and check its shape and finiteness.

    Args:
        value: anything ``numpy.asarray`` accepts.
        name: the argument's name, used in error messages.
        shape: the exact shape required, or None.
        trailing: the required trailing dimensions (any leading batch dimensions allowed).

    Returns:
        The value as a float64 ndarray (a view when no conversion was needed).

    Raises:
        InvalidInputError: wrong type, wrong shape, or any NaN / inf element.
    """
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InvalidInputError(f'{name} must be numeric, got {value!r}') from err
    if shape is not None and arr.shape != shape:
        raise InvalidInputError(f'{name} must have shape {shape}, got {arr.shape}')
    if trailing is not None and arr.shape[arr.ndim - len(trailing):] != trailing:
        raise InvalidInputError(
            f'{name} must have shape (..., {", ".join(map(str, trailing))}), got {arr.shape}')
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f'{name} contains NaN or inf: {arr.tolist()}')
    return arr


def as_joint_array(q: ArrayLike, name: str = 'q') -> NDArray[np.float64]:
    """Return ``q`` as a (6,) or (N, 6) float64 array of joint positions in rad.

    Raises:
        InvalidInputError: not (6,) or (N, 6), or not finite.
    """
    arr = as_finite_array(q, name)
    if arr.shape == (6,) or (arr.ndim == 2 and arr.shape[1] == 6):
        return arr
    raise InvalidInputError(f'{name} must have shape (6,) or (N, 6), got {arr.shape}')

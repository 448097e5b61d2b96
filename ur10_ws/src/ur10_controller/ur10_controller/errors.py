"""Errors raised by the ur10_controller core."""

from __future__ import annotations


class ControllerError(ValueError):
    """Base class of every error raised by ur10_controller."""


class InvalidGainError(ControllerError):
    """A gain is negative, non-finite, or not a scalar / 3-vector / 3x3 matrix."""


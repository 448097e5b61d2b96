"""Errors of ur10_analysis (recording, salvage, bag reading and analysis)."""

from __future__ import annotations


class AnalysisError(Exception):
    """Base class of every error raised by ur10_analysis."""


class BagWriteError(AnalysisError):
    """The bag could not be created or written (e.g. output folder exists and is not empty)."""


class SalvageError(AnalysisError):
    """Nothing usable could be read from a damaged bag."""


class BagReadError(AnalysisError):
    """The bag is missing, unreadable or lacks a topic the analysis needs."""


class ComparisonError(AnalysisError):
    """Two time series cannot be compared (no overlap, bad columns, too few samples)."""

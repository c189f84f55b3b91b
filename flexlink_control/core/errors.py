"""Exceptions of flexlink_control.

They subclass ``ValueError`` so that callers may catch either.
"""

from __future__ import annotations

__all__ = ["FlexlinkError", "ModelError", "DesignError", "ConfigError"]


class FlexlinkError(ValueError):
    """Base class of every error raised for bad input or an invalid design."""


class ModelError(FlexlinkError):
    """Bad physical parameters or modal data."""


class DesignError(FlexlinkError):
    """A sliding surface or observer that fails a condition, or no design exists."""


class ConfigError(FlexlinkError):
    """A parameters file or parameter value that cannot be used."""

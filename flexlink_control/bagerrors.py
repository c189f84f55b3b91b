"""Errors of the bag tools."""

from __future__ import annotations

from .errors import FlexlinkError

__all__ = ["BagError"]


class BagError(FlexlinkError):
    """A bag that is missing, empty, corrupt or lacks what is needed."""

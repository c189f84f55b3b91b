"""Errors of the bag tools."""

from __future__ import annotations

from flexlink_control.core.errors import FlexlinkError

__all__ = ["BagError"]


class BagError(FlexlinkError):
    """A bag that is missing, empty, corrupt or lacks what is needed."""

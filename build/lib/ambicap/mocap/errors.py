"""The error raised for problems a user can cause with mocap input (bad files, unknown skeletons)."""

from __future__ import annotations


class MocapError(ValueError):
    """A mocap file is missing, unparsable, or its skeleton cannot be mapped."""

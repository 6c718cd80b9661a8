"""A text file written row by row whose header holds the row count (TRC ``NumFrames``, BVH ``Frames:``).

Strategy (the same for every such format): the file is written at its final
path from the start, in binary mode. The header is rendered with every count
zero-padded to a fixed width (``Frames: 00000042``), so it always has the
same length and is rewritten in place after every row: rows are appended,
flushed, and only then the header count updated and flushed. A run killed at
any moment therefore leaves a readable file whose header count never exceeds
the complete rows present (readers such as bvhio read exactly ``Frames:``
rows). At :meth:`close` the file is rewritten once with an unpadded header
(temporary file + atomic rename).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

__all__ = ["Closing", "CountedHeaderFile"]

_PAD = 8  # digits of a padded count: up to 99,999,999 rows


class Closing:
    """Context-manager protocol for objects with a ``close()`` (writers, inputs)."""

    def close(self) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


class CountedHeaderFile:
    """Append-only text file with a row count in its header.

    Parameters
    ----------
    path : output file (parent folders are created).
    header : callable ``header(count: str) -> str`` rendering the whole header
        (with its trailing newline) for a count already formatted as text.
    fsync : also ``os.fsync`` after each row (survives power loss, slower).
    """

    def __init__(self, path, header: Callable[[str], str], fsync: bool = False):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._header = header
        self._fsync = fsync
        self.count = 0
        self._f = open(self.path, "wb")
        head = self._render(0, padded=True)
        self._head_len = len(head)
        self._f.write(head)
        self._f.flush()
        self.closed = False

    def _render(self, n: int, padded: bool) -> bytes:
        return self._header(str(n).zfill(_PAD) if padded else str(n)).encode("utf-8")

    def write_row(self, line: str) -> None:
        """Append one row (``line`` without its newline), then update the header count."""
        if self.closed:
            raise ValueError(f"{self.path} is closed")
        self._f.write((line + "\n").encode("utf-8"))
        self._f.flush()
        self.count += 1
        head = self._render(self.count, padded=True)
        if len(head) != self._head_len:  # more rows than the padding holds: leave the count as it was
            return
        self._f.seek(0)
        self._f.write(head)
        self._f.seek(0, os.SEEK_END)
        self._f.flush()
        if self._fsync:
            os.fsync(self._f.fileno())

    def close(self) -> None:
        """Rewrite the file with the exact, unpadded header (atomic rename); idempotent."""
        if self.closed:
            return
        self._f.close()
        self.closed = True
        tmp = self.path.with_name(self.path.name + ".tmp")
        with open(self.path, "rb") as src, open(tmp, "wb") as dst:
            src.seek(self._head_len)
            dst.write(self._render(self.count, padded=False))
            while chunk := src.read(1 << 20):
                dst.write(chunk)
        os.replace(tmp, self.path)

"""A text file written row by row whose header holds the row count (TRC ``NumFrames``, BVH ``Frames:``).

Strategy (the same for every such format): the file is written at its final
path from the start, in binary mode. The header is rendered with every count
zero-padded to a fixed width (``Frames: 00000042``), so it always has the
same length and is rewritten in place after every row: rows are appended,
flushed, and only then the header count updated and flushed. A run killed at
any moment therefore leaves a readable file whose header count never exceeds
the complete rows present (readers such as bvhio read exactly ``Frames:``
rows). At :meth:`close` the file is rewritten once with an unpadded header
(temporary file + atomic rename); when there is no room for that copy, the
file keeps its padded header (still valid) and no temporary file is left.

A row is appended whole or not at all (:func:`append_whole`): a write that
fails part way (a full disk) is cut back to the end of the previous row, so
the file never ends in half a row.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable
from pathlib import Path

__all__ = ["Closing", "CountedHeaderFile", "append_whole"]

_PAD = 8  # digits of a padded count: up to 99,999,999 rows


def append_whole(f, data: bytes, end: int) -> int:
    """Append ``data`` to the unbuffered binary file ``f`` whose size is ``end``; return the new size.

    A write that fails part way (``ENOSPC``, ``EFBIG``, ...) is undone: the file is
    cut back to ``end`` before the error is raised again, so it holds whole rows only.
    """
    view = memoryview(data)
    try:
        while view:
            n = f.write(view)
            view = view[n:]
    except OSError:
        try:
            os.ftruncate(f.fileno(), end)
            f.seek(end)
        except OSError:
            pass  # the file system refuses even that: nothing more can be done here
        raise
    return end + len(data)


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
        self._f = open(self.path, "wb", buffering=0)  # unbuffered: a row is on disk or refused, never half
        head = self._render(0, padded=True)
        self._head_len = len(head)
        self._end = append_whole(self._f, head, 0)
        self.closed = False

    def _render(self, n: int, padded: bool) -> bytes:
        return self._header(str(n).zfill(_PAD) if padded else str(n)).encode("utf-8")

    def write_row(self, line: str) -> None:
        """Append one row (``line`` without its newline), then update the header count."""
        if self.closed:
            raise ValueError(f"{self.path} is closed")
        self._end = append_whole(self._f, (line + "\n").encode("utf-8"), self._end)
        self.count += 1
        head = self._render(self.count, padded=True)
        if len(head) != self._head_len:  # more rows than the padding holds: leave the count as it was
            return
        # the same number of bytes over the old header: no new space is needed
        self._f.seek(0)
        self._f.write(head)
        self._f.seek(self._end)
        if self._fsync:
            os.fsync(self._f.fileno())

    def close(self) -> None:
        """Rewrite the file with the exact, unpadded header (atomic rename); idempotent."""
        if self.closed:
            return
        self._f.close()
        self.closed = True
        tmp = self.path.with_name(self.path.name + ".tmp")
        try:
            with open(self.path, "rb") as src, open(tmp, "wb") as dst:
                src.seek(self._head_len)
                dst.write(self._render(self.count, padded=False))
                while chunk := src.read(1 << 20):
                    dst.write(chunk)
            os.replace(tmp, self.path)
        except OSError:
            # No room or no right for the copy (a full disk, a read-only folder): the file
            # keeps its padded header, which readers take as the same count.
            with contextlib.suppress(OSError):
                tmp.unlink()

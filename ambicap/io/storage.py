"""A run's output folder that fills up or stops accepting writes: the error, and the files made whole again.

A full disk (``ENOSPC``, ``EDQUOT``), a file too large (``EFBIG``) or a folder
that refuses writes (``EROFS``, ``EACCES``, ``EPERM``: a read-only mount, an
immutable folder) while :func:`ambicap.app.track` writes is an
:class:`OutputError`: one line naming the output folder, the frames written
and, for a full disk, an estimate of the room the whole run needs (the bytes
written so far per frame times the input's frames).

:func:`repair_outputs` then makes every file of the folder agree with the
frames the run counted (``frames``, those every writer had taken):

* the CSV tables (``*.csv``), the TRC and the BVH are cut back to ``frames``
  data rows (a half row at the end goes too) and the TRC's ``NumFrames`` and
  the BVH's ``Frames:`` rewritten in place, at their old width;
* temporary files (``*.tmp``) are removed;
* an overlay video or a plot that cannot be read back (cut off when the
  disk filled) is removed;

and says how many frames each remaining file holds (``run.json``'s ``files``).
"""

from __future__ import annotations

import errno
import os
from pathlib import Path

__all__ = ["OutputError", "is_output_fault", "output_error", "repair_outputs", "free_bytes", "folder_bytes"]

#: errors of the storage rather than of the program
NO_SPACE = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)
NOT_WRITABLE = (errno.EROFS, errno.EACCES, errno.EPERM)


class OutputError(OSError):
    """The output folder filled up or stopped accepting writes; ``str()`` is one line naming it."""

    def __init__(self, message: str, code: int | None = None):
        super().__init__(message)
        self.errno = code


def is_output_fault(exc: BaseException) -> bool:
    """``exc`` is a storage error of :data:`NO_SPACE` or :data:`NOT_WRITABLE`."""
    return isinstance(exc, OSError) and exc.errno in NO_SPACE + NOT_WRITABLE


def free_bytes(path) -> int | None:
    """Bytes free to an unprivileged user on the file system of ``path``, or None."""
    try:
        st = os.statvfs(path)
    except OSError:
        return None
    return st.f_bavail * st.f_frsize


def folder_bytes(path, hidden: bool = False) -> int:
    """Total size of the files under ``path``, bytes (``hidden``: with the files whose name starts with a dot)."""
    total = 0
    for root, _, files in os.walk(path):
        for name in files:
            if name.startswith(".") and not hidden:
                continue
            try:
                total += os.path.getsize(os.path.join(root, name))
            except OSError:
                pass
    return total


def _size(n: float) -> str:
    for unit in ("bytes", "kB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "bytes" else f"{n:.1f} {unit}"
        n /= 1000
    return f"{n:.1f} TB"  # pragma: no cover


def output_error(
    exc: OSError, out_dir, frames: int, total_frames: int | None, free_at_start: int | None
) -> OutputError:
    """The :class:`OutputError` of ``exc`` raised while writing ``out_dir``, after ``frames`` frames.

    total_frames : frames of the input (None: a live input, no estimate of the whole run).
    free_at_start : bytes free when the run started (None: unknown).
    """
    out = Path(out_dir)
    what = Path(exc.filename).name if getattr(exc, "filename", None) else None
    of = f" of {total_frames}" if total_frames else ""
    done = f"{frames}{of} frame(s) written"
    if exc.errno in NO_SPACE:
        written = folder_bytes(out)
        reserve = folder_bytes(out, hidden=True) - written  # run.json's reserve: needed once, not per frame
        text = f"no space left on the device of the output folder {out}: {done}"
        if frames and total_frames:
            need = written / frames * total_frames + reserve
            text += f"; the whole run needs about {_size(need)}"
            if free_at_start is not None:
                text += f" and {_size(free_at_start)} were free"
        text += " (free some space or choose another --out)"
    else:
        reason = os.strerror(exc.errno) if exc.errno else str(exc)
        text = f"cannot write to the output folder {out} ({reason}" + (f": {what}" if what else "") + f"): {done}"
    return OutputError(text, exc.errno)


def repair_outputs(out_dir, frames: int) -> tuple[dict[str, int], list[str]]:
    """Make every output file in ``out_dir`` hold ``frames`` frames, or say what it holds (module docstring).

    Returns ``({file: frames it holds}, [one line per file removed or left as it was])``; file names are
    relative to ``out_dir``.
    """
    out = Path(out_dir)
    held: dict[str, int] = {}
    notes: list[str] = []
    for p in sorted(out.glob("*.tmp")):
        if p.is_file():
            try:
                p.unlink()
            except OSError as exc:
                notes.append(f"{p.name}: temporary file left ({exc.strerror})")
    for p in sorted(out.iterdir()):
        if not p.is_file() or p.name.startswith("."):
            continue
        try:
            if p.suffix == ".csv":
                held[p.name] = _cut_rows(p, 1, frames)
            elif p.suffix == ".trc":
                held[p.name] = _cut_rows(p, 5, frames, counts=("NumFrames", "OrigNumFrames"))
            elif p.suffix == ".bvh":
                held[p.name] = _cut_bvh(p, frames)
            elif p.suffix == ".c3d":
                held[p.name] = _c3d_frames(p)
            elif p.suffix == ".png":
                import cv2

                if cv2.imread(str(p)) is None:
                    _remove(p, notes, "removed: it could not be finished")
        except OSError as exc:
            notes.append(f"{p.name}: left as it was ({exc.strerror or exc})")
    for p in sorted((out / "overlay").glob("*")) if (out / "overlay").is_dir() else []:
        n = _video_frames(p)
        if n:
            held[f"overlay/{p.name}"] = n
        else:
            _remove(p, notes, "removed: the video was cut off")
    return held, notes


def _remove(p: Path, notes: list[str], why: str) -> None:
    try:
        p.unlink()
        notes.append(f"{p.parent.name}/{p.name} {why}" if p.parent.name == "overlay" else f"{p.name} {why}")
    except OSError as exc:
        notes.append(f"{p.name}: unreadable, and it cannot be removed ({exc.strerror})")


def _line_ends(path: Path, lines: int) -> tuple[int, int]:
    """``(byte offset after the first ``lines`` complete lines or of the last complete line, lines found)``."""
    pos = found = 0
    with open(path, "rb") as f:
        while found < lines:
            line = f.readline()
            if not line.endswith(b"\n"):
                break
            pos += len(line)
            found += 1
    return pos, found


def _cut_rows(path: Path, header: int, frames: int, counts: tuple[str, ...] = ()) -> int:
    """Cut ``path`` after ``header`` lines and at most ``frames`` rows; rewrite the header's ``counts``."""
    end, found = _line_ends(path, header + frames)
    if path.stat().st_size != end:
        os.truncate(path, end)
    rows = max(0, found - header)
    if counts and found >= header:
        _set_counts(path, rows, counts)
    return rows


def _set_counts(path: Path, rows: int, keys: tuple[str, ...]) -> None:
    """Rewrite the TRC's count fields (line 3, under the keys of line 2) in place, at their old width."""
    with open(path, "r+b") as f:
        lines = [f.readline() for _ in range(3)]
        names = lines[1].rstrip(b"\r\n").split(b"\t")
        values = lines[2].rstrip(b"\r\n").split(b"\t")
        for key in keys:
            i = names.index(key.encode()) if key.encode() in names else -1
            if 0 <= i < len(values) and len(str(rows)) <= len(values[i]):
                values[i] = str(rows).zfill(len(values[i])).encode()
        new = b"\t".join(values) + lines[2][len(lines[2].rstrip(b"\r\n")) :]
        if len(new) == len(lines[2]):
            f.seek(len(lines[0]) + len(lines[1]))
            f.write(new)


def _cut_bvh(path: Path, frames: int) -> int:
    """Cut a BVH after its ``Frame Time:`` line and ``frames`` rows; rewrite ``Frames:`` in place."""
    header = count_at = count_width = 0
    pos = 0
    with open(path, "rb") as f:
        for n, line in enumerate(iter(f.readline, b""), start=1):
            if line.startswith(b"Frames:"):
                count_at = pos + len(b"Frames:")
                count_width = len(line.rstrip(b"\r\n")) - len(b"Frames:")
            pos += len(line)
            if line.startswith(b"Frame Time:"):
                header = n
                break
    if not header:
        return 0
    end, found = _line_ends(path, header + frames)
    if path.stat().st_size != end:
        os.truncate(path, end)
    rows = found - header
    text = f" {rows}".encode() if count_width < 2 else f" {str(rows).zfill(count_width - 1)}".encode()
    if count_at and len(text) == count_width:
        with open(path, "r+b") as f:
            f.seek(count_at)
            f.write(text)
    return rows


def _c3d_frames(path: Path) -> int:
    import c3d

    try:
        with open(path, "rb") as f:
            r = c3d.Reader(f)
            return int(r.last_frame - r.first_frame + 1)
    except Exception:  # a C3D the c3d reader refuses: say it holds nothing
        return 0


def _video_frames(path: Path) -> int:
    """Frames a video can be read back with (0: it cannot be opened or read)."""
    import cv2

    if path.suffix == ".mp4" and not _has_mp4_index(path):
        return 0  # without its index (the "moov" box, written at close) an mp4 cannot be played
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened() or not cap.read()[0]:
            return 0
        return max(1, int(cap.get(cv2.CAP_PROP_FRAME_COUNT)))
    finally:
        cap.release()


def _has_mp4_index(path: Path) -> bool:
    """The file's top-level ISO boxes (4-byte big-endian size, 4-byte type) hold a ``moov`` box."""
    try:
        with open(path, "rb") as f:
            size = path.stat().st_size
            pos = 0
            while pos + 8 <= size:
                f.seek(pos)
                head = f.read(16)
                n, kind = int.from_bytes(head[:4], "big"), head[4:8]
                if kind == b"moov":
                    return True
                if n == 1 and len(head) == 16:  # 64-bit size
                    n = int.from_bytes(head[8:16], "big")
                if n < 8:
                    return False
                pos += n
    except OSError:
        return False
    return False

"""Streaming result writers of a tracking run: CSV, TRC, BVH, run.json.

Every writer writes as the run goes (one row per input frame, flushed), so a
run that is killed keeps every frame it finished.

Files
-----
``joints.csv``
    ``frame,time_s,pelvis_x,pelvis_y,pelvis_z,...,r_ankle_z,confidence``: the
    17 keypoints of :data:`ambicap.body.KEYPOINTS` (m, world, Z up) and a
    confidence in [0, 1]; empty fields where nothing was estimated. The layout
    is that of :func:`ambicap.io.scene.write_joints_csv` plus one column, so
    :func:`ambicap.io.scene.read_joints_csv` reads it back (NaN for empty fields).
``angles.csv``
    ``frame,time_s,l_knee_flexion_deg,...,trunk_lateral_lean_deg``: the joint
    angles of :func:`ambicap.body.angles.joint_angles` (degrees) of the same
    rows' keypoints; empty fields where they are undefined.
``states.csv``
    ``frame,time_s,<dof names>`` (m, rad), as :func:`ambicap.io.scene.write_states_csv`.
TRC (``*.trc``)
    OpenSim's marker file as Pose2Sim writes it (``Pose2Sim/common.py``
    ``make_trc``; OpenSim documentation "Marker (.trc) files"): tab-separated,
    header lines ``PathFileType 4 (X/Y/Z) <file>``, the
    ``DataRate CameraRate NumFrames NumMarkers Units OrigDataRate
    OrigDataStartFrame OrigNumFrames`` keys and their values, the
    ``Frame# Time <marker> ...`` row and the ``X1 Y1 Z1 ...`` row, then one
    row per frame: ``Frame#`` (1-based: input frame + 1), ``Time`` (s), x y z
    per marker; a missing marker is written ``NaN`` (OpenSim reads it as
    missing, and whitespace-splitting readers stay aligned). OpenSim is Y up:
    with ``y_up=True`` (default) the axes are changed like Pose2Sim's
    ``zup2yup``, ``(X, Y, Z)_trc = (y, z, x)_world`` (a cyclic permutation, so
    a proper rotation; the world's Z-up becomes Y-up). Units "m" (default) or
    "mm". The header counts are kept up to date in place (see
    :mod:`ambicap.io._streaming`).
BVH
    See :mod:`ambicap.io.bvh_writer` (:class:`BvhWriter`).
``run.json``
    :class:`RunLog`: inputs, parameters, software versions, per-stage
    timings, processing rate, status; rewritten atomically (temporary file +
    ``os.replace``) every ``every`` frames, at least every ``interval_s``
    seconds while frames come, and at close. ``frames_written`` counts the
    frames every writer has; ``pid``, ``host``, ``process_start`` (the
    kernel's start time of the process, to tell a reused pid) and
    ``updated`` let a reader decide whether a run still at ``status:
    running`` was killed (:func:`ambicap.app.run_status`).

The overlay videos and the trajectory plot of a run are drawn by
:mod:`ambicap.viz.overlay` and :mod:`ambicap.viz.plots`.
"""

from __future__ import annotations

import json
import logging
import math
import os
import platform
import socket
import time
from collections.abc import Sequence
from contextlib import contextmanager
from pathlib import Path

import cv2
import numpy as np

from ..body.angles import ANGLES, angle_columns, joint_angles
from ..body.keypoints import KEYPOINTS, keypoint_columns
from ._json import json_default
from ._streaming import Closing, CountedHeaderFile, append_whole
from .bvh_writer import BvhWriter
from .errors import FileFormatError

__all__ = [
    "JointsWriter",
    "AnglesWriter",
    "StatesWriter",
    "TrcWriter",
    "BvhWriter",
    "RunLog",
    "read_trc",
    "ZUP_TO_TRC_YUP",
]

log = logging.getLogger("ambicap")

_FMT = "%.9g"  # as ambicap.io.scene

#: Pose2Sim's zup2yup: (X, Y, Z)_trc = (y, z, x)_world.
ZUP_TO_TRC_YUP = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])


def _num(v: float) -> str:
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return "" if not np.isfinite(v) else _FMT % v


# ------------------------------------------------------------------ CSV
class _CsvWriter(Closing):
    def __init__(self, path, columns: Sequence[str], fsync: bool = False):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.columns = ["frame", "time_s"] + list(columns)
        self._fsync = fsync
        # unbuffered, one write per row: a row is on disk whole or not at all (append_whole)
        self._f = open(self.path, "wb", buffering=0)
        self._end = append_whole(self._f, (",".join(self.columns) + "\n").encode(), 0)
        self.rows = 0

    def _row(self, frame: int, time_s: float, values: Sequence[float]) -> None:
        if self._f.closed:
            raise ValueError(f"{self.path} is closed")
        if len(values) != len(self.columns) - 2:
            raise ValueError(f"{self.path}: expected {len(self.columns) - 2} values, got {len(values)}")
        line = f"{int(frame)},{_FMT % float(time_s)}," + ",".join(_num(v) for v in values) + "\n"
        self._end = append_whole(self._f, line.encode(), self._end)
        if self._fsync:
            os.fsync(self._f.fileno())
        self.rows += 1

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()


class JointsWriter(_CsvWriter):
    """Stream ``joints.csv``: one row per input frame, flushed.

    Parameters
    ----------
    path : output file.
    fsync : also ``os.fsync`` every row (survives power loss, not only a kill).
    """

    def __init__(self, path, fsync: bool = False):
        super().__init__(path, list(keypoint_columns()) + ["confidence", "cameras_ok"], fsync)

    def write(
        self,
        frame: int,
        time_s: float,
        joints: np.ndarray | None = None,
        confidence: float | None = None,
        cameras_ok: int | None = None,
    ) -> None:
        """Append frame ``frame`` at ``time_s`` (s).

        Parameters
        ----------
        joints : (17, 3) keypoints (m, world) or None when nothing was
            estimated (skipped or corrupt frame, no person); NaN entries are
            written as empty fields.
        confidence : in [0, 1] (clipped), or None (empty).
        cameras_ok : how many cameras delivered a usable image for this frame
            (marks frames with corrupt, empty or missing images), or None.
        """
        if joints is None:
            vals = np.full(len(KEYPOINTS) * 3, np.nan)
        else:
            j = np.asarray(joints, float)
            if j.shape != (len(KEYPOINTS), 3):
                raise ValueError(f"joints must have shape ({len(KEYPOINTS)}, 3), got {j.shape}")
            vals = j.ravel()
        c = np.nan if confidence is None else float(np.clip(confidence, 0.0, 1.0))
        n = np.nan if cameras_ok is None else int(cameras_ok)
        self._row(frame, time_s, list(vals) + [c, n])


class AnglesWriter(_CsvWriter):
    """Stream ``angles.csv``: the joint angles (degrees) of each row's keypoints, one row per input frame."""

    def __init__(self, path, fsync: bool = False):
        super().__init__(path, angle_columns(), fsync)

    def write(self, frame: int, time_s: float, joints: np.ndarray | None = None) -> None:
        """Append the angles of (17, 3) keypoints (m, world), or empty fields for None."""
        vals = np.full(len(ANGLES), np.nan) if joints is None else joint_angles(joints)
        self._row(frame, time_s, list(vals))


class StatesWriter(_CsvWriter):
    """Stream ``states.csv`` with named DOF columns (m, rad), one row per input frame."""

    def __init__(self, path, dof_names: Sequence[str], fsync: bool = False):
        self.dof_names = list(dof_names)
        super().__init__(path, self.dof_names, fsync)

    def write(self, frame: int, time_s: float, state: np.ndarray | None = None) -> None:
        """Append a state ``(D,)``, or empty fields for None."""
        vals = np.full(len(self.dof_names), np.nan) if state is None else np.asarray(state, float).ravel()
        self._row(frame, time_s, list(vals))


# ------------------------------------------------------------------ TRC
class TrcWriter(Closing):
    """Stream an OpenSim/Pose2Sim TRC marker file (see the module docstring).

    Parameters
    ----------
    path : output ``.trc`` file.
    fps : data rate (Hz).
    marker_names : marker names (default: the 17 keypoints).
    units : "m" or "mm".
    y_up : rotate ambicap's Z-up world to OpenSim's Y-up as Pose2Sim does.
    """

    def __init__(self, path, fps: float, marker_names: Sequence[str] = KEYPOINTS, units: str = "m", y_up: bool = True):
        if units not in ("m", "mm"):
            raise ValueError(f"TRC units must be 'm' or 'mm', not {units!r}")
        if not fps > 0:
            raise ValueError(f"fps must be positive, not {fps}")
        self.markers = list(marker_names)
        self.fps = float(fps)
        self.units = units
        self.scale = 1000.0 if units == "mm" else 1.0
        self.M = ZUP_TO_TRC_YUP if y_up else np.eye(3)
        self.path = Path(path)
        self._file: CountedHeaderFile | None = None  # opened at the first frame (its number is in the header)

    def _open(self, start_frame: int) -> None:
        rate = f"{self.fps:g}"
        n = len(self.markers)
        name, units, start = self.path.name, self.units, str(int(start_frame) + 1)

        def header(count: str) -> str:
            lines = [
                f"PathFileType\t4\t(X/Y/Z)\t{name}",
                "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
                "\t".join([rate, rate, count, str(n), units, rate, start, count]),
                "Frame#\tTime\t" + "\t\t\t".join(self.markers) + "\t\t",
                "\t\t" + "\t".join(f"X{i + 1}\tY{i + 1}\tZ{i + 1}" for i in range(n)),
            ]
            return "\n".join(lines) + "\n"

        self._file = CountedHeaderFile(self.path, header)

    def write(self, frame: int, time_s: float, points: np.ndarray | None) -> None:
        """Append one frame: ``points`` (M, 3) in m, world (NaN or None: missing)."""
        m = len(self.markers)
        if points is None:
            p = np.full((m, 3), np.nan)
        else:
            p = np.asarray(points, float)
            if p.shape != (m, 3):
                raise ValueError(f"points must have shape ({m}, 3), got {p.shape}")
        if self._file is None:
            self._open(frame)
        q = (p @ self.M.T) * self.scale
        vals = "\t".join("NaN" if not np.isfinite(v) else _FMT % v for v in q.ravel())
        self._file.write_row(f"{int(frame) + 1}\t{_FMT % float(time_s)}\t{vals}")

    @property
    def frames_written(self) -> int:
        return 0 if self._file is None else self._file.count

    def close(self) -> None:
        if self._file is None:
            self._open(0)
        self._file.close()


def read_trc(path) -> tuple[dict, list[str], np.ndarray, np.ndarray, np.ndarray]:
    """Minimal TRC reader: ``(header dict, marker names, frame numbers (T,), times (T,), points (T, M, 3))``.

    Points are as stored (file units and axes); empty or ``NaN`` fields give
    NaN, and a row short of fields (trailing empty ones left out) is padded
    with NaN. A file that is not UTF-8 text, has no ``PathFileType`` line, a
    field that is not a number or a ``Frame#`` that is not an integer is a
    :class:`~ambicap.io.errors.FileFormatError` naming the file and the line.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise FileFormatError(f"{path}: not UTF-8 text (byte 0x{e.object[e.start]:02x} at offset {e.start})") from None
    except OSError as e:
        raise FileFormatError(f"cannot read TRC file {path}: {e.strerror or e}") from None
    lines = text.split("\n")
    if len(lines) < 5 or not lines[0].startswith("PathFileType"):
        raise FileFormatError(f"{path}: not a TRC file (no PathFileType line)")
    header = dict(zip(lines[1].split("\t"), lines[2].split("\t")))
    names = [n for n in lines[3].split("\t")[2:] if n.strip()]
    m = len(names)
    width = 2 + 3 * m
    data = np.full((0, width), np.nan)
    values = []
    for number, line in enumerate(lines[5:], start=6):
        if not line.strip():
            continue
        cells = (line.split("\t") + [""] * width)[:width]
        try:
            values.append([float(v) if v.strip() else np.nan for v in cells])
        except ValueError:
            bad = next(v for v in cells if v.strip() and not _is_float(v))
            raise FileFormatError(f"{path}: line {number}: not a number: {bad!r}") from None
        frame = values[-1][0]
        if not (math.isfinite(frame) and frame == round(frame) and 0 <= frame <= 2**53):
            raise FileFormatError(f"{path}: line {number}: Frame# must be an integer >= 0, not {cells[0]!r}")
    if values:
        data = np.array(values, float)
    return header, names, data[:, 0].astype(int), data[:, 1], data[:, 2:].reshape(-1, m, 3)


def _is_float(v: str) -> bool:
    try:
        float(v)
    except ValueError:
        return False
    return True


# ------------------------------------------------------------------ run.json
class RunLog:
    """``run.json``: what a run read, how it was set up, how long each stage took.

    Parameters
    ----------
    path : output file.
    every : rewrite the file every this many frames (and at close).
    interval_s : rewrite it also when a frame is done this many seconds after the last rewrite.
    **initial : entries to record at once (``inputs=..., parameters=...``).

    Use :meth:`set` / :meth:`update` for entries, :meth:`stage` (a context
    manager) or :meth:`add_time` for per-stage timings (seconds, summed over
    frames), :meth:`frame_done` once per frame written by every writer,
    :meth:`close` at the end (status "complete", or
    "failed"/"interrupted"/"terminated" with a message). The file is always
    replaced atomically, so a reader never sees half of it. A hidden file
    ``.run.json.reserve`` beside it holds room for the final rewrite (twice
    the file's size, at least 64 KiB), deleted at :meth:`close`: a run that
    fills the disk still ends with a ``run.json`` that says so.
    """

    def __init__(self, path, every: int = 25, interval_s: float = 2.0, **initial):
        from .. import __version__

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.every = max(1, int(every))
        self.interval_s = float(interval_s)
        self._t0 = self._last_write = time.perf_counter()
        self.data: dict = {
            "status": "running",
            "started": _now(),
            "updated": None,
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "process_start": process_start_time(os.getpid()),
            "software": {
                "ambicap": __version__,
                "python": platform.python_version(),
                "numpy": np.__version__,
                "opencv": cv2.__version__,
                "platform": platform.platform(),
            },
            "inputs": {},
            "parameters": {},
            "frames_written": 0,
            "timings_s": {},
            "timing_counts": {},
        }
        self.data.update(initial)
        self._reserve = self.path.with_name("." + self.path.name + ".reserve")
        self._reserved = 0
        self.write()

    def set(self, key: str, value) -> None:
        self.data[key] = value

    def update(self, **entries) -> None:
        self.data.update(entries)

    def add_time(self, stage: str, seconds: float) -> None:
        t = self.data["timings_s"]
        t[stage] = t.get(stage, 0.0) + float(seconds)
        c = self.data["timing_counts"]
        c[stage] = c.get(stage, 0) + 1

    @contextmanager
    def stage(self, name: str):
        """``with runlog.stage("cues"): ...`` adds the elapsed time to stage ``name``."""
        t = time.perf_counter()
        try:
            yield
        finally:
            self.add_time(name, time.perf_counter() - t)

    def frame_done(self, n: int = 1) -> None:
        """``n`` more frames are in every output file."""
        self.data["frames_written"] += int(n)
        due = time.perf_counter() - self._last_write >= self.interval_s
        if self.data["frames_written"] % self.every == 0 or due:
            self.write()

    def write(self) -> None:
        """Rewrite ``run.json`` atomically now."""
        self._last_write = now = time.perf_counter()
        elapsed = now - self._t0
        self.data["elapsed_s"] = elapsed
        self.data["updated"] = _now()
        n = self.data["frames_written"]
        self.data["processing_fps"] = n / elapsed if elapsed > 0 and n else None
        counts = self.data["timing_counts"]
        self.data["timings_per_call_ms"] = {
            k: 1000.0 * v / counts[k] for k, v in self.data["timings_s"].items() if counts.get(k)
        }
        text = json.dumps(self.data, indent=2, default=json_default).encode()
        tmp = self.path.with_name(self.path.name + ".tmp")
        try:
            with open(tmp, "wb") as f:
                f.write(text)
            os.replace(tmp, self.path)
        except OSError:
            _unlink(tmp)
            raise
        self._keep_reserve(len(text))

    def _keep_reserve(self, size: int) -> None:
        """Hold room for the last rewrite: a file of at least twice ``size`` bytes (and 64 KiB) beside run.json.

        A full disk fails the run; the final ``run.json`` saying so is then written in the room
        this file held (:meth:`close` deletes it first). Where it cannot be had, there is none.
        """
        want = max(_RESERVE_MIN, 2 * size)
        if self._reserved >= want or self._reserved < 0:
            return
        try:
            fd = os.open(self._reserve, os.O_WRONLY | os.O_CREAT, 0o644)
            try:
                os.posix_fallocate(fd, 0, want)
            finally:
                os.close(fd)
            self._reserved = want
        except OSError:
            self._reserved = -1 if self._reserved == 0 else self._reserved  # keep what is held; no retry per frame

    def close(self, status: str = "complete", message: str | None = None, **entries) -> None:
        """Write the final ``run.json`` (``status``, ``message``, ``finished`` and ``entries``) and free the reserve.

        When ``run.json`` cannot be replaced (no room for a second copy, a folder where no file can be
        created), it is rewritten in place, so that it still says how the run ended.
        """
        self.data["status"] = status
        if message:
            self.data["message"] = message
        self.data.update(entries)
        self.data["finished"] = _now()
        _unlink(self._reserve)
        self._reserved = -1
        try:
            self.write()
        except OSError:
            text = json.dumps(self.data, indent=2, default=json_default).encode()
            with open(self.path, "r+b") as f:  # not atomic, but the last word of the run
                f.write(text)
                f.truncate()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.close("complete")
        elif issubclass(exc_type, KeyboardInterrupt):
            self.close("terminated" if getattr(exc, "signum", None) else "interrupted")
        else:
            self.close("failed", f"{exc_type.__name__}: {exc}")
        return False


_RESERVE_MIN = 64 * 1024  # bytes held for the final run.json


def _unlink(path: Path) -> None:
    try:
        path.unlink()
    except OSError:
        pass  # absent, or a folder where nothing can be removed


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


def process_start_time(pid: int) -> int | None:
    """Start time of process ``pid`` in clock ticks since boot (``/proc/<pid>/stat`` field 22), or None.

    Together with the pid it names one process: a pid reused later has another start time.
    """
    try:
        text = Path(f"/proc/{int(pid)}/stat").read_text()
        # the command name (field 2) is in parentheses and may hold spaces
        return int(text[text.rindex(")") + 2 :].split()[19])
    except (OSError, ValueError, IndexError):
        return None

"""C3D marker file of a tracking run (``ambicap.c3d``), written with the ``c3d`` library.

C3D (www.c3d.org, "The C3D File Format: A Technical User Guide", Motion
Lab Systems) is the binary marker format of biomechanics labs, read by
Vicon Nexus, Qualisys, Mokka, OpenSim's C3D adapter, ``ezc3d`` and
Pose2Sim. We write it with EmbodiedCognition's pure-Python ``c3d`` package
(the one Pose2Sim uses, ``Pose2Sim/Utilities/trc_to_c3d.py``); no copy of
the format is written here.

Content
-------
* ``POINT:LABELS``: the 17 keypoints of :data:`ambicap.body.KEYPOINTS`
  (or the names given; :class:`C3dCollector` with ``marker_names="pose2sim"``:
  Pose2Sim's HALPE_26 markers where its model expects them, :mod:`ambicap.io.pose2sim`), one marker each;
* coordinates in millimetres (``POINT:UNITS = "mm"``), stored as floats
  (``POINT:SCALE`` < 0), in ambicap's world frame, Z up, as lab software
  expects (``POINT:X_SCREEN = +X``, ``POINT:Y_SCREEN = +Z``: the vertical of
  the screen is Z). The TRC, by contrast, is Y up as OpenSim wants;
* ``POINT:RATE``: the input frame rate (Hz); the first frame number
  (``TRIAL:ACTUAL_START_FIELD``, the header's ``first_frame``) is the
  first input frame + 1, as the TRC's ``Frame#``;
* one C3D frame per input frame, consecutive: a frame without estimate (or
  a NaN keypoint, or an input frame number skipped) is a gap, the C3D way:
  residual -1, which readers give back as NaN (``ezc3d``) or as a negative
  residual (``c3d``); the coordinates stored with it mean nothing (the
  ``c3d`` writer leaves those of the previous valid frame there).

When it is written
------------------
The frame count is in the header and the parameter section, so a C3D file
cannot be appended to. The frames are kept in memory (17 x 3 float32 each)
and the whole file is rewritten to ``<name>.tmp`` then moved over the file
with ``os.replace`` (atomic on POSIX): at close, and while the run goes
every ``interval_s`` seconds of wall clock, but not more often than every
``cost_factor`` times the duration of the last rewrite, so that rewriting a
long run stays below ~1/``cost_factor`` of the run's time. A killed run
thus leaves a valid C3D holding the frames of the last rewrite, never a
truncated one; so does a rewrite that finds the disk full (its temporary
file is removed).
"""

from __future__ import annotations

import contextlib
import os
import time
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..body.keypoints import KEYPOINTS
from .pose2sim import frame_markers
from .pose2sim import marker_names as marker_names_of

__all__ = ["C3dWriter", "C3dCollector"]


class C3dWriter:
    """Collect marker frames and keep ``path`` a valid C3D file of them (see the module docstring).

    Parameters
    ----------
    path : output ``.c3d`` file.
    fps : frame rate, Hz (> 0).
    marker_names : marker labels (default the 17 keypoints).
    interval_s : wall-clock seconds between rewrites while frames come (None: only at close).
    cost_factor : a rewrite waits at least this many times the duration of the previous one.
    """

    def __init__(
        self,
        path,
        fps: float,
        marker_names: Sequence[str] = KEYPOINTS,
        interval_s: float | None = 10.0,
        cost_factor: float = 20.0,
    ):
        if not fps > 0:
            raise ValueError(f"fps must be positive, not {fps}")
        self.path = Path(path)
        self.fps = float(fps)
        self.markers = [str(m) for m in marker_names]
        self.interval_s = interval_s
        self.cost_factor = float(cost_factor)
        self._first: int | None = None  # input frame number of the first C3D frame
        # (capacity, M, 3) mm, NaN for a gap: float32 as the file stores them, one block grown by
        # doubling (an hour at 25 fps of 17 markers is 18 MB, not the 50 of one array per frame)
        self._buf = np.empty((0, len(self.markers), 3), np.float32)
        self._n = 0
        self._last_write = time.monotonic()
        self._last_cost = 0.0
        self._written = 0
        self.closed = False

    @property
    def n_frames(self) -> int:
        """Frames held (written to the file at the next rewrite)."""
        return self._n

    @property
    def frames_written(self) -> int:
        """Frames the file on disk holds."""
        return self._written

    def write(self, frame: int, time_s: float, points: np.ndarray | None) -> None:
        """Add input frame ``frame`` at ``time_s`` (s): ``points`` (M, 3) in m, world; None or NaN: a gap.

        Frame numbers must increase; skipped numbers become gaps, so that C3D frame i is
        input frame ``first + i`` at ``time_s = (first + i) / fps`` for a stream starting at 0.
        """
        if self.closed:
            raise ValueError(f"{self.path} is closed")
        m = len(self.markers)
        if points is None:
            p = np.full((m, 3), np.nan)
        else:
            p = np.asarray(points, float)
            if p.shape != (m, 3):
                raise ValueError(f"points must have shape ({m}, 3), got {p.shape}")
            p = p * 1000.0
        frame = int(frame)
        if self._first is None:
            self._first = frame
        expected = self._first + self._n
        if frame < expected:
            raise ValueError(f"{self.path}: frame {frame} comes after frame {expected - 1}")
        need = self._n + frame - expected + 1
        if need > len(self._buf):
            grown = np.empty((max(need, 2 * len(self._buf), 64), m, 3), np.float32)
            grown[: self._n] = self._buf[: self._n]
            self._buf = grown
        self._buf[self._n : need - 1] = np.nan  # skipped input frames: gaps
        self._buf[need - 1] = p
        self._n = need
        due = self.interval_s is not None and time.monotonic() - self._last_write >= max(
            self.interval_s, self.cost_factor * self._last_cost
        )
        if due:
            self.flush()

    def flush(self) -> None:
        """Rewrite the file with every frame held (temporary file, then an atomic rename)."""
        import c3d

        t0 = time.monotonic()
        m = len(self.markers)
        writer = c3d.Writer(point_rate=self.fps, analog_rate=0.0, point_scale=-1.0, point_units="mm  ")
        writer.set_point_labels(self.markers)
        writer.set_screen_axis(X="+X", Y="+Z")
        frames = self._buf[: self._n] if self._n else np.full((1, m, 3), np.nan, np.float32)  # at least one frame
        no_analog = np.zeros((0, 0), np.float32)
        for p in frames:
            rows = np.zeros((m, 5), np.float32)  # x, y, z, residual, camera mask
            ok = np.all(np.isfinite(p), axis=1)
            rows[ok, :3] = p[ok]
            rows[~ok, 3] = -1.0  # the C3D mark of an invalid point
            writer.add_frames((rows, no_analog))
        writer.set_start_frame((self._first or 0) + 1)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_name(self.path.name + ".tmp")
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # "No analog data found": there is none, by design
                with open(tmp, "wb") as fh:
                    writer.write(fh)
                    fh.flush()
                    os.fsync(fh.fileno())
            os.replace(tmp, self.path)
        except OSError:
            # a full disk or a read-only folder: the file of the last rewrite stays, and no temporary file
            with contextlib.suppress(OSError):
                tmp.unlink()
            raise
        self._written = self._n
        self._last_write = time.monotonic()
        self._last_cost = self._last_write - t0

    def close(self) -> None:
        """Write the file a last time; further writes are errors."""
        if not self.closed:
            self.flush()
            self.closed = True

    def __enter__(self) -> C3dWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class C3dCollector:
    """Collector of :func:`ambicap.app.track` writing ``<name>.c3d`` (see :mod:`ambicap.app.collectors`).

    ``interval_s``: wall-clock seconds between rewrites while the run goes (:class:`C3dWriter`).
    The keypoints are those of ``joints.csv``, so the C3D and ``joints.csv`` hold the same frames.
    ``marker_names``: "ambicap" (the 17 keypoints) or "pose2sim" (Pose2Sim's HALPE_26 markers,
    :func:`ambicap.io.pose2sim.marker_points`).
    """

    def __init__(self, interval_s: float | None = 10.0, marker_names: str = "ambicap"):
        self.interval_s = interval_s
        self._naming = marker_names
        self._names = marker_names_of(marker_names)
        self._w: C3dWriter | None = None
        self._pipeline = None

    def open(self, context) -> None:
        self._pipeline = context.pipeline
        self._w = C3dWriter(
            context.out_dir / f"{context.name}.c3d", context.fps, marker_names=self._names, interval_s=self.interval_s
        )

    def write(self, frame) -> None:
        assert self._w is not None
        self._w.write(frame.index, frame.t, frame_markers(self._naming, self._pipeline, frame)[0])

    def close(self, summary) -> None:
        if self._w is not None:
            self._w.close()

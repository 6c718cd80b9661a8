"""Offline smoothing of a finished file run: the outputs rewritten from the smoothed states.

The writers of :mod:`ambicap.app.collectors` stream the raw per-frame rows, so
a killed run keeps every complete row. :class:`SmoothingCollector` keeps the
same rows in memory (frame, time, state, confidence, usable cameras, whether
the filter re-initialised there); when the run ends *complete*, it smooths the
state trajectory (:class:`~ambicap.filters.smoothing.ButterworthSmoother`:
zero-phase Butterworth, circular yaw unwrapped, each run of estimated frames
on its own, a re-initialisation starting a new run) and rewrites
``joints.csv``, ``states.csv``, ``<name>.trc`` and ``<name>.bvh`` (and
``angles.csv``, ``<name>.c3d`` when written) from the smoothed states, the
joints by the model's forward kinematics (so the files agree). Each file is
written under its own name in a temporary folder inside the output folder,
then moved over the raw one with ``os.replace`` (atomic on one file system):
a reader, or a run killed during the rewrite, sees either the raw file or the
smoothed one, never half of either.

A run that ends otherwise (interrupted, terminated, failed) keeps its raw
rows, and so does one whose cutoff is at or above the Nyquist frequency of
the input rate (one warning). The confidence and ``cameras_ok`` columns are
those of the raw estimate. ``run.json`` records ``smoothing: {"method":
"butterworth", "order", "cutoff_hz", "applied"}`` (and ``reason`` when the
cutoff ruled it out), the collector's :meth:`~SmoothingCollector.summary`.
The rows and their smoothing are :class:`~ambicap.app.rows.TrackedRows`, which the
trajectories plot keeps too (:class:`~ambicap.app.collectors.TrajectoryPlot`):
it draws the same smoothed joints without depending on this collector.
"""

from __future__ import annotations

import logging
import os
import shutil
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ambicap.filters.smoothing import JUMP_M, ButterworthSmoother, check_cutoff
from ambicap.io import AnglesWriter, BvhWriter, JointsWriter, StatesWriter, TrcWriter
from ambicap.io.c3d_writer import C3dWriter
from ambicap.io.pose2sim import marker_set

from .rows import TrackedRows, model_joints
from .summary import CollectorSummary

if TYPE_CHECKING:
    from .collectors import FrameRecord, RunContext
    from .summary import RunSummary

log = logging.getLogger("ambicap")

__all__ = ["SmoothingCollector", "rewrite_outputs"]

_TMP = ".smoothing.tmp"


def rewrite_outputs(
    out_dir: Path,
    name: str,
    model,
    fps: float,
    rows: list[tuple[int, float, np.ndarray | None, float | None, int | None]],
    marker_names: str = "ambicap",
) -> list[np.ndarray | None]:
    """Write joints.csv, states.csv, ``name``.trc and ``name``.bvh of ``rows`` and replace the files in ``out_dir``.

    ``name``.c3d and ``angles.csv`` are rewritten too when the run wrote them. ``marker_names``: the naming of
    the TRC and C3D markers, as the run wrote them (:func:`ambicap.io.pose2sim.marker_set`).

    rows : per input frame ``(frame, time_s, state (D,) or None, confidence or None, cameras_ok or None)``;
        the joints are ``model.joints(state)``.

    Returns the per-frame joints written, ``(17, 3)`` m, or None for frames without a state.
    """
    tmp = out_dir / _TMP
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    files = ["joints.csv", "states.csv", f"{name}.trc", f"{name}.bvh"]
    c3d = (out_dir / f"{name}.c3d").exists()
    angles = (out_dir / "angles.csv").exists()
    index, markers = marker_set(marker_names)
    index = list(index)
    try:
        joints = model_joints(model, [r[2] for r in rows])
        jw, sw = JointsWriter(tmp / files[0]), StatesWriter(tmp / files[1], model.dof_names)
        tw, bw = TrcWriter(tmp / files[2], fps, marker_names=markers), BvhWriter(tmp / files[3], model, fps)
        with jw, sw, tw, bw:
            for (frame, t, state, conf, cams), j in zip(rows, joints):
                jw.write(frame, t, j, conf, cams)
                sw.write(frame, t, state)
                tw.write(frame, t, None if j is None else j[index])
                bw.write(state)
        if c3d:
            with C3dWriter(tmp / f"{name}.c3d", fps, marker_names=markers, interval_s=None) as cw:
                for (frame, t, _, _, _), j in zip(rows, joints):
                    cw.write(frame, t, None if j is None else j[index])
            files.append(f"{name}.c3d")
        if angles:
            with AnglesWriter(tmp / "angles.csv") as aw:
                for (frame, t, _, _, _), j in zip(rows, joints):
                    aw.write(frame, t, j)
            files.append("angles.csv")
        for f in files:
            os.replace(tmp / f, out_dir / f)
        return joints
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


class SmoothingCollector:
    """Keeps the rows of the run; at the end of a complete run, smooths the states and rewrites the outputs.

    smoother : the :class:`~ambicap.filters.smoothing.ButterworthSmoother` (order, cutoff).
    jump_m : a re-initialisation whose keypoints moved more than this on average (m) starts a new
        smoothing run (0: every re-initialisation, ``inf``: none; :func:`~ambicap.filters.smoothing.jump_breaks`).
    marker_names : the naming of the TRC and C3D markers the run writes (:func:`ambicap.io.pose2sim.marker_set`).

    A cutoff at or above the Nyquist frequency of the input rate is a warning at open (in the run's
    summary too), and the outputs stay raw. Place it after the joints, states, TRC and BVH
    collectors (they close first).
    """

    def __init__(
        self, smoother: ButterworthSmoother | None = None, jump_m: float = JUMP_M, marker_names: str = "ambicap"
    ):
        self.smoother = smoother or ButterworthSmoother()
        self.jump_m = float(jump_m)
        self.marker_names = marker_names
        marker_set(marker_names)  # an unknown naming fails here, not after the run
        self._ctx: RunContext | None = None
        self._rows = TrackedRows()
        self._model = None
        #: why the outputs are not smoothed whatever the run's end (the cutoff), or None
        self.reason: str | None = None
        self.applied = False

    def open(self, context: RunContext) -> None:
        self._ctx = context
        self._model = context.pipeline.model
        self.reason = check_cutoff(self.smoother.cutoff_hz, context.fps)
        if self.reason is not None:
            text = f"{self.reason}: the outputs are not smoothed (lower --smooth-cutoff)"
            log.warning("%s", text)
            context.summary.warnings.append(text)

    def write(self, frame: FrameRecord) -> None:
        if self.reason is None:
            self._rows.add(frame)

    def close(self, summary: RunSummary) -> None:
        if self._ctx is None or self.reason is not None or summary.status != "complete" or not self._rows:
            return
        ctx = self._ctx
        smoothed = self._rows.smoothed_states(self._model, ctx.fps, self.smoother, self.jump_m)
        rows = [(f, t, s, c, n) for (f, t, _, c, n), s in zip(self._rows.rows, smoothed)]
        rewrite_outputs(ctx.out_dir, ctx.name, self._model, ctx.fps, rows, self.marker_names)
        self.applied = True

    def summary(self) -> CollectorSummary:
        """``smoothing`` for run.json (:meth:`~ambicap.filters.smoothing.ButterworthSmoother.describe`) and its line."""
        entry = self.smoother.describe(applied=self.applied)
        if self.reason is not None:
            entry["reason"] = self.reason
        done = "applied" if self.applied else "not applied"
        line = f"smoothing       Butterworth order {entry['order']}, {entry['cutoff_hz']:g} Hz, {done}"
        return CollectorSummary({"smoothing": entry}, [line])

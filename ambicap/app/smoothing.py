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
from ambicap.io.pose2sim import FEET_GATE_M, POSE2SIM_NAMES, frame_markers, marker_points
from ambicap.io.pose2sim import marker_names as marker_names_of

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
    feet: list[np.ndarray | None] | None = None,
) -> list[np.ndarray | None]:
    """Write joints.csv, states.csv, ``name``.trc and ``name``.bvh of ``rows`` and replace the files in ``out_dir``.

    ``name``.c3d and ``angles.csv`` are rewritten too when the run wrote them. ``marker_names``: the naming of
    the TRC and C3D markers, as the run wrote them (:func:`ambicap.io.pose2sim.marker_points`); ``feet``: per
    row the measured heels and toes ``(4, 3)`` (NaN where not seen) or None, for the ``pose2sim`` markers.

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
    markers = marker_names_of(marker_names)
    naming = marker_names
    try:
        states = [r[2] for r in rows]
        est = [i for i, s in enumerate(states) if s is not None]
        joints = model_joints(model, states)
        points: list[np.ndarray | None] = [None] * len(rows)
        if est:
            measured = None
            if feet is not None:
                measured = np.array([np.full((4, 3), np.nan) if feet[i] is None else feet[i] for i in est])
            all_points = marker_points(naming, model, np.array([states[i] for i in est]), measured)
            for k, i in enumerate(est):
                points[i] = all_points[k]
        jw, sw = JointsWriter(tmp / files[0]), StatesWriter(tmp / files[1], model.dof_names)
        tw, bw = TrcWriter(tmp / files[2], fps, marker_names=markers), BvhWriter(tmp / files[3], model, fps)
        with jw, sw, tw, bw:
            for (frame, t, state, conf, cams), j, p in zip(rows, joints, points):
                jw.write(frame, t, j, conf, cams)
                sw.write(frame, t, state)
                tw.write(frame, t, p)
                bw.write(state)
        if c3d:
            with C3dWriter(tmp / f"{name}.c3d", fps, marker_names=markers, interval_s=None) as cw:
                for (frame, t, _, _, _), p in zip(rows, points):
                    cw.write(frame, t, p)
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
    marker_names : the naming of the TRC and C3D markers the run writes (:func:`ambicap.io.pose2sim.marker_points`).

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
        marker_names_of(marker_names)  # an unknown naming fails here, not after the run
        self._ctx: RunContext | None = None
        self._rows = TrackedRows()
        #: per frame the measured heels and toes (4, 3) of the learned cue, or None
        self._feet: list[np.ndarray | None] = []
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
            assert self._ctx is not None
            self._feet.append(frame_markers(self.marker_names, self._ctx.pipeline, frame)[1])

    def close(self, summary: RunSummary) -> None:
        if self._ctx is None or self.reason is not None or summary.status != "complete" or not self._rows:
            return
        ctx = self._ctx
        smoothed = self._rows.smoothed_states(self._model, ctx.fps, self.smoother, self.jump_m)
        rows = [(f, t, s, c, n) for (f, t, _, c, n), s in zip(self._rows.rows, smoothed)]
        feet = self._smoothed_feet(self._model, ctx.fps, [r[2] for r in self._rows.rows], smoothed)
        rewrite_outputs(ctx.out_dir, ctx.name, self._model, ctx.fps, rows, self.marker_names, feet)
        self.applied = True

    def summary(self) -> CollectorSummary:
        """``smoothing`` for run.json (:meth:`~ambicap.filters.smoothing.ButterworthSmoother.describe`) and its line."""
        entry = self.smoother.describe(applied=self.applied)
        if self.reason is not None:
            entry["reason"] = self.reason
        done = "applied" if self.applied else "not applied"
        line = f"smoothing       Butterworth order {entry['order']}, {entry['cutoff_hz']:g} Hz, {done}"
        return CollectorSummary({"smoothing": entry}, [line])

    def _smoothed_feet(self, model, fps, raw, smoothed) -> list[np.ndarray | None] | None:
        """The measured heels and toes moved with the smoothed body: their offsets from the raw model's
        heels and big toes are low-passed as the states are (each point's runs of frames on its own) and
        added to the smoothed model's; None when no frame has measured feet."""
        if not any(f is not None for f in self._feet):
            return None
        est = [i for i, x in enumerate(raw) if x is not None and smoothed[i] is not None]
        if not est:
            return None
        cols = [POSE2SIM_NAMES.index(n) for n in ("LHeel", "LBigToe", "RHeel", "RBigToe")]
        model_raw = marker_points("pose2sim", model, np.array([raw[i] for i in est]))[:, cols]
        model_smooth = marker_points("pose2sim", model, np.array([smoothed[i] for i in est]))[:, cols]
        measured = np.array([np.full((4, 3), np.nan) if self._feet[i] is None else self._feet[i] for i in est])
        offset = measured - model_raw
        offset[np.linalg.norm(offset, axis=-1) >= FEET_GATE_M] = np.nan  # the outliers marker_points rejects
        for k in range(4):
            offset[:, k] = self.smoother.smooth(offset[:, k], fps)
        out: list[np.ndarray | None] = [None] * len(raw)
        for r, i in enumerate(est):
            out[i] = model_smooth[r] + offset[r]
        return out

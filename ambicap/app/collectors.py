"""Output writers of a tracking run as pluggable collectors.

:func:`ambicap.app.track` runs a :class:`~ambicap.Pipeline` over the
frames of an input and hands every frame to a list of collectors, after the
collectors of N. Chopin's ``particles`` library: a user adds an output by
passing one more object, without touching the loop. A collector has three
methods (:class:`Collector`):

* ``open(context)`` once before the first frame, with the :class:`RunContext`
  (output folder, inputs, pipeline, the run's live summary);
* ``write(frame)`` per input frame, with a :class:`FrameRecord` (index, time,
  images, the pipeline's step or None for a dropped frame);
* ``close(summary)`` once at the end, also after a failure or an interruption,
  with the run's :class:`~ambicap.app.RunSummary` (its ``status`` says how the run ended);
* optionally ``summary()``, its results so far as a
  :class:`~ambicap.app.summary.CollectorSummary` (run.json entries, lines of the
  printed summary): the run loop gathers them after ``open`` and after ``close``
  (:meth:`~ambicap.app.RunSummary.gather`), so the run log records them.

A collector keeps its own results and reads what it needs of the run (the
model, the frame rate) at ``open``; none depends on another, so their order
does not matter, except that :class:`~ambicap.app.smoothing.SmoothingCollector`
rewrites the files of the four writers it follows once they are closed, and
:class:`RunLogCollector` comes last.

The writers of ``ambicap track`` are wrapped here: joints (and their angles), states, TRC, BVH,
overlay videos, the trajectories plot and ``run.json``
(:mod:`ambicap.io.outputs`, :mod:`ambicap.viz.overlay`). The held-out-camera IoU is in
:mod:`ambicap.app.holdout`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from ambicap import __version__
from ambicap.cameras import CameraRig
from ambicap.filters.smoothing import check_cutoff
from ambicap.io import AnglesWriter, BvhWriter, JointsWriter, RunLog, StatesWriter, TrcWriter
from ambicap.io.pose2sim import frame_markers
from ambicap.io.pose2sim import marker_names as marker_names_of
from ambicap.timing import StageTimer
from ambicap.tracker import TrackStep
from ambicap.tracker.confidence import QUALITY_FIELDS
from ambicap.viz import OverlayWriter, plot_trajectories

from .rows import TrackedRows, model_joints
from .summary import CollectorSummary

if TYPE_CHECKING:
    from ambicap.filters.smoothing import ButterworthSmoother
    from ambicap.io import MultiCameraInput
    from ambicap.pipeline import Pipeline

    from .summary import RunSummary

log = logging.getLogger("ambicap")


@dataclass
class RunContext:
    """What a collector may need to know about the run, given to :meth:`Collector.open`.

    out_dir : the output folder (exists).
    inputs : the opened input.
    pipeline : the pipeline tracking it (``model``, ``cameras``, ``config``, ``fps``).
    name : base name of the TRC and BVH files.
    holdout : the camera left out of tracking, or None.
    background_samples : camera -> frames of the clip the backgrounds were learned from, or None.
    no_video, realtime : the run's options.
    summary : the run's :class:`~ambicap.app.RunSummary`, updated as the run goes.
    timer : per-stage milliseconds accumulated over the run (:class:`~ambicap.timing.StageTimer`).
    """

    out_dir: Path
    inputs: MultiCameraInput
    pipeline: Pipeline
    name: str
    holdout: str | None
    background_samples: dict | None
    no_video: bool
    realtime: bool
    summary: RunSummary
    timer: StageTimer

    @property
    def fps(self) -> float:
        return self.inputs.fps


@dataclass
class FrameRecord:
    """One input frame as the collectors see it.

    index : frame number of the input.
    t : time, s.
    images : camera name -> image as delivered (None: no usable frame), all cameras of the input.
    step : the pipeline's :class:`~ambicap.tracker.TrackStep` (with its ``cues``), or None
        for a frame dropped to keep up.
    cameras_ok : tracked cameras that delivered a usable image.
    """

    index: int
    t: float
    images: dict
    step: TrackStep | None
    cameras_ok: int

    @property
    def estimated(self) -> bool:
        """The frame has a body estimate."""
        return self.step is not None and self.step.state is not None

    @property
    def joints(self) -> np.ndarray | None:
        """(17, 3) keypoints (world, m), or None without estimate."""
        return self.step.joints if self.estimated else None

    @property
    def state(self) -> np.ndarray | None:
        """(D,) state, or None without estimate."""
        return self.step.state if self.estimated else None


class Collector(Protocol):
    """A run's output writer: see the module docstring (``summary() -> CollectorSummary`` is optional)."""

    def open(self, context: RunContext) -> None: ...

    def write(self, frame: FrameRecord) -> None: ...

    def close(self, summary: RunSummary) -> None: ...


class JointsCollector:
    """``joints.csv``: keypoints, confidence, usable cameras per frame (:class:`~ambicap.io.outputs.JointsWriter`),
    and beside it ``angles.csv``, their joint angles (:class:`~ambicap.io.outputs.AnglesWriter`; None: not written).
    """

    def __init__(self, filename: str = "joints.csv", angles: str | None = "angles.csv"):
        self.filename = filename
        self.angles = angles
        self._w: Any = None
        self._a: Any = None

    def open(self, context: RunContext) -> None:
        self._w = JointsWriter(context.out_dir / self.filename)
        if self.angles:
            self._a = AnglesWriter(context.out_dir / self.angles)

    def write(self, frame: FrameRecord) -> None:
        conf = frame.step.confidence if frame.estimated else None
        self._w.write(frame.index, frame.t, frame.joints, conf, frame.cameras_ok)
        if self._a is not None:
            self._a.write(frame.index, frame.t, frame.joints)

    def close(self, summary: RunSummary) -> None:
        for w in (self._w, self._a):
            if w is not None:
                w.close()


class ConfidenceCollector:
    """``confidence.csv``: per frame the confidence, the ``unreliable`` flag (1/0) and the evidence behind them.

    The columns after ``unreliable`` are the fields of :class:`~ambicap.tracker.confidence.FrameQuality`
    (empty where a frame lacks one: no estimate, no learned keypoints). Flushed per row.
    """

    def __init__(self, filename: str = "confidence.csv"):
        self.filename = filename
        self._f: Any = None

    def open(self, context: RunContext) -> None:
        self._f = open(context.out_dir / self.filename, "w", newline="")
        self._f.write(",".join(["frame", "time_s", "confidence", "unreliable", *QUALITY_FIELDS]) + "\n")
        self._f.flush()

    def write(self, frame: FrameRecord) -> None:
        cells = [str(int(frame.index)), f"{float(frame.t):.9g}"]
        if frame.estimated:
            q = frame.step.quality.as_dict() if frame.step.quality is not None else {}
            cells += [f"{frame.step.confidence:.4f}", str(int(frame.step.unreliable))]
            cells += [_cell(q.get(k)) for k in QUALITY_FIELDS]
        else:
            cells += [""] * (2 + len(QUALITY_FIELDS))
        self._f.write(",".join(cells) + "\n")
        self._f.flush()

    def close(self, summary: RunSummary) -> None:
        if self._f is not None:
            self._f.close()


def _cell(v) -> str:
    return "" if v is None or not np.isfinite(v) else f"{v:.6g}"


class StatesCollector:
    """``states.csv``: the DOF vector per frame (:class:`~ambicap.io.outputs.StatesWriter`)."""

    def __init__(self, filename: str = "states.csv"):
        self.filename = filename
        self._w: Any = None

    def open(self, context: RunContext) -> None:
        self._w = StatesWriter(context.out_dir / self.filename, context.pipeline.model.dof_names)

    def write(self, frame: FrameRecord) -> None:
        self._w.write(frame.index, frame.t, frame.state)

    def close(self, summary: RunSummary) -> None:
        if self._w is not None:
            self._w.close()


class TrcCollector:
    """``<name>.trc``: OpenSim/Pose2Sim markers (:class:`~ambicap.io.outputs.TrcWriter`).

    ``marker_names``: "ambicap" (the 17 keypoints) or "pose2sim" (Pose2Sim's HALPE_26 markers, each where
    its model expects it, :func:`ambicap.io.pose2sim.marker_points`).
    """

    def __init__(self, marker_names: str = "ambicap") -> None:
        self._w: Any = None
        self._naming = marker_names
        self._names = marker_names_of(marker_names)
        self._pipeline: Any = None

    def open(self, context: RunContext) -> None:
        self._pipeline = context.pipeline
        self._w = TrcWriter(context.out_dir / f"{context.name}.trc", context.fps, marker_names=self._names)

    def write(self, frame: FrameRecord) -> None:
        self._w.write(frame.index, frame.t, frame_markers(self._naming, self._pipeline, frame)[0])

    def close(self, summary: RunSummary) -> None:
        if self._w is not None:
            self._w.close()


class BvhCollector:
    """``<name>.bvh``: animation of the body model (:class:`~ambicap.io.outputs.BvhWriter`).

    The hierarchy holds the segment lengths of the pipeline's model, read at open: the body size
    is decided before the pipeline is built (:mod:`ambicap.pipeline`), so it is the model of every row.
    """

    def __init__(self) -> None:
        self._w: Any = None

    def open(self, context: RunContext) -> None:
        self._w = BvhWriter(context.out_dir / f"{context.name}.bvh", context.pipeline.model, context.fps)

    def write(self, frame: FrameRecord) -> None:
        self._w.write(frame.state)

    def close(self, summary: RunSummary) -> None:
        if self._w is not None:
            self._w.close()


class OverlayCollector:
    """``overlay/<camera>.mp4``: each view with the estimate drawn over it (:class:`~ambicap.viz.OverlayWriter`).

    ``max_side``: the videos are scaled down to about this many pixels on the long side
    (full-HD videos cost more to encode than the tracking itself).
    """

    def __init__(self, max_side: float = 640.0):
        self.max_side = max_side
        self._w: Any = None

    def open(self, context: RunContext) -> None:
        inp = context.inputs
        rig = CameraRig([inp.rig[n] for n in inp.camera_names])
        scale = min(1.0, self.max_side / max(max(c.size) for c in rig))
        self._w = OverlayWriter(context.out_dir, rig, context.fps, scale=scale, bayer=inp.bayer)

    def write(self, frame: FrameRecord) -> None:
        est = frame.estimated
        unreliable = est and frame.step.unreliable
        label = ("" if est else "no estimate") + (" unreliable" if unreliable else "")
        self._w.write(frame.index, frame.images, skeleton=frame.joints, label=label)

    def close(self, summary: RunSummary) -> None:
        if self._w is not None:
            self._w.close()


class TrajectoryPlot:
    """``trajectories.png`` at the end: the skeleton at a few instants and the head/hands paths.

    ``smoother``: the run's :class:`~ambicap.filters.smoothing.ButterworthSmoother`, or None (raw
    outputs). At the end of a complete run whose cutoff is below the Nyquist frequency, the plot draws
    the joints smoothed from its own rows exactly as :class:`~ambicap.app.smoothing.SmoothingCollector`
    rewrites the files (the figure shows what they hold), whatever the order of the two.
    Without a smoother (a live input, or ``--no-smooth``) the plot needs no whole trajectory: beyond
    :attr:`MAX_FRAMES` frames it keeps every other one and doubles its stride, so that a run of any
    length holds between half and all of that many rows (an hour of live input stays bounded).
    """

    #: rows kept without a smoother (about 0.6 kB each)
    MAX_FRAMES = 4096

    def __init__(self, filename: str = "trajectories.png", smoother: ButterworthSmoother | None = None):
        self.filename = filename
        self.smoother = smoother
        self._rows = TrackedRows()
        self._path: Path | None = None
        self._model: Any = None
        self._fps = 0.0
        self._seen, self._stride = 0, 1

    def open(self, context: RunContext) -> None:
        self._path = context.out_dir / self.filename
        self._model = context.pipeline.model
        self._fps = context.fps

    def write(self, frame: FrameRecord) -> None:
        if self.smoother is None:
            self._seen += 1
            if (self._seen - 1) % self._stride:
                return
        self._rows.add(frame)
        if self.smoother is None and len(self._rows) >= self.MAX_FRAMES:
            self._rows.keep_every(2)
            self._stride *= 2

    def _joints(self, status: str) -> tuple[list[np.ndarray], list[float]]:
        """The joints to draw (frames with an estimate) and their times, s: smoothed as the files are."""
        rows = self._rows
        states: list[np.ndarray | None] = [r[2] for r in rows.rows]
        if (
            self.smoother is not None
            and status == "complete"
            and check_cutoff(self.smoother.cutoff_hz, self._fps) is None
        ):
            joints = model_joints(self._model, rows.smoothed_states(self._model, self._fps, self.smoother))
        else:
            joints = [rows.joints[i] if s is not None else None for i, s in enumerate(states)]
        pairs = [(j, r[1]) for j, r in zip(joints, rows.rows) if j is not None]
        return [j for j, _ in pairs], [t for _, t in pairs]

    def close(self, summary: RunSummary) -> None:
        if self._path is None or not len(self._rows):
            return
        joints, times = self._joints(summary.status)
        if not joints:
            return
        try:
            plot_trajectories(np.array(joints), np.array(times), self._path)
        except Exception as exc:  # a plot must never cost the results
            log.warning("could not draw %s: %s", self._path.name, exc)


class PersonCollector:
    """run.json's ``person``: who was chosen before tracking and who else was seen (:mod:`ambicap.cues.people`,
    :attr:`ambicap.Pipeline.person_info`), and one line of the printed summary."""

    def __init__(self) -> None:
        self._info: dict | None = None

    def open(self, context: RunContext) -> None:
        self._info = getattr(context.pipeline, "person_info", None)

    def write(self, frame: FrameRecord) -> None:
        pass

    def close(self, summary: RunSummary) -> None:
        pass

    def summary(self) -> CollectorSummary:
        info = self._info
        if info is None or info.get("chosen") is None:
            return CollectorSummary({"person": info})
        x, y = info["chosen"]["floor_m"]
        n = len(info["alternatives"])
        line = f"{'person':16s}{info['how']}: floor ({x:.2f}, {y:.2f}) m, {n} other(s) in view"
        return CollectorSummary({"person": info}, [line])


class RunLogCollector:
    """``run.json``: inputs, parameters, version, per-stage timings, counts; rewritten as the run goes.

    Written last for every frame, so that ``frames_written`` counts the frames every other
    collector has; opened and closed last, so that it records the results of the others
    (:attr:`~ambicap.app.RunSummary.results`).
    """

    def __init__(self, filename: str = "run.json", config: dict | None = None):
        self.filename = filename
        self.config = config  # the run's configuration, every section (ambicap.app.config.recorded_config)
        self._log: Any = None
        self._ctx: RunContext | None = None

    def open(self, context: RunContext) -> None:
        self._ctx = context
        self._log = RunLog(
            context.out_dir / self.filename,
            software=f"ambicap {__version__}",
            inputs=context.inputs.sources,
            cameras=context.pipeline.cameras,
            holdout=context.holdout,
            parameters=context.pipeline.config.as_dict(),
            cues=context.pipeline.cue_config.cues,
            no_video=context.no_video,
            realtime=context.realtime,
            model=self._model(),
            **context.summary.results,
            **({} if self.config is None else {"config": self.config}),
        )

    def _model(self) -> dict:
        assert self._ctx is not None
        model = self._ctx.pipeline.model
        return {
            "kind": model.kind,
            "dof_names": list(model.dof_names),
            "dimensions": model.dimensions.as_dict(),
            "size": dict(self._ctx.pipeline.size_info),
        }

    def write(self, frame: FrameRecord) -> None:
        assert self._ctx is not None
        s = self._ctx.summary
        self._log.update(frames=s.n_frames, estimated=s.n_estimated, stage_ms=s.per_frame_ms(self._ctx.timer))
        self._log.frame_done()

    def close(self, summary: RunSummary) -> None:
        if self._log is None:
            return
        try:
            input_stats = self._ctx.inputs.summary() if self._ctx else None
        except Exception as exc:  # a figure of the end must not keep run.json at "running"
            input_stats = None
            summary.warnings.append(f"input statistics unavailable: {type(exc).__name__}: {exc}")
        self._log.update(
            frames=summary.n_frames,
            estimated=summary.n_estimated,
            unreliable=summary.unreliable_frames,
            confidence=summary.confidence_summary(),
            dropped=summary.n_dropped,
            fps=summary.fps,
            stage_ms=summary.stage_ms,
            input_stats=input_stats,
            warnings=list(summary.warnings),
            **summary.results,
        )
        extra = {} if summary.files is None else {"files": summary.files}
        self._log.close(summary.status, summary.message, **extra)

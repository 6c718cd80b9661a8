"""What a tracking run did: :class:`RunSummary`, filled by :func:`ambicap.app.track` and its collectors.

The run loop counts the frames and times the stages; a collector keeps its own results and hands
them over as a :class:`CollectorSummary` (its ``summary()`` method: run.json entries and lines of the
printed summary), which the loop gathers after the collector opens and after it closes
(:meth:`RunSummary.gather`).

Its own module so that the collectors (:mod:`ambicap.app.collectors`, :mod:`~ambicap.app.holdout`,
:mod:`~ambicap.app.smoothing`) can name it without importing the run loop that imports them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ambicap.timing import StageTimer

__all__ = ["CollectorSummary", "RunSummary"]


@dataclass
class CollectorSummary:
    """A collector's results as the run's summary holds them (what its ``summary()`` returns).

    entries : run.json entries, name -> JSON-ready value (e.g. ``{"holdout_iou": 0.71}``).
    lines : lines of the printed summary (:meth:`RunSummary.lines`), a 16-character name then the text.
    """

    entries: dict = field(default_factory=dict)
    lines: list = field(default_factory=list)


@dataclass
class RunSummary:
    """What a tracking run did (also written to run.json)."""

    out_dir: Path
    cues: str = ""
    n_frames: int = 0
    n_estimated: int = 0
    n_unreliable: int = 0
    unreliable_frames: list = field(default_factory=list)
    #: per estimated frame its confidence (:mod:`ambicap.tracker.confidence`), and the threshold of ``unreliable``
    confidences: list = field(default_factory=list)
    unreliable_below: float | None = None
    n_dropped: int = 0
    fps: float = 0.0
    stage_ms: dict = field(default_factory=dict)
    #: run.json entries of the run loop's own, e.g. those of a collector that did not run
    #: (``holdout_iou: None``); a collector's entries of the same name replace them (:attr:`results`)
    entries: dict = field(default_factory=dict)
    #: per collector (by ``id``) its latest :class:`CollectorSummary`, in the order they were first gathered
    contributions: dict = field(default_factory=dict, repr=False)
    status: str = "running"
    message: str | None = None
    warnings: list = field(default_factory=list)
    #: after a full or unwritable output folder: output file -> frames it holds (else None)
    files: dict | None = None

    def gather(self, collector) -> None:
        """Take (again) the results of ``collector`` from its ``summary()``, if it has one."""
        summary = getattr(collector, "summary", None)
        if callable(summary):
            self.contributions[id(collector)] = summary()

    @property
    def results(self) -> dict:
        """The run.json entries of the collectors' results (and of the loop's own :attr:`entries`)."""
        out = dict(self.entries)
        for c in self.contributions.values():
            out.update(c.entries)
        return out

    def per_frame_ms(self, timer: StageTimer) -> dict[str, float]:
        """Mean milliseconds per processed frame of each stage of ``timer``."""
        done = max(1, self.n_frames - self.n_dropped)
        return {k: v / done for k, v in timer.ms.items()}

    def confidence_summary(self) -> dict:
        """Mean, median, minimum and 10th percentile of the estimated frames' confidences, and the threshold."""
        c = np.asarray(self.confidences, float)
        stats = {"mean": np.mean, "median": np.median, "min": np.min, "p10": lambda v: np.percentile(v, 10)}
        out = {k: (float(f(c)) if len(c) else None) for k, f in stats.items()}
        return {**out, "unreliable_below": self.unreliable_below, "unreliable": self.n_unreliable}

    def lines(self) -> list[str]:
        out = [f"cues            {_CUE_WORDS.get(self.cues, self.cues)}"] if self.cues else []
        out += [
            f"frames tracked  {self.n_estimated} of {self.n_frames} with an estimate"
            + (f", {self.n_dropped} dropped to keep up" if self.n_dropped else ""),
            f"speed           {self.fps:.1f} frames/s",
            "per stage       " + ", ".join(f"{k} {v:.1f} ms" for k, v in self.stage_ms.items()),
            f"unreliable      {self.n_unreliable} frame(s)"
            + (f": {_ranges(self.unreliable_frames)}" if self.unreliable_frames else ""),
        ]
        if self.confidences:
            c = self.confidence_summary()
            out.append(
                f"confidence      median {c['median']:.2f}, 10th percentile {c['p10']:.2f}"
                + (f" (unreliable below {self.unreliable_below:g})" if self.unreliable_below is not None else "")
            )
        for c in self.contributions.values():
            out += c.lines
        out.append(f"results in      {self.out_dir}")
        return out


_CUE_WORDS = {
    "paper": "paper (silhouettes and skin blobs, no trained network)",
    "learned": "learned (MediaPipe keypoints and person mask)",
    "both": "both (MediaPipe keypoints with the paper's silhouettes and skin blobs)",
    "oracle": "oracle (ground-truth silhouettes and head/hands)",
}


def _ranges(frames: list[int], limit: int = 12) -> str:
    if not frames:
        return ""
    runs, start, prev = [], frames[0], frames[0]
    for f in frames[1:] + [None]:
        if f is not None and f == prev + 1:
            prev = f
            continue
        runs.append(f"{start}" if start == prev else f"{start}-{prev}")
        if f is not None:
            start = prev = f
    text = ", ".join(runs[:limit])
    return text + (f" and {len(runs) - limit} more" if len(runs) > limit else "")

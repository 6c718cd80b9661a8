r"""Measuring a run without ground truth: the IoU of the model in a camera left out of tracking.

The held-out camera gets a cue front end of its own (its background from the
same empty or learned frames as the tracked cameras). It never gets the
tracked body's projection as a prior (``CueConfig.body_prior``, set by the
pipeline on the tracked cameras only), so the reference silhouette stays
independent of the model it scores. In every frame with an
estimate, the body model is projected into that camera
(:func:`ambicap.likelihood.projected_mask`) and compared with its foreground
silhouette :math:`S`: :math:`\mathrm{IoU} = |M \cap S| / |M \cup S|` for the
projected model :math:`M`. Frames without estimate are not processed by
that front end; they and frames without a silhouette get an empty cell in
``holdout.csv`` (``frame,time_s,iou``). The median over frames is its result (run.json's
``holdout_iou`` and a line of the printed summary, :meth:`HoldoutIoU.summary`).
"""

from __future__ import annotations

import csv
from typing import TYPE_CHECKING, Any

import numpy as np

from ambicap.eval.metrics import mask_iou
from ambicap.likelihood import projected_mask
from ambicap.pipeline import extractor_for_inputs

from .collectors import FrameRecord, RunContext
from .summary import CollectorSummary

if TYPE_CHECKING:
    from .summary import RunSummary


class HoldoutIoU:
    """A collector (:mod:`ambicap.app.collectors`) writing the held-out-camera IoU per frame.

    Parameters
    ----------
    camera : the held-out camera's name (default: the run's ``holdout``).
    filename : the CSV written in the output folder.
    """

    def __init__(self, camera: str | None = None, filename: str = "holdout.csv"):
        self.camera = camera
        self.filename = filename
        self.ious: list[float] = []
        self._fh: Any = None

    def open(self, context: RunContext) -> None:
        self.camera = self.camera or context.holdout
        if self.camera is None:
            raise ValueError("HoldoutIoU needs a camera: the run has no holdout")
        self._model = context.pipeline.model
        self._extractor = extractor_for_inputs(
            context.inputs, [self.camera], background_samples=context.background_samples
        )
        self._fh = open(context.out_dir / self.filename, "w", newline="")
        self._csv = csv.writer(self._fh)
        self._csv.writerow(["frame", "time_s", "iou"])

    def iou(self, frame: FrameRecord) -> float | None:
        """IoU of the estimate projected into the held-out camera and its silhouette, or None."""
        if not frame.estimated:
            return None
        cues = self._extractor.process([frame.images.get(self.camera)], t=frame.t)
        sil = cues.silhouettes[0]
        if sil is None:
            return None
        model_mask = projected_mask(self._model, frame.state, self._extractor.rig[0]) > 0
        return mask_iou(model_mask, sil > 0.5)

    def write(self, frame: FrameRecord) -> None:
        iou = self.iou(frame)
        if iou is not None:
            self.ious.append(iou)
        self._csv.writerow([frame.index, f"{frame.t:.4f}", f"{iou:.4f}" if iou is not None else ""])
        self._fh.flush()

    @property
    def median(self) -> float | None:
        """The median IoU over the frames so far, or None before any."""
        return float(np.median(self.ious)) if self.ious else None

    def close(self, summary: RunSummary) -> None:
        if self._fh is not None:
            self._fh.close()

    def summary(self) -> CollectorSummary:
        """``holdout_iou`` (the median, or None) for run.json, and its line once there is one."""
        iou = self.median
        lines = [] if iou is None else [f"held-out IoU    {iou:.3f} (median over frames)"]
        return CollectorSummary({"holdout_iou": iou}, lines)

"""The application layer: a whole tracking run over opened inputs, with its outputs.

:func:`track` runs an :class:`ambicap.Pipeline` over every frame of a
:class:`~ambicap.io.MultiCameraInput` and hands each frame to collectors
(:mod:`ambicap.app.collectors`: the result files, the overlay videos, the run
log, the held-out-camera IoU of :mod:`ambicap.app.holdout`, and any a user
adds). The command line (:mod:`ambicap.cli`) is a thin layer over this package;
the library below it (cues, tracker, filters, ...) never imports it.
"""

from .collectors import Collector, FrameRecord, RunContext
from .holdout import HoldoutIoU
from .track import RunSummary, open_for_tracking, run_cues, track, track_files

__all__ = [
    "Collector",
    "FrameRecord",
    "HoldoutIoU",
    "RunContext",
    "RunSummary",
    "open_for_tracking",
    "run_cues",
    "track",
    "track_files",
]

"""The application layer: a whole tracking run over opened inputs, with its outputs.

:func:`track` runs an :class:`ambicap.Pipeline` over every frame of a
:class:`~ambicap.io.MultiCameraInput` and hands each frame to collectors
(:mod:`ambicap.app.collectors`: the result files, the overlay videos, the run
log, the held-out-camera IoU of :mod:`ambicap.app.holdout`, and any a user
adds). A run's ``run.json`` says how it ended; :func:`run_status` reads it back
and tells a killed run from a running one (:mod:`ambicap.app.status`);
Ctrl-C and SIGTERM stop a run between frames (:mod:`ambicap.app.signals`);
the particle count is checked against the memory available before any work
(:mod:`ambicap.app.limits`). Every setting of a run (cues, tracker,
refinement, filter, outputs) is one :class:`~ambicap.app.config.RunConfig`,
read from a TOML file or a run's ``run.json`` (:func:`~ambicap.app.config.load_config`),
which ``run.json`` records. The command line (:mod:`ambicap.cli`) is a thin layer over this package;
the library below it (cues, tracker, filters, ...) never imports it.
"""

from .collectors import Collector, FrameRecord, RunContext
from .config import RunConfig, load_config
from .holdout import HoldoutIoU
from .limits import check_particle_memory, max_particles
from .signals import RunTerminated
from .status import RunStatus, run_status
from .summary import CollectorSummary, RunSummary
from .track import open_for_tracking, run_cues, track, track_files

__all__ = [
    "Collector",
    "CollectorSummary",
    "FrameRecord",
    "HoldoutIoU",
    "RunConfig",
    "RunContext",
    "RunStatus",
    "RunSummary",
    "RunTerminated",
    "check_particle_memory",
    "load_config",
    "max_particles",
    "open_for_tracking",
    "run_cues",
    "run_status",
    "track",
    "track_files",
]

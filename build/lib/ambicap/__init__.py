"""ambicap: markerless human motion capture from ambient cameras.

The names a Python user needs are here, imported on first use so that
``import ambicap`` stays light: :class:`Pipeline` (cues -> tracker, per frame),
its settings :class:`CueConfig` and :class:`TrackerConfig`, its per-frame
result :class:`TrackStep`, the cameras (:class:`CameraRig`,
:func:`load_calibration`), the body (:class:`BodyModel`) and the inputs
(:func:`open_inputs`), and a whole run with its output files (:func:`track`).
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

# Resolved lazily by __getattr__; no TYPE_CHECKING imports of them either, which would
# pull every package into the mypy run that ``make lint`` restricts to the typed ones.
_EXPORTS = {
    "Pipeline": "ambicap.pipeline",
    "CueConfig": "ambicap.cues",
    "TrackerConfig": "ambicap.tracker",
    "TrackStep": "ambicap.tracker",
    "CameraRig": "ambicap.cameras",
    "load_calibration": "ambicap.cameras",
    "BodyModel": "ambicap.body",
    "open_inputs": "ambicap.io",
    "track": "ambicap.app",
}

__all__ = [
    "BodyModel",
    "CameraRig",
    "CueConfig",
    "Pipeline",
    "TrackStep",
    "TrackerConfig",
    "__version__",
    "load_calibration",
    "open_inputs",
    "track",
]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'ambicap' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])

"""JSON encoding of the values ambicap writes to scene.json and run.json."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def json_default(o):
    """``json.dumps(default=...)`` hook: numpy values, paths, slices, dataclasses with ``as_dict``."""
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    if isinstance(o, slice):
        return {"start": o.start, "stop": o.stop, "step": o.step}
    if hasattr(o, "as_dict"):
        return o.as_dict()
    if hasattr(o, "__dict__"):
        return {k: v for k, v in vars(o).items() if not k.startswith("_")}
    return repr(o)

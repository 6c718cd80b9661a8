"""Real human motion capture: BVH loading, keypoint mapping and fitting the body model.

``load_bvh`` reads a clip as world joint positions (m, Z up, on the floor),
``clip_keypoints`` maps it to the 17 ambicap keypoints, ``fit_clip`` fits the
cone model's states to them so that scenes can be rendered from real motion
with known ground truth. ``default_motion_path()`` is the walk shipped in
``ambicap/data/motion``.
"""

from __future__ import annotations

from pathlib import Path

from .bvh import load_bvh
from .clip import MocapClip
from .errors import MocapError
from .mapping import FAMILIES, clip_keypoints, detect_family, dimensions_from_keypoints

DEFAULT_MOTION = "cmu_07_03_walk_daz.bvh"


def default_motion_path() -> Path:
    """Path of the walk clip shipped with the package (CMU 07_03, DAZ skeleton)."""
    from importlib.resources import files

    return Path(str(files("ambicap") / "data" / "motion" / DEFAULT_MOTION))


__all__ = [
    "DEFAULT_MOTION",
    "FAMILIES",
    "MocapClip",
    "MocapError",
    "clip_keypoints",
    "default_motion_path",
    "detect_family",
    "dimensions_from_keypoints",
    "load_bvh",
]

from .fit import FitResult, MotionFit, fit_clip, fit_states, initial_state, resample_keypoints  # noqa: E402

__all__ += ["FitResult", "MotionFit", "fit_clip", "fit_states", "initial_state", "resample_keypoints"]

"""Evaluation: error metrics against ground truth and tools that measure a run.

Nothing in the tracking path imports this package.
"""

from .groundtruth import GroundTruthCues, Part3D, groundtruth_mpjpe
from .metrics import (
    LEG_KEYPOINTS,
    auroc,
    backwards_fraction,
    error_summary,
    exchanged_fraction,
    hands_exchanged,
    jitter,
    keypoint_errors,
    mask_iou,
    mpjpe,
    torso_yaw,
    torso_yaw_error,
)

__all__ = [
    "LEG_KEYPOINTS",
    "GroundTruthCues",
    "Part3D",
    "auroc",
    "backwards_fraction",
    "error_summary",
    "exchanged_fraction",
    "groundtruth_mpjpe",
    "hands_exchanged",
    "jitter",
    "keypoint_errors",
    "mask_iou",
    "mpjpe",
    "torso_yaw",
    "torso_yaw_error",
]

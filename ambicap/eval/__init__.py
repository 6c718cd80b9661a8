"""Evaluation: error metrics against ground truth and tools that measure a run.

Nothing in the tracking path imports this package.
"""

from .groundtruth import GroundTruthCues, Part3D, groundtruth_mpjpe
from .metrics import LEG_KEYPOINTS, keypoint_errors, mask_iou, mpjpe

__all__ = ["LEG_KEYPOINTS", "GroundTruthCues", "Part3D", "groundtruth_mpjpe", "keypoint_errors", "mask_iou", "mpjpe"]

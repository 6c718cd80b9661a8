"""Evaluation: error metrics against ground truth and tools that measure a run.

Nothing in the tracking path imports this package.
"""

from .metrics import LEG_KEYPOINTS, keypoint_errors, mpjpe

__all__ = ["LEG_KEYPOINTS", "keypoint_errors", "mpjpe"]

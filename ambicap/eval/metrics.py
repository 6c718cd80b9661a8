r"""Pose error metrics.

The mean per-joint position error of an estimate :math:`\hat J` against the
truth :math:`J` over the K keypoints both have,

.. math:: \mathrm{MPJPE} = \frac{1}{|K|} \sum_{k \in K} \lVert \hat J_k - J_k \rVert_2 ,

in metres. Keypoints missing (NaN) on either side are left out of K, and for
the upper-body model the knees and ankles are always left out (the model has
no legs to estimate).

The overlap of two binary masks A and B (a projected model and a silhouette)
is their intersection over union, :math:`|A \cap B| / |A \cup B|`.
"""

from __future__ import annotations

import numpy as np

from ambicap.body.keypoints import KEYPOINT_INDEX

#: Keypoints the upper-body (14-DOF) model does not estimate.
LEG_KEYPOINTS: tuple[str, ...] = ("l_knee", "l_ankle", "r_knee", "r_ankle")
_LEGS = [KEYPOINT_INDEX[k] for k in LEG_KEYPOINTS]


def keypoint_errors(joints: np.ndarray, truth: np.ndarray, model: str = "full") -> np.ndarray:
    """Per-keypoint Euclidean errors (m), shape ``(..., 17)``.

    Parameters
    ----------
    joints, truth : ``(..., 17, 3)`` arrays (m), NaN where a keypoint is not known.
    model : ``"full"`` or ``"upper"``; the legs are NaN for ``"upper"``.

    Returns
    -------
    ``(..., 17)`` errors, NaN where either side has no keypoint or it is excluded.
    """
    err = np.linalg.norm(np.asarray(joints, float) - np.asarray(truth, float), axis=-1)
    if model == "upper":
        err = err.copy()
        err[..., _LEGS] = np.nan
    elif model != "full":
        raise ValueError(f"model must be 'full' or 'upper', got {model!r}")
    return err


def mpjpe(joints: np.ndarray, truth: np.ndarray, model: str = "full") -> np.ndarray | float:
    """Mean per-joint position error (m) over the keypoints known on both sides.

    ``joints`` and ``truth`` are ``(17, 3)`` (one frame: a float is returned) or
    ``(F, 17, 3)`` (``(F,)`` returned, NaN for a frame with no common keypoint).
    """
    err = keypoint_errors(joints, truth, model)
    valid = np.isfinite(err)
    n = valid.sum(axis=-1)
    total = np.where(valid, err, 0.0).sum(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(n > 0, total / np.maximum(n, 1), np.nan)
    return float(out) if out.ndim == 0 else out


def mask_iou(a: np.ndarray, b: np.ndarray) -> float | None:
    """Intersection over union of two boolean ``(H, W)`` masks; None when both are empty."""
    union = np.count_nonzero(a | b)
    return np.count_nonzero(a & b) / union if union else None

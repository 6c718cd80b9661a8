r"""Pose error metrics.

The mean per-joint position error of an estimate :math:`\hat J` against the
truth :math:`J` over the K keypoints both have,

.. math:: \mathrm{MPJPE} = \frac{1}{|K|} \sum_{k \in K} \lVert \hat J_k - J_k \rVert_2 ,

in metres. Keypoints missing (NaN) on either side are left out of K, and for
the upper-body model the knees and ankles are always left out (the model has
no legs to estimate).

The overlap of two binary masks A and B (a projected model and a silhouette)
is their intersection over union, :math:`|A \cap B| / |A \cup B|`.

Left/right and front/back (issue 9): the torso's yaw is the azimuth of its
left-pointing axis in the floor plane, the sum of the shoulder line
:math:`J_{ls} - J_{rs}` and the hip line :math:`J_{lh} - J_{rh}` projected on
XY; an estimate *faces backwards* in a frame when its yaw is more than 90
degrees from the truth's. Its hands are *exchanged* when the estimated left
hand is nearer the true right hand than the true left one by more than a
margin, and the estimated right hand nearer the true left hand by as much.

Jitter (issue 9, *Time*): the mean norm of the second difference of a
keypoint's trajectory, :math:`\lVert J_{t+1} - 2 J_t + J_{t-1} \rVert_2`,
the acceleration in m/frame^2, over the frames whose two neighbours are
estimated too and over the hands and ankles (the extremities, where a
particle filter's frame-to-frame noise is largest). Real motion has some
(a hand waving at 1 Hz with 0.3 m amplitude, at 30 fps: about 13 mm/frame^2
at its peak); compare with the ground truth's own.
"""

from __future__ import annotations

import numpy as np

from ambicap.body.keypoints import KEYPOINT_INDEX

#: Keypoints whose jitter :func:`jitter` averages by default: the extremities.
JITTER_KEYPOINTS: tuple[str, ...] = ("l_hand", "r_hand", "l_ankle", "r_ankle")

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


_SHOULDERS = (KEYPOINT_INDEX["l_shoulder"], KEYPOINT_INDEX["r_shoulder"])
_HIPS = (KEYPOINT_INDEX["l_hip"], KEYPOINT_INDEX["r_hip"])
_HANDS = (KEYPOINT_INDEX["l_hand"], KEYPOINT_INDEX["r_hand"])


def torso_yaw(joints: np.ndarray) -> np.ndarray | float:
    """Azimuth (rad, in (-pi, pi]) of the torso's left axis from the shoulder and hip lines, ``(..., 17, 3)`` in.

    NaN where the four keypoints are not all known or the lines cancel in the floor plane.
    """
    j = np.asarray(joints, float)
    axis = (j[..., _SHOULDERS[0], :2] - j[..., _SHOULDERS[1], :2]) + (j[..., _HIPS[0], :2] - j[..., _HIPS[1], :2])
    with np.errstate(invalid="ignore"):
        yaw = np.arctan2(axis[..., 1], axis[..., 0])
    yaw = np.where(np.linalg.norm(axis, axis=-1) > 1e-9, yaw, np.nan)
    return float(yaw) if yaw.ndim == 0 else yaw


def torso_yaw_error(joints: np.ndarray, truth: np.ndarray) -> np.ndarray | float:
    """Absolute torso yaw difference (rad, in [0, pi]) of an estimate against the truth, ``(..., 17, 3)`` each."""
    d = np.asarray(torso_yaw(joints)) - np.asarray(torso_yaw(truth))
    err = np.abs((d + np.pi) % (2 * np.pi) - np.pi)
    return float(err) if err.ndim == 0 else err


def backwards_fraction(joints: np.ndarray, truth: np.ndarray, threshold_rad: float = np.pi / 2) -> float:
    """Fraction of the frames (with a yaw on both sides) whose torso yaw is more than ``threshold_rad`` off.

    ``joints``, ``truth``: ``(F, 17, 3)`` (m). NaN when no frame has a yaw on both sides.
    """
    err = np.atleast_1d(torso_yaw_error(joints, truth))
    ok = np.isfinite(err)
    return float(np.mean(err[ok] > threshold_rad)) if ok.any() else float("nan")


def hands_exchanged(joints: np.ndarray, truth: np.ndarray, margin_m: float = 0.05) -> np.ndarray | bool:
    """Whether the estimated hands are the true ones exchanged, ``(...,)`` bool from ``(..., 17, 3)`` keypoints (m).

    True when the estimated left hand is nearer the true right hand than the true left one by more
    than ``margin_m``, and the estimated right hand nearer the true left hand by more than
    ``margin_m``; False where a hand is unknown.
    """
    j, t = np.asarray(joints, float), np.asarray(truth, float)
    el, er = j[..., _HANDS[0], :], j[..., _HANDS[1], :]
    tl, tr = t[..., _HANDS[0], :], t[..., _HANDS[1], :]
    with np.errstate(invalid="ignore"):
        left = np.linalg.norm(el - tr, axis=-1) + margin_m < np.linalg.norm(el - tl, axis=-1)
        right = np.linalg.norm(er - tl, axis=-1) + margin_m < np.linalg.norm(er - tr, axis=-1)
    out = left & right
    return bool(out) if out.ndim == 0 else out


def exchanged_fraction(joints: np.ndarray, truth: np.ndarray, margin_m: float = 0.05) -> float:
    """Fraction of the frames (both hands known on both sides) with the hands exchanged (:func:`hands_exchanged`)."""
    j, t = np.asarray(joints, float), np.asarray(truth, float)
    known = np.isfinite(j[..., _HANDS, :]).all(axis=(-1, -2)) & np.isfinite(t[..., _HANDS, :]).all(axis=(-1, -2))
    known = np.atleast_1d(known)
    swapped = np.atleast_1d(hands_exchanged(j, t, margin_m))
    return float(np.mean(swapped[known])) if known.any() else float("nan")


def jitter(joints: np.ndarray, keypoints=JITTER_KEYPOINTS) -> float:
    """Mean frame-to-frame acceleration ``|J[t+1] - 2 J[t] + J[t-1]|`` of ``keypoints`` (m/frame^2, see above).

    ``joints``: ``(F, 17, 3)`` (m), one row per consecutive frame, NaN where not estimated; the triples of
    frames with a NaN are left out. NaN when no triple is complete.
    """
    j = np.asarray(joints, float)[:, [KEYPOINT_INDEX[k] for k in keypoints], :]
    if j.shape[0] < 3:
        return float("nan")
    acc = np.linalg.norm(j[2:] - 2.0 * j[1:-1] + j[:-2], axis=-1)
    ok = np.isfinite(acc)
    return float(np.mean(acc[ok])) if ok.any() else float("nan")


def auroc(scores, positive) -> float:
    """Area under the ROC curve of ``scores`` for the ``positive`` (bool) items, by the rank formula.

    The probability that a positive item scores above a negative one, ties counting one half
    (the Mann-Whitney U statistic over ``n_pos * n_neg``). NaN scores are left out; NaN when
    either class is empty.
    """
    s, p = np.asarray(scores, float).ravel(), np.asarray(positive, bool).ravel()
    keep = np.isfinite(s)
    s, p = s[keep], p[keep]
    n_pos, n_neg = int(p.sum()), int((~p).sum())
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    order = np.argsort(s, kind="mergesort")
    ranks = np.empty(len(s))
    sorted_s = s[order]
    # average ranks (1-based) over ties
    starts = np.r_[0, np.flatnonzero(np.diff(sorted_s)) + 1]
    ends = np.r_[starts[1:], len(s)]
    for a, b in zip(starts, ends):
        ranks[order[a:b]] = 0.5 * (a + 1 + b)
    u = ranks[p].sum() - n_pos * (n_pos + 1) / 2
    return float(u / (n_pos * n_neg))


def error_summary(errors) -> dict:
    """The one summary of per-keypoint errors that the benchmarks report: MPJPE per frame, per joint, overall.

    ``errors``: ``(F, 17)`` (any unit, e.g. mm from :func:`keypoint_errors`), NaN where a keypoint is
    unknown or excluded. Returns ``per_frame`` ``(F,)``, each frame's MPJPE (the mean over its known
    keypoints, NaN for a frame without any); ``per_joint`` ``(17,)``, each keypoint's mean over the
    frames (NaN where never known); ``mean`` and ``median`` of ``per_frame`` over the frames that
    have one (None when none has) and ``frames``, their count.
    """
    e = np.asarray(errors, float).reshape(-1, len(KEYPOINT_INDEX))
    valid = np.isfinite(e)
    total = np.where(valid, e, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        per_frame = total.sum(axis=1) / valid.sum(axis=1)
        per_joint = total.sum(axis=0) / valid.sum(axis=0)
    per_frame = np.where(valid.any(axis=1), per_frame, np.nan)
    per_joint = np.where(valid.any(axis=0), per_joint, np.nan)
    ok = np.isfinite(per_frame)
    return {
        "per_frame": per_frame,
        "per_joint": per_joint,
        "mean": float(per_frame[ok].mean()) if ok.any() else None,
        "median": float(np.median(per_frame[ok])) if ok.any() else None,
        "frames": int(ok.sum()),
    }

r"""MediaPipe's 33 pose landmarks onto ambicap's 17 keypoints: fixed affine combinations.

MediaPipe Pose (BlazePose, Bazarevsky et al. 2020) names 33 surface-ish
landmarks (nose, eyes, ears, mouth, shoulders, elbows, wrists, three finger
points per hand, hips, knees, ankles, heels, toes). ambicap's keypoints
(:data:`ambicap.body.KEYPOINTS`, placed by :mod:`ambicap.body.model`) are
joint centres: ``pelvis`` the midpoint of the hip joint centres, ``neck`` the
top of the rigid torso (above the shoulders), ``head`` the centre of the head,
``hand`` the centre of the hand, the hips the biomechanical hip joint centres.
MediaPipe's hip landmarks lie on the outline of the pelvis, wider and higher
than the joint centres, and its head is only given by face points.

Each keypoint :math:`k` is a fixed *affine* combination of landmarks,
:math:`k = \sum_i w_i \ell_i` with :math:`\sum_i w_i = 1`: a base landmark
plus offsets along differences of landmarks (the hip vector
:math:`h = \ell_{\mathrm{hip},L} - \ell_{\mathrm{hip},R}`, the torso axis
:math:`a = \bar\ell_{\mathrm{shoulders}} - \bar\ell_{\mathrm{hips}}`, ...):

.. math::

    \mathrm{hip}_L &= \ell_{\mathrm{hip},L} - \alpha\,h + \beta\,a, \qquad
    \mathrm{hip}_R = \ell_{\mathrm{hip},R} + \alpha\,h + \beta\,a,\\
    \mathrm{pelvis} &= (\mathrm{hip}_L + \mathrm{hip}_R)/2,\qquad
    \mathrm{neck} = \bar\ell_{\mathrm{shoulders}} + \nu\,a,\qquad
    \mathrm{shoulder} = \ell_{\mathrm{shoulder}} + \sigma\,a,\\
    \mathrm{head} &= \bar\ell_{\mathrm{ears}} + \eta_1 (\ell_{\mathrm{nose}} - \bar\ell_{\mathrm{ears}})
        + \eta_2\,a,\qquad
    \mathrm{hand} = \ell_{\mathrm{wrist}} + \kappa\,(\bar\ell_{\mathrm{index,pinky}} - \ell_{\mathrm{wrist}}),

elbows, wrists, knees and ankles being MediaPipe's own. An affine combination
of 3D points projects (exactly under an affine camera, to first order under
perspective) to the same combination of their projections, so the one table
:data:`MAPPING` serves a camera's 2D landmarks and triangulated 3D ones alike,
and a scale-free offset (in hip widths, torso lengths) needs no body size.

The coefficients :data:`OFFSETS` are least-squares fits
(:func:`fit_offsets`) of detected 2D landmarks to ground-truth keypoints
projected into the same images, pooled over the two scenes of the independent
renderer (``jumpturn2``, ``pointing3``) and four of ambicap's own
(``walk, drink, reach, dance``): ``python -m benchmarks.fit_landmarks``. The
fits on each renderer alone differ by the ranges noted at :data:`OFFSETS`.

Residual differences (median 3D error per keypoint after DLT triangulation
of the mapped keypoints across each scene's cameras, 60 frames; full table in
docs/decisions/learned-keypoints.md, "The MediaPipe detector and its
mapping"):

* hips and pelvis: 20-37 mm on the independent renderer with the offsets
  (44-73 mm with MediaPipe's hip landmarks as they are), 23-91 mm on ours;
* head: 41-60 mm on every scene (the face points say little about where the
  centre of the head is; the offsets change it by a few mm only);
* neck: 18-55 mm (MediaPipe has no neck: the shoulder midpoint; the two
  renderers' ground truths differ by a few centimetres there as well);
* hand centres: 26-60 mm on the independent renderer and ``walk`` (53-104 mm
  at the wrist-knuckle midpoint, kappa = 0.5);
* elbows, wrists, knees, ankles (MediaPipe's own): 19-54 mm where the
  detector is right (jumpturn2, pointing3's legs, walk's legs); 100-400 mm on
  the scenes where it confuses the arms of our cone mannequins (drink, reach,
  dance) -- detection errors, not mapping offsets.

Confidence of a keypoint: the :math:`|w|`-weighted mean of its landmarks'
visibilities (MediaPipe's legacy graph leaves ``presence`` unset).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ambicap.body import KEYPOINT_INDEX, KEYPOINTS

__all__ = [
    "LANDMARKS",
    "N_LANDMARKS",
    "FOOT_LANDMARKS",
    "OFFSETS",
    "MAPPING",
    "mapping_matrix",
    "landmarks_to_keypoints",
    "fit_offsets",
]

#: MediaPipe Pose's landmark names, in its order ("left" = the subject's left).
LANDMARKS: tuple[str, ...] = (
    "nose",
    "left_eye_inner",
    "left_eye",
    "left_eye_outer",
    "right_eye_inner",
    "right_eye",
    "right_eye_outer",
    "left_ear",
    "right_ear",
    "mouth_left",
    "mouth_right",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_pinky",
    "right_pinky",
    "left_index",
    "right_index",
    "left_thumb",
    "right_thumb",
    "left_hip",
    "right_hip",
    "left_knee",
    "right_knee",
    "left_ankle",
    "right_ankle",
    "left_heel",
    "right_heel",
    "left_foot_index",
    "right_foot_index",
)
N_LANDMARKS = len(LANDMARKS)
_L = {n: i for i, n in enumerate(LANDMARKS)}
#: The landmarks of :data:`ambicap.cues.keypoints2d.FOOT_POINTS` (heels and foot indices), in that order.
FOOT_LANDMARKS = np.array([_L[n] for n in ("left_heel", "left_foot_index", "right_heel", "right_foot_index")])

#: The fitted coefficients of the module docstring (dimensionless), see :func:`fit_offsets`.
OFFSETS: dict[str, float] = {
    # Pooled fit over both renderers (benchmarks.fit_landmarks, 60 frames of 6 scenes), rounded;
    # the fits on each renderer alone are in docs/decisions/learned-keypoints.md (their spread is the uncertainty).
    "hip_in": 0.045,  # alpha: hip joint centre inwards from the landmark, in hip-landmark widths (0.03-0.055)
    "hip_up": 0.09,  # beta: upwards along the torso axis, in torso lengths (shoulders - hips) (0.08-0.11)
    "neck_up": 0.0,  # nu (fits -0.003 to +0.02: the shoulder midpoint is the neck's height)
    "shoulder_up": -0.04,  # sigma (-0.06 to 0.0)
    "head_nose": -0.44,  # eta_1: head centre behind the ears, away from the nose (-0.54 to -0.13)
    "head_up": 0.0,  # eta_2 (-0.05 to +0.11)
    "hand": 0.66,  # kappa: from the wrist towards the knuckles (0.59-0.80)
}

_SIDE = {"l": "left", "r": "right"}


def _unit(name: str) -> np.ndarray:
    v = np.zeros(N_LANDMARKS)
    v[_L[name]] = 1.0
    return v


def _basis() -> dict[str, tuple[np.ndarray, dict[str, np.ndarray]]]:
    """Keypoint -> (base combination, {coefficient name: difference vector}); the rows of the mapping."""
    sh = 0.5 * (_unit("left_shoulder") + _unit("right_shoulder"))
    hips = 0.5 * (_unit("left_hip") + _unit("right_hip"))
    axis = sh - hips
    hipvec = _unit("left_hip") - _unit("right_hip")
    ears = 0.5 * (_unit("left_ear") + _unit("right_ear"))
    rows: dict[str, tuple[np.ndarray, dict[str, np.ndarray]]] = {
        "pelvis": (hips, {"hip_up": axis}),
        "neck": (sh, {"neck_up": axis}),
        "head": (ears, {"head_nose": _unit("nose") - ears, "head_up": axis}),
        "l_hip": (_unit("left_hip"), {"hip_in": -hipvec, "hip_up": axis}),
        "r_hip": (_unit("right_hip"), {"hip_in": hipvec, "hip_up": axis}),
    }
    for s, side in _SIDE.items():
        wrist = _unit(f"{side}_wrist")
        knuckles = 0.5 * (_unit(f"{side}_index") + _unit(f"{side}_pinky"))
        rows[f"{s}_shoulder"] = (_unit(f"{side}_shoulder"), {"shoulder_up": axis})
        rows[f"{s}_elbow"] = (_unit(f"{side}_elbow"), {})
        rows[f"{s}_wrist"] = (wrist, {})
        rows[f"{s}_hand"] = (wrist, {"hand": knuckles - wrist})
        for j in ("knee", "ankle"):
            rows[f"{s}_{j}"] = (_unit(f"{side}_{j}"), {})
    return rows


_ROWS = _basis()


def mapping_matrix(offsets: Mapping[str, float] | None = None) -> np.ndarray:
    """(17, 33) weights, each row summing to 1: ``keypoints = W @ landmarks`` (2D or 3D)."""
    off = {**OFFSETS, **(offsets or {})}
    W = np.zeros((len(KEYPOINTS), N_LANDMARKS))
    for k, (base, diffs) in _ROWS.items():
        W[KEYPOINT_INDEX[k]] = base + sum((off[c] * d for c, d in diffs.items()), np.zeros(N_LANDMARKS))
    return W


#: The mapping with the fitted :data:`OFFSETS`.
MAPPING = mapping_matrix()


def landmarks_to_keypoints(
    landmarks: np.ndarray, visibility: np.ndarray, weights: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """ambicap's keypoints from MediaPipe's landmarks.

    Parameters
    ----------
    landmarks : (..., 33, d) positions (px or m).
    visibility : (..., 33) in [0, 1].
    weights : (17, 33) mapping (default :data:`MAPPING`).

    Returns
    -------
    keypoints (..., 17, d) and their confidences (..., 17): the :math:`|w|`-weighted
    mean visibility of the landmarks each uses.
    """
    W = MAPPING if weights is None else np.asarray(weights, float)
    lm = np.asarray(landmarks, float)
    vis = np.clip(np.asarray(visibility, float), 0.0, 1.0)
    if lm.shape[-2] != N_LANDMARKS or vis.shape[-1] != N_LANDMARKS:
        raise ValueError(f"expected {N_LANDMARKS} landmarks, got {lm.shape} positions and {vis.shape} visibilities")
    kp = np.einsum("kl,...ld->...kd", W, lm)
    A = np.abs(W)
    conf = np.einsum("kl,...l->...k", A, vis) / A.sum(1)
    return kp, conf


def fit_offsets(
    landmarks: np.ndarray, targets: np.ndarray, valid: np.ndarray | None = None
) -> tuple[dict[str, float], dict[str, float]]:
    """Least-squares :data:`OFFSETS` from landmarks and the true keypoints in the same frame (2D or 3D).

    Parameters
    ----------
    landmarks : (M, 33, d) detected landmarks (M samples: frames x cameras).
    targets : (M, 17, d) true keypoints (NaN where unknown).
    valid : (M,) samples to use (default all with finite values).

    Returns
    -------
    (offsets, rms) : the fitted coefficients and, per coefficient, the RMS residual
    (in the units of the input) of the keypoints that use it.

    Every coefficient enters the keypoints linearly: ``keypoint - base = sum_c
    off_c * (d_c @ landmarks)``; each group of coefficients sharing keypoints
    is solved jointly over all its keypoints' coordinates.
    """
    lm = np.asarray(landmarks, float)
    tg = np.asarray(targets, float)
    ok = np.ones(len(lm), bool) if valid is None else np.asarray(valid, bool)
    groups = [("hip_in", "hip_up"), ("neck_up",), ("shoulder_up",), ("head_nose", "head_up"), ("hand",)]
    out: dict[str, float] = {}
    rms: dict[str, float] = {}
    for group in groups:
        users = [k for k, (_, d) in _ROWS.items() if any(c in d for c in group)]
        A_parts, b_parts = [], []
        for k in users:
            base, diffs = _ROWS[k]
            y = tg[:, KEYPOINT_INDEX[k]] - np.einsum("l,mld->md", base, lm)
            cols = [
                np.einsum("l,mld->md", diffs[c], lm) if c in diffs else np.zeros_like(y) for c in group
            ]  # (M, d) each
            fixed = [c for c in diffs if c not in group]  # other coefficients of this row: at their defaults
            for c in fixed:
                y = y - OFFSETS[c] * np.einsum("l,mld->md", diffs[c], lm)
            X = np.stack(cols, -1)  # (M, d, G)
            good = ok & np.isfinite(y).all(1) & np.isfinite(X).all((1, 2))
            A_parts.append(X[good].reshape(-1, len(group)))
            b_parts.append(y[good].reshape(-1))
        A, b = np.concatenate(A_parts), np.concatenate(b_parts)
        if len(b) < len(group):
            raise ValueError(f"not enough samples to fit {group}")
        sol = np.linalg.lstsq(A, b, rcond=None)[0]
        res = b - A @ sol
        for c, v in zip(group, sol):
            out[c] = float(v)
            rms[c] = float(np.sqrt(np.mean(res**2)))
    return out, rms

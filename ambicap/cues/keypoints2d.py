"""2D keypoints of the body in one camera image, from a learned detector (optional cue, issue 11).

The paper's cues (silhouettes, skin blobs) need no trained network and stay
the default. A learned 2D pose detector (MediaPipe Pose, :mod:`ambicap.cues.mediapipe_pose`,
an optional extra) adds, per camera and frame, the image positions of
ambicap's 17 keypoints (:data:`ambicap.body.KEYPOINTS`) with a confidence each,
and a person mask. They enter the tracker in two places:

* the likelihood, as a robust reprojection term of the model's joints
  (:mod:`ambicap.likelihood.keypoints`), and the local refinement;
* the proposals, through their triangulation across cameras with outlier
  rejection (:mod:`ambicap.cues.keypoints3d`), as labelled head/hands hypotheses.

This module holds only the data type shared by the detectors, the tracker and
the benchmarks, the :class:`KeypointDetector` protocol, and
:func:`project_keypoints`, which makes synthetic detections from known 3D
joints (to test the estimator apart from the detector).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ambicap.body import KEYPOINTS
from ambicap.body.keypoints import FOOT_POINTS, FOOT_SWAP, LR_SWAP

__all__ = ["Keypoints2D", "KeypointDetector", "project_keypoints", "N_KEYPOINTS", "FOOT_POINTS", "FOOT_SWAP"]

N_KEYPOINTS = len(KEYPOINTS)

# FOOT_POINTS (ambicap.body.keypoints, re-exported here): points of the feet a detector may give besides
# the 17 keypoints (MediaPipe's heel and foot-index landmarks), the back of the heel and the tip of the
# toes per side; the body model places them on a flat foot at the ankle
# (ambicap.likelihood.keypoints.foot_points).


@dataclass
class Keypoints2D:
    """One camera's detection of one person.

    xy : (17, 2) float pixel positions (x right, y down) of :data:`ambicap.body.KEYPOINTS`
        in the image the detector was given (the cue front end's working size).
    confidence : (17,) float in [0, 1]; 0 for a keypoint not detected (its ``xy`` is then NaN or ignored).
    mask : (H, W) float32 person probability in [0, 1] at the same size, or None.
    feet_xy, feet_confidence : (4, 2) px and (4,) of :data:`FOOT_POINTS`, or None (a detector without them).
    """

    xy: np.ndarray
    confidence: np.ndarray
    mask: np.ndarray | None = None
    feet_xy: np.ndarray | None = None
    feet_confidence: np.ndarray | None = None

    def __post_init__(self):
        self.xy = np.asarray(self.xy, float).reshape(N_KEYPOINTS, 2)
        self.confidence = np.asarray(self.confidence, float).reshape(N_KEYPOINTS)
        bad = ~np.isfinite(self.xy).all(1)
        if bad.any():
            self.confidence = np.where(bad, 0.0, self.confidence)
        if self.feet_xy is not None:
            n = len(FOOT_POINTS)
            self.feet_xy = np.asarray(self.feet_xy, float).reshape(n, 2)
            conf = np.ones(n) if self.feet_confidence is None else self.feet_confidence
            self.feet_confidence = np.where(np.isfinite(self.feet_xy).all(1), np.asarray(conf, float).reshape(n), 0.0)
        else:
            self.feet_confidence = None

    def scaled(self, sx: float, sy: float) -> Keypoints2D:
        """The detection in an image resized by ``(sx, sy)`` (the mask is left as it is)."""
        feet = None if self.feet_xy is None else self.feet_xy * [sx, sy]
        return Keypoints2D(self.xy * [sx, sy], self.confidence.copy(), self.mask, feet, self.feet_confidence)

    def swapped(self) -> Keypoints2D:
        """The detection with its left and right points exchanged (the mask is kept)."""
        lr = np.array(LR_SWAP)
        if self.feet_xy is None:
            return Keypoints2D(self.xy[lr], self.confidence[lr], self.mask)
        fs = np.array(FOOT_SWAP)
        return Keypoints2D(self.xy[lr], self.confidence[lr], self.mask, self.feet_xy[fs], self.feet_confidence[fs])


@runtime_checkable
class KeypointDetector(Protocol):
    """A 2D pose detector: one BGR image in, the person's keypoints (or None: nobody found) out."""

    def detect(self, image: np.ndarray) -> Keypoints2D | None:  # pragma: no cover - protocol
        ...


def project_keypoints(
    rig,
    joints: np.ndarray,
    noise_px: float = 0.0,
    rng: np.random.Generator | int | None = None,
    confidence: float = 0.9,
    feet: np.ndarray | None = None,
) -> list[Keypoints2D | None]:
    """Synthetic detections: ``joints`` (17, 3) world (m) projected into every camera of ``rig``.

    Gaussian noise of ``noise_px`` pixels per axis is added; a keypoint behind a
    camera or outside its image gets confidence 0, and a camera that sees none is None.
    ``feet`` (4, 3), world, m: the :data:`FOOT_POINTS` as well (``Keypoints2D.feet_xy``).
    """
    rng = np.random.default_rng(rng)
    joints = np.asarray(joints, float).reshape(N_KEYPOINTS, 3)
    n = N_KEYPOINTS
    if feet is not None:
        joints = np.concatenate([joints, np.asarray(feet, float).reshape(len(FOOT_POINTS), 3)])
    out: list[Keypoints2D | None] = []
    for cam in rig:
        uv, depth = cam.project(joints, return_depth=True)
        uv = np.asarray(uv, float).reshape(len(joints), 2)
        depth = np.asarray(depth, float).reshape(len(joints))
        uv = uv + rng.normal(0.0, noise_px, uv.shape) if noise_px > 0 else uv
        inside = (
            np.isfinite(uv).all(1)
            & (depth > 0)
            & (uv[:, 0] >= 0)
            & (uv[:, 0] < cam.width)
            & (uv[:, 1] >= 0)
            & (uv[:, 1] < cam.height)
        )
        conf = np.where(inside, confidence, 0.0)
        det = Keypoints2D(uv[:n], conf[:n], None, *((uv[n:], conf[n:]) if feet is not None else ()))
        out.append(det if inside[:n].any() else None)
    return out

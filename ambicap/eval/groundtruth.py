"""Ground-truth cues of a synthetic scene, for testing the filters apart from the image cues.

The filters issue asks to test the likelihoods, IK and filters on
ground-truth silhouettes and ground-truth head/hand positions first, then on
the real cues. :class:`GroundTruthCues` reads ``groundtruth/silhouettes`` and
``groundtruth/joints.csv`` of a scene folder and gives, per frame, the
silhouettes and one labelled hypothesis made of the true head and hand
centres plus Gaussian noise (``noise_m`` per axis), with each hand missing
with probability ``miss_rate`` (a hand hidden by the body or merged with the
torso blob), as the cue front end would report them.

:func:`groundtruth_mpjpe` compares a run's ``joints.csv`` with a scene's
``groundtruth/joints.csv`` (:func:`ambicap.eval.mpjpe`, frames matched by number).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ambicap.body import KEYPOINT_INDEX
from ambicap.cameras import CameraRig
from ambicap.io.scene import Scene, read_joints_csv

from .metrics import mpjpe


@dataclass
class Part3D:
    """A labelled head/hands hypothesis from ground truth (a :class:`~ambicap.cues.HeadHandsHypothesis`).

    head, l_hand, r_hand : (3,) world positions (m), or None for a part not detected.
    score : log-score (0: ground truth has a single hypothesis per frame).
    """

    head: np.ndarray | None
    l_hand: np.ndarray | None
    r_hand: np.ndarray | None
    score: float = 0.0


class GroundTruthCues:
    """Per-frame ground-truth silhouettes and noisy head/hands of a scene.

    Parameters
    ----------
    scene : an open :class:`~ambicap.io.scene.Scene` with ground-truth silhouettes.
    rig : working rig the silhouettes are resized to (default the scene's).
    noise_m : standard deviation of the head/hand position noise, m.
    miss_rate : probability that a hand is not detected in a frame.
    seed : seed of the noise.
    """

    def __init__(
        self, scene: Scene, rig: CameraRig | None = None, noise_m: float = 0.02, miss_rate: float = 0.1, seed: int = 0
    ):
        self.scene = scene
        self.rig = rig or scene.rig
        _, _, self.joints = scene.joints()
        self.noise_m = noise_m
        self.miss_rate = miss_rate
        self.rng = np.random.default_rng(seed)

    def silhouettes(self, index: int, blank: bool = False) -> list[np.ndarray]:
        out = []
        for cam, name in zip(self.rig, self.scene.camera_names):
            mask = self.scene.silhouette(name, index)
            if mask is None:
                raise FileNotFoundError(f"{self.scene.path}: no ground-truth silhouette for {name} frame {index}")
            m = mask.astype(np.float32)
            if m.shape != (cam.height, cam.width):
                m = cv2.resize(m, (cam.width, cam.height), interpolation=cv2.INTER_AREA)
            out.append(np.zeros_like(m) if blank else m)
        return out

    def hypotheses(self, index: int) -> list[Part3D]:
        j = self.joints[index]
        parts = {}
        for name in ("head", "l_hand", "r_hand"):
            p = j[KEYPOINT_INDEX[name]] + self.rng.normal(0, self.noise_m, 3)
            missing = name != "head" and self.rng.random() < self.miss_rate
            parts[name] = None if missing or not np.all(np.isfinite(p)) else p
        return [Part3D(parts["head"], parts["l_hand"], parts["r_hand"])]


def groundtruth_mpjpe(scene_dir, joints_csv) -> dict | None:
    """MPJPE of the estimated keypoints in ``joints_csv`` against a scene folder's ground truth.

    Frames are matched by number; a frame counts when the estimate has its 11
    upper-body keypoints. Returns None when the scene has no
    ``groundtruth/joints.csv`` or no frame to compare, else ``mpjpe_mean_mm``,
    ``mpjpe_median_mm`` (over frames, mm) and ``frames``.
    """
    gt_path = Path(scene_dir) / "groundtruth" / "joints.csv"
    if not gt_path.exists():
        return None
    gf, _, gj = read_joints_csv(gt_path)
    ef, _, ej = read_joints_csv(joints_csv)
    index = {int(f): i for i, f in enumerate(gf)}
    pairs = [(j, gj[index[int(f)]]) for f, j in zip(ef, ej) if int(f) in index and np.all(np.isfinite(j[:11]))]
    if not pairs:
        return None
    err = 1e3 * np.asarray(mpjpe(np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])))
    return {"mpjpe_mean_mm": float(err.mean()), "mpjpe_median_mm": float(np.median(err)), "frames": len(err)}

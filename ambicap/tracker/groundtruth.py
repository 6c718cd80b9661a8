"""Ground-truth cues of a synthetic scene, for testing the filters apart from the image cues.

The filters issue asks to test the likelihoods, IK and filters on
ground-truth silhouettes and ground-truth head/hand positions first, then on
the real cues. :class:`GroundTruthCues` reads ``groundtruth/silhouettes`` and
``groundtruth/joints.csv`` of a scene folder and gives, per frame, the
silhouettes and one labelled hypothesis made of the true head and hand
centres plus Gaussian noise (``noise_m`` per axis), with each hand missing
with probability ``miss_rate`` (a hand hidden by the body or merged with the
torso blob), as the cue front end would report them.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ambicap.body import KEYPOINT_INDEX
from ambicap.cameras import CameraRig
from ambicap.io.scene import Scene


@dataclass
class Part3D:
    """A labelled head/hands hypothesis (same attributes as the cue front end's)."""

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

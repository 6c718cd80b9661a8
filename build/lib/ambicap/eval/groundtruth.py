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

from pathlib import Path

import cv2
import numpy as np

from ambicap.cameras import CameraRig
from ambicap.cues.oracle import OracleCues, Part3D
from ambicap.io.scene import Scene, read_joints_csv

from .metrics import mpjpe


class GroundTruthCues:
    """Per-frame ground-truth silhouettes and noisy head/hands of a scene.

    The reading and the noise are those of :class:`~ambicap.cues.oracle.OracleCues` on the
    scene's ``groundtruth/`` folder; here masks are resized with ``cv2.INTER_AREA`` (fractional
    edges) and a missing mask is an error.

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
        self.rig: CameraRig = rig if rig is not None else scene.rig  # type: ignore[assignment]
        _, _, self.joints = scene.joints()
        self.noise_m = noise_m
        self.miss_rate = miss_rate
        self.oracle = OracleCues(
            scene.path / "groundtruth", noise_m, miss_rate, seed, rig=self.rig, interpolation=cv2.INTER_AREA
        )

    @property
    def rng(self) -> np.random.Generator:
        """The generator of the noise."""
        return self.oracle.rng

    def silhouettes(self, index: int, blank: bool = False) -> list[np.ndarray]:
        out = []
        for c, name in enumerate(self.rig.names):
            m = self.oracle.mask(c, index)
            if m is None:
                raise FileNotFoundError(f"{self.scene.path}: no ground-truth silhouette for {name} frame {index}")
            out.append(np.zeros_like(m) if blank else m)
        return out

    def hypotheses(self, index: int) -> list[Part3D]:
        return [self.oracle.hypothesis(index)]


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

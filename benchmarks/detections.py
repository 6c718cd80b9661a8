"""2D keypoint detections for the accuracy benchmark: synthetic ones from the ground truth, and the
model-free triangulations of detections that the tracker is compared with.

Synthetic detections (:class:`SyntheticDetectors`): the ground-truth keypoints projected into each
working-size camera (:func:`ambicap.cues.keypoints2d.project_keypoints`) with ``noise_px`` Gaussian
noise, a left/right swap of a camera's whole detection with probability ``swap_rate`` per camera
and frame, and "wild" keypoints (one taken at another keypoint's place, a leg for an arm) with
probability ``wild_rate`` per keypoint and camera; seeded per frame, so every variant sees the same
detections. No person mask: the silhouettes stay those of background subtraction.

Baselines (:func:`triangulate`): ``dlt`` (plain DLT of every view with a confidence, what a
Pose2Sim-style triangulation gives) and ``robust``
(:func:`ambicap.cues.keypoints3d.triangulate_keypoints`: RANSAC over views, swap repair), on the
synthetic detections or on MediaPipe's.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ambicap import open_inputs
from ambicap.cameras import CameraRig
from ambicap.cues.keypoints2d import Keypoints2D, project_keypoints
from ambicap.cues.keypoints3d import swap_detection, triangulate_keypoints
from ambicap.eval import error_summary, keypoint_errors

#: the model-free baselines
BASELINES = ("dlt", "robust")


@dataclass(frozen=True)
class Noise:
    """The synthetic detections' errors: pixels of noise, per-camera swap rate, per-keypoint wild rate; seed."""

    noise_px: float = 3.0
    swap_rate: float = 0.2
    wild_rate: float = 0.03
    seed: int = 0


def synthetic_detections(rig, joints, rng, noise_px: float, swap_rate: float, wild_rate: float) -> list:
    """Detections of the true ``joints`` (17, 3) with noise, whole-camera left/right swaps and wild keypoints."""
    out = []
    for det in project_keypoints(rig, joints, noise_px, rng):
        if det is None:
            out.append(None)
            continue
        if rng.random() < swap_rate:
            det = swap_detection(det)
        xy = det.xy.copy()
        wild = rng.random(len(xy)) < wild_rate
        for j in np.flatnonzero(wild):
            xy[j] = xy[rng.choice([k for k in range(len(xy)) if k != j])]
        out.append(Keypoints2D(xy, det.confidence))
    return out


class SyntheticDetectors:
    """Per camera a :class:`~ambicap.cues.keypoints2d.KeypointDetector` giving :func:`synthetic_detections`.

    A detector sees only an image: the frame it belongs to is found by the image's bytes, hashed
    for every frame of the scene beforehand (the scenes' frames are at the working size and white
    balance is off, so the cue front end passes the decoded frame itself). A frame's detections are
    drawn once, seeded by the frame number, so every mode and the size estimate see the same ones.
    """

    def __init__(self, scene_dir: Path, gt: np.ndarray, index: dict, args: Noise):
        inp = open_inputs(scene=scene_dir)
        self.rig = inp.rig
        self.names = list(inp.camera_names)
        self._frame: dict = {}
        try:
            for i, _, images in inp:
                for c, n in enumerate(self.names):
                    if images.get(n) is not None:
                        self._frame[hash(np.ascontiguousarray(images[n]).tobytes())] = (int(i), c)
        finally:
            inp.close()
        for n in self.names:
            if tuple(self.rig[n].size) != (640, 480):
                raise ValueError("synthetic detections need 640x480 scenes (the working size)")
        self.gt, self.index, self.args = gt, index, args
        self._cache: dict = {}

    def detections(self, i: int) -> list:
        if i not in self._cache:
            a = self.args
            rng = np.random.default_rng([a.seed, i])
            rig = type(self.rig)([self.rig[n] for n in self.names])
            joints = self.gt[self.index[i]]
            self._cache[i] = synthetic_detections(rig, joints, rng, a.noise_px, a.swap_rate, a.wild_rate)
        return self._cache[i]

    def for_camera(self, c: int):
        outer = self

        class _One:
            def detect(self, image):
                hit = outer._frame.get(hash(np.ascontiguousarray(image).tobytes()))
                return None if hit is None or hit[1] != c else outer.detections(hit[0])[c]

        return _One()

    def all(self) -> list:
        return [self.for_camera(c) for c in range(len(self.names))]


def triangulate(scene_dir: Path, mode: str, frames: int, gt: np.ndarray, index: dict, synth=None) -> dict:
    """A baseline (``dlt`` or ``robust``) on ``frames`` frames of a scene: MPJPE (mm) and ms per frame.

    ``synth``: the scene's :class:`SyntheticDetectors`, or None for MediaPipe's detections. A keypoint a
    baseline could not triangulate is left out of its frame's mean; ``missing_keypoints`` counts them.
    """
    t0 = time.perf_counter()
    est, truth = [], []
    inp = open_inputs(scene=scene_dir, frames=slice(0, frames))
    rig = CameraRig([inp.rig[n] for n in inp.camera_names])
    det = None
    if synth is None:
        from ambicap.cues.learned import DetectorSet

        det = DetectorSet(len(rig))
    try:
        for i, _, images in inp:
            dets = synth.detections(i) if synth is not None else det.detect([images[n] for n in inp.camera_names])
            truth.append(gt[index[i]])
            if mode == "dlt":
                xy = np.stack([np.full((17, 2), np.nan) if d is None else d.xy for d in dets])
                ok = np.stack([np.zeros(17, bool) if d is None else d.confidence > 0.3 for d in dets])
                est.append(rig.triangulate(xy, ok)[0])
            else:
                est.append(triangulate_keypoints(rig, dets).xyz)
    finally:
        inp.close()
    ms = 1e3 * (time.perf_counter() - t0) / max(1, len(est))
    err = 1e3 * keypoint_errors(np.array(est), np.array(truth))
    s = error_summary(err)
    return {
        "mpjpe_mean_mm": s["mean"],
        "mpjpe_median_mm": s["median"],
        "estimated": s["frames"],
        "missing_keypoints": int(np.sum(~np.isfinite(err) & np.isfinite(np.array(truth)[..., 0]))),
        "ms_per_frame": ms,
        "frames": len(est),
    }

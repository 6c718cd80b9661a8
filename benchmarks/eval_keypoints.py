"""Learned 2D keypoints in the model-based tracker (issue 11): MPJPE per cue mode, per scene.

Per scene (ours, rendered by :mod:`benchmarks.eval_accuracy`'s recipes and cached, and the two of
the independent renderer), the first ``--frames`` frames are tracked as ``ambicap track --cues MODE``
runs them (:func:`ambicap.app.track_files`: body size estimated from frames spread over the clip,
outputs smoothed), with 2D detections of one of two kinds:

* ``--detector synthetic`` (default): the ground-truth keypoints projected into each working-size
  camera (:func:`ambicap.cues.keypoints2d.project_keypoints`) with ``--noise-px`` Gaussian noise,
  a left/right swap of a camera's whole detection with probability ``--swap-rate`` per camera and
  frame, and "wild" keypoints (one taken at another keypoint's place, a leg for an arm) with
  probability ``--wild-rate`` per keypoint and camera; seeded per frame, so every mode sees the same
  detections. No person mask: the silhouettes stay those of background subtraction;
* ``--detector mediapipe``: MediaPipe Pose on the working-size images (the ``learned`` extra),
  with its person mask fused as the cue mode says (:mod:`ambicap.cues.learned`).

Modes: ``paper`` (the paper's cues, no detections), ``learned`` (the detections; head/hands
hypotheses from their triangulation only), ``both`` (both hypotheses), and two model-free
baselines on the same detections: ``dlt`` (plain DLT of every view with a confidence, what a
Pose2Sim-style triangulation gives) and ``robust`` (:func:`ambicap.cues.keypoints3d.triangulate_keypoints`:
RANSAC over views, swap repair). Figures: MPJPE (mm, of the raw per-frame estimates; mean and
median over frames with an estimate; a keypoint a baseline could not triangulate is left out of its
mean, and ``missing`` counts them), that of the smoothed outputs, the tracked body's height, and ms
per frame (the whole run for the tracked modes; triangulation alone, without the detector's
time for synthetic detections, for the baselines).

Run: .venv/bin/python -m benchmarks.eval_keypoints [--scenes walk,drink,reach,dance,jumpturn2,pointing3]
     [--frames 60] [--modes paper,learned,both,dlt,robust] [--detector synthetic|mediapipe]
     [--noise-px 3] [--swap-rate 0.2] [--wild-rate 0.03] [--seed 0] [--scene-dir DIR]
     [--set KEY=JSON] [--name eval_keypoints] [--smoke]
     --real paper,learned,learned_fused,both,both_mask [--frames 100]: the real sequence instead,
     cam01 + cam02 tracked, cam_03 held out (its held-out IoU, ``ambicap evaluate``), MediaPipe detections
Writes <results>/<name>.json and prints a table.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from ambicap import TrackerConfig, open_inputs
from ambicap.app import track_files
from ambicap.cameras import CameraRig
from ambicap.cues.keypoints2d import Keypoints2D, project_keypoints
from ambicap.cues.keypoints3d import swap_detection, triangulate_keypoints
from ambicap.eval import keypoint_errors
from ambicap.io.scene import read_joints_csv

from ._common import results_dir, set_smoke, track_scene, write_json
from .eval_accuracy import INDEPENDENT_SCENES, OWN_SCENES, RawJoints, scene_dirs

MODES = ("paper", "learned", "both", "dlt", "robust")
TRACKED = ("paper", "learned", "both")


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


def _mpjpe(est: np.ndarray, truth: np.ndarray) -> dict:
    err = 1e3 * keypoint_errors(est, truth)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        per_frame = np.nanmean(err, axis=1)
    ok = np.isfinite(per_frame)
    return {
        "mpjpe_mean_mm": float(per_frame[ok].mean()) if ok.any() else None,
        "mpjpe_median_mm": float(np.median(per_frame[ok])) if ok.any() else None,
        "estimated": int(ok.sum()),
        "missing_keypoints": int(np.sum(~np.isfinite(err) & np.isfinite(truth[..., 0]))),
    }


class SyntheticDetectors:
    """Per camera a :class:`~ambicap.cues.keypoints2d.KeypointDetector` giving :func:`synthetic_detections`.

    A detector sees only an image: the frame it belongs to is found by the image's bytes, hashed
    for every frame of the scene beforehand (the scenes' frames are at the working size and white
    balance is off, so the cue front end passes the decoded frame itself). A frame's detections are
    drawn once, seeded by the frame number, so every mode and the size estimate see the same ones.
    """

    def __init__(self, scene_dir: Path, gt: np.ndarray, index: dict, args):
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


def run_scene(scene_dir: Path, mode: str, frames: int, args, overrides: dict) -> dict:
    """Track (``ambicap track`` with ``--cues``) or triangulate ``frames`` frames of one scene in one mode."""
    gf, _, gt = read_joints_csv(scene_dir / "groundtruth" / "joints.csv")
    index = {int(f): i for i, f in enumerate(gf)}
    synth = SyntheticDetectors(scene_dir, gt, index, args) if args.detector == "synthetic" else None
    t0 = time.perf_counter()
    if mode in ("dlt", "robust"):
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
        return {**_mpjpe(np.array(est), np.array(truth)), "ms_per_frame": ms, "frames": len(est)}
    cfg = TrackerConfig(seed=args.seed, **overrides)
    raw = RawJoints()
    res = track_scene(
        scene_dir,
        cfg,
        frames,
        collect=[raw],
        cues=mode,
        detector=None if synth is None or mode == "paper" else synth.all(),
    )
    ef, smoothed, run, summary = res.frames, res.joints, res.run, res.summary
    truth = gt[[index[int(f)] for f in raw.frames]]
    out = _mpjpe(np.array(raw.joints), truth)
    out["smoothed_mpjpe_mean_mm"] = _mpjpe(smoothed, gt[[index[int(f)] for f in ef]])["mpjpe_mean_mm"]
    size = run["model"].get("size") or {}
    out.update(ms_per_frame=1e3 / summary.fps, frames=len(raw.frames), height_m=size.get("height_m"), size=size)
    return out


REAL_MODES = {
    "paper": {"cues": "paper"},
    "learned": {"cues": "learned"},
    "learned_fused": {"cues": "learned", "learned_silhouette": "fused"},
    "both": {"cues": "both"},
    "both_mask": {"cues": "both", "learned_silhouette": "mask"},
}


def run_real(modes, frames: int, seed: int, overrides: dict) -> dict:
    """The real sequence, cam01 + cam02 tracked, cam_03 held out: held-out IoU and ms per frame per mode."""
    from ambicap.cues import CueConfig
    from ambicap.io import real_sequence_path

    root = real_sequence_path()
    inputs = dict(
        calib=str(root / "calibration" / "Calib.toml"),
        videos=[str(root / "videos" / f"cam0{i}.mp4") for i in (1, 2, 3)],
        frames=slice(0, frames),
    )
    out = {}
    for mode in modes:
        cfg = TrackerConfig(seed=seed, **overrides)
        with tempfile.TemporaryDirectory() as tmp:
            summary = track_files(
                tmp,
                cfg,
                inputs=inputs,
                no_video=True,
                progress=False,
                holdout="cam_03",
                cues=CueConfig(**REAL_MODES[mode]),
            )
            run = json.loads((Path(tmp) / "run.json").read_text())
        out[mode] = {
            "holdout_iou": summary.results["holdout_iou"],
            "ms_per_frame": 1e3 / summary.fps,
            "stage_ms": summary.stage_ms,
            "height_m": (run["model"].get("size") or {}).get("height_m"),
        }
        r = out[mode]
        print(f"real {mode:14s} held-out IoU {r['holdout_iou']:.3f}, {r['ms_per_frame']:.0f} ms/frame", flush=True)
    return out


def _cell(v, fmt="{:.0f}") -> str:
    return "-" if v is None else fmt.format(v)


def table(results: dict) -> str:
    modes = list(next(iter(results.values())))
    lines = [
        "| scene | " + " | ".join(f"{m} MPJPE (mm)" for m in modes) + " | " + " | ".join(f"{m} ms/f" for m in modes)
    ]
    lines[0] += " |"
    lines.append("|---|" + "---|" * (2 * len(modes)))
    for scene, r in results.items():
        cells = [_cell(r[m]["mpjpe_mean_mm"]) for m in modes] + [_cell(r[m]["ms_per_frame"]) for m in modes]
        lines.append(f"| {scene} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default="walk,drink,reach,dance,jumpturn2,pointing3")
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--modes", default=",".join(MODES))
    ap.add_argument("--detector", choices=("synthetic", "mediapipe"), default="synthetic")
    ap.add_argument("--noise-px", type=float, default=3.0)
    ap.add_argument("--swap-rate", type=float, default=0.2)
    ap.add_argument("--wild-rate", type=float, default=0.03)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scene-dir", type=Path, default=None, help="cache of our scenes")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=JSON", help="TrackerConfig override")
    ap.add_argument("--name", default="eval_keypoints")
    ap.add_argument("--smoke", action="store_true", help="3 frames of the walk")
    ap.add_argument(
        "--real",
        metavar="MODES",
        help=f"instead: the real sequence (cam01+cam02, cam_03 held out), comma list of {', '.join(REAL_MODES)}",
    )
    args = ap.parse_args(argv)
    overrides = {}
    for kv in args.set:
        key, _, value = kv.partition("=")
        overrides[key] = json.loads(value)
    if args.real:
        real_modes = [m for m in args.real.split(",") if m]
        if any(m not in REAL_MODES for m in real_modes):
            ap.error(f"--real: choose from {', '.join(REAL_MODES)}")
        real = run_real(real_modes, args.frames, args.seed, overrides)
        write_json(args.name, {"settings": {"frames": args.frames, "overrides": overrides}, "real": real})
        return real
    modes = [m for m in args.modes.split(",") if m]
    if any(m not in MODES for m in modes):
        ap.error(f"--modes: choose from {', '.join(MODES)}")
    names = [s for s in args.scenes.split(",") if s]
    if any(s not in OWN_SCENES and s not in INDEPENDENT_SCENES for s in names):
        ap.error("--scenes: unknown scene")
    frames = args.frames
    if args.smoke:
        set_smoke(True)
        frames, names = 3, ["walk"]
        overrides.setdefault("particles", 50)
    dirs = scene_dirs(names, max(frames, 4), args.scene_dir or results_dir() / "scenes_accuracy")
    results: dict = {}
    for name, path in dirs.items():
        results[name] = {}
        for mode in modes:
            r = results[name][mode] = run_scene(path, mode, frames, args, overrides)
            print(
                f"{name:10s} {mode:8s} MPJPE {_cell(r['mpjpe_mean_mm'])} mm, {r['ms_per_frame']:.0f} ms/frame",
                flush=True,
            )
    print(table(results))
    settings = {k: getattr(args, k) for k in ("frames", "detector", "noise_px", "swap_rate", "wild_rate", "seed")}
    write_json(args.name, {"settings": {**settings, "overrides": overrides}, "results": results})
    return results


if __name__ == "__main__":
    main()

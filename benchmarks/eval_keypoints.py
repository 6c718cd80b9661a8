"""Learned 2D keypoints in the model-based tracker (issue 11): MPJPE per cue mode, per scene.

Per scene (ours, rendered by :mod:`benchmarks.eval_accuracy`'s recipes and cached, and the two of
the independent renderer), the first ``--frames`` frames are tracked by an :class:`ambicap.Pipeline`
loop with the image cues of the paper and 2D detections of one of two kinds:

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
RANSAC over views, swap repair). Figures: MPJPE (mm, raw per-frame estimates, not smoothed; mean and
median over frames with an estimate; a keypoint a baseline could not triangulate is left out of its
mean, and ``missing`` counts them), and ms per frame (cues + tracker).

Run: .venv/bin/python -m benchmarks.eval_keypoints [--scenes walk,drink,reach,dance,jumpturn2,pointing3]
     [--frames 60] [--modes paper,learned,both,dlt,robust] [--detector synthetic|mediapipe]
     [--noise-px 3] [--swap-rate 0.2] [--wild-rate 0.03] [--seed 0] [--scene-dir DIR]
     [--set KEY=JSON] [--name eval_keypoints] [--smoke]
Writes <results>/<name>.json and prints a table.
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from pathlib import Path

import numpy as np

from ambicap import Pipeline, TrackerConfig, open_inputs
from ambicap.cues import CueConfig
from ambicap.cues.keypoints2d import Keypoints2D, project_keypoints
from ambicap.cues.keypoints3d import swap_detection, triangulate_keypoints
from ambicap.eval import keypoint_errors
from ambicap.io.scene import read_joints_csv

from ._common import results_dir, set_smoke, write_json
from .eval_accuracy import INDEPENDENT_SCENES, OWN_SCENES, scene_dirs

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


def run_scene(scene_dir: Path, mode: str, frames: int, args, overrides: dict) -> dict:
    """Track (or triangulate) ``frames`` frames of one scene in one mode; MPJPE against its ground truth."""
    gf, _, gt = read_joints_csv(scene_dir / "groundtruth" / "joints.csv")
    index = {int(f): i for i, f in enumerate(gf)}
    inp = open_inputs(scene=scene_dir, frames=slice(0, frames))
    cfg = TrackerConfig(seed=args.seed, **overrides)
    learned = mode != "paper"
    mp = args.detector == "mediapipe" and learned
    cues = CueConfig(bayer=inp.bayer, fps=inp.fps, cues=(mode if mode in TRACKED else "learned") if mp else "paper")
    pipe = Pipeline.from_inputs(inp, cfg, cues, size_frames=0 if mode in ("dlt", "robust") else 25)
    est, truth = [], []
    t0 = time.perf_counter()
    try:
        for i, t, images in inp:
            c = pipe.cues(images, t)
            if not learned:
                dets = None
            elif mp:
                dets = c.keypoints2d
            else:
                rng = np.random.default_rng([args.seed, i])
                dets = synthetic_detections(
                    pipe.working_rig, gt[index[i]], rng, args.noise_px, args.swap_rate, args.wild_rate
                )
            truth.append(gt[index[i]])
            if mode == "dlt":
                xy = np.stack([np.full((17, 2), np.nan) if d is None else d.xy for d in dets])
                ok = np.stack([np.zeros(17, bool) if d is None else d.confidence > 0.3 for d in dets])
                est.append(pipe.working_rig.triangulate(xy, ok)[0])
                continue
            if mode == "robust":
                est.append(triangulate_keypoints(pipe.working_rig, dets).xyz)
                continue
            hyps = [] if mode == "learned" else c.hypotheses
            facing = (c.facing, c.facing_confidence) if c.facing is not None else None
            st = pipe.tracker.step(c.silhouettes, hyps, facing, dets)
            if st.joints is not None:
                pipe.feedback(st.joints)
                est.append(st.joints)
            else:
                est.append(np.full((17, 3), np.nan))
    finally:
        inp.close()
    ms = 1e3 * (time.perf_counter() - t0) / max(1, len(est))
    return {**_mpjpe(np.array(est), np.array(truth)), "ms_per_frame": ms, "frames": len(est)}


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
    args = ap.parse_args(argv)
    overrides = {}
    for kv in args.set:
        key, _, value = kv.partition("=")
        overrides[key] = json.loads(value)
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

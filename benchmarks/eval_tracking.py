"""End-to-end tracking accuracy: video in, MPJPE out, with the real cue front end.

Three synthetic 2-camera 640x480 scenes of 60 frames (cached in
``benchmarks/results/scenes_e2e/``) are made from different clips:

* ``walk``: the shipped walking clip, full model, default scene;
* ``drink``: ``cmu_62_12_drink_daz.bvh`` (``../shared/data/mocap``), full
  model, with skin-coloured distractors and sensor noise 4 DN;
* ``pointing``: ``tum_pointing_0.bvh``, upper model.

(The last two only when the shared clips exist.) Each is tracked by the
whole pipeline, ``ambicap.app.track`` on the scene folder with
``no_video=True`` (mode ``cues``), and reported: MPJPE (mm; mean over the
17 keypoints per frame, legs excluded for the upper model; mean and median
over frames), the per-keypoint error, the fraction of frames flagged
unreliable, and frames per second.

Attribution modes (``--modes``), a loop of the same :class:`ambicap.Pipeline`
with some inputs swapped for ground truth (``ambicap.eval.GroundTruthCues``: exact
silhouettes; true head/hands + 2 cm noise, 10 % of hands missed):
``gtsil`` = ground-truth silhouettes + cue hypotheses, ``gthyp`` = cue
silhouettes + ground-truth hypotheses, ``gt`` = both from ground truth.

Confidence calibration: over all frames of the ``cues`` runs, for every
threshold, the fraction of good frames (MPJPE < 150 mm) and of bad frames
flagged unreliable; the threshold with the best balanced accuracy is
reported.

Run: .venv/bin/python -m benchmarks.eval_tracking [--modes cues,gtsil,gthyp,gt]
     [--seeds 1] [--set key=value ...] [--name eval_tracking]
     [--smoke] (4 frames of the walk: checks that it runs)
``--set`` overrides a TrackerConfig field (e.g. ``--set max_hypotheses=6``).
Writes benchmarks/results/<name>.json and prints a table.
"""

from __future__ import annotations

import argparse
import csv
import tempfile
import time
from dataclasses import fields
from pathlib import Path

import numpy as np

from ambicap import Pipeline, TrackerConfig, open_inputs
from ambicap.app import track_files
from ambicap.body import KEYPOINTS as KEYPOINT_NAMES
from ambicap.eval import GroundTruthCues, keypoint_errors
from ambicap.io.scene import load_scene, read_joints_csv
from ambicap.mocap import default_motion_path

from ._common import SHARED_MOCAP, mocap_scene, results_dir, write_json

SHARED = SHARED_MOCAP
FRAMES = 60
GOOD_MM = 150.0


def clips():
    out = [("walk", default_motion_path(), "full", 0.0, {})]
    if (SHARED / "cmu_62_12_drink_daz.bvh").exists():
        out.append(
            ("drink", SHARED / "cmu_62_12_drink_daz.bvh", "full", 2.0, {"skin_distractors": True, "noise_sigma": 4.0})
        )
    if (SHARED / "tum_pointing_0.bvh").exists():
        out.append(("pointing", SHARED / "tum_pointing_0.bvh", "upper", 4.0, {}))
    return out


def run_full(scene_dir: Path, cfg: TrackerConfig):
    """The whole pipeline as ``ambicap track`` runs it: (joints (F,17,3), confidence (F,), unreliable (F,), fps)."""
    with tempfile.TemporaryDirectory() as tmp:
        summary = track_files(tmp, cfg, inputs=dict(scene=scene_dir), no_video=True, progress=False)
        frames, _, joints = read_joints_csv(Path(tmp) / "joints.csv")
        with open(Path(tmp) / "joints.csv") as f:
            rows = list(csv.DictReader(f))
        conf = np.array([float(r["confidence"]) if r["confidence"] else np.nan for r in rows])
    unrel = np.zeros(len(frames), bool)
    idx = {int(f): i for i, f in enumerate(frames)}
    for f in summary.unreliable_frames:
        unrel[idx[int(f)]] = True
    return joints, conf, unrel, summary.fps


def run_mixed(scene_dir: Path, cfg: TrackerConfig, gt_sil: bool, gt_hyp: bool):
    """The pipeline with silhouettes and/or hypotheses from ground truth."""
    inp = open_inputs(scene=scene_dir)
    scene = load_scene(scene_dir)
    # The template body (size_frames=0), as these mixed runs have always tracked: their figures compare cues.
    pipe = Pipeline.from_inputs(inp, cfg, size_frames=0)
    gt = GroundTruthCues(scene, rig=pipe.working_rig, seed=cfg.seed)
    J, C, U = [], [], []
    t0 = time.perf_counter()
    for index, t, images in inp:
        cues = pipe.cues(images, t)
        sil = gt.silhouettes(index) if gt_sil else cues.silhouettes
        hyp = gt.hypotheses(index) if gt_hyp else cues.hypotheses
        st = pipe.tracker.step(sil, hyp)
        if st.state is not None:
            pipe.feedback(st.joints)
            J.append(st.joints)
        else:
            J.append(np.full((17, 3), np.nan))
        C.append(st.confidence)
        U.append(st.unreliable)
    fps = len(J) / (time.perf_counter() - t0)
    inp.close()
    return np.array(J), np.array(C), np.array(U), fps


def calibrate(conf: np.ndarray, err: np.ndarray) -> dict:
    ok = np.isfinite(conf) & np.isfinite(err)
    conf, err = conf[ok], err[ok]
    good = err < GOOD_MM
    table = []
    best = None
    for thr in np.round(np.arange(0.05, 0.951, 0.025), 3):
        flag = conf < thr
        fg = float(flag[good].mean()) if good.any() else float("nan")
        fb = float(flag[~good].mean()) if (~good).any() else float("nan")
        bal = 0.5 * ((1 - fg) + fb) if good.any() and (~good).any() else float("nan")
        table.append({"threshold": float(thr), "good_flagged": fg, "bad_flagged": fb, "balanced_accuracy": bal})
        if np.isfinite(bal) and (best is None or bal > best["balanced_accuracy"]):
            best = table[-1]
    return {
        "good_mm": GOOD_MM,
        "n_good": int(good.sum()),
        "n_bad": int((~good).sum()),
        "best": best,
        "table": table,
        "conf_good_median": float(np.median(conf[good])) if good.any() else None,
        "conf_bad_median": float(np.median(conf[~good])) if (~good).any() else None,
    }


def parse_value(text: str):
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return {"true": True, "false": False, "none": None}.get(text.lower(), text)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--modes", default="cues,gtsil,gthyp,gt", help="comma-separated: cues, gtsil, gthyp, gt")
    ap.add_argument("--seeds", type=int, default=1, help="tracker seeds per scene and mode")
    ap.add_argument("--scenes", default="", help="comma-separated subset of walk,drink,pointing")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="TrackerConfig override")
    ap.add_argument("--name", default="eval_tracking")
    ap.add_argument("--frames", type=int, default=FRAMES, help=f"frames per scene (default {FRAMES})")
    ap.add_argument("--scene-dir", default=None, help="folder caching the scenes (default results/scenes_e2e)")
    ap.add_argument("--smoke", action="store_true", help="4 frames of the walk")
    args = ap.parse_args(argv)
    if args.smoke:
        args.frames, args.scenes, args.seeds = 4, "walk", 1
    scenes_dir = Path(args.scene_dir) if args.scene_dir else results_dir() / "scenes_e2e"
    over = {}
    names = {f.name for f in fields(TrackerConfig)}
    for kv in args.set:
        k, _, v = kv.partition("=")
        if k not in names:
            ap.error(f"TrackerConfig has no field {k!r}")
        over[k] = parse_value(v)
    modes = args.modes.split(",")
    wanted = set(args.scenes.split(",")) if args.scenes else None

    figures = {"frames": args.frames, "overrides": over, "seeds": args.seeds, "scenes": {}}
    all_conf, all_err = [], []
    print(f"{'scene':10s} {'mode':6s} {'mean mm':>8s} {'median':>7s} {'unrel%':>7s} {'fps':>6s}")
    summary = {m: [] for m in modes}
    for name, clip, kind, start, extra in clips():
        if wanted and name not in wanted:
            continue
        sdir = mocap_scene(clip, kind, args.frames, scenes_dir / name, start, size=(640, 480), **extra)
        _, _, truth = load_scene(sdir).joints()
        res = {"clip": Path(clip).name, "model": kind, "scene_config": extra, "modes": {}}
        for mode in modes:
            per_seed = []
            for seed in range(args.seeds):
                cfg = TrackerConfig(model=kind, seed=seed, **over)
                if mode == "cues":
                    J, C, U, fps = run_full(sdir, cfg)
                else:
                    gts, gth = mode in ("gtsil", "gt"), mode in ("gthyp", "gt")
                    J, C, U, fps = run_mixed(sdir, cfg, gt_sil=gts, gt_hyp=gth)
                n = min(len(J), len(truth))
                ek = 1e3 * keypoint_errors(J[:n], truth[:n], kind)
                ef = np.nanmean(ek, axis=1)
                if mode == "cues":
                    all_conf.append(C[:n])
                    all_err.append(ef)
                per_seed.append(
                    {
                        "mean": float(np.nanmean(ef)),
                        "median": float(np.nanmedian(ef)),
                        "per_keypoint": np.nanmean(ek, axis=0),
                        "unreliable": float(np.mean(U[:n])),
                        "fps": fps,
                        "per_frame": ef,
                        "confidence": C[:n],
                    }
                )
            m = {
                "mpjpe_mean_mm": float(np.mean([s["mean"] for s in per_seed])),
                "mpjpe_median_mm": float(np.mean([s["median"] for s in per_seed])),
                "per_seed_mean_mm": [s["mean"] for s in per_seed],
                "per_keypoint_mm": {
                    k: (None if not np.isfinite(v) else round(float(v), 1))
                    for k, v in zip(KEYPOINT_NAMES, np.nanmean([s["per_keypoint"] for s in per_seed], axis=0))
                },
                "unreliable_fraction": float(np.mean([s["unreliable"] for s in per_seed])),
                "fps": float(np.median([s["fps"] for s in per_seed])),
                "per_frame_mm_seed0": [round(float(x), 1) for x in per_seed[0]["per_frame"]],
                "confidence_seed0": [round(float(x), 3) for x in per_seed[0]["confidence"]],
            }
            res["modes"][mode] = m
            summary[mode].append(m["mpjpe_mean_mm"])
            print(
                f"{name:10s} {mode:6s} {m['mpjpe_mean_mm']:8.1f} {m['mpjpe_median_mm']:7.1f} "
                f"{100 * m['unreliable_fraction']:7.1f} {m['fps']:6.1f}",
                flush=True,
            )
        if "cues" in res["modes"]:
            pk = res["modes"]["cues"]["per_keypoint_mm"]
            print(
                "           per keypoint (cues): " + ", ".join(f"{k} {v:.0f}" for k, v in pk.items() if v is not None)
            )
        figures["scenes"][name] = res
    figures["mean_over_scenes_mm"] = {m: float(np.mean(v)) for m, v in summary.items() if v}
    print("mean over scenes: " + ", ".join(f"{m} {v:.1f} mm" for m, v in figures["mean_over_scenes_mm"].items()))
    if all_conf:
        cal = calibrate(np.concatenate(all_conf), np.concatenate(all_err))
        figures["confidence_calibration"] = cal
        b = cal["best"]
        if b:
            print(
                f"confidence: median {cal['conf_good_median']:.3f} on good frames "
                f"(< {GOOD_MM:.0f} mm, n={cal['n_good']}), "
                f"{cal['conf_bad_median']:.3f} on bad (n={cal['n_bad']}); best threshold {b['threshold']:.3f}: "
                f"flags {100 * b['good_flagged']:.0f} % of good, {100 * b['bad_flagged']:.0f} % of bad"
            )
    print(f"wrote {write_json(args.name, figures)}")


if __name__ == "__main__":
    main()

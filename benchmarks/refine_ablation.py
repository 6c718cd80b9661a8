"""The local refinement (``ambicap.refine``) apart from the cues: ground-truth cues, with and without it.

The three scenes of ``eval_tracking`` (walk, drink with distractors, pointing
with the upper model; cached in ``<results>/scenes_e2e``) are tracked on their
ground-truth silhouettes and head/hands (2 cm noise, 10 % of hands missed,
``ambicap.eval.GroundTruthCues``) by ICONDENSATION with 400 particles, and the
MPJPE per scene and joint is reported for:

* ``filter``: the filter's estimate alone (``refine=False``);
* ``refined``: the same track, each estimate refined for the output only;
* ``recentred``: ``refine=True`` (refined, and the cloud recentred on it).

``--true-dims`` gives the tracker the rendered subject's dimensions (from
``scene.json``) instead of the template, which separates the search from the
body size.

Run: .venv/bin/python -m benchmarks.refine_ablation [--frames 30] [--true-dims] [--smoke]
Writes <results>/refine_ablation.json.
"""

from __future__ import annotations

import argparse
import json
import time
import warnings

import numpy as np

from ambicap.body import KEYPOINTS, BodyDimensions
from ambicap.eval import GroundTruthCues, keypoint_errors
from ambicap.io.scene import load_scene
from ambicap.mocap import default_motion_path
from ambicap.refine import LocalRefiner
from ambicap.tracker import Tracker, TrackerConfig

from ._common import SHARED_MOCAP, mocap_scene, results_dir, write_json

SCENES = [
    ("walk", lambda: default_motion_path(), "full", 0.0, {}),
    (
        "drink",
        lambda: SHARED_MOCAP / "cmu_62_12_drink_daz.bvh",
        "full",
        2.0,
        {"skin_distractors": True, "noise_sigma": 4.0},
    ),
    ("pointing", lambda: SHARED_MOCAP / "tum_pointing_0.bvh", "upper", 4.0, {}),
]


def run(scene_dir, kind: str, frames: int, true_dims: bool, recentre: bool) -> dict:
    scene = load_scene(scene_dir)
    gt = GroundTruthCues(scene, seed=0)
    dims = None
    if true_dims:
        d = json.loads((scene_dir / "scene.json").read_text())["subject_dimensions"]
        dims = BodyDimensions.from_dict(d)
    tr = Tracker(
        scene.rig, scene.fps, TrackerConfig(model=kind, particles=400, seed=0, refine=recentre), dimensions=dims
    )
    refiner = None if recentre else LocalRefiner(tr.model)
    err, err_filter, ms = [], [], []
    for i in range(min(frames, len(gt.joints))):
        sil, hyp = gt.silhouettes(i), gt.hypotheses(i)
        step = tr.step(sil, hyp)
        if step.state is None:
            continue
        if refiner is not None:
            t0 = time.perf_counter()
            x = refiner.refine(step.state, tr.observation(sil, hyp), hyp)
            ms.append(1e3 * (time.perf_counter() - t0))
            joints = tr.model.joints(x)[0]
        else:
            ms.append(step.timings.get("refine_ms", 0.0))
            joints = step.joints
        err.append(keypoint_errors(joints, gt.joints[i], kind))
        err_filter.append(keypoint_errors(step.joints, gt.joints[i], kind))
    e, ef = 1e3 * np.array(err), 1e3 * np.array(err_filter)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        per_joint = np.nanmean(e, axis=0)
    return {
        "mpjpe_mm": float(np.nanmean(e)),
        # Before this frame's refinement (with recentring, the filter already started from the refined past).
        "filter_mpjpe_mm": float(np.nanmean(ef)),
        "per_joint_mm": {k: float(v) for k, v in zip(KEYPOINTS, per_joint) if np.isfinite(v)},
        "refine_ms": float(np.mean(ms)) if ms else 0.0,
    }


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--true-dims", action="store_true", help="the tracker gets the subject's own dimensions")
    ap.add_argument("--smoke", action="store_true", help="3 frames of the walk")
    args = ap.parse_args(argv)
    frames, scenes = (3, SCENES[:1]) if args.smoke else (args.frames, SCENES)
    out: dict = {}
    for name, clip, kind, start, extra in scenes:
        path = clip()
        if not path.exists():
            continue
        sdir = mocap_scene(path, kind, max(frames, 60), results_dir() / "scenes_e2e" / name, start, **extra)
        base = run(sdir, kind, frames, args.true_dims, recentre=False)
        rec = run(sdir, kind, frames, args.true_dims, recentre=True)
        out[name] = {"filter_then_refined_output": base, "recentred": rec}
        print(
            f"{name:9s} filter {base['filter_mpjpe_mm']:6.1f} mm, refined output {base['mpjpe_mm']:6.1f} mm, "
            f"recentred {rec['mpjpe_mm']:6.1f} mm "
            f"({rec['refine_ms']:.1f} ms/frame refining)",
            flush=True,
        )
    write_json("refine_ablation", {"frames": frames, "true_dims": args.true_dims, "scenes": out})
    return out


if __name__ == "__main__":
    main()

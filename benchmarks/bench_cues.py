"""Speed and accuracy of the image-cue front end (ambicap.cues).

Speed: the whole front end (background + skin + clean-up + blobs + matching +
labelling + model update) for one pair of 640x480 frames, median ms.

Accuracy, on synthetic scenes rendered here with ground truth (a clean one and
one with Bayer raw frames, noise 4 DN, lighting drift, skin-coloured
distractors, an occluder and dropped frames): silhouette IoU against the
ground-truth masks, 3D error of head and hands (best hypothesis vs the
``head``, ``l_hand``, ``r_hand`` joints, hands matched with the better of the
two left/right assignments, mm, median and 90th percentile) and detection rate
per frame.

    .venv/bin/python -m benchmarks.bench_cues [--frames 60] [--scenes DIR] [--smoke]

``--smoke``: 3 frames per scene and one timing repeat, to check that it runs.
"""

from __future__ import annotations

import argparse
import logging
import tempfile
from pathlib import Path

import cv2
import numpy as np

from ambicap.body import KEYPOINT_INDEX
from ambicap.cues import CueConfig, CueExtractor

from ._common import median_ms, set_smoke, write_json

SCENES = {
    "clean": dict(n_cameras=2, noise_sigma=1.0, seed=1),
    "distractors": dict(
        n_cameras=2,
        noise_sigma=4.0,
        skin_distractors=True,
        occluder="box",
        bayer="BG",
        lighting_drift=0.1,
        color_drift=0.05,
        drop_probability=0.05,
        seed=2,
    ),
}


def make_scene(kind: str, out: Path, frames: int) -> Path:
    """Render a synthetic scene (cached: an existing complete scene folder is reused)."""
    from ambicap.io.scene import load_scene
    from ambicap.mocap import default_motion_path, fit_clip
    from ambicap.synth.scene import SceneConfig, generate_scene

    if (out / "scene.json").is_file():
        try:
            sc = load_scene(out)
            if sc.meta.get("complete") and sc.n_frames >= frames:
                return out
        except Exception:  # noqa: BLE001 - re-render a broken cache
            pass
    fit = fit_clip(default_motion_path(), kind="full", target_fps=30, frames=slice(0, frames))
    if len(fit) < frames:
        fit = fit.looped(frames)
    # Ground truth = the drawn model's own joints (the mocap keypoints differ by the fit residual).
    return generate_scene(fit.states, fit.model, fit.fps, out, SceneConfig(**SCENES[kind]), progress=False)


def hand_errors(hyp, gt_l, gt_r):
    """Errors (m) of the two hands under the better left/right assignment; NaN for a missing hand."""
    if hyp is None:
        return np.nan, np.nan
    best = None
    for a, b in ((hyp.l_hand, hyp.r_hand), (hyp.r_hand, hyp.l_hand)):
        e = [np.nan if x is None else float(np.linalg.norm(x - g)) for x, g in ((a, gt_l), (b, gt_r))]
        cost = sum(0.5 if np.isnan(v) else v for v in e)
        if best is None or cost < best[0]:
            best = (cost, e)
    return best[1]


def evaluate_scene(path: Path, frames: int | None = None) -> dict:
    """Silhouette IoU, head/hand 3D errors and detection rates of a scene with ground truth."""
    from ambicap.io.scene import load_scene

    sc = load_scene(path)
    ex = CueExtractor(sc.rig, CueConfig(bayer=sc.bayer, fps=sc.fps), backgrounds=sc.backgrounds())
    _, _, J = sc.joints()
    ious, eh, el, er, tot = [], [], [], [], []
    for i, fr in sc.frames(stop=frames):
        cues = ex.process([fr[n] for n in sc.camera_names], t=i / sc.fps)
        tot.append(cues.timings["total"])
        for c, n in enumerate(sc.camera_names):
            gt = sc.silhouette(n, i)
            s = cues.silhouettes[c]
            if gt is None or s is None or n in sc.dropped and i in sc.dropped[n]:
                continue
            g = cv2.resize(gt.astype(np.uint8), s.shape[::-1], interpolation=cv2.INTER_NEAREST) > 0
            m = s > 0.5
            if g.sum() > 50:
                ious.append((g & m).sum() / max(1, (g | m).sum()))
        b = cues.best
        eh.append(
            np.nan if b is None or b.head is None else float(np.linalg.norm(b.head - J[i, KEYPOINT_INDEX["head"]]))
        )
        l, r = hand_errors(b, J[i, KEYPOINT_INDEX["l_hand"]], J[i, KEYPOINT_INDEX["r_hand"]])
        el.append(l)
        er.append(r)

    def stats(e):
        e = np.asarray(e, float)
        ok = np.isfinite(e)
        return {
            "detection_rate": float(ok.mean()),
            "median_mm": float(1e3 * np.median(e[ok])) if ok.any() else None,
            "p90_mm": float(1e3 * np.percentile(e[ok], 90)) if ok.any() else None,
        }

    hands = np.concatenate([el, er])
    return {
        "frames": len(eh),
        "silhouette_iou_median": float(np.median(ious)) if ious else None,
        "silhouette_iou_p10": float(np.percentile(ious, 10)) if ious else None,
        "head": stats(eh),
        "hands": stats(hands),
        "total_ms_median": float(np.median(tot)),
    }


def bench_speed(path: Path) -> dict:
    """Median ms of the whole front end on a pair of 640x480 frames, and per stage."""
    from ambicap.io.scene import load_scene

    sc = load_scene(path)
    ex = CueExtractor(sc.rig, CueConfig(bayer=sc.bayer), backgrounds=sc.backgrounds())
    fr = sc.read_frame(min(30, sc.n_frames - 1))
    frames = [fr[n] for n in sc.camera_names]
    stages = []

    def run():
        stages.append(ex.process(frames).timings)

    ms = median_ms(run, repeats=60, warmup=5)
    per = {k: float(np.median([s[k] for s in stages])) for k in stages[0]}
    return {"frame_pair_ms": ms, "stages_ms": per, "size": list(sc.rig[0].size)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--scenes", default=None, help="folder to render/cache the scenes in (default: a temp dir)")
    ap.add_argument("--smoke", action="store_true", help="3 frames per scene, one timing repeat")
    a = ap.parse_args(argv)
    if a.smoke:
        a.frames = 3
        set_smoke()
    logging.basicConfig(level=logging.WARNING)
    root = Path(a.scenes) if a.scenes else Path(tempfile.mkdtemp(prefix="ambicap_cues_"))
    figures = {}
    paths = {k: make_scene(k, root / k, a.frames) for k in SCENES}
    figures["speed_clean"] = bench_speed(paths["clean"])
    figures["speed_bayer_distractors"] = bench_speed(paths["distractors"])
    for k, p in paths.items():
        figures[k] = evaluate_scene(p, a.frames)
    for k, v in figures.items():
        print(k, v)
    print("wrote", write_json("bench_cues", figures))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

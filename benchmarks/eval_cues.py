"""Accuracy of the image cues against ground truth, per scene, on both renderers' scenes (issue 10).

The cue front end (:class:`ambicap.cues.CueExtractor`, default settings, each
scene's empty background frames) is run on the first ``--frames`` frames of
each scene and its rank-0 hypothesis is scored per frame against the true
``head``, ``l_hand`` and ``r_hand`` keypoints (``groundtruth/joints.csv``,
world, m):

* head found: the reported head is within ``FOUND_M`` (0.2 m) of the truth
  (% of frames); head error: its median distance (mm, frames with a head);
* hands found: % of the visible true hands (projected inside the image of
  at least two cameras) with a reported hand, of either label, within
  ``FOUND_M``;
* hand error: median distance of each reported hand to the nearer true hand
  (mm); false hands: % of the reported hands farther than ``FOUND_M`` from
  both true hands;
* left/right exchanged: among frames with at least one found hand, the % in
  which the labels of the found hands fit the truth worse than the exchanged
  labels, by more than ``SWAP_MARGIN_M`` (0.05 m, as
  :func:`ambicap.eval.exchanged_fraction`);
* silhouette IoU against ``groundtruth/silhouettes/<camera>/NNNNNN.png``
  (resized to the working size with nearest neighbour), per camera and frame
  where the true mask has more than 50 pixels: median and 10th percentile;
* the front end's median ms per frame (all cameras), indicative only.

Scenes: those of :mod:`benchmarks.eval_accuracy` (the two of the independent
renderer in ``../shared/data/synthetic_independent/`` when present, and our
four, rendered once and cached in ``<results>/scenes_accuracy/``).

Run: .venv/bin/python -m benchmarks.eval_cues [--frames 60] [--scenes jumpturn2,walk,...]
     [--scene-dir DIR] [--name eval_cues] [--smoke] (4 frames of the walk: checks that it runs)
Writes <results>/<name>.json and prints a Markdown table.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

import cv2
import numpy as np

from ambicap.body import KEYPOINT_INDEX
from ambicap.cues import CueConfig, CueExtractor

from ._common import results_dir, set_smoke, write_json
from .eval_accuracy import INDEPENDENT_SCENES, OWN_SCENES, scene_dirs

FOUND_M = 0.2
SWAP_MARGIN_M = 0.05
FRAMES = 60


def _visible(rig, X: np.ndarray) -> bool:
    """Whether the world point ``X`` (3,) projects inside the image of at least two cameras."""
    n = 0
    for cam in rig:
        uv = np.asarray(cam.project(X[None]), float).reshape(-1)[:2]
        w, h = cam.size
        if np.all(np.isfinite(uv)) and 0 <= uv[0] < w and 0 <= uv[1] < h:
            n += 1
    return n >= 2


def score_hands(hyp, true_l: np.ndarray, true_r: np.ndarray) -> dict:
    """Per-frame hand figures of one hypothesis (None allowed) against the true hand centres (m).

    Returns ``errors`` (m, each reported hand to the nearer true hand), ``found`` (per true hand,
    l then r: a reported hand within FOUND_M), ``false`` (count of reported hands beyond FOUND_M
    of both) and ``exchanged`` (None when no hand was found, else bool).
    """
    reported = [] if hyp is None else [(lab, x) for lab, x in (("l", hyp.l_hand), ("r", hyp.r_hand)) if x is not None]
    truth = {"l": true_l, "r": true_r}
    errors, n_false, same, other = [], 0, 0.0, 0.0
    found = {"l": False, "r": False}
    any_found = False
    for lab, x in reported:
        d = {k: float(np.linalg.norm(x - g)) for k, g in truth.items()}
        near = min(d, key=d.get)
        errors.append(d[near])
        if d[near] > FOUND_M:
            n_false += 1
            continue
        found[near] = True
        any_found = True
        same += d[lab]
        other += d["r" if lab == "l" else "l"]
    exchanged = None if not any_found else bool(other + SWAP_MARGIN_M < same)
    return {"errors": errors, "found": found, "false": n_false, "exchanged": exchanged}


def evaluate_scene(path: Path, frames: int) -> dict:
    """The figures of the module docstring for one scene folder."""
    from ambicap.io.scene import load_scene

    sc = load_scene(path)
    cfg = CueConfig(bayer=sc.bayer, fps=sc.fps)
    ex = CueExtractor(sc.rig, cfg, backgrounds=sc.backgrounds())
    gframes, _, J = sc.joints()
    row = {int(f): i for i, f in enumerate(gframes)}
    head_err, hand_err, ious, ms = [], [], [], []
    n_frames = head_found = visible = hands_found = reported = false = 0
    exchanged, informative = 0, 0
    for i, fr in sc.frames(stop=frames):
        cues = ex.process([fr[n] for n in sc.camera_names], t=i / sc.fps)
        ms.append(cues.timings["total"])
        for c, n in enumerate(sc.camera_names):
            gt, s = sc.silhouette(n, i), cues.silhouettes[c]
            if gt is None or s is None or i in sc.dropped.get(n, []):
                continue
            g = cv2.resize(gt.astype(np.uint8), s.shape[::-1], interpolation=cv2.INTER_NEAREST) > 0
            if g.sum() > 50:
                m = s > 0.5
                ious.append((g & m).sum() / max(1, (g | m).sum()))
        if i not in row:
            continue
        n_frames += 1
        j = J[row[i]]
        b = cues.best
        if b is not None and b.head is not None:
            e = float(np.linalg.norm(b.head - j[KEYPOINT_INDEX["head"]]))
            head_err.append(e)
            head_found += e <= FOUND_M
        tl, tr = j[KEYPOINT_INDEX["l_hand"]], j[KEYPOINT_INDEX["r_hand"]]
        h = score_hands(b, tl, tr)
        hand_err += h["errors"]
        reported += len(h["errors"])
        false += h["false"]
        for lab, x in (("l", tl), ("r", tr)):
            if _visible(ex.rig, x):
                visible += 1
                hands_found += h["found"][lab]
        if h["exchanged"] is not None:
            informative += 1
            exchanged += h["exchanged"]

    def pct(a, b):
        return 100.0 * a / b if b else None

    def med_mm(e):
        return 1e3 * float(np.median(e)) if e else None

    return {
        "frames": n_frames,
        "head_found_pct": pct(head_found, n_frames),
        "head_error_median_mm": med_mm(head_err),
        "hands_found_pct": pct(hands_found, visible),
        "hand_error_median_mm": med_mm(hand_err),
        "false_hands_pct": pct(false, reported),
        "exchanged_pct": pct(exchanged, informative),
        "iou_median": float(np.median(ious)) if ious else None,
        "iou_p10": float(np.percentile(ious, 10)) if ious else None,
        "ms_per_frame": float(np.median(ms)) if ms else None,
        "cameras": len(sc.camera_names),
    }


def _cell(v, fmt="{:.0f}") -> str:
    return "-" if v is None else fmt.format(v)


def table(results: dict) -> str:
    """Markdown table of ``results`` (scene -> figures)."""
    lines = [
        "| scene | head found | head error (mm) | hands found | hand error (mm) | false hands | exchanged "
        "| IoU median | IoU p10 | ms/frame |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s, r in results.items():
        lines.append(
            f"| {s} | {_cell(r['head_found_pct'], '{:.0f} %')} | {_cell(r['head_error_median_mm'])} | "
            f"{_cell(r['hands_found_pct'], '{:.0f} %')} | {_cell(r['hand_error_median_mm'])} | "
            f"{_cell(r['false_hands_pct'], '{:.0f} %')} | {_cell(r['exchanged_pct'], '{:.0f} %')} | "
            f"{_cell(r['iou_median'], '{:.2f}')} | {_cell(r['iou_p10'], '{:.2f}')} | "
            f"{_cell(r['ms_per_frame'], '{:.1f}')} |"
        )
    return "\n".join(lines)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=FRAMES, help=f"frames per scene (default {FRAMES})")
    ap.add_argument("--scenes", default=",".join([*INDEPENDENT_SCENES, *OWN_SCENES]), help="comma list of scenes")
    ap.add_argument("--scene-dir", type=Path, default=None, help="cache of our scenes")
    ap.add_argument("--name", default="eval_cues")
    ap.add_argument("--smoke", action="store_true", help="4 frames of the walk")
    args = ap.parse_args(argv)
    names = [s for s in args.scenes.split(",") if s]
    unknown = [s for s in names if s not in OWN_SCENES and s not in INDEPENDENT_SCENES]
    if unknown:
        ap.error(f"--scenes: unknown {', '.join(unknown)}")
    frames = args.frames
    if args.smoke:
        set_smoke(True)
        frames, names = 4, ["walk"]
    logging.basicConfig(level=logging.WARNING)
    dirs = scene_dirs(names, frames, args.scene_dir or results_dir() / "scenes_accuracy")
    results = {}
    for name, path in dirs.items():
        results[name] = evaluate_scene(path, frames)
        print(name, results[name], flush=True)
    print(table(results))
    write_json(args.name, {"frames": frames, "scenes": results})
    return results


if __name__ == "__main__":
    main()

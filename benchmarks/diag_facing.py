"""Front/back and left/right, frame by frame: what the cues said and what the tracker did (issues 9, 10).

For each scene of :mod:`benchmarks.eval_accuracy` (cues mode, the default tracker, the raw
per-frame estimates) and each frame:

* ``yaw_err``: the estimate's torso yaw off the truth's (deg, :func:`ambicap.eval.metrics.torso_yaw_error`);
* ``cue_facing``: the angle (deg) between the facing the cues told (``FrameCues.facing``) and the
  truth's front (the left axis of :func:`~ambicap.eval.metrics.torso_yaw` turned by -90 degrees),
  with its confidence; ``-`` when none was told;
* ``cue_lr``: whether the best hypothesis's two hands are labelled right (``ok``), exchanged
  (``X``) or cannot be told (``-``: fewer than two hands, or within 5 cm);
* ``est_lr``: the same for the estimate (:func:`~ambicap.eval.metrics.hands_exchanged`).

Summary per scene: backwards and exchanged fractions, the fraction of frames with a cue facing
and how often it was within 90 degrees of the truth, the fraction of cue hand pairs exchanged.

Run: .venv/bin/python -m benchmarks.diag_facing [--frames 60] [--scenes jumpturn2,...] [--seed 0]
     [--set KEY=JSON] [--verbose] [--name diag_facing] [--scene-dir DIR] [--smoke]
Writes <results>/<name>.json.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np

from ambicap.body import KEYPOINT_INDEX
from ambicap.eval.metrics import hands_exchanged, torso_yaw, torso_yaw_error
from ambicap.io.scene import read_joints_csv

from ._common import results_dir, set_smoke, write_json
from .eval_accuracy import INDEPENDENT_SCENES, OWN_SCENES, scene_dirs

_LH, _RH = KEYPOINT_INDEX["l_hand"], KEYPOINT_INDEX["r_hand"]


class CueRecorder:
    """Keeps each frame's cue facing, best hypothesis's hands and the raw joints."""

    def __init__(self, last: list) -> None:
        self.rows: list[dict] = []
        self.last = last

    def open(self, context) -> None:
        pass

    def write(self, frame) -> None:
        cues = None if frame.step is None else frame.step.cues
        best = None if cues is None or not cues.hypotheses else cues.hypotheses[0]
        self.rows.append(
            {
                "index": int(frame.index),
                "joints": None if frame.joints is None else np.array(frame.joints),
                "facing": None if cues is None or cues.facing is None else np.array(cues.facing, float),
                "facing_conf": 0.0 if cues is None else float(cues.facing_confidence),
                "l_hand": None if best is None or best.l_hand is None else np.array(best.l_hand),
                "r_hand": None if best is None or best.r_hand is None else np.array(best.r_hand),
                "face": self.last[0][0],
                "motion": self.last[0][1] if len(self.last[0]) > 1 else (None, 0.0),
                "scores": self.last[1] if len(self.last) > 1 else None,
            }
        )
        del self.last[1:]

    def close(self, summary) -> None:
        pass


def _pair_label(l_hand, r_hand, tl, tr, margin: float = 0.05) -> str:
    if l_hand is None or r_hand is None:
        return "-"
    right = np.linalg.norm(l_hand - tl) + np.linalg.norm(r_hand - tr)
    swapped = np.linalg.norm(l_hand - tr) + np.linalg.norm(r_hand - tl)
    if abs(right - swapped) < 2 * margin:
        return "-"
    return "ok" if right < swapped else "X"


def diagnose(scene_dir, frames: int, seed: int, overrides: dict, verbose: bool) -> dict:
    from ambicap import TrackerConfig
    from ambicap.app import track_files
    from ambicap.cues import extractor

    last: list = [((None, 0.0), (None, 0.0))]
    rec = CueRecorder(last)
    combine = extractor.combine_facings

    def spy(*facings):  # the face and the motion facing of the frame, before they are added
        last[0] = facings
        return combine(*facings)

    faces = extractor.facing_from_faces

    def spy_faces(rig, head, scores, *args):  # the per-camera face scores of the frame
        last[1:] = [[None if v is None else round(float(v), 2) for v in scores]]
        return faces(rig, head, scores, *args)

    extractor.combine_facings = spy
    extractor.facing_from_faces = spy_faces
    try:
        with tempfile.TemporaryDirectory() as tmp:
            track_files(
                tmp,
                TrackerConfig(seed=seed, **overrides),
                inputs=dict(scene=scene_dir, frames=slice(0, frames)),
                no_video=True,
                progress=False,
                collect=[rec],
                smooth=False,
            )
    finally:
        extractor.combine_facings = combine
        extractor.facing_from_faces = faces
    gf, _, gt = read_joints_csv(scene_dir / "groundtruth" / "joints.csv")
    gindex = {int(f): i for i, f in enumerate(gf)}
    lines, yaw_errs, cue_ok, cue_lr, est_x = [], [], [], [], []
    for r in rec.rows:
        if r["index"] not in gindex:
            continue
        truth = gt[gindex[r["index"]]]
        yaw = torso_yaw(truth)
        front = np.array([np.sin(yaw), -np.cos(yaw), 0.0])  # left axis turned by -90 degrees
        ye = None if r["joints"] is None else float(np.degrees(torso_yaw_error(r["joints"], truth)))
        fa = None
        if r["facing"] is not None:
            fa = float(np.degrees(np.arccos(np.clip(np.dot(r["facing"][:2], front[:2]), -1, 1))))
            cue_ok.append(fa < 90)
        sub = []
        for key in ("face", "motion"):
            d, c = r[key]
            if d is None:
                sub.append(f"{key} -")
            else:
                a = float(np.degrees(np.arccos(np.clip(np.dot(np.asarray(d)[:2], front[:2]), -1, 1))))
                sub.append(f"{key} {a:.0f} ({c:.2f})")
        sub.append(f"scores {r['scores']}")
        lab = _pair_label(r["l_hand"], r["r_hand"], truth[_LH], truth[_RH])
        if lab != "-":
            cue_lr.append(lab == "X")
        ex = None if r["joints"] is None else bool(hands_exchanged(r["joints"], truth))
        if ye is not None:
            yaw_errs.append(ye)
            est_x.append(ex)
        lines.append(
            f"{r['index']:4d} yaw_err {'-' if ye is None else f'{ye:5.0f}'} "
            f"cue_facing {'    -' if fa is None else f'{fa:5.0f}'} ({r['facing_conf']:.2f}) "
            f"cue_lr {lab:2s} est_lr {'-' if ex is None else ('X' if ex else 'ok')} | {', '.join(sub)}"
        )
    if verbose:
        print("\n".join(lines))
    ye = np.array(yaw_errs)
    return {
        "frames": len(ye),
        "backwards": float(np.mean(ye > 90)) if len(ye) else None,
        "exchanged": float(np.mean(est_x)) if est_x else None,
        "cue_facing_given": len(cue_ok) / max(1, len(lines)),
        "cue_facing_right": float(np.mean(cue_ok)) if cue_ok else None,
        "cue_pairs": len(cue_lr),
        "cue_exchanged": float(np.mean(cue_lr)) if cue_lr else None,
        "lines": lines,
    }


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--scenes", default=",".join([*INDEPENDENT_SCENES, *OWN_SCENES]))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--verbose", action="store_true", help="print every frame")
    ap.add_argument("--name", default="diag_facing")
    ap.add_argument("--scene-dir", type=Path, default=None, help="cache of our scenes")
    ap.add_argument("--smoke", action="store_true", help="4 frames of the walk")
    args = ap.parse_args(argv)
    overrides = {k: json.loads(v) for k, _, v in (kv.partition("=") for kv in args.set)}
    names = [s for s in args.scenes.split(",") if s]
    frames = args.frames
    if args.smoke:
        set_smoke(True)
        frames, names = 4, ["walk"]
    out = {}
    for name, path in scene_dirs(names, frames, args.scene_dir or results_dir() / "scenes_accuracy").items():
        if args.verbose:
            print(f"== {name}")
        r = diagnose(path, frames, args.seed, overrides, args.verbose)
        out[name] = r

        def pct(v):
            return "-" if v is None else f"{100 * v:.0f} %"

        print(
            f"{name:10s} backwards {pct(r['backwards'])} exchanged {pct(r['exchanged'])} | cue facing given "
            f"{pct(r['cue_facing_given'])} right {pct(r['cue_facing_right'])} | cue pairs {r['cue_pairs']} "
            f"exchanged {pct(r['cue_exchanged'])}",
            flush=True,
        )
    write_json(args.name, {"frames": frames, "seed": args.seed, "overrides": overrides, "scenes": out})
    return out


if __name__ == "__main__":
    main()

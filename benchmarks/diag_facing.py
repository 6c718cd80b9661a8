"""Front/back and left/right, frame by frame: what the cues said and what the tracker did.

For each scene (:mod:`benchmarks.scenes`; ``--mode``, the default tracker, the raw per-frame
estimates, :func:`benchmarks.runner.track`) and each frame, from the runner's
:class:`~benchmarks.runner.Recorder` (each frame's ``TrackStep`` and its ``cues``):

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
     [--mode both] [--set KEY=JSON] [--verbose] [--name diag_facing] [--scene-dir DIR] [--smoke]
Writes <results>/<name>.json.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ambicap.body import KEYPOINT_INDEX
from ambicap.eval.metrics import hands_exchanged, torso_yaw, torso_yaw_error

from . import runner
from ._common import results_dir, set_smoke, write_json
from .scenes import DEFAULT_TRACKING, check_names

_LH, _RH = KEYPOINT_INDEX["l_hand"], KEYPOINT_INDEX["r_hand"]


def _pair_label(l_hand, r_hand, tl, tr, margin: float = 0.05) -> str:
    if l_hand is None or r_hand is None:
        return "-"
    right = np.linalg.norm(l_hand - tl) + np.linalg.norm(r_hand - tr)
    swapped = np.linalg.norm(l_hand - tr) + np.linalg.norm(r_hand - tl)
    if abs(right - swapped) < 2 * margin:
        return "-"
    return "ok" if right < swapped else "X"


def diagnose(run: runner.Run, verbose: bool = False) -> dict:
    """The per-frame lines and the per-scene summary of one run (see the module docstring)."""
    rec, gindex, gt = run.recorder, run.gt_index, run.gt
    lines, yaw_errs, cue_ok, cue_lr, est_x = [], [], [], [], []
    for k, index in enumerate(rec.frames):
        if index not in gindex:
            continue
        truth = gt[gindex[index]]
        joints = rec.joints[k] if np.isfinite(rec.joints[k]).all() else None
        yaw = torso_yaw(truth)
        front = np.array([np.sin(yaw), -np.cos(yaw), 0.0])  # left axis turned by -90 degrees
        ye = None if joints is None else float(np.degrees(torso_yaw_error(joints, truth)))
        fa = None
        if rec.facing[k] is not None:
            fa = float(np.degrees(np.arccos(np.clip(np.dot(rec.facing[k][:2], front[:2]), -1, 1))))
            cue_ok.append(fa < 90)
        lab = _pair_label(*rec.hands[k], truth[_LH], truth[_RH])
        if lab != "-":
            cue_lr.append(lab == "X")
        ex = None if joints is None else bool(hands_exchanged(joints, truth))
        if ye is not None:
            yaw_errs.append(ye)
            est_x.append(ex)
        lines.append(
            f"{index:4d} yaw_err {'-' if ye is None else f'{ye:5.0f}'} "
            f"cue_facing {'    -' if fa is None else f'{fa:5.0f}'} ({rec.facing_confidence[k]:.2f}) "
            f"cue_lr {lab:2s} est_lr {'-' if ex is None else ('X' if ex else 'ok')}"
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
    ap.add_argument("--scenes", default=",".join(DEFAULT_TRACKING))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--mode", default="both", choices=runner.MODES, help="cue mode (default both)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="TrackerConfig override")
    ap.add_argument("--verbose", action="store_true", help="print every frame")
    ap.add_argument("--name", default="diag_facing")
    ap.add_argument("--scene-dir", type=Path, default=None, help="cache of our scenes")
    ap.add_argument("--smoke", action="store_true", help="4 frames of the walk")
    args = ap.parse_args(argv)
    overrides = runner.parse_overrides(args.set)
    names = check_names(args.scenes)
    frames = args.frames
    if args.smoke:
        set_smoke(True)
        frames, names = 4, ["walk"]
    variant = runner.Variant(args.mode, args.mode, overrides, smooth=False)
    out = {}

    def pct(v):
        return "-" if v is None else f"{100 * v:.0f} %"

    def report(run, r):
        if args.verbose:
            print(f"== {run.scene}")
        r = out[run.scene] = diagnose(run, args.verbose)
        print(
            f"{run.scene:10s} backwards {pct(r['backwards'])} exchanged {pct(r['exchanged'])} | cue facing given "
            f"{pct(r['cue_facing_given'])} right {pct(r['cue_facing_right'])} | cue pairs {r['cue_pairs']} "
            f"exchanged {pct(r['cue_exchanged'])}",
            flush=True,
        )

    cache = args.scene_dir or results_dir() / "scenes"
    runner.run_all(names, [variant], frames, [args.seed], cache, measure=lambda run: None, report=report)
    write_json(
        args.name, {"frames": frames, "seed": args.seed, "mode": args.mode, "overrides": overrides, "scenes": out}
    )
    return out


if __name__ == "__main__":
    main()

"""Does the estimate lag the images? The frame offset that minimises MPJPE against the truth, per run.

For each scene and cue mode, ``ambicap track`` runs on the first ``--frames`` frames (as
:mod:`benchmarks.eval_accuracy` does: :func:`benchmarks.runner.track`, default tracker settings,
``--seed``), and the MPJPE between the estimate of frame f and the truth of frame f + k is measured for
every offset k in ``-3..3`` over the frames where both exist (the same frames for every k: those with
f - 3 and f + 3 inside the clip). A best k of 0 means no lag; k = -1 would mean that the estimate of
frame f is the body of frame f - 1 (one frame late). Both the raw per-frame estimates (what the
filter gives, before the offline smoothing) and the written, smoothed ones are measured, so that a lag
of the dynamics and one of the smoothing can be told apart. ``subframe_offset`` is the minimum of the
parabola through the offsets -1, 0, +1 (a lag of a fraction of a frame).

Scenes: the independent renderer's ``jumpturn2`` (a jump with a half turn) and our ``dance``
(a scene of :mod:`benchmarks.scenes`, rendered once into its cache); modes
``both`` (the learned keypoints with the paper's cues) and ``oracle`` (ground-truth silhouettes and
head/hands, 2 cm of noise).

Run: .venv/bin/python -m benchmarks.eval_lag [--scenes jumpturn2,dance] [--modes both,oracle]
     [--frames 60] [--seed 0] [--name eval_lag] [--smoke]
Writes <results>/<name>.json and prints one line per run.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from . import runner, scenes
from ._common import write_json

OFFSETS = tuple(range(-3, 4))


def offset_mpjpe(frames: np.ndarray, est: np.ndarray, gt_index: dict, gt: np.ndarray) -> dict[int, float]:
    """MPJPE (mm) of estimate frame f against truth frame f + k, for k in :data:`OFFSETS`.

    frames : (F,) frame numbers of ``est`` (F, 17, 3) m; ``gt_index`` frame -> row of ``gt`` (G, 17, 3).
    Only frames whose truth exists at every offset and whose estimate is finite count.
    """
    rows = [
        i for i, f in enumerate(frames) if np.isfinite(est[i]).all() and all(int(f) + k in gt_index for k in OFFSETS)
    ]
    out = {}
    for k in OFFSETS:
        truth = gt[[gt_index[int(frames[i]) + k] for i in rows]]
        out[k] = float(1e3 * np.linalg.norm(est[rows] - truth, axis=-1).mean())
    return out


def subframe_offset(m: dict[int, float]) -> float:
    """The offset (frames) of the minimum of the parabola through the MPJPE at -1, 0 and +1 (about the best
    integer offset when that is not 0): a fraction of a frame that the integer offsets cannot show."""
    k = min(m, key=m.get)
    if k - 1 not in m or k + 1 not in m:
        return float(k)
    a, b, c = m[k - 1], m[k], m[k + 1]
    curv = a - 2 * b + c
    return float(k) if curv <= 0 else float(k + (a - c) / (2 * curv))


def measure(scene_dir: Path, mode: str, frames: int, seed: int, scene: str | None = None) -> dict:
    res = runner.track(scene_dir, runner.Variant(mode, mode), frames, seed, scene=scene)
    raw_frames, raw_joints = np.array(res.recorder.frames), np.array(res.recorder.joints)
    out = {}
    for name, fr, est in (("raw", raw_frames, raw_joints), ("smoothed", res.frames, res.joints)):
        m = offset_mpjpe(fr, est, res.gt_index, res.gt)
        best = min(m, key=m.get)
        out[name] = {
            "mpjpe_mm_by_offset": {str(k): v for k, v in m.items()},
            "best_offset": int(best),
            "subframe_offset": subframe_offset(m),
        }
    return out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default="jumpturn2,dance")
    ap.add_argument("--modes", default="both,oracle")
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--name", default="eval_lag", help="results file name")
    ap.add_argument("--smoke", action="store_true", help="8 frames of the walk, oracle cues: checks that it runs")
    args = ap.parse_args(argv)
    if args.smoke:
        args.scenes, args.modes, args.frames = "walk", "oracle", 8
    folders = scenes.scene_paths(scenes.check_names(args.scenes.split(",")), args.frames)
    results: dict = {}
    for name, folder in folders.items():
        for mode in args.modes.split(","):
            r = measure(folder, mode, args.frames, args.seed, scene=name)
            results.setdefault(name, {})[mode] = r
            for kind in ("raw", "smoothed"):
                m = r[kind]["mpjpe_mm_by_offset"]
                cells = " ".join(f"{k}:{v:.0f}" for k, v in m.items())
                best, sub = r[kind]["best_offset"], r[kind]["subframe_offset"]
                print(f"{name:10s} {mode:7s} {kind:8s} best {best:+d} ({sub:+.2f})  {cells}", flush=True)
    figures = {"frames": args.frames, "seed": args.seed, "offsets": list(OFFSETS), "scenes": results}
    write_json(args.name, figures)
    return results


if __name__ == "__main__":
    main()

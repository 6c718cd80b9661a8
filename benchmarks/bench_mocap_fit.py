"""Fit residual and speed of the body-model fit on every mocap clip.

Fits the first ``--frames`` frames of each BVH clip in a folder, resampled to
``--fps``, with the full model (the upper-body model for TUM clips, which have
no legs), and reports the per-frame mean keypoint distance between the fitted
model and the mocap keypoints (mean and 95th percentile over frames, mm) and
the fit time per frame. Writes ``benchmarks/results/mocap_fit.json``.

Usage::

    python -m benchmarks.bench_mocap_fit [MOCAP_DIR] [--frames 300] [--fps 30] [--out FILE]
    python -m benchmarks.bench_mocap_fit --smoke   # 5 frames of the shipped clip
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import numpy as np

from ambicap.mocap import fit_clip, load_bvh

from ._common import write_json

HERE = Path(__file__).resolve().parent


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mocap_dir", nargs="?", default=str(HERE.parent.parent / "shared" / "data" / "mocap"))
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--out", default=str(HERE / "results" / "mocap_fit.json"))
    ap.add_argument("--smoke", action="store_true", help="5 frames of the shipped clip (ambicap/data/motion)")
    args = ap.parse_args(argv)
    if args.smoke:
        from ambicap.mocap import default_motion_path

        args.mocap_dir, args.frames = str(default_motion_path().parent), 5

    files = sorted(Path(args.mocap_dir).glob("*.bvh"))
    if not files:
        raise SystemExit(f"no .bvh files in {args.mocap_dir}")
    rows = []
    print(
        f"{'clip':40s} {'family':7s} {'model':5s} {'frames':>6s} "
        f"{'mean mm':>8s} {'p95 mm':>7s} {'max mm':>7s} {'ms/frame':>8s}"
    )
    for f in files:
        clip = load_bvh(f)
        kind = "full" if clip.family != "tum" else "upper"
        fit_clip(clip, kind, frames=slice(0, 3), target_fps=args.fps)  # JIT / cache warm-up
        t0 = time.perf_counter()
        m = fit_clip(clip, kind, frames=slice(0, args.frames), target_fps=args.fps)
        wall = time.perf_counter() - t0
        r = m.residual_mm
        row = {
            "clip": f.name,
            "family": clip.family,
            "model": kind,
            "fps": m.fps,
            "frames": int(len(r)),
            "mean_mm": float(np.mean(r)),
            "p95_mm": float(np.percentile(r, 95)),
            "max_mm": float(np.max(r)),
            "fit_ms_per_frame": 1e3 * m.fit_seconds / len(r),
            "total_s": wall,
            "height_m": m.dims.height,
        }
        rows.append(row)
        print(
            f"{f.stem[:40]:40s} {clip.family:7s} {kind:5s} {len(r):6d} {row['mean_mm']:8.1f} {row['p95_mm']:7.1f} "
            f"{row['max_mm']:7.1f} {row['fit_ms_per_frame']:8.1f}"
        )
    result = {
        "frames_per_clip": args.frames,
        "fps": args.fps,
        "machine": platform.processor() or platform.machine(),
        "clips": rows,
    }
    out = write_json("mocap_fit", result, Path(args.out))
    print(f"wrote {out}")
    return result


if __name__ == "__main__":
    main()

"""Speed of the whole tracker on a 2-camera 640x480 synthetic scene.

Decode, cues, IK, likelihood and filter, refinement, and output (CSV, TRC,
BVH; no overlay video), with the tracker's defaults (ICONDENSATION, 22 DOF,
400 particles, local refinement; ``--filter`` picks another filter) as
``ambicap track --no-video`` runs them. Prints frames per second and the per-stage split, and
writes benchmarks/results/bench_tracker.json.

The machine is shared: ``--repeat 3`` tracks the same scene three times in one
process and reports the median of the runs (fps and each stage). ``--scene DIR``
keeps the rendered scene in ``DIR`` (rendered there when missing) so that
repeated invocations skip the rendering.

Run: .venv/bin/python -m benchmarks.bench_tracker [--frames 100] [--filter icond] [--repeat 3] [--scene DIR]
     [--smoke] (4 frames: checks that it runs)
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
from pathlib import Path

from ambicap import TrackerConfig
from ambicap.app import track_files

from ._common import write_json
from .scenes import render


def make_scene(frames: int, where: Path) -> Path:
    """The benchmark scene in ``where``: a scene folder already there is used as it is, else the registry's
    ``speed`` scene (:mod:`benchmarks.scenes`) is rendered there."""
    if (where / "scene.json").exists():
        return where
    return render("speed", frames, where)


def run_once(scene: Path, out: Path, cfg: TrackerConfig):
    return track_files(out, cfg, inputs=dict(scene=scene), no_video=True, progress=False)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--filter", default=TrackerConfig().filter, choices=("hybrid", "apf", "sir", "icond"))
    ap.add_argument("--particles", type=int, default=400)
    ap.add_argument("--repeat", type=int, default=1, help="track the scene this many times, report medians")
    ap.add_argument("--scene", type=Path, default=None, help="keep the rendered scene here (reused when present)")
    ap.add_argument("--smoke", action="store_true", help="4 frames, to check that it runs")
    args = ap.parse_args(argv)
    if args.smoke:
        args.frames, args.repeat = 4, 1
    with tempfile.TemporaryDirectory() as tmp:
        scene = make_scene(args.frames, args.scene if args.scene is not None else Path(tmp) / "scene")
        cfg = TrackerConfig(filter=args.filter, particles=args.particles)
        runs = [run_once(scene, Path(tmp) / f"out{i}", cfg) for i in range(max(1, args.repeat))]
    fps = statistics.median(r.fps for r in runs)
    stage_ms = {k: statistics.median(r.stage_ms.get(k, 0.0) for r in runs) for k in runs[0].stage_ms}
    figures = {
        "frames": runs[0].n_frames,
        "filter": args.filter,
        "particles": args.particles,
        "model": "full",
        "cameras": 2,
        "size": [640, 480],
        "fps": fps,
        "stage_ms": stage_ms,
        "runs": len(runs),
        "fps_runs": [r.fps for r in runs],
    }
    print(
        f"{runs[0].n_frames} frames, {args.filter} filter, {args.particles} particles, 22 DOF, 2 x 640x480"
        + (
            f", median of {len(runs)} runs ({', '.join(f'{r.fps:.1f}' for r in runs)} frames/s)"
            if len(runs) > 1
            else ""
        )
        + ":"
    )
    print(f"  {fps:.1f} frames/s  (" + ", ".join(f"{k} {v:.1f} ms" for k, v in stage_ms.items()) + ")")
    print(f"wrote {write_json('bench_tracker', figures)}")


if __name__ == "__main__":
    main()

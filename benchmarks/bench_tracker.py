"""Speed of the whole tracker on a 2-camera 640x480 synthetic scene.

Decode, cues, IK, likelihood and filter, and output (CSV, TRC, BVH; no overlay
video), with the hybrid filter, 22 DOF, 400 particles, as ``ambicap track
--no-video`` runs them. Prints frames per second and the per-stage split, and
writes benchmarks/results/bench_tracker.json.

Run: .venv/bin/python benchmarks/bench_tracker.py [--frames 100] [--filter hybrid]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write_json  # noqa: E402

from ambicap.io.inputs import open_inputs  # noqa: E402
from ambicap.mocap import default_motion_path, fit_clip  # noqa: E402
from ambicap.synth.scene import SceneConfig, generate_scene  # noqa: E402
from ambicap.tracker import TrackerConfig  # noqa: E402
from ambicap.tracker.run import track  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--filter", default="hybrid", choices=("hybrid", "apf", "sir", "icond"))
    ap.add_argument("--particles", type=int, default=400)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        fit = fit_clip(default_motion_path(), target_fps=25.0, frames=slice(0, args.frames)).looped(args.frames)
        scene = generate_scene(fit.states, fit.model, fit.fps, Path(tmp) / "scene", SceneConfig(seed=3), progress=False)
        inp = open_inputs(scene=scene)
        cfg = TrackerConfig(filter=args.filter, particles=args.particles)
        summary = track(inp, Path(tmp) / "out", cfg, no_video=True, progress=False)
        inp.close()
    figures = {"frames": summary.n_frames, "filter": args.filter, "particles": args.particles, "model": "full",
               "cameras": 2, "size": [640, 480], "fps": summary.fps, "stage_ms": summary.stage_ms}  # fmt: skip
    print(f"{summary.n_frames} frames, {args.filter} filter, {args.particles} particles, 22 DOF, 2 x 640x480:")
    print(f"  {summary.fps:.1f} frames/s  (" + ", ".join(f"{k} {v:.1f} ms" for k, v in summary.stage_ms.items()) + ")")
    print(f"wrote {write_json('bench_tracker', figures)}")


if __name__ == "__main__":
    main()

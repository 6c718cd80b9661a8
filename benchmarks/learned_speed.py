"""Time per frame, stage by stage, of ambicap with learned keypoints on the real sequence (issue 11).

    python -m benchmarks.learned_speed [--frames 30] [--modes learned,both] [--cameras 2] [--smoke]

Runs :class:`ambicap.pipeline.Pipeline` (what ``ambicap track --cues MODE`` runs, without its
writers) on the first ``--frames`` frames of ``ambicap/data/real/pose2sim_balancing`` with its
first ``--cameras`` cameras, and prints per mode the median over the frames after the 4th (numba
compiles on the first ones) of each stage's milliseconds: the front end's own stages (``cue.*``,
:data:`ambicap.cues.extractor._STAGES`; ``cue.keypoints`` is the wait for the detections still
running after the front end's other stages, since they run in worker threads beside them) and
the tracker's (``ik_ms`` includes the keypoint triangulation, ``filter_ms``, ``refine_ms``), plus
the wall time of a frame. Speed comparisons between two versions must interleave their runs on
one machine (docs/decisions/speed.md).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ._common import write_json

SEQUENCE = "ambicap/data/real/pose2sim_balancing"
SKIP = 4


def time_mode(mode: str, frames: int, cameras: int, threads: int | None = None) -> dict:
    """Median ms per stage of one mode (see the module docstring)."""
    from ambicap.cues import CueConfig  # noqa: PLC0415 - keeps --help fast
    from ambicap.io import open_inputs  # noqa: PLC0415
    from ambicap.pipeline import Pipeline, background_samples_of  # noqa: PLC0415
    from ambicap.tracker import TrackerConfig  # noqa: PLC0415

    videos = [f"{SEQUENCE}/videos/cam0{i + 1}.mp4" for i in range(cameras)]

    def reopen(frame_range=None):
        return open_inputs(calib=f"{SEQUENCE}/calibration/Calib.toml", videos=videos, frames=frame_range)

    inp = reopen(f"0:{frames}")
    samples = background_samples_of(inp, reopen, 25)
    extra = {} if threads is None else {"detector_threads": threads}  # (older versions have no such field)
    cues = CueConfig(cues=mode, fps=inp.fps, bayer=inp.bayer, **extra)
    pipeline = Pipeline.from_inputs(inp, TrackerConfig(seed=0), cues, background_samples=samples, reopen=reopen)
    rows, walls = [], []
    for index, t, images in inp:
        t0 = time.perf_counter()
        step = pipeline.step(images, t, index)
        walls.append(1000 * (time.perf_counter() - t0))
        rows.append({**{f"cue.{k}": v for k, v in step.cues.timings.items()}, **step.timings})
    skip = SKIP if len(rows) > SKIP else 0
    rows, walls = rows[skip:], walls[skip:]
    out = {k: float(np.median([r.get(k, np.nan) for r in rows])) for k in rows[0]}
    out["wall_ms"] = float(np.median(walls))
    out["frames_timed"] = len(rows)
    return out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--modes", default="learned,both", help="comma list of --cues modes")
    ap.add_argument("--cameras", type=int, default=2, help="the sequence's first N cameras (2 to 4)")
    ap.add_argument("--threads", type=int, default=None, help="CueConfig.detector_threads (default: its default)")
    ap.add_argument("--smoke", action="store_true", help="3 frames of learned mode (the figures mean nothing)")
    args = ap.parse_args(argv)
    if args.smoke:
        args.frames, args.modes = 3, "learned"
    if not 2 <= args.cameras <= 4:
        ap.error(f"--cameras must be 2 to 4, not {args.cameras}")
    results = {"frames": args.frames, "cameras": args.cameras, "threads": args.threads, "modes": {}}
    for mode in args.modes.split(","):
        m = time_mode(mode, args.frames, args.cameras, args.threads)
        results["modes"][mode] = m
        print(mode, " ".join(f"{k}={v:.1f}" for k, v in m.items()))
    write_json("learned_speed", results)
    return results


if __name__ == "__main__":
    main()

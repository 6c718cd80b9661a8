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
one machine (docs/decisions/speed.md): ``--variant NAME:KEY=VALUE[,KEY=VALUE...]`` (repeatable,
VALUE as JSON) adds runs with those ``CueConfig`` fields after each mode's default run, and
``--repeat N`` repeats the whole round. Each round also times the bare detector (a video-mode
MediaPipe detector per camera on the frames at the working size, one camera after the other):
``detector_ms`` an image, and per run ``cue_ratio``, a frame's cue time over one image's detection.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ._common import write_json

SEQUENCE = "ambicap/data/real/pose2sim_balancing"
SKIP = 4


def bare_detector_ms(frames: int, cameras: int) -> float:
    """Median ms of one image's detection (working size, longer side 640 px) by a bare MediaPipe detector."""
    import cv2  # noqa: PLC0415

    from ambicap.cues.mediapipe_pose import MediaPipePoseDetector  # noqa: PLC0415

    ms = []
    for i in range(cameras):
        cap = cv2.VideoCapture(f"{SEQUENCE}/videos/cam0{i + 1}.mp4")
        with MediaPipePoseDetector() as det:
            for k in range(frames):
                ok, img = cap.read()
                if not ok:
                    break
                s = 640 / max(img.shape[:2])
                img = cv2.resize(img, (round(img.shape[1] * s), round(img.shape[0] * s)), interpolation=cv2.INTER_AREA)
                t0 = time.perf_counter()
                det.detect(img)
                if k >= min(SKIP, frames - 1):  # the graph's first frames start it up
                    ms.append(1000 * (time.perf_counter() - t0))
        cap.release()
    return float(np.median(ms))


def time_mode(mode: str, frames: int, cameras: int, threads: int | None = None, fields: dict | None = None) -> dict:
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
    cues = CueConfig(cues=mode, fps=inp.fps, bayer=inp.bayer, **extra, **(fields or {}))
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
    ap.add_argument("--variant", action="append", default=[], metavar="NAME:KEY=VALUE", help="CueConfig fields")
    ap.add_argument("--repeat", type=int, default=1, help="rounds of every mode and variant, interleaved")
    args = ap.parse_args(argv)
    if args.smoke:
        args.frames, args.modes = 3, "learned"
    if not 2 <= args.cameras <= 4:
        ap.error(f"--cameras must be 2 to 4, not {args.cameras}")
    from .bench_tracker import parse_variant  # noqa: PLC0415

    try:
        variants = [("default", {}), *(parse_variant(v) for v in args.variant)]
    except ValueError as exc:
        ap.error(str(exc))
    results: dict = {"frames": args.frames, "cameras": args.cameras, "threads": args.threads, "modes": {}, "rounds": []}
    for r in range(max(1, args.repeat)):
        det_ms = bare_detector_ms(args.frames, args.cameras)
        print(f"round {r}: bare detector {det_ms:.1f} ms an image")
        rnd: dict = {"detector_ms": det_ms, "runs": {}}
        for mode in args.modes.split(","):
            for name, fields in variants:
                m = time_mode(mode, args.frames, args.cameras, args.threads, fields)
                m["cue_ratio"] = m.get("cues_ms", np.nan) / det_ms
                key = mode if name == "default" else f"{mode}/{name}"
                rnd["runs"][key] = m
                results["modes"].setdefault(key, m)
                print(key, " ".join(f"{k}={v:.1f}" for k, v in m.items()))
        results["rounds"].append(rnd)
    write_json("learned_speed", results)
    return results


if __name__ == "__main__":
    main()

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

``--variant NAME:KEY=VALUE[,KEY=VALUE...]`` (repeatable; VALUE as JSON) adds a run with
those ``CueConfig`` fields to every repetition, after the defaults' run ("default"),
so that settings are compared interleaved on the same machine state
(``--variant serial:detector_threads=0``). Where the learned cue runs (MediaPipe
installed), each repetition also times the bare detector (a video-mode
:class:`~ambicap.cues.mediapipe_pose.MediaPipePoseDetector` per camera over the
scene's frames, one camera after the other): ms an image, and the ratio of a
frame's cue time to one image's detection.

Run: .venv/bin/python -m benchmarks.bench_tracker [--frames 100] [--filter icond] [--repeat 3] [--scene DIR]
     [--variant NAME:KEY=VALUE] [--smoke] (4 frames: checks that it runs)
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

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


def run_once(scene: Path, out: Path, cfg: TrackerConfig, cue_fields: dict | None = None):
    if not cue_fields:
        return track_files(out, cfg, inputs=dict(scene=scene), no_video=True, progress=False)
    from ambicap.cues import CueConfig  # noqa: PLC0415
    from ambicap.io import open_inputs  # noqa: PLC0415

    inp = open_inputs(scene=scene)
    cues = CueConfig(bayer=inp.bayer, fps=inp.fps, **cue_fields)
    inp.close()
    return track_files(out, cfg, inputs=dict(scene=scene), no_video=True, progress=False, cues=cues)


def medians(runs: list) -> tuple[float, dict]:
    """Median frames/s and median ms of each stage over runs."""
    return (
        statistics.median(r.fps for r in runs),
        {k: statistics.median(r.stage_ms.get(k, 0.0) for r in runs) for k in runs[0].stage_ms},
    )


def parse_variant(text: str) -> tuple[str, dict]:
    """``NAME:KEY=VALUE[,KEY=VALUE...]`` -> (name, CueConfig fields), VALUE as JSON (else a string)."""
    name, sep, rest = text.partition(":")
    if not sep or not name or not rest:
        raise ValueError(f"--variant needs NAME:KEY=VALUE[,KEY=VALUE...], got {text!r}")
    fields = {}
    for item in rest.split(","):
        key, eq, value = item.partition("=")
        if not eq:
            raise ValueError(f"--variant {text!r}: {item!r} is not KEY=VALUE")
        try:
            fields[key.strip()] = json.loads(value)
        except json.JSONDecodeError:
            fields[key.strip()] = value
    return name, fields


def bare_detector_ms(scene: Path) -> float | None:
    """Median ms of one image's detection by a bare MediaPipe detector per camera (None: not installed)."""
    from ambicap.cues.learned import learned_available  # noqa: PLC0415
    from ambicap.io import open_inputs  # noqa: PLC0415

    if not learned_available():
        return None
    from ambicap.cues.mediapipe_pose import MediaPipePoseDetector  # noqa: PLC0415

    inp = open_inputs(scene=scene)
    try:
        frames = [[images.get(n) for n in inp.camera_names] for _, _, images in inp]
        names = inp.camera_names
    finally:
        inp.close()
    ms = []
    for c in range(len(names)):
        with MediaPipePoseDetector() as det:
            for i, frame in enumerate(f[c] for f in frames):
                if frame is None or frame.ndim != 3:
                    continue
                t0 = time.perf_counter()
                det.detect(frame)
                if i >= 3:  # the graph's first frames start it up
                    ms.append(1000 * (time.perf_counter() - t0))
    return float(np.median(ms)) if ms else None


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--filter", default=TrackerConfig().filter, choices=("hybrid", "apf", "sir", "icond"))
    ap.add_argument("--particles", type=int, default=400)
    ap.add_argument("--repeat", type=int, default=1, help="track the scene this many times, report medians")
    ap.add_argument("--scene", type=Path, default=None, help="keep the rendered scene here (reused when present)")
    ap.add_argument("--smoke", action="store_true", help="4 frames, to check that it runs")
    ap.add_argument(
        "--variant",
        action="append",
        default=[],
        metavar="NAME:KEY=VALUE",
        help="also run with these CueConfig fields, interleaved with the defaults (repeatable)",
    )
    args = ap.parse_args(argv)
    if args.smoke:
        args.frames, args.repeat = 4, 1
    try:
        variants = [("default", {}), *(parse_variant(v) for v in args.variant)]
    except ValueError as exc:
        ap.error(str(exc))
    runs_of: dict[str, list] = {name: [] for name, _ in variants}
    bare: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        scene = make_scene(args.frames, args.scene if args.scene is not None else Path(tmp) / "scene")
        cfg = TrackerConfig(filter=args.filter, particles=args.particles)
        for i in range(max(1, args.repeat)):
            for name, fields in variants:
                runs_of[name].append(run_once(scene, Path(tmp) / f"out_{name}_{i}", cfg, fields))
            if (ms := bare_detector_ms(scene)) is not None:
                bare.append(ms)
    detector_ms = statistics.median(bare) if bare else None
    for name, _ in variants[1:]:
        v_fps, v_ms = medians(runs_of[name])
        print(f"variant {name}: {v_fps:.1f} frames/s  (" + ", ".join(f"{k} {v:.1f} ms" for k, v in v_ms.items()) + ")")
    runs = runs_of["default"]
    fps, stage_ms = medians(runs)
    if detector_ms is not None:
        ratio = ", ".join(
            f"{name} {medians(runs_of[name])[1].get('cues', 0.0) / detector_ms:.2f}" for name, _ in variants
        )
        print(f"bare detector: {detector_ms:.1f} ms an image; a frame's cues / one detection: {ratio}")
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
        "bare_detector_ms": detector_ms,
        "variants": {
            name: {
                "fields": fields,
                "fps": medians(runs_of[name])[0],
                "fps_runs": [r.fps for r in runs_of[name]],
                "stage_ms": medians(runs_of[name])[1],
            }
            for name, fields in variants
        },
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

"""Benchmark of the synthetic scene renderer and writer.

Renders a 2-camera 640x480 scene of 200 frames (a subject walking in a
circle and waving) and reports milliseconds per frame (both cameras) for
rendering alone and for writing (mp4v encode + PNG silhouettes), printed and
saved to ``benchmarks/results/bench_synth.json``.

Run: ``python -m benchmarks.bench_synth [--frames N] [--out FILE] [--smoke]`` (smoke: 2 frames).
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from ambicap.body import BodyModel
from ambicap.io.scene import SceneWriter
from ambicap.synth import Appearance, Renderer, build_room, room_cameras
from ambicap.synth.sensor import lighting_gains

from ._common import write_json


def walking_states(model: BodyModel, T: int, fps: float = 30.0) -> np.ndarray:
    """A simple periodic walk on a 0.8 m circle with arm swing (rad, m)."""
    t = np.arange(T) / fps
    x = np.repeat(model.default_state()[None], T, 0)
    ph = 2 * np.pi * 0.9 * t
    ang = 0.35 * t
    x[:, 0], x[:, 1] = 0.8 * np.cos(ang), 0.8 * np.sin(ang)
    x[:, 3] = ang + np.pi / 2
    di = model.dof_index
    x[:, di["l_hip_flex"]] = 0.35 * np.sin(ph)
    x[:, di["r_hip_flex"]] = -0.35 * np.sin(ph)
    x[:, di["l_knee"]] = 0.5 * np.clip(-np.sin(ph), 0, None) + 0.05
    x[:, di["r_knee"]] = 0.5 * np.clip(np.sin(ph), 0, None) + 0.05
    x[:, di["l_shoulder_flex"]] = -0.3 * np.sin(ph)
    x[:, di["r_shoulder_flex"]] = 0.3 * np.sin(ph) + 0.8 * (t > 3)
    x[:, 3] = (x[:, 3] + np.pi) % (2 * np.pi) - np.pi
    return x


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "bench_synth.json")
    ap.add_argument("--smoke", action="store_true", help="2 frames")
    args = ap.parse_args(argv)
    if args.smoke:
        args.frames = 2

    model = BodyModel()
    states = walking_states(model, args.frames)
    rig = room_cameras(2, seed=1)
    t0 = time.perf_counter()
    room = build_room(rig.centers, (0, 0), 1.4, seed=2, skin_distractors=True)
    renderer = Renderer(rig, model, Appearance.random(3), room)
    renderer.render(states[0], 0, noise_sigma=2.0)  # compile / load the numba cache
    setup_s = time.perf_counter() - t0

    frames = []
    t0 = time.perf_counter()
    for i, x in enumerate(states):
        g = lighting_gains(i / 30.0, 0.1)
        frames.append([renderer.render(x, c, gain=g, noise_sigma=2.0, seed=i * 2 + c) for c in range(2)])
    render_ms = 1e3 * (time.perf_counter() - t0) / len(states)

    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        with SceneWriter(Path(d) / "scene", rig, 30.0, "video", n_frames=len(states)) as w:
            for i, fr in enumerate(frames):
                w.write_frame(
                    i, {n: r.image for n, r in zip(rig.names, fr)}, {n: r.mask for n, r in zip(rig.names, fr)}
                )
        write_ms = 1e3 * (time.perf_counter() - t0) / len(states)

    result = {
        "frames": len(states),
        "cameras": 2,
        "size": [640, 480],
        "setup_s": round(setup_s, 3),
        "render_ms_per_frame": round(render_ms, 2),
        "write_ms_per_frame": round(write_ms, 2),
        "total_s": round((render_ms + write_ms) * len(states) / 1e3, 2),
        "mean_silhouette_px": float(np.mean([r.mask.sum() for fr in frames for r in fr])),
        "machine": platform.platform(),
    }
    write_json("bench_synth", result, args.out)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()

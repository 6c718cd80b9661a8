"""Shared helpers of the benchmark scripts: timing and JSON output."""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def median_ms(fn, repeats: int = 30, warmup: int = 3) -> float:
    """Median wall time of ``fn()`` in milliseconds."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    times.sort()
    return 1e3 * times[len(times) // 2]


def write_json(name: str, figures: dict) -> Path:
    """Write ``figures`` with machine facts to ``benchmarks/results/<name>.json``."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f"{name}.json"
    payload = {
        "benchmark": name,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "processor": platform.processor(),
        "time": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "figures": figures,
    }
    path.write_text(json.dumps(payload, indent=2))
    return path


def mocap_scene(clip, kind: str, frames: int, out: Path, start_s: float = 0.0, fps: float = 25.0, **config) -> Path:
    """A 2-camera synthetic scene of ``frames`` frames from a mocap clip, cached in ``out``.

    The clip is fitted with the ``kind`` body model from ``start_s`` on and
    played back and forth if too short; the mocap keypoints are the ground
    truth (the fitted model's where the skeleton lacks one). ``config`` goes
    to :class:`ambicap.synth.scene.SceneConfig` (default: 2 cameras, seed 1).
    """
    import numpy as np

    from ambicap.io.scene import load_scene
    from ambicap.mocap import fit_clip
    from ambicap.synth.scene import SceneConfig, generate_scene

    out = Path(out)
    if (out / "scene.json").exists() and load_scene(out).n_frames >= frames:
        return out
    first = round(start_s * fps)
    fit = fit_clip(clip, kind=kind, target_fps=fps, frames=slice(first, first + frames))
    if len(fit) < frames:
        fit = fit.looped(frames)
    fk = fit.model.joints(fit.states)
    gt = np.where(np.isfinite(fit.keypoints), fit.keypoints, fk)
    cfg = SceneConfig(**{"n_cameras": 2, "output": "video", "seed": 1, **config})
    return generate_scene(fit.states, fit.model, fit.fps, out, cfg, joints_gt=gt, progress=False)

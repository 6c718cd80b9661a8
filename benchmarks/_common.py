"""Shared helpers of the benchmark scripts: timing, JSON output, the smoke mode, cached scenes."""

from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
#: Where the mocap clips of the larger benchmarks live (beside the repository), when present.
SHARED_MOCAP = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "mocap"

_smoke = False


def set_smoke(on: bool = True) -> None:
    """Smoke mode: :func:`median_ms` times one call without warm-up (the figures mean nothing)."""
    global _smoke
    _smoke = bool(on)


def results_dir() -> Path:
    """``$AMBICAP_BENCH_RESULTS`` when set (the tests write there), else ``benchmarks/results``."""
    return Path(os.environ.get("AMBICAP_BENCH_RESULTS") or RESULTS)


def median_ms(fn, repeats: int = 30, warmup: int = 3) -> float:
    """Median wall time of ``fn()`` in milliseconds."""
    if _smoke:
        repeats, warmup = 1, 0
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
    """Write ``figures`` with machine facts to ``<results>/<name>.json``."""
    out = results_dir()
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.json"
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

    :func:`ambicap.synth.recipes.scene_from_mocap` with ``config`` going to
    :class:`ambicap.synth.scene.SceneConfig` (default: 2 cameras, videos, seed 1).
    """
    from ambicap.io.scene import load_scene
    from ambicap.synth.recipes import scene_from_mocap
    from ambicap.synth.scene import RENDERER_VERSION, SceneConfig

    out = Path(out)
    if (out / "scene.json").exists():
        cached = load_scene(out)
        # A scene rendered by an older renderer is rendered again.
        if cached.n_frames >= frames and cached.meta.get("renderer_version") == RENDERER_VERSION:
            return out
    cfg = SceneConfig(**{"n_cameras": 2, "output": "video", "seed": 1, **config})
    return scene_from_mocap(clip, out, cfg, kind=kind, frames=frames, fps=fps, start_s=start_s)

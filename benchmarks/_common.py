"""Shared helpers of the benchmark scripts: timing, JSON output, the smoke mode, cached scenes."""

from __future__ import annotations

import json
import os
import platform
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"


def _shared_data() -> Path:
    """``shared/data`` beside the repository or beside a folder above it (a worktree kept in a subfolder)."""
    repo = Path(__file__).resolve().parents[1]
    for up in repo.parents:
        if (up / "shared" / "data").is_dir():
            return up / "shared" / "data"
    return repo.parent / "shared" / "data"


#: Where the mocap clips of the larger benchmarks live (beside the repository), when present.
SHARED_MOCAP = _shared_data() / "mocap"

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


#: metres of Gaussian noise on the oracle's head and hand positions (issue 9: "--oracle-noise 0.02")
ORACLE_NOISE_M = 0.02


@dataclass
class TrackedScene:
    """One ``ambicap track --no-video`` run of a synthetic scene, with the scene's ground truth.

    ``frames``/``joints``: the written (smoothed by default) ``joints.csv``, ``(F,)`` and ``(F, 17, 3)`` m;
    ``run``: its ``run.json``; ``gt_frames``/``gt``: ``groundtruth/joints.csv``; ``gt_index``: frame -> row of ``gt``.
    """

    summary: Any
    run: dict
    frames: np.ndarray
    joints: np.ndarray
    gt_frames: np.ndarray
    gt: np.ndarray
    gt_index: dict

    @property
    def kind(self) -> str:
        """The tracked model's kind ("full" or "upper")."""
        return self.run.get("model", {}).get("kind", "full")


def track_scene(scene_dir: Path, cfg, frames: int, mode: str = "cues", collect=(), **options) -> TrackedScene:
    """Track the first ``frames`` frames of ``scene_dir`` as ``ambicap track`` does, in a temporary folder.

    ``mode`` "oracle" reads the scene's ``groundtruth/`` as the cues (``--oracle``, with
    :data:`ORACLE_NOISE_M`); any other mode uses the image cues. ``collect`` are extra collectors
    (e.g. ``eval_accuracy.RawJoints``), ``options`` further :func:`ambicap.app.track` arguments.
    """
    from ambicap.app import track_files
    from ambicap.io.scene import read_joints_csv

    scene_dir = Path(scene_dir)
    if mode == "oracle":
        options = {"oracle": scene_dir / "groundtruth", "oracle_noise": ORACLE_NOISE_M, **options}
    with tempfile.TemporaryDirectory() as tmp:
        summary = track_files(
            tmp,
            cfg,
            inputs=dict(scene=scene_dir, frames=slice(0, frames)),
            no_video=True,
            progress=False,
            collect=list(collect),
            **options,
        )
        ef, _, est = read_joints_csv(Path(tmp) / "joints.csv")
        run = json.loads((Path(tmp) / "run.json").read_text())
    gf, _, gt = read_joints_csv(scene_dir / "groundtruth" / "joints.csv")
    index = {int(f): i for i, f in enumerate(gf)}
    return TrackedScene(summary, run, np.asarray(ef), np.asarray(est), np.asarray(gf), np.asarray(gt), index)

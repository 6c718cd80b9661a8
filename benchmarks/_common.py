"""Shared helpers of the benchmark scripts: timing, the one JSON writer, the smoke mode, the shared data.

The scenes are in :mod:`benchmarks.scenes`, the tracking runs in :mod:`benchmarks.runner`.
"""

from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
#: The shared data folder: ``shared/data`` beside the repository, or beside a folder above it (a checkout
#: kept in a subfolder next to the main one), when present.
SHARED_DATA = next(
    (p / "shared" / "data" for p in Path(__file__).resolve().parents[1:] if (p / "shared" / "data").is_dir()),
    Path(__file__).resolve().parents[1].parent / "shared" / "data",
)
#: Where the mocap clips of the larger benchmarks live, when present.
SHARED_MOCAP = SHARED_DATA / "mocap"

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


def write_json(name: str, figures: dict, path: Path | None = None) -> Path:
    """Write ``figures`` with machine facts to ``path`` (default ``<results>/<name>.json``); every benchmark uses it."""
    path = Path(path) if path is not None else results_dir() / f"{name}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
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

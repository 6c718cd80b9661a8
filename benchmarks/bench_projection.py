"""Throughput of Camera.project and CameraRig.triangulate.

Run: ``python -m benchmarks.bench_projection [--repeats N] [--out FILE] [--smoke]``. Prints the
median wall time per call (ms) and writes it to
``benchmarks/results/bench_projection.json``.

Cases
-----
* ``project``: ``Camera.project`` on a (1000, 500, 3) cloud (a particle
  filter's particles x model points), float64 and float32, with distortion.
* ``triangulate``: ``CameraRig.triangulate`` of 10,000 points seen by 2 and
  by 4 cameras (undistortion + DLT + reprojection error), with the default
  batched-SVD solver and the closed-form inhomogeneous one.
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import numpy as np

from ambicap.cameras import Camera, CameraRig

from ._common import write_json

DIST = np.array([-0.2, 0.05, 1e-3, -1e-3, 0.0])


def ring(n: int) -> CameraRig:
    cams = []
    for i in range(n):
        a = 2 * np.pi * i / n
        cams.append(
            Camera.look_at(
                f"c{i}", [4 * np.cos(a), 4 * np.sin(a), 1.5], [0, 0, 1], fov=1.0, size=(1920, 1080), dist=DIST
            )
        )
    return CameraRig(cams)


def median_ms(fn, repeats: int) -> float:
    fn()  # warm-up (allocations, caches)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1000.0 * float(np.median(times))


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "bench_projection.json")
    ap.add_argument("--smoke", action="store_true", help="one repeat, a 10 x 50 cloud, 100 points to triangulate")
    args = ap.parse_args(argv)
    if args.smoke:
        args.repeats = 1

    rng = np.random.default_rng(0)
    cam = ring(1)[0]
    cloud = rng.uniform([-1, -1, 0], [1, 1, 2], size=(10, 50, 3) if args.smoke else (1000, 500, 3))
    cloud32 = cloud.astype(np.float32)
    results: dict = {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "machine": platform.machine(),
        "repeats": args.repeats,
        "cases": {},
    }
    n = cloud.shape[0] * cloud.shape[1]
    for label, pts in (("project_1000x500_float64", cloud), ("project_1000x500_float32", cloud32)):
        ms = median_ms(lambda: cam.project(pts, return_depth=True), args.repeats)
        results["cases"][label] = {"ms_per_call": ms, "points": n, "mpoints_per_s": n / ms / 1000.0}

    X = rng.uniform([-1, -1, 0], [1, 1, 2], size=(100 if args.smoke else 10_000, 3))
    for c in (2, 4):
        rig = ring(c)
        uv, _ = rig.project(X)
        uv = uv + rng.normal(scale=0.5, size=uv.shape)
        for method in ("svd", "inhomogeneous"):
            ms = median_ms(lambda: rig.triangulate(uv, method=method), args.repeats)
            results["cases"][f"triangulate_10000_{c}cams_{method}"] = {
                "ms_per_call": ms,
                "points": X.shape[0],
                "mpoints_per_s": X.shape[0] / ms / 1000.0,
            }

    for k, v in results["cases"].items():
        print(f"{k:32s} {v['ms_per_call']:9.2f} ms/call  {v['mpoints_per_s']:7.2f} Mpts/s")
    write_json("bench_projection", results, args.out)
    print(f"wrote {args.out}")
    return results


if __name__ == "__main__":
    main()

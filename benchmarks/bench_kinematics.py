"""Throughput of forward kinematics and projection for a cloud of 1,000 states.

Prints milliseconds per call and writes benchmarks/results/bench_kinematics.json.
Run: .venv/bin/python -m benchmarks.bench_kinematics [--states 1000] [--points 500] [--smoke]
"""

from __future__ import annotations

import argparse

import numpy as np

from ambicap.body import BodyModel, sample_surface
from ambicap.cameras import Camera, CameraRig

from ._common import median_ms, set_smoke, write_json


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=1000)
    ap.add_argument("--points", type=int, default=500, help="surface points per state")
    ap.add_argument("--smoke", action="store_true", help="20 states, 20 points, one repeat")
    args = ap.parse_args(argv)
    if args.smoke:
        args.states, args.points = 20, 20
        set_smoke()

    rng = np.random.default_rng(0)
    figures = {"states": args.states, "surface_points": args.points}
    rig = CameraRig(
        Camera.look_at(f"cam{i + 1:02d}", (3.5 * np.cos(a), 3.5 * np.sin(a), 2.5), (0, 0, 1.0), size=(640, 480))
        for i, a in enumerate((0.0, np.pi / 2))
    )
    for kind in ("full", "upper"):
        model = BodyModel(kind=kind)
        x = model.clip(model.default_state() + rng.normal(0, 0.3, (args.states, model.n_dof)))
        surface = sample_surface(model, args.points)
        pose = model.forward(x)
        world = model.to_world(pose, surface.local, surface.segment)
        f = {
            "fk_ms": median_ms(lambda: model.forward(x)),
            "segment_frames_ms": median_ms(lambda: model.segment_frames(pose)),
            "surface_to_world_ms": median_ms(lambda: model.to_world(pose, surface.local, surface.segment), 10),
            "project_joints_2cams_ms": median_ms(lambda: rig.project(pose.joints)),
            "project_surface_2cams_ms": median_ms(lambda: rig.project(world), 10),
            "project_surface_2cams_float32_ms": median_ms(lambda: rig.project(world.astype(np.float32)), 10),
        }
        f["fk_states_per_s"] = args.states / f["fk_ms"] * 1e3
        figures[kind] = f
        print(f"{kind} model ({model.n_dof} DOF), {args.states} states, {len(surface)} surface points each:")
        for k, v in f.items():
            print(f"  {k:34s} {v:12.3f}")
    path = write_json("bench_kinematics", figures)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()

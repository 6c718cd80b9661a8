"""Speed of the likelihood terms and accuracy of the inside tests.

400 particles around a synthetic frame, 22-DOF model, two 640x480 room
cameras, N_p = N_s = 300. Accuracy: IoU of each projected-cone shape against
the exact ray-cast silhouette (ambicap.synth.render, flat end caps) over
random plausible poses; "hull@4" is the hull shape rasterised at 1/4 scale
(one sample per 4x4 block, upsampled), the low-resolution lookup option.
The test scene (two cameras, an exact ray-cast silhouette, random poses) is
the one of ``tests/test_likelihood.py``.

Run: .venv/bin/python -m benchmarks.bench_likelihood [--smoke]
"""

from __future__ import annotations

import argparse

import numpy as np

from ambicap.body import BodyModel
from ambicap.likelihood import (
    Cloud,
    DualSilhouetteTerm,
    Observation,
    SilhouetteTerm,
    projected_mask,
)
from tests.test_likelihood import RIG, exact_silhouette, random_states, true_state

from ._common import median_ms, set_smoke, write_json


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--smoke", action="store_true", help="one repeat, 2 poses for the IoU")
    args = ap.parse_args(argv)
    if args.smoke:
        set_smoke()
    model = BodyModel()
    x = true_state(model)
    obs = Observation.from_silhouettes(RIG, [exact_silhouette(model, x, c) for c in RIG], n_foreground=300, seed=1)
    rng = np.random.default_rng(0)
    states = model.clip(x[None] + rng.normal(0, 0.08, (400, model.n_dof)))
    sil = SilhouetteTerm(model, n_points=300)
    dual = DualSilhouetteTerm(model, shape="hull")
    dual_cap = DualSilhouetteTerm(model, shape="capsule")
    cloud = Cloud(model, states)

    def total():
        c = Cloud(model, states)
        return sil.log_likelihood(c, obs) + dual.log_likelihood(c, obs)

    figures = {
        "particles": len(states),
        "cameras": len(RIG),
        "image": list(RIG[0].size),
        "n_p": len(sil.samples),
        "n_s": int(len(obs.foreground[0])),
        "ms": {
            "prepare_cloud_fk_segments": median_ms(lambda: Cloud(model, states)),
            "silhouette": median_ms(lambda: sil.log_likelihood(cloud, obs)),
            "dual_hull": median_ms(lambda: dual.log_likelihood(cloud, obs)),
            "dual_capsule": median_ms(lambda: dual_cap.log_likelihood(cloud, obs)),
            "silhouette_plus_dual_total": median_ms(total),
            "hull_mask_1of4_scale_one_particle_one_camera": median_ms(
                lambda: projected_mask(model, x, RIG[0], "hull", 4)
            ),
        },
    }
    ious: dict[str, list[float]] = {"hull": [], "capsule": [], "hull@4": []}
    for xs in random_states(model, 2 if args.smoke else 20, np.random.default_rng(7)):
        for cam in RIG:
            gt = exact_silhouette(model, xs, cam) > 0.5
            for shape in ("hull", "capsule"):
                pm = projected_mask(model, xs, cam, shape).astype(bool)
                ious[shape].append(float((gt & pm).sum() / (gt | pm).sum()))
            low = projected_mask(model, xs, cam, "hull", 4).astype(bool)
            up = np.kron(low, np.ones((4, 4), bool))
            ious["hull@4"].append(float((gt & up).sum() / (gt | up).sum()))
    figures["iou_vs_exact"] = {
        k: {"mean": float(np.mean(v)), "min": float(np.min(v)), "n": len(v)} for k, v in ious.items()
    }

    for k, v in figures["ms"].items():
        print(f"{k:48s} {v:8.2f} ms")
    for k, v in figures["iou_vs_exact"].items():
        print(f"IoU {k:10s} mean {v['mean']:.4f}  min {v['min']:.4f}  ({v['n']} views)")
    print("wrote", write_json("bench_likelihood", figures))


if __name__ == "__main__":
    main()

"""Compare the filters on synthetic scenes at the same likelihood budget per frame.

For each scene (``walk``, ``drink`` and ``pointing`` of :mod:`benchmarks.scenes`) and
each filter, track with ground-truth silhouettes and noisy ground-truth
head/hands (``ambicap.eval.GroundTruthCues``: 2 cm noise, 10 % of hands
missed), over several seeds, and report the MPJPE (mm, mean over the 17
keypoints; legs excluded for the upper model), its spread over the seeds, and
frames per second of the filter + likelihood + IK. Budget: 800 likelihood
evaluations per frame (hybrid N = 400 in two layers, ICONDENSATION and SIR
N = 800, annealed 5 layers x 160), the paper's equal-computation comparison.

Two recovery experiments follow on the first scene: (a) a wrong start (the
cloud initialised 1.5 m away and turned by 90 degrees), (b) 10 blank frames
(empty silhouettes, no head/hands) in the middle of the run; each reports after
how many frames the error is back under 100 mm (and under 1.5x the filter's
own error before the event, for filters that never reach 100 mm).

Rows: the four filters as the tracker builds them ("hybrid" with its default
layer 2, the covariance-scaled QMC move) and, with ``--filters``, hybrid
variants (``VARIANTS``, options of the filter's constructor given through
``TrackerConfig.filter_options``: "hyb-move" the default layer 2 at lambda = 1, others
its spread and layer sizes).

Run: .venv/bin/python -m benchmarks.compare_filters [--seeds 5] [--frames 60]
     [--filters icond,sir,apf,hybrid,hyb-move] [--no-recovery] [--name NAME]
     [--smoke] (1 seed, 4 frames, walk only, no recovery: checks that it runs)
Writes benchmarks/results/compare_filters.json and prints a table.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from ambicap import TrackerConfig
from ambicap.eval import GroundTruthCues, mpjpe
from ambicap.io.scene import load_scene
from ambicap.tracker import Tracker

from ._common import results_dir, write_json
from .scenes import SCENES, scene_paths

BUDGET = 800
FILTERS = {"hybrid": 400, "icond": 800, "sir": 800, "apf": 160}
# Hybrid-filter variants: row name -> (tracker filter, N, HybridFilter constructor options).
VARIANTS = {
    # Table 1 as printed: global N(mu, lambda Sigma) redraw, exact weights, layer 2 alone, plain weighted covariance.
    "hyb-table1": (
        "hybrid",
        400,
        {"layer2_proposal": "global", "pool_layers": False, "fit_min_ess": 0.0},
    ),
    # The previous default: Table 1 weights, layers pooled, tempered covariance fit.
    "hyb-exact": ("hybrid", 400, {"layer2_proposal": "global"}),
    # The default layer 2 (local QMC move, SMC-sampler weights) at lambda = 1.
    "hyb-move": ("hybrid", 400, {"lam": 1.0}),
    "hyb-move-.3": ("hybrid", 400, {"lam": 0.3}),
    "hyb-600+200-move": ("hybrid", 600, {"lam": 1.0, "n_layer2": 200}),
}


def track(scene, kind, filt, n, seed, frames, blank=(), wrong_start=False, overrides=None):
    gt = GroundTruthCues(scene, seed=seed)
    cfg = TrackerConfig(model=kind, filter=filt, particles=n, seed=seed, filter_options=dict(overrides or {}))
    tr = Tracker(scene.rig, scene.fps, cfg)
    if wrong_start:
        # A converged-looking cloud in the wrong place: the track must be
        # handed back to the cues (or found by the search) by itself.
        x0 = tr.prior_mean.copy()
        x0[:2] = gt.joints[0, 0, :2] + [1.5, 0.0]
        x0[3] += np.pi / 2
        tr.filter.reset(seed, initial_state=x0)
        tr.previous = x0
    errs = np.full(frames, np.nan)
    t0 = time.perf_counter()
    for i in range(frames):
        hide = i in blank
        st = tr.step(gt.silhouettes(i, blank=hide), [] if hide else gt.hypotheses(i))
        if st.joints is not None:
            errs[i] = 1e3 * mpjpe(st.joints, gt.joints[i], kind)
    return errs, frames / (time.perf_counter() - t0)


def frames_to_recover(errs, start, before):
    after = errs[start:]
    target = [100.0, 1.5 * before]
    out = []
    for thr in target:
        ok = np.flatnonzero(after < thr)
        out.append(int(ok[0]) if ok.size else None)
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--scenes", default=None, help="folder caching the generated scenes (default results/scenes)")
    ap.add_argument(
        "--filters", default=",".join(FILTERS), help=f"comma-separated rows among {', '.join([*FILTERS, *VARIANTS])}"
    )
    ap.add_argument("--name", default="compare_filters", help="results file name (benchmarks/results/NAME.json)")
    ap.add_argument("--no-recovery", action="store_true", help="skip the recovery experiments")
    ap.add_argument("--recovery-only", action="store_true", help="skip the accuracy table")
    ap.add_argument("--smoke", action="store_true", help="1 seed, 4 frames, walk only, no recovery")
    args = ap.parse_args(argv)
    if args.smoke:
        args.seeds, args.frames, args.no_recovery = 1, 4, True
    args.scenes = args.scenes or str(results_dir() / "scenes")
    table = {}
    for row in args.filters.split(","):
        if row in FILTERS:
            table[row] = (row, FILTERS[row], {})
        elif row in VARIANTS:
            table[row] = VARIANTS[row]
        else:
            ap.error(f"unknown filter row {row!r}")

    names = ["walk"] if args.smoke else ["walk", "drink", "pointing"]
    paths = scene_paths(names, args.frames, Path(args.scenes))
    figures = {
        "budget_evals_per_frame": BUDGET,
        "rows": {k: list(v) for k, v in table.items()},
        "seeds": args.seeds,
        "frames": args.frames,
        "scenes": {},
    }
    print(f"{'scene':18s} {'filter':16s} {'MPJPE mm':>10s} {'sd seeds':>9s} {'fps':>6s}")
    for name, scene_dir in list(paths.items()) if not args.recovery_only else list(paths.items())[:1]:
        kind = SCENES[name].model
        scene = load_scene(scene_dir)
        res = {}
        for row, (filt, n, over) in table.items() if not args.recovery_only else ():
            means, fps = [], []
            for seed in range(args.seeds):
                e, f = track(scene, kind, filt, n, seed, args.frames, overrides=over)
                means.append(float(np.nanmean(e[min(5, args.frames // 2) :])))  # past the first frames
                fps.append(f)
            res[row] = {
                "mpjpe_mm": float(np.mean(means)),
                "sd_over_seeds_mm": float(np.std(means)),
                "per_seed_mm": means,
                "fps": float(np.median(fps)),
            }
            print(f"{name:18s} {row:16s} {np.mean(means):10.1f} {np.std(means):9.1f} {np.median(fps):6.1f}")
        figures["scenes"][name] = {"clip": SCENES[name].clip, "model": kind, "filters": res}

    if args.no_recovery:
        print(f"wrote {write_json(args.name, figures)}")
        return
    # Recovery experiments on the first scene.
    name, scene_dir = next(iter(paths.items()))
    kind, scene = SCENES[name].model, load_scene(scene_dir)
    rec, curves = {}, {}
    blank = range(20, 30)
    print("\nrecovery (frames until MPJPE < 100 mm | < 1.5x own error), per seed:")
    for row, (filt, n, over) in table.items():
        ws, bl, cw, cb = [], [], [], []
        for seed in range(args.seeds):
            e, _ = track(scene, kind, filt, n, seed, args.frames, wrong_start=True, overrides=over)
            ws.append(frames_to_recover(e, 0, np.nanmean(e[40:])))
            cw.append(e)
            e, _ = track(scene, kind, filt, n, seed, args.frames, blank=blank, overrides=over)
            bl.append(frames_to_recover(e, 30, np.nanmean(e[10:20])))
            cb.append(e)
        curves[row] = (np.nanmean(cw, axis=0), np.nanmean(cb, axis=0))
        rec[row] = {"wrong_start": ws, "after_10_blank_frames": bl}
        print(f"  {row:16s} wrong start: {ws}   after 10 blank frames: {bl}")
    figures["recovery"] = {"scene": name, "blank_frames": [20, 29], **rec}
    path = write_json(args.name, figures)
    print(f"wrote {path}")
    print(f"wrote {plot_recovery(curves, blank, args.seeds, results_dir() / f'{args.name}_recovery.png')}")


def plot_recovery(curves: dict, blank, seeds: int, path: Path) -> Path:
    """MPJPE over frames (mean over seeds) for the wrong-start and blank-frames experiments."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for row, (wrong, blanked) in curves.items():
        axes[0].plot(wrong, label=row)
        axes[1].plot(blanked, label=row)
    axes[1].axvspan(blank.start, blank.stop - 1, color="0.85", label="blank frames")
    for ax, title in zip(axes, ("start 1.5 m away, turned 90 degrees", "10 blank frames (no silhouette, no blobs)")):
        ax.axhline(100, color="k", lw=0.8, ls="--")
        ax.set_title(title)
        ax.set_xlabel("frame (25 fps)")
        ax.set_yscale("log")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel(f"MPJPE, mm (mean of {seeds} seeds)")
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


if __name__ == "__main__":
    main()

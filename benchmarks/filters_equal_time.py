"""The filters at equal time per frame, with the refinement on and off, on the scenes of ``eval_accuracy`` (issue 9).

Fontmarty et al. (ICIP 2008, 4.1) compare filters "so that they all process
one frame within the same time". Each row here is a tracker configuration
(filter, particle count, options) whose particle count was chosen so that
its tracker time per frame (IK, likelihood, filter, refinement: the
``Tracker.step`` of a frame, not the cues) matches the default's,
ICONDENSATION with 400 particles; the benchmark measures that time in the
same run, so the table says whether the rows are really at equal time.

Each run is ``ambicap track`` (:func:`ambicap.app.track_files`, ``no_video``)
on the first ``--frames`` frames of a scene, in ``oracle`` mode (the ground-truth
silhouettes and head/hand centres with 2 cm of noise, the estimator alone) or
``cues`` mode (the image cues), body size estimated from the cues as by
default, ``--seeds`` seeds from ``--first-seed`` (0). Figures per row, scene and mode: the MPJPE
(mm) of the per-frame estimates before the end-of-run smoothing, mean over
frames, then mean and spread over the seeds; and the tracker's milliseconds
per frame, as this thread's CPU time (the machine is shared: wall time
varies by 2x with the other jobs) and as wall time (the run's stage timer:
``ik + filter + refine + estimate``). The runs loop seeds outermost and
rows innermost, so that a change of machine load falls on every row alike.

Rows (``ROWS``; ``--rows`` picks some): ``icond`` (the default), ``hybrid``
(the two-layer filter with its default layer 2, the covariance-scaled QMC
move), ``hyb-table1`` (Table 1 as printed: N(mu, lambda Sigma) redraw, exact
weights, layer 2 alone), ``apf`` (annealed, 3 layers), ``hyb-global``
(Table 1's proposal and weights, layers pooled), and
the same filters at the budget of the default in likelihood evaluations
(``*-800``). ``--refine on,off`` runs
each row with and without the local refinement.

Run: .venv/bin/python -m benchmarks.filters_equal_time [--rows icond,hybrid,...] [--scenes walk,...]
     [--modes oracle] [--seeds 3] [--first-seed 0] [--frames 60] [--refine on,off] [--scene-dir DIR] [--name NAME]
     [--smoke] (4 frames of the walk, one seed, two rows: checks that it runs)
Writes <results>/<name>.json and prints a table.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from ambicap import TrackerConfig
from ambicap.eval import keypoint_errors
from ambicap.tracker import tracker as tracker_module

from ._common import ORACLE_NOISE_M, results_dir, set_smoke, track_scene, write_json
from .eval_accuracy import INDEPENDENT_SCENES, OWN_SCENES, RawJoints, scene_dirs

#: row name -> TrackerConfig fields (particle counts chosen for equal time with ``icond``, see the module doc)
ROWS: dict[str, dict] = {
    "icond": {"filter": "icond", "particles": 400},
    "hybrid": {"filter": "hybrid", "particles": 200},
    "hyb-table1": {
        "filter": "hybrid",
        "particles": 200,
        "filter_options": {
            "layer2_proposal": "global",
            "pool_layers": False,
            "fit_min_ess": 0.0,
        },
    },
    "apf": {"filter": "apf", "particles": 130, "apf_layers": 3},
    # layer 2 drawn from N(mu, lambda Sigma) (Table 1's proposal and weights) with the layers pooled
    "hyb-global": {"filter": "hybrid", "particles": 200, "filter_options": {"layer2_proposal": "global"}},
    # the same filters at the default's likelihood budget (twice its time for the hybrid filter)
    "hybrid-800": {"filter": "hybrid", "particles": 400},
    "apf-800": {"filter": "apf", "particles": 160, "apf_layers": 5},
}


class _StepClock:
    """CPU time (this thread) spent in ``Tracker.step``, by wrapping the method for the duration of a run."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self.steps = 0

    def __enter__(self):
        original = tracker_module.Tracker.step
        self._original = original

        def step(tracker, *args, **kwargs):
            t0 = time.thread_time()
            try:
                return original(tracker, *args, **kwargs)
            finally:
                self.seconds += time.thread_time() - t0
                self.steps += 1

        tracker_module.Tracker.step = step  # type: ignore[method-assign]
        return self

    def __exit__(self, *exc) -> None:
        tracker_module.Tracker.step = self._original  # type: ignore[method-assign]


def run_one(scene_dir: Path, mode: str, frames: int, seed: int, fields: dict) -> dict:
    """One tracking run: raw MPJPE (mm), tracker CPU and wall ms per frame, re-initialised frames."""
    cfg = TrackerConfig(seed=seed, **fields)
    raw = RawJoints()
    with _StepClock() as clock:
        res = track_scene(scene_dir, cfg, frames, mode, collect=[raw], smooth=False)
    summary, kind, gt, index = res.summary, res.kind, res.gt, res.gt_index
    keep = [i for i, f in enumerate(raw.frames) if int(f) in index]
    est = np.array(raw.joints)[keep]
    truth = gt[[index[int(raw.frames[i])] for i in keep]]
    err = 1e3 * keypoint_errors(est, truth, kind)
    per_frame = np.nanmean(np.where(np.isfinite(err), err, np.nan), axis=1) if len(err) else np.array([])
    tracked = np.isfinite(per_frame)
    wall = sum(summary.stage_ms.get(k, 0.0) for k in ("ik", "filter", "refine", "estimate"))
    return {
        "mpjpe_mm": float(per_frame[tracked].mean()) if tracked.any() else None,
        "cpu_ms": 1e3 * clock.seconds / max(1, clock.steps),
        "wall_ms": float(wall),
        "stage_ms": dict(summary.stage_ms),
    }


def _summary(runs: list[dict]) -> dict:
    mp = [r["mpjpe_mm"] for r in runs if r["mpjpe_mm"] is not None]
    return {
        "mpjpe_mm": float(np.mean(mp)) if mp else None,
        "sd_over_seeds_mm": float(np.std(mp)) if mp else None,
        "per_seed_mm": mp,
        "cpu_ms": float(np.median([r["cpu_ms"] for r in runs])),
        "wall_ms": float(np.median([r["wall_ms"] for r in runs])),
    }


def table(results: dict) -> str:
    """Markdown: one line per row and refinement, a column per scene and mode, then the mean and the time."""
    columns = sorted({(s, m) for cells in results.values() for (s, m) in cells["scenes"]})
    head = " | ".join(f"{s} {m}" for s, m in columns)
    lines = [f"| row | {head} | mean | tracker ms (CPU) | tracker ms (wall) |", "|---" * (len(columns) + 4) + "|"]
    for row, cells in results.items():
        vals = [cells["scenes"].get(c, {}).get("mpjpe_mm") for c in columns]
        means = [v for v in vals if v is not None]
        cpu = np.median([cells["scenes"][c]["cpu_ms"] for c in columns if c in cells["scenes"]])
        wall = np.median([cells["scenes"][c]["wall_ms"] for c in columns if c in cells["scenes"]])
        lines.append(
            f"| {row} | "
            + " | ".join("-" if v is None else f"{v:.0f}" for v in vals)
            + f" | {np.mean(means):.1f} | {cpu:.1f} | {wall:.1f} |"
        )
    return "\n".join(lines)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", default="icond,hybrid,hyb-table1,apf", help=f"comma list among {', '.join(ROWS)}")
    ap.add_argument("--scenes", default=",".join([*INDEPENDENT_SCENES, *OWN_SCENES]), help="comma list of scenes")
    ap.add_argument("--modes", default="oracle", help="comma list of oracle, cues")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--first-seed", type=int, default=0, help="seeds first-seed .. first-seed + seeds - 1")
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--refine", default="on,off", help="comma list of on, off")
    ap.add_argument(
        "--particles", action="append", default=[], metavar="ROW=N", help="another particle count for a row"
    )
    ap.add_argument("--scene-dir", type=Path, default=None, help="cache of our scenes (as eval_accuracy's)")
    ap.add_argument("--name", default="filters_equal_time")
    ap.add_argument("--smoke", action="store_true", help="4 frames of the walk, 1 seed, icond and hybrid, refine on")
    args = ap.parse_args(argv)
    rows = [r for r in args.rows.split(",") if r]
    unknown = [r for r in rows if r not in ROWS]
    if unknown:
        ap.error(f"--rows: unknown {', '.join(unknown)}; choose among {', '.join(ROWS)}")
    fields = {r: dict(ROWS[r]) for r in rows}
    for kv in args.particles:
        r, _, n = kv.partition("=")
        if r not in fields or not n.isdigit():
            ap.error(f"--particles {kv!r}: expected ROW=N with ROW among {', '.join(rows)}")
        fields[r]["particles"] = int(n)
    refine = [s for s in args.refine.split(",") if s]
    if any(s not in ("on", "off") for s in refine):
        ap.error("--refine: comma list of on, off")
    modes = [m for m in args.modes.split(",") if m]
    if any(m not in ("oracle", "cues") for m in modes):
        ap.error("--modes: choose from oracle, cues")
    names = [s for s in args.scenes.split(",") if s]
    frames, seeds = args.frames, args.seeds
    if args.smoke:
        set_smoke(True)
        frames, seeds, names, refine = 4, 1, ["walk"], ["on"]
        fields = {r: fields[r] for r in list(fields)[:2]}
    dirs = scene_dirs(names, frames, args.scene_dir or results_dir() / "scenes_accuracy")
    variants = {f"{r} refine {s}": {**f, "refine": s == "on"} for s in refine for r, f in fields.items()}
    runs: dict = {v: {} for v in variants}
    for f in variants.values():  # warm-up: numba's cache and the imports, outside the measured runs
        run_one(next(iter(dirs.values())), modes[0], min(frames, 3), 0, f)
    for seed in range(args.first_seed, args.first_seed + seeds):
        for scene, path in dirs.items():
            for mode in modes:
                for v, f in variants.items():
                    r = run_one(path, mode, frames, seed, f)
                    runs[v].setdefault((scene, mode), []).append(r)
                    print(
                        f"seed {seed} {scene:10s} {mode:6s} {v:28s} MPJPE {r['mpjpe_mm'] or float('nan'):6.1f} mm  "
                        f"tracker {r['cpu_ms']:5.1f} ms CPU, {r['wall_ms']:5.1f} ms wall",
                        flush=True,
                    )
    results = {v: {"fields": variants[v], "scenes": {k: _summary(rs) for k, rs in runs[v].items()}} for v in variants}
    print(table(results))
    figures = {
        "frames": frames,
        "seeds": seeds,
        "oracle_noise_m": ORACLE_NOISE_M,
        "rows": {
            v: {"fields": r["fields"], "scenes": {f"{s} {m}": c for (s, m), c in r["scenes"].items()}}
            for v, r in results.items()
        },
    }
    print(f"wrote {write_json(args.name, figures)}")
    return results


if __name__ == "__main__":
    main()

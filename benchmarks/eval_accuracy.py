"""Pose accuracy of ``ambicap track`` per scene, variant and seed, against the scenes' ground truth.

Scenes (:mod:`benchmarks.scenes`, ``--scenes``): by default the two of the independent renderer
(``jumpturn2``, ``pointing3``; skipped when absent) and the six of ours (``walk``, ``drink``,
``reach``, ``dance``, ``bend``, ``squat``: 30 fps, 640x480, cached in ``<results>/scenes/`` or
``--scene-dir``); any scene of the registry can be named (``pointing``: the upper-body model).

Variants (:class:`benchmarks.runner.Variant`): one per cue mode of ``--modes`` (``oracle``: the
ground-truth silhouettes and head/hand centres with 2 cm of noise, the estimator alone; ``paper``,
``learned``, ``both``: the image cue front end as ``ambicap track --cues MODE`` runs it), each with
the default tracker, or, with ``--variants``, with each of the named rows of :data:`VARIANTS`
(``ROW+ROW``: both rows' fields, e.g. ``hybrid+norefine``), the variant then named ``MODE ROW``.
``--set``, ``--cue-set`` and ``--refine-set`` override :class:`~ambicap.TrackerConfig`,
:class:`~ambicap.cues.CueConfig` (dotted keys for nested fields) and
:class:`~ambicap.refine.RefineConfig` fields of every variant.

The filter rows are at equal tracker time per frame with the default, ICONDENSATION with 400
particles (Fontmarty et al., ICIP 2008, 4.1 compare filters "so that they all process one frame
within the same time"); ``timings.tracker_cpu_ms`` (this thread's CPU time in the tracker's step,
``TrackStep.cpu_ms``) and ``timings.tracker_wall_ms`` say whether they really are; the ``-800``
rows are at the default's budget of likelihood evaluations.

Each run is :func:`benchmarks.runner.track` (``ambicap.app.track_files`` with ``no_video``) on
the first ``--frames`` frames with seeds ``--seed`` .. ``--seed + --seeds - 1``; the figures are
:func:`benchmarks.runner.figures`': MPJPE (mm; per frame the mean over the 17 keypoints, legs
excluded for the upper model; mean and median over frames, per frame and per joint) of the written
joints (smoothed unless ``--no-smooth``; ``--smooth-cutoff HZ``) and, as ``raw_*``, of the per-frame
estimates, the fractions of frames facing backwards and with the hands exchanged, the joint angles'
mean absolute error, jitter, the tracked height's error, the confidence's AUROC against a raw MPJPE
above 100 mm (pooled over scenes in ``confidence_auroc_pooled``) and the timings. ``smoothing_variants``:
offline smoothings of the same raw states (:data:`SMOOTHING`).

Detections (``--detector``): ``mediapipe`` (default; MediaPipe Pose, the ``learned`` extra) or
``synthetic`` (:mod:`benchmarks.detections`: the ground truth projected with ``--noise-px`` noise,
``--swap-rate`` whole-camera left/right swaps, ``--wild-rate`` wild keypoints) for the ``learned``
and ``both`` modes; ``--baselines dlt,robust`` adds the model-free triangulations of the same
detections.

Run: .venv/bin/python -m benchmarks.eval_accuracy [--frames 90] [--modes oracle,paper,learned,both]
     [--variants default,hybrid,apf,norefine,...] [--scenes walk,drink,...] [--seed 0] [--seeds 1]
     [--scene-dir DIR] [--name eval_accuracy] [--set KEY=VALUE] [--cue-set KEY=VALUE] [--refine-set KEY=VALUE]
     [--no-smooth] [--smooth-cutoff HZ] [--detector mediapipe|synthetic [--noise-px 3] [--swap-rate 0.2]
     [--wild-rate 0.03]] [--baselines dlt,robust] [--smoke] (4 frames of the walk: checks that it runs)
Writes <results>/<name>.json and prints a table per scene and per joint.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ambicap.body import KEYPOINTS
from ambicap.body.angles import ANGLES

from . import runner
from ._common import results_dir, set_smoke, write_json
from .runner import BAD_MM, MODES, ORACLE_NOISE_M, Variant, cue_config, parse_overrides
from .scenes import DEFAULT_TRACKING, SCENES, check_names, scene_paths

__all__ = ["MODES", "SMOOTHING", "VARIANTS", "cue_config", "main"]

FRAMES = 90

#: named tracker rows: name -> TrackerConfig fields (the filter rows' particle counts for equal time with icond)
VARIANTS: dict[str, dict] = {
    "default": {},
    "icond": {"filter": "icond", "particles": 400},
    "hybrid": {"filter": "hybrid", "particles": 200},
    "apf": {"filter": "apf", "particles": 130, "apf_layers": 3},
    # layer 2 drawn from N(mu, lambda Sigma) (Table 1's proposal) with the layers pooled
    "hyb-global": {"filter": "hybrid", "particles": 200, "filter_options": {"layer2_proposal": "global"}},
    # the same filters at the default's likelihood budget (twice its time for the hybrid filter)
    "hybrid-800": {"filter": "hybrid", "particles": 400},
    "apf-800": {"filter": "apf", "particles": 160, "apf_layers": 5},
    # the filter's estimate alone, without the local refinement (docs/decisions/refinement.md)
    "norefine": {"refine": False},
    # the refinement without its many-start searches of the torso pitch and the limbs (ambicap track --no-search)
    "nosearch": {"refine_options": {"torso_search": False, "limb_search": False}},
}

#: offline smoothings of the raw states, measured from the same run: name -> (cutoff Hz, the
#: displacement (m) above which a re-initialisation splits the trajectory: 0 at every one, inf at none)
SMOOTHING = {
    "6hz_split_all": (6.0, 0.0),
    "6hz_split_none": (6.0, np.inf),
    "4hz": (4.0, 0.2),
    "6hz": (6.0, 0.2),
    "8hz": (8.0, 0.2),
}


def row_fields(name: str) -> dict:
    """The TrackerConfig fields of a ``--variants`` entry (``ROW`` or ``ROW+ROW+...``); SystemExit if unknown."""
    fields: dict = {}
    for part in name.split("+"):
        if part not in VARIANTS:
            raise SystemExit(f"--variants: unknown {part!r}; choose from {', '.join(VARIANTS)}")
        fields.update(VARIANTS[part])
    return fields


def make_variants(modes, rows, tracker: dict, cue: dict, refine: dict, smooth: bool, cutoff: float) -> list[Variant]:
    """One :class:`~benchmarks.runner.Variant` per mode and row; the ``default`` row is named after its mode."""
    out = []
    for row in rows:
        fields = row_fields(row)
        for mode in modes:
            out.append(
                Variant(
                    mode if row == "default" else f"{mode} {row}",
                    mode,
                    {**fields, **tracker},
                    dict(cue),
                    dict(refine),
                    smooth,
                    cutoff,
                )
            )
    return out


def smoothing_figures(run: runner.Run) -> dict:
    """MPJPE and jitter of the raw states smoothed as each of :data:`SMOOTHING` says (joints by the final model)."""
    from ambicap.filters.smoothing import ButterworthSmoother, jump_breaks, smooth_states

    rec = run.recorder
    model = rec.model
    out = {}
    for name, (cutoff, jump_m) in SMOOTHING.items():
        smoothed = smooth_states(
            rec.states,
            rec.fps,
            ButterworthSmoother(cutoff_hz=cutoff),
            circular=model.is_circular,
            breaks=jump_breaks(np.array(rec.joints), np.array(rec.reinit), jump_m),
            clip=model.clip,
        )
        joints = np.array([np.full((len(KEYPOINTS), 3), np.nan) if x is None else model.joints(x)[0] for x in smoothed])
        f = runner.pose_figures(rec.frames, joints, run.gt_index, run.gt, run.kind)
        out[name] = {"mpjpe_mean_mm": f["mpjpe_mean_mm"], "jitter_mm_f2": f["jitter_mm_f2"]}
    return out


def measure(run: runner.Run) -> dict:
    """:func:`benchmarks.runner.figures` and :func:`smoothing_figures` of one run."""
    return {**runner.figures(run), "smoothing_variants": smoothing_figures(run)}


def _cell(v, fmt="{:.0f}") -> str:
    return "-" if v is None or (isinstance(v, float) and not np.isfinite(v)) else fmt.format(v)


def tables(results: dict) -> str:
    """The per-scene and per-joint tables (Markdown) of ``results`` (scene -> variant -> figures)."""
    lines = [
        "| scene | variant | MPJPE mean (mm) | median (mm) | raw MPJPE (mm) | backwards | hands exchanged "
        "| height error (mm) | jitter (mm/f^2) | raw jitter | truth jitter | fps | tracker ms (CPU) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for scene, variants in results.items():
        for name, r in variants.items():
            lines.append(
                f"| {scene} | {name} | {_cell(r['mpjpe_mean_mm'])} | {_cell(r['mpjpe_median_mm'])} | "
                f"{_cell(r.get('raw_mpjpe_mean_mm'))} | "
                f"{_cell(100 * r['backwards_fraction'], '{:.0f} %')} | "
                f"{_cell(100 * r['exchanged_fraction'], '{:.0f} %')} | "
                f"{_cell(r['height_error_mm'], '{:+.0f}')} | {_cell(r.get('jitter_mm_f2'), '{:.1f}')} | "
                f"{_cell(r.get('raw_jitter_mm_f2'), '{:.1f}')} | {_cell(r.get('truth_jitter_mm_f2'), '{:.1f}')} | "
                f"{r['fps']:.1f} | {_cell(r['timings']['tracker_cpu_ms'], '{:.1f}')} |"
            )
    lines += ["", "| scene | variant | re-inits | " + " | ".join(f"{v} MPJPE, jitter" for v in SMOOTHING) + " |"]
    lines.append("|---|---|---|" + "---|" * len(SMOOTHING))
    for scene, variants in results.items():
        for name, r in variants.items():
            sv = r["smoothing_variants"]
            cells = [f"{_cell(sv[v]['mpjpe_mean_mm'])}, {_cell(sv[v]['jitter_mm_f2'], '{:.1f}')}" for v in SMOOTHING]
            lines.append(f"| {scene} | {name} | {r['reinitialised_frames']} | " + " | ".join(cells) + " |")
    columns = [(s, m) for s, variants in results.items() for m in variants]
    lines += ["", "| joint (mm) | " + " | ".join(f"{s} {m}" for s, m in columns) + " |"]
    lines.append("|---|" + "---|" * len(columns))
    for k in KEYPOINTS:
        lines.append(f"| {k} | " + " | ".join(_cell(results[s][m]["per_joint_mm"][k]) for s, m in columns) + " |")
    lines += ["", "| angle MAE (deg) | " + " | ".join(f"{s} {m}" for s, m in columns) + " |"]
    lines.append("|---|" + "---|" * len(columns))
    for a in ANGLES:
        cells = [_cell(results[s][m]["angle_mae_deg"][a], "{:.1f}") for s, m in columns]
        lines.append(f"| {a} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def auroc_table(results: dict, pooled: dict) -> str:
    """The confidence's AUROC against MPJPE > 100 mm (Markdown): per scene and variant, then pooled."""
    names = list(dict.fromkeys(v for r in results.values() for v in r))
    lines = ["| scene | " + " | ".join(f"{m} AUROC (frames > 100 mm / all)" for m in names) + " |"]
    lines.append("|---|" + "---|" * len(names))

    def cell(c):
        return f"{_cell(c['auroc'], '{:.3f}')} ({c['bad_frames']}/{c['frames']})" if c else "-"

    for scene, r in results.items():
        lines.append(f"| {scene} | " + " | ".join(cell(r[m]["confidence"] if m in r else None) for m in names) + " |")
    for name, p in pooled.items():
        lines.append(f"| pooled: {name} | " + " | ".join(cell(p.get(m)) for m in names) + " |")
    return "\n".join(lines)


def _report(run: runner.Run, r: dict) -> None:
    print(
        f"{run.scene:10s} {run.variant.name:14s} seed {run.seed} MPJPE {_cell(r['mpjpe_mean_mm'])} mm "
        f"(raw {_cell(r['raw_mpjpe_mean_mm'])}), jitter {_cell(r['jitter_mm_f2'], '{:.1f}')} "
        f"(raw {_cell(r['raw_jitter_mm_f2'], '{:.1f}')}) mm/f^2, {r['fps']:.1f} fps, tracker "
        f"{_cell(r['timings']['tracker_cpu_ms'], '{:.1f}')} ms CPU, confidence AUROC "
        f"{_cell(r['confidence']['auroc'], '{:.3f}')} ({r['confidence']['bad_frames']} of "
        f"{r['confidence']['frames']} frames over {BAD_MM:.0f} mm)",
        flush=True,
    )


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=FRAMES, help=f"frames per scene (default {FRAMES})")
    ap.add_argument("--modes", default=",".join(MODES), help="comma list of oracle, paper, learned, both")
    ap.add_argument("--variants", default="default", help=f"comma list of rows among {', '.join(VARIANTS)} (ROW+ROW)")
    ap.add_argument("--scenes", default=",".join(DEFAULT_TRACKING), help="comma list of scenes (benchmarks.scenes)")
    ap.add_argument("--seed", type=int, default=0, help="the first seed")
    ap.add_argument("--seeds", type=int, default=1, help="seeds per scene and variant (default 1)")
    ap.add_argument("--scene-dir", type=Path, default=None, help="cache of our scenes (default <results>/scenes)")
    ap.add_argument("--name", default="eval_accuracy")
    ap.add_argument("--smoke", action="store_true", help="4 frames of the walk")
    ap.add_argument("--no-smooth", action="store_true", help="leave the outputs raw (the raw_* figures still come)")
    ap.add_argument("--smooth-cutoff", type=float, default=6.0, metavar="HZ", help="smoothing cutoff (default 6)")
    for opt, what in (("--set", "TrackerConfig"), ("--cue-set", "CueConfig"), ("--refine-set", "RefineConfig")):
        ap.add_argument(opt, action="append", default=[], metavar="KEY=VALUE", help=f"{what} override, VALUE as JSON")
    ap.add_argument("--detector", choices=("mediapipe", "synthetic"), default="mediapipe")
    ap.add_argument("--noise-px", type=float, default=3.0, help="synthetic detections' noise (px)")
    ap.add_argument("--swap-rate", type=float, default=0.2, help="synthetic detections' left/right swaps per camera")
    ap.add_argument("--wild-rate", type=float, default=0.03, help="synthetic detections' wild keypoints")
    ap.add_argument("--baselines", default="", help="comma list of dlt, robust (model-free triangulations)")
    args = ap.parse_args(argv)
    tracker, cue, refine = (
        parse_overrides(args.set, "--set"),
        parse_overrides(args.cue_set, "--cue-set"),
        parse_overrides(args.refine_set, "--refine-set"),
    )
    if cue:
        cue_config(cue)  # a wrong key fails here, before any tracking
    modes = ["paper" if m == "cues" else m for m in args.modes.split(",") if m]
    if any(m not in MODES for m in modes):
        ap.error(f"--modes: choose from {', '.join(MODES)}")
    rows = [r for r in args.variants.split(",") if r]
    for r in rows:
        row_fields(r)
    from .detections import BASELINES

    baselines = [b for b in args.baselines.split(",") if b]
    if any(b not in BASELINES for b in baselines):
        ap.error(f"--baselines: choose from {', '.join(BASELINES)}")
    if args.seeds < 1:
        ap.error("--seeds: at least 1")
    names = check_names(args.scenes)
    frames = args.frames
    if args.smoke:
        set_smoke(True)
        frames, names = 4, ["walk"]
    variants = make_variants(modes, rows, tracker, cue, refine, not args.no_smooth, args.smooth_cutoff)
    cache = args.scene_dir or results_dir() / "scenes"
    seeds = list(range(args.seed, args.seed + args.seeds))
    detections = _Detections(args) if args.detector == "synthetic" else None
    per_seed = runner.run_all(
        names,
        variants,
        frames,
        seeds,
        cache,
        measure=measure,
        report=_report,
        options_for=detections.options if detections else None,
    )
    if len(seeds) == 1:
        results = {s: {v: r[seeds[0]] for v, r in vs.items()} for s, vs in per_seed.items()}
        flat = results
    else:  # per variant: the mean over seeds, and every seed's figures
        results = {
            s: {v: {**runner.over_seeds(r), "seeds": {str(k): x for k, x in r.items()}} for v, r in vs.items()}
            for s, vs in per_seed.items()
        }
        flat = {f"{s} seed {k}": {v: r[k] for v, r in vs.items()} for s, vs in per_seed.items() for k in seeds}
    own = [s for s in flat if SCENES[s.split(" seed ")[0]].group != "independent"]
    pooled = {
        "all": runner.pooled_auroc(flat),
        "own": runner.pooled_auroc(flat, own),
        "independent": runner.pooled_auroc(flat, [s for s in flat if s not in own]),
    }
    print(tables(flat))
    print(auroc_table(flat, pooled))
    base = {}
    for name, path in scene_paths(list(per_seed), frames, cache).items() if baselines else ():
        base[name] = {b: detections_baseline(path, b, frames, detections) for b in baselines}
        for b, r in base[name].items():
            print(f"{name:10s} {b:8s} MPJPE {_cell(r['mpjpe_mean_mm'])} mm, {r['ms_per_frame']:.0f} ms/frame")
    figures = {
        "frames": frames,
        "seed": args.seed,
        "seeds": seeds,
        "overrides": tracker,
        "cue_overrides": cue,
        "refine_overrides": refine,
        "variants": {v.name: {"mode": v.mode, "tracker": v.tracker} for v in variants},
        "detector": args.detector,
        "oracle_noise_m": ORACLE_NOISE_M,
        "smooth": not args.no_smooth,
        "smooth_cutoff_hz": args.smooth_cutoff,
        "scenes": results,
        "confidence_auroc_pooled": pooled,
    }
    if args.detector == "synthetic":
        figures["synthetic_detections"] = {k: getattr(args, k) for k in ("noise_px", "swap_rate", "wild_rate")}
    if base:
        figures["baselines"] = base
    write_json(args.name, figures)
    return results


class _Detections:
    """The synthetic detectors of each scene (built once), as :func:`ambicap.app.track`'s ``detector``."""

    def __init__(self, args) -> None:
        from .detections import Noise

        self.noise = Noise(args.noise_px, args.swap_rate, args.wild_rate, args.seed)
        self._made: dict = {}

    def of(self, scene_dir: Path):
        from ambicap.io.scene import read_joints_csv

        from .detections import SyntheticDetectors

        if scene_dir not in self._made:
            gf, _, gt = read_joints_csv(scene_dir / "groundtruth" / "joints.csv")
            index = {int(f): i for i, f in enumerate(gf)}
            self._made[scene_dir] = SyntheticDetectors(scene_dir, gt, index, self.noise)
        return self._made[scene_dir]

    def options(self, scene: str, scene_dir: Path, variant: Variant) -> dict:
        return {"detector": self.of(scene_dir).all()} if variant.mode in ("learned", "both") else {}


def detections_baseline(scene_dir: Path, baseline: str, frames: int, detections: _Detections | None) -> dict:
    """A model-free baseline (:func:`benchmarks.detections.triangulate`) on the scene's detections."""
    from ambicap.io.scene import read_joints_csv

    from .detections import triangulate

    gf, _, gt = read_joints_csv(scene_dir / "groundtruth" / "joints.csv")
    index = {int(f): i for i, f in enumerate(gf)}
    synth = detections.of(scene_dir) if detections else None
    return triangulate(scene_dir, baseline, frames, gt, index, synth)


if __name__ == "__main__":
    main()

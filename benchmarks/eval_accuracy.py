"""Pose accuracy of ``ambicap track`` per scene and per joint, with the image cues and with oracle cues (issue 9).

Scenes:

* the two scenes of another renderer in ``../shared/data/synthetic_independent/``
  (``jumpturn2``, ``pointing3``; skipped when absent), tracked on their own
  videos, backgrounds and ground truth;
* six of ours made with :func:`ambicap.synth.recipes.scene_from_mocap` at
  30 fps and 640x480, cached in ``<results>/scenes_accuracy/`` so that reruns
  skip rendering (the clips are from ``../shared/data/mocap``; without them
  the shipped walk drives every scene):

  ======== ===================================== ========= ======= =================
  scene    clip                                  subject   cameras other
  ======== ===================================== ========= ======= =================
  walk     shipped ``cmu_07_03_walk_daz.bvh``    short     2
  drink    ``cmu_62_12_drink_daz.bvh``           tall      3       skin distractors
  reach    ``cmu_02_06_bend_scoop_lift_arm``     child     2
  dance    ``cmu_05_14_dance_daz.bvh``           stocky    3
  bend     ``cmu_02_06_bend_scoop_lift_arm``     default   2       from 0.5 s
  squat    ``cmu_02_06_bend_scoop_lift_arm``     slim      2       from 3.2 s
  ======== ===================================== ========= ======= =================

Modes: ``paper``, ``learned`` and ``both`` (the image cue front end, as ``ambicap track
--cues MODE`` runs: ``both`` is the default wherever MediaPipe is installed; ``learned`` and
``both`` run real MediaPipe detections; ``cues`` is read as ``paper``) and
``oracle`` (``ambicap track --oracle SCENE/groundtruth --oracle-noise 0.02``:
the ground-truth silhouettes and head/hand centres with 2 cm of noise, which
measures the estimator alone). Each run is
:func:`ambicap.app.track_files` with ``no_video=True`` on the first
``--frames`` frames, the default tracker settings and ``--seed``.

Figures per scene and mode: MPJPE (mm; per frame the mean over the 17
keypoints, legs excluded for the upper model; mean and median over frames),
the mean error per keypoint (mm), the fraction of frames whose torso yaw is
more than 90 degrees off the truth's and of frames with the hands exchanged
(:mod:`ambicap.eval.metrics`, 5 cm margin), the mean absolute error of each joint angle of
:mod:`ambicap.body.angles` against the truth's angles (degrees, ``angle_mae_deg``), the height of the tracked body
(``run.json``'s model dimensions) minus the subject's (``scene.json``'s
``subject_height_m``, when the scene has one), mm, the jitter of the hands and
ankles (mean frame-to-frame acceleration, mm/frame^2, :func:`ambicap.eval.jitter`;
the truth's own in ``truth_jitter_mm_f2``), and frames per second.

Raw and smoothed: ``track_files`` smooths the outputs of a file run by default
(:mod:`ambicap.app.smoothing`); the figures above are of what it writes
(smoothed unless ``--no-smooth``), and the ``raw_*`` figures of the per-frame
estimates before smoothing (recorded by a collector during the same run).
``--smooth-cutoff HZ`` sets the cutoff.

Confidence (:mod:`ambicap.tracker.confidence`): per scene and mode ``confidence`` holds the AUROC of
the per-frame confidence against a raw per-frame MPJPE above 100 mm (:func:`ambicap.eval.auroc`: the
probability that a frame at or under 100 mm scores higher than one above; NaN when the run has frames
of one kind only), the counts of frames above 100 mm and of frames flagged unreliable, and per frame
the raw MPJPE, the confidence and its evidence; ``confidence_auroc_pooled`` the AUROC over the frames
of all scenes, of ours and of the independent renderer's, pooled per mode. The modes ``learned``
and ``both`` run real MediaPipe detections.

Run: .venv/bin/python -m benchmarks.eval_accuracy [--frames 90] [--modes oracle,paper,learned,both]
     [--scenes walk,drink,...] [--seed 0] [--scene-dir DIR] [--name eval_accuracy]
     [--set KEY=VALUE] [--cue-set KEY=VALUE] [--no-smooth] [--smooth-cutoff HZ]
     [--smoke] (4 frames of the walk: checks that it runs)
Writes <results>/<name>.json and prints a table per scene and per joint.
"""

from __future__ import annotations

import argparse
import json
import warnings
from pathlib import Path

import numpy as np

from ambicap.body import KEYPOINTS, BodyDimensions
from ambicap.body.angles import ANGLES, joint_angles
from ambicap.eval import auroc, backwards_fraction, exchanged_fraction, jitter, keypoint_errors
from ambicap.mocap import default_motion_path

from ._common import ORACLE_NOISE_M, SHARED_MOCAP, mocap_scene, results_dir, set_smoke, track_scene, write_json

INDEPENDENT = SHARED_MOCAP.parent / "synthetic_independent"
FRAMES = 90
#: "oracle" (the estimator alone) and the cue modes of ``ambicap track --cues``; "cues" is read as "paper"
MODES = ("oracle", "paper", "learned", "both")
SCENE_FPS = 30.0

#: Our scenes: name -> (clip file in the shared mocap folder, start in s, SceneConfig fields).
OWN_SCENES: dict[str, tuple[str | None, float, dict]] = {
    "walk": (None, 0.0, {"subject": "short", "n_cameras": 2}),
    "drink": ("cmu_62_12_drink_daz.bvh", 2.0, {"subject": "tall", "n_cameras": 3, "skin_distractors": True}),
    "reach": ("cmu_02_06_bend_scoop_lift_arm_ccrig.bvh", 1.0, {"subject": "child", "n_cameras": 2}),
    "dance": ("cmu_05_14_dance_daz.bvh", 1.0, {"subject": "stocky", "n_cameras": 3, "seed": 2}),
    # An adult bending over to the floor from standing (torso pitched to 84 degrees, head at 0.74 m) and rising.
    "bend": ("cmu_02_06_bend_scoop_lift_arm_ccrig.bvh", 0.5, {"subject": "default", "n_cameras": 2, "seed": 3}),
    # The clip's deepest crouch (knees flexed to 120 degrees, pelvis at 0.53 m, torso at 73 degrees): none of the
    # shared clips squats or kneels upright (moving_stool stoops with the knees under 70 degrees).
    "squat": ("cmu_02_06_bend_scoop_lift_arm_ccrig.bvh", 3.2, {"subject": "slim", "n_cameras": 2, "seed": 4}),
}
INDEPENDENT_SCENES = ("jumpturn2", "pointing3")


def scene_dirs(names, frames: int, cache: Path) -> dict[str, Path]:
    """Scene name -> folder, rendering (once) those of ours; independent scenes only when present."""
    out = {}
    for name in names:
        if name in INDEPENDENT_SCENES:
            if (INDEPENDENT / name / "calibration.toml").exists():
                out[name] = INDEPENDENT / name
            continue
        clip_name, start, config = OWN_SCENES[name]
        clip = SHARED_MOCAP / clip_name if clip_name else None
        if clip is None or not clip.exists():
            clip, start = default_motion_path(), 0.0
        out[name] = mocap_scene(clip, "full", frames, cache / name, start, fps=SCENE_FPS, size=(640, 480), **config)
    return out


def subject_height(scene_dir: Path) -> float | None:
    """The rendered subject's height (m) from ``scene.json``, or None."""
    meta = scene_dir / "scene.json"
    if not meta.exists():
        return None
    h = json.loads(meta.read_text()).get("subject_height_m")
    return float(h) if h is not None else None


#: offline smoothing variants of the raw states, measured from the same run: name -> (cutoff Hz, the
#: displacement (m) above which a re-initialisation splits the trajectory: 0 at every one, inf at none)
VARIANTS = {
    "6hz_split_all": (6.0, 0.0),
    "6hz_split_none": (6.0, np.inf),
    "4hz": (4.0, 0.2),
    "6hz": (6.0, 0.2),
    "8hz": (8.0, 0.2),
}


class RawJoints:
    """A collector keeping each frame's raw joints ``(17, 3)`` (NaN without estimate), states, re-inits,
    confidence and the evidence it is computed from (:class:`~ambicap.tracker.confidence.FrameQuality`).

    At close, it also smooths the raw states as each of :data:`VARIANTS` says
    (:func:`ambicap.filters.smoothing.smooth_states`, joints by the final model's forward kinematics) into
    ``variants``: name -> ``(F, 17, 3)`` joints.
    """

    def __init__(self) -> None:
        self.frames: list[int] = []
        self.joints: list[np.ndarray] = []
        self.states: list[np.ndarray | None] = []
        self.reinit: list[bool] = []
        self.confidence: list[float] = []
        self.unreliable: list[bool] = []
        self.quality: list[dict] = []
        self.variants: dict[str, np.ndarray] = {}
        self._ctx = None

    def open(self, context) -> None:
        self._ctx = context

    def write(self, frame) -> None:
        self.frames.append(frame.index)
        self.joints.append(np.full((len(KEYPOINTS), 3), np.nan) if frame.joints is None else np.array(frame.joints))
        self.states.append(frame.state)
        self.reinit.append(bool(frame.estimated and frame.step.reinitialised))
        self.confidence.append(float(frame.step.confidence) if frame.estimated else np.nan)
        self.unreliable.append(bool(frame.estimated and frame.step.unreliable))
        quality = frame.step.quality if frame.estimated else None
        self.quality.append({} if quality is None else quality.as_dict())

    def close(self, summary) -> None:
        from ambicap.filters.smoothing import ButterworthSmoother, jump_breaks, smooth_states

        model, fps = self._ctx.pipeline.model, self._ctx.fps
        for name, (cutoff, jump_m) in VARIANTS.items():
            smoothed = smooth_states(
                self.states,
                fps,
                ButterworthSmoother(cutoff_hz=cutoff),
                circular=model.is_circular,
                breaks=jump_breaks(np.array(self.joints), np.array(self.reinit), jump_m),
                clip=model.clip,
            )
            self.variants[name] = np.array(
                [np.full((len(KEYPOINTS), 3), np.nan) if x is None else model.joints(x)[0] for x in smoothed]
            )


def _figures(ef, est, gt_index, gt, kind: str) -> dict:
    """MPJPE, per joint, backwards, exchanged and jitter of estimates ``est`` (F, 17, 3) of frames ``ef``."""
    keep = [i for i, f in enumerate(ef) if int(f) in gt_index]
    est, truth = est[keep], gt[[gt_index[int(ef[i])] for i in keep]]
    err = 1e3 * keypoint_errors(est, truth, kind)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN rows: frames without an estimate
        per_frame = np.nanmean(err, axis=1)
        per_joint = np.nanmean(err, axis=0)
    tracked = np.isfinite(per_frame)
    angle_err = np.abs(joint_angles(est) - joint_angles(truth))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        angle_mae = np.nanmean(angle_err, axis=0) if len(angle_err) else np.full(len(ANGLES), np.nan)
    return {
        "estimated": int(tracked.sum()),
        "mpjpe_mean_mm": float(per_frame[tracked].mean()) if tracked.any() else None,
        "mpjpe_median_mm": float(np.median(per_frame[tracked])) if tracked.any() else None,
        "per_joint_mm": {k: (float(v) if np.isfinite(v) else None) for k, v in zip(KEYPOINTS, per_joint)},
        "backwards_fraction": backwards_fraction(est, truth),
        "exchanged_fraction": exchanged_fraction(est, truth),
        "jitter_mm_f2": 1e3 * jitter(est),
        "truth_jitter_mm_f2": 1e3 * jitter(truth),
        "angle_mae_deg": {a: (float(v) if np.isfinite(v) else None) for a, v in zip(ANGLES, angle_mae)},
    }


#: a frame whose raw MPJPE is above this (mm) is one the confidence should flag
BAD_MM = 100.0


def _confidence_figures(raw: RawJoints, gt_index, gt, kind: str) -> dict:
    """Per-frame raw MPJPE, confidence and its evidence, and the AUROC of the confidence against MPJPE > 100 mm.

    ``auroc``: the probability that a frame at or under :data:`BAD_MM` gets a higher confidence than
    one above it (NaN when the run has frames of one kind only; pooled over scenes in :func:`pooled_auroc`).
    """
    keep = [i for i, f in enumerate(raw.frames) if int(f) in gt_index]
    est = np.array(raw.joints).reshape(-1, len(KEYPOINTS), 3)[keep]
    truth = gt[[gt_index[int(raw.frames[i])] for i in keep]]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        err = np.nanmean(1e3 * keypoint_errors(est, truth, kind), axis=1)
    conf = np.array(raw.confidence)[keep]
    ok = np.isfinite(err) & np.isfinite(conf)
    bad = err > BAD_MM
    return {
        "auroc": auroc(-conf[ok], bad[ok]),
        "bad_frames": int(bad[ok].sum()),
        "frames": int(ok.sum()),
        "unreliable_frames": int((np.array(raw.unreliable)[keep] & ok).sum()),
        "unreliable_bad_frames": int((np.array(raw.unreliable)[keep] & ok & bad).sum()),
        "mean": float(conf[ok].mean()) if ok.any() else None,
        "per_frame": {
            "mpjpe_mm": [float(x) if np.isfinite(x) else None for x in err],
            "confidence": [float(x) if np.isfinite(x) else None for x in conf],
            "quality": [raw.quality[i] for i in keep],
        },
    }


def pooled_auroc(results: dict, scenes=None) -> dict:
    """Mode -> AUROC of the confidence against MPJPE > 100 mm over the frames of ``scenes`` (all: None) pooled."""
    out = {}
    modes = sorted({m for r in results.values() for m in r})
    for mode in modes:
        conf, err = [], []
        for scene, r in results.items():
            if (scenes is not None and scene not in scenes) or mode not in r:
                continue
            pf = r[mode]["confidence"]["per_frame"]
            conf += [np.nan if c is None else c for c in pf["confidence"]]
            err += [np.nan if e is None else e for e in pf["mpjpe_mm"]]
        conf, err = np.array(conf, float), np.array(err, float)
        ok = np.isfinite(conf) & np.isfinite(err)
        out[mode] = {
            "auroc": auroc(-conf[ok], err[ok] > BAD_MM),
            "frames": int(ok.sum()),
            "bad_frames": int((err[ok] > BAD_MM).sum()),
        }
    return out


def run_mode(
    scene_dir: Path,
    mode: str,
    frames: int,
    seed: int,
    overrides: dict | None = None,
    smooth: bool = True,
    smooth_cutoff: float = 6.0,
    cue_overrides: dict | None = None,
) -> dict:
    """Track ``frames`` frames of a scene in one mode and measure the result against its ground truth.

    ``overrides`` are :class:`~ambicap.TrackerConfig` fields (``--set``); ``smooth``, ``smooth_cutoff``
    those of :func:`~ambicap.app.track`. The figures are of the written (smoothed) joints, ``raw_*`` of
    the per-frame estimates. ``cue_overrides`` (``--cue-set``) are :class:`~ambicap.cues.CueConfig` fields,
    a dotted key reaching into a nested parameter set (``apex.enabled``).
    """
    from ambicap import TrackerConfig

    cfg = TrackerConfig(seed=seed, **(overrides or {}))
    raw = RawJoints()
    options = {} if not cue_overrides else {"cues": cue_config({"cues": _cue_mode(mode), **cue_overrides})}
    res = track_scene(
        scene_dir, cfg, frames, mode, collect=[raw], smooth=smooth, smooth_cutoff=smooth_cutoff, **options
    )
    ef, est, index, gt, kind, run = res.frames, res.joints, res.gt_index, res.gt, res.kind, res.run
    model = run.get("model", {})
    out = {"frames": len(ef), **_figures(ef, est, index, gt, kind)}
    raw_figures = _figures(np.array(raw.frames), np.array(raw.joints).reshape(-1, len(KEYPOINTS), 3), index, gt, kind)
    out.update({f"raw_{k}": v for k, v in raw_figures.items() if k not in ("estimated", "truth_jitter_mm_f2")})
    out["reinitialised_frames"] = int(np.sum(raw.reinit))
    out["confidence"] = _confidence_figures(raw, index, gt, kind)
    out["variants"] = {}
    for name, joints in raw.variants.items():
        v = _figures(np.array(raw.frames), joints, index, gt, kind)
        out["variants"][name] = {k: v[k] for k in ("mpjpe_mean_mm", "jitter_mm_f2")}
    dims = model.get("dimensions")
    true_h = subject_height(scene_dir)
    height_err = None
    if dims and true_h is not None:
        height_err = 1e3 * (BodyDimensions.from_dict(dims).height - true_h)
    out.update(height_error_mm=height_err, fps=res.summary.fps, smoothing=run.get("smoothing"))
    return out


def _cue_mode(mode: str) -> str:
    """The ``--cues`` mode of a benchmark mode (the oracle runs on the paper's settings)."""
    return "paper" if mode in ("cues", "oracle") else mode


def cue_config(overrides: dict):
    """A :class:`~ambicap.cues.CueConfig` with ``overrides`` (``{"apex.enabled": False, ...}``) applied."""
    import dataclasses

    from ambicap.cues import CueConfig

    cfg = CueConfig()
    for key, value in overrides.items():
        *path, last = key.split(".")
        objs = [cfg]
        for name in path:
            if not hasattr(objs[-1], name):
                raise SystemExit(f"--cue-set: CueConfig has no field {key!r}")
            objs.append(getattr(objs[-1], name))
        if not hasattr(objs[-1], last):
            raise SystemExit(f"--cue-set: CueConfig has no field {key!r}")
        new = dataclasses.replace(objs[-1], **{last: value})
        for parent, name in zip(reversed(objs[:-1]), reversed(path)):
            new = dataclasses.replace(parent, **{name: new})
        cfg = new
    return cfg


def _cell(v, fmt="{:.0f}") -> str:
    return "-" if v is None or (isinstance(v, float) and not np.isfinite(v)) else fmt.format(v)


def tables(results: dict) -> str:
    """The per-scene and per-joint tables (Markdown) of ``results`` (scene -> mode -> figures)."""
    lines = [
        "| scene | mode | MPJPE mean (mm) | median (mm) | raw MPJPE (mm) | backwards | hands exchanged "
        "| height error (mm) | jitter (mm/f^2) | raw jitter | truth jitter | fps |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for scene, modes in results.items():
        for mode, r in modes.items():
            lines.append(
                f"| {scene} | {mode} | {_cell(r['mpjpe_mean_mm'])} | {_cell(r['mpjpe_median_mm'])} | "
                f"{_cell(r.get('raw_mpjpe_mean_mm'))} | "
                f"{_cell(100 * r['backwards_fraction'], '{:.0f} %')} | "
                f"{_cell(100 * r['exchanged_fraction'], '{:.0f} %')} | "
                f"{_cell(r['height_error_mm'], '{:+.0f}')} | {_cell(r.get('jitter_mm_f2'), '{:.1f}')} | "
                f"{_cell(r.get('raw_jitter_mm_f2'), '{:.1f}')} | {_cell(r.get('truth_jitter_mm_f2'), '{:.1f}')} | "
                f"{r['fps']:.1f} |"
            )
    lines += ["", "| scene | mode | re-inits | " + " | ".join(f"{v} MPJPE, jitter" for v in VARIANTS) + " |"]
    lines.append("|---|---|---|" + "---|" * len(VARIANTS))
    for scene, modes in results.items():
        for mode, r in modes.items():
            cells = [
                f"{_cell(r['variants'][v]['mpjpe_mean_mm'])}, {_cell(r['variants'][v]['jitter_mm_f2'], '{:.1f}')}"
                for v in VARIANTS
            ]
            lines.append(f"| {scene} | {mode} | {r['reinitialised_frames']} | " + " | ".join(cells) + " |")
    columns = [(s, m) for s, modes in results.items() for m in modes]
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
    """The confidence's AUROC against MPJPE > 100 mm (Markdown): per scene and mode, then pooled."""
    modes = sorted({m for r in results.values() for m in r})
    lines = ["| scene | " + " | ".join(f"{m} AUROC (frames > 100 mm / all)" for m in modes) + " |"]
    lines.append("|---|" + "---|" * len(modes))

    def cell(c):
        return f"{_cell(c['auroc'], '{:.3f}')} ({c['bad_frames']}/{c['frames']})" if c else "-"

    for scene, r in results.items():
        lines.append(f"| {scene} | " + " | ".join(cell(r[m]["confidence"] if m in r else None) for m in modes) + " |")
    for name, p in pooled.items():
        lines.append(f"| pooled: {name} | " + " | ".join(cell(p.get(m)) for m in modes) + " |")
    return "\n".join(lines)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=FRAMES, help=f"frames per scene (default {FRAMES})")
    ap.add_argument("--modes", default=",".join(MODES), help="comma list of oracle, paper, learned, both")
    ap.add_argument("--scenes", default=",".join([*INDEPENDENT_SCENES, *OWN_SCENES]), help="comma list of scenes")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scene-dir", type=Path, default=None, help="cache of our scenes")
    ap.add_argument("--name", default="eval_accuracy")
    ap.add_argument("--smoke", action="store_true", help="4 frames of the walk")
    ap.add_argument("--no-smooth", action="store_true", help="leave the outputs raw (the raw_* figures still come)")
    ap.add_argument("--smooth-cutoff", type=float, default=6.0, metavar="HZ", help="smoothing cutoff (default 6)")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="TrackerConfig override, VALUE as JSON (e.g. --set refine=true --set 'refine_options={\"max_nfev\": 4}')",
    )
    ap.add_argument(
        "--cue-set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="CueConfig override, VALUE as JSON, dotted KEY for nested fields (--cue-set apex.enabled=false)",
    )
    args = ap.parse_args(argv)
    overrides, cue_overrides = {}, {}
    for target, given in ((overrides, args.set), (cue_overrides, args.cue_set)):
        for kv in given:
            key, _, value = kv.partition("=")
            try:
                target[key] = json.loads(value)
            except json.JSONDecodeError:
                target[key] = value
    if cue_overrides:
        cue_config(cue_overrides)  # a wrong key fails here, before any tracking
    modes = ["paper" if m == "cues" else m for m in args.modes.split(",") if m]
    if any(m not in MODES for m in modes):
        ap.error(f"--modes: choose from {', '.join(MODES)}")
    names = [s for s in args.scenes.split(",") if s]
    unknown = [s for s in names if s not in OWN_SCENES and s not in INDEPENDENT_SCENES]
    if unknown:
        ap.error(f"--scenes: unknown {', '.join(unknown)}")
    frames = args.frames
    if args.smoke:
        set_smoke(True)
        frames, names = 4, ["walk"]
    cache = args.scene_dir or results_dir() / "scenes_accuracy"
    dirs = scene_dirs(names, frames, cache)
    results: dict = {}
    for name, path in dirs.items():
        results[name] = {}
        for mode in modes:
            results[name][mode] = run_mode(
                path,
                mode,
                frames,
                args.seed,
                overrides,
                smooth=not args.no_smooth,
                smooth_cutoff=args.smooth_cutoff,
                cue_overrides=cue_overrides,
            )
            r = results[name][mode]
            print(
                f"{name:10s} {mode:7s} MPJPE {_cell(r['mpjpe_mean_mm'])} mm (raw {_cell(r['raw_mpjpe_mean_mm'])}), "
                f"jitter {_cell(r['jitter_mm_f2'], '{:.1f}')} (raw {_cell(r['raw_jitter_mm_f2'], '{:.1f}')}) "
                f"mm/f^2, {r['fps']:.1f} fps, confidence AUROC {_cell(r['confidence']['auroc'], '{:.3f}')} "
                f"({r['confidence']['bad_frames']} of {r['confidence']['frames']} frames over {BAD_MM:.0f} mm)",
                flush=True,
            )
    pooled = {
        "all": pooled_auroc(results),
        "own": pooled_auroc(results, [s for s in results if s in OWN_SCENES]),
        "independent": pooled_auroc(results, [s for s in results if s in INDEPENDENT_SCENES]),
    }
    print(tables(results))
    print(auroc_table(results, pooled))
    write_json(
        args.name,
        {
            "frames": frames,
            "seed": args.seed,
            "overrides": overrides,
            "cue_overrides": cue_overrides,
            "oracle_noise_m": ORACLE_NOISE_M,
            "smooth": not args.no_smooth,
            "smooth_cutoff_hz": args.smooth_cutoff,
            "scenes": results,
            "confidence_auroc_pooled": pooled,
        },
    )
    return results


if __name__ == "__main__":
    main()

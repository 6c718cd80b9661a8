"""One runner for the tracking benchmarks: scenes x variants x seeds through the public API, measured one way.

A *variant* (:class:`Variant`) is a name, a cue mode and overrides of :class:`~ambicap.TrackerConfig`,
:class:`~ambicap.cues.CueConfig` and :class:`~ambicap.refine.RefineConfig` fields. :func:`track` runs
one scene (:mod:`benchmarks.scenes`) in one variant with one seed as ``ambicap track --no-video``
does (:func:`ambicap.app.track_files` on the first ``frames`` frames, in a temporary folder), with a
:class:`Recorder` collector that keeps what each frame's :class:`~ambicap.tracker.TrackStep` says;
:func:`figures` measures the run against the scene's ground truth.

Cue modes: ``oracle`` (``--oracle SCENE/groundtruth --oracle-noise 0.02``: the ground-truth
silhouettes and head/hand centres with :data:`ORACLE_NOISE_M` of noise, the estimator alone) and
the image cue modes of ``ambicap track --cues``: ``paper``, ``learned``, ``both`` (``cues`` is read
as ``paper``).

Figures (:func:`figures`), of the written joints (smoothed at the end of the run unless the variant
says ``smooth=False``) and, as ``raw_*``, of the per-frame estimates before smoothing: MPJPE (mm;
:func:`ambicap.eval.error_summary` of :func:`ambicap.eval.keypoint_errors`, legs left out for the
upper model: per frame, per joint, mean and median over the frames with an estimate), the fraction
of frames facing backwards and with the hands exchanged (:mod:`ambicap.eval.metrics`), jitter, the
joint angles' mean absolute error, the confidence's AUROC against a raw MPJPE above :data:`BAD_MM`,
the tracked body's height error and the timings (frames per second of the run, ms per stage, and
the tracker's ms per frame as wall time and as this thread's CPU time, ``TrackStep.cpu_ms``).
"""

from __future__ import annotations

import dataclasses
import json
import tempfile
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ambicap.body import KEYPOINTS, BodyDimensions
from ambicap.body.angles import ANGLES, joint_angles
from ambicap.eval import auroc, backwards_fraction, error_summary, exchanged_fraction, jitter, keypoint_errors

from .scenes import SCENES, scene_path, subject_height

#: metres of Gaussian noise on the oracle's head and hand positions (``--oracle-noise 0.02``)
ORACLE_NOISE_M = 0.02
#: the cue modes: "oracle" (the estimator alone) and those of ``ambicap track --cues``
MODES = ("oracle", "paper", "learned", "both")
#: a frame whose raw MPJPE is above this (mm) is one the confidence should flag
BAD_MM = 100.0
#: the tracker's stages (``RunSummary.stage_ms`` keys), without the cues and the outputs
TRACKER_STAGES = ("ik", "filter", "refine", "estimate")


@dataclass(frozen=True)
class Variant:
    """A way of tracking: ``name``, cue ``mode`` (:data:`MODES`) and field overrides.

    tracker : :class:`~ambicap.TrackerConfig` fields (``{"filter": "hybrid", "particles": 200}``).
    cue : :class:`~ambicap.cues.CueConfig` fields, a dotted key reaching into a nested parameter set.
    refine : :class:`~ambicap.refine.RefineConfig` fields (``TrackerConfig.refine_options``).
    smooth, smooth_cutoff : :func:`ambicap.app.track`'s end-of-run smoothing and its cutoff (Hz).
    """

    name: str
    mode: str = "paper"
    tracker: dict = field(default_factory=dict)
    cue: dict = field(default_factory=dict)
    refine: dict = field(default_factory=dict)
    smooth: bool = True
    smooth_cutoff: float = 6.0

    def __post_init__(self) -> None:
        mode = "paper" if self.mode == "cues" else self.mode
        if mode not in MODES:
            raise SystemExit(f"variant {self.name!r}: cue mode {self.mode!r} is not one of {', '.join(MODES)}")
        object.__setattr__(self, "mode", mode)

    def tracker_config(self, seed: int, model: str = "full"):
        """The :class:`~ambicap.TrackerConfig` of this variant for ``seed`` and a scene's body ``model``."""
        from ambicap import TrackerConfig

        fields = dict(self.tracker)
        if model != "full":
            fields.setdefault("model", model)
        if self.refine:
            fields["refine_options"] = {**fields.get("refine_options", {}), **self.refine}
        return TrackerConfig(seed=seed, **fields)

    def track_options(self, scene_dir: Path) -> dict:
        """The :func:`ambicap.app.track` arguments of the cue mode (and of the CueConfig overrides)."""
        options: dict[str, Any] = {"smooth": self.smooth, "smooth_cutoff": self.smooth_cutoff}
        if self.mode == "oracle":
            options.update(oracle=Path(scene_dir) / "groundtruth", oracle_noise=ORACLE_NOISE_M)
        else:
            options["cues"] = self.mode
        if self.cue:  # the oracle runs on the paper's settings
            options["cues"] = cue_config({"cues": "paper" if self.mode == "oracle" else self.mode, **self.cue})
        return options


def cue_config(overrides: dict):
    """A :class:`~ambicap.cues.CueConfig` with ``overrides`` (``{"feedback": "all", "a.b": 1}``) applied.

    A dotted key reaches into a nested parameter set; an unknown field is a SystemExit naming it.
    """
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


def parse_overrides(pairs, option: str = "--set") -> dict:
    """``["key=JSON", ...]`` as a dict (a value that is not JSON stays a string); SystemExit without ``=``."""
    out = {}
    for kv in pairs:
        key, sep, value = kv.partition("=")
        if not sep or not key:
            raise SystemExit(f"{option} {kv!r}: expected KEY=VALUE")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


class Recorder:
    """A collector keeping, per frame, what the :class:`~ambicap.tracker.TrackStep` says.

    Lists, one item per input frame: ``frames`` (index), ``joints`` ``(17, 3)`` m (NaN without
    estimate), ``states`` (``(D,)`` or None), ``reinit``, ``confidence`` (NaN without estimate),
    ``unreliable``, ``quality`` (:meth:`~ambicap.tracker.confidence.FrameQuality.as_dict`, {} without
    estimate), ``timings`` (stage -> ms), ``cpu_ms`` (the tracker's CPU time), ``facing`` (the cues'
    ``(3,)`` front or None) with ``facing_confidence``, and ``hands`` (the best hypothesis's
    ``(l_hand, r_hand)``, each ``(3,)`` or None). ``model`` and ``fps``: the run's final body model
    and frame rate, set at close.
    """

    def __init__(self) -> None:
        self.frames: list[int] = []
        self.joints: list[np.ndarray] = []
        self.states: list[np.ndarray | None] = []
        self.reinit: list[bool] = []
        self.confidence: list[float] = []
        self.unreliable: list[bool] = []
        self.quality: list[dict] = []
        self.timings: list[dict] = []
        self.cpu_ms: list[float] = []
        self.facing: list[np.ndarray | None] = []
        self.facing_confidence: list[float] = []
        self.hands: list[tuple] = []
        self.model: Any = None
        self.fps: float = float("nan")
        self._ctx: Any = None

    def open(self, context) -> None:
        self._ctx = context

    def write(self, frame) -> None:
        step, est = frame.step, frame.estimated
        self.frames.append(int(frame.index))
        self.joints.append(np.full((len(KEYPOINTS), 3), np.nan) if frame.joints is None else np.array(frame.joints))
        self.states.append(frame.state)
        self.reinit.append(bool(est and step.reinitialised))
        self.confidence.append(float(step.confidence) if est else np.nan)
        self.unreliable.append(bool(est and step.unreliable))
        self.quality.append({} if not est or step.quality is None else step.quality.as_dict())
        self.timings.append({} if step is None else dict(step.timings))
        self.cpu_ms.append(np.nan if step is None else float(step.cpu_ms))
        cues = None if step is None else step.cues
        facing = getattr(cues, "facing", None)
        self.facing.append(None if facing is None else np.array(facing, float))
        self.facing_confidence.append(float(getattr(cues, "facing_confidence", 0.0) or 0.0))
        hyps = getattr(cues, "hypotheses", None)
        best = hyps[0] if hyps else None
        self.hands.append(
            (None, None)
            if best is None
            else tuple(None if x is None else np.array(x, float) for x in (best.l_hand, best.r_hand))
        )

    def close(self, summary) -> None:
        self.model, self.fps = self._ctx.pipeline.model, float(self._ctx.fps)

    def joint_array(self) -> np.ndarray:
        """The raw joints, ``(F, 17, 3)`` m."""
        return np.array(self.joints).reshape(-1, len(KEYPOINTS), 3)


@dataclass
class Run:
    """One tracked scene: the run's outputs, the recorder and the scene's ground truth.

    ``frames``/``joints``: the written ``joints.csv`` (smoothed unless the variant says not), ``(F,)``
    and ``(F, 17, 3)`` m; ``run``: its ``run.json``; ``gt_frames``/``gt``: ``groundtruth/joints.csv``;
    ``gt_index``: frame -> row of ``gt``; ``kind``: the tracked model ("full" or "upper").
    """

    scene: str
    scene_dir: Path
    variant: Variant
    seed: int
    summary: Any
    run: dict
    frames: np.ndarray
    joints: np.ndarray
    gt_frames: np.ndarray
    gt: np.ndarray
    gt_index: dict
    recorder: Recorder
    wall_s: float

    @property
    def kind(self) -> str:
        return self.run.get("model", {}).get("kind", "full")


def track(
    scene_dir: Path, variant: Variant, frames: int, seed: int = 0, scene: str | None = None, collect=(), **options
) -> Run:
    """Track the first ``frames`` frames of ``scene_dir`` in ``variant`` with ``seed`` (see the module docstring).

    ``scene`` names the registry entry (its body model); ``collect`` are more collectors and
    ``options`` more :func:`ambicap.app.track` arguments (e.g. ``detector``).
    """
    from ambicap.app import track_files
    from ambicap.io.scene import read_joints_csv

    scene_dir = Path(scene_dir)
    model = SCENES[scene].model if scene in SCENES else "full"
    cfg = variant.tracker_config(seed, model)
    rec = Recorder()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        summary = track_files(
            tmp,
            cfg,
            inputs=dict(scene=scene_dir, frames=slice(0, frames)),
            no_video=True,
            progress=False,
            collect=[rec, *collect],
            **{**variant.track_options(scene_dir), **options},
        )
        wall = time.perf_counter() - t0
        ef, _, est = read_joints_csv(Path(tmp) / "joints.csv")
        run = json.loads((Path(tmp) / "run.json").read_text())
    gf, _, gt = read_joints_csv(scene_dir / "groundtruth" / "joints.csv")
    index = {int(f): i for i, f in enumerate(gf)}
    return Run(
        scene or scene_dir.name,
        scene_dir,
        variant,
        seed,
        summary,
        run,
        np.asarray(ef),
        np.asarray(est),
        np.asarray(gf),
        np.asarray(gt),
        index,
        rec,
        wall,
    )


def _none(v):
    return float(v) if v is not None and np.isfinite(v) else None


def pose_figures(frames, joints, gt_index: dict, gt: np.ndarray, kind: str) -> dict:
    """MPJPE (per frame, per joint, mean, median), backwards, exchanged, jitter and angle errors of ``joints``.

    ``frames`` ``(F,)`` and ``joints`` ``(F, 17, 3)`` m; frames without ground truth are left out.
    """
    keep = [i for i, f in enumerate(frames) if int(f) in gt_index]
    est = np.asarray(joints, float).reshape(-1, len(KEYPOINTS), 3)[keep]
    truth = gt[[gt_index[int(frames[i])] for i in keep]]
    s = error_summary(1e3 * keypoint_errors(est, truth, kind))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # frames or angles without any estimate
        angle_err = np.abs(joint_angles(est) - joint_angles(truth))
        angle_mae = np.nanmean(angle_err, axis=0) if len(angle_err) else np.full(len(ANGLES), np.nan)
    return {
        "estimated": s["frames"],
        "mpjpe_mean_mm": s["mean"],
        "mpjpe_median_mm": s["median"],
        "per_frame_mm": [_none(v) for v in s["per_frame"]],
        "per_joint_mm": {k: _none(v) for k, v in zip(KEYPOINTS, s["per_joint"])},
        "backwards_fraction": backwards_fraction(est, truth),
        "exchanged_fraction": exchanged_fraction(est, truth),
        "jitter_mm_f2": 1e3 * jitter(est),
        "truth_jitter_mm_f2": 1e3 * jitter(truth),
        "angle_mae_deg": {a: _none(v) for a, v in zip(ANGLES, angle_mae)},
    }


def confidence_figures(run: Run) -> dict:
    """The AUROC of the per-frame confidence against a raw MPJPE above :data:`BAD_MM`, with the counts.

    ``auroc``: the probability that a frame at or under :data:`BAD_MM` gets a higher confidence than
    one above it (NaN when the run has frames of one kind only; :func:`pooled_auroc` pools runs).
    """
    rec = run.recorder
    raw = pose_figures(rec.frames, rec.joint_array(), run.gt_index, run.gt, run.kind)
    keep = [i for i, f in enumerate(rec.frames) if int(f) in run.gt_index]
    err = np.array([np.nan if v is None else v for v in raw["per_frame_mm"]], float)
    conf = np.array(rec.confidence, float)[keep]
    unreliable = np.array(rec.unreliable, bool)[keep]
    ok = np.isfinite(err) & np.isfinite(conf)
    bad = err > BAD_MM
    return {
        "auroc": auroc(-conf[ok], bad[ok]),
        "bad_frames": int(bad[ok].sum()),
        "frames": int(ok.sum()),
        "unreliable_frames": int((unreliable & ok).sum()),
        "unreliable_bad_frames": int((unreliable & ok & bad).sum()),
        "mean": float(conf[ok].mean()) if ok.any() else None,
        "per_frame": {
            "mpjpe_mm": raw["per_frame_mm"],
            "confidence": [_none(x) for x in conf],
            "quality": [rec.quality[i] for i in keep],
        },
    }


def timing_figures(run: Run) -> dict:
    """Frames per second of the run, ms per stage, and the tracker's ms per frame (wall and CPU)."""
    stage = dict(run.summary.stage_ms)
    cpu = np.array(run.recorder.cpu_ms, float)
    return {
        "fps": float(run.summary.fps),
        "stage_ms": stage,
        "tracker_wall_ms": float(sum(stage.get(k, 0.0) for k in TRACKER_STAGES)),
        "tracker_cpu_ms": float(np.nanmean(cpu)) if np.isfinite(cpu).any() else None,
        "run_s": run.wall_s,
    }


def figures(run: Run) -> dict:
    """Every figure of one run (see the module docstring); ``raw_*`` are of the estimates before smoothing."""
    rec = run.recorder
    out = {"frames": len(run.frames), **pose_figures(run.frames, run.joints, run.gt_index, run.gt, run.kind)}
    raw = pose_figures(rec.frames, rec.joint_array(), run.gt_index, run.gt, run.kind)
    out.update({f"raw_{k}": v for k, v in raw.items() if k not in ("estimated", "truth_jitter_mm_f2")})
    out["reinitialised_frames"] = int(np.sum(rec.reinit))
    out["confidence"] = confidence_figures(run)
    dims = run.run.get("model", {}).get("dimensions")
    true_h = subject_height(run.scene_dir)
    height_err = None
    if dims and true_h is not None:
        height_err = 1e3 * (BodyDimensions.from_dict(dims).height - true_h)
    timings = timing_figures(run)
    out.update(height_error_mm=height_err, fps=timings["fps"], smoothing=run.run.get("smoothing"), timings=timings)
    return out


def run_all(
    scenes,
    variants,
    frames: int,
    seeds=(0,),
    cache: Path | None = None,
    measure=figures,
    report=None,
    options_for=None,
) -> dict:
    """Track every scene in every variant with every seed: scene -> variant name -> seed -> ``measure(run)``.

    Seeds loop outermost and variants innermost, so that a change of the machine's load falls on
    every variant alike. ``scenes``: registry names (absent independent scenes are left out);
    ``report(run, figures)`` is called after each run; ``options_for(scene, scene_dir, variant)``
    gives more :func:`ambicap.app.track` arguments.
    """
    paths = {}
    for name in scenes:
        path = scene_path(name, frames, cache)
        if path is not None:
            paths[name] = path
    out: dict = {s: {v.name: {} for v in variants} for s in paths}
    for seed in seeds:
        for name, path in paths.items():
            for v in variants:
                options = options_for(name, path, v) if options_for else {}
                run = track(path, v, frames, seed, scene=name, **options)
                result = measure(run)
                out[name][v.name][seed] = result
                if report is not None:
                    report(run, result)
    return out


def over_seeds(per_seed: dict, key: str = "mpjpe_mean_mm") -> dict:
    """Mean and standard deviation over the seeds of one figure (``per_seed``: seed -> figures)."""
    vals = [r[key] for r in per_seed.values() if r.get(key) is not None]
    return {
        key: float(np.mean(vals)) if vals else None,
        "sd_over_seeds": float(np.std(vals)) if vals else None,
        "per_seed": {str(s): r.get(key) for s, r in per_seed.items()},
    }


def pooled_auroc(results: dict, scenes=None) -> dict:
    """Variant -> AUROC of the confidence against MPJPE > :data:`BAD_MM` over the frames of ``scenes`` pooled.

    ``results``: scene -> variant -> figures (with their ``confidence``); ``scenes`` None: all.
    """
    out = {}
    names = list(dict.fromkeys(v for r in results.values() for v in r))
    for name in names:
        conf, err = [], []
        for scene, r in results.items():
            if (scenes is not None and scene not in scenes) or name not in r:
                continue
            pf = r[name]["confidence"]["per_frame"]
            conf += [np.nan if c is None else c for c in pf["confidence"]]
            err += [np.nan if e is None else e for e in pf["mpjpe_mm"]]
        c, e = np.array(conf, float), np.array(err, float)
        ok = np.isfinite(c) & np.isfinite(e)
        out[name] = {
            "auroc": auroc(-c[ok], e[ok] > BAD_MM),
            "frames": int(ok.sum()),
            "bad_frames": int((e[ok] > BAD_MM).sum()),
        }
    return out

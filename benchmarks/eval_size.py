"""Height error of the body-size estimate (:mod:`ambicap.body.size`) on synthetic subjects, cues and oracle (issue 9).

Scenes: for each subject preset (``child`` 1.25 m, ``short`` 1.55, ``stocky``
1.70, ``default`` 1.744, ``slim`` 1.78, ``tall`` 1.92;
:data:`ambicap.synth.scene.SUBJECT_PRESETS`) a clip of ``--frames`` frames of
the shipped walk rendered by :func:`ambicap.synth.recipes.scene_from_mocap`
(2 cameras, 640x480, 30 fps, cached in ``<results>/scenes_size/``); the
scenes of :mod:`benchmarks.eval_accuracy` (``--scenes``: walk, drink, reach,
dance: other clips and subjects, its 60-frame cache ``<results>/scenes_accuracy/``);
and the two scenes of the independent renderer (``../shared/data/synthetic_independent/``,
when present), whose true stature is not given: their error is against a
reference from the ground truth's leg length (:func:`leg_reference_height`), and
the last column is the ground-truth head centre's height (0.8 quantile over
frames) over the estimate, the head-centre-to-stature ratio of that renderer
(the template's is 0.935).

Each row gives the stature estimate (``size_info["stature_m"]``) and the height
the pipeline tracks with (``height_m``, :data:`ambicap.pipeline.MODEL_HEIGHT`),
with their errors; a second table gives the tracked model's segment lengths
(thigh, shin, upper arm, forearm, shoulder and hip width) minus the ground
truth's (median over frames, both sides pooled).

Each estimate is what :meth:`ambicap.Pipeline.from_inputs` does before
tracking: ``cues`` runs the image cue front end on ``--size-frames`` frames
spread over the clip (read again from the files), ``oracle`` takes the
ground-truth silhouettes and head centres with 2 cm of noise
(:class:`ambicap.cues.oracle.OracleCues`) at the same frames.

Run: .venv/bin/python -m benchmarks.eval_size [--frames 60] [--size-frames 25] [--subjects child,tall]
     [--modes cues,oracle] [--scenes walk,dance] [--no-independent] [--scene-dir DIR]
     [--smoke] (one subject, 6 frames)
Writes <results>/eval_size.json and prints a table.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from ambicap.body.size import HEAD_CENTRE_RATIO
from ambicap.io.scene import read_joints_csv
from ambicap.mocap import default_motion_path
from ambicap.synth.scene import SUBJECT_PRESETS

from ._common import SHARED_MOCAP, mocap_scene, results_dir, set_smoke, write_json

INDEPENDENT = SHARED_MOCAP.parent / "synthetic_independent"
INDEPENDENT_SCENES = ("jumpturn2", "pointing3")
ACCURACY_SCENES = ("walk", "drink", "reach", "dance")
SUBJECTS = ("child", "short", "stocky", "default", "slim", "tall")
MODES = ("cues", "oracle")
ORACLE_NOISE_M = 0.02
SCENE_FPS = 30.0


def estimate(scene_dir: Path, mode: str, size_frames: int, seed: int = 0) -> dict:
    """The pipeline's size estimate of a scene folder in one mode: ``Pipeline.size_info`` and the seconds it took."""
    from ambicap import TrackerConfig
    from ambicap.app.track import open_for_tracking
    from ambicap.pipeline import Pipeline

    inp, reopen = open_for_tracking(scene=scene_dir)
    try:
        source = None
        if mode == "oracle":
            from ambicap.cues.oracle import OracleCues

            source = OracleCues(scene_dir / "groundtruth", noise_m=ORACLE_NOISE_M, seed=seed)
        t0 = time.perf_counter()
        pipe = Pipeline.from_inputs(
            inp,
            TrackerConfig(seed=seed),
            reopen=reopen,
            cue_source=source,
            size_frames=size_frames,
        )
        seconds = time.perf_counter() - t0
    finally:
        inp.close()
    return {**pipe.size_info, "seconds": seconds, "dimensions": pipe.model.dimensions.as_dict()}


#: Segments compared with the ground truth: name -> keypoint pairs (both sides pooled).
SEGMENTS = {
    "thigh": (("l_hip", "l_knee"), ("r_hip", "r_knee")),
    "shin": (("l_knee", "l_ankle"), ("r_knee", "r_ankle")),
    "upper_arm": (("l_shoulder", "l_elbow"), ("r_shoulder", "r_elbow")),
    "forearm": (("l_elbow", "l_wrist"), ("r_elbow", "r_wrist")),
    "shoulders": (("l_shoulder", "r_shoulder"),),
    "hips": (("l_hip", "r_hip"),),
}


def segment_lengths(joints: np.ndarray) -> dict[str, float]:
    """Median over the frames of each of :data:`SEGMENTS` (mean of its pairs), m; ``joints`` (F, 17, 3)."""
    from ambicap.body import KEYPOINT_INDEX as K

    joints = np.asarray(joints, float).reshape(-1, len(K), 3)
    return {
        name: float(
            np.mean([np.nanmedian(np.linalg.norm(joints[:, K[a]] - joints[:, K[b]], axis=1)) for a, b in pairs])
        )
        for name, pairs in SEGMENTS.items()
    }


def model_segment_errors(dimensions: dict, truth: dict[str, float]) -> dict[str, float]:
    """The model's segment lengths (standing template pose) minus the ground truth's, mm."""
    from ambicap.body import BodyDimensions, BodyModel

    model = BodyModel(BodyDimensions.from_dict(dimensions), "full")
    own = segment_lengths(model.joints(model.default_state()))
    return {k: 1e3 * (own[k] - truth[k]) for k in SEGMENTS}


def true_height(scene_dir: Path) -> float | None:
    meta = scene_dir / "scene.json"
    if not meta.exists():
        return None
    h = json.loads(meta.read_text()).get("subject_height_m")
    return None if h is None else float(h)


def leg_reference_height(scene_dir: Path) -> float:
    """A reference stature where none is given (the independent renderer): the ground truth's leg length
    (median hip-knee plus knee-ankle over the frames, both sides) over the template's leg fraction of the
    stature (0.505; our subjects are at it exactly, anthropometric tables give 0.48-0.53), m."""
    from ambicap.body import DEFAULT_DIMENSIONS as D
    from ambicap.body import KEYPOINT_INDEX as K

    _, _, j = read_joints_csv(scene_dir / "groundtruth" / "joints.csv")
    legs = [
        np.nanmedian(np.linalg.norm(j[:, K[f"{s}_{a}"]] - j[:, K[f"{s}_{b}"]], axis=1))
        for s in "lr"
        for a, b in (("hip", "knee"), ("knee", "ankle"))
    ]
    return float(sum(legs) / 2 / ((D.thigh + D.shin) / D.height))


def gt_head_height(scene_dir: Path, quantile: float = 0.8) -> float:
    """The ground-truth head centre's height, ``quantile`` over the frames, m."""
    _, _, joints = read_joints_csv(scene_dir / "groundtruth" / "joints.csv")
    z = joints[:, 2, 2]  # keypoint 2 is the head
    return float(np.nanquantile(z, quantile))


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=60, help="frames per rendered clip (default 60)")
    ap.add_argument("--size-frames", type=int, default=25, help="frames the estimate uses (default 25)")
    ap.add_argument("--subjects", default=",".join(SUBJECTS), help="comma list of subject presets")
    ap.add_argument("--modes", default=",".join(MODES), help="comma list of cues, oracle")
    ap.add_argument("--no-independent", action="store_true", help="skip the independent renderer's scenes")
    ap.add_argument(
        "--scenes",
        default=",".join(ACCURACY_SCENES),
        help="comma list of eval_accuracy's own scenes (other motions and subjects; '' for none; default all)",
    )
    ap.add_argument("--scene-dir", type=Path, default=None, help="cache of the rendered clips")
    ap.add_argument("--smoke", action="store_true", help="one subject, 6 frames: checks that it runs")
    args = ap.parse_args(argv)
    subjects = [s for s in args.subjects.split(",") if s]
    unknown = [s for s in subjects if s not in SUBJECT_PRESETS]
    if unknown:
        ap.error(f"--subjects: unknown {', '.join(unknown)} (choose from {', '.join(SUBJECT_PRESETS)})")
    modes = [m for m in args.modes.split(",") if m]
    if any(m not in MODES for m in modes):
        ap.error(f"--modes: choose from {', '.join(MODES)}")
    scenes = [s for s in args.scenes.split(",") if s]
    if any(s not in ACCURACY_SCENES for s in scenes):
        ap.error(f"--scenes: choose from {', '.join(ACCURACY_SCENES)}")
    frames, size_frames, independent = args.frames, args.size_frames, not args.no_independent
    if args.smoke:
        set_smoke(True)
        frames, size_frames, subjects, independent, scenes = 6, 6, subjects[:1], False, []
    cache = args.scene_dir or results_dir() / "scenes_size"
    dirs = {
        s: mocap_scene(
            default_motion_path(), "full", frames, cache / s, fps=SCENE_FPS, size=(640, 480), subject=s, n_cameras=2
        )
        for s in subjects
    }
    if scenes:
        from .eval_accuracy import scene_dirs

        # eval_accuracy's cache and length (60 frames), so that both benchmarks read the same clips
        dirs.update(scene_dirs(scenes, max(frames, 60), results_dir() / "scenes_accuracy"))
    if independent:
        dirs.update({s: INDEPENDENT / s for s in INDEPENDENT_SCENES if (INDEPENDENT / s / "calibration.toml").exists()})
    results: dict = {}
    print(
        "| scene | true height (m) | mode | stature estimate (m) | error (mm) | tracked model (m) | its error (mm) "
        "| source | frames | IQR (mm) | head ratio |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, path in dirs.items():
        truth = true_height(path)
        reference = leg_reference_height(path) if truth is None else None
        results[name] = {"true_height_m": truth, "leg_reference_height_m": reference}
        truth_segments = segment_lengths(read_joints_csv(path / "groundtruth" / "joints.csv")[2])
        results[name]["true_segments_m"] = truth_segments
        for mode in modes:
            r = estimate(path, mode, size_frames)
            h = r.get("stature_m", r.get("height_m")) if r.get("source") == "estimated" else None
            tracked = r.get("height_m")
            r["tracked_error_mm"] = None if h is None or truth is None else 1e3 * (tracked - truth)
            r["error_mm"] = None if h is None or truth is None else 1e3 * (h - truth)
            r["reference_error_mm"] = None if h is None or reference is None else 1e3 * (h - reference)
            r["head_ratio"] = None if h is None else gt_head_height(path) / h
            r["segment_error_mm"] = model_segment_errors(r["dimensions"], truth_segments)
            results[name][mode] = r
            err = "-" if r["error_mm"] is None else f"{r['error_mm']:+.0f}"
            if r["reference_error_mm"] is not None:
                err = f"({r['reference_error_mm']:+.0f} legs)"
            err_tracked = "-" if r["tracked_error_mm"] is None else f"{r['tracked_error_mm']:+.0f}"
            ratio = "-" if r["head_ratio"] is None else f"{r['head_ratio']:.3f}"
            print(
                f"| {name} | {f'({reference:.3f} legs)' if truth is None else f'{truth:.3f}'} | {mode} | "
                f"{'-' if h is None else f'{h:.3f}'} | {err} | {tracked:.3f} | {err_tracked} | "
                f"{r.get('source')}: {r.get('method', '-')} | "
                f"{r.get('n_frames', '-')} | {1e3 * r.get('spread_m', float('nan')):.0f} | {ratio} |",
                flush=True,
            )
    print("\nSegment length of the tracked model minus the ground truth's (median over frames, sides pooled), mm:")
    print("| scene | mode | " + " | ".join(SEGMENTS) + " |")
    print("|---|---|" + "---|" * len(SEGMENTS))
    for name, r in results.items():
        for mode in modes:
            e = r[mode]["segment_error_mm"]
            print(f"| {name} | {mode} | " + " | ".join(f"{e[k]:+.0f}" for k in SEGMENTS) + " |")
    errors = [abs(m["error_mm"]) for r in results.values() for k, m in r.items() if k in MODES and m["error_mm"]]
    if errors:
        print(f"max |error| {max(errors):.0f} mm, mean |error| {np.mean(errors):.0f} mm over {len(errors)} estimates")
    write_json(
        "eval_size",
        {
            "frames": frames,
            "size_frames": size_frames,
            "oracle_noise_m": ORACLE_NOISE_M,
            "template_ratio": HEAD_CENTRE_RATIO,
            "scenes": results,
        },
    )
    return results


if __name__ == "__main__":
    main()

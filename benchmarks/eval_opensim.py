"""Joint angles through OpenSim: ambicap's estimate against a reference, scaled and solved the same way.

``ambicap kinematics`` (:mod:`ambicap.app.kinematics`: OpenSim scaling, then inverse kinematics) runs
on a reference and on ambicap's estimate of the same motion, and the joint angles of the two ``.mot``
files are compared: per coordinate the mean absolute difference over the frames both have (degrees;
the pelvis rotation's difference wrapped to +-180), and the scaled model's standing height against
the subject's.

* **Synthetic** (``--scenes``, default ``walk4``, the shipped walk seen by four cameras, and ``dance``,
  the registry's scene of three cameras (:mod:`benchmarks.scenes`); rendered once): the reference is the ground
  truth, the drawn subject's ``groundtruth/states.csv`` written as a TRC of the ``pose2sim`` markers
  (:func:`ambicap.io.pose2sim.marker_points` of the subject's body, with the feet as drawn, rigid on the
  shins: the markers a perfect estimate would write), scaled to the subject's stature (``scene.json``);
  the estimate is ``ambicap track
  --cues both --marker-names pose2sim`` on every camera and on the first two (``--frames`` frames),
  scaled to the stature that run estimated. ``height_error_mm``: the scaled model's height minus the
  subject's.
* **Real** (``shared/data/real/pose2sim_balancing``, no ground truth): the two-camera run (cam01, cam02)
  against the four-camera one. The runs are read from ``<results>/triangulate_baseline/ambicap_both_2cam``
  and ``..._4cam`` when they hold a TRC (``benchmarks.triangulate_baseline --track both``; ``--real-runs
  DIR`` reads them elsewhere), else tracked here (100 frames, ``--cues both --marker-names pose2sim``).
  A run written with ambicap's marker names has its markers placed from its states (the model's feet).

Coordinates (``MAIN_COORDINATES``): knees, hip flexion and adduction, ankles, shoulder flexion and
adduction, elbows, pelvis rotation; per group (knees, hips, elbows, shoulders, ankles) the mean of
its coordinates.

Run: .venv/bin/python -m benchmarks.eval_opensim [--scenes walk4,dance] [--frames 60] [--seed 0]
     [--real-runs DIR] [--no-real] [--no-synthetic] [--reuse] [--smoke]
Writes <results>/eval_opensim/eval_opensim.json (and the runs' folders beside it).
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import numpy as np

from ambicap.app.kinematics import MAIN_COORDINATES, kinematics, read_sto
from ambicap.body import BodyDimensions, BodyModel
from ambicap.io.outputs import TrcWriter
from ambicap.io.pose2sim import POSE2SIM_NAMES, marker_points
from ambicap.io.tables import read_states_csv

from ._common import SHARED_DATA, results_dir, write_json

GROUPS = {
    "knees": ("knee_angle_r", "knee_angle_l"),
    "hips": ("hip_flexion_r", "hip_flexion_l", "hip_adduction_r", "hip_adduction_l"),
    "elbows": ("elbow_flex_r", "elbow_flex_l"),
    "shoulders": ("arm_flex_r", "arm_flex_l", "arm_add_r", "arm_add_l"),
    "ankles": ("ankle_angle_r", "ankle_angle_l"),
    "pelvis_rotation": ("pelvis_rotation",),
}
REAL = SHARED_DATA / "real" / "pose2sim_balancing"


def compare(reference: Path, estimate: Path) -> dict:
    """Mean absolute difference (deg) per coordinate and per group of two ``.mot`` files, on common times."""
    rc, rv = read_sto(reference)
    ec, ev = read_sto(estimate)
    rt, et = np.round(rv[:, 0], 4), np.round(ev[:, 0], 4)
    common, ri, ei = np.intersect1d(rt, et, return_indices=True)
    per = {}
    for c in MAIN_COORDINATES:
        d = ev[ei, ec.index(c)] - rv[ri, rc.index(c)]
        if c == "pelvis_rotation":
            d = (d + 180.0) % 360.0 - 180.0
        per[c] = float(np.mean(np.abs(d)))
    groups = {g: float(np.mean([per[c] for c in cs])) for g, cs in GROUPS.items()}
    return {"frames": int(len(common)), "mad_deg": per, "mad_deg_groups": groups}


def drawn_feet(model, states) -> np.ndarray:
    """The rendered feet's heels and big toes ``(N, 4, 3)`` (l_heel, l_toe, r_heel, r_toe), world m.

    The renderer draws each foot rigid on its shin (the ends of the model's foot segment,
    :mod:`ambicap.body.model`), not flat on the floor as :func:`ambicap.io.pose2sim.marker_points`
    places it: the truth of the images is the drawn foot.
    """
    from ambicap.io.pose2sim import BIG_TOE_MEDIAL

    d = model.dimensions
    segs = [model.segment_names.index(f"{s}_foot") for s in ("l", "r")]
    seg = np.array([i for i in segs for _ in range(2)])
    local = np.zeros((4, 3))
    length = model.segments[segs[0]].length
    local[1::2, 2] = length  # the toe end of each foot segment (z along the segment)
    out = model.to_world(states, local, seg)
    # the big toe a little inside the foot's axis, as marker_points puts it
    rot, _ = model.segment_frames(states)
    for k, (s, i) in enumerate(((1.0, segs[0]), (-1.0, segs[1]))):
        out[:, 2 * k + 1] -= s * BIG_TOE_MEDIAL * d.foot_radius * rot[:, i, :, 1]
    return out


def reference_run(scene: Path, frames: int, out: Path) -> Path:
    """A run folder holding the truth's ``pose2sim`` markers (``ambicap.trc``) and the subject's stature.

    The markers of the subject's body in the true states, with the drawn feet (:func:`drawn_feet`).
    """
    meta = json.loads((scene / "scene.json").read_text())
    model = BodyModel(BodyDimensions.from_dict(meta["subject_dimensions"]))
    f, t, states, _ = read_states_csv(scene / "groundtruth" / "states.csv")
    keep = f < frames
    pts = marker_points("pose2sim", model, states[keep])
    feet = drawn_feet(model, states[keep])
    idx = {n: i for i, n in enumerate(POSE2SIM_NAMES)}
    for side, k in (("L", 0), ("R", 2)):
        shift = feet[:, k + 1] - pts[:, idx[f"{side}BigToe"]]
        pts[:, idx[f"{side}Heel"]] = feet[:, k]
        pts[:, idx[f"{side}BigToe"]] = feet[:, k + 1]
        pts[:, idx[f"{side}SmallToe"]] += shift
    out.mkdir(parents=True, exist_ok=True)
    with TrcWriter(out / "ambicap.trc", float(meta["fps"]), marker_names=POSE2SIM_NAMES) as w:
        for fi, ti, p in zip(f[keep], t[keep], pts):
            w.write(int(fi), float(ti), p)
    (out / "run.json").write_text(json.dumps({"model": {"size": {"stature_m": meta["subject_height_m"]}}}))
    return out


REUSE = False  # --reuse: a run folder already complete is not tracked again


def track_run(out: Path, frames: int, seed: int, **inputs) -> Path:
    """``ambicap track --cues both --marker-names pose2sim --no-video`` of ``inputs`` into ``out``."""
    from ambicap import TrackerConfig
    from ambicap.app import track_files

    if REUSE and (out / "run.json").is_file() and json.loads((out / "run.json").read_text())["status"] == "complete":
        return out
    if out.exists():
        shutil.rmtree(out)
    track_files(
        out,
        TrackerConfig(seed=seed),
        inputs=dict(frames=slice(0, frames), **inputs),
        no_video=True,
        progress=False,
        cues="both",
        marker_names="pose2sim",
    )
    return out


def scene_dir(name: str, frames: int) -> Path:
    """``dance`` (or another scene of :mod:`benchmarks.scenes`), or ``walk4``: the shipped walk seen by
    four cameras (640x480, 30 fps, the default subject), rendered once into ``<results>/eval_opensim``."""
    from ambicap.mocap import default_motion_path

    from .scenes import SCENES, render_mocap, scene_paths

    if name == "walk4":
        out = results_dir() / "eval_opensim" / "scene_walk4"
        fps = SCENES["walk"].fps
        return render_mocap(default_motion_path(), "full", frames, out, fps=fps, size=(640, 480), n_cameras=4)
    return scene_paths([name], frames)[name]


def synthetic(scene_name: str, frames: int, seed: int, root: Path) -> dict:
    scene = scene_dir(scene_name, frames)
    meta = json.loads((scene / "scene.json").read_text())
    true_h = float(meta["subject_height_m"])
    ref = kinematics(reference_run(scene, frames, root / f"{scene_name}_truth"), progress=False)
    out = {
        "scene": scene_name,
        "frames": frames,
        "subject_height_m": true_h,
        "reference": {"scaled_height_m": ref.scaled_height_m, "rms_marker_error_mm": 1e3 * ref.rms_error_m},
    }
    cams = list(meta["cameras"])
    for label, cameras in ((f"{len(cams)}cam", cams), ("2cam", cams[:2])):
        run = track_run(root / f"{scene_name}_{label}", frames, seed, scene=scene, cameras=cameras)
        est = kinematics(run, progress=False)
        out[label] = {
            "cameras": cameras,
            "tracked_stature_m": est.height_m,
            "scaled_height_m": est.scaled_height_m,
            "height_error_mm": 1e3 * (est.scaled_height_m - true_h),
            "rms_marker_error_mm": 1e3 * est.rms_error_m,
            **compare(ref.motion, est.motion),
        }
    return out


def real(frames: int, seed: int, root: Path, runs: Path | None) -> dict:
    found = {}
    base = runs if runs is not None else results_dir() / "triangulate_baseline"
    for label in ("2cam", "4cam"):
        d = base / f"ambicap_both_{label}"
        if any(d.glob("*.trc")):
            found[label] = d
    source = "existing runs" if len(found) == 2 else "tracked here"
    if len(found) < 2:
        calib = REAL / "calibration" / "Calib.toml"
        vids = sorted((REAL / "videos").glob("cam*.mp4"))
        found = {
            "2cam": track_run(root / "real_2cam", frames, seed, calib=calib, videos=vids[:2]),
            "4cam": track_run(root / "real_4cam", frames, seed, calib=calib, videos=vids),
        }
    res = {}
    for label, d in found.items():
        work = root / f"real_{label}_kinematics"
        res[label] = kinematics(d, out_dir=work, progress=False)
    return {
        "source": source,
        "runs": {k: str(v) for k, v in found.items()},
        "scaled_height_m": {k: r.scaled_height_m for k, r in res.items()},
        "rms_marker_error_mm": {k: 1e3 * r.rms_error_m for k, r in res.items()},
        "2cam_vs_4cam": compare(res["4cam"].motion, res["2cam"].motion),
    }


def _print(name: str, c: dict) -> None:
    cells = "  ".join(f"{g} {v:.1f}" for g, v in c["mad_deg_groups"].items())
    print(f"{name:22s} {c['frames']:3d} frames  {cells}", flush=True)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default="walk4,dance", help="synthetic scenes (default walk4,dance)")
    ap.add_argument("--frames", type=int, default=60, help="frames of the synthetic scene (default 60)")
    ap.add_argument("--real-frames", type=int, default=100, help="frames of the real sequence when tracked here")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--real-runs", type=Path, default=None, help="folder of ambicap_both_2cam and _4cam")
    ap.add_argument("--no-real", action="store_true")
    ap.add_argument("--no-synthetic", action="store_true")
    ap.add_argument("--reuse", action="store_true", help="keep the complete runs of an earlier call (no tracking)")
    ap.add_argument("--smoke", action="store_true", help="6 frames of the four-camera walk, no real sequence")
    args = ap.parse_args(argv)
    if args.smoke:
        args.scenes, args.frames, args.no_real = "walk4", 6, True
    global REUSE
    REUSE = args.reuse
    root = results_dir() / "eval_opensim"
    root.mkdir(parents=True, exist_ok=True)
    figures: dict = {}
    if not args.no_synthetic:
        figures["synthetic"] = {}
        for name in args.scenes.split(","):
            s = figures["synthetic"][name] = synthetic(name, args.frames, args.seed, root)
            for label in [k for k in s if k.endswith("cam")]:
                _print(f"{name} {label} vs truth", s[label])
                print(f"{'':22s} height error {s[label]['height_error_mm']:+.0f} mm", flush=True)
    if not args.no_real:
        r = figures["real"] = real(args.real_frames, args.seed, root, args.real_runs)
        _print("real 2cam vs 4cam", r["2cam_vs_4cam"])
    path = write_json("eval_opensim/eval_opensim", figures)
    print(f"wrote {path}")
    return figures


if __name__ == "__main__":
    main()

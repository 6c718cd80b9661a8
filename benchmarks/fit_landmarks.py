"""Fit and check the MediaPipe 33 -> ambicap 17 mapping (:mod:`ambicap.cues.landmarks`) on synthetic scenes.

MediaPipe Pose runs (video mode, one detector per camera) on every camera of
scenes with ground truth: the two of the independent renderer
(``jumpturn2``, ``pointing3``) and ambicap's own ``walk, drink, reach, dance``
(rendered once by :mod:`benchmarks.eval_accuracy`'s recipe, cached). The
landmarks are cached per scene in ``<results>/fit_landmarks/<scene>.npz``.

1. :func:`ambicap.cues.landmarks.fit_offsets` fits the mapping's coefficients
   to the ground-truth keypoints projected into the same images (2D, pooled
   over scenes, cameras, frames; samples whose limbs are off by more than 20 %
   of the torso, i.e. left/right confusions of the detector, are left out);
2. per keypoint, the 3D error after DLT triangulation of the mapped keypoints
   across the scene's cameras, with the shipped :data:`~ambicap.cues.landmarks.OFFSETS`
   and with the raw landmarks (no offsets), mm, median over frames.

    python -m benchmarks.fit_landmarks [--frames 60] [--scenes jumpturn2,pointing3,walk,...]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from ambicap.body import KEYPOINT_INDEX, KEYPOINTS
from ambicap.io.scene import load_scene
from ambicap.io.tables import read_joints_csv

from ._common import results_dir, set_smoke, write_json
from .scenes import DEFAULT_TRACKING, scene_paths

LIMBS = [KEYPOINT_INDEX[f"{s}_{j}"] for s in "lr" for j in ("elbow", "wrist", "knee", "ankle")]


def video_of(scene_dir: Path, camera: str) -> Path:
    found = sorted((scene_dir / "videos").glob(f"{camera}.*"))
    if not found:
        raise FileNotFoundError(f"no video for camera {camera} in {scene_dir / 'videos'}")
    return found[0]


def detect_scene(scene_dir: Path, frames: int, cache: Path) -> dict:
    """Landmarks (C, T, 33, 2) px, visibilities (C, T, 33) of every camera, cached; NaN where nobody was found."""
    import cv2

    from ambicap.cues.mediapipe_pose import MediaPipePoseDetector

    scene = load_scene(scene_dir)
    names = scene.camera_names
    if cache.exists():
        z = np.load(cache)
        if z["xy"].shape[1] >= frames and list(z["cameras"]) == names:
            return {"xy": z["xy"][:, :frames], "vis": z["vis"][:, :frames], "cameras": names, "ms": float(z["ms"])}
    xy = np.full((len(names), frames, 33, 2), np.nan)
    vis = np.zeros((len(names), frames, 33))
    times = []
    for c, name in enumerate(names):
        cap = cv2.VideoCapture(str(video_of(scene_dir, name)))
        with MediaPipePoseDetector() as det:
            for t in range(frames):
                ok, img = cap.read()
                if not ok:
                    break
                t0 = time.perf_counter()
                out = det.landmarks(img)
                times.append(time.perf_counter() - t0)
                if out is not None:
                    xy[c, t], vis[c, t] = out[0], out[1]
        cap.release()
    ms = 1000 * float(np.median(times)) if times else float("nan")
    cache.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(cache, xy=xy, vis=vis, cameras=np.array(names), ms=ms)
    return {"xy": xy, "vis": vis, "cameras": names, "ms": ms}


def ground_truth(scene_dir: Path, frames: int) -> tuple[np.ndarray, np.ndarray]:
    """GT joints (T, 17, 3) m and their projections (C, T, 17, 2) px (distorted) into the scene's cameras."""
    scene = load_scene(scene_dir)
    _, _, joints = read_joints_csv(scene_dir / "groundtruth" / "joints.csv")
    joints = joints[:frames]
    uv = np.stack([np.asarray(scene.rig[n].project(joints), float) for n in scene.camera_names])
    return joints, uv


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--scenes", default=",".join(DEFAULT_TRACKING))
    ap.add_argument("--scene-dir", default=None, help="folder of our rendered scenes (default <results>/scenes)")
    ap.add_argument("--smoke", action="store_true", help="3 frames of one scene")
    args = ap.parse_args(argv)
    if args.smoke:
        set_smoke()
        args.frames, args.scenes = 3, "walk"
    from ambicap.cues.landmarks import OFFSETS, fit_offsets, landmarks_to_keypoints, mapping_matrix

    out_dir = results_dir() / "fit_landmarks"
    scene_root = Path(args.scene_dir) if args.scene_dir else results_dir() / "scenes"
    dirs = scene_paths(args.scenes, max(args.frames, 2), scene_root)
    data = {}
    for name, d in dirs.items():
        det = detect_scene(d, args.frames, out_dir / f"{name}.npz")
        joints, uv = ground_truth(d, args.frames)
        n = min(det["xy"].shape[1], len(joints))
        data[name] = (det, joints[:n], uv[:, :n])
        found = np.isfinite(det["xy"][..., 0, 0]).mean()
        cams = len(det["cameras"])
        print(f"{name}: {cams} cameras, {n} frames, detected in {100 * found:.0f} %, {det['ms']:.1f} ms/image")

    # 1. the fit, 2D, pooled; limb-swapped samples out.
    lms, tgs = [], []
    for det, _, uv in data.values():
        C, T = uv.shape[:2]
        lm = det["xy"][:, :T].reshape(C * T, 33, 2)
        tg = uv.reshape(C * T, 17, 2)
        kp0, _ = landmarks_to_keypoints(lm, np.ones((C * T, 33)))
        torso = np.linalg.norm(tg[:, KEYPOINT_INDEX["neck"]] - tg[:, KEYPOINT_INDEX["pelvis"]], axis=1)
        found = np.isfinite(lm).all((1, 2)) & np.isfinite(tg).all((1, 2))
        limb_err = np.full(len(lm), np.inf)
        limb_err[found] = np.median(np.linalg.norm(kp0[found][:, LIMBS] - tg[found][:, LIMBS], axis=2), axis=1)
        good = limb_err < 0.2 * torso
        lms.append(lm[good])
        tgs.append(tg[good])
    lm_all, tg_all = np.concatenate(lms), np.concatenate(tgs)
    fitted, rms = fit_offsets(lm_all, tg_all)
    n_all = sum(det["xy"].shape[0] * len(j) for det, j, _ in data.values())
    print(f"\nfit on {len(lm_all)} of {n_all} camera-frames (those with the limbs off by > 20 % torso left out):")
    print("| coefficient | fitted | shipped | RMS residual px |\n|---|---|---|---|")
    for k, v in fitted.items():
        print(f"| {k} | {v:+.3f} | {OFFSETS[k]:+.3f} | {rms[k]:.1f} |")

    # 2. per keypoint 3D error after triangulation, mm.
    zero = {k: 0.0 for k in OFFSETS}
    variants = {"shipped": mapping_matrix(), "fitted": mapping_matrix(fitted), "raw": mapping_matrix(zero)}
    per_scene: dict[str, dict[str, list[float]]] = {}
    for name, (det, joints, _) in data.items():
        rig = load_scene(dirs[name]).rig
        T = len(joints)
        per_scene[name] = {}
        for vname, W in variants.items():
            kp, conf = landmarks_to_keypoints(det["xy"][:, :T], det["vis"][:, :T], W)
            X, _ = rig.triangulate(kp, valid=conf > 0.5)
            err = np.linalg.norm(X - joints, axis=2) * 1000
            per_scene[name][vname] = [
                float(np.nanmedian(err[:, j])) if np.isfinite(err[:, j]).any() else float("nan") for j in range(17)
            ]
    print("\nmedian 3D error per keypoint after triangulation (mm), shipped offsets / raw landmarks:")
    print("| keypoint | " + " | ".join(per_scene) + " |\n|---|" + "---|" * len(per_scene))
    for j, k in enumerate(KEYPOINTS):
        cells = [f"{per_scene[s]['shipped'][j]:.0f} / {per_scene[s]['raw'][j]:.0f}" for s in per_scene]
        print(f"| {k} | " + " | ".join(cells) + " |")
    result = {
        "frames": args.frames,
        "fitted": fitted,
        "rms_px": rms,
        "shipped": dict(OFFSETS),
        "per_scene_mm": per_scene,
        "ms_per_image": {s: data[s][0]["ms"] for s in data},
    }
    write_json("fit_landmarks", result)
    return result


if __name__ == "__main__":
    main()

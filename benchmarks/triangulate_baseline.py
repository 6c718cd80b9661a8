r"""The plain learned-keypoint pipeline (Pose2Sim-style) on the real sequence, and the figures to compare ambicap with.

The baseline is what a user of Pose2Sim, FreeMoCap or anipose gets with the
same detector: MediaPipe Pose (:mod:`ambicap.cues.mediapipe_pose`, video mode,
one tracker per camera, fed the 360x640 working-size image) on every camera,
the 33 landmarks mapped onto ambicap's 17 keypoints
(:mod:`ambicap.cues.landmarks`), and each keypoint triangulated by DLT
(:meth:`ambicap.cameras.CameraRig.triangulate`) from every camera that detected
it with a confidence of at least 0.3 (Pose2Sim's default likelihood
threshold), no model, no outlier rejection. ``baseline+filter`` is the same
followed by Pose2Sim's default smoothing, a zero-phase 4th-order Butterworth
low-pass at 6 Hz per coordinate (ambicap smooths its file runs the same way).

Camera sets on ``ambicap/data/real/pose2sim_balancing`` (100 frames, 60 fps):
``2cam`` = cam_01 + cam_02, ``3cam`` = cam_01 + cam_02 + cam_04, ``4cam`` =
all four. cam_03 is the evaluation camera: held out of the 2- and 3-camera
sets; in the 4-camera set it is used for the estimate, so its figures there
are not held out (they say how well the estimate fits a camera it saw).

Metrics (:func:`joint_metrics`, for any ``(T, 17, 3)`` joints array, so
ambicap's ``joints.csv`` is scored by the same code):

* ``iou``: the median over frames of :math:`|M \cap S| / |M \cup S|` in cam_03,
  :math:`S` the silhouette of ambicap's own cue front end for that camera (the
  reference of :mod:`ambicap.app.holdout`, the same for every method), :math:`M`
  the body drawn on the joints (:func:`skeleton_mask`: ambicap's truncated
  elliptic cones, template radii scaled to the skeleton's size, placed along
  the bones, no fit; the feet are not drawn as the 17 keypoints do not say
  where the toes point);
* ``iou_person_mask``: the same against cam_03's own MediaPipe person mask (> 0.5), a
  second reference: the background-subtraction silhouette of this sequence
  is fragmented (bare torso against pale walls) and keeps ghosts of the
  subject where the learned background saw them;
* ``kp_px``: the median distance (full-resolution px) between cam_03's own
  MediaPipe keypoints (confidence >= 0.5) and the reprojection of the 3D joints:
  needs no silhouette;
* ``jitter``: mean frame-to-frame acceleration :math:`|J_{t+1} - 2J_t + J_{t-1}| f^2` over all
  keypoints, m/s^2 (:func:`ambicap.eval.jitter`), and ``jitter_median_ms2`` the median over frames
  of the per-frame mean (a re-initialisation's single jump does not dominate it);
* ``bone_std_mm``: mean over the 16 bones of the standard deviation over time of the bone length, mm;
* ``agreement_mm``: mean per-joint distance between the 2-camera and 4-camera estimates;
* ``ms_per_frame``: detection of the set's cameras (one after the other) plus triangulation.

Detections (and the reference silhouettes) are cached per video and frame in
``<results>/triangulate_baseline/`` so reruns are fast.

    python -m benchmarks.triangulate_baseline [--frames 100] [--ambicap-run LABEL:DIR ...] [--track learned,both]

``--ambicap-run`` scores an ``ambicap track``/``evaluate`` output folder
(its cameras from ``run.json``); ``--track`` runs ambicap (``evaluate`` with
cam_03 held out on the 2-camera set, ``track`` on all four) with ``--cues
MODE`` first: ``paper`` (the paper's cues) always, ``learned`` and ``both``
when the CLI has that option (else they are skipped with a message).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from ambicap.body import BONE_INDEX, DEFAULT_DIMENSIONS, KEYPOINT_INDEX, KEYPOINTS, BodyDimensions
from ambicap.eval import jitter
from ambicap.eval.metrics import mask_iou

from ._common import results_dir, set_smoke, write_json

REAL = Path(__file__).resolve().parents[1] / "ambicap" / "data" / "real" / "pose2sim_balancing"
CALIB = REAL / "calibration" / "Calib.toml"
CAMERAS = ("cam_01", "cam_02", "cam_03", "cam_04")
HOLDOUT = "cam_03"
SETS = {"2cam": ("cam_01", "cam_02"), "3cam": ("cam_01", "cam_02", "cam_04"), "4cam": CAMERAS}
CONF_MIN = 0.3  # Pose2Sim's likelihood_threshold_triangulation
REFERENCE_CONF = 0.5  # held-out keypoints used as the model-free reference


# ------------------------------------------------------------------ drawing
def _frame(ez: np.ndarray, lateral: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit (ey, ex) across the axis ``ez``, ey along ``lateral`` (any perpendicular where it is parallel)."""
    ey = lateral - ez * (lateral @ ez)
    n = np.linalg.norm(ey)
    if not np.isfinite(n) or n < 1e-6:
        ey = np.cross(ez, [0.0, 0.0, 1.0] if abs(ez[2]) < 0.9 else [1.0, 0.0, 0.0])
        n = np.linalg.norm(ey)
    ey = ey / n
    return ey, np.cross(ey, ez)


def body_segments(
    joints: np.ndarray, d: BodyDimensions
) -> list[tuple[np.ndarray, np.ndarray, float, float, float, np.ndarray]]:
    """ambicap's cones (:meth:`ambicap.body.BodyModel._build_segments`) placed on 17 keypoints, no fit.

    Returns ``(p0, p1, r0, r1, aspect, lateral)`` per segment whose keypoints are known: the ends (m),
    the radii across ``lateral`` and the ratio of the other semi-axis (as in :mod:`ambicap.body.dimensions`).
    """
    J = {k: joints[i] for k, i in KEYPOINT_INDEX.items()}
    segs = []

    def add(p0, p1, r0, r1, aspect=1.0, lateral=(0.0, 0.0, 1.0)):
        p0, p1, lat = np.asarray(p0, float), np.asarray(p1, float), np.asarray(lateral, float)
        if np.isfinite(p0).all() and np.isfinite(p1).all() and np.linalg.norm(p1 - p0) > 1e-6:
            segs.append((p0, p1, float(r0), float(r1), float(aspect), lat))

    up = J["neck"] - J["pelvis"]
    hips = J["l_hip"] - J["r_hip"]
    shoulders = J["l_shoulder"] - J["r_shoulder"]
    top = 1.0 - 0.2 * d.shoulder_drop / d.torso
    add(J["pelvis"] - 0.10 * up, J["pelvis"] + 0.40 * up, d.pelvis_radius, d.waist_radius, d.torso_aspect, hips)
    add(J["pelvis"] + 0.40 * up, J["pelvis"] + top * up, d.waist_radius, d.chest_radius, d.torso_aspect, shoulders)
    hv = J["head"] - J["neck"]
    hu = hv / np.linalg.norm(hv) if np.isfinite(hv).all() and np.linalg.norm(hv) > 1e-6 else np.full(3, np.nan)
    r = d.head_radius
    add(J["pelvis"] + top * up, J["head"] - 0.5 * r * hu, d.neck_radius, d.neck_radius)
    add(J["head"] - 1.05 * r * hu, J["head"] + 1.2 * r * hu, 0.8 * r, 0.9 * r, 1.15, shoulders)
    for s in "lr":
        add(J[f"{s}_shoulder"], J[f"{s}_elbow"], *d.upper_arm_radius)
        add(J[f"{s}_elbow"], J[f"{s}_wrist"], *d.forearm_radius)
        hd = J[f"{s}_hand"] - J[f"{s}_wrist"]
        n = np.linalg.norm(hd)
        if np.isfinite(n) and n > 1e-6:
            add(J[f"{s}_wrist"], J[f"{s}_wrist"] + d.hand * hd / n, d.hand_radius, 0.8 * d.hand_radius)
        add(J[f"{s}_hip"], J[f"{s}_knee"], *d.thigh_radius)
        add(J[f"{s}_knee"], J[f"{s}_ankle"], *d.shin_radius)
    return segs


def skeleton_mask(joints: np.ndarray, camera, dims: BodyDimensions, n_ring: int = 16) -> np.ndarray:
    """(H, W) bool: the cones of :func:`body_segments` on ``joints`` (17, 3) projected into ``camera``.

    A truncated elliptic cone is convex, so its image is the convex hull of the images of its two end
    ellipses (sampled at ``n_ring`` points each), filled per segment.
    """
    import cv2

    mask = np.zeros((camera.height, camera.width), np.uint8)
    th = np.linspace(0, 2 * np.pi, n_ring, endpoint=False)
    c, s = np.cos(th)[:, None], np.sin(th)[:, None]
    pts, owners = [], []
    for i, (p0, p1, r0, r1, aspect, lat) in enumerate(body_segments(np.asarray(joints, float), dims)):
        ez = (p1 - p0) / np.linalg.norm(p1 - p0)
        ey, ex = _frame(ez, lat)
        for p, r in ((p0, r0), (p1, r1)):
            pts.append(p + r * (c * ey + aspect * s * ex))
            owners.append(np.full(n_ring, i))
    if not pts:
        return mask.astype(bool)
    P, own = np.concatenate(pts), np.concatenate(owners)
    uv, depth = camera.project(P, return_depth=True)
    uv, depth = np.asarray(uv, float), np.asarray(depth, float)
    for i in np.unique(own):
        sel = own == i
        if (depth[sel] <= 0).any() or not np.isfinite(uv[sel]).all():
            continue
        hull = cv2.convexHull(np.round(uv[sel]).astype(np.int32))
        cv2.fillConvexPoly(mask, hull, 1)
    return mask.astype(bool)


def skeleton_dimensions(joints: np.ndarray) -> BodyDimensions:
    """The template scaled to the median size of a skeleton track ``(T, 17, 3)`` (thighs, shins, arms, torso)."""
    d = DEFAULT_DIMENSIONS
    pairs = [("pelvis", "neck", d.torso)]
    for s in "lr":
        pairs += [(f"{s}_hip", f"{s}_knee", d.thigh), (f"{s}_knee", f"{s}_ankle", d.shin)]
        pairs += [(f"{s}_shoulder", f"{s}_elbow", d.upper_arm), (f"{s}_elbow", f"{s}_wrist", d.forearm)]
    J = np.asarray(joints, float)
    est = sum(
        np.nanmedian(np.linalg.norm(J[:, KEYPOINT_INDEX[a]] - J[:, KEYPOINT_INDEX[b]], axis=1)) for a, b, _ in pairs
    )
    factor = est / sum(t for _, _, t in pairs)
    if not np.isfinite(factor) or not 0.3 < factor < 2.0:
        return d
    return d.scaled_by(float(factor))


# ------------------------------------------------------------------ metrics
def bone_std_mm(joints: np.ndarray) -> float:
    """Mean over the bones of the standard deviation over time of the bone length, mm (NaN frames left out)."""
    J = np.asarray(joints, float)
    stds = []
    for a, b in BONE_INDEX:
        L = np.linalg.norm(J[:, a] - J[:, b], axis=1)
        L = L[np.isfinite(L)]
        if len(L) >= 2:
            stds.append(np.std(L))
    return 1000 * float(np.mean(stds)) if stds else float("nan")


def jitter_ms2(joints: np.ndarray, fps: float) -> float:
    """Mean frame-to-frame acceleration over all keypoints, m/s^2."""
    return jitter(np.asarray(joints, float), KEYPOINTS) * fps**2


def jitter_median_ms2(joints: np.ndarray, fps: float) -> float:
    """Median over frames of the mean acceleration of the keypoints, m/s^2: a few jumps do not dominate it."""
    J = np.asarray(joints, float)
    if len(J) < 3:
        return float("nan")
    acc = np.linalg.norm(J[2:] - 2.0 * J[1:-1] + J[:-2], axis=-1) * fps**2
    per_frame = acc.mean(1)
    ok = np.isfinite(per_frame)
    return float(np.median(per_frame[ok])) if ok.any() else float("nan")


def agreement_mm(a: np.ndarray, b: np.ndarray) -> float:
    """Mean per-joint distance between two estimates of the same frames, mm (pairs with a NaN left out)."""
    d = np.linalg.norm(np.asarray(a, float) - np.asarray(b, float), axis=-1)
    return 1000 * float(np.nanmean(d)) if np.isfinite(d).any() else float("nan")


def reprojection_px(joints: np.ndarray, camera, keypoints: np.ndarray, confidence: np.ndarray) -> float:
    """Median distance (px) between ``keypoints`` (T, 17, 2) seen by ``camera`` and the projected ``joints``."""
    uv = np.asarray(camera.project(np.asarray(joints, float)), float)
    d = np.linalg.norm(uv - keypoints, axis=-1)
    ok = np.isfinite(d) & (np.asarray(confidence) >= REFERENCE_CONF)
    return float(np.median(d[ok])) if ok.any() else float("nan")


def joint_metrics(joints: np.ndarray, fps: float, reference: dict | None = None) -> dict:
    """The figures of one estimate ``(T, 17, 3)`` (m): jitter, bone std and, with ``reference``, IoU and kp_px.

    reference : {"camera": full-size camera, "keypoints" (T, 17, 2), "confidence" (T, 17),
    "work_camera": working-size camera, "silhouettes" (T, h, w) bool or None per frame, optionally
    "person_masks" (T, h, w) bool: a second reference, giving ``iou_person_mask``}.
    """
    J = np.asarray(joints, float)
    out = {
        "frames": len(J),
        "estimated": int(np.isfinite(J).all((1, 2)).sum()),
        "jitter_ms2": jitter_ms2(J, fps),
        "jitter_median_ms2": jitter_median_ms2(J, fps),
        "bone_std_mm": bone_std_mm(J),
    }
    if reference is not None:
        n = min(len(J), len(reference["keypoints"]))
        out["kp_px"] = reprojection_px(
            J[:n], reference["camera"], reference["keypoints"][:n], reference["confidence"][:n]
        )
        dims = skeleton_dimensions(J)
        ious, ious_mask = [], []
        masks = reference.get("person_masks")
        for t in range(n):
            sil = reference["silhouettes"][t]
            if sil is None or not np.isfinite(J[t]).any():
                continue
            drawn = skeleton_mask(J[t], reference["work_camera"], dims)
            ious.append(mask_iou(drawn, sil))
            if masks is not None and masks[t].any():
                ious_mask.append(mask_iou(drawn, masks[t]))
        out["iou"] = float(np.median(ious)) if ious else float("nan")
        out["iou_frames"] = len(ious)
        if masks is not None:
            out["iou_person_mask"] = float(np.median(ious_mask)) if ious_mask else float("nan")
    return out


# ------------------------------------------------------------------ data
def smooth_joints(joints: np.ndarray, fps: float, cutoff_hz: float = 6.0) -> np.ndarray:
    """Pose2Sim's smoothing: zero-phase 4th-order Butterworth per coordinate, each keypoint's runs on their own."""
    from ambicap.filters.smoothing import ButterworthSmoother

    sm = ButterworthSmoother(order=4, cutoff_hz=cutoff_hz)
    J = np.array(joints, float, copy=True)
    for k in range(J.shape[1]):
        J[:, k] = sm.smooth(J[:, k], fps)
    return J


def _save_masks(path: Path, masks: list[np.ndarray]) -> None:
    S = np.stack(masks)
    np.savez_compressed(path, bits=np.packbits(S.reshape(len(S), -1), axis=1), shape=np.array(S.shape[1:]))


def _load_masks(path: Path) -> list[np.ndarray]:
    z = np.load(path)
    h, w = (int(v) for v in z["shape"])
    return list(np.unpackbits(z["bits"], axis=1)[:, : h * w].reshape(-1, h, w).astype(bool))


def collect(frames: int, cache: Path, max_side: int = 640) -> dict:
    """Per camera MediaPipe keypoints (C, T, 17, 2), confidences, per-image ms; cam_03's reference silhouettes
    and its MediaPipe person masks (> 0.5, working size).

    Cached in ``cache`` (``detections.npz``, ``silhouettes_cam_03.npz``, ``person_masks_cam_03.npz``).
    """
    import cv2

    from ambicap.app.track import open_for_tracking
    from ambicap.cues.mediapipe_pose import MediaPipePoseDetector
    from ambicap.pipeline import background_samples_of, extractor_for_inputs

    det_file, sil_file = cache / "detections.npz", cache / f"silhouettes_{HOLDOUT}.npz"
    mask_file = cache / f"person_masks_{HOLDOUT}.npz"
    have = det_file.exists() and sil_file.exists() and mask_file.exists()
    if have:
        z = np.load(det_file)
        have = z["xy"].shape[1] >= frames and int(z["max_side"]) == max_side
    inp, reopen = open_for_tracking(
        calib=str(CALIB), videos=[str(REAL / "videos" / f"cam0{i}.mp4") for i in range(1, 5)]
    )
    try:
        rig = inp.rig
        fps = float(inp.fps)
        if have:
            ex = extractor_for_inputs(inp, [HOLDOUT])  # for its working camera only
            return {
                "xy": z["xy"][:, :frames],
                "conf": z["conf"][:, :frames],
                "ms": z["ms"][:, :frames],
                "silhouettes": _load_masks(sil_file)[:frames],
                "person_masks": _load_masks(mask_file)[:frames],
                "rig": rig,
                "work_camera": ex.rig[0],
                "fps": fps,
            }
        names = list(inp.camera_names)
        assert tuple(names) == CAMERAS, names
        samples = background_samples_of(inp, reopen, 25)
        ex = extractor_for_inputs(inp, [HOLDOUT], background_samples=samples)
        dets = [MediaPipePoseDetector(max_side=max_side) for _ in names]
        C = len(names)
        xy = np.full((C, frames, 17, 2), np.nan)
        conf = np.zeros((C, frames, 17))
        ms = np.full((C, frames), np.nan)
        sils: list[np.ndarray] = []
        masks: list[np.ndarray] = []
        wc = ex.rig[0]
        h = names.index(HOLDOUT)
        for t, (_, ts, images) in enumerate(inp):
            if t >= frames:
                break
            for c, n in enumerate(names):
                t0 = time.perf_counter()
                k = dets[c].detect(images[n])
                ms[c, t] = 1000 * (time.perf_counter() - t0)
                if k is not None:
                    xy[c, t], conf[c, t] = k.xy, k.confidence
                if c == h:
                    m = None if k is None else k.mask
                    masks.append(
                        np.zeros((wc.height, wc.width), bool)
                        if m is None
                        else cv2.resize(m, (wc.width, wc.height), interpolation=cv2.INTER_AREA) > 0.5
                    )
            cues = ex.process([images[HOLDOUT]], t=ts)
            sil = cues.silhouettes[0]
            sils.append(np.zeros((ex.rig[0].height, ex.rig[0].width), bool) if sil is None else sil > 0.5)
        for d in dets:
            d.close()
    finally:
        inp.close()
    cache.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(det_file, xy=xy, conf=conf, ms=ms, cameras=np.array(names), max_side=max_side)
    _save_masks(sil_file, sils)
    _save_masks(mask_file, masks)
    return {
        "xy": xy,
        "conf": conf,
        "ms": ms,
        "silhouettes": sils,
        "person_masks": masks,
        "rig": rig,
        "work_camera": ex.rig[0],
        "fps": fps,
    }


def triangulate(rig, xy: np.ndarray, conf: np.ndarray, cameras) -> tuple[np.ndarray, float]:
    """DLT of every keypoint from the ``cameras`` that saw it (confidence >= 0.3): (T, 17, 3) m and ms per frame."""
    from ambicap.cameras import CameraRig

    idx = [CAMERAS.index(c) for c in cameras]
    sub = CameraRig([rig[c] for c in cameras])
    t0 = time.perf_counter()
    X, _ = sub.triangulate(xy[idx], valid=conf[idx] >= CONF_MIN)
    return X, 1000 * (time.perf_counter() - t0) / max(1, xy.shape[1])


def time_detector(n_frames: int) -> dict:
    """ms per image at full size and at the working size, and ms per 4-camera frame one after the other
    or in 4 threads: every variant has its own trackers, all run on the same frames, interleaved."""
    import cv2

    from ambicap.cues.learned import DetectorSet
    from ambicap.cues.mediapipe_pose import MediaPipePoseDetector

    caps = [cv2.VideoCapture(str(REAL / "videos" / f"cam0{i}.mp4")) for i in range(1, 5)]
    frames = [[cap.read()[1] for cap in caps] for _ in range(n_frames)]
    for cap in caps:
        cap.release()
    full = [MediaPipePoseDetector(max_side=None) for _ in caps]
    work = [MediaPipePoseDetector(max_side=640) for _ in caps]
    seq, par = DetectorSet(4, threads=0), DetectorSet(4, threads=4)
    t_full, t_work, t_seq, t_par = [], [], [], []
    for imgs in frames:
        for c, img in enumerate(imgs):
            t0 = time.perf_counter()
            full[c].detect(img)
            t_full.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            work[c].detect(img)
            t_work.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        seq.detect(imgs)
        t_seq.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        par.detect(imgs)
        t_par.append(time.perf_counter() - t0)
    for d in (*full, *work, seq, par):
        d.close()
    skip = min(2, n_frames - 1)  # the first frames run the person detector and warm up the graph

    def med(v, per):
        return 1000 * float(np.median(np.asarray(v).reshape(-1, per)[skip:]))

    return {
        "frames": n_frames,
        "ms_per_image_full_1080x1920": med(t_full, 4),
        "ms_per_image_working_360x640": med(t_work, 4),
        "ms_per_frame_4cam_sequential": med(t_seq, 1),
        "ms_per_frame_4cam_threads": med(t_par, 1),
    }


# ------------------------------------------------------------------ ambicap runs
def read_run(path: Path) -> tuple[np.ndarray, list[str], dict]:
    """(joints (T, 17, 3) by frame number, tracked cameras, run.json) of an ``ambicap track`` output folder."""
    from ambicap.io.tables import read_joints_csv

    run = json.loads((path / "run.json").read_text()) if (path / "run.json").exists() else {}
    frames, _, joints = read_joints_csv(path / "joints.csv")
    T = int(frames.max()) + 1 if len(frames) else 0
    J = np.full((T, 17, 3), np.nan)
    J[frames] = joints
    return J, list(run.get("cameras") or []), run


def cli_has_cues() -> bool:
    """Whether ``ambicap evaluate`` has the ``--cues`` option (the learned cue in the tracker)."""
    out = subprocess.run(
        [sys.executable, "-m", "ambicap.cli", "evaluate", "--help"], capture_output=True, text=True, check=False
    )
    return "--cues" in out.stdout


def track_runs(modes: list[str], frames: int, out: Path) -> list[str]:
    """ambicap with ``--cues MODE`` (``paper``: the paper's cues) on the 2-camera set (``evaluate``,
    cam_03 held out) and on all four (``track``); the LABEL:DIR of each finished run."""
    has_cues = cli_has_cues()
    done = []
    for mode in modes:
        if mode != "paper" and not has_cues:
            print(f"ambicap has no --cues option yet (the learned cue in the tracker): --track {mode} skipped")
            continue
        for key in ("2cam", "4cam"):
            d = out / f"ambicap_{mode}_{key}"
            cams = [*SETS[key], HOLDOUT] if key == "2cam" else list(SETS[key])
            videos = [str(REAL / "videos" / f"cam0{CAMERAS.index(c) + 1}.mp4") for c in cams]
            command = "evaluate" if key == "2cam" else "track"
            cmd = [sys.executable, "-m", "ambicap.cli", command, "--calib", str(CALIB), "--videos", *videos]
            cmd += ["--cameras", ",".join(cams), "--frames", f"0:{frames}", "--out", str(d), "--no-video"]
            cmd += (["--cues", mode] if has_cues else []) + (["--holdout", HOLDOUT] if key == "2cam" else [])
            print(" ".join(cmd[1:]))
            res = subprocess.run(cmd, check=False)
            if res.returncode == 0:
                done.append(f"{mode}:{d}")
            else:
                print(f"ambicap --cues {mode} ({key}) failed with exit status {res.returncode}")
    return done


def write_overlay(path: Path, methods: dict[str, np.ndarray], frames: list[int], work_camera, silhouettes) -> None:
    """A PNG grid: one row per frame, one column per method, in the held-out camera (working size).

    Each tile: the image dimmed, the reference silhouette's outline (green), the body drawn on the
    method's joints (red, see :func:`skeleton_mask`) and its skeleton (white), the frame's IoU.
    """
    import cv2

    from ambicap.body import BONE_INDEX

    cap = cv2.VideoCapture(str(REAL / "videos" / f"cam0{CAMERAS.index(HOLDOUT) + 1}.mp4"))
    w, h = work_camera.width, work_camera.height
    rows = []
    dims = {name: skeleton_dimensions(J) for name, J in methods.items()}
    for t in frames:
        cap.set(cv2.CAP_PROP_POS_FRAMES, t)
        ok, img = cap.read()
        if not ok:
            continue
        base = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA) // 2
        sil = silhouettes[t].astype(np.uint8)
        contours, _ = cv2.findContours(sil, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        tiles = []
        for name, J in methods.items():
            tile = base.copy()
            m = skeleton_mask(J[t], work_camera, dims[name])
            tile[m] = (0.5 * tile[m] + [0, 0, 127]).astype(np.uint8)
            cv2.drawContours(tile, contours, -1, (0, 255, 0), 1)
            uv = np.asarray(work_camera.project(J[t]), float)
            for a, b in BONE_INDEX:
                if np.isfinite(uv[[a, b]]).all():
                    pa, pb = tuple(int(v) for v in uv[a]), tuple(int(v) for v in uv[b])
                    cv2.line(tile, pa, pb, (255, 255, 255), 2, cv2.LINE_AA)
            iou = mask_iou(m, silhouettes[t])
            label = f"{name}  frame {t}  IoU {iou:.2f}" if iou is not None else f"{name}  frame {t}"
            cv2.putText(tile, label, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
            tiles.append(tile)
        rows.append(np.hstack(tiles))
    cap.release()
    if rows:
        path.parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(path), np.vstack(rows))


# ------------------------------------------------------------------ main
def _row(name: str, m: dict) -> str:
    def f(k, fmt):
        v = m.get(k)
        return fmt.format(v) if isinstance(v, int | float) and np.isfinite(v) else "-"

    cells = [
        f("iou", "{:.3f}"),
        f("iou_person_mask", "{:.3f}"),
        f("kp_px", "{:.1f}"),
        f("agreement_mm", "{:.0f}"),
        f("jitter_ms2", "{:.1f}"),
        f("jitter_median_ms2", "{:.1f}"),
        f("bone_std_mm", "{:.1f}"),
        f("ms_per_frame", "{:.0f}"),
        f"{m.get('estimated', '-')}/{m.get('frames', '-')}",
        f("model_iou_holdout_csv", "{:.3f}"),
    ]
    return f"| {name} | " + " | ".join(cells) + " |"


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--time-frames", type=int, default=12, help="frames of the detector timing (0: skip)")
    ap.add_argument("--ambicap-run", action="append", default=[], metavar="LABEL:DIR", help="score a track output")
    ap.add_argument("--track", default="", help="comma list of --cues modes to run ambicap with first (learned,both)")
    ap.add_argument("--overlay", default="", metavar="NAME,NAME", help="methods to draw side by side (table names)")
    ap.add_argument("--overlay-frames", default="10,50,90", help="frames of the overlay PNG")
    ap.add_argument("--smoke", action="store_true", help="3 frames, no timing")
    args = ap.parse_args(argv)
    if args.smoke:
        set_smoke()
        args.frames, args.time_frames = 3, 0
        args.overlay_frames = "1"
    out = results_dir() / "triangulate_baseline"
    data = collect(args.frames, out)
    fps, rig = data["fps"], data["rig"]
    h = CAMERAS.index(HOLDOUT)
    reference = {
        "camera": rig[HOLDOUT],
        "keypoints": data["xy"][h],
        "confidence": data["conf"][h],
        "work_camera": data["work_camera"],
        "silhouettes": data["silhouettes"],
        "person_masks": data["person_masks"],
    }
    det_ms = np.nanmedian(data["ms"][:, 2:], axis=1) if data["ms"].shape[1] > 2 else np.nanmedian(data["ms"], axis=1)
    results: dict = {"frames": args.frames, "fps": fps, "holdout": HOLDOUT, "methods": {}}
    tracks: dict[str, np.ndarray] = {}
    for variant in ("baseline", "baseline+filter"):
        est = {}
        for key, cams in SETS.items():
            X, tri_ms = triangulate(rig, data["xy"], data["conf"], cams)
            if variant == "baseline+filter":
                X = smooth_joints(X, fps)
            est[key] = X
            tracks[f"{variant} {key}"] = X
            m = joint_metrics(X, fps, reference)
            m["ms_per_frame"] = float(sum(det_ms[CAMERAS.index(c)] for c in cams) + tri_ms)
            m["held_out"] = HOLDOUT not in cams
            results["methods"][f"{variant} {key}"] = m
        results["methods"][f"{variant} 2cam"]["agreement_mm"] = agreement_mm(est["2cam"], est["4cam"])
        results["methods"][f"{variant} 3cam"]["agreement_mm"] = agreement_mm(est["3cam"], est["4cam"])
        np.save(out / f"{variant.replace('+', '_')}_joints.npy", np.stack([est[k] for k in SETS]))

    runs = list(args.ambicap_run) + track_runs([m for m in args.track.split(",") if m], args.frames, out)
    groups: dict[str, dict[str, np.ndarray]] = {}
    for spec in runs:
        label, _, path = spec.rpartition(":")
        path = Path(path)
        J, cams, run = read_run(path)
        J = J[: args.frames]
        key = f"{len(cams)}cam" if cams else "?cam"
        m = joint_metrics(J, fps, reference)
        m["held_out"] = HOLDOUT not in cams
        if run.get("processing_fps"):
            m["ms_per_frame"] = 1000.0 / float(run["processing_fps"])
        if run.get("holdout_iou") is not None:
            m["model_iou_holdout_csv"] = float(run["holdout_iou"])
        name = f"ambicap {label or path.name} {key}"
        results["methods"][name] = m
        tracks[name] = J
        groups.setdefault(label or path.name, {})[key] = J
    for label, by_key in groups.items():
        if "4cam" in by_key:
            for key in ("2cam", "3cam"):
                if key in by_key:
                    n = min(len(by_key[key]), len(by_key["4cam"]))
                    a = agreement_mm(by_key[key][:n], by_key["4cam"][:n])
                    results["methods"][f"ambicap {label} {key}"]["agreement_mm"] = a

    if args.overlay:
        names = [n.strip() for n in args.overlay.split(",") if n.strip()]
        missing = [n for n in names if n not in tracks]
        if missing:
            raise SystemExit(f"--overlay: no method named {missing}; the methods are {sorted(tracks)}")
        frames = [int(f) for f in args.overlay_frames.split(",") if f.strip()]
        png = out / "overlay.png"
        write_overlay(png, {n: tracks[n] for n in names}, frames, data["work_camera"], data["silhouettes"])
        results["overlay"] = str(png)
        print(f"overlay: {png}")
    if args.time_frames:
        results["detector_timing"] = time_detector(args.time_frames)
    results["detector_ms_per_image_working"] = {c: float(v) for c, v in zip(CAMERAS, det_ms)}
    print(
        f"\nreal sequence, {args.frames} frames at {fps:.0f} fps; IoU and kp_px in {HOLDOUT} "
        f"(held out of the 2cam and 3cam sets, used by the 4cam set)"
    )
    print(
        "| method | IoU | IoU vs MediaPipe mask | kp px | 2cam/3cam vs 4cam mm | jitter m/s^2 | jitter median m/s^2 "
        "| bone std mm | ms/frame | estimated | model IoU (holdout.csv) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, m in results["methods"].items():
        print(_row(name, m))
    if "detector_timing" in results:
        print("\ndetector timing:", json.dumps(results["detector_timing"], indent=1))
    write_json("triangulate_baseline", results)
    return results


if __name__ == "__main__":
    main()

"""Intrinsics from real board images: ``ambicap calibrate`` without extrinsics against OpenCV and Qualisys.

Data: the Pose2Sim demo's checkerboard views (``pose2sim_calibration/intrinsics/cam01..cam04``, 1088x1920 portrait
phone cameras, 7 views each of a 4x7-inner-corner board with 60 mm squares) and the Qualisys calibration of the same
cameras (``pose2sim_balancing/calibration/Calib.qca.txt``).

Per camera it prints and writes to JSON:

* our calibration (:func:`ambicap.cameras.calibrate.calibrate_cameras`): focal lengths, principal point,
  distortion, RMS, the views used, the image coverage;
* OpenCV's own recipe on the same images (its tutorial's and Pose2Sim's: ``cv2.findChessboardCorners`` at full
  size, ``cv2.cornerSubPix`` with an 11x11 window, ``cv2.calibrateCamera`` with its default model k1 k2 p1 p2 k3)
  on every view it detects, on the views our calibration kept, and on those with k3 fixed at 0 as ours (with
  the standard deviations of f and c that ``cv2.calibrateCameraExtended`` estimates); our differences from each;
* the Qualisys calibration read as the project reads it (distortion divided by 64 like the focal lengths) and
  with the distortion undivided, and our differences from both.

Distortions with different ``K`` are compared as displacement fields: the pixel offset ``K d(x) - K x`` the
model adds at the ideal point ``x = K^-1 p`` of pixel ``p``, compared over a 20 px grid of the whole image and
of the part the board views covered (max over the grid of ``|offset_a - offset_b|``, pixels).

    python -m benchmarks.calib_real
    python -m benchmarks.calib_real --data /path/to/shared/data/real --cameras cam01 cam03
    python -m benchmarks.calib_real --smoke   # the quarter-size copies of two cameras in tests/data
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import cv2
import numpy as np

from ambicap.cameras import Camera, load_calibration
from ambicap.cameras.boards import parse_board, read_frames
from ambicap.cameras.calibrate import calibrate_cameras
from ambicap.cues.preprocess import camera_for_footage
from ambicap.io.naming import normalise_name

from ._common import SHARED_DATA, write_json

BOARD = "checkerboard:5x8:0.06"
DATA = SHARED_DATA / "real"


def opencv_corners(folder: Path, board) -> tuple[dict[int, np.ndarray], tuple[int, int]]:
    """OpenCV's own corner recipe on every image of ``folder``: ({frame index: (M, 2) corners}, image size)."""
    corners, size = {}, (0, 0)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
    for idx, gray in read_frames(folder):
        size = (gray.shape[1], gray.shape[0])
        ok, c = cv2.findChessboardCorners(gray, board.inner, None)
        if ok:
            corners[idx] = cv2.cornerSubPix(gray, c, (11, 11), (-1, -1), criteria).reshape(-1, 2).astype(np.float64)
    return corners, size


def opencv_calibrate(corners: dict, keys, size, board, fix_k3: bool = False) -> tuple[Camera, float, np.ndarray]:
    """``cv2.calibrateCameraExtended`` on the views ``keys`` (default model k1 k2 p1 p2 k3, or k3 fixed at 0).

    Returns the camera, the RMS (px) and the standard deviations of ``fx fy cx cy`` (px) it estimates.
    """
    pts = board.object_points().astype(np.float32)
    img = [corners[k].astype(np.float32) for k in keys]
    flags = cv2.CALIB_FIX_K3 if fix_k3 else 0
    rms, K, dist, _, _, std, _, _ = cv2.calibrateCameraExtended([pts] * len(img), img, size, None, None, flags=flags)
    return Camera("ref", K, np.asarray(dist).ravel()[:5], size=size), float(rms), np.asarray(std).ravel()[:4]


def displacement(cam: Camera, pixels: np.ndarray) -> np.ndarray:
    """Offset (N, 2) px that ``cam``'s distortion adds at the ideal points of ``pixels`` (N, 2)."""
    ideal = cv2.undistortPoints(pixels.reshape(-1, 1, 2), cam.K, None).reshape(-1, 2)
    pts3 = np.column_stack([ideal, np.ones(len(ideal))])
    proj = cv2.projectPoints(pts3, np.zeros(3), np.zeros(3), cam.K, cam.dist)[0].reshape(-1, 2)
    return proj - pixels


def _grid(size: tuple[int, int], step: int = 20) -> np.ndarray:
    u, v = np.meshgrid(np.arange(0, size[0], step), np.arange(0, size[1], step))
    return np.column_stack([u.ravel(), v.ravel()]).astype(np.float64)


def _compare(ours: Camera, other: Camera, covered: np.ndarray, grid: np.ndarray) -> dict:
    d_all = np.linalg.norm(displacement(ours, grid) - displacement(other, grid), axis=1)
    return {
        "focal_rel_pct": float(100 * (ours.K[0, 0] / other.K[0, 0] - 1)),
        "focal_y_rel_pct": float(100 * (ours.K[1, 1] / other.K[1, 1] - 1)),
        "cx_px": float(ours.K[0, 2] - other.K[0, 2]),
        "cy_px": float(ours.K[1, 2] - other.K[1, 2]),
        "distortion_max_px_image": float(d_all.max()),
        "distortion_max_px_covered": float(d_all[covered].max()) if covered.any() else float("nan"),
    }


def _intrinsics(cam: Camera) -> dict:
    return {
        "fx": float(cam.K[0, 0]),
        "fy": float(cam.K[1, 1]),
        "cx": float(cam.K[0, 2]),
        "cy": float(cam.K[1, 2]),
        "dist": [float(v) for v in cam.dist],
    }


def run(folders: dict[str, Path], qca: Path) -> list[dict]:
    """Calibrate the cameras' board folders ``folders`` and compare; one record per camera, then the timing."""
    board = parse_board(BOARD)
    cameras = list(folders)
    t0 = time.perf_counter()
    ours, report = calibrate_cameras(board, folders)
    seconds = time.perf_counter() - t0
    qualisys = {normalise_name(c.name): c for c in load_calibration(qca)}
    rows = []
    for name in cameras:
        cam = ours[name]
        ref_corners, size = opencv_corners(folders[name], board)
        ref, ref_rms, _ = opencv_calibrate(ref_corners, sorted(ref_corners), size, board)
        same = [k for k in report.intrinsic_used[name] if k in ref_corners]
        ref_same, ref_same_rms, _ = opencv_calibrate(ref_corners, same, size, board)
        ref_k3, ref_k3_rms, std = opencv_calibrate(ref_corners, same, size, board, fix_k3=True)
        q = camera_for_footage(qualisys[normalise_name(name)], cam.size)  # the same if the sizes agree
        q64 = Camera(q.name, q.K, q.dist * 64.0, size=q.size)
        grid = _grid(cam.size)
        mask = _covered_mask(ref_corners, report.intrinsic_used[name], cam.size)
        covered = mask[grid[:, 1].astype(int), grid[:, 0].astype(int)]
        rows.append(
            {
                "camera": name,
                "ours": {
                    **_intrinsics(cam),
                    "rms_px": report.intrinsic_rms[name],
                    "views_used": report.intrinsic_used[name],
                    "frames": report.frames_read[name],
                    "coverage": report.coverage[name],
                    "reach": report.reach[name],
                },
                "opencv": {**_intrinsics(ref), "rms_px": ref_rms, "views_used": sorted(ref_corners)},
                "opencv_our_views": {**_intrinsics(ref_same), "rms_px": ref_same_rms, "views_used": same},
                "opencv_our_views_k3_fixed": {
                    **_intrinsics(ref_k3),
                    "rms_px": ref_k3_rms,
                    "views_used": same,
                    "std_fx_fy_cx_cy_px": [float(v) for v in std],
                },
                "qualisys": _intrinsics(q),
                "vs_opencv": _compare(cam, ref, covered, grid),
                "vs_opencv_our_views": _compare(cam, ref_same, covered, grid),
                "vs_opencv_our_views_k3_fixed": _compare(cam, ref_k3, covered, grid),
                "vs_qualisys_div64": _compare(cam, q, covered, grid),
                "vs_qualisys_undivided": _compare(cam, q64, covered, grid),
            }
        )
    rows.append({"seconds_ours_all_cameras": seconds, "warnings": report.warnings})
    return rows


def _covered_mask(corners: dict[int, np.ndarray], used: list[int], size: tuple[int, int]) -> np.ndarray:
    """(H, W) bool: pixels inside the outline of the board in the views ``used`` (corners from the reference)."""
    mask = np.zeros((size[1], size[0]), np.uint8)
    for idx in used:
        if idx in corners:
            cv2.fillConvexPoly(mask, cv2.convexHull(np.round(corners[idx]).astype(np.int32)), 1)
    return mask.astype(bool)


def _lines(r: dict) -> list[str]:
    o, c = r["ours"], r["opencv"]
    out = [
        f"{r['camera']}: ours f {o['fx']:.1f}/{o['fy']:.1f} c ({o['cx']:.1f}, {o['cy']:.1f}) k1 {o['dist'][0]:+.4f} "
        f"k2 {o['dist'][1]:+.4f} RMS {o['rms_px']:.3f} px on views {o['views_used']} of {o['frames']}, "
        f"coverage {100 * o['coverage']:.0f} %, reach {o['reach']:.2f}",
        f"  opencv f {c['fx']:.1f}/{c['fy']:.1f} c ({c['cx']:.1f}, {c['cy']:.1f}) k1 {c['dist'][0]:+.4f} "
        f"k2 {c['dist'][1]:+.4f} k3 {c['dist'][4]:+.4f} RMS {c['rms_px']:.3f} px on views {c['views_used']}; on ours "
        f"RMS {r['opencv_our_views']['rms_px']:.3f} px, k3 = 0 {r['opencv_our_views_k3_fixed']['rms_px']:.3f} px",
        "  standard deviations (OpenCV, our views and model): f {:.1f}/{:.1f} px, c ({:.1f}, {:.1f}) px".format(
            *r["opencv_our_views_k3_fixed"]["std_fx_fy_cx_cy_px"]
        ),
    ]
    labels = {"vs_opencv": "vs opencv", "vs_opencv_our_views": "vs opencv, our views"}
    labels["vs_opencv_our_views_k3_fixed"] = "vs opencv, our views, k3 = 0"
    labels["vs_qualisys_div64"] = "vs qualisys /64"
    labels["vs_qualisys_undivided"] = "vs qualisys x1"
    for key, label in labels.items():
        d = r[key]
        out.append(
            f"  {label}: f {d['focal_rel_pct']:+.2f} % / {d['focal_y_rel_pct']:+.2f} %, c ({d['cx_px']:+.1f}, "
            f"{d['cy_px']:+.1f}) px, distortion field max {d['distortion_max_px_covered']:.2f} px where covered, "
            f"{d['distortion_max_px_image']:.2f} px over the image"
        )
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.calib_real", description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DATA, help="folder with pose2sim_calibration/ and pose2sim_balancing/")
    ap.add_argument("--cameras", nargs="+", default=["cam01", "cam02", "cam03", "cam04"])
    ap.add_argument("--smoke", action="store_true", help="the two quarter-size cameras of tests/data/calib_board")
    args = ap.parse_args(argv)
    if args.smoke:
        tests = Path(__file__).resolve().parents[1] / "tests" / "data"
        folders = {c: tests / "calib_board" / c for c in ("cam02", "cam04")}
        qca = tests / "calibration" / "Calib.qca.txt"
    else:
        if not (args.data / "pose2sim_calibration").is_dir():
            ap.error(f"--data {args.data}: no pose2sim_calibration folder there")
        folders = {c: args.data / "pose2sim_calibration" / "intrinsics" / c for c in args.cameras}
        qca = args.data / "pose2sim_balancing" / "calibration" / "Calib.qca.txt"
    rows = run(folders, qca)
    for r in rows[:-1]:
        print("\n".join(_lines(r)))
    print(f"ours: {rows[-1]['seconds_ours_all_cameras']:.0f} s for {len(folders)} cameras")
    out = {"board": BOARD, "smoke": args.smoke, "cameras": rows[:-1], **rows[-1]}
    print(f"wrote {write_json('calib_real', out)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

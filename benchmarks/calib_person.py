"""Extrinsics from a person's keypoints (``ambicap calibrate --from-person``) against the lab's calibration.

Data: the balancing sequence (``pose2sim_balancing/videos/cam01..cam04.mp4``, 100 frames, one person) and its
Qualisys calibration (``calibration/Calib.toml``). The intrinsics are taken from that calibration (default) or
from ``--intrinsics FILE`` (e.g. ``ambicap calibrate --intrinsics`` alone on the board images), adapted to the
videos' sizes; MediaPipe Pose gives the keypoints; :func:`ambicap.cameras.from_person.calibrate_from_keypoints`
the poses, with the stature ``--height``.

Figures, against the lab's calibration: per camera the error of its relative rotation to the reference camera
(degrees, independent of the world frame), its centre error after the similarity (scale, rotation,
translation) that best maps our centres onto the lab's (cm), the similarity's scale (the lab's metres over
ours: the stature given over the one the lab's scale implies), the angle between our vertical and the lab's
(degrees), the reprojection RMS.

    python -m benchmarks.calib_person [--height 1.72] [--step 1] [--intrinsics FILE]
    python -m benchmarks.calib_person --smoke   # 5 small frames per camera (tests/data/real): checks that it runs
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from ambicap.cameras import CameraRig, load_calibration
from ambicap.cameras.from_person import calibrate_from_keypoints
from ambicap.cues.person_keypoints import detect_person_keypoints
from ambicap.cues.preprocess import camera_for_footage
from ambicap.io.naming import normalise_name

from ._common import SHARED_DATA, write_json

DATA = SHARED_DATA / "real" / "pose2sim_balancing"


def similarity(A: np.ndarray, B: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Scale s, rotation R, translation t minimising ``|s R A + t - B|`` (Umeyama 1991); A, B (N, 3)."""
    ma, mb = A.mean(0), B.mean(0)
    a, b = A - ma, B - mb
    U, S, Vt = np.linalg.svd(b.T @ a)
    D = np.eye(3)
    D[2, 2] = np.sign(np.linalg.det(U @ Vt))
    R = U @ D @ Vt
    s = float(np.trace(np.diag(S) @ D) / np.sum(a**2))
    return s, R, mb - s * R @ ma


def _angle(R: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))))


def compare(found, lab) -> dict:
    """Figures of a rig ``found`` against the lab's rig ``lab`` (same camera order)."""
    s, R, t = similarity(found.centers, lab.centers)
    aligned = s * found.centers @ R.T + t
    up = R @ np.array([0.0, 0.0, 1.0])
    ref = 0
    rows = []
    for i, (a, b) in enumerate(zip(found, lab)):
        rel_a, rel_b = a.R @ found[ref].R.T, b.R @ lab[ref].R.T
        rows.append(
            {
                "camera": a.name,
                "relative_rotation_error_deg": _angle(rel_a @ rel_b.T),
                "centre_error_cm": float(100 * np.linalg.norm(aligned[i] - b.center)),
            }
        )
    return {"cameras": rows, "scale": s, "vertical_error_deg": float(np.degrees(np.arccos(np.clip(up[2], -1, 1))))}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.calib_person", description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DATA, help="the balancing sequence's folder")
    ap.add_argument("--intrinsics", type=Path, help="intrinsics TOML (default: the lab's calibration)")
    ap.add_argument("--height", type=float, default=1.72, help="the person's stature, m (default 1.72)")
    ap.add_argument("--step", type=int, default=1)
    ap.add_argument("--name", default="calib_person")
    ap.add_argument("--smoke", action="store_true", help="the 5 small frames per camera of tests/data/real")
    args = ap.parse_args(argv)
    if args.smoke:
        real = Path(__file__).resolve().parents[1] / "tests" / "data" / "real"
        # cam01/cam02 were 1080x1920 videos, the calibration says 1088x1920 (tests/data/real/SOURCE.md)
        lab = load_calibration(real / "Calib.toml")
        lab = CameraRig([camera_for_footage(c, (1080, 1920)) if c.name in ("cam_01", "cam_02") else c for c in lab])
        videos = {f"cam0{i}": real / "images" / f"cam0{i}" for i in range(1, 5)}
    else:
        lab = load_calibration(args.data / "calibration" / "Calib.toml")
        videos = {f"cam0{i}": args.data / "videos" / f"cam0{i}.mp4" for i in range(1, 5)}
    intr = load_calibration(args.intrinsics) if args.intrinsics else lab
    t0 = time.perf_counter()
    xy, conf, size = detect_person_keypoints(videos, step=args.step)
    t_detect = time.perf_counter() - t0
    by_name = {normalise_name(c.name): c for c in intr}
    cams = {n: camera_for_footage(by_name[normalise_name(n)], size[n]) for n in videos}
    t0 = time.perf_counter()
    found, report = calibrate_from_keypoints(cams, xy, conf, args.height)
    t_solve = time.perf_counter() - t0
    lab_rig = [next(c for c in lab if normalise_name(c.name) == normalise_name(n)) for n in videos]
    result = compare(found, CameraRig(lab_rig))
    for row in result["cameras"]:
        n = row["camera"]
        row.update(rms_px=report.rms[n], keypoints=report.inliers[n])
        print(
            f"{n}: relative rotation {row['relative_rotation_error_deg']:.2f} deg, "
            f"centre {row['centre_error_cm']:.1f} cm "
            f"(after the similarity), reprojection {row['rms_px']:.2f} px RMS on {row['keypoints']} keypoints"
        )
    print(
        f"scale lab/ours {result['scale']:.3f} (stature {args.height} m given; the lab's scale implies "
        f"{args.height * result['scale']:.3f} m), vertical {result['vertical_error_deg']:.2f} deg off, "
        f"reference {report.reference}; MediaPipe {t_detect:.0f} s, solve {t_solve:.0f} s"
    )
    out = {
        "smoke": args.smoke,
        "height_m": args.height,
        "step": args.step,
        "intrinsics": str(args.intrinsics or "lab"),
        "frames": int(next(iter(xy.values())).shape[0]),
        "reference": report.reference,
        "detect_s": t_detect,
        "solve_s": t_solve,
        **result,
    }
    print(f"wrote {write_json(args.name, out)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

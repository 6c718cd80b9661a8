"""Accuracy of ``ambicap calibrate`` on board sessions rendered with known cameras (``ambicap.synth.board``).

Per seed: render a session (3 room cameras at 800x600 with lens distortion, 10 intrinsics views per camera,
4 board placements per neighbouring pair, the board on the floor), calibrate it, and print per camera the RMS
reprojection errors, the camera-centre error (cm) and the rotation error (degrees) against the truth.

    python -m benchmarks.calib_boards --seeds 1 2 3
    python -m benchmarks.calib_boards --smoke
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from ambicap.cameras.boards import parse_board
from ambicap.cameras.calibrate import calibrate
from ambicap.synth import room_cameras
from ambicap.synth.board import ROOM_BOARD, render_session

from ._common import write_json


def run(seed: int, size=(800, 600), views: int = 10, per_pair: int = 4) -> list[dict]:
    """Calibrate one rendered session; one record per camera (errors in px, cm, degrees)."""
    board = parse_board(ROOM_BOARD)
    rig = room_cameras(3, radius=3.0, height=2.2, size=size, seed=3, dist=(-0.08, 0.02, 0.0005, -0.0003))
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        truth = render_session(out, rig, board, intrinsic_views=views, per_pair=per_pair, seed=seed)
        names = truth.names
        found, report = calibrate(
            board,
            {n: out / "intrinsics" / n for n in names},
            {n: out / "extrinsics" / n for n in names},
            {n: out / "floor" / f"{n}.png" for n in names},
        )
    rows = []
    for cam, true in zip(found, truth):
        angle = np.degrees(np.arccos(np.clip((np.trace(cam.R @ true.R.T) - 1) / 2, -1, 1)))
        rows.append(
            {
                "seed": seed,
                "camera": cam.name,
                "intrinsics_rms_px": float(report.intrinsic_rms[cam.name]),
                "rig_rms_px": float(report.rig_rms[cam.name]),
                "centre_error_cm": float(100 * np.linalg.norm(cam.center - true.center)),
                "rotation_error_deg": float(angle),
            }
        )
    return rows


def _line(r: dict) -> str:
    return (
        f"seed {r['seed']} {r['camera']}: intrinsics {r['intrinsics_rms_px']:.3f} px, rig {r['rig_rms_px']:.3f} px, "
        f"centre {r['centre_error_cm']:.2f} cm, rotation {r['rotation_error_deg']:.3f} deg"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.calib_boards", description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--smoke", action="store_true", help="one small session (640x480, 6 views)")
    args = ap.parse_args(argv)
    rows = run(2, size=(640, 480), views=6, per_pair=2) if args.smoke else [r for s in args.seeds for r in run(s)]
    print("\n".join(_line(r) for r in rows))
    print(f"wrote {write_json('calib_boards', {'smoke': args.smoke, 'cameras': rows})}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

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


def run(seed: int, size=(800, 600), views: int = 10, per_pair: int = 4) -> list[str]:
    """Calibrate one rendered session; one line per camera."""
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
    lines = []
    for cam, true in zip(found, truth):
        angle = np.degrees(np.arccos(np.clip((np.trace(cam.R @ true.R.T) - 1) / 2, -1, 1)))
        lines.append(
            f"seed {seed} {cam.name}: intrinsics {report.intrinsic_rms[cam.name]:.3f} px, rig "
            f"{report.rig_rms[cam.name]:.3f} px, centre {100 * np.linalg.norm(cam.center - true.center):.2f} cm, "
            f"rotation {angle:.3f} deg"
        )
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.calib_boards", description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--smoke", action="store_true", help="one small session (640x480, 6 views)")
    args = ap.parse_args(argv)
    if args.smoke:
        print("\n".join(run(2, size=(640, 480), views=6, per_pair=2)))
        return 0
    for seed in args.seeds:
        print("\n".join(run(seed)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

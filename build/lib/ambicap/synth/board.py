"""Render calibration-board views with known cameras, for testing :mod:`ambicap.cameras.calibrate`.

Maths
-----
A board placement is the pose ``X_world = R_wb X_board + t_wb`` of the board
frame of :mod:`ambicap.cameras.boards`. In camera ``(R, t)`` the board plane
is ``x_cam = R_cb [X, Y, 0]^T + t_cb`` with ``R_cb = R R_wb``, ``t_cb = R
t_wb + t``, so the board point seen through ideal normalized coordinates
``(x, y)`` is ``H^-1 [x, y, 1]^T`` with the plane homography ``H = [r1 r2
t_cb]`` (Hartley & Zisserman, 2nd ed., 8.1.1). Every image sample is first
undistorted with the camera's own model (:meth:`Camera.normalized`), so the
board is warped by the camera's full projection including distortion; the
texture (``CharucoBoard.generateImage`` plus a white margin) is sampled with
``cv2.remap`` (bilinear), and each pixel averages ``supersample^2`` samples on
a regular sub-pixel grid (box-filter antialiasing, which keeps corners where
the geometry puts them). Only the printed side is drawn: a camera behind the
board's plane (camera centre at board ``z > 0``) or a ray that meets the
plane behind the camera sees the background.

Placements
----------
:func:`intrinsic_placements` puts the board in front of one camera, tilted up
to ``tilt_deg`` about its x and y axes, across the image so that the
distortion is seen; :func:`shared_placements` puts it near the rig's target,
facing the bisector of two cameras so that both see it; :func:`floor_placement`
lays it flat, printed side up, with its frame on the world origin (board
``x`` = world X, board ``y`` = world -Y), which makes the calibrated world
frame the true one.

``python -m ambicap.synth.board OUT`` writes a session (image folders per
camera under ``OUT/intrinsics``, ``OUT/extrinsics``, ``OUT/floor`` and the
true ``OUT/truth.toml``) that ``ambicap calibrate`` reads (README).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from ..cameras import Camera, CameraRig, save_calibration
from ..cameras.boards import BoardSpec, board_texture, parse_board
from .cameras import room_cameras

__all__ = [
    "BoardRenderer",
    "intrinsic_placements",
    "shared_placements",
    "floor_placement",
    "render_session",
    "ROOM_BOARD",
]

#: A board large enough to be seen across a room by 640-800 px cameras (1.0 x 0.8 m, about A0).
ROOM_BOARD = "charuco:5x4:0.2:0.15:DICT_4X4_50"

_FLOOR_R = np.diag([1.0, -1.0, -1.0])  # board -> world rotation of a board lying printed side up


def _rot(axis: Sequence[float], angle: float) -> np.ndarray:
    return cv2.Rodrigues(np.asarray(axis, float) * angle)[0]


class BoardRenderer:
    """Grey images of one board seen by the cameras of a rig.

    Parameters
    ----------
    rig : the cameras (their distortion is applied).
    board : the board.
    px_per_square : texture resolution.
    supersample : samples per pixel along each axis.
    background : grey level (0-255) where the board is not.
    """

    def __init__(
        self, rig: CameraRig, board: BoardSpec, px_per_square: int = 48, supersample: int = 2, background: int = 150
    ):
        self.rig, self.board = rig, board
        self.background = float(background)
        tex = board_texture(board, px_per_square).astype(np.float32)
        self.margin = px_per_square // 2  # white paper around the printed squares
        self.texture = cv2.copyMakeBorder(tex, *(4 * [self.margin]), cv2.BORDER_CONSTANT, value=255.0)
        self.metres_per_px = board.square / px_per_square
        offs = (np.arange(supersample) + 0.5) / supersample - 0.5
        self._rays: dict[str, np.ndarray] = {}
        for cam in rig:
            v, u = np.mgrid[0 : cam.height, 0 : cam.width].astype(np.float64)
            samples = np.stack(
                [np.stack([u + du, v + dv], axis=-1) for dv in offs for du in offs]
            )  # (S, H, W, 2) pixels
            self._rays[cam.name] = cam.normalized(samples).astype(np.float32)  # (S, H, W, 2)

    def render(self, camera: Camera | str, R_wb: np.ndarray, t_wb: np.ndarray) -> np.ndarray:
        """(H, W) uint8 image of the board at world pose ``(R_wb, t_wb)`` seen by ``camera``."""
        cam = self.rig[camera] if isinstance(camera, str) else camera
        R_cb = cam.R @ R_wb
        t_cb = cam.R @ t_wb + cam.t
        out = np.full((cam.height, cam.width), self.background, np.float32)
        # Printed side faces board -z: the camera centre must have board z < 0.
        if (R_cb.T @ -t_cb)[2] >= 0:
            return out.astype(np.uint8)
        box = self._bbox(cam, R_wb, t_wb)
        if box is None:
            return out.astype(np.uint8)
        u0, u1, v0, v1 = box
        H_inv = np.linalg.inv(np.column_stack([R_cb[:, 0], R_cb[:, 1], t_cb]))
        normal = R_cb[:, 2]
        rays = self._rays[cam.name][:, v0:v1, u0:u1]
        acc = np.zeros(rays.shape[1:3], np.float32)
        for xy in rays:
            x, y = xy[..., 0], xy[..., 1]
            b = [H_inv[i, 0] * x + H_inv[i, 1] * y + H_inv[i, 2] for i in range(3)]
            with np.errstate(divide="ignore", invalid="ignore"):
                bx, by = b[0] / b[2], b[1] / b[2]
                # The ray meets the plane in front of the camera (depth > 0).
                depth_ok = (normal[0] * x + normal[1] * y + normal[2]) * float(normal @ t_cb) > 0
            mx = (bx / self.metres_per_px - 0.5 + self.margin).astype(np.float32)
            my = (by / self.metres_per_px - 0.5 + self.margin).astype(np.float32)
            mx[~depth_ok | ~np.isfinite(mx)] = -1e6
            img = cv2.remap(
                self.texture, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=self.background
            )
            acc += img
        out[v0:v1, u0:u1] = acc / len(rays)
        return np.clip(out + 0.5, 0, 255).astype(np.uint8)

    def _bbox(self, cam: Camera, R_wb: np.ndarray, t_wb: np.ndarray) -> tuple[int, int, int, int] | None:
        """Pixel box ``(u0, u1, v0, v1)`` holding the board and its margin (only it is rendered), or None."""
        w, h = self.board.extent
        m = self.margin * self.metres_per_px
        s = np.linspace(0.0, 1.0, 24)
        edge_x, edge_y = -m + s * (w + 2 * m), -m + s * (h + 2 * m)
        outline = np.concatenate(
            [
                np.stack([edge_x, np.full_like(s, -m)], 1),
                np.stack([edge_x, np.full_like(s, h + m)], 1),
                np.stack([np.full_like(s, -m), edge_y], 1),
                np.stack([np.full_like(s, w + m), edge_y], 1),
            ]
        )
        pts = np.column_stack([outline, np.zeros(len(outline))]) @ R_wb.T + t_wb
        uv, z = cam.project(pts, return_depth=True)
        if np.any(z <= 0.05) or not np.all(np.isfinite(uv)):
            return 0, cam.width, 0, cam.height  # the board reaches behind the camera: render everything
        # Pad by a few pixels: the outline is sampled, and distortion bends edges between samples.
        u0, v0 = np.floor(uv.min(axis=0)).astype(int) - 3
        u1, v1 = np.ceil(uv.max(axis=0)).astype(int) + 4
        u0, v0, u1, v1 = max(u0, 0), max(v0, 0), min(u1, cam.width), min(v1, cam.height)
        if u0 >= u1 or v0 >= v1:
            return None
        return int(u0), int(u1), int(v0), int(v1)


def intrinsic_placements(
    camera: Camera, board: BoardSpec, n: int, rng: np.random.Generator, tilt_deg: float = 35.0, fill: float = 0.55
) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` world poses of the board in front of ``camera``, filling about ``fill`` of the image width."""
    w, h = board.extent
    f = camera.K[0, 0]
    depth = f * w / (fill * camera.width)
    C_inv_R = camera.R.T
    out = []
    for _ in range(n):
        # Board centre somewhere in the image, tilted towards or away from the camera.
        u = rng.uniform(0.25, 0.75) * camera.width
        v = rng.uniform(0.25, 0.75) * camera.height
        z = depth * rng.uniform(0.85, 1.2)
        centre_c = np.array([(u - camera.K[0, 2]) / f * z, (v - camera.K[1, 2]) / camera.K[1, 1] * z, z])
        tilt = np.deg2rad(tilt_deg)
        R_cb = _rot([1, 0, 0], rng.uniform(-tilt, tilt)) @ _rot([0, 1, 0], rng.uniform(-tilt, tilt))
        R_cb = R_cb @ _rot([0, 0, 1], rng.uniform(-0.3, 0.3))
        t_cb = centre_c - R_cb @ np.array([w / 2, h / 2, 0.0])
        out.append((C_inv_R @ R_cb, C_inv_R @ (t_cb - camera.t)))
    return out


def shared_placements(
    rig: CameraRig,
    board: BoardSpec,
    pairs: Sequence[tuple[int, int]],
    per_pair: int,
    rng: np.random.Generator,
    target: Sequence[float] = (0.0, 0.0, 1.0),
    spread: float = 0.4,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Board poses near ``target`` facing the bisector of each pair of camera indices (``(i, i)``: camera i alone)."""
    w, h = board.extent
    out = []
    for a, b in pairs:
        for _ in range(per_pair):
            centre = np.asarray(target, float) + rng.uniform(-spread, spread, 3) * np.array([1, 1, 0.5])
            dirs = [rig[i].center - centre for i in (a, b)]
            look = sum(d / np.linalg.norm(d) for d in dirs)
            look /= np.linalg.norm(look)
            # Board -z towards the cameras, board x horizontal, then a small random tilt.
            z_b = -look
            x_b = np.cross([0.0, 0.0, 1.0], z_b)
            x_b /= np.linalg.norm(x_b)
            y_b = np.cross(z_b, x_b)
            R_wb = np.column_stack([x_b, y_b, z_b]) @ _rot(rng.normal(size=3) / np.sqrt(3), rng.uniform(0, 0.25))
            out.append((R_wb, centre - R_wb @ np.array([w / 2, h / 2, 0.0])))
    return out


def floor_placement() -> tuple[np.ndarray, np.ndarray]:
    """The board flat on the floor, printed side up, board frame on the world origin."""
    return _FLOOR_R.copy(), np.zeros(3)


def _write(folder: Path, images: Sequence[np.ndarray]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for i, img in enumerate(images):
        cv2.imwrite(str(folder / f"{i:06d}.png"), img)


def render_session(
    out: str | Path,
    rig: CameraRig | None = None,
    board: BoardSpec | str = ROOM_BOARD,
    intrinsic_views: int = 12,
    pairs: Sequence[tuple[int, int]] | None = None,
    per_pair: int = 4,
    floor: bool = True,
    seed: int = 0,
    noise: float = 1.0,
) -> CameraRig:
    """Write a calibration session: ``intrinsics/<cam>/``, ``extrinsics/<cam>/`` (synchronised), ``floor/<cam>.png``.

    Parameters
    ----------
    out : folder to write (also gets ``truth.toml``, the true rig).
    rig : cameras (default: 3 room cameras with lens distortion).
    board : the board or its description.
    intrinsic_views : board views per camera for its intrinsics.
    pairs : camera index pairs that see shared placements (default consecutive cameras).
    per_pair : placements per pair.
    floor : render the floor board.
    seed : random seed of the placements and the sensor noise.
    noise : sensor noise standard deviation, grey levels.

    Returns
    -------
    CameraRig : the true rig.
    """
    out = Path(out)
    board = parse_board(board) if isinstance(board, str) else board
    rig = rig or room_cameras(3, radius=3.0, height=2.2, size=(800, 600), seed=seed, dist=(-0.08, 0.02, 0.0, 0.0))
    rng = np.random.default_rng(seed)  # placements
    noise_rng = np.random.default_rng([seed, 1])  # sensor noise, separate so placements do not depend on it
    ren = BoardRenderer(rig, board)

    def noisy(img: np.ndarray) -> np.ndarray:
        if noise <= 0:
            return img
        return np.clip(img + noise_rng.normal(0.0, noise, img.shape), 0, 255).astype(np.uint8)

    for cam in rig:
        poses = intrinsic_placements(cam, board, intrinsic_views, rng)
        _write(out / "intrinsics" / cam.name, [noisy(ren.render(cam, *p)) for p in poses])
    pairs = list(pairs) if pairs is not None else [(i, i + 1) for i in range(len(rig) - 1)]
    shared = shared_placements(rig, board, pairs, per_pair, rng)
    for cam in rig:
        _write(out / "extrinsics" / cam.name, [noisy(ren.render(cam, *p)) for p in shared])
    if floor:
        (out / "floor").mkdir(parents=True, exist_ok=True)
        for cam in rig:
            cv2.imwrite(str(out / "floor" / f"{cam.name}.png"), noisy(ren.render(cam, *floor_placement())))
    save_calibration(rig, out / "truth.toml")
    return rig


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m ambicap.synth.board OUT [--board SPEC] [--seed N]``: write a calibration session."""
    ap = argparse.ArgumentParser(prog="python -m ambicap.synth.board", description=render_session.__doc__)
    ap.add_argument("out", help="folder to write")
    ap.add_argument("--board", default=ROOM_BOARD, help=f"board description (default {ROOM_BOARD})")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--views", type=int, default=12, help="intrinsics views per camera (default 12)")
    args = ap.parse_args(argv)
    rig = render_session(args.out, board=args.board, intrinsic_views=args.views, seed=args.seed)
    print(f"wrote {args.out}: {len(rig)} cameras ({', '.join(rig.names)}), true rig in {args.out}/truth.toml")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

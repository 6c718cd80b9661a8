"""Contact sheet of a scene folder: a few instants per camera, skeleton drawn over.

Rows are cameras and columns are instants spread evenly over the scene; the
ground-truth keypoints (``groundtruth/joints.csv``), or any other ``(T, 17, 3)``
keypoint array such as a tracker's estimate, are projected with each camera's
full model (distortion included) and drawn with :func:`draw_skeleton`.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from ambicap.io.scene import load_scene

from .draw import contact_sheet, draw_skeleton


def scene_contact_sheet(
    scene_dir, out_png, n_times: int = 4, joints: np.ndarray | None = None, tile_width: int = 320
) -> Path:
    """Write a PNG contact sheet of a scene with a skeleton over every tile.

    Parameters
    ----------
    scene_dir : scene folder (see :mod:`ambicap.io.scene`).
    out_png : PNG path to write.
    n_times : number of instants (columns).
    joints : (T, 17, 3) keypoints to draw, world m; default the ground truth.
    tile_width : tile width in pixels.

    Returns
    -------
    Path of the PNG.
    """
    scene = load_scene(scene_dir)
    if joints is None:
        _, _, joints = scene.joints()
    n = min(scene.n_frames, len(joints))
    if n == 0:
        raise ValueError(f"{scene_dir}: scene has no frames")
    picks = np.unique(np.linspace(0, n - 1, max(1, n_times)).round().astype(int))
    rows: list[list[np.ndarray]] = [[] for _ in scene.camera_names]
    for i in picks:
        frame = scene.read_frame(int(i), demosaic=True)
        for c, name in enumerate(scene.camera_names):
            cam = scene.rig[name]
            img = frame.get(name)
            if img is None:
                img = np.zeros((cam.height, cam.width, 3), np.uint8)
                label = f"{name} frame {i} (dropped)"
            else:
                label = f"{name} frame {i}  t={i / scene.fps:.2f} s"
            px, depth = cam.project(joints[i], return_depth=True)
            rows[c].append(draw_skeleton(img, px, valid=depth > 0, label=label))
    sheet = contact_sheet(rows, tile_width=tile_width)
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(out_png), sheet):
        raise OSError(f"could not write {out_png}")
    return out_png

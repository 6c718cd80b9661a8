"""Skeleton overlays and contact sheets (OpenCV drawing on BGR uint8 images).

Keypoints are projected with the camera model (distortion included) by the
caller; this module only draws. Left limbs are drawn in one colour and right
limbs in another so that a left/right swap is visible at a glance.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from ambicap.body.keypoints import BONES, KEYPOINT_INDEX

# BGR colours: subject's left = orange, right = cyan, centre line = white.
_LEFT = (0, 140, 255)
_RIGHT = (255, 200, 0)
_CENTRE = (240, 240, 240)


def _bone_colour(a: str, b: str) -> tuple[int, int, int]:
    if a.startswith("l_") or b.startswith("l_"):
        return _LEFT
    if a.startswith("r_") or b.startswith("r_"):
        return _RIGHT
    return _CENTRE


def draw_skeleton(
    image: np.ndarray,
    pixels: np.ndarray,
    valid: np.ndarray | None = None,
    thickness: int = 2,
    label: str | None = None,
) -> np.ndarray:
    """Draw the 17-keypoint skeleton over a copy of ``image``.

    Parameters
    ----------
    image : (H, W, 3) uint8 BGR image (a grey (H, W) image is converted).
    pixels : (17, 2) keypoint pixel coordinates in :data:`KEYPOINTS` order.
    valid : (17,) bool, keypoints to draw (default: finite ones).
    thickness : line thickness in pixels.
    label : optional text written in the top-left corner.

    Returns
    -------
    (H, W, 3) uint8 image with the skeleton drawn.
    """
    out = image.copy() if image.ndim == 3 else cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    pixels = np.asarray(pixels, float)
    ok = np.all(np.isfinite(pixels), axis=-1)
    if valid is not None:
        ok &= np.asarray(valid, bool)
    # Far off-image points would overflow OpenCV's int coordinates.
    lim = 4 * max(out.shape[:2])
    ok &= np.all(np.abs(pixels) < lim, axis=-1)
    for a, b in BONES:
        i, j = KEYPOINT_INDEX[a], KEYPOINT_INDEX[b]
        if ok[i] and ok[j]:
            p, q = np.round(pixels[[i, j]]).astype(int)
            cv2.line(out, tuple(p), tuple(q), _bone_colour(a, b), thickness, cv2.LINE_AA)
    for k in np.flatnonzero(ok):
        cv2.circle(out, tuple(np.round(pixels[k]).astype(int)), thickness + 1, (0, 0, 255), -1, cv2.LINE_AA)
    if label:
        cv2.putText(out, label, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(out, label, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def contact_sheet(rows: Sequence[Sequence[np.ndarray]], tile_width: int = 320, gap: int = 4) -> np.ndarray:
    """Tile images into one sheet, one row per camera (or per time).

    Parameters
    ----------
    rows : rows of (H, W, 3) uint8 images; each is resized to ``tile_width``
        keeping its aspect ratio, and every tile is padded to the tallest one.
    tile_width : width of each tile in pixels.
    gap : grey border between tiles in pixels.

    Returns
    -------
    (H_sheet, W_sheet, 3) uint8 image.
    """
    if not rows or not any(len(r) for r in rows):
        raise ValueError("contact_sheet needs at least one image")
    tiles = [
        [
            cv2.resize(
                im, (tile_width, max(1, round(im.shape[0] * tile_width / im.shape[1]))), interpolation=cv2.INTER_AREA
            )
            for im in row
        ]
        for row in rows
    ]
    th = max(t.shape[0] for row in tiles for t in row)
    ncol = max(len(row) for row in tiles)
    sheet = np.full((len(tiles) * (th + gap) + gap, ncol * (tile_width + gap) + gap, 3), 60, np.uint8)
    for r, row in enumerate(tiles):
        for c, t in enumerate(row):
            y, x = gap + r * (th + gap), gap + c * (tile_width + gap)
            sheet[y : y + t.shape[0], x : x + tile_width] = t
    return sheet

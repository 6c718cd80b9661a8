"""Image size policy: a source whose frames are not the size its calibration says.

For a camera whose source size ``(w, h)`` differs from the calibration's
``(W, H)`` a warning is logged once (by :func:`size_policy`), and:

* if every axis differs by at most 2 % (e.g. 1080 vs 1088 in the shipped real
  sequence: encoder padding or cropping), the image was cropped or padded at
  the right/bottom: the calibration's intrinsics *and size* are kept for
  projection, the actual size is reported by the input (``image_sizes``);
  :func:`fit_to_size` pads each frame with black or crops it at the
  right/bottom to the calibration size (``pad_to_calibration=True`` of
  :func:`ambicap.io.open_inputs`);
* else, if the aspect ratios agree within 1 %, the video was resized: the
  camera is replaced by :meth:`Camera.resized` (intrinsics scaled);
* otherwise it is an :class:`~ambicap.io.errors.InputError` naming the camera
  and the file.

Sizes are ``(width, height)`` in pixels.
"""

from __future__ import annotations

import logging

import numpy as np

from .errors import InputError

__all__ = ["size_policy", "fit_to_size", "CROP_TOL", "ASPECT_TOL"]

log = logging.getLogger("ambicap")

CROP_TOL = 0.02  # per-axis relative size difference treated as cropping/padding
ASPECT_TOL = 0.01  # aspect-ratio difference treated as a resize


def size_policy(cam, size: tuple[int, int], where: str):
    """``(camera for projection, policy)`` of a source of ``size`` (w, h) px; policy "same", "cropped" or "resized".

    ``cam`` is the calibration's :class:`~ambicap.cameras.Camera`, ``where``
    the source (file or camera index) named in the warning or the error.
    """
    W, H = cam.size
    w, h = size
    if (w, h) == (W, H):
        return cam, "same"
    if min(w, h, W, H) <= 0:
        raise InputError(f"camera {cam.name}: image size {w}x{h} ({where}) or calibration size {W}x{H} is empty")
    dx, dy = abs(w - W) / W, abs(h - H) / H
    if dx <= CROP_TOL and dy <= CROP_TOL:
        log.warning(
            "camera %s: image is %dx%d but the calibration says %dx%d (%s); a few pixels of "
            "padding/cropping: keeping the calibration's intrinsics and principal point",
            cam.name,
            w,
            h,
            W,
            H,
            where,
        )
        return cam, "cropped"
    if abs((w / h) / (W / H) - 1.0) <= ASPECT_TOL:
        log.warning(
            "camera %s: image is %dx%d but the calibration says %dx%d (%s); same aspect ratio: "
            "the video was resized, scaling the intrinsics by %.4g",
            cam.name,
            w,
            h,
            W,
            H,
            where,
            w / W,
        )
        return cam.resized((w, h)), "resized"
    raise InputError(
        f"camera {cam.name}: image size {w}x{h} ({where}) does not fit the calibration's {W}x{H} "
        f"(neither a resize nor a few pixels of cropping): wrong calibration or wrong video?"
    )


def fit_to_size(img: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """``img`` (H', W'[, C]) padded with black or cropped at the right/bottom to ``size`` (W, H) px."""
    W, H = size
    h, w = img.shape[:2]
    if (w, h) == (W, H):
        return img
    out = np.zeros((H, W) + img.shape[2:], img.dtype)
    out[: min(h, H), : min(w, W)] = img[:H, :W]
    return out

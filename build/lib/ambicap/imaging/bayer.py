"""Bayer colour filter arrays: mosaicing a BGR image and bilinear demosaicing.

A Bayer sensor keeps one colour channel per pixel in a repeating 2x2 cell
(Bayer, US patent 3,971,065, 1976): two greens on one diagonal, red and blue
on the other. :func:`mosaic` samples a BGR image that way (what a raw camera
delivers, and what the synthesiser writes for a Bayer scene);
:func:`demosaic` rebuilds BGR with OpenCV's bilinear ``COLOR_Bayer<XY>2BGR``
conversion.

Pattern names
-------------
Patterns are named as OpenCV's conversion codes ("BG", "GB", "RG", "GR"), so
that ``cv2.cvtColor(raw, cv2.COLOR_BayerBG2BGR)`` demosaics a mosaic made
with ``pattern="BG"``. OpenCV's names refer to the second row's second and
third pixels, so the top-left 2x2 cell (row-major) is: "BG" = RGGB,
"GB" = GRBG, "RG" = BGGR, "GR" = GBRG (:data:`BAYER_LAYOUTS`; checked against
``cv2.cvtColor`` in the tests). The usual sensor names ("RGGB", ...) are
accepted wherever a pattern is, in any letter case.

Reference: OpenCV ``cv::cvtColor``, "Bayer -> RGB" colour conversions (imgproc).
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["BAYER_LAYOUTS", "BAYER_PATTERNS", "bayer_code", "demosaic", "mosaic", "pattern_name"]

#: OpenCV pattern name -> top-left 2x2 cell of the sensor (row-major).
BAYER_LAYOUTS = {"BG": "RGGB", "GB": "GRBG", "RG": "BGGR", "GR": "GBRG"}
#: The OpenCV pattern names, as accepted by the command line's ``--bayer``.
BAYER_PATTERNS = tuple(BAYER_LAYOUTS)

_FROM_LAYOUT = {v: k for k, v in BAYER_LAYOUTS.items()}
_CHANNEL = {"B": 0, "G": 1, "R": 2}


def pattern_name(pattern: str) -> str:
    """The OpenCV name ("BG", "GB", "RG", "GR") of a pattern given by either name; ValueError if unknown."""
    p = str(pattern).upper()
    if p in BAYER_LAYOUTS:
        return p
    if p in _FROM_LAYOUT:
        return _FROM_LAYOUT[p]
    raise ValueError(f"unknown Bayer pattern {pattern!r} (use one of BG, GB, RG, GR or RGGB, GRBG, BGGR, GBRG)")


def bayer_code(pattern: str) -> int:
    """The ``cv2.COLOR_Bayer*2BGR`` code that demosaics ``pattern``."""
    return getattr(cv2, f"COLOR_Bayer{pattern_name(pattern)}2BGR")


def mosaic(bgr: np.ndarray, pattern: str = "BG") -> np.ndarray:
    """Single-channel Bayer mosaic of a colour image.

    Parameters
    ----------
    bgr : (H, W, 3) BGR image (any dtype).
    pattern : OpenCV pattern name ("BG", "GB", "RG", "GR") or sensor layout ("RGGB", ...).

    Returns
    -------
    (H, W) mosaic of the same dtype.
    """
    layout = BAYER_LAYOUTS[pattern_name(pattern)]
    out = np.empty(bgr.shape[:2], bgr.dtype)
    for k, (dy, dx) in enumerate(((0, 0), (0, 1), (1, 0), (1, 1))):
        out[dy::2, dx::2] = bgr[dy::2, dx::2, _CHANNEL[layout[k]]]
    return out


def demosaic(raw: np.ndarray, pattern: str = "BG") -> np.ndarray:
    """BGR image from a single-channel Bayer mosaic (OpenCV bilinear demosaicing).

    Parameters
    ----------
    raw : (H, W) uint8 or uint16 mosaic.
    pattern : OpenCV pattern name ("BG", "GB", "RG", "GR") or sensor layout ("RGGB", ...).

    Returns
    -------
    (H, W, 3) BGR image of the same dtype.
    """
    return cv2.cvtColor(raw, bayer_code(pattern))

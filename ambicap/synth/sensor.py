"""Sensor effects: gain and colour drift, Gaussian noise, Bayer mosaic.

Maths
-----
*Lighting drift* multiplies the linear image by per-channel gains

    g_c(t) = G(t) * T_c(t),   G(t) = 1 + A sin(2 pi t / P),
    T(t) = (1 - w(t), 1, 1 + w(t)) for (B, G, R),  w(t) = W sin(2 pi t / P' + phi),

a slow global brightness change and a shift of colour temperature (warmer
light raises red and lowers blue, as a tungsten/daylight white-balance error
does).

*Noise* is additive white Gaussian noise of standard deviation ``sigma``
(digital numbers, per channel and pixel), the usual model of read plus shot
noise at fixed exposure (Healey & Kondepudy, IEEE PAMI 16(3), 1994). Samples
come from a table of standard normals indexed by a per-row xorshift64
generator (Marsaglia, J. Stat. Softw. 8(14), 2003), which is an order of
magnitude faster than drawing fresh normals and statistically adequate here.

*Bayer mosaic* keeps one channel per pixel in a 2x2 colour filter array
(Bayer, US patent 3,971,065, 1976). Patterns are named as in OpenCV's
``COLOR_Bayer<XY>2BGR`` codes, so that ``cv2.cvtColor(raw,
cv2.COLOR_BayerBG2BGR)`` demosaics a mosaic made with ``pattern="BG"``.
OpenCV's names refer to the second row's second and third pixels, so the
top-left 2x2 cell is: "BG" = RGGB, "GB" = GRBG, "RG" = BGGR, "GR" = GBRG
(checked against ``cv2.cvtColor`` in the tests). The usual sensor names
("RGGB", ...) are accepted too.
"""

from __future__ import annotations

import cv2
import numpy as np
from numba import njit, prange

__all__ = ["BAYER_LAYOUTS", "bayer_mosaic", "demosaic", "finish_image", "lighting_gains", "bayer_code"]

#: OpenCV pattern name -> top-left 2x2 cell (row-major).
BAYER_LAYOUTS = {"BG": "RGGB", "GB": "GRBG", "RG": "BGGR", "GR": "GBRG"}
_FROM_LAYOUT = {v: k for k, v in BAYER_LAYOUTS.items()}
_CHANNEL = {"B": 0, "G": 1, "R": 2}

_GAUSS = np.random.default_rng(12345).standard_normal(1 << 16).astype(np.float32)


def _opencv_name(pattern: str) -> str:
    p = str(pattern).upper()
    if p in BAYER_LAYOUTS:
        return p
    if p in _FROM_LAYOUT:
        return _FROM_LAYOUT[p]
    raise ValueError(f"unknown Bayer pattern {pattern!r} (use one of BG, GB, RG, GR or RGGB, GRBG, BGGR, GBRG)")


def bayer_code(pattern: str) -> int:
    """The ``cv2.COLOR_Bayer*2BGR`` code that demosaics ``pattern``."""
    return getattr(cv2, f"COLOR_Bayer{_opencv_name(pattern)}2BGR")


def bayer_mosaic(image: np.ndarray, pattern: str = "BG") -> np.ndarray:
    """Single-channel Bayer mosaic of a BGR image.

    Parameters
    ----------
    image : (H, W, 3) BGR image (any dtype).
    pattern : OpenCV pattern name ("BG", "GB", "RG", "GR") or layout ("RGGB", ...).

    Returns
    -------
    (H, W) mosaic of the same dtype.
    """
    layout = BAYER_LAYOUTS[_opencv_name(pattern)]
    out = np.empty(image.shape[:2], image.dtype)
    for k, (dy, dx) in enumerate(((0, 0), (0, 1), (1, 0), (1, 1))):
        out[dy::2, dx::2] = image[dy::2, dx::2, _CHANNEL[layout[k]]]
    return out


def demosaic(raw: np.ndarray, pattern: str = "BG") -> np.ndarray:
    """BGR image from a mosaic (OpenCV bilinear demosaicing)."""
    return cv2.cvtColor(raw, bayer_code(pattern))


def lighting_gains(
    t: float,
    amplitude: float = 0.0,
    period_s: float = 20.0,
    temperature: float = 0.0,
    temperature_period_s: float = 31.0,
) -> np.ndarray:
    """Per-channel (B, G, R) gains of the lighting drift at time ``t`` (s), shape (3,)."""
    g = 1.0 + amplitude * np.sin(2 * np.pi * t / period_s)
    w = temperature * np.sin(2 * np.pi * t / temperature_period_s + 1.0)
    return np.array([g * (1 - w), g, g * (1 + w)], np.float32)


@njit(cache=True, parallel=True, fastmath=True)
def _finish(img, gain, sigma, seed, table, out):
    H, W = img.shape[0], img.shape[1]
    for v in prange(H):
        # Per-row xorshift state: rows are independent so prange is safe.
        s = np.uint64(seed * 2654435761 + v * 40503 + 12345) | np.uint64(1)
        for u in range(W):
            for c in range(3):
                x = img[v, u, c] * gain[c]
                if sigma > 0.0:
                    s ^= s << np.uint64(13)
                    s ^= s >> np.uint64(7)
                    s ^= s << np.uint64(17)
                    x += sigma * table[(s >> np.uint64(32)) & np.uint64(0xFFFF)]
                x = x + 0.5
                if x < 0.0:
                    x = 0.0
                elif x > 255.0:
                    x = 255.0
                out[v, u, c] = np.uint8(x)


def finish_image(image: np.ndarray, gain=(1.0, 1.0, 1.0), sigma: float = 0.0, seed: int = 0) -> np.ndarray:
    """Apply gains and Gaussian noise to a float BGR image and quantise to uint8.

    Parameters
    ----------
    image : (H, W, 3) float32 BGR, 0-255 (linear, unclipped).
    gain : (3,) per-channel gains.
    sigma : noise standard deviation, digital numbers (0-255 scale).
    seed : noise seed (use a different one per frame and camera).

    Returns
    -------
    (H, W, 3) uint8 BGR.
    """
    img = np.ascontiguousarray(image, dtype=np.float32)
    out = np.empty(img.shape, np.uint8)
    _finish(img, np.asarray(gain, np.float32), np.float32(sigma), np.int64(seed) & 0x7FFFFFFF, _GAUSS, out)
    return out

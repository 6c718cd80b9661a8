"""Sensor effects: gain and colour drift, Gaussian noise (the Bayer mosaic is in :mod:`ambicap.imaging.bayer`).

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

*Bayer mosaic*: :func:`ambicap.imaging.bayer.mosaic` (re-exported here as
``bayer_mosaic``, with ``demosaic``, ``bayer_code`` and ``BAYER_LAYOUTS``).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ambicap.imaging.bayer import BAYER_LAYOUTS, bayer_code, demosaic
from ambicap.imaging.bayer import mosaic as bayer_mosaic

__all__ = ["BAYER_LAYOUTS", "bayer_mosaic", "demosaic", "finish_image", "lighting_gains", "bayer_code"]

_GAUSS = np.random.default_rng(12345).standard_normal(1 << 16).astype(np.float32)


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

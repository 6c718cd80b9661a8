"""Probabilistic skin-colour classifier, evaluated through a 32x32x32 BGR look-up table.

Maths
-----
Two models of ``P(skin | colour)`` are combined.

*Learned histogram* (Jones & Rehg, "Statistical color models with application
to skin detection", IJCV 46(1), 2002): 2D histograms ``h_s`` and ``h_n`` of
skin and non-skin pixels in normalised ``rg`` chromaticity
``r = R / (R + G + B)``, ``g = G / (R + G + B)`` (64 x 64 bins over
``[0, 1]^2``), which is invariant to the Lambertian shading factor, give by
Bayes' rule

    P_h(skin | c) = h_s(c) pi / (h_s(c) pi + h_n(c) (1 - pi))

with a skin prior ``pi`` and add-one smoothing of both histograms (each
normalised to a density). They are trained from labelled pixels of the
synthetic scenes (:func:`train_histograms`) and shipped in
``ambicap/data/skin/skin_model.npz``.

*Generic real-skin prior* in YCrCb: Chai & Ngan (IEEE TCSVT 9(4), 1999)
found skin of many ethnicities within ``Cr in [133, 173]``,
``Cb in [77, 127]``. We model it as a Gaussian whose mean is the box centre
and whose standard deviations are a quarter of its sides (the box is +-2
sigma), with a correlation of -0.4 (skin's Cr rises as its Cb falls):

    P_g(skin | c) = exp(-m^2 / 2),   m^2 = (x - mu)^T S^-1 (x - mu),  x = (Cr, Cb).

The two are combined as a noisy-or ``P = 1 - (1 - w_h P_h)(1 - w_g P_g)``, then
gated by luma (very dark or saturated pixels carry no reliable colour, ``P``
falls linearly to 0 below ``y_min`` and above ``y_max``).

*Look-up table.* ``P`` is evaluated once at the centres of 32^3 BGR cells
(8 levels per cell) and stored as uint8 (``255 P``); a pixel costs one
index computation and one gather (:func:`lut_index`), fused with the
background test in :mod:`ambicap.cues.background`.

*Online adaptation.* Pixels of the tracked head and hands are added to
``h_s`` with a forgetting factor, ``h_s <- (1 - a) h_s + a h_new``, and the
table is recomputed (32^3 evaluations, about a millisecond).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["SkinModel", "train_histograms", "rg_chromaticity", "DEFAULT_SKIN_MODEL", "lut_index"]

log = logging.getLogger(__name__)

DEFAULT_SKIN_MODEL = Path(__file__).resolve().parent.parent / "data" / "skin" / "skin_model.npz"

RG_BINS = 64
LUT_BITS = 5
_Q = 1 << LUT_BITS

# Chai & Ngan (1999) box, turned into a Gaussian (see module docstring).
GENERIC_MEAN = np.array([153.0, 102.0])  # (Cr, Cb)
_sd = np.array([10.0, 12.5])
_rho = -0.4
GENERIC_COV = np.array([[_sd[0] ** 2, _rho * _sd[0] * _sd[1]], [_rho * _sd[0] * _sd[1], _sd[1] ** 2]])


def rg_chromaticity(bgr: np.ndarray) -> np.ndarray:
    """Normalised (r, g) chromaticity of BGR colours.

    Parameters
    ----------
    bgr : (..., 3) colours (any numeric dtype).

    Returns
    -------
    (..., 2) float32 ``(R, G) / (R + G + B)``; (1/3, 1/3) for black.
    """
    c = np.asarray(bgr, np.float32)
    s = c.sum(axis=-1, keepdims=True)
    out = np.where(s > 0, c[..., [2, 1]] / np.maximum(s, 1e-6), np.float32(1.0 / 3.0))
    return out.astype(np.float32)


def _rg_bins(rg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    i = np.clip((rg[..., 0] * RG_BINS).astype(np.int64), 0, RG_BINS - 1)
    j = np.clip((rg[..., 1] * RG_BINS).astype(np.int64), 0, RG_BINS - 1)
    return i, j


def lut_index(bgr: np.ndarray) -> np.ndarray:
    """Index into the 32^3 table of each BGR uint8 pixel: ``(b >> 3) << 10 | (g >> 3) << 5 | (r >> 3)``."""
    c = np.asarray(bgr, np.uint8)
    q = (c >> (8 - LUT_BITS)).astype(np.int32)
    return (q[..., 0] << (2 * LUT_BITS)) | (q[..., 1] << LUT_BITS) | q[..., 2]


def train_histograms(skin_bgr: np.ndarray, nonskin_bgr: np.ndarray, min_sum: float = 30.0):
    """rg histograms of labelled pixels.

    Parameters
    ----------
    skin_bgr, nonskin_bgr : (N, 3) BGR colours of skin and non-skin pixels.
    min_sum : pixels whose ``R + G + B`` is below this are dropped (chromaticity is noise there).

    Returns
    -------
    (h_skin, h_nonskin) : two (64, 64) float64 count histograms indexed [r_bin, g_bin].
    """
    hists = []
    for px in (skin_bgr, nonskin_bgr):
        px = np.asarray(px, np.float32).reshape(-1, 3)
        px = px[px.sum(axis=1) >= min_sum]
        h = np.zeros((RG_BINS, RG_BINS))
        if len(px):
            i, j = _rg_bins(rg_chromaticity(px))
            np.add.at(h, (i, j), 1.0)
        hists.append(h)
    return hists[0], hists[1]


@dataclass
class SkinModel:
    """Skin-colour model: learned rg histograms plus a generic YCrCb Gaussian.

    Parameters
    ----------
    h_skin, h_nonskin : (64, 64) count histograms in rg chromaticity (see
        :func:`train_histograms`); None for a model made of the generic prior only.
    prior : skin prior ``pi`` of the Bayes rule.
    w_hist, w_generic : weights of the two models in the noisy-or.
    y_min, y_max : luma gate (0-255).
    generic_mean, generic_cov : the (Cr, Cb) Gaussian.
    """

    h_skin: np.ndarray | None = None
    h_nonskin: np.ndarray | None = None
    prior: float = 0.3
    w_hist: float = 1.0
    w_generic: float = 0.9
    y_min: float = 35.0
    y_max: float = 250.0
    generic_mean: np.ndarray = field(default_factory=lambda: GENERIC_MEAN.copy())
    generic_cov: np.ndarray = field(default_factory=lambda: GENERIC_COV.copy())

    def __post_init__(self) -> None:
        self._lut: np.ndarray | None = None

    # -------------------------------------------------------------- file IO
    @classmethod
    def load(cls, path: str | Path | None = None) -> SkinModel:
        """Model from an ``.npz`` file (default: the shipped ``skin_model.npz``).

        A missing or unreadable default file falls back to the generic prior with a warning.
        """
        p = Path(path) if path is not None else DEFAULT_SKIN_MODEL
        try:
            d = np.load(p)
        except (OSError, ValueError) as e:
            if path is not None:
                raise ValueError(f"cannot read skin model {p}: {e}") from None
            log.warning("skin model %s not readable (%s); using the generic skin prior only", p, e)
            return cls()
        kw = {k: (d[k] if d[k].ndim else float(d[k])) for k in d.files if k in cls.__dataclass_fields__}
        return cls(**kw)

    def save(self, path: str | Path) -> None:
        """Write the model as a small ``.npz`` (float32 histograms)."""
        d = {
            k: getattr(self, k)
            for k in ("prior", "w_hist", "w_generic", "y_min", "y_max", "generic_mean", "generic_cov")
        }
        if self.h_skin is not None:
            d["h_skin"] = self.h_skin.astype(np.float32)
            d["h_nonskin"] = self.h_nonskin.astype(np.float32)
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, **d)

    # ---------------------------------------------------------- evaluation
    def probability_of_colours(self, bgr: np.ndarray) -> np.ndarray:
        """``P(skin | colour)`` for arbitrary colours (exact, no table).

        Parameters
        ----------
        bgr : (..., 3) BGR colours, 0-255.

        Returns
        -------
        (...) float32 probabilities in [0, 1].
        """
        c = np.asarray(bgr, np.float64)
        shape = c.shape[:-1]
        c = c.reshape(-1, 3)
        b, g, r = c[:, 0], c[:, 1], c[:, 2]
        # ITU-R BT.601 as in cv2.COLOR_BGR2YCrCb (8-bit, offset 128).
        y = 0.299 * r + 0.587 * g + 0.114 * b
        cr = (r - y) * 0.713 + 128.0
        cb = (b - y) * 0.564 + 128.0
        x = np.stack([cr, cb], axis=-1) - np.asarray(self.generic_mean, float)
        S = np.linalg.inv(np.asarray(self.generic_cov, float))
        m2 = np.einsum("ni,ij,nj->n", x, S, x)
        p_gen = np.exp(-0.5 * m2)
        p_hist = np.zeros_like(p_gen)
        if self.h_skin is not None and self.h_nonskin is not None:
            hs = np.asarray(self.h_skin, float) + 1.0
            hn = np.asarray(self.h_nonskin, float) + 1.0
            hs /= hs.sum()
            hn /= hn.sum()
            i, j = _rg_bins(rg_chromaticity(c))
            a = hs[i, j] * self.prior
            p_hist = a / (a + hn[i, j] * (1.0 - self.prior))
            # Colours never seen in training have no evidence either way.
            unseen = (np.asarray(self.h_skin)[i, j] + np.asarray(self.h_nonskin)[i, j]) < 1
            p_hist[unseen] = 0.0
        p = 1.0 - (1.0 - self.w_hist * p_hist) * (1.0 - self.w_generic * p_gen)
        gate = np.clip((y - self.y_min) / 15.0, 0.0, 1.0) * np.clip((self.y_max - y) / 10.0, 0.0, 1.0)
        # Near-grey pixels (white walls, grey floor) have too little chroma to call skin.
        sat = c.max(axis=1) - c.min(axis=1)
        gate *= np.clip((sat - 8.0) / 12.0, 0.0, 1.0)
        return (p * gate).astype(np.float32).reshape(shape)

    @property
    def lut(self) -> np.ndarray:
        """(32768,) uint8 table of ``255 P(skin)`` at the BGR cell centres (index: :func:`lut_index`)."""
        if self._lut is None:
            lv = (np.arange(_Q) << (8 - LUT_BITS)) + (1 << (7 - LUT_BITS))
            b, g, r = np.meshgrid(lv, lv, lv, indexing="ij")
            p = self.probability_of_colours(np.stack([b, g, r], axis=-1).reshape(-1, 3))
            self._lut = np.round(255.0 * p).astype(np.uint8)
        return self._lut

    def probability(self, image: np.ndarray) -> np.ndarray:
        """Skin probability map of a BGR uint8 image, (H, W) float32 in [0, 1] (table look-up)."""
        return self.lut[lut_index(image)].astype(np.float32) * np.float32(1.0 / 255.0)

    def copy(self) -> SkinModel:
        """Independent copy of the model's tables."""
        return SkinModel(
            None if self.h_skin is None else np.array(self.h_skin, float),
            None if self.h_nonskin is None else np.array(self.h_nonskin, float),
            self.prior,
            self.w_hist,
            self.w_generic,
            self.y_min,
            self.y_max,
            np.array(self.generic_mean, float),
            np.array(self.generic_cov, float),
        )

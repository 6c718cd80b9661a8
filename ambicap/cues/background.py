"""Per-camera background model and silhouette extraction, with shadow/highlight suppression.

Maths
-----
Each pixel has a background colour ``E`` (BGR) and a noise level ``sigma``
(digital numbers). The frame colour ``I`` is compared with ``E`` in the
brightness/chromaticity decomposition of Horprasert, Harwood & Davis ("A
statistical approach for real-time robust background subtraction and shadow
detection", ICCV Frame-Rate Workshop, 1999):

    alpha = (I . E) / (E . E)            brightness distortion
    CD    = |I - alpha E| / sigma        chromaticity distortion

A pixel is foreground when its chromaticity differs (``CD > tau_cd``) or when
its brightness is far off (``alpha < alpha_lo`` or ``alpha > alpha_hi``, with
``|I - E| / sigma > tau_d``). A shadow (``alpha_lo <= alpha < 1``) or a
highlight (``1 < alpha <= alpha_hi``) with a background-like chromaticity is
background. Over dark backgrounds (``|E| < e_min``) chromaticity is
meaningless and only ``|I - E| / sigma > tau_d`` counts.

*Slow lighting drift* is absorbed in two ways: per frame, global per-channel
gains ``g_c = median(I_c / E_c)`` over a sparse grid of pixels that were
background in the previous frame rescale ``E`` (kept as a per-channel multiplier
of the stored model, folded in only when the model is read: :attr:`BackgroundModel.bg`); and ``E`` and ``sigma^2``
follow the frame with a running average (rate ``rho``) where the pixel is
far from the person (outside the dilated silhouette), so the person never
burns into the model:

    E <- (1 - rho) E + rho I,   sigma^2 <- (1 - rho) sigma^2 + rho |I - E|^2 / 3.

*Initialisation.* From empty background frames when there are some (median,
``sigma`` from the median absolute deviation, 1.4826 MAD, floored at
``sigma_min``); otherwise from frames of the sequence itself: a per-pixel
temporal median over frames spread through the clip, then a second *masked*
median that excludes, per frame, the pixels the first model calls
foreground (dilated). A plain median keeps the person out of the model
only where they cover a pixel in fewer than half of the frames; the masked
median also removes the parts the first model already detects, so slowly
moving limbs stop "burning in". Where every sample was excluded the plain
median is kept (the person never left that pixel: nothing can be learned).
Both medians (colour, and the MAD over the valid samples) are counting
medians in one numba pass (:func:`median_and_mad`): a per-pixel histogram
of the uint8 values, and of the deviations as integers (twice the channel
sum), walked to the middle ranks -- exact, bit for bit ``np.median`` /
``np.nanmedian``, ~10x faster than sorting the stack.

*Clean-up*: morphological opening (3x3) removes speckle, closing (5x5)
bridges thin gaps, and connected components smaller than ``min_area`` pixels
are dropped (``cv2.connectedComponentsWithStats``).

The per-pixel test is fused with the skin look-up (:mod:`ambicap.cues.skin`)
in one numba kernel, so a 640x480 frame is read once.
"""

from __future__ import annotations

import logging
import math
import numbers
from dataclasses import dataclass, fields

import cv2
import numpy as np
from numba import njit

__all__ = ["BackgroundModel", "BackgroundParams", "masked_median", "median_and_mad", "clean_mask"]

log = logging.getLogger(__name__)


@dataclass
class BackgroundParams:
    """Thresholds of the background test (see module docstring).

    Attributes
    ----------
    tau_cd : chromaticity distortion threshold, in sigmas.
    tau_d : brightness difference threshold, in sigmas.
    alpha_lo, alpha_hi : brightness ratios accepted as shadow / highlight (0.6, 1.1: indoor
        shadows rarely darken a surface below 0.6 and highlights are rare once the global drift is
        compensated; the wider 0.55/1.35 took dark clothes over a floor of similar hue for shadow,
        docs/decisions/cues.md, "Shadow brightness band").
    e_min : background brightness |E| below which only the difference test is used.
    sigma_min : floor of the noise level, DN.
    rate : running-average rate ``rho`` of the update.
    min_area_frac : smallest kept component, as a fraction of the image area.
    """

    tau_cd: float = 4.0
    tau_d: float = 7.0
    alpha_lo: float = 0.6
    alpha_hi: float = 1.1
    e_min: float = 40.0
    sigma_min: float = 4.0
    rate: float = 0.03
    min_area_frac: float = 0.0008

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
                raise ValueError(f"BackgroundParams.{f.name} must be a finite number, not {value!r}")
            setattr(self, f.name, float(value))  # the thresholds are cast once more in the kernels
        for name in ("tau_cd", "tau_d", "sigma_min"):
            if getattr(self, name) <= 0:
                raise ValueError(f"BackgroundParams.{name} must be positive, not {getattr(self, name)!r}")
        if not 0 < self.alpha_lo < self.alpha_hi:
            raise ValueError(f"BackgroundParams.alpha_lo must be in (0, alpha_hi), not {self.alpha_lo!r}")
        if self.e_min < 0:
            raise ValueError(f"BackgroundParams.e_min must be non-negative, not {self.e_min!r}")
        if not 0 < self.rate <= 1:
            raise ValueError(f"BackgroundParams.rate must be in (0, 1], not {self.rate!r}")
        if not 0 <= self.min_area_frac < 1:
            raise ValueError(f"BackgroundParams.min_area_frac must be in [0, 1), not {self.min_area_frac!r}")


# Single-threaded on purpose: numba's worker threads spin after a parallel
# region and fight OpenCV's own pool on small machines (3x slower on 2 cores).
@njit(cache=True, fastmath=True)
def _classify(frame, wb, bg, gain, inv_sigma, lut, tau_cd, tau_d, alpha_lo, alpha_hi, e_min, fg, skin):
    # float32 throughout (thresholds cast once): float64 intermediates cost a third of the time.
    H, W = frame.shape[0], frame.shape[1]
    f32 = np.float32
    tcd2 = f32(tau_cd * tau_cd)
    td2 = f32(tau_d * tau_d)
    emin2 = f32(e_min * e_min)
    a_lo = f32(alpha_lo)
    a_hi = f32(alpha_hi)
    cap = f32(255.0)
    w0, w1, w2 = wb[0], wb[1], wb[2]
    g0, g1, g2 = gain[0], gain[1], gain[2]
    for v in range(H):
        for u in range(W):
            i0 = min(f32(frame[v, u, 0]) * w0, cap)
            i1 = min(f32(frame[v, u, 1]) * w1, cap)
            i2 = min(f32(frame[v, u, 2]) * w2, cap)
            e0 = bg[v, u, 0] * g0
            e1 = bg[v, u, 1] * g1
            e2 = bg[v, u, 2] * g2
            s2 = inv_sigma[v, u] * inv_sigma[v, u]
            d0 = i0 - e0
            d1 = i1 - e1
            d2 = i2 - e2
            dd = (d0 * d0 + d1 * d1 + d2 * d2) * s2
            f = False
            if dd > tcd2:
                ee = e0 * e0 + e1 * e1 + e2 * e2
                if ee < emin2:
                    f = dd > td2
                else:
                    a = (i0 * e0 + i1 * e1 + i2 * e2) / ee
                    c0 = i0 - a * e0
                    c1 = i1 - a * e1
                    c2 = i2 - a * e2
                    cd = (c0 * c0 + c1 * c1 + c2 * c2) * s2
                    if cd > tcd2:
                        f = True
                    elif (a < a_lo or a > a_hi) and dd > td2:
                        f = True
            if f:
                fg[v, u] = 255
                q = ((np.int32(i0) >> 3) << 10) | ((np.int32(i1) >> 3) << 5) | (np.int32(i2) >> 3)
                skin[v, u] = lut[q]
            else:
                fg[v, u] = 0
                skin[v, u] = 0


@njit(cache=True, fastmath=True)
def _update(frame, wb, bg, var, inv_sigma, keep, rate, var_min, row0, row_step, mult):
    # The model is ``bg * mult`` (``mult``: the per-channel drift gains not yet folded in, see
    # BackgroundModel.bg), so the running average works on the true colour ``bg * mult`` and
    # stores back ``bg += rate d / mult``. All float32 (the model's own precision): float64
    # intermediates made this kernel twice as slow for differences of 1e-5 DN.
    H, W = frame.shape[0], frame.shape[1]
    one = np.float32(1.0)
    third = np.float32(1.0 / 3.0)
    cap = np.float32(255.0)
    m0, m1, m2 = mult[0], mult[1], mult[2]
    r0, r1, r2 = rate / m0, rate / m1, rate / m2
    w0, w1, w2 = wb[0], wb[1], wb[2]
    keep_rate = one - rate
    for v in range(row0, H, row_step):
        for u in range(W):
            if keep[v, u] != 0:
                continue
            d0 = min(np.float32(frame[v, u, 0]) * w0, cap) - bg[v, u, 0] * m0
            d1 = min(np.float32(frame[v, u, 1]) * w1, cap) - bg[v, u, 1] * m1
            d2 = min(np.float32(frame[v, u, 2]) * w2, cap) - bg[v, u, 2] * m2
            bg[v, u, 0] += r0 * d0
            bg[v, u, 1] += r1 * d1
            bg[v, u, 2] += r2 * d2
            nv = max(keep_rate * var[v, u] + rate * (d0 * d0 + d1 * d1 + d2 * d2) * third, var_min)
            var[v, u] = nv
            inv_sigma[v, u] = one / np.sqrt(nv)


@njit(cache=True)
def _ranks(h, v, r0, r1):
    # Values of ranks r0 <= r1 (0-based) in the histogram h, walking up from v (its minimum).
    acc = 0
    a = -1
    while True:
        acc += h[v]
        if a < 0 and acc > r0:
            a = v
        if acc > r1:
            return a, v
        v += 1


@njit(cache=True)
def _median_mad(stack, exclude, masked, with_mad, bg, mad):
    # Counting medians: per pixel, a histogram of the valid samples' values, walked from their
    # minimum to ranks (k - 1) // 2 and k // 2 and cleared over [min, max] (a background pixel's
    # samples span a few DN, so this costs ~N, not 256). Per channel over uint8; no valid sample:
    # all N (the plain median). Then, with_mad, the same over the deviations
    # dev = mean_c |I_c - bg_c|, held as the integer t = sum_c |2 I_c - 2 bg_c| (bg_c is a half
    # integer), 0..1530: dev(t) = float32(float64(t / 2) / 3) is how np.mean rounds the float32
    # sum (exact here) over 3, and dev is non-decreasing in t, so the ranks are the same.
    # Bit for bit numpy's: half-integers are exact in float32; the two middle devs are summed
    # in float32 and halved (exact), as np.median / np.nanmedian do.
    N, H, W = stack.shape[0], stack.shape[1], stack.shape[2]
    h = np.zeros((3, 256), np.int32)
    hd = np.zeros(1531, np.int32)
    mn = np.empty(3, np.int32)
    mx = np.empty(3, np.int32)
    two_bg = np.empty(3, np.int32)
    for y in range(H):
        for x in range(W):
            k = 0
            for c in range(3):
                mn[c], mx[c] = 255, 0
            for i in range(N):
                if masked and exclude[i, y, x]:
                    continue
                for c in range(3):
                    v = np.int32(stack[i, y, x, c])
                    h[c, v] += 1
                    mn[c] = min(mn[c], v)
                    mx[c] = max(mx[c], v)
                k += 1
            n = k
            if k == 0:
                for i in range(N):
                    for c in range(3):
                        v = np.int32(stack[i, y, x, c])
                        h[c, v] += 1
                        mn[c] = min(mn[c], v)
                        mx[c] = max(mx[c], v)
                    k += 1
            for c in range(3):
                lo, hi = _ranks(h[c], mn[c], (k - 1) // 2, k // 2)
                two_bg[c] = lo + hi
                bg[y, x, c] = np.float32(0.5) * np.float32(lo + hi)
                h[c, mn[c] : mx[c] + 1] = 0
            if not with_mad:
                continue
            if n == 0:
                mad[y, x] = np.nan
                continue
            tmin, tmax = 1530, 0
            for i in range(N):
                if masked and exclude[i, y, x]:
                    continue
                t = abs(2 * np.int32(stack[i, y, x, 0]) - two_bg[0])
                t += abs(2 * np.int32(stack[i, y, x, 1]) - two_bg[1])
                t += abs(2 * np.int32(stack[i, y, x, 2]) - two_bg[2])
                hd[t] += 1
                tmin = min(tmin, t)
                tmax = max(tmax, t)
            lo, hi = _ranks(hd, tmin, (n - 1) // 2, n // 2)
            hd[tmin : tmax + 1] = 0
            d_lo = np.float32(np.float64(np.float32(0.5) * np.float32(lo)) / 3.0)
            d_hi = np.float32(np.float64(np.float32(0.5) * np.float32(hi)) / 3.0)
            mad[y, x] = np.float32(d_lo + d_hi) * np.float32(0.5)


_NO_MASK = np.zeros((1, 1, 1), np.bool_)


def median_and_mad(
    stack: np.ndarray, exclude: np.ndarray | None = None, with_mad: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel median over frames ignoring excluded samples, and the median absolute deviation.

    One numba pass over the stack (counting medians over the uint8 values and the integer
    deviations, see ``_median_mad``): the same result bit for bit as the former numpy code
    (sorting the whole stack, ``np.median`` and ``np.nanmedian``; tests/test_background_median.py),
    several times faster, and without the (N, H, W, 3) float32 copy.

    Parameters
    ----------
    stack : (N, H, W, 3) uint8 frames.
    exclude : (N, H, W) bool, samples to ignore (e.g. the person); None uses all.
    with_mad : also compute the deviation (else the second array is empty).

    Returns
    -------
    bg : (H, W, 3) float32 median of the valid samples (the mean of the two middle ones for an
        even count); where all N samples are excluded, the plain median.
    mad : (H, W) float32 median over the valid samples of ``mean_c |I_c - bg_c|``; NaN where
        all are excluded.
    """
    s = np.ascontiguousarray(stack, np.uint8)
    if s.ndim != 4 or s.shape[-1] != 3 or len(s) == 0:
        raise ValueError(f"stack must be (N, H, W, 3) uint8 with N >= 1, got {s.shape}")
    if exclude is None:
        ex, masked = _NO_MASK, False
    else:
        ex, masked = np.ascontiguousarray(exclude, np.bool_), True
        if ex.shape != s.shape[:3]:
            raise ValueError(f"exclude must be {s.shape[:3]} (frames, height, width), got {ex.shape}")
    bg = np.empty(s.shape[1:], np.float32)
    mad = np.empty(s.shape[1:3] if with_mad else (0, 0), np.float32)
    _median_mad(s, ex, masked, bool(with_mad), bg, mad)
    return bg, mad


def masked_median(stack: np.ndarray, exclude: np.ndarray | None = None) -> np.ndarray:
    """Per-pixel median over frames, ignoring excluded samples (:func:`median_and_mad`'s first part).

    Parameters
    ----------
    stack : (N, H, W, 3) uint8 frames.
    exclude : (N, H, W) bool, samples to ignore (e.g. the person); None uses all.

    Returns
    -------
    (H, W, 3) float32 median; where all N samples are excluded, the plain median.
    """
    return median_and_mad(stack, exclude, with_mad=False)[0]


def clean_mask(mask: np.ndarray, min_area: int, open_k: int = 3, close_k: int = 5, return_bbox: bool = False):
    """Opening, closing and small-component removal of a 0/255 uint8 mask.

    The closing and the component labelling run on the opened mask's bounding box grown by
    ``close_k`` (the same result: the dilation is zero beyond ``close_k / 2`` of the foreground,
    so the erosion is too, and every component lies inside); the opening, which removes the
    speckle spread over the whole frame, runs on the whole frame.

    Returns
    -------
    mask : (H, W) uint8 0/255.
    bbox : (x0, y0, x1, y1) of what is left (x1, y1 exclusive), or None when empty; only with ``return_bbox``.
    """
    if open_k > 1:
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_RECT, (open_k, open_k)))
    x, y, w, h = cv2.boundingRect(mask)
    if w == 0 or h == 0:
        mask = np.zeros_like(mask)
        return (mask, None) if return_bbox else mask
    H, W = mask.shape
    pad = max(close_k, 1)
    x0, y0, x1, y1 = max(0, x - pad), max(0, y - pad), min(W, x + w + pad), min(H, y + h + pad)
    sub = np.ascontiguousarray(mask[y0:y1, x0:x1])
    if close_k > 1:
        sub = cv2.morphologyEx(sub, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (close_k, close_k)))
    bbox = None
    if min_area > 1:
        try:
            # 16-bit labels are three times faster; a mask with more than 65535 pieces is noise anyway.
            n, lab, stats, _ = cv2.connectedComponentsWithStats(sub, connectivity=8, ltype=cv2.CV_16U)
        except cv2.error:
            n, lab, stats, _ = cv2.connectedComponentsWithStats(sub, connectivity=8)
        if n > 1:
            small = stats[:, cv2.CC_STAT_AREA] < min_area
            small[0] = True
            if small[1:].any():
                keep = (~small).astype(np.uint8) * 255
                sub = np.take(keep, lab)  # a third faster than keep[lab]
            st = stats[~small]
            if len(st):
                bbox = (
                    x0 + int(st[:, 0].min()),
                    y0 + int(st[:, 1].min()),
                    x0 + int((st[:, 0] + st[:, 2]).max()),
                    y0 + int((st[:, 1] + st[:, 3]).max()),
                )
    elif return_bbox:
        bx, by, bw, bh = cv2.boundingRect(sub)
        if bw > 0:
            bbox = (x0 + bx, y0 + by, x0 + bx + bw, y0 + by + bh)
    out = np.zeros_like(mask)
    out[y0:y1, x0:x1] = sub
    return (out, bbox) if return_bbox else out


class BackgroundModel:
    """Background colour and noise per pixel of one camera at the working size.

    Parameters
    ----------
    size : (width, height) of the working images.
    params : thresholds; default :class:`BackgroundParams`.

    Notes
    -----
    Until :meth:`initialise` (or :meth:`bootstrap`) has run the model is empty
    and :meth:`subtract` reports no foreground.
    """

    def __init__(self, size: tuple[int, int], params: BackgroundParams | None = None):
        self.size = (int(size[0]), int(size[1]))
        self.params = params or BackgroundParams()
        w, h = self.size
        self._bg = np.zeros((h, w, 3), np.float32)
        # Drift gains not yet multiplied into ``_bg`` (see :attr:`bg`).
        self._mult = np.ones(3, np.float32)
        self.var = np.full((h, w), self.params.sigma_min**2, np.float32)
        self.inv_sigma = 1.0 / np.sqrt(self.var)
        self.ready = False
        self._frames_seen = 0
        self._prev_person: np.ndarray | None = None
        self._boot: list[np.ndarray] = []
        self.gain = np.ones(3, np.float32)

    @property
    def bg(self) -> np.ndarray:
        """(H, W, 3) float32 background colour (white-balanced BGR).

        The per-frame drift rescale ``E <- E ((1 - rho) + rho g)`` is kept as a per-channel
        multiplier and folded into the array only when it is read from outside the per-frame path
        (or drifts far from 1): rescaling the whole 640x480 model every frame was the largest part
        of the update stage.
        """
        if np.any(self._mult != 1.0):
            self._bg *= self._mult
            self._mult = np.ones(3, np.float32)
        return self._bg

    @bg.setter
    def bg(self, value: np.ndarray) -> None:
        self._bg = np.ascontiguousarray(value, np.float32)
        self._mult = np.ones(3, np.float32)

    # ------------------------------------------------------------ init
    def initialise(self, frames, exclude=None, sigma: float | None = None) -> None:
        """Model from frames (white-balanced BGR uint8 at the working size).

        Parameters
        ----------
        frames : sequence of (H, W, 3) uint8, empty background frames or frames of the sequence.
        exclude : optional (N, H, W) bool, pixels to ignore per frame (the person).
        sigma : noise level (DN) to use when a single frame gives no estimate;
            default ``params.sigma_min``.
        """
        stack = np.asarray(np.stack([np.asarray(f) for f in frames]))
        if stack.ndim != 4 or stack.shape[1:3] != (self.size[1], self.size[0]):
            raise ValueError(f"background frames must be {self.size[0]}x{self.size[1]} BGR, got {stack.shape[1:]}")
        bg, mad = median_and_mad(stack, exclude, with_mad=len(stack) >= 3)
        self.bg = bg
        smin = self.params.sigma_min if sigma is None else max(float(sigma), self.params.sigma_min)
        if len(stack) >= 3:
            if exclude is not None:
                # Pixels the person never left have no sample (NaN): the floor.
                mad = np.where(np.isfinite(mad), mad, smin / 1.4826)
            sig = np.maximum(1.4826 * mad, smin)
            # A pixel that keeps changing (a monitor, a moving curtain) stays noisy; cap so it is not blind.
            self.var = np.minimum(sig, 6.0 * smin).astype(np.float32) ** 2
        else:
            self.var = np.full(self.bg.shape[:2], smin**2, np.float32)
        self.inv_sigma = (1.0 / np.sqrt(self.var)).astype(np.float32)
        self.ready = True
        self._prev_person = None
        self.gain = np.ones(3, np.float32)

    @property
    def bootstrapping(self) -> bool:
        """Frames of the stream are being buffered by :meth:`bootstrap_from_stream`."""
        return bool(self._boot)

    def bootstrap_from_stream(self, frame: np.ndarray, n: int = 15, every: int = 3) -> None:
        """Learn the model from the first ``n`` frames of the stream, then stop buffering.

        Each call adds a frame (white-balanced BGR uint8, working size) with
        :meth:`bootstrap`; once ``n`` frames are in, the buffer is dropped and
        the model is only updated from then on (:attr:`bootstrapping` false).
        """
        if len(self._boot) < n:
            self.bootstrap(frame, n, every=every)
            if len(self._boot) >= n:
                self._boot = []

    def bootstrap(self, frame: np.ndarray, n: int = 15, every: int = 1) -> None:
        """Collect a frame for a model learned from the sequence; re-initialise from the buffer as it grows."""
        self._boot.append(np.asarray(frame).copy())
        if len(self._boot) > n:
            self._boot.pop(0)
        k = len(self._boot)
        if k == 1 or k in (3, 5, 9) or (k == n) or (k % every == 0 and k < n):
            self.initialise(self._boot)

    def overwrite(self, mask: np.ndarray, values: np.ndarray, sigma: float) -> None:
        """Set the model to ``values`` (H, W, 3) where ``mask`` (H, W bool), with noise level at least ``sigma`` DN.

        For pixels whose background was guessed rather than seen (:mod:`ambicap.cues.segmentation`).
        """
        m = np.asarray(mask, bool)
        if not m.any():
            return
        self.bg[m] = np.asarray(values, np.float32)[m]
        self.var[m] = np.maximum(self.var[m], np.float32(sigma) ** 2)
        self.inv_sigma = (1.0 / np.sqrt(self.var)).astype(np.float32)

    # ------------------------------------------------------------ per frame
    def _drift_gains(self, frame: np.ndarray, wb: np.ndarray) -> np.ndarray:
        step = 12
        f = frame[::step, ::step].reshape(-1, 3).astype(np.float32) * wb
        e = self._bg[::step, ::step].reshape(-1, 3) * self._mult
        ok = (e.min(axis=1) > 30) & (f.max(axis=1) < 250)
        if self._prev_person is not None:
            ok &= self._prev_person[::step, ::step].ravel() == 0
        if ok.sum() < 200:
            return np.ones(3, np.float32)
        g = np.median(f[ok] / e[ok], axis=0)
        return np.clip(g, 0.5, 2.0).astype(np.float32)

    def subtract(self, frame: np.ndarray, wb: np.ndarray, lut: np.ndarray):
        """Raw foreground mask and skin values of one frame.

        Parameters
        ----------
        frame : (H, W, 3) uint8 BGR at the working size (before white balance).
        wb : (3,) float32 white-balance gains.
        lut : (32768,) uint8 skin table (:attr:`ambicap.cues.skin.SkinModel.lut`).

        Returns
        -------
        fg : (H, W) uint8 0/255 raw foreground (before clean-up).
        skin : (H, W) uint8 ``255 P(skin)`` on foreground pixels, 0 elsewhere.
        """
        h, w = frame.shape[:2]
        fg = np.empty((h, w), np.uint8)
        skin = np.empty((h, w), np.uint8)
        if not self.ready:
            fg[:] = 0
            skin[:] = 0
            return fg, skin
        p = self.params
        self.gain = self._drift_gains(frame, wb)
        _classify(
            frame,
            wb.astype(np.float32),
            self._bg,
            (self.gain * self._mult).astype(np.float32),
            self.inv_sigma,
            lut,
            p.tau_cd,
            p.tau_d,
            p.alpha_lo,
            p.alpha_hi,
            p.e_min,
            fg,
            skin,
        )
        return fg, skin

    def update(self, frame: np.ndarray, wb: np.ndarray, person: np.ndarray, rate: float | None = None) -> None:
        """Running-average update away from the person.

        Parameters
        ----------
        frame : (H, W, 3) uint8 BGR at the working size.
        wb : (3,) white-balance gains.
        person : (H, W) uint8, non-zero where the model must not learn (dilated silhouette).
        rate : update rate; default ``params.rate``.
        """
        if not self.ready:
            return
        r = self.params.rate if rate is None else float(rate)
        # Fold the global drift into the model first, so it is not learned pixel by pixel.
        if np.any(np.abs(self.gain - 1.0) > 0.01):
            self._mult = (self._mult * ((1.0 - r) + r * self.gain)).astype(np.float32)
            if np.any(np.abs(self._mult - 1.0) > 0.1):
                _ = self.bg  # fold in now and then, so storage and multiplier stay well scaled
        # Half the rows per frame, alternating: the model changes slowly anyway, and it halves the cost.
        self._frames_seen += 1
        _update(
            frame,
            wb.astype(np.float32),
            self._bg,
            self.var,
            self.inv_sigma,
            person,
            np.float32(r),
            np.float32(self.params.sigma_min**2),
            self._frames_seen % 2,
            2,
            self._mult,
        )
        self._prev_person = person

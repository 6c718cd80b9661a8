"""Frame offsets between cameras that were not started together.

What it implements
------------------
Each camera's video is reduced to a 1-D *motion energy* signal

    e_c[t] = mean_pixels | g_c[t] - g_c[t-1] |          (grey levels)

of its frames ``g_c`` converted to grey and downscaled to about
``width`` = 160 pixels wide (area averaging, which also suppresses sensor
noise), then cleaned (:func:`clean_signal`: a 3-frame running median removes
the spikes of a codec's key frames, subtracting a 1 s running mean removes
slow trends). A person who moves is seen moving by every camera at the same
instants, so the signals of two cameras are alike up to a shift; the shift
is the frame offset. ``e_c`` is standardised (zero mean, unit deviation over
its valid samples; a missing frame gives no sample) and the offset of camera
``c`` against the reference camera ``r`` (the first) is

    d_c = argmax_{|d| <= D}  ncc(d),   ncc(d) = corr( e_r[t], e_c[t + d] )

the Pearson correlation over the samples both signals have at that lag
(normalised cross-correlation, e.g. J. P. Lewis, "Fast normalized
cross-correlation", Vision Interface 1995; the audio/motion cross-correlation
used to synchronise unsynchronised cameras, e.g. Shrestha et al.,
"Synchronization of multi-camera video recordings based on audio", ACM MM
2007). ``D`` is ``max_offset`` frames (default 2 s), at most a third of the
signal so that at least two thirds of it overlap at every lag. Offsets are
integers: camera ``c``'s frame ``k + d_c`` shows the instant of the reference
camera's frame ``k`` (:meth:`ambicap.io.MultiCameraInput.set_offsets`).

The correlation peak says how sure the estimate is: a peak below
``WEAK_PEAK`` (a subject that hardly moves, a camera that does not see it)
is reported with a warning, and the offset is then best set by hand
(``--offsets``).

Choices: motion energy rather than foreground area needs no background
model (it is computed before the tracker learns one) and is insensitive to
slow lighting drift; the first ``seconds`` of the clip (default 10 s) are
read once, in order, without skipping frames (a difference of frames a step
apart would blur the motion).
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.ndimage import median_filter, uniform_filter1d

from .errors import InputError
from .naming import normalise_name

__all__ = ["SyncResult", "clean_signal", "estimate_offsets", "motion_signal", "offsets_by_correlation", "parse_offsets"]

log = logging.getLogger("ambicap")

WEAK_PEAK = 0.5  # correlation peak below which an estimated offset is reported as unsure
_MIN_OVERLAP = 8  # samples the two signals must share at a lag for it to count


@dataclass
class SyncResult:
    """Estimated offsets: ``offsets`` {camera: frames}, ``peaks`` {camera: correlation at the offset}."""

    offsets: dict[str, int]
    peaks: dict[str, float]
    reference: str
    n_frames: int
    max_offset: int

    def line(self) -> str:
        """One line for the console: the offsets and their correlation peaks."""
        parts = [f"{c}={d:+d} (peak {self.peaks[c]:.2f})" for c, d in self.offsets.items() if c != self.reference]
        return f"sync: offsets against {self.reference} over {self.n_frames} frames: " + ", ".join(parts)

    def describe(self) -> dict:
        """JSON-ready, for run.json."""
        return {
            "method": "motion-energy cross-correlation",
            "reference": self.reference,
            "n_frames": self.n_frames,
            "max_offset": self.max_offset,
            "peaks": {c: round(float(p), 4) for c, p in self.peaks.items()},
        }


def motion_signal(frames: Iterable[np.ndarray | None], width: int = 160) -> np.ndarray:
    """Motion energy of a frame sequence.

    frames : iterable of (H, W, 3) BGR or (H, W) grey uint8 images, or None for a missing frame.
    Returns (T,) float: ``e[t]`` = mean absolute difference of frames t and t-1
    (grey levels, after downscaling to ``width`` pixels); NaN for t = 0 and
    where either frame is missing.
    """
    out: list[float] = []
    previous = None
    for img in frames:
        if img is None:
            out.append(np.nan)
            previous = None
            continue
        grey = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if img.ndim == 3 else img
        h, w = grey.shape[:2]
        if w > width:
            grey = cv2.resize(grey, (width, max(1, round(h * width / w))), interpolation=cv2.INTER_AREA)
        grey = grey.astype(np.float32)
        out.append(
            np.nan if previous is None or previous.shape != grey.shape else float(np.abs(grey - previous).mean())
        )
        previous = grey
    return np.asarray(out, float)


def clean_signal(e: np.ndarray, window: int) -> np.ndarray:
    """Motion energy ready for correlation: single-frame spikes removed, slow trends removed.

    A running median of 3 frames removes the spike that a video codec's key frame
    puts into every difference (a period of its group of pictures, e.g. 12 frames,
    that would otherwise correlate at multiples of it); subtracting a running mean
    of ``window`` frames (about 1 s) removes slow changes (lighting drift, a
    subject walking nearer) that give broad, misleading correlation. NaN stays NaN.
    """
    e = np.asarray(e, float)
    valid = np.isfinite(e)
    if valid.sum() < 3:
        return e.copy()
    t = np.arange(len(e))
    filled = np.interp(t, t[valid], e[valid])
    filled = median_filter(filled, size=3, mode="mirror")  # mirror: a spike at an end is removed too
    filled = filled - uniform_filter1d(filled, size=max(3, int(window)), mode="mirror")
    return np.where(valid, filled, np.nan)


def _standardise(e: np.ndarray) -> np.ndarray:
    valid = np.isfinite(e)
    if valid.sum() < 2:
        return np.full_like(e, np.nan)
    sd = e[valid].std()
    return (e - e[valid].mean()) / (sd if sd > 0 else 1.0)


def _ncc(a: np.ndarray, b: np.ndarray, lag: int) -> float:
    """Pearson correlation of ``a[t]`` and ``b[t + lag]`` over the samples both have."""
    if lag >= 0:
        x, y = a[: len(a) - lag] if lag else a, b[lag:]
    else:
        x, y = a[-lag:], b[: len(b) + lag]
    n = min(len(x), len(y))
    x, y = x[:n], y[:n]
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < _MIN_OVERLAP:
        return -np.inf
    x, y = x[ok] - x[ok].mean(), y[ok] - y[ok].mean()
    den = float(np.sqrt((x * x).sum() * (y * y).sum()))
    return float((x * y).sum() / den) if den > 0 else 0.0


def offsets_by_correlation(
    signals: Mapping[str, np.ndarray], max_offset: int, reference: str | None = None
) -> tuple[dict[str, int], dict[str, float]]:
    """Offsets (frames) maximising the normalised cross-correlation against ``reference``.

    signals : {camera: (T,) motion energy}, the first camera the reference unless named.
    max_offset : largest |offset| tried (frames); capped at a third of the signal.
    Returns ({camera: offset}, {camera: correlation peak}); the reference has 0 and 1.
    """
    names = list(signals)
    ref = reference or names[0]
    a = _standardise(np.asarray(signals[ref], float))
    limit = max(0, min(int(max_offset), len(a) // 3))
    offsets, peaks = {ref: 0}, {ref: 1.0}
    for c in names:
        if c == ref:
            continue
        b = _standardise(np.asarray(signals[c], float))
        scores = {d: _ncc(a, b, d) for d in range(-limit, limit + 1)}
        best = max(scores, key=lambda d: (scores[d], -abs(d)))
        offsets[c], peaks[c] = best, max(scores[best], -1.0)
    return {n: offsets[n] for n in names}, {n: peaks[n] for n in names}


def estimate_offsets(
    reopen,
    camera_names: Sequence[str],
    fps: float,
    n_available: int | None,
    seconds: float = 10.0,
    max_offset_s: float = 2.0,
) -> SyncResult:
    """Estimate each camera's frame offset from the first ``seconds`` of the clip.

    reopen : ``reopen(frames: slice) -> MultiCameraInput`` opening the inputs again (unshifted).
    camera_names : the cameras, the first the reference.
    fps : frame rate (Hz); n_available : frames of the inputs (None: live, an error).
    Returns a :class:`SyncResult`; warns for a correlation peak under ``WEAK_PEAK``.
    """
    if n_available is None:
        raise InputError("--sync auto needs video files or image folders, not live cameras", field="sync")
    n = min(int(n_available), max(2, round(seconds * fps)))
    if n < 3 * _MIN_OVERLAP:
        raise InputError(f"--sync auto needs at least {3 * _MIN_OVERLAP} frames, the inputs have {n}", field="sync")
    frames: dict[str, list] = {c: [] for c in camera_names}
    inp = reopen(slice(0, n))
    try:
        for _, _, images in inp:
            for c in camera_names:
                frames[c].append(images.get(c))
    finally:
        inp.close()
    signals = {c: clean_signal(motion_signal(frames[c]), round(fps)) for c in camera_names}
    max_offset = max(1, round(max_offset_s * fps))
    offsets, peaks = offsets_by_correlation(signals, max_offset)
    result = SyncResult(offsets, peaks, camera_names[0], n, min(max_offset, n // 3))
    for c, p in peaks.items():
        if p < WEAK_PEAK:
            log.warning(
                "sync: camera %s correlates weakly with %s (peak %.2f): its offset %+d is unsure; "
                "check it or set it with --offsets",
                c,
                camera_names[0],
                p,
                offsets[c],
            )
    return result


def parse_offsets(text: str, camera_names: Sequence[str] | None = None) -> dict[str, int]:
    """``"cam_01=0,cam_02=3"`` -> {camera: frames}; names matched to ``camera_names`` when given.

    Cameras left out have offset 0. Raises InputError (field "offsets") naming the bad item.
    """
    out: dict[str, int] = {}
    for item in str(text).split(","):
        name, sep, value = item.strip().partition("=")
        name, value = name.strip(), value.strip()
        try:
            frames = int(value)
        except ValueError:
            frames = None
        if not sep or not name or frames is None:
            raise InputError(
                f"{item.strip()!r} is not CAMERA=FRAMES (an integer), e.g. cam01=0,cam02=3", field="offsets"
            )
        out[name] = frames
    if camera_names is None:
        return out
    by_key = {normalise_name(c): c for c in camera_names}
    matched: dict[str, int] = {}
    for name, frames in out.items():
        cam = name if name in camera_names else by_key.get(normalise_name(name))
        if cam is None:
            raise InputError(f"camera {name!r} is not one of the inputs' cameras {list(camera_names)}", field="offsets")
        matched[cam] = frames
    return {c: matched.get(c, 0) for c in camera_names}

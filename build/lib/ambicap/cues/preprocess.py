"""Per-frame preprocessing: Bayer demosaicing, working size, white balance.

Maths
-----
*Demosaicing* is :func:`ambicap.imaging.bayer.demosaic` (OpenCV's bilinear
``COLOR_Bayer<XY>2BGR`` conversion; pattern names "BG", "GB", "RG", "GR", or
the sensor layouts "RGGB", "GRBG", "BGGR", "GBRG"), re-exported here.

*Working size.* Frames are reduced with area averaging (``cv2.INTER_AREA``)
to fit a box of ``(640, 480)`` (landscape) or ``(480, 640)`` (portrait)
keeping the aspect ratio, as in the paper (Fontmarty et al., ICIP 2008, 4.1:
Bayer 1024x768 -> RGB -> 640x480 -> white balance). The intrinsics follow with
:meth:`ambicap.cameras.Camera.resized`: ``f' = s f`` and ``c' = (c + 0.5) s - 0.5``
(pixel-centre convention of ``cv2.resize``).

*Footage vs calibration size.* When the video size differs from the
calibration's by a few pixels (encoder padding or cropping at the right or
bottom, e.g. 1080 vs 1088) the calibration's intrinsics are kept unchanged
(same principal point, the missing columns simply do not exist) and a warning
is logged once; when the aspect ratio is the same but the size differs (the
video was rescaled) the intrinsics are scaled; anything else is an error.

*White balance.* Per-channel gains ``g_c`` multiply the image. Grey world
(Buchsbaum, J. Franklin Inst. 310(1), 1980) sets ``g_c = mean(I_G) / mean(I_c)``
so that the scene average is grey; it is estimated once (from the first frame
or a background frame) and then frozen, because per-frame gains would change
with the person's clothes and break the background model. Gains are clamped
to ``[0.5, 2]`` so a room dominated by one colour cannot swing the image.
"""

from __future__ import annotations

import logging

import cv2
import numpy as np

from ambicap.cameras import Camera, CameraRig
from ambicap.imaging.bayer import demosaic

__all__ = [
    "demosaic",
    "working_size",
    "camera_for_footage",
    "grey_world_gains",
    "to_bgr",
    "resize_to",
]

log = logging.getLogger(__name__)

# Size differences up to this many pixels per side are taken for encoder
# padding/cropping rather than rescaling (H.264 pads to multiples of 16).
PAD_TOLERANCE_PX = 16

_warned: set = set()


def _warn_once(key, msg: str) -> None:
    if key not in _warned:
        _warned.add(key)
        log.warning(msg)


def to_bgr(frame: np.ndarray, bayer: str | None = None) -> np.ndarray:
    """Any supported frame (BGR, grey, Bayer raw, BGRA, uint16) as a BGR uint8 image.

    Parameters
    ----------
    frame : (H, W) or (H, W, 3|4) array.
    bayer : Bayer pattern of raw frames; None means a single-channel frame is grey.
        With a pattern, a 3-channel frame whose channels are equal is taken for a
        mosaic stored in a colour container; other 3-channel frames are BGR.

    Returns
    -------
    (H, W, 3) uint8 BGR.
    """
    f = np.asarray(frame)
    if bayer and f.ndim == 3 and f.shape[2] == 3:
        # A raw mosaic stored in a colour video or PNG has equal channels; a real
        # colour image (e.g. an empty background frame saved as BGR) is used as it is.
        # (lossy video codecs leave them only nearly equal).
        sub = f[::7, ::7].astype(np.int16)
        if np.abs(sub[..., 0] - sub[..., 1]).mean() + np.abs(sub[..., 0] - sub[..., 2]).mean() < 10.0:
            f = np.ascontiguousarray(f[..., 0])
    if f.ndim == 2:
        f = demosaic(f, bayer) if bayer else cv2.cvtColor(f, cv2.COLOR_GRAY2BGR)
    elif f.ndim == 3 and f.shape[2] == 4:
        f = cv2.cvtColor(f, cv2.COLOR_BGRA2BGR)
    elif f.ndim == 3 and f.shape[2] == 1:
        f = cv2.cvtColor(f[..., 0], cv2.COLOR_GRAY2BGR)
    elif not (f.ndim == 3 and f.shape[2] == 3):
        raise ValueError(f"a frame must be (H, W) or (H, W, 3), got shape {f.shape}")
    if f.dtype == np.uint16:
        f = (f >> 8).astype(np.uint8)
    elif f.dtype != np.uint8:
        if np.issubdtype(f.dtype, np.floating) and f.size and float(np.nanmax(f)) <= 1.0:
            f = f * 255.0
        f = np.clip(f, 0, 255).astype(np.uint8)
    return f


def working_size(size: tuple[int, int], box: tuple[int, int] = (640, 480)) -> tuple[int, int]:
    """Largest size with the aspect ratio of ``size`` that fits ``box`` (turned to the same orientation).

    Parameters
    ----------
    size : (width, height) of the footage, pixels.
    box : (width, height) of the landscape working box (the paper's 640x480).

    Returns
    -------
    (width, height), pixels, never larger than ``size`` (no upsampling).
    """
    w, h = int(size[0]), int(size[1])
    bw, bh = max(box), min(box)
    if h > w:
        bw, bh = bh, bw
    s = min(bw / w, bh / h, 1.0)
    return max(16, int(round(w * s))), max(16, int(round(h * s)))


def camera_for_footage(cam: Camera, footage_size: tuple[int, int]) -> Camera:
    """The camera model valid for images of ``footage_size`` (see module docstring).

    Parameters
    ----------
    cam : calibrated camera (its ``size`` is the calibration's image size).
    footage_size : (width, height) of the delivered frames.

    Returns
    -------
    Camera with ``size == footage_size``.

    Raises
    ------
    ValueError
        If the aspect ratios differ by more than a few pixels of padding.
    """
    fw, fh = int(footage_size[0]), int(footage_size[1])
    cw, ch = cam.size
    if (fw, fh) == (cw, ch):
        return cam
    if abs(fw - cw) <= PAD_TOLERANCE_PX and abs(fh - ch) <= PAD_TOLERANCE_PX:
        _warn_once(
            (cam.name, fw, fh),
            f"camera {cam.name}: frames are {fw}x{fh} but the calibration says {cw}x{ch}; "
            "taking the difference for encoder padding/cropping and keeping the calibration's intrinsics",
        )
        return Camera(cam.name, cam.K, cam.dist, cam.R, cam.t, (fw, fh))
    if abs(fw / fh - cw / ch) * max(fh, ch) <= 2.0:
        _warn_once(
            (cam.name, fw, fh, "scale"),
            f"camera {cam.name}: frames are {fw}x{fh}, calibration {cw}x{ch}; scaling the intrinsics",
        )
        return cam.resized((fw, fh))
    raise ValueError(
        f"camera {cam.name}: frames are {fw}x{fh} but the calibration is {cw}x{ch} "
        "(different aspect ratio: wrong calibration or camera order?)"
    )


def rig_for_footage(rig: CameraRig, sizes) -> CameraRig:
    """:func:`camera_for_footage` for every camera; ``sizes`` is one (w, h) per camera (None keeps it)."""
    return CameraRig(c if s is None else camera_for_footage(c, s) for c, s in zip(rig, sizes))


def grey_world_gains(image: np.ndarray, step: int = 4, clamp: tuple[float, float] = (0.5, 2.0)) -> np.ndarray:
    """Grey-world white-balance gains of a BGR image.

    Parameters
    ----------
    image : (H, W, 3) uint8 BGR.
    step : subsampling step (the mean of a grid of pixels is enough).
    clamp : bounds of the gains.

    Returns
    -------
    (3,) float32 gains (B, G, R), green normalised to 1.
    """
    sub = image[::step, ::step].reshape(-1, 3).astype(np.float64)
    # Saturated pixels carry no colour information.
    ok = sub.max(axis=1) < 250
    if ok.sum() > 100:
        sub = sub[ok]
    m = np.maximum(sub.mean(axis=0), 1.0)
    g = np.clip(m[1] / m, clamp[0], clamp[1])
    return g.astype(np.float32)


def resize_to(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Area-averaged resize to ``size`` = (width, height); no copy when the size already matches."""
    h, w = image.shape[:2]
    if (w, h) == tuple(size):
        return image
    interp = cv2.INTER_AREA if w >= size[0] else cv2.INTER_LINEAR
    return cv2.resize(image, tuple(int(v) for v in size), interpolation=interp)

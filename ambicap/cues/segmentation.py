"""Making silhouettes whole: the person burned into a background learned from the clip, and holes.

Burned-in person
----------------
A background learned from frames of the clip itself (no empty frame) is a
per-pixel temporal median (:func:`ambicap.cues.background.masked_median`).
Where the person covers a pixel in more than half of the frames (a subject
balancing on the spot: torso, shorts, the standing leg) the median *is* the
person, and the masked second pass makes it worse, not better: the frames in
which that pixel shows the wall are the ones the first model calls
foreground, so they are the ones excluded. The silhouette then loses the
torso in every frame, and the places the person left become "ghosts".

The burned-in part is found in the learned background image ``E`` itself:

    B = (P_skin(E) > 0.5  or  |E| dark)  and  inside R,

where ``R`` is the region the person sweeps during the learning frames (the
union of the first model's foreground, closed and with its holes filled) and
``P_skin`` the skin model's probability (:mod:`ambicap.cues.skin`). Skin is
not a colour of the room near the person in most scenes, so skin in the
background near where the person moves is the person; dark pixels count only
where they are enclosed by that skin (a closing of the skin part), which takes
in dark shorts or hair without taking a dark floor. ``B`` is grown by a few
pixels and filled by inpainting from its border (Telea, "An image inpainting
technique based on the fast marching method", J. Graphics Tools 9(1), 2004,
``cv2.inpaint``): the wall behind a torso is best guessed from the wall
around it. Its noise level is raised (``B`` is a guess, not a measurement),
and the running update of :class:`ambicap.cues.background.BackgroundModel`
replaces the guess wherever the person later uncovers it.

A third masked median (:func:`relearn_after_repair`) follows the repair: with
the person inpainted, the model calls him foreground where he stood and the
wall background in the learning frames where he left it, so those frames are
now the median's valid samples (before the repair they were the excluded
ones); a pixel with fewer than two valid samples keeps the inpainted guess.
Over-including in ``B`` is therefore cheap wherever the true background shows
in two learning frames and is close to the guess (``CueConfig.burn_close_m``
0.5 m takes in black shorts and a cap, ``docs/decisions/cues.md``).

Background update
-----------------
With the tracked body's projection ``M`` (:func:`prior_protected_region`,
``CueConfig.body_prior``, over learned backgrounds only) the update must not
learn ``dilate(M) | dilate(F & moving)``, ``F`` the foreground and ``moving``
a grey change over 12 DN against the previous frame: still foreground away
from the body (a ghost, someone standing still) is learned, someone who moves
is not. Without a projection:
:func:`protected_region` says where the running update must not learn: the
foreground, dilated.

Holes
-----
:func:`fill_holes` fills the background components enclosed by the
silhouette that are smaller than ``max_area`` pixels: a shirt the colour of
the wall behind it leaves holes, while a real gap between an arm and the
torso is usually larger. The area is set in metres at the subject distance
by the caller.
"""

from __future__ import annotations

import cv2
import numpy as np

from .background import clean_mask

__all__ = [
    "burned_in_mask",
    "fill_holes",
    "prior_protected_region",
    "protected_region",
    "repair_burn_in",
    "relearn_after_repair",
    "repair_learned_background",
    "sweep_region",
]


def _skin_of(image: np.ndarray, lut: np.ndarray) -> np.ndarray:
    im = np.clip(image, 0, 255).astype(np.int32)
    q = ((im[..., 0] >> 3) << 10) | ((im[..., 1] >> 3) << 5) | (im[..., 2] >> 3)
    return lut[q]


def fill_holes(mask: np.ndarray, max_area: int, roi=None) -> np.ndarray:
    """``mask`` (0/255 uint8) with its enclosed background components under ``max_area`` pixels set to 255.

    ``roi``: (x0, y0, x1, y1) holding all of the mask's foreground (holes lie inside it), or None.
    """
    if max_area <= 0:
        return mask
    if roi is None:
        if not mask.any():
            return mask
        x0, y0, x1, y1 = 0, 0, mask.shape[1], mask.shape[0]
    else:
        x0, y0, x1, y1 = (int(v) for v in roi)
    # a frame of background around the box: what touches it is outside, not a hole
    sub = cv2.copyMakeBorder(mask[y0:y1, x0:x1], 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0)
    inv = cv2.bitwise_not(sub)
    try:
        n, lab, stats, _ = cv2.connectedComponentsWithStats(inv, connectivity=4, ltype=cv2.CV_16U)
    except cv2.error:
        n, lab, stats, _ = cv2.connectedComponentsWithStats(inv, connectivity=4)
    if n <= 2:
        return mask
    outside = int(lab[0, 0])
    hole = stats[:, cv2.CC_STAT_AREA] <= max_area
    hole[0] = False
    hole[outside] = False
    if not hole.any():
        return mask
    out = mask.copy()
    fill = hole[lab[1:-1, 1:-1]]
    out[y0:y1, x0:x1][fill] = 255
    return out


def sweep_region(foregrounds, close_px: int) -> np.ndarray:
    """Where the person went during the learning frames: union of the (H, W) masks, closed, holes filled (bool)."""
    u = np.zeros(np.asarray(foregrounds[0]).shape, np.uint8)
    for f in foregrounds:
        u |= (np.asarray(f) > 0).astype(np.uint8)
    u *= 255
    k = max(3, int(close_px) | 1)
    u = cv2.morphologyEx(u, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
    return fill_holes(u, u.size) > 0


def burned_in_mask(
    bg: np.ndarray,
    lut: np.ndarray,
    region: np.ndarray,
    close_px: int,
    dark: float = 60.0,
    grow_px: int = 3,
) -> np.ndarray:
    """Pixels of the learned background ``bg`` (H, W, 3) that show the person (bool); see the module docstring.

    ``region``: the sweep region (bool); ``close_px``: closing diameter that joins the skin parts
    and takes in what they enclose; ``dark``: |E| below which a pixel enclosed by skin counts.
    """
    skin = _skin_of(bg, lut) > 127
    skin &= region
    if not skin.any():
        return np.zeros(region.shape, bool)
    s8 = skin.astype(np.uint8) * 255
    # only skin parts of some size: isolated skin-coloured speckles of the room are not a body
    n, lab, stats, _ = cv2.connectedComponentsWithStats(s8, connectivity=8)
    big = stats[:, cv2.CC_STAT_AREA] >= max(20, (close_px * close_px) // 8)
    big[0] = False
    s8 = (big[lab] * 255).astype(np.uint8)
    k = max(3, int(close_px) | 1)
    closed = cv2.morphologyEx(s8, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))) > 0
    bright = np.sqrt((np.asarray(bg, np.float32) ** 2).sum(axis=-1))
    burned = (s8 > 0) | (closed & (bright < dark * np.sqrt(3.0)) & region)
    if grow_px > 0:
        g = 2 * int(grow_px) + 1
        burned = cv2.dilate(burned.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (g, g))) > 0
    return burned


def repair_burn_in(bg: np.ndarray, burned: np.ndarray, radius: int = 5) -> np.ndarray:
    """``bg`` (H, W, 3 float) with the ``burned`` pixels inpainted from their border (float32)."""
    if not burned.any():
        return np.asarray(bg, np.float32)
    img = np.clip(bg, 0, 255).astype(np.uint8)
    out = cv2.inpaint(img, burned.astype(np.uint8) * 255, int(radius), cv2.INPAINT_TELEA).astype(np.float32)
    keep = ~burned
    out[keep] = np.asarray(bg, np.float32)[keep]
    return out


def _dilate_near(mask: np.ndarray, ker: np.ndarray) -> np.ndarray:
    """``cv2.dilate(mask, ker)`` computed only over the mask's bounding box grown by the kernel (same result)."""
    x, y, w, h = cv2.boundingRect(mask)
    out = np.zeros_like(mask)
    if w == 0 or h == 0:
        return out
    ry, rx = ker.shape[0] // 2, ker.shape[1] // 2
    H, W = mask.shape
    x0, y0, x1, y1 = max(0, x - rx), max(0, y - ry), min(W, x + w + rx), min(H, y + h + ry)
    out[y0:y1, x0:x1] = cv2.dilate(mask[y0:y1, x0:x1], ker)
    return out


def protected_region(fg: np.ndarray, margin_px: int) -> np.ndarray:
    """Where the background must not learn this frame (uint8, non-zero = protected): the foreground ``fg``
    (H, W) dilated by ``margin_px``."""
    k = max(3, int(margin_px) | 1)
    return _dilate_near(fg, cv2.getStructuringElement(cv2.MORPH_RECT, (k, k)))


def prior_protected_region(
    fg: np.ndarray,
    frame: np.ndarray,
    prev: np.ndarray | None,
    prior: np.ndarray,
    margin_px: int,
    still_dn: float = 12.0,
) -> np.ndarray:
    """Where the background must not learn, given the tracked body's projection ``prior`` (uint8, non-zero = protected).

    Protected: the projected body dilated by ``margin_px``, and foreground anywhere that moves
    (grey change over ``still_dn`` against the previous frame ``prev``), dilated likewise, so a
    second person who moves does not pull the model and a limb the estimate misses while it
    moves is kept. Foreground that is still and farther than the margin from the projected body
    (a ghost of the learning frames, someone standing still) is learned by the running average.
    The lock-in this risks (a still limb the estimate misplaces by more than the margin fades
    into the background) is bounded by the margin and the update's rate.
    """
    k = max(3, int(margin_px) | 1)
    ker = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
    out = _dilate_near((prior > 0).view(np.uint8) * np.uint8(255), ker)
    if prev is None or prev.shape != frame.shape:
        return out | _dilate_near(fg, ker)
    outside = ((fg > 0) & (out == 0)).view(np.uint8)
    x, y, w, h = cv2.boundingRect(outside)
    if w == 0 or h == 0:
        return out
    # the motion test over the outside foreground's box only (numpy's channel max over the whole frame was 5 ms)
    d = cv2.absdiff(frame[y : y + h, x : x + w], prev[y : y + h, x : x + w])
    moving = np.maximum(np.maximum(d[..., 0], d[..., 1]), d[..., 2]) > still_dn
    keep = np.zeros_like(out)
    keep[y : y + h, x : x + w][moving & (outside[y : y + h, x : x + w] > 0)] = 255
    if keep.any():
        out |= _dilate_near(keep, ker)
    return out


def repair_learned_background(
    bgm, foregrounds, frames, lut, m2px: float, close_m: float = 0.2, dark: float = 60.0
) -> int:
    """Find and inpaint the person burned into a learned :class:`~ambicap.cues.background.BackgroundModel`.

    ``foregrounds``: the first model's cleaned foreground (0/255) of each learning frame;
    ``frames``: those frames (white-balanced BGR); ``m2px``: pixels per metre at the subject.
    Sweep closing 0.3 m, body closing ``close_m``. Returns the number of pixels inpainted.
    """
    region = sweep_region(foregrounds, int(round(0.3 * m2px)))
    burned = burned_in_mask(bgm.bg, lut, region, int(round(close_m * m2px)), dark=dark)
    if burned.any():
        bgm.overwrite(burned, repair_burn_in(bgm.bg, burned), 2.0 * bgm.params.sigma_min)
    return int(burned.sum())


def relearn_after_repair(
    bgm,
    stack,
    frames,
    wb,
    lut,
    min_area: int,
    dilate_px: int,
    min_samples: int = 2,
) -> int:
    """A third masked median, excluding the foreground of the repaired model; returns the pixels re-learned.

    After :func:`repair_learned_background` the model calls the person foreground where he
    stood through most learning frames, and the wall background in the frames where he left
    it, so those frames are the valid samples of the masked median now (before the repair
    they were the excluded ones). Pixels with fewer than ``min_samples`` valid samples keep the
    repaired guess (and its noise level). ``stack``: the white-balanced learning frames,
    ``frames`` the same before white balance (what :meth:`BackgroundModel.subtract` takes).
    """
    k = max(3, int(dilate_px) | 1)
    ker = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
    excl = []
    for f in frames:
        fg, _ = bgm.subtract(f, wb, lut)
        excl.append(cv2.dilate(clean_mask(fg, min_area), ker) > 0)
    ex = np.stack(excl)
    guess_bg, guess_var = bgm.bg.copy(), bgm.var.copy()
    bgm.initialise(stack, exclude=ex)
    few = (~ex).sum(axis=0) < int(min_samples)
    bg = bgm.bg
    bg[few] = guess_bg[few]
    bgm.var[few] = guess_var[few]
    bgm.inv_sigma = (1.0 / np.sqrt(bgm.var)).astype(np.float32)
    return int((~few).sum())

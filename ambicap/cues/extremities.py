"""Hands from the shape of the silhouette: its extremities, where skin colour is missing.

Fontmarty et al. (ICIP 2008, 3.1) take the head and the hands as the body's
extremities; the skin cue finds them only where they show skin to a camera
(sleeves, gloves, dark skin against a brown floor, a hand turned away give
none). The silhouette has extremities whatever the colours: the ends of its
limbs. Haritaoglu, Harwood & Davis (W4, IEEE PAMI 22(8), 2000) find head,
hands and feet as the silhouette's boundary points farthest from its centre;
we use the *geodesic* distance inside the silhouette instead of the straight
one, so that a hand raised beside the head or an arm folded down still ends
where the limb ends.

Maths
-----
On the silhouette's main component (sampled every ``step`` pixels), the torso
centre ``o`` is the maximum of the distance transform (the thickest part of a
person's silhouette is the trunk). The geodesic distance ``g(x)`` from ``o``
inside the mask is computed with a two-pass 3x3 chamfer (weights 1 and
sqrt 2; Borgefors, CVGIP 34, 1986), repeated until no value changes (a
concave limb needs more than one forward/backward pair). Along the outer
contour, the extremities are the points where ``g`` is maximal within
``±nms_m`` of arc length and at least ``min_geo_m``: the ends of the limbs
and of the head. They are kept in decreasing ``g`` with a Euclidean
suppression radius ``nms_m``.

Which end is which uses world-up in the image (the local up direction ``u``
and scale from :func:`ambicap.cues.apex.up_direction`): an extremity in the
lowest ``low_frac`` of the silhouette's extent along ``u`` is a foot or a
knee, one within ``head_m`` of the silhouette apex (or of its highest point)
is the head; the others are hand candidates if the limb behind them is
narrow: the silhouette pixels between 2 and 3.5 ``hand_m`` geodesically
behind the tip (within 4 ``hand_m`` of it) are at most ``max_width_m`` wide
on average (their area over the band's depth). Behind a hand lies a forearm
(about 0.1 m wide, median 0.10 m over the extremities within 0.15 m of a true
hand on the six accuracy scenes); behind an elbow of an arm folded against
the body (hands on the hips or the belly) lie the upper arm and the forearm
side by side, or the torso (median 0.32 m over the extremities at a true
elbow). The hand centre is the centroid
of the silhouette pixels within ``hand_m`` of the tip whose geodesic distance
is within ``2 hand_m`` of the tip's (the end of the limb, not the torso it may
touch), which puts it about half a hand inside the fingertips.

The candidates are 2D blobs of kind "shape" (:class:`ambicap.cues.blobs.Blob2D`)
matched and triangulated with the skin blobs (:func:`ambicap.cues.blobs.match_blobs`);
a shape candidate within ``skin_m`` of a skin blob is dropped (the skin blob
is the same hand, better located), which is how shape and colour combine:
colour where there is skin, shape where there is none.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numba import njit

from .blobs import Blob2D

__all__ = ["ExtremityParams", "geodesic_distance", "silhouette_extremities", "drop_covered"]

_SQRT2 = float(np.sqrt(2.0))


@dataclass
class ExtremityParams:
    """Settings of the silhouette-extremity hand cue (see module docstring).

    Attributes
    ----------
    enabled : compute the cue at all (default off: it finds hands on every scene but turned the
        independent renderer's ``pointing3`` backwards end to end; docs/decisions/cues.md).
    step : pixel stride of the analysis (speed).
    min_geo_m : an extremity lies at least this geodesic distance from the torso centre, m.
    nms_m : arc length and Euclidean radius of the non-maximum suppression, m.
    low_frac : extremities in this lowest fraction of the silhouette's extent along world-up are legs.
    head_m : extremities within this distance of the apex are the head, m.
    hand_m : radius of the tip region whose centroid is the hand centre, m.
    max_width_m : widest limb cross-section behind a hand tip, m (upper arm and forearm side by side: wider).
    max_per_camera : at most this many hand candidates per camera (the farthest geodesically).
    skin_m : a candidate within this distance of a skin blob's centre is that blob's hand, m.
    """

    enabled: bool = False  # off: docs/decisions/cues.md ("Hands from the silhouette's extremities")
    step: int = 3
    min_geo_m: float = 0.35
    nms_m: float = 0.2
    low_frac: float = 0.4
    head_m: float = 0.15
    hand_m: float = 0.09
    max_width_m: float = 0.16
    max_per_camera: int = 3
    skin_m: float = 0.1


@njit(cache=True)
def _chamfer(mask: np.ndarray, seed_y: int, seed_x: int, max_iter: int) -> np.ndarray:
    h, w = mask.shape
    inf = np.float32(1e9)
    d = np.full((h, w), inf, np.float32)
    d[seed_y, seed_x] = 0.0
    s2 = np.float32(_SQRT2)
    for _ in range(max_iter):
        changed = False
        for y in range(h):
            for x in range(w):
                if not mask[y, x]:
                    continue
                v = d[y, x]
                if x > 0 and mask[y, x - 1] and d[y, x - 1] + 1.0 < v:
                    v = d[y, x - 1] + 1.0
                if y > 0:
                    if mask[y - 1, x] and d[y - 1, x] + 1.0 < v:
                        v = d[y - 1, x] + 1.0
                    if x > 0 and mask[y - 1, x - 1] and d[y - 1, x - 1] + s2 < v:
                        v = d[y - 1, x - 1] + s2
                    if x < w - 1 and mask[y - 1, x + 1] and d[y - 1, x + 1] + s2 < v:
                        v = d[y - 1, x + 1] + s2
                if v < d[y, x]:
                    d[y, x] = v
                    changed = True
        for y in range(h - 1, -1, -1):
            for x in range(w - 1, -1, -1):
                if not mask[y, x]:
                    continue
                v = d[y, x]
                if x < w - 1 and mask[y, x + 1] and d[y, x + 1] + 1.0 < v:
                    v = d[y, x + 1] + 1.0
                if y < h - 1:
                    if mask[y + 1, x] and d[y + 1, x] + 1.0 < v:
                        v = d[y + 1, x] + 1.0
                    if x < w - 1 and mask[y + 1, x + 1] and d[y + 1, x + 1] + s2 < v:
                        v = d[y + 1, x + 1] + s2
                    if x > 0 and mask[y + 1, x - 1] and d[y + 1, x - 1] + s2 < v:
                        v = d[y + 1, x - 1] + s2
                if v < d[y, x]:
                    d[y, x] = v
                    changed = True
        if not changed:
            break
    return d


def geodesic_distance(mask: np.ndarray, seed, max_iter: int = 6) -> np.ndarray:
    """Chamfer geodesic distance (pixels) inside ``mask`` from ``seed`` (row, col); 1e9 where unreachable or outside."""
    m = np.ascontiguousarray(np.asarray(mask) > 0)
    return _chamfer(m, int(seed[0]), int(seed[1]), int(max_iter))


def silhouette_extremities(
    fg: np.ndarray,
    roi,
    up: np.ndarray,
    px_per_m: float,
    apex_point=None,
    params: ExtremityParams | None = None,
    trace: list | None = None,
) -> list[Blob2D]:
    """Hand candidates at the extremities of one camera's silhouette (working-size pixels).

    Parameters
    ----------
    fg : (H, W) uint8 0/255 (or bool) cleaned silhouette.
    roi : (x0, y0, x1, y1) box of the silhouette (x1, y1 exclusive).
    up : (2,) unit image direction of world up at the person.
    px_per_m : image scale at the person's depth, pixels per metre.
    apex_point : (2,) apex of the silhouette (top of the head) or None (its highest point is used).
    params : :class:`ExtremityParams`.
    trace : optional list that gets, per extremity judged as a hand, a dict of its tip (pixels),
        geodesic distance, cross-sections and width behind it (m) (diagnostics).

    Returns
    -------
    list of :class:`Blob2D` of kind "shape", farthest from the torso (geodesically) first.
    """
    p = params or ExtremityParams()
    x0, y0, x1, y1 = roi
    s = max(1, int(p.step))
    crop = fg[y0:y1:s, x0:x1:s]
    crop = (crop > 0).astype(np.uint8)
    n, lab, st, _ = cv2.connectedComponentsWithStats(crop, connectivity=8)
    if n <= 1:
        return []
    main = 1 + int(np.argmax(st[1:, cv2.CC_STAT_AREA]))
    mask = (lab == main).astype(np.uint8)
    ppm = px_per_m / s  # crop pixels per metre
    dt = cv2.distanceTransform(mask, cv2.DIST_L2, 3)
    oy, ox = np.unravel_index(int(np.argmax(dt)), dt.shape)
    geo = geodesic_distance(mask, (oy, ox))
    cs, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not cs:
        return []
    cont = max(cs, key=len).reshape(-1, 2)  # (K, 2) x, y in crop pixels
    g = geo[cont[:, 1], cont[:, 0]]
    g = np.where(g < 1e8, g, -1.0)
    win = max(3, int(round(2 * p.nms_m * ppm)) | 1)
    from scipy.ndimage import maximum_filter1d  # noqa: PLC0415 - the cue is off by default: no import at start-up

    peak = (g >= maximum_filter1d(g, win, mode="wrap")) & (g >= p.min_geo_m * ppm)
    if not peak.any():
        return []
    # Heights along world-up, from the silhouette's lowest contour point.
    up = np.asarray(up, float)
    a = cont @ up
    a_lo, a_hi = float(a.min()), float(a.max())
    top = cont[int(np.argmax(a))].astype(float)
    if apex_point is not None:
        top = (np.asarray(apex_point, float) - (x0, y0)) / s
    order = np.flatnonzero(peak)
    order = order[np.argsort(-g[order], kind="stable")]
    kept: list[int] = []
    for k in order:
        q = cont[k].astype(float)
        if any(np.hypot(*(q - cont[j])) < p.nms_m * ppm for j in kept):
            continue
        kept.append(int(k))
    out: list[Blob2D] = []
    r_tip = p.hand_m * ppm
    for k in kept:
        q = cont[k].astype(float)
        if a_hi > a_lo and (a[k] - a_lo) / (a_hi - a_lo) < p.low_frac:
            continue  # a foot or a knee
        if np.hypot(*(q - top)) < p.head_m * ppm:
            continue  # the head
        sections, width = _behind(mask, geo, q, float(g[k]), r_tip)
        if trace is not None:
            trace.append(
                {"tip": q * s + (x0, y0), "geo_m": float(g[k]) / ppm, "sections": sections, "width_m": width / ppm}
            )
        if width > p.max_width_m * ppm:
            continue  # upper arm and forearm side by side (an elbow of a folded arm), or the torso: not a limb's end
        bx0, by0 = max(0, int(q[0] - r_tip) - 1), max(0, int(q[1] - r_tip) - 1)
        bx1, by1 = int(q[0] + r_tip) + 2, int(q[1] + r_tip) + 2
        sub = mask[by0:by1, bx0:bx1] > 0
        yy, xx = np.mgrid[by0 : by0 + sub.shape[0], bx0 : bx0 + sub.shape[1]]
        near = sub & ((xx - q[0]) ** 2 + (yy - q[1]) ** 2 <= r_tip**2)
        near &= geo[by0:by1, bx0:bx1] >= g[k] - 2 * r_tip
        if not near.any():
            continue
        cx = float(xx[near].mean()) * s + x0
        cy = float(yy[near].mean()) * s + y0
        area = float(near.sum()) * s * s
        xs, ys = xx[near] * s + x0, yy[near] * s + y0
        bbox = (int(xs.min()), int(ys.min()), int(xs.max() - xs.min()) + s, int(ys.max() - ys.min()) + s)
        out.append(Blob2D(np.array([cx, cy]), area, float(np.sqrt(area / np.pi)), bbox, 0.0, "shape"))
        if len(out) >= p.max_per_camera:
            break
    return out


def _behind(mask: np.ndarray, geo: np.ndarray, q: np.ndarray, g_tip: float, r: float) -> tuple[int, float]:
    """(number of limb cross-sections, their mean width in pixels) 2 to 3.5 ``r`` geodesically behind ``q``.

    One narrow section for the end of a limb; two where the extremity is the meeting point of two
    geodesic paths (the bend of an arm whose hand rests on the head), one wide section where upper
    arm and forearm lie side by side (an elbow of an arm folded against the body).
    """
    R = 4.0 * r
    x0, y0 = max(0, int(q[0] - R)), max(0, int(q[1] - R))
    x1, y1 = int(q[0] + R) + 1, int(q[1] + R) + 1
    gw = geo[y0:y1, x0:x1]
    band = (mask[y0:y1, x0:x1] > 0) & (gw >= g_tip - 3.5 * r) & (gw <= g_tip - 2.0 * r)
    yy, xx = np.mgrid[y0 : y0 + band.shape[0], x0 : x0 + band.shape[1]]
    band &= (xx - q[0]) ** 2 + (yy - q[1]) ** 2 <= R * R
    n, _, st, _ = cv2.connectedComponentsWithStats(band.astype(np.uint8), connectivity=8)
    areas = st[1:, cv2.CC_STAT_AREA]
    areas = areas[areas >= 2]
    return int(len(areas)), float(areas.sum()) / max(1, len(areas)) / (1.5 * r)


def drop_covered(shape: list[Blob2D], skin: list[Blob2D], dist_px: float) -> list[Blob2D]:
    """The shape candidates farther than ``dist_px`` from every compact skin blob (the others are that skin's hand)."""
    cen = [b.center for b in skin if b.kind != "large"]
    if not cen:
        return shape
    C = np.array(cen)
    return [b for b in shape if np.min(np.linalg.norm(C - b.center, axis=1)) > dist_px]

"""Head from the top of the silhouette: a head cue that needs no skin.

With few cameras one of them often sees the back of the head (hair, a cap),
so no skin blob of the head can be triangulated. In most standing poses the
highest point of the person's silhouette is the top of the head; its images
in two or more cameras triangulate to the top of the head, and the head centre
lies about one head "height" below it.

Maths
-----
*World-up in the image.* Cameras are arbitrary (tilted, portrait), so "top"
means highest in the world, not the top image row. The centroid ``c`` of the
silhouette's main component is back-projected to the depth of the rig's
reference point (:func:`ambicap.cues.blobs.reference_point`, the likely
subject position): ``X = C + s d`` with ``s = depth / (r_3 . d)`` (``d`` the
ray, ``r_3`` the optical axis). ``X`` and ``X + h e_z`` (``h = 0.5`` m) are
projected; ``u = (x_2 - x_1) / |x_2 - x_1|`` is the image direction of world
up near the person and ``|x_2 - x_1| / h`` the local pixels per metre.

*Apex.* The main component (with pieces close to it: a head cut off at the
neck) is projected on ``u``: ``s_i = (x_i - c) . u``. The band of pixels
with ``s_i >= s_max - b`` (``b`` = ``band`` of the silhouette's extent along
``u``, clipped to ``band_m``), restricted across ``u`` to a head width around
the highest pixel (a second raised limb does not pull it sideways), gives the
apex ``a = c + s_max u + t_mean u_perp``: the top of the head along ``u``,
the band's centre across it. A fragmented silhouette (another sizeable piece
near the apex across ``u`` reaching above it: the torso lost against a
skin-coloured wall) gives no apex in that view.

*Triangulation and plausibility.* The apexes of all cameras are triangulated
(DLT, :meth:`ambicap.cameras.CameraRig.triangulate`); with more than two
views and a reprojection error above tolerance (``2 reproj_m`` at the local
scale) the best pair is kept and extended by the views that agree. The
apexes are not images of one 3D point: each is where a ray grazes the top of
the head, and rays grazing it from two elevated cameras cross *above* it. The
head centre ``H`` is one point, though: seen along a ray of elevation
``theta`` (``sin theta = |ray_z|``) a head of height ``rho`` above its centre
(``head_drop``) and half-width ``w`` extends ``e = sqrt(rho^2 cos^2 theta +
w^2 sin^2 theta)`` above its centre along world-up, ``f e / depth`` pixels in
the image. Starting from ``H = top - rho e_z``, each apex is moved down
along the local world-up image direction by that amount and the moved points
are triangulated (two iterations; their reprojection error must be below
``reproj_m``). The result is rejected when the top is
outside ``[z_lo, z_hi]`` above the floor ``z = 0``, behind a camera, or when
the centre does not project inside (within ``inside_m``) the silhouette of
every camera that gave an apex (used in the triangulation or not).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ambicap._checks import count, fraction, non_negative, ordered, positive
from ambicap.cameras import CameraRig

from .blobs import Blob3D

__all__ = ["Apex2D", "ApexParams", "silhouette_apex", "triangulate_apex", "up_direction"]


@dataclass
class ApexParams:
    """Settings of the silhouette-apex head cue (see module docstring).

    Attributes
    ----------
    enabled : compute the cue at all.
    band : apex band depth as a fraction of the silhouette's extent along world-up.
    band_m : (lo, hi) clip of that depth, m.
    head_width_m : width across world-up of the band kept around the highest pixel, m.
    min_extent_m : a silhouette shorter than this along world-up gives no apex (a fragment), m.
    near_m : components within this distance of the main one's box count as the person, m.
    head_drop : height of the top of the head above its centre, m (a real head ~0.12, plus hair or a
        cap; the synthetic renderer's head ~0.15).
    head_half_width : half the head's width, m (its image extent seen from above or below).
    reproj_m : reprojection tolerance of the head centre, m at the person's depth (pixels per view);
        twice that for the apexes themselves (tops of a round head from two sides are not one point).
    z_lo, z_hi : allowed height of the top above the floor, m.
    inside_m : the head centre must project within this distance of each apex view's silhouette, m.
    radius : radius given to the apex head :class:`Blob3D`, m.
    step : pixel stride of the silhouette sampling (speed).
    piece_frac, side_m, above_m : no apex when a separate piece of at least ``piece_frac`` of the main
        component's area, within ``side_m`` of the apex across world-up, reaches ``above_m`` above it.
    """

    enabled: bool = True
    band: float = 0.06
    band_m: tuple = (0.05, 0.12)
    head_width_m: float = 0.22
    min_extent_m: float = 0.5
    near_m: float = 0.15
    head_drop: float = 0.15
    head_half_width: float = 0.08
    reproj_m: float = 0.06
    z_lo: float = 0.8
    z_hi: float = 2.3
    inside_m: float = 0.05
    radius: float = 0.10
    step: int = 2
    piece_frac: float = 0.05
    side_m: float = 0.5
    above_m: float = 0.1

    def __post_init__(self) -> None:
        positive(self, "band", "head_width_m", "min_extent_m", "head_drop", "head_half_width", "reproj_m", "radius")
        non_negative(self, "near_m", "inside_m", "side_m", "above_m")
        fraction(self, "piece_frac")
        count(self, 1, "step")
        ordered(self, "z_lo", "z_hi")
        if len(self.band_m) != 2 or not 0 < self.band_m[0] <= self.band_m[1]:
            raise ValueError(f"ApexParams.band_m must be (lo, hi) with 0 < lo <= hi, m, not {self.band_m!r}")


@dataclass
class Apex2D:
    """Apex of the silhouette in one camera (working-size pixels).

    Attributes
    ----------
    point : (2,) apex pixel (top of the head along world-up).
    up : (2,) unit image direction of world up at the person.
    px_per_m : local image scale at the person's depth, pixels per metre.
    extent : the silhouette's extent along ``up``, pixels.
    centroid : (2,) centroid of the main component.
    """

    point: np.ndarray
    up: np.ndarray
    px_per_m: float
    extent: float
    centroid: np.ndarray


def up_direction(cam, uv, ref_depth: float, h: float = 0.5):
    """(unit image direction of world +Z at pixel ``uv`` and depth ``ref_depth``, pixels per metre) or None."""
    o, d = cam.rays(np.asarray(uv, float)[None])
    o, d = o[0], d[0]
    cz = float(cam.R[2] @ d)
    if cz <= 1e-6:
        return None
    X = o + d * (ref_depth / cz)
    uv2, z = cam.project(np.array([X, X + (0.0, 0.0, h)]), return_depth=True)
    if np.any(z <= 0.05) or not np.all(np.isfinite(uv2)):
        return None
    v = uv2[1] - uv2[0]
    n = float(np.linalg.norm(v))
    if n < 1e-6:
        return None
    return v / n, n / h


def silhouette_apex(fg: np.ndarray, cam, ref_depth: float, roi=None, params: ApexParams | None = None):
    """Apex of the person's silhouette in one camera, or None.

    Parameters
    ----------
    fg : (H, W) uint8 0/255 (or bool) cleaned foreground mask.
    cam : the working-size :class:`ambicap.cameras.Camera`.
    ref_depth : depth of the likely subject position in this camera, m.
    roi : optional (x0, y0, x1, y1) box of the foreground (x1, y1 exclusive).
    params : :class:`ApexParams`.
    """
    p = params or ApexParams()
    if roi is None:
        if not fg.any():
            return None
        ys, xs = np.nonzero(fg)
        roi = (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)
    x0, y0, x1, y1 = roi
    s = max(1, int(p.step))
    crop = fg[y0:y1:s, x0:x1:s]
    if crop.dtype != np.uint8:
        crop = crop.astype(np.uint8)
    n, lab, st, cen = cv2.connectedComponentsWithStats(crop, connectivity=8)
    if n <= 1:
        return None
    main = 1 + int(np.argmax(st[1:, cv2.CC_STAT_AREA]))
    c = cen[main] * s + (x0, y0)
    ud = up_direction(cam, c, ref_depth)
    if ud is None:
        return None
    up, ppm = ud
    # The main component and pieces close to it (a head cut off at the neck).
    g = p.near_m * ppm / s
    bx, by, bw, bh = st[main, :4]
    keep = np.zeros(n, bool)
    keep[main] = True
    for k in range(1, n):
        if k == main or st[k, cv2.CC_STAT_AREA] < 0.01 * st[main, cv2.CC_STAT_AREA]:
            continue
        kx, ky, kw, kh = st[k, :4]
        if kx <= bx + bw + g and kx + kw >= bx - g and ky <= by + bh + g and ky + kh >= by - g:
            keep[k] = True
    ys, xs = np.nonzero(keep[lab])
    xy = np.stack([xs * s + x0, ys * s + y0], 1).astype(np.float64) - c
    perp = np.array([-up[1], up[0]])
    a = xy @ up
    t = xy @ perp
    a_max = float(a.max())
    extent = a_max - float(a.min())
    if extent < p.min_extent_m * ppm:
        return None
    b = float(np.clip(p.band * extent, p.band_m[0] * ppm, p.band_m[1] * ppm))
    band = a >= a_max - b
    j = int(np.argmax(a))
    band &= np.abs(t - t[j]) <= 0.5 * p.head_width_m * ppm
    t_mean = float(t[band].mean())
    # A fragmented silhouette (a bare torso on a skin-coloured wall): a sizeable piece of the same
    # person (within ``side_m`` across world-up) above the apex means the apex is not the head.
    for k in range(1, n):
        if keep[k] or st[k, cv2.CC_STAT_AREA] < p.piece_frac * st[main, cv2.CC_STAT_AREA]:
            continue
        ys2, xs2 = np.nonzero(lab == k)
        q = np.stack([xs2 * s + x0, ys2 * s + y0], 1).astype(np.float64) - c
        if np.abs(q @ perp - t_mean).min() <= p.side_m * ppm and (q @ up).max() > a_max + p.above_m * ppm:
            return None
    point = c + a_max * up + t_mean * perp
    return Apex2D(point, up, float(ppm), extent, c)


def triangulate_apex(rig: CameraRig, apexes: list, fgs: list, params: ApexParams | None = None) -> Blob3D | None:
    """3D head (centre) from the per-camera apexes, or None (see module docstring).

    Parameters
    ----------
    rig : the working-size rig.
    apexes : per camera an :class:`Apex2D` or None.
    fgs : per camera the (H, W) uint8 foreground mask or None (for the plausibility check).
    params : :class:`ApexParams`.

    Returns
    -------
    :class:`Blob3D` of kind "apex" (``views`` = {camera: -1}, ``error`` in pixels) or None.
    """
    p = params or ApexParams()
    cams = [c for c, a in enumerate(apexes) if a is not None]
    if len(cams) < 2:
        return None
    C = len(rig)
    tol = np.full(C, np.inf)
    for c in cams:
        tol[c] = max(3.0, 2.0 * p.reproj_m * apexes[c].px_per_m)  # tops of a round head: not one point

    allpx = np.full((C, 2), np.nan)
    for c in cams:
        allpx[c] = apexes[c].point

    def tri(views):
        valid = np.zeros(C, bool)
        valid[views] = True
        X, e = rig.triangulate(allpx, valid=valid)
        if not np.all(np.isfinite(X)):
            return None, np.inf, None
        uv, z = rig.project(X)
        d = np.linalg.norm(uv - allpx, axis=1)  # NaN for cameras without an apex
        return X, float(e), (d, z)

    X, e, dz = tri(cams)
    views = list(cams)
    if X is None or np.any(dz[0][views] > tol[views]):
        best = None
        for ii in range(len(cams)):
            for jj in range(ii + 1, len(cams)):
                v = [cams[ii], cams[jj]]
                Xp, ep, dzp = tri(v)
                if Xp is None or np.any(dzp[0][v] > tol[v]):
                    continue
                if best is None or ep < best[1]:
                    best = (v, ep)
        if best is None:
            return None
        views = list(best[0])
        if len(cams) > 2:
            Xp, _, dzp = tri(views)
            extra = [c for c in cams if c not in views and dzp[1][c] > 0 and dzp[0][c] <= tol[c]]
            if extra:
                v2 = views + extra
                X2, _, dz2 = tri(v2)
                if X2 is not None and np.all(dz2[0][v2] <= tol[v2]):
                    views = v2
        X, e, dz = tri(views)
        if X is None:
            return None
    if np.any(dz[1][views] <= 0.05):
        return None
    if not p.z_lo <= X[2] <= p.z_hi:
        return None
    # The head centre projects ~ its image "radius" below each apex along world-up: move every apex
    # by that and triangulate the centre (one 3D point in all views, unlike the apexes).
    H = X - np.array([0.0, 0.0, p.head_drop])
    cpx = np.full((C, 2), np.nan)
    valid = np.zeros(C, bool)
    valid[views] = True
    for _ in range(2):
        for c in views:
            cam = rig[c]
            q = cam.world_to_camera(H[None])[0]
            if q[2] <= 0.05:
                return None
            ray = H - cam.center
            sz = abs(ray[2]) / np.linalg.norm(ray)
            ext = np.sqrt(p.head_drop**2 * (1.0 - sz * sz) + p.head_half_width**2 * sz * sz)
            uv2 = cam.project(np.array([H, H + (0.0, 0.0, 0.05)]))
            up = uv2[1] - uv2[0]
            n = np.linalg.norm(up)
            if not np.isfinite(n) or n < 1e-9:
                return None
            cpx[c] = apexes[c].point - up / n * (cam.K[1, 1] * ext / q[2])
        H2, e2 = rig.triangulate(cpx, valid=valid)
        if not np.all(np.isfinite(H2)):
            return None
        H, e = H2, float(e2)
    uvc, _ = rig.project(H)
    if np.any(np.linalg.norm(uvc[views] - cpx[views], axis=1) > 0.5 * tol[views]):
        return None
    uv, z = rig.project(H)
    for c in range(C):
        fg = fgs[c]
        if c not in views and (fg is None or apexes[c] is None):
            continue  # no frame, or no person in it: nothing to check
        if fg is None or z[c] <= 0.05:
            return None
        r = max(1, int(round(p.inside_m * apexes[c].px_per_m)))
        u, v = (int(round(w)) for w in uv[c])
        h, w = fg.shape[:2]
        if not (0 <= u < w and 0 <= v < h):
            return None
        win = fg[max(0, v - r) : v + r + 1, max(0, u - r) : u + r + 1]
        if not win.any():
            return None
    return Blob3D(H, float(p.radius), float(e), {c: -1 for c in views}, "apex")

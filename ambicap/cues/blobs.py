"""Skin blobs: 2D connected components, cross-camera matching, triangulation to 3D blobs.

Maths
-----
*2D blobs* are the 8-connected components of the thresholded skin map
inside the foreground (``cv2.connectedComponentsWithStats``); a blob has a
centroid, an area ``A`` and an equivalent radius ``r = sqrt(A / pi)``.

*Large blobs* (a bare torso, possibly merged with the face and the arms)
would give a meaningless centroid. A blob whose area exceeds that of a disc of
``large_radius_m`` at the camera's reference depth is split by a
morphological opening with a disc of diameter ``open_m`` (between a neck or
arm width and a head width): what survives the opening and is compact (the
head) becomes a part blob; what the opening removes are thin limbs, each
giving a part blob at its tip (the pixels within ``hand_m`` of the point
farthest from the opened core), which is where a hand is. The large blob
itself is kept, flagged ``large``, and is never a head or hand candidate.

*Matching* of blob ``a`` in camera ``i`` with blob ``b`` in camera ``j`` uses
the epipolar constraint (Hartley & Zisserman, *Multiple View Geometry*, 2nd
ed., 9.2): with undistorted pixels ``x_a, x_b`` and the fundamental matrix
``F = K_j^-T [t]_x R K_i^-1`` (``R = R_j R_i^T``, ``t = t_j - R t_i``) the
symmetric distance

    d = max(|x_b^T F x_a| / |(F x_a)_{1,2}|, |x_a^T F^T x_b| / |(F^T x_b)_{1,2}|)

must be below ``epi_px + epi_radius * (r_a + r_b)``: the centroids of one
object seen from two sides need not be images of the same 3D point, so the
tolerance grows with the blob size. Candidate pairs are triangulated (DLT,
:meth:`ambicap.cameras.CameraRig.triangulate`), then extended greedily to
the other cameras (a blob within tolerance of the reprojection joins) and
re-triangulated with all their views.

*Rejection*: reprojection error above tolerance, a point behind any of its
cameras, outside the room volume, or with a 3D radius (``r depth / f``, the
median over the views) above ``max_radius_m`` (bigger than a head) unless the
blob is flagged large (then it is kept as a torso, never as head or hand).

*Surface offset*: a skin centroid is the image of the visible surface, not of
the part's centre; the point is moved away from the cameras along the mean
viewing direction by ``surface_offset * r`` (``r`` the 3D radius).

*Fragments*: components (each of at least the minimum area, so that skin
speckles on a reddish shirt do not count) whose bounding boxes are within
``close_px`` (half a hand) of each other are joined, so that a bare forearm
and its hand broken apart at the wrist or by shading are one blob, whose
distal end is the hand; otherwise both fragments become 3D candidates a
forearm apart.

*Elongated blobs* (a bare forearm with its hand, a face with the neck: ratio
of principal axes above 2) are reduced to the hand-sized end farthest from
the silhouette centre before matching.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from ambicap._checks import count, non_negative, positive
from ambicap.cameras import CameraRig

__all__ = ["Blob2D", "Blob3D", "find_blobs", "match_blobs", "fundamental_matrix", "reference_depths", "reference_point"]


@dataclass
class Blob2D:
    """A skin blob in one camera (working-size pixels).

    Attributes
    ----------
    center : (2,) float pixel centroid (u, v).
    area : pixels.
    radius : equivalent radius ``sqrt(area / pi)``, pixels.
    bbox : (x, y, w, h) pixels.
    score : mean skin probability over the blob, 0..1.
    kind : "blob", "large" (a torso-sized component) or "part" (a head or
        limb tip cut out of a large blob).
    parent : index of the large blob a part comes from, else -1.
    """

    center: np.ndarray
    area: float
    radius: float
    bbox: tuple
    score: float = 1.0
    kind: str = "blob"
    parent: int = -1


@dataclass
class Blob3D:
    """A triangulated skin blob.

    Attributes
    ----------
    position : (3,) world point, metres.
    radius : 3D radius estimate, metres.
    error : RMS reprojection error over its views, working-size pixels.
    views : {camera index: 2D blob index}.
    kind : "blob", "part" or "large" (a torso: never a head/hand candidate).
    off_silhouette : number of cameras whose silhouette it misses (set by
        :func:`ambicap.cues.plausibility.off_silhouettes`; the labelling pays for each).
    """

    position: np.ndarray
    radius: float
    error: float
    views: dict = field(default_factory=dict)
    kind: str = "blob"
    off_silhouette: int = 0


def reference_point(rig: CameraRig) -> np.ndarray | None:
    """The point nearest to all optical axes (:meth:`CameraRig.convergence_point`), (3,) m, or None."""
    return rig.convergence_point()


def reference_depths(rig: CameraRig) -> np.ndarray:
    """Depth of :func:`reference_point` (the likely subject) in every camera, (C,) m; 3 m where undefined."""
    X = reference_point(rig)
    if X is None:
        return np.full(len(rig), 3.0)
    depth = np.array([(cam.R @ X + cam.t)[2] for cam in rig])
    return np.where(depth > 0.3, depth, 3.0)


def _disk(d: float) -> np.ndarray:
    k = max(3, int(round(d)) | 1)
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))


def _split_large(
    comp: np.ndarray, prob: np.ndarray, x0: int, y0: int, open_px: float, hand_px: float, min_area: int, parent: int
) -> list[Blob2D]:
    """Part blobs (head, limb tips) of one large component given as a cropped 0/255 mask."""
    parts: list[Blob2D] = []
    core = cv2.morphologyEx(comp, cv2.MORPH_OPEN, _disk(open_px))
    n, lab, st, cen = cv2.connectedComponentsWithStats(core, connectivity=8)
    if n <= 1:
        return parts
    main = 1 + int(np.argmax(st[1:, cv2.CC_STAT_AREA]))
    main_c = cen[main]
    for k in range(1, n):
        if k == main or st[k, cv2.CC_STAT_AREA] < min_area:
            continue
        m = lab == k
        parts.append(_blob_from_mask(m, prob, x0, y0, "part", parent))
    # Thin limbs are what the opening removed; a slightly dilated core keeps its rim out.
    limbs = cv2.subtract(comp, cv2.dilate(core, _disk(3)))
    n2, lab2, st2, _ = cv2.connectedComponentsWithStats(limbs, connectivity=8)
    for k in range(1, n2):
        if st2[k, cv2.CC_STAT_AREA] < min_area:
            continue
        ys, xs = np.nonzero(lab2 == k)
        d2 = (xs - main_c[0]) ** 2 + (ys - main_c[1]) ** 2
        j = int(np.argmax(d2))
        # A limb stub barely longer than the rim is not a limb.
        if np.sqrt(d2[j]) < 0.5 * open_px + np.sqrt(st[main, cv2.CC_STAT_AREA] / np.pi):
            continue
        near = (xs - xs[j]) ** 2 + (ys - ys[j]) ** 2 <= hand_px**2
        m = np.zeros(comp.shape, bool)
        m[ys[near], xs[near]] = True
        parts.append(_blob_from_mask(m, prob, x0, y0, "part", parent))
    return parts


def _blob_from_mask(m: np.ndarray, prob: np.ndarray, x0: int, y0: int, kind: str, parent: int) -> Blob2D:
    ys, xs = np.nonzero(m)
    area = float(len(xs))
    cx, cy = float(xs.mean()) + x0, float(ys.mean()) + y0
    bx, by = int(xs.min()) + x0, int(ys.min()) + y0
    bbox = (bx, by, int(xs.max()) + x0 - bx + 1, int(ys.max()) + y0 - by + 1)
    sc = float(prob[ys + y0, xs + x0].mean()) / 255.0 if prob is not None else 1.0
    return Blob2D(np.array([cx, cy]), area, float(np.sqrt(area / np.pi)), bbox, sc, kind, parent)


def find_blobs(
    skin: np.ndarray,
    threshold: int = 128,
    min_area: int = 12,
    large_area: float = np.inf,
    open_px: float = 9.0,
    hand_px: float = 6.0,
    max_blobs: int = 12,
    roi=None,
    body_center=None,
    close_px: float = 0.0,
    fg: np.ndarray | None = None,
) -> list[Blob2D]:
    """Skin blobs of one camera.

    Parameters
    ----------
    skin : (H, W) uint8, ``255 P(skin)`` already restricted to the foreground.
    threshold : skin probability threshold (0-255).
    min_area : smallest blob, pixels.
    large_area : area above which a blob is a "large" one and split into parts.
    open_px : diameter of the opening disc that separates limbs and head from the torso, pixels.
    hand_px : radius of a limb-tip part, pixels.
    max_blobs : keep at most this many of the largest plain blobs.
    body_center : optional (2,) pixel centre of the silhouette; an elongated blob (bare forearm and
        hand) is then reduced to its hand-sized end farthest from it.
    roi : optional (x0, y0, x1, y1) box outside which there is no skin (the silhouette's box);
        only that part of the image is analysed.
    close_px : skin components (each at least ``min_area``) whose bounding boxes are within this
        many pixels of each other are one blob (0: none), so that a limb broken at the wrist or
        by shading is one blob with one tip.
    fg : optional (H, W) uint8 silhouette mask (same frame as ``skin``); an elongated blob is then
        reduced to the end that sticks out of the silhouette (see :func:`_distal_tip`).

    Returns
    -------
    list of :class:`Blob2D`, large blobs first followed by their parts, then plain blobs by decreasing area.
    """
    if skin.dtype != np.uint8:
        skin = np.clip(np.asarray(skin, np.float32) * 255.0, 0, 255).astype(np.uint8)
    if roi is not None:
        x0, y0, x1, y1 = roi
        bc = None if body_center is None else np.asarray(body_center, float) - (x0, y0)
        blobs = find_blobs(
            skin[y0:y1, x0:x1],
            threshold,
            min_area,
            large_area,
            open_px,
            hand_px,
            max_blobs,
            body_center=bc,
            close_px=close_px,
            fg=None if fg is None else fg[y0:y1, x0:x1],
        )
        for b in blobs:
            b.center = b.center + np.array([x0, y0], float)
            b.bbox = (b.bbox[0] + x0, b.bbox[1] + y0, b.bbox[2], b.bbox[3])
        return blobs
    _, mask = cv2.threshold(skin, int(threshold) - 1, 255, cv2.THRESH_BINARY)
    n, lab, st, cen = cv2.connectedComponentsWithStats(mask, connectivity=8)
    out: list[Blob2D] = []
    plain = []
    for k in range(1, n):
        area = st[k, cv2.CC_STAT_AREA]
        if area < min_area:
            continue
        x, y, w, h = (int(v) for v in st[k, :4])
        if area > large_area:
            comp = (lab[y : y + h, x : x + w] == k).astype(np.uint8) * 255
            sc = float(skin[y : y + h, x : x + w][comp > 0].mean()) / 255.0
            idx = len(out)
            out.append(
                Blob2D(cen[k].astype(float), float(area), float(np.sqrt(area / np.pi)), (x, y, w, h), sc, "large")
            )
            out.extend(_split_large(comp, skin, x, y, open_px, hand_px, min_area, idx))
        else:
            plain.append(k)
    groups = _join_fragments(plain, st, close_px)
    groups.sort(key=lambda g: -sum(int(st[k, cv2.CC_STAT_AREA]) for k in g))
    for g in groups[:max_blobs]:
        x, y = min(int(st[k, 0]) for k in g), min(int(st[k, 1]) for k in g)
        w = max(int(st[k, 0] + st[k, 2]) for k in g) - x
        h = max(int(st[k, 1] + st[k, 3]) for k in g) - y
        sub = lab[y : y + h, x : x + w]
        m = sub == g[0] if len(g) == 1 else np.isin(sub, g)
        area = float(m.sum())
        sc = float(skin[y : y + h, x : x + w][m].mean()) / 255.0
        b = None
        if body_center is not None and max(w, h) > 2.5 * hand_px:
            b = _distal_tip(m, skin, x, y, hand_px, body_center, min_area, fg)
        if b is None:
            if len(g) == 1:
                b = Blob2D(cen[g[0]].astype(float), area, float(np.sqrt(area / np.pi)), (x, y, w, h), sc)
            else:
                b = _blob_from_mask(m, skin, x, y, "blob", -1)
        out.append(b)
    return out


_FREE_END_MARGIN = 0.1


def _fg_fill(fg: np.ndarray, p: np.ndarray, r: float) -> float:
    """Fraction of foreground in the disc of radius ``r`` around the pixel ``p`` (inside the image)."""
    h, w = fg.shape[:2]
    ri = max(1, int(round(r)))
    u, v = int(round(p[0])), int(round(p[1]))
    x0, x1, y0, y1 = max(0, u - ri), min(w, u + ri + 1), max(0, v - ri), min(h, v + ri + 1)
    if x1 <= x0 or y1 <= y0:
        return 0.0
    yy, xx = np.mgrid[y0:y1, x0:x1]
    disc = (xx - u) ** 2 + (yy - v) ** 2 <= ri * ri
    return float(np.count_nonzero(fg[y0:y1, x0:x1][disc])) / max(1, int(disc.sum()))


def _join_fragments(labels: list, st: np.ndarray, gap_px: float) -> list[list[int]]:
    """Groups of component labels whose bounding boxes are within ``gap_px`` of each other (union-find)."""
    parent = {k: k for k in labels}

    def root(k):
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    if gap_px > 0:
        for i, a in enumerate(labels):
            ax0, ay0, aw, ah = (int(v) for v in st[a, :4])
            for b in labels[i + 1 :]:
                bx0, by0, bw, bh = (int(v) for v in st[b, :4])
                gx = max(ax0, bx0) - min(ax0 + aw, bx0 + bw)
                gy = max(ay0, by0) - min(ay0 + ah, by0 + bh)
                if max(gx, gy) <= gap_px:
                    parent[root(b)] = root(a)
    groups: dict = {}
    for k in labels:
        groups.setdefault(root(k), []).append(k)
    return list(groups.values())


def _distal_tip(m: np.ndarray, skin: np.ndarray, x0: int, y0: int, hand_px: float, body_center, min_area: int, fg=None):
    """Hand-sized end of an elongated blob (bare forearm + hand, face + neck): the limb's free end.

    The free end is the one that sticks out of the silhouette: with ``fg`` given, the end whose disc
    of radius ``1.5 hand_px`` holds clearly less foreground (by ``_FREE_END_MARGIN``) than the
    other's (the elbow end continues into the upper arm or lies over the torso, the hand end is a
    tip of the silhouette: Fontmarty et al.'s hands as the body's extremities). When both ends
    are as much inside (a forearm across the chest) it is the end farther from the body centre.
    Returns None when the blob is not elongated (principal axes ratio below 2).
    """
    ys, xs = np.nonzero(m)
    xy = np.stack([xs + x0, ys + y0], 1).astype(float)
    mu = xy.mean(axis=0)
    cov = np.cov((xy - mu).T)
    ev, evec = np.linalg.eigh(cov)
    if ev[0] <= 0 or ev[1] / ev[0] < 4.0:
        return None
    ax = evec[:, 1]
    proj = (xy - mu) @ ax
    ends = [int(np.argmin(proj)), int(np.argmax(proj))]
    bc = np.asarray(body_center, float)
    j = max(ends, key=lambda e: np.sum((xy[e] - bc) ** 2))
    if fg is not None:
        fill = [_fg_fill(fg, xy[e], 1.5 * hand_px) for e in ends]
        if abs(fill[0] - fill[1]) > _FREE_END_MARGIN:
            j = ends[int(np.argmin(fill))]
    near = np.sum((xy - xy[j]) ** 2, axis=1) <= (2.0 * hand_px) ** 2
    if near.sum() < min_area:
        return None
    mm = np.zeros(m.shape, bool)
    mm[ys[near], xs[near]] = True
    return _blob_from_mask(mm, skin, x0, y0, "blob", -1)


def fundamental_matrix(rig: CameraRig, i: int, j: int) -> np.ndarray:
    """F with ``x_j^T F x_i = 0`` for undistorted pixels of cameras ``i`` and ``j``, (3, 3)."""
    ci, cj = rig[i], rig[j]
    R = cj.R @ ci.R.T
    t = cj.t - R @ ci.t
    tx = np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])
    return np.linalg.inv(cj.K).T @ tx @ R @ np.linalg.inv(ci.K)


def _epi_dist(F: np.ndarray, xa: np.ndarray, xb: np.ndarray) -> np.ndarray:
    """Symmetric epipolar distance (pixels) of every pair, xa (A, 2), xb (B, 2) -> (A, B)."""
    ha = np.concatenate([xa, np.ones((len(xa), 1))], 1)
    hb = np.concatenate([xb, np.ones((len(xb), 1))], 1)
    la = ha @ F.T  # lines in j: F x_a
    lb = hb @ F  # lines in i: F^T x_b
    alg = hb @ F @ ha.T  # (B, A)
    na = np.linalg.norm(la[:, :2], axis=1)  # (A,)
    nb = np.linalg.norm(lb[:, :2], axis=1)  # (B,)
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.maximum(np.abs(alg) / na[None, :], np.abs(alg) / nb[:, None])
    return np.nan_to_num(d.T, nan=np.inf)


@dataclass
class MatchParams:
    """Tolerances of blob matching and 3D rejection (see module docstring)."""

    epi_px: float = 4.0
    epi_radius: float = 0.5
    reproj_px: float = 4.0
    reproj_radius: float = 0.5
    max_radius_m: float = 0.2
    room_lo: tuple = (-np.inf, -np.inf, -0.3)
    room_hi: tuple = (np.inf, np.inf, 3.0)
    max_blobs_3d: int = 16
    surface_offset: float = 0.3

    def __post_init__(self) -> None:
        positive(self, "epi_px", "epi_radius", "reproj_px", "reproj_radius", "max_radius_m")
        count(self, 1, "max_blobs_3d")
        non_negative(self, "surface_offset")
        lo, hi = np.asarray(self.room_lo, float), np.asarray(self.room_hi, float)
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(lo < hi):
            raise ValueError(f"MatchParams.room_lo must be 3 numbers below room_hi's, not {self.room_lo!r}")


def match_blobs(
    rig: CameraRig,
    blobs: list[list[Blob2D]],
    params: MatchParams | None = None,
    F: dict | None = None,
    undist: list[np.ndarray] | None = None,
) -> list[Blob3D]:
    """Match 2D blobs across cameras and triangulate them.

    Parameters
    ----------
    rig : the working-size rig (same camera order as ``blobs``).
    blobs : per camera, its list of :class:`Blob2D` (empty for a missing frame).
    params : tolerances.
    F : optional cache {(i, j): fundamental matrix}.
    undist : optional per camera (N_i, 2) undistorted blob centres.

    Returns
    -------
    list of :class:`Blob3D`, best (lowest error, most views) first.
    """
    p = params or MatchParams()
    C = len(rig)
    if undist is None:
        undist = [
            rig[c].undistort_points(np.array([b.center for b in bl]).reshape(-1, 2)) if bl else np.zeros((0, 2))
            for c, bl in enumerate(blobs)
        ]
    radii = [np.array([b.radius for b in bl]) for bl in blobs]
    # Candidate pairs from every camera pair.
    cand_i, cand_j, cand_a, cand_b = [], [], [], []
    for i in range(C):
        for j in range(i + 1, C):
            if not len(blobs[i]) or not len(blobs[j]):
                continue
            Fij = F.get((i, j)) if F is not None else None
            if Fij is None:
                Fij = fundamental_matrix(rig, i, j)
                if F is not None:
                    F[(i, j)] = Fij
            d = _epi_dist(Fij, undist[i], undist[j])
            tol = p.epi_px + p.epi_radius * (radii[i][:, None] + radii[j][None, :])
            # Parts of a large blob only pair with parts; a large blob only with a large one.
            ki = np.array([b.kind == "large" for b in blobs[i]])
            kj = np.array([b.kind == "large" for b in blobs[j]])
            ok = (d < tol) & (ki[:, None] == kj[None, :])
            a, b = np.nonzero(ok)
            cand_i += [i] * len(a)
            cand_j += [j] * len(a)
            cand_a += a.tolist()
            cand_b += b.tolist()
    if not cand_a:
        return []
    n = len(cand_a)
    px = np.full((C, n, 2), np.nan)
    for k in range(n):
        px[cand_i[k], k] = blobs[cand_i[k]][cand_a[k]].center
        px[cand_j[k], k] = blobs[cand_j[k]][cand_b[k]].center
    X, err = rig.triangulate(px)
    order = np.argsort(np.where(np.isfinite(err), err, np.inf))
    out: list[Blob3D] = []
    seen: list[set] = []
    lo, hi = np.asarray(p.room_lo, float), np.asarray(p.room_hi, float)
    for k in order:
        if not np.isfinite(err[k]):
            break
        views = {cand_i[k]: cand_a[k], cand_j[k]: cand_b[k]}
        tol = p.reproj_px + p.reproj_radius * max(radii[c][v] for c, v in views.items())
        if err[k] > tol:
            continue
        Xk = X[k]
        if C > 2:
            # Greedy extension to the other cameras.
            uv, z = rig.project(Xk)
            for c in range(C):
                if c in views or not len(blobs[c]) or z[c] <= 0:
                    continue
                cen = np.array([b.center for b in blobs[c]])
                dd = np.linalg.norm(cen - uv[c], axis=1)
                same = np.array(
                    [(b.kind == "large") == (blobs[cand_i[k]][cand_a[k]].kind == "large") for b in blobs[c]]
                )
                dd[~same] = np.inf
                m = int(np.argmin(dd))
                if dd[m] < p.reproj_px * 2 + p.reproj_radius * 2 * radii[c][m]:
                    views[c] = m
            if len(views) > 2:
                pxv = np.full((C, 2), np.nan)
                for c, v in views.items():
                    pxv[c] = blobs[c][v].center
                X2, e2 = rig.triangulate(pxv)
                tol2 = p.reproj_px * 1.5 + p.reproj_radius * max(radii[c][v] for c, v in views.items())
                if np.isfinite(e2) and e2 < tol2:
                    Xk, ek = X2, float(e2)
                else:
                    views = {cand_i[k]: cand_a[k], cand_j[k]: cand_b[k]}
                    ek = float(err[k])
            else:
                ek = float(err[k])
        else:
            ek = float(err[k])
        vs = set(views.items())
        if any(vs <= s for s in seen):
            continue
        _, z = rig.project(Xk)
        if np.any(z[list(views)] <= 0.05):
            continue
        if np.any(Xk < lo) or np.any(Xk > hi):
            continue
        r3 = float(np.median([radii[c][v] * z[c] / rig[c].K[0, 0] for c, v in views.items()]))
        large = any(blobs[c][v].kind == "large" for c, v in views.items())
        kinds = [blobs[c][v].kind for c, v in views.items()]
        kind = "large" if large else ("part" if "part" in kinds else "blob")
        if not large and r3 > p.max_radius_m:
            continue
        seen.append(vs)
        if kind != "large" and p.surface_offset > 0:
            # Centroids of skin seen on a round part lie on its visible surface: push the point
            # back along the mean viewing direction towards the part's centre.
            dirs = np.array([Xk - rig[c].center for c in views])
            dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
            mdir = dirs.mean(axis=0)
            Xk = Xk + p.surface_offset * r3 * mdir / max(np.linalg.norm(mdir), 1e-9)
        out.append(Blob3D(np.asarray(Xk, float), r3, ek, dict(views), kind))
        if len(out) >= p.max_blobs_3d:
            break
    # More views first, then lower error.
    out.sort(key=lambda b: (-len(b.views), b.error))
    return out

"""Compiled kernels of the refinement's image residuals (:mod:`ambicap.refine.local`), and the distance image.

:func:`camera_residuals` computes, for one camera and a batch of K states,
both image residuals of the module docstring of :mod:`ambicap.refine.local`
in one pass (numba), with the same arithmetic as the plain numpy version it
replaces (``Camera.project``, a bilinear read of the distance transform,
the soft-L1 square root), up to the order of floating-point operations (no ``fastmath``: the same
floating-point results whether numba compiles or loads its cache):

* model in the silhouette: each of the M model points projected,
  :math:`d = \\mathrm{DT}(u, v)` read bilinearly (plus the distance of
  :math:`(u, v)` outside the image), :math:`r = \\rho(d |z| / (f \\sigma_s)) / \\sqrt M`;
* silhouette covered by the model: for every foreground sample the distance
  (px) to the nearest of the S projected capsules (2D segment a -> b with the
  radius interpolated from :math:`r_a = r_0 f / z_a` to :math:`r_b`), clamped
  at 0 inside, :math:`r = \\rho(d \\bar z / (f \\sigma_c)) / \\sqrt{N_s}` with
  :math:`\\bar z` the median depth of the state's model points.

``rho`` is the signed square root of the soft-L1 loss,
:math:`\\operatorname{sign}(r) \\sqrt{2(\\sqrt{1 + r^2} - 1)}`.

:class:`DistanceImage` holds the Euclidean distance transform
(``cv2.distanceTransform``, L2, 3x3 mask) of a silhouette's background, first
over the silhouette's bounding box plus ``margin`` pixels only. Every
foreground pixel is inside that window, and the 3x3 chamfer distance between
two pixels is realised by a path inside their bounding box, so the window's
distances are those of the whole image (to float rounding, 1e-5 px measured);
a read whose 2x2 footprint leaves the window makes :func:`camera_residuals`
compute the whole image's transform and start again, so the residuals never
depend on the window. (A window with an approximation beyond it instead
changed single-seed tracks, ``docs/decisions/refinement.md``, "Distance transform window".)
"""

from __future__ import annotations

import cv2
import numba as nb
import numpy as np

__all__ = [
    "DistanceImage",
    "camera_residuals",
    "capsule_distances",
    "each_capsule_distances",
    "part_residuals",
    "robust",
]


class DistanceImage:
    """Distance (px) to the nearest foreground pixel of a mask, over a window around it (module docstring).

    mask : (H, W) bool foreground; margin : pixels added around its bounding box.
    ``image`` is the transform of the window whose top-left pixel is ``origin`` (u, v); ``full`` says
    whether the window is the whole image.
    """

    def __init__(self, mask: np.ndarray, margin: int = 48):
        self._mask = mask
        self.height, self.width = mask.shape
        rows = np.flatnonzero(mask.any(axis=1))
        cols = np.flatnonzero(mask.any(axis=0))
        if len(rows) == 0:
            raise ValueError("the mask has no foreground pixel")
        r0, r1 = max(0, rows[0] - margin), min(self.height, rows[-1] + 1 + margin)
        c0, c1 = max(0, cols[0] - margin), min(self.width, cols[-1] + 1 + margin)
        self.full = False
        self._transform(r0, r1, c0, c1)

    def _transform(self, r0: int, r1: int, c0: int, c1: int) -> None:
        window = np.ascontiguousarray(~self._mask[r0:r1, c0:c1]).astype(np.uint8)
        self.image = cv2.distanceTransform(window, cv2.DIST_L2, 3)
        self.origin = (int(c0), int(r0))
        self.full = (r0, r1, c0, c1) == (0, self.height, 0, self.width)

    def expand(self) -> None:
        """Compute the transform over the whole image."""
        if not self.full:
            self._transform(0, self.height, 0, self.width)

    def whole(self) -> np.ndarray:
        """The transform over the whole image, ``(H, W)`` float32 (computed on the first call)."""
        self.expand()
        return self.image


def camera_residuals(
    distance: DistanceImage,
    cp: np.ndarray,
    world: np.ndarray,
    a3: np.ndarray,
    b3: np.ndarray,
    r0: np.ndarray,
    r1: np.ndarray,
    samples: np.ndarray,
    sigma_silhouette: float,
    sigma_coverage: float,
    bound: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Residuals ``(K, M)`` of the model points and ``(K, Ns)`` of the foreground samples for one camera.

    With ``bound`` a read beyond the distance image's window takes the window's nearest pixel plus the
    distance to it, an upper bound of the distance (triangle inequality), instead of widening the window
    to the whole image (for scoring far-off starts, :mod:`ambicap.refine.limbs`; the fit itself never uses it).

    distance : the camera's :class:`DistanceImage`; cp : camera vector
    (:func:`ambicap.likelihood._kernels.camera_vector`); world : (K, M, 3) model points (m);
    a3, b3 : (K, S, 3) proximal and distal end centres of the segments (m); r0, r1 : (S,) their
    capsule radii (m); samples : (Ns, 2) foreground samples (px).
    """
    k = world.shape[0]
    out_sil = np.empty((k, world.shape[1]))
    out_cov = np.empty((k, len(samples)))
    args = (
        np.ascontiguousarray(world, dtype=np.float64),
        np.ascontiguousarray(a3, dtype=np.float64),
        np.ascontiguousarray(b3, dtype=np.float64),
        np.ascontiguousarray(r0, dtype=np.float64),
        np.ascontiguousarray(r1, dtype=np.float64),
        np.ascontiguousarray(cp, dtype=np.float64),
    )
    rest = (
        distance.width,
        distance.height,
        np.ascontiguousarray(samples, dtype=np.float64).reshape(-1, 2),
        float(sigma_silhouette),
        float(sigma_coverage),
        out_sil,
        out_cov,
        bool(bound),
    )
    while True:
        ou, ov = distance.origin
        left = residuals_kernel(*args, distance.image, ou, ov, *rest)
        if left == 0 or distance.full:
            return out_sil, out_cov
        distance.expand()


@nb.njit(cache=True, inline="always")
def _robust(r):
    """Signed square root of the soft-L1 loss (``_robust`` of :mod:`ambicap.refine.local`)."""
    s = np.sqrt(2.0 * (np.sqrt(1.0 + r * r) - 1.0))
    if r > 0.0:
        return s
    if r < 0.0:
        return -s
    return r * s  # 0 (or NaN)


@nb.njit(cache=True, inline="always")
def _project(cp, X, Y, Z):
    """Pixel (u, v) and depth of a world point, as ``Camera.project`` (OpenCV model, no masking)."""
    xc = cp[0] * X + cp[1] * Y + cp[2] * Z + cp[9]
    yc = cp[3] * X + cp[4] * Y + cp[5] * Z + cp[10]
    zc = cp[6] * X + cp[7] * Y + cp[8] * Z + cp[11]
    iz = 1.0 / zc
    x = xc * iz
    y = yc * iz
    k1, k2, p1, p2, k3 = cp[17], cp[18], cp[19], cp[20], cp[21]
    if k1 != 0.0 or k2 != 0.0 or p1 != 0.0 or p2 != 0.0 or k3 != 0.0:
        xx = x * x
        yy = y * y
        xy = x * y
        r2 = xx + yy
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = x * radial + (2.0 * p1) * xy + p2 * (r2 + 2.0 * xx)
        yd = y * radial + p1 * (r2 + 2.0 * yy) + (2.0 * p2) * xy
    else:
        xd = x
        yd = y
    u = cp[12] * xd
    if cp[13] != 0.0:
        u += cp[13] * yd
    return u + cp[14], cp[15] * yd + cp[16], zc


@nb.njit(cache=True, inline="always")
def _finite(v):
    """``np.nan_to_num(v, nan=0, posinf=1e6, neginf=-1e6)``."""
    if np.isnan(v):
        return 0.0
    if v == np.inf:
        return 1e6
    if v == -np.inf:
        return -1e6
    return v


@nb.njit(cache=True)
def residuals_kernel(
    world, a3, b3, r0, r1, cp, dist, ou, ov, width, height, samples, sigma_s, sigma_c, out_sil, out_cov, bound
):  # pragma: no cover - compiled
    """Both residuals of :func:`camera_residuals`; returns the number of reads outside the window ``dist``.

    ``dist`` (h, w) float32 is the distance transform of the window of the (width x height) image whose
    top-left pixel is (ou, ov). When a read falls outside it the outputs are incomplete and the count
    is positive.
    """
    n_states, m = world.shape[0], world.shape[1]
    n_seg = a3.shape[1]
    n_samples = samples.shape[0]
    hw, ww = dist.shape
    focal = cp[12]
    umax = width - 1.001
    vmax = height - 1.001
    sqrt_m = np.sqrt(m)
    sqrt_ns = np.sqrt(n_samples) if n_samples > 0 else 1.0
    depth = np.empty(m)
    au = np.empty(n_seg)
    av = np.empty(n_seg)
    bu = np.empty(n_seg)
    bv = np.empty(n_seg)
    ra = np.empty(n_seg)
    rb = np.empty(n_seg)
    best = np.empty(n_samples)
    su = np.ascontiguousarray(samples[:, 0])
    sv = np.ascontiguousarray(samples[:, 1])
    left = 0
    for k in range(n_states):
        for j in range(m):
            u_raw, v_raw, z = _project(cp, world[k, j, 0], world[k, j, 1], world[k, j, 2])
            depth[j] = abs(z)
            u_raw = _finite(u_raw)
            v_raw = _finite(v_raw)
            u = min(max(u_raw, 0.0), umax)
            v = min(max(v_raw, 0.0), vmax)
            outside = np.hypot(u_raw - u, v_raw - v)
            u0 = int(u)
            v0 = int(v)
            fu = u - u0
            fv = v - v0
            iu = u0 - ou
            iv = v0 - ov
            if iu < 0 or iv < 0 or iu + 1 >= ww or iv + 1 >= hw:
                if not bound:
                    left += 1
                    continue
                # The window's nearest pixel plus the way there: an upper bound of the distance.
                cu = min(max(iu, 0), ww - 2)
                cv = min(max(iv, 0), hw - 2)
                outside += np.hypot(iu + fu - cu, iv + fv - cv)
                iu, iv, fu, fv = cu, cv, 0.0, 0.0
            top = dist[iv, iu] * (1 - fu) + dist[iv, iu + 1] * fu
            bottom = dist[iv + 1, iu] * (1 - fu) + dist[iv + 1, iu + 1] * fu
            d = top * (1 - fv) + bottom * fv + outside
            out_sil[k, j] = _robust(d * depth[j] / (focal * sigma_s)) / sqrt_m
        if n_samples == 0:
            continue
        zbar = np.median(depth)
        for s in range(n_seg):
            u, v, z = _project(cp, a3[k, s, 0], a3[k, s, 1], a3[k, s, 2])
            au[s] = u
            av[s] = v
            ra[s] = r0[s] * focal / max(z, 1e-3)
            u, v, z = _project(cp, b3[k, s, 0], b3[k, s, 1], b3[k, s, 2])
            bu[s] = u
            bv[s] = v
            rb[s] = r1[s] * focal / max(z, 1e-3)
        _nearest_capsule(su, sv, au, av, bu, bv, ra, rb, best)
        for j in range(n_samples):
            d = best[j] if best[j] > 0.0 else 0.0
            out_cov[k, j] = _robust(d * zbar / (focal * sigma_c)) / sqrt_ns
    return left


# No ``fastmath`` on these two: they are called from other kernels, and a fastmath callee made the
# results depend on numba's cache (tests/test_numba_determinism.py, docs/decisions/speed.md "numba cache").
@nb.njit(cache=True)
def _nearest_capsule(su, sv, au, av, bu, bv, ra, rb, best):  # pragma: no cover - compiled
    """Distance (px, negative inside) from each sample (su, sv) to the nearest capsule a -> b, into ``best``.

    Segments in the outer loop, so that the loop over the samples vectorises.
    """
    n = su.shape[0]
    for j in range(n):
        best[j] = np.inf
    _capsule_min(su, sv, au, av, bu, bv, ra, rb, best)


@nb.njit(cache=True)
def _capsule_min(su, sv, au, av, bu, bv, ra, rb, best):  # pragma: no cover - compiled
    """``best`` lowered to each sample's distance (px) to the capsules a -> b where that is nearer."""
    n = su.shape[0]
    for s in range(au.shape[0]):
        ax = au[s]
        ay = av[s]
        dx = bu[s] - ax
        dy = bv[s] - ay
        ll = dx * dx + dy * dy
        r_a = ra[s]
        dr = rb[s] - ra[s]
        if ll > 1e-9:
            for j in range(n):
                t = ((su[j] - ax) * dx + (sv[j] - ay) * dy) / ll
                t = min(1.0, max(0.0, t))
                px = su[j] - (ax + t * dx)
                py = sv[j] - (ay + t * dy)
                best[j] = min(best[j], np.sqrt(px * px + py * py) - (r_a + t * dr))
        else:
            for j in range(n):
                px = su[j] - ax
                py = sv[j] - ay
                best[j] = min(best[j], np.sqrt(px * px + py * py) - r_a)


def each_capsule_distances(cp: np.ndarray, a3: np.ndarray, b3: np.ndarray, r0, r1, samples: np.ndarray) -> np.ndarray:
    """Distance (px, negative inside) from each sample to each segment's capsule on its own, ``(S, Ns)``.

    As :func:`capsule_distances` for one state (a3, b3 : (S, 3) end centres), without the minimum over
    the segments.
    """
    a3 = np.asarray(a3, dtype=np.float64).reshape(-1, 1, 3)
    b3 = np.asarray(b3, dtype=np.float64).reshape(-1, 1, 3)
    args = _capsule_args(cp, a3, b3, r0, r1, samples)
    out = np.empty((a3.shape[0], len(args[-1])))
    each_capsule_kernel(*args, out)
    return out


def _capsule_args(cp, a3, b3, r0, r1, samples) -> tuple:
    """The contiguous float64 arguments of :func:`capsule_kernel` (a3, b3, r0, r1, cp, su, sv)."""
    samples = np.ascontiguousarray(samples, dtype=np.float64).reshape(-1, 2)
    return (
        np.ascontiguousarray(a3, dtype=np.float64),
        np.ascontiguousarray(b3, dtype=np.float64),
        np.ascontiguousarray(r0, dtype=np.float64),
        np.ascontiguousarray(r1, dtype=np.float64),
        np.ascontiguousarray(cp, dtype=np.float64),
        np.ascontiguousarray(samples[:, 0]),
        np.ascontiguousarray(samples[:, 1]),
    )


@nb.njit(cache=True)
def each_capsule_kernel(a3, b3, r0, r1, cp, su, sv, out):  # pragma: no cover - compiled
    """:func:`each_capsule_distances` into ``out`` (S, Ns): row s is segment s's capsule alone."""
    for s in range(a3.shape[0]):
        capsule_kernel(a3[s : s + 1], b3[s : s + 1], r0[s : s + 1], r1[s : s + 1], cp, su, sv, out[s : s + 1])


def capsule_distances(cp: np.ndarray, a3: np.ndarray, b3: np.ndarray, r0, r1, samples: np.ndarray) -> np.ndarray:
    """Distance (px, negative inside) from each foreground sample to the nearest projected capsule, ``(K, Ns)``.

    The coverage distances of :func:`camera_residuals` before the clamp and the loss, for the segments
    given (a subset, for the per-part cost of :mod:`ambicap.refine.limbs`): cp : camera vector;
    a3, b3 : (K, S, 3) end centres (m); r0, r1 : (S,) capsule radii (m); samples : (Ns, 2) px.
    """
    args = _capsule_args(cp, a3, b3, r0, r1, samples)
    out = np.empty((args[0].shape[0], len(args[-1])))
    capsule_kernel(*args, out)
    return out


@nb.njit(cache=True)
def capsule_kernel(a3, b3, r0, r1, cp, su, sv, out):  # pragma: no cover - compiled
    """:func:`capsule_distances` into ``out`` (K, Ns), with the projection of :func:`residuals_kernel`."""
    n_seg = a3.shape[1]
    focal = cp[12]
    au = np.empty(n_seg)
    av = np.empty(n_seg)
    bu = np.empty(n_seg)
    bv = np.empty(n_seg)
    ra = np.empty(n_seg)
    rb = np.empty(n_seg)
    best = np.empty(su.shape[0])
    for k in range(a3.shape[0]):
        for s in range(n_seg):
            u, v, z = _project(cp, a3[k, s, 0], a3[k, s, 1], a3[k, s, 2])
            au[s] = u
            av[s] = v
            ra[s] = r0[s] * focal / max(z, 1e-3)
            u, v, z = _project(cp, b3[k, s, 0], b3[k, s, 1], b3[k, s, 2])
            bu[s] = u
            bv[s] = v
            rb[s] = r1[s] * focal / max(z, 1e-3)
        _nearest_capsule(su, sv, au, av, bu, bv, ra, rb, best)
        for j in range(su.shape[0]):
            out[k, j] = best[j]


def robust(r: np.ndarray) -> np.ndarray:
    """Signed square root of the soft-L1 loss, so that sum(robust(r)**2) = sum(2 (sqrt(1 + r^2) - 1))."""
    return np.sign(r) * np.sqrt(2.0 * (np.sqrt(1.0 + r * r) - 1.0))


def part_residuals(
    distance: DistanceImage,
    cp: np.ndarray,
    world: np.ndarray,
    a3: np.ndarray,
    b3: np.ndarray,
    r0: np.ndarray,
    r1: np.ndarray,
    samples: np.ndarray,
    rest: np.ndarray,
    zbar: float,
    n_points: int,
    sigma_silhouette: float,
    sigma_coverage: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The residuals of :func:`camera_residuals` for a part of the model, in one pass.

    world : (K, m, 3) the part's model points, of the model's ``n_points`` (the residuals are divided
    by the square root of ``n_points``, as the whole model's); a3, b3, r0, r1 : the part's capsules;
    rest : (Ns,) each sample's distance (px) to the other capsules (:func:`capsule_distances`), so that
    the coverage distance is the nearer of the two; zbar : the depth scale (m) of the coverage term
    (given, not the part's own median). Reads beyond the distance image's window are bounded as with
    ``camera_residuals(bound=True)``. Used by :class:`ambicap.refine.limbs.PartCost`.
    """
    k = world.shape[0]
    samples = np.ascontiguousarray(samples, dtype=np.float64).reshape(-1, 2)
    out_sil = np.empty((k, world.shape[1]))
    out_cov = np.empty((k, len(samples)))
    ou, ov = distance.origin
    part_kernel(
        np.ascontiguousarray(world, dtype=np.float64),
        np.ascontiguousarray(a3, dtype=np.float64),
        np.ascontiguousarray(b3, dtype=np.float64),
        np.ascontiguousarray(r0, dtype=np.float64),
        np.ascontiguousarray(r1, dtype=np.float64),
        np.ascontiguousarray(cp, dtype=np.float64),
        distance.image,
        ou,
        ov,
        distance.width,
        distance.height,
        np.ascontiguousarray(samples[:, 0]),
        np.ascontiguousarray(samples[:, 1]),
        np.ascontiguousarray(rest, dtype=np.float64),
        float(zbar),
        float(n_points),
        float(sigma_silhouette),
        float(sigma_coverage),
        out_sil,
        out_cov,
    )
    return out_sil, out_cov


@nb.njit(cache=True)
def part_kernel(
    world,
    a3,
    b3,
    r0,
    r1,
    cp,
    dist,
    ou,
    ov,
    width,
    height,
    su,
    sv,
    rest,
    zbar,
    n_points,
    sigma_s,
    sigma_c,
    out_sil,
    out_cov,
):  # pragma: no cover - compiled
    """:func:`part_residuals` into ``out_sil`` (K, m) and ``out_cov`` (K, Ns)."""
    n_seg = a3.shape[1]
    hw, ww = dist.shape
    focal = cp[12]
    umax = width - 1.001
    vmax = height - 1.001
    sqrt_m = np.sqrt(n_points)
    n_samples = su.shape[0]
    sqrt_ns = np.sqrt(n_samples) if n_samples > 0 else 1.0
    au = np.empty(n_seg)
    av = np.empty(n_seg)
    bu = np.empty(n_seg)
    bv = np.empty(n_seg)
    ra = np.empty(n_seg)
    rb = np.empty(n_seg)
    best = np.empty(n_samples)
    for k in range(world.shape[0]):
        for j in range(world.shape[1]):
            u_raw, v_raw, z = _project(cp, world[k, j, 0], world[k, j, 1], world[k, j, 2])
            u_raw = _finite(u_raw)
            v_raw = _finite(v_raw)
            u = min(max(u_raw, 0.0), umax)
            v = min(max(v_raw, 0.0), vmax)
            outside = np.hypot(u_raw - u, v_raw - v)
            u0 = int(u)
            v0 = int(v)
            fu = u - u0
            fv = v - v0
            iu = u0 - ou
            iv = v0 - ov
            if iu < 0 or iv < 0 or iu + 1 >= ww or iv + 1 >= hw:
                cu = min(max(iu, 0), ww - 2)
                cv = min(max(iv, 0), hw - 2)
                outside += np.hypot(iu + fu - cu, iv + fv - cv)
                iu, iv, fu, fv = cu, cv, 0.0, 0.0
            top = dist[iv, iu] * (1 - fu) + dist[iv, iu + 1] * fu
            bottom = dist[iv + 1, iu] * (1 - fu) + dist[iv + 1, iu + 1] * fu
            d = top * (1 - fv) + bottom * fv + outside
            out_sil[k, j] = _robust(d * abs(z) / (focal * sigma_s)) / sqrt_m
        if n_samples == 0:
            continue
        for s in range(n_seg):
            u, v, z = _project(cp, a3[k, s, 0], a3[k, s, 1], a3[k, s, 2])
            au[s] = u
            av[s] = v
            ra[s] = r0[s] * focal / max(z, 1e-3)
            u, v, z = _project(cp, b3[k, s, 0], b3[k, s, 1], b3[k, s, 2])
            bu[s] = u
            bv[s] = v
            rb[s] = r1[s] * focal / max(z, 1e-3)
        for j in range(n_samples):
            best[j] = rest[j]
        _capsule_min(su, sv, au, av, bu, bv, ra, rb, best)
        for j in range(n_samples):
            d = best[j] if best[j] > 0.0 else 0.0
            out_cov[k, j] = _robust(d * zbar / (focal * sigma_c)) / sqrt_ns

"""Points on the surface of the cone model, in each segment's own frame.

The silhouette likelihood of Fontmarty et al. (ICIP 2008, eq. of section
3.2.1) projects N_p points "sampled from the silhouette corresponding to the
projection of the configuration". Points fixed on the body surface, drawn once
in segment coordinates and moved with the segments by
:meth:`BodyModel.to_world`, give that sample for a whole particle cloud at the
cost of one batched transform.

A truncated elliptic cone of length L with lateral semi-axis
``r(z) = r0 + (r1 - r0) z / L`` and forward semi-axis ``aspect * r(z)`` is
parametrised by ``z`` in [0, L] and the ellipse angle ``theta``. Its lateral
area density along z is proportional to r(z), so z is drawn through the
inverse CDF of the linear density; theta is drawn uniformly, which over-weights
the flat sides of strongly elliptic sections slightly (a few percent for the
torso's aspect of 0.62), an acceptable bias for a likelihood. End discs are
sampled with radius ``sqrt(u)`` for a uniform density. Points per segment are
in proportion to area, computed with Ramanujan's ellipse perimeter. The
(u, v) pairs come from a scrambled Sobol sequence (scipy.stats.qmc), which
spreads the points evenly at small counts; with a fixed seed they are
scipy's points memoised on disk (:mod:`ambicap._sobol`), which keeps the
0.5 s import of scipy.stats out of the start-up.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from .._sobol import sobol_net
from .model import BodyModel


@dataclass(frozen=True)
class SurfaceSamples:
    """Surface points of a body model.

    local : (M, 3) point in its segment's frame (m).
    normal : (M, 3) outward unit normal in the same frame.
    segment : (M,) segment index (into ``model.segments``).
    """

    local: np.ndarray
    normal: np.ndarray
    segment: np.ndarray

    def __len__(self) -> int:
        return len(self.segment)


def _ellipse_perimeter(a: float, b: float) -> float:
    h = ((a - b) / (a + b)) ** 2
    return np.pi * (a + b) * (1 + 3 * h / (10 + np.sqrt(4 - 3 * h)))


def segment_areas(model: BodyModel, caps: bool = True) -> np.ndarray:
    """Approximate surface area of each segment (m^2), shape (S,)."""
    out = []
    for s in model.segments:
        rm = 0.5 * (s.r0 + s.r1)
        area = _ellipse_perimeter(s.aspect * rm, rm) * s.length
        if caps:
            area += np.pi * s.aspect * (s.r0**2 + s.r1**2)
        out.append(area)
    return np.array(out)


def sample_surface(
    model: BodyModel,
    n_points: int = 1000,
    caps: bool = True,
    seed: int | None = 0,
    qmc_points: bool = True,
) -> SurfaceSamples:
    """Draw about ``n_points`` points spread over the model's surface by area.

    Parameters
    ----------
    model : the body model whose segments are sampled.
    n_points : total number of points (each segment gets at least 4).
    caps : also sample the two end discs of each cone.
    seed : seed of the scrambled Sobol (or pseudo-random) generator.
    qmc_points : Sobol points if True, pseudo-random uniform points if False.

    Returns
    -------
    SurfaceSamples with M ~ n_points points.
    """
    if n_points < 1:
        raise ValueError("n_points must be positive")
    areas = segment_areas(model, caps)
    counts = np.maximum(4, np.round(n_points * areas / areas.sum()).astype(int))
    rng = np.random.default_rng(seed)
    # Sobol balance wants powers of two: each segment takes the next 2**ceil(log2 m)
    # points of one scrambled sequence and keeps m; the sequence is extensible, so
    # the blocks are slices of one net (scipy's points, memoised by ambicap._sobol).
    blocks = [1 << int(np.ceil(np.log2(m))) for m in counts]
    starts = np.concatenate([[0], np.cumsum(blocks)])
    net = None
    if qmc_points:
        if not isinstance(seed, (int, np.integer)):  # None: a fresh scramble each call, nothing to memoise
            from scipy.stats import qmc  # noqa: PLC0415 - 0.5 s of imports, only without a fixed seed

            with warnings.catch_warnings():  # one draw of all the blocks: its total is no power of two
                warnings.simplefilter("ignore")
                net = qmc.Sobol(d=3, scramble=True, seed=rng).random(int(starts[-1]))
        else:
            net = sobol_net(3, int(np.ceil(np.log2(starts[-1]))), int(seed), generator=True)

    locals_, normals, segs = [], [], []
    for k, (s, m) in enumerate(zip(model.segments, counts)):
        if net is not None:
            u = net[starts[k] : starts[k] + m]
        else:
            u = rng.random((m, 3))
        length = s.length
        lateral_area = _ellipse_perimeter(s.aspect * 0.5 * (s.r0 + s.r1), 0.5 * (s.r0 + s.r1)) * length
        cap_area = np.pi * s.aspect * np.array([s.r0**2, s.r1**2]) if caps else np.zeros(2)
        total = lateral_area + cap_area.sum()
        # The third coordinate picks lateral surface, proximal or distal cap.
        pick = np.digitize(u[:, 2], np.cumsum([lateral_area, cap_area[0]]) / total)
        theta = 2 * np.pi * u[:, 1]
        c, sn = np.cos(theta), np.sin(theta)

        # Inverse CDF of a density proportional to r(z) on [0, 1].
        dr = s.r1 - s.r0
        if abs(dr) < 1e-9:
            t = u[:, 0]
        else:
            t = (np.sqrt(s.r0**2 + u[:, 0] * (s.r1**2 - s.r0**2)) - s.r0) / dr
        r = s.r0 + dr * t
        a = s.aspect * r
        pts = np.stack([a * c, r * sn, t * length], 1)
        # Outward normal of x^2/(k r)^2 + y^2/r^2 = 1 with r linear in z.
        nrm = np.stack([c / s.aspect, sn, -dr / length * np.ones_like(c)], 1)

        for cap, (rc, zc, nz) in enumerate(((s.r0, 0.0, -1.0), (s.r1, length, 1.0)), start=1):
            sel = pick == cap
            rho = np.sqrt(u[sel, 0]) * rc
            pts[sel] = np.stack([s.aspect * rho * c[sel], rho * sn[sel], np.full(sel.sum(), zc)], 1)
            nrm[sel] = [0.0, 0.0, nz]
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        locals_.append(pts)
        normals.append(nrm)
        segs.append(np.full(m, k))
    return SurfaceSamples(np.concatenate(locals_), np.concatenate(normals), np.concatenate(segs))

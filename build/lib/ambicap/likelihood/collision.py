"""Self-collision penalty of the cone model ("collision computation" in Fontmarty et al., ICIP 2008, end of 3.2).

The paper mentions a collision likelihood without describing it; this is the
usual capsule version.

Maths
-----
Each segment is replaced by one or three capsules (a line segment ``[p, q]``
swept by a sphere whose radius varies linearly from ``rho_p`` to ``rho_q``).
An elliptic section with semi-axes ``(A, B)``, ``A >= B``, is approximated by
a stadium of radius ``B`` and half length ``h = A - B`` along the long axis,
which keeps both extents exact; a stadium is covered by three capsules at
offsets ``-h, 0, +h`` (two would lose ``B - sqrt(B^2 - h^2)`` of depth
between them). Sections with ``A / B < 1.2`` use one capsule of radius
``(A + B) / 2``. For two capsules the closest points ``s, t`` of their axes
come from the closed form of Ericson, *Real-Time Collision Detection*
(2005), 5.1.9 (clamped to the segments, vectorised over the cloud and the
pairs), and the penetration depth is

    delta = max(0, rho_a(s) + rho_b(t) - |P_a(s) - P_b(t)|),

    log p(collision | x) = -sum_pairs delta^2 / (2 sigma_c^2)

(squared depths summed, i.e. independent Gaussian penalties per pair; the
deepest capsule pair of two segments is taken, so a segment pair counts once).

Choices
-------
* Pairs: only segments that must not interpenetrate and share no joint:
  forearms and hands against pelvis, thorax and head; every left-arm segment
  against every right-arm segment; every left-leg segment against every
  right-leg segment. Upper arms against the thorax are left out: the
  shoulder joint makes them touch in ordinary poses, and the cone model has
  no shoulder. ``pairs=`` takes any other list of segment-name pairs.
* sigma_c = 0.02 m: a 2 cm penetration costs as much as half a standard
  deviation of a silhouette term; an arm through the torso (10-20 cm) is
  all but excluded.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import product

import numpy as np

from ..body import BodyModel
from .base import Cloud, LikelihoodTerm, Observation

__all__ = ["CollisionTerm", "default_collision_pairs", "capsules", "segment_distance"]


def default_collision_pairs(model: BodyModel) -> list[tuple[str, str]]:
    """Segment-name pairs checked by default (see the module docstring)."""
    names = set(model.segment_names)
    pairs = []
    for side in "lr":
        for limb in ("forearm", "hand"):
            for body in ("pelvis", "thorax", "head"):
                pairs.append((f"{side}_{limb}", body))
    arm = ("upper_arm", "forearm", "hand")
    pairs += [(f"l_{a}", f"r_{b}") for a, b in product(arm, arm)]
    leg = ("thigh", "shin", "foot")
    pairs += [(f"l_{a}", f"r_{b}") for a, b in product(leg, leg)]
    return [(a, b) for a, b in pairs if a in names and b in names]


def capsules(model: BodyModel):
    """Capsules of every segment in its own frame.

    Returns ``(segment (K,), p (K, 3), q (K, 3), rho_p (K,), rho_q (K,))``:
    axis end points in the segment frame and radii at those ends.
    """
    seg, ps, qs, rps, rqs = [], [], [], [], []
    for k, s in enumerate(model.segments):
        L = s.length
        semi = [(s.aspect * s.r0, s.r0), (s.aspect * s.r1, s.r1)]  # (along local x, along local y)
        ratio = max(s.aspect, 1.0 / s.aspect)
        if ratio < 1.2:
            offsets = [0.0]
            radii = [0.5 * (a + b) for a, b in semi]
            halves = [0.0, 0.0]
        else:
            offsets = [-1.0, 0.0, 1.0]
            radii = [min(a, b) for a, b in semi]
            halves = [abs(a - b) for a, b in semi]
        axis = 0 if s.aspect > 1.0 else 1  # the long semi-axis of the section
        for o in offsets:
            p = np.zeros(3)
            q = np.array([0.0, 0.0, L])
            p[axis] = o * halves[0]
            q[axis] = o * halves[1]
            seg.append(k)
            ps.append(p)
            qs.append(q)
            rps.append(radii[0])
            rqs.append(radii[1])
    return np.array(seg), np.array(ps), np.array(qs), np.array(rps), np.array(rqs)


def segment_distance(p1, q1, p2, q2, eps: float = 1e-12):
    """Closest points of segments ``[p1, q1]`` and ``[p2, q2]`` (arrays ``(..., 3)``).

    Returns ``(dist, s, t)``: distance and the parameters in [0, 1] of the
    closest points ``p1 + s (q1 - p1)`` and ``p2 + t (q2 - p2)`` (Ericson 5.1.9).
    """
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    a = np.einsum("...i,...i", d1, d1)
    e = np.einsum("...i,...i", d2, d2)
    f = np.einsum("...i,...i", d2, r)
    c = np.einsum("...i,...i", d1, r)
    b = np.einsum("...i,...i", d1, d2)
    denom = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > eps, np.clip((b * f - c * e) / np.where(denom > eps, denom, 1.0), 0.0, 1.0), 0.0)
        t = np.where(e > eps, (b * s + f) / np.where(e > eps, e, 1.0), 0.0)
        # t outside [0, 1]: clamp it and recompute s for the clamped t.
        s = np.where(t < 0.0, np.clip(-c / np.where(a > eps, a, 1.0), 0.0, 1.0), s)
        s = np.where(t > 1.0, np.clip((b - c) / np.where(a > eps, a, 1.0), 0.0, 1.0), s)
        t = np.clip(t, 0.0, 1.0)
    s = np.where(a > eps, s, 0.0)
    c1 = p1 + s[..., None] * d1
    c2 = p2 + t[..., None] * d2
    return np.linalg.norm(c1 - c2, axis=-1), s, t


class CollisionTerm(LikelihoodTerm):
    """Penalty on the penetration depth of segment pairs that must not meet.

    Parameters
    ----------
    model : the body model.
    sigma : sigma_c (m).
    pairs : segment-name pairs; default :func:`default_collision_pairs`.
    """

    name = "collision"

    def __init__(self, model: BodyModel, sigma: float = 0.02, pairs: Sequence[tuple[str, str]] | None = None):
        super().__init__(model)
        self.sigma = float(sigma)
        self.pairs = list(default_collision_pairs(model) if pairs is None else pairs)
        idx = {n: i for i, n in enumerate(model.segment_names)}
        seg, p, q, rp, rq = capsules(model)
        self._cap = (seg, p, q, rp, rq)
        ia, ib, pair_id = [], [], []
        for k, (a, b) in enumerate(self.pairs):
            for i in np.nonzero(seg == idx[a])[0]:
                for j in np.nonzero(seg == idx[b])[0]:
                    ia.append(i)
                    ib.append(j)
                    pair_id.append(k)
        self._ia, self._ib = np.array(ia, int), np.array(ib, int)
        self._pair_id = np.array(pair_id, int)
        self._starts = np.searchsorted(self._pair_id, np.arange(len(self.pairs)))

    def penetration(self, cloud: Cloud) -> np.ndarray:
        """Deepest penetration (m, >= 0) of each segment pair, ``(N, P)``."""
        seg, p, q, rp, rq = self._cap
        rot = cloud.seg_rot[:, seg]  # (N, K, 3, 3)
        org = cloud.seg_org[:, seg]
        wp = org + np.einsum("nkij,kj->nki", rot, p)
        wq = org + np.einsum("nkij,kj->nki", rot, q)
        ia, ib = self._ia, self._ib
        d, s, t = segment_distance(wp[:, ia], wq[:, ia], wp[:, ib], wq[:, ib])
        ra = rp[ia] + (rq[ia] - rp[ia]) * s
        rb = rp[ib] + (rq[ib] - rp[ib]) * t
        depth = np.maximum(0.0, ra + rb - d)
        # Capsule pairs are grouped by segment pair, in order.
        return np.maximum.reduceat(depth, self._starts, axis=1)

    def _evaluate(self, cloud: Cloud, observation: Observation | None) -> np.ndarray:
        pen = self.penetration(cloud)
        return -(pen**2).sum(1) / (2.0 * self.sigma**2)

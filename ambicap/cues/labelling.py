"""Labelled head/hand hypotheses from 3D skin blobs, with simple tracking.

Maths
-----
Given ``N`` candidate 3D blobs, every assignment ``(h, l, r)`` with
``h, l, r in {none} U {1..N}`` (distinct blobs) is scored by a log-score,
evaluated for all ``(N + 1)^3`` assignments at once with numpy:

* detection: ``+w_det`` per assigned part (more explained blobs is better),
  minus ``w_err * e / e0`` for a reprojection error ``e``, minus
  ``w_off_silhouette`` per camera whose silhouette the blob misses
  (:mod:`ambicap.cues.plausibility`);
* size: ``-(log(r / r_part))^2 / (2 s^2)`` for the blob's 3D radius ``r``
  against the expected part radius (head ~0.1 m, hand ~0.05 m);
* geometry: a hand farther from the head than the arm reach ``L`` (shoulder
  half-width + upper arm + forearm + hand centre + neck-to-head, from
  :class:`ambicap.body.BodyDimensions`, times 1.15) is impossible
  (``-inf``); hands more than 0.15 m above the head and a head below 0.8 m
  are penalised (not forbidden: arms go up, people crouch); two hands farther
  apart than ``2 L`` are impossible; if a torso blob was found, a head below
  it is penalised;
* silhouette apex (:mod:`ambicap.cues.apex`): a 3D blob of kind "apex" (the
  head from the top of the silhouettes, no skin needed) is a head candidate
  only (``-inf`` as a hand), with the detection weight ``w_apex < w_det`` and no
  size term, so that a triangulated skin head of plausible size is preferred
  when there is one; a hand within ``apex_hand_m`` of an apex head pays
  ``w_apex_hand`` (the apex may be that raised hand);
* a hypothesis without a head pays ``w_no_head`` (the head is the part most
  often seen: with one compact blob and no silhouette apex, the blob is the
  head rather than a lone hand; ``docs/decisions/cues.md``, "Cues that hold
  up");
* sharing: two parts assigned to 3D blobs that share a 2D blob in some view
  (possible when a hand occludes the face) pay ``w_share``;
* continuity (Bar-Shalom & Fortmann, *Tracking and Data Association*, 1988,
  constant-velocity prediction with gating): for a part with a track,
  ``-|x - x_pred|^2 / (2 sigma^2)`` with ``sigma = sigma0 + v_max dt k`` (``k``
  frames since the last detection), ``-inf`` beyond the gate; a tracked part
  left unassigned pays ``w_miss``.

Left and right are symmetric in every term but continuity, so without tracks
both assignments of a hand pair score the same and both are emitted; the
likelihood of the filter decides. The best hypothesis (or an estimate fed
back by the filter, :meth:`BlobTracker.feedback`) updates the tracks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ambicap._checks import count, non_negative, positive
from ambicap.body import DEFAULT_DIMENSIONS, BodyDimensions

from .blobs import Blob3D

__all__ = ["Hypothesis", "BlobTracker", "LabelParams", "label_blobs", "arm_reach"]

PARTS = ("head", "l_hand", "r_hand")


@dataclass
class Hypothesis:
    """One labelling of the 3D blobs.

    Attributes
    ----------
    head, l_hand, r_hand : (3,) world positions (m) or None when not observed.
    score : log-score (higher is better; comparable within a frame).
    head_blob, l_blob, r_blob : index into ``FrameCues.blobs_3d`` or -1.
    head_source : "skin" (a triangulated skin blob), "apex" (the top of the silhouettes,
        :mod:`ambicap.cues.apex`) or None (no head).
    """

    head: np.ndarray | None
    l_hand: np.ndarray | None
    r_hand: np.ndarray | None
    score: float
    head_blob: int = -1
    l_blob: int = -1
    r_blob: int = -1
    head_source: str | None = None

    @property
    def n_parts(self) -> int:
        """Number of observed parts (0..3)."""
        return sum(x is not None for x in (self.head, self.l_hand, self.r_hand))


def arm_reach(d: BodyDimensions = DEFAULT_DIMENSIONS) -> float:
    """Largest head-centre to hand-centre distance of the body, metres."""
    head_to_shoulder = np.hypot(d.shoulder_width / 2.0, d.neck_to_head + d.shoulder_drop)
    return float(head_to_shoulder + d.upper_arm + d.forearm + d.hand * d.hand_center)


@dataclass
class LabelParams:
    """Weights of the hypothesis score (see module docstring)."""

    w_det: float = 3.0
    w_err: float = 0.3
    err0: float = 2.0
    head_radius: float = 0.10
    hand_radius: float = 0.05
    size_sigma: float = 0.6
    reach: float = 1.15 * arm_reach()
    w_hand_above: float = 1.5
    min_head_z: float = 0.8
    w_low_head: float = 2.0
    w_share: float = 2.0
    w_torso: float = 2.0
    sigma0: float = 0.08
    v_max: float = 3.0
    gate_sigmas: float = 4.0
    w_miss: float = 1.0
    max_candidates: int = 7
    max_hypotheses: int = 10
    keep_within: float = 12.0
    max_misses: int = 15
    w_apex: float = 2.0
    apex_hand_m: float = 0.15
    w_apex_hand: float = 5.0
    w_no_head: float = 1.0
    w_off_silhouette: float = 2.0

    def __post_init__(self) -> None:
        positive(self, "err0", "head_radius", "hand_radius", "size_sigma", "reach", "sigma0", "v_max")
        positive(self, "gate_sigmas", "keep_within")
        weights = [f for f in self.__dataclass_fields__ if f.startswith("w_")]
        non_negative(self, *weights, "apex_hand_m")
        count(self, 1, "max_candidates", "max_hypotheses", "max_misses")
        if isinstance(self.min_head_z, bool) or not isinstance(self.min_head_z, int | float):
            raise ValueError(f"LabelParams.min_head_z must be a number of m, not {self.min_head_z!r}")


class BlobTracker:
    """Constant-velocity tracks of the head and the two hands.

    Attributes
    ----------
    pos : {part: (3,) last position or None}.
    vel : {part: (3,) velocity, m/s}.
    misses : {part: frames since the last detection}.
    """

    def __init__(self, max_misses: int = 15):
        self.max_misses = int(max_misses)
        self.reset()

    def reset(self) -> None:
        """Forget all tracks."""
        self.pos = {p: None for p in PARTS}
        self.vel = {p: np.zeros(3) for p in PARTS}
        self.misses = {p: 0 for p in PARTS}

    def predict(self, part: str, dt: float):
        """(predicted position or None, frames since the last detection + 1)."""
        x = self.pos[part]
        if x is None:
            return None, 0
        k = self.misses[part] + 1
        return x + self.vel[part] * dt * min(k, 3), k

    def update(self, hyp: Hypothesis | None, dt: float) -> None:
        """Advance the tracks with a chosen hypothesis (None: nothing detected)."""
        for part in PARTS:
            x = None if hyp is None else getattr(hyp, part)
            self.feedback_part(part, x, dt)

    def feedback_part(self, part: str, x, dt: float) -> None:
        """Set one part's new observation (None: missed)."""
        if x is None:
            self.misses[part] += 1
            if self.misses[part] > self.max_misses:
                self.pos[part] = None
                self.vel[part] = np.zeros(3)
            return
        x = np.asarray(x, float)
        old = self.pos[part]
        if old is not None and dt > 0:
            v = (x - old) / (dt * (self.misses[part] + 1))
            self.vel[part] = 0.5 * self.vel[part] + 0.5 * v
        else:
            self.vel[part] = np.zeros(3)
        self.pos[part] = x
        self.misses[part] = 0

    def swap_hands(self) -> None:
        """Exchange the left and right hand tracks (a left/right decision revised for the whole track)."""
        self.pos["l_hand"], self.pos["r_hand"] = self.pos["r_hand"], self.pos["l_hand"]
        self.vel["l_hand"], self.vel["r_hand"] = self.vel["r_hand"], self.vel["l_hand"]
        self.misses["l_hand"], self.misses["r_hand"] = self.misses["r_hand"], self.misses["l_hand"]

    def feedback(self, head=None, l_hand=None, r_hand=None) -> None:
        """Overwrite the current track positions with an estimate from the filter (None keeps a part)."""
        for part, x in zip(PARTS, (head, l_hand, r_hand)):
            if x is not None:
                self.pos[part] = np.asarray(x, float)
                self.misses[part] = 0


def label_blobs(
    blobs: list[Blob3D], tracker: BlobTracker | None = None, dt: float = 1 / 30, params: LabelParams | None = None
) -> list[Hypothesis]:
    """Scored head/left-hand/right-hand hypotheses of one frame.

    Parameters
    ----------
    blobs : the frame's 3D blobs (large ones are used only as a torso cue).
    tracker : tracks for continuity (None: geometry only).
    dt : time since the previous frame, s.
    params : score weights.

    Returns
    -------
    list of :class:`Hypothesis`, best first; empty when no compact blob exists.
    """
    p = params or LabelParams()
    idx = [k for k, b in enumerate(blobs) if b.kind not in ("large", "apex")]
    apex = [k for k, b in enumerate(blobs) if b.kind == "apex"]
    torso = [b.position for b in blobs if b.kind == "large"]
    if not idx and not apex:
        return []
    idx = sorted(idx, key=lambda k: (-len(blobs[k].views), blobs[k].error))[: p.max_candidates] + apex
    is_apex = np.array([blobs[k].kind == "apex" for k in idx])
    N = len(idx)
    P = np.array([blobs[k].position for k in idx])  # (N, 3)
    R = np.array([max(blobs[k].radius, 1e-3) for k in idx])
    E = np.array([blobs[k].error for k in idx])
    V = [set(blobs[k].views.items()) for k in idx]

    # Assignment grid: option 0 = none, option n + 1 = candidate n.
    o = np.arange(N + 1)
    H, L, Rr = np.meshgrid(o, o, o, indexing="ij")
    H, L, Rr = H.ravel(), L.ravel(), Rr.ravel()
    distinct = (
        ((H == 0) | (L == 0) | (H != L)) & ((H == 0) | (Rr == 0) | (H != Rr)) & ((L == 0) | (Rr == 0) | (L != Rr))
    )
    H, L, Rr = H[distinct], L[distinct], Rr[distinct]
    score = np.zeros(len(H))

    # Per-candidate terms, with a leading 0 entry for "none".
    det = p.w_det - p.w_err * E / p.err0 - p.w_off_silhouette * np.array([blobs[k].off_silhouette for k in idx])
    head_size = -(np.log(R / p.head_radius) ** 2) / (2 * p.size_sigma**2)
    hand_size = -(np.log(R / p.hand_radius) ** 2) / (2 * p.size_sigma**2)
    head_term = np.where(is_apex, p.w_apex - 0.5 * p.w_err * E / p.err0, det + head_size)
    hand_term = np.where(is_apex, -np.inf, det + hand_size)
    z0 = lambda a: np.concatenate([[0.0], a])  # noqa: E731
    score += z0(head_term)[H] + z0(hand_term)[L] + z0(hand_term)[Rr]
    low = np.where(P[:, 2] < p.min_head_z, -p.w_low_head * (p.min_head_z - P[:, 2]) / 0.3, 0.0)
    score += z0(low)[H]
    score[H == 0] -= p.w_no_head
    if torso:
        tz = float(np.mean([t[2] for t in torso]))
        score += z0(np.where(P[:, 2] < tz, -p.w_torso, 0.0))[H]

    D = np.linalg.norm(P[:, None] - P[None], axis=-1)  # (N, N)
    Dp = np.zeros((N + 1, N + 1))
    Dp[1:, 1:] = D
    Zp = np.concatenate([[0.0], P[:, 2]])
    share = np.zeros((N + 1, N + 1))
    for a in range(N):
        for b in range(N):
            if a != b and any(x in V[b] for x in V[a]):
                share[a + 1, b + 1] = 1.0
    for hand in (L, Rr):
        both = (H > 0) & (hand > 0)
        bad = both & (Dp[H, hand] > p.reach)
        score[bad] = -np.inf
        above = both & (Zp[hand] > Zp[H] + 0.15)
        score[above] -= p.w_hand_above
        score -= p.w_share * share[H, hand]
        if is_apex.any():
            near = both & z0(is_apex.astype(float))[H].astype(bool) & (Dp[H, hand] < p.apex_hand_m)
            score[near] -= p.w_apex_hand
    two = (L > 0) & (Rr > 0)
    score[two & (Dp[L, Rr] > 2 * p.reach)] = -np.inf
    score -= p.w_share * share[L, Rr]

    if tracker is not None:
        for part, arr in zip(PARTS, (H, L, Rr)):
            pred, k = tracker.predict(part, dt)
            if pred is None:
                continue
            sig = p.sigma0 + p.v_max * dt * k
            d2 = np.sum((P - pred) ** 2, axis=1) / sig**2
            term = np.where(d2 > p.gate_sigmas**2, -np.inf, -0.5 * d2)
            score += np.concatenate([[-p.w_miss], term])[arr]

    ok = np.isfinite(score)
    if not ok.any():
        return []
    H, L, Rr, score = H[ok], L[ok], Rr[ok], score[ok]
    order = np.argsort(-score, kind="stable")
    best = score[order[0]]
    out = []
    for j in order:
        if len(out) >= p.max_hypotheses or score[j] < best - p.keep_within:
            break
        if H[j] == 0 and L[j] == 0 and Rr[j] == 0:
            continue
        pick = lambda a: (P[a - 1].copy(), idx[a - 1]) if a > 0 else (None, -1)  # noqa: E731
        (h, hb), (lh, lb), (rh, rb) = pick(H[j]), pick(L[j]), pick(Rr[j])
        src = None if hb < 0 else ("apex" if blobs[hb].kind == "apex" else "skin")
        out.append(Hypothesis(h, lh, rh, float(score[j]), hb, lb, rb, src))
    return out

r"""The body chooses the hands: head and hands scored against each camera's 2D skin blobs, no labels.

Why
---
The 3D head/hands hypotheses of the cue front end carry the labeller's left
and right (:class:`~ambicap.likelihood.PartsTerm` scores them so). Where no
facing can be told the labels are a coin toss, and a body whose hands are
pulled to wrongly labelled blobs turns round to obey them
(docs/decisions/cues.md, "The body chooses the hands"). This term reads the
2D skin blobs of every camera's image directly and lets each particle choose
which of its parts explains which blob: no label from the labeller enters,
and since each camera is scored on its own, the ghosts of a two-camera
triangulation do not arise.

Model
-----
Camera c sees skin blobs at pixels :math:`b_{c1} \dots b_{cM}` (the centres
of :class:`~ambicap.cues.blobs.Blob2D`, torso-sized ones left out). A
particle x projects its head and hands :math:`k_j(x)`, j in {head, l_hand,
r_hand}, to :math:`p_{cj}` at depth :math:`z_{cj}`. An assignment
:math:`a` maps each part to a distinct blob or to none; a matched part
scores the Gaussian log-density of its offset with the standard deviation
:math:`\sigma_{cj} = f_c \sigma / z_{cj}` (``sigma`` metres at the part's
depth, :math:`f_c` the camera's focal length in pixels), a part matched to
no blob (hidden, or not skin) costs ``miss`` nats, and a blob left
unexplained (a false blob) costs the same for every particle, so it drops
out. Per camera

.. math::
   \log p(b_c \mid x) = \max_a \sum_{j} \begin{cases}
       -\lVert p_{cj} - b_{c a(j)} \rVert^2 / (2 \sigma_{cj}^2) & a(j) \ne \varnothing \\
       -\text{miss} & a(j) = \varnothing \end{cases}

(a match is taken only where it beats a miss, so a hopeless part costs
``miss`` at most, as the parts term's outlier floor), and the cameras are
summed. The maximum over assignments, per particle, is the "either hand to
either blob" rule: swapping the blobs' order, or the labels of any
hypothesis, changes nothing. A part behind a camera is a miss there.

The assignments are enumerated (at most ``max_blobs`` blobs per camera,
the largest by area times skin score; 3 parts, so at most
:math:`\sum_k \binom{3}{k} P(M, k)` maps, 337 for M = 7), compiled with numba.

Per-frame data: ``observation.cues["hands2d"]``, per camera a sequence of
blobs (objects with ``center`` (2,) pixels, ``area`` and ``score``, and
``kind``; those of kind ``"large"`` are skipped) or an ``(M, 2)`` array of
pixel centres; without it the term is 0 for every particle.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit

from ..body import KEYPOINT_INDEX, BodyModel
from ._kernels import NEAR, _pixel, _to_camera
from .base import Cloud, LikelihoodTerm, Observation

PARTS = ("head", "l_hand", "r_hand")


def blob_centres(blobs, max_blobs: int) -> np.ndarray:
    """``(M, 2)`` pixel centres of one camera's head/hand blob candidates, the ``max_blobs`` largest first.

    ``blobs``: :class:`~ambicap.cues.blobs.Blob2D` objects (kind ``"large"``, a torso, is skipped) or an
    ``(M, 2)`` array of centres (kept in order); None or empty: ``(0, 2)``.
    """
    if blobs is None:
        return np.zeros((0, 2))
    if isinstance(blobs, np.ndarray):
        return np.ascontiguousarray(np.reshape(blobs, (-1, 2))[:max_blobs], dtype=np.float64)
    keep = [b for b in blobs if getattr(b, "kind", "blob") != "large"]
    keep.sort(key=lambda b: -float(getattr(b, "area", 1.0)) * float(getattr(b, "score", 1.0)))
    if not keep:
        return np.zeros((0, 2))
    return np.array([np.asarray(b.center, float)[:2] for b in keep[:max_blobs]], dtype=np.float64)


@njit(cache=True)
def assignment_kernel(parts, cp, focal, sigma, blobs, miss, out):
    """Add each particle's best label-free assignment score in one camera to ``out``.

    parts : (N, P, 3) world positions (m) of the head and hands, P at most 3; cp : the camera's
    parameter vector (:func:`~ambicap.likelihood._kernels.camera_vector`); focal : pixels; sigma : m
    at the part's depth; blobs : (M, 2) pixels; miss : nats per unmatched part; out : (N,) accumulated
    in place. A part closer than :data:`~ambicap.likelihood._kernels.NEAR` to the camera can only miss.
    """
    n, p = parts.shape[0], parts.shape[1]
    m = blobs.shape[0]
    # per part the blobs worth matching (gain over a miss > 0); index m stands for "no blob"
    cand = np.empty((3, m + 1), np.int64)
    gain = np.empty((3, m + 1))
    count = np.empty(3, np.int64)
    for i in range(n):
        for j in range(3):
            cand[j, 0] = m
            gain[j, 0] = 0.0
            count[j] = 1
        for j in range(p):
            xc, yc, zc = _to_camera(cp, parts[i, j, 0], parts[i, j, 1], parts[i, j, 2])
            if zc <= NEAR:
                continue
            u, v = _pixel(cp, xc, yc, zc)
            s = focal * sigma / zc
            w = 0.5 / (s * s)
            for b in range(m):
                du = u - blobs[b, 0]
                dv = v - blobs[b, 1]
                g = miss - w * (du * du + dv * dv)
                if g > 0.0:
                    k = count[j]
                    cand[j, k] = b
                    gain[j, k] = g
                    count[j] = k + 1
        best = 0.0
        for ka in range(count[0]):
            a = cand[0, ka]
            ga = gain[0, ka]
            for kb in range(count[1]):
                b = cand[1, kb]
                if b < m and b == a:
                    continue
                gb = ga + gain[1, kb]
                for kc in range(count[2]):
                    c = cand[2, kc]
                    if c < m and (c == a or c == b):
                        continue
                    g = gb + gain[2, kc]
                    if g > best:
                        best = g
        out[i] += best - p * miss


class Hands2DTerm(LikelihoodTerm):
    """Label-free fit of the projected head and hands to each camera's 2D skin blobs (module docstring).

    Parameters
    ----------
    model : the body model.
    sigma : standard deviation of a matched part, metres at its depth (default 6 cm: the offset of
        a skin blob's centre from the model's part centre, a forearm showing with the hand).
    miss : nats a part costs in a camera where it matches no blob (default 3, the parts term's floor).
    max_blobs : at most this many blobs per camera (the largest by area times skin score).
    """

    name = "hands2d"

    def __init__(self, model: BodyModel, sigma: float = 0.06, miss: float = 3.0, max_blobs: int = 7):
        super().__init__(model)
        if not sigma > 0 or not miss > 0 or int(max_blobs) < 1:
            raise ValueError("need sigma > 0, miss > 0 and max_blobs >= 1")
        self.sigma = float(sigma)
        self.miss = float(miss)
        self.max_blobs = int(max_blobs)
        self._index = np.array([KEYPOINT_INDEX[p] for p in PARTS])

    def _evaluate(self, cloud: Cloud, observation: Observation) -> np.ndarray:
        per_camera: Sequence | None = observation.cues.get(self.name)
        n = len(cloud)
        out = np.zeros(n)
        if not per_camera:
            return out
        parts = np.ascontiguousarray(cloud.pose.joints[:, self._index], dtype=np.float64)  # (N, 3, 3) world, m
        for c, (cam, blobs) in enumerate(zip(observation.rig, per_camera)):
            centres = blob_centres(blobs, self.max_blobs)
            focal = 0.5 * float(cam.K[0, 0] + cam.K[1, 1])
            assignment_kernel(parts, observation.camera_vector(c), focal, self.sigma, centres, self.miss, out)
        return out

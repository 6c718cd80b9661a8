"""Observations, the prepared particle cloud, and the sum of log-likelihood terms.

Maths
-----
Fontmarty et al. (ICIP 2008, section 3.2) assume the measurements mutually
independent given the state, so the likelihood factorises,

    p(z_k | x_k) = prod_t p(z_k^t | x_k),   log p(z_k | x_k) = sum_t log p(z_k^t | x_k),

and each factor is itself a product over the cameras ("each measure is
evaluated in both images"). Every term here returns log-likelihoods up to an
additive constant, which the particle weights' normalisation removes.

Interface
---------
A term is any object with a ``name`` and
``log_likelihood(cloud, observation) -> (N,)``, where ``cloud`` is a
:class:`Cloud` (or an ``(N, D)`` state array, which is prepared on the spot).
:class:`Cloud` computes forward kinematics and the segment frames once and
shares them (and anything a term caches on it) between terms. A new cue, e.g.
the skin-colour distance or the motion term the paper mentions, is a subclass
of :class:`LikelihoodTerm` implementing ``_evaluate(cloud, observation)``; its
per-frame data (a skin probability image per camera, ...) goes into
``Observation.cues[name]``, and it is added with ``Likelihood([..., term])``.

Choices the paper leaves open
-----------------------------
* Foreground samples of the dual term (3.2.2): drawn once per frame, N_s per
  camera, among the pixels with ``I_s > threshold`` (0.5) with probability
  proportional to ``I_s`` so that a soft silhouette weighs its confident
  pixels more, without replacement when there are enough pixels; each
  sample is jittered uniformly inside its pixel so that the samples measure
  area rather than a pixel lattice. Seeded, so a frame always gets the same
  samples and the likelihood is a deterministic function of the state.
* A camera whose silhouette has no foreground pixel gives the dual term no
  information (its D is defined as 0 there), rather than an undefined mean.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..body import BodyModel, Pose
from ..cameras import CameraRig
from ._kernels import camera_vector, point_grid

__all__ = ["Observation", "Cloud", "LikelihoodTerm", "Likelihood", "sample_foreground"]


def sample_foreground(
    silhouette: np.ndarray,
    n: int,
    rng: np.random.Generator | int | None = 0,
    threshold: float = 0.5,
) -> np.ndarray:
    """``n`` pixel positions ``(n, 2)`` (u, v) drawn from the foreground of a silhouette.

    Pixels with ``I_s > threshold`` are candidates, weighted by ``I_s``; a
    uniform sub-pixel jitter in [-0.5, 0.5) is added. Returns ``(0, 2)`` when
    the silhouette is empty.
    """
    rng = np.random.default_rng(rng)
    img = np.asarray(silhouette, dtype=np.float32)
    # Row-major flat indices: the same pixels in the same order as
    # np.nonzero of the 2D mask, several times faster.
    flat = np.ascontiguousarray(img).ravel()
    idx = np.flatnonzero(flat > threshold)
    if len(idx) == 0 or n <= 0:
        return np.zeros((0, 2))
    vv, uu = np.divmod(idx, img.shape[1])
    w = flat[idx].astype(np.float64)
    idx = rng.choice(len(uu), size=n, replace=len(uu) < n, p=w / w.sum())
    pts = np.stack([uu[idx], vv[idx]], 1).astype(np.float64)
    pts += rng.random(pts.shape) - 0.5
    return pts


@dataclass
class Observation:
    """Everything the likelihood terms see of one frame.

    rig : the calibrated cameras.
    silhouettes : per camera, ``(H, W)`` float32 in [0, 1] (soft or binary),
        the segmented image ``I_s`` of the paper.
    foreground : per camera, ``(N_s, 2)`` pixel positions (u, v) drawn from
        the silhouette's foreground, for the dual term.
    cues : further per-frame data keyed by the name of the term that reads it.
    """

    rig: CameraRig
    silhouettes: list[np.ndarray]
    foreground: list[np.ndarray]
    cues: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        if len(self.silhouettes) != len(self.rig) or len(self.foreground) != len(self.rig):
            raise ValueError(
                f"{len(self.rig)} cameras but {len(self.silhouettes)} silhouettes "
                f"and {len(self.foreground)} foreground sets"
            )
        sil = []
        for cam, img in zip(self.rig, self.silhouettes):
            img = np.ascontiguousarray(img, dtype=np.float32)
            if img.shape != (cam.size[1], cam.size[0]):
                raise ValueError(f"camera {cam.name!r}: silhouette is {img.shape}, image is {cam.size[::-1]}")
            sil.append(img)
        self.silhouettes = sil
        self.foreground = [np.ascontiguousarray(np.reshape(f, (-1, 2)), dtype=np.float64) for f in self.foreground]
        self._camera_vectors = [camera_vector(c) for c in self.rig]
        self._grids: dict = {}

    @classmethod
    def from_silhouettes(
        cls,
        rig: CameraRig,
        silhouettes: Sequence[np.ndarray],
        n_foreground: int = 300,
        seed: int | None = 0,
        threshold: float = 0.5,
        cues: Mapping[str, Any] | None = None,
    ) -> Observation:
        """Build an observation, drawing ``n_foreground`` dual-term samples per camera."""
        rng = np.random.default_rng(seed)
        sil = [np.asarray(s, dtype=np.float32) for s in silhouettes]
        if any(s.max(initial=0.0) > 1.0 + 1e-6 for s in sil):
            # 0/255 masks as written by the scene writer.
            sil = [s / 255.0 for s in sil]
        fg = [sample_foreground(s, n_foreground, rng, threshold) for s in sil]
        return cls(rig, sil, fg, dict(cues or {}))

    def camera_vector(self, c: int) -> np.ndarray:
        """Flat parameter vector of camera ``c`` for the compiled kernels."""
        return self._camera_vectors[c]

    def foreground_grid(self, c: int, cell: float = 8.0):
        """Camera ``c``'s foreground samples binned in ``cell``-pixel cells (built once, cached)."""
        key = (c, float(cell))
        if key not in self._grids:
            self._grids[key] = point_grid(self.foreground[c], cell)
        return self._grids[key]


class Cloud:
    """A particle cloud with its kinematics computed once for all terms.

    states : (N, D); pose : forward kinematics; seg_rot, seg_org :
    (N, S, 3, 3), (N, S, 3) segment frames. ``cache`` is a dict where terms
    may leave per-cloud intermediate results for other terms.
    """

    def __init__(self, model: BodyModel, states: np.ndarray):
        self.model = model
        self.states = np.atleast_2d(np.asarray(states, dtype=float))
        self.pose: Pose = model.forward(self.states)
        rot, org = model.segment_frames(self.pose)
        self.seg_rot = np.ascontiguousarray(rot)
        self.seg_org = np.ascontiguousarray(org)
        self.cache: dict = {}

    def __len__(self) -> int:
        return self.states.shape[0]


def as_cloud(model: BodyModel, cloud: Cloud | np.ndarray) -> Cloud:
    """``cloud`` if already prepared for ``model``, else a new :class:`Cloud` of the states."""
    if isinstance(cloud, Cloud):
        if cloud.model is not model and cloud.model.n_dof != model.n_dof:
            raise ValueError("cloud was prepared for another body model")
        return cloud
    return Cloud(model, cloud)


class LikelihoodTerm(ABC):
    """One factor of the likelihood; subclasses implement :meth:`_evaluate`."""

    name: str = "term"

    def __init__(self, model: BodyModel):
        self.model = model

    def log_likelihood(self, cloud: Cloud | np.ndarray, observation: Observation) -> np.ndarray:
        """Log-likelihood ``(N,)`` of each particle (states ``(N, D)`` or a prepared :class:`Cloud`)."""
        return self._evaluate(as_cloud(self.model, cloud), observation)

    def __call__(self, cloud, observation) -> np.ndarray:
        return self.log_likelihood(cloud, observation)

    @abstractmethod
    def _evaluate(self, cloud: Cloud, observation: Observation) -> np.ndarray: ...


class Likelihood:
    """Sum of log-likelihood terms (product of the independent factors).

    ``terms`` is a sequence of terms (named by their ``name``) or a mapping
    name -> term; each term's value may be scaled by ``weights[name]``
    (default 1, the paper's plain product).
    """

    def __init__(self, model: BodyModel, terms: Iterable | Mapping, weights: Mapping[str, float] | None = None):
        self.model = model
        if isinstance(terms, Mapping):
            self.terms = dict(terms)
        else:
            self.terms = {}
            for t in terms:
                if t.name in self.terms:
                    raise ValueError(f"two terms named {t.name!r}; pass a mapping to name them")
                self.terms[t.name] = t
        self.weights = {k: 1.0 for k in self.terms}
        if weights:
            unknown = set(weights) - set(self.terms)
            if unknown:
                raise KeyError(f"weights for unknown terms {sorted(unknown)}")
            self.weights.update(weights)

    def prepare(self, states: np.ndarray) -> Cloud:
        return Cloud(self.model, states)

    def per_term(self, cloud: Cloud | np.ndarray, observation: Observation) -> dict[str, np.ndarray]:
        """Each term's weighted log-likelihood ``(N,)``, by name."""
        cloud = as_cloud(self.model, cloud)
        return {k: self.weights[k] * t.log_likelihood(cloud, observation) for k, t in self.terms.items()}

    def log_likelihood(self, cloud: Cloud | np.ndarray, observation: Observation) -> np.ndarray:
        """Total log-likelihood ``(N,)``."""
        cloud = as_cloud(self.model, cloud)
        total = np.zeros(len(cloud))
        for k, t in self.terms.items():
            total += self.weights[k] * t.log_likelihood(cloud, observation)
        return total

    __call__ = log_likelihood

"""Likelihood of a particle cloud given one frame (Fontmarty et al., ICIP 2008, section 3.2).

``log p(z | x) = sum_terms log p(z^t | x)``, each term summed over the cameras:

* :class:`SilhouetteTerm` (3.2.1): model surface points read in the silhouette;
* :class:`DualSilhouetteTerm` (3.2.2): silhouette samples tested against the
  model's image (:mod:`.inside`: analytic projected cones, compiled);
* :class:`KeypointTerm`: a learned detector's 2D keypoints, robust
  reprojection of the model's joints (optional cue, not in the paper).

A new cue (skin colour, motion) subclasses :class:`LikelihoodTerm`, reads its
per-frame data from ``Observation.cues[name]`` and joins with
``Likelihood(model, [..., term])``; see :mod:`.base`.

Cost and accuracy of the terms (``benchmarks/bench_likelihood.py``) are in
``docs/decisions/speed.md``.
"""

from .base import Cloud, Likelihood, LikelihoodTerm, Observation, as_cloud, sample_foreground
from .facing import FacingTerm
from .inside import DEFAULT_SHAPE, SHAPES, projected_mask, projected_shapes
from .keypoints import KeypointTerm
from .parts import PartsTerm
from .silhouette import DualSilhouetteTerm, SilhouetteTerm, dual_distance, silhouette_distance


def default_likelihood(
    model,
    n_points: int = 300,
    sigma_s1: float = 0.2,
    sigma_s2: float = 0.4,
    shape: str = DEFAULT_SHAPE,
    parts: bool = False,
    sigma_p: float = 0.05,
    facing: bool = False,
    keypoints: bool = False,
    keypoint_weight: float = 1.0,
    keypoint_scale: float = 0.05,
) -> Likelihood:
    """The paper's likelihood: silhouette + dual silhouette distances (+ 3D head/hands, facing, keypoints if asked).

    ``keypoints`` adds the learned 2D keypoints' robust reprojection term (:class:`KeypointTerm`,
    ``keypoint_weight`` its weight, ``keypoint_scale`` its scale as a fraction of the person's image size).
    """
    terms = [SilhouetteTerm(model, n_points, sigma_s1), DualSilhouetteTerm(model, sigma_s2, shape)]
    if parts:
        terms.append(PartsTerm(model, sigma_p))
    if facing:
        terms.append(FacingTerm(model))
    if keypoints:
        terms.append(KeypointTerm(model, keypoint_weight, keypoint_scale))
    return Likelihood(model, terms)


__all__ = [
    "Cloud",
    "DEFAULT_SHAPE",
    "DualSilhouetteTerm",
    "FacingTerm",
    "KeypointTerm",
    "Likelihood",
    "LikelihoodTerm",
    "Observation",
    "PartsTerm",
    "SHAPES",
    "SilhouetteTerm",
    "as_cloud",
    "default_likelihood",
    "dual_distance",
    "projected_mask",
    "projected_shapes",
    "sample_foreground",
    "silhouette_distance",
]

r"""Keypoint term: the model's joints reprojected onto a learned detector's 2D keypoints (issue 11).

Not in Fontmarty et al. (ICIP 2008), whose cues need no trained network; this
is the reprojection likelihood of multi-view keypoint fitting (e.g. SMPLify's
data term, Bogo et al., ECCV 2016, with a robust loss; Pose2Sim and
EasyMocap fit their skeletons to the same residuals), inside the particle filter.

Model
-----
Camera c gives keypoint j at pixel :math:`u_{cj}` with confidence
:math:`w_{cj}` (:class:`~ambicap.cues.keypoints2d.Keypoints2D`; views below
``min_confidence`` are left out). With :math:`\pi_c` the camera's projection,
:math:`J_j(x)` the model's keypoint j, and the scale

.. math:: s_c = \kappa \, S_c

a fraction :math:`\kappa` (``scale``, default 0.05) of the person's size
:math:`S_c` in that image (the larger side of the bounding box of its
confident keypoints, :func:`~ambicap.cues.keypoints3d.person_size_px`), the
residual is :math:`r_{cj} = \lVert \pi_c(J_j(x)) - u_{cj} \rVert / s_c` and

.. math::
   \log p(u_c \mid x) = -\lambda \sum_j w_{cj} \, \rho(r_{cj}), \qquad
   \rho(r) = \log(1 + r^2)

(the Cauchy loss: quadratic near zero, logarithmic beyond the scale, so a
keypoint one metre off costs a few nats, not thousands: one wrong keypoint
cannot outvote the others). The scale relative to the person's image makes
the term the same for a near and a far camera, and the weight
:math:`\lambda` (``weight``) sets its strength against the silhouettes.
A joint behind the camera counts as a residual of :math:`10^3` scales.

Left/right swaps. A detector often exchanges the subject's left and right in
one camera (a back view). Each camera's term is

.. math:: \max\big(\log p(u_c \mid x),\; \log p(\tilde u_c \mid x) - \delta\big),

with :math:`\tilde u_c` the detection with left and right exchanged and
:math:`\delta` (``swap_penalty``, nats; None: no such alternative): a swapped
camera then costs the true pose :math:`\delta` at most instead of pulling it
towards the mirror pose, while an unswapped one still tells left from right
by :math:`\delta`. The tracker also repairs the swaps that the other cameras
reveal before the term sees them (:func:`~ambicap.cues.keypoints3d.triangulate_keypoints`).

The camera terms are summed (cameras independent given the state), and
keypoints that the model lacks (the legs of the upper-body model) are skipped.

Per-frame data: ``observation.cues["keypoints2d"]``, per camera (rig order) a
:class:`~ambicap.cues.keypoints2d.Keypoints2D` in the observation's pixels, or
None; without it the term is 0 for every particle.
"""

from __future__ import annotations

import numpy as np

from ..body import BodyModel
from ..body.keypoints import LR_SWAP as _LR_SWAP
from .base import Cloud, LikelihoodTerm, Observation

__all__ = ["KeypointTerm", "keypoint_arrays", "LR_SWAP"]

_BEHIND = 1e3  # residual (in scales) of a joint behind the camera


#: Index permutation exchanging the subject's left and right keypoints (:data:`ambicap.body.keypoints.LR_SWAP`).
LR_SWAP = np.array(_LR_SWAP)


def keypoint_arrays(det, min_confidence: float, scale: float, floor_px: float = 10.0):
    """``(xy (17, 2), weight (17,), s (px))`` of one detection: weights 0 below ``min_confidence``.

    ``s`` is ``scale`` times the person's size in the image (module docstring).
    """
    xy = np.asarray(det.xy, float)
    conf = np.asarray(det.confidence, float)
    ok = (conf >= min_confidence) & np.isfinite(xy).all(1)
    w = np.where(ok, conf, 0.0)
    size = floor_px
    if ok.sum() >= 2:
        size = max(floor_px, float(np.ptp(xy[ok, 0])), float(np.ptp(xy[ok, 1])))
    return np.where(ok[:, None], xy, 0.0), w, scale * size


def cauchy_cost(uv: np.ndarray, depth: np.ndarray, xy: np.ndarray, w: np.ndarray, s: float) -> np.ndarray:
    """``sum_j w_j log(1 + r_j^2)`` over the last-but-one axis of ``uv`` (..., K, 2), per leading index."""
    r2 = np.sum((uv - xy) ** 2, axis=-1) / (s * s)
    r2 = np.where((depth > 0) & np.isfinite(r2), r2, _BEHIND**2)
    return np.log1p(r2) @ w


class KeypointTerm(LikelihoodTerm):
    """Robust reprojection of the model's 17 keypoints onto the detected ones (module docstring).

    Parameters
    ----------
    model : the body model.
    weight : :math:`\\lambda`, nats per unit of confidence-weighted Cauchy loss.
    scale : :math:`\\kappa`, the Cauchy scale as a fraction of the person's size in the image.
    min_confidence : detections below this confidence are left out.
    swap_penalty : :math:`\\delta`, nats, of explaining a camera by its left/right-exchanged
        detection (None: not allowed).
    """

    name = "keypoints2d"

    def __init__(
        self,
        model: BodyModel,
        weight: float = 1.0,
        scale: float = 0.05,
        min_confidence: float = 0.3,
        swap_penalty: float | None = 3.0,
    ):
        super().__init__(model)
        if not weight > 0 or not scale > 0 or not 0 <= min_confidence < 1:
            raise ValueError("KeypointTerm needs weight > 0, scale > 0 and 0 <= min_confidence < 1")
        if swap_penalty is not None and not swap_penalty >= 0:
            raise ValueError(f"swap_penalty must be non-negative or None, got {swap_penalty!r}")
        self.weight = float(weight)
        self.scale = float(scale)
        self.min_confidence = float(min_confidence)
        self.swap_penalty = None if swap_penalty is None else float(swap_penalty)
        # Keypoints the model has (the upper-body model has no legs).
        self._present = np.isfinite(model.joints(model.default_state())[0]).all(1)

    def camera_log_likelihoods(self, cloud: Cloud, observation: Observation) -> np.ndarray:
        """Per camera log-likelihood ``(C, N)`` (0 for a camera without a detection)."""
        dets = list(observation.cues.get(self.name) or [])
        n = len(cloud)
        out = np.zeros((len(observation.rig), n))
        if not dets:
            return out
        if len(dets) != len(observation.rig):
            raise ValueError(f"{len(observation.rig)} cameras but {len(dets)} keypoint detections")
        joints = cloud.pose.joints
        for c, (cam, det) in enumerate(zip(observation.rig, dets)):
            if det is None:
                continue
            xy, w, s = keypoint_arrays(det, self.min_confidence, self.scale)
            w = w * self._present
            if not w.any():
                continue
            keep = np.flatnonzero(self._present)
            uv, depth = cam.project(joints[:, keep], return_depth=True)
            ll = -self.weight * cauchy_cost(uv, depth, xy[keep], w[keep], s)
            if self.swap_penalty is not None:
                sw = LR_SWAP[keep]
                alt = -self.weight * cauchy_cost(uv, depth, xy[sw], (w * self._present[LR_SWAP])[sw], s)
                ll = np.maximum(ll, alt - self.swap_penalty)
            out[c] = ll
        return out

    def _evaluate(self, cloud: Cloud, observation: Observation) -> np.ndarray:
        return self.camera_log_likelihoods(cloud, observation).sum(0)

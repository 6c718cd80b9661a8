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

Feet. A detection may also give the back of each heel and the tip of its toes
(:data:`~ambicap.body.keypoints.FOOT_POINTS`, MediaPipe's heel and
foot-index landmarks). The model's heel and toe (:func:`foot_points`) are
those of a flat foot on the ankle, pointing where the shin's forward axis
points horizontally: the heel ``0.25 foot`` behind the ankle and ``0.5
ankle_height`` below it, the toe ``0.75 foot`` ahead and ``0.75 ankle_height``
below (the end centres of the model's foot segment, :mod:`ambicap.body.model`,
when the shin is vertical; the drawn foot is rigid on the shin). They enter
the same sum with their weight times ``feet_weight``. They say
which way the foot points, i.e. the twist of the leg, which the knee and the
ankle alone leave free (docs/decisions/learned-keypoints.md, "Feet and hips
from the learned keypoints").

Per-frame data: ``observation.cues["keypoints2d"]``, per camera (rig order) a
:class:`~ambicap.cues.keypoints2d.Keypoints2D` in the observation's pixels, or
None; without it the term is 0 for every particle.
"""

from __future__ import annotations

import numpy as np

from ..body import KEYPOINT_INDEX, BodyModel
from ..body.keypoints import FOOT_SWAP
from ..body.keypoints import LR_SWAP as _LR_SWAP
from ..body.model import FRAME_NAMES
from .base import Cloud, LikelihoodTerm, Observation

__all__ = [
    "KeypointTerm",
    "keypoint_arrays",
    "detection_arrays",
    "foot_points",
    "LR_SWAP",
    "model_points",
]

_BEHIND = 1e3  # residual (in scales) of a joint behind the camera


#: Index permutation exchanging the subject's left and right keypoints (:data:`ambicap.body.keypoints.LR_SWAP`).
LR_SWAP = np.array(_LR_SWAP)
_N = len(LR_SWAP)
#: The left/right permutation of the keypoints followed by the four foot points.
LR_SWAP_FEET = np.concatenate([LR_SWAP, _N + np.array(FOOT_SWAP)])
_SHINS = (FRAME_NAMES.index("l_shin"), FRAME_NAMES.index("r_shin"))
_ANKLE_KP = [KEYPOINT_INDEX["l_ankle"], KEYPOINT_INDEX["r_ankle"]]


def foot_points(model: BodyModel, pose) -> np.ndarray:
    """The model's :data:`~ambicap.body.keypoints.FOOT_POINTS` ``(N, 4, 3)`` (world, m) of a :class:`Pose`.

    A flat foot on the ankle: the heel ``0.25 foot`` behind the ankle and ``0.5 ankle_height`` below it, the
    toe ``0.75 foot`` ahead and ``0.75 ankle_height`` below (the ends of the model's foot segment when the shin
    is vertical), along the horizontal direction of the shin's forward axis. The drawn foot is rigid on the
    shin and tilts with it; a real foot stays flat on the floor while the shin leans over it, and a foot
    point that tilted with the shin would pull the knee straight whenever the leg bends.
    """
    d = model.dimensions
    fwd = pose.rotations[:, list(_SHINS)][..., :, 0].copy()  # (N, 2, 3): the shins' x axes
    fwd[..., 2] = 0.0
    norm = np.linalg.norm(fwd, axis=-1, keepdims=True)
    # A shin lying horizontal (forward axis straight down) gives no direction: both points under the ankle.
    fwd = np.where(norm > 1e-6, fwd / np.maximum(norm, 1e-12), 0.0)
    ankle = pose.joints[:, _ANKLE_KP]  # (N, 2, 3)
    up = np.array([0.0, 0.0, 1.0])
    heel = ankle - 0.25 * d.foot * fwd - 0.5 * d.ankle_height * up
    toe = ankle + 0.75 * d.foot * fwd - 0.75 * d.ankle_height * up
    return np.stack([heel, toe], axis=2).reshape(len(ankle), 4, 3)


def model_points(model: BodyModel, pose) -> np.ndarray:
    """The 17 keypoints followed, for the full model, by the four foot points: ``(N, 17 or 21, 3)``."""
    if model.kind != "full":
        return pose.joints
    return np.concatenate([pose.joints, foot_points(model, pose)], axis=1)


def detection_arrays(det, min_confidence: float, scale: float, present: np.ndarray, feet_weight: float):
    """``(xy (K, 2), weight (K,), s (px), swap (K,))`` of one detection, K = 17, or 21 with its feet.

    The weights are 0 below ``min_confidence`` and for points the model lacks (``present``, of the 17, or of
    the 21 for a model with feet); the foot points' are their confidences times ``feet_weight``; ``swap`` is the
    left/right permutation of the K points.
    """
    xy, w, s = keypoint_arrays(det, min_confidence, scale)
    w = w * present[:_N]
    feet = getattr(det, "feet_xy", None)
    if feet is None or len(present) == _N or not feet_weight > 0:
        return xy, w, s, LR_SWAP
    fc = np.asarray(det.feet_confidence, float)
    ok = (fc >= min_confidence) & np.isfinite(feet).all(1)
    xy = np.concatenate([xy, np.where(ok[:, None], feet, 0.0)])
    w = np.concatenate([w, np.where(ok, fc * feet_weight, 0.0)])
    return xy, w, s, LR_SWAP_FEET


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
    feet_weight : factor on the foot points' weights (0: the feet left out; module docstring).
    """

    name = "keypoints2d"

    def __init__(
        self,
        model: BodyModel,
        weight: float = 1.0,
        scale: float = 0.05,
        min_confidence: float = 0.3,
        swap_penalty: float | None = 3.0,
        feet_weight: float = 1.0,
    ):
        super().__init__(model)
        if not feet_weight >= 0:
            raise ValueError(f"feet_weight must be non-negative, got {feet_weight!r}")
        self.feet_weight = float(feet_weight)
        if not weight > 0 or not scale > 0 or not 0 <= min_confidence < 1:
            raise ValueError("KeypointTerm needs weight > 0, scale > 0 and 0 <= min_confidence < 1")
        if swap_penalty is not None and not swap_penalty >= 0:
            raise ValueError(f"swap_penalty must be non-negative or None, got {swap_penalty!r}")
        self.weight = float(weight)
        self.scale = float(scale)
        self.min_confidence = float(min_confidence)
        self.swap_penalty = None if swap_penalty is None else float(swap_penalty)
        # Points the model has (the upper-body model has no legs, nor feet).
        self._present = np.isfinite(model_points(model, model.forward(model.default_state()))[0]).all(1)

    def camera_log_likelihoods(self, cloud: Cloud, observation: Observation) -> np.ndarray:
        """Per camera log-likelihood ``(C, N)`` (0 for a camera without a detection)."""
        dets = list(observation.cues.get(self.name) or [])
        n = len(cloud)
        out = np.zeros((len(observation.rig), n))
        if not dets:
            return out
        if len(dets) != len(observation.rig):
            raise ValueError(f"{len(observation.rig)} cameras but {len(dets)} keypoint detections")
        joints = None
        for c, (cam, det) in enumerate(zip(observation.rig, dets)):
            if det is None:
                continue
            xy, w, s, perm = detection_arrays(det, self.min_confidence, self.scale, self._present, self.feet_weight)
            if not w.any():
                continue
            if joints is None or joints.shape[1] < len(w):
                joints = model_points(self.model, cloud.pose) if len(w) > _N else cloud.pose.joints
            keep = np.flatnonzero(self._present[: len(w)])
            uv, depth = cam.project(joints[:, keep], return_depth=True)
            ll = -self.weight * cauchy_cost(uv, depth, xy[keep], w[keep], s)
            if self.swap_penalty is not None:
                sw = perm[keep]
                alt = -self.weight * cauchy_cost(uv, depth, xy[sw], (w * self._present[perm])[sw], s)
                ll = np.maximum(ll, alt - self.swap_penalty)
            out[c] = ll
        return out

    def _evaluate(self, cloud: Cloud, observation: Observation) -> np.ndarray:
        return self.camera_log_likelihoods(cloud, observation).sum(0)

r"""Facing term: particles turned away from the subject's front, as the cues tell it, lose weight.

The cue front end may tell which way the subject faces (a face against
hair, the direction of walking: :mod:`ambicap.cues.facing`), as a horizontal
unit vector :math:`\phi` (world) with a confidence :math:`c`. A particle's
front is the horizontal unit vector

.. math:: f(x) = \frac{(J_{ls} - J_{rs}) \times e_z}{\lVert\cdot\rVert},

from its right to its left shoulder and world up (facing +x, the left
shoulder is on +y). The term is

.. math:: \log p(\phi \mid x) = -w \, \min(1, c / c_{full}) \, \max(0, -f(x) \cdot \phi),

zero for every particle facing within 90 degrees of :math:`\phi`, and a
penalty growing to :math:`w` nats for one facing the opposite way: it only
rules out the backwards body the silhouettes cannot tell from the right one,
and does nothing when the cue is unsure (:math:`c < c_{min}`) or absent. It
reads ``Observation.cues["facing"] = (phi (3,), c)`` or ``(phi, c, m)``: with a
margin :math:`m` in [0, 1) the penalty starts :math:`\arccos m` from the front,

.. math:: \log p(\phi \mid x) = -w \, \min(1, c / c_{full}) \, \max(0, m - f(x) \cdot \phi) / (1 + m),

still :math:`w` for a particle facing the opposite way (the tracker's start
prior, :func:`ambicap.cues.facing.facing_from_rig`, uses :math:`m = 0.5`: a
body 60-90 degrees from where the cameras are pays too).
"""

from __future__ import annotations

import numpy as np

from ..body import KEYPOINT_INDEX
from .base import Cloud, LikelihoodTerm, Observation

_UP = np.array([0.0, 0.0, 1.0])


class FacingTerm(LikelihoodTerm):
    """The facing term (module docstring); ``weight`` w in nats, confidences c_full and c_min."""

    name = "facing"

    def __init__(self, model, weight: float = 2.0, full_confidence: float = 0.1, min_confidence: float = 0.03):
        super().__init__(model)
        self.weight = float(weight)
        self.full_confidence = float(full_confidence)
        self.min_confidence = float(min_confidence)

    def front(self, cloud: Cloud) -> np.ndarray:
        """Horizontal unit front of every particle, ``(N, 3)``."""
        joints = cloud.pose.joints
        across = joints[:, KEYPOINT_INDEX["l_shoulder"]] - joints[:, KEYPOINT_INDEX["r_shoulder"]]
        front = np.cross(across, _UP)
        front[:, 2] = 0.0
        return front / np.maximum(np.linalg.norm(front, axis=1, keepdims=True), 1e-9)

    def _evaluate(self, cloud: Cloud, observation: Observation) -> np.ndarray:
        cue = observation.cues.get(self.name)
        if cue is None or cue[0] is None or not cue[1] >= self.min_confidence:
            return np.zeros(len(cloud))
        direction = np.asarray(cue[0], float)
        scale = self.weight * min(1.0, float(cue[1]) / self.full_confidence)
        margin = float(cue[2]) if len(cue) > 2 else 0.0
        return -scale * np.maximum(0.0, margin - self.front(cloud) @ direction) / (1.0 + margin)

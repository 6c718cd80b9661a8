r"""Floor term: no ankle below the floor, and a foot that supports the body rests on it.

The world's ground plane is :math:`Z = 0` (the calibration's floor; the
synthetic scenes and the shipped real sequence have it there). A foot of the
model stands flat when its ankle is :math:`h_a` (``ankle_height`` of the body
dimensions) above the floor, and a real ankle cannot go lower than that but by
the foot's tilt of a few millimetres. With :math:`z_l, z_r` the ankles'
heights of a particle, the term is

.. math::

    \log p(\text{floor} \mid x) = -\sum_{a \in \{l, r\}} \frac{\max(0, h_a - m - z_a)^2}{2 \sigma_f^2}
        - \frac{\max(0, \min(z_l, z_r) - h_a - t_s)^2}{2 \sigma_s^2},

the first part a penetration penalty (margin :math:`m`, :math:`\sigma_f`),
the second a weak support prior: the lower ankle more than :math:`t_s` above
its standing height costs little until it is :math:`\sigma_s` beyond, so a
jump (10-30 cm for a few frames) stays possible while a whole body floating
above its silhouette's feet or a leg pulled up without cause loses weight.
Both parts need no image and are the same for every camera; the silhouettes
cannot tell a body sunk 10 cm into the floor with bent knees from one standing
on it (a leg's outline changes little), which this term settles.

The independent renderer's ground truth has its ankles 5-8 cm above the floor
in support (``../shared/data/synthetic_independent``), ours ``ankle_height``
(:func:`ambicap.synth.scene.floor_lift`).
"""

from __future__ import annotations

import numpy as np

from ..body import KEYPOINT_INDEX
from .base import Cloud, LikelihoodTerm, Observation

__all__ = ["FloorTerm"]

_ANKLES = [KEYPOINT_INDEX["l_ankle"], KEYPOINT_INDEX["r_ankle"]]


class FloorTerm(LikelihoodTerm):
    """The floor term (module docstring); lengths in m.

    Parameters
    ----------
    model : the body model (full: it needs the ankles; the upper model gets a zero term).
    sigma : :math:`\\sigma_f` of the penetration penalty.
    margin : :math:`m`, how far below its standing height an ankle goes free.
    support_sigma : :math:`\\sigma_s` of the support prior (``inf``: no support prior).
    support_free : :math:`t_s`, how high the lower ankle rises free.
    floor_z : height of the floor in the world, m.
    other_sigma : the same prior on the higher ankle, with this sigma (``inf``: none).
    """

    name = "floor"

    def __init__(
        self,
        model,
        sigma: float = 0.02,
        margin: float = 0.01,
        support_sigma: float = 0.1,
        support_free: float = 0.03,
        floor_z: float = 0.0,
        other_sigma: float = np.inf,
    ):
        super().__init__(model)
        if not sigma > 0 or not support_sigma > 0:
            raise ValueError("FloorTerm: sigma and support_sigma must be positive")
        self.sigma = float(sigma)
        self.margin = float(margin)
        self.support_sigma = float(support_sigma)
        self.support_free = float(support_free)
        self.floor_z = float(floor_z)
        self.other_sigma = float(other_sigma)
        self.ankle_height = float(model.dimensions.ankle_height)

    def ankle_heights(self, cloud: Cloud) -> np.ndarray:
        """Ankles' heights above their standing height, ``(N, 2)`` (left, right), m."""
        return cloud.pose.joints[:, _ANKLES, 2] - self.floor_z - self.ankle_height

    def _evaluate(self, cloud: Cloud, observation: Observation | None) -> np.ndarray:
        if self.model.kind != "full":
            return np.zeros(len(cloud))
        above = self.ankle_heights(cloud)
        below = np.maximum(0.0, -self.margin - above)
        out = -(below**2).sum(1) / (2.0 * self.sigma**2)
        if np.isfinite(self.support_sigma):
            lift = np.maximum(0.0, above.min(1) - self.support_free)
            out -= lift**2 / (2.0 * self.support_sigma**2)
        if np.isfinite(self.other_sigma):
            raised = np.maximum(0.0, above.max(1) - self.support_free)
            out -= raised**2 / (2.0 * self.other_sigma**2)
        return out

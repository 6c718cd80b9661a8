r"""Flip test: the estimate against its front/back-reflected twin, decided over a short window (issues 9, 10).

Why
---
Silhouettes from a few cameras barely tell a body from its reflection
through its own coronal plane (front and back exchanged): the outline is the
same but for the feet, the bent knees and elbows and the chest's profile.
A particle filter whose cloud sits on the wrong one never reaches the other
by diffusion (it is a half turn of the yaw and both arms exchanged), so
without help it stays backwards until the cues force it round. The test
below puts the twin in front of the likelihood every frame and moves the
whole cloud over when the evidence has said so for long enough.

Maths
-----
*The twin.* Reflecting the body through the vertical plane that contains the
head centre and the body's left axis (the head, the part best measured, stays
where it is) maps the root rotation
:math:`R = R_z(\psi) R_y(\theta) R_x(\phi)` to
:math:`R_z(\psi + \pi) R_y(\theta) R_x(-\phi)` (a reflection S keeps a
rotation about an axis it maps to its opposite, and negates one about an
axis it keeps) and every left limb's joint angles to the right limb's
(the model's left and right conventions are mirror images), the root moving
along the front so that the head stays: the twin is a
valid body whose keypoints are the estimate's reflected, left and right
exchanged (``tests/test_flip.py`` checks this). Feet that pointed forwards
point backwards, knees bend the other way: that is what the silhouettes see.

*The decision.* With :math:`\ell(x)` the log-likelihood of the frame (all
terms, the cue facing's :class:`~ambicap.likelihood.FacingTerm` included),
the evidence of frame k is :math:`e_k = \ell(\tilde x_k) - \ell(x_k)`,
clipped to :math:`\pm e_{max}` so that one odd frame cannot decide, and
summed with a forgetting factor,

.. math:: S_k = \lambda S_{k-1} + \mathrm{clip}(e_k, -e_{max}, e_{max}),

floored at 0 (evidence for the current estimate is not banked against a
later flip). The estimate is replaced by its (refined) twin when
:math:`S_k > s_{flip}`, and S restarts at 0; after a flip the test waits
``refractory`` frames. A flip must be paid for: the threshold is several
frames of consistent evidence, the hysteresis that a real half turn (which
the dynamics follow continuously) never needs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ambicap.body import KEYPOINT_INDEX, BodyModel

__all__ = ["FlipParams", "FlipTest", "reflected_twin"]

_HEAD = KEYPOINT_INDEX["head"]
_LIMB_DOFS = (
    "shoulder_abd",
    "shoulder_flex",
    "shoulder_twist",
    "elbow",
    "hip_abd",
    "hip_flex",
    "hip_twist",
    "knee",
)


def reflected_twin(model: BodyModel, states: np.ndarray) -> np.ndarray:
    """The front/back reflections ``(N, D)`` (or ``(D,)``) of states through their heads' coronal planes.

    Yaw + pi, roll negated, left and right limb angles exchanged, the root shifted along the front so
    that the head centre stays.
    """
    x = np.asarray(states, float)
    t = x.copy()
    t[..., 3] = (x[..., 3] + 2 * np.pi) % (2 * np.pi) - np.pi
    t[..., 5] = -x[..., 5]
    idx = model.dof_index
    for part in _LIMB_DOFS:
        li, ri = idx.get(f"l_{part}"), idx.get(f"r_{part}")
        if li is not None and ri is not None:
            t[..., li], t[..., ri] = x[..., ri], x[..., li]
    # Reflected through the plane through the root, a leaning body's head would move by twice its lean;
    # through the head's plane instead (a shift along the front), the head, the best measured part, stays.
    flat = t.reshape(-1, x.shape[-1])
    flat[:, :2] += (model.joints(x.reshape(-1, x.shape[-1]))[:, _HEAD] - model.joints(flat)[:, _HEAD])[:, :2]
    return flat.reshape(x.shape)


@dataclass
class FlipParams:
    """Settings of the flip test (module docstring): decay lambda, threshold s_flip, clip e_max (nats)."""

    decay: float = 0.8
    threshold: float = 4.0
    max_evidence: float = 3.0
    refractory: int = 10
    #: Refine the twin (:mod:`ambicap.refine`) before it is scored, not only once it has won.
    refine_twin: bool = False


class FlipTest:
    """Accumulates the twin's evidence frame after frame and says when to flip."""

    def __init__(self, model: BodyModel, params: FlipParams | None = None):
        self.model = model
        self.params = params or FlipParams()
        self.reset()

    def reset(self) -> None:
        """Forget the evidence (a new track)."""
        self.total = 0.0
        self.last = 0.0
        self._wait = 0

    def update(self, evidence: float) -> bool:
        """Add a frame's ``log L(twin) - log L(estimate)``; True when the estimate must become its twin."""
        p = self.params
        self.last = float(evidence)
        if self._wait > 0:
            self._wait -= 1
            return False
        e = float(np.clip(evidence, -p.max_evidence, p.max_evidence)) if np.isfinite(evidence) else 0.0
        self.total = max(0.0, p.decay * self.total + e)
        if self.total > p.threshold:
            self.total = 0.0
            self._wait = p.refractory
            return True
        return False

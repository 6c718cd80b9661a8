r"""Flip test: the estimate against its front/back twin, decided over a short window (issues 9, 10).

Why
---
Silhouettes from a few cameras barely tell a body from the same body turned
round with its limbs relabelled (the outline is the same but for the feet,
the bent knees and elbows and the chest's profile). A particle filter whose
cloud sits on the wrong one never reaches the other by diffusion (it is a
half turn of the yaw and both arms exchanged), so without help it stays
backwards until the cues force it round. The test puts the twin in front of
the likelihood every frame and moves the whole cloud over when the evidence
has said so for long enough.

Maths
-----
*The twin.* The torso turned by pi about its own axis,
:math:`R \mapsto R\,R_z(\pi)`, which for
:math:`R = R_z(\psi) R_y(\theta) R_x(\phi)` is
:math:`R_z(\psi + \pi) R_y(-\theta) R_x(-\phi)` (:math:`R_z(\pi)` negates the
body's x and y), the root kept: the torso, head, shoulders and hips occupy
the same places, left and right exchanged. Each limb of the twin takes the
other side's angles with flexion and twist negated and the elbow or knee
kept: its upper segment (shoulder to elbow, hip to knee) is where the
estimate's was, and its lower one bends the way a joint bends, which is the
estimate's bend mirrored front to back (``tests/test_flip.py`` checks both).
The exact world-preserving relabelling would need an elbow or knee bent
backwards; that it cannot exist is the anatomical evidence the silhouettes
may see. Clipped to the joint limits.

*The decision.* With :math:`\ell(x)` the log-likelihood of the frame (all
terms, the cue facing's :class:`~ambicap.likelihood.FacingTerm` included),
the evidence of frame k is :math:`e_k = \tilde\ell(\tilde x_k) - \ell(x_k)`,
where :math:`\tilde\ell` scores the head/hands hypotheses with their hands
exchanged: the labels of the hand tracks follow the body when it flips
(:class:`ambicap.Pipeline` exchanges them). It is clipped to
:math:`\pm e_{max}` so that one odd frame cannot decide, and summed with a
forgetting factor,

.. math:: S_k = \max(0, \lambda S_{k-1} + \mathrm{clip}(e_k, -e_{max}, e_{max})),

floored at 0 (evidence for the current estimate is not banked against a
later flip). The estimate is replaced by its (refined) twin when
:math:`S_k > s_{flip}`, the cloud by its particles' twins, and S restarts at
0; after a flip the test waits ``refractory`` frames. A flip must be paid
for: the threshold is several frames of consistent evidence, which a real
half turn (followed continuously by the dynamics) never needs.

Measured (``docs/decisions/cues.md``, "Front and back"): on our scenes the
silhouettes hardly ever prefer the twin, so the test flips on the facing cue
alone, and where that cue is wrong (the independent renderer's pointing
subject, whose hair the skin model takes for skin) it turned a right body
round. It is therefore off by default (``TrackerConfig.flip``).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from ambicap.body import BodyModel

__all__ = ["FlipParams", "FlipTest", "turned_twin", "swap_hand_labels", "swapped_observation"]

#: limb angle -> its sign in the twin (the left limb takes the right one's angle times it)
_LIMB_DOFS = {
    "shoulder_abd": 1.0,
    "shoulder_flex": -1.0,
    "shoulder_twist": -1.0,
    "elbow": 1.0,
    "hip_abd": 1.0,
    "hip_flex": -1.0,
    "hip_twist": -1.0,
    "knee": 1.0,
}


def turned_twin(model: BodyModel, states: np.ndarray) -> np.ndarray:
    """The front/back twins ``(N, D)`` (or ``(D,)``) of states: the torso turned on its own axis, limbs relabelled.

    Yaw + pi, pitch and roll negated, the left limbs taking the right limbs' angles with flexion and
    twist negated, elbows and knees kept, clipped to the joint limits (module docstring).
    """
    x = np.asarray(states, float)
    t = x.copy()
    t[..., 3] = (x[..., 3] + 2 * np.pi) % (2 * np.pi) - np.pi
    t[..., 4] = -x[..., 4]
    t[..., 5] = -x[..., 5]
    idx = model.dof_index
    for part, sign in _LIMB_DOFS.items():
        li, ri = idx.get(f"l_{part}"), idx.get(f"r_{part}")
        if li is not None and ri is not None:
            t[..., li], t[..., ri] = sign * x[..., ri], sign * x[..., li]
    return model.clip(t)


def swap_hand_labels(hypotheses) -> list:
    """The head/hands hypotheses with their left and right hands exchanged (``head``, ``l_hand``, ``r_hand``)."""
    return [SimpleNamespace(head=h.head, l_hand=h.r_hand, r_hand=h.l_hand) for h in hypotheses]


def swapped_observation(observation):
    """A shallow copy of an :class:`~ambicap.likelihood.Observation` whose parts hypotheses have their hands
    exchanged: the twin is scored with the hand labels it would take (the labels follow the body's facing)."""
    out = copy.copy(observation)
    out.cues = {**observation.cues, "parts": swap_hand_labels(observation.cues.get("parts") or [])}
    return out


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

r"""3D head and hands distance: the skin blobs as a measurement, not only as a proposal.

In Fontmarty et al. (ICIP 2008) the triangulated skin blobs drive the
importance function (section 3.1) but do not enter :math:`p(z \mid x)`,
which is silhouettes only; section 3.2 mentions a "skin colour distance" cue
that the paper does not describe. Silhouettes cannot tell where a hand is
when the arm is seen against the torso, so importance weights
:math:`p(z \mid x) p(x \mid x_{k-1}) / q` give the IK draws no credit for
putting the hands on the blobs. This term adds that evidence.

Model
-----
A labelled hypothesis h gives 3D positions :math:`b_{h,j}` of some parts
j in {head, l_hand, r_hand} (missing parts are skipped). Each observed part
is either right, with a Gaussian error of standard deviation
:math:`\sigma_p`, or an outlier (a mislabelled or ghost blob) with
probability :math:`\epsilon`, uniform over a volume of about one cubic metre
around the body:

.. math::
   p(b \mid x) = \prod_j \left[ \epsilon + (1-\epsilon)\,
       \exp\!\left(-\frac{\lVert k_j(x) - b_j \rVert^2}{2\sigma_p^2}\right) \right],

where :math:`k_j(x)` is the model keypoint (head centre, hand centres).
The Gaussian's normaliser is left out on purpose so that a perfect match
scores 0 nats like the silhouette terms, and a hopeless part costs at most
:math:`-\log\epsilon` (3 nats at the default 0.05): one wrong blob cannot
outvote the silhouettes. Several hypotheses (e.g. both left/right
assignments) are combined by a maximum over hypotheses, a robust stand-in for
their unknown mixture weights.

Missing parts. A part that a hypothesis leaves unassigned while another
hypothesis of the same frame observes it scores :math:`\log\epsilon`, as a
hopeless part would: the blob is there, and that hypothesis calls it an
outlier. Scoring it 0 instead (the earlier rule) made the maximum favour the
hypotheses that explain the least: the labeller emits "head + right hand",
"right hand only", "head only" ... side by side, and a particle with its head
or a hand anywhere then scored as well as one that matched every blob.
Measured with ``benchmarks/eval_accuracy.py``: see ``docs/decisions/cues.md``. A part that no
hypothesis observes adds the same constant to every particle (no information).

Hands as labelled. The hands are scored with the labeller's labels, which
can be exchanged (a coin toss until the facing cue decides, and its tracks
keep a wrong first toss); scoring them without labels (each hand against
the nearer model hand) was measured worse where the labels are right, see
``docs/decisions/removed.md``.

Per-frame data: ``observation.cues["parts"]``, a sequence of objects with
``head``, ``l_hand``, ``r_hand`` attributes ((3,) or None); without it the
term is 0 for every particle.
"""

from __future__ import annotations

import numpy as np

from ..body import KEYPOINT_INDEX, BodyModel
from .base import Cloud, LikelihoodTerm, Observation

PARTS = ("head", "l_hand", "r_hand")


class PartsTerm(LikelihoodTerm):
    """Robust distance between the model's head/hands and the detected 3D blobs.

    Parameters
    ----------
    model : the body model.
    sigma : standard deviation of a correct detection, m (default 5 cm:
        triangulation error of a blob centre plus the offset between the skin
        blob's centre and the model's part centre).
    outlier : probability that a part is mislabelled or a ghost.
    max_hypotheses : at most this many hypotheses are considered.
    """

    name = "parts"

    def __init__(
        self,
        model: BodyModel,
        sigma: float = 0.05,
        outlier: float = 0.05,
        max_hypotheses: int = 4,
    ):
        super().__init__(model)
        if sigma <= 0 or not 0 < outlier < 1:
            raise ValueError("need sigma > 0 and 0 < outlier < 1")
        self.sigma = float(sigma)
        self.outlier = float(outlier)
        self.max_hypotheses = int(max_hypotheses)
        self._index = np.array([KEYPOINT_INDEX[p] for p in PARTS])

    def _evaluate(self, cloud: Cloud, observation: Observation) -> np.ndarray:
        hyps = list(observation.cues.get(self.name) or [])[: self.max_hypotheses]
        n = len(cloud)
        if not hyps:
            return np.zeros(n)
        model_parts = cloud.pose.joints[:, self._index]  # (N, 3, 3)
        best = np.full(n, -np.inf)
        log_eps = np.log(self.outlier)
        seen = [any(getattr(h, name, None) is not None for h in hyps) for name in PARTS]

        def ell(d2):  # robust log-score of squared distances
            return np.logaddexp(log_eps, np.log1p(-self.outlier) - d2 / (2 * self.sigma**2))

        for h in hyps:
            total = np.zeros(n)
            for j, name in enumerate(PARTS):
                b = getattr(h, name, None)
                if b is None:
                    if seen[j]:
                        total += log_eps
                    continue
                total += ell(np.sum((model_parts[:, j] - np.asarray(b, float)) ** 2, axis=-1))
            best = np.maximum(best, total)
        return best

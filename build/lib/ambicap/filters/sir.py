r"""SIR / CONDENSATION (Isard and Blake, IJCV 1998; Gordon, Salmond and Smith, IEE-F 1993).

The bootstrap filter: the proposal is the dynamics, so the weight is the
likelihood alone,

.. math::
   A^{(i)} \sim \mathcal M(W_{k-1}^{(1:N)}), \qquad
   x_k^{(i)} \sim p(x_k \mid x_{k-1}^{(A^{(i)})}) = \mathcal N(x_{k-1}^{(A^{(i)})}, \Delta), \qquad
   w_k^{(i)} \propto p(z_k \mid x_k^{(i)}) .

CONDENSATION resamples at every frame, which is the default here
(``resample_threshold = 1``: resample unless the weights are exactly
uniform); a lower threshold gives adaptive resampling, with the weights then
multiplied by the previous ones. Without a previous cloud the first frame
samples the prior :math:`\mathcal N(x_0, \Delta)`. One likelihood evaluation
per particle and frame. The IK candidates of the evidence are ignored.
"""

from __future__ import annotations

import numpy as np

from .base import Estimate, FrameEvidence, ParticleFilter
from .resampling import ess, exp_and_normalise, resample

__all__ = ["SIRFilter"]


class SIRFilter(ParticleFilter):
    """Sampling-importance-resampling with the random-walk dynamics as proposal."""

    evals_per_particle = 1
    name = "sir"

    def __init__(
        self,
        model,
        dynamics=None,
        n_particles: int = 400,
        seed=None,
        *,
        resample_threshold: float = 1.0,
        prior_mean=None,
        prior_var=None,
        resampling: str = "systematic",
        initial_state=None,
    ):
        self.resample_threshold = float(resample_threshold)
        super().__init__(model, dynamics, n_particles, seed, prior_mean, prior_var, resampling, initial_state)

    def step(self, evidence: FrameEvidence) -> Estimate:
        self._begin()
        N = self.n_particles
        prev = self._previous()
        first = prev is None
        if prev is None:
            x = self.prior.sample(N, self.rng)
            lw_prev = np.zeros(N)
            resampled = False
        else:
            W = exp_and_normalise(prev[1])
            resampled = ess(W) < self.resample_threshold * N * (1 - 1e-12)
            if resampled:
                A = resample(W, N, self.rng, self.resampling)
                x_anc, lw_prev = prev[0][A], np.zeros(N)
            else:
                x_anc, lw_prev = prev
            x = self.dynamics.sample(x_anc, self.rng)
        ll = self._loglik(evidence, x)
        lw = lw_prev + ll
        if not np.any(np.isfinite(lw)):
            lw = np.zeros(N)
        return self._estimate(x, lw, ll, reinitialised=first, resampled=resampled)

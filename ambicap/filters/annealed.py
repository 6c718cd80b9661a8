r"""The annealed particle filter (Deutscher, Blake and Reid, CVPR 2000; Deutscher and Reid, IJCV 2005).

Each frame runs M layers of simulated annealing on the likelihood. Starting
from the previous cloud, resampled and propagated by the dynamics, layer
:math:`m = 1, \dots, M`

1. evaluates :math:`\ell^{(i)} = \log p(z_k \mid x^{(i)})` (N evaluations);
2. chooses the exponent :math:`\beta_m` so that the weights
   :math:`w^{(i)} \propto p(z_k \mid x^{(i)})^{\beta_m}` have the target
   *survival rate* :math:`\mathrm{ESS}/N = \alpha` (Deutscher and Reid 2005,
   section 4.1: :math:`\alpha = 0.5`), found by bisection on
   :math:`\log\beta`, since the ESS decreases with :math:`\beta`;
3. unless it is the last layer, resamples and diffuses every particle with
   :math:`\mathcal N(0, P_m)`, clipped to the joint limits.

The last layer's weighted cloud is the output (and next frame's start).

Choices
-------
* **Diffusion.** ``diffusion="dynamics"`` (default):
  :math:`P_m = \mathrm{shrink}^m\,\Delta` with ``shrink = 0.5``, starting from
  the dynamics covariance :math:`\Delta` (the first propagation *is* the
  dynamics), as in the 2000 paper's fixed schedule. ``diffusion="particles"``:
  :math:`P_m = \mathrm{shrink}^m` times the weighted covariance of the cloud
  just before resampling (Deutscher and Reid 2005 make the diffusion
  proportional to the particle covariance), with the variance floor of
  :mod:`ambicap.filters.qmc`.
* **Exponent range.** :math:`\beta_m \in [10^{-12}, \beta_{\max}]`,
  ``beta_max = 1e6``. When the likelihood is flat (blank images), every
  :math:`\beta` keeps all particles alive and :math:`\beta_m = \beta_{\max}`
  is returned with survival 1; the exponents are not forced to increase from
  layer to layer (with the target-survival rule they do in practice).
* The IK candidates of the evidence are ignored (the APF has no importance
  function); the first frame without a previous cloud samples the prior.
"""

from __future__ import annotations

import numpy as np

from . import qmc
from .base import Estimate, FrameEvidence, ParticleFilter, weighted_cov, weighted_mean
from .resampling import exp_and_normalise, resample

__all__ = ["AnnealedFilter", "survival_exponent"]


def _survival(beta: float, ll: np.ndarray) -> float:
    lw = beta * ll
    m = np.max(lw)
    w = np.exp(lw - m)
    return float(np.sum(w) ** 2 / np.sum(w * w) / ll.size)


def survival_exponent(
    ll: np.ndarray, target: float = 0.5, beta_min: float = 1e-12, beta_max: float = 1e6, iters: int = 60
) -> tuple[float, float]:
    """Exponent ``beta`` with ``ESS(exp(beta ll)) / N == target``, by bisection on ``log beta``.

    Returns ``(beta, survival)``. Particles with ``ll = -inf`` have zero weight
    for every ``beta > 0``; if no finite exponent in range reaches the target,
    the bound nearest to it is returned.
    """
    ll = np.asarray(ll, float)
    finite = np.isfinite(ll)
    if not np.any(finite):
        return beta_max, 0.0
    llf = np.where(finite, ll - np.max(ll[finite]), -np.inf)
    if _survival(beta_max, llf) >= target:
        return beta_max, _survival(beta_max, llf)
    if _survival(beta_min, llf) <= target:
        return beta_min, _survival(beta_min, llf)
    lo, hi = np.log(beta_min), np.log(beta_max)
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        if _survival(np.exp(mid), llf) > target:
            lo = mid
        else:
            hi = mid
    beta = float(np.exp(0.5 * (lo + hi)))
    return beta, _survival(beta, llf)


class AnnealedFilter(ParticleFilter):
    """Annealed particle filter with adaptive exponents (target survival rate)."""

    name = "annealed"

    def __init__(
        self,
        model,
        dynamics=None,
        n_particles: int = 400,
        seed=None,
        *,
        n_layers: int = 5,
        survival: float = 0.5,
        shrink: float = 0.5,
        diffusion: str = "dynamics",
        beta_max: float = 1e6,
        floor=None,
        prior_mean=None,
        prior_var=None,
        resampling: str = "systematic",
        initial_state=None,
    ):
        if n_layers < 1:
            raise ValueError("n_layers must be >= 1")
        if not 0 < survival < 1:
            raise ValueError("survival must be in (0, 1)")
        if diffusion not in ("dynamics", "particles"):
            raise ValueError("diffusion must be 'dynamics' or 'particles'")
        self.n_layers = int(n_layers)
        self.evals_per_particle = self.n_layers
        self.survival, self.shrink, self.diffusion = float(survival), float(shrink), diffusion
        self.beta_max = float(beta_max)
        super().__init__(model, dynamics, n_particles, seed, prior_mean, prior_var, resampling, initial_state)
        self.floor = qmc.variance_floor(model.is_translation) if floor is None else np.asarray(floor, float)

    def step(self, evidence: FrameEvidence) -> Estimate:
        self._begin()
        N = self.n_particles
        prev = self._previous()
        first = prev is None
        if prev is None:
            x = self.prior.sample(N, self.rng)
        else:
            A = resample(exp_and_normalise(prev[1]), N, self.rng, self.resampling)
            x = self.dynamics.sample(prev[0][A], self.rng)
        betas, survivals = [], []
        for m in range(1, self.n_layers + 1):
            ll = self._loglik(evidence, x)
            beta, surv = survival_exponent(ll, self.survival, beta_max=self.beta_max)
            betas.append(beta)
            survivals.append(surv)
            lw = beta * ll
            if not np.any(np.isfinite(lw)):
                lw = np.zeros(N)
            if m == self.n_layers:
                break
            W = exp_and_normalise(lw)
            if self.diffusion == "dynamics":
                A = resample(W, N, self.rng, self.resampling)
                x = self.dynamics.sample(x[A], self.rng, var=self.shrink**m * self.dynamics.cov_diag)
            else:
                mu = weighted_mean(x, W, self.circular)
                L, _ = qmc.regularised_cholesky(weighted_cov(x, W, mu, self.circular), self.floor)
                A = resample(W, N, self.rng, self.resampling)
                z = self.rng.standard_normal((N, self.model.n_dof))
                x = self.dynamics.clip(x[A] + np.sqrt(self.shrink**m) * z @ L.T)
        return self._estimate(x, lw, ll, reinitialised=first, betas=np.array(betas), survival=np.array(survivals))

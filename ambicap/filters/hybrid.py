r"""The hybrid two-layer particle filter of Fontmarty, Lerasle and Danès (ICIP 2008, Table 1).

Given the weighted cloud :math:`\{x_{k-1}^{(i)}, w_{k-1}^{(i)}\}_{i=1}^N`, one
frame is

**Layer 1, importance sampling** (section 3.1, :mod:`.layer1`, the whole of
:class:`~ambicap.filters.icondensation.ICondensationFilter`): N draws of the
mixture of the dynamics, the IK candidates :math:`x^D_j` and the prior,

.. math::
   q(x \mid x_{k-1}^{(i)}, z_k) = a\, \mathcal N(x; x_{k-1}^{(i)}, \Delta)
       + b\, \frac{1}{K} \sum_{j=1}^{K} \mathcal N(x; x^D_j, \Delta)
       + c\, \mathcal N(x; x_0, \Delta),
   \qquad
   w_1^{(i)} \propto w_{k-1}^{(i)}\,
       \frac{p(z_k \mid x^{(i)})\, p(x^{(i)} \mid x_{k-1}^{(i)})}{q(x^{(i)} \mid x_{k-1}^{(i)}, z_k)} ;

the cloud's weighted mean and covariance give :math:`(\mu_k, \Sigma_k)`.

**Layer 2, covariance-scaled QMC sampling** (after Sminchisescu and Triggs,
CVPR 2001; :mod:`.layer2`): M draws around layer 1's cloud, either Table 1's
:math:`x^{(j)} \sim_{QMC} \mathcal N(\mu_k, \lambda \Sigma_k)` weighted by
:math:`p(z_k \mid x)\, \hat p(x \mid z_{1:k-1}) / \mathcal N(x; \mu_k, \lambda\Sigma_k)`
(``layer2_proposal="global"``), or, by default (``"local"``), a QMC move of
M layer-1 particles by :math:`\mathcal N(0, \lambda\Sigma_k)` with SMC-sampler
weights.

Table 1 outputs layer 2's cloud; by default the two layers' clouds are
pooled into one of N + M particles (``pool_layers``). Table 1 as printed is
``layer2_proposal="global", pool_layers=False, fit_min_ess=0``. The default
layer 2 is the best found with ``benchmarks/compare_filters.py``, but it
does not beat the importance layer alone at equal budget, nor at equal time
(``benchmarks/filters_equal_time.py``; ``docs/decisions/filters.md``), which
is why the tracker's default filter is ICONDENSATION.

Choices where the paper is silent or loose (layer 1's are in :mod:`.layer1`)
---------------------------------------------------------------------------
* **Predictive density in layer 2.** A layer-2 draw has no ancestor, so
  :math:`p(x \mid x_{k-1})` is the predictive mixture over the previous
  weighted cloud,
  :math:`\hat p(x \mid z_{1:k-1}) = \sum_j W_{k-1}^{(j)} \mathcal N(x; x_{k-1}^{(j)}, \Delta)`,
  evaluated for all draws in O(M N D) by one GEMM
  (:meth:`~ambicap.filters.dynamics.RandomWalk.logpdf_mixture`, the largest
  item of the filter's own cost a step).
* **Re-initialisation.** When layer 1 forgets the past (:mod:`.layer1`), the
  IK/prior mixture :math:`q'` is the prior of the frame in layer 2 as well:
  :math:`\hat p` becomes :math:`q'`.
* **Degeneracy.** The layer-2 weights of Table 1 in 14-22 D with N = 400 are
  degenerate (the ESS of a :math:`\lambda = 3` Gaussian proposal against a
  Gaussian target falls like :math:`(\lambda^2/(2\lambda - 1))^{-D/2}`), which
  is why layer 1 resamples its ancestors first, why :math:`\Sigma_k` is fitted
  with tempered weights (``fit_min_ess``), and why the layers are pooled: in
  14-22 D the best of N draws of :math:`\mathcal N(\mu, \lambda\Sigma)` is
  often worse than the best layer-1 particle; keeping both never loses what
  layer 1 found, for no extra likelihood evaluation.
* ``lam = 3`` (the paper gives 2 to 5).
"""

from __future__ import annotations

import numpy as np

from . import layer1, layer2, qmc
from .base import Estimate, FrameEvidence
from .icondensation import ICondensationFilter

__all__ = ["HybridFilter"]

_PROPOSALS = ("global", "local")


class HybridFilter(ICondensationFilter):
    r"""Fontmarty et al.'s two-layer filter: :class:`~ambicap.filters.icondensation.ICondensationFilter`, then layer 2.

    Parameters (besides those of :class:`~ambicap.filters.icondensation.ICondensationFilter`, layer 1's,
    passed on as keywords; the defaults are :class:`~ambicap.tracker.TrackerConfig`'s)
    ----------
    lam : covariance scaling :math:`\lambda` of layer 2.
    fit_min_ess : minimum ESS of the tempered weights used for :math:`\Sigma_k` and the move's parents
        (0: Table 1 as is).
    pool_layers : output both layers' particles as one weighted cloud of N + M (False: layer 2 alone,
        as Table 1).
    layer2_proposal : ``"local"`` (default: QMC moves of resampled layer-1 particles) or ``"global"``
        (Table 1: :math:`\mathcal N(\mu, \lambda\Sigma)`).
    n_layer2 : layer-2 draws M (default N).
    """

    evals_per_particle = 2
    name = "hybrid"

    def __init__(
        self,
        model,
        dynamics=None,
        n_particles: int = 400,
        seed=None,
        *,
        lam: float = 3.0,
        fit_min_ess: float = 10.0,
        pool_layers: bool = True,
        layer2_proposal: str = "local",
        n_layer2: int | None = None,
        **layer1_options,
    ):
        if lam <= 0:
            raise ValueError("lam must be positive")
        if layer2_proposal not in _PROPOSALS:
            raise ValueError(f"layer2_proposal must be 'global' or 'local', not {layer2_proposal!r}")
        if n_layer2 is not None and int(n_layer2) < 1:
            raise ValueError(
                f"n_layer2 must be at least 1 (ICONDENSATION is the filter without layer 2), not {n_layer2}"
            )
        self.lam = float(lam)
        self.fit_min_ess = float(fit_min_ess)
        self.pool_layers = bool(pool_layers)
        self.layer2_proposal = layer2_proposal
        self.n_layer2 = None if n_layer2 is None else int(n_layer2)
        super().__init__(model, dynamics, n_particles, seed, **layer1_options)
        self.floor = qmc.variance_floor(model.is_translation)

    def step(self, evidence: FrameEvidence) -> Estimate:
        self._begin()
        cand, prev, l1 = self._layer1(evidence)
        M = self.n_particles if self.n_layer2 is None else self.n_layer2
        mu, sigma, tau = layer2.gaussian_fit(l1.x, l1.lw, self.circular, self.fit_min_ess)
        info = {**self._info(cand, l1), "mu": mu, "sigma": sigma, "fit_temperature": tau}
        self.reference = layer1.update_reference(self.reference, l1, prev.has_past)
        x2, lw2, ll2 = self._layer2(evidence, cand, prev, l1, mu, sigma, M)
        info["layer2_draws"] = M
        if not self.pool_layers:
            return self._estimate(x2, lw2, ll2, reinitialised=l1.reinit, **info)
        lw2 = layer2.pooled_log_weights(lw2, l1.reinit, self.n_particles, self.layer2_proposal)
        return self._estimate(
            np.concatenate([l1.x, x2]),
            np.concatenate([l1.lw, lw2]),
            np.concatenate([l1.ll, ll2]),
            reinitialised=l1.reinit,
            **info,
        )

    def _layer2(self, evidence, cand, prev: layer1.Ancestors, l1: layer1.Layer1, mu, sigma, M: int):
        """Layer-2 draws ``(M, D)``, their log-weights ``(M,)`` (before pooling) and log-likelihoods ``(M,)``."""
        L = layer2.scaled_cholesky(sigma, self.lam, self.floor)
        shares = (0.0, *l1.proportions[1:])

        def log_prior(x):
            if l1.reinit:  # same target as layer 1, p(z|x) q'(x): the IK/prior mixture is the prior
                return layer1.log_density(x, None, cand, shares, self.dynamics, self.prior)
            return self.dynamics.logpdf_mixture(x, prev.x, prev.lw)

        if self.layer2_proposal == "global":
            x2, log_prop = layer2.global_draws(self.rng, mu, L, M, self.dynamics)
            ll2 = self._loglik(evidence, x2)
            return x2, layer2.table1_log_weights(ll2, log_prior(x2), log_prop), ll2
        Wp, _ = layer2.tempered(l1.lw, self.fit_min_ess)
        x2, A = layer2.move_draws(self.rng, l1.x, Wp, L, M, self.dynamics)
        ll2 = self._loglik(evidence, x2)
        lw2 = layer2.move_log_weights(l1.lw, l1.ll, log_prior(l1.x[A]), Wp, A, ll2, log_prior(x2))
        return x2, lw2, ll2

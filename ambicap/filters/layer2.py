r"""Layer 2 of the hybrid filter: covariance-scaled QMC sampling around layer 1's cloud.

Fontmarty, Lerasle and Danès (ICIP 2008, Table 1), after Sminchisescu and
Triggs (covariance scaled sampling, CVPR 2001). Layer 1 (:mod:`.layer1`)
leaves a weighted cloud :math:`\{x_1^{(i)}, w_1^{(i)}\}`; its weighted mean
and covariance give :math:`(\mu_k, \Sigma_k)` (:func:`gaussian_fit`).

**Table 1** (``layer2_proposal="global"``, :func:`global_draws`): all M
particles are redrawn, :math:`x^{(j)} \sim_{QMC} \mathcal N(\mu_k, \lambda \Sigma_k)`,
and weighted by

.. math::
   w_2^{(j)} \propto \frac{p(z_k \mid x^{(j)})\, \hat p(x^{(j)} \mid z_{1:k-1})}
                          {\mathcal N(x^{(j)}; \mu_k, \lambda\Sigma_k)}

(:func:`table1_log_weights`), :math:`\hat p` the predictive density of the
previous cloud (:meth:`~ambicap.filters.dynamics.RandomWalk.logpdf_mixture`).

**The default, a covariance-scaled QMC move** (``layer2_proposal="local"``,
:func:`move_draws`). M parents :math:`a_j` are resampled systematically from
the layer-1 weights, tempered like the covariance fit (:func:`tempered`), and
each is moved by a scrambled-Sobol draw of :math:`\mathcal N(0, \lambda\Sigma_k)`:
the same covariance-scaled exploration along the poorly observed directions
of the layer-1 cloud, but mean-shifted onto the good particles instead of
centred on :math:`\mu_k`. The weights are those of an SMC-sampler move (Del
Moral, Doucet and Jasra, JRSS B 2006) whose backward kernel is the symmetric
forward kernel itself (:func:`move_log_weights`):

.. math::
   w_2^{(j)} = \frac{w_1^{(a_j)}}{M\, \tilde W^{(a_j)}}\,
       \frac{\pi(x_2^{(j)})}{\pi(x_1^{(a_j)})}, \qquad
   \pi(x) = p(z_k \mid x)\, \hat p(x \mid z_{1:k-1}),

(:math:`\tilde W` the tempered resampling weights). They are exact importance
weights on the extended space (parent, child), on layer 1's scale, so the
pooled cloud of N + M particles targets the same posterior. Only a *ratio*
of the predictive at two nearby points enters, not the predictive against a
broad Gaussian, so the weights stay ruled by the likelihood.

Choices
-------
* **Gaussian fit from a degenerate cloud.** With a sharp likelihood the
  layer-1 ESS is often 1 or 2, and the weighted covariance then describes one
  particle, not the posterior. :math:`\mu_k` is the weighted mean as in
  Table 1, but :math:`\Sigma_k` is computed (around :math:`\mu_k`) with
  tempered weights :math:`W^\tau`, :math:`\tau \le 1` the largest exponent
  giving an ESS of at least ``fit_min_ess`` (bisection,
  :func:`~ambicap.filters.annealed.survival_exponent`); ``fit_min_ess = 0`` is
  Table 1 as printed.
* **Floor.** :math:`\Sigma_k` gets the per-DOF floor of
  :func:`~ambicap.filters.qmc.variance_floor` (2 mm, 0.005 rad) before the
  scaling by :math:`\lambda` (:func:`scaled_cholesky`). Draws are clipped to
  the joint limits (density treated as unclipped, see :mod:`.dynamics`).
* **Pooling the layers** (:func:`pooled_log_weights`). Layer 1's weights, with
  ancestor weights summing to one, and Table 1's layer-2 weights divided by M
  are both unbiased for the same normalising constant
  :math:`p(z_k \mid z_{1:k-1})`, so the two weighted clouds together are one
  importance sample of N + M particles of the same posterior (the move's
  weights are on layer 1's scale already).
"""

from __future__ import annotations

import numpy as np

from . import qmc
from .annealed import survival_exponent
from .base import weighted_cov, weighted_mean
from .dynamics import RandomWalk
from .resampling import ess, exp_and_normalise, resample

__all__ = [
    "gaussian_fit",
    "global_draws",
    "move_draws",
    "move_log_weights",
    "pooled_log_weights",
    "scaled_cholesky",
    "table1_log_weights",
    "tempered",
]


def tempered(lw: np.ndarray, min_ess: float) -> tuple[np.ndarray, float]:
    """Weights :math:`W^\\tau` ``(N,)`` of log-weights ``lw`` tempered to an ESS of at least ``min_ess``, and tau.

    ``tau = 1`` (the weights as they are) when their ESS is already that high or ``min_ess <= 0``.
    """
    W = exp_and_normalise(lw)
    N = len(lw)
    if min_ess > 0 and ess(W) < min(min_ess, N):
        tau, _ = survival_exponent(lw, min(min_ess, N) / N, beta_max=1.0)
        if tau != 1.0:
            return exp_and_normalise(tau * lw), tau
        return W, tau
    return W, 1.0


def gaussian_fit(
    x: np.ndarray, lw: np.ndarray, circular: np.ndarray, fit_min_ess: float
) -> tuple[np.ndarray, np.ndarray, float]:
    """:math:`\\mu_k` ``(D,)`` and :math:`\\Sigma_k` ``(D, D)`` of the cloud ``x`` (N, D), and the fit's tau."""
    mu = weighted_mean(x, exp_and_normalise(lw), circular)
    W, tau = tempered(lw, fit_min_ess)
    return mu, weighted_cov(x, W, mu, circular), tau


def scaled_cholesky(sigma: np.ndarray, lam: float, floor: np.ndarray) -> np.ndarray:
    """Lower Cholesky factor ``(D, D)`` of :math:`\\lambda (\\Sigma + \\mathrm{diag}(floor))`."""
    L, _ = qmc.regularised_cholesky(sigma, floor)
    return np.sqrt(lam) * L


def global_draws(
    rng: np.random.Generator, mu: np.ndarray, L: np.ndarray, m: int, dynamics: RandomWalk
) -> tuple[np.ndarray, np.ndarray]:
    """Table 1's ``m`` QMC draws ``(m, D)`` of :math:`\\mathcal N(\\mu, LL^T)`, clipped, and their log-pdf ``(m,)``."""
    x = dynamics.clip(qmc.sample_gaussian(mu, L, m, rng, "sobol"))
    return x, qmc.gaussian_logpdf(x, mu, L, dynamics.circular)


def move_draws(
    rng: np.random.Generator, x1: np.ndarray, Wp: np.ndarray, L: np.ndarray, m: int, dynamics: RandomWalk
) -> tuple[np.ndarray, np.ndarray]:
    """The move's ``m`` draws ``(m, D)``: parents resampled from ``Wp`` (N,), each moved by a QMC draw of
    :math:`\\mathcal N(0, LL^T)`, clipped; and the parents' indices ``(m,)``."""
    A = resample(Wp, m, rng, "systematic")
    A = A[rng.permutation(m)]  # decouple parents from the Sobol point order
    step = qmc.sample_gaussian(np.zeros(x1.shape[1]), L, m, rng, "sobol")
    return dynamics.clip(x1[A] + step), A


def table1_log_weights(ll2: np.ndarray, log_prior2: np.ndarray, log_prop: np.ndarray) -> np.ndarray:
    """Table 1's layer-2 log-weights ``(M,)``: log-likelihood + log-predictive - log-proposal."""
    lw2 = ll2 + log_prior2 - log_prop
    if not np.any(np.isfinite(lw2)):
        lw2 = np.zeros(len(lw2))
    return lw2


def move_log_weights(
    lw1: np.ndarray,
    ll1: np.ndarray,
    lp1: np.ndarray,
    Wp: np.ndarray,
    A: np.ndarray,
    ll2: np.ndarray,
    lp2: np.ndarray,
) -> np.ndarray:
    """The move's log-weights ``(M,)`` on layer 1's scale (module docstring).

    ``lw1``, ``ll1`` (N,): layer 1's log-weights and log-likelihoods; ``lp1`` (M,): the log-prior of each
    draw's parent; ``Wp`` (N,): the parents' resampling weights, ``A`` (M,) the parents; ``ll2``, ``lp2``
    (M,): the draws' log-likelihoods and log-priors.
    """
    M = len(A)
    lw2 = lw1[A] - np.log(Wp[A]) - np.log(M) + ll2 + lp2 - ll1[A] - lp1
    lw2[~np.isfinite(lw2) & np.isfinite(ll2)] = -np.inf
    if not np.any(np.isfinite(lw2)):
        lw2 = np.zeros(M)
    return lw2


def pooled_log_weights(lw2: np.ndarray, reinit: bool, n1: int, proposal: str) -> np.ndarray:
    """Layer-2 log-weights ``(M,)`` put on layer 1's scale, for one cloud of ``n1`` + M particles.

    Layer 1's weights sum to one (N times the normalising constant on a re-initialisation, where they are
    the likelihood alone); Table 1's layer-2 weights are divided by M to estimate the same constant; the
    move's (``proposal == "local"``) are on that scale already.
    """
    if proposal == "local":
        return lw2
    M = len(lw2)
    return lw2 + (np.log(n1) - np.log(M) if reinit else -np.log(M))

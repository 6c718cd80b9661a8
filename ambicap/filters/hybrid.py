r"""The hybrid two-layer particle filter of Fontmarty, Lerasle and Danès (ICIP 2008, Table 1).

Given the weighted cloud :math:`\{x_{k-1}^{(i)}, w_{k-1}^{(i)}\}_{i=1}^N`:

**Layer 1, importance sampling** (section 3.1, after ICONDENSATION, Isard
and Blake, ECCV 1998). Each particle is drawn from

.. math::
   q(x \mid x_{k-1}^{(i)}, z_k) = a\, \mathcal N(x; x_{k-1}^{(i)}, \Delta)
       + b\, \frac{1}{K} \sum_{j=1}^{K} \mathcal N(x; x^D_j, \Delta)
       + c\, \mathcal N(x; x_0, \Delta)

(dynamics, IK candidates :math:`x^D_j`, prior) and weighted by

.. math::
   w_k^{(i)} \propto w_{k-1}^{(i)}\,
       \frac{p(z_k \mid x^{(i)})\, p(x^{(i)} \mid x_{k-1}^{(i)})}{q(x^{(i)} \mid x_{k-1}^{(i)}, z_k)} .

The cloud's weighted mean and covariance give :math:`(\mu_k, \Sigma_k)`.

**Layer 2, covariance-scaled QMC sampling** (after Sminchisescu and Triggs,
CVPR 2001). All N particles are redrawn,
:math:`x^{(i)} \sim_{QMC} \mathcal N(\mu_k, \lambda \Sigma_k)`, and weighted by

.. math::
   w_k^{(i)} \propto \frac{p(z_k \mid x^{(i)})\, \hat p(x^{(i)} \mid z_{1:k-1})}
                          {\mathcal N(x^{(i)}; \mu_k, \lambda\Sigma_k)} .

Table 1 outputs this cloud; we pool it with layer 1's (below). This exact
Table 1 layer 2 is ``layer2_proposal="global", pool_layers=False,
fit_min_ess=0``.

**Default layer 2: a covariance-scaled QMC move** (``layer2_proposal="local"``).
M parents (``n_layer2``, default N) are resampled
systematically from the layer-1 weights, tempered like the covariance fit
(ESS at least ``fit_min_ess``, i.e. the ~10 best layer-1 particles), and
each is moved by a scrambled-Sobol draw of :math:`\mathcal N(0, \lambda\Sigma_k)`:
the same covariance-scaled exploration along the poorly observed
directions of the layer-1 cloud, but mean-shifted onto the good particles
instead of centred on :math:`\mu_k`. The weights are those of an SMC-sampler
move (Del Moral, Doucet and Jasra, JRSS B 2006) whose backward kernel is the
symmetric forward kernel itself:

.. math::
   w_2^{(j)} = \frac{w_1^{(a_j)}}{M\, \tilde W^{(a_j)}}\,
       \frac{\pi(x_2^{(j)})}{\pi(x_1^{(a_j)})}, \qquad
   \pi(x) = p(z_k \mid x)\, \hat p(x \mid z_{1:k-1}),

(:math:`\tilde W` the tempered resampling weights, :math:`a_j` the parent;
on a re-initialisation :math:`\hat p` is the IK/prior mixture :math:`q'`).
They are exact importance weights on the extended space (parent, child), on
layer 1's scale, so the pooled cloud of N + M particles targets the same
posterior. Only a *ratio* of the predictive at two nearby points enters, not
the predictive against a broad Gaussian, so the weights stay ruled by the
likelihood. It is the best layer 2 found with
``benchmarks/compare_filters.py``, but it does not beat the importance
layer alone at equal budget, nor at equal time
(``benchmarks/filters_equal_time.py``; figures in ``docs/experiments.md``).
The local proposal weighted by its mixture density
(:math:`\pi(x) / \sum_j \tilde W_j \mathcal N(x; x_1^{(j)}, \lambda\Sigma)`),
and the likelihood-only and tempered-ratio weightings, were measured worse at
equal budget and removed (``docs/decisions/removed.md``). The
paper's future work, IK inside layer 2 and a Gaussian mixture instead of one
Gaussian, were measured no better at equal time and removed, as was a
partitioned move (each draw moving the torso or one limb only),
``docs/decisions/removed.md``.

Choices where the paper is silent or loose
------------------------------------------
* **Mixture proportions** ``alpha = 0.5, beta = 0.4`` (prior ``0.1``): half of
  the cloud follows the track (the dynamics keep a good estimate alive when
  the skin blobs are wrong, e.g. a hand taken for the head), 40% explore the
  IK configurations (enough to re-initialise in one or two frames, section
  4.2.2), and a small 10% prior share keeps a standing pose in the pool. The
  paper gives no values.
* **Stratified mixture.** Instead of one uniform per particle, the counts
  ``round(alpha N), round(beta N)`` and the rest are fixed and assigned to
  randomly permuted slots; the candidates are used in turn. Weighting every
  particle by the *full* mixture density (each particle's own ancestor in
  the dynamics term) is then the deterministic-mixture, balance-heuristic
  estimator (Owen and Zhou, JASA 2000; Elvira et al., Stat. Sci. 2019), which
  is unbiased and has lower variance than random component labels.
* **No candidates** (no head/hands detected): the IK share is split between
  the dynamics and the prior in proportion, ``a = alpha / (alpha + c)``.
* **Resampling before layer 1.** Table 1 keeps :math:`w_{k-1}`; but the layer
  2 weights in 14-22 D with N = 400 are degenerate (the ESS of a
  :math:`\lambda = 3` Gaussian proposal against a Gaussian target falls like
  :math:`(\lambda^2/(2\lambda - 1))^{-D/2}`, i.e. to a few particles), so
  propagating every ancestor with its tiny weight would waste most of layer
  1. We resample systematically when ESS < ``resample_threshold * N`` (0.5,
  in practice every frame) and use uniform :math:`w_{k-1}` afterwards.
* **Predictive density in layer 2.** :math:`x^{(i)}` of layer 2 has no
  ancestor, so :math:`p(x \mid x_{k-1})` is the predictive mixture over the
  previous weighted cloud,
  :math:`\hat p(x \mid z_{1:k-1}) = \sum_j W_{k-1}^{(j)} \mathcal N(x; x_{k-1}^{(j)}, \Delta)`,
  evaluated for all N particles in O(N^2 D) by one GEMM
  (:meth:`RandomWalk.logpdf_mixture`, the largest item of the filter's own
  cost a step; timing in ``docs/experiments.md``).
* **Gaussian fit from a degenerate cloud.** With a sharp likelihood the
  layer-1 ESS is often 1 or 2, and the weighted covariance then describes
  one particle, not the posterior: :math:`\Sigma_k` collapses to the floor
  and layer 2 only jitters the best particle. :math:`\mu_k` is the weighted
  mean as in Table 1, but :math:`\Sigma_k` is computed (around
  :math:`\mu_k`) with tempered weights :math:`W^\tau`, :math:`\tau \le 1`
  the largest exponent giving an ESS of at least ``fit_min_ess = 10``
  (bisection, as the annealed filter's survival rule); it lowered the
  error on the stand-in keypoint likelihood and removed most spikes
  (``docs/experiments.md``); ``fit_min_ess = 0`` restores Table 1 exactly.
* **Floor.** :math:`\Sigma_k` gets the per-DOF floor of
  :mod:`ambicap.filters.qmc` (2 mm, 0.005 rad) before scaling by
  :math:`\lambda`; ``lam = 3`` (the paper gives 2 to 5). Layer-2 draws are
  clipped to the joint limits (density treated as unclipped, see
  :mod:`ambicap.filters.dynamics`).
* **(Re)initialisation.** The IK and prior components take over, and the
  past is forgotten, when (a) there is no previous cloud, or (b) the track
  collapsed: the best log-likelihood among the layer-1 particles drawn from
  the dynamics falls more than ``reinit_drop`` nats below a running
  reference: a peak hold of that same best value, which jumps up to any
  better value at once and decays towards worse ones at rate
  ``reference_rate`` (0.2 a frame; ``reference_rate / 4`` on a collapsed
  frame without candidates, so that a lasting change of image conditions is
  eventually accepted), and is re-anchored after a re-initialisation on the
  best log-likelihood of the new cloud. ``reinit_drop = 25`` nats suits the
  stand-in keypoint likelihood; it depends on the likelihood's scale and
  the tracker must set it for the silhouette likelihood. On a collapse with candidates, the dynamics share is
  redrawn from the IK/prior mixture :math:`q'` (``alpha -> 0``, costing
  ``alpha N`` extra evaluations that :attr:`Estimate.n_likelihood_evals`
  reports), and the IK/prior mixture :math:`q'` serves as the prior of the
  frame: the target is :math:`p(z_k \mid x)\, q'(x)`, so layer-1 weights are
  the likelihood alone and layer-2 weights
  :math:`p(z_k \mid x)\, q'(x) / \mathcal N(x; \mu, \lambda\Sigma)`. (A flat prior, i.e. weights
  :math:`p(z_k \mid x) / q'(x)`, is dominated by :math:`1/q'` in 14-22 D and
  hands the cloud to the broad prior draws far from the detections.)
  (c) The cues outbid the track: the best IK draw's log-likelihood exceeds
  the best propagated particle's by ``switch_margin`` nats (off by default;
  the tracker sets it for the silhouette likelihood). With
  video-rate dynamics an IK draw a metre from the track has
  :math:`p(x \mid x_{k-1}) \approx 0`, so without this rule a track that
  started wrong, or slid to a stable wrong pose, is never handed back to the
  cues. A collapse
  without candidates is only flagged (``info["collapsed"]``): re-drawing from
  the prior around :math:`x_0` would throw away a track for a guess.
* **Pooling the layers** (``pool_layers=True``, a deviation from Table 1).
  The layer-1 weights, with ancestor weights summing to one, and the layer-2
  weights divided by N are both unbiased for the same normalising constant
  :math:`p(z_k \mid z_{1:k-1})`, so the two weighted clouds together are one
  importance sample of 2N particles of the same posterior. In 14-22 D the
  best of N draws from :math:`\mathcal N(\mu, \lambda\Sigma)` is often
  worse than the best layer-1 particle it was centred on; keeping both never
  loses what layer 1 found, for no extra likelihood evaluation (measured
  in ``docs/experiments.md``).
* The prior mean :math:`x_0` is ``model.default_state()`` unless given, its
  covariance the dynamics' :math:`\Delta` (section 3.1); the IK components
  use :math:`\Delta` too, optionally overridden by ``ik_var``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import qmc
from .annealed import survival_exponent
from .base import Estimate, FrameEvidence, ParticleFilter, weighted_cov, weighted_mean
from .dynamics import pairwise_sqdist
from .resampling import ess, exp_and_normalise, normalise_log, resample

__all__ = ["HybridFilter"]


def _logaddexp_rows(*terms: np.ndarray) -> np.ndarray:
    """Element-wise log-sum-exp of several ``(N,)`` arrays."""
    a = np.stack(terms)
    m = np.max(a, axis=0)
    m = np.where(np.isfinite(m), m, 0.0)
    with np.errstate(divide="ignore"):
        return m + np.log(np.sum(np.exp(a - m), axis=0))


@dataclass
class _Previous:
    """Last frame's cloud as layer 1 and layer 2 need it."""

    has_past: bool
    x: np.ndarray | None  # (N', D) previous cloud, weighted by ``lw`` (N',), for the layer-2 predictive
    lw: np.ndarray | None
    anc: np.ndarray  # (N, D) layer-1 ancestors, with log-weights ``lw_anc`` (N,)
    lw_anc: np.ndarray


@dataclass
class _Layer1:
    """Layer 1's weighted cloud and what decided it."""

    x: np.ndarray  # (N, D)
    ll: np.ndarray  # (N,) log-likelihoods
    lw: np.ndarray  # (N,) log-weights
    labels: np.ndarray  # (N,) component of each draw: 0 dynamics, 1 IK, 2 prior
    proportions: tuple[float, float, float]
    reinit: bool
    collapsed: bool
    outbid: bool
    best_dyn: float | None  # best log-likelihood of the dynamics draws


class HybridFilter(ParticleFilter):
    r"""Fontmarty et al.'s two-layer filter (``layer2=False`` gives ICONDENSATION).

    Parameters (besides those of :class:`~ambicap.filters.base.ParticleFilter`)
    ----------
    lam : covariance scaling :math:`\\lambda` of layer 2.
    alpha, beta : shares of the dynamics and IK components (prior ``1 - alpha - beta``).
    qmc_method : ``"sobol"`` (scrambled Sobol, the paper) or ``"mc"`` for layer 2.
    resample_threshold : resample before layer 1 when ESS < this times N.
    reinit_drop : collapse threshold, nats below the running reference.
    reference_rate : rate of the running reference's exponential average.
    ik_var : variances of the Gaussians around the IK candidates (``Delta`` if ``None``).
    floor : per-DOF variance floor added to :math:`\\Sigma_k` (:func:`qmc.variance_floor` if ``None``).
    fit_min_ess : minimum ESS of the tempered weights used for :math:`\\Sigma_k` (0: Table 1 as is).
    layer2 : run layer 2 (``False``: the importance-sampling layer alone).
    pool_layers : output both layers' particles as one weighted cloud of 2N
        (False: layer 2 alone, as Table 1).
    layer2_proposal : ``"local"`` (default: QMC moves of resampled layer-1
        particles, SMC-sampler move weights) or ``"global"`` (Table 1:
        :math:`\mathcal N(\mu, \lambda\Sigma)`, weighted by target over proposal density).
    n_layer2 : layer-2 draws M (default N).
    parent_min_ess : ESS of the tempered parent weights (default ``fit_min_ess``).
    switch_margin : re-initialise when the best IK draw beats the best
        propagated particle by more than this many nats (default off; it
        depends on the likelihood's scale, like ``reinit_drop``).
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
        alpha: float = 0.5,
        beta: float = 0.4,
        qmc_method: str = "sobol",
        resample_threshold: float = 0.5,
        reinit_drop: float = 25.0,
        reference_rate: float = 0.2,
        ik_var=None,
        floor=None,
        fit_min_ess: float = 10.0,
        layer2: bool = True,
        prior_mean=None,
        prior_var=None,
        resampling: str = "systematic",
        initial_state=None,
        switch_margin: float = np.inf,
        pool_layers: bool = True,
        layer2_proposal: str = "local",
        n_layer2: int | None = None,
        parent_min_ess: float | None = None,
    ):
        if not (0 <= alpha and 0 <= beta and alpha + beta <= 1):
            raise ValueError("need 0 <= alpha, 0 <= beta, alpha + beta <= 1")
        if lam <= 0:
            raise ValueError("lam must be positive")
        self.lam = float(lam)
        self.alpha, self.beta = float(alpha), float(beta)
        self.qmc_method = qmc_method
        self.resample_threshold = float(resample_threshold)
        self.reinit_drop = float(reinit_drop)
        self.switch_margin = float(switch_margin)
        self.pool_layers = bool(pool_layers)
        if layer2_proposal not in ("global", "local"):
            raise ValueError("layer2_proposal must be 'global' or 'local'")
        self.layer2_proposal = layer2_proposal
        self.parent_min_ess = parent_min_ess
        self.n_layer2 = None if n_layer2 is None else int(n_layer2)
        self.reference_rate = float(reference_rate)
        self.layer2 = bool(layer2)
        self.fit_min_ess = float(fit_min_ess)
        if not self.layer2:
            self.evals_per_particle = 1
        super().__init__(model, dynamics, n_particles, seed, prior_mean, prior_var, resampling, initial_state)
        self.ik_var = self.dynamics.cov_diag.copy() if ik_var is None else np.asarray(ik_var, float)
        self.floor = qmc.variance_floor(model.is_translation) if floor is None else np.asarray(floor, float)

    def _on_reset(self) -> None:
        self.reference: float | None = None

    # ------------------------------------------------------------ components
    def _proportions(self, has_past: bool, n_cand: int, reinit: bool):
        a, b = self.alpha, self.beta
        c = 1.0 - a - b
        if not has_past or reinit:
            a = 0.0
        if n_cand == 0:
            b = 0.0
        s = a + b + c
        if s <= 0:  # alpha = 1 with no past, or beta only with no candidates: fall back on the prior
            return 0.0, 0.0, 1.0
        return a / s, b / s, c / s

    def _counts(self, N: int, a: float, b: float) -> tuple[int, int, int]:
        n_dyn = int(round(a * N))
        n_ik = min(int(round(b * N)), N - n_dyn)
        return n_dyn, n_ik, N - n_dyn - n_ik

    def _draw_ik(self, n: int, cand: np.ndarray) -> np.ndarray:
        K = cand.shape[0]
        j = (np.arange(n) + self.rng.integers(K)) % K
        x = cand[j] + self.rng.standard_normal((n, cand.shape[1])) * np.sqrt(self.ik_var)
        return self.dynamics.clip(x)

    def _log_ik_mixture(self, x: np.ndarray, cand: np.ndarray) -> np.ndarray:
        K = cand.shape[0]
        d2 = pairwise_sqdist(x, cand, self.ik_var, self.circular)
        const = -0.5 * np.sum(np.log(self.ik_var)) - 0.5 * x.shape[1] * np.log(2 * np.pi) - np.log(K)
        m = np.min(d2, axis=1, keepdims=True)
        return const - 0.5 * m[:, 0] + np.log(np.sum(np.exp(-0.5 * (d2 - m)), axis=1))

    def _log_q(self, x, anc, cand, a, b, c) -> np.ndarray:
        """Log-density of the layer-1 mixture at each particle (``anc`` its own ancestor)."""
        terms = []
        if a > 0:
            terms.append(np.log(a) + self.dynamics.logpdf(x, anc))
        if b > 0:
            terms.append(np.log(b) + self._log_ik_mixture(x, cand))
        if c > 0:
            terms.append(np.log(c) + self.prior.logpdf(x))
        return _logaddexp_rows(*terms)

    def _draw_layer1(self, N, anc, cand, a, b):
        """Particles and component labels (0 dynamics, 1 IK, 2 prior) in random slots."""
        n_dyn, n_ik, n_pri = self._counts(N, a, b)
        labels = self.rng.permutation(np.repeat(np.array([0, 1, 2]), [n_dyn, n_ik, n_pri]))
        x = np.empty((N, self.model.n_dof))
        for lab in (0, 1, 2):
            idx = np.flatnonzero(labels == lab)
            if idx.size == 0:
                continue
            if lab == 0:
                x[idx] = self.dynamics.sample(anc[idx], self.rng)
            elif lab == 1:
                x[idx] = self._draw_ik(idx.size, cand)
            else:
                x[idx] = self.prior.sample(idx.size, self.rng)
        return x, labels

    # ------------------------------------------------------------------ step
    def step(self, evidence: FrameEvidence) -> Estimate:
        self._begin()
        cand = evidence.candidate_array(self.model.n_dof)
        prev = self._previous_cloud()
        l1 = self._layer1(evidence, cand, prev)
        M = self.n_particles if self.n_layer2 is None else self.n_layer2
        with_layer2 = self.layer2 and M > 0
        # The Gaussian fit feeds layer 2 only (ICONDENSATION skips it: its tempering bisection is not free).
        mu, sigma, tau = self._gaussian_fit(l1.x, l1.lw) if with_layer2 else (None, None, None)
        info = {
            "proportions": l1.proportions,
            "n_candidates": cand.shape[0],
            "collapsed": bool(l1.collapsed),
            "outbid": bool(l1.outbid),
            "best_dynamics_log_likelihood": l1.best_dyn,
            "reference": self.reference,
            "layer1_ess": ess(exp_and_normalise(l1.lw)),
            "layer1_max_log_likelihood": float(np.max(l1.ll)),
            "mu": mu,
            "sigma": sigma,
            "fit_temperature": tau,
        }
        self._update_reference(l1, prev.has_past)
        if not with_layer2:
            return self._estimate(l1.x, l1.lw, l1.ll, reinitialised=l1.reinit, **info)
        x2, lw2, ll2 = self._layer2(evidence, cand, prev, l1, mu, sigma, M)
        info["layer2_draws"] = M
        if not self.pool_layers:
            return self._estimate(x2, lw2, ll2, reinitialised=l1.reinit, **info)
        # Both layers are importance samples of the same target: the layer-1
        # weights (ancestor weights summing to one; N times Z on a
        # re-initialisation, where they are the likelihood alone) and the
        # layer-2 weights divided by M estimate the same normalising constant,
        # so the two clouds pool into one of N + M particles.
        if self.layer2_proposal == "local":
            lw2_pooled = lw2  # the move's weights are already on layer 1's scale
        else:
            lw2_pooled = lw2 + (np.log(self.n_particles) - np.log(M) if l1.reinit else -np.log(M))
        return self._estimate(
            np.concatenate([l1.x, x2]),
            np.concatenate([l1.lw, lw2_pooled]),
            np.concatenate([l1.ll, ll2]),
            reinitialised=l1.reinit,
            **info,
        )

    def _previous_cloud(self) -> _Previous:
        """The previous cloud, kept weighted for the layer-2 predictive, and layer 1's ancestors.

        The ancestors are resampled (uniform weights) when the ESS is under
        ``resample_threshold * N``; without a past they are N copies of the
        prior mean.
        """
        N = self.n_particles
        previous = self._previous()
        if previous is None:
            anc, lw_anc = np.repeat(self.prior.mean[None], N, 0), np.full(N, -np.log(N))
            return _Previous(False, None, None, anc, lw_anc)
        x_prev, lw_prev = previous
        W_prev = exp_and_normalise(lw_prev)
        if len(x_prev) != N or ess(W_prev) < self.resample_threshold * N:
            A = resample(W_prev, N, self.rng, self.resampling)
            anc, lw_anc = x_prev[A], np.full(N, -np.log(N))
        else:
            anc, lw_anc = x_prev, normalise_log(lw_prev)
        return _Previous(True, x_prev, lw_prev, anc, lw_anc)

    def _layer1(self, evidence: FrameEvidence, cand: np.ndarray, prev: _Previous) -> _Layer1:
        """Importance sampling from the dynamics/IK/prior mixture, with the (re)initialisation rules."""
        N, K, has_past = self.n_particles, cand.shape[0], prev.has_past
        a, b, c = self._proportions(has_past, K, reinit=False)
        x1, labels = self._draw_layer1(N, prev.anc, cand, a, b)
        ll1 = self._loglik(evidence, x1)

        collapsed = False
        best_dyn = float(np.max(ll1[labels == 0])) if np.any(labels == 0) else None
        if has_past and best_dyn is not None and self.reference is not None:
            collapsed = best_dyn < self.reference - self.reinit_drop
        # The measurement outbids the track: an IK draw explains the images
        # clearly better than every propagated particle. With video-rate
        # dynamics p(x | x_{k-1}) of an IK draw a metre away is ~0, so the
        # weights alone could never hand the cloud over to the cues.
        best_ik = float(np.max(ll1[labels == 1])) if np.any(labels == 1) else None
        outbid = has_past and best_ik is not None and best_dyn is not None and best_ik > best_dyn + self.switch_margin
        reinit = (not has_past) or ((collapsed or outbid) and K > 0)
        if reinit and has_past:
            a, b, c = self._proportions(has_past, K, reinit=True)
            self._redraw_dynamics_share(evidence, x1, ll1, labels, cand, b)

        if reinit:
            # The past is forgotten and the IK/prior mixture q' itself is the
            # prior (the paper's detection-driven initialisation), so the
            # weights are the likelihood alone. A flat prior instead gives
            # p(z|x) / q'(x), which in 14-22 D is dominated by 1/q' and hands
            # the cloud to the broad prior draws far from the detections.
            lw1 = ll1.copy()
        else:
            lq = self._log_q(x1, prev.anc, cand, a, b, c)
            lw1 = prev.lw_anc + ll1 + self.dynamics.logpdf(x1, prev.anc) - lq
        if not np.any(np.isfinite(lw1)):
            lw1 = np.zeros(N)  # nothing scored: fall back on the unweighted cloud
        return _Layer1(x1, ll1, lw1, labels, (a, b, c), reinit, bool(collapsed), bool(outbid), best_dyn)

    def _redraw_dynamics_share(self, evidence, x1, ll1, labels, cand, b: float) -> None:
        """alpha -> 0 on a collapse: redraw the dynamics share from the IK/prior mixture (in place)."""
        N = self.n_particles
        idx = np.flatnonzero(labels == 0)
        n_ik = int(round(b * N)) - int(np.sum(labels == 1))
        n_ik = int(np.clip(n_ik, 0, idx.size))
        sub = self.rng.permutation(idx)
        ik_idx, pri_idx = sub[:n_ik], sub[n_ik:]
        if ik_idx.size:
            x1[ik_idx] = self._draw_ik(ik_idx.size, cand)
            labels[ik_idx] = 1
        if pri_idx.size:
            x1[pri_idx] = self.prior.sample(pri_idx.size, self.rng)
            labels[pri_idx] = 2
        ll1[idx] = self._loglik(evidence, x1[idx])

    def _gaussian_fit(self, x1: np.ndarray, lw1: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """:math:`(\\mu_k, \\Sigma_k)` of the layer-1 cloud and the temperature of the spread's weights."""
        N = self.n_particles
        W1 = exp_and_normalise(lw1)
        mu = weighted_mean(x1, W1, self.circular)
        tau = 1.0
        if self.fit_min_ess > 0 and ess(W1) < min(self.fit_min_ess, N):
            # tempered weights W1^tau for the spread only (see the module docstring)
            tau, _ = survival_exponent(lw1, min(self.fit_min_ess, N) / N, beta_max=1.0)
        sigma = weighted_cov(x1, W1 if tau == 1.0 else exp_and_normalise(tau * lw1), mu, self.circular)
        return mu, sigma, tau

    def _update_reference(self, l1: _Layer1, has_past: bool) -> None:
        """Running reference of the predicted cloud's best log-likelihood (peak hold, slow decay)."""
        if l1.reinit and has_past:
            self.reference = float(np.max(l1.ll))  # re-anchor on what the new cloud achieves
        elif l1.best_dyn is not None and np.isfinite(l1.best_dyn):
            if self.reference is None or l1.best_dyn > self.reference:
                self.reference = l1.best_dyn  # peak hold: follow improvements at once, decay slowly
            else:
                rate = self.reference_rate / 4 if l1.collapsed else self.reference_rate
                self.reference += rate * (l1.best_dyn - self.reference)

    def _layer2(self, evidence, cand, prev: _Previous, l1: _Layer1, mu, sigma, M: int):
        """Layer-2 draws ``(M, D)``, their log-weights ``(M,)`` (before pooling) and log-likelihoods ``(M,)``."""
        N, D = self.n_particles, self.model.n_dof
        x1, ll1, lw1, reinit = l1.x, l1.ll, l1.lw, l1.reinit
        b, c = l1.proportions[1], l1.proportions[2]
        L, _ = qmc.regularised_cholesky(sigma, self.floor)
        L = np.sqrt(self.lam) * L

        def log_prior(x):
            if reinit:  # same target as layer 1, p(z|x) q'(x): the IK/prior mixture is the prior
                return self._log_q(x, None, cand, 0.0, b, c)
            return self.dynamics.logpdf_mixture(x, prev.x, prev.lw)

        log_prop = None
        if self.layer2_proposal == "global":
            x2 = self.dynamics.clip(qmc.sample_gaussian(mu, L, M, self.rng, self.qmc_method))
            log_prop = qmc.gaussian_logpdf(x2, mu, L, self.circular)
            ll2 = self._loglik(evidence, x2)
        else:
            # Mean-shifted QMC: parents resampled from the tempered layer-1
            # weights, each moved by a QMC draw of N(0, lambda Sigma).
            W1 = exp_and_normalise(lw1)
            min_ess = self.fit_min_ess if self.parent_min_ess is None else float(self.parent_min_ess)
            tp = 1.0
            if min_ess > 0 and ess(W1) < min(min_ess, N):
                tp, _ = survival_exponent(lw1, min(min_ess, N) / N, beta_max=1.0)
            Wp = W1 if tp == 1.0 else exp_and_normalise(tp * lw1)
            A = resample(Wp, M, self.rng, "systematic")
            A = A[self.rng.permutation(M)]  # decouple parents from the Sobol point order
            step = qmc.sample_gaussian(np.zeros(D), L, M, self.rng, self.qmc_method)
            x2 = self.dynamics.clip(x1[A] + step)
            ll2 = self._loglik(evidence, x2)
        if log_prop is None:
            # SMC-sampler move (Del Moral, Doucet and Jasra 2006) with the
            # symmetric kernel as its own backward kernel: incremental weight
            # pi(x') / pi(parent), pi = p(z|x) p_hat(x); the parent carries its
            # layer-1 weight divided by its resampling probability.
            lp1 = log_prior(x1[A])
            lw2 = lw1[A] - np.log(Wp[A]) - np.log(M) + ll2 + log_prior(x2) - ll1[A] - lp1
        else:
            lw2 = ll2 + log_prior(x2) - log_prop
        bad = ~np.isfinite(lw2) & np.isfinite(ll2)
        if log_prop is None and np.any(bad):
            lw2[bad] = -np.inf
        if not np.any(np.isfinite(lw2)):
            lw2 = np.zeros(M)
        return x2, lw2, ll2

r"""Layer 1 of the hybrid filter: importance sampling from the detections (ICONDENSATION).

Fontmarty, Lerasle and Danès (ICIP 2008, Table 1 and section 3.1), after
Isard and Blake (ICONDENSATION, ECCV 1998). Given the weighted cloud
:math:`\{x_{k-1}^{(i)}, w_{k-1}^{(i)}\}_{i=1}^N` and the frame's IK
configurations :math:`x^D_j`, :math:`j = 1..K` (computed from the 3D head and
hands), each particle is drawn from the importance function

.. math::
   q(x \mid x_{k-1}^{(i)}, z_k) = a\, \mathcal N(x; x_{k-1}^{(i)}, \Delta)
       + b\, \frac{1}{K} \sum_{j=1}^{K} \mathcal N(x; x^D_j, \Delta)
       + c\, \mathcal N(x; x_0, \Delta)

(dynamics with probability :math:`a = \alpha`, the IK candidates with
:math:`b = \beta`, the prior :math:`p(x_0)` with the rest) and weighted by

.. math::
   w_k^{(i)} \propto w_{k-1}^{(i)}\,
       \frac{p(z_k \mid x^{(i)})\, p(x^{(i)} \mid x_{k-1}^{(i)})}{q(x^{(i)} \mid x_{k-1}^{(i)}, z_k)} .

:class:`~ambicap.filters.icondensation.ICondensationFilter` is this layer
alone; :class:`~ambicap.filters.hybrid.HybridFilter` follows it with
:mod:`.layer2`. This module holds the layer's kernels, as functions of
arrays and a random generator, so that both filters make the same draws.

Choices where the paper is silent or loose
------------------------------------------
* **Mixture proportions** ``alpha = 0.5, beta = 0.4`` (prior ``0.1``): half of
  the cloud follows the track (the dynamics keep a good estimate alive when
  the skin blobs are wrong, e.g. a hand taken for the head), 40% explore the
  IK configurations (enough to re-initialise in one or two frames, section
  4.2.2), and a small 10% prior share keeps a standing pose in the pool. The
  paper gives no values.
* **Stratified mixture** (:func:`sample`). Instead of one uniform per
  particle, the counts ``round(a N), round(b N)`` and the rest are fixed and
  assigned to randomly permuted slots; the candidates are used in turn.
  Weighting every particle by the *full* mixture density (each particle's
  own ancestor in the dynamics term, :func:`log_density`) is then the
  deterministic-mixture, balance-heuristic estimator (Owen and Zhou, JASA
  2000; Elvira et al., Stat. Sci. 2019), which is unbiased and has lower
  variance than random component labels.
* **No candidates** (no head/hands detected): the IK share is split between
  the dynamics and the prior in proportion, ``a = alpha / (alpha + c)``
  (:func:`proportions`).
* **Resampling before the layer** (:func:`ancestors`). Table 1 keeps
  :math:`w_{k-1}`; but after the hybrid filter's layer 2 the weights in
  14-22 D are degenerate, so propagating every ancestor with its tiny weight
  would waste most of the layer. The cloud is resampled systematically when
  its ESS is under :data:`RESAMPLE_THRESHOLD` times N (in practice every
  frame) and :math:`w_{k-1}` is uniform afterwards.
* The covariance of the IK and prior components is the dynamics'
  :math:`\Delta`, as in section 3.1 (the prior's may be widened by the
  caller: the tracker spreads it over the floor).

(Re)initialisation (:func:`sample`, :func:`update_reference`)
---------------------------------------------------------------
The IK and prior components take over, and the past is forgotten, when

(a) there is no previous cloud;
(b) the track collapsed: the best log-likelihood among the particles drawn
    from the dynamics falls more than ``reinit_drop`` nats below a running
    reference, a peak hold of that same best value that jumps up to any
    better value at once and decays towards worse ones at rate
    :data:`REFERENCE_RATE` a frame (a quarter of it on a collapsed frame
    without candidates, so that a lasting change of image conditions is
    eventually accepted), re-anchored after a re-initialisation on the best
    log-likelihood of the new cloud;
(c) the cues outbid the track: the best IK draw's log-likelihood exceeds the
    best propagated particle's by ``switch_margin`` nats. With video-rate
    dynamics an IK draw a metre from the track has
    :math:`p(x \mid x_{k-1}) \approx 0`, so without this rule a track that
    started wrong, or slid to a stable wrong pose, is never handed back to
    the cues.

Both thresholds depend on the likelihood's scale (the tracker's defaults suit
its silhouette likelihood). On (b) or (c) with candidates, the dynamics share
is redrawn from the IK/prior mixture :math:`q'` (``alpha -> 0``, costing
``alpha N`` extra evaluations that :attr:`~ambicap.filters.base.Estimate.n_likelihood_evals`
reports), and :math:`q'` serves as the prior of the frame: the target is
:math:`p(z_k \mid x)\, q'(x)`, so the weights are the likelihood alone. (A
flat prior, i.e. weights :math:`p(z_k \mid x) / q'(x)`, is dominated by
:math:`1/q'` in 14-22 D and hands the cloud to the broad prior draws far
from the detections.) A collapse without candidates is only flagged:
re-drawing from the prior around :math:`x_0` would throw away a track for a
guess.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .dynamics import GaussianPrior, RandomWalk, pairwise_sqdist
from .resampling import ess, exp_and_normalise, normalise_log, resample

__all__ = [
    "RESAMPLE_THRESHOLD",
    "REFERENCE_RATE",
    "Ancestors",
    "Layer1",
    "ancestors",
    "draw_ik",
    "log_density",
    "log_ik_mixture",
    "logaddexp_rows",
    "proportions",
    "sample",
    "update_reference",
]

#: Resample the previous cloud before the layer when its ESS is under this fraction of N.
RESAMPLE_THRESHOLD = 0.5
#: Rate a frame at which the running reference of the best log-likelihood decays towards a worse value.
REFERENCE_RATE = 0.2


def logaddexp_rows(*terms: np.ndarray) -> np.ndarray:
    """Element-wise log-sum-exp of several ``(N,)`` arrays."""
    a = np.stack(terms)
    m = np.max(a, axis=0)
    m = np.where(np.isfinite(m), m, 0.0)
    with np.errstate(divide="ignore"):
        return m + np.log(np.sum(np.exp(a - m), axis=0))


@dataclass
class Ancestors:
    """The previous cloud as the layers need it.

    has_past : there is a previous cloud.
    x, lw : that cloud ``(N', D)`` and its log-weights ``(N',)`` (None without a past), for layer 2's predictive.
    anc, lw_anc : the layer's ancestors ``(N, D)`` and their normalised log-weights ``(N,)``.
    """

    has_past: bool
    x: np.ndarray | None
    lw: np.ndarray | None
    anc: np.ndarray
    lw_anc: np.ndarray


@dataclass
class Layer1:
    """The layer's weighted cloud and what decided it.

    x : (N, D) particles; ll : (N,) their log-likelihoods; lw : (N,) their log-weights.
    labels : (N,) component of each draw: 0 dynamics, 1 IK, 2 prior.
    proportions : the mixture's (a, b, c) after the rules of :func:`proportions` and a re-initialisation.
    reinit : the past was forgotten (no past, or a collapse or outbid with candidates).
    collapsed, outbid : the rules (b) and (c) of the module docstring fired.
    best_dyn : best log-likelihood of the dynamics draws (None without any).
    """

    x: np.ndarray
    ll: np.ndarray
    lw: np.ndarray
    labels: np.ndarray
    proportions: tuple[float, float, float]
    reinit: bool
    collapsed: bool
    outbid: bool
    best_dyn: float | None


def proportions(
    alpha: float, beta: float, has_past: bool, n_cand: int, reinit: bool = False
) -> tuple[float, float, float]:
    """The mixture's ``(a, b, c)``: no dynamics without a past or on a re-initialisation, no IK without candidates.

    The remaining shares are renormalised; the prior alone when none is left.
    """
    a, b = alpha, beta
    c = 1.0 - a - b
    if not has_past or reinit:
        a = 0.0
    if n_cand == 0:
        b = 0.0
    s = a + b + c
    if s <= 0:  # alpha = 1 with no past, or beta only with no candidates: fall back on the prior
        return 0.0, 0.0, 1.0
    return a / s, b / s, c / s


def ancestors(
    previous: tuple[np.ndarray, np.ndarray] | None,
    prior_mean: np.ndarray,
    n: int,
    rng: np.random.Generator,
    scheme: str,
) -> Ancestors:
    """The previous cloud and the layer's ``n`` ancestors, resampled when its ESS is low (module docstring).

    Without a past the ancestors are ``n`` copies of ``prior_mean`` (D,). A cloud of another size
    than ``n`` (the hybrid filter's pooled N + M) is always resampled.
    """
    if previous is None:
        return Ancestors(False, None, None, np.repeat(prior_mean[None], n, 0), np.full(n, -np.log(n)))
    x_prev, lw_prev = previous
    W_prev = exp_and_normalise(lw_prev)
    if len(x_prev) != n or ess(W_prev) < RESAMPLE_THRESHOLD * n:
        A = resample(W_prev, n, rng, scheme)
        anc, lw_anc = x_prev[A], np.full(n, -np.log(n))
    else:
        anc, lw_anc = x_prev, normalise_log(lw_prev)
    return Ancestors(True, x_prev, lw_prev, anc, lw_anc)


def draw_ik(rng: np.random.Generator, n: int, cand: np.ndarray, var: np.ndarray, dynamics: RandomWalk) -> np.ndarray:
    """``n`` draws ``(n, D)`` of the IK components :math:`\\mathcal N(x^D_j, \\mathrm{diag}(var))`, clipped.

    The candidates ``(K, D)`` are taken in turn from a random one.
    """
    K = cand.shape[0]
    j = (np.arange(n) + rng.integers(K)) % K
    x = cand[j] + rng.standard_normal((n, cand.shape[1])) * np.sqrt(var)
    return dynamics.clip(x)


def log_ik_mixture(x: np.ndarray, cand: np.ndarray, var: np.ndarray, circular: np.ndarray) -> np.ndarray:
    """:math:`\\log \\frac1K \\sum_j \\mathcal N(x; x^D_j, \\mathrm{diag}(var))` for each row of ``x``, ``(N,)``."""
    K = cand.shape[0]
    d2 = pairwise_sqdist(x, cand, var, circular)
    const = -0.5 * np.sum(np.log(var)) - 0.5 * x.shape[1] * np.log(2 * np.pi) - np.log(K)
    m = np.min(d2, axis=1, keepdims=True)
    return const - 0.5 * m[:, 0] + np.log(np.sum(np.exp(-0.5 * (d2 - m)), axis=1))


def log_density(
    x: np.ndarray,
    anc: np.ndarray | None,
    cand: np.ndarray,
    shares: tuple[float, float, float],
    dynamics: RandomWalk,
    prior: GaussianPrior,
) -> np.ndarray:
    """:math:`\\log q(x^{(i)} \\mid x_{k-1}^{(i)}, z_k)` of the mixture ``shares = (a, b, c)``, ``(N,)``.

    ``anc`` (N, D) is each particle's own ancestor (unused when ``a = 0``); the IK components have the
    dynamics' variances.
    """
    a, b, c = shares
    terms = []
    if a > 0:
        if anc is None:
            raise ValueError("the mixture's dynamics component needs each particle's ancestor")
        terms.append(np.log(a) + dynamics.logpdf(x, anc))
    if b > 0:
        terms.append(np.log(b) + log_ik_mixture(x, cand, dynamics.cov_diag, dynamics.circular))
    if c > 0:
        terms.append(np.log(c) + prior.logpdf(x))
    return logaddexp_rows(*terms)


def _draw(rng, n, anc, cand, a, b, dynamics, prior):
    """Particles ``(n, D)`` of the mixture and their component labels (0 dynamics, 1 IK, 2 prior) in random slots."""
    n_dyn = int(round(a * n))
    n_ik = min(int(round(b * n)), n - n_dyn)
    labels = rng.permutation(np.repeat(np.array([0, 1, 2]), [n_dyn, n_ik, n - n_dyn - n_ik]))
    x = np.empty((n, anc.shape[1]))
    for lab in (0, 1, 2):
        idx = np.flatnonzero(labels == lab)
        if idx.size == 0:
            continue
        if lab == 0:
            x[idx] = dynamics.sample(anc[idx], rng)
        elif lab == 1:
            x[idx] = draw_ik(rng, idx.size, cand, dynamics.cov_diag, dynamics)
        else:
            x[idx] = prior.sample(idx.size, rng)
    return x, labels


def sample(
    rng: np.random.Generator,
    loglik: Callable[[np.ndarray], np.ndarray],
    prev: Ancestors,
    cand: np.ndarray,
    dynamics: RandomWalk,
    prior: GaussianPrior,
    alpha: float,
    beta: float,
    reference: float | None,
    reinit_drop: float,
    switch_margin: float,
) -> Layer1:
    """The layer: N draws of the mixture, their log-likelihoods and weights, with the (re)initialisation rules.

    ``loglik`` scores a cloud ``(n, D) -> (n,)``; ``reference`` is the running reference of
    :func:`update_reference` (None before the first frame with a past).
    """
    N, K, has_past = len(prev.anc), cand.shape[0], prev.has_past
    a, b, c = proportions(alpha, beta, has_past, K)
    x, labels = _draw(rng, N, prev.anc, cand, a, b, dynamics, prior)
    ll = loglik(x)

    collapsed = False
    best_dyn = float(np.max(ll[labels == 0])) if np.any(labels == 0) else None
    if has_past and best_dyn is not None and reference is not None:
        collapsed = best_dyn < reference - reinit_drop
    # The measurement outbids the track: an IK draw explains the images clearly better than every
    # propagated particle (rule (c) of the module docstring).
    best_ik = float(np.max(ll[labels == 1])) if np.any(labels == 1) else None
    outbid = has_past and best_ik is not None and best_dyn is not None and best_ik > best_dyn + switch_margin
    reinit = (not has_past) or ((collapsed or outbid) and K > 0)
    if reinit and has_past:
        a, b, c = proportions(alpha, beta, has_past, K, reinit=True)
        _redraw_dynamics_share(rng, loglik, x, ll, labels, cand, b, dynamics, prior)

    if reinit:
        # The past is forgotten and the IK/prior mixture q' itself is the prior: the weights are the
        # likelihood alone (module docstring).
        lw = ll.copy()
    else:
        lq = log_density(x, prev.anc, cand, (a, b, c), dynamics, prior)
        lw = prev.lw_anc + ll + dynamics.logpdf(x, prev.anc) - lq
    if not np.any(np.isfinite(lw)):
        lw = np.zeros(N)  # nothing scored: fall back on the unweighted cloud
    return Layer1(x, ll, lw, labels, (a, b, c), reinit, bool(collapsed), bool(outbid), best_dyn)


def _redraw_dynamics_share(rng, loglik, x, ll, labels, cand, b: float, dynamics, prior) -> None:
    """alpha -> 0 on a collapse: redraw the dynamics share from the IK/prior mixture (in place)."""
    N = len(x)
    idx = np.flatnonzero(labels == 0)
    n_ik = int(round(b * N)) - int(np.sum(labels == 1))
    n_ik = int(np.clip(n_ik, 0, idx.size))
    sub = rng.permutation(idx)
    ik_idx, pri_idx = sub[:n_ik], sub[n_ik:]
    if ik_idx.size:
        x[ik_idx] = draw_ik(rng, ik_idx.size, cand, dynamics.cov_diag, dynamics)
        labels[ik_idx] = 1
    if pri_idx.size:
        x[pri_idx] = prior.sample(pri_idx.size, rng)
        labels[pri_idx] = 2
    ll[idx] = loglik(x[idx])


def update_reference(reference: float | None, layer: Layer1, has_past: bool) -> float | None:
    """The running reference after ``layer`` (peak hold, slow decay; module docstring)."""
    if layer.reinit and has_past:
        return float(np.max(layer.ll))  # re-anchor on what the new cloud achieves
    if layer.best_dyn is not None and np.isfinite(layer.best_dyn):
        if reference is None or layer.best_dyn > reference:
            return layer.best_dyn  # peak hold: follow improvements at once
        rate = REFERENCE_RATE / 4 if layer.collapsed else REFERENCE_RATE
        return reference + rate * (layer.best_dyn - reference)
    return reference

r"""Resampling kernels, effective sample size and log-weight normalisation.

A weighted cloud :math:`\{x^{(i)}, W^{(i)}\}_{i=1}^N`, :math:`\sum_i W^{(i)} = 1`,
is resampled by drawing M ancestor indices :math:`A^{(1:M)}` with
:math:`E[\#\{m: A^{(m)} = i\}] = M W^{(i)}` (unbiasedness). The three schemes
differ by how the M uniforms fed to the inverse CDF of W are drawn
(Douc, Cappé and Moulines, *Comparison of resampling schemes for particle
filtering*, ISPA 2005; Chopin and Papaspiliopoulos, *An Introduction to
Sequential Monte Carlo*, Springer 2020, ch. 9, whose ``particles.resampling``
module this one mirrors):

* multinomial: :math:`U^{(m)}` i.i.d. :math:`\mathcal U(0, 1)`, sorted;
* stratified: :math:`U^{(m)} = (m + V^{(m)}) / M`, :math:`V^{(m)}` i.i.d. :math:`\mathcal U(0,1)`;
* systematic: :math:`U^{(m)} = (m + V) / M` with a single :math:`V \sim \mathcal U(0, 1)`.

Systematic resampling has the lowest variance of the counts in practice (each
count is :math:`\lfloor M W^{(i)} \rfloor` or one more) and is the default
everywhere in :mod:`ambicap.filters`.

Weights are carried as log-weights; :func:`exp_and_normalise` computes
:math:`W^{(i)} = \exp(\ell_i - \mathrm{LSE}(\ell))` with the log-sum-exp shift,
so that likelihoods of :math:`e^{-1000}` do not underflow. The effective
sample size is :math:`\mathrm{ESS} = 1 / \sum_i (W^{(i)})^2` (Kong, Liu and
Wong, JASA 1994), between 1 and N.

Log-weights equal to ``-inf`` (zero weight) are allowed; a cloud whose
log-weights are all ``-inf`` or contain NaN is an error (there is nothing to
normalise), raised as ``ValueError``.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "log_sum_exp",
    "log_mean_exp",
    "normalise_log",
    "exp_and_normalise",
    "ess",
    "ess_log",
    "inverse_cdf",
    "multinomial",
    "stratified",
    "systematic",
    "resample",
    "SCHEMES",
    "counts",
]


def _as_rng(rng) -> np.random.Generator:
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)


def log_sum_exp(lw: np.ndarray) -> float:
    r""":math:`\log \sum_i e^{\ell_i}`, computed with the max shift (``-inf`` if all are ``-inf``)."""
    lw = np.asarray(lw, float)
    if lw.size == 0:
        return -np.inf
    m = np.max(lw)
    if not np.isfinite(m):
        return float(m)
    return float(m + np.log(np.sum(np.exp(lw - m))))


def log_mean_exp(lw: np.ndarray) -> float:
    r""":math:`\log \frac1N \sum_i e^{\ell_i}` (the log of a Monte-Carlo estimate of a normalising constant)."""
    lw = np.asarray(lw, float)
    return log_sum_exp(lw) - np.log(lw.size)


def normalise_log(lw: np.ndarray) -> np.ndarray:
    r"""Log-weights shifted so that :math:`\sum_i e^{\ell_i} = 1`."""
    lw = np.asarray(lw, float)
    if np.any(np.isnan(lw)):
        raise ValueError("log-weights contain NaN")
    lse = log_sum_exp(lw)
    if not np.isfinite(lse):
        raise ValueError("all log-weights are -inf (or one is +inf): the cloud cannot be normalised")
    return lw - lse


def exp_and_normalise(lw: np.ndarray) -> np.ndarray:
    """Normalised weights ``W`` (sum 1) from log-weights, without underflow."""
    return np.exp(normalise_log(lw))


def ess(W: np.ndarray) -> float:
    r"""Effective sample size :math:`1 / \sum_i W_i^2` of normalised weights."""
    W = np.asarray(W, float)
    return float(1.0 / np.sum(W * W))


def ess_log(lw: np.ndarray) -> float:
    """Effective sample size from (unnormalised) log-weights."""
    return ess(exp_and_normalise(lw))


def inverse_cdf(su: np.ndarray, W: np.ndarray) -> np.ndarray:
    """Indices ``A[m] = min{i : W[0] + ... + W[i] > su[m]}`` for sorted uniforms ``su``.

    ``searchsorted`` on the cumulative weights, O(N + M log N); the last
    cumulative value is forced to 1 so round-off never returns ``N``.
    """
    cw = np.cumsum(W)
    cw[-1] = 1.0
    return np.searchsorted(cw, su, side="right").astype(np.int64)


def multinomial(W: np.ndarray, M: int | None = None, rng=None) -> np.ndarray:
    """Multinomial resampling: ``M`` i.i.d. draws of ancestors with probabilities ``W``."""
    rng = _as_rng(rng)
    M = len(W) if M is None else int(M)
    return inverse_cdf(np.sort(rng.uniform(size=M)), W)


def stratified(W: np.ndarray, M: int | None = None, rng=None) -> np.ndarray:
    """Stratified resampling: one uniform in each stratum ``[m/M, (m+1)/M)``."""
    rng = _as_rng(rng)
    M = len(W) if M is None else int(M)
    return inverse_cdf((np.arange(M) + rng.uniform(size=M)) / M, W)


def systematic(W: np.ndarray, M: int | None = None, rng=None) -> np.ndarray:
    """Systematic resampling: one uniform shared by all strata, ``(m + V)/M``."""
    rng = _as_rng(rng)
    M = len(W) if M is None else int(M)
    return inverse_cdf((np.arange(M) + rng.uniform()) / M, W)


SCHEMES = {"multinomial": multinomial, "stratified": stratified, "systematic": systematic}


def resample(W: np.ndarray, M: int | None = None, rng=None, scheme: str = "systematic") -> np.ndarray:
    """Ancestor indices ``(M,)`` from normalised weights with the named scheme."""
    try:
        kernel = SCHEMES[scheme]
    except KeyError:
        raise ValueError(f"unknown resampling scheme {scheme!r}; choose one of {sorted(SCHEMES)}") from None
    return kernel(W, M, rng)


def counts(A: np.ndarray, N: int) -> np.ndarray:
    """How many times each of ``N`` particles was selected by ancestor indices ``A``."""
    return np.bincount(A, minlength=N)

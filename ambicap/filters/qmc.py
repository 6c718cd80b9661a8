r"""Gaussian sampling with scrambled Sobol points, and the Gaussian log-density.

Layer 2 of the hybrid filter (Fontmarty, Lerasle and Danès, ICIP 2008,
Table 1) draws :math:`x^{(i)} \sim_{QMC} \mathcal N(\mu, \lambda\Sigma)`. With a
lower Cholesky factor :math:`L L^T = C` and a point set
:math:`u^{(i)} \in (0, 1)^D`,

.. math::  x^{(i)} = \mu + L\, \Phi^{-1}(u^{(i)}),

where :math:`\Phi^{-1}` (``scipy.special.ndtri``) acts coordinate-wise. With
:math:`u^{(i)}` i.i.d. uniform this is plain Monte Carlo; with a randomised
(Owen-scrambled) Sobol sequence it is randomised QMC, whose integration error
for smooth integrands decays close to :math:`O(N^{-1})` instead of
:math:`O(N^{-1/2})` (Owen 1997; Guo and Wang, IEEE TSP 2006, the paper's [5]).
Each :math:`u^{(i)}` is still marginally uniform, so the draws are marginally
exactly :math:`\mathcal N(\mu, C)` and importance weights computed with the
Gaussian density stay correct.

Choices
-------
* Sobol points: a scrambled Sobol net from ``scipy.stats.qmc.Sobol(d,
  scramble=True)``, built once per size with a fixed seed, under a random
  digital shift drawn from the caller's generator for every call, so a seed
  fixes every draw and successive frames get independent randomisations.
  (Re-scrambling with scipy on every call gave the same moments at a much
  higher cost, see ``docs/decisions/filters.md``.)
  Sobol balance holds for powers of two; for other M we draw the next
  power of two, ``2^m >= M``, and keep the first M points (a prefix of a
  scrambled (t, s)-sequence is still low-discrepancy, only not perfectly
  balanced).
* :math:`u` is clipped to ``[eps, 1 - eps]`` with ``eps = 1e-10`` before
  :math:`\Phi^{-1}` (scrambled Sobol can return values within round-off of
  0), so no draw is farther than 6.4 standard deviations.
* A covariance estimated from a weighted cloud can be singular (a collapsed
  cloud, ESS near 1, or fewer effective particles than dimensions). We use
  :math:`C + \mathrm{diag}(f)` with a per-DOF floor ``f``:
  ``(2 mm)^2 = 4e-6 m^2`` on translations and ``(0.005 rad)^2 = 2.5e-5 rad^2``
  on angles (:func:`variance_floor`). These are below the accuracy one can
  expect from silhouettes, so they do not blur a good estimate, and they keep
  :math:`C` positive definite; if Cholesky still fails (non-finite or
  indefinite input after symmetrisation), the floor is multiplied by 10 up to
  six times, then a ``LinAlgError`` is raised.
* Circular DOFs (the root yaw): :func:`gaussian_logpdf` wraps
  :math:`x - \mu` to :math:`(-\pi, \pi]` on the ``circular`` mask. For the
  small yaw spreads used here the wrapped normal and the normal agree.
"""

from __future__ import annotations

import functools

import numba as nb
import numpy as np
from scipy.special import ndtri

from .._sobol import sobol_net

__all__ = [
    "UNIFORM_EPS",
    "TRANSLATION_FLOOR",
    "ROTATION_FLOOR",
    "variance_floor",
    "regularised_cholesky",
    "sobol_uniforms",
    "uniforms",
    "sample_gaussian",
    "gaussian_logpdf",
    "lower_inverse",
    "wrap_angle",
]

UNIFORM_EPS = 1e-10
TRANSLATION_FLOOR = 0.002**2  # m^2
ROTATION_FLOOR = 0.005**2  # rad^2


def wrap_angle(a: np.ndarray) -> np.ndarray:
    r"""Angles wrapped to :math:`(-\pi, \pi]`."""
    return np.pi - np.mod(np.pi - np.asarray(a, float), 2 * np.pi)


def _as_rng(rng) -> np.random.Generator:
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)


def variance_floor(
    is_translation: np.ndarray, translation: float = TRANSLATION_FLOOR, rotation: float = ROTATION_FLOOR
) -> np.ndarray:
    """Per-DOF variance floor ``(D,)``: ``translation`` (m^2) on translations, ``rotation`` (rad^2) elsewhere."""
    is_translation = np.asarray(is_translation, bool)
    return np.where(is_translation, translation, rotation)


def regularised_cholesky(C: np.ndarray, floor: np.ndarray | float = 0.0, tries: int = 6):
    """Lower Cholesky factor of ``sym(C) + diag(floor)``, raising the floor tenfold on failure.

    Returns ``(L, C_reg)`` with ``L @ L.T == C_reg``.
    """
    C = np.asarray(C, float)
    D = C.shape[0]
    C = 0.5 * (C + C.T)
    floor = np.broadcast_to(np.asarray(floor, float), (D,))
    if not np.all(np.isfinite(C)):
        raise np.linalg.LinAlgError("covariance has non-finite entries")
    f = floor.copy()
    for _ in range(tries + 1):
        C_reg = C + np.diag(f)
        try:
            return np.linalg.cholesky(C_reg), C_reg
        except np.linalg.LinAlgError:
            f = np.where(f > 0, 10 * f, 1e-12 + 10 * f) if np.any(f > 0) else np.full(D, 1e-12)
    raise np.linalg.LinAlgError("covariance is not positive definite even with a raised floor")


#: ``scipy.stats.qmc.Sobol``'s default precision: its points are multiples of 2**-30.
_SOBOL_BITS = 30
_NET_SEED = 20080601  # any fixed seed: the randomisation comes from the digital shift


@functools.lru_cache(maxsize=32)
def _sobol_net(m: int, D: int) -> tuple[np.ndarray, int]:
    """A fixed scrambled Sobol net of ``2**m`` points as ``bits``-bit integers (read-only), and ``bits``."""
    # scipy's points, memoised on disk (ambicap._sobol: no scipy.stats import at start-up).
    net = sobol_net(D, m, _NET_SEED)
    bits = _SOBOL_BITS
    ints = np.rint(net * (1 << bits)).astype(np.uint64)
    ints.setflags(write=False)
    return ints, bits


def sobol_uniforms(M: int, D: int, rng=None) -> np.ndarray:
    """``(M, D)`` randomised Sobol points in [0, 1).

    A fixed scrambled Sobol net (built once per size) under a random digital
    shift: the integer coordinates are XOR-ed with one random ``bits``-bit
    integer per dimension drawn from ``rng``. A digital shift keeps a digital
    net a net with the same quality parameter and makes every point uniform
    (Dick and Pillichshammer, *Digital Nets and Sequences*, 2010, ch. 4), so
    every call gets a fresh randomisation for one XOR instead of a scipy
    re-scrambling.
    """
    rng = _as_rng(rng)
    if M <= 0:
        return np.empty((0, D))
    m = int(np.ceil(np.log2(M))) if M > 1 else 0
    ints, bits = _sobol_net(m, D)
    shift = rng.integers(0, 1 << bits, size=D, dtype=np.uint64)
    return ((ints[:M] ^ shift) + 0.5) / float(1 << bits)


def uniforms(M: int, D: int, rng=None, method: str = "sobol") -> np.ndarray:
    """``(M, D)`` points in (0, 1): ``"sobol"`` (scrambled) or ``"mc"`` (i.i.d.), clipped by :data:`UNIFORM_EPS`."""
    rng = _as_rng(rng)
    if method == "sobol":
        u = sobol_uniforms(M, D, rng)
    elif method == "mc":
        u = rng.uniform(size=(M, D))
    else:
        raise ValueError(f"method must be 'sobol' or 'mc', not {method!r}")
    return np.clip(u, UNIFORM_EPS, 1.0 - UNIFORM_EPS)


def sample_gaussian(mu: np.ndarray, L: np.ndarray, M: int, rng=None, method: str = "sobol") -> np.ndarray:
    r"""``M`` draws of :math:`\mathcal N(\mu, LL^T)`, ``(M, D)``, from QMC (``"sobol"``) or MC (``"mc"``) points."""
    mu = np.asarray(mu, float)
    z = ndtri(uniforms(M, mu.shape[0], rng, method))
    return mu + z @ np.asarray(L).T


def gaussian_logpdf(x: np.ndarray, mu: np.ndarray, L: np.ndarray, circular: np.ndarray | None = None) -> np.ndarray:
    r""":math:`\log \mathcal N(x; \mu, LL^T)` for each row of ``x (N, D)``; differences wrapped on ``circular``."""
    x = np.atleast_2d(np.asarray(x, float))
    d = x - mu
    if circular is not None and np.any(circular):
        d[:, circular] = wrap_angle(d[:, circular])
    # z = L^{-1} d through the inverse of the small (D, D) factor: one GEMM for the cloud
    Linv = lower_inverse(L)
    z = d @ Linv.T
    D = x.shape[1]
    return -0.5 * np.sum(z * z, axis=1) - np.sum(np.log(np.diag(L))) - 0.5 * D * np.log(2 * np.pi)


def lower_inverse(L: np.ndarray) -> np.ndarray:
    """Inverse ``(D, D)`` of a lower-triangular matrix, by forward substitution (compiled).

    ``scipy.linalg.solve_triangular(L, I)`` gives the same to rounding, but its
    multi-threaded LAPACK took 19 ms a call for D = 22 in a tracker on the shared
    2-core machine (0.2 ms alone); this loop takes microseconds.
    """
    return _lower_inverse(np.ascontiguousarray(L, dtype=np.float64))


@nb.njit(cache=True)
def _lower_inverse(L):  # pragma: no cover - compiled
    d = L.shape[0]
    out = np.zeros((d, d))
    for j in range(d):
        out[j, j] = 1.0 / L[j, j]
        for i in range(j + 1, d):
            acc = 0.0
            for k in range(j, i):
                acc += L[i, k] * out[k, j]
            out[i, j] = -acc / L[i, i]
    return out

r"""Random-walk dynamics and the Gaussian prior of the body state.

The paper (Fontmarty, Lerasle and Danès, ICIP 2008, section 2 and Table 2)
uses a random walk

.. math::  p(x_k \mid x_{k-1}) = \mathcal N(x_k;\, x_{k-1}, \Delta),
           \qquad \Delta = \mathrm{diag}(\delta_1, \dots, \delta_D),

with :math:`\delta_i = 0.07` for a translation and :math:`0.1` for a rotation,
which we read as *variances* (m^2 and rad^2), as the table says ("scalar
variance of the i-th DOF"). The same :math:`\Delta` is the covariance of the
two other components of the importance function (section 3.1): the Gaussians
around the IK configurations and the prior :math:`\mathcal N(x_0, \Delta)`.

Scale
-----
At 25 fps these variances are large: a per-frame standard deviation of
26 cm on the pelvis position and 18 degrees on every angle, i.e. 6.6 m/s of
random motion. We keep them as the defaults (Table 2 verbatim) and expose a
multiplicative ``scale``: the per-frame covariance is ``scale * Delta``.
Reading Table 2 as variances per second of a continuous random walk gives
``scale = 1 / fps`` (0.04 at 25 fps: 5.3 cm and 3.6 degrees per frame), which
is what the tests use. The trackers choose ``scale``; the filters just use
the :class:`RandomWalk` they are given.

Angles and limits
-----------------
* The root yaw is circular: differences :math:`x_k - x_{k-1}` are wrapped to
  :math:`(-\pi, \pi]` in every density, and sampled yaws are wrapped back into
  the model's range.
* The other DOFs have joint limits. A sample is made admissible by clipping
  it to the limits (``BodyModel.clip``). The exact density of a clipped
  Gaussian has point masses on the limits; we ignore them and evaluate the
  *unclipped* Gaussian density at the clipped point. In the filters' weights
  :math:`p(x \mid x_{k-1}) / q(x)` the same Gaussian kernel appears in the
  target and in the proposal, so the error largely cancels; what remains is a
  small over-weighting of states on a limit, which is harmless for tracking
  (the likelihood decides) and is documented rather than corrected.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .qmc import wrap_angle

__all__ = [
    "TRANSLATION_VARIANCE",
    "ROTATION_VARIANCE",
    "table2_variances",
    "diag_gaussian_logpdf",
    "pairwise_sqdist",
    "RandomWalk",
    "GaussianPrior",
]

TRANSLATION_VARIANCE = 0.07  # m^2 per frame (Table 2)
ROTATION_VARIANCE = 0.1  # rad^2 per frame (Table 2)
_LOG2PI = np.log(2 * np.pi)


def table2_variances(
    model, translation: float = TRANSLATION_VARIANCE, rotation: float = ROTATION_VARIANCE
) -> np.ndarray:
    """The diagonal of :math:`\\Delta`, ``(D,)``: ``translation`` on the root position, ``rotation`` elsewhere."""
    return np.where(model.is_translation, translation, rotation).astype(float)


def _diff(x: np.ndarray, y: np.ndarray, circular: np.ndarray) -> np.ndarray:
    d = np.asarray(x, float) - y
    if np.any(circular):
        d[..., circular] = wrap_angle(d[..., circular])
    return d


def diag_gaussian_logpdf(x: np.ndarray, mean: np.ndarray, var: np.ndarray, circular: np.ndarray) -> np.ndarray:
    r""":math:`\log \mathcal N(x; m, \mathrm{diag}(v))` row by row (``mean`` broadcasts), yaw difference wrapped."""
    d = _diff(np.atleast_2d(x), mean, circular)
    return -0.5 * np.sum(d * d / var, axis=-1) - 0.5 * np.sum(np.log(var)) - 0.5 * len(var) * _LOG2PI


def pairwise_sqdist(x: np.ndarray, y: np.ndarray, var: np.ndarray, circular: np.ndarray) -> np.ndarray:
    r"""Mahalanobis distances :math:`\sum_d (x_{id} - y_{jd})^2 / v_d`, ``(N, M)``.

    The linear DOFs go through one GEMM, :math:`|a|^2 + |b|^2 - 2 a b^T`, on
    centred and whitened coordinates (centring keeps the expansion accurate);
    the circular DOFs are added explicitly with wrapped differences. Cost
    O(N M D) flops, O(N M) memory.
    """
    x = np.atleast_2d(np.asarray(x, float))
    y = np.atleast_2d(np.asarray(y, float))
    lin = ~circular
    s = 1.0 / np.sqrt(var[lin])
    c = y[:, lin].mean(axis=0)
    a = (x[:, lin] - c) * s
    b = (y[:, lin] - c) * s
    d2 = a @ b.T
    d2 *= -2.0
    d2 += np.sum(a * a, 1)[:, None]
    d2 += np.sum(b * b, 1)[None, :]
    np.maximum(d2, 0.0, out=d2)
    for j in np.flatnonzero(circular):
        dj = np.subtract.outer(x[:, j], y[:, j])
        dj -= (2 * np.pi) * np.rint(dj / (2 * np.pi))  # wrapped to [-pi, pi]
        dj *= dj
        dj /= var[j]
        d2 += dj
    return d2


def _lse_rows(a: np.ndarray) -> np.ndarray:
    m = np.max(a, axis=1, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    with np.errstate(divide="ignore"):
        return (m + np.log(np.sum(np.exp(a - m), axis=1, keepdims=True)))[:, 0]


@dataclass
class RandomWalk:
    r"""The random walk :math:`\mathcal N(x_{k-1}, \mathrm{scale} \cdot \Delta)` on a body model's state.

    Parameters
    ----------
    variances : (D,) diagonal of :math:`\Delta` (m^2, rad^2), per frame at ``scale = 1``.
    circular : (D,) bool, DOFs whose difference wraps at :math:`\pm\pi`.
    lower, upper : (D,) limits used by :meth:`clip` (circular DOFs are wrapped instead).
    scale : per-frame multiplier of the variances.
    """

    variances: np.ndarray
    circular: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    scale: float = 1.0
    _var: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        self.variances = np.asarray(self.variances, float)
        self.circular = np.asarray(self.circular, bool)
        self.lower = np.asarray(self.lower, float)
        self.upper = np.asarray(self.upper, float)
        if np.any(self.variances <= 0) or self.scale <= 0:
            raise ValueError("variances and scale must be positive")
        self._var = self.variances * float(self.scale)

    @classmethod
    def for_model(
        cls,
        model,
        scale: float = 1.0,
        translation: float = TRANSLATION_VARIANCE,
        rotation: float = ROTATION_VARIANCE,
    ):
        """Table 2 dynamics for a :class:`~ambicap.body.BodyModel` (variances times ``scale``)."""
        return cls(
            table2_variances(model, translation, rotation),
            model.is_circular.copy(),
            model.lower.copy(),
            model.upper.copy(),
            scale,
        )

    @property
    def dim(self) -> int:
        return self.variances.shape[0]

    @property
    def cov_diag(self) -> np.ndarray:
        """The per-frame variances ``scale * variances``, ``(D,)``."""
        return self._var

    @property
    def cov(self) -> np.ndarray:
        return np.diag(self._var)

    def clip(self, x: np.ndarray) -> np.ndarray:
        """Circular DOFs wrapped to :math:`(-\\pi, \\pi]`, the others clipped to the limits."""
        x = np.array(x, float, copy=True)
        lin = ~self.circular
        x[..., lin] = np.clip(x[..., lin], self.lower[lin], self.upper[lin])
        x[..., self.circular] = wrap_angle(x[..., self.circular])
        return x

    def sample(self, x_prev: np.ndarray, rng: np.random.Generator, var: np.ndarray | None = None) -> np.ndarray:
        r""":math:`x^{(i)} \sim \mathcal N(x_{k-1}^{(i)}, \Delta)`, clipped, ``(N, D)`` (``var``: other variances)."""
        mean = np.atleast_2d(x_prev)
        v = self._var if var is None else np.asarray(var, float)
        return self.clip(mean + rng.standard_normal(mean.shape) * np.sqrt(v))

    def logpdf(self, x: np.ndarray, x_prev: np.ndarray) -> np.ndarray:
        r""":math:`\log \mathcal N(x^{(i)}; x_{k-1}^{(i)}, \Delta)`, row against row (or against one state)."""
        return diag_gaussian_logpdf(x, x_prev, self._var, self.circular)

    def logpdf_mixture(self, x: np.ndarray, x_prev: np.ndarray, logw_prev: np.ndarray | None = None) -> np.ndarray:
        r"""Predictive log-density :math:`\log \sum_j W^{(j)} \mathcal N(x^{(i)}; x^{(j)}_{k-1}, \Delta)`, ``(N,)``.

        ``logw_prev`` are the previous cloud's log-weights (normalised here;
        uniform if ``None``). O(N M' D) through :func:`pairwise_sqdist`, M' the
        components within 40 nats of the heaviest.
        """
        x_prev = np.atleast_2d(x_prev)
        M = x_prev.shape[0]
        if logw_prev is None:
            logw = np.full(M, -np.log(M))
        else:
            logw = np.asarray(logw_prev, float)
            logw = logw - _lse_rows(logw[None, :])[0]
        # Components below e^-40 of the heaviest change the sum by < 1e-15
        # relative; after layer 2 most weights are that small, so dropping
        # them cuts the O(N M D) cost by one to two orders of magnitude.
        keep = np.isfinite(logw) & (logw > np.max(logw) - 40.0)
        d2 = pairwise_sqdist(x, x_prev[keep], self._var, self.circular)
        const = -0.5 * np.sum(np.log(self._var)) - 0.5 * self.dim * _LOG2PI
        return _lse_rows(-0.5 * d2 + logw[keep][None, :]) + const


@dataclass
class GaussianPrior:
    r"""The prior :math:`p(x_0) = \mathcal N(x_0, \mathrm{diag}(v))` of the importance function (section 3.1).

    ``mean`` is a default configuration (``BodyModel.default_state()``,
    possibly moved to where people enter the room); ``var`` defaults to the
    dynamics' per-frame :math:`\Delta`, as in the paper.
    """

    mean: np.ndarray
    var: np.ndarray
    circular: np.ndarray
    clip_fn: Callable[[np.ndarray], np.ndarray] | None = None

    def __post_init__(self):
        self.mean = np.asarray(self.mean, float)
        self.var = np.asarray(self.var, float)
        self.circular = np.asarray(self.circular, bool)

    @classmethod
    def around(cls, mean: np.ndarray, dynamics: RandomWalk, var: np.ndarray | None = None) -> GaussianPrior:
        return cls(mean, dynamics.cov_diag.copy() if var is None else var, dynamics.circular.copy(), dynamics.clip)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        x = self.mean + rng.standard_normal((n, self.mean.shape[0])) * np.sqrt(self.var)
        return self.clip_fn(x) if self.clip_fn is not None else x

    def logpdf(self, x: np.ndarray) -> np.ndarray:
        return diag_gaussian_logpdf(x, self.mean, self.var, self.circular)

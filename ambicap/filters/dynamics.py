r"""Random-walk and constant-velocity dynamics, and the Gaussian prior of the body state.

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

Constant velocity
-----------------
:class:`ConstantVelocity` (``TrackerConfig.dynamics = "constant_velocity"``)
adds a drift to the random walk,

.. math::  p(x_k \mid x_{k-1}) = \mathcal N(x_k;\, x_{k-1} + v_{k-1}, \Delta),
           \qquad v_{k-1} = \gamma\, (\hat x_{k-1} - \hat x_{k-2}),

with the velocity (per frame) estimated from the last two posterior means
:math:`\hat x` of the cloud (yaw difference wrapped) and damped by
:math:`\gamma \in [0, 1]` (``damping``, default 0.5: a velocity estimated
from two noisy means is half trusted; :math:`\gamma = 0` is the random
walk). The state is not augmented with a velocity (the filters' proposals
draw particle-wise from ``sample(x_prev)``, and a 44-D state would halve
what 400 particles can explore); one shared velocity per cloud is the
simplest form that fits. The filters call :meth:`ConstantVelocity.observe`
with each frame's posterior mean (and whether the cloud was re-initialised,
which forgets the velocity: the state jumped), and :meth:`recentre` when the
tracker moves the cloud onto a refined estimate. Within one frame the drift
is fixed, so every density the filters evaluate (the layer-1 mixture
:math:`q` and the target's :math:`p(x \mid x_{k-1})` in ICONDENSATION and
the hybrid filter, the hybrid's layer-2 predictive mixture
:math:`\sum_j W_j \mathcal N(x; x_{k-1}^{(j)} + v, \Delta)`) is the
density the particles were drawn from. The annealed filter's diffusion
between layers is no motion and takes no drift (``drift=False``).
Measured on six scenes (``docs/decisions/filters.md``,
"Dynamics"): no gain beyond the seed-to-seed spread except on the fastest
clip, more jitter with the image cues; the trackers' default stays the
random walk.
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
    "ConstantVelocity",
    "DYNAMICS_KINDS",
    "make_dynamics",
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
        **fields,
    ):
        """Table 2 dynamics for a :class:`~ambicap.body.BodyModel` (variances times ``scale``).

        ``fields`` are further fields of a subclass (e.g. ``damping`` of :class:`ConstantVelocity`).
        """
        return cls(
            table2_variances(model, translation, rotation),
            model.is_circular.copy(),
            model.lower.copy(),
            model.upper.copy(),
            scale,
            **fields,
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

    # ------------------------------------------------ drift (none for the random walk)
    def predicted(self, x_prev: np.ndarray) -> np.ndarray:
        r"""The mean of :math:`p(x_k \mid x_{k-1})` for each row of ``x_prev``: ``x_prev`` itself here."""
        return np.atleast_2d(x_prev)

    def observe(self, mean: np.ndarray, reinitialised: bool = False) -> None:
        """A frame's posterior mean ``(D,)`` (the constant-velocity dynamics estimate their drift from it)."""

    def recentre(self, delta: np.ndarray) -> None:
        """The last posterior mean was moved by ``delta`` ``(D,)`` (the tracker's refinement)."""

    def reset(self) -> None:
        """Forget the past (a filter's reset)."""

    def sample(
        self, x_prev: np.ndarray, rng: np.random.Generator, var: np.ndarray | None = None, drift: bool = True
    ) -> np.ndarray:
        r""":math:`x^{(i)} \sim \mathcal N(x_{k-1}^{(i)} [+ v], \Delta)`, clipped, ``(N, D)``.

        ``var`` overrides the variances; ``drift=False`` leaves out the drift
        (a diffusion that is not a motion, as between annealing layers).
        """
        mean = self.predicted(x_prev) if drift else np.atleast_2d(x_prev)
        v = self._var if var is None else np.asarray(var, float)
        return self.clip(mean + rng.standard_normal(mean.shape) * np.sqrt(v))

    def logpdf(self, x: np.ndarray, x_prev: np.ndarray) -> np.ndarray:
        r""":math:`\log \mathcal N(x^{(i)}; x_{k-1}^{(i)} [+ v], \Delta)`, row against row (or against one state)."""
        return diag_gaussian_logpdf(x, self.predicted(x_prev), self._var, self.circular)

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
        d2 = pairwise_sqdist(x, self.predicted(x_prev[keep]), self._var, self.circular)
        const = -0.5 * np.sum(np.log(self._var)) - 0.5 * self.dim * _LOG2PI
        return _lse_rows(-0.5 * d2 + logw[keep][None, :]) + const


@dataclass
class ConstantVelocity(RandomWalk):
    r"""The random walk with a drift :math:`v = \gamma (\hat x_{k-1} - \hat x_{k-2})` (see the module docstring).

    damping : :math:`\gamma`, in [0, 1].
    The drift is zero until two posterior means have been observed, and after
    a re-initialisation or :meth:`reset`. Predicted means are not clipped
    (the samples are).
    """

    damping: float = 0.5
    velocity: np.ndarray = field(init=False, repr=False)
    _last: np.ndarray | None = field(init=False, repr=False, default=None)
    _before: np.ndarray | None = field(init=False, repr=False, default=None)

    def __post_init__(self):
        super().__post_init__()
        if not 0.0 <= float(self.damping) <= 1.0:
            raise ValueError(f"damping must be in [0, 1], not {self.damping!r}")
        self.reset()

    def reset(self) -> None:
        self.velocity = np.zeros(self.dim)
        self._last = self._before = None

    def _update_velocity(self) -> None:
        if self._last is None or self._before is None:
            self.velocity = np.zeros(self.dim)
        else:
            self.velocity = float(self.damping) * _diff(self._last, self._before, self.circular)

    def observe(self, mean: np.ndarray, reinitialised: bool = False) -> None:
        mean = np.asarray(mean, float).reshape(-1)
        if reinitialised or not np.all(np.isfinite(mean)):
            self._before = None
        else:
            self._before = self._last
        self._last = mean.copy() if np.all(np.isfinite(mean)) else None
        self._update_velocity()

    def recentre(self, delta: np.ndarray) -> None:
        if self._last is not None:
            self._last = self._last + np.asarray(delta, float).reshape(-1)
            self._update_velocity()

    def predicted(self, x_prev: np.ndarray) -> np.ndarray:
        return np.atleast_2d(x_prev) + self.velocity


#: ``TrackerConfig.dynamics`` values
DYNAMICS_KINDS = ("random_walk", "constant_velocity")


#: damping of the constant-velocity drift that :func:`make_dynamics` uses by default
CV_DAMPING = 0.5


def make_dynamics(kind: str, model, scale: float = 1.0, damping: float | None = None) -> RandomWalk:
    """``"random_walk"`` (:class:`RandomWalk`) or ``"constant_velocity"`` (:class:`ConstantVelocity`) for a model.

    ``damping`` of the drift: :data:`CV_DAMPING` if None.
    """
    if kind == "random_walk":
        return RandomWalk.for_model(model, scale=scale)
    if kind == "constant_velocity":
        return ConstantVelocity.for_model(model, scale=scale, damping=CV_DAMPING if damping is None else damping)
    raise ValueError(f"dynamics must be one of {', '.join(DYNAMICS_KINDS)}, not {kind!r}")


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

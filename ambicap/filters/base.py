r"""The interface shared by every filter: per-frame evidence in, a weighted cloud out.

A filter approximates the filtering distribution :math:`p(x_k \mid z_{1:k})`
of the body state by a weighted cloud :math:`\{x_k^{(i)}, W_k^{(i)}\}`. The
model (dynamics, prior, likelihood) is kept apart from the algorithm, as in
Chopin's ``particles`` library: a filter receives, for every frame,

* ``FrameEvidence.log_likelihood``: a callable ``(N, D) -> (N,)`` returning
  :math:`\log p(z_k \mid x)` up to a constant (a closure over the frame's
  images, built by ``ambicap.likelihood``);
* ``FrameEvidence.candidates``: ``(K, D)`` IK configurations :math:`x^D_j`
  computed from the detected head and hands (``ambicap.ik``); ``K = 0`` when
  nothing was detected;

and returns an :class:`Estimate`. ``NaN`` log-likelihoods are treated as
``-inf`` (a state the likelihood cannot score gets zero weight).

Summaries
---------
Mean and covariance are the weighted moments
:math:`\mu = \sum_i W^{(i)} x^{(i)}`,
:math:`\Sigma = \sum_i W^{(i)} (x^{(i)} - \mu)(x^{(i)} - \mu)^T`, except for
circular DOFs (the root yaw), whose mean is the circular mean
:math:`\operatorname{atan2}(\sum_i W^{(i)} \sin\theta_i, \sum_i W^{(i)} \cos\theta_i)`
and whose deviations are wrapped to :math:`(-\pi, \pi]` before the outer
products (Mardia and Jupp, *Directional Statistics*, 2000, ch. 2).

Cost accounting
---------------
Each estimate reports ``n_likelihood_evals``, the number of states passed to
the likelihood during that step: the likelihood dominates the cost of a real
tracker, so filters are compared at equal evaluations per frame
(:func:`~ambicap.filters.registry.particles_for_budget`: the hybrid filter evaluates 2N states a frame,
the annealed filter M N, SIR and ICONDENSATION N).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .qmc import wrap_angle
from .resampling import ess, exp_and_normalise, normalise_log

__all__ = [
    "FrameEvidence",
    "Estimate",
    "ParticleFilter",
    "weighted_mean",
    "weighted_cov",
]

LogLikelihood = Callable[[np.ndarray], np.ndarray]


@dataclass
class FrameEvidence:
    """What one frame offers the filter: a log-likelihood closure and IK candidates ``(K, D)``."""

    log_likelihood: LogLikelihood
    candidates: np.ndarray | None = None

    def candidate_array(self, n_dof: int) -> np.ndarray:
        """The candidates as a ``(K, D)`` float array (``(0, D)`` if none)."""
        if self.candidates is None:
            return np.empty((0, n_dof))
        c = np.asarray(self.candidates, float).reshape(-1, n_dof)
        return c[np.all(np.isfinite(c), axis=1)]


def weighted_mean(x: np.ndarray, W: np.ndarray, circular: np.ndarray) -> np.ndarray:
    """Weighted mean ``(D,)`` of a cloud ``(N, D)``, circular mean on the ``circular`` mask."""
    mu = W @ x
    if np.any(circular):
        th = x[:, circular]
        mu[circular] = np.arctan2(W @ np.sin(th), W @ np.cos(th))
    return mu


def weighted_cov(x: np.ndarray, W: np.ndarray, mu: np.ndarray, circular: np.ndarray) -> np.ndarray:
    """Weighted covariance ``(D, D)`` around ``mu`` (deviations wrapped on ``circular``)."""
    d = x - mu
    if np.any(circular):
        d[:, circular] = wrap_angle(d[:, circular])
    return (d * W[:, None]).T @ d


@dataclass
class Estimate:
    """The filter's output for one frame.

    particles : (N, D) the weighted cloud.
    log_weights : (N,) normalised log-weights (``logsumexp == 0``).
    log_likelihoods : (N,) log-likelihood of each particle of the cloud.
    mean, cov : weighted moments (circular mean for the yaw).
    ess : effective sample size of the cloud, in [1, N].
    max_log_likelihood, mean_log_likelihood : max and plain mean of
        ``log_likelihoods`` over the cloud (a tracker flags a frame whose best
        particle explains the images badly).
    n_likelihood_evals : states scored by the likelihood during the step.
    reinitialised : the step (re)initialised the cloud from the IK and prior
        components instead of propagating the previous one.
    info : filter-specific diagnostics (layer-1 ESS, annealing exponents, ...).
    """

    particles: np.ndarray
    log_weights: np.ndarray
    log_likelihoods: np.ndarray
    mean: np.ndarray
    cov: np.ndarray
    ess: float
    max_log_likelihood: float
    mean_log_likelihood: float
    n_likelihood_evals: int
    reinitialised: bool = False
    info: dict = field(default_factory=dict)

    @property
    def weights(self) -> np.ndarray:
        return np.exp(self.log_weights)

    @property
    def n_particles(self) -> int:
        return self.particles.shape[0]

    @property
    def map_particle(self) -> np.ndarray:
        """The particle of largest weight, ``(D,)``."""
        return self.particles[int(np.argmax(self.log_weights))]


class ParticleFilter:
    """Common state and helpers; subclasses implement :meth:`step`.

    Parameters
    ----------
    model : the :class:`~ambicap.body.BodyModel` (state layout, limits).
    dynamics : a :class:`~ambicap.filters.dynamics.RandomWalk`; Table 2 if ``None``.
    n_particles : cloud size N.
    seed : int, ``None`` or a ``numpy.random.Generator``; every random draw of
        the filter (Sobol scrambling included) comes from it.
    prior_mean : mean :math:`x_0` of the prior; ``model.default_state()`` if ``None``.
    prior_var : variances of the prior; the dynamics' per-frame ones if ``None``.
    resampling : ``"systematic"`` (default), ``"stratified"`` or ``"multinomial"``.
    """

    #: likelihood evaluations per particle and frame
    evals_per_particle: int = 1
    name: str = "filter"

    def __init__(
        self,
        model,
        dynamics=None,
        n_particles: int = 400,
        seed=None,
        prior_mean=None,
        prior_var=None,
        resampling: str = "systematic",
        initial_state=None,
    ):
        from .dynamics import GaussianPrior, RandomWalk

        self.model = model
        self.dynamics = RandomWalk.for_model(model) if dynamics is None else dynamics
        if self.dynamics.dim != model.n_dof:
            raise ValueError(f"dynamics has {self.dynamics.dim} DOF, the model {model.n_dof}")
        self.n_particles = int(n_particles)
        if self.n_particles < 2:
            raise ValueError("n_particles must be at least 2")
        mean = model.default_state() if prior_mean is None else np.asarray(prior_mean, float)
        self.prior = GaussianPrior.around(mean, self.dynamics, prior_var)
        self.resampling = resampling
        self.circular = np.asarray(model.is_circular, bool)
        self.reset(seed, initial_state)

    # ----------------------------------------------------------------- state
    def reset(self, seed=None, initial_state=None) -> None:
        """Forget the past; restart the random stream from ``seed``.

        With ``initial_state`` (D,), the cloud starts as N copies of it (a
        known start); without, the first :meth:`step` initialises the cloud
        itself (from the prior, or from the IK candidates for the filters
        that use them).
        """
        self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self.frame = 0
        self.particles: np.ndarray | None
        self.log_weights: np.ndarray | None
        if initial_state is None:
            self.particles = None
            self.log_weights = None
        else:
            x0 = self.dynamics.clip(np.asarray(initial_state, float).reshape(1, -1))
            self.particles = np.repeat(x0, self.n_particles, axis=0)
            self.log_weights = np.full(self.n_particles, -np.log(self.n_particles))
        self._on_reset()

    def _on_reset(self) -> None:
        pass

    @property
    def initialised(self) -> bool:
        return self.particles is not None

    def _previous(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The previous cloud ``(N, D)`` and its log-weights ``(N,)``, or None before the first step."""
        if self.particles is None or self.log_weights is None:
            return None
        return self.particles, self.log_weights

    def recentre(self, delta: np.ndarray) -> None:
        """Translate the posterior cloud by ``delta`` (D,), weights kept, states clipped to the limits.

        The tracker recentres the cloud on a locally refined estimate
        (:mod:`ambicap.refine`) so that the next frame's proposal starts there:
        the posterior's spread is kept, its mean moved to the refined mode.
        """
        if self.particles is None:
            return
        self.particles = self.dynamics.clip(self.particles + np.asarray(delta, float).reshape(1, -1))

    def step(self, evidence: FrameEvidence) -> Estimate:  # pragma: no cover - abstract
        raise NotImplementedError

    def run(self, evidences) -> list[Estimate]:
        """Step through an iterable of :class:`FrameEvidence`, returning every estimate."""
        return [self.step(ev) for ev in evidences]

    # --------------------------------------------------------------- helpers
    def _loglik(self, evidence: FrameEvidence, x: np.ndarray) -> np.ndarray:
        if x.shape[0] == 0:
            return np.empty(0)
        ll = np.asarray(evidence.log_likelihood(x), float).reshape(-1)
        if ll.shape[0] != x.shape[0]:
            raise ValueError(f"log_likelihood returned {ll.shape[0]} values for {x.shape[0]} states")
        self._evals += x.shape[0]
        return np.where(np.isnan(ll), -np.inf, ll)

    def _begin(self) -> None:
        self._evals = 0

    def _estimate(self, x, lw, ll, reinitialised=False, **info) -> Estimate:
        lw = normalise_log(lw)
        W = exp_and_normalise(lw)
        mu = weighted_mean(x, W, self.circular)
        cov = weighted_cov(x, W, mu, self.circular)
        finite = ll[np.isfinite(ll)]
        self.particles, self.log_weights = x, lw
        self.frame += 1
        return Estimate(
            particles=x,
            log_weights=lw,
            log_likelihoods=ll,
            mean=mu,
            cov=cov,
            ess=ess(W),
            max_log_likelihood=float(np.max(ll)) if ll.size else -np.inf,
            mean_log_likelihood=float(np.mean(finite)) if finite.size else -np.inf,
            n_likelihood_evals=int(self._evals),
            reinitialised=bool(reinitialised),
            info=info,
        )

"""Particle filters for articulated body tracking, behind one interface.

``HybridFilter`` (Fontmarty, Lerasle and Danès, ICIP 2008: IK-driven
importance sampling then covariance-scaled QMC sampling), ``AnnealedFilter``
(Deutscher et al. 2000/2005), ``SIRFilter`` (CONDENSATION) and
``ICondensationFilter`` (Isard and Blake 1998) all take a
:class:`FrameEvidence` per frame and return an :class:`Estimate`; the model
(``RandomWalk`` dynamics, ``GaussianPrior``) is separate from the algorithms,
and the kernels (``resampling``, ``qmc``) are plain functions.
"""

from . import qmc, resampling
from .annealed import AnnealedFilter, survival_exponent
from .base import (
    Estimate,
    FrameEvidence,
    ParticleFilter,
    evals_per_particle,
    particles_for_budget,
    weighted_cov,
    weighted_mean,
)
from .dynamics import GaussianPrior, RandomWalk, table2_variances
from .hybrid import HybridFilter
from .icondensation import ICondensationFilter
from .sir import SIRFilter

FILTERS = {
    "hybrid": HybridFilter,
    "annealed": AnnealedFilter,
    "apf": AnnealedFilter,
    "sir": SIRFilter,
    "condensation": SIRFilter,
    "icondensation": ICondensationFilter,
}


def make_filter(kind: str, model, evals_per_frame: int | None = None, n_particles: int | None = None, **kwargs):
    """Build a filter by name, sizing its cloud from a per-frame likelihood budget.

    ``make_filter("annealed", model, evals_per_frame=2000, n_layers=5)`` gives
    an APF of 400 particles; ``make_filter("hybrid", model, 800)`` a hybrid
    filter of 400. Give either ``evals_per_frame`` or ``n_particles``.
    """
    try:
        cls = FILTERS[kind.lower()]
    except KeyError:
        raise ValueError(f"unknown filter {kind!r}; choose one of {sorted(FILTERS)}") from None
    if (evals_per_frame is None) == (n_particles is None):
        raise ValueError("give exactly one of evals_per_frame and n_particles")
    if n_particles is None:
        n_particles = particles_for_budget(evals_per_frame, kind, kwargs.get("n_layers", 5))
    return cls(model, n_particles=n_particles, **kwargs)


__all__ = [
    "AnnealedFilter",
    "Estimate",
    "FILTERS",
    "FrameEvidence",
    "GaussianPrior",
    "HybridFilter",
    "ICondensationFilter",
    "ParticleFilter",
    "RandomWalk",
    "SIRFilter",
    "evals_per_particle",
    "make_filter",
    "particles_for_budget",
    "qmc",
    "resampling",
    "survival_exponent",
    "table2_variances",
    "weighted_cov",
    "weighted_mean",
]

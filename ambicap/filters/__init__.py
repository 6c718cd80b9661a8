"""Particle filters for articulated body tracking, behind one interface.

``HybridFilter`` (Fontmarty, Lerasle and Danès, ICIP 2008: IK-driven
importance sampling then covariance-scaled QMC sampling), ``AnnealedFilter``
(Deutscher et al. 2000/2005), ``SIRFilter`` (CONDENSATION) and
``ICondensationFilter`` (Isard and Blake 1998) all take a
:class:`FrameEvidence` per frame and return an :class:`Estimate`; the model
(``RandomWalk`` dynamics, ``GaussianPrior``) is separate from the algorithms,
and the kernels (``resampling``, ``qmc``, and the hybrid filter's two
layers, :mod:`.layer1` and :mod:`.layer2`, which ICONDENSATION and the hybrid
filter share) are plain functions. Names,
options and likelihood cost of the filters live in one table,
:data:`~ambicap.filters.registry.FILTER_SPECS`, read by :func:`make_filter`.
"""

from . import layer1, layer2, qmc, resampling
from .annealed import AnnealedFilter, survival_exponent
from .base import (
    Estimate,
    FrameEvidence,
    ParticleFilter,
    weighted_cov,
    weighted_mean,
)
from .dynamics import GaussianPrior, RandomWalk, table2_variances
from .hybrid import HybridFilter
from .icondensation import ICondensationFilter
from .registry import FILTER_SPECS, FilterSpec, evals_per_particle, filter_names, filter_spec, particles_for_budget
from .sir import SIRFilter

#: name or alias -> filter class (read from :data:`FILTER_SPECS`)
FILTERS = {name: spec.cls for spec in FILTER_SPECS for name in spec.names}


def make_filter(kind: str, model, evals_per_frame: int | None = None, n_particles: int | None = None, **options):
    """Build a filter by name, sizing its cloud from a per-frame likelihood budget.

    ``make_filter("annealed", model, evals_per_frame=2000, n_layers=5)`` gives
    an APF of 400 particles; ``make_filter("hybrid", model, 800)`` a hybrid
    filter of 400. Give either ``evals_per_frame`` or ``n_particles``; every
    other keyword is an option of that filter (``TypeError`` naming the
    filter and the option if it takes no such option).
    """
    spec = filter_spec(kind)
    if (evals_per_frame is None) == (n_particles is None):
        raise ValueError("give exactly one of evals_per_frame and n_particles")
    spec.check_options(options)
    if evals_per_frame is not None:
        n_particles = int(evals_per_frame) // spec.evals_per_particle(options)
        if n_particles < 2:
            raise ValueError(f"a budget of {evals_per_frame} evaluations is too small for {kind!r}")
    if n_particles is None:  # excluded above; narrows the type
        raise ValueError("give exactly one of evals_per_frame and n_particles")
    return spec.cls(model, n_particles=n_particles, **options)


__all__ = [
    "AnnealedFilter",
    "Estimate",
    "FILTERS",
    "FILTER_SPECS",
    "FilterSpec",
    "FrameEvidence",
    "GaussianPrior",
    "HybridFilter",
    "ICondensationFilter",
    "ParticleFilter",
    "RandomWalk",
    "SIRFilter",
    "evals_per_particle",
    "filter_names",
    "filter_spec",
    "make_filter",
    "particles_for_budget",
    "layer1",
    "layer2",
    "qmc",
    "resampling",
    "survival_exponent",
    "table2_variances",
    "weighted_cov",
    "weighted_mean",
]

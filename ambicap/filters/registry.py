"""The one table of particle filters: names, aliases, classes, options and cost.

Every place that turns a filter name into something (``make_filter``, the
likelihood budget of :func:`particles_for_budget`, the validation of
``TrackerConfig.filter`` and ``TrackerConfig.filter_options``) reads
:data:`FILTER_SPECS`. A filter's *options* are the keyword-only parameters of
its constructor (the shared ones, ``dynamics``, ``n_particles``, ``seed``,
``prior_mean``, ... included); an option the filter does not take is an error
naming the filter and the option, never silently dropped.

The cost of a filter is counted in likelihood evaluations per particle and
frame, since the likelihood dominates a real tracker's time: the hybrid
filter scores 2N states a frame (N per layer), the annealed filter M N (M
layers), SIR and ICONDENSATION N.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from .annealed import AnnealedFilter
from .base import ParticleFilter
from .hybrid import HybridFilter
from .icondensation import ICondensationFilter
from .sir import SIRFilter

__all__ = ["FILTER_SPECS", "FilterSpec", "evals_per_particle", "filter_names", "filter_spec", "particles_for_budget"]

#: Constructor parameters that are not options (given positionally by ``make_filter``).
_NOT_OPTIONS = ("self", "model")


def _fixed(n: int) -> Callable[[Mapping[str, Any]], int]:
    return lambda options: n


@dataclass(frozen=True)
class FilterSpec:
    """One filter kind.

    name : canonical name (``"hybrid"``, ``"annealed"``, ``"sir"``, ``"icondensation"``).
    cls : the :class:`~ambicap.filters.base.ParticleFilter` subclass.
    aliases : other accepted names (the CLI's short ones among them).
    cost : likelihood evaluations per particle and frame, from the options
        (the annealed filter's depends on ``n_layers``).
    """

    name: str
    cls: type[ParticleFilter]
    aliases: tuple[str, ...] = ()
    cost: Callable[[Mapping[str, Any]], int] = field(default=_fixed(1))

    @property
    def names(self) -> tuple[str, ...]:
        return (self.name, *self.aliases)

    @property
    def options(self) -> tuple[str, ...]:
        """Keyword parameters of the filter's constructor, in signature order.

        A constructor that passes ``**options`` on to its base class's (the hybrid filter's, to
        ICONDENSATION's) takes that one's options too.
        """
        names: list[str] = []
        for klass in self.cls.__mro__:
            if "__init__" not in vars(klass):
                continue
            params = inspect.signature(vars(klass)["__init__"]).parameters.values()
            names += [p.name for p in params if p.name not in (*_NOT_OPTIONS, *names) and p.kind is not p.VAR_KEYWORD]
            if not any(p.kind is p.VAR_KEYWORD for p in params):
                break
        return tuple(names)

    @property
    def defaults(self) -> dict[str, Any]:
        """Option -> its default, from the constructor of the class in the hierarchy that takes it."""
        out: dict[str, Any] = {}
        for klass in self.cls.__mro__:
            if "__init__" not in vars(klass):
                continue
            params = inspect.signature(vars(klass)["__init__"]).parameters.values()
            out.update({p.name: p.default for p in params if p.name in self.options and p.name not in out})
            if not any(p.kind is p.VAR_KEYWORD for p in params):
                break
        return out

    def check_options(self, options: Mapping[str, Any]) -> None:
        """Raise ``TypeError`` naming the filter and the first option it does not take."""
        known = self.options
        for key in options:
            if key not in known:
                raise TypeError(f"filter {self.name!r} has no option {key!r}; its options are {', '.join(known)}")

    def evals_per_particle(self, options: Mapping[str, Any] | None = None) -> int:
        return int(self.cost(options or {}))


FILTER_SPECS: tuple[FilterSpec, ...] = (
    FilterSpec("hybrid", HybridFilter, (), _fixed(2)),
    FilterSpec("annealed", AnnealedFilter, ("apf",), lambda o: int(o.get("n_layers", 5))),
    FilterSpec("sir", SIRFilter, ("condensation",), _fixed(1)),
    FilterSpec("icondensation", ICondensationFilter, ("icond",), _fixed(1)),
)

_BY_NAME = {n: spec for spec in FILTER_SPECS for n in spec.names}


def filter_names() -> tuple[str, ...]:
    """Every accepted filter name, aliases included."""
    return tuple(_BY_NAME)


def filter_spec(kind: str) -> FilterSpec:
    """The :class:`FilterSpec` of a name or alias (case-insensitive); ``ValueError`` if unknown."""
    try:
        return _BY_NAME[str(kind).lower()]
    except KeyError:
        raise ValueError(f"unknown filter {kind!r}; choose one of {', '.join(_BY_NAME)}") from None


def evals_per_particle(kind: str, n_layers: int = 5) -> int:
    """Likelihood evaluations per particle and frame of a filter kind.

    ``"hybrid"`` 2 (two layers), ``"annealed"``/``"apf"`` ``n_layers``,
    ``"sir"``/``"condensation"`` and ``"icondensation"``/``"icond"`` 1.
    """
    return filter_spec(kind).evals_per_particle({"n_layers": n_layers})


def particles_for_budget(evals_per_frame: int, kind: str, n_layers: int = 5) -> int:
    """Cloud size N giving at most ``evals_per_frame`` likelihood evaluations per frame.

    The hybrid filter's re-initialisation may add up to ``alpha N`` evaluations
    on a frame where the track collapsed; :attr:`Estimate.n_likelihood_evals`
    reports what was actually spent.
    """
    n = int(evals_per_frame) // evals_per_particle(kind, n_layers)
    if n < 2:
        raise ValueError(f"a budget of {evals_per_frame} evaluations is too small for {kind!r}")
    return n

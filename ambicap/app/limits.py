"""How many particles the memory of this machine allows, checked before a run starts.

A step of a filter holds, per particle,

* a few copies of the state vector (the cloud, its predecessor, the proposal,
  the mixture draws): ``_STATE_COPIES * D`` float64;
* the likelihood's :class:`~ambicap.likelihood.Cloud` of the new and of the
  previous cloud: the 17 keypoints (3 float64 each), a rotation and an origin
  (12 float64) per kinematic frame and per cone segment;
* per camera and likelihood term, one float64 per particle.

The hybrid filter's layer 2 also evaluates the predictive density of every
layer-2 draw, a mixture over the N previous particles
(:meth:`~ambicap.filters.dynamics.RandomWalk.logpdf_mixture`): an (M, N)
matrix of distances, its log-densities and their exponential, a few float64
per pair (48 bytes are allowed). That quadratic term bounds the hybrid filter
long before the linear one.

The estimate is compared with the memory the system reports available
(``MemAvailable`` of ``/proc/meminfo``, else ``sysconf``), leaving
``_HEADROOM`` of it for the images, the cue front end and the writers. The
hard cap of :data:`ambicap.tracker.tracker.MAX_PARTICLES` applies on top.
"""

from __future__ import annotations

import math
import os

from ambicap.body import BodyModel
from ambicap.filters import filter_spec
from ambicap.tracker import TrackerConfig
from ambicap.tracker.tracker import ConfigError

_FLOAT = 8  # bytes of a float64
_STATE_COPIES = 8
_CLOUDS = 2
_TERMS = 4  # silhouette, dual, parts, facing
_PAIR_BYTES = 48  # per (layer-2 draw, previous particle) pair of the hybrid filter's predictive density
_HEADROOM = 0.7  # fraction of the available memory the particles may take


def particle_bytes(config: TrackerConfig, n_cameras: int) -> tuple[float, float]:
    """Bytes of a filter step: ``(linear, quadratic)`` with ``total = linear * N + quadratic * N**2``.

    ``config`` gives the model, the filter and its options (``n_layer2`` of the hybrid filter);
    ``n_cameras`` the tracked cameras.
    """
    model = BodyModel(kind="upper" if config.model == "upper" else "full")
    cloud = _FLOAT * (3 * 17 + 12 * model.n_frames + 12 * len(model.segments))
    linear = _FLOAT * _STATE_COPIES * model.n_dof + _CLOUDS * cloud + _FLOAT * _TERMS * max(1, n_cameras)
    quadratic = 0.0
    if filter_spec(config.filter).name == "hybrid":
        n_layer2 = config.filter_options.get("n_layer2")
        if n_layer2 is None:
            quadratic = _PAIR_BYTES
        else:
            linear += _PAIR_BYTES * int(n_layer2)
    return float(linear), quadratic


def available_memory() -> int | None:
    """Bytes of memory the system can give without swapping (``MemAvailable``), or None when it does not say."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def max_particles(config: TrackerConfig, n_cameras: int, memory: int | None = None) -> int | None:
    """Most particles of ``config``'s model and filter that fit in ``memory`` bytes (default: available), or None."""
    memory = available_memory() if memory is None else memory
    if memory is None:
        return None
    a, b = particle_bytes(config, n_cameras)
    budget = _HEADROOM * memory
    n = budget / a if b == 0 else (-a + math.sqrt(a * a + 4 * b * budget)) / (2 * b)
    return int(n)


def check_particle_memory(config: TrackerConfig, n_cameras: int, memory: int | None = None) -> None:
    """Raise :class:`~ambicap.tracker.tracker.ConfigError` (field ``particles``) when the particles do not fit.

    ``memory``: bytes available (default :func:`available_memory`; no check when unknown).
    """
    memory = available_memory() if memory is None else memory
    limit = None if memory is None else max_particles(config, n_cameras, memory)
    if memory is None or limit is None or config.particles <= limit:
        return
    a, b = particle_bytes(config, n_cameras)
    need = a * config.particles + b * config.particles**2
    raise ConfigError(
        "particles",
        f"{config.particles} particles of the {config.filter} filter need about {_gib(need)} of memory, "
        f"{_gib(memory)} is available; use at most {limit}",
    )


def _gib(n: float) -> str:
    return f"{n / 2**30:.1f} GiB"

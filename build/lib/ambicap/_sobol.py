"""Scrambled Sobol points from ``scipy.stats.qmc``, memoised on disk.

The body model's surface points (:func:`ambicap.body.sample_surface`) and the
QMC layer of the filter (:mod:`ambicap.filters.qmc`) both draw from
``scipy.stats.qmc.Sobol(d, scramble=True, seed=s)`` with a fixed seed, so the
points are the same in every process. Importing ``scipy.stats`` costs about
0.5 s of a process's start (it loads every distribution), more than the rest of
the tracker's imports together, and it is needed before the first tracked
frame (issue 9: time to the first frame under 1 s). The points are therefore
computed by scipy once per machine and kept, like numba's compiled kernels, in
a cache folder: ``$AMBICAP_CACHE_DIR``, else ``$XDG_CACHE_HOME/ambicap``, else
``~/.cache/ambicap``. The file name holds the dimension, the size, the seed and
scipy's version (a new scipy may draw other points). An unwritable or corrupt
cache only costs the scipy call; ``AMBICAP_CACHE_DIR=""`` switches it off.

A Sobol sequence is extensible: ``Sobol.random(n)`` called repeatedly returns
consecutive points, so a caller that draws several blocks in turn can slice
one net of the first ``2**m`` points instead.
"""

from __future__ import annotations

import functools
import os
import warnings
from pathlib import Path

import numpy as np


def cache_dir() -> Path | None:
    """The cache folder, or ``None`` when ``AMBICAP_CACHE_DIR`` is set empty."""
    env = os.environ.get("AMBICAP_CACHE_DIR")
    if env is not None:
        return Path(env) if env else None
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "ambicap"


def _compute(d: int, m: int, seed: int, generator: bool) -> np.ndarray:
    from scipy.stats import qmc  # noqa: PLC0415 - 0.5 s of imports, only on a cache miss

    sampler = qmc.Sobol(d=d, scramble=True, seed=np.random.default_rng(seed) if generator else seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return sampler.random_base2(m)


@functools.lru_cache(maxsize=32)
def sobol_net(d: int, m: int, seed: int, generator: bool = False) -> np.ndarray:
    """The first ``2**m`` points of ``scipy.stats.qmc.Sobol(d, scramble=True, seed=seed)``, ``(2**m, d)``, read-only.

    ``generator``: scramble with ``seed=np.random.default_rng(seed)`` instead
    of the integer (scipy draws other scrambles from the two). Bit-identical to
    scipy's ``random_base2(m)``; read from the cache folder when a previous
    process stored them.
    """
    if d < 1 or m < 0:
        raise ValueError(f"sobol_net needs d >= 1 and m >= 0, got d={d}, m={m}")
    import scipy  # noqa: PLC0415 - the package alone is light; its version keys the cache

    folder = cache_dir()
    name = f"sobol_d{d}_m{m}_s{seed}{'g' if generator else ''}_scipy{scipy.__version__}.npy"
    path = None if folder is None else folder / name
    net = None
    if path is not None and path.is_file():
        try:
            net = np.load(path, allow_pickle=False)
        except (OSError, ValueError):
            net = None
        if net is not None and (net.shape != (1 << m, d) or net.dtype != np.float64):
            net = None
    if net is None:
        net = _compute(d, m, seed, generator)
        if path is not None:
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                tmp = path.with_name(f"{path.stem}.{os.getpid()}.tmp.npy")
                np.save(tmp, net, allow_pickle=False)
                os.replace(tmp, path)  # atomic: a concurrent reader sees the old or the whole file
            except OSError:
                pass
    net.setflags(write=False)
    return net

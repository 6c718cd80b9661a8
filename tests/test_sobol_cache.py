"""The memoised Sobol points (ambicap._sobol) are scipy's, bit for bit, from memory, disk or a fresh draw."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.stats import qmc

from ambicap import _sobol
from ambicap.body import BodyModel, sample_surface
from ambicap.filters import qmc as fqmc


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("AMBICAP_CACHE_DIR", str(tmp_path))
    _sobol.sobol_net.cache_clear()
    fqmc._sobol_net.cache_clear()
    yield tmp_path
    _sobol.sobol_net.cache_clear()
    fqmc._sobol_net.cache_clear()


def _scipy(d, m, seed):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return qmc.Sobol(d=d, scramble=True, seed=seed).random_base2(m)


@pytest.mark.parametrize("generator", [False, True])
def test_net_is_scipys_fresh_and_from_disk(cache, generator):
    want = _scipy(5, 6, np.random.default_rng(7) if generator else 7)
    got = _sobol.sobol_net(5, 6, 7, generator=generator)
    assert np.array_equal(got, want)
    assert not got.flags.writeable
    files = list(cache.glob("sobol_d5_m6_s7*.npy"))
    assert len(files) == 1
    _sobol.sobol_net.cache_clear()
    assert np.array_equal(_sobol.sobol_net(5, 6, 7, generator=generator), want)  # read back from disk


def test_int_and_generator_seeds_are_different_nets(cache):
    assert not np.array_equal(_sobol.sobol_net(3, 4, 0), _sobol.sobol_net(3, 4, 0, generator=True))


def test_corrupt_or_wrong_shape_file_is_recomputed(cache):
    want = _scipy(3, 5, 1)
    _sobol.sobol_net(3, 5, 1)
    (path,) = cache.glob("sobol_d3_m5_s1_*.npy")
    path.write_bytes(b"not an npy file")
    _sobol.sobol_net.cache_clear()
    assert np.array_equal(_sobol.sobol_net(3, 5, 1), want)
    np.save(path, np.zeros((3, 3)))
    _sobol.sobol_net.cache_clear()
    assert np.array_equal(_sobol.sobol_net(3, 5, 1), want)


def test_disabled_or_unwritable_cache_still_gives_scipys_points(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for value in ("", str(blocker / "sub")):  # off; a folder that cannot be made
        monkeypatch.setenv("AMBICAP_CACHE_DIR", value)
        _sobol.sobol_net.cache_clear()
        assert np.array_equal(_sobol.sobol_net(2, 3, 4), _scipy(2, 3, 4))
    _sobol.sobol_net.cache_clear()


def test_slices_of_one_net_are_the_successive_blocks(cache):
    """sample_surface's reliance: Sobol.random() called in turn continues one sequence."""
    counts = [5, 17, 3, 64, 9]
    sampler = qmc.Sobol(d=3, scramble=True, seed=np.random.default_rng(0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        blocks = [sampler.random(1 << int(np.ceil(np.log2(m))))[:m] for m in counts]
    sizes = [1 << int(np.ceil(np.log2(m))) for m in counts]
    net = _sobol.sobol_net(3, int(np.ceil(np.log2(sum(sizes)))), 0, generator=True)
    starts = np.concatenate([[0], np.cumsum(sizes)])
    for k, m in enumerate(counts):
        assert np.array_equal(net[starts[k] : starts[k] + m], blocks[k])


def test_surface_same_with_and_without_cache(cache, monkeypatch):
    model = BodyModel()
    a = sample_surface(model, 300, seed=3)
    _sobol.sobol_net.cache_clear()
    b = sample_surface(model, 300, seed=3)  # from disk
    monkeypatch.setenv("AMBICAP_CACHE_DIR", "")
    _sobol.sobol_net.cache_clear()
    c = sample_surface(model, 300, seed=3)  # scipy, no cache
    for x in (b, c):
        assert np.array_equal(a.local, x.local) and np.array_equal(a.segment, x.segment)
    d = sample_surface(model, 300, seed=4)
    assert not np.array_equal(a.local, d.local)


def test_filter_net_integers_are_exact(cache):
    ints, bits = fqmc._sobol_net(6, 22)
    net = _scipy(22, 6, fqmc._NET_SEED)
    assert bits == 30
    assert np.array_equal(ints.astype(float) / (1 << bits), net)  # scipy's points are multiples of 2**-30


def test_surface_without_seed_still_draws_fresh_sobol_points(cache):
    model = BodyModel()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no balance warning leaks out
        a, b = sample_surface(model, 100, seed=None), sample_surface(model, 100, seed=None)
    assert len(a) == len(b) and not np.array_equal(a.local, b.local)
    assert list(cache.iterdir()) == []  # nothing memoised for an unseeded draw

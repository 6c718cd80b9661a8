"""The numba medians of the background's initialisation against numpy's, bit for bit."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from ambicap.cues.background import BackgroundModel, masked_median, median_and_mad


def _reference_u8(stack, exclude):
    # The former numpy implementation: excluded samples sorted to the end, the plain median where none is valid.
    if exclude is None:
        return np.median(stack, axis=0).astype(np.float32)
    x = stack.astype(np.int16)
    x[np.broadcast_to(exclude[..., None], x.shape)] = 1000
    x.sort(axis=0)
    k = (~exclude).sum(axis=0)
    lo = np.clip((k - 1) // 2, 0, None)
    hi = np.clip(k // 2, 0, None)
    a = np.take_along_axis(x, np.broadcast_to(lo[None, ..., None], (1,) + x.shape[1:]), 0)[0]
    b = np.take_along_axis(x, np.broadcast_to(hi[None, ..., None], (1,) + x.shape[1:]), 0)[0]
    med = 0.5 * (a.astype(np.float32) + b.astype(np.float32))
    plain = np.median(stack, axis=0).astype(np.float32)
    med[k == 0] = plain[k == 0]
    return med


def _reference_f32(values, exclude):
    if exclude is None:
        return np.median(values, axis=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmedian(np.where(exclude, np.nan, values), axis=0)


def _case(rng, n, p_excl):
    h, w = 17, 23
    # Few distinct values, so ties and equal middle pairs are frequent.
    stack = rng.integers(0, 256, (n, h, w, 3)).astype(np.uint8)
    stack[:, :4] = rng.integers(100, 104, (n, 4, w, 3))
    exclude = rng.random((n, h, w)) < p_excl
    exclude[:, 0, :5] = True  # pixels with no valid sample
    return stack, exclude


@pytest.mark.parametrize("n", [1, 2, 3, 4, 7, 24, 25])
@pytest.mark.parametrize("p_excl", [0.0, 0.3, 0.8])
def test_masked_median_matches_numpy_bit_for_bit(n, p_excl):
    rng = np.random.default_rng(1000 * n + int(10 * p_excl))
    stack, exclude = _case(rng, n, p_excl)
    for ex in (None, exclude):
        got, ref = masked_median(stack, ex), _reference_u8(stack, ex)
        assert got.dtype == np.float32 and got.shape == ref.shape
        assert np.array_equal(got.view(np.uint32), ref.view(np.uint32))
    # Even counts give half-integers, which the test must see.
    k = (~exclude).sum(axis=0)
    if np.any((k > 0) & (k % 2 == 0)):
        assert np.any(masked_median(stack, exclude) % 1 == 0.5)
    # No valid sample: the plain median of all N.
    assert np.array_equal(masked_median(stack, exclude)[0, :5], np.median(stack[:, 0, :5], axis=0))


@pytest.mark.parametrize("n", [1, 2, 5, 24, 25])
@pytest.mark.parametrize("p_excl", [0.0, 0.4, 0.9])
def test_mad_matches_nanmedian_bit_for_bit(n, p_excl):
    rng = np.random.default_rng(7 * n + int(10 * p_excl))
    stack, exclude = _case(rng, n, p_excl)
    for ex in (None, exclude):
        bg, mad = median_and_mad(stack, ex)
        dev = np.abs(stack.astype(np.float32) - _reference_u8(stack, ex)[None]).mean(axis=-1)
        ref = _reference_f32(dev, ex)
        assert mad.dtype == np.float32 and mad.shape == ref.shape
        assert np.array_equal(np.isnan(mad), np.isnan(ref))
        assert np.array_equal(mad.view(np.uint32)[~np.isnan(ref)], ref.view(np.uint32)[~np.isnan(ref)])
        # half-DN deviations: the even-count average of the middle pair is exercised
        assert n < 2 or np.any(mad[~np.isnan(mad)] % 1 != 0)
    assert np.isnan(median_and_mad(stack, exclude)[1][0, :5]).all()


def test_initialise_unchanged_from_numpy_medians():
    rng = np.random.default_rng(3)
    stack, exclude = _case(rng, 9, 0.3)
    bgm = BackgroundModel((stack.shape[2], stack.shape[1]))
    bgm.initialise(list(stack), exclude=exclude)
    bg = _reference_u8(stack, exclude)
    assert np.array_equal(bgm.bg, bg)
    smin = bgm.params.sigma_min
    mad = _reference_f32(np.abs(stack.astype(np.float32) - bg[None]).mean(axis=-1), exclude)
    mad = np.where(np.isfinite(mad), mad, smin / 1.4826)
    var = np.minimum(np.maximum(1.4826 * mad, smin), 6.0 * smin).astype(np.float32) ** 2
    assert np.array_equal(bgm.var, var)


def test_bad_shapes_are_one_line_errors():
    stack = np.zeros((3, 4, 5, 3), np.uint8)
    with pytest.raises(ValueError, match="exclude must be"):
        masked_median(stack, np.zeros((3, 4, 4), bool))
    with pytest.raises(ValueError, match="stack must be"):
        masked_median(stack[..., 0])
    with pytest.raises(ValueError, match="stack must be"):
        median_and_mad(np.zeros((0, 4, 5, 3), np.uint8))

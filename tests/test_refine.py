"""Local refinement (ambicap.refine) on exact ray-cast silhouettes of a known state."""

from __future__ import annotations

import numpy as np
import pytest

from ambicap.body import KEYPOINT_INDEX, BodyModel
from ambicap.eval import Part3D, mpjpe
from ambicap.likelihood import Observation
from ambicap.refine import LocalRefiner, RefineConfig
from ambicap.tracker import Tracker, TrackerConfig
from ambicap.tracker.tracker import ConfigError
from tests.test_likelihood import RIG, exact_silhouette, true_state

MODEL = BodyModel()


@pytest.fixture(scope="module")
def frame():
    x = true_state()
    sil = [exact_silhouette(MODEL, x, c) for c in RIG]
    joints = MODEL.joints(x)[0]
    hyp = Part3D(*(joints[KEYPOINT_INDEX[p]] for p in ("head", "l_hand", "r_hand")), score=0.0)
    return x, sil, Observation.from_silhouettes(RIG, sil, n_foreground=300, seed=1), hyp


def _perturbed(x, seed):
    rng = np.random.default_rng(seed)
    y = x.copy()
    y[:3] += rng.normal(0.0, 0.04, 3)
    y[3:] += rng.normal(0.0, 0.12, len(y) - 3)
    return MODEL.clip(y[None])[0]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_refinement_moves_a_perturbed_state_towards_the_truth(frame, seed):
    x, _, obs, hyp = frame
    start = _perturbed(x, seed)
    refined = LocalRefiner(MODEL, RefineConfig(max_nfev=10)).refine(start, obs, [hyp])
    before = mpjpe(MODEL.joints(start)[0], MODEL.joints(x)[0])
    after = mpjpe(MODEL.joints(refined)[0], MODEL.joints(x)[0])
    assert after < 0.7 * before, (before, after)
    assert MODEL.within_limits(refined[None])[0]


def test_refinement_without_hypotheses_still_fits_the_silhouettes(frame):
    x, _, obs, _ = frame
    start = _perturbed(x, 5)
    refined = LocalRefiner(MODEL, RefineConfig(max_nfev=10)).refine(start, obs, [])
    assert mpjpe(MODEL.joints(refined)[0], MODEL.joints(x)[0]) < mpjpe(MODEL.joints(start)[0], MODEL.joints(x)[0])


def test_nothing_seen_leaves_the_state_alone(frame):
    x, sil, _, hyp = frame
    empty = Observation.from_silhouettes(RIG, [np.zeros_like(s) for s in sil], n_foreground=300, seed=1)
    start = _perturbed(x, 3)
    np.testing.assert_array_equal(LocalRefiner(MODEL).refine(start, empty, [hyp]), start)


def test_far_hypotheses_are_gated_out(frame):
    x, _, obs, hyp = frame
    far = Part3D(hyp.head + [0.0, 0.0, 1.0], hyp.l_hand + [2.0, 0.0, 0.0], None, score=0.0)
    ref = LocalRefiner(MODEL)
    assert ref._targets(x, [far]) == {}
    swapped = Part3D(hyp.head, hyp.r_hand, hyp.l_hand, score=0.0)
    targets = ref._targets(x, [swapped])
    np.testing.assert_allclose(targets["l_hand"], hyp.l_hand)


def test_tracker_refines_and_recentres_its_cloud(frame):
    _, sil, _, hyp = frame
    tr = Tracker(RIG, 25.0, TrackerConfig(particles=50, refine=True, refine_options={"max_nfev": 2}))
    step = tr.step(sil, [hyp])
    assert "refine_ms" in step.timings
    mean = np.average(tr.filter.particles, axis=0, weights=np.exp(tr.filter.log_weights))
    # The cloud moved with the estimate (up to the clipping at the limits and the yaw wrap).
    assert np.abs(mean[:3] - step.state[:3]).max() < 0.05


def test_refine_options_are_checked():
    with pytest.raises(ConfigError, match="refine_options"):
        TrackerConfig(refine=True, refine_options={"no_such_option": 1})
    with pytest.raises(ConfigError, match="refine_options"):
        TrackerConfig(refine_options={"sigma_parts": -1.0})
    with pytest.raises(ConfigError, match="refine"):
        TrackerConfig(refine="yes")


def test_legs_exchanged_are_put_back(frame):
    """The silhouettes of exchanged legs are close; the restart from the exchanged legs finds the truth."""
    x, _, obs, hyp = frame
    i = MODEL.dof_index
    left = [i[f"l_{d}"] for d in ("hip_abd", "hip_flex", "hip_twist", "knee")]
    right = [i[f"r_{d}"] for d in ("hip_abd", "hip_flex", "hip_twist", "knee")]
    start = x.copy()
    start[left], start[right] = x[right], x[left]
    legs = [KEYPOINT_INDEX[k] for k in ("l_knee", "l_ankle", "r_knee", "r_ankle")]

    def leg_error(state):
        return float(np.linalg.norm(MODEL.joints(state)[0][legs] - MODEL.joints(x)[0][legs], axis=1).mean())

    with_restarts = LocalRefiner(MODEL, RefineConfig(max_nfev=6)).refine(start, obs, [hyp])
    without = LocalRefiner(MODEL, RefineConfig(max_nfev=6, leg_restarts=False)).refine(start, obs, [hyp])
    assert leg_error(with_restarts) < 0.03 < leg_error(start)
    assert leg_error(with_restarts) < leg_error(without)

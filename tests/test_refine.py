"""Local refinement (ambicap.refine) on exact ray-cast silhouettes of a known state."""

from __future__ import annotations

import numpy as np
import pytest

from ambicap.body import KEYPOINT_INDEX, BodyModel
from ambicap.eval import Part3D, mpjpe
from ambicap.likelihood import Observation
from ambicap.refine import LocalRefiner, RefineConfig
from ambicap.refine._kernels import DistanceImage, camera_residuals
from ambicap.refine.local import _robust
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


def _numpy_camera_residuals(refiner, states, cam, observation, camera_index, distance):
    """The image residuals of one camera in plain numpy (the arithmetic the compiled kernel replaces)."""
    cfg = refiner.config
    pose = MODEL.forward(states)
    world = MODEL.to_world(pose, refiner.geometry.local, refiner.geometry.segment)
    rot, org = MODEL.segment_frames(pose)
    ends = org + rot[..., :, 2] * refiner.geometry.length[None, :, None]
    uv, z = cam.project(world, return_depth=True)
    h, w = distance.shape
    u_raw = np.nan_to_num(uv[..., 0], nan=0.0, posinf=1e6, neginf=-1e6)
    v_raw = np.nan_to_num(uv[..., 1], nan=0.0, posinf=1e6, neginf=-1e6)
    u, v = np.clip(u_raw, 0.0, w - 1.001), np.clip(v_raw, 0.0, h - 1.001)
    u0, v0 = u.astype(np.int64), v.astype(np.int64)
    fu, fv = u - u0, v - v0
    top = distance[v0, u0] * (1 - fu) + distance[v0, u0 + 1] * fu
    bottom = distance[v0 + 1, u0] * (1 - fu) + distance[v0 + 1, u0 + 1] * fu
    d = top * (1 - fv) + bottom * fv + np.hypot(u_raw - u, v_raw - v)
    focal = cam.K[0, 0]
    r_sil = _robust(d * np.abs(z) / (focal * cfg.sigma_silhouette)) / np.sqrt(world.shape[1])
    a, za = cam.project(org, return_depth=True)
    b, zb = cam.project(ends, return_depth=True)
    ra = refiner.geometry.r0 * focal / np.maximum(za, 1e-3)
    rb = refiner.geometry.r1 * focal / np.maximum(zb, 1e-3)
    s = observation.foreground[camera_index]
    ab = b - a  # (K, S, 2)
    ll = np.sum(ab * ab, axis=-1)
    t = np.einsum("kjsc,ksc->kjs", s[None, :, None, :] - a[:, None], ab) / np.where(ll > 1e-9, ll, 1.0)[:, None]
    t = np.where(ll[:, None] > 1e-9, np.clip(t, 0.0, 1.0), 0.0)
    p = s[None, :, None, :] - (a[:, None] + t[..., None] * ab[:, None])
    dist = np.linalg.norm(p, axis=-1) - (ra[:, None] + t * (rb - ra)[:, None])
    dc = np.maximum(dist.min(axis=2), 0.0)
    zbar = np.median(np.abs(z), axis=1)
    r_cov = _robust(dc * zbar[:, None] / (focal * cfg.sigma_coverage)) / np.sqrt(len(s))
    return r_sil, r_cov


def test_compiled_image_residuals_match_numpy(frame):
    """The kernel's residuals equal the numpy arithmetic, also for states reading beyond the first window."""
    import cv2

    x, sil, obs, _ = frame
    ref = LocalRefiner(MODEL, RefineConfig(n_coverage=300))
    cameras = ref._cameras(obs)
    rng = np.random.default_rng(4)
    near = MODEL.clip(x[None] + rng.normal(0.0, 0.05, (6, len(x))))
    far = x.copy()
    far[0] += 1.5  # 1.5 m to the side: model points far beyond the silhouette's window
    for states in (near, far[None]):
        for cam in cameras:
            full = cv2.distanceTransform((~(obs.silhouettes[cam.index] > 0.5)).astype(np.uint8), cv2.DIST_L2, 3)
            want_sil, want_cov = _numpy_camera_residuals(ref, states, RIG[cam.index], obs, cam.index, full)
            pose = MODEL.forward(states)
            rot, org = MODEL.segment_frames(pose)
            got_sil, got_cov = camera_residuals(
                cam.distance,
                obs.camera_vector(cam.index),
                MODEL.to_world(pose, ref.geometry.local, ref.geometry.segment),
                org,
                org + rot[..., :, 2] * ref.geometry.length[None, :, None],
                ref.geometry.r0,
                ref.geometry.r1,
                cam.samples,
                ref.config.sigma_silhouette,
                ref.config.sigma_coverage,
            )
            np.testing.assert_allclose(got_sil, want_sil, rtol=1e-6, atol=1e-6)
            np.testing.assert_allclose(got_cov, want_cov, rtol=1e-6, atol=1e-6)
    assert any(cam.distance.full for cam in cameras)  # the far state widened a window to the whole image


def test_distance_window_equals_the_whole_image(frame):
    import cv2

    _, sil, _, _ = frame
    for s in sil:
        fg = s > 0.5
        full = cv2.distanceTransform((~fg).astype(np.uint8), cv2.DIST_L2, 3)
        d = DistanceImage(fg, margin=10)
        assert not d.full and d.image.size < 0.5 * full.size
        u0, v0 = d.origin
        h, w = d.image.shape
        np.testing.assert_allclose(d.image, full[v0 : v0 + h, u0 : u0 + w], atol=1e-4)
        np.testing.assert_array_equal(d.whole(), full)


def test_ftol_stops_once_a_step_gains_little(frame):
    x, _, obs, hyp = frame
    start = _perturbed(x, 7)
    calls = {}
    for ftol in (0.0, 0.2):
        ref = LocalRefiner(MODEL, RefineConfig(max_nfev=6, ftol=ftol))
        original = ref.residuals

        def counted(*a, _orig=original, _ftol=ftol, **k):
            calls[_ftol] = calls.get(_ftol, 0) + 1
            return _orig(*a, **k)

        ref.residuals = counted
        refined = ref.refine(start, obs, [hyp])
        assert mpjpe(MODEL.joints(refined)[0], MODEL.joints(x)[0]) < mpjpe(MODEL.joints(start)[0], MODEL.joints(x)[0])
    assert calls[0.2] < calls[0.0]
    with pytest.raises(ValueError, match="ftol"):
        RefineConfig(ftol=1.0)

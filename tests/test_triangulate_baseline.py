"""The metric functions of benchmarks.triangulate_baseline on synthetic tracks with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from ambicap.body import DEFAULT_DIMENSIONS, BodyModel
from ambicap.cameras import Camera
from benchmarks.triangulate_baseline import (
    agreement_mm,
    bone_std_mm,
    jitter_median_ms2,
    jitter_ms2,
    joint_metrics,
    reprojection_px,
    skeleton_dimensions,
    skeleton_mask,
    smooth_joints,
)

FPS = 60.0


def standing(n: int = 1, velocity=(0.0, 0.0, 0.0)) -> np.ndarray:
    """(n, 17, 3) joints of ambicap's default model, translated at a constant velocity (m/s)."""
    model = BodyModel(DEFAULT_DIMENSIONS)
    J = model.joints(model.default_state())[0]
    t = np.arange(n)[:, None, None] / FPS
    return J[None] + t * np.asarray(velocity)


def front_camera(width=480, height=640) -> Camera:
    """A camera 4 m in front of the subject (on +x, looking at -x), level, portrait."""
    C = np.array([4.0, 0.0, 1.0])
    z = np.array([-1.0, 0.0, 0.0])
    x = np.array([0.0, -1.0, 0.0])
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    K = np.array([[600.0, 0, width / 2], [0, 600.0, height / 2], [0, 0, 1]])
    return Camera(name="front", K=K, R=R, t=-R @ C, size=(width, height))


def test_constant_velocity_has_no_jitter_and_rigid_bones_no_std():
    J = standing(20, velocity=(0.5, -0.2, 0.1))
    assert jitter_ms2(J, FPS) == pytest.approx(0.0, abs=1e-9)
    assert jitter_median_ms2(J, FPS) == pytest.approx(0.0, abs=1e-9)
    assert bone_std_mm(J) == pytest.approx(0.0, abs=1e-9)
    # A constant acceleration a gives jitter |a|.
    t = np.arange(20)[:, None, None] / FPS
    acc = np.array([0.0, 0.0, -9.81])
    assert jitter_ms2(standing(20) + 0.5 * acc * t**2, FPS) == pytest.approx(9.81, rel=1e-6)
    # One jump: the mean sees it, the median over frames does not.
    J[10] += 0.2
    assert jitter_ms2(J, FPS) > 10.0 and jitter_median_ms2(J, FPS) == pytest.approx(0.0, abs=1e-9)


def test_bone_std_of_a_stretching_limb():
    J = standing(10)
    k = 12  # l_knee: its two bones (hip-knee, knee-ankle) change length as it moves down
    J[:, k, 2] += np.where(np.arange(10) % 2 == 0, 0.01, -0.01)
    assert 0.0 < bone_std_mm(J) < 10.0
    J[3, 5] = np.nan  # missing frames are left out, not NaN everywhere
    assert np.isfinite(bone_std_mm(J))


def test_agreement_is_the_mean_joint_distance():
    A = standing(5)
    B = A + [0.0, 0.03, 0.04]  # 5 cm everywhere
    assert agreement_mm(A, B) == pytest.approx(50.0)
    B[2] = np.nan
    assert agreement_mm(A, B) == pytest.approx(50.0)


def test_smoothing_keeps_a_straight_track_and_removes_noise():
    rng = np.random.default_rng(0)
    J = standing(60, velocity=(0.3, 0.0, 0.0))
    np.testing.assert_allclose(smooth_joints(J, FPS), J, atol=1e-3)  # within 1 mm (edge padding)
    noisy = J + rng.normal(0, 0.01, J.shape)
    assert jitter_ms2(smooth_joints(noisy, FPS), FPS) < 0.2 * jitter_ms2(noisy, FPS)


def test_skeleton_mask_covers_the_projected_body():
    cam = front_camera()
    J = standing(1)[0]
    m = skeleton_mask(J, cam, DEFAULT_DIMENSIONS)
    assert m.shape == (cam.height, cam.width) and m.dtype == bool
    uv = cam.project(J)
    for u, v in np.round(uv).astype(int):
        assert m[v, u]  # every keypoint is inside the drawn body
    # Height in the image ~ stature * f / distance.
    rows = np.flatnonzero(m.any(1))
    expected = DEFAULT_DIMENSIONS.height * 600.0 / 4.0
    assert 0.8 * expected < rows[-1] - rows[0] < 1.05 * expected  # no feet drawn: a little shorter
    # The same body moved 1 m further is smaller; NaN joints draw nothing for their segments.
    far = skeleton_mask(J + [-1.0, 0, 0], cam, DEFAULT_DIMENSIONS)
    assert far.sum() < m.sum()
    assert not skeleton_mask(np.full((17, 3), np.nan), cam, DEFAULT_DIMENSIONS).any()
    assert skeleton_dimensions(standing(3)).height == pytest.approx(DEFAULT_DIMENSIONS.height, rel=0.02)


def test_joint_metrics_against_a_perfect_reference():
    cam = front_camera()
    J = standing(4, velocity=(0.0, 0.2, 0.0))
    uv = np.asarray(cam.project(J))
    sil = [skeleton_mask(j, cam, skeleton_dimensions(J)) for j in J]
    ref = {"camera": cam, "keypoints": uv, "confidence": np.ones((4, 17)), "work_camera": cam, "silhouettes": sil}
    m = joint_metrics(J, FPS, ref)
    assert m["iou"] == pytest.approx(1.0) and m["kp_px"] == pytest.approx(0.0, abs=1e-6)
    assert m["jitter_ms2"] == pytest.approx(0.0, abs=1e-6) and m["estimated"] == 4
    # Low-confidence reference keypoints are not used.
    conf = np.zeros((4, 17))
    assert np.isnan(reprojection_px(J, cam, uv + 50, conf))
    conf[:, 0] = 1.0
    assert reprojection_px(J, cam, uv + [30.0, 40.0], conf) == pytest.approx(50.0)

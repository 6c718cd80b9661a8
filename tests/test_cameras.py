"""Tests for ambicap.cameras.Camera and CameraRig (projection, back-projection, DLT)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ambicap.cameras import Camera, CameraRig

K0 = np.array([[800.0, 0.0, 320.0], [0.0, 810.0, 240.0], [0.0, 0.0, 1.0]])
DIST0 = np.array([-0.25, 0.08, 0.001, -0.0015, -0.01])


def random_camera(rng: np.random.Generator, name: str = "cam", dist: bool = True) -> Camera:
    rvec = rng.normal(size=3)
    R = cv2.Rodrigues(rvec)[0]
    t = rng.normal(size=3) + np.array([0.0, 0.0, 4.0])
    K = np.array(
        [
            [rng.uniform(500, 1500), 0.0, rng.uniform(300, 700)],
            [0.0, rng.uniform(500, 1500), rng.uniform(200, 500)],
            [0, 0, 1],
        ]
    )
    d = np.array(
        [
            rng.uniform(-0.3, 0.1),
            rng.uniform(-0.1, 0.1),
            rng.uniform(-2e-3, 2e-3),
            rng.uniform(-2e-3, 2e-3),
            rng.uniform(-0.02, 0.02),
        ]
    )
    return Camera(name, K, d if dist else np.zeros(5), R, t, (1280, 960))


def ring_rig(n: int, radius: float = 4.0, height: float = 1.5, dist=None, seed: int | None = None) -> CameraRig:
    """n cameras on a circle around the origin, looking at (0, 0, 1)."""
    rng = np.random.default_rng(seed)
    cams = []
    for i in range(n):
        a = 2 * np.pi * i / n
        pos = [radius * np.cos(a), radius * np.sin(a), height + 0.3 * (i % 2)]
        d = None if dist is None else np.asarray(dist) * (1 + 0.1 * rng.normal(size=5) if seed is not None else 1)
        cams.append(Camera.look_at(f"c{i}", pos, [0.0, 0.0, 1.0], fov=np.deg2rad(60), size=(1280, 960), dist=d))
    return CameraRig(cams)


# --------------------------------------------------------------------- Camera
class TestCameraBasics:
    def test_dist_padding_and_validation(self):
        cam = Camera("a", K0, [0.1, 0.2, 0.0, 0.0], np.eye(3), [0, 0, 0], (640, 480))
        assert cam.dist.shape == (5,) and cam.dist[4] == 0.0
        assert Camera("a", K0, np.r_[DIST0, 0, 0, 0], np.eye(3), [0, 0, 0], (640, 480)).dist.shape == (5,)
        with pytest.raises(ValueError, match="dist"):
            Camera("a", K0, [0.1, 0.2, 0.0], np.eye(3), [0, 0, 0], (640, 480))
        with pytest.raises(ValueError, match="dist"):
            Camera("a", K0, np.r_[DIST0, 0.1, 0, 0], np.eye(3), [0, 0, 0], (640, 480))
        with pytest.raises(ValueError, match="K must be 3x3"):
            Camera("a", np.eye(2), DIST0, np.eye(3), [0, 0, 0], (640, 480))
        with pytest.raises(ValueError, match="rotation"):
            Camera("a", K0, DIST0, 2 * np.eye(3), [0, 0, 0], (640, 480))
        assert Camera("a", K0, DIST0, np.eye(3), [0, 0, 0], (640.0, 480.0)).size == (640, 480)

    def test_center_P_rvec(self):
        rng = np.random.default_rng(0)
        cam = random_camera(rng)
        np.testing.assert_allclose(cam.R @ cam.center + cam.t, 0, atol=1e-12)
        np.testing.assert_allclose(cv2.Rodrigues(cam.rvec)[0], cam.R, atol=1e-12)
        X = rng.normal(size=(10, 3))
        h = np.c_[X, np.ones(10)] @ cam.P.T
        ideal = Camera(cam.name, cam.K, np.zeros(5), cam.R, cam.t, cam.size).project(X)
        np.testing.assert_allclose(h[:, :2] / h[:, 2:], ideal, atol=1e-9)

    def test_known_points_by_hand(self):
        # Camera at (0, 0, -2) (world) looking along +z with identity rotation: t = (0, 0, 2).
        cam = Camera("a", K0, np.zeros(5), np.eye(3), [0.0, 0.0, 2.0], (640, 480))
        np.testing.assert_allclose(cam.center, [0, 0, -2])
        np.testing.assert_allclose(cam.project([0.0, 0.0, 5.0]), [320.0, 240.0])
        # 1 m right, 0.5 m down at depth 2 (world z = 0): u = 320 + 800 * 0.5, v = 240 + 810 * 0.25
        uv, z = cam.project(np.array([[1.0, 0.5, 0.0]]), return_depth=True)
        np.testing.assert_allclose(uv, [[720.0, 442.5]])
        np.testing.assert_allclose(z, [2.0])
        # with distortion the optical axis is still a fixed point
        camd = Camera("a", K0, DIST0, np.eye(3), [0.0, 0.0, 2.0], (640, 480))
        np.testing.assert_allclose(camd.project([0.0, 0.0, 1.0]), [320.0, 240.0])
        # radial only: r^2 = 0.0625 at (x, y) = (0.25, 0)
        camr = Camera("a", K0, [-0.2, 0.0, 0, 0, 0], np.eye(3), [0.0, 0.0, 2.0], (640, 480))
        np.testing.assert_allclose(camr.project([0.5, 0.0, 0.0]), [320 + 800 * 0.25 * (1 - 0.2 * 0.0625), 240.0])

    def test_world_to_camera(self):
        rng = np.random.default_rng(1)
        cam = random_camera(rng)
        X = rng.normal(size=(4, 5, 3))
        np.testing.assert_allclose(cam.world_to_camera(X), np.einsum("ij,abj->abi", cam.R, X) + cam.t, atol=1e-12)

    @pytest.mark.parametrize("seed", range(5))
    def test_project_matches_cv2(self, seed):
        rng = np.random.default_rng(seed)
        cam = random_camera(rng)
        # points in front of the camera, within a moderate field of view
        pc = np.c_[rng.uniform(-0.6, 0.6, (500, 2)), np.ones(500)] * rng.uniform(0.5, 10, (500, 1))
        X = (pc - cam.t) @ cam.R  # camera -> world
        ref, _ = cv2.projectPoints(X, cam.rvec, cam.t, cam.K, cam.dist)
        np.testing.assert_allclose(cam.project(X), ref.reshape(-1, 2), atol=1e-6, rtol=0)

    def test_project_shapes_and_dtypes(self):
        rng = np.random.default_rng(2)
        cam = random_camera(rng)
        X = rng.normal(size=(7, 11, 3)) + cam.center + 3 * cam.R[2]
        uv64, z64 = cam.project(X, return_depth=True)
        assert uv64.shape == (7, 11, 2) and z64.shape == (7, 11) and uv64.dtype == np.float64
        uv32, z32 = cam.project(X.astype(np.float32), return_depth=True)
        assert uv32.dtype == np.float32 and z32.dtype == np.float32
        np.testing.assert_allclose(uv32, uv64, atol=5e-2)
        assert cam.project(X[0, 0]).shape == (2,)
        assert cam.project(np.zeros((0, 3))).shape == (0, 2)
        assert cam.project(X.astype(int)).dtype == np.float64
        with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
            cam.project(np.zeros((4, 2)))

    def test_depth_sign_behind_camera(self):
        cam = Camera.look_at("a", [0, -5, 1], [0, 0, 1], fov=1.0, size=(640, 480))
        front = np.array([0.0, 0.0, 1.0])
        behind = np.array([0.0, -10.0, 1.0])
        _, z = cam.project(np.stack([front, behind]), return_depth=True)
        assert z[0] == pytest.approx(5.0) and z[1] == pytest.approx(-5.0)
        assert cam.visible(np.stack([front, behind])).tolist() == [True, False]

    def test_visible_bounds(self):
        cam = Camera("a", K0, np.zeros(5), np.eye(3), [0, 0, 0], (640, 480))
        # pixels at u = -0.4 (in), -0.6 (out), 639.4 (in), 639.6 (out)
        us = np.array([-0.4, -0.6, 639.4, 639.6])
        X = np.c_[(us - 320) / 800, np.zeros(4), np.ones(4)]
        assert cam.visible(X).tolist() == [True, False, True, False]
        assert cam.visible(X, margin=1.0).all()

    @pytest.mark.parametrize("seed", range(3))
    def test_undistort_matches_cv2(self, seed):
        rng = np.random.default_rng(seed)
        cam = random_camera(rng)
        # pixels inside the region where the distortion is invertible
        pc = np.c_[rng.uniform(-0.6, 0.6, (300, 2)), np.ones(300)]
        uv = cam.project((pc - cam.t) @ cam.R)
        crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-14)
        ref = cv2.undistortPoints(uv.reshape(-1, 1, 2), cam.K, cam.dist, P=cam.K, criteria=crit).reshape(-1, 2)
        np.testing.assert_allclose(cam.undistort_points(uv), ref, atol=1e-4)
        refn = cv2.undistortPoints(uv.reshape(-1, 1, 2), cam.K, cam.dist, criteria=crit).reshape(-1, 2)
        np.testing.assert_allclose(cam.normalized(uv), refn, atol=1e-7)

    def test_undistort_outside_model_is_nan(self):
        # barrel distortion folds over at r^2 = 1 / (3 |k1|): larger distorted radii are impossible
        cam = Camera("a", K0, [-0.3, 0, 0, 0, 0], np.eye(3), [0, 0, 0], (640, 480))
        rmax = np.sqrt(1 / 0.9) * (1 - 0.3 / 0.9)  # the largest distorted radius
        uv = np.array([[320 + 800 * 0.9 * rmax, 240.0], [320 + 800 * 1.2 * rmax, 240.0], [np.nan, 1.0]])
        xy = cam.normalized(uv)
        assert np.all(np.isfinite(xy[0])) and np.all(np.isnan(xy[1:]))
        assert np.all(np.isnan(cam.rays(uv)[1][1]))

    def test_project_undistort_rays_consistency(self):
        rng = np.random.default_rng(3)
        cam = random_camera(rng)
        pc = np.c_[rng.uniform(-0.5, 0.5, (400, 2)), np.ones(400)] * rng.uniform(1, 8, (400, 1))
        X = (pc - cam.t) @ cam.R
        uv = cam.project(X)
        # normalized() inverts the distortion exactly
        np.testing.assert_allclose(cam.normalized(uv), pc[:, :2] / pc[:, 2:], atol=1e-10)
        # undistorted pixels are the pinhole projection P X
        h = np.c_[X, np.ones(len(X))] @ cam.P.T
        np.testing.assert_allclose(cam.undistort_points(uv), h[:, :2] / h[:, 2:], atol=1e-6)
        # a point along the pixel's ray reprojects onto the pixel
        o, d = cam.rays(uv)
        assert o.shape == d.shape == (400, 3)
        np.testing.assert_allclose(np.linalg.norm(d, axis=-1), 1.0, atol=1e-12)
        np.testing.assert_allclose(o, np.broadcast_to(cam.center, o.shape))
        lam = rng.uniform(0.5, 20, (400, 1))
        np.testing.assert_allclose(cam.project(o + lam * d), uv, atol=1e-6)
        # ... and the ray passes through the original point
        v = X - o
        np.testing.assert_allclose(np.linalg.norm(np.cross(v, d), axis=-1), 0, atol=1e-8)
        assert np.all(np.sum(v * d, axis=-1) > 0)

    def test_look_at(self):
        cam = Camera.look_at("a", [3.0, -4.0, 2.0], [0.0, 0.0, 1.0], fov=np.deg2rad(70), size=(800, 600))
        np.testing.assert_allclose(cam.center, [3, -4, 2], atol=1e-12)
        uv, z = cam.project(np.array([0.0, 0.0, 1.0]), return_depth=True)
        np.testing.assert_allclose(uv, [399.5, 299.5], atol=1e-9)
        assert z == pytest.approx(np.sqrt(9 + 16 + 1))
        # world up appears as image up (smaller v); horizontal fov is as asked
        up = cam.project(np.array([0.0, 0.0, 1.5]))
        assert up[1] < 299.5 and abs(up[0] - 399.5) < 1e-6
        assert cam.K[0, 0] == pytest.approx(400 / np.tan(np.deg2rad(35)))
        assert np.linalg.det(cam.R) == pytest.approx(1.0)
        # point to the camera's right (looking from camera towards origin) appears at larger u
        right = np.cross(np.array([-3.0, 4.0, -1.0]), [0, 0, 1])
        assert cam.project(np.array([0.0, 0.0, 1.0]) + 0.1 * right / np.linalg.norm(right))[0] > 399.5
        with pytest.raises(ValueError, match="parallel"):
            Camera.look_at("b", [0, 0, 5], [0, 0, 0])
        cam2 = Camera.look_at("b", [0, 0, 5], [0, 0, 0], K=K0, size=(640, 480), up=(0, 1, 0))
        np.testing.assert_allclose(cam2.project(np.zeros(3)), [320, 240], atol=1e-9)

    def test_resized(self):
        rng = np.random.default_rng(4)
        cam = random_camera(rng)
        small = cam.resized((640, 240))
        assert small.size == (640, 240)
        assert small.K[0, 0] == pytest.approx(cam.K[0, 0] * 0.5)
        assert small.K[1, 1] == pytest.approx(cam.K[1, 1] * 0.25)
        X = (np.c_[rng.uniform(-0.4, 0.4, (50, 2)), np.ones(50)] * 3 - cam.t) @ cam.R
        # cv2.resize pixel-centre mapping: u' = (u + 0.5) s - 0.5
        uv, uvs = cam.project(X), small.project(X)
        np.testing.assert_allclose(uvs[:, 0], (uv[:, 0] + 0.5) * 0.5 - 0.5, atol=1e-9)
        np.testing.assert_allclose(uvs[:, 1], (uv[:, 1] + 0.5) * 0.25 - 0.5, atol=1e-9)
        back = small.resized(cam.size)
        np.testing.assert_allclose(back.K, cam.K, atol=1e-9)


# ----------------------------------------------------------------------- Rig
class TestRig:
    def test_container(self):
        rig = ring_rig(4)
        assert len(rig) == 4 and rig.names == ["c0", "c1", "c2", "c3"]
        assert rig["c2"] is rig[2] and [c.name for c in rig] == rig.names
        assert "c1" in rig and "zz" not in rig
        sub = rig.select(["c3", "c1"])
        assert sub.names == ["c3", "c1"] and rig.select([0, 2]).names == ["c0", "c2"]
        assert rig[1:3].names == ["c1", "c2"]
        with pytest.raises(KeyError, match="zz"):
            rig["zz"]
        with pytest.raises(ValueError, match="duplicate"):
            CameraRig([rig[0], rig[0]])
        with pytest.raises(ValueError, match="at least one"):
            CameraRig([])
        r2 = rig.resized((640, 480))
        assert all(c.size == (640, 480) for c in r2)
        r3 = rig.resized({"c1": (320, 240)})
        assert r3["c1"].size == (320, 240) and r3["c0"].size == (1280, 960)
        assert rig.centers.shape == (4, 3)

    def test_project_shapes(self):
        rig = ring_rig(3)
        X = np.random.default_rng(0).normal(size=(5, 7, 3))
        uv, z = rig.project(X)
        assert uv.shape == (3, 5, 7, 2) and z.shape == (3, 5, 7)
        np.testing.assert_allclose(uv[1], rig[1].project(X))
        assert rig.visible(X).shape == (3, 5, 7)

    @pytest.mark.parametrize("method", ["svd", "inhomogeneous"])
    @pytest.mark.parametrize("n", [2, 3, 4, 5, 6])
    def test_triangulate_exact(self, n, method):
        rig = ring_rig(n, dist=DIST0 * 0.5, seed=n)
        X = np.random.default_rng(n).uniform([-1, -1, 0], [1, 1, 2], size=(2000, 3))
        uv, _ = rig.project(X)
        Xt, err = rig.triangulate(uv, method=method)
        np.testing.assert_allclose(Xt, X, atol=1e-7)
        assert np.all(err < 1e-5)

    def test_triangulate_batch_shape(self):
        rig = ring_rig(3)
        X = np.random.default_rng(1).uniform(-1, 1, size=(4, 6, 3)) + [0, 0, 1]
        uv, _ = rig.project(X)
        Xt, err = rig.triangulate(uv)
        assert Xt.shape == (4, 6, 3) and err.shape == (4, 6)
        np.testing.assert_allclose(Xt, X, atol=1e-7)
        with pytest.raises(ValueError, match="pixels must have shape"):
            rig.triangulate(uv[:2])

    @pytest.mark.parametrize("method", ["svd", "inhomogeneous"])
    def test_triangulate_noise_decreases_with_views(self, method):
        rng = np.random.default_rng(123)
        X = rng.uniform([-1, -1, 0], [1, 1, 2], size=(4000, 3))
        errors, reproj = {}, {}
        for n in (2, 4, 8):
            rig = ring_rig(n)
            uv, _ = rig.project(X)
            noisy = uv + rng.normal(scale=1.0, size=uv.shape)
            Xt, e = rig.triangulate(noisy, method=method)
            errors[n] = np.mean(np.linalg.norm(Xt - X, axis=-1))
            reproj[n] = np.median(e)
        assert errors[4] < 0.8 * errors[2]
        assert errors[8] < 0.85 * errors[4]
        # RMS residual of a least-squares fit with 2n observations and 3 unknowns:
        # E[rms^2] = sigma^2 (2n - 3) / n, so about 0.7, 1.17, 1.3 px.
        for n in (2, 4, 8):
            expected = np.sqrt((2 * n - 3) / n)
            assert 0.6 * expected < reproj[n] < 1.3 * expected, (n, reproj[n])

    @pytest.mark.parametrize("method", ["svd", "inhomogeneous"])
    def test_triangulate_masks(self, method):
        rig = ring_rig(3)
        X = np.array([[0.1, 0.2, 1.0], [0.3, -0.2, 1.5], [-0.4, 0.1, 0.5], [0.0, 0.0, 1.0]])
        uv, _ = rig.project(X)
        valid = np.ones((3, 4), bool)
        valid[1:, 0] = False  # point 0 only in view 0
        valid[0, 1] = False  # point 1 in views 1, 2
        uv[0, 1] = [1e6, -1e6]  # garbage in an invalid view must be ignored
        valid[:, 3] = False  # point 3 seen nowhere
        uv[2, 2] = np.nan  # NaN pixel counts as invalid: point 2 still has 2 views
        Xt, err = rig.triangulate(uv, valid, method=method)
        assert np.all(np.isnan(Xt[0])) and np.isnan(err[0])
        assert np.all(np.isnan(Xt[3])) and np.isnan(err[3])
        np.testing.assert_allclose(Xt[1:3], X[1:3], atol=1e-7)
        assert np.all(err[1:3] < 1e-5)
        with pytest.raises(ValueError, match="valid must have shape"):
            rig.triangulate(uv, valid[:, :2])
        with pytest.raises(ValueError, match="method"):
            rig.triangulate(uv, method="magic")

    def test_triangulate_methods_agree_with_noise(self):
        rng = np.random.default_rng(9)
        rig = ring_rig(4)
        X = rng.uniform([-1, -1, 0], [1, 1, 2], size=(1000, 3))
        uv = rig.project(X)[0] + rng.normal(scale=1.0, size=(4, 1000, 2))
        a, _ = rig.triangulate(uv)
        b, _ = rig.triangulate(uv, method="inhomogeneous")
        assert np.max(np.linalg.norm(a - b, axis=-1)) < 1e-3

    def test_triangulate_mm_units_conditioning(self):
        # same rig expressed in millimetres: the normalisation keeps DLT accurate
        rig = ring_rig(4)
        rig_mm = CameraRig(Camera(c.name, c.K, c.dist, c.R, c.t * 1000, c.size) for c in rig)
        X = np.random.default_rng(5).uniform([-1, -1, 0], [1, 1, 2], size=(500, 3)) * 1000
        uv, _ = rig_mm.project(X)
        Xt, _ = rig_mm.triangulate(uv)
        np.testing.assert_allclose(Xt, X, atol=1e-4)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(2, 6),
    radius=st.floats(2.0, 8.0),
    k1=st.floats(-0.3, 0.1),
)
def test_property_project_triangulate_roundtrip(seed, n, radius, k1):
    rng = np.random.default_rng(seed)
    cams = []
    for i in range(n):
        az = rng.uniform(0, 2 * np.pi)
        el = rng.uniform(-0.3, 1.0)
        pos = radius * np.array([np.cos(az) * np.cos(el), np.sin(az) * np.cos(el), np.sin(el)]) + [0, 0, 1]
        target = rng.uniform(-0.3, 0.3, 3) + [0, 0, 1]
        dist = [k1, 0.5 * k1**2, rng.uniform(-1e-3, 1e-3), rng.uniform(-1e-3, 1e-3), 0.0]
        cams.append(Camera.look_at(f"c{i}", pos, target, fov=rng.uniform(0.6, 1.6), size=(1000, 800), dist=dist))
    rig = CameraRig(cams)
    # cameras at least 15 degrees apart (seen from the target) so the geometry is not degenerate
    dirs = rig.centers - [0, 0, 1]
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    cosang = dirs @ dirs.T
    if np.max(cosang[np.triu_indices(n, 1)]) > np.cos(np.deg2rad(15)):
        return
    X = rng.uniform(-0.4, 0.4, size=(200, 3)) + [0, 0, 1]
    uv, z = rig.project(X)
    assert np.all(z > 0)
    for method in ("svd", "inhomogeneous"):
        Xt, err = rig.triangulate(uv, method=method)
        np.testing.assert_allclose(Xt, X, atol=1e-6)
        assert np.all(err < 1e-4)
    # back-projection agrees with projection for every camera
    for c, p in zip(rig, uv):
        np.testing.assert_allclose(c.project(c.rays(p)[0] + 2.0 * c.rays(p)[1]), p, atol=1e-6)

"""Tests of the likelihood terms on synthetic frames with exact (ray-cast) silhouettes."""

from __future__ import annotations

import numpy as np
import pytest

from ambicap.body import BodyModel
from ambicap.cameras import Camera, CameraRig
from ambicap.likelihood import (
    Cloud,
    DualSilhouetteTerm,
    Likelihood,
    Observation,
    SilhouetteTerm,
    default_likelihood,
    projected_mask,
    sample_foreground,
)
from ambicap.likelihood._kernels import (
    SH_SIZE,
    _inside_capsule,
    camera_vector,
    dual_kernel,
    project_kernel,
)

render = pytest.importorskip("ambicap.synth.render")

MODEL = BodyModel()


def _rig(dist=None):
    return CameraRig(
        [
            Camera.look_at("front", (3.6, 0.8, 2.1), (0.0, 0.0, 1.0), fov=np.radians(60), size=(640, 480), dist=dist),
            Camera.look_at("side", (-0.9, 3.5, 2.3), (0.0, 0.0, 1.0), fov=np.radians(60), size=(640, 480), dist=dist),
        ]
    )


RIG = _rig()
_RAYS = {}


def exact_silhouette(model, state, camera):
    """Ground-truth silhouette: every pixel whose ray hits a cone (flat end caps, as the model)."""
    key = id(camera)
    if key not in _RAYS:
        _RAYS[key] = render.pixel_rays(camera)
    t = model.segment_table()
    length, r0, r1, aspect = (np.ascontiguousarray(t[k], float) for k in ("length", "r0", "r1", "aspect"))
    rot, org = model.segment_frames(np.atleast_2d(state)[:1])
    rot, org = np.ascontiguousarray(rot[0]), np.ascontiguousarray(org[0])
    bc, br = render.segment_bounds(rot, org, length, r0, r1, aspect, 0.0)
    w, h = camera.size
    out = np.zeros((h, w), np.float32)
    box = render.person_bbox(camera, bc, br)
    if box is None:
        return out
    x0, y0, x1, y1 = box
    shp = (y1 - y0, x1 - x0)
    depth = np.empty(shp, np.float32)
    seg = np.empty(shp, np.int16)
    nrm = np.empty(shp + (3,), np.float32)
    tex = np.empty(shp + (2,), np.float32)
    render.cast_cones(
        camera.center, _RAYS[key], x0, y0, x1, y1, rot, org, length, r0, r1, aspect, 0.0, bc, br, depth, seg, nrm, tex
    )
    out[y0:y1, x0:x1] = seg >= 0
    return out


def true_state(model=MODEL):
    x = model.default_state(position=(0.1, -0.1, None), yaw=0.4)
    i = model.dof_index
    x[i["l_shoulder_abd"]] = 0.6
    x[i["l_elbow"]] = 0.8
    x[i["r_shoulder_flex"]] = 0.7
    x[i["r_elbow"]] = 0.4
    if model.kind == "full":
        x[i["l_hip_flex"]] = 0.3
        x[i["l_knee"]] = 0.4
    return x


def random_states(model, n, rng):
    xs = np.tile(model.default_state(), (n, 1))
    xs[:, 0:2] = rng.uniform(-0.5, 0.5, (n, 2))
    xs[:, 3] = rng.uniform(-np.pi, np.pi, n)
    xs[:, 4:6] = rng.uniform(-0.15, 0.15, (n, 2))
    for s in "lr":
        i = model.dof_index[f"{s}_shoulder_abd"]
        xs[:, i : i + 4] = rng.uniform([-0.2, -0.5, -0.8, 0.0], [1.5, 2.0, 0.8, 2.2], (n, 4))
    if model.kind == "full":
        for s in "lr":
            i = model.dof_index[f"{s}_hip_abd"]
            xs[:, i : i + 4] = rng.uniform([0.0, -0.3, -0.3, 0.0], [0.4, 1.0, 0.3, 1.2], (n, 4))
    return xs


@pytest.fixture(scope="module")
def frame():
    x = true_state()
    sil = [exact_silhouette(MODEL, x, c) for c in RIG]
    return x, Observation.from_silhouettes(RIG, sil, n_foreground=300, seed=1)


def _moved(x, dx=0.0, dy=0.0, dof=None, delta=0.0):
    y = x.copy()
    y[0] += dx
    y[1] += dy
    if dof is not None:
        y[MODEL.dof_index[dof]] += delta
    return y


@pytest.mark.parametrize("term_cls", [SilhouetteTerm, DualSilhouetteTerm])
def test_term_peaks_at_truth_and_falls_off(frame, term_cls):
    x, obs = frame
    term = term_cls(MODEL)
    at_truth = term.log_likelihood(x[None], obs)[0]
    # Near-maximal at the truth: the exact silhouette is explained up to pixel rounding.
    assert at_truth > -0.1
    for direction in ((1, 0), (0, 1), (-0.7, 0.7)):
        shifts = [_moved(x, d * direction[0], d * direction[1]) for d in (0.05, 0.10, 0.20)]
        ll = term.log_likelihood(np.stack(shifts), obs)
        assert at_truth > ll[0] > ll[1] > ll[2], (direction, at_truth, ll)
    for dof in ("l_shoulder_abd", "r_shoulder_flex"):
        turned = [_moved(x, dof=dof, delta=a) for a in (0.25, 0.5, 1.0)]
        ll = term.log_likelihood(np.stack(turned), obs)
        assert at_truth > ll[0] > ll[1] > ll[2], (dof, at_truth, ll)


def test_truth_is_best_in_a_perturbed_cloud(frame):
    x, obs = frame
    rng = np.random.default_rng(3)
    cloud = x[None] + rng.normal(0, 0.08, (300, MODEL.n_dof)) * np.r_[np.ones(3), np.ones(MODEL.n_dof - 3) * 1.5]
    cloud[0] = x
    lik = default_likelihood(MODEL)
    per = lik.per_term(MODEL.clip(cloud), obs)
    for name, v in per.items():
        # Pixel rounding lets a handful of near-truth particles tie the truth.
        assert v[0] >= np.quantile(v, 0.98) - 0.02, name
    total = lik.log_likelihood(MODEL.clip(cloud), obs)
    assert np.argmax(total) == 0 or total[0] >= total.max() - 0.05


def test_upper_body_model(frame):
    upper = BodyModel(kind="upper")
    x = true_state(upper)
    obs = Observation.from_silhouettes(RIG, [exact_silhouette(upper, x, c) for c in RIG], n_foreground=200)
    lik = default_likelihood(upper)
    ll = lik.log_likelihood(np.stack([x, _moved(x, 0.1), _moved(x, 0.2)]), obs)
    assert ll[0] > ll[1] > ll[2]


def test_inside_test_matches_exact_silhouette():
    rng = np.random.default_rng(7)
    ious = {"hull": [], "capsule": []}
    for x in random_states(MODEL, 6, rng):
        for cam in RIG:
            gt = exact_silhouette(MODEL, x, cam) > 0.5
            for shape in ious:
                pm = projected_mask(MODEL, x, cam, shape).astype(bool)
                ious[shape].append((gt & pm).sum() / (gt | pm).sum())
    # Measured over these poses: hull min ~0.99, capsule min ~0.88 (bench_likelihood).
    assert min(ious["hull"]) > 0.975, ious["hull"]
    assert min(ious["capsule"]) > 0.80, ious["capsule"]
    assert np.mean(ious["hull"]) > np.mean(ious["capsule"])


def test_low_resolution_mask_is_a_subsample():
    x = true_state()
    full = projected_mask(MODEL, x, RIG[0])
    low = projected_mask(MODEL, x, RIG[0], scale=4)
    assert low.shape == (120, 160)
    assert abs(low.mean() - full.mean()) < 0.002


def test_grid_kernel_matches_plain_loop(frame):
    x, obs = frame
    rng = np.random.default_rng(0)
    cloud = Cloud(MODEL, MODEL.clip(x[None] + rng.normal(0, 0.1, (50, MODEL.n_dof))))
    term = DualSilhouetteTerm(MODEL)
    grid = term.coverage(cloud, obs)
    for c in range(len(RIG)):
        plain = np.empty(len(cloud))
        dual_kernel(
            cloud.seg_rot,
            cloud.seg_org,
            *term._seg,
            term._order,
            obs.camera_vector(c),
            term._mode,
            obs.foreground[c],
            plain,
        )
        np.testing.assert_array_equal(grid[c], plain)


def test_kernel_projection_matches_camera():
    rig = _rig(dist=[-0.12, 0.03, 0.001, -0.0015, 0.0])
    pts = np.random.default_rng(0).uniform([-1, -1, 0], [1, 1, 2], (500, 3))
    for cam in rig:
        out = np.empty((len(pts), 2))
        project_kernel(camera_vector(cam), pts, out)
        np.testing.assert_allclose(out, cam.project(pts), atol=1e-9)


def test_uneven_capsule_is_the_hull_of_two_discs():
    rng = np.random.default_rng(0)
    for _ in range(20):
        rec = np.zeros(SH_SIZE)
        c0, c1 = rng.uniform(0, 100, 2), rng.uniform(0, 100, 2)
        r0, r1 = rng.uniform(2, 30, 2)
        rec[5:11] = [*c0, *c1, r0, r1]
        p = rng.uniform(-30, 130, (400, 2))
        # Union of the linearly interpolated discs along the segment = hull of the end discs.
        s = np.linspace(0, 1, 2001)
        cs = c0 + s[:, None] * (c1 - c0)
        rs = r0 + s * (r1 - r0)
        d = np.linalg.norm(p[:, None] - cs[None], axis=2) - rs[None]
        brute = d.min(1)
        got = np.array([_inside_capsule(rec, *q) for q in p])
        clear = np.abs(brute) > 1e-2
        np.testing.assert_array_equal(got[clear], brute[clear] <= 0)


def test_points_out_of_view_count_as_background(frame):
    x, obs = frame
    far = _moved(x, dx=30.0)  # behind the front camera / out of every image
    d = SilhouetteTerm(MODEL).distances(Cloud(MODEL, far[None]), obs)
    np.testing.assert_allclose(d, 1.0)
    assert np.all(DualSilhouetteTerm(MODEL).distances(Cloud(MODEL, far[None]), obs) == 1.0)


def test_foreground_samples_lie_on_the_silhouette(frame):
    _, obs = frame
    for img, pts in zip(obs.silhouettes, obs.foreground):
        assert pts.shape == (300, 2)
        iu, iv = np.rint(pts[:, 0]).astype(int), np.rint(pts[:, 1]).astype(int)
        assert img[iv, iu].mean() > 0.98  # jitter may cross a boundary pixel
    assert sample_foreground(np.zeros((10, 10)), 5).shape == (0, 2)


def test_vectorised_equals_one_by_one(frame):
    x, obs = frame
    rng = np.random.default_rng(5)
    cloud = MODEL.clip(x[None] + rng.normal(0, 0.1, (12, MODEL.n_dof)))
    lik = default_likelihood(MODEL)
    together = lik.per_term(cloud, obs)
    for i, xi in enumerate(cloud):
        alone = lik.per_term(xi[None], obs)
        for name in together:
            assert together[name][i] == pytest.approx(alone[name][0], abs=1e-12), name


def test_likelihood_sums_terms(frame):
    x, obs = frame
    terms = [SilhouetteTerm(MODEL), DualSilhouetteTerm(MODEL)]
    lik = Likelihood(MODEL, terms, weights={"dual": 0.5})
    cloud = lik.prepare(np.stack([x, _moved(x, 0.1)]))
    per = lik.per_term(cloud, obs)
    np.testing.assert_allclose(lik(cloud, obs), per["silhouette"] + per["dual"])
    np.testing.assert_allclose(per["dual"], 0.5 * terms[1].log_likelihood(cloud, obs))


def test_observation_validates_shapes():
    with pytest.raises(ValueError):
        Observation.from_silhouettes(RIG, [np.zeros((10, 10))] * 2)
    with pytest.raises(ValueError):
        Observation(RIG, [np.zeros((480, 640))], [np.zeros((0, 2))])

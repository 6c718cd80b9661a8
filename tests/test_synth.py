"""Tests of the synthetic renderer: geometry of the silhouette, occlusion, sensor effects."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from ambicap.body import KEYPOINT_INDEX, BodyModel, sample_surface
from ambicap.synth import Appearance, Renderer, bayer_mosaic, build_room, demosaic, finish_image, room_cameras
from ambicap.synth.scene import SceneConfig, interpolate_states, subject_dimensions
from ambicap.synth.sensor import BAYER_LAYOUTS, lighting_gains

SIZE = (320, 240)


@pytest.fixture(scope="module")
def model():
    return BodyModel()


@pytest.fixture(scope="module")
def rig():
    # cam02 sits straight in front of a zero-yaw subject (azimuth 0).
    return room_cameras(3, spread_deg=60, size=SIZE)


def pose(model):
    x = model.default_state()
    x[model.dof_index["l_shoulder_flex"]] = 0.8
    x[model.dof_index["r_shoulder_abd"]] = 0.9
    x[model.dof_index["l_hip_flex"]] = 0.4
    x[model.dof_index["l_knee"]] = 0.5
    return x


@pytest.fixture(scope="module")
def renderer(model, rig):
    room = build_room(rig.centers, seed=1, clutter=False)
    return Renderer(rig, model, Appearance(), room, cap_depth=0.0, shadow=False)


def test_room_cameras_look_at_target(rig):
    assert rig.names == ["cam01", "cam02", "cam03"]
    for cam in rig:
        uv = cam.project(np.array([0.0, 0.0, 1.0]))
        assert np.allclose(uv, [(SIZE[0] - 1) / 2, (SIZE[1] - 1) / 2], atol=1e-6)
        assert 2.3 < cam.center[2] < 2.7 and np.isclose(np.hypot(*cam.center[:2]), 3.5)
    az = np.degrees(np.arctan2(rig.centers[:, 1], rig.centers[:, 0]))
    assert np.allclose(np.diff(az), 60)
    jittered = room_cameras(2, seed=4)
    assert not np.allclose(jittered.centers, room_cameras(2).centers)


def test_silhouette_matches_body(model, rig, renderer):
    x = pose(model)
    J = model.joints(x)[0]
    for c, cam in enumerate(rig):
        res = renderer.render(x, c)
        assert res.mask.sum() > 1500
        assert np.array_equal(res.mask, res.labels >= 0)
        ys, xs = np.nonzero(res.mask)
        # The silhouette's centroid sits near the pelvis (the body's mid height).
        pelvis = cam.project(J[KEYPOINT_INDEX["pelvis"]])
        assert abs(xs.mean() - pelvis[0]) < 10 and abs(ys.mean() - pelvis[1]) < 15
        u, v = np.round(cam.project(J[KEYPOINT_INDEX["head"]])).astype(int)
        assert res.mask[v, u]
        assert model.segment_names[res.labels[v, u]] == "head"


def test_face_is_skin_coloured(model, rig, renderer):
    x = model.default_state()
    J = model.joints(x)[0]
    res = renderer.render(x, 1)  # the frontal camera sees the face
    u, v = np.round(rig[1].project(J[KEYPOINT_INDEX["head"]] + [0, 0, -0.03])).astype(int)
    b, g, r = res.image[v - 1 : v + 2, u - 1 : u + 2].reshape(-1, 3).mean(0)
    skin = np.asarray(Appearance().skin)
    assert r > g > b and r - b > 30
    assert np.corrcoef([b, g, r], skin)[0, 1] > 0.95


def test_surface_samples_agree_with_mask(model, rig, renderer):
    """Independent check: projected model surface points vs the ray-cast mask."""
    x = pose(model)
    samples = sample_surface(model, 8000, seed=0)
    pts = model.to_world(x[None], samples.local, samples.segment)[0]
    rot, _ = model.segment_frames(x[None])
    nrm = np.einsum("mij,mj->mi", rot[0][samples.segment], samples.normal)
    for c, cam in enumerate(rig):
        res = renderer.render(x, c)
        uv = cam.project(pts)
        front = np.einsum("mi,mi->m", nrm, pts - cam.center) < -0.05 * np.linalg.norm(pts - cam.center, axis=1)
        pix = np.round(uv[front]).astype(int)
        dil = cv2.dilate(res.mask.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        assert dil[pix[:, 1], pix[:, 0]].mean() > 0.99
        # Every mask pixel is near some projected surface point.
        raster = np.ones(res.mask.shape, np.uint8)
        allp = np.round(uv).astype(int)
        raster[allp[:, 1], allp[:, 0]] = 0
        dist = cv2.distanceTransform(raster, cv2.DIST_L2, 3)
        assert (dist[res.mask] <= 3.0).mean() > 0.98


def test_background_far_from_person(model, rig, renderer):
    x = pose(model)
    res = renderer.render(x, 0, noise_sigma=2.0, seed=3)
    bg = renderer.background_float(0)
    patch = (slice(5, 40), slice(5, 40))
    assert not res.mask[patch].any()
    diff = res.image[patch].astype(float) - np.clip(bg[patch], 0, 255)
    assert abs(diff.mean()) < 0.5 and 1.5 < diff.std() < 2.5
    clean = renderer.render(x, 0)
    assert np.array_equal(clean.image[patch], renderer.background_image(0)[patch])


def test_occluder_hides_part_of_subject(model, rig):
    x = model.default_state()
    free_room = build_room(rig.centers, seed=1, clutter=False)
    occ_room = build_room(rig.centers, seed=1, clutter=False, occluder="box", occluder_camera=1)
    a = Renderer(rig, model, Appearance(), free_room, shadow=False).render(x, 1)
    b = Renderer(rig, model, Appearance(), occ_room, shadow=False).render(x, 1)
    hidden = a.mask & ~b.mask
    assert hidden.sum() > 300 and b.mask.sum() > 0.3 * a.mask.sum()
    assert not (b.mask & ~a.mask).any()
    names = np.array(model.segment_names)[a.labels[hidden]]
    # The cabinet (1 m high) hides the legs, never the head.
    assert "head" not in names and np.isin(names, ["l_shin", "r_shin", "l_thigh", "r_thigh", "l_foot", "r_foot"]).any()
    # Occluder pixels carry the furniture colour, not the person's.
    assert np.array_equal(
        b.image[hidden], Renderer(rig, model, Appearance(), occ_room, shadow=False).background_image(1)[hidden]
    )


@pytest.mark.parametrize("pattern", list(BAYER_LAYOUTS) + ["RGGB"])
def test_bayer_demosaics_back(model, renderer, pattern):
    img = renderer.render(pose(model), 0, noise_sigma=1.0).image
    raw = bayer_mosaic(img, pattern)
    assert raw.shape == img.shape[:2] and raw.dtype == np.uint8
    back = demosaic(raw, pattern)
    err = np.abs(back.astype(float) - img)[2:-2, 2:-2].mean()
    assert err < 6.0
    wrong = {"BG": "RG", "RG": "BG", "GB": "GR", "GR": "GB", "RGGB": "RG"}[pattern]
    assert np.abs(demosaic(raw, wrong).astype(float) - img)[2:-2, 2:-2].mean() > err + 3
    flat = np.zeros((8, 8, 3), np.uint8)
    flat[:] = (30, 120, 200)
    assert np.array_equal(demosaic(bayer_mosaic(flat, pattern), pattern)[2:-2, 2:-2], flat[2:-2, 2:-2])


def test_noise_and_gain():
    img = np.full((200, 200, 3), 100.0, np.float32)
    out = finish_image(img, (1.0, 1.0, 1.0), sigma=3.0, seed=1).astype(float)
    assert abs(out.mean() - 100) < 0.2 and abs(out.std() - 3.0) < 0.2
    assert not np.array_equal(out, finish_image(img, sigma=3.0, seed=2))
    assert np.array_equal(finish_image(img, (0.5, 1.0, 2.0))[0, 0], [50, 100, 200])
    g = lighting_gains(5.0, amplitude=0.2, period_s=20.0, temperature=0.1)
    assert g.shape == (3,) and g[0] < g[1] < g[2]


def test_tall_subject_is_taller(model, rig):
    x = model.default_state()
    heights = {}
    for name in ("default", "tall", "short"):
        m = model.with_dimensions(subject_dimensions(name))
        y = x.copy()
        y[2] = m.dimensions.hip_height
        mask = Renderer(rig, m, Appearance(), build_room(rig.centers, clutter=False), shadow=False).render(y, 1).mask
        ys = np.nonzero(mask.any(1))[0]
        heights[name] = ys.max() - ys.min()
    assert heights["tall"] > 1.05 * heights["default"] > 1.05 * 1.05 * heights["short"]
    assert subject_dimensions(1.8).height == pytest.approx(1.8)
    with pytest.raises(ValueError, match="unknown subject"):
        subject_dimensions("giant")


def test_motion_blur_only_near_person(model, rig, renderer):
    x0 = model.default_state()
    states = np.stack([x0, x0, x0])
    states[:, 0] = [-0.1, 0.0, 0.1]
    sub = interpolate_states(states, 1 + np.linspace(-0.5, 0.5, 3), model.is_circular)
    assert np.allclose(sub[:, 0], [-0.05, 0.0, 0.05])
    sharp = renderer.render(states[1], 1)
    blur = renderer.render(states[1], 1, substates=sub)
    assert np.array_equal(sharp.mask, blur.mask)
    changed = np.any(sharp.image != blur.image, axis=2)
    assert changed.sum() > 50
    near = cv2.dilate(sharp.mask.astype(np.uint8), np.ones((15, 15), np.uint8)) > 0
    assert not (changed & ~near).any()


def test_yaw_interpolation_takes_short_arc(model):
    s = np.zeros((2, model.n_dof))
    s[:, 3] = [3.0, -3.0]
    mid = interpolate_states(s, [0.5], model.is_circular)[0, 3]
    assert abs(abs(mid) - (3.0 + (2 * np.pi - 6.0) / 2)) < 1e-9


def test_skin_distractors_present(rig):
    room = build_room(rig.centers, seed=2, skin_distractors=True)
    labels = {b.label for b in room.boxes} | {s.label for s in room.spheres}
    assert {"skin_poster", "skin_box", "skin_ball"} <= labels
    assert SceneConfig().as_dict()["size"] == [640, 480]


def _hit_points(renderer, state, cam):
    """World points (M, 3) of the person's pixels in camera ``cam``, and their segment indices."""
    (x0, y0, _, _), _, depth, seg = renderer.person_layer(state, cam)
    ys, xs = np.nonzero(seg >= 0)
    o, d = renderer.cameras[cam].rays(np.stack([xs + x0, ys + y0], 1).astype(float))
    return o + d * depth[ys, xs][:, None], seg[ys, xs]


@pytest.mark.parametrize("cap_depth", [0.0, 0.6, 1.0])
def test_drawn_head_apex_is_the_stature(model, rig, cap_depth):
    """The highest drawn point of a standing subject is its stature, whatever the end caps' depth."""
    x = model.default_state()
    renderer = Renderer(rig, model, Appearance(), build_room(rig.centers, clutter=False), cap_depth=cap_depth)
    top = max(_hit_points(renderer, x, c)[0][:, 2].max() for c in range(len(rig)))
    assert top == pytest.approx(model.dimensions.height, abs=0.006)


def test_end_caps_are_as_deep_as_asked(model, rig):
    """A hand's drawn tip lies ``cap_depth * r1`` beyond its end disc (not out to the bounding sphere)."""
    x = model.default_state()  # arms down: the hand tips are the lowest points of the arms
    k = model.segment_names.index("l_hand")
    r1 = model.segment_table()["r1"][k]
    rot, org = model.segment_frames(x[None])
    for depth in (0.0, 0.6):
        renderer = Renderer(rig, model, Appearance(), build_room(rig.centers, clutter=False), cap_depth=depth)
        tips = []
        for c in range(len(rig)):
            p, s = _hit_points(renderer, x, c)
            local = (p[s == k] - org[0, k]) @ rot[0, k]
            tips.append(local[:, 2].max())
        assert max(tips) == pytest.approx(model.segment_table()["length"][k] + depth * r1, abs=0.004)


def test_feet_stay_on_the_floor_for_another_subject(model):
    """A child in an adult's bent-knee poses: the lower ankle at its standing height, never below it."""
    from ambicap.synth.scene import floor_lift, support_heights

    x = np.tile(model.default_state(), (20, 1))
    bend = np.linspace(0.0, 1.2, 20)
    for side in "lr":
        x[:, model.dof_index[f"{side}_hip_flex"]] = bend
        x[:, model.dof_index[f"{side}_knee"]] = 2 * bend
    x[:, 2] = model.dimensions.hip_height - support_heights(model, x)  # the adult squats on the floor
    x[10:12, 2] += 0.15  # and jumps
    assert np.allclose(support_heights(model, x[:10]), 0.0, atol=1e-9)
    child = model.with_dimensions(subject_dimensions("child"))
    y = x.copy()
    y[:, 2] += floor_lift(model, x, child)
    s = support_heights(child, y)
    assert np.allclose(np.delete(s, [10, 11]), 0.0, atol=1e-6)
    assert np.allclose(s[10:12], 0.15, atol=1e-6)  # the jump keeps its height

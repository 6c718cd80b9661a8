"""Body model: kinematics conventions, limits, bone lengths, surface samples."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ambicap.body import (
    BONES,
    DEFAULT_DIMENSIONS,
    KEYPOINT_INDEX,
    KEYPOINTS,
    BodyDimensions,
    BodyModel,
    ball_joint_rotation,
    root_rotation,
    sample_surface,
)
from ambicap.body.model import rot_x, rot_y, rot_z

FULL = BodyModel()
UPPER = BodyModel(kind="upper")
K = KEYPOINT_INDEX


def random_states(model, n, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.uniform(model.lower, model.upper, (n, model.n_dof))
    x[:, :3] = rng.uniform(-2, 2, (n, 3))
    return x


def reference_joints(model, x):
    """Independent FK from elementary rotations, one state at a time."""
    d = model.dimensions
    out = np.full((17, 3), np.nan)
    r0 = rot_z(x[3]) @ rot_y(x[4]) @ rot_x(x[5])
    p = x[:3]
    out[K["pelvis"]] = p
    out[K["neck"]] = p + r0 @ [0, 0, d.torso]
    out[K["head"]] = p + r0 @ [0, 0, d.torso + d.neck_to_head]
    for side, s, i in (("l", 1, 6), ("r", -1, 10)):
        sh = p + r0 @ [0, s * d.shoulder_width / 2, d.torso - d.shoulder_drop]
        ru = r0 @ rot_x(s * x[i]) @ rot_y(-x[i + 1]) @ rot_z(s * x[i + 2])
        el = sh + ru @ [0, 0, -d.upper_arm]
        rf = ru @ rot_y(-x[i + 3])
        out[K[f"{side}_shoulder"]] = sh
        out[K[f"{side}_elbow"]] = el
        out[K[f"{side}_wrist"]] = el + rf @ [0, 0, -d.forearm]
        out[K[f"{side}_hand"]] = el + rf @ [0, 0, -d.forearm - d.hand_center * d.hand]
    for side, s, i in (("l", 1, 14), ("r", -1, 18)):
        hip = p + r0 @ [0, s * d.hip_width / 2, 0]
        out[K[f"{side}_hip"]] = hip
        if model.kind == "full":
            rt = r0 @ rot_x(s * x[i]) @ rot_y(-x[i + 1]) @ rot_z(s * x[i + 2])
            kn = hip + rt @ [0, 0, -d.thigh]
            out[K[f"{side}_knee"]] = kn
            out[K[f"{side}_ankle"]] = kn + rt @ rot_y(x[i + 3]) @ [0, 0, -d.shin]
    return out


def test_keypoint_list_is_the_contract():
    assert KEYPOINTS == (
        "pelvis",
        "neck",
        "head",
        "l_shoulder",
        "l_elbow",
        "l_wrist",
        "l_hand",
        "r_shoulder",
        "r_elbow",
        "r_wrist",
        "r_hand",
        "l_hip",
        "l_knee",
        "l_ankle",
        "r_hip",
        "r_knee",
        "r_ankle",
    )


def test_closed_form_rotations_match_elementary_products():
    rng = np.random.default_rng(1)
    a, b, c = rng.uniform(-3, 3, (3, 50))
    np.testing.assert_allclose(root_rotation(a, b, c), rot_z(a) @ rot_y(b) @ rot_x(c), atol=1e-12)
    for s in (1.0, -1.0):
        np.testing.assert_allclose(ball_joint_rotation(a, b, c, s), rot_x(s * a) @ rot_y(-b) @ rot_z(s * c), atol=1e-12)


@pytest.mark.parametrize("model", [FULL, UPPER], ids=["full", "upper"])
def test_compiled_fk_matches_reference(model):
    x = random_states(model, 40, seed=2)
    joints = model.joints(x)
    assert joints.shape == (40, 17, 3)
    for i in range(len(x)):
        ref = reference_joints(model, np.concatenate([x[i], np.zeros(22 - model.n_dof)]))
        if model.kind == "upper":
            ref[[K["l_knee"], K["l_ankle"], K["r_knee"], K["r_ankle"]]] = np.nan
        np.testing.assert_allclose(joints[i], ref, atol=1e-12)


def test_upper_model_has_14_dof_and_no_legs():
    assert UPPER.n_dof == 14 and FULL.n_dof == 22
    assert UPPER.dof_names == FULL.dof_names[:14]
    x = random_states(FULL, 5, seed=3)
    ju, jf = UPPER.joints(x[:, :14]), FULL.joints(x)
    legs = [K[k] for k in ("l_knee", "l_ankle", "r_knee", "r_ankle")]
    assert np.isnan(ju[:, legs]).all()
    keep = [i for i in range(17) if i not in legs]
    np.testing.assert_allclose(ju[:, keep], jf[:, keep])
    assert not any("thigh" in n or "shin" in n or "foot" in n for n in UPPER.segment_names)


def test_zero_pose_conventions():
    """Standing, facing +x, subject's left on +y, Z up."""
    j = FULL.joints(FULL.default_state())[0]
    assert j[K["head"], 2] > j[K["neck"], 2] > j[K["pelvis"], 2] > j[K["l_knee"], 2] > j[K["l_ankle"], 2]
    assert j[K["l_shoulder"], 1] > 0 > j[K["r_shoulder"], 1]
    assert j[K["l_hip"], 1] > 0 > j[K["r_hip"], 1]
    assert j[K["l_ankle"], 2] == pytest.approx(DEFAULT_DIMENSIONS.ankle_height)


def _moved(dof, value, joint, model=FULL):
    x = model.default_state()
    x[model.dof_index[dof]] = 0.0
    before = model.joints(x)[0, K[joint]]
    x[model.dof_index[dof]] = value
    return model.joints(x)[0, K[joint]] - before


def test_angle_signs_are_mirror_symmetric_and_anatomical():
    for side, outward in (("l", 1.0), ("r", -1.0)):
        assert _moved(f"{side}_shoulder_abd", 1.0, f"{side}_elbow")[1] * outward > 0.1
        assert _moved(f"{side}_shoulder_flex", 1.0, f"{side}_elbow")[0] > 0.1  # forward
        assert _moved(f"{side}_elbow", 1.2, f"{side}_hand")[0] > 0.1  # forearm forward
        assert _moved(f"{side}_hip_abd", 0.5, f"{side}_knee")[1] * outward > 0.1
        assert _moved(f"{side}_hip_flex", 1.0, f"{side}_knee")[0] > 0.1  # thigh forward
        assert _moved(f"{side}_knee", 1.0, f"{side}_ankle")[0] < -0.1  # shin backward
    assert _moved("root_pitch", 0.5, "head")[0] > 0.1  # bends forward
    assert _moved("root_roll", 0.3, "head")[1] < -0.05  # leans to the right
    assert _moved("root_yaw", np.pi / 2, "l_shoulder")[0] < -0.1  # left side turns to -x


def test_mirrored_state_gives_mirrored_pose():
    x = random_states(FULL, 20, seed=4)
    m = x.copy()
    m[:, 1] *= -1  # y position
    m[:, 3] *= -1  # yaw
    m[:, 5] *= -1  # roll
    for a, b in ((6, 10), (14, 18)):
        m[:, a : a + 4], m[:, b : b + 4] = x[:, b : b + 4], x[:, a : a + 4]
    j, jm = FULL.joints(x), FULL.joints(m)
    swap = [KEYPOINTS.index(k.replace("l_", "#").replace("r_", "l_").replace("#", "r_")) for k in KEYPOINTS]
    mirrored = jm[:, swap] * [1, -1, 1]
    np.testing.assert_allclose(j, mirrored, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000))
def test_bone_lengths_are_preserved(seed):
    x = random_states(FULL, 8, seed=seed)
    j = FULL.joints(x)
    ref = FULL.joints(FULL.default_state())[0]
    for a, b in BONES:
        lengths = np.linalg.norm(j[:, K[a]] - j[:, K[b]], axis=-1)
        np.testing.assert_allclose(lengths, np.linalg.norm(ref[K[a]] - ref[K[b]]), atol=1e-9)


def test_clip_enforces_limits_and_wraps_yaw():
    rng = np.random.default_rng(5)
    x = rng.normal(0, 4, (200, 22))
    c = FULL.clip(x)
    assert FULL.within_limits(c).all()
    assert not FULL.within_limits(x).all()
    # yaw wraps: 3*pi/2 is the same heading as -pi/2
    y = FULL.default_state()
    y[3] = 1.5 * np.pi
    assert FULL.clip(y)[3] == pytest.approx(-0.5 * np.pi)
    np.testing.assert_allclose(FULL.joints(FULL.clip(y)), FULL.joints(y), atol=1e-12)


def test_state_size_is_checked():
    with pytest.raises(ValueError, match="22 DOF"):
        FULL.joints(np.zeros(14))
    with pytest.raises(ValueError):
        BodyModel(kind="legs")


def test_dimensions_scale_and_round_trip():
    d = DEFAULT_DIMENSIONS.scaled(1.60)
    assert d.height == pytest.approx(1.60)
    assert d.torso_aspect == DEFAULT_DIMENSIONS.torso_aspect
    assert d.upper_arm / DEFAULT_DIMENSIONS.upper_arm == pytest.approx(1.60 / DEFAULT_DIMENSIONS.height)
    assert BodyDimensions.from_dict(d.as_dict()) == d
    with pytest.raises(ValueError, match="height"):
        DEFAULT_DIMENSIONS.scaled(5.0)
    tall = BodyModel(DEFAULT_DIMENSIONS.scaled(1.95))
    j = tall.joints(tall.default_state())[0]
    assert j[K["head"], 2] + 1.2 * tall.dimensions.head_radius == pytest.approx(1.95)


def test_segment_frames_follow_the_joints():
    x = random_states(FULL, 10, seed=6)
    rot, org = FULL.segment_frames(x)
    j = FULL.joints(x)
    names = FULL.segment_names
    for seg, start, end in (
        ("l_upper_arm", "l_shoulder", "l_elbow"),
        ("r_forearm", "r_elbow", "r_wrist"),
        ("l_thigh", "l_hip", "l_knee"),
        ("r_shin", "r_knee", "r_ankle"),
    ):
        s = names.index(seg)
        np.testing.assert_allclose(org[:, s], j[:, K[start]], atol=1e-12)
        tip = org[:, s] + rot[:, s, :, 2] * FULL.segments[s].length
        np.testing.assert_allclose(tip, j[:, K[end]], atol=1e-12)
    np.testing.assert_allclose(rot @ rot.transpose(0, 1, 3, 2), np.broadcast_to(np.eye(3), rot.shape), atol=1e-12)


def test_surface_samples_lie_on_the_cones():
    s = sample_surface(FULL, 2000, seed=1)
    assert abs(len(s) - 2000) < 60
    np.testing.assert_allclose(np.linalg.norm(s.normal, axis=1), 1.0)
    for k, seg in enumerate(FULL.segments):
        p = s.local[s.segment == k]
        assert len(p) >= 4
        z = p[:, 2]
        assert z.min() >= -1e-12 and z.max() <= seg.length + 1e-12
        r = seg.r0 + (seg.r1 - seg.r0) * z / seg.length
        rho = np.hypot(p[:, 0] / seg.aspect, p[:, 1])
        on_side = np.abs(rho - r) < 1e-9
        on_cap = (np.abs(z) < 1e-12) | (np.abs(z - seg.length) < 1e-12)
        assert np.all(on_side | (on_cap & (rho <= r + 1e-9)))
    # More points on the big torso than on a hand, roughly by area.
    n = np.bincount(s.segment)
    assert n[FULL.segment_names.index("thorax")] > 4 * n[FULL.segment_names.index("l_hand")]


def test_surface_points_move_with_the_body():
    s = sample_surface(FULL, 500, seed=2)
    x = random_states(FULL, 6, seed=7)
    w = FULL.to_world(x, s.local, s.segment)
    assert w.shape == (6, len(s), 3)
    rot, org = FULL.segment_frames(x)
    ref = org[:, s.segment] + np.einsum("nmij,mj->nmi", rot[:, s.segment], s.local)
    np.testing.assert_allclose(w, ref, atol=1e-12)
    # Order of the points does not matter.
    perm = np.random.default_rng(0).permutation(len(s))
    np.testing.assert_allclose(FULL.to_world(x, s.local[perm], s.segment[perm]), w[:, perm], atol=1e-12)
    # The standing template spans its height.
    z = FULL.to_world(FULL.default_state(), s.local, s.segment)[0, :, 2]
    assert z.max() == pytest.approx(DEFAULT_DIMENSIONS.height, abs=0.01)
    assert z.min() < 0.02


def test_segment_arrays_are_public_and_consistent():
    m = BodyModel()
    S = len(m.segments)
    assert m.segment_frame.shape == (S,) and m.segment_basis.shape == (S, 3, 3) and m.segment_origin.shape == (S, 3)
    seg = np.arange(S)
    local = np.tile([0.0, 0.0, 0.05], (S, 1))
    world = m.to_world(m.default_state()[None], local, seg)[0]
    rot, org = m.segment_frames(m.default_state()[None])
    np.testing.assert_allclose(world, org[0] + np.einsum("sij,sj->si", rot[0], local), atol=1e-12)
    np.testing.assert_allclose(m.to_bone(np.zeros((S, 3)), seg), m.segment_origin)

"""Tests of ambicap.mocap: BVH loading, keypoint mapping, model fitting."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ambicap.body import DEFAULT_DIMENSIONS, BodyModel
from ambicap.body import KEYPOINT_INDEX as K
from ambicap.mocap import (
    MocapError,
    clip_keypoints,
    default_motion_path,
    dimensions_from_keypoints,
    fit_clip,
    fit_states,
    load_bvh,
)

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "mocap"


@pytest.fixture(scope="module")
def walk():
    return load_bvh(default_motion_path())


def _raw_fk(path: Path, frame: int) -> dict[str, np.ndarray]:
    """Independent BVH forward kinematics from the raw text (file units, Y up)."""
    text = path.read_text().replace("\r", "")
    head, motion = text.split("MOTION")
    toks = head.split()
    joints, stack, cur, i = [], [], None, 0
    while i < len(toks):
        t = toks[i]
        if t in ("ROOT", "JOINT"):
            joints.append({"name": toks[i + 1], "parent": stack[-1] if stack else -1})
            cur, i = len(joints) - 1, i + 2
        elif t == "End":
            cur, i = None, i + 2
        elif t == "{":
            stack.append(cur if cur is not None else stack[-1])
            i += 1
        elif t == "}":
            stack.pop()
            i += 1
        elif t == "OFFSET":
            if cur is not None:
                joints[cur]["offset"] = np.array(toks[i + 1 : i + 4], float)
            i += 4
        elif t == "CHANNELS":
            n = int(toks[i + 1])
            joints[cur]["ch"] = toks[i + 2 : i + 2 + n]
            i += 2 + n
        else:
            i += 1
    vals = np.array(motion.strip().split("\n")[2 + frame].split(), float)
    k, rot, pos, out = 0, {}, {}, {}
    for j, jd in enumerate(joints):
        ch = jd["ch"]
        v = vals[k : k + len(ch)]
        k += len(ch)
        t = jd["offset"].copy()
        order, ang = "", []
        for c, x in zip(ch, v):
            if c.endswith("position"):
                t["XYZ".index(c[0])] += x
            else:
                order += c[0]
                ang.append(x)
        r = Rotation.from_euler(order, ang, degrees=True).as_matrix()  # uppercase = intrinsic
        if jd["parent"] < 0:
            rot[j], pos[j] = r, t
        else:
            p = jd["parent"]
            rot[j], pos[j] = rot[p] @ r, pos[p] + rot[p] @ jd["offset"]
        out[jd["name"]] = pos[j]
    return out


# ------------------------------------------------------------------ loading
def test_shipped_clip_loads(walk):
    assert walk.family == "daz"
    assert walk.fps == pytest.approx(120.0)
    assert walk.n_frames == 416 - 5  # T-pose and blend-in frames skipped
    kp = clip_keypoints(walk)
    assert np.isfinite(kp).all()
    height = np.max(walk.positions[..., 2], axis=1)
    assert 1.4 < np.median(height) < 2.0
    # Floor at the lowest point of the clip.
    assert np.min(walk.positions[..., 2]) == pytest.approx(0.0, abs=1e-9)
    # Bones are rigid over frames (m, so 1 mm = 1e-3).
    p = walk.positions
    child = np.flatnonzero(walk.parents >= 0)
    lengths = np.linalg.norm(p[:, child] - p[:, walk.parents[child]], axis=-1)
    assert np.max(np.ptp(lengths, axis=0)) < 1e-3
    assert 0.2 < dimensions_from_keypoints(kp).thigh < 0.6


def test_z_up_and_left_is_left(walk):
    kp = clip_keypoints(walk)
    assert np.all(kp[:, K["head"], 2] > kp[:, K["pelvis"], 2])
    assert np.all(kp[:, K["pelvis"], 2] > kp[:, K["l_ankle"], 2])
    assert np.all(kp[:, K["pelvis"], 2] > kp[:, K["r_ankle"], 2])
    # Facing direction from the walk: the net pelvis displacement.
    walk_dir = kp[-1, K["pelvis"]] - kp[0, K["pelvis"]]
    walk_dir[2] = 0
    assert np.linalg.norm(walk_dir) > 1.0
    f = walk_dir / np.linalg.norm(walk_dir)
    left = np.cross([0.0, 0.0, 1.0], f)  # z x f is the subject's left
    for a, b in (("l_shoulder", "r_shoulder"), ("l_hip", "r_hip")):
        d = kp[:, K[a]] - kp[:, K[b]]
        assert np.median(d @ left) > 0.1, a
    # The head is in front of the neck along the walk direction.
    assert np.median((kp[:, K["head"]] - kp[:, K["neck"]]) @ f) > 0


def test_channel_order_matches_independent_fk():
    path = default_motion_path()  # DAZ: ZYX root, ZXY elsewhere
    clip = load_bvh(path, start_frame=0, center=False, on_floor=False)
    y_to_z = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
    for frame in (7, 200):
        ref = _raw_fk(path, frame)
        for name, p in ref.items():
            np.testing.assert_allclose(clip.joint(name)[frame], clip.units_m * y_to_z @ p, atol=1e-6)


def test_overrides(walk):
    c = load_bvh(default_motion_path(), fps=60, units_m=0.02, start_frame=10, center=False)
    assert c.fps == 60 and c.start_frame == 10 and c.n_frames == 406
    a = np.ptp(c.positions[..., 2])
    assert a == pytest.approx(2 * np.ptp(walk.positions[..., 2]), rel=1e-6)
    assert np.abs(np.mean(clip_keypoints(walk)[:, K["pelvis"], :2], axis=0)).max() < 1e-9


# ------------------------------------------------------------------ errors
def test_missing_file(tmp_path):
    with pytest.raises(MocapError, match="no such BVH file"):
        load_bvh(tmp_path / "nope.bvh")


def test_garbage_file(tmp_path):
    p = tmp_path / "garbage.bvh"
    p.write_text("this is not\na bvh file at all\n")
    with pytest.raises(MocapError, match="garbage.bvh"):
        load_bvh(p)
    p.write_bytes(b"\x00\xff\xfe" * 100)
    with pytest.raises(MocapError):
        load_bvh(p)


def test_unmappable_skeleton(tmp_path):
    p = tmp_path / "robot.bvh"
    p.write_text(
        "HIERARCHY\nROOT base\n{\n OFFSET 0 0 0\n"
        " CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
        " JOINT arm\n {\n  OFFSET 0 10 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n"
        "  End Site\n  {\n   OFFSET 0 5 0\n  }\n }\n}\nMOTION\nFrames: 2\nFrame Time: 0.01\n"
        "0 0 0 0 0 0 0 0 0\n0 0 0 0 0 0 10 0 0\n"
    )
    with pytest.raises(MocapError, match="robot.bvh.*cannot be mapped"):
        load_bvh(p)
    assert issubclass(MocapError, ValueError)


# ------------------------------------------------------------------ fitting
def test_fit_shipped_clip():
    m = fit_clip(default_motion_path(), "full", frames=slice(0, 60), target_fps=30)
    assert m.fps == 30 and m.states.shape == (60, 22) and m.keypoints.shape == (60, 17, 3)
    np.testing.assert_allclose(np.diff(m.times), 1 / 30)
    assert np.mean(m.residual_mm) < 30
    assert np.max(m.residual_mm) < 60
    model = m.model
    assert model.within_limits(m.states).all()
    # The residual is what it claims to be.
    err = np.linalg.norm(model.joints(m.states) - m.keypoints, axis=-1).mean(axis=1) * 1e3
    np.testing.assert_allclose(err, m.residual_mm, rtol=1e-9)


def _smooth_states(model, n, rng):
    """A smooth random trajectory inside the limits (margins keep it off the bounds)."""
    lo, hi = model.lower.copy(), model.upper.copy()
    lo[:3], hi[:3] = [-2.0, -2.0, 0.8], [2.0, 2.0, 1.1]
    lo[3], hi[3] = -np.pi, np.pi
    t = np.linspace(0, 1, n)[:, None]
    phase = rng.uniform(0, 2 * np.pi, model.n_dof)
    freq = rng.uniform(0.5, 1.5, model.n_dof)
    u = 0.5 + 0.4 * np.sin(2 * np.pi * freq * t + phase)
    x = lo + (hi - lo) * u
    x[:, 3] = np.unwrap(x[:, 3]) + 2.5 * t[:, 0] * 2 * np.pi  # turns through the +-pi seam
    return model.clip(x)


@pytest.mark.parametrize("kind", ["full", "upper"])
def test_fit_recovers_synthetic_motion(kind):
    rng = np.random.default_rng(3)
    model = BodyModel(DEFAULT_DIMENSIONS.scaled(1.7), kind)
    truth = _smooth_states(model, 80, rng)
    kp = model.joints(truth)
    res = fit_states(kp, model)
    assert model.within_limits(res.states).all()
    err = np.nanmax(np.linalg.norm(res.joints - kp, axis=-1), axis=1)
    assert np.max(err) < 1e-3
    assert np.max(res.residual_mm) < 1.0


def test_dimensions_from_model_keypoints():
    dims = DEFAULT_DIMENSIONS.scaled(1.62)
    model = BodyModel(dims)
    kp = model.joints(_smooth_states(model, 20, np.random.default_rng(0)))
    got = dimensions_from_keypoints(kp)
    for f in (
        "torso",
        "neck_to_head",
        "shoulder_width",
        "shoulder_drop",
        "hip_width",
        "upper_arm",
        "forearm",
        "hand",
        "thigh",
        "shin",
    ):
        assert getattr(got, f) == pytest.approx(getattr(dims, f), abs=1e-9), f


# ------------------------------------------------------------------ shared data
@pytest.mark.skipif(not SHARED.is_dir(), reason="shared mocap collection not available")
def test_shared_clips_fit():
    tum = load_bvh(SHARED / "tum_pointing_0.bvh")
    assert tum.family == "tum" and tum.fps == pytest.approx(100.0)
    kp = clip_keypoints(tum)
    assert np.isnan(kp[:, K["l_knee"]]).all() and np.isfinite(kp[:, K["l_wrist"]]).all()
    with pytest.raises(ValueError, match="upper"):
        fit_clip(tum, "full", frames=slice(0, 2))
    m = fit_clip(tum, "upper", frames=slice(0, 60), target_fps=30)
    assert m.states.shape[1] == 14 and np.mean(m.residual_mm) < 30

    mb = load_bvh(SHARED / "cmu_01_01_forward_jumps_turn_around.bvh")
    assert mb.family == "cmu_mb" and mb.start_frame == 1
    assert 1.4 < np.median(np.max(mb.positions[..., 2], axis=1)) < 2.0
    m = fit_clip(mb, "full", frames=slice(0, 60), target_fps=30)
    assert np.mean(m.residual_mm) < 30 and np.percentile(m.residual_mm, 95) < 40

    # CMU 62_xx header says 120 fps; true rate is 60.
    assert load_bvh(SHARED / "cmu_62_18_closing_box_daz.bvh").fps == pytest.approx(60.0)
    # CC rig: the root OFFSET carries the hip height.
    cc = load_bvh(SHARED / "cmu_02_06_bend_scoop_lift_arm_ccrig.bvh")
    assert 0.8 < np.median(clip_keypoints(cc)[:, K["pelvis"], 2]) < 1.2

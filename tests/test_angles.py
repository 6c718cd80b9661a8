"""Joint angles from keypoints (ambicap.body.angles) on poses of known angles, and angles.csv."""

import numpy as np
import pytest

from ambicap.body import KEYPOINT_INDEX, BodyModel
from ambicap.body.angles import ANGLES, angle_columns, joint_angles
from ambicap.io import AnglesWriter

MODEL = BodyModel()
A = {a: i for i, a in enumerate(ANGLES)}


def _angles(yaw=0.7, **dofs_deg):
    """Angles of the body model posed with ``dofs_deg`` (degrees; root_x etc. in metres) at heading ``yaw``."""
    x = MODEL.default_state(position=(0.4, -1.2, None), yaw=yaw)
    for name, v in dofs_deg.items():
        x[MODEL.dof_index[name]] = v if name in ("root_x", "root_y", "root_z") else np.radians(v)
    return dict(zip(ANGLES, joint_angles(MODEL.joints(x[None]))[0]))


def _standing():
    """Hand-built keypoints of a person standing straight at the origin, facing +X, arms hanging (metres)."""
    p = {
        "pelvis": (0, 0, 1.0),
        "neck": (0, 0, 1.5),
        "head": (0, 0, 1.7),
        "l_shoulder": (0, 0.2, 1.45),
        "l_elbow": (0, 0.2, 1.15),
        "l_wrist": (0, 0.2, 0.9),
        "l_hand": (0, 0.2, 0.83),
        "r_shoulder": (0, -0.2, 1.45),
        "r_elbow": (0, -0.2, 1.15),
        "r_wrist": (0, -0.2, 0.9),
        "r_hand": (0, -0.2, 0.83),
        "l_hip": (0, 0.1, 0.95),
        "l_knee": (0, 0.1, 0.5),
        "l_ankle": (0, 0.1, 0.08),
        "r_hip": (0, -0.1, 0.95),
        "r_knee": (0, -0.1, 0.5),
        "r_ankle": (0, -0.1, 0.08),
    }
    j = np.zeros((17, 3))
    for k, v in p.items():
        j[KEYPOINT_INDEX[k]] = v
    return j


def test_standing_straight_with_hanging_arms_is_all_zero():
    a = joint_angles(_standing())
    assert a.shape == (len(ANGLES),)
    assert np.allclose(a, 0.0, atol=1e-9)


def test_hand_built_squat_knee_at_ninety_degrees():
    j = _standing()
    # Right thigh horizontal forward, shin vertical: hip flexion 90, knee flexion 90.
    j[KEYPOINT_INDEX["r_knee"]] = (0.45, -0.1, 0.95)
    j[KEYPOINT_INDEX["r_ankle"]] = (0.45, -0.1, 0.53)
    # Left forearm forward from a hanging upper arm; right arm straight out sideways.
    j[KEYPOINT_INDEX["l_wrist"]] = (0.25, 0.2, 1.15)
    j[KEYPOINT_INDEX["r_elbow"]] = (0, -0.5, 1.45)
    j[KEYPOINT_INDEX["r_wrist"]] = (0, -0.75, 1.45)
    a = dict(zip(ANGLES, joint_angles(j)))
    assert a["r_knee_flexion"] == pytest.approx(90.0) and a["l_knee_flexion"] == pytest.approx(0.0)
    assert a["r_hip_flexion"] == pytest.approx(90.0) and a["r_hip_abduction"] == pytest.approx(0.0, abs=1e-9)
    assert a["l_elbow_flexion"] == pytest.approx(90.0) and a["l_shoulder_elevation"] == pytest.approx(0.0)
    assert a["r_shoulder_elevation"] == pytest.approx(90.0) and a["r_elbow_flexion"] == pytest.approx(0.0)


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.5])
def test_model_poses_of_known_angles(yaw):
    base = _angles(yaw)
    a = _angles(yaw, l_knee=90, r_elbow=60, l_hip_flex=45, r_hip_abd=30, l_shoulder_abd=90)
    assert a["l_knee_flexion"] == pytest.approx(90.0, abs=1e-6) and a["r_knee_flexion"] == pytest.approx(0, abs=1e-6)
    assert a["r_elbow_flexion"] == pytest.approx(60.0, abs=1e-6)
    assert a["l_elbow_flexion"] == pytest.approx(base["l_elbow_flexion"], abs=1e-6)
    assert a["l_hip_flexion"] == pytest.approx(45.0, abs=1e-6) and a["r_hip_flexion"] == pytest.approx(0, abs=1e-6)
    assert a["r_hip_abduction"] == pytest.approx(30.0, abs=1e-6) and a["l_hip_abduction"] == pytest.approx(0, abs=1e-6)
    assert a["l_shoulder_elevation"] == pytest.approx(90.0, abs=1e-6)
    assert a["trunk_lean"] == pytest.approx(0.0, abs=1e-6)


def test_hip_extension_and_adduction_are_negative():
    a = _angles(l_hip_flex=-20)
    assert a["l_hip_flexion"] == pytest.approx(-20.0, abs=1e-6)
    a = _angles(r_hip_abd=-15)
    assert a["r_hip_abduction"] == pytest.approx(-15.0, abs=1e-6)


def test_trunk_lean_forward_and_to_the_right():
    a = _angles(yaw=2.0, root_pitch=20)
    assert a["trunk_flexion"] == pytest.approx(20.0, abs=1e-6) and a["trunk_lean"] == pytest.approx(20.0, abs=1e-6)
    assert a["trunk_lateral_lean"] == pytest.approx(0.0, abs=1e-6)
    assert a["l_hip_flexion"] == pytest.approx(0.0, abs=1e-6)  # the thighs follow the trunk: relative angle 0
    a = _angles(yaw=2.0, root_roll=10)
    assert a["trunk_lateral_lean"] == pytest.approx(10.0, abs=1e-6) and a["trunk_flexion"] == pytest.approx(0, abs=1e-6)


def test_left_and_right_mirror():
    a = _angles(l_knee=40, l_hip_abd=25, r_elbow=70)
    b = _angles(r_knee=40, r_hip_abd=25, l_elbow=70)
    for name in ("knee_flexion", "hip_abduction", "elbow_flexion"):
        assert a[f"l_{name}"] == pytest.approx(b[f"r_{name}"], abs=1e-6)
        assert a[f"r_{name}"] == pytest.approx(b[f"l_{name}"], abs=1e-6)


def test_batches_and_missing_keypoints():
    j = np.stack([_standing()] * 3)
    j[1, KEYPOINT_INDEX["l_ankle"]] = np.nan
    j[2] = np.nan
    a = joint_angles(j[None])
    assert a.shape == (1, 3, len(ANGLES))
    assert np.isnan(a[0, 1, A["l_knee_flexion"]]) and np.isfinite(np.delete(a[0, 1], A["l_knee_flexion"])).all()
    assert np.isnan(a[0, 2]).all()
    with pytest.raises(ValueError, match="shape"):
        joint_angles(np.zeros((15, 3)))


def test_angles_csv_rows(tmp_path):
    with AnglesWriter(tmp_path / "angles.csv") as w:
        w.write(0, 0.0, _standing())
        w.write(1, 0.04, None)
    lines = (tmp_path / "angles.csv").read_text().splitlines()
    assert lines[0].split(",") == ["frame", "time_s", *angle_columns()]
    assert [float(v) for v in lines[1].split(",")[2:]] == [0.0] * len(ANGLES)
    assert lines[2] == "1,0.04" + "," * len(ANGLES)

"""``--marker-names pose2sim`` marker places, and ``ambicap kinematics`` (OpenSim scaling and inverse kinematics)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from ambicap.app.kinematics import MAIN_COORDINATES, model_markers, read_sto
from ambicap.body import KEYPOINT_INDEX, BodyModel
from ambicap.body.dimensions import DEFAULT_DIMENSIONS
from ambicap.io.outputs import TrcWriter
from ambicap.io.pose2sim import HEAD_TOP, POSE2SIM_NAMES, marker_points

try:
    import opensim  # noqa: F401

    HAVE_OPENSIM = True
except ImportError:
    HAVE_OPENSIM = False
needs_opensim = pytest.mark.skipif(not HAVE_OPENSIM, reason="OpenSim is not installed (extra 'opensim')")


def moving_states(model, n=30, fps=30.0):
    """A subject turned 0.5 rad, leaning, bending the left knee and swinging the right thigh, ``(n, 22)``."""
    t = np.arange(n) / fps
    x = np.tile(model.default_state(), (n, 1))
    x[:, 3], x[:, 4] = 0.5, 0.2
    x[:, model.dof_index["l_knee"]] = 0.6 + 0.4 * np.sin(2 * np.pi * t)
    x[:, model.dof_index["r_hip_flex"]] = 0.5 * np.sin(2 * np.pi * t)
    x[:, model.dof_index["l_elbow"]] = 1.0
    x[:, model.dof_index["r_shoulder_flex"]] = 0.8
    return x


def points(model, x):
    return {n: p for n, p in zip(POSE2SIM_NAMES, np.moveaxis(marker_points("pose2sim", model, x), 1, 0))}


def test_head_marker_is_the_top_of_the_head():
    model = BodyModel(DEFAULT_DIMENSIONS.scaled(1.6))
    x = moving_states(model)
    p = points(model, x)
    pose = model.forward(x)
    head = pose.joints[:, KEYPOINT_INDEX["head"]]
    up = pose.rotations[:, 0, :, 2]  # the torso's up axis
    r = model.dimensions.head_radius
    np.testing.assert_allclose(p["Head"] - head, HEAD_TOP * r * up, atol=1e-12)
    # the top of the model's head segment, and about as far above the neck as on Pose2Sim's model (~0.29 m)
    head_segment = model.segments[model.segment_names.index("head")]
    assert HEAD_TOP * r == pytest.approx(head_segment.p1[2] - model._offsets()["head"][2])
    d = np.linalg.norm(p["Head"] - p["Neck"], axis=-1)
    assert np.all((d > 0.22) & (d < 0.3))
    # the nose ahead of the head centre, on the face
    fwd = pose.rotations[:, 0, :, 0]
    assert np.all(np.einsum("ij,ij->i", p["Nose"] - head, fwd) > 0.8 * r)


def test_foot_markers_are_on_the_feet():
    model = BodyModel()
    d = model.dimensions
    x = moving_states(model)
    p = points(model, x)
    j = model.joints(x)
    for side, ankle in (("L", "l_ankle"), ("R", "r_ankle")):
        a = j[:, KEYPOINT_INDEX[ankle]]
        heel, big, small = p[f"{side}Heel"], p[f"{side}BigToe"], p[f"{side}SmallToe"]
        for q in (heel, big, small):  # under the ankle, above its sole
            drop = a[:, 2] - q[:, 2]
            assert np.all((drop > 0.4 * d.ankle_height) & (drop < d.ankle_height))
        assert np.allclose(np.linalg.norm(big - heel, axis=-1), np.hypot(d.foot, 0.25 * d.ankle_height), atol=0.02)
        # the toes ahead of the heel along the foot, the small toe behind the big toe
        fwd = (big - heel)[:, :2]
        assert np.all(np.einsum("ij,ij->i", (small - heel)[:, :2], fwd) < np.einsum("ij,ij->i", fwd, fwd))
    # the big toes inside the small toes: closer to each other
    big_apart = np.linalg.norm(p["LBigToe"] - p["RBigToe"], axis=-1)
    assert np.all(big_apart < np.linalg.norm(p["LSmallToe"] - p["RSmallToe"], axis=-1))


def test_measured_feet_replace_the_model_feet_within_the_gate():
    model = BodyModel()
    x = moving_states(model, n=3)
    base = points(model, x)
    feet = np.stack([base["LHeel"], base["LBigToe"], base["RHeel"], base["RBigToe"]], axis=1)
    feet[:, 1] += [0.0, 0.0, 0.03]  # the left big toe seen 3 cm higher: used, the small toe follows
    feet[:, 2] += [0.5, 0.0, 0.0]  # a right heel half a metre off: an outlier, the model's kept
    feet[0, 0] = np.nan  # not seen
    p = {n: q for n, q in zip(POSE2SIM_NAMES, np.moveaxis(marker_points("pose2sim", model, x, feet), 1, 0))}
    np.testing.assert_allclose(p["LBigToe"], feet[:, 1])
    np.testing.assert_allclose(p["LSmallToe"] - base["LSmallToe"], np.tile([0, 0, 0.03], (3, 1)), atol=1e-12)
    np.testing.assert_allclose(p["RHeel"], base["RHeel"])
    np.testing.assert_allclose(p["LHeel"], base["LHeel"])


def test_model_marker_set_matches_the_written_markers():
    assert list(model_markers(DEFAULT_DIMENSIONS)) == list(POSE2SIM_NAMES)


def write_run(folder, model, x, fps=30.0, height=None):
    folder.mkdir(parents=True, exist_ok=True)
    with TrcWriter(folder / "ambicap.trc", fps, marker_names=POSE2SIM_NAMES) as w:
        for i, p in enumerate(marker_points("pose2sim", model, x)):
            w.write(i, i / fps, p)
    if height is not None:
        (folder / "run.json").write_text(json.dumps({"model": {"size": {"stature_m": height}}}))


@needs_opensim
def test_opensim_model_markers_match_the_placement():
    import opensim

    from ambicap.app.kinematics import build_model

    d = DEFAULT_DIMENSIONS.scaled(1.62)
    osim = build_model(d, 60.0)
    ms = osim.getMarkerSet()
    assert [ms.get(i).getName() for i in range(ms.getSize())] == list(POSE2SIM_NAMES)
    # standing in the zero pose, the markers are ambicap's zero state's (facing +x) in OpenSim's axes
    state = osim.initSystem()
    model = BodyModel(d)
    x = np.zeros(22)
    x[2] = d.hip_height
    p = marker_points("pose2sim", model, x)[0]
    hip = p[0]
    for i, name in enumerate(POSE2SIM_NAMES):
        g = ms.get(name).getLocationInGround(state)
        v = p[i] - hip
        np.testing.assert_allclose([g.get(0), g.get(1), g.get(2)], [v[0], v[2], -v[1]], atol=1e-9, err_msg=name)
    assert isinstance(osim, opensim.Model)


@needs_opensim
def test_kinematics_recovers_the_joint_angles(tmp_path):
    from ambicap.app.kinematics import kinematics

    model = BodyModel(DEFAULT_DIMENSIONS.scaled(1.58))
    x = moving_states(model)
    run = tmp_path / "run"
    write_run(run, model, x, height=1.70)  # run.json's stature is not the subject's: scaling finds it
    r = kinematics(run, progress=False)
    assert r.scaled_model.is_file() and r.motion.is_file() and r.marker_errors.is_file()
    assert r.scaled_height_m == pytest.approx(1.58, abs=0.01)
    assert r.rms_error_m < 0.005
    cols, v = read_sto(r.motion)
    assert set(MAIN_COORDINATES) <= set(cols)
    deg = np.degrees
    np.testing.assert_allclose(v[:, cols.index("knee_angle_l")], deg(x[:, model.dof_index["l_knee"]]), atol=1.5)
    np.testing.assert_allclose(v[:, cols.index("elbow_flex_l")], deg(x[:, model.dof_index["l_elbow"]]), atol=1.5)
    np.testing.assert_allclose(v[:, cols.index("knee_angle_r")], 0.0, atol=1.5)
    # the feet stay flat while the shin leans: the ankle flexes with the knee (thigh near vertical)
    assert np.ptp(v[:, cols.index("ankle_angle_l")]) > 20.0


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "ambicap.cli", *args], capture_output=True, text=True, timeout=300)


def one_line_error(r) -> str:
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    return lines[0]


def test_run_without_trc_is_one_line(tmp_path):
    if HAVE_OPENSIM:
        assert "no TRC file" in one_line_error(run_cli("kinematics", str(tmp_path)))
    else:
        assert "pip install" in one_line_error(run_cli("kinematics", str(tmp_path)))


@needs_opensim
def test_marker_set_that_does_not_fit_is_one_line(tmp_path):
    with TrcWriter(tmp_path / "other.trc", 30.0, marker_names=["A", "B"]) as w:
        w.write(0, 0.0, np.zeros((2, 3)))
    line = one_line_error(run_cli("kinematics", str(tmp_path), "--height", "1.7"))
    assert "do not fit the model" in line and "--marker-names pose2sim" in line


@needs_opensim
def test_cli_writes_the_kinematics_folder(tmp_path):
    model = BodyModel()
    write_run(tmp_path, model, moving_states(model, n=10))
    r = run_cli("kinematics", str(tmp_path), "--height", f"{model.dimensions.height:.3f}", "--mass", "80")
    assert r.returncode == 0, r.stderr
    assert "scaled to" in r.stdout and "MODEL" not in r.stdout
    out = tmp_path / "kinematics"
    assert (out / "ambicap_scaled.osim").is_file() and (out / "ambicap.mot").is_file()
    assert json.loads((out / "kinematics.json").read_text())["mass_kg"] == 80.0


@needs_opensim
def test_run_with_ambicap_marker_names_is_placed_from_its_states(tmp_path):
    from ambicap.app.kinematics import kinematics
    from ambicap.app.smoothing import rewrite_outputs

    model = BodyModel(DEFAULT_DIMENSIONS.scaled(1.66))
    x = moving_states(model, n=12)
    rows = [(i, i / 30, x[i], 0.9, 2) for i in range(len(x))]
    rewrite_outputs(tmp_path, "ambicap", model, 30.0, rows, "ambicap")  # joints.csv, states.csv, ambicap.trc
    meta = {"inputs": {"fps": 30.0}, "model": {"kind": "full", "dimensions": model.dimensions.as_dict()}}
    (tmp_path / "run.json").write_text(json.dumps(meta | {"model": meta["model"] | {"size": {"height_m": 1.66}}}))
    r = kinematics(tmp_path, progress=False)
    assert (tmp_path / "kinematics" / "markers.trc").is_file()
    assert r.scaled_height_m == pytest.approx(1.66, abs=0.01)
    cols, v = read_sto(r.motion)
    np.testing.assert_allclose(v[:, cols.index("knee_angle_l")], np.degrees(x[:, model.dof_index["l_knee"]]), atol=1.5)

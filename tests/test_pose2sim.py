"""Pose2Sim projects: trial and session folders as ``ambicap track`` inputs, Pose2Sim marker names in TRC and C3D."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import ezc3d
import numpy as np
import pytest

from ambicap.app.smoothing import rewrite_outputs
from ambicap.body import KEYPOINTS, BodyModel
from ambicap.cli import main
from ambicap.io import InputError
from ambicap.io.outputs import ZUP_TO_TRC_YUP, read_trc
from ambicap.io.pose2sim import POSE2SIM_MARKERS, POSE2SIM_NAMES, find_trial_calibration, marker_names, marker_points
from ambicap.io.scene import load_scene, read_joints_csv

REAL = Path(__file__).resolve().parents[1] / "ambicap" / "data" / "real" / "pose2sim_balancing"
P2S_NAMES = ["Hip", "RHip", "RKnee", "RAnkle", "RBigToe", "RSmallToe", "RHeel"]
P2S_NAMES += ["LHip", "LKnee", "LAnkle", "LBigToe", "LSmallToe", "LHeel", "Neck", "Head", "Nose"]
P2S_NAMES += ["RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist"]
CONFIG = '[project]\nframe_rate = "auto"\n'


def make_trial(root: Path, calib_in_session: bool = False, videos: bool = True) -> Path:
    """A Pose2Sim trial of the shipped calibration and two of its videos (the calibration in the trial or above)."""
    session = root / "Session"
    trial = session / "Trial_1"
    trial.mkdir(parents=True)
    (session / "Config.toml").write_text(CONFIG)
    (trial / "Config.toml").write_text(CONFIG)
    calib_dir = (session if calib_in_session else trial) / "calibration"
    calib_dir.mkdir()
    shutil.copy(REAL / "calibration" / "Calib.toml", calib_dir / "Calib_scene.toml")
    if videos:
        (trial / "videos").mkdir()
        for cam in ("cam01", "cam02"):
            shutil.copy(REAL / "videos" / f"{cam}.mp4", trial / "videos" / f"{cam}.mp4")
    return trial


def test_marker_sets():
    assert list(marker_names("pose2sim")) == P2S_NAMES == list(POSE2SIM_NAMES)
    assert set(POSE2SIM_MARKERS) == set(KEYPOINTS) - {"head", "l_hand", "r_hand"}
    assert marker_names("ambicap") == KEYPOINTS
    assert set(POSE2SIM_MARKERS.values()) < set(P2S_NAMES)
    with pytest.raises(InputError, match="unknown marker naming 'opensim'"):
        marker_names("opensim")


def test_trial_folder_reads_as_a_scene(tmp_path):
    trial = make_trial(tmp_path)
    sc = load_scene(trial)
    assert sc.calibration_path == trial / "calibration" / "Calib_scene.toml"
    assert sc.camera_names == ["cam_01", "cam_02"]  # the calibration's cameras that have a video
    assert sc.fps == pytest.approx(60.0) and sc.n_frames == 100


def test_calibration_found_in_the_session_folder(tmp_path):
    trial = make_trial(tmp_path, calib_in_session=True)
    assert find_trial_calibration(trial) == (tmp_path / "Session" / "calibration" / "Calib_scene.toml").resolve()
    assert load_scene(trial).camera_names == ["cam_01", "cam_02"]
    # without Config.toml the folder is not a Pose2Sim trial: no search above it
    (trial / "Config.toml").unlink()
    assert find_trial_calibration(trial) is None


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "ambicap.cli", *args], capture_output=True, text=True, timeout=120)


def one_line_error(r) -> str:
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    return lines[0]


def test_trial_without_videos_is_one_line(tmp_path):
    trial = make_trial(tmp_path, videos=False)
    line = one_line_error(run_cli("track", str(trial), "--out", str(tmp_path / "out")))
    assert "videos" in line and str(trial) in line


def test_session_of_trials_names_them(tmp_path):
    make_trial(tmp_path, calib_in_session=True)
    line = one_line_error(run_cli("track", str(tmp_path / "Session"), "--out", str(tmp_path / "out")))
    assert "Pose2Sim session" in line and "Trial_1" in line


def test_track_a_trial_with_pose2sim_marker_names(tmp_path, capsys):
    trial = make_trial(tmp_path)
    out = tmp_path / "run"
    args = ["track", str(trial), "--frames", "0:5", "--particles", "50", "--background-frames", "5", "--no-video"]
    assert main([*args, "--marker-names", "pose2sim", "--out", str(out)]) == 0
    assert json.loads((out / "run.json").read_text())["smoothing"]["applied"]  # the files were rewritten
    frames, _, joints = read_joints_csv(out / "joints.csv")
    assert joints.shape == (5, 17, 3) and np.isfinite(joints).any()
    _, names, trc_frames, _, trc = read_trc(out / "ambicap.trc")
    assert names == P2S_NAMES
    np.testing.assert_array_equal(trc_frames, frames + 1)
    kept = [names.index(POSE2SIM_MARKERS[k]) for k in KEYPOINTS if k in POSE2SIM_MARKERS]
    keypoints = [i for i, k in enumerate(KEYPOINTS) if k in POSE2SIM_MARKERS]
    np.testing.assert_allclose(trc[:, kept], joints[:, keypoints] @ ZUP_TO_TRC_YUP.T, atol=1e-5, equal_nan=True)
    assert np.isfinite(trc).all()  # Head, Nose and the feet too

    f = ezc3d.c3d(str(out / "ambicap.c3d"))
    assert list(f["parameters"]["POINT"]["LABELS"]["value"]) == P2S_NAMES
    c3d_m = np.transpose(f["data"]["points"][:3], (2, 1, 0)) / 1000.0
    np.testing.assert_allclose(c3d_m, trc @ ZUP_TO_TRC_YUP, atol=1e-4, equal_nan=True)


def test_smoothing_rewrite_keeps_the_marker_names(tmp_path):
    model = BodyModel()
    states = np.tile(model.default_state(), (4, 1))
    states[:, 0] = np.linspace(0.0, 0.1, 4)
    rows = [(i, i / 30, states[i], 0.9, 2) for i in range(4)]
    rows[2] = (2, 2 / 30, None, None, None)  # a frame without estimate stays a gap
    (tmp_path / "ambicap.c3d").touch()  # the run wrote a C3D: it is rewritten too
    joints = rewrite_outputs(tmp_path, "ambicap", model, 30.0, rows, "pose2sim")
    _, names, _, _, trc = read_trc(tmp_path / "ambicap.trc")
    assert names == P2S_NAMES and trc.shape == (4, 22, 3)
    assert np.isnan(trc[2]).all() and np.isfinite(trc[[0, 1, 3]]).all()
    f = ezc3d.c3d(str(tmp_path / "ambicap.c3d"))
    assert list(f["parameters"]["POINT"]["LABELS"]["value"]) == P2S_NAMES
    expected = marker_points("pose2sim", model, states[0])[0]
    np.testing.assert_allclose(f["data"]["points"][:3, :, 0].T / 1000.0, expected, atol=1e-4)
    np.testing.assert_allclose(joints[0], model.joints(states[0])[0])

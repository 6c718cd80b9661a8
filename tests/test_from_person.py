"""Extrinsics from a person's keypoints (ambicap.cameras.from_person) on keypoints projected through a known rig."""

import numpy as np
import pytest

from ambicap.body import BodyModel
from ambicap.body.dimensions import DEFAULT_DIMENSIONS
from ambicap.cameras import Camera
from ambicap.cameras.from_person import calibrate_from_keypoints
from ambicap.cameras.validate import CalibrationError
from ambicap.cli import main
from ambicap.synth import room_cameras

HEIGHT = 1.7


def _detections(n_frames=30, noise_px=1.0, seed=0):
    """A person walking round in a circle and moving the limbs, seen by 4 room cameras; 2D keypoints with noise."""
    rng = np.random.default_rng(seed)
    model = BodyModel(DEFAULT_DIMENSIONS.scaled(HEIGHT))
    x = np.tile(model.default_state(), (n_frames, 1))
    t = np.linspace(0, 2 * np.pi, n_frames)
    x[:, 0], x[:, 1], x[:, 3] = 0.6 * np.sin(t), 0.4 * np.cos(t), t
    for k in ("l_shoulder_abd", "r_shoulder_flex", "l_elbow", "r_hip_flex", "l_knee"):
        x[:, model.dof_index[k]] = 0.6 + 0.5 * np.sin(t * rng.uniform(1, 3) + rng.uniform(0, 6))
    joints = model.joints(x)
    rig = room_cameras(4, radius=3.0, height=2.0, size=(640, 480), seed=3, dist=(-0.08, 0.02, 0, 0))
    xy, conf = {}, {}
    for c in rig:
        px = c.project(joints.reshape(-1, 3)).reshape(n_frames, 17, 2)
        xy[c.name] = px + rng.normal(0, noise_px, px.shape)
        conf[c.name] = np.ones((n_frames, 17))
    return rig, xy, conf


def _similarity(A, B):
    ma, mb = A.mean(0), B.mean(0)
    U, S, Vt = np.linalg.svd((B - mb).T @ (A - ma))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    R = U @ D @ Vt
    s = np.trace(np.diag(S) @ D) / np.sum((A - ma) ** 2)
    return s, R, mb - s * R @ ma


@pytest.fixture(scope="module")
def solved():
    rig, xy, conf = _detections()
    # 10 % of the detections wrong by up to 100 px (a detector's swaps and misses), confidence kept
    rng = np.random.default_rng(5)
    for name in xy:
        bad = rng.random(xy[name].shape[:2]) < 0.1
        xy[name][bad] += rng.uniform(-100, 100, (bad.sum(), 2))
    cams = {c.name: Camera(c.name, c.K, c.dist, size=c.size) for c in rig}
    return rig, *calibrate_from_keypoints(cams, xy, conf, HEIGHT)


def test_recovers_the_rig_up_to_its_heading(solved):
    truth, found, report = solved
    s, R, t = _similarity(found.centers, truth.centers)
    assert abs(s - 1) < 0.03  # the scale from the stature
    assert np.all(np.linalg.norm(s * found.centers @ R.T + t - truth.centers, axis=1) < 0.06)
    for i in range(1, 4):
        rel = (found[i].R @ found[0].R.T) @ (truth[i].R @ truth[0].R.T).T
        assert np.degrees(np.arccos(np.clip((np.trace(rel) - 1) / 2, -1, 1))) < 2.0
    # The world's vertical is the person's: the aligning rotation is a turn about Z, the floor at z = 0.
    assert np.degrees(np.arccos(np.clip((R @ [0, 0, 1])[2], -1, 1))) < 3.0
    assert np.allclose(found.centers[:, 2], truth.centers[:, 2], atol=0.1)
    assert all(v < 2.0 for v in report.rms.values())  # the wrong detections were left out
    assert all(report.inliers[n] < 30 * 17 for n in found.names)


def test_too_few_keypoints_are_named():
    rig, xy, conf = _detections(n_frames=4)
    conf["cam03"][:] = 0.0
    cams = {c.name: Camera(c.name, c.K, c.dist, size=c.size) for c in rig}
    with pytest.raises(CalibrationError, match=r"^camera cam03: the person's keypoints were found 0 times"):
        calibrate_from_keypoints(cams, xy, conf, HEIGHT)


def test_cli_from_person_bad_inputs_are_one_line(tmp_path, capsys):
    video = tmp_path / "cam01.mp4"
    video.write_bytes(b"")
    base = ["calibrate", "--from-person", str(tmp_path), "--out", str(tmp_path / "c.toml")]
    for extra, words in (
        ([], "--intrinsics FILE.toml"),
        (["--intrinsics", str(tmp_path / "i.toml")], "--height"),
        (["--intrinsics", str(tmp_path / "i.toml"), "--height", "4"], "implausible"),
        (["--extrinsics", str(tmp_path)], "replaces --extrinsics"),
    ):
        assert main(base + extra) == 2
        err = capsys.readouterr().err.strip()
        assert words in err and "\n" not in err
    assert main(["calibrate", "--intrinsics", str(tmp_path), "--out", str(tmp_path / "c.toml")]) == 2
    assert "--board is required" in capsys.readouterr().err

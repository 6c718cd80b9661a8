"""``ambicap.c3d``: written by the ``c3d`` library, read back by ``ezc3d`` and compared with ``joints.csv``."""

import c3d
import ezc3d
import numpy as np
import pytest

from ambicap.app import track
from ambicap.body import KEYPOINTS, BodyModel
from ambicap.io import open_inputs
from ambicap.io.c3d_writer import C3dWriter
from ambicap.io.scene import read_joints_csv
from ambicap.synth.scene import SceneConfig, generate_scene
from ambicap.tracker import TrackerConfig

MODEL = BodyModel()


@pytest.fixture(scope="module")
def tracked(tmp_path_factory):
    root = tmp_path_factory.mktemp("c3d")
    states = np.tile(MODEL.default_state(), (6, 1))
    states[:, 0] = np.linspace(0.0, 0.2, 6)
    cfg = SceneConfig(n_cameras=2, size=(320, 240), seed=3, noise_sigma=1.0)
    scene = generate_scene(states, MODEL, 25.0, root / "scene", cfg, progress=False)
    inp = open_inputs(scene=scene, frames="1:6")
    track(inp, root / "run", TrackerConfig(particles=50), no_video=True, progress=False)  # C3D on by default
    inp.close()
    return root / "run"


def test_c3d_holds_the_keypoints_of_joints_csv_in_mm(tracked):
    frames, _, joints = read_joints_csv(tracked / "joints.csv")
    f = ezc3d.c3d(str(tracked / "ambicap.c3d"))
    points = f["data"]["points"]  # (4, markers, frames), NaN for a gap
    assert list(f["parameters"]["POINT"]["LABELS"]["value"]) == list(KEYPOINTS)
    assert f["parameters"]["POINT"]["UNITS"]["value"] == ["mm"]
    assert f["parameters"]["POINT"]["RATE"]["value"][0] == pytest.approx(25.0)
    assert points.shape[1:] == (len(KEYPOINTS), len(frames))
    assert f["header"]["points"]["first_frame"] == frames[0]  # ezc3d counts from 0, as the input frames
    assert np.isfinite(joints).any()
    c3d_m = np.transpose(points[:3], (2, 1, 0)) / 1000.0
    np.testing.assert_array_equal(np.isnan(c3d_m), np.isnan(joints))
    np.testing.assert_allclose(c3d_m, joints, atol=1e-4, equal_nan=True)  # float32 mm
    assert not (tracked / "ambicap.c3d.tmp").exists()


@pytest.mark.filterwarnings("ignore:No analog data found")
def test_gaps_are_invalid_points_for_the_other_reader(tmp_path):
    path = tmp_path / "g.c3d"
    joints = np.random.default_rng(0).uniform(-1, 2, (len(KEYPOINTS), 3))
    with_nan = joints.copy()
    with_nan[3] = np.nan
    with C3dWriter(path, 30.0) as w:
        w.write(10, 10 / 30, joints)
        w.write(11, 11 / 30, None)  # no estimate
        w.write(13, 13 / 30, with_nan)  # frame 12 skipped: a gap too
    with open(path, "rb") as fh:
        reader = c3d.Reader(fh)
        assert reader.first_frame == 11 and reader.point_rate == pytest.approx(30.0)
        rows = [(i, p.copy()) for i, p, _ in reader.read_frames()]
    assert [i for i, _ in rows] == [11, 12, 13, 14]
    valid = np.array([p[:, 3] >= 0 for _, p in rows])
    assert valid[0].all() and not valid[1].any() and not valid[2].any()
    assert valid[3].sum() == len(KEYPOINTS) - 1 and not valid[3][3]
    np.testing.assert_allclose(rows[0][1][:, :3], joints * 1000, rtol=1e-6)


def test_the_file_is_valid_while_the_run_goes(tmp_path):
    path = tmp_path / "live.c3d"
    w = C3dWriter(path, 25.0, interval_s=0.0, cost_factor=0.0)  # rewrite at every frame
    for i in range(4):
        w.write(i, i / 25, np.full((len(KEYPOINTS), 3), 0.5))
        # a run killed now leaves a complete file of the frames so far
        assert ezc3d.c3d(str(path))["data"]["points"].shape[2] == i + 1
        assert not path.with_name("live.c3d.tmp").exists()
    with pytest.raises(ValueError, match="comes after"):
        w.write(2, 0.08, None)

"""Tests of the scene folder: CSV files, writer/reader round trip, dropped frames, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ambicap.body import BodyModel, keypoint_columns
from ambicap.io import (
    SceneError,
    SceneWriter,
    load_scene,
    read_joints_csv,
    read_states_csv,
    write_joints_csv,
    write_states_csv,
)
from ambicap.synth import room_cameras
from ambicap.synth.scene import SceneConfig, generate_scene

T = 5


@pytest.fixture(scope="module")
def model():
    return BodyModel()


@pytest.fixture(scope="module")
def states(model):
    x = np.repeat(model.default_state()[None], T, 0)
    x[:, 0] = np.linspace(0.0, 0.3, T)
    x[:, model.dof_index["l_elbow"]] = np.linspace(0.2, 1.0, T)
    return x


def small_config(**kw):
    base = dict(size=(160, 120), noise_sigma=1.0, seed=3)
    base.update(kw)
    return SceneConfig(**base)


def test_joints_csv_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    J = rng.normal(size=(7, 17, 3))
    J[2, 5] = np.nan
    times = np.arange(7) / 30.0
    write_joints_csv(tmp_path / "j.csv", J, times, extra_columns={"score": np.ones(7)})
    header = (tmp_path / "j.csv").read_text().splitlines()[0].split(",")
    assert header[:5] == ["frame", "time_s", "pelvis_x", "pelvis_y", "pelvis_z"]
    assert header[2:-1] == keypoint_columns() and header[-1] == "score"
    frames, t, J2 = read_joints_csv(tmp_path / "j.csv")
    assert np.array_equal(frames, np.arange(7)) and np.allclose(t, times)
    assert np.allclose(J2, J, rtol=1e-8, atol=1e-12, equal_nan=True)
    with pytest.raises(ValueError, match="shape"):
        write_joints_csv(tmp_path / "bad.csv", J[:, :10], times)


def test_states_csv_round_trip(tmp_path, model, states):
    write_states_csv(tmp_path / "s.csv", states, np.arange(T) / 25, model.dof_names, frames=np.arange(T) + 10)
    frames, t, s, names = read_states_csv(tmp_path / "s.csv")
    assert names == list(model.dof_names) and np.array_equal(frames, np.arange(T) + 10)
    assert np.allclose(s, states, rtol=1e-8)


@pytest.mark.parametrize("output", ["video", "images"])
def test_scene_round_trip(tmp_path, model, states, output):
    cfg = small_config(output=output, drop_frames={"cam02": [2]})
    path = generate_scene(states, model, 25.0, tmp_path / "scene", cfg, progress=False)
    scene = load_scene(path)
    assert scene.camera_names == ["cam01", "cam02"] and scene.n_frames == T and len(scene) == T
    assert scene.fps == 25.0 and scene.meta["complete"] and scene.meta["model_kind"] == "full"
    assert scene.dropped == {"cam01": [], "cam02": [2]}
    # Calibration equals the rig generate_scene used (room_cameras with the config's seed).
    written = json.loads((path / "scene.json").read_text())
    assert written["subject_dimensions"]["torso"] == model.dimensions.torso
    for cam in scene.rig:
        assert cam.size == (160, 120)
        uv = cam.project(np.array([0.15, 0.0, 1.0]))
        assert np.all(np.abs(uv - [79.5, 59.5]) < 20)
    frames, times, J = scene.joints()
    assert np.array_equal(frames, np.arange(T)) and np.allclose(times, np.arange(T) / 25.0)
    assert np.allclose(J, model.joints(states), atol=1e-7)
    _, _, S, names = scene.states()
    assert names == list(model.dof_names) and np.allclose(S, states, atol=1e-8)
    bgs = scene.backgrounds()
    assert all(b.shape == (120, 160, 3) for b in bgs.values())
    seen = 0
    for i, imgs in scene.frames():
        seen += 1
        for name, img in imgs.items():
            if name == "cam02" and i == 2:
                if output == "images":
                    assert img is None  # the file of a dropped frame is missing
                else:
                    assert img.shape == (120, 160, 3) and img.max() < 20  # black frame keeps sync
                continue
            assert img.shape == (120, 160, 3) and img.dtype == np.uint8
            mask = scene.silhouette(name, i)
            assert mask.shape == (120, 160) and 100 < mask.sum() < 5000
            # The subject differs from the empty room; the rest matches it up to noise/compression.
            d = np.abs(img.astype(float) - bgs[name]).mean(2)
            assert d[mask].mean() > 3 * d[~mask].mean()
    assert seen == T
    one = scene.read_frame(3)
    assert set(one) == {"cam01", "cam02"} and one["cam01"].shape == (120, 160, 3)


def test_bayer_scene(tmp_path, model, states):
    path = generate_scene(
        states[:2], model, 30, tmp_path / "raw", small_config(output="images", bayer="GB"), progress=False
    )
    scene = load_scene(path)
    assert scene.bayer == "GB"
    _, raw = next(scene.frames())
    assert raw["cam01"].shape == (120, 160)
    _, rgb = next(scene.frames(demosaic=True))
    assert rgb["cam01"].shape == (120, 160, 3)


def test_subject_preset_changes_ground_truth(tmp_path, model, states):
    path = generate_scene(
        states[:2], model, 30, tmp_path / "tall", small_config(subject="tall", write_silhouettes=False), progress=False
    )
    scene = load_scene(path)
    _, _, J = scene.joints()
    head_z = J[:, 2, 2]
    assert np.all(head_z > model.joints(states[:2])[:, 2, 2] + 0.1)
    assert scene.meta["subject_height_m"] == pytest.approx(1.92)
    # The feet stay on the floor: the root is raised by the change of hip height.
    assert np.all(np.abs(J[:, 13, 2] - model.joints(states[:2])[:, 13, 2] * 1.92 / model.dimensions.height) < 0.02)
    assert scene.silhouette("cam01", 0) is None


def test_random_drops_recorded(tmp_path, model, states):
    cfg = small_config(output="images", drop_probability=0.5, write_silhouettes=False, seed=11)
    scene = load_scene(generate_scene(states, model, 30, tmp_path / "d", cfg, progress=False))
    dropped = scene.dropped["cam02"]
    assert scene.dropped["cam01"] == [] and 0 < len(dropped) < T
    for i, imgs in scene.frames():
        assert (imgs["cam02"] is None) == (i in dropped)


def test_duplicate_drop_mode(tmp_path, model, states):
    rig = room_cameras(1, size=(64, 48))
    with SceneWriter(tmp_path / "dup", rig, 10, "video", drop_mode="duplicate") as w:
        w.write_frame(0, {"cam01": np.full((48, 64, 3), 200, np.uint8)})
        w.write_frame(1, {"cam01": None})
    scene = load_scene(tmp_path / "dup")
    imgs = [f["cam01"] for _, f in scene.frames()]
    assert len(imgs) == 2 and abs(imgs[1].mean() - 200) < 3 and scene.dropped["cam01"] == [1]


def test_interrupted_writer_marks_incomplete(tmp_path):
    rig = room_cameras(1, size=(64, 48))
    with pytest.raises(RuntimeError):
        with SceneWriter(tmp_path / "cut", rig, 10, "images", n_frames=10) as w:
            w.write_frame(0, {"cam01": np.zeros((48, 64, 3), np.uint8)})
            raise RuntimeError("killed")
    scene = load_scene(tmp_path / "cut")
    assert not scene.meta["complete"] and scene.n_frames == 1
    assert next(scene.frames())[1]["cam01"].shape == (48, 64, 3)


def test_broken_scene_errors(tmp_path, model, states):
    with pytest.raises(SceneError, match="scene folder not found"):
        load_scene(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(SceneError, match="calibration.toml"):  # scene.json is optional, the calibration is not
        load_scene(tmp_path / "empty")
    path = generate_scene(states[:2], model, 30, tmp_path / "s", small_config(write_silhouettes=False), progress=False)
    (path / "videos" / "cam02.mp4").unlink()
    scene = load_scene(path)
    with pytest.raises(SceneError, match="cam02.mp4"):
        next(scene.frames())
    (path / "groundtruth" / "joints.csv").unlink()
    with pytest.raises(SceneError, match="joints.csv"):
        scene.joints()
    (path / "calibration.toml").unlink()
    with pytest.raises(SceneError, match="calibration.toml"):
        load_scene(path)
    assert issubclass(SceneError, ValueError)


# ------------------------------------------------------------ without scene.json
def _recording(tmp_path, model, states):
    """A generated scene turned into a user's recording: no scene.json, video files named differently."""
    path = generate_scene(states, model, 25.0, tmp_path / "rec", small_config(write_silhouettes=False), progress=False)
    (path / "scene.json").unlink()
    (path / "videos" / "cam01.mp4").rename(path / "videos" / "Camera_01.mp4")
    return path


def test_scene_without_scene_json_reads_the_videos_and_calibration(tmp_path, model, states):
    path = _recording(tmp_path, model, states)
    scene = load_scene(path)
    assert scene.camera_names == ["cam01", "cam02"]
    assert scene.fps == pytest.approx(25.0) and scene.n_frames == T and scene.bayer is None
    assert scene.video_path("cam01").name == "Camera_01.mp4"
    frames = list(scene.frames())
    assert len(frames) == T and frames[0][1]["cam01"].shape == (120, 160, 3)
    assert scene.background("cam02").shape == (120, 160, 3) and scene.joints()[2].shape == (T, 17, 3)


def test_scene_without_scene_json_needs_a_matching_video(tmp_path, model, states):
    path = _recording(tmp_path, model, states)
    for p in (path / "videos").iterdir():
        p.rename(p.with_name(f"clip_{p.name}"))
    with pytest.raises(SceneError, match="no file matches a camera"):
        load_scene(path)


@pytest.mark.parametrize(
    "field, value, words",
    [
        ("fps", None, "'fps' must be a positive number"),
        ("fps", "abc", "'fps' must be a positive number"),
        ("fps", -25, "'fps' must be a positive number"),
        ("cameras", "cam01", "'cameras' must be a non-empty list of camera names, not 'cam01'"),
    ],
)
def test_bad_scene_json_field_is_one_line_naming_file_and_field(tmp_path, model, states, field, value, words):
    cfg = small_config(write_silhouettes=False)
    path = generate_scene(states[:2], model, 25.0, tmp_path / "s", cfg, progress=False)
    meta = json.loads((path / "scene.json").read_text())
    meta[field] = value
    (path / "scene.json").write_text(json.dumps(meta))
    with pytest.raises(SceneError) as e:
        load_scene(path)
    msg = str(e.value)
    assert "\n" not in msg and "scene.json" in msg and words in msg


def test_non_utf8_scene_json_and_csv_name_the_file(tmp_path, model, states):
    cfg = small_config(write_silhouettes=False)
    path = generate_scene(states[:2], model, 25.0, tmp_path / "s", cfg, progress=False)
    csv_path = path / "groundtruth" / "joints.csv"
    csv_path.write_bytes(csv_path.read_bytes().replace(b"pelvis_x", b"pelvis_\xe9x", 1))
    with pytest.raises(SceneError, match=r"joints\.csv: not UTF-8 text \(byte 0xe9"):
        load_scene(path).joints()
    (path / "scene.json").write_bytes(b'{"fps": 25, "name": "\xff"}')
    with pytest.raises(SceneError, match=r"scene\.json: not UTF-8 text \(byte 0xff"):
        load_scene(path)

"""Multi-camera inputs: matching cameras to sources, size policy, lengths/rates, bad frames, real sequence."""

from __future__ import annotations

import logging

import cv2
import numpy as np
import pytest

from ambicap.cameras import Camera, CameraRig, load_calibration, save_calibration
from ambicap.io import InputError, open_inputs, real_sequence_path
from ambicap.io.naming import match_cameras, normalise_name
from ambicap.io.sources import parse_frames


# ----------------------------------------------------------------- helpers
def _rig(names, size=(64, 48)):
    cams = []
    for i, n in enumerate(names):
        a = 2 * np.pi * i / max(1, len(names))
        cams.append(Camera.look_at(n, [4 * np.cos(a), 4 * np.sin(a), 1.5], [0, 0, 1], fov=1.0, size=size))
    return CameraRig(cams)


def _calib(tmp_path, names, size=(64, 48), fname="calib.toml"):
    p = tmp_path / fname
    save_calibration(_rig(names, size), p)
    return p


def _frame(i, size, value=None):
    w, h = size
    img = np.full((h, w, 3), 30 + (7 * i) % 200 if value is None else value, np.uint8)
    cv2.circle(img, (w // 2, h // 2), max(2, h // 6), (200, 100, 50), -1)
    return img


def _video(path, n=6, size=(64, 48), fps=10.0):
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, size)
    assert w.isOpened()
    for i in range(n):
        w.write(_frame(i, size))
    w.release()
    return path


def _images(folder, n=6, size=(64, 48), garbage=(), black=()):
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        p = folder / f"{i:06d}.png"
        if i in garbage:
            p.write_bytes(b"this is not a png at all")
        else:
            cv2.imwrite(str(p), np.zeros((size[1], size[0], 3), np.uint8) if i in black else _frame(i, size))
    return folder


def _warnings(caplog, text):
    return [r for r in caplog.records if r.levelno >= logging.WARNING and text in r.getMessage()]


# ----------------------------------------------------------------- names
def test_normalise_name_examples():
    keys = {normalise_name(n) for n in ("cam01.mp4", "cam_01", "Cam1", "camera01", "CAM-001")}
    assert keys == {"cam1"}
    assert normalise_name("cam10") != normalise_name("cam1")


def test_match_by_name_in_any_order(tmp_path, caplog):
    calib = _calib(tmp_path, ["cam_01", "cam_02", "cam_03"])
    v2 = _video(tmp_path / "Cam2.mp4")
    v1 = _video(tmp_path / "camera01.mp4")
    with caplog.at_level(logging.INFO, logger="ambicap"):
        inp = open_inputs(calib=calib, videos=[v2, v1])
    assert inp.camera_names == ["cam_02", "cam_01"]
    assert inp.mapping["cam_01"].endswith("camera01.mp4") and inp.mapping["cam_02"].endswith("Cam2.mp4")
    assert inp.mapping_how == "name"
    assert not _warnings(caplog, "match")
    assert any("cam_01 <-" in r.getMessage() for r in caplog.records)  # the mapping is logged
    full = load_calibration(calib)
    np.testing.assert_allclose(inp.rig["cam_02"].K, full["cam_02"].K)
    inp.close()


def test_match_by_order_warns(tmp_path, caplog):
    calib = _calib(tmp_path, ["cam_01", "cam_02"])
    vids = [_video(tmp_path / "left.mp4"), _video(tmp_path / "right.mp4")]
    with caplog.at_level(logging.WARNING, logger="ambicap"):
        inp = open_inputs(calib=calib, videos=vids)
    assert inp.camera_names == ["cam_01", "cam_02"] and inp.mapping_how == "order"
    assert inp.mapping["cam_01"].endswith("left.mp4")
    assert len(_warnings(caplog, "by order")) == 1
    inp.close()


def test_partial_name_match_fills_the_rest_in_order():
    pairs, how = match_cameras(["cam_01", "cam_02", "cam_03"], ["x.mp4", "cam01.mp4", "y.mp4"])
    assert how == "partial"
    assert pairs == [("cam_02", 0), ("cam_01", 1), ("cam_03", 2)]


def test_cameras_option_selects_a_subset(tmp_path):
    calib = _calib(tmp_path, ["cam_01", "cam_02", "cam_03"])
    v = _video(tmp_path / "whatever.mp4")
    inp = open_inputs(calib=calib, videos=[v], cameras="cam3")  # normalised name accepted
    assert inp.camera_names == ["cam_03"] and len(inp.rig) == 1
    inp.close()
    with pytest.raises(InputError, match="cam_09.*not in the calibration"):
        open_inputs(calib=calib, videos=[v], cameras=["cam_09"])


def test_fewer_videos_select_cameras_by_name(tmp_path):
    calib = _calib(tmp_path, ["cam_01", "cam_02", "cam_03"])
    inp = open_inputs(calib=calib, videos=[_video(tmp_path / "cam03.mp4")])
    assert inp.camera_names == ["cam_03"]
    inp.close()


def test_count_mismatch_is_one_line_error_naming_both_lists(tmp_path):
    calib = _calib(tmp_path, ["cam_01", "cam_02"])
    vids = [_video(tmp_path / f"v{i}.mp4") for i in range(3)]
    with pytest.raises(InputError) as e:
        open_inputs(calib=calib, videos=vids)
    msg = str(e.value)
    assert "\n" not in msg and "cam_01" in msg and "cam_02" in msg and "v0.mp4" in msg and "v2.mp4" in msg
    # fewer videos whose names match nothing: cannot tell which cameras they are
    with pytest.raises(InputError, match="cannot match 1 input"):
        open_inputs(calib=calib, videos=[vids[0]])


def test_missing_and_unreadable_files(tmp_path):
    calib = _calib(tmp_path, ["cam_01", "cam_02"])
    good = _video(tmp_path / "cam01.mp4")
    missing = tmp_path / "cam02.mp4"
    with pytest.raises(InputError) as e:
        open_inputs(calib=calib, videos=[good, missing])
    assert "not found" in str(e.value) and "cam02.mp4" in str(e.value) and "\n" not in str(e.value)
    missing.write_bytes(b"\x00garbage" * 100)
    with pytest.raises(InputError, match="cam02.mp4"):
        open_inputs(calib=calib, videos=[good, missing])
    empty = tmp_path / "cam02b.mp4"
    empty.write_bytes(b"")
    with pytest.raises(InputError, match="empty"):
        open_inputs(calib=calib, videos=[good, empty], cameras=["cam_01", "cam_02"])
    with pytest.raises(InputError, match="calibration file not found"):
        open_inputs(calib=tmp_path / "nope.toml", videos=[good])
    (tmp_path / "empty_dir").mkdir()
    with pytest.raises(InputError, match="empty_dir"):
        open_inputs(calib=calib, videos=[good, tmp_path / "empty_dir"])


def test_frame_range_parsing():
    assert parse_frames("2:10") == slice(2, 10, 1)
    assert parse_frames(":5") == slice(0, 5, 1)
    assert parse_frames("3:") == slice(3, None, 1)
    assert parse_frames(slice(1, 9, 2)) == slice(1, 9, 2)
    for bad in ("abc", "5:2", "1:2:0", "-1:3"):
        with pytest.raises(InputError):
            parse_frames(bad)


# ----------------------------------------------------------------- iteration
def test_iteration_frames_times_and_range(tmp_path):
    calib = _calib(tmp_path, ["cam_01", "cam_02"])
    vids = [_video(tmp_path / "cam01.mp4", n=8, fps=20), _video(tmp_path / "cam02.mp4", n=8, fps=20)]
    inp = open_inputs(calib=calib, videos=vids, frames="1:7:2")
    got = list(inp)
    assert [g[0] for g in got] == [1, 3, 5] and inp.n_frames == 3
    np.testing.assert_allclose([g[1] for g in got], [0.05, 0.15, 0.25])
    for _, _, images in got:
        assert set(images) == {"cam_01", "cam_02"}
        assert all(im.shape == (48, 64, 3) and im.dtype == np.uint8 for im in images.values())
    # the frame content is the right one (grey level encodes the index)
    ref = open_inputs(calib=calib, videos=vids)
    all_frames = {i: ims["cam_01"] for i, _, ims in ref}
    assert np.abs(got[1][2]["cam_01"].astype(int) - all_frames[3]).mean() < 3
    inp.close()
    ref.close()


def test_different_lengths_and_rates_warn_and_use_common_part(tmp_path, caplog):
    calib = _calib(tmp_path, ["cam_01", "cam_02"])
    vids = [_video(tmp_path / "cam01.mp4", n=8, fps=10), _video(tmp_path / "cam02.mp4", n=5, fps=20)]
    with caplog.at_level(logging.WARNING, logger="ambicap"):
        inp = open_inputs(calib=calib, videos=vids)
    assert inp.n_frames == 5 and inp.fps == 10
    assert _warnings(caplog, "different lengths") and _warnings(caplog, "different frame rates")
    frames = list(inp)
    assert len(frames) == 5 and all(v is not None for _, _, ims in frames for v in ims.values())
    assert frames[-1][1] == pytest.approx(0.4)  # first camera's rate
    assert not _warnings(caplog, "stopped delivering")
    inp.close()


def test_resized_video_scales_intrinsics(tmp_path, caplog):
    calib = _calib(tmp_path, ["cam_01", "cam_02"], size=(128, 96))
    vids = [_video(tmp_path / "cam01.mp4", size=(64, 48)), _video(tmp_path / "cam02.mp4", size=(128, 96))]
    with caplog.at_level(logging.WARNING, logger="ambicap"):
        inp = open_inputs(calib=calib, videos=vids)
    full = load_calibration(calib)
    assert inp.size_policy == {"cam_01": "resized", "cam_02": "same"}
    assert inp.rig["cam_01"].size == (64, 48)
    assert inp.rig["cam_01"].K[0, 0] == pytest.approx(full["cam_01"].K[0, 0] / 2)
    np.testing.assert_allclose(inp.rig["cam_01"].K, full["cam_01"].resized((64, 48)).K)
    np.testing.assert_allclose(inp.rig["cam_02"].K, full["cam_02"].K)
    assert len(_warnings(caplog, "resized")) == 1
    inp.close()


def test_few_pixel_difference_keeps_intrinsics(tmp_path, caplog):
    calib = _calib(tmp_path, ["cam_01", "cam_02"], size=(200, 100))
    a = _images(tmp_path / "cam01", n=3, size=(196, 100))  # 2 % narrower: cropped
    b = _images(tmp_path / "cam02", n=3, size=(200, 100))
    with caplog.at_level(logging.WARNING, logger="ambicap"):
        inp = open_inputs(calib=calib, videos=[a, b], fps=25)
    full = load_calibration(calib)
    assert inp.size_policy["cam_01"] == "cropped"
    assert inp.rig["cam_01"].size == (200, 100) and inp.image_sizes["cam_01"] == (196, 100)
    np.testing.assert_allclose(inp.rig["cam_01"].K, full["cam_01"].K)
    assert len(_warnings(caplog, "padding/cropping")) == 1
    _, _, ims = next(iter(inp))
    assert ims["cam_01"].shape == (100, 196, 3)
    inp.close()
    padded = open_inputs(calib=calib, videos=[a, b], fps=25, pad_to_calibration=True)
    _, _, ims = next(iter(padded))
    assert ims["cam_01"].shape == (100, 200, 3) and not ims["cam_01"][:, 196:].any()
    padded.close()


def test_incompatible_size_is_an_error(tmp_path):
    calib = _calib(tmp_path, ["cam_01"], size=(200, 100))
    a = _images(tmp_path / "cam01", n=2, size=(100, 100))
    with pytest.raises(InputError, match="cam_01.*100x100.*200x100"):
        open_inputs(calib=calib, videos=[a])


def test_corrupt_and_black_frames_give_none_with_rate_limited_warning(tmp_path, caplog):
    calib = _calib(tmp_path, ["cam_01", "cam_02"])
    a = _images(tmp_path / "cam01", n=8, garbage=(2, 3, 4, 5), black=(6,))
    b = _images(tmp_path / "cam02", n=8)
    with caplog.at_level(logging.WARNING, logger="ambicap"):
        inp = open_inputs(calib=calib, videos=[a, b], fps=10)
        frames = list(inp)
    assert [f[0] for f in frames] == list(range(8))
    for i, _, ims in frames:
        assert (ims["cam_01"] is None) == (i in (2, 3, 4, 5, 6))
        assert ims["cam_02"] is not None
    assert len(_warnings(caplog, "undecodable")) == 1  # not one per frame
    assert len(_warnings(caplog, "all-zero")) == 1
    assert inp.summary()["cam_01"]["corrupt"] == 4 and inp.summary()["cam_01"]["black"] == 1
    inp.close()


def test_missing_numbered_image_is_none(tmp_path):
    calib = _calib(tmp_path, ["cam_01"])
    a = _images(tmp_path / "cam01", n=5)
    (a / "000002.png").unlink()
    inp = open_inputs(calib=calib, videos=[a], fps=10)
    got = {i: ims["cam_01"] is None for i, _, ims in inp}
    assert got == {0: False, 1: False, 2: True, 3: False, 4: False}
    assert inp.summary()["cam_01"]["missing"] == 1


class _FailingCapture:
    """Wraps a cv2.VideoCapture and fails every read after ``n_ok`` frames (a camera that stops)."""

    def __init__(self, cap, n_ok):
        self.cap, self.n_ok, self.n = cap, n_ok, 0

    def _ok(self):
        self.n += 1
        return self.n <= self.n_ok

    def read(self):
        return self.cap.read() if self._ok() else (False, None)

    def grab(self):
        return self.cap.grab() if self._ok() else False

    def release(self):
        self.cap.release()


def test_camera_that_stops_delivering_gives_none_from_then_on(tmp_path, caplog):
    calib = _calib(tmp_path, ["cam_01", "cam_02"])
    vids = [_video(tmp_path / "cam01.mp4", n=8), _video(tmp_path / "cam02.mp4", n=8)]
    inp = open_inputs(calib=calib, videos=vids)
    src = inp._sources["cam_02"]
    src.cap = _FailingCapture(src.cap, 3)  # simulate a camera that dies after 3 frames
    with caplog.at_level(logging.WARNING, logger="ambicap"):
        frames = list(inp)
    assert len(frames) == 8
    assert [ims["cam_02"] is None for _, _, ims in frames] == [False] * 3 + [True] * 5
    assert all(ims["cam_01"] is not None for _, _, ims in frames)
    assert len(_warnings(caplog, "stopped delivering")) == 1
    assert inp.summary()["cam_02"]["ended_at"] == 3
    inp.close()


def test_all_cameras_ending_early_stops_iteration(tmp_path, caplog):
    calib = _calib(tmp_path, ["cam_01", "cam_02"])
    vids = [_video(tmp_path / "cam01.mp4", n=8), _video(tmp_path / "cam02.mp4", n=8)]
    inp = open_inputs(calib=calib, videos=vids)
    for n, k in (("cam_01", 4), ("cam_02", 2)):
        inp._sources[n].cap = _FailingCapture(inp._sources[n].cap, k)
    with caplog.at_level(logging.WARNING, logger="ambicap"):
        frames = list(inp)
    assert [f[0] for f in frames] == [0, 1, 2, 3]
    assert _warnings(caplog, "every camera stopped")
    inp.close()


def test_live_camera_index_that_cannot_open(tmp_path):
    calib = _calib(tmp_path, ["cam_01"])
    try:
        inp = open_inputs(calib=calib, videos=["7"])
    except InputError as e:
        assert "camera 7" in str(e)
    else:  # a machine with a camera 7: it is live
        assert inp.n_frames is None
        inp.close()


def test_scene_folder_input(tmp_path):
    from ambicap.io import SceneWriter

    rig = _rig(["cam_a", "cam_b"])
    with SceneWriter(tmp_path / "scene", rig, fps=15, format="images") as w:
        for i in range(4):
            w.write_frame(i, {"cam_a": _frame(i, (64, 48)), "cam_b": None if i == 1 else _frame(i, (64, 48))})
        w.write_background("cam_a", _frame(0, (64, 48)))
    inp = open_inputs(scene=tmp_path / "scene")
    assert inp.camera_names == ["cam_a", "cam_b"] and inp.fps == 15 and inp.n_frames == 4
    assert set(inp.backgrounds) == {"cam_a"}
    got = [(i, ims["cam_b"] is None) for i, _, ims in inp]
    assert got == [(0, False), (1, True), (2, False), (3, False)]
    assert inp.sources["scene"].endswith("scene")
    with pytest.raises(InputError, match="scene folder not found"):
        open_inputs(scene=tmp_path / "nope")


# ----------------------------------------------------------------- real data
def test_real_sequence_two_cameras(caplog):
    root = real_sequence_path()
    assert (root / "README.md").is_file() and (root / "LICENSE.pose2sim").is_file()
    calib = root / "calibration" / "Calib.toml"
    vids = [root / "videos" / "cam01.mp4", root / "videos" / "cam02.mp4"]
    with caplog.at_level(logging.INFO, logger="ambicap"):
        inp = open_inputs(calib=calib, videos=vids, frames="0:3")
    assert inp.camera_names == ["cam_01", "cam_02"] and inp.mapping_how == "name"
    assert inp.fps == 60 and inp.common_length == 100 and inp.n_frames == 3
    for n in ("cam_01", "cam_02"):
        assert len(_warnings(caplog, f"camera {n}: image is 1080x1920")) == 1
        assert inp.size_policy[n] == "cropped" and inp.image_sizes[n] == (1080, 1920)
    full = load_calibration(calib)
    for n in ("cam_01", "cam_02"):
        np.testing.assert_allclose(inp.rig[n].K, full[n].K)
        assert inp.rig[n].size == (1088, 1920)
    frames = list(inp)
    assert len(frames) == 3 and frames[0][2]["cam_01"].shape == (1920, 1080, 3)
    inp.close()


def test_real_sequence_all_cameras_qca():
    root = real_sequence_path()
    vids = sorted((root / "videos").glob("cam0*.mp4"))
    inp = open_inputs(calib=root / "calibration" / "Calib.qca.txt", videos=vids, frames="98:")
    assert inp.camera_names == ["cam_01", "cam_02", "cam_03", "cam_04"]
    assert inp.size_policy == {"cam_01": "cropped", "cam_02": "cropped", "cam_03": "same", "cam_04": "same"}
    assert [i for i, _, _ in inp] == [98, 99]
    inp.close()


# ----------------------------------------------------------------- scene folders, fields
def _scene(tmp_path, background_size=(64, 48)):
    from ambicap.io import SceneWriter

    rig = _rig(["cam_a", "cam_b"])
    with SceneWriter(tmp_path / "scene", rig, fps=15) as w:
        for i in range(4):
            w.write_frame(i, {"cam_a": _frame(i, (64, 48)), "cam_b": _frame(i, (64, 48))})
        w.write_background("cam_a", _frame(0, background_size))
    return tmp_path / "scene"


def test_background_of_the_wrong_size_is_reported_as_such(tmp_path):
    path = _scene(tmp_path, background_size=(32, 24))
    with pytest.raises(InputError) as e:
        open_inputs(scene=path)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith("background image") and "cam_a" in msg and "32x24" in msg
    assert "64x48" in msg and e.value.field == "background"


def test_scene_folder_without_scene_json(tmp_path):
    path = _scene(tmp_path)
    (path / "scene.json").unlink()
    (path / "videos" / "cam_b.mp4").rename(path / "videos" / "CamB.mp4")
    with open_inputs(scene=path) as inp:
        assert inp.camera_names == ["cam_a", "cam_b"] and inp.fps == pytest.approx(15) and inp.n_frames == 4
        assert inp.mapping["cam_b"].endswith("CamB.mp4") and set(inp.backgrounds) == {"cam_a"}
        assert [i for i, _, ims in inp if all(v is not None for v in ims.values())] == [0, 1, 2, 3]


def test_input_errors_name_their_field_not_a_command_line_option(tmp_path):
    calib = _calib(tmp_path, ["cam_01", "cam_02"])
    good = _video(tmp_path / "cam01.mp4")
    cases = [
        (dict(calib=calib, videos=[good], cameras=["cam_09"]), "cameras"),
        (dict(calib=calib, videos=[good, _video(tmp_path / "x.mp4"), _video(tmp_path / "y.mp4")]), "cameras"),
        (dict(calib=calib, videos=[good, good, good]), "videos"),  # the same file given thrice
        (dict(calib=calib, videos=[good], frames="9:"), "frames"),
        (dict(calib=calib, videos=[good], frames="a:b"), "frames"),
        (dict(calib=calib), "videos"),
        (dict(videos=[good]), "calib"),
        (dict(calib=tmp_path / "nope.toml", videos=[good]), "calib"),
        (dict(calib=calib, videos=[good], background=tmp_path / "nope"), "background"),
    ]
    for kwargs, field in cases:
        with pytest.raises(InputError) as e:
            open_inputs(**kwargs)
        assert e.value.field == field, kwargs
        assert "--" not in str(e.value), str(e.value)


# ----------------------------------------------------------------- silently accepted mistakes
def test_the_same_input_for_two_cameras_is_an_error(tmp_path):
    calib = _calib(tmp_path, ["cam_01", "cam_02"])
    a = _video(tmp_path / "cam01.mp4")
    (tmp_path / "sub").mkdir()
    (tmp_path / "link.mp4").symlink_to(a)
    images = _images(tmp_path / "frames")
    for videos in ([a, a], [a, tmp_path / "sub" / ".." / "cam01.mp4"], [a, tmp_path / "link.mp4"], [images, images]):
        with pytest.raises(InputError) as e:
            open_inputs(calib=calib, videos=videos)
        msg = str(e.value)
        assert "\n" not in msg and "same input" in msg and "cam_01 and cam_02" in msg and e.value.field == "videos"
    calib4 = _calib(tmp_path, ["cam_01", "cam_02", "cam_03", "cam_04"], fname="calib4.toml")
    with pytest.raises(InputError) as e:  # names cannot match: the repeated input is the reason given
        open_inputs(calib=calib4, videos=[a, a])
    assert "same input" in str(e.value) and "inputs 1 and 2" in str(e.value) and e.value.field == "videos"


def test_a_scene_giving_one_video_to_two_cameras_is_an_error(tmp_path):
    import json

    path = _scene(tmp_path)
    meta = json.loads((path / "scene.json").read_text())
    meta["videos"] = {"cam_b": "cam_a.mp4"}
    (path / "scene.json").write_text(json.dumps(meta))
    with pytest.raises(InputError) as e:
        open_inputs(scene=path)
    assert "cam_a.mp4" in str(e.value) and "cam_a and cam_b" in str(e.value) and e.value.field == "scene"
    meta["videos"] = {"cam_a": "cam_a.mp4", "cam_b": "cam_a.mp4"}
    (path / "scene.json").write_text(json.dumps(meta))
    with pytest.raises(InputError, match="field 'videos' gives the same file 'cam_a.mp4' for cameras cam_a and cam_b"):
        open_inputs(scene=path)


@pytest.mark.parametrize("cameras", ["", ",", " , ", "cam_01,", ["cam_01", ""], [""], [" "], []])
def test_an_empty_camera_name_is_an_error_not_all_cameras(tmp_path, cameras):
    calib = _calib(tmp_path, ["cam_01", "cam_02"])
    vids = [_video(tmp_path / "cam01.mp4"), _video(tmp_path / "cam02.mp4")]
    with pytest.raises(InputError) as e:
        open_inputs(calib=calib, videos=vids, cameras=cameras)
    assert e.value.field == "cameras" and "empty camera name" in str(e.value) and "\n" not in str(e.value)
    scene = _scene(tmp_path / "s")
    with pytest.raises(InputError, match="empty camera name"):
        open_inputs(scene=scene, cameras=cameras)
    with open_inputs(calib=calib, videos=vids, cameras=" cam_02 , cam_01 ") as inp:  # blanks around names are fine
        assert inp.camera_names == ["cam_02", "cam_01"]


# ----------------------------------------------------------------- cameras that deliver nothing or change size
def test_camera_that_delivers_nothing_gives_none_with_one_warning(tmp_path, caplog):
    calib = _calib(tmp_path, ["cam_01", "cam_02"])
    vids = [_video(tmp_path / "cam01.mp4", n=5), _video(tmp_path / "cam02.mp4", n=5)]
    inp = open_inputs(calib=calib, videos=vids)
    inp._sources["cam_01"].cap = _FailingCapture(inp._sources["cam_01"].cap, 0)
    with caplog.at_level(logging.WARNING, logger="ambicap"):
        frames = list(inp)
    assert [i for i, _, _ in frames] == [0, 1, 2, 3, 4]
    assert all(ims["cam_01"] is None and ims["cam_02"] is not None for _, _, ims in frames)
    warned = _warnings(caplog, "stopped delivering at frame 0")
    assert len(warned) == 1 and "cam_01" in warned[0].getMessage()
    assert inp.summary()["cam_01"]["ended_at"] == 0 and inp.summary()["cam_01"]["delivered"] == 0
    inp.close()


def test_image_folder_whose_frames_change_size_gives_none_for_those(tmp_path, caplog):
    calib = _calib(tmp_path, ["cam_01", "cam_02"])
    a = _images(tmp_path / "cam01", n=6)
    for i in (2, 4):
        cv2.imwrite(str(a / f"{i:06d}.png"), _frame(i, (32, 24)))
    b = _images(tmp_path / "cam02", n=6)
    with caplog.at_level(logging.WARNING, logger="ambicap"):
        with open_inputs(calib=calib, videos=[a, b], fps=10) as inp:
            got = {i: ims["cam_01"] is None for i, _, ims in inp}
            assert inp.summary()["cam_01"]["wrong_size"] == 2
    assert got == {0: False, 1: False, 2: True, 3: False, 4: True, 5: False}
    warned = _warnings(caplog, "frame of shape (24, 32, 3)")
    assert len(warned) == 1 and "cam_01" in warned[0].getMessage()

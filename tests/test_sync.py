"""Cameras not started together: frame offsets by hand (--offsets) and estimated (--sync auto)."""

import json
import shutil

import cv2
import numpy as np
import pytest

from ambicap.body import BodyModel
from ambicap.cli import main
from ambicap.io import InputError, open_inputs
from ambicap.io.sync import clean_signal, motion_signal, offsets_by_correlation, parse_offsets
from ambicap.synth.scene import SceneConfig, generate_scene

MODEL = BodyModel()
FRAMES = 40
SHIFT = 3


def irregular_states(n, seed=0):
    """Arms and legs moving by smoothed random amounts, so the motion is not periodic."""
    rng = np.random.default_rng(seed)
    x = np.tile(MODEL.default_state(), (n, 1))
    x[:, 0] = np.cumsum(rng.uniform(0.0, 0.05, n))
    kernel = np.ones(4) / 4
    for dof in ("l_shoulder_flex", "r_shoulder_flex", "l_hip_flex", "r_elbow"):
        x[:, MODEL.dof_index[dof]] = np.convolve(rng.normal(0, 1.0, n), kernel, mode="same")
    return x


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    cfg = SceneConfig(size=(160, 120), noise_sigma=1.0, seed=4, write_silhouettes=False)
    return generate_scene(
        irregular_states(FRAMES), MODEL, 25.0, tmp_path_factory.mktemp("sync") / "s", cfg, progress=False
    )


def read_video(path):
    cap = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        frames.append(img)
    cap.release()
    return frames


def write_video(path, frames, fps=25.0):
    h, w = frames[0].shape[:2]
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    for img in frames:
        out.write(img)
    out.release()


def shifted_scene(scene, dest, shift):
    """A copy of ``scene`` whose cam02 video starts ``shift`` frames earlier (> 0: frames prepended) or later."""
    shutil.copytree(scene, dest)
    video = dest / "videos" / "cam02.mp4"
    frames = read_video(video)
    frames = [frames[0]] * shift + frames if shift > 0 else frames[-shift:]
    write_video(video, frames)
    return dest


@pytest.mark.parametrize("shift", [SHIFT, -SHIFT])
def test_sync_auto_finds_the_shift(scene, tmp_path, shift, capsys):
    shifted = shifted_scene(scene, tmp_path / "shifted", shift)
    out = tmp_path / "out"
    argv = ["track", str(shifted), "--sync", "auto", "--particles", "20", "--no-video", "--no-c3d", "--out", str(out)]
    assert main(argv + ["--frames", "0:6"]) == 0
    printed = capsys.readouterr().out
    assert f"cam02={shift:+d}" in printed, printed
    inputs = json.loads((out / "run.json").read_text())["inputs"]
    assert inputs["offsets"] == {"cam01": 0, "cam02": shift}
    assert inputs["sync"]["method"] == "motion-energy cross-correlation" and inputs["sync"]["peaks"]["cam02"] > 0.5, (
        inputs["sync"]
    )


def test_offsets_line_up_the_frames(scene, tmp_path):
    shifted = shifted_scene(scene, tmp_path / "shifted", SHIFT)
    original = open_inputs(scene=scene)
    reference = {k: images["cam02"] for k, _, images in original}
    original.close()
    inp = open_inputs(scene=shifted)
    inp.set_offsets(parse_offsets("cam02=3", inp.camera_names))
    assert inp.n_frames == FRAMES and inp.start == 0
    got = {k: images["cam02"] for k, _, images in inp}
    inp.close()
    assert sorted(got) == list(range(FRAMES))
    # mp4v re-encoding changes the pixels a little, not the picture
    errors = [np.abs(got[k].astype(int) - reference[k].astype(int)).mean() for k in range(FRAMES)]
    assert max(errors) < 3.0, errors
    # a negative offset drops the first frames, which have no counterpart
    inp = open_inputs(scene=scene)
    inp.set_offsets({"cam02": -2})
    assert (inp.start, inp.stop, inp.n_frames) == (2, FRAMES, FRAMES - 2)
    inp.close()


def test_track_with_offsets_by_hand(scene, tmp_path, capsys):
    shifted = shifted_scene(scene, tmp_path / "shifted", -SHIFT)
    out = tmp_path / "out"
    argv = ["track", str(shifted), "--offsets", "cam_02=-3", "--particles", "20", "--no-video", "--no-c3d"]
    assert main(argv + ["--frames", "0:8", "--out", str(out)]) == 0
    assert "frame offsets: cam01=+0, cam02=-3" in capsys.readouterr().out
    inputs = json.loads((out / "run.json").read_text())["inputs"]
    assert inputs["offsets"] == {"cam01": 0, "cam02": -3} and inputs["sync"] is None
    assert len((out / "joints.csv").read_text().splitlines()) == 1 + 5  # frames 3..7


@pytest.mark.parametrize(
    "offsets, message",
    [
        ("cam02=three", "--offsets: 'cam02=three' is not CAMERA=FRAMES"),
        ("cam02", "--offsets: 'cam02' is not CAMERA=FRAMES"),
        ("cam09=1", "--offsets: camera 'cam09' is not one of the inputs' cameras"),
        ("cam02=100", "--offsets: frame range starts at"),
    ],
)
def test_bad_offsets_are_one_line(scene, tmp_path, capsys, offsets, message):
    argv = ["track", str(scene), "--offsets", offsets, "--no-video", "--out", str(tmp_path / "o")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"ambicap track: error: {message}"), err


def test_sync_and_offsets_together_is_a_usage_error(scene, tmp_path, capsys):
    argv = ["track", str(scene), "--sync", "auto", "--offsets", "cam02=1", "--out", str(tmp_path / "o")]
    assert main(argv) == 2
    assert "either --sync auto or --offsets" in capsys.readouterr().err


def test_correlation_on_synthetic_signals():
    rng = np.random.default_rng(0)
    base = np.convolve(rng.normal(size=120), np.ones(3) / 3, mode="same")
    signals = {"a": base[10:90], "b": base[15:95], "c": base[5:85]}
    offsets, peaks = offsets_by_correlation(signals, max_offset=20)
    assert offsets == {"a": 0, "b": -5, "c": 5}
    assert min(peaks.values()) > 0.99
    # a camera that sees nothing move correlates weakly
    _, peaks = offsets_by_correlation({"a": base[:80], "flat": rng.normal(size=80)}, max_offset=20)
    assert peaks["flat"] < 0.5


def test_motion_signal_marks_missing_frames():
    frames = [np.zeros((60, 80), np.uint8), np.full((60, 80), 10, np.uint8), None, np.zeros((60, 80), np.uint8)]
    e = motion_signal(frames)
    assert np.isnan(e[0]) and e[1] == pytest.approx(10.0) and np.isnan(e[2]) and np.isnan(e[3])


def test_parse_offsets_without_cameras():
    assert parse_offsets("cam01=0, cam02=-4") == {"cam01": 0, "cam02": -4}
    with pytest.raises(InputError):
        parse_offsets("cam01=1.5")


def test_clean_signal_removes_key_frame_spikes():
    rng = np.random.default_rng(1)
    motion = np.convolve(rng.normal(size=90), np.ones(3) / 3, mode="same")
    spiky = motion.copy()
    spiky[::12] += 20.0  # a codec's key frame every 12 frames
    offsets, _ = offsets_by_correlation({"a": clean_signal(spiky[:80], 25), "b": clean_signal(spiky[5:85], 25)}, 30)
    assert offsets["b"] == -5


@pytest.mark.bench
def test_eval_sync_smoke(capsys):
    from benchmarks import eval_sync

    assert eval_sync.main(["--smoke"]) == 0
    assert "shifted" in capsys.readouterr().out

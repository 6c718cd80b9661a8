"""The command line: help, subcommands, one-line errors without tracebacks."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ambicap.cli import build_parser, main

DATA = Path(__file__).parent / "data"
SUBCOMMANDS = (
    "demo",
    "track",
    "evaluate",
    "status",
    "cues",
    "synth",
    "mocap",
    "calib",
    "calibrate",
    "view",
    "batch",
    "doctor",
)


def run(*args):
    return subprocess.run([sys.executable, "-m", "ambicap.cli", *args], capture_output=True, text=True, timeout=120)


def test_help_lists_subcommands():
    r = run("--help")
    assert r.returncode == 0
    for name in SUBCOMMANDS:
        assert name in r.stdout


@pytest.mark.parametrize("name", SUBCOMMANDS)
def test_each_subcommand_has_help(name):
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args([name, "--help"])
    assert e.value.code == 0


def test_calib_show_and_convert(tmp_path, capsys):
    assert main(["calib", "show", str(DATA / "calibration" / "Calib.qca.txt")]) == 0
    out = capsys.readouterr().out
    assert "4 camera(s)" in out and "cam_01" in out
    target = tmp_path / "c.toml"
    assert main(["calib", "convert", str(DATA / "calibration" / "Calib.qca.txt"), str(target)]) == 0
    assert target.exists()
    assert main(["calib", "show", str(target)]) == 0


@pytest.mark.parametrize(
    "args, words",
    [
        (("calib", "show", "missing.toml"), "not found"),
        (("mocap", "missing.bvh"), "missing.bvh"),
        (("synth", "--out", "x", "--cameras", "1"), "--cameras"),
        (("synth", "--out", "x", "--size", "big"), "--size"),
        (("synth", "--out", "x", "--distractors", "aliens"), "aliens"),
    ],
)
def test_bad_input_gives_one_line_error(args, words):
    r = run(*args)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip() and "%|" not in ln]
    assert len(lines) == 1 and words in lines[0], r.stderr


def test_mocap_fits_the_shipped_clip(capsys):
    assert main(["mocap", "--frames", "20"]) == 0
    out = capsys.readouterr().out
    assert "cmu_07_03_walk" in out and "residual mean" in out


def test_synth_writes_a_scene_that_reads_back(tmp_path):
    from ambicap.io.scene import load_scene

    out = tmp_path / "scene"
    r = run(
        "synth",
        "--cameras",
        "3",
        "--frames",
        "6",
        "--size",
        "160x120",
        "--subject",
        "tall",
        "--distractors",
        "skin,occluder",
        "--out",
        str(out),
    )
    assert r.returncode == 0, r.stderr
    scene = load_scene(out)
    assert scene.camera_names == ["cam01", "cam02", "cam03"]
    assert scene.n_frames == 6
    _, times, joints = scene.joints()
    assert joints.shape == (6, 17, 3) and np.isfinite(joints).all()
    # the tall preset is about 1.92 m: the head centre is well above 1.6 m
    assert joints[:, 2, 2].mean() > 1.65
    frame = scene.read_frame(0)
    assert all(img.shape == (120, 160, 3) for img in frame.values())


def test_demo_writes_contact_sheet(tmp_path):
    import json

    import cv2

    r = run("demo", "--frames", "8", "--size", "320x240", "--real-frames", "6", "--out", str(tmp_path / "demo"))
    assert r.returncode == 0, r.stderr
    sheet = cv2.imread(str(tmp_path / "demo" / "contact_sheet.png"))
    assert sheet is not None and sheet.shape[0] > 200
    assert "contact sheet" in r.stdout
    # the default cues (auto): the learned keypoints where MediaPipe is installed, and the output says so
    from ambicap.cues.learned import learned_available

    expected = "both" if learned_available() else "paper"
    assert f"cues            {expected}" in r.stdout
    run_json = json.loads((tmp_path / "demo" / "track_synthetic" / "run.json").read_text())
    assert run_json["cues"] == expected
    # The demo's scene: 30 fps and the renderer's default outfit, whatever the seed (see _cmd_demo).
    from ambicap.synth.appearance import Appearance

    meta = json.loads((tmp_path / "demo" / "scene" / "scene.json").read_text())
    assert meta["fps"] == 30.0
    assert meta["appearance"]["trousers"] == list(Appearance().trousers)


def test_library_errors_are_mapped_to_the_option(tmp_path, capsys):
    from ambicap.cli import _error_line
    from ambicap.io import InputError

    assert _error_line(InputError("frame range 'x' is empty", field="frames")) == "--frames: frame range 'x' is empty"
    assert _error_line(InputError("video a.mp4 is empty (0 bytes)")) == "video a.mp4 is empty (0 bytes)"
    calib = DATA / "calibration" / "Calib.qca.txt"
    video = tmp_path / "cam_01.mp4"
    video.write_bytes(b"x")
    assert main(["track", "--calib", str(calib), "--videos", str(video), "--cameras", "cam_09"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ambicap track: error: --cameras: camera 'cam_09' is not in"), err


def test_track_a_scene_folder_without_scene_json(tmp_path, capsys):
    from ambicap.body import BodyModel
    from ambicap.synth.scene import SceneConfig, generate_scene

    model = BodyModel()
    states = np.repeat(model.default_state()[None], 4, 0)
    cfg = SceneConfig(size=(160, 120), noise_sigma=1.0, seed=3, write_silhouettes=False)
    scene = generate_scene(states, model, 25.0, tmp_path / "rec", cfg, progress=False)
    (scene / "scene.json").unlink()
    out = tmp_path / "out"
    assert main(["track", str(scene), "--particles", "50", "--no-video", "--out", str(out)]) == 0
    assert "tracking 2 cameras (cam01, cam02) at 25 fps" in capsys.readouterr().out
    assert len((out / "joints.csv").read_text().splitlines()) == 1 + 4


@pytest.mark.parametrize(("flag", "expected"), [([], {}), (["--search"], True), (["--no-search"], False)])
def test_search_option_reaches_the_refinement(flag, expected):
    from ambicap.cli_common import _tracker_config
    from ambicap.refine import RefineConfig

    args = build_parser().parse_args(["track", "scene", *flag])
    cfg = _tracker_config(args)
    if expected == {}:
        assert cfg.refine_options == {}
        return
    refine = RefineConfig(**cfg.refine_options)
    assert refine.torso_search is expected and refine.limb_search is expected

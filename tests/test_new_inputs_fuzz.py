"""Property-based fuzzing (hypothesis) of what ``calibrate``, ``--offsets``, ``--sync``, ``view`` and ``status`` read.

Each test damages a valid input (truncation, flipped or inserted bytes, random bytes, a board of
another size, an offset out of range, a run.json whose values have other types) and asserts the
command either works or stops with one line naming the file and the problem: exit status 2 from
the command line, or an :class:`~ambicap.io.InputError` / ``ValueError`` of one line from the
library; a traceback, an internal error (status 1) or another exception fails the test.
"""

from __future__ import annotations

import contextlib
import io
import json
import shutil
import socket
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ambicap.app import run_status, track
from ambicap.body import BodyModel
from ambicap.cli import main
from ambicap.io import InputError, open_inputs
from ambicap.io.sync import estimate_offsets, parse_offsets
from ambicap.synth.scene import SceneConfig, generate_scene
from ambicap.tracker import TrackerConfig

# derandomize: the same examples on every run (a reproducible suite); raise max_examples locally to hunt.
FUZZ = settings(
    max_examples=30, deadline=None, database=None, derandomize=True, suppress_health_check=list(HealthCheck)
)
REAL_BOARD = Path(__file__).parent / "data" / "calib_board" / "cam02"
REAL_SPEC = "checkerboard:5x8:0.06"
MODEL = BodyModel()


def run(*args) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main([str(a) for a in args])
    return code, err.getvalue()


def one_line_or_ok(code: int, err: str, *names: str) -> None:
    """Status 0, or status 2 with one line naming one of ``names``."""
    if code == 0:
        return
    lines = [line for line in err.strip().splitlines() if "error" in line or "Traceback" in line]
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert any(n in lines[0] for n in names), lines[0]


def mutate(data: bytes, draw) -> bytes:
    kind = draw(st.sampled_from(["truncate", "flip", "insert", "random"]))
    if kind == "truncate":
        return data[: draw(st.integers(0, max(0, len(data) - 1)))]
    if kind == "random":
        return draw(st.binary(min_size=0, max_size=600))
    b = bytearray(data)
    for _ in range(draw(st.integers(1, 20))):
        at = draw(st.integers(0, max(0, len(b) - 1)))
        if kind == "flip" and b:
            b[at] ^= draw(st.integers(1, 255))
        else:
            b[at:at] = draw(st.binary(min_size=1, max_size=16))
    return bytes(b)


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    x = np.tile(MODEL.default_state(), (6, 1))
    x[:, 0] = np.linspace(0, 0.2, 6)
    cfg = SceneConfig(n_cameras=2, seed=4, size=(160, 120), noise_sigma=1.0)
    return generate_scene(x, MODEL, 25.0, tmp_path_factory.mktemp("scene") / "s", cfg, progress=False)


@pytest.fixture(scope="module")
def run_dir(scene, tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    inp = open_inputs(scene=scene)
    try:
        track(inp, out, TrackerConfig(particles=30), cues="paper", no_video=True, progress=False)
    finally:
        inp.close()
    return out


# ------------------------------------------------------------------ calibrate
@settings(FUZZ, max_examples=5)
@given(data=st.data())
def test_calibrate_on_damaged_board_images_or_a_board_of_another_size_is_one_line(data, tmp_path_factory):
    folder = tmp_path_factory.mktemp("views") / "cam02"
    shutil.copytree(REAL_BOARD, folder)
    views = sorted(folder.iterdir())
    for p in views[4:]:  # three views are enough to find the board or not: a shorter test
        p.unlink()
    views = views[:4]
    for p in data.draw(st.lists(st.sampled_from(views), max_size=2, unique=True)):
        p.write_bytes(mutate(p.read_bytes(), data.draw))
    if data.draw(st.booleans()):
        sx, sy = data.draw(st.integers(3, 12)), data.draw(st.integers(3, 12))
        spec = f"checkerboard:{sx}x{sy}:0.06"
    else:
        spec = REAL_SPEC
    code, err = run("calibrate", "--board", spec, "--intrinsics", folder, "--out", folder.parent / "c.toml")
    one_line_or_ok(code, err, str(folder), "--board", "--intrinsics")


@FUZZ
@given(data=st.data())
def test_calibrate_on_damaged_board_videos_is_one_line(data, scene, tmp_path_factory):
    folder = tmp_path_factory.mktemp("videos")
    for name in ("cam01.mp4", "cam02.mp4"):
        (folder / name).write_bytes(mutate((scene / "videos" / name).read_bytes(), data.draw))
    code, err = run("calibrate", "--board", REAL_SPEC, "--extrinsics", folder, "--out", folder / "c.toml")
    one_line_or_ok(code, err, "cam01.mp4", "cam02.mp4", "--extrinsics", "--board", "--intrinsics")


# ------------------------------------------------------------------ --offsets, --sync
@FUZZ
@given(
    text=st.one_of(
        st.text(max_size=30),
        st.builds(
            lambda a, b: f"cam01={a},cam02={b}",
            st.integers(-(10**20), 10**20),
            st.integers(-(10**6), 10**6),
        ),
    )
)
def test_offsets_of_any_text_or_range_are_one_line(text, scene):
    inp = open_inputs(scene=scene)
    try:
        offsets = parse_offsets(text, inp.camera_names)
        inp.set_offsets(offsets)
    except InputError as exc:
        assert "\n" not in str(exc) and exc.field == "offsets"
    else:
        assert inp.n_frames is not None and inp.n_frames >= 1
    finally:
        inp.close()


@FUZZ
@given(data=st.data())
def test_sync_on_a_damaged_video_is_one_line(data, scene, tmp_path_factory):
    copy = tmp_path_factory.mktemp("sync") / "s"
    shutil.copytree(scene, copy)
    video = copy / "videos" / data.draw(st.sampled_from(["cam01.mp4", "cam02.mp4"]))
    video.write_bytes(mutate(video.read_bytes(), data.draw))
    try:
        inp = open_inputs(scene=copy)
    except ValueError as exc:  # InputError, SceneError: the video cannot be opened
        assert "\n" not in str(exc) and video.name in str(exc)
        return
    try:
        estimate_offsets(lambda sel: open_inputs(scene=copy, frames=sel), inp.camera_names, inp.fps, inp.common_length)
    except ValueError as exc:
        assert "\n" not in str(exc), exc
    finally:
        inp.close()


# ------------------------------------------------------------------ status, view
_VALUES = st.one_of(
    st.none(), st.booleans(), st.integers(-(2**70), 2**70), st.floats(), st.text(max_size=8), st.lists(st.integers())
)


@FUZZ
@given(data=st.data())
def test_status_of_a_damaged_run_folder_is_one_line(data, run_dir, tmp_path_factory):
    copy = tmp_path_factory.mktemp("status") / "run"
    shutil.copytree(run_dir, copy)
    log = json.loads((copy / "run.json").read_text())
    if data.draw(st.booleans()):
        (copy / "run.json").write_bytes(mutate((copy / "run.json").read_bytes(), data.draw))
    else:
        for key in data.draw(st.lists(st.sampled_from(["status", "pid", "host", "process_start", "frames_written"]))):
            log[key] = data.draw(_VALUES)
        if data.draw(st.booleans()):
            log["host"] = socket.gethostname()  # so that the pid is looked at
        log.setdefault("status", "running")
        (copy / "run.json").write_text(json.dumps(log))
    joints = copy / "joints.csv"
    joints.write_bytes(mutate(joints.read_bytes(), data.draw))
    try:
        st_ = run_status(copy)
    except InputError as exc:
        assert "\n" not in str(exc) and "run.json" in str(exc)
    else:
        assert isinstance(st_.frames_written, int) and st_.frames_written >= 0
        assert "\n" not in st_.line()
    code, err = run("status", copy)
    assert code in (0, 2, 3), err
    assert "Traceback" not in err and "internal error" not in err


@FUZZ
@given(data=st.data())
def test_view_of_a_damaged_recording_or_run_folder_is_one_line(data, run_dir, tmp_path_factory):
    pytest.importorskip("rerun")
    copy = tmp_path_factory.mktemp("view") / "run"
    shutil.copytree(run_dir, copy)
    what = data.draw(st.sampled_from(["ambicap.rrd", "joints.csv", "run.json"]))
    if what == "ambicap.rrd":
        head = data.draw(st.sampled_from([b"", b"RRF2\x00\x01\x00\x00", b"RRF2\x01\x00\x00\x00"]))
        (copy / what).write_bytes(head + data.draw(st.binary(max_size=300)))
    else:
        (copy / what).write_bytes(mutate((copy / what).read_bytes(), data.draw))
    code, err = run("view", copy, "--dry-run")
    if what == "ambicap.rrd":
        assert code == 2, err  # not a recording of this Rerun: never handed to the viewer
    one_line_or_ok(code, err, what)

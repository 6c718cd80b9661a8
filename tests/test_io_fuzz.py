"""Property-based tests (hypothesis) of the file readers of :mod:`ambicap.io` on mutated files.

A valid scene folder is written once per session with :class:`SceneWriter`
(two 32x24 cameras, three frames, ground truth); each example copies it and
mutates one file: ``scene.json`` (truncated, bytes flipped or inserted,
non-UTF-8 bytes, a key deleted, a value replaced by null / "abc" / -1 / 0 /
1e300 / NaN / a list / a dict / a string), ``groundtruth/joints.csv`` and
``states.csv`` (truncated, a column dropped, non-numeric cells, ragged rows,
non-UTF-8 bytes, empty, header only) or a TRC file of :class:`TrcWriter`.
Every mutant must either load into a valid object (finite fps > 0, cameras
known to the calibration, arrays of the documented shapes) or raise the
project's error (:class:`SceneError`, :class:`InputError`,
:class:`FileFormatError`; all ``ValueError``) with a one-line message that
names the file; never another exception.
"""

from __future__ import annotations

import json
import math
import shutil
import tempfile
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ambicap.body import KEYPOINTS, BodyModel
from ambicap.cameras import Camera, CameraRig
from ambicap.imaging.bayer import BAYER_PATTERNS
from ambicap.io import (
    FileFormatError,
    InputError,
    SceneError,
    SceneWriter,
    TrcWriter,
    load_scene,
    open_inputs,
    read_trc,
)
from ambicap.io.sources import parse_frames
from ambicap.io.tables import read_joints_csv, read_states_csv

T = 3
SIZE = (32, 24)
NAMES = ["cam01", "cam02"]
# A reader that casts garbage (NaN or 1e300 to int) only warns: make that a failure here.
pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")
# derandomize: the same examples on every run (a reproducible suite); raise max_examples locally to hunt.
FUZZ = settings(max_examples=150, deadline=None, derandomize=True)

ODD_VALUES = [None, "abc", -1, 0, 1e300, float("nan"), float("inf"), [], [1, "x"], {}, {"a": 1}, "", True, "cam01"]
ODD_CELLS = ["abc", "", "nan", "inf", "-inf", "1e999", "0x10", "1.5", "--", " ", "NaN", "1e300"]


@pytest.fixture(scope="session")
def template(tmp_path_factory) -> Path:
    """A valid scene folder (video format) with ground truth, written once."""
    path = tmp_path_factory.mktemp("fuzz") / "scene"
    cams = [
        Camera.look_at(n, [4 * np.cos(a), 4 * np.sin(a), 1.5], [0, 0, 1], fov=1.0, size=SIZE)
        for n, a in zip(NAMES, (0.0, 2.0))
    ]
    model = BodyModel()
    rng = np.random.default_rng(0)
    with SceneWriter(path, CameraRig(cams), fps=10, n_frames=T) as w:
        for i in range(T):
            w.write_frame(i, {n: np.full((SIZE[1], SIZE[0], 3), 40 + 20 * i, np.uint8) for n in NAMES})
        for n in NAMES:
            w.write_background(n, np.full((SIZE[1], SIZE[0], 3), 40, np.uint8))
        times = np.arange(T) / 10.0
        states = np.repeat(model.default_state()[None], T, 0)
        w.write_groundtruth(times, rng.normal(size=(T, len(KEYPOINTS), 3)), states, model.dof_names)
    with TrcWriter(path / "markers.trc", 10.0) as trc:
        for i in range(T):
            trc.write(i, i / 10.0, rng.normal(size=(len(KEYPOINTS), 3)))
    return path


def _copy(template: Path) -> tuple[tempfile.TemporaryDirectory, Path]:
    tmp = tempfile.TemporaryDirectory()
    path = Path(tmp.name) / "scene"
    shutil.copytree(template, path)
    return tmp, path


def _assert_one_line_naming(exc: BaseException, path: Path) -> None:
    msg = str(exc)
    assert msg and "\n" not in msg, repr(msg)
    assert str(path) in msg, f"{msg!r} does not name {path}"


# ------------------------------------------------------------------ mutations
@st.composite
def byte_mutants(draw, data: bytes) -> bytes:
    """``data`` truncated, with a byte flipped, or with random (often non-UTF-8) bytes inserted."""
    kind = draw(st.sampled_from(["truncate", "flip", "insert", "empty"]))
    if kind == "empty":
        return b""
    at = draw(st.integers(0, len(data)))
    if kind == "truncate":
        return data[:at]
    if kind == "flip":
        at = min(at, len(data) - 1)
        return data[:at] + bytes([data[at] ^ draw(st.integers(1, 255))]) + data[at + 1 :]
    junk = draw(st.binary(min_size=1, max_size=4) | st.sampled_from([b"\xff", b"\x80\x81", b"\xc3", b"\x00"]))
    return data[:at] + junk + data[at:]


@st.composite
def meta_mutants(draw, meta: dict) -> dict:
    """``meta`` with one key (at any depth) deleted or its value replaced by an odd one."""
    meta = json.loads(json.dumps(meta))
    node = meta
    while True:
        keys = list(node) if isinstance(node, dict) else list(range(len(node)))
        if not keys:
            break
        key = draw(st.sampled_from(keys))
        child = node[key]
        if isinstance(child, (dict, list)) and child and draw(st.booleans()):
            node = child
            continue
        if isinstance(node, dict) and draw(st.booleans()):
            del node[key]
        else:
            node[key] = draw(st.sampled_from(ODD_VALUES))
        break
    return meta


@st.composite
def table_mutants(draw, text: str) -> bytes:
    """A CSV table with a column dropped, a cell made odd, a row made ragged, or only its header."""
    rows = [r.split(",") for r in text.splitlines()]
    kind = draw(st.sampled_from(["drop_column", "cell", "ragged", "header_only", "blank_line", "bytes"]))
    if kind == "bytes":
        return draw(byte_mutants(text.encode()))
    if kind == "header_only":
        rows = rows[:1]
    elif kind == "drop_column":
        c = draw(st.integers(0, len(rows[0]) - 1))
        rows = [r[:c] + r[c + 1 :] for r in rows]
    elif kind == "cell":
        r = draw(st.integers(0, len(rows) - 1))
        c = draw(st.integers(0, len(rows[r]) - 1))
        rows[r][c] = draw(st.sampled_from(ODD_CELLS))
    elif kind == "ragged":
        r = draw(st.integers(1, len(rows) - 1))
        rows[r] = rows[r][:-1] if draw(st.booleans()) else rows[r] + ["1"]
    else:
        rows.insert(draw(st.integers(1, len(rows))), [""])
    return ("\n".join(",".join(r) for r in rows) + "\n").encode()


# ------------------------------------------------------------------ checks
def _check_scene(sc, path: Path) -> None:
    assert isinstance(sc.fps, float) and math.isfinite(sc.fps) and sc.fps > 0
    names = sc.camera_names
    assert isinstance(names, list) and names and set(names) <= set(NAMES)
    assert sc.format in ("video", "images")
    n = len(sc)
    assert isinstance(n, int) and n >= 0
    if n < 10**6:
        assert sc.times.shape == (n,)
    assert sc.bayer is None or sc.bayer in BAYER_PATTERNS
    for cam, frames in sc.dropped.items():
        assert isinstance(cam, str) and all(isinstance(i, int) for i in frames)
    for cam in names:
        assert isinstance(sc.video_path(cam), Path) and isinstance(sc.image_folder(cam), Path)
        try:
            assert sc.background(cam).shape[:2] == (SIZE[1], SIZE[0])
        except SceneError as e:
            _assert_one_line_naming(e, path)
    assert isinstance(sc.complete, bool)
    try:
        for _, images in sc.frames(stop=2, demosaic=True):
            assert set(images) == set(names)
    except SceneError as e:
        _assert_one_line_naming(e, path)


def _load_and_check(path: Path) -> None:
    try:
        sc = load_scene(path)
    except SceneError as e:
        _assert_one_line_naming(e, path)
        return
    _check_scene(sc, path)
    try:
        with open_inputs(scene=path, frames="0:2") as inp:
            assert math.isfinite(inp.fps) and inp.fps > 0 and set(inp.camera_names) <= set(NAMES)
            for _, t, images in inp:
                assert math.isfinite(t) and set(images) == set(inp.camera_names)
    except InputError as e:
        _assert_one_line_naming(e, path)


def _check_table(read, path: Path, check) -> None:
    try:
        out = read(path)
    except SceneError as e:
        _assert_one_line_naming(e, path)
        return
    frames, times = out[0], out[1]
    n = len(frames)
    assert frames.shape == (n,) and frames.dtype.kind == "i" and times.shape == (n,)
    assert np.all(np.isfinite(times))
    check(out, n)


def _joints_ok(out, n):
    assert out[2].shape == (n, len(KEYPOINTS), 3) and out[2].dtype == float


def _states_ok(out, n):
    states, names = out[2], out[3]
    assert states.shape == (n, len(names)) and states.dtype == float and all(isinstance(s, str) for s in names)


# ------------------------------------------------------------------ tests
def test_template_is_valid(template):
    sc = load_scene(template)
    _check_scene(sc, template)
    assert sc.camera_names == NAMES and len(sc) == T and sc.complete
    assert read_joints_csv(template / "groundtruth" / "joints.csv")[2].shape == (T, len(KEYPOINTS), 3)
    assert read_trc(template / "markers.trc")[4].shape == (T, len(KEYPOINTS), 3)


@FUZZ
@given(data=st.data())
def test_scene_json_byte_mutants(template, data):
    original = (template / "scene.json").read_bytes()
    tmp, path = _copy(template)
    with tmp:
        (path / "scene.json").write_bytes(data.draw(byte_mutants(original)))
        _load_and_check(path)


@FUZZ
@given(data=st.data())
def test_scene_json_value_mutants(template, data):
    meta = json.loads((template / "scene.json").read_text())
    tmp, path = _copy(template)
    with tmp:
        (path / "scene.json").write_text(json.dumps(data.draw(meta_mutants(meta))))
        _load_and_check(path)


@pytest.mark.parametrize("table", ["joints", "states"])
@FUZZ
@given(data=st.data())
def test_groundtruth_table_mutants(template, table, data):
    original = (template / "groundtruth" / f"{table}.csv").read_text()
    mutant = data.draw(table_mutants(original))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"{table}.csv"
        path.write_bytes(mutant)
        if table == "joints":
            _check_table(read_joints_csv, path, _joints_ok)
        else:
            _check_table(read_states_csv, path, _states_ok)


@FUZZ
@given(data=st.data())
def test_trc_mutants(template, data):
    text = (template / "markers.trc").read_text()
    lines = text.split("\n")
    kind = data.draw(st.sampled_from(["bytes", "cell", "header", "lines"]))
    if kind == "bytes":
        mutant = data.draw(byte_mutants(text.encode()))
    else:
        if kind == "lines":
            lines = lines[: data.draw(st.integers(0, len(lines)))]
        else:
            r = data.draw(st.integers(0, 4) if kind == "header" else st.integers(5, len(lines) - 2))
            cells = lines[r].split("\t")
            c = data.draw(st.integers(0, len(cells) - 1))
            cells[c] = data.draw(st.sampled_from(ODD_CELLS))
            lines[r] = "\t".join(cells)
        mutant = "\n".join(lines).encode()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "m.trc"
        path.write_bytes(mutant)
        try:
            header, names, frames, times, points = read_trc(path)
        except FileFormatError as e:
            _assert_one_line_naming(e, path)
            return
        n = len(frames)
        assert isinstance(header, dict) and all(isinstance(s, str) for s in names)
        assert frames.shape == (n,) and frames.dtype.kind == "i" and times.shape == (n,)
        assert points.shape == (n, len(names), 3)


def test_scene_json_field_errors_name_the_field(template):
    for field, value in [("frames_written", "abc"), ("dropped", [1]), ("bayer", 5), ("videos", {"cam01": 3})]:
        tmp, path = _copy(template)
        with tmp:
            meta = json.loads((path / "scene.json").read_text())
            meta[field] = value
            (path / "scene.json").write_text(json.dumps(meta))
            with pytest.raises(SceneError) as e:
                load_scene(path)
            _assert_one_line_naming(e.value, path / "scene.json")
            assert f"'{field}'" in str(e.value)


def test_unreadable_background_png_is_one_line(template):
    tmp, path = _copy(template)
    with tmp:
        (path / "background" / "cam01.png").write_bytes(cv2.imencode(".png", np.zeros((4, 4), np.uint8))[1][:20])
        with pytest.raises(SceneError) as e:
            load_scene(path).background("cam01")
        _assert_one_line_naming(e.value, path / "background" / "cam01.png")


_FRAME_VALUES = st.one_of(st.none(), st.integers(-3, 12), st.sampled_from([1.5, "a", True, float("nan")]))


@FUZZ
@given(
    frames=st.one_of(
        st.none(),
        st.text(alphabet="0123456789:-ab ", max_size=8),
        st.builds(slice, _FRAME_VALUES, _FRAME_VALUES, _FRAME_VALUES),
        st.sampled_from([5, 2.5, [1, 2], b"1:2"]),
    )
)
def test_frame_range_is_a_slice_of_integers_or_an_input_error(frames):
    try:
        s = parse_frames(frames)
    except InputError as e:
        assert e.field == "frames" and "\n" not in str(e)
        return
    assert isinstance(s.start, int) and s.start >= 0 and isinstance(s.step, int) and s.step > 0
    assert s.stop is None or (isinstance(s.stop, int) and s.stop > s.start)


@pytest.mark.parametrize("fps", ["25", float("inf"), float("nan"), -1, 0, True, [25]])
def test_bad_fps_argument_is_an_input_error(template, fps):
    with pytest.raises(InputError) as e:
        open_inputs(scene=template, fps=fps)
    assert e.value.field == "fps" and "\n" not in str(e.value)


@pytest.mark.parametrize(
    "body, words",
    [
        ("0,0,1\n1,0.1\n", "line 3 has 2 fields but the header has 3"),
        ("0,0,1\n1,0.1,abc\n", "line 3, column 'x': not a number: 'abc'"),
        ("0,0,1\nnan,0.1,2\n", "line 3, column 'frame': not a finite number: 'nan'"),
        ("0,0,1\n1.5,0.1,2\n", "line 3, column 'frame': not a frame number (an integer >= 0): '1.5'"),
        ("0,inf,1\n", "line 2, column 'time_s': not a finite number: 'inf'"),
        ("0,0,1\x00\n", "line 2, column 'x': not a number: '1\\x00'"),
    ],
)
def test_table_errors_name_the_line_and_column(tmp_path, body, words):
    path = tmp_path / "t.csv"
    path.write_text("frame,time_s,x\n" + body)
    with pytest.raises(SceneError) as e:
        read_states_csv(path)
    _assert_one_line_naming(e.value, path)
    assert words in str(e.value)


def test_tables_keep_nan_and_infinite_values_and_skip_blank_lines(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("frame,time_s,x,y\n0,0,,inf\n\n1,0.1,nan,-1e999\n")
    frames, times, values, names = read_states_csv(path)
    assert frames.tolist() == [0, 1] and names == ["x", "y"]
    assert np.isnan(values[:, 0]).all() and values[:, 1].tolist() == [np.inf, -np.inf]

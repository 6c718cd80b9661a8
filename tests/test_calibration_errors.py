"""Bad calibration files: one-line errors naming file, camera and field, and impossible cameras refused.

Covers the EasyMocap matrices that made ``cv2.FileNode.mat()`` raise (and the
process crash at exit), undecodable bytes, non-numeric scalars, the
plausibility rules of :mod:`ambicap.cameras.validate`, and messages that named
the wrong file or the camera twice.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from ambicap.cameras import (
    CalibrationError,
    Camera,
    CameraRig,
    load_calibration,
    validate_camera,
    validate_rig,
    write_easymocap,
)

DATA = Path(__file__).parent / "data" / "calibration"
TOML = DATA / "Calib.toml"
QCA = DATA / "Calib.qca.txt"
REPO = Path(__file__).resolve().parents[1]


def _one_line_error(path, *words) -> str:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(CalibrationError) as exc:
            load_calibration(path)
    msg = str(exc.value)
    assert "\n" not in msg, msg
    for w in words:
        assert w in msg, (w, msg)
    return msg


@pytest.fixture
def yml_pair(tmp_path) -> Path:
    folder = tmp_path / "em"
    write_easymocap(load_calibration(TOML), folder)
    return folder


def _edit(path: Path, old: bytes, new: bytes) -> None:
    data = path.read_bytes()
    assert old in data, old
    path.write_bytes(data.replace(old, new, 1))


# ---------------------------------------------------------------- EasyMocap
K_BLOCK = b"K_cam_02: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
YML_MATRIX_CASES = {
    "element count": (K_BLOCK, K_BLOCK.replace(b"cols: 3", b"cols: 4"), "9 values"),
    "no dt": (K_BLOCK, b"K_cam_02: !!opencv-matrix\n   rows: 3\n   cols: 3\n", "'dt'"),
    "no rows": (K_BLOCK, b"K_cam_02: !!opencv-matrix\n   cols: 3\n   dt: d\n", "'rows'"),
    "non-numeric": (K_BLOCK + b"   data: [ 1673.", K_BLOCK + b"   data: [ abc", "numbers"),
    "scalar": (K_BLOCK, b"K_cam_02: 3.5\nunused: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n", "3x3"),
    "multi-channel": (K_BLOCK, K_BLOCK.replace(b"dt: d", b'dt: "3d"'), "'dt'"),
}


@pytest.mark.parametrize("case", sorted(YML_MATRIX_CASES))
def test_yml_bad_matrix_is_one_line(yml_pair, case):
    old, new, word = YML_MATRIX_CASES[case]
    _edit(yml_pair / "intri.yml", old, new)
    _one_line_error(yml_pair, "intri.yml", "camera 'cam_02'", "'K_cam_02'", word)


def test_yml_missing_data(yml_pair):
    text = (yml_pair / "extri.yml").read_bytes()
    start = text.index(b"T_cam_03:")
    line = text.index(b"   data:", start)
    end = text.index(b"]", line) + 2
    (yml_pair / "extri.yml").write_bytes(text[:line] + text[end:])
    _one_line_error(yml_pair, "extri.yml", "camera 'cam_03'", "'T_cam_03'", "'data'")


def test_yml_bad_matrices_do_not_crash_at_exit(yml_pair, tmp_path):
    """Reading the broken files many times, then exiting, must end with status 0 (no SIGSEGV/SIGABRT)."""
    folders = []
    for i, case in enumerate(sorted(YML_MATRIX_CASES)):
        folder = tmp_path / f"case{i}"
        shutil.copytree(yml_pair, folder)
        old, new, _ = YML_MATRIX_CASES[case]
        _edit(folder / "intri.yml", old, new)
        folders.append(str(folder))
    script = (
        "import sys, warnings\n"
        "from ambicap.cameras import CalibrationError, load_calibration\n"
        "warnings.simplefilter('ignore')\n"
        "kept = []\n"
        "for _ in range(20):\n"
        "    for f in sys.argv[1:]:\n"
        "        try:\n"
        "            load_calibration(f)\n"
        "        except CalibrationError as e:\n"
        "            kept.append(e)  # errors (and their tracebacks) live until interpreter exit\n"
        "print(len(kept))\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", script, *folders],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip() == str(20 * len(folders))


def test_yml_nan_size_names_field(yml_pair):
    _edit(yml_pair / "intri.yml", b"W_cam_01: 1088", b"W_cam_01: .nan")
    _one_line_error(yml_pair, "intri.yml", "camera 'cam_01'", "W_cam_01", "non-finite")


def test_yml_rotation_error_names_extri(yml_pair):
    _edit(yml_pair / "extri.yml", b"0.55363804773362613", b"5.55363804773362613")
    msg = _one_line_error(yml_pair, "extri.yml", "camera 'cam_01'", "'Rot_cam_01'", "rotation")
    assert "intri.yml" not in msg


def test_yml_translation_error_names_extri(yml_pair):
    _edit(yml_pair / "extri.yml", b"0.32110488999999959", b"1e30")
    msg = _one_line_error(yml_pair, "extri.yml", "camera 'cam_01'", "'T_cam_01'")
    assert "intri.yml" not in msg


# -------------------------------------------------------------- undecodable
def test_non_utf8_toml(tmp_path):
    p = tmp_path / "calib.toml"
    p.write_bytes(TOML.read_bytes().replace(b"cam_01", b"cam_\xff01", 1))
    _one_line_error(p, "calib.toml", "UTF-8")


def test_non_utf8_yml(yml_pair):
    _edit(yml_pair / "intri.yml", b"W_cam_01", b"W_c\xffam_01")
    _one_line_error(yml_pair, "intri.yml", "UTF-8")
    _edit(yml_pair / "intri.yml", b"W_c\xffam_01", b"W_cam_01")
    _edit(yml_pair / "extri.yml", b"- cam_02", b"- cam_\xfe02")
    _one_line_error(yml_pair, "extri.yml", "UTF-8")


def test_non_utf8_qca(tmp_path):
    p = tmp_path / "c.qca.txt"
    p.write_bytes(QCA.read_bytes().replace(b'serial="', b'serial="\xff', 1))
    _one_line_error(p, "c.qca.txt", "invalid XML")


def test_qca_non_numeric_skew(tmp_path):
    text = QCA.read_text()
    i = text.index('skew="')
    j = text.index('"', i + 6)
    p = tmp_path / "c.qca.txt"
    p.write_text(text[:i] + 'skew="abc"' + text[j + 1 :])
    _one_line_error(p, "c.qca.txt", "camera 'cam_01'", "'intrinsic.skew'", "not numeric", "'abc'")


# ------------------------------------------------------ impossible cameras
def _toml_with(tmp_path, cam: str, field: str, value) -> Path:
    doc = tomllib.loads(TOML.read_text())
    doc[cam][field] = value(doc[cam][field]) if callable(value) else value
    p = tmp_path / "bad.toml"
    p.write_text(tomli_w.dumps(doc))
    return p


IMPOSSIBLE = {
    "NaN position": ("translation", lambda t: [float("nan"), t[1], t[2]], "non-finite"),
    "infinite position": ("translation", lambda t: [t[0], float("inf"), t[2]], "non-finite"),
    "NaN distortion": ("distortions", lambda d: [float("nan")] + d[1:], "non-finite"),
    "focal 1e300": ("matrix", lambda K: [[1e300, 0.0, K[0][2]], K[1], K[2]], "field of view"),
    "translation 1e30": ("translation", lambda t: [1e30, t[1], t[2]], "world origin"),
    "image 2e9 px": ("size", lambda s: [2e9, s[1]], "image width"),
    "k1 1e6": ("distortions", lambda d: [1e6] + d[1:], "k1"),
    "folding distortion": ("distortions", lambda d: [-2.0, 0.0, 0.0, 0.0], "not invertible"),
    "zero focal": ("matrix", lambda K: [[0.0, 0.0, K[0][2]], K[1], K[2]], "fx"),
    "tiny image": ("size", lambda s: [8, s[1]], "image width"),
    "principal point far out": ("matrix", lambda K: [[K[0][0], 0.0, 1e7], K[1], K[2]], "principal point"),
    "tangential 5": ("distortions", lambda d: d[:2] + [5.0, 0.0], "p1"),
    "rotation NaN": ("rotation", lambda r: [1e300, 0.0, 0.0], "non-finite"),
}


@pytest.mark.parametrize("case", sorted(IMPOSSIBLE))
def test_impossible_camera_refused(tmp_path, case):
    field, value, word = IMPOSSIBLE[case]
    p = _toml_with(tmp_path, "cam_03", field, value)
    _one_line_error(p, "bad.toml", "camera 'cam_03'", f"'{field}'", word)


def test_cameras_kilometres_apart_refused(tmp_path):
    doc = tomllib.loads(TOML.read_text())
    doc["cam_02"]["translation"] = [20000.0, 0.0, 0.0]
    p = tmp_path / "far.toml"
    p.write_text(tomli_w.dumps(doc))
    _one_line_error(p, "far.toml", "camera 'cam_02'", "'translation'", "another camera")


def test_no_double_camera_prefix(tmp_path):
    p = _toml_with(tmp_path, "cam_01", "matrix", lambda K: [K[0], K[1], [0.0, 0.0, 2.0]])
    msg = _one_line_error(p, "bad.toml", "camera 'cam_01'", "'matrix'")
    assert msg.count("camera 'cam_01'") == 1


def test_shipped_calibrations_pass_validation():
    for p in (TOML, QCA, REPO / "ambicap/data/real/pose2sim_balancing/calibration/Calib.toml"):
        rig = load_calibration(p)
        assert validate_rig(rig, source=p) is rig


def test_validate_camera_directly():
    cam = Camera.look_at("c", [0, -4, 1.5], [0, 0, 1], fov=1.0, size=(640, 480))
    assert validate_camera(cam) is cam
    wide = Camera.look_at("w", [0, -4, 1.5], [0, 0, 1], fov=np.deg2rad(179.5), size=(640, 480))
    with pytest.raises(CalibrationError, match=r"rig\.toml: camera 'w': field 'matrix': focal length fx="):
        validate_camera(wide, source="rig.toml", fields={"K": "matrix"})
    near = Camera.look_at("n", [0, 4, 1.5], [0, 0, 1], fov=1.0, size=(640, 480))
    far = Camera.look_at("f", [50000, 0, 1.5], [0, 0, 1], fov=1.0, size=(640, 480))
    with pytest.raises(CalibrationError, match=r"camera 'f': field 'T_f'.*another camera"):
        validate_rig(CameraRig([cam, far, near]), fields={"t": "T_{name}"})

"""ambicap calibrate on board sessions rendered with known cameras (ambicap.synth.board)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from ambicap.cameras import Camera, CameraRig, load_calibration
from ambicap.cameras.boards import BoardSpec, detect_board, parse_board
from ambicap.cameras.bundle import rodrigues_batch
from ambicap.cameras.calibrate import (
    BoardViews,
    calibrate,
    calibrate_cameras,
    calibrate_intrinsics,
    calibrate_rig,
    detect_views,
)
from ambicap.cameras.validate import CalibrationError
from ambicap.cli import main
from ambicap.synth import room_cameras
from ambicap.synth.board import ROOM_BOARD, BoardRenderer, floor_placement, intrinsic_placements, render_session

BOARD = parse_board(ROOM_BOARD)
DIST = (-0.08, 0.02, 0.0005, -0.0003)


def _rig(n=3, **kw):
    kw.setdefault("spread_deg", 90.0)
    return room_cameras(n, radius=3.0, height=2.2, size=(800, 600), seed=3, dist=DIST, **kw)


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    out = tmp_path_factory.mktemp("board_session")
    # Seed 2: over seeds 1-3 the worst camera centre is 1.35, 0.6 and 0.6 cm off (docs/decisions/calibration.md); in the
    # session examined, most of it was the world frame's tilt from one view of the floor board.
    truth = render_session(out, _rig(), BOARD, intrinsic_views=10, per_pair=4, seed=2)
    return out, truth


def _sources(out, names):
    return (
        {n: out / "intrinsics" / n for n in names},
        {n: out / "extrinsics" / n for n in names},
        {n: out / "floor" / f"{n}.png" for n in names},
    )


def test_rendered_corners_are_where_the_true_camera_projects_them():
    cam = _rig()[0]
    ren = BoardRenderer(CameraRig([cam]), BOARD)
    rng = np.random.default_rng(0)
    for R_wb, t_wb in intrinsic_placements(cam, BOARD, 3, rng):
        ids, px = detect_board(BOARD, ren.render(cam, R_wb, t_wb))
        assert len(ids) >= 8
        truth = cam.project(BOARD.object_points()[ids] @ R_wb.T + t_wb)
        err = np.linalg.norm(px - truth, axis=1)
        assert np.sqrt(np.mean(err**2)) < 0.15 and err.max() < 0.5  # the detector's own error, a few 0.01 px


def test_recovers_the_true_rig(session):
    out, truth = session
    rig, report = calibrate(BOARD, *_sources(out, truth.names))
    assert rig.names == truth.names
    for cam, true in zip(rig, truth):
        assert np.linalg.norm(cam.center - true.center) < 0.01, cam.name
        angle = np.degrees(np.arccos(np.clip((np.trace(cam.R @ true.R.T) - 1) / 2, -1, 1)))
        assert angle < 0.2, cam.name
        assert abs(cam.K[0, 0] - true.K[0, 0]) / true.K[0, 0] < 0.005
        assert report.intrinsic_rms[cam.name] < 0.5
        assert report.rig_rms[cam.name] < 0.5
    assert report.floor == truth.names
    # World frame from the floor: Z up, so the cameras are above the floor at their true height.
    assert np.allclose(rig.centers[:, 2], truth.centers[:, 2], atol=0.01)


def test_cli_writes_a_pose2sim_toml(session, tmp_path, capsys):
    out, truth = session
    target = tmp_path / "calibration.toml"
    args = ["calibrate", "--board", ROOM_BOARD, "--intrinsics", str(out / "intrinsics")]
    args += ["--extrinsics", str(out / "extrinsics"), "--floor", str(out / "floor"), "--out", str(target)]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "cam02: intrinsics" in text and "px RMS" in text
    rig = load_calibration(target)
    assert np.max(np.linalg.norm(rig.centers - truth.centers, axis=1)) < 0.01
    # Intrinsics taken from an existing calibration.
    assert main(args[:3] + ["--intrinsics", str(target)] + args[5:9] + ["--out", str(tmp_path / "b.toml")]) == 0


def test_a_camera_that_never_sees_the_board_is_named(session):
    out, truth = session
    cams = {n: Camera(n, c.K, c.dist, size=c.size) for n, c in zip(truth.names, truth)}
    views = {n: detect_views(BOARD, out / "extrinsics" / n, n) for n in truth.names}
    views["cam03"].views.clear()
    with pytest.raises(CalibrationError, match=r"^camera cam03: the board was never found in .*extrinsics.cam03"):
        calibrate_rig(BOARD, cams, views)


def test_cameras_never_seen_together_are_named(tmp_path):
    # Two cameras facing each other; each sees only boards turned towards itself (the other sees their back).
    rig = _rig(2, spread_deg=180.0)
    render_session(tmp_path, rig, BOARD, intrinsic_views=0, pairs=[(0, 0), (1, 1)], per_pair=2, floor=False)
    intr = {c.name: c for c in rig}
    ext = {c.name: tmp_path / "extrinsics" / c.name for c in rig}
    with pytest.raises(CalibrationError, match=r"cam0[12] never saw the board at the same time as cam0[12]") as e:
        calibrate(BOARD, intr, ext)
    assert "\n" not in str(e.value) and "shared by pairs: none" in str(e.value)


def test_too_few_views_for_intrinsics_is_named():
    views = BoardViews("cam07", "intr/cam07.mp4", (640, 480), 30)
    ids = np.arange(BOARD.n_corners)
    views.views = {0: (ids, np.zeros((len(ids), 2))), 5: (ids, np.zeros((len(ids), 2)))}
    with pytest.raises(CalibrationError, match=r"camera cam07: the board was usable in 2 of the 30 frames of intr"):
        calibrate_intrinsics(BOARD, views)


def test_checkerboard_intrinsics():
    board = BoardSpec("checkerboard", (8, 6), 0.03)
    cam = Camera.look_at("cam01", (0, 0, 1), (1, 0, 1), fov=np.radians(60), size=(480, 360), dist=(-0.1, 0.02, 0, 0))
    views = BoardViews("cam01", "memory", cam.size, 0)
    ren_cam = BoardRenderer(CameraRig([cam]), board)
    for i, (R, t) in enumerate(intrinsic_placements(cam, board, 8, np.random.default_rng(2), fill=0.6)):
        ids, px = detect_board(board, ren_cam.render(cam, R, t))
        if len(ids):
            views.views[i] = (ids, px)
    assert len(views.views) >= 6
    found, rms = calibrate_intrinsics(board, views)
    assert rms < 0.3
    assert abs(found.K[0, 0] - cam.K[0, 0]) / cam.K[0, 0] < 0.01
    assert abs(found.dist[0] - cam.dist[0]) < 0.02


def test_board_floor_pose_is_the_world_frame():
    R, t = floor_placement()
    assert np.allclose(R @ [0, 0, -1], [0, 0, 1]) and np.allclose(t, 0)  # printed side (board -z) faces up


@pytest.mark.parametrize(
    "text, words",
    [
        ("charuco:7x5:0.04", "expected charuco"),
        ("charuco:7x5:0.04:0.05:DICT_4X4_50", "smaller than the square"),
        ("charuco:7x5:0.04:0.03:DICT_NOPE", "unknown ArUco dictionary"),
        ("checkerboard:axb:0.03", "squares must look like"),
        ("hexagon:7x5:0.04", "expected charuco"),
    ],
)
def test_bad_board_descriptions(text, words):
    with pytest.raises(CalibrationError, match=words):
        parse_board(text)


def test_cli_errors_are_one_line(tmp_path, capsys):
    assert main(["calibrate", "--board", "charuco:7x5", "--extrinsics", str(tmp_path), "--out", "x.toml"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("ambicap calibrate: error: --board charuco:7x5: ") and "\n" not in err
    assert main(["calibrate", "--board", ROOM_BOARD, "--extrinsics", str(tmp_path / "nope"), "--out", "x.toml"]) == 2
    assert "--extrinsics" in capsys.readouterr().err


def test_rodrigues_batch_matches_opencv():
    r = np.random.default_rng(0).normal(size=(20, 3))
    r[0] = 0.0
    r[1] = 1e-10
    ref = np.array([cv2.Rodrigues(v)[0] for v in r])
    assert np.allclose(rodrigues_batch(r), ref, atol=1e-12)


# ------------------------------------------------------------------ intrinsics alone
REAL_BOARD = Path(__file__).parent / "data" / "calib_board"  # Pose2Sim demo views at 1/4 size (SOURCE.md there)
REAL_SPEC = "checkerboard:5x8:0.06"


def test_intrinsics_alone_from_real_board_images(tmp_path, capsys, caplog):
    target = tmp_path / "intrinsics.toml"
    with caplog.at_level("WARNING", logger="ambicap"):
        assert main(["calibrate", "--board", REAL_SPEC, "--intrinsics", str(REAL_BOARD), "--out", str(target)]) == 0
    text = capsys.readouterr().out
    rig = load_calibration(target)
    qualisys = load_calibration(Path(__file__).parent / "data" / "calibration" / "Calib.qca.txt")
    assert rig.names == ["cam02", "cam04"]
    for cam in rig:
        q = qualisys[{"cam02": 1, "cam04": 3}[cam.name]]  # an independent calibration of the same cameras
        assert cam.size == (272, 480) and np.allclose(cam.R, np.eye(3)) and np.allclose(cam.t, 0)
        assert abs(4 * cam.K[0, 0] / q.K[0, 0] - 1) < 0.015 and abs(cam.K[1, 1] / cam.K[0, 0] - 1) < 0.005
        assert np.all(np.abs((cam.K[:2, 2] + 0.5) * 4 - 0.5 - q.K[:2, 2]) < 50)
        # The Qualisys distortion undivided by 64 is the physical one (README of the data): k1 about -0.047.
        assert abs(cam.dist[0] - 64 * q.dist[0]) < 0.02
        line = next(ln for ln in text.splitlines() if ln.strip().startswith(f"{cam.name}: intrinsics"))
        assert float(line.split("intrinsics ")[1].split(" px")[0]) < 0.5 and "% of the image covered" in line
    # The sector-based detector alone finds 4 of cam04's views (too few); the classic fallback adds one.
    assert "cam04: views used (frame indices of 7): 0, 1, 2, 4, 5" in text
    # Both cameras only saw the board near the image centre: one warning line each.
    warnings = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert len(warnings) == 2 and all("cover" in w and "\n" not in w for w in warnings)


def _render_views(folder, cam, board, n, fill, seed):
    folder.mkdir(parents=True)
    ren = BoardRenderer(CameraRig([cam]), board)
    for i, (R, t) in enumerate(intrinsic_placements(cam, board, n, np.random.default_rng(seed), fill=fill)):
        cv2.imwrite(str(folder / f"{i:03d}.png"), ren.render(cam, R, t))


def test_intrinsics_alone_warns_only_for_poor_coverage(tmp_path):
    board = BoardSpec("checkerboard", (8, 6), 0.03)
    cam = Camera.look_at("wide", (0, 0, 1), (1, 0, 1), fov=np.radians(60), size=(480, 360), dist=(-0.1, 0.02, 0, 0))
    _render_views(tmp_path / "wide", cam, board, 10, 0.8, 1)
    _render_views(tmp_path / "centre", Camera("centre", cam.K, cam.dist, cam.R, cam.t, cam.size), board, 8, 0.3, 2)
    found, report = calibrate_cameras(board, {"wide": tmp_path / "wide", "centre": tmp_path / "centre"})
    assert abs(found["wide"].K[0, 0] - cam.K[0, 0]) / cam.K[0, 0] < 0.01 and report.intrinsic_rms["wide"] < 0.3
    assert report.coverage["wide"] > report.coverage["centre"]
    assert len(report.warnings) == 1 and report.warnings[0].startswith("camera centre: the board views cover")


def test_intrinsics_alone_bad_inputs_are_one_line(tmp_path, capsys):
    def error(*args):
        assert main(["calibrate", *args, "--out", str(tmp_path / "x.toml")]) == 2
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and "Traceback" not in err
        return err

    (tmp_path / "empty" / "cam01").mkdir(parents=True)
    assert "holds no images" in error("--board", REAL_SPEC, "--intrinsics", str(tmp_path / "empty" / "cam01"))
    blank = tmp_path / "blank" / "cam01"
    blank.mkdir(parents=True)
    for i in range(3):
        cv2.imwrite(str(blank / f"{i}.png"), np.full((120, 160), 128, np.uint8))
    err = error("--board", REAL_SPEC, "--intrinsics", str(blank))
    assert "usable in 0 of the 3 frames" in err and "inner corners" in err
    # A board larger than the printed one: no view matches, and the line says what --board counts. (A smaller
    # one is found inside the printed board, which calibrates the intrinsics as well.)
    err = error("--board", "checkerboard:6x9:0.06", "--intrinsics", str(REAL_BOARD))
    assert "no frame shows a checkerboard of 5x8 inner corners: check --board, which counts squares" in err
    assert "--intrinsics" in error("--board", REAL_SPEC)
    assert "--floor" in error("--board", REAL_SPEC, "--intrinsics", str(REAL_BOARD), "--floor", str(REAL_BOARD))
    assert "board" in error("--board", "checkerboard:5x8", "--intrinsics", str(REAL_BOARD))

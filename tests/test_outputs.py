"""Streaming result writers: CSV (killed runs keep their rows), TRC and BVH read back by other readers,
run.json atomic rewrites, trajectory plot, overlay videos."""

from __future__ import annotations

import json
import os
import warnings

import cv2
import numpy as np
import pytest

from ambicap.body import KEYPOINTS, BodyModel
from ambicap.cameras import Camera, CameraRig
from ambicap.io import (
    BvhWriter,
    JointsWriter,
    RunLog,
    StatesWriter,
    TrcWriter,
    read_joints_csv,
    read_states_csv,
    read_trc,
)
from ambicap.io.bvh_writer import Z_UP_TO_Y_UP
from ambicap.io.outputs import ZUP_TO_TRC_YUP
from ambicap.viz import OverlayWriter, plot_trajectories


def _states(model, T, seed=0):
    rng = np.random.default_rng(seed)
    lo, hi = model.lower.copy(), model.upper.copy()
    lo[3], hi[3] = -3.0, 3.0
    S = lo + (hi - lo) * rng.random((T, model.n_dof))
    S[:, :3] = rng.normal([1.0, -0.5, 1.0], 0.3, (T, 3))
    return S


# ----------------------------------------------------------------- CSV
def test_joints_csv_streaming_survives_a_kill(tmp_path):
    model = BodyModel()
    J = model.joints(_states(model, 3))
    w = JointsWriter(tmp_path / "joints.csv")
    w.write(0, 0.0, J[0], confidence=0.9)
    w.write(1, 1 / 30, None)  # skipped frame: empty fields
    J2 = J[2].copy()
    J2[5] = np.nan  # one keypoint not estimated
    w.write(2, 2 / 30, J2, confidence=1.7)  # clipped to 1
    # not closed: a killed run
    frames, times, joints = read_joints_csv(tmp_path / "joints.csv")
    assert frames.tolist() == [0, 1, 2]
    np.testing.assert_allclose(times, [0, 1 / 30, 2 / 30], rtol=1e-8)
    np.testing.assert_allclose(joints[0], J[0], atol=1e-8)
    assert np.isnan(joints[1]).all()
    assert np.isnan(joints[2, 5]).all() and np.allclose(joints[2, 6], J[2, 6], atol=1e-8)
    header = (tmp_path / "joints.csv").read_text().splitlines()[0].split(",")
    assert header[:5] == ["frame", "time_s", "pelvis_x", "pelvis_y", "pelvis_z"] and header[-2:] == [
        "confidence",
        "cameras_ok",
    ]
    conf = np.genfromtxt(tmp_path / "joints.csv", delimiter=",", skip_header=1)[:, -2]
    assert conf[0] == pytest.approx(0.9) and np.isnan(conf[1]) and conf[2] == 1.0
    w.close()
    with pytest.raises(ValueError):
        w.write(3, 0.1, J[0])


def test_states_csv_streaming(tmp_path):
    model = BodyModel(kind="upper")
    S = _states(model, 3)
    w = StatesWriter(tmp_path / "states.csv", model.dof_names)
    for i in range(3):
        w.write(i, i / 10, None if i == 1 else S[i])
    frames, times, states, names = read_states_csv(tmp_path / "states.csv")  # before close
    assert names == list(model.dof_names) and frames.tolist() == [0, 1, 2]
    np.testing.assert_allclose(states[[0, 2]], S[[0, 2]], atol=1e-8)
    assert np.isnan(states[1]).all()
    w.close()


# ----------------------------------------------------------------- TRC
def _write_trc(path, J, frames, times, **kw):
    w = TrcWriter(path, fps=30, **kw)
    for f, t, j in zip(frames, times, J):
        w.write(f, t, j)
    return w


def test_trc_read_back_with_numpy_and_our_reader(tmp_path):
    model = BodyModel()
    J = model.joints(_states(model, 6))
    J[2, 3] = np.nan
    frames = np.arange(10, 16)
    times = frames / 30
    w = _write_trc(tmp_path / "m.trc", J, frames, times)
    w.close()
    lines = (tmp_path / "m.trc").read_text().split("\n")
    assert lines[0].split("\t")[:3] == ["PathFileType", "4", "(X/Y/Z)"]
    keys = lines[1].split("\t")
    assert keys == [
        "DataRate",
        "CameraRate",
        "NumFrames",
        "NumMarkers",
        "Units",
        "OrigDataRate",
        "OrigDataStartFrame",
        "OrigNumFrames",
    ]
    vals = dict(zip(keys, lines[2].split("\t")))
    assert vals["NumFrames"] == "6" and vals["NumMarkers"] == "17" and vals["Units"] == "m"
    assert vals["OrigDataStartFrame"] == "11" and float(vals["DataRate"]) == 30
    assert [n for n in lines[3].split("\t") if n][:3] == ["Frame#", "Time", "pelvis"]
    # independent reader: numpy, tab-separated after the 5 header lines (NaN for missing)
    data = np.genfromtxt(tmp_path / "m.trc", delimiter="\t", skip_header=5)
    assert data.shape == (6, 2 + 51)
    assert data[:, 0].tolist() == (frames + 1).tolist()
    np.testing.assert_allclose(data[:, 1], times, rtol=1e-8)
    pts = data[:, 2:].reshape(6, 17, 3)
    # Pose2Sim's zup2yup: (X, Y, Z)_trc = (y, z, x)_world
    np.testing.assert_allclose(pts[..., 0], J[..., 1], atol=1e-8, equal_nan=True)
    np.testing.assert_allclose(pts[..., 1], J[..., 2], atol=1e-8, equal_nan=True)
    np.testing.assert_allclose(pts[..., 2], J[..., 0], atol=1e-8, equal_nan=True)
    assert np.isnan(pts[2, 3]).all()
    _, names, fr, tt, P = read_trc(tmp_path / "m.trc")
    assert names == list(KEYPOINTS)
    np.testing.assert_allclose(P @ ZUP_TO_TRC_YUP, J, atol=1e-8, equal_nan=True)


def test_trc_read_back_with_trc_data_reader(tmp_path):
    trc = pytest.importorskip("trc", reason="trc-data-reader is not installed")
    if not hasattr(trc, "TRCData"):
        pytest.skip("another 'trc' module is installed")
    model = BodyModel()
    J = model.joints(_states(model, 4, seed=3))
    _write_trc(tmp_path / "mm.trc", J, range(4), np.arange(4) / 30, units="mm").close()
    d = trc.TRCData()
    d.load(str(tmp_path / "mm.trc"))
    assert d["NumFrames"] == 4 and d["NumMarkers"] == 17 and d["Units"] == "mm"
    assert d["Markers"] == list(KEYPOINTS) and d["Frame#"] == [1, 2, 3, 4]
    for k, name in enumerate(KEYPOINTS):
        got = np.array(d[name]) / 1000.0
        np.testing.assert_allclose(got, J[:, k] @ ZUP_TO_TRC_YUP.T, atol=1e-8)


def test_trc_killed_run_is_readable(tmp_path):
    model = BodyModel()
    J = model.joints(_states(model, 3))
    w = _write_trc(tmp_path / "k.trc", J, range(3), np.arange(3) / 30, y_up=False)
    # not closed: counts are zero-padded but valid integers, rows complete
    lines = (tmp_path / "k.trc").read_text().split("\n")
    vals = dict(zip(lines[1].split("\t"), lines[2].split("\t")))
    assert int(vals["NumFrames"]) == 3 and int(vals["OrigNumFrames"]) == 3
    data = np.genfromtxt(tmp_path / "k.trc", delimiter="\t", skip_header=5)
    np.testing.assert_allclose(data[:, 2:].reshape(3, 17, 3), J, atol=1e-8)
    w.close()
    assert dict(zip(*[ln.split("\t") for ln in (tmp_path / "k.trc").read_text().split("\n")[1:3]]))["NumFrames"] == "3"


# ----------------------------------------------------------------- BVH
def _bvhio_positions(path, n_frames):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import bvhio

        root = bvhio.readAsHierarchy(str(path))
        out = []
        for f in range(n_frames):
            root.loadPose(f)
            out.append({j.Name: np.array(tuple(j.PositionWorld), float) for j, _, _ in root.layout()})
    return out


@pytest.mark.parametrize("kind", ["full", "upper"])
def test_bvh_read_back_with_bvhio_matches_forward_kinematics(tmp_path, kind):
    model = BodyModel(kind=kind)
    S = _states(model, 12, seed=1)
    path = tmp_path / f"{kind}.bvh"
    with BvhWriter(path, model, fps=30) as w:
        for s in S:
            w.write(s)
    J = model.joints(S)
    got = _bvhio_positions(path, len(S))
    names = [n for n in KEYPOINTS if kind == "full" or n not in ("l_knee", "l_ankle", "r_knee", "r_ankle")]
    assert set(names) <= set(got[0])
    err = max(np.abs(Z_UP_TO_Y_UP.T @ got[f][n] - J[f, KEYPOINTS.index(n)]).max() for f in range(len(S)) for n in names)
    assert err < 1e-3  # < 1 mm (bvhio computes in float32)
    text = path.read_text()
    assert "Frames: 12\n" in text and "Frame Time: 0.0333333333" in text


def test_bvh_z_up_and_centimetres(tmp_path):
    model = BodyModel()
    S = _states(model, 3, seed=2)
    with BvhWriter(tmp_path / "z.bvh", model, fps=25, y_up=False, units="cm") as w:
        for s in S:
            w.write(s)
    got = _bvhio_positions(tmp_path / "z.bvh", 3)
    J = model.joints(S)
    for f in range(3):
        np.testing.assert_allclose(got[f]["l_hand"] / 100, J[f, KEYPOINTS.index("l_hand")], atol=1e-3)


def test_bvh_channels_are_the_model_angles():
    model = BodyModel()
    s = model.default_state()
    s[3:6] = [0.4, 0.2, -0.1]
    i = model.dof_index
    s[i["l_shoulder_abd"]], s[i["l_shoulder_flex"]], s[i["l_shoulder_twist"]] = 0.3, 0.5, 0.2
    w = BvhWriter(os.devnull if os.name != "nt" else "nul", model, fps=30)
    ch = w.channels(s)
    names = [j.name for j in w.joints]
    root = ch[3:6]
    np.testing.assert_allclose(root, np.degrees([0.4, -0.2, -0.1]), atol=1e-9)  # Y Z X = yaw, -pitch, roll
    k = 6 + 3 * names.index("l_shoulder") - 3
    np.testing.assert_allclose(ch[k : k + 3], np.degrees([0.3, 0.5, 0.2]), atol=1e-9)  # X Z Y = abd, flex, twist


def test_bvh_killed_run_is_readable_and_missing_states_repeat(tmp_path):
    model = BodyModel()
    S = _states(model, 3, seed=4)
    w = BvhWriter(tmp_path / "k.bvh", model, fps=30)
    w.write(S[0])
    w.write(None)  # no estimate: repeats the previous pose
    w.write(S[2])
    # not closed
    assert "Frames: 00000003" in (tmp_path / "k.bvh").read_text()
    got = _bvhio_positions(tmp_path / "k.bvh", 3)
    J = model.joints(S)
    for f, src in ((0, 0), (1, 0), (2, 2)):
        np.testing.assert_allclose(Z_UP_TO_Y_UP.T @ got[f]["head"], J[src, KEYPOINTS.index("head")], atol=1e-3)
    assert w.repeated == 1
    w.close()
    assert "Frames: 3\n" in (tmp_path / "k.bvh").read_text()


# ----------------------------------------------------------------- run.json
def test_run_log_atomic_rewrites(tmp_path, monkeypatch):
    import ambicap
    import ambicap.io.outputs as outputs

    replaced = []
    real_replace = os.replace
    monkeypatch.setattr(outputs.os, "replace", lambda a, b: (replaced.append((str(a), str(b))), real_replace(a, b)))
    path = tmp_path / "run.json"
    log = RunLog(path, every=2, inputs={"calibration": "c.toml"}, parameters={"particles": 200})
    assert json.loads(path.read_text())["status"] == "running"
    n0 = len(replaced)
    for _ in range(5):
        with log.stage("cues"):
            pass
        log.add_time("filter", 0.01)
        log.frame_done()
        d = json.loads(path.read_text())  # always complete JSON
    assert len(replaced) - n0 == 2  # frames 2 and 4
    assert all(a.endswith(".tmp") and b == str(path) for a, b in replaced)
    assert d["frames_written"] == 4
    log.close()
    d = json.loads(path.read_text())
    assert d["status"] == "complete" and d["frames_written"] == 5
    assert d["pid"] == os.getpid() and d["host"] and d["updated"] and d["started"]
    assert d["software"]["ambicap"] == ambicap.__version__
    assert d["inputs"] == {"calibration": "c.toml"} and d["parameters"] == {"particles": 200}
    assert d["timing_counts"] == {"cues": 5, "filter": 5} and d["timings_s"]["filter"] == pytest.approx(0.05)
    assert d["processing_fps"] > 0
    assert not list(tmp_path.glob("*.tmp"))
    with pytest.raises(RuntimeError):
        with RunLog(tmp_path / "r2.json"):
            raise RuntimeError("boom")
    d2 = json.loads((tmp_path / "r2.json").read_text())
    assert d2["status"] == "failed" and "boom" in d2["message"]


# ----------------------------------------------------------------- plot
def test_plot_trajectories_writes_png(tmp_path):
    model = BodyModel()
    T = 30
    S = np.repeat(model.default_state()[None], T, 0)
    S[:, 0] = np.linspace(0, 1.5, T)
    S[:, model.dof_index["l_shoulder_flex"]] = np.linspace(0, 1.5, T)
    J = model.joints(S)
    J[5] = np.nan  # a frame without an estimate
    p = plot_trajectories(J, np.arange(T) / 30, tmp_path / "trajectories.png")
    img = cv2.imread(str(p))
    assert img is not None and img.shape[0] > 300 and img.shape[1] > 800
    assert img.std() > 5  # something was drawn
    with pytest.raises(ValueError):
        plot_trajectories(J[:, :5], np.arange(T), tmp_path / "bad.png")


# ----------------------------------------------------------------- overlay
def test_overlay_video_frame_count(tmp_path):
    size = (96, 64)
    cams = [
        Camera.look_at(f"cam_{k}", [3 * np.cos(a), 3 * np.sin(a), 1.2], [0, 0, 1], fov=1.2, size=size)
        for k, a in enumerate((0.0, 1.6))
    ]
    rig = CameraRig(cams)
    model = BodyModel()
    J = model.joints(model.default_state())[0]
    ow = OverlayWriter(tmp_path, rig, fps=10)
    for i in range(6):
        imgs = {c.name: np.full((size[1], size[0], 3), 90, np.uint8) for c in rig}
        if i == 2:
            imgs["cam_1"] = None  # a dropped frame keeps the video in step
        outline = {"cam_0": [np.array([[10, 10], [50, 10], [50, 40]])]}
        ow.write(i, imgs, skeleton=J, outline=outline)
    ow.close()
    for c in rig:
        cap = cv2.VideoCapture(str(tmp_path / "overlay" / f"{c.name}.mp4"))
        assert cap.isOpened()
        n, first = 0, None
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            first = frame if first is None else first
            n += 1
        assert n == 6
        assert first.shape == (size[1], size[0], 3)
        assert np.abs(first.astype(int) - 90).max() > 50  # the skeleton is drawn


def test_bvh_angles_stay_continuous_across_the_yaw_wrap(tmp_path):
    model = BodyModel()
    S = np.repeat(model.default_state()[None], 8, 0)
    S[:, 3] = np.linspace(2.9, 3.6, 8)  # crosses +pi
    w = BvhWriter(tmp_path / "wrap.bvh", model, fps=30)
    rows = [w.channels(s) for s in S]
    yaw = np.array([r[3] for r in rows])  # Yrotation of the root = yaw (deg)
    np.testing.assert_allclose(yaw, np.degrees(S[:, 3]), atol=1e-6)
    assert np.all(np.abs(np.diff(np.array(rows)[:, 3:], axis=0)) < 20)
    w.close()


def test_overlay_of_a_bayer_scene_is_drawn_on_the_demosaiced_image(tmp_path):
    from ambicap.app import track
    from ambicap.imaging.bayer import demosaic
    from ambicap.io import load_scene, open_inputs
    from ambicap.synth.scene import SceneConfig, generate_scene
    from ambicap.tracker import TrackerConfig

    model = BodyModel()
    states = np.repeat(model.default_state()[None], 3, 0)
    cfg = SceneConfig(size=(160, 120), noise_sigma=1.0, seed=3, bayer="GB", output="images")
    path = generate_scene(states, model, 25.0, tmp_path / "raw", cfg, progress=False)
    with open_inputs(scene=path) as inp:
        track(inp, tmp_path / "run", TrackerConfig(particles=50), progress=False)
    raw = load_scene(path).read_frame(0)["cam01"]
    assert raw.ndim == 2
    cap = cv2.VideoCapture(str(tmp_path / "run" / "overlay" / "cam01.mp4"))
    ok, shown = cap.read()
    cap.release()
    assert ok and shown.shape[:2] == raw.shape
    colour = demosaic(raw, "GB").astype(float)
    grey = cv2.cvtColor(raw, cv2.COLOR_GRAY2BGR).astype(float)
    # median over pixels: the skeleton and the frame number cover only a few
    assert np.median(np.abs(shown - colour)) < 0.5 * np.median(np.abs(shown - grey))


def test_the_trajectories_plot_of_a_run_without_smoothing_keeps_a_bounded_record():
    from types import SimpleNamespace

    from ambicap.app.collectors import TrajectoryPlot

    plot = TrajectoryPlot()  # no smoother: a live input
    plot.MAX_FRAMES = 64
    step = SimpleNamespace(confidence=0.9, reinitialised=False)
    for k in range(10_000):
        plot.write(
            SimpleNamespace(
                index=k,
                t=k / 25.0,
                state=np.zeros(3),
                joints=np.zeros((17, 3)),
                estimated=True,
                step=step,
                cameras_ok=2,
            )
        )
    times = [r[1] for r in plot._rows.rows]
    assert 32 <= len(times) < 64 and times[0] == 0.0
    assert np.allclose(np.diff(times), times[1])  # evenly spaced over the whole run
    assert times[-1] > 9000 / 25.0

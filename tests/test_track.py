"""End to end: ambicap track on small synthetic scenes, outputs, bad input."""

import json
import subprocess
import sys

import bvhio
import numpy as np
import pytest

from ambicap.app import track
from ambicap.body import BodyModel
from ambicap.io import open_inputs
from ambicap.io.scene import read_joints_csv
from ambicap.synth.scene import SceneConfig, generate_scene
from ambicap.tracker import TrackerConfig

MODEL = BodyModel()


def walking_states(n, x0=0.0):
    x = np.tile(MODEL.default_state(), (n, 1))
    x[:, 0] = x0 + np.linspace(0, 0.4, n)
    t = np.linspace(0, 2 * np.pi, n)
    for side, s in (("l", 1), ("r", -1)):
        x[:, MODEL.dof_index[f"{side}_shoulder_flex"]] = 0.4 * s * np.sin(t)
        x[:, MODEL.dof_index[f"{side}_hip_flex"]] = -0.3 * s * np.sin(t)
    return x


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    out = tmp_path_factory.mktemp("scene")
    cfg = SceneConfig(n_cameras=3, seed=2, noise_sigma=1.0)
    return generate_scene(walking_states(12), MODEL, 25.0, out / "s", cfg, progress=False)


class FrameCount:
    """A collector with results of its own: frames seen, for run.json and the printed summary."""

    def __init__(self):
        self.n = 0

    def open(self, context):
        pass

    def write(self, frame):
        self.n += 1

    def close(self, summary):
        pass

    def summary(self):
        from ambicap.app.summary import CollectorSummary

        return CollectorSummary({"frames_counted": self.n}, [f"counted         {self.n} frames"])


@pytest.fixture(scope="module")
def tracked(scene, tmp_path_factory):
    out = tmp_path_factory.mktemp("track")
    inp = open_inputs(scene=scene, cameras="cam01,cam02,cam03")
    summary = track(inp, out, TrackerConfig(particles=200), holdout="cam03", progress=False, collect=[FrameCount()])
    inp.close()
    return summary, out


def test_collectors_give_their_results_to_run_json_and_the_summary(tracked):
    summary, out = tracked
    run = json.loads((out / "run.json").read_text())
    ious = np.genfromtxt(out / "holdout.csv", delimiter=",", skip_header=1)[:, 2]
    assert run["holdout_iou"] == pytest.approx(np.nanmedian(ious)) and run["frames_counted"] == 12
    assert run["smoothing"] == {"method": "butterworth", "order": 4, "cutoff_hz": 6.0, "applied": True}
    assert summary.results["holdout_iou"] == run["holdout_iou"]
    lines = summary.lines()
    assert lines[-3:] == [
        f"held-out IoU    {run['holdout_iou']:.3f} (median over frames)",
        "counted         12 frames",
        f"results in      {out}",
    ]
    assert "smoothing       Butterworth order 4, 6 Hz, applied" in lines


def test_track_writes_every_output_as_rows(tracked, scene):
    summary, out = tracked
    assert summary.n_frames == 12
    for name in (
        "joints.csv",
        "angles.csv",
        "states.csv",
        "ambicap.trc",
        "ambicap.bvh",
        "run.json",
        "trajectories.png",
        "holdout.csv",
        "overlay/cam01.mp4",
    ):
        assert (out / name).exists(), name
    frames, times, joints = read_joints_csv(out / "joints.csv")
    assert list(frames) == list(range(12))
    assert np.allclose(times, np.arange(12) / 25.0)
    assert np.isfinite(joints).all()
    header = (out / "joints.csv").read_text().splitlines()[0].split(",")
    assert header[:5] == ["frame", "time_s", "pelvis_x", "pelvis_y", "pelvis_z"] and "confidence" in header
    # the tracked cameras (cam03 is held out) delivered every frame
    assert [ln.split(",")[-1] for ln in (out / "joints.csv").read_text().splitlines()[1:]] == ["2"] * 12
    run = json.loads((out / "run.json").read_text())
    assert run["status"] == "complete" and run["parameters"]["particles"] == 200
    bvh = bvhio.readAsBvh(str(out / "ambicap.bvh"))
    assert bvh.FrameCount == 12


def test_track_finds_the_person_without_initialisation(tracked, scene):
    _, out = tracked
    _, _, gt = read_joints_csv(scene / "groundtruth" / "joints.csv")
    _, _, est = read_joints_csv(out / "joints.csv")
    # the pelvis is found from the cues alone, without a manual start
    pelvis_err = np.linalg.norm(est[:, 0] - gt[:, 0], axis=-1)
    assert np.median(pelvis_err) < 0.35, pelvis_err
    ious = np.genfromtxt(out / "holdout.csv", delimiter=",", skip_header=1)[:, 2]
    assert np.nanmedian(ious) > 0.2


def test_scene_without_a_person_gives_no_estimate(tmp_path):
    from ambicap.synth import room_cameras

    away = walking_states(4, x0=60.0)  # far outside the view of cameras looking at the origin
    rig = room_cameras(2, target=(0.0, 0.0, 1.0))
    rig_scene = generate_scene(away, MODEL, 25.0, tmp_path / "empty", SceneConfig(seed=1), progress=False, rig=rig)
    inp = open_inputs(scene=rig_scene)
    summary = track(inp, tmp_path / "out", TrackerConfig(particles=100), no_video=True, progress=False)
    inp.close()
    frames, _, joints = read_joints_csv(tmp_path / "out" / "joints.csv")
    assert len(frames) == 4 and summary.n_estimated == 0
    assert np.isnan(joints).all()
    run = json.loads((tmp_path / "out" / "run.json").read_text())
    assert run["holdout_iou"] is None  # the entry of every run: no camera was held out
    assert not any(line.startswith("held-out IoU") for line in summary.lines())


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "ambicap.cli", *args], capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize(
    "make_args, words",
    [
        (
            lambda s, t: (
                "track",
                "--calib",
                str(s / "calibration.toml"),
                "--videos",
                str(t / "nope.mp4"),
                str(s / "videos" / "cam02.mp4"),
            ),
            "nope.mp4",
        ),
        (lambda s, t: ("track", str(t / "no_scene")), "no_scene"),
        (lambda s, t: ("track", "--calib", str(t / "missing.toml"), "--videos", "a.mp4", "b.mp4"), "missing.toml"),
        (
            lambda s, t: ("track", "--calib", str(s / "calibration.toml"), "--videos", str(s / "videos" / "cam01.mp4")),
            "2 cameras",
        ),
        (lambda s, t: ("evaluate", str(s), "--holdout", "cam09"), "cam09"),
    ],
)
def test_bad_track_input_gives_one_line_error(scene, tmp_path, make_args, words):
    r = run_cli(*make_args(scene, tmp_path), "--out", str(tmp_path / "o"), "--no-video")
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr
    errors = [ln for ln in r.stderr.splitlines() if "error" in ln]
    assert len(errors) == 1 and words in errors[0], r.stderr


def test_cues_subcommand_writes_overlays_and_hypotheses(scene, tmp_path):
    r = run_cli("cues", str(scene), "--cameras", "cam01,cam02", "--frames", "0:3", "--out", str(tmp_path / "c"))
    assert r.returncode == 0, r.stderr
    rows = (tmp_path / "c" / "hypotheses.csv").read_text().splitlines()
    assert rows[0].startswith("frame,rank,score,head_x") and len(rows) > 1
    assert {int(r.split(",")[0]) for r in rows[1:]} <= {0, 1, 2}
    assert sorted(p.name for p in (tmp_path / "c" / "overlays" / "cam01").iterdir()) == [
        "000000.png",
        "000001.png",
        "000002.png",
    ]

"""The library interface: ambicap.Pipeline, track() with collectors, the README's Python example."""

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import ambicap
from ambicap.app import track
from ambicap.body import BodyModel
from ambicap.cues import FrameCues, HeadHandsHypothesis, Hypothesis
from ambicap.eval import Part3D
from ambicap.io import open_inputs
from ambicap.pipeline import ReplayingInput
from ambicap.synth.scene import SceneConfig, generate_scene

README = Path(__file__).resolve().parents[1] / "README.md"
MODEL = BodyModel()


def test_top_level_names_and_light_import():
    for name in ambicap.__all__:
        assert getattr(ambicap, name) is not None
    assert ambicap.Pipeline.__module__ == "ambicap.pipeline"
    code = "import sys, ambicap; print('cv2' in sys.modules, 'ambicap.pipeline' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]


def test_hypotheses_satisfy_the_protocol():
    p = np.zeros(3)
    assert isinstance(Part3D(p, None, p), HeadHandsHypothesis)
    assert isinstance(Hypothesis(p, p, None, -1.0), HeadHandsHypothesis)


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    x = np.tile(MODEL.default_state(), (5, 1))
    x[:, 0] = np.linspace(0, 0.2, 5)
    x[:, MODEL.dof_index["l_shoulder_flex"]] = np.linspace(0, 0.6, 5)
    cfg = SceneConfig(n_cameras=2, size=(320, 240), seed=4, noise_sigma=1.0)
    return generate_scene(x, MODEL, 25.0, tmp_path_factory.mktemp("scene") / "s", cfg, progress=False)


class Recorder:
    """A collector keeping what it is given."""

    def __init__(self):
        self.opened = self.summary = None
        self.frames = []

    def open(self, context):
        self.opened = context

    def write(self, frame):
        self.frames.append(frame)

    def close(self, summary):
        self.summary = summary


def test_pipeline_gives_the_joints_of_track_and_collectors_get_every_frame(scene, tmp_path):
    cfg = ambicap.TrackerConfig(particles=60, seed=3)
    rec = Recorder()
    inp = open_inputs(scene=scene)
    try:
        summary = track(inp, tmp_path / "run", cfg, no_video=True, progress=False, collect=[rec])
    finally:
        inp.close()
    assert rec.opened.out_dir == tmp_path / "run" and rec.summary is summary
    assert [f.index for f in rec.frames] == list(range(5)) and summary.n_frames == 5
    assert all(f.cameras_ok == 2 for f in rec.frames)

    inp = open_inputs(scene=scene)
    try:
        frames = ReplayingInput(inp)  # no reopen: the body size comes from the first frames, read ahead
        pipe = ambicap.Pipeline.from_inputs(frames, cfg)
        assert pipe.cameras == list(inp.camera_names) and pipe.model.kind == "full"
        steps = list(pipe.run(frames))
    finally:
        inp.close()
    assert len(steps) == 5 and any(s.joints is not None for s in steps)
    for step, frame in zip(steps, rec.frames):
        assert isinstance(step.cues, FrameCues)
        assert (step.joints is None) == (frame.step.joints is None)
        if step.joints is not None:
            assert np.array_equal(step.joints, frame.step.joints)
            assert step.joints.shape == (17, 3)


def test_readme_python_example_runs():
    text = README.read_text()
    section = text.split("## Use from Python", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    namespace: dict = {}
    exec(compile(code, str(README), "exec"), namespace)
    assert namespace["n_estimated"] >= 1


def test_a_malformed_ground_truth_only_warns(scene, tmp_path, caplog):
    from ambicap.cli import _report_groundtruth

    bad = tmp_path / "scene"
    (bad / "groundtruth").mkdir(parents=True)
    (bad / "groundtruth" / "joints.csv").write_text("frame,time_s,pelvis_x\n0,zero,oops\n")
    run = tmp_path / "run"
    run.mkdir()
    (run / "joints.csv").write_text((scene / "groundtruth" / "joints.csv").read_text())
    with caplog.at_level("WARNING", logger="ambicap"):
        assert _report_groundtruth(bad, run) is None
    assert "ground truth" in caplog.text
    assert _report_groundtruth(scene, run)["mpjpe_mean_mm"] == pytest.approx(0.0, abs=1e-6)

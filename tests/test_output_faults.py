"""A run whose output folder fills up or stops accepting writes: one line, whole files, run.json says failed.

Both need root: the full disk is a small tmpfs mounted for the test, the unwritable folder an
immutable one (``chattr +i``; root ignores permission bits, not that flag).
"""

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from ambicap.app import run_status, track
from ambicap.body import BodyModel
from ambicap.io import open_inputs
from ambicap.io.c3d_writer import C3dWriter
from ambicap.io.outputs import read_trc
from ambicap.io.scene import read_joints_csv, read_states_csv
from ambicap.io.storage import OutputError
from ambicap.synth.scene import SceneConfig, generate_scene
from ambicap.tracker import TrackerConfig

MODEL = BodyModel()
N = 60


def _root_or_skip():
    if os.geteuid() != 0:
        pytest.skip("needs root (mounts a small tmpfs, sets the immutable flag)")


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    x = np.tile(MODEL.default_state(), (N, 1))
    x[:, 0] = np.linspace(0, 0.6, N)
    cfg = SceneConfig(n_cameras=2, seed=3, size=(160, 120), noise_sigma=1.0)
    return generate_scene(x, MODEL, 25.0, tmp_path_factory.mktemp("scene") / "s", cfg, progress=False)


@pytest.fixture
def small_disk(tmp_path):
    _root_or_skip()
    mnt = tmp_path / "small"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=160k", "tmpfs", str(mnt)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs: {r.stderr.strip()}")
    yield mnt
    subprocess.run(["umount", "-l", str(mnt)], check=False)


def _check_whole(out, frames):
    """Every file left in ``out`` is readable and holds ``frames`` frames; no temporary file is left."""
    names = sorted(p.name for p in out.iterdir())
    assert not [n for n in names if n.endswith(".tmp")], names
    f, _, joints = read_joints_csv(out / "joints.csv")
    assert len(f) == frames and joints.shape == (frames, 17, 3)
    assert len(read_states_csv(out / "states.csv")[0]) == frames
    for name in ("angles.csv", "confidence.csv"):
        text = (out / name).read_bytes()
        assert text.endswith(b"\n") and text.count(b"\n") == frames + 1, name
    header, _, trc_frames, _, _ = read_trc(out / "ambicap.trc")
    assert len(trc_frames) == frames and int(header["NumFrames"]) == frames
    bvh = (out / "ambicap.bvh").read_text()
    assert int(bvh.split("Frames:")[1].split()[0]) == frames
    assert len(bvh.split("Frame Time:")[1].strip().splitlines()[1:]) == frames
    if (out / "ambicap.c3d").exists():
        import c3d

        with open(out / "ambicap.c3d", "rb") as fh:
            r = c3d.Reader(fh)
            assert 1 <= r.last_frame - r.first_frame + 1 <= frames + 1
    for p in (out / "overlay").glob("*") if (out / "overlay").is_dir() else []:
        import cv2

        cap = cv2.VideoCapture(str(p))
        assert cap.isOpened() and cap.read()[0], p
        cap.release()


def test_a_full_disk_fails_the_run_with_one_line_and_whole_files(scene, small_disk):
    out = small_disk / "run"
    r = subprocess.run(
        [sys.executable, "-m", "ambicap.cli", "track", str(scene), "--out", str(out), "--cues", "paper"]
        + ["--particles", "60", "--no-search", "--background-frames", "5"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 2, r.stderr[-2000:]
    errors = [line for line in r.stderr.splitlines() if "error" in line]
    assert len(errors) == 1 and "Traceback" not in r.stderr
    assert str(out) in errors[0] and "no space left" in errors[0] and "needs about" in errors[0]
    log = json.loads((out / "run.json").read_text())
    assert log["status"] == "failed" and "no space left" in log["message"]
    n = log["frames_written"]
    assert 0 < n < N
    assert {k: v for k, v in log["files"].items() if not k.endswith(".c3d")} == {
        k: n for k in ("ambicap.bvh", "ambicap.trc", "angles.csv", "confidence.csv", "joints.csv", "states.csv")
    }
    _check_whole(out, n)
    status = run_status(out)
    assert status.state == "failed" and status.frames_written == n
    assert not (out / ".run.json.reserve").exists()


class _LockAt:
    """A collector making the output folder immutable (no file can be created or replaced) at one frame."""

    def __init__(self, at: int):
        self.at = at
        self.out = None

    def open(self, context):
        self.out = context.out_dir

    def write(self, frame):
        if frame.index == self.at:
            subprocess.run(["chattr", "+i", str(self.out)], check=True)

    def close(self, summary):
        pass


def test_an_output_folder_that_becomes_unwritable_fails_the_run_with_whole_files(scene, tmp_path):
    _root_or_skip()
    if shutil.which("chattr") is None:
        pytest.skip("chattr is not installed")
    out = tmp_path / "run"
    out.mkdir()
    probe = subprocess.run(["chattr", "+i", str(out)], capture_output=True, text=True)
    if probe.returncode != 0:
        pytest.skip(f"this file system has no immutable flag: {probe.stderr.strip()}")
    subprocess.run(["chattr", "-i", str(out)], check=True)
    inp = open_inputs(scene=scene)
    try:
        with pytest.raises(OutputError) as e:
            track(
                inp,
                out,
                TrackerConfig(particles=60, refine_options={"torso_search": False, "limb_search": False}),
                cues="paper",
                progress=False,
                collect=[_LockAt(8)],
            )
    finally:
        inp.close()
        subprocess.run(["chattr", "-i", str(out)], check=False)
    assert str(out) in str(e.value) and "cannot write" in str(e.value) and "\n" not in str(e.value)
    log = json.loads((out / "run.json").read_text())
    assert log["status"] == "failed" and "cannot write" in log["message"]
    n = log["frames_written"]
    assert 8 <= n < N
    _check_whole(out, n)
    assert run_status(out).state == "failed"


def test_a_c3d_rewrite_without_room_leaves_no_temporary_file(tmp_path, monkeypatch):
    w = C3dWriter(tmp_path / "a.c3d", 25.0, interval_s=None)
    w.write(0, 0.0, np.zeros((17, 3)))
    w.flush()
    before = (tmp_path / "a.c3d").read_bytes()

    def full(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", full)
    w.write(1, 0.04, np.zeros((17, 3)))
    with pytest.raises(OSError):
        w.flush()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.c3d"]
    assert (tmp_path / "a.c3d").read_bytes() == before

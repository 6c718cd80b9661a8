"""``ambicap batch``: two small scenes on a local Dask cluster of two workers, a failing input, a rerun."""

import csv
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from ambicap.app import run_status
from ambicap.app.batch import LOCK, BatchLock, job_names, resolve_input, thread_env
from ambicap.body import BodyModel
from ambicap.io import InputError, real_sequence_path
from ambicap.synth.scene import SceneConfig, generate_scene

pytest.importorskip("distributed")
MODEL = BodyModel()


def cli(*args):
    code = "import sys; from ambicap.cli import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True, timeout=900)


def read_rows(path):
    with open(path, newline="") as fh:
        return {r["name"]: r for r in csv.DictReader(fh)}


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    root = tmp_path_factory.mktemp("batch")
    out = []
    for k in range(2):
        states = np.tile(MODEL.default_state(), (4, 1))
        states[:, 0] = np.linspace(0.0, 0.1, 4) + 0.1 * k
        cfg = SceneConfig(n_cameras=2, size=(240, 180), seed=5 + k, noise_sigma=1.0)
        out.append(generate_scene(states, MODEL, 25.0, root / f"walk{k}", cfg, progress=False))
    broken = root / "broken"
    shutil.copytree(out[0], broken)
    (broken / "calibration.toml").write_text("this is not a calibration [\n")
    return out, broken


def test_batch_runs_each_input_retries_a_failure_and_skips_finished_ones(scenes, tmp_path):
    (a, b), broken = scenes
    args = ("batch", a, b, broken, "--out", tmp_path / "out", "--workers", "2", "--particles", "50", "--no-video")
    r = cli(*args)
    assert r.returncode == 3, r.stderr  # one input not complete
    rows = read_rows(tmp_path / "out" / "batch.csv")
    assert set(rows) == {"walk0", "walk1", "broken"}
    for name in ("walk0", "walk1"):
        assert rows[name]["status"] == "complete" and rows[name]["frames"] == "4" and rows[name]["attempts"] == "1"
        assert float(rows[name]["fps"]) > 0 and 0 <= float(rows[name]["mean_confidence"]) <= 1
        assert run_status(tmp_path / "out" / name).state == "complete"
        assert (tmp_path / "out" / name / "ambicap.c3d").exists()
    assert rows["broken"]["status"] == "failed" and rows["broken"]["attempts"] == "2"
    assert "calibration.toml" in rows["broken"]["error"]
    assert "broken: failed" in r.stderr and "retrying" in r.stderr

    again = cli(*args)  # the finished inputs are skipped, the failed one tried again
    rows = read_rows(tmp_path / "out" / "batch.csv")
    assert again.returncode == 3
    assert rows["walk0"]["attempts"] == "0" and rows["walk0"]["error"] == "skipped: complete"
    assert rows["walk0"]["frames"] == "4"
    assert rows["broken"]["attempts"] == "2"


def test_inputs_are_scenes_or_trials_checked_before_any_job(tmp_path):
    assert resolve_input(real_sequence_path())["calib"].endswith("Calib.toml")
    assert len(resolve_input(real_sequence_path())["videos"]) == 4
    with pytest.raises(InputError, match="neither a scene"):
        resolve_input(tmp_path)
    r = cli("batch", tmp_path, "--out", tmp_path / "o")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and str(tmp_path) in r.stderr
    assert job_names(["x/walk", "y/walk", "z/run"]) == ["walk", "walk-2", "run"]
    assert thread_env(3)["NUMBA_NUM_THREADS"] == "3"


# ---------------------------------------------------------------- faults
def _wait_for(predicate, proc, what):
    """Poll ``predicate()`` until true; fail if ``proc`` ends first (a bound, not a timing assertion)."""
    for _ in range(6000):
        value = predicate()
        if value:
            return value
        if proc.poll() is not None:
            pytest.fail(f"the batch ended before {what}: {proc.stderr.read()[-2000:]}")
        time.sleep(0.05)
    pytest.fail(f"no {what} after 300 s")


def _running_pid(run_dir):
    try:
        log = json.loads((run_dir / "run.json").read_text())
    except (OSError, ValueError):
        return None
    return log["pid"] if log.get("status") == "running" else None


@pytest.fixture(scope="module")
def longer(tmp_path_factory):
    """Two scenes of 16 frames: long enough to be caught in the middle of a job."""
    root = tmp_path_factory.mktemp("longer")
    out = []
    for k in range(2):
        states = np.tile(MODEL.default_state(), (16, 1))
        states[:, 0] = np.linspace(0.0, 0.3, 16) + 0.1 * k
        cfg = SceneConfig(n_cameras=2, size=(240, 180), seed=7 + k, noise_sigma=1.0)
        out.append(generate_scene(states, MODEL, 25.0, root / f"long{k}", cfg, progress=False))
    return out


def _popen_batch(*args):
    code = "import sys; from ambicap.cli import main; sys.exit(main(sys.argv[1:]))"
    cmd = [sys.executable, "-c", code, "batch", *map(str, args), "--particles", "50", "--no-video", "--cues", "paper"]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def test_a_worker_killed_under_a_job_is_retried_and_said_in_batch_csv(longer, tmp_path):
    out = tmp_path / "out"
    proc = _popen_batch(*longer, "--out", out, "--workers", "2")
    try:
        pid = _wait_for(lambda: _running_pid(out / "long0"), proc, "a running job")
        os.kill(pid, signal.SIGKILL)  # the worker process running the job
        proc.wait(timeout=600)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    rows = read_rows(out / "batch.csv")
    assert set(rows) == {"long0", "long1"}, proc.stderr.read()
    assert rows["long0"]["status"] == "complete" and rows["long0"]["frames"] == "16"
    assert "killed" in rows["long0"]["note"] and str(pid) in rows["long0"]["note"]
    status = run_status(out / "long0")
    assert status.state == "complete" and status.frames_written == 16 and status.pid != pid
    assert rows["long1"]["status"] == "complete" and rows["long1"]["note"] == ""
    assert not (out / ".batch.lock").exists()


def test_a_batch_killed_with_its_scheduler_resumes_and_skips_what_is_complete(longer, tmp_path):
    out = tmp_path / "out"
    proc = _popen_batch(*longer, "--out", out, "--workers", "1")
    try:
        _wait_for(lambda: (out / "batch.csv").exists(), proc, "a finished job")
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the batch, its scheduler and its workers at once
        proc.wait()
    first = read_rows(out / "batch.csv")
    assert len(first) == 1 and next(iter(first.values()))["status"] == "complete"
    assert (out / ".batch.lock").exists()  # left by the killed batch: stale
    r = cli("batch", *longer, "--out", out, "--workers", "1", "--particles", "50", "--no-video", "--cues", "paper")
    assert r.returncode == 0, r.stderr
    rows = read_rows(out / "batch.csv")
    done = next(iter(first))
    assert rows[done]["error"] == "skipped: complete" and rows[done]["attempts"] == "0"
    other = ({"long0", "long1"} - {done}).pop()
    assert rows[other]["status"] == "complete" and run_status(out / other).state == "complete"


def test_two_batches_on_one_folder_are_refused_and_a_stale_lock_is_taken_over(scenes, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    with BatchLock(out):
        r = cli("batch", scenes[0][0], "--out", out, "--particles", "50")
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert "in use by another ambicap batch" in r.stderr and f"pid {os.getpid()}" in r.stderr
        with pytest.raises(InputError, match="in use"):
            BatchLock(out).__enter__()
    assert not (out / LOCK).exists()
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    (out / LOCK).write_text(json.dumps({"pid": gone.pid, "host": socket.gethostname(), "process_start": None}))
    with BatchLock(out) as lock:
        assert json.loads(lock.path.read_text())["pid"] == os.getpid()


@pytest.mark.parametrize("address", ["tcp://127.0.0.1:{port}", "tcp://10.255.255.1:8786"])
def test_a_scheduler_that_does_not_answer_is_one_line(scenes, tmp_path, address):
    with socket.socket() as s:  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = address.format(port=port)
    r = cli("batch", scenes[0][0], "--out", tmp_path / "o", "--address", address)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "--address" in r.stderr and address in r.stderr and "no Dask scheduler answers" in r.stderr


@pytest.mark.parametrize("c3d", [True, False])
def test_a_job_writes_its_c3d_once_or_not_at_all(scenes, tmp_path, monkeypatch, c3d):
    from ambicap.app.batch import run_job
    from ambicap.io import c3d_writer

    made = []
    original = c3d_writer.C3dCollector.__init__

    def counting(self, *args, **kwargs):
        made.append(self)
        original(self, *args, **kwargs)

    monkeypatch.setattr(c3d_writer.C3dCollector, "__init__", counting)
    (a, _), _ = scenes
    spec = {
        "name": "walk0",
        "input": str(a),
        "out_dir": str(tmp_path / "walk0"),
        "config": {"particles": 50},
        "options": {"no_video": True, "cues": "paper"},
        "c3d": c3d,
        "attempt": 1,
    }
    row = run_job(spec)
    assert row["status"] == "complete", row
    assert len(made) == int(c3d)  # one writer of ambicap.c3d, or none
    assert (tmp_path / "walk0" / "ambicap.c3d").exists() == c3d

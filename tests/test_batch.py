"""``ambicap batch``: two small scenes on a local Dask cluster of two workers, a failing input, a rerun."""

import csv
import shutil
import subprocess
import sys

import numpy as np
import pytest

from ambicap.app import run_status
from ambicap.app.batch import job_names, resolve_input, thread_env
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

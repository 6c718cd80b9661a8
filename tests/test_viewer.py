"""``ambicap.rrd``: streamed by ``ambicap track --rrd``, or built from a run's files; read back with rerun's reader."""

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from ambicap.body import BodyModel
from ambicap.io.scene import read_joints_csv
from ambicap.synth.scene import SceneConfig, generate_scene

rerun_chunk = pytest.importorskip("rerun.chunk")
MODEL = BodyModel()
N_FRAMES = 5


def cli(*args, env_code=""):
    code = f"import sys; {env_code}from ambicap.cli import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("rrd")
    states = np.tile(MODEL.default_state(), (N_FRAMES, 1))
    states[:, 0] = np.linspace(0.0, 0.2, N_FRAMES)
    cfg = SceneConfig(n_cameras=2, size=(320, 240), seed=4, noise_sigma=1.0)
    scene = generate_scene(states, MODEL, 25.0, root / "scene", cfg, progress=False)
    r = cli("track", scene, "--out", root / "run", "--particles", "50", "--no-video", "--rrd")
    assert r.returncode == 0, r.stderr
    return root / "run"


def chunks_by_entity(path):
    out: dict[str, list] = {}
    for chunk in rerun_chunk.RrdReader(path).stream():
        out.setdefault(chunk.entity_path, []).append(chunk)
    return out


def frames_of(chunks) -> set[int]:
    return {int(v) for c in chunks if not c.is_static for v in c.to_record_batch().column("frame").to_pylist()}


def test_track_rrd_holds_cameras_skeleton_paths_and_images(run_dir):
    cams = json.loads((run_dir / "run.json").read_text())["cameras"]
    entities = chunks_by_entity(run_dir / "ambicap.rrd")
    for cam in cams:
        base = f"/world/cameras/{cam}"
        assert all(c.is_static for c in entities[base])  # the frustum: pinhole + pose
        cols = {n for c in entities[base] for n in c.to_record_batch().column_names}
        assert {"Pinhole:image_from_camera", "Transform3D:translation"} <= cols
        assert frames_of(entities[f"{base}/image"]) == set(range(N_FRAMES))
        assert frames_of(entities[f"{base}/silhouette"]) == set(range(N_FRAMES))
        assert f"{base}/model" in entities
    frames, _, joints = read_joints_csv(run_dir / "joints.csv")
    estimated = {int(f) for f, j in zip(frames, joints) if np.isfinite(j).any()}
    assert estimated and frames_of(entities["/world/skeleton/joints"]) == estimated
    assert "/world/skeleton/bones" in entities and "/world/paths/head/full" in entities
    assert (run_dir / "ambicap.c3d").exists()  # on by default


def test_view_builds_the_recording_of_a_run_made_without_rrd(run_dir, tmp_path):
    bare = tmp_path / "bare"
    shutil.copytree(run_dir, bare)
    (bare / "ambicap.rrd").unlink()
    r = cli("view", bare, "--dry-run")
    assert r.returncode == 0, r.stderr
    assert "rerun" in r.stdout and str(bare / "ambicap.rrd") in r.stdout
    entities = chunks_by_entity(bare / "ambicap.rrd")
    assert frames_of(entities["/world/skeleton/joints"]) == frames_of(
        chunks_by_entity(run_dir / "ambicap.rrd")["/world/skeleton/joints"]
    )
    assert {f"/world/cameras/{c}/model" for c in json.loads((bare / "run.json").read_text())["cameras"]} <= set(
        entities
    )


def test_view_without_rerun_says_how_to_install_it(run_dir):
    r = cli("view", run_dir, env_code="sys.modules['rerun'] = None; ")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "pip install 'ambicap[viewer]'" in lines[0], r.stderr


def test_view_of_a_folder_that_is_no_run_is_one_line(tmp_path):
    r = cli("view", tmp_path, "--dry-run")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "joints.csv" in r.stderr

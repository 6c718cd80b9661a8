"""Oracle cues (``ambicap track --oracle DIR``): reading, resizing, noise, errors, accuracy against the cues."""

import shutil

import cv2
import numpy as np
import pytest

from ambicap import Pipeline
from ambicap.app import track
from ambicap.body import BodyModel
from ambicap.cues.oracle import OracleCues, read_parts_csv
from ambicap.eval import groundtruth_mpjpe
from ambicap.io import InputError, open_inputs
from ambicap.synth.scene import SceneConfig, generate_scene
from ambicap.tracker import TrackerConfig

MODEL = BodyModel()
FRAMES = 10


def walking_states(n):
    x = np.tile(MODEL.default_state(), (n, 1))
    x[:, 0] = np.linspace(0, 0.3, n)
    t = np.linspace(0, 2 * np.pi, n)
    for side, s in (("l", 1), ("r", -1)):
        x[:, MODEL.dof_index[f"{side}_shoulder_flex"]] = 0.5 * s * np.sin(t)
        x[:, MODEL.dof_index[f"{side}_hip_flex"]] = -0.3 * s * np.sin(t)
    return x


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    out = tmp_path_factory.mktemp("oracle_scene")
    cfg = SceneConfig(n_cameras=2, seed=3, noise_sigma=1.0)
    return generate_scene(walking_states(FRAMES), MODEL, 25.0, out / "s", cfg, progress=False)


def run_track(scene, out, seed: int = 0, **options):
    inp = open_inputs(scene=scene)
    # The subject's height is given: this compares the cues, not the size estimate (our renderer's domed
    # head makes a standing subject measure ~8 cm taller than its nominal height, docs/decisions/body-size.md).
    config = TrackerConfig(particles=200, subject_height=MODEL.dimensions.height, seed=seed)
    try:
        return track(inp, out, config, no_video=True, progress=False, **options)
    finally:
        inp.close()


def test_oracle_track_is_more_accurate_than_the_image_cues(scene, tmp_path):
    # Over three seeds: on 10 frames a single seed's start decides too much (seed 0 alone gave the
    # oracle 64-80 mm against the cues' 54, seeds 1-2 the other way; docs/decisions/cues.md).
    cues, oracle = [], []
    for seed in (0, 1, 2):
        run_track(scene, tmp_path / f"cues{seed}", seed=seed)
        summary = run_track(
            scene, tmp_path / f"oracle{seed}", seed=seed, oracle=scene / "groundtruth", oracle_noise=0.02
        )
        assert summary.n_estimated == FRAMES
        cues.append(groundtruth_mpjpe(scene, tmp_path / f"cues{seed}" / "joints.csv")["mpjpe_mean_mm"])
        result = groundtruth_mpjpe(scene, tmp_path / f"oracle{seed}" / "joints.csv")
        assert result["frames"] == FRAMES
        oracle.append(result["mpjpe_mean_mm"])
    assert np.mean(oracle) < 120, oracle
    assert np.mean(oracle) <= np.mean(cues), (oracle, cues)


def test_oracle_reads_by_name_and_resizes_with_nearest(scene, tmp_path):
    gt = tmp_path / "gt"
    shutil.copytree(scene / "groundtruth", gt)
    # another renderer's camera names (cam_01) and masks of twice the size
    for name in ("cam01", "cam02"):
        src = gt / "silhouettes" / name
        for png in src.glob("*.png"):
            m = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE)
            cv2.imwrite(str(png), cv2.resize(m, (2 * m.shape[1], 2 * m.shape[0]), interpolation=cv2.INTER_NEAREST))
        src.rename(gt / "silhouettes" / name.replace("cam", "cam_"))
    inp = open_inputs(scene=scene)
    pipe = Pipeline.from_inputs(inp, TrackerConfig(particles=50), cue_source=OracleCues(gt))
    inp.close()
    cues = pipe.cues({}, index=3)
    ref = cv2.imread(str(scene / "groundtruth" / "silhouettes" / "cam01" / "000003.png"), cv2.IMREAD_GRAYSCALE)
    cam = pipe.working_rig[0]
    assert cues.silhouettes[0].shape == (cam.height, cam.width)
    assert set(np.unique(cues.silhouettes[0])) <= {0.0, 1.0}
    if ref.shape == cues.silhouettes[0].shape:
        assert np.array_equal(cues.silhouettes[0] > 0, ref > 127)
    truth = read_parts_csv(gt / "joints.csv")[3]
    hyp = cues.best
    assert np.allclose(hyp.head, truth[0]) and np.allclose(hyp.r_hand, truth[2])


def test_oracle_noise_is_seeded(scene):
    rig = open_inputs(scene=scene).rig

    def heads(seed, noise):
        o = OracleCues(scene / "groundtruth", noise_m=noise, seed=seed, rig=rig)
        return np.array([o.process(index=i).best.head for i in range(4)])

    truth = np.array([read_parts_csv(scene / "groundtruth" / "joints.csv")[i][0] for i in range(4)])
    a, b, c = heads(1, 0.02), heads(1, 0.02), heads(2, 0.02)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert 0.005 < np.linalg.norm(a - truth, axis=1).mean() < 0.08
    assert np.allclose(heads(1, 0.0), truth)


def test_missing_cells_and_files_mean_not_detected(scene, tmp_path, caplog):
    gt = tmp_path / "gt"
    shutil.copytree(scene / "groundtruth", gt)
    lines = (gt / "joints.csv").read_text().splitlines()
    header = lines[0].split(",")
    row = lines[2].split(",")
    for k in ("l_hand_x", "l_hand_y", "l_hand_z"):
        row[header.index(k)] = ""
    lines[2] = ",".join(row)
    (gt / "joints.csv").write_text("\n".join(lines) + "\n")
    (gt / "silhouettes" / "cam02" / "000001.png").unlink()
    (gt / "silhouettes" / "cam02" / "000004.png").unlink()
    o = OracleCues(gt, rig=open_inputs(scene=scene).rig)
    with caplog.at_level("WARNING", logger="ambicap"):
        first = o.process(index=1)
        assert first.hypotheses[0].l_hand is None and first.hypotheses[0].r_hand is not None
        assert first.silhouettes[1] is None and first.valid == [True, False]
        assert o.process(index=4).silhouettes[1] is None
        assert o.process(index=2).valid == [True, True]
    assert sum("no silhouette" in r.getMessage() for r in caplog.records) == 1


def test_oracle_errors_are_one_line(scene, tmp_path):
    rig = open_inputs(scene=scene).rig
    with pytest.raises(InputError, match="does not exist") as e:
        OracleCues(tmp_path / "nowhere")
    assert e.value.field == "oracle" and "\n" not in str(e.value)
    gt = tmp_path / "gt"
    shutil.copytree(scene / "groundtruth", gt)
    shutil.rmtree(gt / "silhouettes" / "cam02")
    with pytest.raises(InputError, match="no silhouette folder for camera cam02") as e:
        OracleCues(gt, rig=rig)
    assert "\n" not in str(e.value)
    (gt / "joints.csv").write_text("frame,time_s,pelvis_x,pelvis_y,pelvis_z\n0,0,0,0,0\n")
    with pytest.raises(InputError, match="head_x") as e:
        OracleCues(gt)
    assert "\n" not in str(e.value)


def test_cli_oracle_error_names_the_option(scene, tmp_path, capsys):
    from ambicap.cli import main

    rc = main(["track", str(scene), "--out", str(tmp_path / "o"), "--no-video", "--oracle", str(tmp_path / "none")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.startswith("ambicap track: error: --oracle:") and "\n" not in err

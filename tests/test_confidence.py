"""Per-frame tracking confidence (:mod:`ambicap.tracker.confidence`): high when tracked, low with corrupted cues."""

import csv
import json
import shutil

import cv2
import numpy as np
import pytest

from ambicap.app import track
from ambicap.body import BodyModel
from ambicap.eval import auroc, groundtruth_mpjpe
from ambicap.io import open_inputs
from ambicap.synth.scene import SceneConfig, generate_scene
from ambicap.tracker import TrackerConfig
from ambicap.tracker.confidence import QUALITY_FIELDS, FrameQuality, confidence_score
from tests.test_oracle import walking_states  # the same small walk as the oracle tests

MODEL = BodyModel()
FRAMES = 10


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    out = tmp_path_factory.mktemp("confidence_scene")
    cfg = SceneConfig(n_cameras=2, seed=3, noise_sigma=1.0)
    return generate_scene(walking_states(FRAMES), MODEL, 25.0, out / "s", cfg, progress=False)


def run_oracle(scene, out, groundtruth=None, noise=0.02):
    inp = open_inputs(scene=scene)
    config = TrackerConfig(particles=200, subject_height=MODEL.dimensions.height, seed=0)
    try:
        summary = track(
            inp,
            out,
            config,
            no_video=True,
            progress=False,
            oracle=groundtruth or scene / "groundtruth",
            oracle_noise=noise,
        )
    finally:
        inp.close()
    with open(out / "confidence.csv") as fh:
        rows = list(csv.DictReader(fh))
    return summary, np.array([float(r["confidence"]) for r in rows])


@pytest.fixture(scope="module")
def clean(scene, tmp_path_factory):
    out = tmp_path_factory.mktemp("clean")
    return out, *run_oracle(scene, out)


def test_confidence_is_high_on_a_well_tracked_clip(scene, clean):
    out, summary, conf = clean
    assert groundtruth_mpjpe(scene, out / "joints.csv")["mpjpe_mean_mm"] < 100
    assert len(conf) == FRAMES and np.all((conf >= 0) & (conf <= 1))
    assert np.median(conf) > summary.unreliable_below
    assert summary.n_unreliable <= 2, summary.unreliable_frames
    run = json.loads((out / "run.json").read_text())
    assert run["confidence"]["median"] == pytest.approx(np.median(conf), abs=1e-3)
    assert run["confidence"]["unreliable_below"] == summary.unreliable_below
    with open(out / "confidence.csv") as fh:
        header = next(csv.reader(fh))
    assert header == ["frame", "time_s", "confidence", "unreliable", *QUALITY_FIELDS]


def test_confidence_drops_with_noisy_head_and_hands(scene, clean, tmp_path):
    _, _, conf_clean = clean
    summary, conf = run_oracle(scene, tmp_path / "noisy", noise=0.4)
    assert np.median(conf) < np.median(conf_clean) - 0.2, (np.median(conf), np.median(conf_clean))
    assert summary.n_unreliable >= FRAMES // 2, summary.unreliable_frames


def test_confidence_drops_with_a_camera_blanked(scene, clean, tmp_path):
    _, _, conf_clean = clean
    gt = tmp_path / "gt"
    shutil.copytree(scene / "groundtruth", gt)
    for png in (gt / "silhouettes" / "cam02").glob("*.png"):
        m = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE)
        cv2.imwrite(str(png), np.zeros_like(m))
    summary, conf = run_oracle(scene, tmp_path / "blank", groundtruth=gt)
    assert np.median(conf) < np.median(conf_clean) - 0.2, (np.median(conf), np.median(conf_clean))
    assert summary.n_unreliable == FRAMES, summary.unreliable_frames


def test_score_falls_as_the_evidence_worsens():
    learned = FrameQuality(silhouette=0.7, keypoints=0.02, parts_m=0.03, cameras=3)
    paper = FrameQuality(**{**learned.as_dict(), "keypoints": np.nan})
    for good, field, worse in (
        (learned, "silhouette", 0.15),
        (learned, "keypoints", 0.2),
        (paper, "silhouette", 0.3),
        (paper, "parts_m", 0.3),
    ):
        bad = FrameQuality(**{**good.as_dict(), field: worse})
        assert confidence_score(bad) < 0.5 < confidence_score(good), field
    for good in (learned, paper):
        assert confidence_score(FrameQuality(**{**good.as_dict(), "cameras": 1})) < 0.5


def test_auroc_is_the_rank_statistic():
    assert auroc([0.1, 0.2, 0.8, 0.9], [False, False, True, True]) == 1.0
    assert auroc([0.1, 0.2, 0.8, 0.9], [True, True, False, False]) == 0.0
    assert auroc([0.5, 0.5, 0.5], [True, False, False]) == 0.5
    assert np.isnan(auroc([0.1, 0.2], [True, True]))
    rng = np.random.default_rng(1)
    s, p = rng.integers(0, 4, 40).astype(float), rng.random(40) < 0.3
    pairs = [(a > b) + 0.5 * (a == b) for a in s[p] for b in s[~p]]
    assert auroc(s, p) == pytest.approx(np.mean(pairs))

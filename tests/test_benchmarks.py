"""Every benchmark script runs once in its smoke mode (a few frames, one repeat), so that none rots.

The figures are not checked; the JSON goes to a temporary folder. Deselect with ``-m "not bench"``.
"""

import json
import os

import numpy as np
import pytest

from ambicap.cues.mediapipe_pose import mediapipe_available
from ambicap.mocap import default_motion_path
from benchmarks import (
    bench_cues,
    bench_kinematics,
    bench_likelihood,
    bench_mocap_fit,
    bench_projection,
    bench_startup,
    bench_synth,
    bench_tracker,
    calib_boards,
    calib_person,
    calib_real,
    compare_filters,
    diag_facing,
    eval_accuracy,
    eval_keypoints,
    eval_silhouettes,
    eval_tracking,
    filters_equal_time,
    fit_landmarks,
    learned_speed,
    refine_ablation,
    triangulate_baseline,
)
from benchmarks._common import mocap_scene, set_smoke

pytestmark = pytest.mark.bench


@pytest.fixture(autouse=True)
def results(tmp_path, monkeypatch):
    monkeypatch.setenv("AMBICAP_BENCH_RESULTS", str(tmp_path / "results"))
    yield tmp_path / "results"
    set_smoke(False)


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    """One 4-frame walk scene shared by the tracking benchmarks (the one compare_filters and eval_tracking make)."""
    root = tmp_path_factory.mktemp("bench_scenes")
    mocap_scene(default_motion_path(), "full", 4, root / "walk", 0.0, size=(640, 480))
    return root


def test_bench_kinematics(results):
    bench_kinematics.main(["--smoke"])
    assert (results / "bench_kinematics.json").exists()


def test_bench_projection(tmp_path):
    bench_projection.main(["--smoke", "--out", str(tmp_path / "p.json")])
    assert (tmp_path / "p.json").exists()


def test_bench_likelihood(results):
    bench_likelihood.main(["--smoke"])
    assert (results / "bench_likelihood.json").exists()


def test_bench_mocap_fit(tmp_path):
    bench_mocap_fit.main(["--smoke", "--out", str(tmp_path / "m.json")])
    assert (tmp_path / "m.json").exists()


def test_bench_synth(tmp_path):
    bench_synth.main(["--smoke", "--out", str(tmp_path / "s.json")])
    assert (tmp_path / "s.json").exists()


def test_bench_cues(results, tmp_path):
    bench_cues.main(["--smoke", "--scenes", str(tmp_path / "scenes")])
    assert (results / "bench_cues.json").exists()


def test_bench_tracker(results, scenes):
    bench_tracker.main(["--smoke", "--scene", str(scenes / "walk")])
    assert (results / "bench_tracker.json").exists()


def test_bench_startup(results, scenes):
    bench_startup.main(["--smoke", "--scene", str(scenes / "walk")])
    figures = json.loads((results / "bench_startup.json").read_text())["figures"]
    med = figures["given"]["median_s"]
    assert med["total"] > 0
    # The pipeline phase's parts are inside it (the size estimate's frames are read again here).
    parts = med["pipeline.size_read"] + med["pipeline.size_cues"] + med["pipeline.construct"]
    assert 0 < parts <= med["pipeline"] and med["pipeline.size_read"] > 0
    with pytest.raises(SystemExit, match="no ambicap package"):
        bench_startup.main(["--smoke", "--scene", str(scenes / "walk"), "--baseline", str(results)])


def test_compare_filters(results, scenes):
    compare_filters.main(["--smoke", "--scenes", str(scenes), "--filters", "icond,hyb-table1"])
    assert (results / "compare_filters.json").exists()


def test_eval_tracking(results, scenes):
    eval_tracking.main(["--smoke", "--scene-dir", str(scenes), "--modes", "cues,gt"])
    assert (results / "eval_tracking.json").exists()


def test_diag_facing(results, scenes):
    out = diag_facing.main(["--smoke", "--scene-dir", str(scenes)])
    assert out["walk"]["frames"] == 4 and len(out["walk"]["lines"]) == 4
    assert (results / "diag_facing.json").exists()


def test_eval_accuracy(results, scenes):
    out = eval_accuracy.main(["--smoke", "--scene-dir", str(scenes)])
    assert (results / "eval_accuracy.json").exists()
    assert set(out["walk"]) == set(eval_accuracy.MODES)  # the oracle and every cue mode, learned ones included
    for mode, figures in out["walk"].items():
        assert figures["estimated"] == 4, mode
        assert 0 < figures["mpjpe_mean_mm"] < 2000, mode
    conf = out["walk"]["both"]["confidence"]
    assert conf["frames"] == len(conf["per_frame"]["confidence"]) == 4
    figures = json.loads((results / "eval_accuracy.json").read_text())["figures"]
    assert set(figures["confidence_auroc_pooled"]["all"]) == set(eval_accuracy.MODES)


def test_eval_keypoints(results, scenes):
    out = eval_keypoints.main(["--smoke", "--scene-dir", str(scenes)])
    assert (results / "eval_keypoints.json").exists()
    assert set(out["walk"]) == {"paper", "learned", "both", "dlt", "robust"}


def test_filters_equal_time(results, scenes):
    filters_equal_time.main(["--smoke", "--scene-dir", str(scenes), "--rows", "icond,hyb-ik"])
    assert (results / "filters_equal_time.json").exists()


def test_eval_silhouettes(results, scenes):
    out = eval_silhouettes.main(["--smoke", "--learn", "--scene-dir", str(scenes)])
    assert (results / "eval_silhouettes.json").exists()
    assert set(out["walk"]) == {"ours", "mog2", "knn"}


def test_refine_ablation(results):
    out = refine_ablation.main(["--smoke"])
    assert (results / "refine_ablation.json").exists()
    assert out["walk"]["recentred"]["refine_ms"] > 0


def test_calib_boards(results):
    calib_boards.main(["--smoke"])
    assert (results / "calib_boards.json").exists()


def test_calib_real(results):
    calib_real.main(["--smoke"])
    out = json.loads((results / "calib_real.json").read_text())["figures"]
    assert [c["camera"] for c in out["cameras"]] == ["cam02", "cam04"]


needs_mediapipe = pytest.mark.skipif(
    not mediapipe_available() and not os.environ.get("AMBICAP_REQUIRE_LEARNED"),
    reason="MediaPipe is not installed (make install-learned); AMBICAP_REQUIRE_LEARNED=1 fails instead",
)


@needs_mediapipe
def test_calib_person(results):
    calib_person.main(["--smoke"])
    out = json.loads((results / "calib_person.json").read_text())["figures"]
    assert out["frames"] == 5 and len(out["cameras"]) == 4


@needs_mediapipe
def test_fit_landmarks(results, scenes):
    out = fit_landmarks.main(["--smoke", "--scene-dir", str(scenes)])
    assert (results / "fit_landmarks.json").exists()
    assert set(out["fitted"]) == set(out["shipped"])


@needs_mediapipe
def test_triangulate_baseline(results):
    out = triangulate_baseline.main(["--smoke"])
    assert (results / "triangulate_baseline.json").exists()
    assert (results / "triangulate_baseline" / "detections.npz").exists()
    m = out["methods"]["baseline 2cam"]
    assert m["estimated"] == 3 and m["held_out"] and 0.0 < m["iou"] < 1.0


@needs_mediapipe
def test_learned_speed(results):
    out = learned_speed.main(["--smoke"])
    assert (results / "learned_speed.json").exists()
    m = out["modes"]["learned"]
    assert m["frames_timed"] == 3 and m["wall_ms"] > 0.0 and m["cue.keypoints"] >= 0.0


def test_soak_smoke_memory_and_open_files_stay_bounded(results):
    from benchmarks import soak

    out = soak.main(["--frames", "300", "--every", "20"])
    info = {k: v for k, v in out.items() if k != "samples"}
    assert (results / "soak" / "soak.json").exists()
    assert out["status"] == "complete" and out["tracked"] + out["dropped"] == 300 and out["tracked"] > 0, info
    assert out["open_fds"]["after"] == out["open_fds"]["before"], info  # every file and video closed
    assert len(out["samples"]) == 15
    assert out["rss_growth_second_half_mb"] < 20, out["samples"]  # past the warm-up, no growth to speak of


def test_what_the_writers_keep_per_frame_is_bounded():
    from types import SimpleNamespace

    from ambicap.app.collectors import TrajectoryPlot

    plot = TrajectoryPlot()
    plot.MAX_FRAMES = 64
    step = SimpleNamespace(state=np.zeros(3), joints=np.zeros((17, 3)))
    for k in range(10_000):
        plot.write(SimpleNamespace(estimated=True, joints=step.joints, t=k / 25.0))
    assert 32 <= len(plot._joints) < 64 and plot._times[0] == 0.0
    assert np.all(np.diff(plot._times) == plot._times[1])  # evenly spaced over the whole run
    assert plot._times[-1] > 9000 / 25.0

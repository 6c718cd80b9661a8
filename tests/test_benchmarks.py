"""Every benchmark script runs once in its smoke mode (a few frames, one repeat), so that none rots.

Each test checks some of the figures too (finite, in a generous range, of the right shape); the JSON
goes to a temporary folder. Deselect with ``-m "not bench"``.
"""

import json
import os

import numpy as np
import pytest

from ambicap.body import KEYPOINTS
from ambicap.cues.mediapipe_pose import mediapipe_available
from ambicap.eval import error_summary
from benchmarks import (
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
    eval_cues,
    fit_landmarks,
    learned_speed,
    triangulate_baseline,
)
from benchmarks import scenes as registry
from benchmarks._common import set_smoke

pytestmark = pytest.mark.bench


@pytest.fixture(autouse=True)
def results(tmp_path, monkeypatch):
    monkeypatch.setenv("AMBICAP_BENCH_RESULTS", str(tmp_path / "results"))
    yield tmp_path / "results"
    set_smoke(False)


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    """The registry's walk, 5 frames, shared by the tracking benchmarks (their ``--scene-dir``)."""
    root = tmp_path_factory.mktemp("bench_scenes")
    registry.scene_path("walk", 5, root)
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


def test_bench_tracker(results, scenes):
    bench_tracker.main(["--smoke", "--scene", str(scenes / "walk")])
    figures = json.loads((results / "bench_tracker.json").read_text())["figures"]
    assert figures["frames"] == 5 and figures["fps"] > 0 and figures["stage_ms"]["filter"] > 0  # the whole scene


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
    compare_filters.main(["--smoke", "--scenes", str(scenes), "--filters", "icond,hyb-move"])
    figures = json.loads((results / "compare_filters.json").read_text())["figures"]
    rows = figures["scenes"]["walk"]["filters"]
    assert set(rows) == {"icond", "hyb-move"}
    assert all(0 < r["mpjpe_mm"] < 1000 for r in rows.values())


def test_scene_registry():
    """Every benchmark's scenes are in the one registry; unknown names are one clear error."""
    assert set(registry.DEFAULT_TRACKING) == {
        "jumpturn2",
        "pointing3",
        "walk",
        "drink",
        "reach",
        "dance",
        "bend",
        "squat",
    }
    assert registry.SCENES["pointing"].model == "upper" and registry.SCENES["jumpturn2"].independent
    assert set(registry.GROUPS["size"]) == {"child", "short", "stocky", "default", "slim", "tall"}
    with pytest.raises(SystemExit, match="unknown nope"):
        registry.check_names("walk,nope")


def test_error_summary_is_the_mean_over_known_keypoints():
    err = np.full((3, len(KEYPOINTS)), np.nan)
    err[0] = 10.0
    err[1, :2] = [20.0, 40.0]
    s = error_summary(err)
    assert s["per_frame"][:2].tolist() == [10.0, 30.0] and np.isnan(s["per_frame"][2])
    assert s["frames"] == 2 and s["mean"] == 20.0 and s["median"] == 20.0
    assert s["per_joint"][1] == 25.0 and s["per_joint"][2] == 10.0


def test_eval_accuracy(results, scenes):
    out = eval_accuracy.main(
        ["--frames", "5", "--scenes", "walk", "--modes", "oracle,paper", "--scene-dir", str(scenes)]
    )
    figures = json.loads((results / "eval_accuracy.json").read_text())["figures"]
    assert set(out["walk"]) == {"oracle", "paper"}
    for mode, r in out["walk"].items():
        assert r["estimated"] == 5 and len(r["per_frame_mm"]) == 5, mode
        assert list(r["per_joint_mm"]) == list(KEYPOINTS), mode
        assert 0 <= r["backwards_fraction"] <= 1 and 0 <= r["exchanged_fraction"] <= 1, mode
        auc = r["confidence"]["auroc"]
        assert np.isnan(auc) or 0 <= auc <= 1, mode
        assert r["timings"]["tracker_cpu_ms"] > 0 and r["fps"] > 0, mode
        assert figures["scenes"]["walk"][mode]["mpjpe_mean_mm"] == r["mpjpe_mean_mm"], mode
    oracle = out["walk"]["oracle"]
    # ground-truth cues with 2 cm noise on a short walk: a few cm, not the 150+ mm of a lost track
    assert np.isfinite(oracle["mpjpe_mean_mm"]) and oracle["mpjpe_mean_mm"] < 150
    assert oracle["mpjpe_mean_mm"] == pytest.approx(np.mean(oracle["per_frame_mm"]))
    assert set(figures["confidence_auroc_pooled"]["all"]) == {"oracle", "paper"}


def test_eval_accuracy_variants_and_seeds(results, scenes):
    """Named rows of tracker fields, each seed's figures and their mean; an unknown row is one clear error."""
    argv = ["--frames", "3", "--scenes", "walk", "--modes", "oracle", "--scene-dir", str(scenes)]
    out = eval_accuracy.main([*argv, "--variants", "default,norefine", "--seeds", "2", "--seed", "5"])
    assert set(out["walk"]) == {"oracle", "oracle norefine"}
    plain, norefine = out["walk"]["oracle"], out["walk"]["oracle norefine"]
    assert set(plain["seeds"]) == {"5", "6"}
    assert plain["mpjpe_mean_mm"] == pytest.approx(np.mean([r["mpjpe_mean_mm"] for r in plain["seeds"].values()]))
    assert all(r["timings"]["stage_ms"].get("refine", 0.0) > 0 for r in plain["seeds"].values())
    assert all(r["timings"]["stage_ms"].get("refine", 0.0) == 0 for r in norefine["seeds"].values())
    with pytest.raises(SystemExit, match="unknown 'nope'"):
        eval_accuracy.main([*argv, "--variants", "nope"])


def test_diag_facing(results, scenes):
    out = diag_facing.main(["--smoke", "--scene-dir", str(scenes), "--mode", "paper"])
    walk = out["walk"]
    assert walk["frames"] == 4 and len(walk["lines"]) == 4
    assert 0 <= walk["backwards"] <= 1 and 0 <= walk["cue_facing_given"] <= 1
    assert (results / "diag_facing.json").exists()


def test_eval_cues_methods_and_speed(results, scenes):
    out = eval_cues.main(["--smoke", "--scene-dir", str(scenes), "--methods", "ours,mog2,knn", "--learn", "--speed"])
    walk = out["walk"]
    assert walk["frames"] == 4 and 0 < walk["iou_median"] <= 1
    assert set(walk["methods"]) == {"ours", "mog2", "knn"}
    assert all(m["iou_mean"] is None or 0 <= m["iou_mean"] <= 1 for m in walk["methods"].values())
    assert walk["speed"]["frames_ms"] > 0 and walk["speed"]["cameras"] == 2
    assert json.loads((results / "eval_cues.json").read_text())["figures"]["scenes"]["walk"] == json.loads(
        json.dumps(walk)
    )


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
def test_eval_accuracy_learned(results, scenes):
    out = eval_accuracy.main(["--smoke", "--scene-dir", str(scenes), "--modes", "learned,both"])
    for mode, r in out["walk"].items():
        assert r["estimated"] == 4 and 0 < r["mpjpe_mean_mm"] < 500, mode


@needs_mediapipe
def test_eval_accuracy_synthetic_detections(results, scenes):
    """Synthetic detections for the learned mode and the model-free baselines on the same detections."""
    argv = ["--frames", "3", "--scenes", "walk", "--modes", "learned", "--scene-dir", str(scenes)]
    out = eval_accuracy.main([*argv, "--detector", "synthetic", "--baselines", "dlt,robust"])
    assert 0 < out["walk"]["learned"]["mpjpe_mean_mm"] < 500
    base = json.loads((results / "eval_accuracy.json").read_text())["figures"]["baselines"]["walk"]
    assert set(base) == {"dlt", "robust"} and all(r["frames"] == 3 for r in base.values())
    assert 0 < base["robust"]["mpjpe_mean_mm"] < 500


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


def test_eval_lag(results):
    from benchmarks import eval_lag

    out = eval_lag.main(["--smoke"])
    assert (results / "eval_lag.json").exists()
    raw = out["walk"]["oracle"]["raw"]
    assert set(raw["mpjpe_mm_by_offset"]) == {str(k) for k in range(-3, 4)} and -3 <= raw["best_offset"] <= 3


@needs_mediapipe
def test_eval_opensim(results):
    pytest.importorskip("opensim", reason="OpenSim is not installed (extra 'opensim')")
    from benchmarks import eval_opensim

    out = eval_opensim.main(["--smoke"])
    assert (results / "eval_opensim" / "eval_opensim.json").exists()
    walk = out["synthetic"]["walk4"]
    assert walk["reference"]["scaled_height_m"] == pytest.approx(walk["subject_height_m"], abs=0.005)
    assert walk["4cam"]["frames"] == 6 and set(walk["2cam"]["mad_deg_groups"]) >= {"knees", "hips", "elbows"}


def test_soak_smoke_memory_and_open_files_stay_bounded(results):
    from benchmarks import soak

    out = soak.main(["--frames", "300", "--every", "20"])
    info = {k: v for k, v in out.items() if k != "samples"}
    assert (results / "soak" / "soak.json").exists()
    assert out["status"] == "complete" and out["tracked"] + out["dropped"] == 300 and out["tracked"] > 0, info
    # every file and video closed (fewer is allowed: the test process may close descriptors meanwhile)
    assert out["open_fds"]["after"] <= out["open_fds"]["before"], info
    assert len(out["samples"]) == 15
    assert out["rss_growth_second_half_mb"] < 20, out["samples"]  # past the warm-up, no growth to speak of

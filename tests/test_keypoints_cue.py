"""The learned 2D keypoint cue inside the tracker (issue 11): triangulation, likelihood, refinement, modes.

The estimator is tested on synthetic detections (:func:`ambicap.cues.keypoints2d.project_keypoints`
of a known pose, with noise, a camera's left/right swap, a wild keypoint), apart from the detector.
"""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from ambicap.body import KEYPOINT_INDEX, BodyModel
from ambicap.cameras import Camera, CameraRig
from ambicap.cues import CueConfig, CueExtractor
from ambicap.cues.keypoints2d import Keypoints2D, project_keypoints
from ambicap.cues.keypoints3d import LR_SWAP, swap_detection, triangulate_keypoints
from ambicap.cues.learned import fuse_silhouette, learned_available
from ambicap.eval import mpjpe
from ambicap.likelihood import KeypointTerm, Observation, default_likelihood
from ambicap.refine import LocalRefiner, RefineConfig
from ambicap.tracker import Tracker, TrackerConfig
from ambicap.tracker.tracker import ConfigError
from tests.test_likelihood import exact_silhouette, true_state

MODEL = BodyModel()
RIG3 = CameraRig(
    [
        Camera.look_at(f"c{i}", (3.6 * np.cos(a), 3.6 * np.sin(a), 2.0), (0.0, 0.0, 1.0), fov=np.radians(60))
        for i, a in enumerate(np.radians([15.0, 135.0, 255.0]))
    ]
)
WILD = KEYPOINT_INDEX["l_wrist"]


def _detections(x, rig=RIG3, noise=1.5, seed=0):
    return project_keypoints(rig, MODEL.joints(x)[0], noise_px=noise, rng=seed)


def _corrupt(dets):
    """Camera 1 with left and right exchanged, camera 0's left wrist on its left ankle (a leg for an arm)."""
    out = list(dets)
    out[1] = swap_detection(dets[1])
    xy = dets[0].xy.copy()
    xy[WILD] = xy[KEYPOINT_INDEX["l_ankle"]]
    out[0] = Keypoints2D(xy, dets[0].confidence)
    return out


def _perturbed(x, seed, sd_t=0.05, sd_a=0.15):
    rng = np.random.default_rng(seed)
    y = x.copy()
    y[:3] += rng.normal(0.0, sd_t, 3)
    y[3:] += rng.normal(0.0, sd_a, len(y) - 3)
    return MODEL.clip(y[None])[0]


def _plain_dlt(rig, dets):
    xy = np.stack([d.xy for d in dets])
    return rig.triangulate(xy, np.stack([d.confidence > 0.3 for d in dets]))[0]


@pytest.fixture(scope="module")
def scene():
    x = true_state()
    sil = [exact_silhouette(MODEL, x, c) for c in RIG3]
    return x, sil


# ------------------------------------------------------------------ triangulation
def test_triangulation_repairs_a_swapped_camera_and_rejects_a_wild_view():
    x = true_state()
    truth = MODEL.joints(x)[0]
    dets = _corrupt(_detections(x))
    tri = triangulate_keypoints(RIG3, dets)
    assert tri.swapped.tolist() == [False, True, False]
    assert np.nanmax(np.linalg.norm(tri.xyz - truth, axis=1)) < 0.03
    assert not tri.views[0, WILD] and tri.views[1:, WILD].all()
    # The plain DLT of the same detections is pulled far.
    assert np.linalg.norm(_plain_dlt(RIG3, dets)[WILD] - truth[WILD]) > 0.15
    # The hypothesis is labelled by the subject's sides.
    hyp = tri.hypothesis()
    assert np.linalg.norm(hyp.l_hand - truth[KEYPOINT_INDEX["l_hand"]]) < 0.03
    repaired = tri.repaired()
    np.testing.assert_array_equal(repaired[1].xy, dets[1].xy[LR_SWAP])


def test_two_views_reject_a_point_that_does_not_reproject():
    rig = CameraRig(list(RIG3)[:2])
    x = true_state()
    dets = _detections(x, rig)
    # Moved 80 px across the epipolar line of camera 1's view in camera 0 (along it, no pair can tell).
    p = MODEL.joints(x)[0][WILD]
    ray = p - rig[1].center
    ends = rig[0].project(np.stack([p - 0.3 * ray, p + 0.3 * ray]))
    along = (ends[1] - ends[0]) / np.linalg.norm(ends[1] - ends[0])
    xy = dets[0].xy.copy()
    xy[WILD] += 80.0 * np.array([-along[1], along[0]])
    dets[0] = Keypoints2D(xy, dets[0].confidence)
    tri = triangulate_keypoints(rig, dets, repair_swaps=False)
    assert not np.isfinite(tri.xyz[WILD]).any()
    assert np.isfinite(tri.xyz[KEYPOINT_INDEX["head"]]).all()


def test_two_cameras_take_the_labels_of_the_previous_estimate_when_they_disagree():
    rig = CameraRig(list(RIG3)[:2])
    x = true_state()
    truth = MODEL.joints(x)[0]
    dets = _detections(x, rig)
    one = [dets[0], swap_detection(dets[1])]
    tri = triangulate_keypoints(rig, one, reference=truth + 0.02)
    assert tri.swapped.tolist() == [False, True]
    assert np.nanmax(np.linalg.norm(tri.xyz - truth, axis=1)) < 0.05
    # Both cameras contradict the reference: the reference is the mirrored one, the cameras keep their labels.
    both = [swap_detection(d) for d in dets]
    tri = triangulate_keypoints(rig, both, reference=truth)
    assert not tri.swapped.any()
    assert np.linalg.norm(tri.point("l_hand") - truth[KEYPOINT_INDEX["r_hand"]]) < 0.05


# ------------------------------------------------------------------ likelihood
def test_keypoint_term_prefers_the_true_state(scene):
    x, sil = scene
    obs = Observation.from_silhouettes(RIG3, sil, 100, seed=0, cues={"keypoints2d": _detections(x)})
    states = np.stack([x] + [_perturbed(x, s) for s in range(30)])
    ll = KeypointTerm(MODEL)(states, obs)
    assert ll[0] > ll[1:].max()
    # Without detections the term says nothing.
    empty = Observation.from_silhouettes(RIG3, sil, 100, seed=0)
    np.testing.assert_array_equal(KeypointTerm(MODEL)(states, empty), 0.0)


def test_keypoint_term_is_robust_to_a_swapped_camera_and_a_wild_keypoint(scene):
    x, sil = scene
    obs = Observation.from_silhouettes(RIG3, sil, 100, seed=0, cues={"keypoints2d": _corrupt(_detections(x))})
    states = np.stack([x] + [_perturbed(x, s) for s in range(30)])
    ll = KeypointTerm(MODEL)(states, obs)
    assert ll[0] > ll[1:].max()
    # One wrong keypoint costs a bounded amount: far less than a wrong pose does.
    clean = Observation.from_silhouettes(RIG3, sil, 100, seed=0, cues={"keypoints2d": _detections(x)})
    term = KeypointTerm(MODEL)
    assert term(x[None], clean)[0] - term(x[None], obs)[0] < 0.5 * (ll[0] - np.median(ll[1:]))


def test_default_likelihood_adds_the_keypoint_term():
    lik = default_likelihood(MODEL, keypoints=True)
    assert "keypoints2d" in lik.terms
    with pytest.raises(ValueError, match="weight"):
        KeypointTerm(MODEL, weight=0.0)


# ------------------------------------------------------------------ refinement and tracker
@pytest.mark.parametrize("seed", [0, 1])
def test_refinement_fits_corrupted_keypoints_within_a_few_cm(scene, seed):
    x, sil = scene
    truth = MODEL.joints(x)[0]
    dets = _corrupt(_detections(x, seed=seed))
    tri = triangulate_keypoints(RIG3, dets)
    obs = Observation.from_silhouettes(RIG3, sil, 200, seed=0, cues={"keypoints2d": tri.repaired()})
    start = _perturbed(x, 10 + seed)
    refined = LocalRefiner(MODEL, RefineConfig(max_nfev=10)).refine(start, obs, [tri.hypothesis()])
    assert mpjpe(MODEL.joints(refined)[0], truth) < 0.03
    assert np.linalg.norm(MODEL.joints(refined)[0][WILD] - truth[WILD]) < 0.05
    assert np.linalg.norm(_plain_dlt(RIG3, dets)[WILD] - truth[WILD]) > 0.15


def test_refinement_uses_keypoints_without_silhouettes(scene):
    x, sil = scene
    obs = Observation.from_silhouettes(
        RIG3, [np.zeros_like(s) for s in sil], 100, seed=0, cues={"keypoints2d": _detections(x)}
    )
    start = _perturbed(x, 4)
    refined = LocalRefiner(MODEL, RefineConfig(max_nfev=10)).refine(start, obs, [])
    truth = MODEL.joints(x)[0]
    assert mpjpe(MODEL.joints(refined)[0], truth) < 0.5 * mpjpe(MODEL.joints(start)[0], truth)


def _motion(n):
    """A short synthetic motion: walking forward while raising the left arm."""
    out = []
    for k in range(n):
        x = true_state()
        i = MODEL.dof_index
        x[0] += 0.03 * k
        x[i["l_shoulder_abd"]] = 0.6 + 0.08 * k
        x[i["r_elbow"]] = 0.4 + 0.1 * k
        out.append(MODEL.clip(x[None])[0])
    return out


def test_tracker_with_synthetic_detections_tracks_far_better():
    states = _motion(5)
    sils = [[exact_silhouette(MODEL, x, c) for c in RIG3] for x in states]
    errors = {}
    for use in (False, True):
        tr = Tracker(RIG3, 25.0, TrackerConfig(particles=100, seed=1, refine_options={"max_nfev": 3}))
        err = []
        for k, (x, sil) in enumerate(zip(states, sils)):
            truth = MODEL.joints(x)[0]
            dets = _detections(x, noise=2.0, seed=k)
            if k == 2:
                dets = _corrupt(dets)
            st = tr.step(sil, [], None, dets if use else None)
            err.append(mpjpe(st.joints, truth))
            if use:
                assert st.keypoints3d is not None and "keypoints2d" in tr.likelihood.terms
        errors[use] = np.array(err)
    assert errors[True].max() < 0.05, errors
    assert errors[True].mean() < 0.3 * errors[False].mean(), errors


def test_tracker_config_checks_the_keypoint_fields():
    with pytest.raises(ConfigError, match="keypoint_weight"):
        TrackerConfig(keypoint_weight=0.0)
    with pytest.raises(ConfigError, match="keypoints"):
        TrackerConfig(keypoints="yes")
    tr = Tracker(RIG3, 25.0, TrackerConfig(particles=20, keypoints=False))
    assert "keypoints2d" not in tr.likelihood.terms and tr.triangulate(_detections(true_state())) is None


# ------------------------------------------------------------------ cue modes
class _FakeDetector:
    """Returns a fixed detection with a person mask covering the top-left quarter of the image."""

    def __init__(self):
        self.calls = 0

    def detect(self, image):
        self.calls += 1
        h, w = image.shape[:2]
        mask = np.zeros((h, w), np.float32)
        mask[: h // 2, : w // 2] = 0.9
        return Keypoints2D(np.full((17, 2), 10.0), np.full(17, 0.8), mask)


def test_cue_config_rejects_an_unknown_mode():
    with pytest.raises(ValueError, match="cues must be one of paper, learned, both"):
        CueConfig(cues="deep")
    with pytest.raises(ValueError, match="learned_silhouette"):
        CueConfig(cues="both", learned_silhouette="union")


@pytest.mark.parametrize("mode", ["learned", "both"])
def test_extractor_runs_an_injected_detector(mode):
    rig = CameraRig(list(RIG3)[:2])
    det = _FakeDetector()
    ex = CueExtractor(rig, CueConfig(cues=mode, bootstrap_frames=1), detector=det)
    frames = [np.full((c.height, c.width, 3), 120, np.uint8) for c in rig]
    cues = ex.process(frames)
    assert det.calls == 2 and len(cues.keypoints2d) == 2 and "keypoints" in cues.timings
    sil = cues.silhouettes[0]
    h, w = sil.shape
    if mode == "learned":
        assert cues.hypotheses == []
        assert sil[: h // 2, : w // 2].min() == 1.0 and sil[h // 2 :].max() == 0.0
    else:  # fused with an empty background silhouette: one half
        assert sil[: h // 2, : w // 2].max() == 0.5


def test_paper_mode_runs_no_detector():
    det = _FakeDetector()
    ex = CueExtractor(CameraRig(list(RIG3)[:2]), CueConfig(bootstrap_frames=1), detector=det)
    cues = ex.process([np.full((c.height, c.width, 3), 120, np.uint8) for c in RIG3][:2])
    assert det.calls == 0 and cues.keypoints2d == []


def test_fusion_keeps_the_background_without_a_mask():
    bg = np.ones((4, 4), np.float32)
    assert fuse_silhouette(bg, None, "mask") is bg
    det = Keypoints2D(np.zeros((17, 2)), np.ones(17), np.zeros((4, 4), np.float32))
    assert fuse_silhouette(bg, det, "fused").max() == 0.5


def test_cli_learned_without_mediapipe_is_a_one_line_error(monkeypatch, capsys):
    import ambicap.cues.learned as learned
    from ambicap.cli import main

    def missing():
        raise ImportError("--cues learned/both needs MediaPipe, which is not installed: make install-learned")

    monkeypatch.setattr(learned, "require_learned", missing)
    root = "ambicap/data/real/pose2sim_balancing"
    code = main(
        [
            "track",
            "--calib",
            f"{root}/calibration/Calib.toml",
            "--videos",
            f"{root}/videos/cam01.mp4",
            f"{root}/videos/cam02.mp4",
            "--cues",
            "learned",
        ]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "make install-learned" in err[0]


def test_cli_rejects_an_unknown_cue_mode(capsys):
    from ambicap.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["track", "--cues", "deep"])
    assert exc.value.code == 2 and "--cues" in capsys.readouterr().err


_NEED = os.environ.get("AMBICAP_REQUIRE_LEARNED")


@pytest.mark.skipif(not learned_available() and not _NEED, reason="MediaPipe missing (make install-learned)")
def test_learned_cues_end_to_end_on_the_real_sequence(tmp_path):
    from ambicap.cli import main

    root = "ambicap/data/real/pose2sim_balancing"
    out = tmp_path / "run"
    code = main(
        [
            "track",
            "--calib",
            f"{root}/calibration/Calib.toml",
            "--videos",
            f"{root}/videos/cam01.mp4",
            f"{root}/videos/cam02.mp4",
            "--frames",
            "0:5",
            "--particles",
            "50",
            "--cues",
            "learned",
            "--no-video",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    run = json.loads((out / "run.json").read_text())
    assert run["cues"] == "learned" and run["estimated"] == 5


def test_body_dimensions_from_triangulated_bones():
    from ambicap.body import DEFAULT_DIMENSIONS
    from ambicap.cues.keypoints3d import KeypointSize

    subject = DEFAULT_DIMENSIONS.scaled(1.45).replace(forearm=0.25, thigh=0.36)
    body = BodyModel(subject)
    size = KeypointSize()
    for k, x in enumerate(_motion(5)):
        size.add(triangulate_keypoints(RIG3, project_keypoints(RIG3, body.joints(x)[0], 1.0, k)))
    template = BodyModel(DEFAULT_DIMENSIONS)
    dims, height, n = size.dimensions(DEFAULT_DIMENSIONS, template.joints(template.default_state())[0])
    assert n == 5 and abs(dims.height - subject.height) < 0.05
    assert abs(dims.forearm - 0.25) < 0.015 and abs(dims.thigh - 0.36) < 0.015
    assert abs(dims.upper_arm - subject.upper_arm) < 0.015

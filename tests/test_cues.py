"""Tests of the image-cue front end (ambicap.cues) on synthetic scenes with ground truth and on real frames."""

from __future__ import annotations

import logging
from pathlib import Path

import cv2
import numpy as np
import pytest

from ambicap.body import KEYPOINT_INDEX
from ambicap.cameras import Camera, load_calibration
from ambicap.cues import (
    CueConfig,
    CueExtractor,
    CueFeedback,
    SkinModel,
    camera_for_footage,
    clean_mask,
    masked_median,
    working_size,
)
from ambicap.cues.preprocess import demosaic, rig_for_footage

REAL = Path(__file__).resolve().parent / "data" / "real"
N_FRAMES = 24


def _scene(tmp_path_factory, name, **cfg):
    from ambicap.io.scene import load_scene
    from ambicap.mocap import default_motion_path, fit_clip
    from ambicap.synth.scene import SceneConfig, generate_scene

    out = tmp_path_factory.mktemp(name)
    fit = fit_clip(default_motion_path(), kind="full", target_fps=30, frames=slice(0, N_FRAMES))
    generate_scene(fit.states, fit.model, fit.fps, out, SceneConfig(**cfg), progress=False)
    return load_scene(out)


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    return _scene(tmp_path_factory, "clean", n_cameras=2, noise_sigma=1.0, seed=1)


@pytest.fixture(scope="module")
def hard(tmp_path_factory):
    return _scene(
        tmp_path_factory,
        "hard",
        n_cameras=2,
        noise_sigma=4.0,
        skin_distractors=True,
        occluder="box",
        bayer="BG",
        lighting_drift=0.1,
        color_drift=0.05,
        seed=2,
    )


def _run(sc, frames=None):
    ex = CueExtractor(sc.rig, CueConfig(bayer=sc.bayer, fps=sc.fps), backgrounds=sc.backgrounds())
    out = []
    for i, fr in sc.frames(stop=frames):
        out.append((i, ex.process([fr[n] for n in sc.camera_names], t=i / sc.fps)))
    return ex, out


# ------------------------------------------------------------------ pure functions
def test_working_size_keeps_aspect_and_orientation():
    assert working_size((1280, 960)) == (640, 480)
    assert working_size((1920, 1080)) == (640, 360)
    assert working_size((1088, 1920)) == (363, 640)
    assert working_size((320, 240)) == (320, 240)  # never upsampled


def test_camera_for_footage_padding_scaling_and_error(caplog):
    cam = Camera("c", [[1600, 0, 540], [0, 1600, 960], [0, 0, 1]], size=(1088, 1920))
    with caplog.at_level(logging.WARNING):
        padded = camera_for_footage(cam, (1080, 1920))
    assert padded.size == (1080, 1920) and np.allclose(padded.K, cam.K)
    assert "padding" in caplog.text
    half = camera_for_footage(cam, (544, 960))
    assert np.isclose(half.K[0, 0], 800) and np.isclose(half.K[0, 2], (540 + 0.5) / 2 - 0.5)
    with pytest.raises(ValueError, match="aspect"):
        camera_for_footage(cam, (640, 480))


def test_masked_median_ignores_excluded_samples():
    rng = np.random.default_rng(0)
    bg = rng.integers(0, 255, (8, 9, 3)).astype(np.uint8)
    stack = np.repeat(bg[None], 7, axis=0).copy()
    excl = np.zeros((7, 8, 9), bool)
    stack[:5, 2:5, 3:6] = 255  # a "person" in 5 of 7 frames: a plain median would keep it
    excl[:5, 2:5, 3:6] = True
    assert np.all(np.median(stack, axis=0)[2:5, 3:6] == 255)
    assert np.array_equal(masked_median(stack, excl).astype(np.uint8), bg)


def _clean_mask_full_frame(mask, min_area, open_k=3, close_k=5):
    """Reference clean-up over the whole frame (the definition ``clean_mask`` computes on a crop)."""
    m = cv2.morphologyEx(mask, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_RECT, (open_k, open_k)))
    m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (close_k, close_k)))
    n, lab, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
    keep = stats[:, cv2.CC_STAT_AREA] >= min_area
    keep[0] = False
    out = np.where(keep[lab], 255, 0).astype(np.uint8)
    if not keep.any():
        return out, None
    st = stats[keep]
    return out, (st[:, 0].min(), st[:, 1].min(), (st[:, 0] + st[:, 2]).max(), (st[:, 1] + st[:, 3]).max())


def test_clean_mask_on_its_crop_equals_the_whole_frame_definition():
    rng = np.random.default_rng(3)
    for _ in range(60):
        h, w = (int(v) for v in rng.integers(20, 160, 2))
        m = ((rng.random((h, w)) < rng.choice([0.0, 0.02, 0.3])) * 255).astype(np.uint8)
        x, y = int(rng.integers(0, w)), int(rng.integers(0, h))
        m[y : y + int(rng.integers(0, 50)), x : x + int(rng.integers(0, 50))] = 255  # a body, maybe at an edge
        got, bbox = clean_mask(m, 20, return_bbox=True)
        ref, rbox = _clean_mask_full_frame(m, 20)
        assert np.array_equal(got, ref)
        assert bbox == (None if rbox is None else tuple(int(v) for v in rbox))


def test_demosaic_round_trip():
    from ambicap.synth import bayer_mosaic

    img = np.full((16, 16, 3), (40, 120, 200), np.uint8)
    for pat in ("BG", "RGGB", "GR"):
        out = demosaic(bayer_mosaic(img, pat), pat)
        assert np.abs(out[4:-4, 4:-4].astype(int) - img[4:-4, 4:-4]).max() <= 2
    with pytest.raises(ValueError, match="Bayer"):
        demosaic(img[..., 0], "XX")


def test_skin_model_separates_skin_tones_from_room_and_clothes(clean):
    from ambicap.synth import SKIN_TONES

    sm = SkinModel.load()
    shade = np.linspace(0.55, 1.15, 7)
    skin = np.clip(np.asarray(SKIN_TONES, float)[:, None, :] * shade[None, :, None], 0, 255).reshape(-1, 3)
    p_skin = sm.probability_of_colours(skin)
    assert np.mean(p_skin > 0.5) > 0.85, p_skin
    room = sm.probability(clean.background(clean.camera_names[0]))
    assert np.mean(room > 0.5) < 0.08
    # The table agrees with the exact evaluation away from cell boundaries.
    px = np.array([[100, 140, 200], [30, 30, 30], [200, 100, 20]], np.uint8)
    assert np.allclose(sm.probability(px[None])[0], sm.probability_of_colours(px), atol=0.15)


# ------------------------------------------------------------------ synthetic scenes
def test_silhouette_iou_clean_and_hard(clean, hard):
    for sc, bound in ((clean, 0.85), (hard, 0.8)):
        _, res = _run(sc)
        ious = []
        for i, cues in res:
            for c, n in enumerate(sc.camera_names):
                gt = sc.silhouette(n, i)
                if gt is None or cues.silhouettes[c] is None or gt.sum() < 50:
                    continue
                s = cues.silhouettes[c] > 0.5
                ious.append((gt & s).sum() / (gt | s).sum())
        # measured 0.91 (clean) and 0.90 (Bayer, noise, drift, distractors) on 60 frames
        assert np.median(ious) > bound, np.median(ious)


def test_head_and_hands_3d_accuracy(hard):
    _, _, J = hard.joints()
    _, res = _run(hard)
    eh, ehand = [], []
    for i, cues in res:
        b = cues.best
        eh.append(np.nan if b is None or b.head is None else np.linalg.norm(b.head - J[i, KEYPOINT_INDEX["head"]]))
        for x in [] if b is None else [b.l_hand, b.r_hand]:
            if x is not None:
                g = J[i, [KEYPOINT_INDEX["l_hand"], KEYPOINT_INDEX["r_hand"]]]
                ehand.append(np.min(np.linalg.norm(g - x, axis=1)))
    eh = np.asarray(eh, float)
    # measured on 60 frames: head detected 98 %, median 79 mm; hands median 39 mm
    assert np.isfinite(eh).mean() > 0.75
    assert np.nanmedian(eh) < 0.12
    assert len(ehand) >= 0.4 * len(res)
    assert np.median(ehand) < 0.08


def test_apex_head_from_silhouette_tops(clean):
    """Clean scene: the silhouette apex gives a head in every frame, close to the true head centre.

    Before the renderer's head fix (issue 9) one camera saw only hair, so the apex was the
    best head; now both cameras see some skin (face, neck) and the best head may be a skin
    blob, which must stay as close.
    """
    _, _, J = clean.joints()
    _, res = _run(clean)
    apex_err, best_err = [], []
    for i, cues in res:
        apex = [b for b in cues.blobs_3d if b.kind == "apex"]
        if apex:
            apex_err.append(np.linalg.norm(apex[0].position - J[i, KEYPOINT_INDEX["head"]]))
        b = cues.best
        if b is not None and b.head is not None:
            best_err.append(np.linalg.norm(b.head - J[i, KEYPOINT_INDEX["head"]]))
    # measured on 24 frames: apex in 24/24, median 46 mm, max 86 mm; best head median 62 mm, max 80 mm
    assert len(apex_err) >= 0.9 * len(res)
    assert np.max(apex_err) < 0.15 and np.median(apex_err) < 0.08, apex_err
    assert len(best_err) >= 0.9 * len(res)
    assert np.median(best_err) < 0.09, best_err


def test_hypotheses_are_well_formed(hard):
    _, res = _run(hard, frames=6)
    for _, cues in res:
        assert cues.timings["total"] > 0
        scores = [h.score for h in cues.hypotheses]
        assert scores == sorted(scores, reverse=True)
        for h in cues.hypotheses:
            assert h.n_parts >= 1
            for x in (h.head, h.l_hand, h.r_hand):
                assert x is None or (x.shape == (3,) and np.all(np.isfinite(x)))
            assert (h.head is None) == (h.head_source is None) and h.head_source in (None, "skin", "apex")


def test_empty_frame_gives_no_blobs_and_no_error(clean):
    ex = CueExtractor(clean.rig, CueConfig(), backgrounds=clean.backgrounds())
    empty = [clean.background(n) for n in clean.camera_names]
    for _ in range(3):
        cues = ex.process(empty)
        assert cues.hypotheses == [] and cues.blobs_3d == []
        assert all(a is None for a in cues.apex_2d)  # no silhouette, no apex head
        assert all(len(b) == 0 for b in cues.blobs_2d)
        assert all(s.max() == 0 for s in cues.silhouettes)


def test_missing_camera_frame(clean):
    ex = CueExtractor(clean.rig, CueConfig(), backgrounds=clean.backgrounds())
    fr = clean.read_frame(5)
    cues = ex.process([fr[clean.camera_names[0]], None])
    assert cues.valid == [True, False]
    assert cues.silhouettes[1] is None and cues.skin[1] is None and cues.blobs_2d[1] == []
    assert cues.silhouettes[0].shape == (480, 640) and cues.silhouettes[0].max() == 1.0
    assert cues.blobs_3d == []  # one view cannot triangulate
    cues = ex.process([None, None])
    assert cues.hypotheses == []
    with pytest.raises(ValueError, match="frames"):
        ex.process([None])


def test_stream_without_background_learns_it(clean):
    ex = CueExtractor(clean.rig, CueConfig(bootstrap_frames=9))
    _, res = None, []
    for _i, fr in clean.frames(stop=14):
        res.append(ex.process([fr[n] for n in clean.camera_names]))
    assert all(c.silhouettes[0] is not None for c in res)


# ------------------------------------------------------------------ real frames
def _real_rig():
    rig = load_calibration(REAL / "Calib.toml")
    return rig_for_footage(rig, [(1080, 1920), (1080, 1920), (1088, 1920), (1088, 1920)])


def _real_frames(cam, idx):
    return cv2.imread(str(REAL / "images" / cam / f"{idx:06d}.jpg"))


def test_real_frames_head_near_top_of_silhouette():
    rig = _real_rig()
    cams = ["cam01", "cam02", "cam03", "cam04"]
    ex = CueExtractor(rig, CueConfig(), backgrounds=[cv2.imread(str(REAL / "median25" / f"{c}.jpg")) for c in cams])
    assert ex.rig[0].size == (360, 640) and ex.rig[2].size == (363, 640)
    found = 0
    for idx in (0, 25, 50, 75, 99):
        cues = ex.process([_real_frames(c, idx) for c in cams], t=idx / 60)
        b = cues.best
        if b is None or b.head is None:
            continue
        found += 1
        ok = 0
        for c in range(4):
            sil = cues.silhouettes[c] > 0.5
            ys = np.nonzero(sil.any(axis=1))[0]
            if len(ys) < 20:
                continue
            v = ex.rig[c].project(b.head)[1]
            # the head is in the upper third of the person's silhouette
            ok += ys[0] - 15 <= v <= ys[0] + 0.34 * (ys[-1] - ys[0])
        assert ok >= 2, (idx, ok)
    assert found >= 3


def test_parts_term_missing_part_pays_outlier_cost():
    """A hypothesis that leaves a seen part unassigned must not beat one that explains it."""
    from types import SimpleNamespace

    from ambicap.body import KEYPOINT_INDEX, BodyModel
    from ambicap.likelihood import Cloud
    from ambicap.likelihood.parts import PartsTerm

    model = BodyModel()
    x = model.default_state()
    j = model.joints(x)[0]
    full = SimpleNamespace(
        head=j[KEYPOINT_INDEX["head"]], l_hand=j[KEYPOINT_INDEX["l_hand"]], r_hand=j[KEYPOINT_INDEX["r_hand"]]
    )
    head_only = SimpleNamespace(head=full.head, l_hand=None, r_hand=None)
    obs = SimpleNamespace(cues={"parts": [full, head_only]})
    term = PartsTerm(model)
    moved = x.copy()
    moved[model.dof_names.index("l_shoulder_flex")] += 1.5
    good, bad = term._evaluate(Cloud(model, np.stack([x, moved])), obs)
    assert good > bad + 1.0


def test_feedback_seeds_only_the_lost_tracks():
    from tests.test_likelihood import RIG

    ex = CueExtractor(RIG, CueConfig())
    ex.blob_tracks.pos["head"] = np.array([0.0, 0.0, 1.6])  # a live head track
    ex.feedback(CueFeedback(head=np.array([1.0, 0.0, 1.6]), l_hand=np.array([0.2, 0.3, 1.0]), r_hand=None))
    np.testing.assert_array_equal(ex.blob_tracks.pos["head"], [0.0, 0.0, 1.6])  # kept on its blobs
    np.testing.assert_allclose(ex.blob_tracks.pos["l_hand"], [0.2, 0.3, 1.0])  # seeded by the estimate
    assert ex.blob_tracks.pos["r_hand"] is None

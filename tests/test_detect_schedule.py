"""Fewer and smaller detections of the learned cue: cameras in turn (``CueConfig.detect_every``) and crops around
the estimate's projection (``CueConfig.detect_crop``), with a detector double that records what it was given."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from ambicap.cues import CueConfig
from ambicap.cues.keypoints2d import Keypoints2D
from ambicap.cues.learned import Crop, DetectorSet, Job, crop_around
from ambicap.synth.scene import SceneConfig, generate_scene

H, W = 120, 160


class _SpotDetector:
    """Finds the white spot of an image: every keypoint at its centre (px of the image given), the spot as the
    mask; nobody without a spot. Records the shape of every image it was given."""

    def __init__(self):
        self.shapes: list[tuple[int, ...]] = []

    def detect(self, image):
        self.shapes.append(image.shape)
        grey = image.max(axis=2) if image.ndim == 3 else image
        ys, xs = np.nonzero(grey > 127)
        if len(xs) == 0:
            return None
        centre = [xs.mean(), ys.mean()]
        mask = (grey > 127).astype(np.float32)
        return Keypoints2D(np.tile(centre, (17, 1)), np.full(17, 0.9), mask, np.tile(centre, (4, 1)), np.full(4, 0.5))


def _spot_image(x0: int, y0: int, size: int = 8) -> np.ndarray:
    img = np.zeros((H, W, 3), np.uint8)
    img[y0 : y0 + size, x0 : x0 + size] = 255
    return img


def _box_mask(x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
    m = np.zeros((H, W), np.uint8)
    m[y0:y1, x0:x1] = 1
    return m


def test_the_cameras_detect_in_turn():
    dets = [_SpotDetector() for _ in range(3)]
    image = _spot_image(50, 40)
    seen = []
    with DetectorSet(3, dets, threads=0, every=2) as ds:
        for _ in range(6):
            jobs = ds.plan()
            seen.append([ds.submit(c, image, jobs[c]).result() is not None for c in range(3)])
        failures = list(ds.failures)
    # camera c on the frames n with (n + c) even; no detection is a failure
    assert seen == [[True, False, True], [False, True, False]] * 3
    assert [len(d.shapes) for d in dets] == [3, 3, 3]
    assert failures == [0, 0, 0]


def test_every_camera_every_frame_by_default():
    dets = [_SpotDetector() for _ in range(2)]
    with DetectorSet(2, dets, threads=0) as ds:
        for _ in range(3):
            assert ds.plan() == [Job(True, None), Job(True, None)]


def test_a_crop_is_the_square_around_the_projection_with_its_margin():
    crop = crop_around(_box_mask(40, 30, 60, 70), 64, margin=0.25)
    # box 20 x 40 px centred on (50, 50): a square of 40 * 1.5 = 60 px
    assert crop == Crop(20.0, 20.0, 60.0, 64)
    assert crop_around(np.zeros((H, W), np.uint8), 64) is None and crop_around(None, 64) is None


def test_keypoints_and_mask_found_in_a_crop_come_back_in_image_pixels():
    det = _SpotDetector()
    image = _spot_image(100, 20)  # spot centre (103.5, 23.5)
    with DetectorSet(1, [det], threads=0, crop=64) as ds:
        first = ds.submit(0, image, ds.plan([_box_mask(90, 10, 120, 40)])[0]).result()  # no detection yet
        jobs = ds.plan([_box_mask(90, 10, 120, 40)])
        found = ds.submit(0, image, jobs[0]).result()
    assert det.shapes == [(H, W, 3), (64, 64, 3)]  # the whole image first, then the crop at the detector's size
    assert jobs[0].crop is not None and jobs[0].crop.side < W / 2
    np.testing.assert_allclose(found.xy, first.xy, atol=1.0)
    np.testing.assert_allclose(found.feet_xy, first.feet_xy, atol=1.0)
    assert np.allclose(found.xy[0], [103.5, 23.5], atol=1.0)
    assert found.mask.shape == (H, W)
    spot = np.zeros((H, W), bool)
    spot[20:28, 100:108] = True
    assert found.mask[spot].mean() > 0.6 and found.mask[~spot].max() < 0.6  # the mask is where the spot is


def test_the_whole_image_after_a_crop_found_nobody_or_without_an_estimate():
    det = _SpotDetector()
    image = _spot_image(100, 20)
    wrong = [_box_mask(10, 60, 40, 100)]  # an estimate away from the spot
    with DetectorSet(1, [det], threads=0, crop=64) as ds:
        results = [ds.submit(0, image, ds.plan(m)[0]).result() for m in (wrong, wrong, wrong, None, wrong)]
    found = [r is not None for r in results]
    # whole (found), crop of nothing (lost), whole (found), whole (no estimate, found), crop (lost)
    assert [s[:2] for s in det.shapes] == [(H, W), (64, 64), (H, W), (H, W), (64, 64)]
    assert found == [True, False, True, True, False]


def test_the_copy_that_sizes_the_body_detects_every_camera_in_the_whole_image():
    dets = [_SpotDetector() for _ in range(2)]
    with DetectorSet(2, dets, threads=0, every=2, crop=64) as ds:
        dup = copy.deepcopy(ds)
        assert dup.detectors[0] is dets[0]  # the detectors are shared
        assert dup.plan([_box_mask(90, 10, 120, 40)] * 2) == [Job(True, None), Job(True, None)]
        assert ds.plan() == [Job(True, None), Job(False, None)]


@pytest.mark.parametrize("field, value", [("detect_every", 0), ("detect_every", 1.5), ("detect_crop", 32)])
def test_cue_config_rejects_a_schedule_that_cannot_run(field, value):
    with pytest.raises(ValueError, match=field):
        CueConfig(**{field: value})


class _RecordingDetector:
    """A detection wherever it is asked, recording the shape of every image it was given."""

    def __init__(self):
        self.shapes: list[tuple[int, ...]] = []

    def detect(self, image):
        self.shapes.append(image.shape)
        h, w = image.shape[:2]
        return Keypoints2D(np.full((17, 2), 10.0), np.full(17, 0.8), np.zeros((h, w), np.float32))


def test_tracking_detects_in_turn_and_in_crops_about_the_fed_back_estimate(tmp_path):
    from ambicap import TrackerConfig
    from ambicap.app import track
    from ambicap.io import open_inputs
    from tests.test_track import MODEL, walking_states

    scene = generate_scene(walking_states(6), MODEL, 25.0, tmp_path / "s", SceneConfig(n_cameras=2), progress=False)
    dets = [_RecordingDetector(), _RecordingDetector()]
    inp = open_inputs(scene=scene)
    try:
        summary = track(
            inp,
            tmp_path / "run",
            TrackerConfig(particles=50),
            no_video=True,
            progress=False,
            cues=CueConfig(cues="both", detect_every=2, detect_crop=96),
            detector=dets,
        )
    finally:
        inp.close()
    assert summary.status == "complete" and summary.n_estimated == 6
    # before tracking, the body's size is read from whole images of both cameras (the same frames)
    sizing = len(dets[0].shapes) - 3
    assert sizing == len(dets[1].shapes) - 3 >= 0
    assert all(s[:2] != (96, 96) for d in dets for s in d.shapes[:sizing])
    # tracking: 3 of the 6 frames each, the first on the whole image, then crops about the estimate
    for d in dets:
        assert [s[:2] == (96, 96) for s in d.shapes[sizing:]] == [False, True, True]

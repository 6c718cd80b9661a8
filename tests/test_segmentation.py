"""Whole silhouettes (ambicap.cues.segmentation and the shadow texture test of ambicap.cues.background)."""

import numpy as np

from ambicap.cues import CueConfig, CueExtractor, SkinModel
from ambicap.cues.background import BackgroundModel, BackgroundParams
from ambicap.cues.segmentation import burned_in_mask, fill_holes, repair_burn_in, sweep_region

LUT = SkinModel.load(None).lut


def _colour(skin: bool) -> np.ndarray:
    """A BGR colour the shipped skin model calls skin (or clearly not skin)."""
    rng = np.random.default_rng(0)
    for _ in range(20000):
        c = rng.integers(40, 230, 3)
        q = ((c[0] >> 3) << 10) | ((c[1] >> 3) << 5) | (c[2] >> 3)
        if (LUT[q] > 220) if skin else (LUT[q] < 10 and c.min() > 80):
            return c.astype(np.float32)
    raise AssertionError("no such colour in the skin table")


def test_fill_holes_fills_small_enclosed_holes_only():
    m = np.zeros((100, 100), np.uint8)
    m[10:90, 10:90] = 255
    m[20:24, 20:24] = 0  # small hole: filled
    m[40:70, 40:70] = 0  # large gap: kept
    m[80:100, 50:55] = 0  # open to the border: kept
    out = fill_holes(m, 100)
    assert out[21, 21] == 255
    assert out[55, 55] == 0
    assert out[95, 52] == 0
    assert (out[m > 0] == 255).all()


def test_burned_in_person_is_found_and_inpainted():
    wall, skin = _colour(False), _colour(True)
    h, w = 120, 160
    yy, xx = np.mgrid[0:h, 0:w]
    truth = np.broadcast_to(wall, (h, w, 3)) + (xx[..., None] * 0.1).astype(np.float32)
    bg = truth.copy()
    bg[40:100, 70:95] = skin  # the torso the median kept
    # the person swept around the torso: limbs seen as foreground in the learning frames
    fgs = []
    for dx in (-25, 0, 25):
        f = np.zeros((h, w), np.uint8)
        f[30:110, 60 + dx : 75 + dx] = 255
        fgs.append(f)
    region = sweep_region(fgs, 15)
    assert region[60, 82]  # the torso lies inside the swept region, though never foreground
    burned = burned_in_mask(bg, LUT, region, 15)
    assert burned[45:95, 72:93].all()
    assert not burned[:, :20].any() and not burned[:20].any()  # the room far from the person is kept
    fixed = repair_burn_in(bg, burned)
    err = np.abs(fixed[45:95, 72:93] - truth[45:95, 72:93]).max()
    assert err < 12.0, err
    assert np.array_equal(fixed[~burned], bg[~burned])


def test_skin_far_from_the_person_is_not_burned_in():
    wall, skin = _colour(False), _colour(True)
    bg = np.broadcast_to(wall, (80, 80, 3)).copy()
    bg[5:25, 5:25] = skin  # a skin-coloured poster
    region = np.zeros((80, 80), bool)
    region[40:80, 40:80] = True
    assert not burned_in_mask(bg, LUT, region, 9).any()


def test_shadow_keeps_texture_dark_object_loses_it():
    rng = np.random.default_rng(1)
    h, w = 60, 80
    base = np.array([60.0, 100.0, 150.0], np.float32)  # a brown floor
    tex = rng.normal(0, 18, (h, w)).astype(np.float32)
    tex = np.repeat(np.repeat(tex[::3, ::3], 3, 0), 3, 1)[:h, :w]  # texture coarser than a pixel
    bg = np.clip(base + tex[..., None], 0, 255)
    frame = bg.copy()
    frame[10:50, 5:35] *= 0.65  # cast shadow: the floor darkened, texture kept
    frame[10:50, 45:75] = 0.65 * base  # dark trousers of the floor's hue: texture gone
    frame = np.clip(frame + rng.normal(0, 1.0, frame.shape), 0, 255).astype(np.uint8)
    m = BackgroundModel((w, h), BackgroundParams(shadow_texture=True))
    m.initialise([bg.astype(np.uint8)])
    fg, _ = m.subtract(frame, np.ones(3, np.float32), LUT)
    assert set(np.unique(fg)) <= {0, 255}
    assert (fg[15:45, 10:30] == 0).mean() > 0.9
    assert (fg[15:45, 50:70] == 255).mean() > 0.8
    m.params.shadow_texture = False
    fg2, _ = m.subtract(frame, np.ones(3, np.float32), LUT)
    assert (fg2[15:45, 50:70] == 255).mean() < 0.5  # without the texture test the trousers are mostly shadow


def test_learned_background_repair_on_real_frames():
    """Real frames (bare torso on beige walls): the repaired background gives fuller silhouettes."""
    from tests.test_cues import _real_frames, _real_rig

    cams = ["cam01", "cam02", "cam03", "cam04"]
    idx = (0, 25, 50, 75, 99)
    frames = [[_real_frames(c, i) for i in idx] for c in cams]
    area = {}
    for repair in (False, True):
        ex = CueExtractor(_real_rig(), CueConfig(repair_burn_in=repair, fps=60))
        ex.learn_background(frames)
        cues = ex.process([f[2] for f in frames], t=50 / 60)
        area[repair] = [int((s > 0.5).sum()) for s in cues.silhouettes]
    assert sum(area[True]) > 1.15 * sum(area[False]), area

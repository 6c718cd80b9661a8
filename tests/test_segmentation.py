"""Whole silhouettes (ambicap.cues.segmentation): the burned-in person, holes, the background update."""

import numpy as np

from ambicap.cues import CueConfig, CueExtractor, SkinModel
from ambicap.cues.background import BackgroundModel, clean_mask
from ambicap.cues.segmentation import (
    burned_in_mask,
    fill_holes,
    prior_protected_region,
    protected_region,
    relearn_after_repair,
    repair_burn_in,
    sweep_region,
)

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


def test_relearn_after_repair_takes_the_wall_from_the_frames_the_person_left():
    """The person stands on a darker panel of the wall in 20 of 25 learning frames: the median is the person,
    the inpainted guess the wall around the panel; the masked median after the repair takes the panel's
    colour from the 5 frames in which the person left it (they are background under the guess now)."""
    skin = _colour(True)
    h, w = 100, 140
    wall = np.full((h, w, 3), 130.0, np.float32)
    wall[20:90, 60:85] = 108.0  # a darker panel just behind where the person stands
    rng = np.random.default_rng(3)
    stack = []
    for i in range(25):
        f = wall.copy()
        x0 = 60 if i < 20 else 10  # at x 60..85 for 20 frames, then far to the left
        f[20:90, x0 : x0 + 25] = skin
        stack.append(np.clip(f + rng.normal(0, 1.5, f.shape), 0, 255).astype(np.uint8))
    m = BackgroundModel((w, h))
    m.initialise(stack)
    assert np.abs(m.bg[30:80, 65:80] - skin).max() < 5  # burned in
    wb = np.ones(3, np.float32)
    fg_first = [clean_mask(m.subtract(f, wb, LUT)[0], 20) for f in stack]
    burned = burned_in_mask(m.bg, LUT, sweep_region(fg_first, 15), 15)
    m.overwrite(burned, repair_burn_in(m.bg, burned), 8.0)
    err_repair = np.abs(m.bg[30:80, 65:80] - wall[30:80, 65:80]).mean()
    n = relearn_after_repair(m, stack, stack, wb, LUT, 20, 3)
    err_relearn = np.abs(m.bg[30:80, 65:80] - wall[30:80, 65:80]).mean()
    assert n > 0
    assert err_repair > 8.0, err_repair  # the guess from the border misses the panel
    assert err_relearn < 2.0, err_relearn


def _ghost_scene():
    """A subject (foreground at x 40..60) with a still ghost next to it (x 62..80) and a moving stranger."""
    h, w = 80, 160
    fg = np.zeros((h, w), np.uint8)
    fg[10:70, 40:60] = 255  # the subject
    fg[10:70, 62:80] = 255  # ghost: still, next to the subject
    fg[10:40, 130:150] = 255  # a second person who moves
    prev = np.full((h, w, 3), 120, np.uint8)
    frame = prev.copy()
    frame[10:40, 130:150] = 30
    prior = np.zeros((h, w), np.uint8)
    prior[12:68, 42:58] = 1  # the estimate, projected
    return fg, frame, prev, prior


def test_prior_protects_the_body_and_moving_people_and_learns_still_ghosts():
    fg, frame, prev, prior = _ghost_scene()
    out = prior_protected_region(fg, frame, prev, prior, 5)
    assert (out[12:68, 40:60] > 0).all()  # the body and a margin around it
    assert (out[10:40, 130:150] > 0).all()  # someone who moves does not pull the model
    assert not (out[10:70, 66:80] > 0).any()  # the still ghost beyond the margin is learned
    # without the prior the ghost next to the subject is protected for ever
    old = protected_region(fg, 5)
    assert (old[10:70, 66:80] > 0).all()
    # no previous frame: nothing is known to be still, every foreground pixel is protected
    assert (prior_protected_region(fg, frame, None, prior, 5)[fg > 0] > 0).all()


def test_ghost_fades_from_the_model_with_the_prior():
    fg, frame, prev, prior = _ghost_scene()
    h, w = fg.shape
    m = BackgroundModel((w, h))
    bg = np.full((h, w, 3), 120, np.uint8)
    bg[10:70, 62:80] = 200  # the person burned into the model: a ghost in every frame
    m.initialise([bg])
    wb = np.ones(3, np.float32)
    wall = np.full((h, w, 3), 120, np.uint8)
    for _ in range(150):
        f, _ = m.subtract(wall, wb, LUT)
        m.update(wall, wb, prior_protected_region(f, wall, wall, prior, 5))
    f, _ = m.subtract(wall, wb, LUT)
    assert (f[10:70, 66:80] == 0).all()

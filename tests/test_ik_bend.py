"""Bodies that bend: proposals from keypoints and the torso search reach deep bends and crouches."""

from __future__ import annotations

import numpy as np
import pytest

from ambicap.body import KEYPOINT_INDEX as KI
from ambicap.body import BodyModel
from ambicap.ik import ik_candidates, state_from_keypoints

MODEL = BodyModel()
I = MODEL.dof_index


def bent(pitch: float, knee: float, thigh: float, yaw: float = 0.7) -> np.ndarray:
    """A body standing on the floor with the torso pitched by ``pitch``, the thighs ``thigh`` forward of
    vertical and the knees flexed by ``knee`` (rad), hands hanging below the shoulders."""
    x = MODEL.default_state()
    x[3], x[4] = yaw, pitch
    for side in "lr":
        x[I[f"{side}_hip_flex"]] = pitch + thigh
        x[I[f"{side}_knee"]] = knee
        x[I[f"{side}_hip_abd"]] = 0.1
        x[I[f"{side}_shoulder_flex"]] = pitch - 0.2
        x[I[f"{side}_elbow"]] = 0.4
    # Feet on the floor: lower the root until the lower ankle stands at its height.
    ankles = MODEL.joints(x)[0][[KI["l_ankle"], KI["r_ankle"]], 2]
    x[2] -= ankles.min() - MODEL.dimensions.ankle_height
    return x


#: A stoop to the floor (torso at 80 degrees, legs nearly straight), a deep crouch (knees at 120
#: degrees, thighs forward of horizontal, torso at 70 degrees) and a squat with the torso nearly upright.
POSES = {
    "stoop": bent(1.4, 0.3, -0.1),
    "crouch": bent(1.2, 2.1, 1.2),
    "squat": bent(0.35, 2.4, 1.4),
}


@pytest.mark.parametrize("name", POSES)
def test_keypoints_give_the_bent_body(name):
    """Exact keypoints give the state back exactly, from an upright base."""
    x = POSES[name]
    y = state_from_keypoints(MODEL, MODEL.joints(x)[0], MODEL.default_state())
    np.testing.assert_allclose(MODEL.joints(y)[0], MODEL.joints(x)[0], atol=1e-6)


@pytest.mark.parametrize("name", POSES)
def test_noisy_keypoints_give_a_body_within_a_few_cm(name):
    """3 cm of noise on every keypoint: every joint within 12 cm, the pelvis within 5 cm, the pitch within
    0.15 rad, where the head-and-hands IK (upright torso) misses the pelvis by 20 cm or more."""
    x = POSES[name]
    truth = MODEL.joints(x)[0]
    rng = np.random.default_rng(3)
    worst, pelvis, pitch = [], [], []
    for _ in range(20):
        y = state_from_keypoints(MODEL, truth + rng.normal(0, 0.03, truth.shape), MODEL.default_state())
        e = np.linalg.norm(MODEL.joints(y)[0] - truth, axis=1)
        worst.append(e.max())
        pelvis.append(e[KI["pelvis"]])
        pitch.append(abs(y[4] - x[4]))
    assert np.median(worst) < 0.12
    assert np.median(pelvis) < 0.05
    assert np.median(pitch) < 0.15
    ik = ik_candidates(MODEL, truth[KI["head"]], truth[KI["l_hand"]], truth[KI["r_hand"]])[0]
    assert np.linalg.norm(MODEL.joints(ik)[0][KI["pelvis"]] - truth[KI["pelvis"]]) > 0.2


def test_missing_legs_keep_the_base_and_missing_torso_gives_none():
    x = POSES["crouch"]
    pts = MODEL.joints(x)[0].copy()
    base = MODEL.default_state()
    pts[[KI["l_knee"], KI["l_ankle"]]] = np.nan
    y = state_from_keypoints(MODEL, pts, base)
    leg = [I[f"l_{d}"] for d in ("hip_abd", "hip_flex", "hip_twist", "knee")]
    np.testing.assert_allclose(y[leg], base[leg])
    np.testing.assert_allclose(MODEL.joints(y)[0][KI["r_ankle"]], pts[KI["r_ankle"]], atol=1e-6)
    pts[[KI["l_hip"], KI["r_hip"], KI["l_shoulder"], KI["r_shoulder"]]] = np.nan
    assert state_from_keypoints(MODEL, pts, base) is None


def _upright_start(x):
    """The head-and-hands IK's body for ``x``: upright torso and straight legs under the same head."""
    j = MODEL.joints(x)[0]
    prior = MODEL.default_state(position=(x[0], x[1], None), yaw=x[3])
    return ik_candidates(MODEL, j[KI["head"]], j[KI["l_hand"]], j[KI["r_hand"]], prior=prior)[0]


def test_the_refinement_folds_an_upright_start_into_the_squat():
    """Exact silhouettes of two views, head and hands: from the upright IK body, six refinement calls
    with the feet's support known bring the squat's joints within 6 cm on average (2 dm at the start);
    without the support (feet planted at the upright fit's own ankles, under the floor) they stay over 10 cm."""
    from ambicap.refine import LocalRefiner
    from tests.test_likelihood import true_state
    from tests.test_limbs import ON, _frame

    x = POSES["squat"].copy()
    base = true_state()
    x[:2], x[3] = base[:2], base[3]
    obs, hyp = _frame(x)
    truth = MODEL.joints(x)[0]
    errors = {}
    for support in (MODEL.dimensions.ankle_height, None):
        refiner, y = LocalRefiner(MODEL, ON), _upright_start(x)
        for _ in range(6):
            y = refiner.refine(y, obs, [hyp], support)
        errors[support] = float(np.linalg.norm(MODEL.joints(y)[0] - truth, axis=1).mean())
    start = float(np.linalg.norm(MODEL.joints(_upright_start(x))[0] - truth, axis=1).mean())
    assert start > 0.15
    assert errors[MODEL.dimensions.ankle_height] < 0.06
    assert errors[None] > 0.10


def test_support_candidates_straighten_a_body_under_a_rising_head():
    """A crouched previous estimate and a head back at standing height: the IK keeps the crouch (feet in
    the air); the rising support candidates offer the upright body with its feet on the floor."""
    from ambicap.ik.floor import floor_candidates, support_height

    standing = MODEL.default_state()
    j = MODEL.joints(standing)[0]
    previous = POSES["crouch"]
    k = ik_candidates(MODEL, j[KI["head"]], j[KI["l_hand"]], j[KI["r_hand"]], previous=previous)
    assert support_height(MODEL, k[0])[0] > 0.2
    assert len(floor_candidates(MODEL, j[KI["head"]], j[KI["l_hand"]], j[KI["r_hand"]], k, previous)) == 0
    low = floor_candidates(MODEL, j[KI["head"]], j[KI["l_hand"]], j[KI["r_hand"]], k, previous, rising=True)
    errors = np.linalg.norm(MODEL.joints(low) - j[None], axis=2).mean(axis=1)
    assert errors.min() < 0.05
    assert abs(support_height(MODEL, low[int(np.argmin(errors))])[0]) < 0.03


def test_leg_starts_cover_the_same_thigh_directions_under_a_bent_torso():
    """The limb search's leg grid is about the torso's pitch: under a torso at 1.2 rad it still offers a
    thigh hanging vertically and one swung forward to within 20 degrees of the horizontal (the hip's
    flexion limit); a grid about the torso would reach 67 degrees below it."""
    from ambicap.refine.limbs import limb_dofs, limb_starts, thigh_elevation

    for pitch in (0.0, 1.2):
        x = MODEL.default_state()
        x[I["root_pitch"]] = pitch
        leg = next(limb for limb in limb_dofs(MODEL, ("legs",)) if limb.side == "l")
        rise = thigh_elevation(MODEL, limb_starts(MODEL, x, leg), "l")
        assert rise.min() < -1.45  # within 7 degrees of hanging straight down
        assert rise.max() > (-0.05 if pitch == 0.0 else -0.35)

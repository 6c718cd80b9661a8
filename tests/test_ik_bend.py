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

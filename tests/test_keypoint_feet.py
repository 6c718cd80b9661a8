"""Feet from the learned keypoints: the detected heels and toes fitted by a flat foot on the model's ankle.

Synthetic detections (:func:`ambicap.cues.keypoints2d.project_keypoints` of a known pose, the model's own
heel and toe points as the detector's), apart from the detector.
"""

from __future__ import annotations

import numpy as np

from ambicap.body import KEYPOINT_INDEX, BodyModel
from ambicap.cues.keypoints2d import project_keypoints
from ambicap.likelihood import Cloud, KeypointTerm, Observation
from ambicap.likelihood.keypoints import LR_SWAP_FEET, detection_arrays, foot_points, model_points
from ambicap.refine import LocalRefiner, RefineConfig
from tests.test_keypoints_cue import RIG3
from tests.test_likelihood import true_state

MODEL = BodyModel()
I = MODEL.dof_index


def _standing():
    return MODEL.default_state(position=(0.0, 0.0, None))


def _dets(x, feet=True, noise=1.0, seed=0):
    pose = MODEL.forward(x[None])
    f = foot_points(MODEL, pose)[0] if feet else None
    return project_keypoints(RIG3, pose.joints[0], noise_px=noise, rng=seed, feet=f)


def _empty_obs(dets):
    cues = {"keypoints2d": dets}
    sil = [np.zeros((c.height, c.width), np.float32) for c in RIG3]
    return Observation.from_silhouettes(RIG3, sil, 10, seed=0, cues=cues)


def test_foot_points_are_a_flat_foot_on_the_ankle():
    """Straight legs: the ends of the drawn foot segments; a bent knee: still flat, pointing the same way."""
    x = true_state()
    x[I["l_hip_twist"]], x[I["l_hip_flex"]], x[I["l_knee"]] = 0.4, 0.0, 0.0
    pose = MODEL.forward(x[None])
    rot, org = MODEL.segment_frames(pose)
    s = MODEL.segment_names.index("l_foot")
    heel, toe = org[0, s], org[0, s] + rot[0, s][:, 2] * MODEL.segments[s].length
    pts = foot_points(MODEL, pose)[0]
    if abs(rot[0, s][2, 2]) < 0.2:  # the drawn foot horizontal: the left shin vertical in this state
        assert np.allclose(pts[0], heel, atol=1e-9) and np.allclose(pts[1], toe, atol=1e-9)
    ankle = pose.joints[0, KEYPOINT_INDEX["l_ankle"]]
    bent = x.copy()
    bent[I["l_knee"]] = 0.9
    bpose = MODEL.forward(bent[None])
    bpts = foot_points(MODEL, bpose)[0]
    bankle = bpose.joints[0, KEYPOINT_INDEX["l_ankle"]]
    d = MODEL.dimensions
    assert np.allclose(bpts[:2, 2] - bankle[2], [-0.5 * d.ankle_height, -0.75 * d.ankle_height])
    assert np.allclose(bpts[:2, :2] - bankle[:2], pts[:2, :2] - ankle[:2], atol=1e-9)  # same heading
    assert np.isclose(np.linalg.norm(bpts[1, :2] - bpts[0, :2]), d.foot)
    assert model_points(MODEL, pose).shape == (1, 21, 3)


def test_the_feet_tell_the_twist_of_a_straight_leg():
    x = _standing()
    twists = np.linspace(-0.8, 0.8, 17)
    cloud = np.repeat(x[None], len(twists), 0)
    cloud[:, I["l_hip_twist"]] = twists
    ll = {}
    for feet in (True, False):
        obs = _empty_obs(_dets(x, feet, noise=0.0))
        ll[feet] = KeypointTerm(MODEL)(Cloud(MODEL, cloud), obs)
    assert abs(twists[np.argmax(ll[True])]) < 0.11
    assert np.ptp(ll[True]) > 2.0  # nats between the true twist and 0.8 rad off
    assert np.ptp(ll[False]) < 0.3 * np.ptp(ll[True])


def test_refinement_with_the_feet_turns_the_feet_the_right_way():
    x = _standing()  # straight legs: the knees and ankles do not see the twist
    start = x.copy()
    start[I["l_hip_twist"]] += 0.6
    start[I["r_hip_twist"]] -= 0.6
    truth_feet = foot_points(MODEL, MODEL.forward(x[None]))[0]
    err = {}
    for feet in (True, False):
        refined = LocalRefiner(MODEL, RefineConfig(max_nfev=10, limb_search=False)).refine(
            start, _empty_obs(_dets(x, feet)), []
        )
        err[feet] = np.linalg.norm(foot_points(MODEL, MODEL.forward(refined[None]))[0] - truth_feet, axis=1).max()
    assert err[True] < 0.03, err
    assert err[False] > 0.08, err


def test_a_swapped_detection_exchanges_its_feet_and_the_term_forgives_it():
    x = _standing()
    x[I["l_hip_twist"]], x[I["r_hip_twist"]] = 0.5, -0.1
    dets = _dets(x, noise=0.0)
    sw = dets[0].swapped()
    assert np.allclose(sw.feet_xy, dets[0].feet_xy[[2, 3, 0, 1]])
    assert np.allclose(sw.xy[KEYPOINT_INDEX["l_ankle"]], dets[0].xy[KEYPOINT_INDEX["r_ankle"]])
    present = np.ones(21, bool)
    xy, w, _, perm = detection_arrays(sw, 0.3, 0.05, present, 1.0)
    assert len(w) == 21 and np.array_equal(perm, LR_SWAP_FEET)
    assert np.allclose(xy[perm][17:], dets[0].feet_xy)
    term = KeypointTerm(MODEL, swap_penalty=3.0)
    cloud = Cloud(MODEL, x[None])
    one_swapped = term(cloud, _empty_obs([sw, *dets[1:]]))[0]
    assert one_swapped >= term(cloud, _empty_obs(dets))[0] - 3.0 - 1e-6
    # without feet the upper-body model (no legs) takes the 17 keypoints only
    upper = BodyModel(kind="upper")
    assert detection_arrays(dets[0], 0.3, 0.05, np.ones(17, bool), 1.0)[1].shape == (17,)
    assert KeypointTerm(upper)(Cloud(upper, upper.default_state()[None]), _empty_obs(dets)).shape == (1,)

"""Feet from the learned keypoints: heel and toe points, floor contacts.

Synthetic detections (:func:`ambicap.cues.keypoints2d.project_keypoints` of a known pose, the model's own
heel and toe points as the detector's), apart from the detector.
"""

from __future__ import annotations

import numpy as np

from ambicap.body import KEYPOINT_INDEX, BodyModel
from ambicap.cues.keypoints2d import project_keypoints
from ambicap.cues.keypoints3d import triangulate_keypoints
from ambicap.likelihood import Cloud, FloorTerm, KeypointTerm, Observation
from ambicap.likelihood.keypoints import foot_points, model_points
from ambicap.refine import LocalRefiner, RefineConfig
from tests.test_keypoints_cue import RIG3
from tests.test_likelihood import true_state

MODEL = BodyModel()
I = MODEL.dof_index
ANKLES = [KEYPOINT_INDEX["l_ankle"], KEYPOINT_INDEX["r_ankle"]]


def _standing():
    return MODEL.default_state(position=(0.0, 0.0, None))


def _dets(x, feet=True, noise=1.0, seed=0):
    pose = MODEL.forward(x[None])
    f = foot_points(MODEL, pose)[0] if feet else None
    return project_keypoints(RIG3, pose.joints[0], noise_px=noise, rng=seed, feet=f)


def _empty_obs(dets, contact=None):
    cues = {"keypoints2d": dets}
    if contact is not None:
        cues["feet_contact"] = contact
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


def test_contacts_from_the_triangulated_heels_and_toes():
    x = _standing()
    kp = triangulate_keypoints(RIG3, _dets(x))
    assert kp.feet is not None and kp.contacts().tolist() == [True, True]
    lifted = x.copy()
    lifted[I["l_hip_flex"]], lifted[I["l_knee"]] = 0.8, 1.2
    assert triangulate_keypoints(RIG3, _dets(lifted)).contacts().tolist() == [False, True]
    high = x.copy()
    high[2] += 0.4  # a floor 40 cm below the rig's Z = 0: no contact rather than a wrong floor
    assert not triangulate_keypoints(RIG3, _dets(high)).contacts().any()
    assert triangulate_keypoints(RIG3, _dets(x, feet=False)).contacts() is None


def test_the_floor_term_acts_only_on_contact_frames():
    x = _standing()
    cloud = np.repeat(x[None], 2, 0)
    cloud[1, 2] += 0.06  # both ankles 6 cm above their standing height
    term = FloorTerm(MODEL, contact_only=True)
    assert np.all(term(Cloud(MODEL, cloud), _empty_obs(_dets(x))) == 0.0)
    ll = term(Cloud(MODEL, cloud), _empty_obs(_dets(x), contact=np.array([True, False])))
    assert ll[0] == 0.0 and ll[1] < -2.0


def test_a_foot_flat_on_the_floor_holds_an_ankle_marked_too_high():
    """Every keypoint 5 cm above the truth in every camera (a body floating over the floor), the heel and toe
    flat on the floor: with the contact alone (the foot points out of the fit) the refined ankles stay
    clearly nearer their standing height than without it, where they follow the keypoints up."""
    x = _standing()
    pose = MODEL.forward(x[None])
    joints = pose.joints[0].copy()
    joints[:, 2] += 0.05
    dets = project_keypoints(RIG3, joints, noise_px=0.5, rng=1, feet=foot_points(MODEL, pose)[0])
    contact = triangulate_keypoints(RIG3, dets).contacts()
    assert contact.tolist() == [True, True]
    z = {}
    for use in (True, False):
        cfg = RefineConfig(max_nfev=10, limb_search=False, feet_contact=use, keypoint_feet_weight=0.0)
        refiner = LocalRefiner(MODEL, cfg)
        refined = refiner.refine(x, _empty_obs(dets, contact), [])
        z[use] = np.abs(MODEL.joints(refined)[0][ANKLES, 2] - pose.joints[0][ANKLES, 2]).max()
    assert z[False] > 0.04, z
    assert z[True] < z[False] - 0.01, z

"""The flip test (front/back twin) and the cameras-in-front prior of the facing (issues 9, 10)."""

from __future__ import annotations

import numpy as np
import pytest

from ambicap.body import KEYPOINTS, BodyModel
from ambicap.cameras import Camera, CameraRig
from ambicap.cues import Hypothesis
from ambicap.cues.facing import FacingParams, SideVote, face_scores, facing_from_faces, facing_from_rig
from ambicap.likelihood import FacingTerm
from ambicap.tracker import Tracker, TrackerConfig
from ambicap.tracker.flip import FlipParams, FlipTest, turned_twin

_SWAP = [KEYPOINTS.index(k.replace("l_", "#").replace("r_", "l_").replace("#", "r_")) for k in KEYPOINTS]


def _random_states(model: BodyModel, n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo, hi = model.lower, model.upper
    x = np.stack([model.default_state(position=(0.4, -0.3, None), yaw=0.0)] * n)
    x[:, 3] = rng.uniform(-np.pi, np.pi, n)
    x[:, 4:] = np.clip(x[:, 4:] + rng.normal(0.0, 0.5, (n, model.n_dof - 4)), lo[4:], hi[4:])
    return x


@pytest.mark.parametrize("kind", ["full", "upper"])
def test_the_twin_keeps_torso_and_upper_limbs_and_bends_its_joints_the_other_way(kind):
    model = BodyModel(kind=kind)
    x = _random_states(model, 8)
    x[:, 4] = np.clip(x[:, 4], -0.3, 0.3)  # leans whose negation stays within the limits
    joints, twin = model.joints(x), model.joints(turned_twin(model, x))[:, _SWAP]
    kept = [KEYPOINTS.index(k) for k in ("pelvis", "neck", "head", "l_shoulder", "r_shoulder", "l_elbow", "r_elbow")]
    if kind == "full":
        kept += [KEYPOINTS.index(k) for k in ("l_hip", "r_hip", "l_knee", "r_knee")]
    inside = np.all(turned_twin(model, x) == _unclipped_twin(model, x), axis=1)
    assert inside.sum() >= 3  # the check below is of exact twins, not of clipped ones
    np.testing.assert_allclose(twin[inside][:, kept], joints[inside][:, kept], atol=1e-9)
    # Each elbow bends as much as the estimate's (the way an elbow bends, which is the estimate's forearm
    # mirrored front to back in the world).
    k = {n: KEYPOINTS.index(n) for n in ("l_shoulder", "l_elbow", "l_wrist")}
    for j, t in zip(joints[inside], twin[inside]):
        up_j, fo_j = j[k["l_elbow"]] - j[k["l_shoulder"]], j[k["l_wrist"]] - j[k["l_elbow"]]
        up_t, fo_t = t[k["l_elbow"]] - t[k["l_shoulder"]], t[k["l_wrist"]] - t[k["l_elbow"]]
        assert np.dot(up_j, fo_j) / np.linalg.norm(fo_j) == pytest.approx(np.dot(up_t, fo_t) / np.linalg.norm(fo_t))
    np.testing.assert_allclose(turned_twin(model, turned_twin(model, x[inside])), x[inside], atol=1e-9)


def _unclipped_twin(model: BodyModel, x: np.ndarray) -> np.ndarray:
    lo, hi = model.lower.copy(), model.upper.copy()
    model.lower[4:], model.upper[4:] = -np.inf, np.inf
    try:
        return turned_twin(model, x)
    finally:
        model.lower[:], model.upper[:] = lo, hi


def test_the_test_flips_on_consistent_evidence_only():
    model = BodyModel()
    test = FlipTest(model, FlipParams(decay=0.8, threshold=4.0, max_evidence=3.0, refractory=5))
    assert not any(test.update(e) for e in [10.0, -10.0, 10.0, -10.0, 10.0, -10.0])  # one odd frame decides nothing
    test.reset()
    test.reset()
    flips = [test.update(1.2) for _ in range(5)]
    assert flips == [False, False, False, False, True]  # 1.2, 2.16, 2.93, 3.54, 4.03 > 4
    assert not any(test.update(2.0) for _ in range(5))  # refractory
    test.reset()
    assert not any(test.update(-1.0) for _ in range(50)) and test.total == 0.0


def test_cameras_in_front_give_a_facing_and_a_ring_gives_none():
    front = [
        Camera.look_at(f"c{i}", (3 * np.cos(a), 3 * np.sin(a), 1.5), (0, 0, 1), size=(64, 48))
        for i, a in enumerate(np.radians([-25.0, 25.0]))
    ]
    d, c = facing_from_rig(CameraRig(front), np.zeros(3))
    np.testing.assert_allclose(d, [1.0, 0.0, 0.0], atol=1e-9)
    assert c == pytest.approx(0.1 * np.cos(np.radians(25)) ** 2)
    ring = [
        Camera.look_at(f"c{i}", (3 * np.cos(a), 3 * np.sin(a), 1.5), (0, 0, 1), size=(64, 48))
        for i, a in enumerate(np.radians([0.0, 120.0, 240.0]))
    ]
    assert facing_from_rig(CameraRig(ring), np.zeros(3))[1] < 1e-6


@pytest.mark.parametrize("flip", [True, False])
def test_a_tracker_facing_one_way_turns_round_when_the_cue_turns(flip):
    # No silhouette tells front from back here: only the facing cue does, and a cloud gathered on one
    # facing does not reach the other by diffusion; the flip test moves it over.
    rig = CameraRig([Camera.look_at("c", (3.0, 0.0, 1.5), (0.0, 0.0, 1.0), fov=np.radians(60), size=(64, 48))])
    tracker = Tracker(rig, 30.0, TrackerConfig(particles=50, refine=False, flip=flip, facing_prior_frames=0))
    term = FacingTerm(tracker.model)
    hyp = [Hypothesis(np.array([0.0, 0.0, 1.6]), None, None, 0.0)]
    empty = [np.zeros((48, 64), np.float32)]
    first = np.array([0.0, 1.0, 0.0])
    for _ in range(10):
        tracker.step(empty, hyp, (first, 0.2))
    flips, fronts = 0, []
    for _ in range(10):
        step = tracker.step(empty, hyp, (-first, 0.2))
        flips += step.flipped
        fronts.append(float(term.front(tracker.likelihood.prepare(step.state[None]))[0] @ -first))
    if flip:
        assert flips == 1 and min(fronts[-3:]) > 0.3
    else:
        assert flips == 0 and max(fronts) < 0.0


def test_without_a_cue_the_side_vote_follows_the_body():
    # The body faces +x, so its left is +y; the labelled "left" hand is on -y: labels exchanged.
    hyp = Hypothesis(np.array([0.0, 0.0, 1.6]), np.array([0.3, -0.25, 1.0]), np.array([0.3, 0.25, 1.0]), 0.0)
    vote = SideVote(FacingParams())
    assert not any(vote.update(hyp, None, 0.0) for _ in range(100))  # no facing: the coin toss stays
    vote.body_facing = np.array([1.0, 0.0, 0.0])
    swaps = []
    for _ in range(100):
        swaps.append(vote.update(hyp, None, 0.0))
        if swaps[-1]:  # as the cue front end does: the tracks and the frame's labels are exchanged
            hyp.l_hand, hyp.r_hand = hyp.r_hand, hyp.l_hand
    assert sum(swaps) == 1 and swaps.index(True) > 3  # one decision, on several frames of evidence
    hyp.l_hand, hyp.r_hand = hyp.r_hand, hyp.l_hand
    vote.reset()
    cue = np.array([-1.0, 0.0, 0.0])  # a confident cue outvotes the body
    assert not any(vote.update(hyp, cue, 0.2) for _ in range(100))


def test_no_face_is_told_when_the_hair_is_skin_coloured():
    # Two cameras; the one on +x sees a face with dark eyes and mouth (its lower part mostly not skin),
    # the one on +y skin-coloured hair all over: only the crown test keeps the "face" from the hair.
    import cv2

    size = (320, 240)
    rig = CameraRig(
        [
            Camera.look_at("front", (3.0, 0.0, 1.2), (0.0, 0.0, 1.0), size=size),
            Camera.look_at("side", (0.0, 3.0, 1.2), (0.0, 0.0, 1.0), size=size),
        ]
    )
    head = np.array([0.0, 0.0, 1.6])
    masks = []
    for cam in rig:
        m = np.zeros(size[::-1], np.uint8)
        uv, z = cam.project(head[None], return_depth=True)
        r = int(round(0.09 * cam.K[0, 0] / z[0]))
        cv2.circle(m, (int(round(uv[0, 0])), int(round(uv[0, 1]))), r, 255, -1)
        masks.append((m, int(round(uv[0, 1])), r))
    face = masks[0][0].copy()
    face[masks[0][1] - masks[0][2] // 3 :] = 0  # below the forehead: eyes, shading, mouth
    hair = masks[1][0]
    assert face_scores(rig, head, [face, hair]) == [None, None]
    loose = face_scores(rig, head, [face, hair], crown_max=None)
    d, _ = facing_from_faces(rig, head, loose)
    assert d is not None and d @ np.array([0.0, 1.0, 0.0]) > 0.5  # without the test: the hair is the "face"
    # Dark hair seen from the back camera, the neck's skin below it: the face is told.
    back = hair.copy()
    back[: masks[1][1] + masks[1][2] // 2] = 0
    full = masks[0][0]
    d, _ = facing_from_faces(rig, head, face_scores(rig, head, [full, back]))
    assert d is not None and d @ np.array([1.0, 0.0, 0.0]) > 0.5


def test_a_margin_makes_the_facing_term_start_before_ninety_degrees():
    model = BodyModel()
    rig = CameraRig([Camera.look_at("c", (3.0, 0.0, 1.5), (0.0, 0.0, 1.0), fov=np.radians(60), size=(64, 48))])
    states = np.stack([model.default_state(yaw=np.radians(a)) for a in (0.0, 50.0, 75.0, 180.0)])
    term = FacingTerm(model, weight=2.0)

    def ll(cue):
        from ambicap.likelihood import Observation

        return term.log_likelihood(
            states, Observation.from_silhouettes(rig, [np.zeros((48, 64), np.float32)], cues={"facing": cue})
        )

    front = np.array([1.0, 0.0, 0.0])
    plain, margin = ll((front, 0.2)), ll((front, 0.2, 0.5))
    np.testing.assert_allclose(plain[:3], 0.0, atol=1e-12)
    assert margin[0] == 0.0 and margin[1] == 0.0 and margin[2] < -0.3  # cos 75 deg = 0.26 < 0.5
    np.testing.assert_allclose([plain[3], margin[3]], [-2.0, -2.0], atol=1e-9)

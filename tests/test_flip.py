"""The flip test (front/back twin) and the cameras-in-front prior of the facing (issues 9, 10)."""

from __future__ import annotations

import numpy as np
import pytest

from ambicap.body import KEYPOINTS, BodyModel
from ambicap.cameras import Camera, CameraRig
from ambicap.cues import Hypothesis
from ambicap.cues.facing import FacingParams, SideVote, facing_from_rig
from ambicap.likelihood import FacingTerm
from ambicap.tracker import Tracker, TrackerConfig
from ambicap.tracker.flip import FlipParams, FlipTest, reflected_twin

_SWAP = [KEYPOINTS.index(k.replace("l_", "#").replace("r_", "l_").replace("#", "r_")) for k in KEYPOINTS]


def _random_states(model: BodyModel, n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo, hi = model.lower, model.upper
    x = np.stack([model.default_state(position=(0.4, -0.3, None), yaw=0.0)] * n)
    x[:, 3] = rng.uniform(-np.pi, np.pi, n)
    x[:, 4:] = np.clip(x[:, 4:] + rng.normal(0.0, 0.5, (n, model.n_dof - 4)), lo[4:], hi[4:])
    return x


@pytest.mark.parametrize("kind", ["full", "upper"])
def test_the_twin_is_the_body_reflected_front_to_back(kind):
    model = BodyModel(kind=kind)
    x = _random_states(model, 6)
    joints, twin = model.joints(x), model.joints(reflected_twin(model, x))
    for j, t, s in zip(joints, twin, x):
        front = np.array([np.cos(s[3]), np.sin(s[3]), 0.0])
        mirrored = j - 2.0 * ((j - j[KEYPOINTS.index("head")]) @ front)[:, None] * front[None]
        np.testing.assert_allclose(t, mirrored[_SWAP], atol=1e-9)
    np.testing.assert_allclose(model.joints(reflected_twin(model, reflected_twin(model, x))), joints, atol=1e-9)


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

"""A lone hand (a hypothesis with one hand) and a first frame with two hands: the label is not trusted."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from ambicap.body import KEYPOINT_INDEX, BodyModel
from ambicap.cues.facing import facing_from_rig
from ambicap.likelihood import Cloud, Observation
from ambicap.likelihood.parts import PartsTerm
from ambicap.tracker import Tracker, TrackerConfig
from tests.test_likelihood import RIG

MODEL = BodyModel()
L, R, H = KEYPOINT_INDEX["l_hand"], KEYPOINT_INDEX["r_hand"], KEYPOINT_INDEX["head"]


def _hyp(head=None, l_hand=None, r_hand=None):
    return SimpleNamespace(head=head, l_hand=l_hand, r_hand=r_hand, score=0.0)


def _state(yaw=0.0):
    x = MODEL.default_state(position=(0.0, 0.0, None), yaw=yaw)
    i = MODEL.dof_index["r_shoulder_flex"]
    x[i] = 1.2  # right arm raised forward: the two hands are far apart
    return x


def _obs(hyps):
    sil = [np.zeros((c.height, c.width), np.float32) for c in RIG]
    return Observation.from_silhouettes(RIG, sil, n_foreground=10, seed=0, cues={"parts": hyps})


def test_lone_hand_scores_against_either_model_hand():
    x = _state()
    j = MODEL.joints(x)[0]
    cloud = Cloud(MODEL, x[None])
    wrong = _obs([_hyp(j[H], l_hand=j[R])])  # the body's right hand, labelled left
    right = _obs([_hyp(j[H], r_hand=j[R])])
    either = PartsTerm(MODEL)
    labelled = PartsTerm(MODEL, either_label=False)
    assert abs(either(cloud, wrong)[0] - either(cloud, right)[0]) < 1e-9
    assert either(cloud, wrong)[0] > -0.1
    assert labelled(cloud, wrong)[0] < either(cloud, wrong)[0] - 2.0  # the labelled rule calls it an outlier


def test_hand_pair_scored_by_its_better_assignment():
    x = _state()
    j = MODEL.joints(x)[0]
    cloud = Cloud(MODEL, x[None])
    term, labelled = PartsTerm(MODEL), PartsTerm(MODEL, either_label=False)
    good = term(cloud, _obs([_hyp(j[H], j[L], j[R])]))[0]
    swapped = term(cloud, _obs([_hyp(j[H], j[R], j[L])]))[0]
    assert abs(good - swapped) < 1e-9 and good > -0.1
    assert labelled(cloud, _obs([_hyp(j[H], j[R], j[L])]))[0] < good - 4.0
    # one hand off by 0.3 m still costs (the label is dropped, not the position)
    off = term(cloud, _obs([_hyp(j[H], j[L] + [0.3, 0, 0], j[R])]))[0]
    assert off < good - 2.0


def test_lone_hand_candidates_on_either_arm():
    tr = Tracker(RIG, 25.0, TrackerConfig(particles=20, refine=False, floor=False))
    x = _state()
    tr.previous = x
    j = MODEL.joints(x)[0]
    cand = tr.candidates([_hyp(j[H], l_hand=j[R])])  # the right hand, labelled left
    hands = MODEL.forward(cand).joints
    assert np.min(np.linalg.norm(hands[:, R] - j[R], axis=1)) < 0.03  # solved on the right arm
    assert np.min(np.linalg.norm(hands[:, L] - j[R], axis=1)) < 0.3  # and on the left, as labelled


def test_first_frame_two_hands_offer_the_body_facing_the_cameras():
    # One true hand (the right, hanging) and one false "hand" 0.4 m in front of it: the hand line runs
    # front to back, so the yaws it gives (either labelling) are 90 degrees off the body's.
    front, _ = facing_from_rig(RIG, np.zeros(3))
    facing_yaw = float(np.arctan2(front[1], front[0]))
    x = MODEL.default_state(position=(0.0, 0.0, None), yaw=facing_yaw)
    j = MODEL.joints(x)[0]
    false = j[R] + 0.4 * np.array([front[0], front[1], 0.0])
    hyps = [_hyp(j[H], j[R], false), _hyp(j[H], false, j[R])]

    with_prior = Tracker(RIG, 25.0, TrackerConfig(particles=20, refine=False, floor=False))
    without = Tracker(RIG, 25.0, TrackerConfig(particles=20, refine=False, floor=False, facing_prior_frames=0))
    c_with, c_without = with_prior.candidates(hyps), without.candidates(hyps)
    assert len(c_with) > len(c_without)  # the facing yaw's bodies come on top of the hand line's
    extra = [y for y in c_with[:, 3] if np.all(np.abs((c_without[:, 3] - y + np.pi) % (2 * np.pi) - np.pi) > 0.1)]
    assert extra and min(abs((y - facing_yaw + np.pi) % (2 * np.pi) - np.pi) for y in extra) <= 1.0 + 1e-9

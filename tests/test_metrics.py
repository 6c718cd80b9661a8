"""Pose metrics of issue 9: torso yaw against the truth, backwards frames, exchanged hands."""

import numpy as np
import pytest

from ambicap.body import KEYPOINT_INDEX, BodyModel
from ambicap.eval import backwards_fraction, exchanged_fraction, hands_exchanged, torso_yaw, torso_yaw_error

MODEL = BodyModel()


def posed(yaw):
    x = MODEL.default_state()
    x[MODEL.dof_index["root_yaw"]] = yaw
    return MODEL.joints(x)[0]


def swap_hands(j):
    out = j.copy()
    out[[KEYPOINT_INDEX["l_hand"], KEYPOINT_INDEX["r_hand"]]] = j[[KEYPOINT_INDEX["r_hand"], KEYPOINT_INDEX["l_hand"]]]
    return out


def test_torso_yaw_follows_the_root_yaw():
    base = torso_yaw(posed(0.0))
    for yaw in (0.3, -1.2, 2.5):
        assert torso_yaw_error(posed(yaw), posed(0.0)) == pytest.approx(abs(yaw), abs=1e-6)
        d = (torso_yaw(posed(yaw)) - base + np.pi) % (2 * np.pi) - np.pi
        assert d == pytest.approx(yaw, abs=1e-6)
    assert torso_yaw_error(posed(3.0), posed(-3.0)) == pytest.approx(2 * np.pi - 6.0, abs=1e-6)


def test_backwards_fraction_counts_frames_more_than_90_degrees_off():
    truth = np.stack([posed(0.0)] * 4)
    est = np.stack([posed(0.2), posed(np.pi), posed(-1.8), posed(1.5)])
    assert backwards_fraction(est, truth) == pytest.approx(0.5)
    est[1] = np.nan  # a frame without an estimate does not count
    assert backwards_fraction(est, truth) == pytest.approx(1 / 3)
    assert np.isnan(backwards_fraction(np.full_like(est, np.nan), truth))


def test_hands_exchanged_needs_both_hands_past_the_margin():
    truth = posed(0.0)
    assert not hands_exchanged(truth, truth)
    assert hands_exchanged(swap_hands(truth), truth)
    one = truth.copy()
    one[KEYPOINT_INDEX["l_hand"]] = truth[KEYPOINT_INDEX["r_hand"]]  # both estimated hands on the true right one
    assert not hands_exchanged(one, truth)
    gap = np.linalg.norm(truth[KEYPOINT_INDEX["l_hand"]] - truth[KEYPOINT_INDEX["r_hand"]])
    assert not hands_exchanged(swap_hands(truth), truth, margin_m=gap + 0.01)
    frames = np.stack([truth, swap_hands(truth), swap_hands(truth), np.full_like(truth, np.nan)])
    assert exchanged_fraction(frames, np.stack([truth] * 4)) == pytest.approx(2 / 3)

"""The parts term scores the hands as labelled (a lone hand, a pair), and ``eval_accuracy``'s ``--cue-set``."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from ambicap.body import KEYPOINT_INDEX, BodyModel
from ambicap.likelihood import Cloud, Observation
from ambicap.likelihood.parts import PartsTerm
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


def test_a_lone_hand_with_the_wrong_label_is_an_outlier():
    x = _state()
    j = MODEL.joints(x)[0]
    cloud = Cloud(MODEL, x[None])
    term = PartsTerm(MODEL)
    right = term(cloud, _obs([_hyp(j[H], r_hand=j[R])]))[0]
    wrong = term(cloud, _obs([_hyp(j[H], l_hand=j[R])]))[0]  # the body's right hand, labelled left
    assert right > -0.1
    assert wrong < right - 2.0


def test_a_hand_pair_is_scored_as_labelled():
    x = _state()
    j = MODEL.joints(x)[0]
    cloud = Cloud(MODEL, x[None])
    term = PartsTerm(MODEL)
    good = term(cloud, _obs([_hyp(j[H], j[L], j[R])]))[0]
    assert good > -0.1
    assert term(cloud, _obs([_hyp(j[H], j[R], j[L])]))[0] < good - 4.0  # both hands exchanged
    # one hand off by 0.3 m still costs (the label is dropped, not the position)
    off = term(cloud, _obs([_hyp(j[H], j[L] + [0.3, 0, 0], j[R])]))[0]
    assert off < good - 2.0


def test_eval_accuracy_cue_set():
    import pytest

    from benchmarks.eval_accuracy import cue_config

    cfg = cue_config({"apex.enabled": False, "skin_threshold": 0.6})
    assert not cfg.apex.enabled and cfg.skin_threshold == 0.6
    with pytest.raises(SystemExit, match="no field 'apex.nope'"):
        cue_config({"apex.nope": 1})

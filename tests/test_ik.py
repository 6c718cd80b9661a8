"""Tests of the analytic inverse kinematics (head and hands -> body configurations)."""

from __future__ import annotations

import numpy as np
import pytest

from ambicap.body import KEYPOINT_INDEX as KI
from ambicap.body import BodyModel
from ambicap.ik import arm_chain_lengths, ik_candidates, swivel_of, two_link_arm

MODEL = BodyModel()


def plausible_states(model, n, rng, lean=0.0):
    xs = np.tile(model.default_state(), (n, 1))
    xs[:, 0:2] = rng.uniform(-2, 2, (n, 2))
    xs[:, 3] = rng.uniform(-np.pi, np.pi, n)
    xs[:, 4:6] = rng.uniform(-lean, lean, (n, 2))
    for s in "lr":
        i = model.dof_index[f"{s}_shoulder_abd"]
        xs[:, i : i + 4] = rng.uniform([-0.2, -0.5, -0.8, 0.0], [1.5, 2.0, 0.8, 2.2], (n, 4))
    return xs


def _targets(model, x):
    j = model.forward(x).joints[0]
    return j[KI["head"]], j[KI["l_hand"]], j[KI["r_hand"]]


def _hand_errors(model, cands, lh, rh):
    j = model.forward(cands).joints
    return np.maximum(np.linalg.norm(j[:, KI["l_hand"]] - lh, axis=1), np.linalg.norm(j[:, KI["r_hand"]] - rh, axis=1))


@pytest.mark.parametrize("kind", ["full", "upper"])
def test_best_candidate_reaches_hands_upright(kind):
    model = BodyModel(kind=kind)
    rng = np.random.default_rng(0)
    best = []
    for x in plausible_states(model, 150, rng):
        head, lh, rh = _targets(model, x)
        cands = ik_candidates(model, head, lh, rh)
        assert cands.shape[1] == model.n_dof and len(cands) >= 5
        assert model.within_limits(cands).all()
        np.testing.assert_allclose(
            model.forward(cands).joints[:, KI["head"]], np.broadcast_to(head, (len(cands), 3)), atol=1e-9
        )
        best.append(_hand_errors(model, cands, lh, rh).min())
    best = np.array(best)
    # Measured: median 0, max about 1 cm (a yaw offset grid of 0.2 rad).
    assert np.median(best) < 1e-3
    assert best.max() < 0.03, np.sort(best)[-5:]


def test_best_candidate_reaches_hands_leaning():
    rng = np.random.default_rng(1)
    best = []
    for x in plausible_states(MODEL, 150, rng, lean=0.15):
        head, lh, rh = _targets(MODEL, x)
        best.append(_hand_errors(MODEL, ik_candidates(MODEL, head, lh, rh), lh, rh).min())
    # The IK assumes an upright torso; measured 99th percentile ~2 cm.
    assert np.quantile(best, 0.9) < 0.01
    assert np.quantile(best, 0.95) < 0.03


def test_pose_sequence_with_previous_estimate():
    rng = np.random.default_rng(2)
    keys = plausible_states(MODEL, 5, rng, lean=0.1)
    keys[:, 0:2] = np.linspace([0, 0], [1.0, 0.5], 5)
    keys[:, 3] = np.linspace(0, 1.2, 5)
    t = np.linspace(0, 4, 60)
    seq = np.stack([np.interp(t, np.arange(5), keys[:, d]) for d in range(MODEL.n_dof)], 1)
    errs, elbow = [], []
    for k in range(1, len(seq)):
        head, lh, rh = _targets(MODEL, seq[k])
        cands = ik_candidates(MODEL, head, lh, rh, previous=seq[k - 1], rng=k)
        assert MODEL.within_limits(cands).all()
        e = _hand_errors(MODEL, cands, lh, rh)
        errs.append(e.min())
        j = MODEL.forward(cands).joints
        jt = MODEL.forward(seq[k]).joints[0]
        elbow.append(np.linalg.norm(j[:, KI["l_elbow"]] - jt[KI["l_elbow"]], axis=1).min())
    # With the previous lean and swivel the truth is nearly among the candidates.
    assert max(errs) < 0.02
    assert np.median(elbow) < 0.05


def test_unreachable_hand_points_the_arm_at_it():
    x = MODEL.default_state()
    head, lh, rh = _targets(MODEL, x)
    far = head + np.array([0.2, 1.8, -0.3])  # 1.8 m to the subject's left
    cands = ik_candidates(MODEL, head, far, rh)
    j = MODEL.forward(cands).joints
    for c in range(len(cands)):
        assert cands[c, MODEL.dof_index["l_elbow"]] == pytest.approx(0.0, abs=1e-9)
        arm = j[c, KI["l_hand"]] - j[c, KI["l_shoulder"]]
        want = far - j[c, KI["l_shoulder"]]
        cos = arm @ want / np.linalg.norm(arm) / np.linalg.norm(want)
        if c == 0:
            assert cos > np.cos(np.radians(1.0))
        assert np.linalg.norm(arm) == pytest.approx(sum(arm_chain_lengths(MODEL)), abs=1e-6)


def test_missing_hand_keeps_previous_arm():
    rng = np.random.default_rng(4)
    prev = plausible_states(MODEL, 1, rng)[0]
    x = prev.copy()
    x[MODEL.dof_index["r_elbow"]] += 0.3
    head, lh, rh = _targets(MODEL, x)
    cands = ik_candidates(MODEL, head, None, rh, previous=prev)
    il = MODEL.dof_index["l_shoulder_abd"]
    np.testing.assert_allclose(cands[:, il : il + 4], np.broadcast_to(prev[il : il + 4], (len(cands), 4)))
    np.testing.assert_allclose(cands[:, 14:], np.broadcast_to(prev[14:], (len(cands), 8)))
    assert _hand_errors(MODEL, cands[:1], _targets(MODEL, cands[0])[1], rh)[0] < 0.01
    # Without a previous estimate, the missing arm and the legs come from the prior.
    prior = MODEL.default_state()
    cands = ik_candidates(MODEL, head, None, rh)
    np.testing.assert_allclose(cands[:, il : il + 4], np.broadcast_to(prior[il : il + 4], (len(cands), 4)))


def test_head_only_samples_yaws():
    head = np.array([0.5, 0.2, 1.6])
    cands = ik_candidates(MODEL, head, n_yaw=8, n_swivel=3)
    assert len(np.unique(np.round(cands[:, 3], 6))) == 8
    assert MODEL.within_limits(cands).all()
    assert cands[0, 2] == pytest.approx(1.6 - MODEL.dimensions.torso - MODEL.dimensions.neck_to_head)


def test_two_link_arm_round_trip():
    rng = np.random.default_rng(6)
    xs = plausible_states(MODEL, 300, rng, lean=0.2)
    pose = MODEL.forward(xs)
    for side in "lr":
        sw = np.array([swivel_of(MODEL, x, side) for x in xs])
        i0 = MODEL.dof_index[f"{side}_shoulder_abd"]
        ang = two_link_arm(
            MODEL,
            side,
            pose.rotations[:, 0],
            pose.joints[:, KI[f"{side}_shoulder"]],
            pose.joints[:, KI[f"{side}_hand"]],
            sw,
            xs[:, i0 + 2],
        )
        y = xs.copy()
        y[:, i0 : i0 + 4] = ang
        j = MODEL.forward(y).joints
        for kp in ("elbow", "hand"):
            err = np.linalg.norm(j[:, KI[f"{side}_{kp}"]] - pose.joints[:, KI[f"{side}_{kp}"]], axis=1)
            # Exact except where the other Euler branch hits a limit (rare).
            assert np.quantile(err, 0.95) < 1e-6, (side, kp)
            assert np.median(err) < 1e-9

"""The per-limb search after the local fit (ambicap.refine.limbs) on exact ray-cast silhouettes."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from ambicap.body import KEYPOINT_INDEX, BodyModel
from ambicap.eval import Part3D
from ambicap.likelihood import Observation
from ambicap.refine import LocalRefiner, RefineConfig
from ambicap.refine.limbs import (
    PartCost,
    _raised,
    limb_costs,
    limb_dofs,
    limb_starts,
    multi_start_lm,
    segment_distances,
    thigh_elevation,
    torso_starts,
)
from tests.test_likelihood import RIG, exact_silhouette, true_state

MODEL = BodyModel()
I = MODEL.dof_index
#: Both searches on (they are off by default, for their time).
ON = RefineConfig(limb_search=True, torso_search=True)
OFF = RefineConfig(limb_search=False, torso_search=False)
LEG = ("hip_abd", "hip_flex", "hip_twist", "knee")


def _lifted():
    """The test pose with the right leg lifted forward, knee bent (a leg off the other leg's silhouette)."""
    x = true_state()
    x[I["r_hip_flex"]], x[I["r_knee"]], x[I["r_hip_abd"]] = 1.2, 1.5, 0.2
    return x


def _frame(x):
    sil = [exact_silhouette(MODEL, x, c) for c in RIG]
    joints = MODEL.joints(x)[0]
    hyp = Part3D(*(joints[KEYPOINT_INDEX[p]] for p in ("head", "l_hand", "r_hand")), score=0.0)
    return Observation.from_silhouettes(RIG, sil, n_foreground=300, seed=1), hyp


@pytest.fixture(scope="module")
def lifted():
    x = _lifted()
    return (x, *_frame(x))


def _context(refiner, x, obs, hyp):
    return refiner._cameras(obs), obs, refiner._targets(x, [hyp]), refiner._keypoints(x, obs)


def _joint_error(state, truth, names):
    k = [KEYPOINT_INDEX[n] for n in names]
    return float(np.linalg.norm(MODEL.joints(state)[0][k] - MODEL.joints(truth)[0][k], axis=1).max())


def test_part_cost_differences_are_the_full_cost_differences(lifted):
    x, obs, hyp = lifted
    ref = LocalRefiner(MODEL, RefineConfig(limb_parts=("legs", "arms")))
    ctx = _context(ref, x, obs, hyp)
    rng = np.random.default_rng(0)
    for limb in ref.geometry.limbs:
        part = PartCost(ref, x, ctx, ref.geometry.limbs)
        states = np.repeat(x[None], 6, axis=0)
        states[1:, limb.dofs] += rng.normal(0.0, 0.4, (5, 4))
        states = MODEL.clip(states)
        full = ref.cost(states, ctx)
        mine = part.cost(states)
        # Equal up to the coverage's depth scale (the base state's median depth).
        np.testing.assert_allclose(mine - mine[0], full - full[0], rtol=0.03, atol=1e-3 * full[0])


def test_a_leg_on_the_other_legs_silhouette_is_found(lifted):
    """The fit from the lifted leg hanging straight stays in its basin; the limb search finds the leg."""
    x, obs, hyp = lifted
    start = x.copy()
    start[[I[f"r_{d}"] for d in LEG]] = (0.0, 0.0, 0.0, 0.1)
    leg = ("r_knee", "r_ankle")
    with_search = LocalRefiner(MODEL, ON).refine(start, obs, [hyp])
    without = LocalRefiner(MODEL, RefineConfig(limb_search=False, torso_search=True)).refine(start, obs, [hyp])
    assert _joint_error(without, x, leg) > 0.3
    # Two views leave the thigh's abduction and twist loosely fixed: within 10 cm, and more steps do better.
    assert _joint_error(with_search, x, leg) < 0.1
    longer = LocalRefiner(MODEL, replace(ON, limb_steps=6)).refine(start, obs, [hyp])
    assert _joint_error(longer, x, leg) < 0.05
    assert MODEL.within_limits(with_search[None])[0]


def test_a_fit_that_is_right_is_left_alone():
    """At the truth no start is clearly cheaper: the search changes nothing."""
    x = true_state()
    obs, hyp = _frame(x)
    on = LocalRefiner(MODEL, ON).refine(x, obs, [hyp])
    off = LocalRefiner(MODEL, OFF).refine(x, obs, [hyp])
    np.testing.assert_allclose(on, off, atol=1e-9)


def test_multi_start_lm_lowers_each_starts_cost(lifted):
    x, obs, hyp = lifted
    ref = LocalRefiner(MODEL)
    ctx = _context(ref, x, obs, hyp)
    part = PartCost(ref, x, ctx, ref.geometry.limbs)
    right = ref.geometry.limbs[1]
    starts = limb_starts(MODEL, x, right)[[0, 7, 20]]
    dofs = np.repeat(right.dofs[None], len(starts), axis=0)
    out, cost = multi_start_lm(part, starts, dofs, steps=4)
    np.testing.assert_allclose(part.cost(out), cost, rtol=1e-9)
    assert np.all(cost <= part.cost(starts) + 1e-12)
    assert np.all(cost < part.cost(starts)) or np.any(cost < 0.9 * part.cost(starts))
    others = np.setdiff1d(np.arange(MODEL.n_dof), right.dofs)
    np.testing.assert_array_equal(out[:, others], starts[:, others])
    assert MODEL.within_limits(out).all()


def test_arm_starts_keep_the_hand():
    x = true_state()
    for limb in limb_dofs(MODEL, ("arms",)):
        starts = limb_starts(MODEL, x, limb)
        hand = KEYPOINT_INDEX[f"{limb.side}_hand"]
        d = np.linalg.norm(MODEL.joints(starts)[:, hand] - MODEL.joints(x)[0, hand], axis=1)
        assert np.median(d) < 1e-6
        # ... with the elbow swung round the shoulder-hand axis.
        elbow = MODEL.joints(starts)[:, KEYPOINT_INDEX[f"{limb.side}_elbow"]]
        assert np.ptp(elbow, axis=0).max() > 0.05


def test_upper_model_has_no_legs_to_search():
    upper = BodyModel(kind="upper")
    assert [limb.kind for limb in limb_dofs(upper, ("legs", "arms"))] == ["arms", "arms"]


def test_limb_options_are_checked():
    with pytest.raises(ValueError, match="limb_parts"):
        RefineConfig(limb_parts=("tail",))
    with pytest.raises(ValueError, match="limb_refine"):
        RefineConfig(limb_refine=0)
    with pytest.raises(ValueError, match="search_trigger"):
        RefineConfig(search_trigger=-1.0)
    with pytest.raises(ValueError, match="limb_every"):
        RefineConfig(limb_every=0)


def test_torso_starts_keep_the_head_and_the_thighs():
    """(The hands too where the moved shoulders still reach them: the arms are re-solved within their limits.)"""
    x = true_state()
    starts = torso_starts(MODEL, x, (-0.4, 0.4, 0.8))
    j0, js = MODEL.joints(x)[0], MODEL.joints(starts)
    head = KEYPOINT_INDEX["head"]
    np.testing.assert_allclose(js[:, head], np.repeat(j0[None, head], 3, 0), atol=1e-6)
    for side in "lr":
        hip, knee = KEYPOINT_INDEX[f"{side}_hip"], KEYPOINT_INDEX[f"{side}_knee"]
        np.testing.assert_allclose(js[:, knee] - js[:, hip], np.repeat((j0[knee] - j0[hip])[None], 3, 0), atol=1e-6)
    np.testing.assert_allclose(starts[:, 4] - x[4], (-0.4, 0.4, 0.8))


def test_a_torso_bent_over_is_found_from_upright():
    """A subject bent forward with the fit upright under the same head: the torso stage finds the bend."""
    x = true_state()
    x[I["root_pitch"]] = 1.0
    x[[I["l_hip_flex"], I["r_hip_flex"]]] = (1.0, 1.0)  # legs vertical under a bent torso
    obs, hyp = _frame(x)
    start = torso_starts(MODEL, x, (-0.7,))[0]
    names = ("pelvis", "l_hip", "r_hip", "l_knee", "r_knee")
    on = LocalRefiner(MODEL, ON).refine(start, obs, [hyp])
    off = LocalRefiner(MODEL, replace(ON, torso_search=False)).refine(start, obs, [hyp])
    assert _joint_error(off, x, names) > 0.3
    # Two views and three LM steps: the bend mostly recovered (pitch 0.4 -> 0.8 of 1.0, error halved).
    assert _joint_error(on, x, names) < 0.5 * _joint_error(off, x, names)
    assert abs(on[I["root_pitch"]] - 1.0) < 0.5 * abs(off[I["root_pitch"]] - 1.0)


def _bent_leg(x):
    """``x`` with the right leg hanging straight (off the lifted leg's silhouette)."""
    start = x.copy()
    start[[I[f"r_{d}"] for d in LEG]] = (0.0, 0.0, 0.0, 0.1)
    return start


def test_limb_costs_point_at_the_wrong_limb(lifted):
    """The right leg hanging where the silhouettes show it lifted carries the largest share of the cost."""
    x, obs, hyp = lifted
    ref = LocalRefiner(MODEL, ON)
    start = _bent_leg(x)
    ctx = _context(ref, start, obs, hyp)
    r = ref.residuals(start[None], ctx[0], obs, ctx[2], start[None], ctx[3])[0]
    shares, cost = limb_costs(ref, r, ctx, segment_distances(ref, start, ctx))
    names = [limb.side + limb.kind for limb in ref.geometry.limbs]
    assert names[int(np.argmax(shares))] == "rlegs"
    assert 0 < shares.sum() < cost
    np.testing.assert_allclose(cost, ref.cost(start, ctx)[0], rtol=1e-9)
    at_truth, _ = limb_costs(
        ref, ref.residuals(x[None], ctx[0], obs, ctx[2], x[None], ctx[3])[0], ctx, segment_distances(ref, x, ctx)
    )
    assert shares[names.index("rlegs")] > 3 * at_truth[names.index("rlegs")]


def test_the_trigger_searches_only_what_needs_it(lifted):
    """search_trigger: all on the first call, then nothing while the fit holds, then the limb whose share rose."""
    x, obs, hyp = lifted
    ref = LocalRefiner(MODEL, replace(ON, search_trigger=1.5, limb_every=1000, torso_every=1000))
    ctx = _context(ref, x, obs, hyp)

    def schedule(state):
        r = ref.residuals(state[None], ctx[0], obs, ctx[2], state[None], ctx[3])[0]
        torso, limbs, _, _ = ref._schedule(state, r, state, ctx, True)
        ref._last = state
        return torso, sorted(limb.side + limb.kind for limb in limbs)

    assert schedule(x) == (True, ["larms", "llegs", "rarms", "rlegs"])  # the first call
    for _ in range(3):
        assert schedule(x) == (False, [])
    # (The right leg's silhouette, uncovered, is also nearest to the left limbs: their shares rise from ~0.)
    limbs = schedule(_bent_leg(x))[1]
    assert "rlegs" in limbs and "rarms" not in limbs
    jumped = x.copy()
    jumped[0] += 0.5  # a re-initialisation: everything again
    ref._last = x
    assert len(schedule(jumped)[1]) == 4


def test_the_trigger_still_finds_the_leg(lifted):
    """With the trigger, the lifted leg is found on the first call as with the search on every frame."""
    x, obs, hyp = lifted
    start = _bent_leg(x)
    out = LocalRefiner(MODEL, replace(ON, search_trigger=1.5)).refine(start, obs, [hyp])
    assert _joint_error(out, x, ("r_knee", "r_ankle")) < 0.1


def test_the_search_raises_no_thigh_above_the_limit():
    """Standing thighs point down; a leg folded up (hip flexion 2.4 rad) is refused unless already so."""
    ref = LocalRefiner(MODEL, ON)
    x = true_state()
    up = x.copy()
    up[I["l_hip_flex"]], up[I["l_knee"]] = 2.4, 1.5
    legs = {limb.side: limb for limb in ref.geometry.limbs if limb.kind == "legs"}
    right_leg, left_leg = legs["r"], legs["l"]
    assert thigh_elevation(MODEL, x[None], "l")[0] == pytest.approx(-np.pi / 2 + x[I["l_hip_flex"]], abs=0.05)
    assert thigh_elevation(MODEL, up[None], "l")[0] > 0.5
    assert _raised(ref, x, np.stack([x, up]), left_leg).tolist() == [False, True]
    assert _raised(ref, up, up[None], left_leg).tolist() == [False]  # no higher than the fit had it
    assert _raised(ref, x, up[None], right_leg).tolist() == [False]  # its own thigh only
    free = LocalRefiner(MODEL, replace(ON, thigh_rise_max=None))
    assert _raised(free, x, up[None], left_leg).tolist() == [False]

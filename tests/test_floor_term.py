"""The floor term: ankles below the floor pay, a body standing on it pays nothing, a floating one a little."""

from __future__ import annotations

import numpy as np
import pytest

from ambicap.body import BodyModel
from ambicap.likelihood import FloorTerm, default_likelihood
from ambicap.tracker import TrackerConfig

MODEL = BodyModel()


def _standing(dz):
    x = np.tile(MODEL.default_state(), (len(dz), 1))
    x[:, 2] += np.asarray(dz, float)
    return x


def test_standing_is_free_sunk_pays_and_floating_pays_little():
    term = FloorTerm(MODEL, sigma=0.02, margin=0.01, support_sigma=0.1, support_free=0.03)
    ll = term.log_likelihood(_standing([0.0, -0.005, -0.05, 0.02, 0.10, 0.30]), None)
    assert ll[0] == 0.0 and ll[1] == 0.0  # on the floor, and within the margin
    assert ll[2] == pytest.approx(-2 * 0.04**2 / (2 * 0.02**2))  # both ankles 4 cm past the margin
    assert ll[3] == 0.0  # 2 cm above: within the free rise
    assert ll[4] == pytest.approx(-(0.07**2) / (2 * 0.1**2))
    assert ll[5] < ll[4] < 0.0  # a jump costs, but far less than sinking


def test_one_foot_on_the_floor_is_support_enough():
    x = MODEL.default_state()
    x[MODEL.dof_index["l_hip_flex"]] = 1.0  # the left leg raised, the right one standing
    x[MODEL.dof_index["l_knee"]] = 1.2
    assert FloorTerm(MODEL).log_likelihood(x[None], None)[0] == 0.0


def test_upper_model_and_default_likelihood():
    upper = BodyModel(kind="upper")
    assert "floor" not in default_likelihood(upper, floor=True).terms
    assert "floor" in default_likelihood(MODEL, floor=True).terms
    assert "floor" not in default_likelihood(MODEL).terms
    with pytest.raises(ValueError):
        FloorTerm(MODEL, sigma=0.0)
    assert TrackerConfig(floor=True).floor is True
    with pytest.raises(Exception, match="floor"):
        TrackerConfig(floor="yes")


def test_floor_candidates_stoop_and_crouch_on_the_floor():
    """A head 0.6 m up: IK's upright torso puts the feet through the floor; the floor candidates do not."""
    from ambicap.ik import ik_candidates
    from ambicap.ik.floor import floor_candidates, support_height

    head, lh, rh = np.array([0.3, 0.0, 0.6]), np.array([0.5, 0.15, 0.3]), np.array([0.5, -0.15, 0.3])
    ik = ik_candidates(MODEL, head, lh, rh)
    assert support_height(MODEL, ik[0])[0] < -0.5
    low = floor_candidates(MODEL, head, lh, rh, ik)
    assert len(low) > 0 and MODEL.within_limits(low).all()
    np.testing.assert_allclose(MODEL.joints(low)[:, 2], np.broadcast_to(head, (len(low), 3)), atol=1e-6)
    s = support_height(MODEL, low)
    assert np.abs(s).min() < 0.01  # the stoop stands on the floor
    assert (s > -0.15).mean() > 0.6  # most of them near it
    pitch = low[:, MODEL.dof_index["root_pitch"]]
    assert pitch.max() > 1.0 and pitch.min() < 0.6  # stooping and crouching
    # a head at standing height needs none, nor does the upper model
    standing = ik_candidates(MODEL, MODEL.joints(MODEL.default_state())[0, 2], None, None, prior=MODEL.default_state())
    assert len(floor_candidates(MODEL, MODEL.joints(MODEL.default_state())[0, 2], None, None, standing)) == 0
    upper = BodyModel(kind="upper")
    assert floor_candidates(upper, head, lh, rh, ik_candidates(upper, head, lh, rh)).shape == (0, upper.n_dof)


def test_refinement_floor_residuals_hold_the_ankles():
    from ambicap.refine.local import floor_residuals

    h = MODEL.dimensions.ankle_height
    r = floor_residuals(MODEL.joints(_standing([0.0, -0.005, -0.05])), h, sigma=0.01)
    assert np.all(r[:2] == 0.0)  # standing, and within the 1 cm margin
    np.testing.assert_allclose(r[2], [-4.0, -4.0])  # 4 cm past the margin, in sigmas

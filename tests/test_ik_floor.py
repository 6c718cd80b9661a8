"""The IK's floor candidates (:mod:`ambicap.ik.floor`): a low head gives bodies that stoop or crouch on the floor."""

from __future__ import annotations

import numpy as np

from ambicap.body import BodyModel

MODEL = BodyModel()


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

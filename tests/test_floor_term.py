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

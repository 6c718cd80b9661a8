"""The facing term: particles facing away from the cue's front lose weight; no cue, no effect."""

from __future__ import annotations

import numpy as np

from ambicap.body import BodyModel
from ambicap.cameras import Camera, CameraRig
from ambicap.likelihood import Cloud, FacingTerm, Observation

MODEL = BodyModel()
RIG = CameraRig([Camera.look_at("c", (3.0, 0.0, 1.5), (0.0, 0.0, 1.0), fov=np.radians(60), size=(64, 48))])


def _obs(facing):
    return Observation.from_silhouettes(RIG, [np.zeros((48, 64), np.float32)], cues={"facing": facing})


def _cloud(yaws):
    return np.stack([MODEL.default_state(yaw=y) for y in yaws])


def test_front_follows_the_yaw():
    front = FacingTerm(MODEL).front(Cloud(MODEL, _cloud([0.0])))
    # The body frame's x is forward: yaw 0 faces +x.
    np.testing.assert_allclose(front[0], [1.0, 0.0, 0.0], atol=1e-9)


def test_backwards_particles_pay_and_forward_ones_do_not():
    term = FacingTerm(MODEL, weight=2.0)
    ll = term.log_likelihood(_cloud([0.0, np.pi / 3, np.pi / 2, np.pi]), _obs((np.array([1.0, 0.0, 0.0]), 0.2)))
    assert ll[0] == 0.0 and ll[1] == 0.0 and abs(ll[2]) < 1e-9
    assert ll[3] < -1.99


def test_an_unsure_or_absent_cue_changes_nothing():
    term = FacingTerm(MODEL)
    cloud = _cloud([0.0, np.pi])
    np.testing.assert_array_equal(term.log_likelihood(cloud, _obs(None)), 0.0)
    np.testing.assert_array_equal(term.log_likelihood(cloud, _obs((np.array([1.0, 0, 0]), 0.01))), 0.0)
    half = term.log_likelihood(cloud, _obs((np.array([1.0, 0, 0]), 0.05)))
    np.testing.assert_allclose(half[1], -1.0, atol=1e-9)  # confidence half of the full one: half the penalty

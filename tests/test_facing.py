"""The facing of the subject: the cameras-in-front prior, the face cue, the left/right vote, the facing term
(issues 9, 10)."""

from __future__ import annotations

import numpy as np
import pytest

from ambicap.body import BodyModel
from ambicap.cameras import Camera, CameraRig
from ambicap.cues import Hypothesis
from ambicap.cues.facing import FacingParams, SideVote, face_scores, facing_from_faces, facing_from_rig
from ambicap.likelihood import FacingTerm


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


def test_without_a_cue_the_side_vote_follows_the_body():
    # The body faces +x, so its left is +y; the labelled "left" hand is on -y: labels exchanged.
    hyp = Hypothesis(np.array([0.0, 0.0, 1.6]), np.array([0.3, -0.25, 1.0]), np.array([0.3, 0.25, 1.0]), 0.0)
    vote = SideVote(FacingParams())
    assert not any(vote.update(hyp, None, 0.0) for _ in range(100))  # no facing: the coin toss stays
    body = np.array([1.0, 0.0, 0.0])
    swaps = []
    for _ in range(100):
        swaps.append(vote.update(hyp, None, 0.0, body))
        if swaps[-1]:  # as the cue front end does: the tracks and the frame's labels are exchanged
            hyp.l_hand, hyp.r_hand = hyp.r_hand, hyp.l_hand
    assert sum(swaps) == 1 and swaps.index(True) > 3  # one decision, on several frames of evidence
    hyp.l_hand, hyp.r_hand = hyp.r_hand, hyp.l_hand
    vote.reset()
    cue = np.array([-1.0, 0.0, 0.0])  # a confident cue outvotes the body
    assert not any(vote.update(hyp, cue, 0.2, body) for _ in range(100))


def test_no_face_is_told_when_the_hair_is_skin_coloured():
    # Two cameras; the one on +x sees a face with dark eyes and mouth (its lower part mostly not skin),
    # the one on +y skin-coloured hair all over: only the crown test keeps the "face" from the hair.
    import cv2

    size = (320, 240)
    rig = CameraRig(
        [
            Camera.look_at("front", (3.0, 0.0, 1.2), (0.0, 0.0, 1.0), size=size),
            Camera.look_at("side", (0.0, 3.0, 1.2), (0.0, 0.0, 1.0), size=size),
        ]
    )
    head = np.array([0.0, 0.0, 1.6])
    masks = []
    for cam in rig:
        m = np.zeros(size[::-1], np.uint8)
        uv, z = cam.project(head[None], return_depth=True)
        r = int(round(0.09 * cam.K[0, 0] / z[0]))
        cv2.circle(m, (int(round(uv[0, 0])), int(round(uv[0, 1]))), r, 255, -1)
        masks.append((m, int(round(uv[0, 1])), r))
    face = masks[0][0].copy()
    face[masks[0][1] - masks[0][2] // 3 :] = 0  # below the forehead: eyes, shading, mouth
    hair = masks[1][0]
    assert face_scores(rig, head, [face, hair]) == [None, None]
    loose = face_scores(rig, head, [face, hair], crown_max=None)
    d, _ = facing_from_faces(rig, head, loose)
    assert d is not None and d @ np.array([0.0, 1.0, 0.0]) > 0.5  # without the test: the hair is the "face"
    # Dark hair seen from the back camera, the neck's skin below it: the face is told.
    back = hair.copy()
    back[: masks[1][1] + masks[1][2] // 2] = 0
    full = masks[0][0]
    d, _ = facing_from_faces(rig, head, face_scores(rig, head, [full, back]))
    assert d is not None and d @ np.array([1.0, 0.0, 0.0]) > 0.5


def test_a_margin_makes_the_facing_term_start_before_ninety_degrees():
    model = BodyModel()
    rig = CameraRig([Camera.look_at("c", (3.0, 0.0, 1.5), (0.0, 0.0, 1.0), fov=np.radians(60), size=(64, 48))])
    states = np.stack([model.default_state(yaw=np.radians(a)) for a in (0.0, 50.0, 75.0, 180.0)])
    term = FacingTerm(model, weight=2.0)

    def ll(cue):
        from ambicap.likelihood import Observation

        return term.log_likelihood(
            states, Observation.from_silhouettes(rig, [np.zeros((48, 64), np.float32)], cues={"facing": cue})
        )

    front = np.array([1.0, 0.0, 0.0])
    plain, margin = ll((front, 0.2)), ll((front, 0.2, 0.5))
    np.testing.assert_allclose(plain[:3], 0.0, atol=1e-12)
    assert margin[0] == 0.0 and margin[1] == 0.0 and margin[2] < -0.3  # cos 75 deg = 0.26 < 0.5
    np.testing.assert_allclose([plain[3], margin[3]], [-2.0, -2.0], atol=1e-9)

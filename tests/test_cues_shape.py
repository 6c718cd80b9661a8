"""Shape, plausibility and facing cues of the front end (issue 10): synthetic masks and rigs with known answers."""

from __future__ import annotations

import cv2
import numpy as np

from ambicap.cameras import Camera, CameraRig
from ambicap.cues import Hypothesis, find_blobs
from ambicap.cues.blobs import Blob3D
from ambicap.cues.facing import FacingParams, SideVote, face_scores, facing_from_faces
from ambicap.cues.labelling import BlobTracker
from ambicap.cues.plausibility import on_silhouettes

SIZE = (320, 240)


def _rig():
    """Two cameras 3 m from the origin, one on +x, one on +y, looking at (0, 0, 1)."""
    cams = [
        Camera.look_at("front", (3.0, 0.0, 1.2), (0.0, 0.0, 1.0), size=SIZE),
        Camera.look_at("side", (0.0, 3.0, 1.2), (0.0, 0.0, 1.0), size=SIZE),
    ]
    return CameraRig(cams)


def _disc_mask(cam, X, r_m):
    """(H, W) uint8 mask of a disc of radius r_m (m) around the projection of X."""
    m = np.zeros(SIZE[::-1], np.uint8)
    uv, z = cam.project(np.asarray(X, float)[None], return_depth=True)
    r = int(round(r_m * cam.K[0, 0] / z[0]))
    cv2.circle(m, (int(round(uv[0, 0])), int(round(uv[0, 1]))), r, 255, -1)
    return m


def test_on_silhouettes_drops_a_blob_off_one_cameras_silhouette():
    rig = _rig()
    body, lamp = np.array([0.0, 0.0, 1.0]), np.array([-0.7, -0.7, 1.0])
    # The body is foreground in both cameras; the lamp (beside the body) only in the front camera.
    fgs = [_disc_mask(rig[0], body, 0.3) | _disc_mask(rig[0], lamp, 0.1), _disc_mask(rig[1], body, 0.3)]
    blobs = [Blob3D(body, 0.05, 0.5), Blob3D(lamp, 0.05, 0.5), Blob3D(lamp, 0.3, 0.5, kind="large")]
    assert on_silhouettes(rig, blobs, fgs) == [True, False, True]
    # A camera without a frame does not judge.
    assert on_silhouettes(rig, blobs, [fgs[0], None]) == [True, True, True]


def test_facing_from_face_against_hair_and_not_without_hair():
    rig = _rig()
    head = np.array([0.0, 0.0, 1.6])
    face, hair = _disc_mask(rig[0], head, 0.09), np.zeros(SIZE[::-1], np.uint8)
    scores = face_scores(rig, head, [face, hair])
    assert scores[0] > 0.9 and scores[1] < 0.05
    f, conf = facing_from_faces(rig, head, scores)
    assert f is not None and conf > 0.3
    assert f @ np.array([1.0, 0.0, 0.0]) > 0.6  # towards the front camera, on +x
    # Skin from every side (bald head, skin-coloured hair): unknown, not a guess.
    f2, conf2 = facing_from_faces(rig, head, face_scores(rig, head, [face, _disc_mask(rig[1], head, 0.09)]))
    assert f2 is None and conf2 == 0.0


def test_side_vote_swaps_once_on_consistent_evidence_and_ignores_one_crossing():
    facing = np.array([1.0, 0.0, 0.0])  # facing +x with Z up: the subject's left is +y
    head = np.array([0.0, 0.0, 1.6])
    right = Hypothesis(head, np.array([0.0, 0.3, 1.0]), np.array([0.0, -0.3, 1.0]), 0.0)
    wrong = Hypothesis(head, right.r_hand, right.l_hand, 0.0)
    vote = SideVote(FacingParams())
    assert not any(vote.update(right, facing, 0.3) for _ in range(10))
    assert not vote.update(wrong, facing, 0.3)  # one frame of hands crossed decides nothing
    vote.reset()
    current, swaps = wrong, []  # the tracks' labels: exchanged, as the caller exchanges them on a swap
    for _ in range(10):
        swaps.append(vote.update(current, facing, 0.3))
        if swaps[-1]:
            current = right if current is wrong else wrong
    assert swaps.count(True) == 1 and swaps.index(True) <= 3 and current is right
    assert not vote.update(right, None, 0.0)  # no facing: no evidence


def test_tracker_swap_hands_exchanges_whole_tracks():
    tr = BlobTracker()
    tr.update(Hypothesis(None, np.array([0.0, 0.3, 1.0]), None, 0.0), 1 / 30)
    tr.swap_hands()
    assert tr.pos["l_hand"] is None and np.allclose(tr.pos["r_hand"], [0.0, 0.3, 1.0])
    assert tr.misses["l_hand"] == 1 and tr.misses["r_hand"] == 0


def _forearm(gap):
    """A skin forearm from x=100 to 139 and its hand (x=143+gap to 153+gap) at row 100."""
    skin = np.zeros((200, 200), np.uint8)
    cv2.line(skin, (100, 100), (136, 100), 255, 7)
    cv2.circle(skin, (146 + gap, 100), 5, 255, -1)
    return skin


def test_fragments_of_a_limb_are_one_blob_with_the_hand_at_its_free_end():
    skin = _forearm(gap=2)
    fg = np.zeros_like(skin)
    fg[60:140, 40:120] = 255  # torso; the forearm sticks out of it to the right
    fg |= skin
    common = dict(threshold=128, min_area=12, hand_px=8.0, body_center=(80.0, 100.0))
    apart = find_blobs(skin, **common)
    assert len(apart) == 2  # forearm and hand as two blobs: two 3D candidates a forearm apart
    joined = find_blobs(skin, close_px=4.0, fg=fg, **common)
    assert len(joined) == 1
    assert joined[0].center[0] > 135  # the hand end, not the middle of the forearm
    # With the body centre on the wrong side, the end that sticks out of the silhouette still wins.
    flipped = find_blobs(skin, close_px=4.0, fg=fg, **{**common, "body_center": (190.0, 100.0)})
    assert flipped[0].center[0] > 135
    # The extractor's path: analysed inside the silhouette's box (the mask must be cropped with the skin).
    boxed = find_blobs(skin, close_px=4.0, fg=fg, roi=(30, 50, 170, 150), **{**common, "body_center": (190.0, 100.0)})
    assert len(boxed) == 1 and boxed[0].center[0] > 135


def test_motion_facing_from_walking_head_not_from_sway():
    from ambicap.cues.facing import MotionFacing, combine_facings

    mf = MotionFacing(FacingParams())
    out = (None, 0.0)
    for i in range(20):  # walking along -y at 1.2 m/s, head bobbing
        t = i / 30
        out = mf.update(t, np.array([0.0, -1.2 * t, 1.6 + 0.02 * np.sin(8 * t)]))
    f, conf = out
    assert f is not None and f @ np.array([0.0, -1.0, 0.0]) > 0.99 and conf > 0.05
    mf.reset()
    for i in range(20):  # standing, swaying 3 cm
        out = mf.update(i / 30, np.array([0.03 * np.sin(i / 3), 0.0, 1.6]))
    assert out == (None, 0.0)
    g, c = combine_facings((np.array([1.0, 0.0, 0.0]), 0.3), (np.array([0.0, 1.0, 0.0]), 0.1), (None, 0.0))
    assert g[0] > 0.9 and c > 0.3

"""Hands from the silhouette's extremities (issue 10, ``ambicap/cues/extremities.py``): drawn silhouettes."""

from __future__ import annotations

import cv2
import numpy as np

from ambicap.cues.blobs import Blob2D
from ambicap.cues.extremities import ExtremityParams, drop_covered, geodesic_distance, silhouette_extremities

UP = np.array([0.0, -1.0])  # world up is the top of the image
PPM = 200.0  # pixels per metre at the person
APEX = (320.0, 118.0)  # top of the drawn head


def _person(arms: str) -> np.ndarray:
    """A 640x480 silhouette about 1.7 m tall (200 px/m): torso, head, legs and the given arms."""
    fg = np.zeros((480, 640), np.uint8)
    cv2.ellipse(fg, (320, 250), (40, 90), 0, 0, 360, 255, -1)
    cv2.circle(fg, (320, 140), 22, 255, -1)
    cv2.line(fg, (305, 330), (290, 460), 255, 22)
    cv2.line(fg, (335, 330), (350, 460), 255, 22)
    if arms == "raised_and_down":
        cv2.line(fg, (300, 190), (220, 120), 255, 14)  # left arm raised beside the head
        cv2.line(fg, (345, 190), (395, 320), 255, 14)  # right arm down, away from the body
    elif arms == "akimbo":
        # Both hands on the belly, elbows out, upper arm and forearm merged in the silhouette.
        for sx in (-1, 1):
            wedge = [(320 + sx * 30, 175), (320 + sx * 108, 232), (320 + sx * 20, 268), (320 + sx * 20, 200)]
            cv2.fillPoly(fg, [np.array(wedge, np.int32)], 255)
    return fg


def _roi(fg):
    ys, xs = np.nonzero(fg)
    return (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)


def test_geodesic_distance_goes_around_a_wall():
    m = np.ones((50, 50), np.uint8)
    m[10:50, 24:26] = 0  # a wall open only at the top
    g = geodesic_distance(m, (45, 5))
    # Straight across the wall is 40 px; around its top end 2 * 40.9 px (the chamfer adds up to 8 %).
    assert 80 < g[45, 45] < 90
    assert abs(g[45, 20] - 15) < 0.5  # no wall in the way: the chamfer distance along a row
    assert g[12, 24] > 1e8  # outside the mask: unreachable


def test_the_hands_are_the_extremities_not_the_head_nor_the_feet():
    fg = _person("raised_and_down")
    out = silhouette_extremities(fg, _roi(fg), UP, PPM, APEX)
    assert all(b.kind == "shape" for b in out)
    centres = np.array([b.center for b in out])
    assert len(out) == 2
    # The raised hand ends at (220, 120), the lowered one at (395, 320); their centres lie a little inside.
    for tip in ((220.0, 120.0), (395.0, 320.0)):
        d = np.linalg.norm(centres - tip, axis=1).min()
        assert d < 0.07 * PPM
    # Nothing at the head (320, 118-162) or the feet (290/350, 460).
    assert np.all(centres[:, 1] < 400)
    assert np.all(np.linalg.norm(centres - (320.0, 140.0), axis=1) > 0.15 * PPM)


def test_elbows_of_arms_folded_against_the_body_are_not_hands():
    fg = _person("akimbo")
    params = ExtremityParams()
    trace: list = []
    out = silhouette_extremities(fg, _roi(fg), UP, PPM, APEX, params, trace)
    # The elbows are extremities of the silhouette (judged), but too wide behind to end a limb.
    elbows = [t for t in trace if min(abs(t["tip"][0] - 212), abs(t["tip"][0] - 428)) < 20]
    assert len(elbows) == 2 and all(t["width_m"] > params.max_width_m for t in elbows)
    assert out == []
    # Without the width test they would be reported as hands.
    loose = silhouette_extremities(fg, _roi(fg), UP, PPM, APEX, ExtremityParams(max_width_m=9.0))
    assert len(loose) == 2


def test_a_skin_blob_at_the_extremity_replaces_the_shape_candidate():
    fg = _person("raised_and_down")
    out = silhouette_extremities(fg, _roi(fg), UP, PPM, APEX)
    skin = [Blob2D(np.array([225.0, 125.0]), 300.0, 9.8, (215, 115, 20, 20))]
    kept = drop_covered(out, skin, 0.1 * PPM)
    assert len(kept) == len(out) - 1
    assert np.linalg.norm(kept[0].center - (395.0, 320.0)) < 0.07 * PPM
    # A torso-sized skin blob ("large") covers nothing.
    large = [Blob2D(np.array([225.0, 125.0]), 9000.0, 53.0, (180, 80, 100, 100), kind="large")]
    assert len(drop_covered(out, large, 0.1 * PPM)) == len(out)


def _two_cameras():
    from ambicap.cameras import Camera, CameraRig

    return CameraRig(
        [
            Camera.look_at("front", (3.0, 0.0, 1.2), (0.0, 0.0, 1.0), size=(640, 480)),
            Camera.look_at("side", (0.0, 3.0, 1.2), (0.0, 0.0, 1.0), size=(640, 480)),
        ]
    )


def test_shape_views_triangulate_to_the_point_without_a_surface_offset():
    from ambicap.cues.blobs import match_blobs

    rig = _two_cameras()
    X = np.array([0.3, -0.2, 1.1])
    uv = rig.project(X)[0]
    shape = [[Blob2D(uv[c].copy(), 200.0, 8.0, (0, 0, 1, 1), 0.0, "shape")] for c in range(2)]
    (b,) = match_blobs(rig, shape)
    assert b.kind == "shape" and np.linalg.norm(b.position - X) < 1e-3
    skin = [[Blob2D(uv[c].copy(), 200.0, 8.0, (0, 0, 1, 1), 0.9, "blob")] for c in range(2)]
    (s,) = match_blobs(rig, skin)
    assert s.kind == "blob" and np.linalg.norm(s.position - X) > 0.005  # pushed back towards the part's centre
    mixed = [skin[0], shape[1]]
    assert match_blobs(rig, mixed)[0].kind == "shape"  # a shape view: no skin there


def test_shape_candidates_enter_the_labelling_only_for_missing_hands_and_never_as_the_head():
    from ambicap.cues import CueConfig, CueExtractor
    from ambicap.cues.blobs import Blob3D

    def b3(kind, x, r, k):  # distinct 2D views: no sharing penalty
        return Blob3D(np.array(x, float), r, 0.5, {0: k, 1: k}, kind)

    head = b3("blob", (0.0, 0.0, 1.6), 0.1, 0)
    l_skin = b3("blob", (0.1, 0.3, 1.0), 0.05, 1)
    r_skin = b3("blob", (0.1, -0.3, 1.0), 0.05, 2)
    r_shape = b3("shape", (0.0, -0.45, 1.2), 0.05, 3)
    ex = CueExtractor(_two_cameras(), CueConfig())
    # Two skin hands: the shape candidate is not used.
    hyp = ex._label_skin_then_shape([head, l_skin, r_skin, r_shape], 1 / 30)[0]
    assert 3 not in (hyp.head_blob, hyp.l_blob, hyp.r_blob) and hyp.n_parts == 3
    # One skin hand: the shape candidate is the other hand.
    hyp = ex._label_skin_then_shape([head, l_skin, r_shape], 1 / 30)[0]
    assert hyp.n_parts == 3 and 2 in (hyp.l_blob, hyp.r_blob) and hyp.head_blob == 0
    # No skin head: a shape candidate is never taken for one.
    hyps = ex._label_skin_then_shape([l_skin, r_shape, b3("shape", (0.0, 0.0, 1.65), 0.05, 4)], 1 / 30)
    assert hyps and all(h.head_blob < 1 for h in hyps)

"""The tracked person chosen among several in view (ambicap.cues.people), on silhouettes of a synthetic rig."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from ambicap.cues import CueConfig
from ambicap.cues.people import PersonRegions, choose_person, find_candidates, parse_person
from ambicap.synth.cameras import room_cameras

# the floor point is where the foreground ends, the body's edge nearest each camera: a body radius (0.2 m
# here) in front of its axis, hence the tolerance
TOL_M = 0.3
CENTRE = (0.0, 0.0)  # the subject, where the cameras look
NEAR_CAM1 = (1.6, -0.6)  # a second person nearer cam01 than the centre, hiding nobody


def _rig():
    # cam01 at azimuth -45 deg, cam02 at +45 deg, 3.5 m from the target, 2.5 m up
    return room_cameras(2, target=(0.0, 0.0, 1.0), size=(320, 240))


def _silhouettes(rig, people, radius=0.2, height=1.7):
    """Per camera the uint8 mask of upright cylinders standing at the floor points ``people``."""
    a = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    masks = []
    for cam in rig:
        m = np.zeros((cam.size[1], cam.size[0]), np.uint8)
        for x, y in people:
            ring = np.column_stack([x + radius * np.cos(a), y + radius * np.sin(a)])
            pts = np.vstack([np.column_stack([ring, np.full(len(a), z)]) for z in (0.0, height)])
            uv = np.asarray(cam.project(pts), float).reshape(-1, 2)
            cv2.fillConvexPoly(m, cv2.convexHull(np.round(uv).astype(np.int32)), 255)
        masks.append(m)
    return masks


def test_two_people_two_candidates_no_ghost():
    rig = _rig()
    cands = find_candidates(rig, _silhouettes(rig, [CENTRE, NEAR_CAM1]))
    floors = sorted((tuple(np.round(c.floor, 1)) for c in cands), key=lambda f: f[0])
    assert len(cands) == 2, floors
    for c, want in zip(sorted(cands, key=lambda c: c.floor[0]), (CENTRE, NEAR_CAM1)):
        assert np.linalg.norm(c.floor - np.array(want)) < TOL_M
        assert set(c.cameras) == {"cam01", "cam02"}


def test_auto_chooses_the_person_at_the_centre_of_the_common_view():
    rig = _rig()
    choice = choose_person(rig, _silhouettes(rig, [NEAR_CAM1, CENTRE]))
    assert np.linalg.norm(choice.chosen.floor - np.array(CENTRE)) < TOL_M
    assert len(choice.alternatives) == 1
    assert np.linalg.norm(choice.alternatives[0].floor - np.array(NEAR_CAM1)) < TOL_M
    boxes = choice.boxes
    assert boxes is not None and len(boxes) == 2
    # the region of each camera holds the chosen person's feet and not the other's
    for cam, box in zip(rig, boxes):
        x0, y0, x1, y1 = box
        for point, inside in ((CENTRE, True), (NEAR_CAM1, False)):
            u, v = np.ravel(cam.project(np.array([[*point, 0.0]])))[:2]
            assert (x0 <= u < x1 and y0 <= v < y1) == inside
    record = choice.as_dict()
    assert record["how"] == "auto" and record["regions"] and len(record["alternatives"]) == 1


def test_a_floor_point_chooses_the_person_nearest_it():
    rig = _rig()
    choice = choose_person(rig, _silhouettes(rig, [CENTRE, NEAR_CAM1]), "1.0,-1.0")
    assert np.linalg.norm(choice.chosen.floor - np.array(NEAR_CAM1)) < TOL_M
    assert choice.as_dict()["how"] == "1,-1"
    assert np.linalg.norm(choice.alternatives[0].floor - np.array(CENTRE)) < TOL_M


def test_one_person_in_view_sets_no_region():
    rig = _rig()
    choice = choose_person(rig, _silhouettes(rig, [(0.3, 0.2)]))
    assert np.linalg.norm(choice.chosen.floor - np.array((0.3, 0.2))) < TOL_M
    assert choice.alternatives == [] and choice.outside == ()
    assert choice.boxes is None


def test_nobody_in_view():
    rig = _rig()
    empty = [np.zeros((240, 320), np.uint8)] * 2
    choice = choose_person(rig, empty)
    assert choice.chosen is None and choice.boxes is None
    # asked for a floor point, the region stands there
    at = choose_person(rig, empty, "0.5,0.5")
    assert np.allclose(at.chosen.floor, (0.5, 0.5)) and at.chosen.cameras == ()


def test_regions_gate_the_first_silhouettes_then_follow_the_body():
    regions = PersonRegions([(10, 20, 30, 40), None])
    sil = np.ones((60, 80), np.float32)
    gated = regions.gate(0, sil)
    assert gated.sum() == 20 * 20 and gated[20:40, 10:30].all()
    assert regions.gate(1, sil) is sil
    img = np.full((60, 80, 3), 7, np.uint8)
    det = regions.detector_image(0, img)
    assert det.shape == img.shape and (det[25, 15] == 7).all() and (det[0, 0] == 128).all()
    body = np.zeros((60, 80), np.uint8)
    body[5:15, 50:60] = 1
    regions.follow([body, None], m2px=[10.0, 10.0])  # margin 0.3 m = 3 px
    assert regions.boxes[0] == (47, 2, 63, 18) and not regions.initial
    assert regions.gate(0, sil) is sil  # the body is tracked: the silhouettes are whole again


@pytest.mark.parametrize("bad", ["", "1", "1,2,3", "a,b", "nan,0", "centre"])
def test_bad_person_is_one_clear_error(bad):
    with pytest.raises(ValueError, match="person must be 'auto' or a floor point X,Y"):
        CueConfig(person=bad)


def test_parse_person():
    assert parse_person("auto") is None
    assert parse_person(" -1.5, 0.25 ") == (-1.5, 0.25)
    assert parse_person((1, 2)) == (1.0, 2.0)


def test_person_option_reaches_the_cue_settings_and_a_bad_one_is_one_line(capsys):
    from ambicap.cli import main
    from ambicap.cli_common import _run_config

    class Args:
        person = "1.5,-0.25"

    assert _run_config(Args()).cues.person == "1.5,-0.25"
    with pytest.raises(SystemExit) as stop:
        main(["track", "scene", "--person", "1,2,3"])
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--person" in err[0] and "X,Y" in err[0]

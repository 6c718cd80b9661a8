"""The body chooses the hands: the label-free 2D head/hands term on a small synthetic rig."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from ambicap.body import KEYPOINT_INDEX, BodyModel
from ambicap.cameras import Camera, CameraRig
from ambicap.likelihood import Cloud, Hands2DTerm, Observation, default_likelihood
from ambicap.likelihood.hands2d import PARTS, blob_centres
from ambicap.tracker import Tracker, TrackerConfig

MODEL = BodyModel()
SIZE = (160, 120)
RIG = CameraRig(
    [
        Camera.look_at("front_left", (3.0, 1.5, 1.6), (0.0, 0.0, 1.1), fov=np.radians(60), size=SIZE),
        Camera.look_at("front_right", (3.0, -1.5, 1.6), (0.0, 0.0, 1.1), fov=np.radians(60), size=SIZE),
    ]
)


def _state(yaw=0.0, left=(0.2, 0.1), right=(0.2, 1.4)):
    """Standing at the origin facing ``yaw``; (abduction, flexion) of each shoulder (right arm forward)."""
    x = MODEL.default_state(yaw=yaw)
    for side, (abd, flex) in (("l", left), ("r", right)):
        x[MODEL.dof_names.index(f"{side}_shoulder_abd")] = abd
        x[MODEL.dof_names.index(f"{side}_shoulder_flex")] = flex
    return x


def _parts(x):
    joints = MODEL.joints(x)[0]
    return np.stack([joints[KEYPOINT_INDEX[p]] for p in PARTS])


def _blobs(x, parts=PARTS):
    """Per camera, a Blob2D-like skin blob at each projected part of ``x`` named in ``parts``."""
    keep = [PARTS.index(p) for p in parts]
    out = []
    for cam in RIG:
        uv = cam.project(_parts(x)[keep])
        out.append([SimpleNamespace(center=c, area=40.0, score=0.9, kind="blob") for c in uv])
    return out


def _obs(blobs):
    sil = [np.zeros((SIZE[1], SIZE[0]), np.float32) for _ in RIG]
    return Observation.from_silhouettes(RIG, sil, cues={"hands2d": blobs})


TRUE = _state()
SWAPPED = _state(left=(0.2, 1.4), right=(0.2, 0.1))  # left and right arms exchanged
TURNED = _state(yaw=np.pi)  # the same body turned round: the forward hand is behind it now


def test_the_pose_the_blobs_show_beats_its_swapped_and_turned_twins():
    # The twins put the forward hand elsewhere in both images (the swapped one by a shoulder width).
    assert np.linalg.norm(_parts(TRUE)[2] - _parts(SWAPPED)[1]) > 0.3
    ll = Hands2DTerm(MODEL).log_likelihood(np.stack([TRUE, SWAPPED, TURNED]), _obs(_blobs(TRUE)))
    assert ll[0] == pytest.approx(0.0, abs=1e-6)  # every part on its blob in both cameras
    assert ll[1] < ll[0] - 3.0 and ll[2] < ll[0] - 3.0


def test_no_label_enters():
    term = Hands2DTerm(MODEL)
    cloud = Cloud(MODEL, np.stack([TRUE, SWAPPED, TURNED, _state(0.4)]))
    blobs = _blobs(TRUE)
    ll = term.log_likelihood(cloud, _obs(blobs))
    reordered = [list(reversed(b)) for b in blobs]
    np.testing.assert_array_equal(term.log_likelihood(cloud, _obs(reordered)), ll)
    # A body whose left hand lies where the right one was, and the other way round, scores the same:
    # the blobs do not say which hand is which.
    both_up = _state(left=(0.2, 1.4), right=(0.2, 1.4))
    both_blobs = _blobs(both_up)
    exchanged = [[b[0], b[2], b[1]] for b in both_blobs]
    a = term.log_likelihood(both_up[None], _obs(both_blobs))
    np.testing.assert_array_equal(term.log_likelihood(both_up[None], _obs(exchanged)), a)


def test_missing_and_false_blobs_cost_a_fixed_amount():
    term = Hands2DTerm(MODEL, miss=3.0)
    cloud = np.stack([TRUE, SWAPPED])
    full = term.log_likelihood(cloud, _obs(_blobs(TRUE)))
    # the left hand hidden in both cameras: the true pose pays one miss per camera, no more
    hidden = term.log_likelihood(cloud, _obs(_blobs(TRUE, ("head", "r_hand"))))
    assert hidden[0] == pytest.approx(full[0] - 2 * 3.0, abs=1e-6)
    assert hidden[0] > hidden[1]
    # a false blob far from the body changes no particle's score
    far = SimpleNamespace(center=np.array([2.0, 3.0]), area=30.0, score=0.8, kind="blob")
    false = [b + [far] for b in _blobs(TRUE)]
    np.testing.assert_allclose(term.log_likelihood(cloud, _obs(false)), full, atol=1e-9)


def test_torso_blobs_are_skipped_and_no_blobs_give_nothing():
    big = SimpleNamespace(center=np.array([80.0, 60.0]), area=900.0, score=1.0, kind="large")
    small = SimpleNamespace(center=np.array([10.0, 20.0]), area=20.0, score=0.5, kind="part")
    np.testing.assert_array_equal(blob_centres([big, small], 7), [[10.0, 20.0]])
    term = Hands2DTerm(MODEL)
    cloud = np.stack([TRUE, TURNED])
    np.testing.assert_array_equal(term.log_likelihood(cloud, _obs(None)), 0.0)
    empty = term.log_likelihood(cloud, _obs([[], []]))
    assert empty[0] == empty[1]


def test_the_tracker_reads_the_blobs_only_without_learned_keypoints():
    hyp = SimpleNamespace(head=_parts(TRUE)[0], l_hand=_parts(TRUE)[2], r_hand=_parts(TRUE)[1])  # labels wrong
    sil = [np.zeros((SIZE[1], SIZE[0]), np.float32) for _ in RIG]
    blobs = _blobs(TRUE)
    tracker = Tracker(RIG, 25.0, TrackerConfig(particles=50))
    assert "hands2d" in tracker.likelihood.terms
    obs = tracker.observation(sil, [hyp], None, [], blobs)
    assert obs.cues["hands2d"] == blobs and obs.cues["parts"] == []
    # the learned keypoints' modes (``both``) are left as they were
    obs = tracker.observation(sil, [hyp], None, [None, None], blobs)
    assert "hands2d" not in obs.cues and len(obs.cues["parts"]) == 1
    added = Tracker(RIG, 25.0, TrackerConfig(particles=50, hands2d="add")).observation(sil, [hyp], None, [], blobs)
    assert added.cues["hands2d"] == blobs and len(added.cues["parts"]) == 1
    off = Tracker(RIG, 25.0, TrackerConfig(particles=50, hands2d="off"))
    assert "hands2d" not in off.likelihood.terms
    assert "hands2d" not in off.observation(sil, [hyp], None, [], blobs).cues
    # no blob in any camera (the oracle's cues): the labelled parts term as before
    none = tracker.observation(sil, [hyp], None, [], [[], []])
    assert "hands2d" not in none.cues and len(none.cues["parts"]) == 1
    with pytest.raises(ValueError, match="TrackerConfig.hands2d"):
        TrackerConfig(hands2d="maybe")


def test_default_likelihood_has_the_term_only_when_asked():
    assert "hands2d" not in default_likelihood(MODEL).terms
    assert isinstance(default_likelihood(MODEL, hands2d=True).terms["hands2d"], Hands2DTerm)


def test_the_compiled_assignment_is_the_best_of_all_assignments():
    """Against an exhaustive enumeration in numpy, with blobs close together (several choices per part)."""
    import itertools

    term = Hands2DTerm(MODEL)
    rng = np.random.default_rng(0)
    states = TRUE + rng.normal(0.0, 0.1, (30, MODEL.n_dof))
    blobs = [b + [SimpleNamespace(center=b[0].center + [4.0, 3.0], area=10.0, score=1.0)] for b in _blobs(TRUE)]
    obs = _obs(blobs)
    expected = np.zeros(len(states))
    parts = np.stack([_parts(x) for x in states])
    for cam, cam_blobs in zip(RIG, blobs):
        centres = blob_centres(cam_blobs, term.max_blobs)
        uv, depth = cam.project(parts, return_depth=True)
        s2 = (0.5 * (cam.K[0, 0] + cam.K[1, 1]) * term.sigma / depth) ** 2
        for i in range(len(states)):
            best = -np.inf
            for a in itertools.product(range(-1, len(centres)), repeat=3):
                used = [k for k in a if k >= 0]
                if len(set(used)) < len(used):
                    continue
                score = sum(
                    -term.miss if k < 0 else -np.sum((uv[i, j] - centres[k]) ** 2) / (2 * s2[i, j])
                    for j, k in enumerate(a)
                )
                best = max(best, score)
            expected[i] += best
    np.testing.assert_allclose(term.log_likelihood(states, obs), expected, atol=1e-9)

"""Pose2Sim projects: trial and session folders as inputs, Pose2Sim's marker names for the TRC and C3D.

Folders
-------
Pose2Sim (Pagnon et al., "Pose2Sim: an open-source Python package for
multiview markerless kinematics", JOSS 7(77) 4362, 2022; its README,
"Structure of a project") lays a project out as::

    Session/                      (optional level: several trials sharing a calibration)
      Config.toml
      calibration/Calib*.toml
      Trial_1/
        Config.toml
        videos/<camera>.mp4
      Trial_2/ ...

or as one trial folder holding ``Config.toml``, ``calibration/`` and
``videos/`` together (the shipped ``ambicap/data/real/pose2sim_balancing``
is one, without ``Config.toml``). :func:`find_trial_calibration` finds the
calibration of such a folder: the first of ``calibration/*.toml``,
``calibration/*.qca.txt``, ``Calib*.toml`` in the folder (the order of
:func:`ambicap.app.batch.resolve_input`), else, when the folder holds a
``Config.toml`` (so it is a Pose2Sim trial, not any folder), the same in
its parent and grandparent (the session). A parent's calibration is looked
for only below a ``Config.toml`` so that an unrelated calibration higher up
the disk is never picked up. ``Config.toml`` is not read otherwise: ambicap
takes the frame rate from the videos and the cameras from the calibration
(matched with the video names by :mod:`ambicap.io.naming`).
:func:`session_trials` lists the trials of a session folder, so that
``ambicap track SESSION`` can say which trial folders to give.

Marker names and places
-----------------------
``--marker-names pose2sim`` writes the TRC and C3D markers under the names
of Pose2Sim's HALPE_26 body model (``Pose2Sim/skeletons.py``; its OpenSim
marker set ``Markers_Halpe26.xml`` for ``Model_Pose2Sim.osim``), each where
that model expects it, so that Pose2Sim's and OpenSim's tools, and
``ambicap kinematics`` (:mod:`ambicap.app.kinematics`), find them
(:data:`POSE2SIM_NAMES`, :func:`marker_points`). Where each one comes from:

=================================  ==============================  ==========================================
Pose2Sim marker                    ambicap                         placed
=================================  ==============================  ==========================================
Hip, LHip, RHip                    pelvis, l_hip, r_hip            estimated keypoints (joint centres)
Neck, L/RShoulder, L/RElbow,       neck, l_shoulder, ...           estimated keypoints
L/RWrist, L/RKnee, L/RAnkle
Head                               head                            the top of the head: the head centre plus
                                                                   :data:`HEAD_TOP` head radii along the
                                                                   torso's up axis (the model's head segment
                                                                   ends there)
Nose                               head                            on the face: the head centre plus
                                                                   :data:`NOSE_FRONT` head radii forward
L/RHeel                            foot                            the back of the flat foot on the ankle
                                                                   (:func:`ambicap.likelihood.keypoints.foot_points`),
                                                                   or the learned heel where triangulated
L/RBigToe                          foot                            the tip of the foot, :data:`BIG_TOE_MEDIAL`
                                                                   foot radii to the inside, or the learned
                                                                   foot index where triangulated
L/RSmallToe                        foot                            :data:`SMALL_TOE_BACK` foot lengths behind
                                                                   the big toe and :data:`SMALL_TOE_LATERAL`
                                                                   foot radii to the outside of the foot axis
=================================  ==============================  ==========================================

The keypoint markers are measured (the tracked body's joints); Head, Nose and
the feet are placed by the body model from the estimated state (its head's
size and orientation, its shins' heading), except the heels and toes that the
learned cue saw: MediaPipe's heel and foot-index landmarks, triangulated
(:func:`measured_feet`), replace the model's heel and big toe where at least
two cameras see them confidently and they lie within :data:`FEET_GATE_M` of
the model's (the small toe then moves with the big toe). Pose2Sim's eyes and
ears have no counterpart and are absent; the hand centres have no Pose2Sim
marker. ``joints.csv`` keeps all 17 keypoints under ambicap's names whatever
the naming.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..body.keypoints import KEYPOINTS
from .errors import InputError

__all__ = [
    "MARKER_NAMINGS",
    "POSE2SIM_MARKERS",
    "POSE2SIM_NAMES",
    "find_trial_calibration",
    "marker_names",
    "marker_points",
    "measured_feet",
    "session_trials",
]

#: the values of ``--marker-names``
MARKER_NAMINGS = ("ambicap", "pose2sim")

#: ambicap keypoint -> Pose2Sim (HALPE_26) marker of the markers that are keypoints
POSE2SIM_MARKERS: dict[str, str] = {
    "pelvis": "Hip",
    "neck": "Neck",
    "l_shoulder": "LShoulder",
    "l_elbow": "LElbow",
    "l_wrist": "LWrist",
    "r_shoulder": "RShoulder",
    "r_elbow": "RElbow",
    "r_wrist": "RWrist",
    "l_hip": "LHip",
    "l_knee": "LKnee",
    "l_ankle": "LAnkle",
    "r_hip": "RHip",
    "r_knee": "RKnee",
    "r_ankle": "RAnkle",
}

#: the markers of ``--marker-names pose2sim``, in the order of the TRC and C3D (Pose2Sim's HALPE_26 tree)
POSE2SIM_NAMES: tuple[str, ...] = (
    "Hip",
    "RHip",
    "RKnee",
    "RAnkle",
    "RBigToe",
    "RSmallToe",
    "RHeel",
    "LHip",
    "LKnee",
    "LAnkle",
    "LBigToe",
    "LSmallToe",
    "LHeel",
    "Neck",
    "Head",
    "Nose",
    "RShoulder",
    "RElbow",
    "RWrist",
    "LShoulder",
    "LElbow",
    "LWrist",
)

#: the top of the head above its centre, in head radii (the end of the model's head segment)
HEAD_TOP = 1.2
#: the nose ahead of the head centre, in head radii (the front of the model's head at the centre's height)
NOSE_FRONT = 1.0
#: the big toe inside the foot's axis, in foot radii
BIG_TOE_MEDIAL = 0.3
#: the small toe behind the big toe, in foot lengths, and outside the foot's axis, in foot radii
SMALL_TOE_BACK = 0.17
SMALL_TOE_LATERAL = 0.8
#: a triangulated learned heel or toe farther than this from the model's (m) is not used
FEET_GATE_M = 0.12

#: how many folder levels above a trial (with a ``Config.toml``) are searched for its calibration
PARENT_LEVELS = 2

_KP = {k: i for i, k in enumerate(KEYPOINTS)}


def marker_names(naming: str = "ambicap") -> tuple[str, ...]:
    """The marker names of a TRC/C3D under ``naming``.

    ``"ambicap"``: the 17 keypoints under their own names; ``"pose2sim"``: :data:`POSE2SIM_NAMES`.
    Raises :class:`~ambicap.io.InputError` (``field="marker_names"``) for another naming.
    """
    if naming == "ambicap":
        return tuple(KEYPOINTS)
    if naming == "pose2sim":
        return POSE2SIM_NAMES
    raise InputError(
        f"unknown marker naming {naming!r}: choose one of {', '.join(MARKER_NAMINGS)}", field="marker_names"
    )


def model_feet(model, pose) -> dict[str, np.ndarray]:
    """The model's ``{L,R}{Heel,BigToe,SmallToe}`` of a :class:`~ambicap.body.model.Pose`: name -> (N, 3), m.

    The flat foot on each ankle of :func:`ambicap.likelihood.keypoints.foot_points` (heel, toe tip),
    the toes moved inside and outside along the horizontal across the foot.
    """
    from ambicap.likelihood.keypoints import foot_points

    d = model.dimensions
    fp = foot_points(model, pose)  # (N, 4, 3): l_heel, l_toe, r_heel, r_toe
    out = {}
    up = np.array([0.0, 0.0, 1.0])
    for side, k, s in (("L", 0, 1.0), ("R", 2, -1.0)):
        heel, toe = fp[:, k], fp[:, k + 1]
        fwd = toe - heel
        fwd[:, 2] = 0.0
        fwd /= np.maximum(np.linalg.norm(fwd, axis=-1, keepdims=True), 1e-12)
        outward = s * np.cross(up, fwd)  # the subject's left for the left foot, right for the right
        out[f"{side}Heel"] = heel
        out[f"{side}BigToe"] = toe - BIG_TOE_MEDIAL * d.foot_radius * outward
        out[f"{side}SmallToe"] = toe - SMALL_TOE_BACK * d.foot * fwd + SMALL_TOE_LATERAL * d.foot_radius * outward
    return out


def marker_points(naming: str, model, states, feet=None) -> np.ndarray:
    """The markers of ``naming`` (:func:`marker_names`) of states ``(N, D)`` (or ``(D,)``): ``(N, M, 3)``, world, m.

    feet : ``(N, 4, 3)`` measured :data:`~ambicap.body.keypoints.FOOT_POINTS` (l_heel, l_toe, r_heel,
        r_toe; NaN where not measured, :func:`measured_feet`), or None: the model's feet. A measured
        point replaces the model's heel or big toe (the small toe moves with the big toe).
    The upper-body model's leg markers are NaN.
    """
    names = marker_names(naming)
    x = np.atleast_2d(np.asarray(states, float))
    pose = model.forward(x)
    if naming == "ambicap":
        return pose.joints
    j = pose.joints
    n = len(x)
    pts = {v: j[:, _KP[k]] for k, v in POSE2SIM_MARKERS.items()}
    d = model.dimensions
    root = pose.rotations[:, 0]  # (N, 3, 3): the torso's axes (x forward, z up) as columns
    head = j[:, _KP["head"]]
    pts["Head"] = head + HEAD_TOP * d.head_radius * root[:, :, 2]
    pts["Nose"] = head + NOSE_FRONT * d.head_radius * root[:, :, 0]
    if model.kind == "full":
        pts.update(model_feet(model, pose))
        if feet is not None:
            f = np.asarray(feet, float).reshape(n, 4, 3)
            for k, (side, part) in enumerate((("L", "Heel"), ("L", "BigToe"), ("R", "Heel"), ("R", "BigToe"))):
                name = side + part
                ok = np.isfinite(f[:, k]).all(-1) & (np.linalg.norm(f[:, k] - pts[name], axis=-1) < FEET_GATE_M)
                shift = np.where(ok[:, None], f[:, k] - pts[name], 0.0)
                pts[name] = pts[name] + shift
                if part == "BigToe":
                    pts[side + "SmallToe"] = pts[side + "SmallToe"] + shift
    else:
        nan = np.full((n, 3), np.nan)
        for side in "LR":
            for part in ("Heel", "BigToe", "SmallToe"):
                pts[side + part] = nan
    return np.stack([pts[m] for m in names], axis=1)


def measured_feet(rig, keypoints3d, min_confidence: float = 0.5) -> np.ndarray | None:
    """The learned heels and toes of one frame triangulated: ``(4, 3)`` world m (NaN: fewer than two views), or None.

    rig : the cameras of the detections (the pipeline's working rig);
    keypoints3d : the frame's :class:`~ambicap.cues.keypoints3d.Keypoints3D` (its detections, left/right
        swaps repaired), or None. Views below ``min_confidence`` are left out (a linear triangulation of
        the others). None when no detection has feet.
    """
    if keypoints3d is None:
        return None
    dets = keypoints3d.repaired()
    if not any(d is not None and getattr(d, "feet_xy", None) is not None for d in dets):
        return None
    xy = np.full((len(dets), 4, 2), np.nan)
    ok = np.zeros((len(dets), 4), bool)
    for c, d in enumerate(dets):
        if d is None or getattr(d, "feet_xy", None) is None:
            continue
        xy[c] = d.feet_xy
        ok[c] = (np.asarray(d.feet_confidence, float) >= min_confidence) & np.isfinite(xy[c]).all(-1)
    X, _ = rig.triangulate(np.where(ok[..., None], xy, 0.0), ok)
    X = np.asarray(X, float)
    X[ok.sum(0) < 2] = np.nan
    return X


def frame_markers(naming: str, pipeline, frame) -> tuple[np.ndarray | None, np.ndarray | None]:
    """One tracked frame's markers ``(M, 3)`` (world, m; None without estimate) and its measured feet.

    pipeline : the run's :class:`~ambicap.Pipeline` (its model and working rig); frame : the collectors'
    :class:`~ambicap.app.collectors.FrameRecord`. The feet ``(4, 3)`` (NaN where not seen) are those of
    :func:`measured_feet`, or None (another naming, no estimate, no learned feet).
    """
    if frame.state is None:
        return None, None
    if naming == "ambicap":
        return np.asarray(frame.joints, float), None
    feet = measured_feet(pipeline.working_rig, getattr(frame.step, "keypoints3d", None))
    return marker_points(naming, pipeline.model, frame.state, feet)[0], feet


def _calibrations_in(folder: Path) -> list[Path]:
    calib_dir = folder / "calibration"
    found: list[Path] = []
    if calib_dir.is_dir():
        found += sorted(calib_dir.glob("*.toml")) + sorted(calib_dir.glob("*.qca.txt"))
    return found + sorted(folder.glob("Calib*.toml"))


def find_trial_calibration(folder) -> Path | None:
    """The calibration file of a Pose2Sim trial or session ``folder``, or None (see the module docstring)."""
    here = Path(folder)
    found = _calibrations_in(here)
    if found:
        return found[0]
    if not (here / "Config.toml").is_file():
        return None
    parent = here.resolve()
    for _ in range(PARENT_LEVELS):
        parent = parent.parent
        found = _calibrations_in(parent)
        if found:
            return found[0]
    return None


def session_trials(folder) -> list[Path]:
    """The trial folders (sub-folders with ``videos/``) of a Pose2Sim session ``folder``, sorted by name."""
    here = Path(folder)
    if not here.is_dir():
        return []
    return sorted(p for p in here.iterdir() if p.is_dir() and (p / "videos").is_dir())


def trial_summary(trials: Sequence[Path]) -> str:
    """``"a, b, c"`` (at most five names, then a count) for messages."""
    names = [p.name for p in trials]
    return ", ".join(names[:5]) + (f" and {len(names) - 5} more" if len(names) > 5 else "")

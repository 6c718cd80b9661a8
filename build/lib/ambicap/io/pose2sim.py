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

Marker names
------------
``--marker-names pose2sim`` writes the TRC and C3D markers under the names
of Pose2Sim's HALPE_26 / COCO body models (``Pose2Sim/skeletons.py``), so
that Pose2Sim's and OpenSim's tools (the ``Model_Pose2Sim_*.osim`` marker
sets) find them (:data:`POSE2SIM_MARKERS`, :func:`marker_set`). The mapping:

=============  ==========  =================================================
ambicap        Pose2Sim    note
=============  ==========  =================================================
pelvis         Hip         HALPE's mid-hip point
neck           Neck
head           Head        ambicap's head is the head centre, HALPE's
                           ``Head`` the top of the head: ~0.1 m apart
l_shoulder     LShoulder   likewise for elbow, wrist, hip, knee, ankle,
...                        and ``R*`` for the right side
l_hand         (none)      hand centre: no body-model marker; left out
r_hand         (none)      idem
=============  ==========  =================================================

Pose2Sim's Nose, BigToe, SmallToe and Heel markers have no ambicap
keypoint and are absent. ``joints.csv`` keeps all 17 keypoints under
ambicap's names whatever the naming.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from ..body.keypoints import KEYPOINTS
from .errors import InputError

__all__ = [
    "MARKER_NAMINGS",
    "POSE2SIM_MARKERS",
    "find_trial_calibration",
    "marker_set",
    "session_trials",
]

#: the values of ``--marker-names``
MARKER_NAMINGS = ("ambicap", "pose2sim")

#: ambicap keypoint -> Pose2Sim (HALPE_26 / COCO) marker; keypoints absent here have no Pose2Sim name
POSE2SIM_MARKERS: dict[str, str] = {
    "pelvis": "Hip",
    "neck": "Neck",
    "head": "Head",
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

#: how many folder levels above a trial (with a ``Config.toml``) are searched for its calibration
PARENT_LEVELS = 2


def marker_set(naming: str = "ambicap") -> tuple[tuple[int, ...], tuple[str, ...]]:
    """The markers of a TRC/C3D under ``naming``: indices into :data:`~ambicap.body.KEYPOINTS` and their names.

    ``"ambicap"``: the 17 keypoints under their own names; ``"pose2sim"``: the 15 that
    have a Pose2Sim name (:data:`POSE2SIM_MARKERS`), in ambicap's order. Points of shape
    ``(17, 3)`` give the written markers as ``points[list(indices)]``.
    Raises :class:`~ambicap.io.InputError` (``field="marker_names"``) for another naming.
    """
    if naming == "ambicap":
        return tuple(range(len(KEYPOINTS))), tuple(KEYPOINTS)
    if naming == "pose2sim":
        kept = [i for i, k in enumerate(KEYPOINTS) if k in POSE2SIM_MARKERS]
        return tuple(kept), tuple(POSE2SIM_MARKERS[KEYPOINTS[i]] for i in kept)
    raise InputError(
        f"unknown marker naming {naming!r}: choose one of {', '.join(MARKER_NAMINGS)}", field="marker_names"
    )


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

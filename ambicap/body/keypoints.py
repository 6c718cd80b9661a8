"""The named keypoints that every part of ambicap reports, in this order.

Ground truth, tracker outputs (``joints.csv``, TRC, BVH) and evaluation all use
this list and order so that arrays of shape ``(..., 17, 3)`` can be compared
directly. ``head`` is the centre of the head and ``l_hand``/``r_hand`` the
centre of the hand (not the wrist). "Left" is the subject's left.
"""

from __future__ import annotations

KEYPOINTS: tuple[str, ...] = (
    "pelvis",
    "neck",
    "head",
    "l_shoulder",
    "l_elbow",
    "l_wrist",
    "l_hand",
    "r_shoulder",
    "r_elbow",
    "r_wrist",
    "r_hand",
    "l_hip",
    "l_knee",
    "l_ankle",
    "r_hip",
    "r_knee",
    "r_ankle",
)

KEYPOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(KEYPOINTS)}

#: Index permutation of :data:`KEYPOINTS` exchanging the subject's left and right (``l_*`` <-> ``r_*``).
LR_SWAP: tuple[int, ...] = tuple(
    KEYPOINT_INDEX[("r_" if k[0] == "l" else "l_") + k[2:]] if k.startswith(("l_", "r_")) else i
    for i, k in enumerate(KEYPOINTS)
)

#: The feet's points of a detector that gives them (MediaPipe's heels and foot indices), after the 17.
FOOT_POINTS: tuple[str, ...] = ("l_heel", "l_toe", "r_heel", "r_toe")
#: Index permutation of :data:`FOOT_POINTS` exchanging left and right.
FOOT_SWAP: tuple[int, ...] = (2, 3, 0, 1)

#: Keypoints that exist in the upper-body (14-DOF) model; the leg keypoints
#: below the hips are NaN there.
UPPER_BODY_KEYPOINTS: tuple[str, ...] = tuple(
    k for k in KEYPOINTS if k not in ("l_knee", "l_ankle", "r_knee", "r_ankle")
)

#: Pairs of keypoints joined by a bone, for drawing skeletons.
BONES: tuple[tuple[str, str], ...] = (
    ("pelvis", "neck"),
    ("neck", "head"),
    ("neck", "l_shoulder"),
    ("l_shoulder", "l_elbow"),
    ("l_elbow", "l_wrist"),
    ("l_wrist", "l_hand"),
    ("neck", "r_shoulder"),
    ("r_shoulder", "r_elbow"),
    ("r_elbow", "r_wrist"),
    ("r_wrist", "r_hand"),
    ("pelvis", "l_hip"),
    ("l_hip", "l_knee"),
    ("l_knee", "l_ankle"),
    ("pelvis", "r_hip"),
    ("r_hip", "r_knee"),
    ("r_knee", "r_ankle"),
)

BONE_INDEX: tuple[tuple[int, int], ...] = tuple((KEYPOINT_INDEX[a], KEYPOINT_INDEX[b]) for a, b in BONES)


def keypoint_columns(suffixes: tuple[str, ...] = ("x", "y", "z")) -> list[str]:
    """Column names ``pelvis_x, pelvis_y, pelvis_z, neck_x, ...`` for CSV files."""
    return [f"{k}_{s}" for k in KEYPOINTS for s in suffixes]

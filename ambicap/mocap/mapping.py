"""Map mocap skeletons onto the 17 ambicap keypoints and measure body dimensions.

Keypoints
---------
Each skeleton family names the joints that give our keypoints directly
(neck, shoulders, elbows, wrists, hips, knees, ankles). The others are built:

* ``pelvis``: midpoint of the two hip joints, which is what the body model
  calls its root (the BVH root is often elsewhere: DAZ's ``hip`` sits about
  10 cm above the hip joints). TUM has no hip joints; its root ``hip`` is used.
* ``neck``: the base-of-neck joint. CMU-MB's ``Neck`` sits 7 cm below its
  shoulder joints (mid thorax), so its ``Neck1`` is used.
* ``head``: the centre of the head. Where the head joint has an end site at
  the top of the skull (CMU-MB) it is the midpoint of joint and end site.
  Where the skeleton has eyes (DAZ with eyes, CC rig) it is the eye midpoint
  projected onto the neck -> head-joint axis: eye height, on the axis of the
  neck, i.e. behind the eyes. DAZ files without eyes have a placeholder end
  site, so the head joint is moved 8.76 cm (the eye-based value of the DAZ
  figure, scaled by upper-arm length) along that axis. TUM's ``head`` point
  is not an anatomical joint (it lies far above and behind the neck; see
  ``docs/decisions/accuracy.md``, "Mocap keypoints"), so the TUM head keypoint is NaN.
* ``hand``: the body model puts the hand keypoint on the forearm axis at
  ``wrist + hand_center * hand`` (no wrist joint), so the mocap hand keypoint
  is built the same way, ``wrist + hand_center * hand * unit(wrist - elbow)``,
  with the template hand length scaled by the clip's forearm length. Using the
  real hand bones would add wrist flexion the model cannot follow.

Dimensions
----------
:func:`dimensions_from_keypoints` takes the median over the clip of each
segment length (robust to the occasional bad frame). The rigid torso of the
model puts the neck straight above the pelvis and the shoulders
``shoulder_drop`` below the neck along the same axis, so the drop is measured
as ``(neck - mid_shoulder) · unit(neck - pelvis)``. Radii and the lengths the
keypoints do not measure (foot, ankle height) are the template's scaled by the
ratio of the measured to the template body size (sum of the measured chain
lengths). Skeleton families are from ``/work/shared/data/mocap/SOURCES.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ambicap.body import DEFAULT_DIMENSIONS, KEYPOINT_INDEX, KEYPOINTS, BodyDimensions

from .clip import MocapClip
from .errors import MocapError

_DIRECT = (
    "neck",
    "l_shoulder",
    "l_elbow",
    "l_wrist",
    "r_shoulder",
    "r_elbow",
    "r_wrist",
    "l_hip",
    "l_knee",
    "l_ankle",
    "r_hip",
    "r_knee",
    "r_ankle",
)


@dataclass(frozen=True)
class FamilySpec:
    """How one skeleton family maps onto the keypoints.

    joints : keypoint name -> BVH joint name for the directly mapped keypoints
        (legs absent for upper-body skeletons).
    pelvis : joints whose midpoint is the pelvis keypoint.
    head : head joint; ``head_top`` its end site, or ``eyes`` two eye joints.
    units_m : metres per file unit; ``start_frame`` first usable frame.
    """

    name: str
    joints: dict
    pelvis: tuple
    head: str
    head_top: str | None
    eyes: tuple | None
    units_m: float
    start_frame: int
    has_legs: bool = True
    head_extend_m: float = 0.0
    head_valid: bool = True


def _sided(left: dict, right_of) -> dict:
    out = dict(left)
    for k, v in left.items():
        if k.startswith("l_"):
            out["r_" + k[2:]] = right_of(v)
    return out


FAMILIES: dict[str, FamilySpec] = {
    # CMU ASF unit = 1/0.45 inch.
    "cmu_mb": FamilySpec(
        "cmu_mb",
        _sided(
            {
                "neck": "Neck1",
                "l_shoulder": "LeftArm",
                "l_elbow": "LeftForeArm",
                "l_wrist": "LeftHand",
                "l_hip": "LeftUpLeg",
                "l_knee": "LeftLeg",
                "l_ankle": "LeftFoot",
            },
            lambda v: v.replace("Left", "Right"),
        ),
        ("LeftUpLeg", "RightUpLeg"),
        "Head",
        "Head_End",
        None,
        0.0254 / 0.45,
        1,
    ),
    # The DAZ-friendly cgspeed conversions come with and without eyes/fingers.
    "daz": FamilySpec(
        "daz",
        _sided(
            {
                "neck": "neck",
                "l_shoulder": "lShldr",
                "l_elbow": "lForeArm",
                "l_wrist": "lHand",
                "l_hip": "lThigh",
                "l_knee": "lShin",
                "l_ankle": "lFoot",
            },
            lambda v: "r" + v[1:],
        ),
        ("lThigh", "rThigh"),
        "head",
        "head_End",
        ("leftEye", "rightEye"),
        0.01,
        5,
        head_extend_m=0.0876,
    ),
    "cc_rig": FamilySpec(
        "cc_rig",
        _sided(
            {
                "neck": "CC_Base_NeckTwist01",
                "l_shoulder": "CC_Base_L_Upperarm",
                "l_elbow": "CC_Base_L_Forearm",
                "l_wrist": "CC_Base_L_Hand",
                "l_hip": "CC_Base_L_Thigh",
                "l_knee": "CC_Base_L_Calf",
                "l_ankle": "CC_Base_L_Foot",
            },
            lambda v: v.replace("_L_", "_R_"),
        ),
        ("CC_Base_L_Thigh", "CC_Base_R_Thigh"),
        "CC_Base_Head",
        None,
        ("CC_Base_L_Eye", "CC_Base_R_Eye"),
        0.01,
        0,
    ),
    "tum": FamilySpec(
        "tum",
        _sided(
            {"neck": "neck", "l_shoulder": "left_upper_arm", "l_elbow": "left_forearm", "l_wrist": "left_hand"},
            lambda v: v.replace("left", "right"),
        ),
        ("hip",),
        "head",
        "head_End",
        None,
        0.001,
        0,
        has_legs=False,
        head_valid=False,
    ),
}


def _required(spec: FamilySpec) -> set[str]:
    return set(spec.joints.values()) | set(spec.pelvis) | {spec.head}


def detect_family(joint_names, path: str | Path = "<clip>") -> str:
    """The skeleton family whose required joints are all present.

    Raises
    ------
    MocapError : no family matches (the message names the file and the
        closest family's missing joints).
    """
    names = set(joint_names)
    best: str | None = None
    best_missing: set[str] = set()
    for key, spec in FAMILIES.items():
        missing = _required(spec) - names
        if not missing:
            return key
        if best is None or len(missing) < len(best_missing):
            best, best_missing = key, missing
    raise MocapError(
        f"{path}: skeleton joints cannot be mapped to keypoints "
        f"(closest family {best!r} lacks {', '.join(sorted(best_missing)[:5])})"
    )


def _get(clip: MocapClip, name: str) -> np.ndarray:
    return clip.positions[:, clip.joint_names.index(name)]


def pelvis_trajectory(clip: MocapClip) -> np.ndarray:
    """(T, 3) pelvis keypoint of a clip, m."""
    spec = FAMILIES[clip.family]
    return np.mean([_get(clip, j) for j in spec.pelvis], axis=0)


def arm_length(clip: MocapClip) -> float:
    """Median left shoulder-elbow plus elbow-wrist length over the clip, m."""
    j = FAMILIES[clip.family].joints
    sh, el, wr = (_get(clip, j[k]) for k in ("l_shoulder", "l_elbow", "l_wrist"))
    return float(np.median(np.linalg.norm(el - sh, axis=-1)) + np.median(np.linalg.norm(wr - el, axis=-1)))


def clip_keypoints(clip: MocapClip, hand_center: float = DEFAULT_DIMENSIONS.hand_center) -> np.ndarray:
    """The 17 keypoints of a clip (see module notes).

    Parameters
    ----------
    clip : loaded clip with a known ``family``.
    hand_center : fraction of the hand length at which the hand keypoint sits.

    Returns
    -------
    (T, 17, 3) keypoints in :data:`ambicap.body.KEYPOINTS` order, m; NaN for
    keypoints the skeleton lacks (TUM legs and hips).
    """
    spec = FAMILIES[clip.family]
    names = set(clip.joint_names)
    kp = np.full((clip.n_frames, len(KEYPOINTS), 3), np.nan)
    for k, j in spec.joints.items():
        kp[:, KEYPOINT_INDEX[k]] = _get(clip, j)
    kp[:, KEYPOINT_INDEX["pelvis"]] = pelvis_trajectory(clip)

    head = _get(clip, spec.head)
    axis = _unit(head - kp[:, KEYPOINT_INDEX["neck"]])
    if not spec.head_valid:
        pass
    elif spec.head_top and spec.head_top in names and _is_head_top(head, _get(clip, spec.head_top), axis):
        kp[:, KEYPOINT_INDEX["head"]] = 0.5 * (head + _get(clip, spec.head_top))
    elif spec.eyes and all(e in names for e in spec.eyes):
        eyes = 0.5 * (_get(clip, spec.eyes[0]) + _get(clip, spec.eyes[1]))
        kp[:, KEYPOINT_INDEX["head"]] = head + np.sum((eyes - head) * axis, -1, keepdims=True) * axis
    else:
        # No usable top or eyes: extend the neck axis by the family's head
        # centre offset, scaled with the skeleton (DAZ without eyes).
        size = np.median(
            np.linalg.norm(kp[:, KEYPOINT_INDEX["l_shoulder"]] - kp[:, KEYPOINT_INDEX["l_elbow"]], axis=-1)
        )
        kp[:, KEYPOINT_INDEX["head"]] = head + spec.head_extend_m * (size / _DAZ_UPPER_ARM_M) * axis

    for s in ("l", "r"):
        el, wr = kp[:, KEYPOINT_INDEX[f"{s}_elbow"]], kp[:, KEYPOINT_INDEX[f"{s}_wrist"]]
        forearm = np.linalg.norm(wr - el, axis=-1)
        hand_len = DEFAULT_DIMENSIONS.hand * np.median(forearm) / DEFAULT_DIMENSIONS.forearm
        kp[:, KEYPOINT_INDEX[f"{s}_hand"]] = wr + hand_center * hand_len * _unit(wr - el)
    return kp


# Upper arm of the DAZ figure, the reference size of ``head_extend_m``.
_DAZ_UPPER_ARM_M = 0.282


def _is_head_top(head: np.ndarray, top: np.ndarray, axis: np.ndarray) -> bool:
    # Some end sites are placeholders (TUM: zero offset; DAZ without eyes: 1 cm
    # sideways), which say nothing about the top of the head.
    d = top - head
    along = np.median(np.sum(d * axis, -1))
    return bool(along > 0.03 and along > 0.7 * np.median(np.linalg.norm(d, axis=-1)))


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _median_dist(kp: np.ndarray, a: str, b: str) -> float:
    d = np.linalg.norm(kp[:, KEYPOINT_INDEX[a]] - kp[:, KEYPOINT_INDEX[b]], axis=-1)
    d = d[np.isfinite(d)]
    return float(np.median(d)) if d.size else float("nan")


def dimensions_from_keypoints(keypoints: np.ndarray, template: BodyDimensions = DEFAULT_DIMENSIONS) -> BodyDimensions:
    """Body dimensions measured from keypoints (median over frames).

    Parameters
    ----------
    keypoints : (T, 17, 3) keypoints, m (NaN where missing; missing legs or
        hips keep the template's scaled values).
    template : proportions for what the keypoints cannot measure.

    Returns
    -------
    BodyDimensions with the measured lengths.
    """
    kp = np.asarray(keypoints, float)
    if kp.ndim != 3 or kp.shape[1:] != (len(KEYPOINTS), 3):
        raise ValueError(f"keypoints must be (T, {len(KEYPOINTS)}, 3), got {kp.shape}")
    m = {}
    m["torso"] = _median_dist(kp, "pelvis", "neck")
    m["neck_to_head"] = _median_dist(kp, "neck", "head")
    m["shoulder_width"] = _median_dist(kp, "l_shoulder", "r_shoulder")
    m["upper_arm"] = 0.5 * (_median_dist(kp, "l_shoulder", "l_elbow") + _median_dist(kp, "r_shoulder", "r_elbow"))
    m["forearm"] = 0.5 * (_median_dist(kp, "l_elbow", "l_wrist") + _median_dist(kp, "r_elbow", "r_wrist"))
    hand = 0.5 * (_median_dist(kp, "l_wrist", "l_hand") + _median_dist(kp, "r_wrist", "r_hand"))
    m["hand"] = hand / template.hand_center
    m["hip_width"] = _median_dist(kp, "l_hip", "r_hip")
    m["thigh"] = 0.5 * (_median_dist(kp, "l_hip", "l_knee") + _median_dist(kp, "r_hip", "r_knee"))
    m["shin"] = 0.5 * (_median_dist(kp, "l_knee", "l_ankle") + _median_dist(kp, "r_knee", "r_ankle"))
    up = _unit(kp[:, KEYPOINT_INDEX["neck"]] - kp[:, KEYPOINT_INDEX["pelvis"]])
    mid_sh = 0.5 * (kp[:, KEYPOINT_INDEX["l_shoulder"]] + kp[:, KEYPOINT_INDEX["r_shoulder"]])
    drop = np.sum((kp[:, KEYPOINT_INDEX["neck"]] - mid_sh) * up, -1)
    drop = drop[np.isfinite(drop)]
    m["shoulder_drop"] = float(np.median(drop)) if drop.size else float("nan")

    # Overall size from whichever chains were measured.
    chain = ["torso", "upper_arm", "forearm"] + (["thigh", "shin"] if np.isfinite(m["thigh"] + m["shin"]) else [])
    ratio = sum(m[k] for k in chain) / sum(getattr(template, k) for k in chain)
    if not np.isfinite(ratio) or ratio <= 0:
        raise ValueError("keypoints do not measure the torso and arms")
    out = template.scaled_by(ratio)
    return out.replace(**{k: v for k, v in m.items() if np.isfinite(v)})

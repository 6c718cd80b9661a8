"""Joint angles for biomechanics from the 17 keypoints (degrees), in the spirit of the ISB recommendations.

Everything here is computed from the 3D keypoints of :data:`ambicap.body.KEYPOINTS` alone (world frame,
metres, Z up), so it applies equally to a tracker estimate, a ground truth or a triangulation. The
keypoints carry no segment's axial orientation, so the axial rotations (hip and shoulder internal/external
rotation, forearm pronation), the pelvis's own tilt and the ankle angles (no foot keypoint) are not given.

Frames
------
**Trunk frame** (one per frame), after the ISB axis names (Wu et al., J. Biomech. 35 (2002) 543 and 38 (2005)
981: X anterior, Y superior, Z to the subject's right):

* ``Z`` = unit(``r_hip - l_hip``), the hip line;
* ``Y`` = unit of ``neck - pelvis`` with its component along ``Z`` removed;
* ``X`` = ``Y x Z``, anterior.

The ISB pelvis and thorax frames need landmarks the keypoints lack (ASIS, PSIS, C7, sternum); this frame
shares the pelvis's medio-lateral axis and the thorax's long axis, so the hip angles below are those of the
thigh relative to the trunk (pelvis tilt and lumbar flexion together).

**Heading frame**: world ``Z`` up, ``right`` = the hip line made horizontal, ``forward`` = ``up x right``.

Angles (``ANGLES``, in this order, degrees)
-------------------------------------------
``l/r_knee_flexion``
    Angle between the thigh (hip to knee) and the shank (knee to ankle): 0 straight, 90 for a right angle.
    Unsigned (hyperextension reads as a small flexion).
``l/r_hip_flexion``
    Thigh (hip to knee) direction ``d`` in the trunk frame, its projection on the sagittal plane
    (``X``-``Y``): ``atan2(d.X, -d.Y)``; 0 with the thigh along the trunk, positive forward, negative behind
    (extension).
``l/r_hip_abduction``
    Angle of ``d`` out of the sagittal plane, ``atan2(d.L, |d_XY|)`` with ``L`` the side's outward
    direction (``+Z`` right, ``-Z`` left): positive away from the midline, negative across it (adduction).
    Flexion then abduction, the order of the ISB's hip joint coordinate system.
``l/r_shoulder_elevation``
    Angle between the upper arm (shoulder to elbow) and the trunk's ``-Y``: 0 hanging, 90 horizontal,
    180 overhead, in any plane of elevation (the second angle of the ISB's Y-X-Y humerus-to-thorax sequence).
``l/r_elbow_flexion``
    Angle between the upper arm (shoulder to elbow) and the forearm (elbow to wrist): 0 straight.
``trunk_lean``
    Angle between the trunk axis (pelvis to neck) and the world vertical, 0 upright.
``trunk_flexion``
    The trunk axis's forward tilt in the heading frame's sagittal plane, ``atan2(a.forward, a.up)``:
    positive leaning forward.
``trunk_lateral_lean``
    Its sideways tilt, ``atan2(a.right, |a_(forward, up)|)``: positive leaning to the subject's right.

A keypoint that is NaN (an upper-body model's legs, a frame without estimate) makes the angles that use it
NaN; so do degenerate segments (shorter than 1 mm).
"""

from __future__ import annotations

import numpy as np

from .keypoints import KEYPOINT_INDEX as _K

__all__ = ["ANGLES", "angle_columns", "joint_angles"]

#: Names of the angles of :func:`joint_angles`, in its output order.
ANGLES: tuple[str, ...] = (
    "l_knee_flexion",
    "r_knee_flexion",
    "l_hip_flexion",
    "r_hip_flexion",
    "l_hip_abduction",
    "r_hip_abduction",
    "l_shoulder_elevation",
    "r_shoulder_elevation",
    "l_elbow_flexion",
    "r_elbow_flexion",
    "trunk_lean",
    "trunk_flexion",
    "trunk_lateral_lean",
)

_MIN_LEN = 1e-3  # m: a shorter segment has no direction


def angle_columns() -> list[str]:
    """CSV column names: ``<angle>_deg``."""
    return [f"{a}_deg" for a in ANGLES]


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > _MIN_LEN, v / n, np.nan)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.sum(a * b, axis=-1)


def _between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle (rad) between vectors ``a`` and ``b`` (..., 3), by atan2 (accurate near 0 and pi)."""
    ua, ub = _unit(a), _unit(b)
    return np.arctan2(np.linalg.norm(np.cross(ua, ub), axis=-1), _dot(ua, ub))


def joint_angles(joints: np.ndarray) -> np.ndarray:
    """The angles of :data:`ANGLES` (module docstring) of keypoints.

    Parameters
    ----------
    joints : (..., 17, 3) keypoints of :data:`ambicap.body.KEYPOINTS`, metres, world frame with Z up.

    Returns
    -------
    (..., 13) angles in degrees, in the order of :data:`ANGLES`; NaN where a keypoint they need is NaN.
    """
    j = np.asarray(joints, float)
    if j.shape[-2:] != (len(_K), 3):
        raise ValueError(f"joints must have shape (..., {len(_K)}, 3), got {j.shape}")

    def p(name: str) -> np.ndarray:
        return j[..., _K[name], :]

    Z = _unit(p("r_hip") - p("l_hip"))
    axis = p("neck") - p("pelvis")
    Y = _unit(axis - _dot(axis, Z)[..., None] * Z)
    X = np.cross(Y, Z)
    out = []
    knee = [_between(p(f"{s}_knee") - p(f"{s}_hip"), p(f"{s}_ankle") - p(f"{s}_knee")) for s in "lr"]
    thigh = {s: _unit(p(f"{s}_knee") - p(f"{s}_hip")) for s in "lr"}
    flex = [np.arctan2(_dot(thigh[s], X), -_dot(thigh[s], Y)) for s in "lr"]
    abd = []
    for s, side in (("l", -1.0), ("r", 1.0)):
        d = thigh[s]
        sagittal = np.hypot(_dot(d, X), _dot(d, Y))
        abd.append(np.arctan2(side * _dot(d, Z), sagittal))
    elev = [_between(p(f"{s}_elbow") - p(f"{s}_shoulder"), -Y) for s in "lr"]
    elbow = [_between(p(f"{s}_elbow") - p(f"{s}_shoulder"), p(f"{s}_wrist") - p(f"{s}_elbow")) for s in "lr"]
    up = np.zeros_like(Z)
    up[..., 2] = 1.0
    right = _unit(Z * np.array([1.0, 1.0, 0.0]))
    forward = np.cross(up, right)
    a = _unit(axis)
    lean = _between(axis, up)
    trunk_flex = np.arctan2(_dot(a, forward), _dot(a, up))
    trunk_side = np.arctan2(_dot(a, right), np.hypot(_dot(a, forward), _dot(a, up)))
    out = [*knee, *flex, *abd, *elev, *elbow, lean, trunk_flex, trunk_side]
    return np.degrees(np.stack(out, axis=-1))

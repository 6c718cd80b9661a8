"""An OpenSim model of ambicap's body, built with the OpenSim API (:func:`build_model`).

13 bodies with the coordinate names of OpenSim's gait models (``knee_angle_r``,
``hip_flexion_r``, ``arm_flex_r``...) and Pose2Sim's 22 HALPE_26 body markers at the
places where :func:`ambicap.io.pose2sim.marker_points` writes them, so that a run's
markers fit the model exactly when its body is the template scaled to the subject.
Segment masses follow Winter's fractions. Used by :mod:`ambicap.app.kinematics`;
the choices and figures are in ``docs/decisions/opensim.md``.
"""

from __future__ import annotations

import math

import numpy as np

from ambicap.body import BodyDimensions
from ambicap.body.dimensions import DEFAULT_DIMENSIONS
from ambicap.io.pose2sim import (
    BIG_TOE_MEDIAL,
    HEAD_TOP,
    NOSE_FRONT,
    POSE2SIM_NAMES,
    SMALL_TOE_BACK,
    SMALL_TOE_LATERAL,
)

__all__ = ["INSTALL_HINT", "MASS_FRACTIONS", "KinematicsError", "build_model", "model_markers", "require_opensim"]

INSTALL_HINT = "pip install 'ambicap[opensim]' (or: conda install -c opensim-org opensim)"

#: Winter's segment mass fractions (table 4.1): pelvis, trunk with neck, head, upper arm, forearm with
#: hand, thigh, shank, foot
MASS_FRACTIONS = {
    "pelvis": 0.142,
    "torso": 0.355,
    "head": 0.081,
    "humerus": 0.028,
    "radius": 0.022,
    "femur": 0.100,
    "tibia": 0.0465,
    "calcn": 0.0145,
}


class KinematicsError(ValueError):
    """A run cannot be scaled or its inverse kinematics solved; the message is one line."""


def require_opensim():
    """The ``opensim`` module, or :class:`KinematicsError` with the install line."""
    try:
        import opensim
    except ImportError:
        raise KinematicsError(f"ambicap kinematics needs OpenSim, which is not installed: {INSTALL_HINT}") from None
    opensim.Logger.removeFileSink()  # else OpenSim writes opensim.log into the working folder
    return opensim


def _osim(v) -> np.ndarray:
    """ambicap body axes (x forward, y left, z up) -> OpenSim body axes (X forward, Y up, Z right)."""
    v = np.asarray(v, float)
    return np.array([v[0], v[2], -v[1]])


def model_markers(dims: BodyDimensions) -> dict[str, tuple[str, np.ndarray]]:
    """Marker name -> (body, location in the body's OpenSim frame, m) of the model of ``dims``.

    The places of :func:`ambicap.io.pose2sim.marker_points` on the body standing in ambicap's zero
    state (the flat feet of :func:`ambicap.likelihood.keypoints.foot_points` on the vertical shins).
    """
    d = dims
    out: dict[str, tuple[str, np.ndarray]] = {
        "Hip": ("pelvis", np.zeros(3)),
        "Neck": ("torso", _osim([0, 0, d.torso])),
        "Head": ("head", _osim([0, 0, d.neck_to_head + HEAD_TOP * d.head_radius])),
        "Nose": ("head", _osim([NOSE_FRONT * d.head_radius, 0, d.neck_to_head])),
    }
    for side, s in (("L", 1.0), ("R", -1.0)):
        low = side.lower()
        out[f"{side}Hip"] = ("pelvis", _osim([0, s * d.hip_width / 2, 0]))
        out[f"{side}Shoulder"] = ("torso", _osim([0, s * d.shoulder_width / 2, d.torso - d.shoulder_drop]))
        out[f"{side}Elbow"] = (f"humerus_{low}", _osim([0, 0, -d.upper_arm]))
        out[f"{side}Wrist"] = (f"radius_{low}", _osim([0, 0, -d.forearm]))
        out[f"{side}Knee"] = (f"femur_{low}", _osim([0, 0, -d.thigh]))
        out[f"{side}Ankle"] = (f"tibia_{low}", _osim([0, 0, -d.shin]))
        # the foot's frame is at the ankle; outward is +y for the left foot, -y for the right
        heel = np.array([-0.25 * d.foot, 0, -0.5 * d.ankle_height])
        toe = np.array([0.75 * d.foot, 0, -0.75 * d.ankle_height])
        out[f"{side}Heel"] = (f"calcn_{low}", _osim(heel))
        out[f"{side}BigToe"] = (f"calcn_{low}", _osim(toe - [0, s * BIG_TOE_MEDIAL * d.foot_radius, 0]))
        small = toe + [-SMALL_TOE_BACK * d.foot, s * SMALL_TOE_LATERAL * d.foot_radius, 0]
        out[f"{side}SmallToe"] = (f"calcn_{low}", _osim(small))
    return {name: out[name] for name in POSE2SIM_NAMES}


def _custom_joint(osim, name, parent, child, location, rotations, translations=False):
    """A CustomJoint of ``parent`` -> ``child`` at ``location`` (parent frame, m), child frame at its origin.

    rotations : up to three ``(coordinate, axis (3,), range deg)``, applied in that order; translations:
    also ``<name>_tx/ty/tz`` (the pelvis).
    """
    st = osim.SpatialTransform()
    axes = [np.asarray(a, float) for _, a, _ in rotations]
    spare = [a for a in (np.eye(3)[2], np.eye(3)[0], np.eye(3)[1]) if all(abs(a @ b) < 0.9 for b in axes)]
    for i in range(3):
        ta = st.updTransformAxis(i)
        if i < len(rotations):
            coord, axis, _ = rotations[i]
            ta.setCoordinateNames(osim.ArrayStr(coord, 1))
            ta.setAxis(osim.Vec3(*map(float, axis)))
            ta.set_function(osim.LinearFunction(1.0, 0.0))
        else:
            a = spare.pop(0)
            ta.setAxis(osim.Vec3(*map(float, a)))
            ta.set_function(osim.Constant(0.0))
    for i, c in enumerate("xyz"):
        ta = st.updTransformAxis(3 + i)
        ta.setAxis(osim.Vec3(*map(float, np.eye(3)[i])))
        if translations:
            ta.setCoordinateNames(osim.ArrayStr(f"pelvis_t{c}", 1))
            ta.set_function(osim.LinearFunction(1.0, 0.0))
        else:
            ta.set_function(osim.Constant(0.0))
    zero = osim.Vec3(0.0, 0.0, 0.0)
    joint = osim.CustomJoint(name, parent, osim.Vec3(*map(float, location)), zero, child, zero, zero, st)
    _RANGES.update({coord: (math.radians(rng[0]), math.radians(rng[1])) for coord, _, rng in rotations})
    if translations:
        _RANGES.update({f"pelvis_t{c}": (-20.0, 20.0) for c in "xyz"})
    return joint


_RANGES: dict[str, tuple[float, float]] = {}  # coordinate -> (min, max), rad or m, filled by _custom_joint


def build_model(dims: BodyDimensions = DEFAULT_DIMENSIONS, mass_kg: float = 70.0, name: str = "ambicap"):
    """The OpenSim model of ``dims`` with the ``pose2sim`` markers (module docstring); needs OpenSim."""
    osim = require_opensim()
    d = dims
    model = osim.Model()
    model.setName(name)
    model.set_length_units("meters")
    model.setGravity(osim.Vec3(0, -9.80665, 0))
    lengths = {
        "pelvis": d.hip_width,
        "torso": d.torso,
        "head": d.neck_to_head + 1.2 * d.head_radius,
        "humerus": d.upper_arm,
        "radius": d.forearm + d.hand,
        "femur": d.thigh,
        "tibia": d.shin,
        "calcn": d.foot,
    }
    bodies = {}

    def body(bname: str, kind: str, com) -> None:
        m = MASS_FRACTIONS[kind] * mass_kg
        r = max(lengths[kind], 0.05)
        inertia = osim.Inertia(m * r * r / 12, m * r * r / 24, m * r * r / 12)  # a rod's, about its centre
        b = osim.Body(bname, m, osim.Vec3(*map(float, com)), inertia)
        model.addBody(b)
        bodies[bname] = b

    body("pelvis", "pelvis", [0, 0.05, 0])
    body("torso", "torso", _osim([0, 0, 0.55 * d.torso]))
    body("head", "head", _osim([0, 0, d.neck_to_head]))
    for low in "rl":
        body(f"humerus_{low}", "humerus", _osim([0, 0, -0.45 * d.upper_arm]))
        body(f"radius_{low}", "radius", _osim([0, 0, -0.6 * d.forearm]))
        body(f"femur_{low}", "femur", _osim([0, 0, -0.43 * d.thigh]))
        body(f"tibia_{low}", "tibia", _osim([0, 0, -0.43 * d.shin]))
        body(f"calcn_{low}", "calcn", _osim([0.25 * d.foot, 0, -0.5 * d.ankle_height]))
    X, Y, Z = np.eye(3)
    model.addJoint(
        _custom_joint(
            osim,
            "ground_pelvis",
            model.getGround(),
            bodies["pelvis"],
            [0, 0, 0],
            [("pelvis_tilt", Z, (-90, 90)), ("pelvis_list", X, (-90, 90)), ("pelvis_rotation", Y, (-360, 360))],
            translations=True,
        )
    )
    model.addJoint(
        _custom_joint(
            osim,
            "back",
            bodies["pelvis"],
            bodies["torso"],
            [0, 0, 0],
            [("lumbar_extension", Z, (-90, 90)), ("lumbar_bending", X, (-90, 90)), ("lumbar_rotation", Y, (-90, 90))],
        )
    )
    model.addJoint(
        _custom_joint(
            osim,
            "neck",
            bodies["torso"],
            bodies["head"],
            _osim([0, 0, d.torso]),
            [("neck_flexion", -Z, (-90, 90)), ("neck_bending", X, (-90, 90)), ("neck_rotation", Y, (-90, 90))],
        )
    )
    for low, s in (("r", 1.0), ("l", -1.0)):
        side_y = -s  # ambicap's y of this side: -1 right, +1 left
        model.addJoint(
            _custom_joint(
                osim,
                f"acromial_{low}",
                bodies["torso"],
                bodies[f"humerus_{low}"],
                _osim([0, side_y * d.shoulder_width / 2, d.torso - d.shoulder_drop]),
                [
                    (f"arm_flex_{low}", Z, (-90, 180)),
                    (f"arm_add_{low}", s * X, (-180, 90)),
                    (f"arm_rot_{low}", s * Y, (-120, 120)),
                ],
            )
        )
        model.addJoint(
            _custom_joint(
                osim,
                f"elbow_{low}",
                bodies[f"humerus_{low}"],
                bodies[f"radius_{low}"],
                _osim([0, 0, -d.upper_arm]),
                [(f"elbow_flex_{low}", Z, (-10, 160))],
            )
        )
        model.addJoint(
            _custom_joint(
                osim,
                f"hip_{low}",
                bodies["pelvis"],
                bodies[f"femur_{low}"],
                _osim([0, side_y * d.hip_width / 2, 0]),
                [
                    (f"hip_flexion_{low}", Z, (-40, 150)),
                    (f"hip_adduction_{low}", s * X, (-60, 40)),
                    (f"hip_rotation_{low}", s * Y, (-70, 70)),
                ],
            )
        )
        model.addJoint(
            _custom_joint(
                osim,
                f"knee_{low}",
                bodies[f"femur_{low}"],
                bodies[f"tibia_{low}"],
                _osim([0, 0, -d.thigh]),
                [(f"knee_angle_{low}", -Z, (-10, 160))],
            )
        )
        model.addJoint(
            _custom_joint(
                osim,
                f"ankle_{low}",
                bodies[f"tibia_{low}"],
                bodies[f"calcn_{low}"],
                _osim([0, 0, -d.shin]),
                [(f"ankle_angle_{low}", Z, (-60, 60))],
            )
        )
    for mname, (bname, loc) in model_markers(d).items():
        model.addMarker(osim.Marker(mname, bodies[bname], osim.Vec3(*map(float, loc))))
    model.finalizeConnections()
    coords = model.updCoordinateSet()
    for i in range(coords.getSize()):
        c = coords.get(i)
        lo, hi = _RANGES[c.getName()]
        c.setRangeMin(lo)
        c.setRangeMax(hi)
        # inside its range: unclamped, a frame near the shoulder's singular direction let the inverse
        # kinematics turn an elbow through 290 degrees (a twin of the pose) and stay there
        c.set_clamped(True)
        if c.getName().startswith("lumbar_"):
            # the pelvis's three markers lie on a line: with the lumbar free, its tilt and the trunk's
            # trade off (ambicap's torso is rigid on its pelvis, as here)
            c.set_locked(True)
    model.initSystem()
    return model

"""Articulated body model of truncated elliptic cones, with vectorised forward kinematics.

State
-----
The full model has the 22 degrees of freedom of Fontmarty et al. (ICIP 2008,
section 4.1); the upper-body model keeps the first 14 (no legs)::

    0-2    root_x, root_y, root_z        pelvis (mid-hip) position, world, m
    3-5    root_yaw, root_pitch, root_roll
    6-9    l_shoulder_abd, l_shoulder_flex, l_shoulder_twist, l_elbow
    10-13  r_shoulder_abd, r_shoulder_flex, r_shoulder_twist, r_elbow
    14-17  l_hip_abd, l_hip_flex, l_hip_twist, l_knee
    18-21  r_hip_abd, r_hip_flex, r_hip_twist, r_knee

Frames and angles
-----------------
The body frame has x forward, y to the subject's left and z up (so a zero
state is a person standing upright facing world +x, arms and legs hanging).
The torso, neck and head are one rigid part attached to the root:

    R_root = Rz(yaw) Ry(pitch) Rx(roll)

so positive pitch bends forward and positive roll leans to the subject's
right. Each shoulder and hip is a ball joint in the parent frame,

    R_joint = Rx(s * abd) Ry(-flex) Rz(s * twist),    s = +1 left, -1 right,

with the limb hanging along -z at zero. The side sign ``s`` makes the angles
mirror-symmetric: positive abduction moves the limb away from the body,
positive flexion swings it forward, positive twist is external rotation, on
both sides. Euler sequences have a singular direction; with X first it is the
limb pointing horizontally forward or backward, where abduction and twist
trade off. Forward kinematics is exact there; only the parametrisation is
degenerate. Elbows flex by Ry(-elbow) (forearm swings forward), knees by
Ry(+knee) (shin swings backward).

Segments
--------
Each segment is a truncated cone with an elliptic cross-section, rigid in one
bone frame, running from ``p0`` to ``p1`` with semi-axes ``(aspect * r, r)``
where r varies linearly from ``r0`` to ``r1``. The segment's own frame has z
along the axis and y along the bone's lateral axis. Forward kinematics of an
``(N, D)`` cloud is a handful of batched 3x3 products (Craig, *Introduction to
Robotics*, ch. 3); no Python loop runs over particles.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from ._kinematics import bone_points_kernel, forward_kernel, segment_frames_kernel
from .dimensions import DEFAULT_DIMENSIONS, BodyDimensions
from .keypoints import KEYPOINTS

ModelKind = Literal["full", "upper"]

DOF_NAMES_FULL: tuple[str, ...] = (
    "root_x",
    "root_y",
    "root_z",
    "root_yaw",
    "root_pitch",
    "root_roll",
    "l_shoulder_abd",
    "l_shoulder_flex",
    "l_shoulder_twist",
    "l_elbow",
    "r_shoulder_abd",
    "r_shoulder_flex",
    "r_shoulder_twist",
    "r_elbow",
    "l_hip_abd",
    "l_hip_flex",
    "l_hip_twist",
    "l_knee",
    "r_hip_abd",
    "r_hip_flex",
    "r_hip_twist",
    "r_knee",
)

# Joint limits (radians), chosen to cover the mocap clips shipped with the
# project (dance and deep squats included) while excluding poses a body cannot
# take; translation limits only bound a room-sized volume.
_LIMITS: dict[str, tuple[float, float]] = {
    "root_x": (-20.0, 20.0),
    "root_y": (-20.0, 20.0),
    "root_z": (-3.0, 5.0),
    "root_yaw": (-np.pi, np.pi),
    "root_pitch": (-0.8, 1.8),
    "root_roll": (-0.8, 0.8),
    "shoulder_abd": (-0.8, 3.1),
    "shoulder_flex": (-1.2, 3.1),
    "shoulder_twist": (-1.7, 1.7),
    "elbow": (0.0, 2.7),
    "hip_abd": (-0.6, 1.5),
    "hip_flex": (-0.7, 2.5),
    "hip_twist": (-1.0, 1.0),
    "knee": (0.0, 2.7),
}

# Bone frames: 0 root, then upper arm/forearm per side, then thigh/shin.
FRAME_NAMES: tuple[str, ...] = (
    "root",
    "l_upper_arm",
    "l_forearm",
    "r_upper_arm",
    "r_forearm",
    "l_thigh",
    "l_shin",
    "r_thigh",
    "r_shin",
)


@dataclass(frozen=True)
class Segment:
    """A truncated elliptic cone rigid in bone frame ``frame``.

    ``p0``/``p1`` are its end centres in that frame (m); ``basis`` (3, 3) has
    the segment's x, y, z axes as columns, z along p0 -> p1; the semi-axes at
    distance z along the axis are ``(aspect * r(z), r(z))`` with
    ``r(z) = r0 + (r1 - r0) z / length``.
    """

    name: str
    frame: int
    p0: np.ndarray
    p1: np.ndarray
    r0: float
    r1: float
    aspect: float
    basis: np.ndarray

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.p1 - self.p0))


def _make_segment(name, frame, p0, p1, r0, r1, aspect=1.0) -> Segment:
    p0 = np.asarray(p0, float)
    p1 = np.asarray(p1, float)
    ez = (p1 - p0) / np.linalg.norm(p1 - p0)
    lateral = np.array([0.0, 1.0, 0.0])
    ey = lateral - ez * (lateral @ ez)
    ey /= np.linalg.norm(ey)
    ex = np.cross(ey, ez)
    return Segment(name, frame, p0, p1, float(r0), float(r1), float(aspect), np.stack([ex, ey, ez], 1))


@dataclass(frozen=True)
class Pose:
    """Forward kinematics of a cloud of N states.

    joints : (N, 17, 3) keypoints in :data:`KEYPOINTS` order, world, m
        (NaN for the legs of the upper-body model).
    rotations : (N, F, 3, 3) bone-frame rotations, bone -> world.
    origins : (N, F, 3) bone-frame origins, world, m.
    """

    joints: np.ndarray
    rotations: np.ndarray
    origins: np.ndarray


def rot_x(a: np.ndarray) -> np.ndarray:
    """Elementary rotation about x, ``(..., 3, 3)`` (reference for the closed forms)."""
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    out[..., 0, 0] = 1.0
    out[..., 1, 1] = c
    out[..., 1, 2] = -s
    out[..., 2, 1] = s
    out[..., 2, 2] = c
    return out


def rot_y(a: np.ndarray) -> np.ndarray:
    """Elementary rotation about y, ``(..., 3, 3)``."""
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    out[..., 1, 1] = 1.0
    out[..., 0, 0] = c
    out[..., 0, 2] = s
    out[..., 2, 0] = -s
    out[..., 2, 2] = c
    return out


def rot_z(a: np.ndarray) -> np.ndarray:
    """Elementary rotation about z, ``(..., 3, 3)``."""
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    out[..., 2, 2] = 1.0
    out[..., 0, 0] = c
    out[..., 0, 1] = -s
    out[..., 1, 0] = s
    out[..., 1, 1] = c
    return out


def root_rotation(yaw, pitch, roll) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` in closed form, shape ``(..., 3, 3)``."""
    cy, sy = np.cos(yaw), np.sin(yaw)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cr, sr = np.cos(roll), np.sin(roll)
    out = np.empty(np.shape(cy) + (3, 3))
    out[..., 0, 0] = cy * cp
    out[..., 0, 1] = cy * sp * sr - sy * cr
    out[..., 0, 2] = cy * sp * cr + sy * sr
    out[..., 1, 0] = sy * cp
    out[..., 1, 1] = sy * sp * sr + cy * cr
    out[..., 1, 2] = sy * sp * cr - cy * sr
    out[..., 2, 0] = -sp
    out[..., 2, 1] = cp * sr
    out[..., 2, 2] = cp * cr
    return out


def ball_joint_rotation(abd, flex, twist, side: float) -> np.ndarray:
    """``Rx(s abd) Ry(-flex) Rz(s twist)`` of a shoulder or hip in closed form, ``(..., 3, 3)``."""
    a = side * np.asarray(abd, float)
    b = -np.asarray(flex, float)
    c = side * np.asarray(twist, float)
    ca, sa = np.cos(a), np.sin(a)
    cb, sb = np.cos(b), np.sin(b)
    cc, sc = np.cos(c), np.sin(c)
    out = np.empty(np.shape(ca) + (3, 3))
    out[..., 0, 0] = cb * cc
    out[..., 0, 1] = -cb * sc
    out[..., 0, 2] = sb
    out[..., 1, 0] = ca * sc + sa * sb * cc
    out[..., 1, 1] = ca * cc - sa * sb * sc
    out[..., 1, 2] = -sa * cb
    out[..., 2, 0] = sa * sc - ca * sb * cc
    out[..., 2, 1] = sa * cc + ca * sb * sc
    out[..., 2, 2] = ca * cb
    return out


class BodyModel:
    """The articulated cone model: state layout, limits, kinematics, segments.

    Parameters
    ----------
    dimensions : segment lengths and radii; defaults to the adult template.
    kind : ``"full"`` (22 DOF) or ``"upper"`` (14 DOF, no legs).
    """

    def __init__(self, dimensions: BodyDimensions = DEFAULT_DIMENSIONS, kind: ModelKind = "full"):
        if kind not in ("full", "upper"):
            raise ValueError(f"model kind must be 'full' or 'upper', not {kind!r}")
        self.dimensions = dimensions
        self.kind: ModelKind = kind
        self.n_dof = 22 if kind == "full" else 14
        self.dof_names: tuple[str, ...] = DOF_NAMES_FULL[: self.n_dof]
        self.dof_index = {n: i for i, n in enumerate(self.dof_names)}
        lim = np.array([_LIMITS[_limit_key(n)] for n in self.dof_names])
        self.lower: np.ndarray = lim[:, 0]
        self.upper: np.ndarray = lim[:, 1]
        #: True for the three root translations (metres), False for angles.
        self.is_translation = np.zeros(self.n_dof, bool)
        self.is_translation[:3] = True
        #: Angles that wrap around instead of being clipped.
        self.is_circular = np.zeros(self.n_dof, bool)
        self.is_circular[3] = True
        self.n_frames = 5 if kind == "upper" else 9
        self.frame_names = FRAME_NAMES[: self.n_frames]
        self.segments: tuple[Segment, ...] = self._build_segments()
        self.segment_names = tuple(s.name for s in self.segments)
        #: (S,) int64, index of the bone frame each segment is attached to.
        self.segment_frame = np.array([s.frame for s in self.segments], dtype=np.int64)
        #: (S, 3, 3) segment axes (columns, z along the cone) in its bone frame.
        self.segment_basis = np.stack([s.basis for s in self.segments])
        #: (S, 3) centre of each cone's proximal end in its bone frame, m.
        self.segment_origin = np.stack([s.p0 for s in self.segments])
        d = dimensions
        self._geom = np.array(
            [
                d.torso,
                d.neck_to_head,
                d.shoulder_width / 2,
                d.torso - d.shoulder_drop,
                d.hip_width / 2,
                d.upper_arm,
                d.forearm,
                d.forearm + d.hand_center * d.hand,
                d.thigh,
                d.shin,
            ]
        )

    # ------------------------------------------------------------------ layout
    def __repr__(self) -> str:
        return f"BodyModel(kind={self.kind!r}, n_dof={self.n_dof}, height={self.dimensions.height:.2f} m)"

    def with_dimensions(self, dimensions: BodyDimensions) -> BodyModel:
        return BodyModel(dimensions, self.kind)

    def default_state(self, position=(0.0, 0.0, None), yaw: float = 0.0) -> np.ndarray:
        """A relaxed standing pose at ``position`` (z defaults to hip height), ``(D,)``."""
        x = np.zeros(self.n_dof)
        x[0], x[1] = position[0], position[1]
        x[2] = self.dimensions.hip_height if position[2] is None else position[2]
        x[3] = yaw
        for side in ("l", "r"):
            x[self.dof_index[f"{side}_shoulder_abd"]] = 0.15
            x[self.dof_index[f"{side}_elbow"]] = 0.15
        return x

    def clip(self, states: np.ndarray) -> np.ndarray:
        """States inside the joint limits: circular DOFs wrapped, the rest clipped."""
        states = np.array(states, dtype=float, copy=True)
        yaw = states[..., self.is_circular]
        states[..., self.is_circular] = (yaw + np.pi) % (2 * np.pi) - np.pi
        lin = ~self.is_circular
        states[..., lin] = np.clip(states[..., lin], self.lower[lin], self.upper[lin])
        return states

    def within_limits(self, states: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        """Boolean ``(...)``: every DOF of the state inside its limits."""
        states = np.asarray(states, float)
        return np.all((states >= self.lower - tol) & (states <= self.upper + tol), axis=-1)

    # ---------------------------------------------------------------- geometry
    def _offsets(self):
        d = self.dimensions
        return {
            "neck": np.array([0.0, 0.0, d.torso]),
            "head": np.array([0.0, 0.0, d.torso + d.neck_to_head]),
            "l_shoulder": np.array([0.0, d.shoulder_width / 2, d.torso - d.shoulder_drop]),
            "r_shoulder": np.array([0.0, -d.shoulder_width / 2, d.torso - d.shoulder_drop]),
            "l_hip": np.array([0.0, d.hip_width / 2, 0.0]),
            "r_hip": np.array([0.0, -d.hip_width / 2, 0.0]),
        }

    def _build_segments(self) -> tuple[Segment, ...]:
        d = self.dimensions
        o = self._offsets()
        waist = 0.40 * d.torso
        top = d.torso - 0.2 * d.shoulder_drop
        head_c = o["head"]
        segs = [
            _make_segment(
                "pelvis", 0, [0, 0, -0.10 * d.torso], [0, 0, waist], d.pelvis_radius, d.waist_radius, d.torso_aspect
            ),
            _make_segment("thorax", 0, [0, 0, waist], [0, 0, top], d.waist_radius, d.chest_radius, d.torso_aspect),
            _make_segment(
                "neck",
                0,
                [0, 0, d.torso - 0.2 * d.shoulder_drop],
                head_c - [0, 0, 0.5 * d.head_radius],
                d.neck_radius,
                d.neck_radius,
            ),
            _make_segment(
                "head",
                0,
                head_c - [0, 0, 1.05 * d.head_radius],
                head_c + [0, 0, 1.2 * d.head_radius],
                0.8 * d.head_radius,
                0.9 * d.head_radius,
                1.15,
            ),
        ]
        for side, fu, ff in (("l", 1, 2), ("r", 3, 4)):
            segs += [
                _make_segment(f"{side}_upper_arm", fu, [0, 0, 0], [0, 0, -d.upper_arm], *d.upper_arm_radius),
                _make_segment(f"{side}_forearm", ff, [0, 0, 0], [0, 0, -d.forearm], *d.forearm_radius),
                _make_segment(
                    f"{side}_hand",
                    ff,
                    [0, 0, -d.forearm],
                    [0, 0, -d.forearm - d.hand],
                    d.hand_radius,
                    0.8 * d.hand_radius,
                    d.hand_aspect,
                ),
            ]
        if self.kind == "full":
            for side, ft, fs in (("l", 5, 6), ("r", 7, 8)):
                heel = np.array([-0.25 * d.foot, 0.0, -d.shin - 0.5 * d.ankle_height])
                toe = np.array([0.75 * d.foot, 0.0, -d.shin - 0.75 * d.ankle_height])
                segs += [
                    _make_segment(f"{side}_thigh", ft, [0, 0, 0], [0, 0, -d.thigh], *d.thigh_radius),
                    _make_segment(f"{side}_shin", fs, [0, 0, 0], [0, 0, -d.shin], *d.shin_radius),
                    _make_segment(f"{side}_foot", fs, heel, toe, d.foot_radius, 0.8 * d.foot_radius, d.foot_aspect),
                ]
        return tuple(segs)

    # -------------------------------------------------------------- kinematics
    def forward(self, states: np.ndarray) -> Pose:
        """Forward kinematics of a cloud.

        Parameters
        ----------
        states : (N, D) or (D,) array of states (m, rad).

        Returns
        -------
        Pose with ``joints (N, 17, 3)``, ``rotations (N, F, 3, 3)`` and
        ``origins (N, F, 3)`` (a leading N of 1 is kept for a single state).
        """
        x = np.atleast_2d(np.asarray(states, dtype=float))
        if x.shape[-1] != self.n_dof:
            raise ValueError(f"state has {x.shape[-1]} values, the {self.kind} model has {self.n_dof} DOF")
        n = x.shape[0]
        joints = np.empty((n, len(KEYPOINTS), 3))
        rot = np.empty((n, self.n_frames, 3, 3))
        org = np.empty((n, self.n_frames, 3))
        forward_kernel(np.ascontiguousarray(x), self._geom, self.kind == "full", joints, rot, org)
        return Pose(joints, rot, org)

    def joints(self, states: np.ndarray) -> np.ndarray:
        """Keypoints ``(N, 17, 3)`` (world, m) of a cloud ``(N, D)``."""
        return self.forward(states).joints

    def segment_frames(self, states: np.ndarray | Pose) -> tuple[np.ndarray, np.ndarray]:
        """World frame of every segment.

        Returns
        -------
        rotations : (N, S, 3, 3) segment axes as columns (z along the cone).
        origins : (N, S, 3) centre of each cone's proximal end, m.
        """
        pose = states if isinstance(states, Pose) else self.forward(states)
        n, n_seg = pose.rotations.shape[0], len(self.segments)
        rotations = np.empty((n, n_seg, 3, 3))
        origins = np.empty((n, n_seg, 3))
        segment_frames_kernel(
            pose.rotations,
            pose.origins,
            self.segment_frame,
            self.segment_basis,
            self.segment_origin,
            rotations,
            origins,
        )
        return rotations, origins

    def segment_table(self) -> dict[str, np.ndarray]:
        """Per-segment arrays: ``length, r0, r1, aspect`` (S,) and ``frame`` (S,)."""
        return {
            "length": np.array([s.length for s in self.segments]),
            "r0": np.array([s.r0 for s in self.segments]),
            "r1": np.array([s.r1 for s in self.segments]),
            "aspect": np.array([s.aspect for s in self.segments]),
            "frame": np.array([s.frame for s in self.segments]),
        }

    def to_bone(self, local_points: np.ndarray, segment: np.ndarray) -> np.ndarray:
        """Points given in segment frames, ``(M, 3)``, expressed in their bone frames (``segment_frame``), m."""
        segment = np.asarray(segment, dtype=np.int64)
        return self.segment_origin[segment] + np.einsum("mij,mj->mi", self.segment_basis[segment], local_points)

    def to_world(self, states: np.ndarray | Pose, local_points: np.ndarray, segment: np.ndarray) -> np.ndarray:
        """Map points given in segment frames to the world for every state.

        Parameters
        ----------
        states : (N, D) states or their :class:`Pose`.
        local_points : (M, 3) points, each in the frame of its segment (m).
        segment : (M,) segment index of each point.

        Returns
        -------
        (N, M, 3) world points, m.
        """
        pose = states if isinstance(states, Pose) else self.forward(states)
        segment = np.asarray(segment, dtype=np.int64)
        local_points = np.asarray(local_points, dtype=float)
        # Express the points in their bone frames once, then one chained
        # transform per (state, point).
        bone_points = self.to_bone(local_points, segment)
        out = np.empty((pose.rotations.shape[0], len(segment), 3))
        bone_points_kernel(pose.rotations, pose.origins, self.segment_frame[segment], bone_points, out)
        return out


def _limit_key(dof: str) -> str:
    if dof.startswith("root"):
        return dof
    return dof[2:]

"""BVH animation of the body model, written frame by frame (opens in Blender).

Format
------
Biovision Hierarchy (Meredith & Maddock, *Motion capture file formats
explained*, University of Sheffield, 2001): a ``HIERARCHY`` of joints with
constant ``OFFSET`` s and per-frame ``CHANNELS``, then ``MOTION`` with
``Frames:``, ``Frame Time:`` and one line of channel values per frame.
A joint's rotation is the product of the elementary rotations in the order
its ``CHANNELS`` line lists them (intrinsic: ``Yrotation Zrotation
Xrotation`` is ``Ry Rz Rx``), angles in degrees; its world transform is
``R_j = R_parent E_j``, ``x_j = x_parent + R_parent o_j``.

Hierarchy
---------
The joints are the 17 keypoints of :data:`ambicap.body.KEYPOINTS`, named as
they are, so a reader's joint positions compare directly with
:meth:`BodyModel.joints`::

    pelvis (root: 3 position + 3 rotation channels; rotation = R_root)
      neck (OFFSET torso up)
        head               End Site: top of the head
        l_shoulder -> l_elbow -> l_wrist -> l_hand (End Site: finger tips)
        r_shoulder -> r_elbow -> r_wrist -> r_hand
      l_hip -> l_knee -> l_ankle (End Site: toe)   (upper-body model: l_hip, r_hip only)
      r_hip -> r_knee -> r_ankle

OFFSETs come from the model's :class:`BodyDimensions` (the rest pose is the
zero state: standing, facing +x, limbs hanging). Each joint's local rotation
is computed from the model's forward kinematics
(:attr:`Pose.rotations`, bone -> world): shoulder ``R_root^T R_upper_arm``,
elbow ``R_upper_arm^T R_forearm``, hip ``R_root^T R_thigh``, knee
``R_thigh^T R_shin``; neck, head, wrists, hands and ankles are rigid in their
parent (zero channels). The matrices are converted to the Euler order of the
channels with :class:`scipy.spatial.transform.Rotation` and made continuous
from frame to frame (the equivalent triplet and the 360° wrap closest to the
previous frame are chosen).

Axes
----
Blender's BVH importer (and most BVH tools) assume Y up and -Z forward by
default, so with ``y_up=True`` (the default) world points are written as
``A X`` with ``A: (x, y, z) -> (x, z, -y)`` (a proper rotation, -90° about x:
the subject's left stays their left), and every rotation as ``A R A^T``.
Blender's default import (forward -Z, up Y) maps this back to ambicap's world
frame exactly. The Euler orders follow the model's own conventions in those
axes, so the channel values are the model's angles (in degrees): root
``Yrotation Zrotation Xrotation`` = (yaw, -pitch, roll) for ``Rz Ry Rx`` of
the Z-up model, ball joints ``Xrotation Zrotation Yrotation`` = (s abd, flex,
s twist) for ``Rx Ry(-flex) Rz``; with ``y_up=False`` the orders are ``Z Y X``
and ``X Y Z``. Units are metres (``units="cm"`` multiplies lengths by 100).

Streaming
---------
Rows are written and flushed per frame; ``Frames:`` is kept up to date in
place (see :mod:`ambicap.io._streaming`), so a killed run leaves a readable
file. A frame without a state repeats the previous one (the rest pose at the
origin before the first state) and is counted in ``BvhWriter.repeated``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from ._streaming import Closing, CountedHeaderFile

__all__ = ["BvhWriter", "bvh_skeleton", "Z_UP_TO_Y_UP"]

log = logging.getLogger("ambicap")

#: Z-up world -> Y-up BVH: (x, y, z) -> (x, z, -y) (rotation of -90 degrees about x).
Z_UP_TO_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])

_UNITS = {"m": 1.0, "cm": 100.0, "mm": 1000.0}


@dataclass(frozen=True)
class BvhJoint:
    """One BVH joint: name, parent index (-1 for the root), offset (m, body frame, Z up), end site or None."""

    name: str
    parent: int
    offset: np.ndarray
    end_site: np.ndarray | None = None


def bvh_skeleton(model) -> list[BvhJoint]:
    """The joint list (depth-first order, as written) for a :class:`BodyModel`."""
    d = model.dimensions
    z = lambda v: np.array([0.0, 0.0, v])  # noqa: E731
    joints = [BvhJoint("pelvis", -1, np.zeros(3)), BvhJoint("neck", 0, z(d.torso))]
    joints.append(BvhJoint("head", 1, z(d.neck_to_head), z(1.2 * d.head_radius)))
    for side, s in (("l", 1.0), ("r", -1.0)):
        i = len(joints)
        joints += [
            BvhJoint(f"{side}_shoulder", 1, np.array([0.0, s * d.shoulder_width / 2, -d.shoulder_drop])),
            BvhJoint(f"{side}_elbow", i, z(-d.upper_arm)),
            BvhJoint(f"{side}_wrist", i + 1, z(-d.forearm)),
            BvhJoint(f"{side}_hand", i + 2, z(-d.hand_center * d.hand), z(-(1.0 - d.hand_center) * d.hand)),
        ]
    if model.kind != "full":  # the upper-body model still has its hip keypoints: leaves with a short stub
        for side, s in (("l", 1.0), ("r", -1.0)):
            joints.append(BvhJoint(f"{side}_hip", 0, np.array([0.0, s * d.hip_width / 2, 0.0]), z(-0.05)))
    else:
        for side, s in (("l", 1.0), ("r", -1.0)):
            i = len(joints)
            toe = np.array([0.75 * d.foot, 0.0, -0.75 * d.ankle_height])
            joints += [
                BvhJoint(f"{side}_hip", 0, np.array([0.0, s * d.hip_width / 2, 0.0])),
                BvhJoint(f"{side}_knee", i, z(-d.thigh)),
                BvhJoint(f"{side}_ankle", i + 1, z(-d.shin), toe),
            ]
    return joints


# joint -> (bone frame of the joint, bone frame of its parent) in Pose.rotations; None: rigid (identity)
_LOCAL = {
    "l_shoulder": (1, 0),
    "l_elbow": (2, 1),
    "r_shoulder": (3, 0),
    "r_elbow": (4, 3),
    "l_hip": (5, 0),
    "l_knee": (6, 5),
    "r_hip": (7, 0),
    "r_knee": (8, 7),
}


def _continuous(e: np.ndarray, prev: np.ndarray | None) -> np.ndarray:
    """Of the two equivalent Tait-Bryan triplets and their 360° wraps, the one closest to ``prev`` (deg)."""
    if prev is None:
        return e
    alt = np.array([e[0] + 180.0, 180.0 - e[1], e[2] + 180.0])
    best, best_d = e, np.inf
    for cand in (e, alt):
        c = prev + (cand - prev + 180.0) % 360.0 - 180.0
        dist = float(np.abs(c - prev).sum())
        if dist < best_d:
            best, best_d = c, dist
    return best


class BvhWriter(Closing):
    """Stream a BVH animation of a :class:`BodyModel`, one state per frame.

    Parameters
    ----------
    path : output ``.bvh`` file.
    model : BodyModel (its kind and dimensions give the hierarchy).
    fps : frame rate (Hz); ``Frame Time`` is ``1 / fps``.
    y_up : write Y-up axes (Blender's default import), else ambicap's Z-up world.
    units : "m" (default), "cm" or "mm".
    precision : significant digits of the values.
    """

    def __init__(self, path, model, fps: float, y_up: bool = True, units: str = "m", precision: int = 9):
        if units not in _UNITS:
            raise ValueError(f"BVH units must be one of {sorted(_UNITS)}, not {units!r}")
        if not fps > 0:
            raise ValueError(f"fps must be positive, not {fps}")
        self.model = model
        self.fps = float(fps)
        self.y_up = bool(y_up)
        self.scale = _UNITS[units]
        self.units = units
        self.joints = bvh_skeleton(model)
        self.A = Z_UP_TO_Y_UP if self.y_up else np.eye(3)
        self.root_order = "YZX" if self.y_up else "ZYX"
        self.joint_order = "XZY" if self.y_up else "XYZ"
        self._fmt = f"%.{int(precision)}g"
        self._prev: dict[str, np.ndarray] = {}
        self._last_line: str | None = None
        self.repeated = 0
        hierarchy = self._hierarchy()
        frame_time = "%.9g" % (1.0 / self.fps)
        self._file = CountedHeaderFile(path, lambda n: f"{hierarchy}MOTION\nFrames: {n}\nFrame Time: {frame_time}\n")
        self.path = self._file.path

    # ----------------------------------------------------------- hierarchy
    def _vec(self, v: np.ndarray) -> str:
        w = self.A @ (np.asarray(v, float) * self.scale)
        w = np.where(np.abs(w) < 1e-15, 0.0, w)  # no "-0"
        return " ".join(f"{x:.9g}" for x in w)

    def _hierarchy(self) -> str:
        children = {i: [k for k, j in enumerate(self.joints) if j.parent == i] for i in range(len(self.joints))}
        rot = lambda order: " ".join(f"{a}rotation" for a in order)  # noqa: E731
        lines = ["HIERARCHY"]

        def emit(i: int, depth: int):
            j = self.joints[i]
            pad = "  " * depth
            if j.parent < 0:
                lines.append(f"ROOT {j.name}")
            else:
                lines.append(f"{pad}JOINT {j.name}")
            lines.append(f"{pad}{{")
            lines.append(f"{pad}  OFFSET {self._vec(j.offset)}")
            if j.parent < 0:
                lines.append(f"{pad}  CHANNELS 6 Xposition Yposition Zposition {rot(self.root_order)}")
            else:
                lines.append(f"{pad}  CHANNELS 3 {rot(self.joint_order)}")
            for k in children[i]:
                emit(k, depth + 1)
            if not children[i]:
                end = j.end_site if j.end_site is not None else np.array([0.0, 0.0, 0.01])
                lines.extend([f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET {self._vec(end)}", f"{pad}  }}"])
            lines.append(f"{pad}}}")

        emit(0, 0)
        return "\n".join(lines) + "\n"

    # --------------------------------------------------------------- frames
    def channels(self, state: np.ndarray) -> np.ndarray:
        """Channel values of one state, in file order: root position (units), then angles (deg)."""
        from scipy.spatial.transform import Rotation

        pose = self.model.forward(np.asarray(state, float))
        R = pose.rotations[0]
        A = self.A
        local = np.empty((len(self.joints), 3, 3))
        for k, j in enumerate(self.joints):
            if j.parent < 0:
                local[k] = R[0]
            elif j.name in _LOCAL and max(_LOCAL[j.name]) < R.shape[0]:
                a, b = _LOCAL[j.name]
                local[k] = R[b].T @ R[a]
            else:
                local[k] = np.eye(3)
        local = A @ local @ A.T
        euler = np.concatenate(
            [
                Rotation.from_matrix(local[:1]).as_euler(self.root_order, degrees=True),
                Rotation.from_matrix(local[1:]).as_euler(self.joint_order, degrees=True),
            ]
        )
        values = list(A @ (pose.origins[0, 0] * self.scale))
        for j, e in zip(self.joints, euler):
            e = _continuous(e, self._prev.get(j.name))
            self._prev[j.name] = e
            values += list(e)
        return np.array(values)

    def write(self, state: np.ndarray | None) -> None:
        """Append one frame (``state`` (D,), m and rad), or repeat the previous one for None."""
        if state is None or not np.all(np.isfinite(state)):
            self.repeated += 1
            if self._last_line is None:
                rest = np.zeros(self.model.n_dof)
                self._last_line = " ".join(self._fmt % v for v in self.channels(rest))
            self._file.write_row(self._last_line)
            return
        v = self.channels(state)
        v = np.where(np.abs(v) < 1e-12, 0.0, v)
        self._last_line = " ".join(self._fmt % x for x in v)
        self._file.write_row(self._last_line)

    @property
    def frames_written(self) -> int:
        return self._file.count

    def close(self) -> None:
        """Finalise the header (idempotent)."""
        if self.repeated and not self._file.closed:
            log.info("%s: %d frame(s) without a state repeat the previous pose", self.path, self.repeated)
        self._file.close()

"""Load BVH motion-capture clips as world joint positions in metres, Z up.

Maths
-----
A BVH file (Meredith & Maddock, *Motion capture file formats explained*,
University of Sheffield, 2001) is a tree of joints. Joint ``j`` with parent
``p`` has a constant ``OFFSET`` ``o_j`` and per-frame channels; its world
transform is chained from the root,

    R_j = R_p · E_j,        x_j = x_p + R_p · t_j,

where ``E_j`` is the product of the elementary rotations in the order the
joint's ``CHANNELS`` line lists them (intrinsic, so ``Zrotation Xrotation
Yrotation`` is ``Rz·Rx·Ry``) and ``t_j = o_j`` unless the joint has position
channels. The root's translation is ``o_root + (Xposition, Yposition,
Zposition)``: most files have a zero root OFFSET so the two conventions agree,
but the CC-rig files put the standing hip height (105 cm) in the OFFSET and
only small deltas in the channels (bvhio drops the OFFSET, which puts the hips
on the floor). End sites are points ``x_j + R_j · e_j`` of their leaf joint.

bvhio 1.5.4 parses the file and turns every joint's channels into a
quaternion in the joint's own channel order (``Euler.toQuatFrom(order,
extrinsic=False)``); the chaining above is done here in numpy over all frames
at once. ``tests/test_mocap.py`` checks this against an independent FK built
from the raw channel values with ``scipy.spatial.transform.Rotation`` for a
ZXY (DAZ/TUM) file.

All the clips we use are Y up. World Z up is reached by the proper rotation
``Rx(+90°)``: ``(x, y, z)_bvh -> (x, -z, y)``. A proper rotation keeps the
frame right-handed, so the subject's left stays their left (a mirror such as
swapping y and z would turn it into their right).

Skeleton families and their quirks (units, true frame rate, T-pose frames)
are detected from the joint names; see :mod:`ambicap.mocap.mapping` and
``/work/shared/data/mocap/SOURCES.md``.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from .clip import MocapClip
from .errors import MocapError
from .mapping import FAMILIES, arm_length, detect_family, pelvis_trajectory

# Y-up BVH -> Z-up world (Rx(+90 deg)).
_Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])

# CMU subject 62 is listed at 60 fps, but the human-robot-gym copies of 62_xx
# keep the 120 fps Frame Time of the cgspeed conversion. Nothing in the
# skeleton tells these files apart from the 120 fps DAZ conversions, so the
# CMU trial name in the file name is the only clue.
_CMU_60FPS_TRIAL = re.compile(r"(?:^|[^0-9])62_\d\d(?:[^0-9]|$)")

#: Standing height of the pelvis keypoint for the 1.75 m template, used to put
#: skeletons without legs (TUM) at a plausible height.
STANDING_PELVIS_HEIGHT_M = 0.95


def _quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(..., 4)`` as ``(w, x, y, z)`` to rotation matrices ``(..., 3, 3)``."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    out = np.empty(q.shape[:-1] + (3, 3))
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - w * z)
    out[..., 0, 2] = 2 * (x * z + w * y)
    out[..., 1, 0] = 2 * (x * y + w * z)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - w * x)
    out[..., 2, 0] = 2 * (x * z - w * y)
    out[..., 2, 1] = 2 * (y * z + w * x)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def _check_structure(path: Path) -> None:
    """Refuse files bvhio cannot end on: it loops forever on an empty or truncated file."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise MocapError(f"{path}: cannot read the BVH file ({exc.strerror or exc})") from None
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    if not lines or lines[0].upper() != "HIERARCHY":
        raise MocapError(f"{path}: not a BVH file (it does not start with HIERARCHY)")
    upper = [ln.upper() for ln in lines]
    if "MOTION" not in upper:
        raise MocapError(f"{path}: truncated BVH file (no MOTION section)")
    m = upper.index("MOTION")
    hierarchy = "\n".join(lines[1:m])
    if not any(ln.startswith("ROOT") for ln in upper[1:m]) or hierarchy.count("{") != hierarchy.count("}"):
        raise MocapError(f"{path}: truncated BVH file (the HIERARCHY section is incomplete)")
    if len(lines) < m + 4 or not upper[m + 1].startswith("FRAMES:") or not upper[m + 2].startswith("FRAME TIME:"):
        raise MocapError(f"{path}: truncated BVH file (MOTION needs 'Frames:', 'Frame Time:' and at least one frame)")


def _read(path: Path):
    import warnings

    with warnings.catch_warnings():
        # bvhio 1.5.4 imports PyGLM as ``glm``, which PyGLM flags as deprecated.
        warnings.simplefilter("ignore", PendingDeprecationWarning)
        import bvhio

    if not path.is_file():
        raise MocapError(f"{path}: no such BVH file")
    _check_structure(path)
    try:
        bvh = bvhio.readAsBvh(str(path))
    except (SyntaxError, ValueError, IndexError, TypeError, UnicodeDecodeError, AttributeError) as exc:
        msg = exc.msg if isinstance(exc, SyntaxError) and exc.msg else (str(exc) or type(exc).__name__)
        raise MocapError(f"{path}: not a parsable BVH file ({msg})") from None
    if bvh.Root is None or not bvh.FrameCount:
        raise MocapError(f"{path}: BVH file has no motion frames")
    return bvh


def _world_positions(bvh) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Chain the joints of a parsed file: names, parents (J,), positions (T, J, 3) in file units."""
    layout = [j for j, _, _ in bvh.Root.layout()]
    n_frames = len(bvh.Root.Keyframes)
    index = {id(j): i for i, j in enumerate(layout)}
    parent = np.full(len(layout), -1)
    for j in layout:
        for c in j.Children:
            parent[index[id(c)]] = index[id(j)]

    names: list[str] = []
    parents: list[int] = []
    pos: list[np.ndarray] = []
    rot: list[np.ndarray] = []
    for i, j in enumerate(layout):
        if len(j.Keyframes) != n_frames:
            raise ValueError(f"joint {j.Name} has {len(j.Keyframes)} frames, expected {n_frames}")
        q = np.array([(k.Rotation.w, k.Rotation.x, k.Rotation.y, k.Rotation.z) for k in j.Keyframes])
        local_r = _quat_to_matrix(q)
        if any(c.endswith("position") for c in j.Channels):
            t = np.array([tuple(k.Position) for k in j.Keyframes])
            if parent[i] < 0:
                t = t + np.array(tuple(j.Offset))
        else:
            t = np.broadcast_to(np.array(tuple(j.Offset)), (n_frames, 3))
        if parent[i] < 0:
            r, x = local_r, np.array(t, float)
        else:
            rp, xp = rot[parent[i]], pos[parent[i]]
            r = rp @ local_r
            x = xp + np.einsum("tij,tj->ti", rp, t)
        names.append(j.Name)
        parents.append(int(parent[i]))
        pos.append(x)
        rot.append(r)
    # End sites only exist on leaves (bvhio fills a dummy (0, 1, 0) elsewhere).
    for i, j in enumerate(layout):
        if not j.Children:
            names.append(f"{j.Name}_End")
            parents.append(i)
            pos.append(pos[i] + rot[i] @ np.array(tuple(j.EndSite)))
    return names, np.array(parents), np.stack(pos, axis=1)


def load_bvh(
    path: str | Path,
    *,
    units_m: float | None = None,
    fps: float | None = None,
    start_frame: int | None = None,
    family: str | None = None,
    center: bool = True,
    on_floor: bool = True,
) -> MocapClip:
    """Load a BVH clip as world joint positions (m, Z up, subject on the floor).

    Parameters
    ----------
    path : BVH file.
    units_m : metres per file unit; default from the skeleton family (CMU
        ASF units 0.05644, DAZ and CC rig cm, TUM mm).
    fps : true frame rate; default ``1 / Frame Time`` except for CMU trial
        62_xx files, which are read at 60 fps (see ``_CMU_60FPS_TRIAL``).
    start_frame : first frame to keep; default skips the T-pose and blend-in
        frames of the family (DAZ 5, CMU-MB 1, others 0).
    family : skeleton family key, to override the detection from joint names.
    center : shift so the mean pelvis x, y over the clip is at the origin.
    on_floor : shift vertically so the lowest point of the skeleton over the
        clip (a toe end site in practice) is at z = 0; skeletons without legs
        instead get their pelvis at :data:`STANDING_PELVIS_HEIGHT_M` scaled by
        the ratio of their torso length to the template's (median over the
        clip).

    Returns
    -------
    MocapClip with ``positions (T, J, 3)`` in metres.

    Raises
    ------
    MocapError : missing or unparsable file, unknown skeleton.
    """
    path = Path(path)
    bvh = _read(path)
    try:
        names, parents, pos = _world_positions(bvh)
    except ValueError as exc:
        raise MocapError(f"{path}: inconsistent BVH motion data ({exc})") from None
    fam = detect_family(names, path) if family is None else family
    if fam not in FAMILIES:
        raise MocapError(f"{path}: unknown skeleton family {fam!r} (known: {', '.join(FAMILIES)})")
    spec = FAMILIES[fam]
    scale = spec.units_m if units_m is None else float(units_m)
    if fps is None:
        fps = 1.0 / bvh.FrameTime if bvh.FrameTime > 0 else float("nan")
        if _CMU_60FPS_TRIAL.search(path.stem) and abs(fps - 120.0) < 1.0:
            fps = 60.0
    if not np.isfinite(fps) or fps <= 0:
        raise MocapError(f"{path}: invalid frame time {bvh.FrameTime!r}; pass fps=")
    start = spec.start_frame if start_frame is None else int(start_frame)
    if not 0 <= start < pos.shape[0]:
        raise MocapError(f"{path}: start frame {start} outside the clip's {pos.shape[0]} frames")

    pos = pos[start:] * scale @ _Y_UP_TO_Z_UP.T
    clip = MocapClip(
        name=path.stem,
        fps=float(fps),
        joint_names=tuple(names),
        positions=pos,
        source_path=path,
        family=fam,
        units_m=scale,
        start_frame=start,
        parents=parents,
    )
    pelvis = pelvis_trajectory(clip)
    if on_floor:
        if spec.has_legs:
            dz = -np.nanmin(pos[..., 2])
        else:
            from ambicap.body import DEFAULT_DIMENSIONS

            size = arm_length(clip) / (DEFAULT_DIMENSIONS.upper_arm + DEFAULT_DIMENSIONS.forearm)
            dz = STANDING_PELVIS_HEIGHT_M * size - np.nanmedian(pelvis[:, 2])
        pos[..., 2] += dz
    if center:
        pos[..., :2] -= np.nanmean(pelvis[:, :2], axis=0)
    return clip

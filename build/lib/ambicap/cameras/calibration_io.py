"""Readers and writers for multi-camera calibration files.

Maths
-----
All formats are converted to the OpenCV pinhole convention of
:class:`~ambicap.cameras.camera.Camera`: ``x_cam = R X + t`` with the camera
x right, y down, z forward, intrinsics ``K`` in pixels and distortion
``k1, k2, p1, p2, k3`` (OpenCV calib3d documentation). Rotations stored as
Rodrigues vectors are converted with ``cv2.Rodrigues``.

Formats
-------
* **Pose2Sim / anipose TOML** (one table per camera with ``name``, ``size``
  ``[w, h]``, ``matrix`` 3x3, ``distortions`` (4 or 5 values), ``rotation``
  (Rodrigues), ``translation``, optional ``fisheye``; non-camera tables such
  as ``[metadata]`` are skipped). Pose2Sim stores translations in metres;
  anipose stores them in the units of the calibration board (usually mm), so
  pass ``units="mm"`` for such files. Read with :mod:`tomllib`, written with
  ``tomli_w`` (floats are written with ``repr`` so round trips are exact
  except for the Rodrigues <-> matrix conversion, ~1e-15).
* **Qualisys QTM ``.qca.txt``** (XML). Per camera, ``transform`` gives the
  position ``C`` (mm, world Z up) and a matrix ``M`` (r11..r33, row-major)
  mapping world axes into the Qualisys camera frame (y up, z backwards);
  ``intrinsic`` gives focal lengths, principal point and distortion in 1/64
  units; ``fov_video`` the image window. Following the Pose2Sim converter
  (which reproduces Pose2Sim's ``Calib.toml`` to 0.01 px):
  ``R = diag(1, -1, -1) M``, ``t = -R C / 1000``, ``fx = focalLengthU / 64``,
  ``cx = centerPointU / 64 - left`` (likewise ``v``/``top``), ``k1, k2, k3 =
  radialDistortion1..3 / 64``, ``p1, p2 = tangentalDistortion1..2 / 64`` and
  ``size = (right - left + 1, bottom - top + 1)``. Serial numbers such as
  ``cam01`` are renamed ``cam_01`` to match Pose2Sim's TOML.
* **EasyMocap / OpenCV FileStorage** ``intri.yml`` + ``extri.yml``: a
  ``names`` list and per camera ``K_<name>``, ``dist_<name>``, ``R_<name>``
  (Rodrigues 3x1) or ``Rot_<name>`` (3x3), ``T_<name>`` (3x1, metres), and
  optionally ``H_<name>``/``W_<name>`` (image size; when absent the size is
  estimated as twice the principal point, with a warning).

Every camera read is checked by :mod:`ambicap.cameras.validate` (finite
values, plausible focal length, invertible distortion, proper rotation, image
size, rig extent). Errors are raised as :class:`CalibrationError` (a
``ValueError``) with a one-line message naming the file, the camera and the
offending field. The EasyMocap reader and writer live in
:mod:`ambicap.cameras.easymocap_io`.
"""

from __future__ import annotations

import os
import re
import tomllib
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from .calibration_common import camera_error, field_array, make_camera, make_rig, rodrigues, unit_scale
from .easymocap_io import read_easymocap, write_easymocap
from .rig import CameraRig
from .validate import CalibrationError, short_repr

__all__ = [
    "CalibrationError",
    "load_calibration",
    "save_calibration",
    "read_toml",
    "write_toml",
    "read_qca",
    "read_easymocap",
    "write_easymocap",
]

_CAMERA_KEYS = {"matrix", "distortions", "rotation", "translation", "size"}
_TOML_FIELDS = {"K": "matrix", "dist": "distortions", "R": "rotation", "t": "translation", "size": "size"}
_QCA_FIELDS = {"K": "intrinsic", "dist": "intrinsic", "R": "transform", "t": "transform", "size": "fov_video"}


def _undecodable(path: Path, exc: UnicodeDecodeError) -> CalibrationError:
    return CalibrationError(
        f"{path}: not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset {exc.start}): "
        "not a calibration file, or a corrupted one"
    )


# ----------------------------------------------------------------------- TOML
def read_toml(path: str | os.PathLike, units: str | float = "m") -> CameraRig:
    """Read a Pose2Sim or anipose calibration TOML.

    Parameters
    ----------
    path : path-like
        The ``.toml`` file.
    units : {"m", "cm", "mm"} or float
        Unit of ``translation`` in the file (Pose2Sim: metres; anipose: the
        board unit, usually ``"mm"``), or the factor that converts it to
        metres.

    Returns
    -------
    CameraRig
        Cameras in file order.
    """
    path = Path(path)
    scale = unit_scale(units)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise CalibrationError(f"calibration file not found: {path}") from None
    except OSError as exc:
        raise CalibrationError(f"{path}: cannot read: {exc.strerror or exc}") from None
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise _undecodable(path, exc) from None
    except tomllib.TOMLDecodeError as exc:
        raise camera_error(path, None, f"invalid TOML: {exc}") from None
    cams = []
    for key, sec in data.items():
        if not isinstance(sec, dict) or key == "metadata":
            continue
        if not (_CAMERA_KEYS & set(sec)) and not key.lower().startswith("cam"):
            continue
        name = str(sec.get("name", key))
        for field in ("size", "matrix", "distortions", "rotation", "translation"):
            if field not in sec:
                raise camera_error(path, name, f"missing field {field!r} (section [{key}])")
        if sec.get("fisheye", False):
            raise camera_error(path, name, "field 'fisheye' is true: the fisheye model is not supported")
        size = field_array(sec["size"], (2,), path, name, "size")
        K = field_array(sec["matrix"], (3, 3), path, name, "matrix")
        dist = field_array(sec["distortions"], (), path, name, "distortions", sizes=(4, 5, 8, 12, 14))
        rvec = field_array(sec["rotation"], (3,), path, name, "rotation")
        t = field_array(sec["translation"], (3,), path, name, "translation") * scale
        R = rodrigues(rvec, path, name, "rotation")
        cams.append(make_camera(path, name, K, dist, R, t, size, _TOML_FIELDS))
    if not cams:
        raise CalibrationError(f"{path}: no camera sections found")
    return make_rig(path, cams, _TOML_FIELDS)


def write_toml(rig: CameraRig, path: str | os.PathLike, units: str | float = "m") -> None:
    """Write a rig as a Pose2Sim calibration TOML.

    One ``[<name>]`` table per camera plus ``[metadata]``. Distortions are
    written as 4 values when ``k3 == 0`` (Pose2Sim's layout), otherwise 5.

    Parameters
    ----------
    rig : CameraRig
    path : path-like
    units : {"m", "cm", "mm"} or float
        Unit for ``translation`` (metres by default, as Pose2Sim expects).
    """
    scale = unit_scale(units)
    doc: dict[str, Any] = {}
    for cam in rig:
        dist = cam.dist if cam.dist[4] != 0.0 else cam.dist[:4]
        doc[cam.name] = {
            "name": cam.name,
            "size": [float(cam.size[0]), float(cam.size[1])],
            "matrix": cam.K.tolist(),
            "distortions": [float(v) for v in dist],
            "rotation": cam.rvec.tolist(),
            "translation": (cam.t / scale).tolist(),
            "fisheye": False,
        }
    doc["metadata"] = {"adjusted": False, "error": 0.0}
    path = Path(path)
    with open(path, "wb") as fh:
        tomli_w.dump(doc, fh)


# ------------------------------------------------------------------------ QCA
_SERIAL_RE = re.compile(r"^cam[_\-\s]?0*(\d+)$", re.IGNORECASE)


def _qca_name(serial: str | None, index: int) -> str:
    if serial:
        m = _SERIAL_RE.match(serial.strip())
        if m:
            return f"cam_{int(m.group(1)):02d}"
        return serial.strip()
    return f"cam_{index + 1:02d}"


def read_qca(path: str | os.PathLike) -> CameraRig:
    """Read a Qualisys QTM ``.qca.txt`` calibration export (XML).

    See the module docstring for the conversion. Inactive cameras
    (``active="0"``) are skipped. Positions in the file are millimetres.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    CameraRig
    """
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except FileNotFoundError:
        raise CalibrationError(f"calibration file not found: {path}") from None
    except ET.ParseError as exc:
        raise camera_error(path, None, f"invalid XML: {exc}") from None
    except (UnicodeError, LookupError) as exc:
        # expat itself reports undecodable bytes as ParseError; these come from an encoding the declaration names
        raise camera_error(path, None, f"invalid XML: {exc}") from None
    except OSError as exc:
        raise CalibrationError(f"{path}: cannot read: {exc.strerror or exc}") from None
    cams = []
    for i, el in enumerate(root.iter("camera")):
        if el.get("active", "1").strip() == "0":
            continue
        name = _qca_name(el.get("serial"), i)
        cams.append(_qca_camera(path, name, el))
    if not cams:
        raise CalibrationError(f"{path}: no camera sections found")
    return make_rig(path, cams, _QCA_FIELDS)


def _qca_number(path: Path, name: str, node: ET.Element, tag: str, key: str, default: float | None = None) -> float:
    """Attribute ``key`` of ``node`` as a float; CalibrationError naming ``tag.key`` if missing or not a number."""
    text = node.attrib.get(key)
    if text is None or (default is not None and not text.strip()):
        if default is None:
            raise camera_error(path, name, f"missing field '{tag}.{key}'")
        return default
    try:
        value = float(text)
    except ValueError:
        raise camera_error(path, name, f"field '{tag}.{key}' is not numeric: {short_repr(text)}") from None
    if not np.isfinite(value):
        raise camera_error(path, name, f"field '{tag}.{key}' is not finite: {short_repr(text)}")
    return value


def _qca_camera(path: Path, name: str, el: ET.Element):
    def attrs(tag: str, keys: tuple[str, ...]) -> list[float]:
        node = el.find(tag)
        if node is None:
            raise camera_error(path, name, f"missing field {tag!r}")
        return [_qca_number(path, name, node, tag, k) for k in keys]

    rkeys = tuple(f"r{a}{b}" for a in (1, 2, 3) for b in (1, 2, 3))
    tr = attrs("transform", ("x", "y", "z") + rkeys)
    C = np.array(tr[:3]) / 1000.0
    M = np.array(tr[3:]).reshape(3, 3)
    fu, fv, cu, cv = attrs("intrinsic", ("focalLengthU", "focalLengthV", "centerPointU", "centerPointV"))
    left, top, right, bottom = attrs("fov_video", ("left", "top", "right", "bottom"))
    intr = el.find("intrinsic")
    assert intr is not None  # attrs("intrinsic") raised otherwise
    dist_keys = ("radialDistortion1", "radialDistortion2", "tangentalDistortion1", "tangentalDistortion2")
    dist = [_qca_number(path, name, intr, "intrinsic", k, 0.0) / 64.0 for k in dist_keys + ("radialDistortion3",)]
    skew = _qca_number(path, name, intr, "intrinsic", "skew", 0.0)
    if skew != 0.0:
        warnings.warn(f"{path}: camera {name!r}: non-zero skew {skew} ignored", stacklevel=3)
    if el.get("viewrotation", "0").strip() not in ("0", ""):
        warnings.warn(f"{path}: camera {name!r}: viewrotation={el.get('viewrotation')} ignored", stacklevel=3)
    # Qualisys camera frame has y up and z backwards; flipping y and z gives OpenCV's.
    R = np.diag([1.0, -1.0, -1.0]) @ M
    t = -R @ C
    K = np.array([[fu / 64.0, 0.0, cu / 64.0 - left], [0.0, fv / 64.0, cv / 64.0 - top], [0.0, 0.0, 1.0]])
    size = (right - left + 1, bottom - top + 1)
    return make_camera(path, name, K, dist, R, t, size, _QCA_FIELDS)


# --------------------------------------------------------------- dispatching
def _sniff(path: Path) -> str:
    if path.is_dir():
        return "easymocap"
    name = path.name.lower()
    if name.endswith((".yml", ".yaml")):
        return "easymocap"
    if name.endswith(".toml"):
        return "toml"
    if name.endswith((".qca.txt", ".qca", ".xml")):
        return "qca"
    with open(path, "rb") as fh:
        head = fh.read(512).lstrip()
    if head.startswith(b"<"):
        return "qca"
    if head.startswith(b"%YAML"):
        return "easymocap"
    if head.startswith(b"["):
        return "toml"
    raise CalibrationError(f"{path}: unknown calibration format (expected .toml, .qca.txt, intri/extri .yml)")


def load_calibration(path: str | os.PathLike, units: str | float = "m") -> CameraRig:
    """Load a calibration, detecting the format from the path and contents.

    Parameters
    ----------
    path : path-like
        Pose2Sim/anipose ``.toml``, Qualisys ``.qca.txt``, or an EasyMocap
        folder / ``intri.yml`` / ``extri.yml``.
    units : {"m", "cm", "mm"} or float
        Translation unit for TOML and YAML files (e.g. ``"mm"`` for anipose).
        Qualisys files are always millimetres and ignore it.

    Returns
    -------
    CameraRig

    Raises
    ------
    CalibrationError
        File missing, format unknown, field missing or malformed, no cameras.
    """
    path = Path(path)
    if not path.exists():
        raise CalibrationError(f"calibration file not found: {path}")
    fmt = _sniff(path)
    if fmt == "toml":
        return read_toml(path, units)
    if fmt == "qca":
        return read_qca(path)
    return read_easymocap(path, units)


def save_calibration(rig: CameraRig, path: str | os.PathLike, units: str | float = "m") -> None:
    """Save a rig: Pose2Sim TOML for ``*.toml``, otherwise EasyMocap yml.

    Parameters
    ----------
    rig : CameraRig
    path : path-like
        ``*.toml`` writes Pose2Sim TOML; a folder (or a path without suffix)
        writes ``intri.yml`` + ``extri.yml`` inside it; ``*.yml`` writes both
        files next to it.
    units : {"m", "cm", "mm"} or float
        Translation unit to write.
    """
    path = Path(path)
    name = path.name.lower()
    if name.endswith(".toml"):
        write_toml(rig, path, units)
    elif name.endswith((".yml", ".yaml")):
        write_easymocap(rig, path.parent, units)
    elif path.suffix == "" or path.is_dir():
        write_easymocap(rig, path, units)
    else:
        raise ValueError(f"cannot tell the calibration format to write from {path} (use .toml or a folder)")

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

Errors are raised as :class:`CalibrationError` (a ``ValueError``) with a
one-line message naming the file, the camera and the offending field.
"""

from __future__ import annotations

import os
import re
import tomllib
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import tomli_w

from .camera import Camera
from .rig import CameraRig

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

_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
_CAMERA_KEYS = {"matrix", "distortions", "rotation", "translation", "size"}


class CalibrationError(ValueError):
    """A calibration file is missing, of unknown format, or malformed."""


def _unit_scale(units: str | float) -> float:
    if isinstance(units, str):
        try:
            return _UNITS[units.lower()]
        except KeyError:
            raise ValueError(
                f"units must be one of {sorted(_UNITS)} or a float factor to metres, got {units!r}"
            ) from None
    scale = float(units)
    if not scale > 0:
        raise ValueError(f"units scale factor must be > 0, got {units!r}")
    return scale


def _err(path, cam, msg) -> CalibrationError:
    where = f"{path}: camera {cam!r}: " if cam is not None else f"{path}: "
    return CalibrationError(where + msg)


def _array(value: Any, shape: tuple, path, cam, field: str, sizes: tuple | None = None) -> np.ndarray:
    """Convert a field to a float array of the given shape, or raise CalibrationError."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise _err(path, cam, f"field {field!r} is not numeric: {value!r}") from None
    if sizes is not None:
        if arr.ndim != 1 and arr.size in sizes:
            arr = arr.ravel()
        if arr.ndim != 1 or arr.size not in sizes:
            raise _err(
                path, cam, f"field {field!r} must hold {' or '.join(map(str, sizes))} values, got shape {arr.shape}"
            )
    elif arr.shape != shape:
        if arr.size == int(np.prod(shape)) and len(shape) == 1:
            arr = arr.reshape(shape)
        else:
            want = "x".join(map(str, shape))
            raise _err(path, cam, f"field {field!r} must be {want}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise _err(path, cam, f"field {field!r} contains non-finite values")
    return arr


def _make_camera(path, cam, K, dist, R, t, size) -> Camera:
    try:
        return Camera(cam, K, dist, R, t, size)
    except ValueError as exc:
        raise _err(path, cam, str(exc)) from None


def _rodrigues(rvec: np.ndarray) -> np.ndarray:
    return cv2.Rodrigues(np.asarray(rvec, dtype=np.float64).reshape(3, 1))[0]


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
    scale = _unit_scale(units)
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise CalibrationError(f"calibration file not found: {path}") from None
    except tomllib.TOMLDecodeError as exc:
        raise CalibrationError(f"{path}: invalid TOML: {exc}") from None
    cams = []
    for key, sec in data.items():
        if not isinstance(sec, dict) or key == "metadata":
            continue
        if not (_CAMERA_KEYS & set(sec)) and not key.lower().startswith("cam"):
            continue
        name = str(sec.get("name", key))
        for field in ("size", "matrix", "distortions", "rotation", "translation"):
            if field not in sec:
                raise _err(path, name, f"missing field {field!r} (section [{key}])")
        if sec.get("fisheye", False):
            raise _err(path, name, "field 'fisheye' is true: the fisheye model is not supported")
        size = _array(sec["size"], (2,), path, name, "size")
        K = _array(sec["matrix"], (3, 3), path, name, "matrix")
        dist = _array(sec["distortions"], (), path, name, "distortions", sizes=(4, 5, 8, 12, 14))
        rvec = _array(sec["rotation"], (3,), path, name, "rotation")
        t = _array(sec["translation"], (3,), path, name, "translation") * scale
        cams.append(_make_camera(path, name, K, dist, _rodrigues(rvec), t, size))
    if not cams:
        raise CalibrationError(f"{path}: no camera sections found")
    return _rig(path, cams)


def _rig(path, cams) -> CameraRig:
    try:
        return CameraRig(cams)
    except ValueError as exc:
        raise CalibrationError(f"{path}: {exc}") from None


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
    scale = _unit_scale(units)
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
        raise CalibrationError(f"{path}: invalid XML: {exc}") from None
    cams = []
    for i, el in enumerate(root.iter("camera")):
        if el.get("active", "1").strip() == "0":
            continue
        name = _qca_name(el.get("serial"), i)

        def attrs(tag: str, keys: tuple[str, ...]) -> list[float]:
            node = el.find(tag)
            if node is None:
                raise _err(path, name, f"missing field {tag!r}")
            out = []
            for k in keys:
                if k not in node.attrib:
                    raise _err(path, name, f"missing field '{tag}.{k}'")
                try:
                    out.append(float(node.attrib[k]))
                except ValueError:
                    raise _err(path, name, f"field '{tag}.{k}' is not numeric: {node.attrib[k]!r}") from None
            return out

        rkeys = tuple(f"r{a}{b}" for a in (1, 2, 3) for b in (1, 2, 3))
        tr = attrs("transform", ("x", "y", "z") + rkeys)
        C = np.array(tr[:3]) / 1000.0
        M = np.array(tr[3:]).reshape(3, 3)
        fu, fv, cu, cv = attrs("intrinsic", ("focalLengthU", "focalLengthV", "centerPointU", "centerPointV"))
        left, top, right, bottom = attrs("fov_video", ("left", "top", "right", "bottom"))
        intr = el.find("intrinsic")
        dist = []
        for k in (
            "radialDistortion1",
            "radialDistortion2",
            "tangentalDistortion1",
            "tangentalDistortion2",
            "radialDistortion3",
        ):
            try:
                dist.append(float(intr.attrib.get(k, 0.0)) / 64.0)
            except ValueError:
                raise _err(path, name, f"field 'intrinsic.{k}' is not numeric: {intr.attrib[k]!r}") from None
        skew = float(intr.attrib.get("skew", 0.0) or 0.0)
        if skew != 0.0:
            warnings.warn(f"{path}: camera {name!r}: non-zero skew {skew} ignored", stacklevel=2)
        if el.get("viewrotation", "0").strip() not in ("0", ""):
            warnings.warn(f"{path}: camera {name!r}: viewrotation={el.get('viewrotation')} ignored", stacklevel=2)
        # Qualisys camera frame has y up and z backwards; flipping y and z gives OpenCV's.
        R = np.diag([1.0, -1.0, -1.0]) @ M
        t = -R @ C
        K = np.array([[fu / 64.0, 0.0, cu / 64.0 - left], [0.0, fv / 64.0, cv / 64.0 - top], [0.0, 0.0, 1.0]])
        size = (right - left + 1, bottom - top + 1)
        cams.append(_make_camera(path, name, K, dist, R, t, size))
    if not cams:
        raise CalibrationError(f"{path}: no camera sections found")
    return _rig(path, cams)


# ------------------------------------------------------------------ EasyMocap
def _easymocap_paths(path: Path) -> tuple[Path, Path]:
    if path.is_dir():
        intri, extri = path / "intri.yml", path / "extri.yml"
    else:
        stem = path.name
        if "intri" in stem:
            intri, extri = path, path.with_name(stem.replace("intri", "extri"))
        elif "extri" in stem:
            intri, extri = path.with_name(stem.replace("extri", "intri")), path
        else:
            raise CalibrationError(f"{path}: cannot tell whether this is intri.yml or extri.yml")
    for p in (intri, extri):
        if not p.is_file():
            raise CalibrationError(f"calibration file not found: {p}")
    return intri, extri


def _open_fs(path: Path) -> cv2.FileStorage:
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as exc:
        # cv2 surfaces parser failures as cv2.error or, in some builds, SystemError
        inner = exc.__cause__ or exc.__context__ or exc
        msg = " ".join(str(inner).split())
        raise CalibrationError(f"{path}: cannot parse OpenCV FileStorage: {msg}") from None
    if not fs.isOpened():
        raise CalibrationError(f"{path}: cannot open as OpenCV FileStorage")
    return fs


def _fs_names(fs: cv2.FileStorage, path: Path) -> list[str]:
    node = fs.getNode("names")
    if node.empty() or node.isNone():
        raise _err(path, None, "missing field 'names'")
    if not node.isSeq():
        raise _err(path, None, "field 'names' must be a list")
    names = []
    for i in range(node.size()):
        item = node.at(i)
        names.append(item.string() if item.isString() else str(int(item.real())))
    return names


def _fs_mat(fs, path, cam, key, required=True):
    node = fs.getNode(key)
    if node.empty() or node.isNone():
        if required:
            raise _err(path, cam, f"missing field {key!r}")
        return None
    if node.isReal() or node.isInt():
        return np.array(node.real())
    mat = node.mat()
    if mat is None:
        raise _err(path, cam, f"field {key!r} is not a matrix")
    return np.asarray(mat, dtype=np.float64)


def read_easymocap(path: str | os.PathLike, units: str | float = "m") -> CameraRig:
    """Read EasyMocap / OpenCV ``intri.yml`` + ``extri.yml``.

    Parameters
    ----------
    path : path-like
        A folder holding both files, or the path of either one (the other is
        found by swapping ``intri`` and ``extri`` in the file name).
    units : {"m", "cm", "mm"} or float
        Unit of ``T_<name>`` (metres by default).

    Returns
    -------
    CameraRig
        Cameras in the order of ``intri.yml``'s ``names``.
    """
    path = Path(path)
    if not path.exists():
        raise CalibrationError(f"calibration file not found: {path}")
    scale = _unit_scale(units)
    intri_p, extri_p = _easymocap_paths(path)
    fi, fe = _open_fs(intri_p), _open_fs(extri_p)
    try:
        names = _fs_names(fi, intri_p)
        cams = []
        for n in names:
            K = _array(_fs_mat(fi, intri_p, n, f"K_{n}"), (3, 3), intri_p, n, f"K_{n}")
            dist = _array(_fs_mat(fi, intri_p, n, f"dist_{n}"), (), intri_p, n, f"dist_{n}", sizes=(4, 5, 8, 12, 14))
            rot = _fs_mat(fe, extri_p, n, f"Rot_{n}", required=False)
            if rot is not None:
                R = _array(rot, (3, 3), extri_p, n, f"Rot_{n}")
            else:
                rvec = _fs_mat(fe, extri_p, n, f"R_{n}", required=False)
                if rvec is None:
                    raise _err(extri_p, n, f"missing field 'R_{n}' (or 'Rot_{n}')")
                R = _rodrigues(_array(rvec, (3,), extri_p, n, f"R_{n}"))
            t = _array(_fs_mat(fe, extri_p, n, f"T_{n}"), (3,), extri_p, n, f"T_{n}") * scale
            W = _fs_mat(fi, intri_p, n, f"W_{n}", required=False)
            H = _fs_mat(fi, intri_p, n, f"H_{n}", required=False)
            if W is not None and H is not None:
                size = (int(W), int(H))
            else:
                # EasyMocap files often lack the image size; the principal point is the best guess.
                size = (int(round(2 * K[0, 2] + 1)), int(round(2 * K[1, 2] + 1)))
                warnings.warn(f"{intri_p}: camera {n!r}: no W_{n}/H_{n}, image size estimated as {size}", stacklevel=2)
            cams.append(_make_camera(intri_p, n, K, dist, R, t, size))
    finally:
        fi.release()
        fe.release()
    if not cams:
        raise CalibrationError(f"{intri_p}: no cameras listed in 'names'")
    return _rig(intri_p, cams)


def write_easymocap(rig: CameraRig, folder: str | os.PathLike, units: str | float = "m") -> tuple[Path, Path]:
    """Write ``intri.yml`` and ``extri.yml`` (EasyMocap layout) into ``folder``.

    Besides EasyMocap's keys, ``W_<name>`` and ``H_<name>`` store the image
    size so that a round trip is lossless.

    Returns
    -------
    (Path, Path)
        The intri and extri paths.
    """
    scale = _unit_scale(units)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    intri_p, extri_p = folder / "intri.yml", folder / "extri.yml"
    fi = cv2.FileStorage(str(intri_p), cv2.FILE_STORAGE_WRITE)
    fe = cv2.FileStorage(str(extri_p), cv2.FILE_STORAGE_WRITE)
    try:
        for fs in (fi, fe):
            fs.startWriteStruct("names", cv2.FileNode_SEQ)
            for n in rig.names:
                fs.write("", n)
            fs.endWriteStruct()
        for cam in rig:
            n = cam.name
            fi.write(f"K_{n}", cam.K)
            fi.write(f"dist_{n}", cam.dist.reshape(1, 5))
            fi.write(f"W_{n}", int(cam.size[0]))
            fi.write(f"H_{n}", int(cam.size[1]))
            fe.write(f"R_{n}", cam.rvec.reshape(3, 1))
            fe.write(f"Rot_{n}", cam.R)
            fe.write(f"T_{n}", (cam.t / scale).reshape(3, 1))
    finally:
        fi.release()
        fe.release()
    return intri_p, extri_p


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

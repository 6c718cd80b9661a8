"""EasyMocap / OpenCV FileStorage calibrations: ``intri.yml`` + ``extri.yml``.

Layout (EasyMocap, ``easymocap/mytools/camera_utils.py``): a ``names`` list
and per camera ``K_<name>`` (3x3, pixels), ``dist_<name>`` (OpenCV
``k1 k2 p1 p2 [k3]``) and optionally ``H_<name>``/``W_<name>`` (image size)
in ``intri.yml``; ``R_<name>`` (Rodrigues 3x1) or ``Rot_<name>`` (3x3) and
``T_<name>`` (3x1, metres) in ``extri.yml``. When the image size is absent
it is estimated as twice the principal point plus one pixel, with a warning.

Reading
-------
The file is parsed by ``cv2.FileStorage``, but matrices are *not* read with
``FileNode.mat()``: that call asserts (``cv2.error``) on a ``data`` list
whose length is not ``rows x cols``, on a missing ``dt``/``data``/``rows``,
on non-numeric data or on a scalar, and would allocate whatever
``rows x cols`` claims. Instead each ``!!opencv-matrix`` map is checked
(``rows``, ``cols`` positive integers, ``dt`` a one-channel type, ``data`` a
list of exactly ``rows x cols`` numbers) and copied into numpy element by
element. The whole file is converted into plain Python values inside one
function that releases the storage before returning, and no ``FileNode``
outlives it, not even through an exception's traceback: nodes point into the
storage's buffers, and touching or finalising them after ``release()`` is
what crashed the interpreter at exit (SIGSEGV/SIGABRT) before.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from .calibration_common import camera_error, field_array, make_camera, make_rig, rodrigues, unit_scale
from .rig import CameraRig
from .validate import CalibrationError, short_repr

__all__ = ["read_easymocap", "write_easymocap"]

# One-channel element types of cv::FileStorage ("3d" etc. are multi-channel images, not calibrations).
_ONE_CHANNEL_DT = {"u", "c", "w", "s", "i", "f", "d", "h"}
_MAX_MATRIX_SIDE = 64  # calibrations hold 3x3, 3x1 and 1x14 at most
_MAX_LIST = 10000  # camera names


@dataclass(frozen=True)
class _Unreadable:
    """A top-level entry that is present but not a number, string, list of those, or a numeric matrix."""

    reason: str


def _scalar(node: cv2.FileNode) -> Any:
    if node.isInt() or node.isReal():
        return float(node.real())
    if node.isString():
        return node.string()
    if node.isNone():
        return None
    return _Unreadable("a list or mapping where a number or string is expected")


def _matrix(node: cv2.FileNode) -> np.ndarray | _Unreadable:
    keys = set(node.keys())
    missing = [k for k in ("rows", "cols", "dt", "data") if k not in keys]
    if missing:
        return _Unreadable(f"no {', '.join(repr(k) for k in missing)}")
    shape = []
    for k in ("rows", "cols"):
        n = node.getNode(k)
        v = n.real() if n.isInt() else float("nan")
        if not 1 <= v <= _MAX_MATRIX_SIDE:
            return _Unreadable(f"{k!r} must be an integer in 1..{_MAX_MATRIX_SIDE}")
        shape.append(int(v))
    dt = node.getNode("dt")
    if not dt.isString() or dt.string() not in _ONE_CHANNEL_DT:
        return _Unreadable(f"'dt' must be one of {''.join(sorted(_ONE_CHANNEL_DT))}")
    data = node.getNode("data")
    if not data.isSeq():
        return _Unreadable("'data' must be a list of numbers")
    count = data.size()
    if count != shape[0] * shape[1]:
        return _Unreadable(f"'data' holds {count} values for rows x cols = {shape[0]}x{shape[1]}")
    values = []
    for i in range(count):
        item = data.at(i)
        if not (item.isInt() or item.isReal()):
            return _Unreadable("'data' must be a list of numbers")
        values.append(item.real())
    return np.array(values, dtype=np.float64).reshape(shape)


def _value(node: cv2.FileNode) -> Any:
    if node.isMap():
        mat = _matrix(node)
        return _Unreadable(f"not a usable OpenCV matrix: {mat.reason}") if isinstance(mat, _Unreadable) else mat
    if node.isSeq():
        if node.size() > _MAX_LIST:
            return _Unreadable(f"a list of {node.size()} items")
        return [_scalar(node.at(i)) for i in range(node.size())]
    return _scalar(node)


def _entries(fs: cv2.FileStorage) -> dict[str, Any]:
    root = fs.root()
    if not root.isMap():
        return {}
    return {key: _value(root.getNode(key)) for key in root.keys()}


def _read_storage(path: Path) -> dict[str, Any]:
    """Every top-level entry of an OpenCV FileStorage file as plain Python/numpy values.

    The storage is released before returning, and no ``cv2.FileNode`` is
    referenced afterwards: the nodes live only in the frames of
    :func:`_entries`, and an exception raised there is turned into a message
    string before the storage is released (see the module docstring).
    """
    problem = None
    entries: dict[str, Any] = {}
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as exc:
        # cv2 surfaces parser failures as cv2.error or, in some builds, SystemError
        inner = exc.__cause__ or exc.__context__ or exc
        problem = f"cannot parse OpenCV FileStorage: {inner}"
    else:
        try:
            if fs.isOpened():
                entries = _entries(fs)
            else:
                problem = "cannot open as OpenCV FileStorage"
        except UnicodeDecodeError as exc:
            problem = f"not UTF-8 text (byte 0x{exc.object[exc.start]:02x} in a key or string)"
        except (cv2.error, SystemError) as exc:
            problem = f"cannot read OpenCV FileStorage: {exc}"
        finally:
            fs.release()
            del fs
    if problem is not None:
        raise camera_error(path, None, problem)
    return entries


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


def _names(entries: dict[str, Any], path: Path) -> list[str]:
    names = entries.get("names")
    if names is None:
        raise camera_error(path, None, "missing field 'names'")
    if not isinstance(names, list):
        raise camera_error(path, None, "field 'names' must be a list")
    out = []
    for item in names:
        if isinstance(item, str):
            out.append(item)
        elif isinstance(item, float) and item.is_integer():
            out.append(str(int(item)))
        else:
            raise camera_error(path, None, f"field 'names' must list strings or integers, got {short_repr(item)}")
    return out


def _field(entries: dict[str, Any], path: Path, cam: str, key: str, required: bool = True) -> Any:
    value = entries.get(key)
    if value is None:
        if required:
            raise camera_error(path, cam, f"missing field {key!r}")
        return None
    if isinstance(value, _Unreadable):
        raise camera_error(path, cam, f"field {key!r} is {value.reason}")
    if isinstance(value, str):
        raise camera_error(path, cam, f"field {key!r} is not numeric: {short_repr(value)}")
    return value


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
    scale = unit_scale(units)
    intri_p, extri_p = _easymocap_paths(path)
    intri, extri = _read_storage(intri_p), _read_storage(extri_p)
    names = _names(intri, intri_p)
    cams = []
    for n in names:
        K = field_array(_field(intri, intri_p, n, f"K_{n}"), (3, 3), intri_p, n, f"K_{n}")
        dist = field_array(_field(intri, intri_p, n, f"dist_{n}"), (), intri_p, n, f"dist_{n}", sizes=(4, 5, 8, 12, 14))
        rot = _field(extri, extri_p, n, f"Rot_{n}", required=False)
        if rot is not None:
            rot_key = f"Rot_{n}"
            R = field_array(rot, (3, 3), extri_p, n, rot_key)
        else:
            rot_key = f"R_{n}"
            rvec = _field(extri, extri_p, n, rot_key, required=False)
            if rvec is None:
                raise camera_error(extri_p, n, f"missing field 'R_{n}' (or 'Rot_{n}')")
            R = rodrigues(field_array(rvec, (3,), extri_p, n, rot_key), extri_p, n, rot_key)
        t = field_array(_field(extri, extri_p, n, f"T_{n}"), (3,), extri_p, n, f"T_{n}") * scale
        W = _field(intri, intri_p, n, f"W_{n}", required=False)
        H = _field(intri, intri_p, n, f"H_{n}", required=False)
        if W is not None and H is not None:
            size_key = f"W_{n}/H_{n}"
            size = field_array([W, H], (2,), intri_p, n, size_key, sizes=(2,))
        else:
            # EasyMocap files often lack the image size; the principal point is the best guess.
            size_key = f"W_{n}/H_{n} (estimated from K_{n})"
            estimate = (int(round(2 * K[0, 2] + 1)), int(round(2 * K[1, 2] + 1)))
            warnings.warn(f"{intri_p}: camera {n!r}: no W_{n}/H_{n}, image size estimated as {estimate}", stacklevel=2)
            size = np.array(estimate, dtype=np.float64)
        fields = {
            "K": (intri_p, f"K_{n}"),
            "dist": (intri_p, f"dist_{n}"),
            "size": (intri_p, size_key),
            "R": (extri_p, rot_key),
            "t": (extri_p, f"T_{n}"),
        }
        cams.append(make_camera(intri_p, n, K, dist, R, t, size, fields))
    if not cams:
        raise CalibrationError(f"{intri_p}: no cameras listed in 'names'")
    return make_rig(intri_p, cams, {"t": (extri_p, "T_{name}")})


def write_easymocap(rig: CameraRig, folder: str | os.PathLike, units: str | float = "m") -> tuple[Path, Path]:
    """Write ``intri.yml`` and ``extri.yml`` (EasyMocap layout) into ``folder``.

    Besides EasyMocap's keys, ``W_<name>`` and ``H_<name>`` store the image
    size so that a round trip is lossless.

    Returns
    -------
    (Path, Path)
        The intri and extri paths.
    """
    scale = unit_scale(units)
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

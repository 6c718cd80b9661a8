"""Helpers shared by the calibration readers: units, field conversion, building validated cameras and rigs.

Each reader converts a field with :func:`field_array` (numeric, shape, finite),
then builds the camera with :func:`make_camera` and the rig with
:func:`make_rig`, which apply the rules of :mod:`ambicap.cameras.validate`,
so every format is checked the same way and every error is one line naming
the file, the camera and the field.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import cv2
import numpy as np

from .camera import Camera
from .rig import CameraRig
from .validate import CalibrationError, FieldNames, camera_error, check_parameters, check_rig_layout, short_repr

__all__ = ["unit_scale", "field_array", "make_camera", "make_rig", "rodrigues", "camera_error", "CalibrationError"]

_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}


def unit_scale(units: str | float) -> float:
    """Factor from ``units`` ("m", "cm", "mm", or a factor to metres) to metres."""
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


def field_array(
    value: Any,
    shape: tuple[int, ...],
    path: str | os.PathLike[str],
    cam: str | None,
    field: str,
    sizes: Sequence[int] | None = None,
) -> np.ndarray:
    """A field as a finite float64 array of ``shape`` (or a vector of one of ``sizes`` lengths)."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise camera_error(path, cam, f"field {field!r} is not numeric: {short_repr(value)}") from None
    if sizes is not None:
        if arr.ndim != 1 and arr.size in sizes:
            arr = arr.ravel()
        if arr.ndim != 1 or arr.size not in sizes:
            raise camera_error(
                path, cam, f"field {field!r} must hold {' or '.join(map(str, sizes))} values, got shape {arr.shape}"
            )
    elif arr.shape != shape:
        if arr.size == int(np.prod(shape)) and len(shape) == 1:
            arr = arr.reshape(shape)
        else:
            want = "x".join(map(str, shape))
            raise camera_error(path, cam, f"field {field!r} must be {want}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise camera_error(path, cam, f"field {field!r} contains non-finite values")
    return arr


def make_camera(
    path: str | os.PathLike[str],
    name: str,
    K: Any,
    dist: Any,
    R: Any,
    t: Any,
    size: Any,
    fields: FieldNames | None = None,
) -> Camera:
    """A :class:`Camera` whose parameters passed :func:`~ambicap.cameras.validate.check_parameters`."""
    check_parameters(name, K, dist, R, t, size, path, fields)
    try:
        return Camera(name, K, dist, R, t, size)
    except ValueError as exc:
        # Camera's own messages start with "camera '<name>': "; the prefix is added here once.
        msg = str(exc).removeprefix(f"camera {name!r}: ")
        raise camera_error(path, name, msg) from None


def make_rig(path: str | os.PathLike[str], cams: Sequence[Camera], fields: FieldNames | None = None) -> CameraRig:
    """A :class:`CameraRig` of already checked cameras, with unique names and a sane layout."""
    try:
        rig = CameraRig(cams)
    except ValueError as exc:
        raise camera_error(path, None, str(exc)) from None
    check_rig_layout(rig, path, fields)
    return rig


def rodrigues(rvec: np.ndarray, path: str | os.PathLike[str], cam: str, field: str) -> np.ndarray:
    """Rotation matrix (3, 3) of a Rodrigues vector (3,), radians; CalibrationError naming ``field`` on failure."""
    try:
        return cv2.Rodrigues(np.asarray(rvec, dtype=np.float64).reshape(3, 1))[0]
    except cv2.error:
        raise camera_error(path, cam, f"field {field!r} is not a usable Rodrigues vector: {short_repr(rvec)}") from None

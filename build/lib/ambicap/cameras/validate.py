"""Plausibility checks of calibrated cameras, shared by every calibration reader.

A calibration file can parse and still describe a camera no lens or rig can
have; such a camera silently yields NaN or absurd projections much later.
Every reader (:mod:`ambicap.cameras.calibration_io`) therefore passes each
camera through :func:`check_parameters` before building it, and the rig
through :func:`validate_rig`, so the rules live here once:

* every value finite;
* image size ``16 <= width, height <= 20000`` pixels;
* ``K`` upper triangular with ``K[2] = [0, 0, 1]``, ``fx, fy > 0``, skew
  ``|s| <= fx``, the principal point within one image size of the image, and
  a field of view ``2 atan(w / (2 fx))`` (likewise ``h``, ``fy``) between 1
  and 179 degrees;
* OpenCV distortion ``k1, k2, p1, p2, k3`` (OpenCV calib3d documentation):
  ``|k_i| <= 100`` and ``|p_i| <= 1``, no non-zero rational or thin-prism
  terms, and the radial map ``r -> r (1 + k1 r^2 + k2 r^4 + k3 r^6)``
  strictly increasing from the principal point until it reaches the image
  corner farthest from it, so that every pixel has one ray (the map must get
  there within 4x the corner's distorted radius). Tangential terms, bounded
  above, are left out of this test;
* ``R`` a proper rotation (``R R^T = I`` to 1e-6, ``det R > 0``);
* camera centres within 1000 km of the world origin and within 10 km of each
  other. (A human-scale rig spans metres; 10 km still admits an anipose file
  in millimetres read as metres, which some users do on purpose.)

Failures raise :class:`CalibrationError` (a ``ValueError``) with one line
``<file>: camera '<name>': field '<field>': <problem>``, where ``<field>`` is
the name the file format uses (e.g. ``matrix`` in TOML, ``K_cam01`` in
EasyMocap's ``intri.yml``).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any, TypeAlias

import numpy as np

from .camera import Camera
from .rig import CameraRig

__all__ = [
    "CalibrationError",
    "camera_error",
    "short_repr",
    "check_parameters",
    "check_rig_layout",
    "validate_camera",
    "validate_rig",
]

MIN_IMAGE_PX = 16
MAX_IMAGE_PX = 20000
MIN_FOV_DEG = 1.0
MAX_FOV_DEG = 179.0
MAX_RADIAL = 100.0
MAX_TANGENTIAL = 1.0
MAX_DISTANCE_FROM_ORIGIN_M = 1e6
MAX_RIG_SPAN_M = 1e3  # a room, a hall or a sports field; a millimetre file read as metres is kilometres
_ROTATION_ATOL = 1e-6  # as Camera's own check
_FOLD_SEARCH = 4.0  # undistorted radii searched, in units of the corner's distorted radius

Source: TypeAlias = str | os.PathLike[str] | None
# Camera attribute ("K", "dist", "R", "t", "size") -> the field name in the file, or
# (file, field name) when that field lives in another file; "{name}" is replaced by
# the camera name.
FieldNames: TypeAlias = Mapping[str, str | tuple[str | os.PathLike[str], str]]


class CalibrationError(ValueError):
    """A calibration file is missing, of unknown format, malformed, or describes an impossible camera."""


def _where(source: Source, name: str | None) -> str:
    parts = [] if source is None else [str(source)]
    if name is not None:
        parts.append(f"camera {name!r}")
    return ": ".join(parts)


def camera_error(source: Source, name: str | None, msg: str) -> CalibrationError:
    """``CalibrationError("<source>: camera '<name>': <msg>")``, on one line."""
    where = _where(source, name)
    text = f"{where}: {msg}" if where else msg
    return CalibrationError(" ".join(text.split()))


class _Fields:
    """Resolves a camera attribute to (file, field label) for error messages."""

    def __init__(self, source: Source, name: str, fields: FieldNames | None):
        self.source, self.name, self.fields = source, name, dict(fields or {})

    def error(self, attr: str, problem: str) -> CalibrationError:
        spec = self.fields.get(attr, attr)
        source, label = spec if isinstance(spec, tuple) else (self.source, spec)
        label = label.replace("{name}", self.name)
        return camera_error(source, self.name, f"field {label!r}: {problem}")


def short_repr(value: Any, limit: int = 60) -> str:
    """``repr(value)`` cut to ``limit`` characters, for quoting file contents in a one-line message."""
    text = " ".join(repr(value).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _fmt(values: Any) -> str:
    return np.array2string(np.asarray(values, dtype=np.float64), precision=6, separator=", ")


def _as_array(f: _Fields, attr: str, value: Any) -> np.ndarray:
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise f.error(attr, f"is not numeric: {short_repr(value)}") from None
    if not np.all(np.isfinite(arr)):
        raise f.error(attr, f"contains non-finite values: {_fmt(arr)}")
    return arr


def _check_size(f: _Fields, size: Any) -> tuple[float, float]:
    arr = _as_array(f, "size", size).ravel()
    if arr.size != 2:
        raise f.error("size", f"must hold 2 values (width, height), got {arr.size}")
    w, h = (float(v) for v in arr)
    for what, v in (("width", w), ("height", h)):
        if not MIN_IMAGE_PX <= round(v) <= MAX_IMAGE_PX:
            raise f.error("size", f"image {what} {v:g} px is outside {MIN_IMAGE_PX}..{MAX_IMAGE_PX} px")
    return float(round(w)), float(round(h))


def _check_K(f: _Fields, K: Any, w: float, h: float) -> np.ndarray:
    K = _as_array(f, "K", K)
    if K.shape != (3, 3):
        raise f.error("K", f"must be 3x3, got shape {K.shape}")
    if K[1, 0] != 0.0 or not np.allclose(K[2], [0.0, 0.0, 1.0]):
        raise f.error("K", "must be upper triangular with last row [0, 0, 1]")
    fx, s, cx, fy, cy = K[0, 0], K[0, 1], K[0, 2], K[1, 1], K[1, 2]
    for axis, focal, extent in (("fx", fx, w), ("fy", fy, h)):
        if not focal > 0:
            raise f.error("K", f"focal length {axis}={focal:g} px must be > 0")
        fov = np.degrees(2.0 * np.arctan2(extent, 2.0 * focal))
        if not MIN_FOV_DEG <= fov <= MAX_FOV_DEG:
            raise f.error(
                "K",
                f"focal length {axis}={focal:g} px gives a field of view of {fov:.3g} deg over {extent:g} px "
                f"(expected {MIN_FOV_DEG:g}..{MAX_FOV_DEG:g} deg)",
            )
    if abs(s) > fx:
        raise f.error("K", f"skew {s:g} px exceeds fx={fx:g} px")
    for axis, c, extent in (("cx", cx, w), ("cy", cy, h)):
        if not -extent <= c <= 2.0 * extent:
            raise f.error(
                "K", f"principal point {axis}={c:g} px is more than one image size off the {extent:g} px image"
            )
    return K


def _check_dist(f: _Fields, dist: Any, K: np.ndarray, w: float, h: float) -> None:
    d = _as_array(f, "dist", dist).ravel()
    if d.size not in (4, 5) and not (d.size > 5 and np.all(d[5:] == 0.0)):
        raise f.error("dist", f"must hold 4 or 5 coefficients (k1 k2 p1 p2 [k3]), got {d.size}")
    d = np.concatenate([d, np.zeros(max(0, 5 - d.size))])[:5]
    k1, k2, p1, p2, k3 = (float(v) for v in d)
    for label, v in (("k1", k1), ("k2", k2), ("k3", k3)):
        if abs(v) > MAX_RADIAL:
            raise f.error("dist", f"radial coefficient {label}={v:g} is beyond +-{MAX_RADIAL:g}")
    for label, v in (("p1", p1), ("p2", p2)):
        if abs(v) > MAX_TANGENTIAL:
            raise f.error("dist", f"tangential coefficient {label}={v:g} is beyond +-{MAX_TANGENTIAL:g}")
    if k1 == k2 == k3 == 0.0:
        return
    fx, cx, fy, cy = K[0, 0], K[0, 2], K[1, 1], K[1, 2]
    # Distorted normalized radius of the image corner farthest from the principal point.
    corners_u = np.array([-0.5, w - 0.5])
    corners_v = np.array([-0.5, h - 0.5])
    r_corner = float(np.max(np.hypot(*np.meshgrid((corners_u - cx) / fx, (corners_v - cy) / fy))))
    r = np.linspace(0.0, _FOLD_SEARCH * r_corner, 4097)
    r2 = r * r
    g = r * (1.0 + r2 * (k1 + r2 * (k2 + r2 * k3)))
    dg = 1.0 + r2 * (3.0 * k1 + r2 * (5.0 * k2 + r2 * 7.0 * k3))
    fold = int(np.argmax(dg <= 0.0)) if np.any(dg <= 0.0) else r.size
    if np.max(g[:fold]) < r_corner:
        corner = f"the image corner {r_corner * fx:.0f} px from the principal point"
        if fold < r.size:
            how = f"folds back at {r[fold] * fx:.0f} px (undistorted), before reaching {corner}"
        else:
            how = f"does not reach {corner} within {_FOLD_SEARCH:g}x that radius"
        raise f.error("dist", f"radial distortion k1={k1:g} k2={k2:g} k3={k3:g} is not invertible: the map {how}")


def _check_R(f: _Fields, R: Any) -> np.ndarray:
    R = _as_array(f, "R", R)
    if R.shape != (3, 3):
        raise f.error("R", f"must be 3x3, got shape {R.shape}")
    if not np.allclose(R @ R.T, np.eye(3), atol=_ROTATION_ATOL) or np.linalg.det(R) <= 0:
        raise f.error("R", f"is not a rotation matrix (R R^T = I, det R = +1), got {_fmt(R.ravel())}")
    return R


def _check_t(f: _Fields, t: Any, R: np.ndarray) -> None:
    t = _as_array(f, "t", t).ravel()
    if t.size != 3:
        raise f.error("t", f"must hold 3 values, got {t.size}")
    centre = -R.T @ t
    dist = float(np.linalg.norm(centre))
    if dist > MAX_DISTANCE_FROM_ORIGIN_M:
        raise f.error(
            "t", f"puts the camera {dist:.3g} m from the world origin (at most {MAX_DISTANCE_FROM_ORIGIN_M:g} m)"
        )


def check_parameters(
    name: str,
    K: Any,
    dist: Any,
    R: Any,
    t: Any,
    size: Any,
    source: Source = None,
    fields: FieldNames | None = None,
) -> None:
    """Check one camera's parameters before a :class:`Camera` is built from them.

    Parameters
    ----------
    name : str
        Camera name, for the message.
    K : array_like, shape (3, 3)
        Intrinsics, pixels.
    dist : array_like, shape (4,) or (5,)
        OpenCV ``k1, k2, p1, p2[, k3]``.
    R : array_like, shape (3, 3)
        World->camera rotation.
    t : array_like, shape (3,)
        World->camera translation, metres.
    size : (width, height)
        Image size, pixels.
    source : path-like, optional
        The file the camera was read from, for the message.
    fields : mapping, optional
        Field names in the file per attribute (see the module docstring); the
        attribute names ``K``, ``dist``, ``R``, ``t``, ``size`` by default.

    Raises
    ------
    CalibrationError
        On the first rule broken (see the module docstring).
    """
    f = _Fields(source, str(name), fields)
    w, h = _check_size(f, size)
    Km = _check_K(f, K, w, h)
    _check_dist(f, dist, Km, w, h)
    _check_t(f, t, _check_R(f, R))


def validate_camera(camera: Camera, source: Source = None, fields: FieldNames | None = None) -> Camera:
    """Check a :class:`Camera` against the rules of the module docstring; returns it unchanged."""
    check_parameters(camera.name, camera.K, camera.dist, camera.R, camera.t, camera.size, source, fields)
    return camera


def check_rig_layout(rig: CameraRig, source: Source = None, fields: FieldNames | None = None) -> None:
    """Check that a rig's camera centres lie within 10 km of each other (not the cameras themselves)."""
    centres = rig.centers
    span = max((float(np.linalg.norm(a - b)) for a in centres for b in centres), default=0.0)
    if span > MAX_RIG_SPAN_M:
        # Name the camera farthest from the others' median, the likely culprit.
        worst = int(np.argmax(np.linalg.norm(centres - np.median(centres, axis=0), axis=1)))
        f = _Fields(source, rig.names[worst], fields)
        raise f.error(
            "t",
            f"puts the camera {span:.3g} m from another camera of the rig (at most {MAX_RIG_SPAN_M:g} m; "
            "wrong translation units?)",
        )


def validate_rig(rig: CameraRig, source: Source = None, fields: FieldNames | None = None) -> CameraRig:
    """Check every camera of a rig and the rig's layout (module docstring); returns the rig unchanged."""
    for cam in rig:
        validate_camera(cam, source, fields)
    check_rig_layout(rig, source, fields)
    return rig

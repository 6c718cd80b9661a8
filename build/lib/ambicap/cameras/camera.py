"""Pinhole camera with OpenCV's radial-tangential lens distortion.

Maths
-----
A world point ``X`` (metres, world frame, Z up) is mapped to the camera frame
by the rigid transform ``x_cam = R X + t`` (``R`` world->camera rotation,
``t`` world->camera translation; the camera centre is ``C = -R^T t``). The
camera frame follows OpenCV: x right, y down, z forward along the optical
axis. With ``(x, y) = (x_cam / z_cam, y_cam / z_cam)`` the normalized image
coordinates and ``r^2 = x^2 + y^2``, OpenCV's distortion model (coefficients
``k1, k2, p1, p2, k3``) gives

    x' = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2)
    y' = y (1 + k1 r^2 + k2 r^4 + k3 r^6) + p1 (r^2 + 2 y^2) + 2 p2 x y

and the pixel is ``[u, v, 1]^T = K [x', y', 1]^T`` with
``K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]]`` (pixel centres at integer
coordinates, origin at the centre of the top-left pixel, as in OpenCV).
The undistorted projection matrix is ``P = K [R | t]``.

Undistortion (pixels -> ideal normalized coordinates) inverts the model with
a vectorised Newton iteration on the 2x2 Jacobian of the distortion map,
rather than OpenCV's fixed-point iteration, so that it converges in a few
steps even towards the image corners.

References
----------
* OpenCV documentation, "Camera Calibration and 3D Reconstruction" (calib3d),
  ``cv::projectPoints`` and ``cv::undistortPoints``.
* R. Hartley and A. Zisserman, *Multiple View Geometry in Computer Vision*,
  2nd ed., Cambridge University Press, 2004, ch. 6 (camera models).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np

__all__ = ["Camera"]

# Largest residual (normalized units, ~1e-3 px at f = 1000 px) for which an
# undistorted point is accepted; Newton converges far below it when the
# distortion is invertible at that pixel.
_UNDISTORT_ACCEPT = 1e-6


def _as_float_array(points: np.ndarray) -> np.ndarray:
    """Keep float32/float64 inputs in their precision, promote anything else to float64."""
    arr = np.asarray(points)
    if arr.dtype not in (np.float32, np.float64):
        arr = arr.astype(np.float64)
    return arr


def _check_last_dim(arr: np.ndarray, n: int, what: str) -> None:
    if arr.ndim < 1 or arr.shape[-1] != n:
        raise ValueError(f"{what} must have shape (..., {n}), got {arr.shape}")


@dataclass(eq=False)
class Camera:
    """A calibrated pinhole camera with OpenCV (k1, k2, p1, p2, k3) distortion.

    Parameters
    ----------
    name : str
        Camera identifier (e.g. ``"cam_01"``).
    K : array_like, shape (3, 3)
        Intrinsic matrix in pixels.
    dist : array_like, shape (4,) or (5,)
        OpenCV distortion coefficients ``k1, k2, p1, p2[, k3]``; padded with 0
        to 5 values. Longer vectors are accepted only if the extra terms are 0.
    R : array_like, shape (3, 3)
        World->camera rotation.
    t : array_like, shape (3,)
        World->camera translation in metres (``x_cam = R x_world + t``).
    size : (int, int)
        Image ``(width, height)`` in pixels.

    Notes
    -----
    Instances are not hashable and compare by identity; compare the arrays
    explicitly when needed.
    """

    name: str
    K: np.ndarray
    dist: np.ndarray = field(default_factory=lambda: np.zeros(5))
    R: np.ndarray = field(default_factory=lambda: np.eye(3))
    t: np.ndarray = field(default_factory=lambda: np.zeros(3))
    size: tuple[int, int] = (0, 0)

    def __post_init__(self) -> None:
        self.name = str(self.name)
        K = np.array(self.K, dtype=np.float64)
        if K.shape != (3, 3):
            raise ValueError(f"camera {self.name!r}: K must be 3x3, got shape {K.shape}")
        if not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
            raise ValueError(f"camera {self.name!r}: K must be finite with fx, fy > 0")
        if not np.allclose(K[2], [0.0, 0.0, 1.0]) or K[1, 0] != 0.0:
            raise ValueError(f"camera {self.name!r}: K must be upper triangular with K[2] = [0, 0, 1]")
        dist = np.array(self.dist, dtype=np.float64).ravel()
        if dist.size in (4, 5):
            dist = np.concatenate([dist, np.zeros(5 - dist.size)])
        elif dist.size > 5 and np.all(dist[5:] == 0.0):
            # Rational/thin-prism terms that are all zero are the same model.
            dist = dist[:5].copy()
        else:
            raise ValueError(
                f"camera {self.name!r}: dist must hold 4 or 5 coefficients (k1 k2 p1 p2 [k3]), got {dist.size}"
            )
        R = np.array(self.R, dtype=np.float64)
        if R.shape != (3, 3):
            raise ValueError(f"camera {self.name!r}: R must be 3x3, got shape {R.shape}")
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
            raise ValueError(f"camera {self.name!r}: R is not a rotation matrix")
        t = np.array(self.t, dtype=np.float64).ravel()
        if t.shape != (3,):
            raise ValueError(f"camera {self.name!r}: t must have 3 values, got shape {t.shape}")
        size = tuple(int(round(float(s))) for s in np.asarray(self.size).ravel())
        if len(size) != 2 or size[0] <= 0 or size[1] <= 0:
            raise ValueError(f"camera {self.name!r}: size must be (width, height) > 0, got {self.size}")
        self.K, self.dist, self.R, self.t, self.size = K, dist, R, t, size
        # Precision-specific copies of the parameters so project() does no
        # conversion work per call on float32 clouds.
        self._cache: dict = {}

    # ------------------------------------------------------------------ basics
    def __repr__(self) -> str:
        fx, fy, cx, cy = self.K[0, 0], self.K[1, 1], self.K[0, 2], self.K[1, 2]
        c = self.center
        return (
            f"Camera(name={self.name!r}, size={self.size}, f=({fx:.1f}, {fy:.1f}), "
            f"c=({cx:.1f}, {cy:.1f}), center=({c[0]:.3f}, {c[1]:.3f}, {c[2]:.3f}))"
        )

    @property
    def width(self) -> int:
        """Image width in pixels."""
        return self.size[0]

    @property
    def height(self) -> int:
        """Image height in pixels."""
        return self.size[1]

    @property
    def center(self) -> np.ndarray:
        """Camera centre in world coordinates, shape (3,), metres: ``C = -R^T t``."""
        return -self.R.T @ self.t

    @property
    def P(self) -> np.ndarray:
        """Projection matrix ``K [R | t]`` without distortion, shape (3, 4)."""
        return self.K @ np.hstack([self.R, self.t[:, None]])

    @property
    def rvec(self) -> np.ndarray:
        """Rodrigues rotation vector of ``R``, shape (3,), radians."""
        return cv2.Rodrigues(self.R)[0].ravel()

    @property
    def has_distortion(self) -> bool:
        """True if any distortion coefficient is non-zero."""
        return bool(np.any(self.dist != 0.0))

    def _params(self, dtype) -> tuple:
        key = np.dtype(dtype)
        p = self._cache.get(key)
        if p is None:
            p = (
                self.R.T.astype(dtype),
                self.t.astype(dtype),
                tuple(float(v) for v in self.dist),
                tuple(float(v) for v in (self.K[0, 0], self.K[0, 1], self.K[0, 2], self.K[1, 1], self.K[1, 2])),
            )
            self._cache[key] = p
        return p

    # -------------------------------------------------------------- projection
    def world_to_camera(self, points: np.ndarray) -> np.ndarray:
        """Transform world points into the camera frame.

        Parameters
        ----------
        points : array_like, shape (..., 3)
            World points in metres.

        Returns
        -------
        ndarray, shape (..., 3)
            ``R X + t`` in metres, same float precision as the input.
        """
        pts = _as_float_array(points)
        _check_last_dim(pts, 3, "points")
        Rt, t, _, _ = self._params(pts.dtype)
        return pts @ Rt + t

    def distort_normalized(self, xy: np.ndarray) -> np.ndarray:
        """Apply the distortion model to normalized coordinates.

        Parameters
        ----------
        xy : array_like, shape (..., 2)
            Ideal normalized image coordinates ``(x/z, y/z)``.

        Returns
        -------
        ndarray, shape (..., 2)
            Distorted normalized coordinates ``(x', y')``.
        """
        xy = _as_float_array(xy)
        _check_last_dim(xy, 2, "xy")
        return self._distort(xy[..., 0], xy[..., 1], xy.dtype)

    def _distort(self, x: np.ndarray, y: np.ndarray, dtype) -> np.ndarray:
        k1, k2, p1, p2, k3 = self._params(dtype)[2]
        out = np.empty(x.shape + (2,), dtype=dtype)
        if k1 == k2 == p1 == p2 == k3 == 0.0:
            out[..., 0] = x
            out[..., 1] = y
            return out
        xx = x * x
        yy = y * y
        xy = x * y
        r2 = xx + yy
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        out[..., 0] = x * radial + (2.0 * p1) * xy + p2 * (r2 + 2.0 * xx)
        out[..., 1] = y * radial + p1 * (r2 + 2.0 * yy) + (2.0 * p2) * xy
        return out

    def project(self, points: np.ndarray, return_depth: bool = False):
        """Project world points to distorted pixel coordinates.

        Pure vectorised numpy implementation of ``cv2.projectPoints``. float32
        input is computed in float32 (about 1e-4 px rounding at 2000 px),
        float64 in float64; other dtypes are promoted to float64.

        Parameters
        ----------
        points : array_like, shape (..., 3)
            World points in metres.
        return_depth : bool, optional
            Also return the camera-frame depth ``z_cam``.

        Returns
        -------
        pixels : ndarray, shape (..., 2)
            ``(u, v)`` in pixels.
        depth : ndarray, shape (...), optional
            ``z_cam`` in metres. Only returned if ``return_depth``.

        Notes
        -----
        Points behind the camera are *not* masked: their pixels are computed
        with the same formula (so they are mirrored through the centre of
        projection and meaningless), and points with ``z_cam == 0`` give
        inf/NaN pixels. Callers must mask with ``depth > 0`` or use
        :meth:`visible`. This keeps ``project`` branch-free and fast.
        """
        pts = _as_float_array(points)
        _check_last_dim(pts, 3, "points")
        dtype = pts.dtype
        Rt, t, _, (fx, s, cx, fy, cy) = self._params(dtype)
        pc = pts @ Rt
        pc += t
        z = pc[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            inv_z = 1.0 / z
            x = pc[..., 0] * inv_z
            y = pc[..., 1] * inv_z
            d = self._distort(x, y, dtype)
            xd = d[..., 0]
            yd = d[..., 1]
            uv = d  # reuse the buffer: u depends on yd, so compute v last
            u = fx * xd
            if s != 0.0:
                u += s * yd
            u += cx
            yd *= fy
            yd += cy
            uv[..., 0] = u
        if return_depth:
            return uv, z.copy()
        return uv

    def visible(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Mask of points in front of the camera that project inside the image.

        Parameters
        ----------
        points : array_like, shape (..., 3)
            World points in metres.
        margin : float, optional
            Extra border in pixels; positive widens the accepted area.

        Returns
        -------
        ndarray of bool, shape (...)
            ``depth > 0`` and ``-0.5 - margin <= u < width - 0.5 + margin``
            (likewise for v), i.e. inside the pixel area of the image.
        """
        uv, z = self.project(points, return_depth=True)
        w, h = self.size
        with np.errstate(invalid="ignore"):
            return (
                (z > 0)
                & (uv[..., 0] >= -0.5 - margin)
                & (uv[..., 0] < w - 0.5 + margin)
                & (uv[..., 1] >= -0.5 - margin)
                & (uv[..., 1] < h - 0.5 + margin)
            )

    # ------------------------------------------------------------ back-project
    def normalized(self, pixels: np.ndarray, iterations: int = 20, tol: float = 1e-12) -> np.ndarray:
        """Ideal (undistorted) normalized image coordinates of distorted pixels.

        Parameters
        ----------
        pixels : array_like, shape (..., 2)
            Observed (distorted) pixel coordinates.
        iterations : int, optional
            Maximum Newton iterations of the distortion inversion.
        tol : float, optional
            Stop when every residual (normalized units) is below ``tol``.

        Returns
        -------
        ndarray, shape (..., 2)
            ``(x, y)`` such that distorting and applying ``K`` gives back the
            pixel; computed in float64. NaN pixels stay NaN, and pixels the
            distortion model cannot produce (outside the region where it is
            invertible, e.g. beyond the fold of a strong barrel distortion)
            give NaN.
        """
        uv = np.asarray(pixels, dtype=np.float64)
        _check_last_dim(uv, 2, "pixels")
        fx, s, cx = self.K[0]
        fy, cy = self.K[1, 1], self.K[1, 2]
        yd = (uv[..., 1] - cy) / fy
        xd = (uv[..., 0] - cx - s * yd) / fx
        if not self.has_distortion:
            return np.stack([xd, yd], axis=-1)
        k1, k2, p1, p2, k3 = self.dist
        x = xd.copy()
        y = yd.copy()
        for _ in range(iterations):
            xx, yy, xy = x * x, y * y, x * y
            r2 = xx + yy
            radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
            fxr = x * radial + 2.0 * p1 * xy + p2 * (r2 + 2.0 * xx) - xd
            fyr = y * radial + p1 * (r2 + 2.0 * yy) + 2.0 * p2 * xy - yd
            with np.errstate(invalid="ignore"):
                if not np.any(np.abs(fxr) > tol) and not np.any(np.abs(fyr) > tol):
                    break
            # d(radial)/d(r^2); the Jacobian entries follow from the chain rule.
            drad = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)
            j11 = radial + 2.0 * xx * drad + 2.0 * p1 * y + 6.0 * p2 * x
            j12 = 2.0 * xy * drad + 2.0 * p1 * x + 2.0 * p2 * y
            j21 = j12
            j22 = radial + 2.0 * yy * drad + 6.0 * p1 * y + 2.0 * p2 * x
            det = j11 * j22 - j12 * j21
            with np.errstate(divide="ignore", invalid="ignore"):
                x = x - (j22 * fxr - j12 * fyr) / det
                y = y - (j11 * fyr - j21 * fxr) / det
        # Reject pixels the model cannot produce (beyond the fold of a strongly
        # distorting lens), and roots on the far side of the fold (negative
        # Jacobian): both would give rays that make no physical sense.
        xx, yy, xy = x * x, y * y, x * y
        r2 = xx + yy
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        fxr = x * radial + 2.0 * p1 * xy + p2 * (r2 + 2.0 * xx) - xd
        fyr = y * radial + p1 * (r2 + 2.0 * yy) + 2.0 * p2 * xy - yd
        drad = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)
        j11 = radial + 2.0 * xx * drad + 2.0 * p1 * y + 6.0 * p2 * x
        j12 = 2.0 * xy * drad + 2.0 * p1 * x + 2.0 * p2 * y
        j22 = radial + 2.0 * yy * drad + 6.0 * p1 * y + 2.0 * p2 * x
        with np.errstate(invalid="ignore"):
            failed = ~((np.hypot(fxr, fyr) <= _UNDISTORT_ACCEPT) & (j11 * j22 - j12 * j12 > 0) & (j11 > 0))
        if np.any(failed):
            x = np.where(failed, np.nan, x)
            y = np.where(failed, np.nan, y)
        return np.stack([x, y], axis=-1)

    def undistort_points(self, pixels: np.ndarray) -> np.ndarray:
        """Undistorted (ideal pinhole) pixel coordinates of distorted pixels.

        Parameters
        ----------
        pixels : array_like, shape (..., 2)
            Observed (distorted) pixel coordinates.

        Returns
        -------
        ndarray, shape (..., 2)
            Pixels that ``P`` (no distortion) would give for the same ray,
            equivalent to ``cv2.undistortPoints(..., P=K)`` run to convergence.
        """
        xy = self.normalized(pixels)
        fx, s, cx = self.K[0]
        fy, cy = self.K[1, 1], self.K[1, 2]
        out = np.empty_like(xy)
        out[..., 0] = fx * xy[..., 0] + s * xy[..., 1] + cx
        out[..., 1] = fy * xy[..., 1] + cy
        return out

    def rays(self, pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World-frame viewing rays through distorted pixels.

        Parameters
        ----------
        pixels : array_like, shape (..., 2)
            Observed (distorted) pixel coordinates.

        Returns
        -------
        origins : ndarray, shape (..., 3)
            The camera centre (metres), broadcast to the pixels' shape.
        directions : ndarray, shape (..., 3)
            Unit direction vectors in the world frame, pointing forward
            (positive camera depth).
        """
        xy = self.normalized(pixels)
        d = np.concatenate([xy, np.ones(xy.shape[:-1] + (1,))], axis=-1)
        d = d @ self.R  # camera->world is R^T; row vectors make that d @ R
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        origins = np.broadcast_to(self.center, d.shape).copy()
        return origins, d

    # ------------------------------------------------------------ constructors
    def resized(self, new_size: Sequence[int] | np.ndarray) -> Camera:
        """Camera for the same view with the image resized to ``new_size``.

        Parameters
        ----------
        new_size : (int, int)
            New ``(width, height)`` in pixels.

        Returns
        -------
        Camera
            ``fx, s, cx`` scaled by ``sx = new_w / w`` and ``fy, cy`` by
            ``sy = new_h / h``. The principal point uses the pixel-centre
            convention of ``cv2.resize``: ``cx' = (cx + 0.5) sx - 0.5``, so a
            scene point lands on the same image content after resizing.
            Distortion (defined in normalized coordinates) is unchanged.
        """
        new_w, new_h = (int(v) for v in new_size)
        sx = new_w / self.size[0]
        sy = new_h / self.size[1]
        K = self.K.copy()
        K[0, 0] *= sx
        K[0, 1] *= sx
        K[0, 2] = (K[0, 2] + 0.5) * sx - 0.5
        K[1, 1] *= sy
        K[1, 2] = (K[1, 2] + 0.5) * sy - 0.5
        return Camera(self.name, K, self.dist.copy(), self.R.copy(), self.t.copy(), (new_w, new_h))

    @classmethod
    def look_at(
        cls,
        name: str,
        position: Sequence[float],
        target: Sequence[float],
        K: np.ndarray | None = None,
        *,
        fov: float | None = None,
        size: Sequence[int] = (1280, 720),
        up: Sequence[float] = (0.0, 0.0, 1.0),
        dist: Sequence[float] | None = None,
    ) -> Camera:
        """Camera at ``position`` whose optical axis passes through ``target``.

        Parameters
        ----------
        name : str
            Camera name.
        position, target : array_like, shape (3,)
            Camera centre and looked-at point, world metres.
        K : array_like, shape (3, 3), optional
            Intrinsics. If omitted, built from ``fov`` and ``size`` with
            square pixels and the principal point at the image centre
            ``((w - 1) / 2, (h - 1) / 2)``.
        fov : float, optional
            Horizontal field of view in radians (default 60 degrees), used
            only when ``K`` is omitted.
        size : (int, int)
            Image ``(width, height)`` in pixels.
        up : array_like, shape (3,)
            World direction that appears as image-up (camera -y). Must not be
            parallel to the viewing direction.
        dist : array_like, optional
            Distortion coefficients (default none).

        Returns
        -------
        Camera
        """
        C = np.asarray(position, dtype=np.float64)
        fwd = np.asarray(target, dtype=np.float64) - C
        n = np.linalg.norm(fwd)
        if n == 0:
            raise ValueError("look_at: position and target coincide")
        z = fwd / n
        x = np.cross(z, np.asarray(up, dtype=np.float64))
        nx = np.linalg.norm(x)
        if nx < 1e-9:
            raise ValueError("look_at: viewing direction is parallel to 'up'")
        x /= nx
        y = np.cross(z, x)  # image y points down, i.e. against world up
        R = np.stack([x, y, z])
        w, h = (int(v) for v in size)
        if K is None:
            hfov = np.deg2rad(60.0) if fov is None else float(fov)
            if not 0 < hfov < np.pi:
                raise ValueError("look_at: fov must be in (0, pi) radians")
            f = 0.5 * w / np.tan(0.5 * hfov)
            K = np.array([[f, 0.0, (w - 1) / 2.0], [0.0, f, (h - 1) / 2.0], [0.0, 0.0, 1.0]])
        return cls(name, K, np.zeros(5) if dist is None else np.asarray(dist, dtype=np.float64), R, -R @ C, (w, h))

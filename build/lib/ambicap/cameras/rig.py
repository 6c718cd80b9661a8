"""An ordered set of calibrated cameras with batched projection and triangulation.

Maths
-----
Projection applies each camera's pinhole + OpenCV distortion model (see
:mod:`ambicap.cameras.camera`).

Triangulation is the linear (DLT) method of Hartley & Zisserman, *Multiple
View Geometry*, 2nd ed., section 12.2. Observed pixels are first undistorted
to ideal normalized coordinates ``(x_c, y_c)`` with the camera's own model,
so each view contributes the two rows

    x_c * p3^T - p1^T,    y_c * p3^T - p2^T

of ``A X = 0``, where ``p_i^T`` are the rows of the normalized projection
matrix ``[R_c | t_c]`` and ``X`` is the homogeneous world point. Invalid
views get weight 0 (their rows vanish). The solution is the right singular
vector of the smallest singular value, computed for all points at once with
a batched SVD. Optionally (``method="inhomogeneous"``, H&Z 12.2) the
homogeneous coordinate is fixed to 1 and the 3x3 normal equations are solved
in closed form, which is much faster in numpy. Before solving, world coordinates are translated to the
centroid of the camera centres and scaled by their mean distance to it,
which keeps ``A`` well conditioned whatever the scene units (H&Z 4.4.4).

Reprojection error is the RMS, over the valid views, of the Euclidean
distance (pixels) between the observed pixel and the distorted projection of
the triangulated point.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping, Sequence

import numpy as np

from .camera import Camera

__all__ = ["CameraRig"]


class CameraRig:
    """Ordered, name-addressable sequence of :class:`Camera`.

    Parameters
    ----------
    cameras : iterable of Camera
        At least one camera; names must be unique.
    """

    def __init__(self, cameras: Iterable[Camera]):
        cams = tuple(cameras)
        if not cams:
            raise ValueError("CameraRig needs at least one camera")
        for c in cams:
            if not isinstance(c, Camera):
                raise TypeError(f"CameraRig expects Camera objects, got {type(c).__name__}")
        names = [c.name for c in cams]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"duplicate camera names in rig: {dup}")
        self._cameras = cams
        self._index = {n: i for i, n in enumerate(names)}

    # ------------------------------------------------------------- container
    def __len__(self) -> int:
        return len(self._cameras)

    def __iter__(self) -> Iterator[Camera]:
        return iter(self._cameras)

    def __contains__(self, name: object) -> bool:
        return name in self._index

    def __getitem__(self, key):
        """Camera by index or name; a slice gives a sub-rig."""
        if isinstance(key, str):
            try:
                return self._cameras[self._index[key]]
            except KeyError:
                raise KeyError(f"no camera named {key!r} in rig {self.names}") from None
        if isinstance(key, slice):
            return CameraRig(self._cameras[key])
        return self._cameras[key]

    def __repr__(self) -> str:
        return f"CameraRig({list(self.names)})"

    @property
    def cameras(self) -> tuple[Camera, ...]:
        """The cameras, in order."""
        return self._cameras

    @property
    def names(self) -> list[str]:
        """Camera names, in order."""
        return [c.name for c in self._cameras]

    @property
    def centers(self) -> np.ndarray:
        """Camera centres in world coordinates, shape (C, 3), metres."""
        return np.stack([c.center for c in self._cameras])

    def index(self, name: str) -> int:
        """Position of the camera called ``name``."""
        try:
            return self._index[name]
        except KeyError:
            raise KeyError(f"no camera named {name!r} in rig {self.names}") from None

    def select(self, keys: Sequence[str | int]) -> CameraRig:
        """Sub-rig with the given cameras (names or indices), in the given order."""
        return CameraRig(self[k] for k in keys)

    def resized(self, sizes) -> CameraRig:
        """Rig with every camera resized (see :meth:`Camera.resized`).

        Parameters
        ----------
        sizes : (int, int) or sequence of (int, int) or mapping name -> (int, int)
            One ``(width, height)`` for all cameras, one per camera, or a
            mapping for some cameras (the others are kept).
        """
        if isinstance(sizes, Mapping):
            unknown = set(sizes) - set(self._index)
            if unknown:
                raise KeyError(f"unknown cameras {sorted(unknown)} in rig {self.names}")
            return CameraRig(c.resized(sizes[c.name]) if c.name in sizes else c for c in self)
        arr = np.asarray(sizes)
        if arr.shape == (2,):
            return CameraRig(c.resized(arr) for c in self)
        if arr.shape != (len(self), 2):
            raise ValueError(f"sizes must be (2,) or ({len(self)}, 2), got {arr.shape}")
        return CameraRig(c.resized(s) for c, s in zip(self, arr))

    def convergence_point(self) -> np.ndarray | None:
        """The point nearest (least squares) to every optical axis, (3,) m.

        Room cameras look at where people stand, so this is the likely
        subject position. None for one camera or (near-)parallel axes.
        """
        if len(self) < 2:
            return None
        a = np.zeros((3, 3))
        b = np.zeros(3)
        for cam, c in zip(self._cameras, self.centers):
            p = np.eye(3) - np.outer(cam.R[2], cam.R[2])
            a += p
            b += p @ c
        try:
            x = np.linalg.solve(a, b)
        except np.linalg.LinAlgError:
            return None
        return x if np.all(np.isfinite(x)) else None

    # ------------------------------------------------------------ projection
    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project world points into every camera.

        Parameters
        ----------
        points : array_like, shape (..., 3)
            World points in metres.

        Returns
        -------
        pixels : ndarray, shape (C, ..., 2)
            Distorted pixel coordinates per camera.
        depth : ndarray, shape (C, ...)
            Camera-frame depth in metres; ``<= 0`` means behind the camera
            (those pixels are not meaningful, see :meth:`Camera.project`).
        """
        out = [c.project(points, return_depth=True) for c in self._cameras]
        return np.stack([o[0] for o in out]), np.stack([o[1] for o in out])

    def visible(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Visibility mask per camera, shape (C, ...) bool (see :meth:`Camera.visible`)."""
        return np.stack([c.visible(points, margin) for c in self._cameras])

    # --------------------------------------------------------- triangulation
    def triangulate(
        self, pixels: np.ndarray, valid: np.ndarray | None = None, method: str = "svd"
    ) -> tuple[np.ndarray, np.ndarray]:
        """Linear (DLT) triangulation of corresponding pixels in all views.

        Parameters
        ----------
        pixels : array_like, shape (C, ..., 2)
            Observed (distorted) pixel coordinates, one slice per camera in
            rig order.
        valid : array_like of bool, shape (C, ...), optional
            Which observations to use. Non-finite pixels are always treated
            as invalid. Default: all finite observations.

        Returns
        -------
        points : ndarray, shape (..., 3)
            World points in metres; NaN where fewer than 2 views are valid.
        reprojection_error : ndarray, shape (...)
            RMS over the valid views of the pixel distance between the
            observations and the reprojected point; NaN where fewer than
            2 views are valid.
        """
        if method not in ("svd", "inhomogeneous"):
            raise ValueError(f"method must be 'svd' or 'inhomogeneous', got {method!r}")
        uv = np.asarray(pixels, dtype=np.float64)
        C = len(self)
        if uv.ndim < 2 or uv.shape[0] != C or uv.shape[-1] != 2:
            raise ValueError(f"pixels must have shape ({C}, ..., 2), got {uv.shape}")
        batch = uv.shape[1:-1]
        uv = uv.reshape(C, -1, 2)
        N = uv.shape[1]
        ok = np.all(np.isfinite(uv), axis=-1)
        if valid is not None:
            v = np.asarray(valid, dtype=bool)
            if v.shape != (C,) + batch:
                raise ValueError(f"valid must have shape {(C,) + batch}, got {v.shape}")
            ok &= v.reshape(C, N)
        nvalid = ok.sum(axis=0)

        # Similarity normalisation of the world frame (see module docstring).
        centers = self.centers
        c0 = centers.mean(axis=0)
        scale = float(np.mean(np.linalg.norm(centers - c0, axis=1)))
        if not scale > 0:
            scale = 1.0
        T = np.eye(4)
        T[:3, :3] *= scale
        T[:3, 3] = c0

        xy = np.stack([cam.normalized(uv[i]) for i, cam in enumerate(self._cameras)])
        xy = np.where(ok[..., None], xy, 0.0)  # zero weight, and no NaN leaking into the SVD
        Pn = np.stack([np.hstack([c.R, c.t[:, None]]) for c in self._cameras]) @ T  # (C, 3, 4)
        w = ok.astype(np.float64)
        # rows (C, N, 4) for x and y; interleave into A (N, 2C, 4)
        ax = (xy[..., 0:1] * Pn[:, None, 2, :] - Pn[:, None, 0, :]) * w[..., None]
        ay = (xy[..., 1:2] * Pn[:, None, 2, :] - Pn[:, None, 1, :]) * w[..., None]
        A = np.concatenate([ax, ay], axis=0).transpose(1, 0, 2)
        # Each view's rows are scaled to unit size so that no view dominates the algebraic error.
        A /= np.maximum(np.linalg.norm(A, axis=-1, keepdims=True), 1e-300)
        with np.errstate(divide="ignore", invalid="ignore"):
            if method == "svd":
                _, _, vh = np.linalg.svd(A, full_matrices=False)
                Xh = vh[:, -1, :] @ T.T  # back to the original world frame
                X = Xh[:, :3] / Xh[:, 3:4]
            else:
                Xn = _solve_inhomogeneous(A)
                X = Xn * scale + c0
        bad = (nvalid < 2) | ~np.all(np.isfinite(X), axis=-1)
        X[bad] = np.nan

        err = np.full(N, np.nan)
        good = ~bad
        if np.any(good):
            proj, _ = self.project(X[good])
            d2 = np.sum((proj - uv[:, good]) ** 2, axis=-1)
            d2 = np.where(ok[:, good], d2, 0.0)
            err[good] = np.sqrt(d2.sum(axis=0) / nvalid[good])
        return X.reshape(batch + (3,)), err.reshape(batch)


def _solve_inhomogeneous(A: np.ndarray) -> np.ndarray:
    """Least-squares ``A[:, :, :3] X = -A[:, :, 3]`` for a batch, by the adjugate of the 3x3 normal matrix.

    Parameters
    ----------
    A : ndarray, shape (N, M, 4)

    Returns
    -------
    ndarray, shape (N, 3); non-finite where the normal matrix is singular.
    """
    B = A[..., :3]
    M = np.einsum("nki,nkj->nij", B, B)
    b = -np.einsum("nki,nk->ni", B, A[..., 3])
    a, bb, c = M[:, 0, 0], M[:, 0, 1], M[:, 0, 2]
    d, e, f = M[:, 1, 1], M[:, 1, 2], M[:, 2, 2]
    # adjugate of the symmetric matrix [[a, bb, c], [bb, d, e], [c, e, f]]
    A00 = d * f - e * e
    A01 = c * e - bb * f
    A02 = bb * e - c * d
    A11 = a * f - c * c
    A12 = bb * c - a * e
    A22 = a * d - bb * bb
    det = a * A00 + bb * A01 + c * A02
    x = (A00 * b[:, 0] + A01 * b[:, 1] + A02 * b[:, 2]) / det
    y = (A01 * b[:, 0] + A11 * b[:, 1] + A12 * b[:, 2]) / det
    z = (A02 * b[:, 0] + A12 * b[:, 1] + A22 * b[:, 2]) / det
    # a nearly singular normal matrix (e.g. one effective view) gives meaningless points
    tiny = np.abs(det) <= 1e-12 * (a + d + f) ** 3
    out = np.stack([x, y, z], axis=-1)
    out[tiny] = np.nan
    return out

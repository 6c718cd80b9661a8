"""Bundle adjustment of a camera rig on board views, with ``scipy.optimize.least_squares``.

Maths
-----
Unknowns: the pose ``(R_c, t_c)`` of every camera but the reference one
(``x_c = R_c x_ref + t_c``; the reference camera is the identity and fixes
the gauge), the pose ``(R_b, t_b)`` of every board placement (``x_ref = R_b
X + t_b`` for a board point ``X`` in the board frame of
:mod:`ambicap.cameras.boards`) and, optionally, the intrinsics ``fx, fy, cx,
cy, k1, k2, p1, p2`` of every camera (``k3`` and the skew stay as given).
Rotations are Rodrigues vectors. The residual of corner ``X`` seen at pixel
``u`` by camera ``c`` in placement ``b`` is ``pi_c(R_c (R_b X + t_b) + t_c)
- u`` with ``pi_c`` the pinhole + OpenCV distortion projection of
:class:`~ambicap.cameras.camera.Camera`. The board's metric square size
fixes the scale.

The problem is solved by ``least_squares(method="trf")`` with a Huber loss
(``f_scale`` 1 px, so that a badly detected corner cannot pull the rig; below
1 px it is ordinary least squares) and ``x_scale="jac"``. Each residual
depends on one camera block and one placement block only, so the Jacobian
sparsity is given (``jac_sparsity``) and the finite-difference Jacobian costs
a few dozen residual evaluations rather than one per unknown (Triggs et al.,
"Bundle adjustment - a modern synthesis", 2000, section 6; SciPy's
"Large-scale bundle adjustment" example).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import coo_matrix

__all__ = ["Observations", "rodrigues_batch", "bundle_adjust", "project_observations"]

_N_INTR = 8  # fx, fy, cx, cy, k1, k2, p1, p2


@dataclass
class Observations:
    """Board corners seen by the cameras.

    Attributes
    ----------
    cam : (N,) int camera index of each observation.
    placement : (N,) int board placement index.
    points : (N, 3) corner in the board frame, metres.
    pixels : (N, 2) observed pixel.
    """

    cam: np.ndarray
    placement: np.ndarray
    points: np.ndarray
    pixels: np.ndarray


def rodrigues_batch(rvecs: np.ndarray) -> np.ndarray:
    """Rotation matrices of Rodrigues vectors, (..., 3) radians -> (..., 3, 3)."""
    r = np.asarray(rvecs, dtype=np.float64)
    theta = np.linalg.norm(r, axis=-1)
    small = theta < 1e-8
    safe = np.where(small, 1.0, theta)
    # sin(t)/t and (1 - cos t)/t^2 with their Taylor limits at t -> 0.
    a = np.where(small, 1.0 - theta**2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    x, y, z = r[..., 0], r[..., 1], r[..., 2]
    zero = np.zeros_like(x)
    k = np.stack([zero, -z, y, z, zero, -x, -y, x, zero], axis=-1).reshape(r.shape[:-1] + (3, 3))
    eye = np.broadcast_to(np.eye(3), k.shape)
    return eye + a[..., None, None] * k + b[..., None, None] * (k @ k)


def project_observations(
    obs: Observations,
    cam_r: np.ndarray,
    cam_t: np.ndarray,
    pose_r: np.ndarray,
    pose_t: np.ndarray,
    intr: np.ndarray,
    k3: np.ndarray,
) -> np.ndarray:
    """Pixels of the observed corners under the given parameters, (N, 2).

    ``cam_r, cam_t`` (C, 3) camera poses (Rodrigues, metres), ``pose_r,
    pose_t`` (B, 3) placements, ``intr`` (C, 8) ``fx fy cx cy k1 k2 p1 p2``,
    ``k3`` (C,).
    """
    Rb = rodrigues_batch(pose_r)[obs.placement]
    Rc = rodrigues_batch(cam_r)[obs.cam]
    x_ref = np.einsum("nij,nj->ni", Rb, obs.points) + pose_t[obs.placement]
    xc = np.einsum("nij,nj->ni", Rc, x_ref) + cam_t[obs.cam]
    p = intr[obs.cam]
    x = xc[:, 0] / xc[:, 2]
    y = xc[:, 1] / xc[:, 2]
    k1, k2, p1, p2 = p[:, 4], p[:, 5], p[:, 6], p[:, 7]
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3[obs.cam]))
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    return np.stack([p[:, 0] * xd + p[:, 2], p[:, 1] * yd + p[:, 3]], axis=-1)


def _sparsity(obs: Observations, n_cam: int, n_pose: int, ref: int, refine_intrinsics: bool) -> coo_matrix:
    n = len(obs.cam)
    cam_col = np.full(n_cam, -1)
    others = [c for c in range(n_cam) if c != ref]
    cam_col[others] = 6 * np.arange(len(others))
    n_cols = 6 * len(others) + 6 * n_pose + (_N_INTR * n_cam if refine_intrinsics else 0)
    rows, cols = [], []
    res_rows = np.stack([2 * np.arange(n), 2 * np.arange(n) + 1], axis=1)  # (N, 2)

    def block(start: np.ndarray, width: int, mask: np.ndarray) -> None:
        r = np.broadcast_to(res_rows[mask][:, :, None], (int(mask.sum()), 2, width))
        c = np.broadcast_to(start[mask][:, None, None] + np.arange(width)[None, None, :], r.shape)
        rows.append(r.ravel())
        cols.append(c.ravel())

    cstart = cam_col[obs.cam]
    block(cstart, 6, cstart >= 0)
    block(6 * len(others) + 6 * obs.placement, 6, np.ones(n, bool))
    if refine_intrinsics:
        block(6 * len(others) + 6 * n_pose + _N_INTR * obs.cam, _N_INTR, np.ones(n, bool))
    r = np.concatenate(rows)
    c = np.concatenate(cols)
    return coo_matrix((np.ones(len(r), np.int8), (r, c)), shape=(2 * n, n_cols))


def bundle_adjust(
    obs: Observations,
    cam_r: np.ndarray,
    cam_t: np.ndarray,
    pose_r: np.ndarray,
    pose_t: np.ndarray,
    intr: np.ndarray,
    k3: np.ndarray,
    ref: int,
    refine_intrinsics: bool = False,
    max_nfev: int = 1000,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Refine camera poses, board placements (and intrinsics) to minimise the reprojection error.

    Parameters are as in :func:`project_observations` (initial values); ``ref``
    is the index of the camera held at the identity pose.

    Returns
    -------
    cam_r, cam_t, pose_r, pose_t, intr : the refined arrays, same shapes as given.
    """
    n_cam, n_pose = len(cam_r), len(pose_r)
    others = [c for c in range(n_cam) if c != ref]

    def unpack(x: np.ndarray):
        cr, ct = cam_r.copy(), cam_t.copy()
        blk = x[: 6 * len(others)].reshape(-1, 6)
        cr[others], ct[others] = blk[:, :3], blk[:, 3:]
        off = 6 * len(others)
        pb = x[off : off + 6 * n_pose].reshape(-1, 6)
        it = x[off + 6 * n_pose :].reshape(n_cam, _N_INTR) if refine_intrinsics else intr
        return cr, ct, pb[:, :3], pb[:, 3:], it

    def residuals(x: np.ndarray) -> np.ndarray:
        cr, ct, pr, pt, it = unpack(x)
        return (project_observations(obs, cr, ct, pr, pt, it, k3) - obs.pixels).ravel()

    parts = [np.hstack([cam_r[others], cam_t[others]]).ravel(), np.hstack([pose_r, pose_t]).ravel()]
    if refine_intrinsics:
        parts.append(intr.ravel())
    x0 = np.concatenate(parts)
    sol = least_squares(
        residuals,
        x0,
        jac_sparsity=_sparsity(obs, n_cam, n_pose, ref, refine_intrinsics),
        method="trf",
        loss="huber",
        f_scale=1.0,
        x_scale="jac",
        max_nfev=max_nfev,
    )
    return unpack(sol.x)

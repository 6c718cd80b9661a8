"""Extrinsics of calibrated cameras from a person's 2D keypoints in synchronised videos, without a board.

Method
------
A person moving in the common field of view is a cloud of corresponding points: keypoint ``k`` of frame ``f``
is the same 3D point in every camera (the 17 keypoints of :data:`ambicap.body.KEYPOINTS`, detected by
MediaPipe Pose, by :func:`ambicap.cues.person_keypoints.detect_person_keypoints`). With the intrinsics known:

1. **Pair geometry**: the essential matrix of the reference camera (the one with most detections) and the
   camera that shares most keypoints with it (``cv2.findEssentialMat`` on undistorted normalised points,
   RANSAC, Nister's five-point solver), decomposed by ``cv2.recoverPose`` (Hartley & Zisserman, 2nd ed., 9.6).
2. **Structure and the other cameras**: the pair's inliers are triangulated (``cv2.triangulatePoints``); each
   further camera is placed by ``cv2.solvePnPRansac`` on the points triangulated so far, then adds its own.
3. **Bundle adjustment** of every camera pose but the reference's and every 3D point
   (``scipy.optimize.least_squares``, Huber loss of scale ``huber`` of the image side, sparse Jacobian), over
   the keypoints with a confidence of at least ``min_confidence``; keypoints whose error stays above
   ``outlier`` of the image side are dropped and the adjustment repeated once.
4. **Scale** from the person's stature: the median length of each bone of
   :data:`~ambicap.body.keypoints.BONES` below the head over the frames, against the same bones of the body
   template scaled to ``height_m`` (:meth:`~ambicap.body.BodyDimensions.scaled`); bones are pose-invariant,
   so the person need not stand still.
5. **World frame**: ``Z`` up along the median direction from the mid-ankle to the neck (the person mostly
   upright), ``X`` along the reference camera's optical axis made horizontal, origin under the median
   mid-ankle at the template's ankle height (the floor).

The scale and the vertical are those of a person, so they are as good as the stature given and the person's
uprightness: a few percent, a few degrees. The relative poses are those of the keypoints' geometry.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass, field

import cv2
import numpy as np

from ..body.keypoints import BONE_INDEX, KEYPOINT_INDEX, KEYPOINTS
from .camera import Camera
from .rig import CameraRig
from .validate import CalibrationError, validate_rig

__all__ = ["PersonCalibrationReport", "calibrate_from_keypoints"]

log = logging.getLogger("ambicap")

_BODY_BONES = [(a, b) for a, b in BONE_INDEX if "head" not in (KEYPOINTS[a], KEYPOINTS[b])]


@dataclass
class PersonCalibrationReport:
    """What the calibration from a person found.

    Attributes
    ----------
    reference : camera whose frame fixed the gauge.
    rms : {camera: RMS reprojection error of its inlier keypoints after the adjustment, px}.
    inliers : {camera: keypoints used}.
    points : 3D points adjusted.
    scale : metres per unit of the unscaled reconstruction.
    order : cameras in the order they were placed.
    """

    reference: str = ""
    rms: dict[str, float] = field(default_factory=dict)
    inliers: dict[str, int] = field(default_factory=dict)
    points: int = 0
    scale: float = float("nan")
    order: list[str] = field(default_factory=list)

    def lines(self) -> list[str]:
        out = [f"{n}: {self.rms[n]:.2f} px RMS on {self.inliers[n]} keypoints" for n in self.rms]
        out.append(f"{self.points} points, reference {self.reference}, scale from the stature {self.scale:.3f}")
        return out


def _normalised(cam: Camera, px: np.ndarray) -> np.ndarray:
    return cv2.undistortPoints(px.reshape(-1, 1, 2).astype(np.float64), cam.K, cam.dist).reshape(-1, 2)


def _triangulate(P: list[np.ndarray], uv: list[np.ndarray]) -> np.ndarray:
    """Linear triangulation (DLT) of one point per row from 2+ normalised views; (N, 3)."""
    n = len(uv[0])
    A = np.zeros((n, 2 * len(P), 4))
    for i, (p, x) in enumerate(zip(P, uv)):
        A[:, 2 * i] = x[:, :1] * p[2] - p[0]
        A[:, 2 * i + 1] = x[:, 1:2] * p[2] - p[1]
    X = np.linalg.svd(A)[2][:, -1]
    return X[:, :3] / X[:, 3:]


def _proj_matrix(r: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.hstack([cv2.Rodrigues(r)[0], t.reshape(3, 1)])


def calibrate_from_keypoints(
    cameras: Mapping[str, Camera],
    xy: Mapping[str, np.ndarray],
    confidence: Mapping[str, np.ndarray],
    height_m: float,
    min_confidence: float = 0.5,
    huber: float = 0.003,
    outlier: float = 0.01,
) -> tuple[CameraRig, PersonCalibrationReport]:
    """Camera poses from corresponding keypoints (module docstring).

    Parameters
    ----------
    cameras : {name: Camera} with the intrinsics of the frames the keypoints are in (poses ignored).
    xy : {name: (F, 17, 2) pixels}, the same frames in every camera (synchronised).
    confidence : {name: (F, 17)}.
    height_m : the person's stature (sole to top of head), m.
    min_confidence : keypoints used.
    huber, outlier : the robust loss's scale and the outlier threshold, as fractions of the largest image side
        (a keypoint detector's error grows with the image: MediaPipe works on a 256 px crop of a <= 640 px copy).

    Returns
    -------
    rig : the cameras with their poses, world frame from the person (Z up, floor at z = 0), metres.
    report : :class:`PersonCalibrationReport`.
    """
    from scipy.optimize import least_squares
    from scipy.sparse import lil_matrix

    from ..body import BodyModel
    from ..body.dimensions import DEFAULT_DIMENSIONS

    names = list(cameras)
    side = max(max(c.size) for c in cameras.values())
    huber_px, outlier_px = huber * side, outlier * side
    if len(names) < 2:
        raise CalibrationError("calibration from a person needs at least two cameras")
    F = {xy[n].shape[0] for n in names}
    if len(F) != 1:
        raise CalibrationError(f"the keypoints have different frame counts per camera: {sorted(F)}")
    valid = {n: (np.asarray(confidence[n]) >= min_confidence) & np.isfinite(xy[n]).all(-1) for n in names}
    flat = {n: valid[n].ravel() for n in names}
    norm = {n: np.full((flat[n].size, 2), np.nan) for n in names}
    for n in names:
        norm[n][flat[n]] = _normalised(cameras[n], np.asarray(xy[n], float).reshape(-1, 2)[flat[n]])
    for n in names:
        if flat[n].sum() < 8:
            raise CalibrationError(f"camera {n}: the person's keypoints were found {flat[n].sum()} times (8 needed)")
    report = PersonCalibrationReport()
    ref = max(names, key=lambda n: flat[n].sum())
    shared = {n: int((flat[ref] & flat[n]).sum()) for n in names if n != ref}
    second = max(shared, key=lambda n: shared[n])
    if shared[second] < 8:
        raise CalibrationError(
            f"cameras {ref} and {second} saw the person's keypoints together {shared[second]} times (8 needed)"
        )
    report.reference, report.order = ref, [ref, second]
    # 1. Essential matrix of the first pair.
    both = flat[ref] & flat[second]
    f_mean = np.mean([cameras[ref].K[0, 0], cameras[second].K[0, 0]])
    E, mask = cv2.findEssentialMat(
        norm[ref][both], norm[second][both], np.eye(3), method=cv2.RANSAC, prob=0.999, threshold=3.0 / f_mean
    )
    if E is None or E.shape != (3, 3):
        raise CalibrationError(f"cameras {ref} and {second}: no consistent relative pose from the keypoints")
    _, R, t, mask = cv2.recoverPose(E, norm[ref][both], norm[second][both], np.eye(3), mask=mask)
    poses = {ref: (np.zeros(3), np.zeros(3)), second: (cv2.Rodrigues(R)[0].ravel(), t.ravel())}
    # 2. Points and further cameras.
    n_pts = flat[ref].size
    X = np.full((n_pts, 3), np.nan)

    def add_points(cams: list[str]) -> None:
        seen = np.sum([flat[c] for c in cams], axis=0) >= 2
        todo = np.where(seen & ~np.isfinite(X).all(1))[0]
        for i in todo:
            cs = [c for c in cams if flat[c][i]]
            X[i] = _triangulate([_proj_matrix(*poses[c]) for c in cs], [norm[c][i : i + 1] for c in cs])[0]

    idx = np.where(both)[0][mask.ravel() > 0]
    pair = [_proj_matrix(*poses[ref]), _proj_matrix(*poses[second])]
    X[idx] = _triangulate(pair, [norm[ref][idx], norm[second][idx]])
    rest = [n for n in names if n not in poses]
    while rest:
        known = np.isfinite(X).all(1)
        nxt = max(rest, key=lambda n: int((flat[n] & known).sum()))
        use = flat[nxt] & known
        if use.sum() < 6:
            raise CalibrationError(f"camera {nxt}: saw too few of the person's keypoints seen by the other cameras")
        ok, r, tt, inl = cv2.solvePnPRansac(
            X[use], norm[nxt][use], np.eye(3), None, reprojectionError=3.0 / cameras[nxt].K[0, 0], iterationsCount=500
        )
        if not ok:
            raise CalibrationError(f"camera {nxt}: could not be placed from the person's keypoints")
        poses[nxt] = (r.ravel(), tt.ravel())
        report.order.append(nxt)
        rest.remove(nxt)
        add_points(list(poses))
    add_points(list(poses))
    # 3. Bundle adjustment in pixels.
    order = names
    cams_l, pts_l, pxs_l = [], [], []
    for ci, n in enumerate(order):
        px = np.asarray(xy[n], float).reshape(-1, 2)
        sel = np.where(flat[n] & np.isfinite(X).all(1))[0]
        cams_l.append(np.full(len(sel), ci))
        pts_l.append(sel)
        pxs_l.append(px[sel])
    cam_of, pt_of, px_of = np.concatenate(cams_l), np.concatenate(pts_l), np.concatenate(pxs_l)
    ref_i = order.index(ref)
    free = [i for i in range(len(order)) if i != ref_i]

    for attempt in range(2):
        pts = np.unique(pt_of)
        remap = np.full(n_pts, -1)
        remap[pts] = np.arange(len(pts))
        p_of = remap[pt_of]
        x0 = np.concatenate([np.concatenate(poses[order[i]]) for i in free] + [X[pts].ravel()])

        def unpack(x):
            cam = {order[i]: (x[6 * k : 6 * k + 3], x[6 * k + 3 : 6 * k + 6]) for k, i in enumerate(free)}
            cam[ref] = poses[ref]
            return cam, x[6 * len(free) :].reshape(-1, 3)

        def residuals(x):
            cam, P = unpack(x)
            res = np.zeros((len(cam_of), 2))
            for ci, n in enumerate(order):
                m = cam_of == ci
                if m.any():
                    c = cameras[n]
                    res[m] = cv2.projectPoints(P[p_of[m]], cam[n][0], cam[n][1], c.K, c.dist)[0].reshape(-1, 2)
            # The scale is free (the stature sets it later): hold the first pair's baseline at its length,
            # or the solver spends its iterations along that null direction.
            k2 = 6 * free.index(order.index(second)) + 3
            gauge = 1e3 * (np.linalg.norm(x[k2 : k2 + 3]) - baseline)
            return np.append((res - px_of).ravel(), gauge)

        k2 = 6 * free.index(order.index(second)) + 3
        baseline = float(np.linalg.norm(x0[k2 : k2 + 3]))
        sparsity = lil_matrix((2 * len(cam_of) + 1, len(x0)), dtype=int)
        sparsity[2 * len(cam_of), k2 : k2 + 3] = 1
        rows = np.arange(len(cam_of))
        for k, i in enumerate(free):
            m = rows[cam_of == i]
            for j in range(6):
                sparsity[2 * m, 6 * k + j] = 1
                sparsity[2 * m + 1, 6 * k + j] = 1
        for j in range(3):
            sparsity[2 * rows, 6 * len(free) + 3 * p_of + j] = 1
            sparsity[2 * rows + 1, 6 * len(free) + 3 * p_of + j] = 1
        sol = least_squares(
            residuals, x0, jac_sparsity=sparsity, loss="huber", f_scale=huber_px, x_scale="jac", max_nfev=200
        )
        log.debug("person bundle adjustment: %s, %d evaluations, cost %.3g", sol.message, sol.nfev, sol.cost)
        cam, P = unpack(sol.x)
        poses = {n: (np.asarray(cam[n][0]), np.asarray(cam[n][1])) for n in order}
        X[:] = np.nan
        X[pts] = P
        err = np.linalg.norm(sol.fun[:-1].reshape(-1, 2), axis=1)
        keep = err < outlier_px
        if attempt or keep.all():
            break
        cam_of, pt_of, px_of = cam_of[keep], pt_of[keep], px_of[keep]
    for ci, n in enumerate(order):
        m = np.asarray(cam_of == ci)
        report.rms[n] = float(np.sqrt(np.mean(err[m] ** 2))) if m.any() else float("nan")
        report.inliers[n] = int(m.sum())
    report.points = int(np.isfinite(X).all(1).sum())
    # 4. Scale from the bones.
    J = X.reshape(-1, len(KEYPOINTS), 3)
    template = BodyModel(DEFAULT_DIMENSIONS.scaled(height_m))
    T = template.joints(template.default_state()[None])[0]
    measured, expected = [], []
    for a, b in _BODY_BONES:
        lengths = np.linalg.norm(J[:, a] - J[:, b], axis=1)
        lengths = lengths[np.isfinite(lengths)]
        if len(lengths) >= 3:
            measured.append(np.median(lengths))
            expected.append(np.linalg.norm(T[a] - T[b]))
    if not measured:
        raise CalibrationError("too few of the person's bones were reconstructed to set the scale")
    scale = float(np.sum(expected) / np.sum(measured))
    report.scale = scale
    # 5. World frame from the person: Z up along mid-ankle -> neck, origin on the floor under the mid-ankle.
    ankle = 0.5 * (J[:, KEYPOINT_INDEX["l_ankle"]] + J[:, KEYPOINT_INDEX["r_ankle"]])
    up_vecs = J[:, KEYPOINT_INDEX["neck"]] - ankle
    up_vecs = up_vecs[np.isfinite(up_vecs).all(1)]
    if len(up_vecs) < 3:
        raise CalibrationError("the person's neck and ankles were reconstructed in too few frames for the vertical")
    up = np.median(up_vecs / np.linalg.norm(up_vecs, axis=1, keepdims=True), axis=0)
    up /= np.linalg.norm(up)
    axis = np.array([0.0, 0.0, 1.0])  # the reference camera's optical axis in its own frame
    x_ax = axis - up * (axis @ up)
    x_ax /= np.linalg.norm(x_ax)
    y_ax = np.cross(up, x_ax)
    R_wr = np.vstack([x_ax, y_ax, up])  # reference frame -> world rotation (rows: world axes)
    origin = np.nanmedian(ankle, axis=0) - up * (template.dimensions.ankle_height / scale)
    # X_world = scale R_wr (X_ref - origin); camera: x_c = R_c X_ref + t_c = R_c (R_wr^T X_world / scale + origin) + t_c
    cams = []
    for n in names:
        R_c = cv2.Rodrigues(poses[n][0])[0]
        R = R_c @ R_wr.T
        t = scale * (R_c @ origin + poses[n][1])
        c = cameras[n]
        cams.append(Camera(n, c.K, c.dist, R, t, c.size))
    return validate_rig(CameraRig(cams), "calibration from a person"), report

"""Calibrate a camera rig from board videos: intrinsics, extrinsics, a bundle adjustment, the floor as world frame.

Steps
-----
1. **Detection** (:mod:`ambicap.cameras.boards`): board corners in every
   frame of every source, with OpenCV's ChArUco or checkerboard detector.
   A view is used when it has at least ``min_corners`` corners that are not
   all on one line.
2. **Intrinsics per camera**: ``cv2.calibrateCamera`` (Zhang, "A flexible
   new technique for camera calibration", PAMI 2000) on up to
   ``max_views`` views spread over the camera's intrinsics video, with the
   project's distortion model ``k1 k2 p1 p2 k3`` (``k3`` fixed at 0 unless
   asked: it is poorly determined by a board and trades off against ``k1,
   k2``). Views whose RMS error exceeds three times the median are dropped
   and the camera is calibrated again, once.
3. **Board poses**: ``cv2.solvePnP`` (IPPE for planar targets, Collins &
   Bartoli 2014, then Levenberg-Marquardt) of every view of the extrinsics
   videos (one video per camera, synchronised: the same frame index is the
   same instant) and of the floor board.
4. **Initial extrinsics**: the cameras are nodes of a graph whose edges are
   the board placements seen by both cameras. From the reference camera
   (the one sharing most views), a maximum spanning tree (most shared views
   first) chains relative poses ``T_b = T_b,board T_a,board^-1 T_a`` taken
   from the shared placement with the most corners in both views. Cameras
   outside the reference's component, and cameras that never saw the board,
   are errors that name them.
5. **Bundle adjustment** (:mod:`ambicap.cameras.bundle`) of all camera
   poses, all board placements and optionally the intrinsics.
6. **World frame** from the floor board (laid flat, printed side up): world
   ``X`` along board ``x``, ``Y = -y``, ``Z = -z`` (up, since the board's
   ``z`` points into the board), origin at the board's origin (the outer
   corner of its first square, see :mod:`ambicap.cameras.boards`); so
   ``X_board = diag(1, -1, -1) X_world``. Without a floor board the world is
   the reference camera's frame (Z forward, not up), with a warning.

The result is a :class:`~ambicap.cameras.rig.CameraRig` (checked by
:func:`~ambicap.cameras.validate.validate_rig`) and a
:class:`CalibrationReport` with the per-camera reprojection errors. Errors
are :class:`~ambicap.cameras.validate.CalibrationError` with one line that
names the camera, the source and the reason.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass, field

import cv2
import numpy as np

from .boards import BoardSpec, _Detector, read_frames
from .bundle import Observations, bundle_adjust, project_observations
from .camera import Camera
from .rig import CameraRig
from .validate import CalibrationError, validate_rig

__all__ = [
    "BoardViews",
    "CalibrationReport",
    "detect_views",
    "calibrate_intrinsics",
    "calibrate_cameras",
    "image_coverage",
    "coverage_warning",
    "calibrate_rig",
    "calibrate",
]

log = logging.getLogger("ambicap")

# Floor board frame -> world frame: X_board = _FLOOR_FLIP @ X_world (see the module docstring).
_FLOOR_FLIP = np.diag([1.0, -1.0, -1.0])
_FLOOR_KEY = -1  # placement key of the floor board among the extrinsics frame indices


@dataclass
class BoardViews:
    """The board corners one camera saw in one source.

    Attributes
    ----------
    camera : camera name.
    source : the video, image folder or image read (for messages).
    size : (width, height) of the images, pixels.
    frames_read : number of frames read.
    views : {frame index: (ids (M,), pixels (M, 2))} for the frames where the board was usable.
    """

    camera: str
    source: str
    size: tuple[int, int]
    frames_read: int
    views: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)


@dataclass
class CalibrationReport:
    """What the calibration found, per camera.

    Attributes
    ----------
    intrinsic_rms : {camera: RMS reprojection error of its intrinsic calibration, px}.
    intrinsic_views : {camera: views used for the intrinsics}.
    rig_rms : {camera: RMS reprojection error after the bundle adjustment, px}.
    rig_views : {camera: board placements of that camera in the bundle adjustment}.
    shared : {(camera a, camera b): placements seen by both}.
    reference : camera that fixed the gauge before the world frame was set.
    floor : cameras that saw the floor board (empty: world = reference camera frame).
    intrinsic_used : {camera: frame indices of the views its intrinsics used}.
    frames_read : {camera: frames read from its intrinsics source}.
    coverage : {camera: fraction of the image inside the outline of at least one used board view}.
    reach : {camera: largest distance of a used corner from the image centre, as a fraction of the half diagonal}.
    warnings : one line per camera whose views cover the image poorly (see :func:`coverage_warning`).
    """

    intrinsic_rms: dict[str, float] = field(default_factory=dict)
    intrinsic_views: dict[str, int] = field(default_factory=dict)
    rig_rms: dict[str, float] = field(default_factory=dict)
    rig_views: dict[str, int] = field(default_factory=dict)
    shared: dict[tuple[str, str], int] = field(default_factory=dict)
    reference: str = ""
    floor: list[str] = field(default_factory=list)
    intrinsic_used: dict[str, list[int]] = field(default_factory=dict)
    frames_read: dict[str, int] = field(default_factory=dict)
    coverage: dict[str, float] = field(default_factory=dict)
    reach: dict[str, float] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    def lines(self) -> list[str]:
        """A human-readable summary, one line per camera."""
        out = []
        for name in self.rig_rms or self.intrinsic_rms:
            intr = self.intrinsic_rms.get(name)
            txt = f"{name}: intrinsics {intr:.3f} px RMS on {self.intrinsic_views.get(name, 0)} views" if intr else name
            if intr and name in self.coverage:
                txt += f" ({100 * self.coverage[name]:.0f} % of the image covered, corners to {self.reach[name]:.2f}"
                txt += " of the half diagonal)"
            if name in self.rig_rms:
                txt += f"; rig {self.rig_rms[name]:.3f} px RMS on {self.rig_views.get(name, 0)} board placements"
            out.append(txt)
        if self.floor:
            out.append(f"world frame: floor board seen by {', '.join(self.floor)}")
        return out


def _usable(board: BoardSpec, ids: np.ndarray, min_corners: int) -> bool:
    """At least ``min_corners`` corners, not all on one line (a line gives no pose)."""
    if len(ids) < max(min_corners, 4):
        return False
    pts = board.object_points()[ids, :2]
    return bool(np.linalg.matrix_rank(pts - pts.mean(axis=0), tol=1e-9) == 2)


def detect_views(
    board: BoardSpec, source, camera: str, step: int = 1, min_corners: int = 6, detector: _Detector | None = None
) -> BoardViews:
    """Detect the board in every ``step``-th frame of a video, image folder or image.

    Returns the :class:`BoardViews` of ``camera`` (frames with fewer than
    ``min_corners`` corners, or collinear ones, are left out).
    """
    det = detector or _Detector(board)
    out = BoardViews(camera, str(source), (0, 0), 0)
    for idx, img in read_frames(source, step):
        h, w = img.shape[:2]
        if out.frames_read and (w, h) != out.size:
            raise CalibrationError(f"camera {camera}: {source}: frame {idx} is {w}x{h}, earlier frames {out.size}")
        out.size = (w, h)
        out.frames_read += 1
        ids, px = det(img)
        if _usable(board, ids, min_corners):
            out.views[idx] = (ids, px)
    return out


def calibrate_intrinsics(
    board: BoardSpec, views: BoardViews, min_views: int = 5, max_views: int = 40, fix_k3: bool = True
) -> tuple[Camera, float]:
    """Intrinsics of one camera from its board views.

    Returns
    -------
    camera : :class:`Camera` with the intrinsics and an identity pose.
    rms : RMS reprojection error over the views used, pixels.
    """
    cam, rms, _ = _intrinsics(board, views, min_views, max_views, fix_k3)
    return cam, rms


def _intrinsics(
    board: BoardSpec, views: BoardViews, min_views: int, max_views: int, fix_k3: bool
) -> tuple[Camera, float, list[int]]:
    """:func:`calibrate_intrinsics`, also returning the frame indices of the views used."""
    keys = sorted(views.views)
    if len(keys) < min_views:
        hint = "film the whole board closer, at more angles"
        if not keys and board.kind == "checkerboard":
            nx, ny = board.inner
            hint = (
                f"no frame shows a checkerboard of {nx}x{ny} inner corners: check --board, which counts squares "
                f"({board.squares[0]}x{board.squares[1]} here), and that the whole board is in view"
            )
        raise CalibrationError(
            f"camera {views.camera}: the board was usable in {len(keys)} of the {views.frames_read} frames of "
            f"{views.source} (intrinsics need at least {min_views}): {hint}"
        )
    if len(keys) > max_views:
        keys = [keys[i] for i in np.linspace(0, len(keys) - 1, max_views).round().astype(int)]
    obj_all = board.object_points()
    flags = cv2.CALIB_FIX_K3 if fix_k3 else 0
    for attempt in range(2):
        obj = [obj_all[views.views[k][0]].astype(np.float32) for k in keys]
        img = [views.views[k][1].astype(np.float32) for k in keys]
        rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(obj, img, views.size, None, None, flags=flags)
        errs = []
        for o, i, r, t in zip(obj, img, rvecs, tvecs):
            proj = cv2.projectPoints(o, r, t, K, dist)[0].reshape(-1, 2)
            errs.append(float(np.sqrt(np.mean(np.sum((proj - i) ** 2, axis=1)))))
        bad = np.asarray(errs) > 3.0 * max(np.median(errs), 0.05)
        if attempt or not bad.any() or len(keys) - bad.sum() < min_views:
            break
        keys = [k for k, b in zip(keys, bad) if not b]
    dist5 = np.zeros(5)
    d = np.asarray(dist, np.float64).ravel()
    dist5[: min(5, d.size)] = d[:5]
    return Camera(views.camera, K, dist5, size=views.size), float(rms), keys


def image_coverage(views: BoardViews, keys: list[int] | None = None, cell: int = 8) -> tuple[float, float]:
    """How much of the image a camera's board views cover.

    Parameters
    ----------
    views : the camera's board views.
    keys : frame indices to count (default all).
    cell : resolution of the coverage mask, pixels per mask cell.

    Returns
    -------
    coverage : fraction (0-1) of the image area inside the outline (convex hull of the corners) of at least
        one view.
    reach : largest distance of a corner from the image centre over the half diagonal (0-1); the distortion
        model is extrapolated beyond it.
    """
    w, h = views.size
    mask = np.zeros((max(1, -(-h // cell)), max(1, -(-w // cell))), np.uint8)
    centre = np.array([(w - 1) / 2, (h - 1) / 2])
    reach = 0.0
    for k in views.views if keys is None else keys:
        px = views.views[k][1]
        hull = cv2.convexHull(np.round(px / cell).astype(np.int32))
        cv2.fillConvexPoly(mask, hull, 1)
        reach = max(reach, float(np.max(np.linalg.norm(px - centre, axis=1))))
    return float(mask.mean()), reach / float(np.hypot(w, h) / 2)


#: Below these, :func:`coverage_warning` warns (the distortion fit then holds only near the centre).
MIN_COVERAGE, MIN_REACH = 0.5, 0.8


def coverage_warning(camera: str, coverage: float, reach: float) -> str | None:
    """One line of warning when the views cover less than :data:`MIN_COVERAGE` of the image or reach less
    than :data:`MIN_REACH` of the half diagonal, else None."""
    if coverage >= MIN_COVERAGE and reach >= MIN_REACH:
        return None
    return (
        f"camera {camera}: the board views cover {100 * coverage:.0f} % of the image and reach {reach:.2f} of the "
        "way to its corners: the lens distortion is extrapolated near the edges; add views with the board near "
        "the edges and corners of the image"
    )


def calibrate_cameras(
    board: BoardSpec,
    intrinsics: Mapping[str, object],
    step: int = 1,
    min_views: int = 5,
    max_views: int = 40,
    min_corners: int = 6,
    fix_k3: bool = True,
) -> tuple[dict[str, Camera], CalibrationReport]:
    """Intrinsics (and image size) of each camera from its own board views, without extrinsics.

    Parameters
    ----------
    board : the board.
    intrinsics : {camera: video / image folder / image}.
    step, min_views, max_views, min_corners, fix_k3 : as :func:`calibrate`.

    Returns
    -------
    cameras : {name: :class:`Camera`} with the intrinsics, the image size and an identity pose.
    report : :class:`CalibrationReport` with the RMS, the views used, the coverage and its warnings.
    """
    det = _Detector(board)
    report = CalibrationReport()
    cameras: dict[str, Camera] = {}
    for name, src in intrinsics.items():
        v = detect_views(board, src, name, step, min_corners, det)
        _calibrate_one(board, v, min_views, max_views, fix_k3, cameras, report)
    return cameras, report


def _calibrate_one(
    board: BoardSpec,
    v: BoardViews,
    min_views: int,
    max_views: int,
    fix_k3: bool,
    cameras: dict[str, Camera],
    report: CalibrationReport,
) -> None:
    """Calibrate one camera's intrinsics into ``cameras`` and ``report`` (RMS, views, coverage, warning)."""
    name = v.camera
    cameras[name], report.intrinsic_rms[name], used = _intrinsics(board, v, min_views, max_views, fix_k3)
    report.intrinsic_views[name] = len(used)
    report.intrinsic_used[name] = used
    report.frames_read[name] = v.frames_read
    report.coverage[name], report.reach[name] = image_coverage(v, used)
    warning = coverage_warning(name, report.coverage[name], report.reach[name])
    if warning:
        report.warnings.append(warning)
        log.warning("%s", warning)
    log.info("%s: intrinsics %.3f px RMS on %d views", name, report.intrinsic_rms[name], len(used))


def _board_pose(board: BoardSpec, cam: Camera, ids: np.ndarray, px: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Board -> camera pose (rvec, t) of one view by PnP."""
    obj = board.object_points()[ids]
    ok, r, t = cv2.solvePnP(obj, px, cam.K, cam.dist, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        ok, r, t = cv2.solvePnP(obj, px, cam.K, cam.dist)
    r, t = cv2.solvePnPRefineLM(obj, px, cam.K, cam.dist, r, t)
    return r.ravel(), t.ravel()


def _compose(r1: np.ndarray, t1: np.ndarray, r2: np.ndarray, t2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pose ``T1 T2`` (apply ``T2`` then ``T1``) as (rvec, t)."""
    R1 = cv2.Rodrigues(r1)[0]
    R = R1 @ cv2.Rodrigues(r2)[0]
    return cv2.Rodrigues(R)[0].ravel(), R1 @ t2 + t1


def _invert(r: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    R = cv2.Rodrigues(r)[0]
    return -r, -R.T @ t


def _spanning_tree(names: list[str], shared: dict[tuple[int, int], list[int]], ref: int) -> list[tuple[int, int]]:
    """Edges (known camera, new camera) of a maximum spanning tree from ``ref`` (Prim's algorithm)."""
    known = {ref}
    edges: list[tuple[int, int]] = []
    while True:
        best = None
        for (a, b), keys in shared.items():
            for u, v in ((a, b), (b, a)):
                if u in known and v not in known and (best is None or len(keys) > best[0]):
                    best = (len(keys), u, v)
        if best is None:
            return edges
        edges.append((best[1], best[2]))
        known.add(best[2])


def _connectivity_error(names: list[str], shared: dict[tuple[int, int], list[int]], known: set[int]) -> str:
    lost = [names[i] for i in range(len(names)) if i not in known]
    found = [names[i] for i in sorted(known)]
    pairs = ", ".join(f"{names[a]}-{names[b]} {len(k)}" for (a, b), k in sorted(shared.items()) if k) or "none"
    return (
        f"camera(s) {', '.join(lost)} never saw the board at the same time as {', '.join(found)} "
        f"(board views shared by pairs: {pairs}): film the board where both groups see it at once"
    )


def calibrate_rig(
    board: BoardSpec,
    cameras: Mapping[str, Camera],
    extrinsics: Mapping[str, BoardViews],
    floor: Mapping[str, BoardViews] | None = None,
    refine_intrinsics: bool = False,
    report: CalibrationReport | None = None,
) -> tuple[CameraRig, CalibrationReport]:
    """Extrinsics of calibrated cameras from synchronised board views, bundle adjusted, in the floor board's frame.

    Parameters
    ----------
    board : the board.
    cameras : {name: Camera} intrinsics (poses ignored), in rig order.
    extrinsics : {name: BoardViews} of the synchronised extrinsics sources.
    floor : {name: BoardViews} of the board lying on the floor (one placement;
        per camera the view with most corners is used), or None.
    refine_intrinsics : also adjust ``fx fy cx cy k1 k2 p1 p2`` in the bundle adjustment.
    report : a report to complete (e.g. with the intrinsic errors), or None.

    Returns
    -------
    rig : the calibrated cameras, world frame from the floor board.
    report : :class:`CalibrationReport`.
    """
    report = report or CalibrationReport()
    names = list(cameras)
    floor = floor or {}
    # views[c][placement key] = (ids, px); floor placement has key _FLOOR_KEY.
    views: list[dict[int, tuple[np.ndarray, np.ndarray]]] = []
    for name in names:
        v = dict(extrinsics[name].views) if name in extrinsics else {}
        if name in floor and floor[name].views:
            v[_FLOOR_KEY] = max(floor[name].views.values(), key=lambda d: len(d[0]))
        if not v:
            src = extrinsics[name].source if name in extrinsics else "no extrinsics source"
            n = extrinsics[name].frames_read if name in extrinsics else 0
            raise CalibrationError(f"camera {name}: the board was never found in {src} ({n} frames read)")
        views.append(v)
    report.floor = [n for n in names if n in floor and floor[n].views]
    if floor and not report.floor:
        raise CalibrationError(
            f"floor: the board was not found in any camera's floor view ({', '.join(f.source for f in floor.values())})"
        )
    poses = [{k: _board_pose(board, cameras[n], *d) for k, d in v.items()} for n, v in zip(names, views)]
    shared = {
        (a, b): sorted(set(views[a]) & set(views[b])) for a in range(len(names)) for b in range(a + 1, len(names))
    }
    report.shared = {(names[a], names[b]): len(k) for (a, b), k in shared.items()}
    degree = [sum(len(k) for (a, b), k in shared.items() if i in (a, b)) for i in range(len(names))]
    ref = int(np.argmax(degree))
    report.reference = names[ref]
    edges = _spanning_tree(names, {e: k for e, k in shared.items() if k}, ref)
    known = {ref} | {v for _, v in edges}
    if len(known) < len(names):
        raise CalibrationError(_connectivity_error(names, shared, known))
    # Camera poses ref -> cam (rvec, t).
    cam_pose: dict[int, tuple[np.ndarray, np.ndarray]] = {ref: (np.zeros(3), np.zeros(3))}
    for a, b in edges:
        keys = shared[(min(a, b), max(a, b))]
        k = max(keys, key=lambda key: min(len(views[a][key][0]), len(views[b][key][0])))
        # T_b = T_b,board T_a,board^-1 T_a
        rel = _compose(*poses[b][k], *_invert(*poses[a][k]))
        cam_pose[b] = _compose(*rel, *cam_pose[a])
    # Placements (board -> ref) from the camera seeing each with most corners; placements of one camera
    # only constrain nothing about the rig unless the intrinsics are refined.
    keys_all = sorted({k for v in views for k in v})
    seen_by = {k: [c for c in range(len(names)) if k in views[c]] for k in keys_all}
    keys_all = [k for k in keys_all if len(seen_by[k]) >= 2 or k == _FLOOR_KEY or refine_intrinsics]
    pose_r, pose_t = np.zeros((len(keys_all), 3)), np.zeros((len(keys_all), 3))
    cam_l, place_l, pts_l, px_l = [], [], [], []
    obj = board.object_points()
    for j, k in enumerate(keys_all):
        c = max(seen_by[k], key=lambda cc: len(views[cc][k][0]))
        pose_r[j], pose_t[j] = _compose(*_invert(*cam_pose[c]), *poses[c][k])
        for cc in seen_by[k]:
            ids, px = views[cc][k]
            cam_l.append(np.full(len(ids), cc))
            place_l.append(np.full(len(ids), j))
            pts_l.append(obj[ids])
            px_l.append(px)
    obs = Observations(np.concatenate(cam_l), np.concatenate(place_l), np.concatenate(pts_l), np.concatenate(px_l))
    cam_r = np.array([cam_pose[i][0] for i in range(len(names))])
    cam_t = np.array([cam_pose[i][1] for i in range(len(names))])
    intr = np.array([[c.K[0, 0], c.K[1, 1], c.K[0, 2], c.K[1, 2], *c.dist[:4]] for c in cameras.values()])
    k3 = np.array([c.dist[4] for c in cameras.values()])
    cam_r, cam_t, pose_r, pose_t, intr = bundle_adjust(
        obs, cam_r, cam_t, pose_r, pose_t, intr, k3, ref, refine_intrinsics=refine_intrinsics
    )
    err = np.linalg.norm(project_observations(obs, cam_r, cam_t, pose_r, pose_t, intr, k3) - obs.pixels, axis=1)
    for i, cam_name in enumerate(names):
        m = obs.cam == i
        report.rig_rms[cam_name] = float(np.sqrt(np.mean(err[m] ** 2))) if m.any() else float("nan")
        report.rig_views[cam_name] = len(np.unique(obs.placement[m]))
    # World frame: the floor placement, or the reference camera.
    if _FLOOR_KEY in keys_all:
        j = keys_all.index(_FLOOR_KEY)
        R_f = cv2.Rodrigues(pose_r[j])[0] @ _FLOOR_FLIP
        t_f = pose_t[j]
    else:
        log.warning("no floor board: the world frame is camera %s's frame (Z forward, not up)", names[ref])
        R_f, t_f = np.eye(3), np.zeros(3)
    cams = []
    for i, (cam_name, cam) in enumerate(cameras.items()):
        R_c = cv2.Rodrigues(cam_r[i])[0]
        K = cam.K.copy()
        K[0, 0], K[1, 1], K[0, 2], K[1, 2] = intr[i, :4]
        dist = np.array([*intr[i, 4:8], k3[i]])
        cams.append(Camera(cam_name, K, dist, R_c @ R_f, R_c @ t_f + cam_t[i], cam.size))
    return validate_rig(CameraRig(cams), "calibration"), report


def calibrate(
    board: BoardSpec,
    intrinsics: Mapping[str, object],
    extrinsics: Mapping[str, object],
    floor: Mapping[str, object] | None = None,
    step: int = 1,
    min_views: int = 5,
    max_views: int = 40,
    min_corners: int = 6,
    fix_k3: bool = True,
    refine_intrinsics: bool = False,
) -> tuple[CameraRig, CalibrationReport]:
    """Calibrate a rig from sources named by camera.

    Parameters
    ----------
    board : the board.
    intrinsics : {camera: video / image folder / image, or a :class:`Camera`
        whose intrinsics are already known}, in rig order.
    extrinsics : {camera: synchronised video or image folder}; must name the
        same cameras (a camera missing here is an error).
    floor : {camera: image, video or folder of the board lying on the floor}, or None.
    step : read every ``step``-th frame.
    min_views, max_views : views of the intrinsics (fewer is an error; more are thinned evenly).
    min_corners : corners a view needs to be used.
    fix_k3 : keep ``k3 = 0`` in the intrinsic calibration.
    refine_intrinsics : let the bundle adjustment adjust the intrinsics too.
    """
    missing = [n for n in intrinsics if n not in extrinsics]
    if missing:
        raise CalibrationError(
            f"camera(s) {', '.join(missing)} have no extrinsics source (extrinsics cameras: {', '.join(extrinsics)})"
        )
    extra = [n for n in extrinsics if n not in intrinsics]
    if extra:
        raise CalibrationError(f"camera(s) {', '.join(extra)} have no intrinsics (cameras: {', '.join(intrinsics)})")
    det = _Detector(board)
    report = CalibrationReport()
    cameras: dict[str, Camera] = {}
    ext_views = {n: detect_views(board, s, n, step, min_corners, det) for n, s in extrinsics.items()}
    for name, src in intrinsics.items():
        if isinstance(src, Camera):
            cameras[name] = Camera(name, src.K, src.dist, size=src.size)
            continue
        same = str(src) == str(extrinsics[name])
        v = ext_views[name] if same else detect_views(board, src, name, step, min_corners, det)
        _calibrate_one(board, v, min_views, max_views, fix_k3, cameras, report)
    for name, cam in cameras.items():
        if ext_views[name].frames_read and ext_views[name].size != cam.size:
            raise CalibrationError(
                f"camera {name}: {ext_views[name].source} is {ext_views[name].size[0]}x{ext_views[name].size[1]} "
                f"but its intrinsics are for {cam.size[0]}x{cam.size[1]}"
            )
    floor_views = {n: detect_views(board, s, n, step, min_corners, det) for n, s in (floor or {}).items()}
    unknown = [n for n in floor_views if n not in cameras]
    if unknown:
        raise CalibrationError(f"floor: camera(s) {', '.join(unknown)} are not in the rig ({', '.join(cameras)})")
    return calibrate_rig(board, cameras, ext_views, floor_views or None, refine_intrinsics, report)

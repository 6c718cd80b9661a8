r"""Robust multi-view triangulation of learned 2D keypoints (optional cue, issue 11).

Each camera c gives, per keypoint j, a pixel :math:`u_{cj}` and a confidence
:math:`w_{cj}` (:class:`~ambicap.cues.keypoints2d.Keypoints2D`). Plain DLT of
all views (what Pose2Sim-style pipelines do) is pulled by any wrong view; here

1. **views**: a view takes part when :math:`w_{cj} \ge w_{min}`;
2. **gate**: each camera's inlier gate is a fraction ``gate`` of the person's
   size in that image (the extent of its confident keypoints), at least
   ``min_gate_px``: the error a detector makes scales with the person's image,
   not with a fixed number of pixels;
3. **RANSAC over view pairs** (exhaustive: C(C-1)/2 pairs for C cameras): every
   pair of valid views is triangulated (:meth:`~ambicap.cameras.CameraRig.triangulate`),
   projected into all cameras and scored by MSAC,
   :math:`\sum_c \min(e_c^2, 1)` with :math:`e_c = \lVert \pi_c(X) - u_{cj} \rVert / g_c`
   (a view behind the camera or non-finite costs 1); the best pair's inliers
   (:math:`e_c < 1`) are re-triangulated together, and their inliers of that
   point are the views used. A point with fewer than two inlier views is
   dropped (NaN): with only two cameras, a point whose reprojection error
   exceeds the gate is rejected rather than guessed;
4. **left/right swap repair**: a detector often swaps the subject's left and
   right in one camera (a back view). For each camera in turn the total MSAC
   cost of the frame is computed with that camera's labels exchanged; the
   camera whose exchange lowers the cost most, by more than ``swap_margin``
   (an absolute number of outlier views, plus a fraction of the cost), is
   un-swapped, and the search repeats on the others. With two cameras both
   exchanges give the same geometry (only the labels differ): the camera whose
   lateral keypoints are the less confident is the one exchanged;
5. **labels from the previous estimate**: two cameras often cannot see a
   swap at all (left and right keypoints at the same height satisfy each
   other's epipolar lines, and a ghost skeleton triangulates); so first, with a
   ``reference`` pose (the tracker's previous estimate), a camera whose lateral
   keypoints fit the reference's projection clearly better exchanged is
   un-swapped, provided another camera's fit the reference as labelled (when
   all cameras contradict the reference, the reference is the mirrored one).
   Then, exchanging the labels of *every*
   camera leaves the geometry as it is and mirrors the result, so geometry
   cannot say which side the cameras that disagree are on (two cameras, one
   swapped; or two swapped of three). When the cameras disagree (step 4
   exchanged some) and a ``reference`` pose is given (the tracker's previous
   estimate), the labelling whose lateral keypoints lie nearer to it is kept.
   When all cameras agree, their labels are kept whatever the reference says,
   so a mirrored estimate cannot lock itself in.

The result, :class:`Keypoints3D`, gives the IK proposals a labelled
head/hands hypothesis (:meth:`Keypoints3D.hypothesis`, the
:class:`~ambicap.cues.HeadHandsHypothesis` protocol) and the likelihood the
repaired detections (:meth:`Keypoints3D.repaired`).

References: M. A. Fischler and R. C. Bolles, *Random sample consensus*, CACM
24 (1981); P. H. S. Torr and A. Zisserman, *MLESAC*, CVIU 78 (2000) (the MSAC
cost); R. Hartley and A. Zisserman, *Multiple View Geometry*, 2nd ed., 12.2 (DLT).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import combinations

import numpy as np

from ambicap.body import KEYPOINT_INDEX
from ambicap.body.keypoints import LR_SWAP as _LR_SWAP
from ambicap.cameras import CameraRig

from .keypoints2d import N_KEYPOINTS, Keypoints2D

__all__ = [
    "KeypointHypothesis",
    "KeypointSize",
    "SIZE_BONES",
    "Keypoints3D",
    "LR_SWAP",
    "person_size_px",
    "swap_detection",
    "triangulate_keypoints",
]


LR_SWAP = np.array(_LR_SWAP)
_LATERAL = LR_SWAP != np.arange(N_KEYPOINTS)


def swap_detection(det: Keypoints2D) -> Keypoints2D:
    """``det`` with its left and right keypoints (and feet) exchanged (the mask is kept)."""
    return det.swapped()


def person_size_px(det: Keypoints2D, min_confidence: float = 0.3, floor: float = 10.0) -> float:
    """Size (px) of the person in one image: the larger side of its confident keypoints' bounding box."""
    ok = det.confidence >= min_confidence
    if ok.sum() < 2:
        return floor
    xy = det.xy[ok]
    return float(max(floor, np.ptp(xy[:, 0]), np.ptp(xy[:, 1])))


@dataclass
class KeypointHypothesis:
    """Head and hands (world, m; None when not triangulated) from the keypoints, and a score."""

    head: np.ndarray | None
    l_hand: np.ndarray | None
    r_hand: np.ndarray | None
    score: float
    source: str = "keypoints"


@dataclass
class Keypoints3D:
    """The triangulated keypoints of one frame.

    xyz : (17, 3) world positions (m), NaN for a keypoint with fewer than two inlier views.
    confidence : (17,) mean detector confidence of the inlier views (0 where NaN).
    views : (C, 17) bool, the inlier views of each keypoint.
    reprojection_px : (17,) RMS reprojection error (px) over the inlier views (NaN where NaN).
    swapped : (C,) bool, cameras whose left/right labels were exchanged.
    detections : per camera the detections as given (None: no detection).
    """

    xyz: np.ndarray
    confidence: np.ndarray
    views: np.ndarray
    reprojection_px: np.ndarray
    swapped: np.ndarray
    detections: list

    def point(self, name: str) -> np.ndarray | None:
        """One keypoint's position (3,), or None when it was not triangulated."""
        p = self.xyz[KEYPOINT_INDEX[name]]
        return p.copy() if np.isfinite(p).all() else None

    def hypothesis(self) -> KeypointHypothesis | None:
        """Labelled head/hands hypothesis for the IK proposals, or None when none of the three was found."""
        head, lh, rh = (self.point(n) for n in ("head", "l_hand", "r_hand"))
        if head is None and lh is None and rh is None:
            return None
        score = float(sum(self.confidence[KEYPOINT_INDEX[n]] for n in ("head", "l_hand", "r_hand")))
        return KeypointHypothesis(head, lh, rh, score)

    def repaired(self) -> list[Keypoints2D | None]:
        """The detections with the swapped cameras' left/right labels exchanged back."""
        return [None if d is None else (swap_detection(d) if s else d) for d, s in zip(self.detections, self.swapped)]


def _stack(detections: Sequence[Keypoints2D | None], min_confidence: float):
    xy = np.full((len(detections), N_KEYPOINTS, 2), np.nan)
    conf = np.zeros((len(detections), N_KEYPOINTS))
    for c, d in enumerate(detections):
        if d is not None:
            xy[c] = d.xy
            conf[c] = d.confidence
    ok = (conf >= min_confidence) & np.isfinite(xy).all(-1)
    return xy, conf, ok


def _errors(rig: CameraRig, points: np.ndarray, xy: np.ndarray, gate_px: np.ndarray) -> np.ndarray:
    """Normalised reprojection errors ``(C, ...)`` of points ``(..., 3)``; inf behind a camera or non-finite."""
    out = []
    for c, cam in enumerate(rig):
        uv, depth = cam.project(points, return_depth=True)
        e = np.linalg.norm(uv - xy[c], axis=-1) / gate_px[c]
        out.append(np.where((depth > 0) & np.isfinite(e), e, np.inf))
    return np.stack(out)


def _robust_dlt(rig: CameraRig, xy: np.ndarray, ok: np.ndarray, gate_px: np.ndarray):
    """RANSAC over view pairs per keypoint: (xyz (17, 3), inliers (C, 17), total MSAC cost)."""
    X, inl, costs = _robust_dlt_batch(rig, xy[:, None], ok[:, None], gate_px)
    return X[0], inl[:, 0], costs[0]


def _robust_dlt_batch(rig: CameraRig, xy: np.ndarray, ok: np.ndarray, gate_px: np.ndarray):
    """:func:`_robust_dlt` of T labellings at once: xy (C, T, 17, 2), ok (C, T, 17).

    Every keypoint of every labelling is triangulated on its own, so the T labellings are
    one batch of T * 17 points (one set of DLTs and projections instead of T). Returns
    (xyz (T, 17, 3), inliers (C, T, 17), MSAC costs (T,)).
    """
    C, T = xy.shape[:2]
    xy = xy.reshape(C, T * N_KEYPOINTS, 2)
    ok = ok.reshape(C, T * N_KEYPOINTS)
    K = T * N_KEYPOINTS
    pairs = list(combinations(range(C), 2))
    P = len(pairs)
    valid = np.zeros((C, P, K), bool)
    for p, (i, j) in enumerate(pairs):
        both = ok[i] & ok[j]
        valid[i, p] = both
        valid[j, p] = both
    pix = np.broadcast_to(xy[:, None], (C, P, K, 2))
    X, _ = rig.triangulate(pix, valid)  # (P, K, 3)
    e = _errors(rig, X, xy[:, None], gate_px)  # (C, P, K)
    cost = np.where(ok[:, None], np.minimum(e**2, 1.0), 0.0).sum(0)  # (P, K)
    cost = np.where(valid.any(0), cost, np.inf)
    best = np.argmin(cost, axis=0)  # (K,)
    inl = ok & (e[:, best, np.arange(K)] < 1.0)  # (C, K)
    # Refit on the inliers of the best pair, then keep the inliers of the refit point.
    X2, _ = rig.triangulate(xy, inl)
    e2 = _errors(rig, X2, xy, gate_px)
    inl2 = ok & (e2 < 1.0)
    X3, _ = rig.triangulate(xy, inl2)
    good = inl2.sum(0) >= 2
    X3[~good] = np.nan
    inl2[:, ~good] = False
    e3 = _errors(rig, X3, xy, gate_px)
    # MSAC cost of a labelling: a valid view that is not an inlier (or a point dropped) costs 1.
    per_view = np.where(ok, np.minimum(np.where(good[None], e3, np.inf) ** 2, 1.0), 0.0).reshape(C, T, N_KEYPOINTS)
    costs = np.array([float(per_view[:, t].sum()) for t in range(T)])
    return X3.reshape(T, N_KEYPOINTS, 3), inl2.reshape(C, T, N_KEYPOINTS), costs


def _disagreeing_cameras(rig: CameraRig, xy, ok, gate_px, reference: np.ndarray) -> list[int]:
    """Cameras whose left/right labels contradict the reference pose while other cameras' agree with it.

    Per camera, the lateral keypoints against the reference's projection, as labelled and exchanged
    (MSAC cost, errors capped at 2 gates); a camera *prefers the exchange* when it costs less than half
    and at least 2 views less. When every camera with a decision prefers it, the reference is the one
    that is mirrored and nothing is exchanged; otherwise those cameras are.
    """
    prefer, decided = [], 0
    for c, cam in enumerate(rig):
        use = ok[c] & _LATERAL & np.isfinite(reference).all(1)
        if use.sum() < 4:
            continue
        uv = cam.project(reference)
        asis = np.minimum(np.sum((uv[use] - xy[c, use]) ** 2, -1) / gate_px[c] ** 2, 4.0).sum()
        sw_xy = xy[c, LR_SWAP]
        sw_use = ok[c, LR_SWAP] & _LATERAL & np.isfinite(reference).all(1)
        swapped = np.minimum(np.sum((uv[sw_use] - sw_xy[sw_use]) ** 2, -1) / gate_px[c] ** 2, 4.0).sum()
        if abs(asis - swapped) >= 2.0 and min(asis, swapped) < 0.5 * max(asis, swapped):
            decided += 1
            if swapped < asis:
                prefer.append(c)
    return prefer if len(prefer) < decided else []


def triangulate_keypoints(
    rig: CameraRig,
    detections: Sequence[Keypoints2D | None],
    min_confidence: float = 0.3,
    gate: float = 0.08,
    min_gate_px: float = 4.0,
    repair_swaps: bool = True,
    swap_margin: float = 2.0,
    reference: np.ndarray | None = None,
) -> Keypoints3D:
    """Robust triangulation of one frame's detections (module docstring).

    Parameters
    ----------
    rig : the cameras of the detections (the working-size rig: detections are in its pixels).
    detections : per camera (rig order) a :class:`Keypoints2D` or None.
    min_confidence : views below this confidence are not used.
    gate : inlier gate, fraction of the person's size in each image.
    min_gate_px : smallest gate, px.
    repair_swaps : search for cameras whose left/right labels are exchanged.
    swap_margin : an exchange must lower the MSAC cost by this many outlier views (plus 10 % of the cost).
    reference : (17, 3) previous estimate (world, m) deciding the labels when the cameras disagree, or None.
    """
    detections = list(detections)
    if len(detections) != len(rig):
        raise ValueError(f"{len(rig)} cameras but {len(detections)} detections")
    gate_px = np.array(
        [min_gate_px if d is None else max(min_gate_px, gate * person_size_px(d, min_confidence)) for d in detections]
    )
    xy, conf, ok = _stack(detections, min_confidence)
    swapped = np.zeros(len(rig), bool)
    if repair_swaps and reference is not None:
        for c in _disagreeing_cameras(rig, xy, ok, gate_px, np.asarray(reference, float)):
            swapped[c] = True
            xy[c], ok[c], conf[c] = xy[c, LR_SWAP], ok[c, LR_SWAP], conf[c, LR_SWAP]
    X, inl, cost = _robust_dlt(rig, xy, ok, gate_px)
    if repair_swaps and len(rig) >= 2:
        lateral_conf = np.array([conf[c, _LATERAL].mean() for c in range(len(rig))])
        for _ in range(len(rig) - 1):
            if 0.9 * cost <= swap_margin:
                break  # no exchange can lower the cost enough (the common case: nothing is swapped)
            cams = np.flatnonzero(~swapped & ok.any(1))
            if len(cams) == 0:
                break
            # One batch for the trials: trial k exchanges camera cams[k]'s labels.
            xy_b = np.repeat(xy[:, None], len(cams), axis=1)
            ok_b = np.repeat(ok[:, None], len(cams), axis=1)
            for k, c in enumerate(cams):
                xy_b[c, k], ok_b[c, k] = xy[c, LR_SWAP], ok[c, LR_SWAP]
            X_b, inl_b, cost_b = _robust_dlt_batch(rig, xy_b, ok_b, gate_px)
            trials = [(c, xy_b[:, k], ok_b[:, k], X_b[k], inl_b[:, k], float(cost_b[k])) for k, c in enumerate(cams)]
            # Ties (two cameras: same geometry either way) go to the camera of less confident lateral keypoints.
            c, xy_t, ok_t, X_t, inl_t, cost_t = min(trials, key=lambda t: (round(t[-1], 6), lateral_conf[t[0]]))
            if cost_t < cost - swap_margin - 0.1 * cost:
                swapped[c] = True
                xy, ok, X, inl, cost = xy_t, ok_t, X_t, inl_t, cost_t
                conf[c] = conf[c, LR_SWAP]
            else:
                break
        if reference is not None and swapped.any():
            ref = np.asarray(reference, float)
            lat = _LATERAL & np.isfinite(X).all(1) & np.isfinite(ref).all(1)
            if lat.any():
                keep = np.linalg.norm(X[lat] - ref[lat], axis=1).mean()
                mirror = np.linalg.norm(X[LR_SWAP][lat] - ref[lat], axis=1).mean()
                if mirror < keep:
                    has = ok.any(1)
                    swapped = np.where(has, ~swapped, swapped)
                    X, inl, conf = X[LR_SWAP], inl[:, LR_SWAP], np.where(has[:, None], conf[:, LR_SWAP], conf)
                    xy = np.where(has[:, None, None], xy[:, LR_SWAP], xy)
    with np.errstate(invalid="ignore"):
        n = inl.sum(0)
        mean_conf = np.where(n > 0, (conf * inl).sum(0) / np.maximum(n, 1), 0.0)
        err_px = np.full(N_KEYPOINTS, np.nan)
        sq = np.zeros(N_KEYPOINTS)
        for c, cam in enumerate(rig):
            uv = cam.project(X)
            sq += np.where(inl[c], np.sum((uv - xy[c]) ** 2, -1), 0.0)
        err_px = np.where(n >= 2, np.sqrt(sq / np.maximum(n, 1)), err_px)
    return Keypoints3D(X, mean_conf, inl, err_px, swapped, detections)


#: Long bones whose ends a pose detector marks the same way as the model's joints.
SIZE_BONES: tuple[tuple[str, str], ...] = (
    ("l_shoulder", "l_elbow"),
    ("l_elbow", "l_wrist"),
    ("r_shoulder", "r_elbow"),
    ("r_elbow", "r_wrist"),
    ("l_hip", "l_knee"),
    ("l_knee", "l_ankle"),
    ("r_hip", "r_knee"),
    ("r_knee", "r_ankle"),
)


#: BodyDimensions lengths measured between keypoints (left and right pooled).
DIMENSION_BONES: dict[str, tuple[tuple[str, str], ...]] = {
    "upper_arm": (("l_shoulder", "l_elbow"), ("r_shoulder", "r_elbow")),
    "forearm": (("l_elbow", "l_wrist"), ("r_elbow", "r_wrist")),
    "thigh": (("l_hip", "l_knee"), ("r_hip", "r_knee")),
    "shin": (("l_knee", "l_ankle"), ("r_knee", "r_ankle")),
    "torso": (("pelvis", "neck"),),
    "neck_to_head": (("neck", "head"),),
    "shoulder_width": (("l_shoulder", "r_shoulder"),),
    "hip_width": (("l_hip", "r_hip"),),
}
_PAIRS = [pair for pairs in DIMENSION_BONES.values() for pair in pairs]
_PAIR_INDEX = np.array([(KEYPOINT_INDEX[a], KEYPOINT_INDEX[b]) for a, b in _PAIRS])
_DIMENSION_COLUMNS: dict[str, list[int]] = {}
for _name, _pairs in DIMENSION_BONES.items():
    _DIMENSION_COLUMNS[_name] = [_PAIRS.index(p) for p in _pairs]


class KeypointSize:
    """Stature from the triangulated keypoints: long-bone lengths against the model template's.

    Each frame's :class:`Keypoints3D` adds the lengths of :data:`SIZE_BONES` whose two ends were
    triangulated from at least ``min_views`` views; :meth:`estimate` takes per bone the median over the
    frames and returns ``template_height * sum(medians) / sum(template lengths)`` (the bones seen in
    at least ``min_frames`` frames), i.e. the template scaled uniformly so that its limbs match.
    Bone lengths do not depend on the pose, unlike the height of the head in the silhouettes.
    """

    def __init__(self, min_frames: int = 3, min_views: int = 2):
        self.min_frames = int(min_frames)
        self.min_views = int(min_views)
        self._index = np.array([(KEYPOINT_INDEX[a], KEYPOINT_INDEX[b]) for a, b in SIZE_BONES])
        self.lengths: list[np.ndarray] = []
        self.pairs: list[np.ndarray] = []

    def add(self, kp: Keypoints3D | None) -> None:
        if kp is None:
            return
        seen = kp.views.sum(0) >= self.min_views
        a, b = self._index[:, 0], self._index[:, 1]
        length = np.linalg.norm(kp.xyz[a] - kp.xyz[b], axis=1)
        self.lengths.append(np.where(seen[a] & seen[b], length, np.nan))
        pa, pb = _PAIR_INDEX[:, 0], _PAIR_INDEX[:, 1]
        pl = np.linalg.norm(kp.xyz[pa] - kp.xyz[pb], axis=1)
        self.pairs.append(np.where(seen[pa] & seen[pb], pl, np.nan))

    def estimate(self, template_joints: np.ndarray, template_height: float) -> tuple[float, int] | None:
        """``(height m, frames)``, or None with too few frames; ``template_joints`` (17, 3) of the standing template."""
        if not self.lengths:
            return None
        table = np.array(self.lengths)
        n = np.isfinite(table).sum(0)
        use = n >= self.min_frames
        if not use.any():
            return None
        median = np.nanmedian(table[:, use], axis=0)
        tj = np.asarray(template_joints, float)
        ref = np.linalg.norm(tj[self._index[use, 0]] - tj[self._index[use, 1]], axis=1)
        ok = np.isfinite(ref)
        if not ok.any():
            return None
        height = template_height * float(median[ok].sum() / ref[ok].sum())
        return height, int(n[use].max())

    def dimensions(self, template, template_joints: np.ndarray, clamp: float = 0.2):
        """Body dimensions: the template scaled to :meth:`estimate`'s height, then each length of
        :data:`DIMENSION_BONES` set to the median over the frames of its bones (left and right pooled),
        kept within ``clamp`` (a fraction) of the scaled template's, against a detector's bias.

        Returns ``(BodyDimensions, height m, frames)`` or None (too few frames).
        """
        est = self.estimate(template_joints, template.height)
        if est is None or not 0.5 < est[0] < 2.6:
            return None
        scaled = template.scaled(est[0])
        if not self.pairs:
            return scaled, est[0], est[1]
        table = np.array(self.pairs)
        changes = {}
        for name, cols in _DIMENSION_COLUMNS.items():
            values = table[:, cols].ravel()
            values = values[np.isfinite(values)]
            if len(values) >= self.min_frames:
                base = getattr(scaled, name)
                changes[name] = float(np.clip(np.median(values), (1 - clamp) * base, (1 + clamp) * base))
        return scaled.replace(**changes), est[0], est[1]

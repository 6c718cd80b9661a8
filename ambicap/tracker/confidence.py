r"""Per-frame tracking confidence: how far the tracker's own evidence lets a frame be trusted.

The tracker knows, at run time, several things that go wrong together with the pose
(:class:`FrameQuality`, one per frame):

* ``silhouette``: :math:`(1 - D_{s1})(1 - D_{s2})` of the estimate, the fraction of model points
  inside the silhouettes times the fraction of the silhouettes explained by the model, averaged
  over the cameras that see foreground (the paper's distances, section 3.2);
* ``keypoints``: the median, over the confident learned detections (confidence >= 0.3) of every
  camera, of the distance between a detected keypoint and the estimate's joint reprojected, in
  units of the person's size in that image (:func:`~ambicap.cues.keypoints3d.person_size_px`);
  NaN without detections;
* ``parts_m``: mean distance (m) between the first head/hands hypothesis (the triangulated
  keypoints when there are detections, else the skin blobs) and the estimate's head and hands;
* ``cameras``: the number of cameras with foreground or a detection.

:func:`confidence_score` combines them into one number in [0, 1]. Each cue gives the log-odds that
the frame's MPJPE is at most 100 mm, a logistic function fitted on our own renderer's scenes
(``docs/decisions/outputs.md``, "Tracking confidence", where it is checked on the independent renderer's).
Without learned keypoints (:data:`PAPER_LOGIT`)

.. math:: z = -7.5 + 14.1\,\mathrm{silhouette} - 12.9\,\mathrm{parts\_m};

with them, the silhouettes' and the keypoints' log-odds averaged (:data:`SILHOUETTE_LOGIT`,
:data:`KEYPOINT_LOGIT`, :data:`KEYPOINT_SHARE`)

.. math:: z = \tfrac13 (-8.6 + 15.2\,\mathrm{silhouette}) + \tfrac23 (-9.0 - 2.9 \ln \mathrm{keypoints}),

so that neither the silhouettes (clean on a synthetic scene, fragmented on real footage) nor the
detector decides alone; the keypoint log-odds are 0 at a median residual of 4.5 % of the person's
size, about the keypoint term's Cauchy scale. The keypoints' share of 2/3 (seventeen points checked
in every camera against one overlap figure per camera) gave the highest AUROC over the frames of
both renderers pooled (0.966, against 0.957 for 1/2). ``parts_m`` is left out there: with two cameras one
badly triangulated hand puts it tens of centimetres off a right estimate, which the median
reprojection residual is robust to. A frame seen by fewer than two cameras has no depth: its
log-odds are at most :data:`ONE_CAMERA_LOGIT`. The confidence is :math:`\sigma(z)`, and a frame
below ``TrackerConfig.unreliable_below`` (default 0.5, even odds) is flagged unreliable.

Measured and left out (no separation on our scenes): the spread of the particle cloud and
re-initialisations.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ambicap.body import KEYPOINT_INDEX
from ambicap.cues.keypoints3d import person_size_px
from ambicap.likelihood import Cloud

#: confidence of a detected keypoint below which it does not count (as in the keypoint term)
MIN_KEYPOINT_CONFIDENCE = 0.3

#: ``(intercept, silhouette weight, parts_m weight)`` of the log-odds without learned keypoints
PAPER_LOGIT = (-7.5, 14.1, -12.9)
#: ``(intercept, silhouette weight)`` of the silhouettes' log-odds averaged with the keypoints'
SILHOUETTE_LOGIT = (-8.6, 15.2)
#: ``(intercept, weight of ln keypoints)`` of the learned keypoints' log-odds
KEYPOINT_LOGIT = (-9.0, -2.9)
#: the keypoints' share of the averaged log-odds (the silhouettes' is the rest)
KEYPOINT_SHARE = 2.0 / 3.0
#: the highest log-odds of a frame that fewer than two cameras see (sigma = 0.12)
ONE_CAMERA_LOGIT = -2.0
#: parts_m taken for a frame without a head/hands hypothesis (none to agree with)
_NO_PARTS_M = 0.5


@dataclass
class FrameQuality:
    """What the tracker knows about one frame's estimate (module docstring); NaN: not available."""

    silhouette: float = np.nan
    keypoints: float = np.nan
    parts_m: float = np.nan
    cameras: int = 0

    def as_dict(self) -> dict:
        return {k: (v if isinstance(v, int) else float(v)) for k, v in asdict(self).items()}


#: the fields of :class:`FrameQuality`, in order (columns of ``confidence.csv``)
QUALITY_FIELDS = tuple(FrameQuality.__dataclass_fields__)


def silhouette_fit(likelihood, model, state: np.ndarray, obs) -> float:
    """``(1 - D_s1)(1 - D_s2)`` of ``state`` averaged over the cameras with foreground (0 without any)."""
    cloud = Cloud(model, state[None])
    d_s = likelihood.terms["silhouette"].distances(cloud, obs)[:, 0]
    d_d = likelihood.terms["dual"].distances(cloud, obs)[:, 0]
    seen = np.array([len(f) > 0 for f in obs.foreground])
    if not seen.any():
        return 0.0
    return float(np.clip((1 - d_s[seen].mean()) * (1 - d_d[seen].mean()), 0.0, 1.0))


def keypoint_residual(rig, joints: np.ndarray, detections) -> float:
    """Median distance of the confident detections from ``joints`` (17, 3) reprojected, per person size; NaN."""
    out = []
    for cam, det in zip(rig, detections or []):
        if det is None:
            continue
        ok = (det.confidence >= MIN_KEYPOINT_CONFIDENCE) & np.isfinite(det.xy).all(1) & np.isfinite(joints).all(1)
        if ok.sum() < 2:
            continue
        uv, depth = cam.project(joints[ok], return_depth=True)
        r = np.linalg.norm(uv - det.xy[ok], axis=1) / person_size_px(det, MIN_KEYPOINT_CONFIDENCE)
        out.append(np.where(depth > 0, r, np.inf))
    return float(np.median(np.concatenate(out))) if out else np.nan


def parts_distance(joints: np.ndarray, hypothesis) -> float:
    """Mean distance (m) of the hypothesis's head and hands from the estimate's; NaN without any."""
    if hypothesis is None:
        return np.nan
    d = []
    for name in ("head", "l_hand", "r_hand"):
        p = getattr(hypothesis, name, None)
        if p is not None and np.isfinite(joints[KEYPOINT_INDEX[name]]).all():
            d.append(float(np.linalg.norm(np.asarray(p, float) - joints[KEYPOINT_INDEX[name]])))
    return float(np.mean(d)) if d else np.nan


def confidence_score(q: FrameQuality) -> float:
    """The frame's confidence in [0, 1] from its evidence (module docstring)."""
    if np.isfinite(q.keypoints):
        (s0, s1), (k0, k1) = SILHOUETTE_LOGIT, KEYPOINT_LOGIT
        z_k = k0 + k1 * np.log(max(q.keypoints, 1e-6))
        z = (1.0 - KEYPOINT_SHARE) * (s0 + s1 * q.silhouette) + KEYPOINT_SHARE * z_k
    else:
        a, b, c = PAPER_LOGIT
        z = a + b * q.silhouette + c * (q.parts_m if np.isfinite(q.parts_m) else _NO_PARTS_M)
    if q.cameras < 2:
        z = min(z, ONE_CAMERA_LOGIT)
    return float(1.0 / (1.0 + np.exp(-z)))

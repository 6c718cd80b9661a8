"""Facing of the subject from the face, and one left/right decision per pair of hand tracks.

Maths
-----
*Face cue.* A camera in front of the subject sees a face (skin) inside the
head; a camera behind sees hair; one at the side sees some of each. For the
head centre ``X_h`` (world, m) and each camera ``c`` that sees it, the face
score ``s_c`` is the mean skin probability over the silhouette pixels of the
disc of radius ``head_m`` around ``pi_c(X_h)`` (no score where the silhouette
covers under 30 % of the disc: a head lost against a door of its colour
shows no skin, and that is not hair). With
``u_c`` the horizontal unit vector from the head to the camera centre, the
facing is

    f = sum_c (s_c - mean_c s_c) u_c,

a horizontal vector whose direction is the subject's front and whose norm is
the confidence (0 when every camera sees as much skin, or a single camera).
A face is told only against hair, and hair only where it is not skin-coloured:
unless some camera sees at most ``crown_max`` (0.3) skin on the crown (the top
third of the head disc, hair from every side but the forehead from the
front), no camera has a score. The independent renderer's pointing subject
has hair of the skin's colour: its crown scores 0.5-0.9 from every camera,
and its face cue (the face's eyes and shading score lower than the hair)
pointed backwards in every frame it was given (``docs/decisions/cues.md``,
"Front and back"); on our walk and drink subjects the back camera's crown
scores 0.01-0.18. Then, unless some camera's score is below
``hair_max`` (it sees mostly no skin in the head) and another's above
``face_min`` (0.4: it clearly sees a face; at 0.2 the child of ``reach``,
bending to the floor, gave a facing 125 degrees off in 18 frames), the
facing is unknown (two cameras seeing the back and the side of a head differ
by a little skin, whose sign says little). A
bald head or hair the skin model takes for skin (our ``dance`` subject: 0.6 to
0.85 from every side) would otherwise point the facing at whichever camera
sees the most skin, which is no better than a coin.

*Direction of motion.* People walk, run and jump forwards far more than
sideways or backwards. The horizontal displacement of the head over the last
``motion_window`` s, ``v``, gives a second facing ``v / |v|`` when the speed
is above ``min_speed`` (0.5 m/s: faster than the sway of someone standing),
with a confidence that grows to ``motion_weight`` at ``min_speed + 0.5``
m/s. The two facings are added, each times its confidence.

*Cameras in front (a prior for the start of a track).* Cameras are set up
where the subject's front will be seen: with the horizontal unit vectors
``u_c`` from the subject to the camera centres, the prior facing is the
direction of ``m = mean_c u_c`` with the confidence ``|m|^2 * full`` (a rig
that surrounds the subject has ``|m|`` near 0 and says nothing; two cameras
30-60 degrees apart in front give ``|m|^2`` = 0.75-0.93), and the facing term a
margin of 0.5 (:class:`ambicap.likelihood.FacingTerm`: a body 60 degrees or more
from it pays, not only one beyond 90). The tracker uses it
only while it has no other facing in the first frames of a track
(:class:`ambicap.tracker.TrackerConfig` ``facing_prior_frames``): silhouettes
alone cannot tell front from back, and a track started backwards stays so.
On the six scenes of ``benchmarks/eval_accuracy.py`` a camera sees the subject
within 4-42 degrees of its front at the first frame (``docs/decisions/cues.md``).

*Left and right.* Facing ``f`` and world up ``z`` give the subject's left,
``lat = z x f / |f|`` (facing +x with Z up, the left is +y). The left hand is on
the ``+lat`` side of the right hand, so a frame gives the evidence

    e = w clip((x_l - x_r) . lat / d0, -1, 1),   w = min(1, |f| / full_confidence)

(``d0`` = 0.2 m; with one hand, half of it from that hand against the head).
Hands cross the body's midline often, so no frame decides: the evidence of
all frames of the current hand tracks is summed with a forgetting factor
``decay`` and the labels of the two tracks are exchanged once the sum falls
below ``-swap_at`` (the sum is then negated: the decision is revised only on
as much evidence the other way). The decision belongs to the tracks: it is
forgotten when both hand tracks are lost.

*The body's facing.* In a frame where the cues tell no facing, the tracked
body's own front (``body_facing`` of :meth:`SideVote.update`: the estimate of the previous
frame, which :class:`ambicap.Pipeline` feeds back) votes instead, with the confidence
``body_weight`` (half the full one): the labels of the hand tracks then stay
consistent with the body over time instead of keeping the initial coin toss.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ambicap._checks import fraction, non_negative, ordered, positive
from ambicap.body import KEYPOINT_INDEX
from ambicap.cameras import CameraRig

__all__ = [
    "FacingParams",
    "MotionFacing",
    "SideVote",
    "combine_facings",
    "face_scores",
    "facing_from_faces",
    "facing_from_rig",
    "body_front",
]

_UP = np.array([0.0, 0.0, 1.0])
_L_SHOULDER, _R_SHOULDER = KEYPOINT_INDEX["l_shoulder"], KEYPOINT_INDEX["r_shoulder"]


@dataclass
class FacingParams:
    """Settings of the facing cue and the left/right vote (see the module docstring)."""

    head_m: float = 0.09
    d0: float = 0.2
    decay: float = 0.97
    swap_at: float = 2.0
    min_confidence: float = 0.03
    full_confidence: float = 0.1
    hair_max: float = 0.35
    face_min: float = 0.4
    motion_window: float = 0.5
    min_speed: float = 0.5
    motion_weight: float = 0.1
    body_weight: float = 0.05

    def __post_init__(self) -> None:
        positive(self, "head_m", "d0", "decay", "swap_at", "motion_window")
        fraction(self, "decay", "min_confidence", "full_confidence", "hair_max", "face_min")
        ordered(self, "min_confidence", "full_confidence")
        non_negative(self, "min_speed", "motion_weight", "body_weight")


def face_scores(
    rig: CameraRig,
    head: np.ndarray,
    skins: list,
    head_m: float = 0.09,
    foregrounds: list | None = None,
    min_cover: float = 0.3,
    crown_max: float | None = 0.3,
) -> list[float | None]:
    """Per camera the mean skin probability (0..1) over the head's disc, or None where it is not seen.

    head : (3,) world head centre, m; skins : per camera (H, W) uint8 skin map (0..255) or None.
    foregrounds : optional per camera (H, W) uint8 silhouette; the score is then the mean over the
        disc's silhouette pixels, and None when they cover less than ``min_cover`` of the disc (a
        head lost against a background of its colour shows no skin, which is not hair).
    crown_max : every score is None unless some camera sees at most this much skin on the crown (the
        top third of the disc): hair the skin model takes for skin shows no face (module docstring).
    """
    out: list[float | None] = []
    crowns: list[float] = []
    for c, (cam, sk) in enumerate(zip(rig, skins)):
        if sk is None:
            out.append(None)
            continue
        uv, z = cam.project(np.asarray(head, float)[None], return_depth=True)
        u, v, z = float(uv[0, 0]), float(uv[0, 1]), float(z[0])
        h, w = sk.shape[:2]
        if not (z > 0.05 and np.isfinite(u) and np.isfinite(v) and 0 <= u < w and 0 <= v < h):
            out.append(None)
            continue
        r = max(2, int(round(head_m * float(cam.K[0, 0]) / z)))
        x0, x1, y0, y1 = max(0, int(u) - r), min(w, int(u) + r + 1), max(0, int(v) - r), min(h, int(v) + r + 1)
        yy, xx = np.mgrid[y0:y1, x0:x1]
        disc = (xx - u) ** 2 + (yy - v) ** 2 <= r * r
        fg = None if foregrounds is None else foregrounds[c]
        if fg is not None:
            n_disc = int(disc.sum())
            disc &= fg[y0:y1, x0:x1] > 0
            if n_disc == 0 or disc.sum() < min_cover * n_disc:
                out.append(None)
                continue
        out.append(float(sk[y0:y1, x0:x1][disc].mean()) / 255.0 if disc.any() else None)
        crown = disc & (yy < v - 0.35 * r)
        if crown.any():
            crowns.append(float(sk[y0:y1, x0:x1][crown].mean()) / 255.0)
    if crown_max is not None and (len(crowns) < 2 or min(crowns) > crown_max):
        return [None] * len(out)
    return out


def facing_from_faces(
    rig: CameraRig, head: np.ndarray, scores: list, hair_max: float = 0.35, face_min: float = 0.4
) -> tuple[np.ndarray | None, float]:
    """(horizontal unit facing vector or None, confidence) from the per-camera face scores."""
    seen = [(c, s) for c, s in enumerate(scores) if s is not None]
    if len(seen) < 2 or min(s for _, s in seen) > hair_max or max(s for _, s in seen) < face_min:
        return None, 0.0
    mean = float(np.mean([s for _, s in seen]))
    f = np.zeros(3)
    for c, s in seen:
        u = rig[c].center - np.asarray(head, float)
        u[2] = 0.0
        n = np.linalg.norm(u)
        if n > 1e-6:
            f += (s - mean) * u / n
    conf = float(np.linalg.norm(f))
    return (f / conf, conf) if conf > 1e-9 else (None, 0.0)


def facing_from_rig(
    rig: CameraRig, position: np.ndarray, full_confidence: float = 0.1
) -> tuple[np.ndarray | None, float]:
    """(unit facing towards the cameras or None, confidence) of a subject at ``position`` (world, m)."""
    u = rig.centers - np.asarray(position, float).reshape(1, 3)
    u[:, 2] = 0.0
    n = np.linalg.norm(u, axis=1)
    u = u[n > 1e-6] / n[n > 1e-6, None]
    if len(u) == 0:
        return None, 0.0
    m = u.mean(0)
    r = float(np.linalg.norm(m))
    return (m / r, full_confidence * r * r) if r > 1e-6 else (None, 0.0)


def body_front(joints: np.ndarray) -> np.ndarray | None:
    """Horizontal unit front of a body from its (17, 3) keypoints (right to left shoulder, times up), or None."""
    j = np.asarray(joints, float)
    front = np.cross(j[_L_SHOULDER] - j[_R_SHOULDER], _UP)
    front[2] = 0.0
    n = float(np.linalg.norm(front))
    return front / n if np.isfinite(n) and n > 1e-6 else None


class MotionFacing:
    """Facing from the head's horizontal motion over the last ``motion_window`` seconds."""

    def __init__(self, params: FacingParams | None = None):
        self.params = params or FacingParams()
        self.history: list[tuple[float, np.ndarray]] = []

    def reset(self) -> None:
        """Forget the head's past positions."""
        self.history = []

    def update(self, t: float, head: np.ndarray | None) -> tuple[np.ndarray | None, float]:
        """Add the head at time ``t`` (s; None: not seen); (facing unit vector or None, confidence)."""
        p = self.params
        if head is not None:
            self.history.append((float(t), np.asarray(head, float)))
        self.history = [(ti, x) for ti, x in self.history if t - ti <= p.motion_window + 1e-9]
        if len(self.history) < 2 or self.history[-1][0] - self.history[0][0] < 0.5 * p.motion_window:
            return None, 0.0
        (t0, x0), (t1, x1) = self.history[0], self.history[-1]
        v = (x1 - x0) / (t1 - t0)
        v[2] = 0.0
        speed = float(np.linalg.norm(v))
        if speed < p.min_speed:
            return None, 0.0
        return v / speed, p.motion_weight * min(1.0, (speed - p.min_speed) / 0.5)


def combine_facings(*facings: tuple[np.ndarray | None, float]) -> tuple[np.ndarray | None, float]:
    """Sum of (unit facing, confidence) pairs weighted by their confidences: (unit facing or None, confidence)."""
    f = np.zeros(3)
    for d, c in facings:
        if d is not None and c > 0:
            f += c * d
    n = float(np.linalg.norm(f))
    return (f / n, n) if n > 1e-9 else (None, 0.0)


class SideVote:
    """The left/right decision of the current pair of hand tracks, from facing evidence over time."""

    def __init__(self, params: FacingParams | None = None):
        self.params = params or FacingParams()
        self.total = 0.0

    def reset(self) -> None:
        """Forget the evidence (new tracks)."""
        self.total = 0.0

    def evidence(self, hyp, facing: np.ndarray | None, confidence: float) -> float:
        """This frame's evidence that ``hyp``'s labels are right (> 0) or exchanged (< 0)."""
        p = self.params
        if hyp is None or facing is None or confidence < p.min_confidence:
            return 0.0
        lat = np.cross(_UP, facing)
        w = min(1.0, confidence / p.full_confidence)
        if hyp.l_hand is not None and hyp.r_hand is not None:
            return w * float(np.clip(np.dot(hyp.l_hand - hyp.r_hand, lat) / p.d0, -1, 1))
        if hyp.head is None:
            return 0.0
        if hyp.l_hand is not None:
            return 0.5 * w * float(np.clip(np.dot(hyp.l_hand - hyp.head, lat) / p.d0, -1, 1))
        if hyp.r_hand is not None:
            return 0.5 * w * float(np.clip(np.dot(hyp.head - hyp.r_hand, lat) / p.d0, -1, 1))
        return 0.0

    def update(self, hyp, facing: np.ndarray | None, confidence: float, body_facing: np.ndarray | None = None) -> bool:
        """Add a frame's evidence; True when the hand labels must be exchanged from now on.

        ``body_facing``: (3,) horizontal unit front of the tracked body (the previous frame's estimate),
        or None; it votes, with ``body_weight``, when the cues tell no facing (module docstring).
        """
        if (facing is None or confidence < self.params.min_confidence) and body_facing is not None:
            facing, confidence = body_facing, self.params.body_weight
        self.total = self.params.decay * self.total + self.evidence(hyp, facing, confidence)
        if self.total < -self.params.swap_at:
            self.total = -self.total
            return True
        return False

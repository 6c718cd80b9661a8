"""The subject's stature from the cues of many frames: the top of the head above the floor.

The tracker's model is the template (:data:`~ambicap.body.DEFAULT_DIMENSIONS`,
1.744 m) scaled to a height; a wrong height puts every joint below the head at
the wrong place (a 1.55 m subject tracked with the template gets its knees
and ankles 10-20 cm low). This module measures the height from what the cue
front end gives anyway: the silhouettes in calibrated views and the 3D head
centre.

Maths
-----
*Top of the head in one view.* Let ``H`` be the 3D head centre (world, m; the
floor is ``Z = 0``) and ``h = P(H)`` its image. The image direction of world
up at the person is ``u = (P(H + 0.5 e_z) - h) / |.|`` and ``k = |.| / 0.5``
the local scale (pixels per metre); ``u_perp`` is ``u`` turned by 90 degrees.
Foreground pixels ``x`` get coordinates ``s = (x - h) . u`` (along up) and
``t = (x - h) . u_perp`` (across). Within a column of half-width
``half_width_m`` (a head, not the shoulders or a hand beside it) the occupied
``s`` bins of one pixel are walked upward from the head centre until a gap of
more than ``gap_px`` pixels: the last occupied bin, plus half a pixel, is the
silhouette's upper edge ``s_top`` above the head (a hand raised above the
head and touching it would be counted; a raised hand that is apart is not).
The view is rejected when the silhouette is narrower than ``min_head_width_m``
(9 cm) across the head centre (a head is 12-20 cm wide in any view, a child's
included; a raised forearm or hand taken for the head 4-5 cm: on the ``reach``
scene the cues' head was the raised hand in 10 of the 25 frames, and the
estimate read +25 cm), when the head centre does not lie on the silhouette,
when the column is still foreground ``max_above_m`` above the head, or when
the top touches the image border (cut off). The pixel ``h + s_top u`` is
back-projected, ``X = C + lambda d``, onto the vertical plane through ``H``
facing the camera (normal: the horizontal part of ``H - C``), and ``X_z`` is
the height of the top of the head. Seen from a camera ``theta`` above the
head's horizon, the ray grazing a head of radius ``r`` meets that plane
``r (1/cos theta - 1)`` above the true top: 2 mm at 12 degrees, 1.5 cm at 30.

*One frame.* The median over the views whose top lies between ``min_top_m``
and ``max_top_m`` above the head centre (a head hypothesis that is in fact a
hand gives a "top" at the shoulder or nowhere near the head).

*Many frames.* A person is mostly upright but bends, crouches and sits,
jumps now and then, and cue noise spreads the per-frame values both ways.
Three steps make the stature of the per-frame tops ``z_t``:

1. *The upright cluster.* Sorted, the tops above the highest value ``v``
   that has at least ``max(3, f n)`` tops within ``w`` below it are left out
   (``cluster_fraction`` f = 0.15, ``cluster_m`` w = 6 cm): a few frames in
   the air, or a hand on the head, lie 10-25 cm above the upright frames and
   apart from them; a dance's upright tops spread over 5-10 cm stay whole.
   (The silhouettes' lowest points do not tell a jump: they move 10-20 cm
   as the feet turn in front of or behind the head's plane, see *Floor*.)
2. *The top in motion.* A high quantile of the rest (``quantile`` 0.95):
   not the median (any bending), not the maximum (cue noise).
3. *Posture.* Divided by ``posture_prior`` ``rho`` = 0.985. A moving person
   is rarely at full stature, and the top 5 % of frames are not either: the
   ground truth of our six mocap scenes (four clips, subjects 1.25-1.92 m)
   has the head centre's 0.95 quantile at 0.978-0.984 of its standing
   height in the walk (every subject), 0.983 in the dance and in the child's
   reach, 0.993 in the drink (standing), against 0.972-0.978 at the 0.8
   quantile (the rule before: walking subjects read 2-5 cm short, the dance
   7 cm). 0.985 is the middle of 0.978-0.993; a subject standing still the
   whole time reads 1.5 % (2.6 cm at 1.74 m) tall, a walk about 0.5 % short.

That is :attr:`SizeEstimate.height`. The pipeline *tracks* by default with
:attr:`SizeEstimate.height_in_motion`, the 0.8 quantile (``motion_quantile``)
of all the tops, 2-7 cm under the stature: the tracker, whose legs stay
straighter than the subject's, fits the poses better with it
(:data:`ambicap.pipeline.MODEL_HEIGHT`; docs/decisions/body-size.md, "What the tracker is given").

*Without a silhouette top* (every view rejected) a frame still gives the
head centre's height ``H_z``; the same three steps then run on ``H_z / r_h`` with ``r_h``
the template's head-centre-to-stature ratio, ``(height - 1.2 head_radius) /
height = 0.935`` (:class:`~ambicap.body.BodyDimensions`; the independent
renderer's ground truth, the centre of a head sphere, gives 0.93 on its two
scenes, anthropometric tables about 0.93, e.g. Winter 2009, fig. 4.1). The
silhouette top is preferred because it needs no such ratio.

(Dividing each frame's top by the posture of a short tracked run was tried and removed:
it depends on the tracked legs; docs/decisions/removed.md.)

*Floor.* The tracker takes the world's ``Z = 0`` as the floor. The same
frames check it: the silhouette's lowest pixel within 0.7 m of the head's
vertical line (the sole of the foot nearest the camera), back-projected onto
the vertical plane through the head as above, gives a height per view,
median over the views and over the frames (:meth:`SizeEstimator.floor_estimate`).
The lowest visible point is the front of the nearer foot, in front of that
plane, so the value reads low: -3 to -14 cm on the synthetic scenes of both
renderers with ground-truth silhouettes (0.1-0.2 m in front of the plane, seen
35 degrees from above). It is precise enough to tell a calibration whose floor
is elsewhere (another origin, Y up: a metre off), not to place a floor to a
centimetre; beyond ``floor_warn_m`` the pipeline says so in an info line.

The proportions (leg length, the thigh:shin split, arm length) are not
estimated: the model is the template scaled uniformly (:meth:`BodyDimensions.scaled`).

Arrays: silhouettes (H, W) in {0, 1} at the size of their camera; points (3,)
world metres, Z up.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .dimensions import DEFAULT_DIMENSIONS, BodyDimensions

__all__ = [
    "SizeParams",
    "SizeEstimator",
    "head_top_height",
    "frame_top_height",
    "foot_bottom_height",
    "upright_cluster",
    "HEAD_CENTRE_RATIO",
]

#: The template's head-centre height over its stature (sole to top of head).
HEAD_CENTRE_RATIO = (DEFAULT_DIMENSIONS.height - 1.2 * DEFAULT_DIMENSIONS.head_radius) / DEFAULT_DIMENSIONS.height


@dataclass
class SizeParams:
    """Settings of the stature estimate (see the module docstring).

    half_width_m : half-width of the image column above the head centre, m.
    max_above_m : a column still foreground this far above the head centre gives no top (a raised arm), m.
    min_top_m, max_top_m : accepted top of the head above the head centre, m.
    gap_px : background pixels along the column that end the head.
    quantile : quantile of the upright cluster's tops taken as the subject's top in motion.
    posture_prior : that top over the stature for a person in motion (module docstring, *Many frames*).
    motion_quantile : quantile of all the per-frame tops taken as the top of the head in motion
        (:attr:`SizeEstimate.height_in_motion`, the size the pipeline tracks with by default).
    cluster_m, cluster_fraction : the tops above the highest value that has ``cluster_fraction`` of the
        tops (at least 3) within ``cluster_m`` below it are left out (jumps, a hand on the head), m.
    min_frames : fewer frames with a measurement give no estimate.
    height_range : accepted stature, m.
    floor_warn_m : a floor estimate farther than this from Z = 0 is warned about, m.
    min_head_width_m : a view whose silhouette is narrower than this across the head centre gives no top, m.
    """

    half_width_m: float = 0.08
    max_above_m: float = 0.45
    min_top_m: float = 0.06
    max_top_m: float = 0.30
    gap_px: int = 2
    quantile: float = 0.95
    posture_prior: float = 0.985
    cluster_m: float = 0.06
    cluster_fraction: float = 0.15
    motion_quantile: float = 0.8
    min_frames: int = 5
    height_range: tuple[float, float] = (0.9, 2.3)
    floor_warn_m: float = 0.3
    min_head_width_m: float = 0.09


def _width_at(t: np.ndarray, gap_px: int) -> float:
    """Width (px) of the run of occupied pixel bins ``t`` (across coordinates of one row) through 0."""
    occupied = set(np.round(t).astype(int).tolist())
    if not occupied & {-1, 0, 1}:
        return 0.0
    lo = hi = 0
    while any(lo - k in occupied for k in range(1, gap_px + 1)):
        lo -= 1
    while any(hi + k in occupied for k in range(1, gap_px + 1)):
        hi += 1
    return float(hi - lo + 1)


def head_top_height(silhouette: np.ndarray, camera, head: np.ndarray, params: SizeParams | None = None) -> float | None:
    """Height above the floor (m) of the top of the head in one view, or None (see the module docstring).

    silhouette : (H, W) foreground in {0, 1} (or 0/255) at the camera's image size.
    camera : :class:`~ambicap.cameras.Camera` of that image.
    head : (3,) head centre, world m.
    """
    p = params or SizeParams()
    head = np.asarray(head, float)
    uv, depth = camera.project(np.array([head, head + (0.0, 0.0, 0.5)]), return_depth=True)
    if np.any(depth <= 0.1) or not np.all(np.isfinite(uv)):
        return None
    v = uv[1] - uv[0]
    n = float(np.linalg.norm(v))
    if n < 1e-6:
        return None
    up = v / n
    px_per_m = n / 0.5
    across = np.array([-up[1], up[0]])
    ys, xs = np.nonzero(silhouette > 0.5 * (255 if silhouette.dtype == np.uint8 else 1))
    if len(xs) == 0:
        return None
    rel = np.stack([xs, ys], axis=1) - uv[0]
    s = rel @ up
    t = rel @ across
    limit = p.max_above_m * px_per_m
    if _width_at(t[np.abs(s) < 1.0], p.gap_px) < p.min_head_width_m * px_per_m:
        return None  # a forearm or a hand taken for the head: narrower than any head
    column = (np.abs(t) < p.half_width_m * px_per_m) & (s > -2.0) & (s < limit + 2.0)
    occupied = np.zeros(int(np.ceil(limit)) + 4, bool)
    occupied[np.floor(s[column] + 2.0).astype(int)] = True  # bin b holds s in [b - 2, b - 1)
    if not occupied[:4].any():  # the head centre is not on the silhouette
        return None
    top, gap = 2, 0
    for b in range(2, len(occupied)):
        if occupied[b]:
            top, gap = b, 0
        else:
            gap += 1
            if gap > p.gap_px:
                break
    else:
        return None  # foreground all the way up the column
    s_top = top - 2 + 1.0  # upper edge of the last occupied pixel bin
    if s_top >= limit - 1:
        return None
    top_px = uv[0] + s_top * up
    if not (1 <= top_px[0] < camera.width - 1 and 1 <= top_px[1] < camera.height - 1):
        return None
    return height_on_head_plane(camera, top_px, head)


def foot_bottom_height(
    silhouette: np.ndarray, camera, head: np.ndarray, half_width_m: float = 0.7, max_below_m: float = 2.4
) -> float | None:
    """Height (m) of the silhouette's lowest point below the head in one view, or None (module docstring, *Floor*).

    The lowest foreground pixel within ``half_width_m`` of the head's vertical line (the feet, not a
    second person beside), back-projected onto the vertical plane through the head that faces the
    camera; None when it touches the image border (cut off) or the head is not on the silhouette.
    """
    head = np.asarray(head, float)
    uv, depth = camera.project(np.array([head, head - (0.0, 0.0, 0.5)]), return_depth=True)
    if np.any(depth <= 0.1) or not np.all(np.isfinite(uv)):
        return None
    v = uv[1] - uv[0]  # down
    n = float(np.linalg.norm(v))
    if n < 1e-6:
        return None
    down = v / n
    px_per_m = n / 0.5
    ys, xs = np.nonzero(silhouette > 0.5 * (255 if silhouette.dtype == np.uint8 else 1))
    if len(xs) == 0:
        return None
    rel = np.stack([xs, ys], axis=1) - uv[0]
    s = rel @ down
    t = rel @ np.array([-down[1], down[0]])
    near = (np.abs(t) < half_width_m * px_per_m) & (s < max_below_m * px_per_m)
    if not (near & (np.abs(s) < 2.0) & (np.abs(t) < 2.0)).any():
        return None  # the head centre is not on the silhouette
    i = np.flatnonzero(near)[np.argmax(s[near])]
    x, y = xs[i], ys[i]
    if not (1 <= x < camera.width - 1 and 1 <= y < camera.height - 1):
        return None
    bottom = uv[0] + (s[i] + 0.5) * down + t[i] * np.array([-down[1], down[0]])
    return height_on_head_plane(camera, bottom, head)


def upright_cluster(values: np.ndarray, width_m: float, fraction: float) -> np.ndarray:
    """``values`` up to the highest one with at least ``max(3, fraction * n)`` values within ``width_m``
    below it (itself included): the upright frames' cluster without the few frames above it (module
    docstring, *Many frames*); all of them when no value has that many."""
    v = np.sort(np.asarray(values, float))
    need = max(3, int(np.ceil(fraction * len(v))))
    count = np.arange(1, len(v) + 1) - np.searchsorted(v, v - width_m, side="left")
    dense = np.flatnonzero(count >= need)
    return v if len(dense) == 0 else v[: dense[-1] + 1]


def height_on_head_plane(camera, pixel: np.ndarray, head: np.ndarray) -> float | None:
    """Height (m) where the ray of ``pixel`` meets the vertical plane through ``head`` facing the camera, or None."""
    o, d = camera.rays(np.asarray(pixel, float)[None])
    o, d = o[0], d[0]
    normal = head - o
    normal[2] = 0.0
    denom = float(d @ normal)
    if abs(denom) < 1e-9:
        return None
    return float((o + d * (float(normal @ (head - o)) / denom))[2])


def frame_top_height(
    silhouettes: Sequence[np.ndarray | None], rig, head: np.ndarray, params: SizeParams | None = None
) -> float | None:
    """Median over the views of :func:`head_top_height` (m), keeping plausible tops; None without any."""
    p = params or SizeParams()
    tops = []
    for cam, sil in zip(rig, silhouettes):
        if sil is None:
            continue
        z = head_top_height(sil, cam, head, p)
        if z is not None and p.min_top_m <= z - head[2] <= p.max_top_m:
            tops.append(z)
    return float(np.median(tops)) if tops else None


@dataclass
class SizeEstimate:
    """The stature estimate and what it came from.

    height : stature, m (sole to top of head).
    source : ``"silhouette top"`` or ``"head centre"`` (no frame had a silhouette top); ``method`` in :meth:`as_dict`.
    n_frames : frames that gave a measurement.
    spread_m : interquartile range of the per-frame values, m.
    height_in_motion : the top of the head in motion (``motion_quantile`` of the per-frame values, no
        posture prior), m: a few centimetres under the stature (module docstring, *Many frames*).
    """

    height: float
    source: str
    n_frames: int
    spread_m: float
    height_in_motion: float | None = None

    def as_dict(self) -> dict:
        return {
            "height_m": self.height,
            "method": self.source,
            "n_frames": self.n_frames,
            "spread_m": self.spread_m,
            "height_in_motion_m": self.height_in_motion,
        }


@dataclass
class SizeEstimator:
    """Accumulates per-frame measurements and gives the stature and the body dimensions.

    Feed it frames with :meth:`add` (the cues of a frame and the cameras they are at);
    :meth:`estimate` is None until ``params.min_frames`` frames gave a measurement.
    """

    params: SizeParams = field(default_factory=SizeParams)
    tops: list = field(default_factory=list)
    head_heights: list = field(default_factory=list)
    bottoms: list = field(default_factory=list)

    def add(self, silhouettes: Sequence[np.ndarray | None], rig, head: np.ndarray | None) -> None:
        """One frame: per camera (H, W) silhouette (None: no frame), the cameras, the (3,) head centre or None."""
        if head is None:
            return
        head = np.asarray(head, float)
        if not np.all(np.isfinite(head)):
            return
        self.head_heights.append(float(head[2]))
        top = frame_top_height(silhouettes, rig, head, self.params)
        if top is not None:
            self.tops.append(top)
        found = [foot_bottom_height(sil, cam, head) for cam, sil in zip(rig, silhouettes) if sil is not None]
        bottoms = [b for b in found if b is not None]
        if bottoms:
            self.bottoms.append(float(np.median(bottoms)))

    def floor_estimate(self) -> float | None:
        """Median height (m) of the silhouettes' lowest points over the frames (module docstring, *Floor*), or None."""
        if len(self.bottoms) < self.params.min_frames:
            return None
        return float(np.median(self.bottoms))

    def add_cues(self, cues, rig) -> None:
        """One frame's :class:`~ambicap.cues.FrameCues` (its silhouettes and best hypothesis's head)."""
        best = cues.best
        self.add(cues.silhouettes, rig, None if best is None else best.head)

    def estimate(self) -> SizeEstimate | None:
        """The stature from the frames so far, or None (too few frames, or implausible)."""
        p = self.params
        if len(self.tops) >= p.min_frames:
            values, source = np.asarray(self.tops), "silhouette top"
        elif len(self.head_heights) >= p.min_frames:
            values, source = np.asarray(self.head_heights) / HEAD_CENTRE_RATIO, "head centre"
        else:
            return None
        h = float(np.quantile(upright_cluster(values, p.cluster_m, p.cluster_fraction), p.quantile)) / p.posture_prior
        if not p.height_range[0] <= h <= p.height_range[1]:
            return None
        q1, q3 = np.quantile(values, [0.25, 0.75])
        in_motion = float(np.quantile(values, p.motion_quantile))
        return SizeEstimate(h, source, len(values), float(q3 - q1), in_motion)

    def dimensions(self, template: BodyDimensions = DEFAULT_DIMENSIONS) -> BodyDimensions | None:
        """``template`` scaled to the estimated stature, or None without an estimate."""
        est = self.estimate()
        return None if est is None else template.scaled(est.height)

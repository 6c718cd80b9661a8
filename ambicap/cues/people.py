"""Which of the people in view is the tracked one (``CueConfig.person``), and the region of each camera they fill.

The cue front end and MediaPipe Pose follow one person; with several in the room they follow whoever
is most salient in each view (on Pose2Sim's two-person demo: a participant close to two of the
cameras, not the subject on the platform at the centre). Before tracking starts, the people seen
in a synchronised frame are found and one is chosen:

1. **Candidates** (:func:`find_candidates`): a grid of floor points (``GRID_M`` apart over the room
   box); at each, a vertical column (``COLUMN_Z`` heights, m) is projected into every camera and
   the camera *agrees* when at least ``COVER`` of its heights fall on that camera's foreground
   (the background subtraction's, dilated by ``DILATE_M`` to close the gap between the legs).
   Floor points that two or more cameras agree on (all cameras of a one- or two-camera rig)
   form connected regions of the floor, one per person (a visual hull cut at the floor), whose floor
   point is the centre of the largest disc inside the region. With two
   cameras, two people also give two *ghosts* (a region on one camera's ray through person A and the
   other's through person B); a ghost is behind both people it is made of, so in no camera does the
   foreground end at its feet: a candidate must have *floor contact* in one camera at least (the
   lowest foreground pixel under the column within ``CONTACT_M`` of where its feet project).
2. **Choice** (:func:`choose`): ``person="auto"``: the candidate the most cameras agree on, then the
   one nearest the centroid of the cameras' common view on the floor (:func:`common_view_centre`);
   ``person=(x, y)``: the candidate nearest that floor point (world, m); none within ``NEAR_M``: the
   point itself (a person burned into a background learned from the clip may show in parts only).
3. **Regions** (:class:`PersonRegions`): per camera the bounding box (working-size pixels) of a
   cylinder of radius ``REGION_RADIUS_M`` and height ``REGION_HEIGHT_M`` standing at the choice.
   The front end (:meth:`ambicap.cues.CueExtractor.set_initial_regions`) keeps the silhouette pixels
   outside the box out of the first frames' silhouettes (until the body is tracked), and hands the
   detector its image with everything outside the box greyed (the frame keeps its size, so a video-mode
   detector's own tracking of its region is undisturbed); once the body is tracked, the box follows the
   projection of the tracked body with ``FOLLOW_MARGIN_M`` around it.

With nobody else in view (one candidate, and no camera with more than ``OUTSIDE_M2`` of foreground outside
the chosen region) or nobody found, no region is set: one person in view changes nothing.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from ambicap.cameras import CameraRig

__all__ = [
    "Candidate",
    "PersonChoice",
    "PersonRegions",
    "check_person",
    "choose",
    "choose_person",
    "common_view_centre",
    "find_candidates",
    "parse_person",
]

log = logging.getLogger(__name__)

GRID_M = 0.05  # floor grid step, m
COLUMN_Z = np.linspace(0.35, 1.45, 12)  # heights of the column (m): above a platform, under the shortest head
COVER = 0.8  # fraction of the column's heights on the foreground for a camera to agree
DILATE_M = 0.10  # foreground dilation before the test (closes the gap between the legs), m
CONTACT_M = 0.35  # the foreground must end within this of the feet's projection (floor contact), m
MIN_AREA_M2 = 0.02  # smallest floor region of a candidate, m^2
REGION_RADIUS_M = 0.55  # half width of the region around the chosen person, m
REGION_HEIGHT_M = 2.2  # height of the region, m
FOLLOW_MARGIN_M = 0.3  # margin around the tracked body's projection, m
NEAR_M = 1.0  # with a floor point asked for: no candidate within this (m), the region stands at the point itself
OUTSIDE_M2 = 0.1  # foreground outside the chosen person's region that makes someone else in view, m^2


def parse_person(value) -> tuple[float, float] | None:
    """``CueConfig.person`` as a floor point: None for ``"auto"``, else (x, y) in m.

    Accepts ``"auto"``, ``"X,Y"`` or a pair of numbers; anything else is a ValueError naming the value.
    """
    if isinstance(value, str):
        text = value.strip()
        if text == "auto":
            return None
        parts = text.split(",")
    else:
        parts = list(value) if isinstance(value, (tuple, list)) else [value]
    try:
        if len(parts) != 2:
            raise ValueError
        x, y = (float(p) for p in parts)
    except (TypeError, ValueError):
        raise ValueError(f"person must be 'auto' or a floor point X,Y in metres, not {value!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"person must be 'auto' or a floor point X,Y in metres, not {value!r}")
    return (x, y)


def check_person(value) -> None:
    """Raise ValueError unless ``value`` is a valid ``CueConfig.person``."""
    parse_person(value)


@dataclass
class Candidate:
    """A person found on the floor.

    floor : (2,) floor point (world x, y, m).
    cameras : names of the cameras that agree (their foreground covers the column).
    contact : names of the cameras in which the foreground ends at the feet.
    area_m2 : floor area of the candidate's region, m^2.
    centre_m : distance to the centroid of the cameras' common view, m (NaN: none).
    boxes : per camera (rig order) (x0, y0, x1, y1) pixels of the region, or None (out of view).
    """

    floor: np.ndarray
    cameras: tuple
    contact: tuple
    area_m2: float
    centre_m: float = float("nan")
    boxes: list = field(default_factory=list)

    def as_dict(self) -> dict:
        """JSON-ready (run.json ``person``)."""
        return {
            "floor_m": [round(float(v), 3) for v in self.floor],
            "cameras": list(self.cameras),
            "contact": list(self.contact),
            "area_m2": round(float(self.area_m2), 3),
            "centre_m": None if not math.isfinite(self.centre_m) else round(float(self.centre_m), 3),
        }

    def describe(self) -> str:
        x, y = self.floor
        d = "" if not math.isfinite(self.centre_m) else f", {self.centre_m:.2f} m from the centre of the common view"
        return f"floor ({x:.2f}, {y:.2f}) m, seen by {len(self.cameras)} camera(s) ({','.join(self.cameras)}){d}"


def _project(cam, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) pixels and (N,) depths of world points (N, 3) in camera ``cam``."""
    Xc = X @ cam.R.T + cam.t
    uv = cam.project(X)
    return np.asarray(uv, float).reshape(-1, 2), Xc[:, 2]


def _floor_grid(rig: CameraRig, lo, hi, step: float) -> np.ndarray:
    xs = np.arange(lo[0], hi[0] + 1e-9, step)
    ys = np.arange(lo[1], hi[1] + 1e-9, step)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    return np.stack([gx, gy], -1)  # (nx, ny, 2)


def _room_box(rig: CameraRig) -> tuple[tuple, tuple]:
    C = rig.centers
    X = rig.convergence_point()
    pts = C if X is None else np.vstack([C, X[None] - 2.5, X[None] + 2.5])
    return (pts[:, 0].min() - 0.5, pts[:, 1].min() - 0.5), (pts[:, 0].max() + 0.5, pts[:, 1].max() + 0.5)


def _inside(cam, uv: np.ndarray, depth: np.ndarray) -> np.ndarray:
    w, h = cam.size
    return (depth > 0.2) & (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)


def common_view_centre(rig: CameraRig, step: float = 0.1) -> np.ndarray | None:
    """Centroid (2,) m of the floor points whose column (0 to 1.7 m) every camera sees whole; None: none."""
    lo, hi = _room_box(rig)
    g = _floor_grid(rig, lo, hi, step).reshape(-1, 2)
    ok = np.ones(len(g), bool)
    for z in (0.0, 1.7):
        X = np.column_stack([g, np.full(len(g), z)])
        for cam in rig:
            uv, d = _project(cam, X)
            ok &= _inside(cam, uv, d)
    return g[ok].mean(0) if ok.any() else None


def region_boxes(rig: CameraRig, floor, radius: float = REGION_RADIUS_M, height: float = REGION_HEIGHT_M) -> list:
    """Per camera the (x0, y0, x1, y1) pixel box (clipped to the image) of a cylinder standing at ``floor``, or None."""
    a = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    ring = np.column_stack([floor[0] + radius * np.cos(a), floor[1] + radius * np.sin(a)])
    X = np.vstack([np.column_stack([ring, np.full(len(a), z)]) for z in (0.0, height)])
    boxes: list = []
    for cam in rig:
        uv, d = _project(cam, X)
        if (d <= 0.2).any():
            boxes.append(None)
            continue
        w, h = cam.size
        x0, y0 = np.floor(uv.min(0)).astype(int)
        x1, y1 = np.ceil(uv.max(0)).astype(int)
        x0, y0, x1, y1 = max(0, x0), max(0, y0), min(w, x1), min(h, y1)
        boxes.append(None if x1 <= x0 or y1 <= y0 else (int(x0), int(y0), int(x1), int(y1)))
    return boxes


def find_candidates(rig: CameraRig, foregrounds: list, step: float = GRID_M) -> list[Candidate]:
    """The people on the floor seen in one synchronised frame (see the module docstring).

    Parameters
    ----------
    rig : the cameras of the foregrounds (working size).
    foregrounds : per camera (rig order) the (H, W) foreground (non-zero: foreground), or None.
    step : floor grid step, m.

    Returns
    -------
    list of :class:`Candidate`, in no particular order (``centre_m`` and ``boxes`` unset).
    """
    lo, hi = _room_box(rig)
    grid = _floor_grid(rig, lo, hi, step)
    shape = grid.shape[:2]
    g = grid.reshape(-1, 2)
    n = len(g)
    nz = len(COLUMN_Z)
    ref = rig.convergence_point()
    depth_ref = [3.0 if ref is None else float(np.linalg.norm(cam.center - ref)) for cam in rig]
    agree = np.zeros((len(rig), n), bool)
    usable = [c for c, f in enumerate(foregrounds) if f is not None]
    for c in usable:
        cam = rig[c]
        f = np.asarray(foregrounds[c]) > 0
        k = max(3, int(round(2 * DILATE_M * cam.K[0, 0] / max(depth_ref[c], 0.5))) | 1)
        fd = cv2.dilate(f.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))) > 0
        X = np.column_stack([np.repeat(g, nz, 0), np.tile(COLUMN_Z, n)])
        uv, d = _project(cam, X)
        ins = _inside(cam, uv, d)
        on = np.zeros(len(X), bool)
        ui = uv[ins].astype(int)
        on[ins] = fd[ui[:, 1], ui[:, 0]]
        agree[c] = on.reshape(n, nz).mean(1) >= COVER
    need = min(2, len(usable))
    if need == 0:
        return []
    occupied = (agree.sum(0) >= need).reshape(shape).astype(np.uint8)
    n_lab, lab = cv2.connectedComponents(occupied, connectivity=8)
    out: list[Candidate] = []
    for k in range(1, n_lab):
        cells = np.flatnonzero(lab.reshape(-1) == k)
        area = len(cells) * step * step
        if area < MIN_AREA_M2:
            continue
        # The region reaches behind the person along each camera's rays (a column farther away projects
        # inside their silhouette): the feet are where the foreground ends, the cell whose feet project
        # nearest the lowest foreground pixels (each camera's miss capped at CONTACT_M: an occluded view)
        err = np.array([[min(_contact_error(rig[c], foregrounds[c], g[i]), CONTACT_M) for c in usable] for i in cells])
        total = err.sum(1)
        floor = g[cells[total <= total.min() + 0.1]].mean(0)  # the cells within 0.1 m of the best: ties
        cams = tuple(rig[c].name for c in usable if agree[c, cells].mean() >= 0.5)
        contact = tuple(rig[c].name for c in usable if _contact_error(rig[c], foregrounds[c], floor) < CONTACT_M)
        if not contact:
            continue  # a ghost of two people behind each of them (see the module docstring)
        out.append(Candidate(floor, cams, contact, area))
    return out


def _contact_error(cam, foreground: np.ndarray, floor: np.ndarray) -> float:
    """How far (m, vertically at that depth) camera ``cam``'s foreground ends (its lowest pixel under the column)
    from the feet's projection at ``floor``; inf where the column is out of view or has no foreground."""
    f = np.asarray(foreground) > 0
    X = np.array([[floor[0], floor[1], 0.0], [floor[0], floor[1], 1.0]])
    uv, d = _project(cam, X)
    if (d <= 0.2).any():
        return float("inf")
    feet, mid = uv
    px_m = abs(mid[1] - feet[1])  # pixels per metre at that depth, vertically
    half = max(1, int(0.15 * px_m))
    x = int(round(feet[0]))
    x0, x1 = max(0, x - half), min(f.shape[1], x + half + 1)
    y_top = int(max(0, mid[1]))
    if x1 <= x0 or y_top >= f.shape[0] or px_m <= 0:
        return float("inf")
    rows = np.flatnonzero(f[y_top:, x0:x1].any(1))
    if not len(rows):
        return float("inf")
    lowest = y_top + rows[-1]
    if lowest >= f.shape[0] - 1 and feet[1] >= f.shape[0] - 1:
        return 0.0  # the feet below the image: the foreground reaches its edge
    return float(abs(lowest - feet[1]) / px_m)


@dataclass
class PersonChoice:
    """The person chosen before tracking, and the others.

    chosen : the :class:`Candidate` tracked, or None (nobody found).
    alternatives : the other candidates, best first.
    how : "auto" or the floor point asked for ("X,Y").
    centre : (2,) centroid of the cameras' common view (m), or None.
    """

    chosen: Candidate | None
    alternatives: list
    how: str
    centre: np.ndarray | None = None
    outside: tuple = ()

    @property
    def boxes(self) -> list | None:
        """Per camera the chosen person's region, or None where no region is needed: nobody else in view (no
        other candidate, and no camera with more than ``OUTSIDE_M2`` of foreground outside the region)."""
        alone = not self.alternatives and not self.outside
        return None if self.chosen is None or alone else self.chosen.boxes

    def as_dict(self) -> dict:
        """JSON-ready (run.json ``person``)."""
        return {
            "how": self.how,
            "chosen": None if self.chosen is None else self.chosen.as_dict(),
            "alternatives": [a.as_dict() for a in self.alternatives],
            "common_view_centre_m": None if self.centre is None else [round(float(v), 3) for v in self.centre],
            "foreground_outside": list(self.outside),
            "regions": self.boxes is not None,
        }

    def log(self) -> None:
        """One INFO line for the choice, one per alternative."""
        if self.chosen is None:
            log.info("person (%s): nobody found on the floor before tracking; no region", self.how)
            return
        alone = " (the only one in view: no region)" if self.boxes is None else ""
        log.info("person (%s): tracking the person at %s%s", self.how, self.chosen.describe(), alone)
        for a in self.alternatives:
            log.info("person: not tracked: %s", a.describe())
        if self.outside:
            log.info("person: foreground outside the tracked person's region in %s: left out", ",".join(self.outside))


def choose(candidates: list[Candidate], person, centre: np.ndarray | None) -> PersonChoice:
    """The tracked person among ``candidates`` (``person``: ``CueConfig.person``; see the module docstring)."""
    point = parse_person(person)
    for cand in candidates:
        cand.centre_m = float("nan") if centre is None else float(np.linalg.norm(cand.floor - centre))
    if point is None:
        how = "auto"

        def key(cand):
            d = cand.centre_m if math.isfinite(cand.centre_m) else 0.0
            return (-len(cand.cameras), d)
    else:
        how = f"{point[0]:g},{point[1]:g}"
        p = np.asarray(point, float)

        def key(cand):
            return (float(np.linalg.norm(cand.floor - p)),)

    ranked = sorted(candidates, key=key)
    if point is not None and (not ranked or key(ranked[0])[0] > NEAR_M):
        # nobody found near it (a person burned into a background learned from the clip shows in parts
        # only): the region stands at the point asked for
        at = Candidate(np.asarray(point, float), (), (), 0.0)
        at.centre_m = float("nan") if centre is None else float(np.linalg.norm(at.floor - centre))
        ranked.insert(0, at)
    if not ranked:
        return PersonChoice(None, [], how, centre)
    return PersonChoice(ranked[0], ranked[1:], how, centre)


def choose_person(rig: CameraRig, foregrounds: list, person="auto") -> PersonChoice:
    """Find the people in one synchronised frame's foregrounds and choose the tracked one, with its regions.

    ``rig``: the working-size cameras of ``foregrounds`` (per camera (H, W), non-zero foreground, or None).
    """
    choice = choose(find_candidates(rig, foregrounds), person, common_view_centre(rig))
    for cand in [choice.chosen, *choice.alternatives]:
        if cand is not None:
            cand.boxes = region_boxes(rig, cand.floor)
    if choice.chosen is not None:
        choice.outside = _foreground_outside(rig, foregrounds, choice.chosen)
    return choice


def _foreground_outside(rig: CameraRig, foregrounds: list, chosen: Candidate) -> tuple:
    """Names of the cameras with more than ``OUTSIDE_M2`` of foreground outside ``chosen``'s region (someone
    the candidates missed: a person burned into a background learned from the clip shows in parts only)."""
    out = []
    for c, (f, box) in enumerate(zip(foregrounds, chosen.boxes)):
        if f is None or box is None:
            continue
        cam = rig[c]
        depth = float(np.linalg.norm(cam.center - np.array([*chosen.floor, 1.0])))
        m2px = cam.K[0, 0] / max(depth, 0.5)
        x0, y0, x1, y1 = box
        n = int(np.count_nonzero(f)) - int(np.count_nonzero(f[y0:y1, x0:x1]))
        if n > OUTSIDE_M2 * m2px * m2px:
            out.append(cam.name)
    return tuple(out)


class PersonRegions:
    """Per camera the region of the tracked person (working-size pixel boxes), as the cue front end uses it.

    ``boxes``: per camera (rig order) (x0, y0, x1, y1) or None (no region in that camera).
    Until :meth:`follow` receives the tracked body's projection, :attr:`initial` is true: the
    silhouettes are restricted to the regions (:meth:`gate`).
    """

    def __init__(self, boxes: list):
        self.boxes = [None if b is None else tuple(int(v) for v in b) for b in boxes]
        self.initial = True

    def gate(self, c: int, silhouette: np.ndarray) -> np.ndarray:
        """Camera ``c``'s silhouette (or any (H, W) map) with what lies outside its region set to 0 (initial only)."""
        box = self.boxes[c] if c < len(self.boxes) else None
        if not self.initial or box is None or silhouette is None:
            return silhouette
        x0, y0, x1, y1 = box
        out = np.zeros_like(silhouette)
        out[y0:y1, x0:x1] = silhouette[y0:y1, x0:x1]
        return out

    def detector_image(self, c: int, image: np.ndarray) -> np.ndarray:
        """Camera ``c``'s detector input with everything outside its region grey (same size)."""
        box = self.boxes[c] if c < len(self.boxes) else None
        if box is None:
            return image
        x0, y0, x1, y1 = box
        out = np.full_like(image, 128)
        out[y0:y1, x0:x1] = image[y0:y1, x0:x1]
        return out

    def follow(self, body_masks: list | None, m2px) -> None:
        """Move each camera's region onto the tracked body's projection (``CueFeedback.body_masks``).

        ``m2px``: per camera pixels per metre at the subject distance (for ``FOLLOW_MARGIN_M``).
        None or an empty projection keeps the region as it is.
        """
        if body_masks is None:
            return
        for c, m in enumerate(body_masks):
            if m is None or c >= len(self.boxes):
                continue
            ys, xs = np.nonzero(m)
            if not len(xs):
                continue
            pad = int(round(FOLLOW_MARGIN_M * float(m2px[c])))
            h, w = m.shape[:2]
            self.boxes[c] = (
                max(0, int(xs.min()) - pad),
                max(0, int(ys.min()) - pad),
                min(w, int(xs.max()) + 1 + pad),
                min(h, int(ys.max()) + 1 + pad),
            )
            self.initial = False

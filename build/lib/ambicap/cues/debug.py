"""Debug drawing of the cue front end (used by ``ambicap cues``, :func:`ambicap.app.run_cues`).

:func:`draw_overlay` draws, over the working image:

* the silhouette
  outline (green), 2D skin blobs (yellow boxes; large torso blobs magenta, their
  parts cyan) and the projected 3D blobs of the best hypothesis, labelled
  H / L / R (head, left, right hand; "Ha" when the head comes from the
  silhouette apex, :mod:`ambicap.cues.apex`), the silhouette apex (magenta
  triangle) with an arrow along the image direction of world up;
"""

from __future__ import annotations

import logging

import cv2
import numpy as np

from .extractor import FrameCues

__all__ = ["draw_overlay", "hypothesis_row", "HYPOTHESIS_COLUMNS"]

log = logging.getLogger(__name__)

_COL = {"head": (0, 0, 255), "l_hand": (0, 140, 255), "r_hand": (255, 200, 0)}
_TAG = {"head": "H", "l_hand": "L", "r_hand": "R"}


def draw_overlay(image: np.ndarray, cues: FrameCues, c: int, rig, max_hyp: int = 1) -> np.ndarray:
    """Overlay of camera ``c`` for one frame (see module docstring); (H, W, 3) uint8."""
    out = image.copy()
    sil = cues.silhouettes[c]
    if sil is not None:
        cnts, _ = cv2.findContours((sil > 0.5).astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        cv2.drawContours(out, cnts, -1, (0, 255, 0), 1)
    for b in cues.blobs_2d[c]:
        x, y, w, h = b.bbox
        col = {"large": (255, 0, 255), "part": (255, 255, 0)}.get(b.kind, (0, 255, 255))
        cv2.rectangle(out, (x, y), (x + w - 1, y + h - 1), col, 1)
        cv2.circle(out, (int(round(b.center[0])), int(round(b.center[1]))), 2, col, -1)
    ap = cues.apex_2d[c] if c < len(cues.apex_2d) else None
    if ap is not None:
        p0 = tuple(int(v) for v in ap.point.round())
        cv2.drawMarker(out, p0, (255, 0, 255), cv2.MARKER_TRIANGLE_UP, 10, 1)
        a0 = ap.centroid
        a1 = a0 + ap.up * 0.3 * ap.px_per_m
        cv2.arrowedLine(
            out, tuple(int(v) for v in a0.round()), tuple(int(v) for v in a1.round()), (255, 0, 255), 1, tipLength=0.25
        )
    cam = rig[c]
    for b in cues.blobs_3d:
        uv, z = cam.project(b.position[None], return_depth=True)
        if z[0] > 0 and np.all(np.abs(uv) < 1e5):
            cv2.drawMarker(out, tuple(int(v) for v in uv[0].round()), (200, 200, 200), cv2.MARKER_TILTED_CROSS, 8, 1)
    for rank, hyp in enumerate(cues.hypotheses[:max_hyp]):
        for part in ("head", "l_hand", "r_hand"):
            x = getattr(hyp, part)
            if x is None:
                continue
            uv, z = cam.project(np.asarray(x)[None], return_depth=True)
            if z[0] <= 0 or not np.all(np.abs(uv) < 1e5):
                continue
            p = tuple(int(v) for v in uv[0].round())
            cv2.circle(out, p, 6 if rank == 0 else 4, _COL[part], 2 if rank == 0 else 1)
            tag = _TAG[part] + ("a" if part == "head" and getattr(hyp, "head_source", None) == "apex" else "")
            cv2.putText(out, tag, (p[0] + 7, p[1] - 4), cv2.FONT_HERSHEY_SIMPLEX, 0.45, _COL[part], 1, cv2.LINE_AA)
    cv2.putText(
        out,
        f"{cam.name}  {cues.timings.get('total', 0):.1f} ms",
        (5, 15),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.45,
        (255, 255, 255),
        1,
        cv2.LINE_AA,
    )
    return out


#: Columns of ``hypotheses.csv`` (m, world; empty where a part is missing).
HYPOTHESIS_COLUMNS = (
    ["frame", "rank", "score"] + [f"{p}_{a}" for p in ("head", "l_hand", "r_hand") for a in "xyz"] + ["head_source"]
)


def hypothesis_row(frame: int, rank: int, hyp) -> list:
    """One ``hypotheses.csv`` row of a labelled hypothesis."""
    row = [frame, rank, f"{hyp.score:.3f}"]
    for x in (hyp.head, hyp.l_hand, hyp.r_hand):
        row += ["", "", ""] if x is None else [f"{v:.4f}" for v in x]
    return row + [getattr(hyp, "head_source", "") or ""]

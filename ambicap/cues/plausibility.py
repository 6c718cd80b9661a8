"""Body plausibility of 3D head/hand candidates: on the silhouette of every camera that should see it.

Maths
-----
A skin blob triangulated from two cameras may be a skin-coloured object of
the room (a lamp, a picture) or a wrong pairing of two views. A part of the
body projects onto the person's silhouette in *every* camera whose image it
falls in, including the cameras where its skin is hidden (a hand behind the
torso is still inside the torso's silhouette). Fontmarty et al. (ICIP 2008,
3.1) treat head and hands as extremities of the silhouettes; this is the
weakest form of that constraint, and it is cheap: for a candidate ``X`` and
each camera ``c`` with a foreground mask, the pixel ``u_c = pi_c(X)`` must have
a foreground pixel within ``tol_m * f_c / z_c`` pixels (``z_c`` the depth of
``X`` in camera ``c``; at least ``min_px``), else the camera counts against
the candidate. A candidate that projects outside an image (or behind a
camera) is not judged by that camera.

The count is a penalty of the labelling (``LabelParams.w_off_silhouette`` per
camera), not a rejection: a camera's silhouette can lose a part of the
person on hard footage (a head against a door of its colour). On our and the
independent renderer's scenes the true head and hands were never off our
silhouettes (60 frames, every camera of ``dance`` and ``pointing3``), so the
check only removes wrong candidates there; yet end to end it costs on
``dance``: it changes which blobs start the hand tracks and so their left/right labels,
a coin toss until a facing cue decides (:mod:`ambicap.cues.facing`). It is
kept on: with the four cameras of the real sequence it is what keeps the head
on the person (``tests/test_cues.py``, real frames); see ``docs/decisions/cues.md``.

Only the compact candidates (``kind`` "blob" or "part") are checked; torso
blobs and the silhouette apex (checked by
:func:`ambicap.cues.apex.triangulate_apex`) pass.

The tolerance (default 0.06 m, about a hand's half-length) absorbs the
triangulation error, the surface offset of the blob centre and a slightly
eroded silhouette.
"""

from __future__ import annotations

import numpy as np

from ambicap.cameras import CameraRig

from .blobs import Blob3D

__all__ = ["off_silhouettes", "on_silhouettes"]


def on_silhouettes(
    rig: CameraRig, blobs: list[Blob3D], foregrounds: list, tol_m: float = 0.06, min_px: int = 2
) -> list[bool]:
    """Per 3D blob, whether it lies on the silhouette of every camera it projects into."""
    return [n == 0 for n in off_silhouettes(rig, blobs, foregrounds, tol_m, min_px)]


def off_silhouettes(
    rig: CameraRig, blobs: list[Blob3D], foregrounds: list, tol_m: float = 0.06, min_px: int = 2
) -> list[int]:
    """Per 3D blob, the number of cameras it projects into whose silhouette it misses.

    Parameters
    ----------
    rig : working-size rig (its cameras match the masks).
    blobs : the frame's 3D blobs (world, m).
    foregrounds : per camera (H, W) uint8 0/255 (or bool) silhouette mask, or None (no frame: not judged).
    tol_m : distance (m) within which a foreground pixel must lie, turned into pixels per camera.
    min_px : smallest window half-size, pixels.

    Returns
    -------
    list of int, one per blob (0 for blobs of kind "large" and "apex").
    """
    off = [0] * len(blobs)
    idx = [k for k, b in enumerate(blobs) if b.kind in ("blob", "part")]
    if not idx:
        return off
    X = np.array([blobs[k].position for k in idx], float)  # (N, 3)
    for c, cam in enumerate(rig):
        fg = foregrounds[c]
        if fg is None:
            continue
        uv, z = cam.project(X, return_depth=True)
        h, w = fg.shape[:2]
        fx = float(cam.K[0, 0])
        for n, k in enumerate(idx):
            if not z[n] > 0.05 or not np.all(np.isfinite(uv[n])):
                continue
            u, v = int(round(uv[n, 0])), int(round(uv[n, 1]))
            if not (0 <= u < w and 0 <= v < h):
                continue
            r = max(min_px, int(round(tol_m * fx / z[n])))
            if not fg[max(0, v - r) : v + r + 1, max(0, u - r) : u + r + 1].any():
                off[k] += 1
    return off

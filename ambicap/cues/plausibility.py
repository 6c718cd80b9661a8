"""Body plausibility of 3D head/hand candidates: on the silhouette in every camera that sees it.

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
``X`` in camera ``c``; at least ``min_px``), else the candidate is dropped. A
candidate that projects outside an image (or behind a camera) is not judged
by that camera. Only the compact candidates (``kind`` "blob" or "part") are
checked; torso blobs and the silhouette apex (checked by
:func:`ambicap.cues.apex.triangulate_apex`) pass.

The tolerance (default 0.06 m, about a hand's half-length) absorbs the
triangulation error, the surface offset of the blob centre and a slightly
eroded silhouette.
"""

from __future__ import annotations

import numpy as np

from ambicap.cameras import CameraRig

from .blobs import Blob3D

__all__ = ["on_silhouettes"]


def on_silhouettes(
    rig: CameraRig, blobs: list[Blob3D], foregrounds: list, tol_m: float = 0.06, min_px: int = 2
) -> list[bool]:
    """Per 3D blob, whether it lies on the silhouette of every camera it projects into.

    Parameters
    ----------
    rig : working-size rig (its cameras match the masks).
    blobs : the frame's 3D blobs (world, m).
    foregrounds : per camera (H, W) uint8 0/255 (or bool) silhouette mask, or None (no frame: not judged).
    tol_m : distance (m) within which a foreground pixel must lie, turned into pixels per camera.
    min_px : smallest window half-size, pixels.

    Returns
    -------
    list of bool, one per blob (True for blobs of kind "large" and "apex").
    """
    keep = [True] * len(blobs)
    idx = [k for k, b in enumerate(blobs) if b.kind in ("blob", "part")]
    if not idx:
        return keep
    X = np.array([blobs[k].position for k in idx], float)  # (N, 3)
    for c, cam in enumerate(rig):
        fg = foregrounds[c]
        if fg is None:
            continue
        uv, z = cam.project(X, return_depth=True)
        h, w = fg.shape[:2]
        fx = float(cam.K[0, 0])
        for n, k in enumerate(idx):
            if not keep[k] or not z[n] > 0.05 or not np.all(np.isfinite(uv[n])):
                continue
            u, v = int(round(uv[n, 0])), int(round(uv[n, 1]))
            if not (0 <= u < w and 0 <= v < h):
                continue
            r = max(min_px, int(round(tol_m * fx / z[n])))
            if not fg[max(0, v - r) : v + r + 1, max(0, u - r) : u + r + 1].any():
                keep[k] = False
    return keep

"""The empty room seen by one camera: ray cast, textured and shaded once.

Maths
-----
Every pixel ray is intersected with the room box, its boxes and its spheres
(:func:`ambicap.synth._kernels.cast_room`). Textures are procedural functions
of the world hit point (floor planks or tiles, wall noise and a skirting
board) or of the hit point in the box's own frame (wood grain, poster
patterns), built on the lattice value noise of
:func:`ambicap.synth.appearance.hash_noise`, so no texture images are stored.
The albedo is Lambert shaded with an ambient term and no headlight term
(:func:`ambicap.synth.appearance.lambert`). The background image, its depth
map and the world hit points are kept so that the subject can be composited
over the room by depth (furniture nearer than the subject hides it) and a
soft contact shadow can be laid on the floor pixels.
"""

from __future__ import annotations

import numpy as np

from ._kernels import cast_room
from .appearance import hash_noise, lambert
from .room import Room

__all__ = ["render_background"]


def _room_arrays(room: Room):
    nb = len(room.boxes)
    box_rot = np.array([b.rotation() for b in room.boxes]).reshape(nb, 3, 3)
    box_c = np.array([b.centre for b in room.boxes], float).reshape(nb, 3)
    box_h = np.array([b.half for b in room.boxes], float).reshape(nb, 3)
    ns = len(room.spheres)
    sph_c = np.array([s.centre for s in room.spheres], float).reshape(ns, 3)
    sph_r = np.array([s.radius for s in room.spheres], float).reshape(ns)
    return box_rot, box_c, box_h, sph_c, sph_r


def _poster(u, v, seed, base):
    """A procedural poster pattern at face coordinates (u, v) in [0, 1]^2."""
    rng = np.random.default_rng(seed)
    kind = rng.integers(3)
    cols = rng.uniform(20, 240, (6, 3))
    out = np.empty(u.shape + (3,))
    out[:] = np.asarray(base)
    if kind == 0:  # horizontal bands
        out[:] = cols[(np.floor(v * rng.integers(3, 7)) % 6).astype(int)]
    elif kind == 1:  # discs on a plain ground
        for k in range(4):
            cu, cv, r = rng.uniform(0.2, 0.8), rng.uniform(0.2, 0.8), rng.uniform(0.08, 0.25)
            out[(u - cu) ** 2 + (v - cv) ** 2 < r * r] = cols[k + 1]
    else:  # blocks
        gu, gv = rng.integers(2, 5), rng.integers(2, 5)
        out[:] = cols[((np.floor(u * gu) * 7 + np.floor(v * gv) * 3) % 6).astype(int)]
    frame = (u < 0.04) | (u > 0.96) | (v < 0.04) | (v > 0.96)
    out[frame] = (240, 240, 240)
    return out


def render_background(room: Room, camera, dirs: np.ndarray, light, ambient: float = 0.45) -> dict:
    """Ray cast and shade the empty room for one camera.

    Parameters
    ----------
    room : the room.
    camera : :class:`ambicap.cameras.Camera` (its centre is used).
    dirs : (H, W, 3) unit world ray directions of its pixels.
    light : (3,) unit direction towards the light.
    ambient : ambient shading term.

    Returns
    -------
    dict with ``colour`` (H, W, 3) float32 BGR 0-255 (unclipped), ``depth``
    (H, W) float32 m, ``obj`` (H, W) int32, ``face`` (H, W) int8 and ``pos``
    (H, W, 3) float32 world hit points.
    """
    H, W = dirs.shape[:2]
    depth = np.empty((H, W), np.float32)
    obj = np.empty((H, W), np.int32)
    face = np.empty((H, W), np.int8)
    pos = np.empty((H, W, 3), np.float32)
    normal = np.empty((H, W, 3), np.float32)
    box_rot, box_c, box_h, sph_c, sph_r = _room_arrays(room)
    cast_room(
        np.asarray(camera.center, float),
        dirs,
        np.array(room.lo, float),
        np.array(room.hi, float),
        box_rot,
        box_c,
        box_h,
        sph_c,
        sph_r,
        depth,
        obj,
        face,
        pos,
        normal,
    )
    alb = np.zeros((H, W, 3))
    p = pos.astype(np.float64)
    sd = room.seed

    m = (obj == -1) & (face == 5)  # floor
    if m.any():
        x, y = p[m, 0], p[m, 1]
        base = np.asarray(room.floor_colour)
        if room.floor == "wood":
            plank = np.floor(y / 0.14)
            off = hash_noise(plank, 0, sd) * 2.0
            seg = np.floor((x + off) / 1.2)
            tone = 0.8 + 0.35 * hash_noise(plank, seg, sd + 1)
            grain = 0.93 + 0.07 * np.sin(x * 37 + 4 * np.sin(y * 80 + plank))
            seam = (np.abs((y / 0.14) - np.round(y / 0.14)) < 0.04) | (
                np.abs((x + off) / 1.2 - np.round((x + off) / 1.2)) < 0.005
            )
            alb[m] = base * (tone * grain * np.where(seam, 0.55, 1.0))[:, None]
        else:
            tx, ty = np.floor(x / 0.4), np.floor(y / 0.4)
            chk = (tx + ty) % 2 == 0
            tone = np.where(chk, 1.0, 0.8) * (0.92 + 0.12 * hash_noise(tx, ty, sd))
            grout = (np.abs(x / 0.4 - np.round(x / 0.4)) < 0.02) | (np.abs(y / 0.4 - np.round(y / 0.4)) < 0.02)
            alb[m] = np.where(grout[:, None], [180, 180, 180], base * tone[:, None])
    m = (obj == -1) & (face == 4)
    alb[m] = room.ceiling_colour
    for f in range(4):
        m = (obj == -1) & (face == f)
        if not m.any():
            continue
        along = p[m, 1] if f < 2 else p[m, 0]
        z = p[m, 2]
        n = 0.95 + 0.08 * hash_noise(np.floor(along / 0.02), np.floor(z / 0.02), sd + f)
        col = np.asarray(room.wall_colours[f]) * n[:, None]
        col[z < 0.09] = (60, 60, 70)  # skirting board
        alb[m] = col
    for b, box in enumerate(room.boxes):
        m = obj == b
        if not m.any():
            continue
        local = (p[m] - box.centre) @ box.rotation()
        base = np.asarray(box.colour, float)
        if box.texture == "wood":
            g = 0.88 + 0.1 * np.sin(local[:, 0] * 60 + 6 * np.sin(local[:, 2] * 13 + box.seed % 7))
            alb[m] = base * g[:, None]
        elif box.texture in ("poster", "skinposter"):
            u = 0.5 + 0.5 * local[:, 0] / box.half[0]
            v = 0.5 - 0.5 * local[:, 2] / box.half[2]
            if box.texture == "poster":
                alb[m] = _poster(u, v, box.seed, base)
            else:
                col = np.empty((m.sum(), 3))
                col[:] = (215, 225, 230)
                oval = ((u - 0.5) / 0.32) ** 2 + ((v - 0.45) / 0.38) ** 2 < 1
                col[oval] = base
                alb[m] = col
        else:
            n = 0.94 + 0.1 * hash_noise(np.floor(local[:, 0] / 0.02), np.floor(local[:, 2] / 0.02), b)
            alb[m] = base * n[:, None]
    for k, s in enumerate(room.spheres):
        alb[obj == len(room.boxes) + k] = s.colour
    m = obj >= -1
    colour = np.zeros((H, W, 3), np.float32)
    colour[m] = lambert(alb[m], normal[m].astype(np.float64), None, light, ambient=ambient, diffuse=1 - ambient, fill=0)
    return {"colour": colour, "depth": depth, "obj": obj, "face": face, "pos": pos}

"""Compiled ray-casting kernels of the synthetic renderer (numba).

Every pixel ray is ``X(t) = C + t d`` with ``|d| = 1`` (``C`` the camera
centre); all frame changes below are rigid, so ``t`` is the Euclidean distance
along the ray in every frame. The Python-level API (pixel rays, bounding
spheres and boxes, shading, compositing) is :mod:`ambicap.synth.render`; the
room's textures are :mod:`ambicap.synth.background`.

*Elliptic truncated cone.* In a segment's frame (rotation ``R``, origin
``O``: ``x_l = R^T (X - O)``) the lateral surface is

    (x / a)^2 + y^2 = r(z)^2,    r(z) = r0 + k z,    k = (r1 - r0) / L,
    0 <= z <= L,

with ``a`` the aspect ratio. Scaling x by ``1 / a`` makes the section a
circle; substituting the ray gives ``A t^2 + B t + C = 0`` with

    A = dx'^2 + dy'^2 - k^2 dz^2
    B = 2 (ox' dx' + oy' dy' - k r(oz) dz)
    C = ox'^2 + oy'^2 - r(oz)^2

(``'`` marks the scaled x). The smallest positive root whose z lies in
``[0, L]`` is the hit (this also rejects the mirrored nappe of the double
cone, where ``r(z) < 0``). The outward normal is the gradient of the implicit
function, ``(x' / a, y, -k r(z))``. Each end is closed by a half-ellipsoid cap
of semi-axes ``(a r, r, c r)`` (``c`` = ``cap_depth``; ``c = 0`` gives the
flat end disc of the tracker's model, ``c = 1`` a hemisphere that rounds the
joints); scaling z by ``1 / c`` turns it into a sphere intersection. See
Hanrahan, "Ray tracing algebraic surfaces" (SIGGRAPH 1983), and Shirley &
Marschner, *Fundamentals of Computer Graphics* (3rd ed., 2009), ch. 4.
Per-segment bounding-sphere tests (the geometric ray/sphere test, which
needs no square root) cull most ray/cone pairs before the quadratic is solved.

*Boxes* use the slab method (Kay & Kajiya, SIGGRAPH 1986) in each box's own
frame; the room is the inside of an axis-aligned box, whose exit point is the
wall, floor or ceiling seen. *Spheres* solve the reduced quadratic
``t^2 + 2 (q . d) t + |q|^2 - r^2 = 0`` with ``q = C - centre``.

The kernels are parallel over image rows (``prange``) and use ``fastmath``;
a hit is the nearest positive root beyond ``_EPS`` (m), which keeps a ray
from re-hitting the surface it starts on.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

__all__ = ["cast_cones", "cast_room"]

_EPS = 1e-7


@njit(cache=True, inline="always")
def _cap_hit(ox, oy, oz, dx, dy, dz, zc, r, c, side, a):
    """Nearest t of the ray with the cap at ``zc`` (x already scaled by 1/a); -1 if none.

    ``side`` is -1 for the proximal cap (kept where z <= zc), +1 distal.
    """
    if c <= 1e-9:
        if abs(dz) < 1e-12:
            return -1.0
        t = (zc - oz) / dz
        if t <= _EPS:
            return -1.0
        x = ox + t * dx
        y = oy + t * dy
        if x * x + y * y <= r * r:
            return t
        return -1.0
    # z scale that makes the half-ellipsoid (x'^2 + y^2 + ((z - zc) / c)^2 = r^2) a sphere of radius r.
    # (It was r / c, which made the caps c metres deep: only the segments' bounding spheres cut them,
    # drawing the head 2-3 cm and the hands and feet about 1 cm longer than their caps.)
    s = 1.0 / c
    qz = (oz - zc) * s
    ez = dz * s
    A = dx * dx + dy * dy + ez * ez
    B = 2.0 * (ox * dx + oy * dy + qz * ez)
    C = ox * ox + oy * oy + qz * qz - r * r
    disc = B * B - 4.0 * A * C
    if disc < 0.0:
        return -1.0
    sq = np.sqrt(disc)
    for t in ((-B - sq) / (2.0 * A), (-B + sq) / (2.0 * A)):
        if t > _EPS:
            z = oz + t * dz
            if (z - zc) * side >= 0.0:
                return t
    return -1.0


@njit(cache=True, parallel=True, fastmath=True)
def cast_cones(
    cam_c, dirs, x0, y0, x1, y1, rot, org, length, r0, r1, aspect, cap_depth, bc, br, depth, seg, normal, tex
):
    """Nearest cone hit of every pixel in the box ``[y0:y1, x0:x1]``.

    Parameters
    ----------
    cam_c : (3,) camera centre (world, m).
    dirs : (H, W, 3) unit ray directions (world).
    x0, y0, x1, y1 : pixel box (x1, y1 exclusive).
    rot, org : (S, 3, 3), (S, 3) segment frames, axes as columns (world, m).
    length, r0, r1, aspect : (S,) cone parameters (m).
    cap_depth : float, end-cap depth factor (0 flat disc, 1 hemisphere).
    bc, br : (S, 3), (S,) bounding spheres (m).
    depth : (y1-y0, x1-x0) float32 out, ray distance t (m), inf where no hit.
    seg : same shape int16 out, segment index, -1 where no hit.
    normal : (..., 3) float32 out, world unit normal.
    tex : (..., 2) float32 out, local z (m) and section angle theta (rad,
        0 towards local +x) of the hit.
    """
    n_seg = rot.shape[0]
    for yy in prange(y1 - y0):
        v = yy + y0
        for xx in range(x1 - x0):
            u = xx + x0
            d0 = dirs[v, u, 0]
            d1 = dirs[v, u, 1]
            d2 = dirs[v, u, 2]
            best = np.inf
            best_s = -1
            bnx = 0.0
            bny = 0.0
            bnz = 0.0
            bz = 0.0
            bth = 0.0
            if d0 == d0:  # NaN rays (outside the lens model) hit nothing
                for s in range(n_seg):
                    # Bounding-sphere cull: most pixels miss most segments.
                    vx = bc[s, 0] - cam_c[0]
                    vy = bc[s, 1] - cam_c[1]
                    vz = bc[s, 2] - cam_c[2]
                    tca = vx * d0 + vy * d1 + vz * d2
                    if tca + br[s] < 0.0 or tca - br[s] > best:
                        continue
                    if vx * vx + vy * vy + vz * vz - tca * tca > br[s] * br[s]:
                        continue
                    px = cam_c[0] - org[s, 0]
                    py = cam_c[1] - org[s, 1]
                    pz = cam_c[2] - org[s, 2]
                    a = aspect[s]
                    ox = (rot[s, 0, 0] * px + rot[s, 1, 0] * py + rot[s, 2, 0] * pz) / a
                    oy = rot[s, 0, 1] * px + rot[s, 1, 1] * py + rot[s, 2, 1] * pz
                    oz = rot[s, 0, 2] * px + rot[s, 1, 2] * py + rot[s, 2, 2] * pz
                    dx = (rot[s, 0, 0] * d0 + rot[s, 1, 0] * d1 + rot[s, 2, 0] * d2) / a
                    dy = rot[s, 0, 1] * d0 + rot[s, 1, 1] * d1 + rot[s, 2, 1] * d2
                    dz = rot[s, 0, 2] * d0 + rot[s, 1, 2] * d1 + rot[s, 2, 2] * d2
                    L = length[s]
                    k = (r1[s] - r0[s]) / L
                    t_hit = -1.0
                    kind = 0
                    ro = r0[s] + k * oz
                    A = dx * dx + dy * dy - k * k * dz * dz
                    B = 2.0 * (ox * dx + oy * dy - k * ro * dz)
                    C = ox * ox + oy * oy - ro * ro
                    if abs(A) > 1e-12:
                        disc = B * B - 4.0 * A * C
                        if disc >= 0.0:
                            sq = np.sqrt(disc)
                            ta = (-B - sq) / (2.0 * A)
                            tb = (-B + sq) / (2.0 * A)
                            if ta > tb:
                                ta, tb = tb, ta
                            for t in (ta, tb):
                                if t > _EPS:
                                    z = oz + t * dz
                                    if z >= 0.0 and z <= L:
                                        t_hit = t
                                        break
                    elif abs(B) > 1e-12:
                        t = -C / B
                        z = oz + t * dz
                        if t > _EPS and z >= 0.0 and z <= L:
                            t_hit = t
                    tc = _cap_hit(ox, oy, oz, dx, dy, dz, 0.0, r0[s], cap_depth, -1.0, a)
                    if tc > 0.0 and (t_hit < 0.0 or tc < t_hit):
                        t_hit = tc
                        kind = 1
                    tc = _cap_hit(ox, oy, oz, dx, dy, dz, L, r1[s], cap_depth, 1.0, a)
                    if tc > 0.0 and (t_hit < 0.0 or tc < t_hit):
                        t_hit = tc
                        kind = 2
                    if t_hit <= 0.0 or t_hit >= best:
                        continue
                    hx = ox + t_hit * dx  # scaled x
                    hy = oy + t_hit * dy
                    hz = oz + t_hit * dz
                    if kind == 0:
                        nx = hx / a
                        ny = hy
                        nz = -k * (r0[s] + k * hz)
                    else:
                        zc = 0.0 if kind == 1 else L
                        if cap_depth <= 1e-9:
                            nx = 0.0
                            ny = 0.0
                            nz = -1.0 if kind == 1 else 1.0
                        else:
                            nx = hx / a
                            ny = hy
                            # Gradient of (x'^2 + y^2) + ((z - zc) / c)^2 = r^2.
                            nz = (hz - zc) / (cap_depth * cap_depth)
                    nn = np.sqrt(nx * nx + ny * ny + nz * nz)
                    nx /= nn
                    ny /= nn
                    nz /= nn
                    best = t_hit
                    best_s = s
                    bnx = rot[s, 0, 0] * nx + rot[s, 0, 1] * ny + rot[s, 0, 2] * nz
                    bny = rot[s, 1, 0] * nx + rot[s, 1, 1] * ny + rot[s, 1, 2] * nz
                    bnz = rot[s, 2, 0] * nx + rot[s, 2, 1] * ny + rot[s, 2, 2] * nz
                    bz = hz
                    bth = np.arctan2(hy, hx)
            depth[yy, xx] = best
            seg[yy, xx] = best_s
            normal[yy, xx, 0] = bnx
            normal[yy, xx, 1] = bny
            normal[yy, xx, 2] = bnz
            tex[yy, xx, 0] = bz
            tex[yy, xx, 1] = bth


@njit(cache=True, parallel=True, fastmath=True)
def cast_room(cam_c, dirs, lo, hi, box_rot, box_c, box_h, sph_c, sph_r, depth, obj, face, pos, normal):
    """Nearest hit of every pixel with the room, its boxes and spheres.

    Parameters
    ----------
    cam_c : (3,) camera centre (world, m), inside the room box.
    dirs : (H, W, 3) unit ray directions (world).
    lo, hi : (3,) room corners (m); the ray exits through a wall, the floor
        (z = lo[2]) or the ceiling.
    box_rot, box_c, box_h : (B, 3, 3), (B, 3), (B, 3) oriented boxes: axes as
        columns, centres and half sizes (m).
    sph_c, sph_r : (P, 3), (P,) spheres (m).
    depth : (H, W) float32 out, distance (m).
    obj : (H, W) int32 out: -1 room surface, 0..B-1 box, B..B+P-1 sphere.
    face : (H, W) int8 out: 2 * axis + (normal along +axis) for room and
        boxes (room floor is 5: its normal is +z), 0 for spheres.
    pos, normal : (H, W, 3) float32 out, world hit point (m) and unit normal.
    """
    H, W = dirs.shape[0], dirs.shape[1]
    nb = box_rot.shape[0]
    ns = sph_r.shape[0]
    for v in prange(H):
        for u in range(W):
            d = dirs[v, u]
            if not (d[0] == d[0]):
                depth[v, u] = np.inf
                obj[v, u] = -2
                face[v, u] = 0
                for i in range(3):
                    pos[v, u, i] = 0.0
                    normal[v, u, i] = 0.0
                continue
            # Room exit: the nearest wall plane in front along each axis.
            best = np.inf
            best_o = -1
            best_f = 0
            nrm0 = 0.0
            nrm1 = 0.0
            nrm2 = 0.0
            for ax in range(3):
                if d[ax] > 1e-12:
                    t = (hi[ax] - cam_c[ax]) / d[ax]
                    f = 2 * ax
                    sgn = -1.0
                elif d[ax] < -1e-12:
                    t = (lo[ax] - cam_c[ax]) / d[ax]
                    f = 2 * ax + 1
                    sgn = 1.0
                else:
                    continue
                if t < best:
                    best = t
                    best_f = f
                    nrm0 = sgn if ax == 0 else 0.0
                    nrm1 = sgn if ax == 1 else 0.0
                    nrm2 = sgn if ax == 2 else 0.0
            for b in range(nb):
                px = cam_c[0] - box_c[b, 0]
                py = cam_c[1] - box_c[b, 1]
                pz = cam_c[2] - box_c[b, 2]
                tn = -np.inf
                tf = np.inf
                ax_n = 0
                sg_n = 1.0
                ok = True
                for ax in range(3):
                    o = box_rot[b, 0, ax] * px + box_rot[b, 1, ax] * py + box_rot[b, 2, ax] * pz
                    dd = box_rot[b, 0, ax] * d[0] + box_rot[b, 1, ax] * d[1] + box_rot[b, 2, ax] * d[2]
                    h = box_h[b, ax]
                    if abs(dd) < 1e-12:
                        if o < -h or o > h:
                            ok = False
                            break
                        continue
                    ta = (-h - o) / dd
                    tb = (h - o) / dd
                    sg = -1.0
                    if ta > tb:
                        ta, tb = tb, ta
                        sg = 1.0
                    if ta > tn:
                        tn = ta
                        ax_n = ax
                        sg_n = sg
                    if tb < tf:
                        tf = tb
                if not ok or tn > tf or tn <= _EPS or tn >= best:
                    continue
                best = tn
                best_o = b
                best_f = 2 * ax_n + (1 if sg_n > 0 else 0)
                nrm0 = box_rot[b, 0, ax_n] * sg_n
                nrm1 = box_rot[b, 1, ax_n] * sg_n
                nrm2 = box_rot[b, 2, ax_n] * sg_n
            for p in range(ns):
                qx = cam_c[0] - sph_c[p, 0]
                qy = cam_c[1] - sph_c[p, 1]
                qz = cam_c[2] - sph_c[p, 2]
                bq = qx * d[0] + qy * d[1] + qz * d[2]
                cq = qx * qx + qy * qy + qz * qz - sph_r[p] * sph_r[p]
                disc = bq * bq - cq
                if disc < 0.0:
                    continue
                t = -bq - np.sqrt(disc)
                if t <= _EPS or t >= best:
                    continue
                best = t
                best_o = nb + p
                best_f = 0
                nrm0 = (qx + t * d[0]) / sph_r[p]
                nrm1 = (qy + t * d[1]) / sph_r[p]
                nrm2 = (qz + t * d[2]) / sph_r[p]
            depth[v, u] = best
            obj[v, u] = best_o
            face[v, u] = best_f
            pos[v, u, 0] = cam_c[0] + best * d[0]
            pos[v, u, 1] = cam_c[1] + best * d[1]
            pos[v, u, 2] = cam_c[2] + best * d[2]
            normal[v, u, 0] = nrm0
            normal[v, u, 1] = nrm1
            normal[v, u, 2] = nrm2

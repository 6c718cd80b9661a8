"""Compiled kernels of the silhouette likelihoods (numba).

The maths is documented in :mod:`ambicap.likelihood.silhouette` (the two
terms) and :mod:`ambicap.likelihood.inside` (the image of a cone). These loops
run over a whole particle cloud at once: numpy would need (N, M, 3)
temporaries per camera and, for the inside test, (N, M, S) ones, which cost
more in memory traffic than the arithmetic.

Camera parameters travel as one flat float64 vector (see :func:`camera_vector`)
so that the kernels need no Python objects:
``R (9, row-major), t (3), fx, s, cx, fy, cy, k1, k2, p1, p2, k3``.

The kernels are serial: on the 2-core target machine numba's OpenMP pool made
the silhouette kernel slower than one thread (``docs/decisions/speed.md``), and
a tracker can parallelise at a coarser grain (cameras, clouds) if it wants.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# Layout of one projected-segment record (see _segment_shape).
(
    SH_VALID,
    SH_UMIN,
    SH_UMAX,
    SH_VMIN,
    SH_VMAX,
    SH_C0U,
    SH_C0V,
    SH_C1U,
    SH_C1V,
    SH_W0,
    SH_W1,
    SH_EU,
    SH_EV,
    SH_LEN,
    SH_Q0A,
    SH_Q0B,
    SH_Q0C,
    SH_Q1A,
    SH_Q1B,
    SH_Q1C,
) = range(20)
SH_SIZE = 20

MODE_CAPSULE = 0
MODE_HULL = 1

# Nearest camera depth (m) at which a cone end is still projected; a segment
# with an end closer than this is dropped from the model's image rather than
# clipped (a room camera never sees the body that close).
NEAR = 0.05


def camera_vector(camera) -> np.ndarray:
    """Flat float64 parameter vector of a :class:`~ambicap.cameras.Camera` for the kernels."""
    K = camera.K
    return np.concatenate(
        [
            camera.R.ravel(),
            camera.t,
            [K[0, 0], K[0, 1], K[0, 2], K[1, 1], K[1, 2]],
            camera.dist[:5],
        ]
    ).astype(np.float64)


@njit(cache=True, inline="always")
def _to_camera(cp, X, Y, Z):
    xc = cp[0] * X + cp[1] * Y + cp[2] * Z + cp[9]
    yc = cp[3] * X + cp[4] * Y + cp[5] * Z + cp[10]
    zc = cp[6] * X + cp[7] * Y + cp[8] * Z + cp[11]
    return xc, yc, zc


@njit(cache=True, inline="always")
def _pixel(cp, xc, yc, zc):
    """Distorted pixel of a camera-frame point with zc > 0 (OpenCV model, as Camera.project)."""
    iz = 1.0 / zc
    x = xc * iz
    y = yc * iz
    xx = x * x
    yy = y * y
    xy = x * y
    r2 = xx + yy
    radial = 1.0 + r2 * (cp[17] + r2 * (cp[18] + r2 * cp[21]))
    xd = x * radial + 2.0 * cp[19] * xy + cp[20] * (r2 + 2.0 * xx)
    yd = y * radial + cp[19] * (r2 + 2.0 * yy) + 2.0 * cp[20] * xy
    return cp[12] * xd + cp[13] * yd + cp[14], cp[15] * yd + cp[16]


@njit(cache=True)
def project_kernel(cp, pts, out):
    """Pixels of world points ``pts (M, 3)`` into ``out (M, 2)`` (NaN behind the camera); for tests."""
    for j in range(pts.shape[0]):
        xc, yc, zc = _to_camera(cp, pts[j, 0], pts[j, 1], pts[j, 2])
        if zc > 0.0:
            u, v = _pixel(cp, xc, yc, zc)
            out[j, 0] = u
            out[j, 1] = v
        else:
            out[j, 0] = np.nan
            out[j, 1] = np.nan


# --------------------------------------------------------------------------
# Silhouette distance (model points looked up in the silhouette image)


@njit(cache=True, fastmath=True)
def silhouette_kernel(rot, org, frame, pts, nrm, cp, centre, img, facing, out):
    """Mean of ``1 - I_s`` over the projected model points of each particle.

    rot, org : (N, F, 3, 3), (N, F, 3) bone frames of the cloud.
    frame : (M,) bone frame of each point; pts, nrm : (M, 3) points and
        normals in their bone frame.
    cp : camera vector; centre : (3,) camera centre (world).
    img : (H, W) float32 silhouette in [0, 1].
    facing : keep only the points whose normal faces the camera.
    out : (N,) the distance D of each particle.
    """
    n_states = rot.shape[0]
    m = pts.shape[0]
    h, w = img.shape
    umax = w - 0.5
    vmax = h - 0.5
    for n in range(n_states):
        acc = 0.0
        cnt = 0
        for j in range(m):
            f = frame[j]
            px, py, pz = pts[j, 0], pts[j, 1], pts[j, 2]
            X = org[n, f, 0] + rot[n, f, 0, 0] * px + rot[n, f, 0, 1] * py + rot[n, f, 0, 2] * pz
            Y = org[n, f, 1] + rot[n, f, 1, 0] * px + rot[n, f, 1, 1] * py + rot[n, f, 1, 2] * pz
            Z = org[n, f, 2] + rot[n, f, 2, 0] * px + rot[n, f, 2, 1] * py + rot[n, f, 2, 2] * pz
            if facing:
                nx, ny, nz = nrm[j, 0], nrm[j, 1], nrm[j, 2]
                wx = rot[n, f, 0, 0] * nx + rot[n, f, 0, 1] * ny + rot[n, f, 0, 2] * nz
                wy = rot[n, f, 1, 0] * nx + rot[n, f, 1, 1] * ny + rot[n, f, 1, 2] * nz
                wz = rot[n, f, 2, 0] * nx + rot[n, f, 2, 1] * ny + rot[n, f, 2, 2] * nz
                if wx * (centre[0] - X) + wy * (centre[1] - Y) + wz * (centre[2] - Z) <= 0.0:
                    continue
            cnt += 1
            xc, yc, zc = _to_camera(cp, X, Y, Z)
            if zc <= NEAR:
                acc += 1.0
                continue
            u, v = _pixel(cp, xc, yc, zc)
            # Comparisons first: NaN and huge values must not reach int().
            if u > -0.5 and u < umax and v > -0.5 and v < vmax:
                acc += 1.0 - img[int(v + 0.5), int(u + 0.5)]
            else:
                acc += 1.0
        out[n] = acc / cnt if cnt > 0 else 1.0


# --------------------------------------------------------------------------
# Image of the cone model and the inside test


@njit(cache=True, inline="always")
def _end_ellipse(R, O, z, r, aspect, cp):
    """Projected centre and section semi-axes (pixels) of the cone section at ``z``.

    The semi-axes go through the pinhole Jacobian of
    ``(xc, yc, zc) -> (fx x + s y + cx, fy y + cy)`` at the centre: an affine
    camera per end, the local scale of the lens distortion ignored.
    Returns ``ok`` False when the centre is nearer than NEAR.
    """
    X = O[0] + R[0, 2] * z
    Y = O[1] + R[1, 2] * z
    Z = O[2] + R[2, 2] * z
    xc, yc, zc = _to_camera(cp, X, Y, Z)
    if zc <= NEAR:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    u, v = _pixel(cp, xc, yc, zc)
    iz = 1.0 / zc
    x = xc * iz
    y = yc * iz
    a_u, a_v = _axis_image(cp, aspect * r * R[0, 0], aspect * r * R[1, 0], aspect * r * R[2, 0], x, y, iz)
    b_u, b_v = _axis_image(cp, r * R[0, 1], r * R[1, 1], r * R[2, 1], x, y, iz)
    return True, u, v, a_u, a_v, b_u, b_v


@njit(cache=True, inline="always")
def _axis_image(cp, wx, wy, wz, x, y, iz):
    """Pixel vector of a small world vector w at a point with normalised coords (x, y), 1/depth iz."""
    dx = cp[0] * wx + cp[1] * wy + cp[2] * wz
    dy = cp[3] * wx + cp[4] * wy + cp[5] * wz
    dz = cp[6] * wx + cp[7] * wy + cp[8] * wz
    gx = (dx - x * dz) * iz
    gy = (dy - y * dz) * iz
    return cp[12] * gx + cp[13] * gy, cp[15] * gy


@njit(cache=True, inline="always")
def _segment_shape(R, O, length, r0, r1, aspect, cp, mode, rec):
    """Fill ``rec`` with the 2D shape of one cone (segment frame ``R``, origin ``O``).

    ``w0, w1`` are the end ellipses' half extents across the projected axis.
    ``mode`` CAPSULE keeps discs of those radii at the end centres; HULL keeps
    the ellipses (as ``d^T Q d <= 1``, ``Q = (M M^T + eps I)^-1``) and the
    trapezoid between their across-axis diameters.
    """
    rec[SH_VALID] = 0.0
    ok0, u0, v0, a0u, a0v, b0u, b0v = _end_ellipse(R, O, 0.0, r0, aspect, cp)
    ok1, u1, v1, a1u, a1v, b1u, b1v = _end_ellipse(R, O, length, r1, aspect, cp)
    if not (ok0 and ok1):
        return
    du = u1 - u0
    dv = v1 - v0
    ln = np.sqrt(du * du + dv * dv)
    if ln > 1e-9:
        eu = du / ln
        ev = dv / ln
    else:
        eu = 1.0
        ev = 0.0
    nu = -ev
    nv = eu
    w0 = np.sqrt((a0u * nu + a0v * nv) ** 2 + (b0u * nu + b0v * nv) ** 2)
    w1 = np.sqrt((a1u * nu + a1v * nv) ** 2 + (b1u * nu + b1v * nv) ** 2)
    rec[SH_VALID] = 1.0
    rec[SH_C0U] = u0
    rec[SH_C0V] = v0
    rec[SH_C1U] = u1
    rec[SH_C1V] = v1
    rec[SH_W0] = w0
    rec[SH_W1] = w1
    rec[SH_EU] = eu
    rec[SH_EV] = ev
    rec[SH_LEN] = ln
    if mode == MODE_CAPSULE:
        rec[SH_UMIN] = min(u0 - w0, u1 - w1)
        rec[SH_UMAX] = max(u0 + w0, u1 + w1)
        rec[SH_VMIN] = min(v0 - w0, v1 - w1)
        rec[SH_VMAX] = max(v0 + w0, v1 + w1)
        return
    # Regularised by half a pixel so an edge-on section stays invertible;
    # the half extents of d^T S^-1 d <= 1 are sqrt(S_00) and sqrt(S_11).
    s0a = a0u * a0u + b0u * b0u + 0.25
    s0b = a0u * a0v + b0u * b0v
    s0c = a0v * a0v + b0v * b0v + 0.25
    s1a = a1u * a1u + b1u * b1u + 0.25
    s1b = a1u * a1v + b1u * b1v
    s1c = a1v * a1v + b1v * b1v + 0.25
    d0 = s0a * s0c - s0b * s0b
    d1 = s1a * s1c - s1b * s1b
    rec[SH_Q0A] = s0c / d0
    rec[SH_Q0B] = -s0b / d0
    rec[SH_Q0C] = s0a / d0
    rec[SH_Q1A] = s1c / d1
    rec[SH_Q1B] = -s1b / d1
    rec[SH_Q1C] = s1a / d1
    h0u = np.sqrt(s0a)
    h0v = np.sqrt(s0c)
    h1u = np.sqrt(s1a)
    h1v = np.sqrt(s1c)
    rec[SH_UMIN] = min(u0 - h0u, u1 - h1u)
    rec[SH_UMAX] = max(u0 + h0u, u1 + h1u)
    rec[SH_VMIN] = min(v0 - h0v, v1 - h1v)
    rec[SH_VMAX] = max(v0 + h0v, v1 + h1v)


@njit(cache=True, inline="always")
def _inside_capsule(rec, pu, pv):
    """Point in the convex hull of two discs (Quilez's uneven capsule, sign of the distance)."""
    ra = rec[SH_W0]
    rb = rec[SH_W1]
    px = pu - rec[SH_C0U]
    py = pv - rec[SH_C0V]
    bx = rec[SH_C1U] - rec[SH_C0U]
    by = rec[SH_C1V] - rec[SH_C0V]
    h = bx * bx + by * by
    b = ra - rb
    if h <= b * b:
        # One disc holds the other: the hull is the larger disc.
        if ra >= rb:
            return px * px + py * py <= ra * ra
        qx = pu - rec[SH_C1U]
        qy = pv - rec[SH_C1V]
        return qx * qx + qy * qy <= rb * rb
    qx = abs(px * by - py * bx) / h
    qy = (px * bx + py * by) / h
    cx = np.sqrt(h - b * b)
    k = cx * qy - b * qx
    if k < 0.0:
        return px * px + py * py <= ra * ra
    if k > cx:
        ex = pu - rec[SH_C1U]
        ey = pv - rec[SH_C1V]
        return ex * ex + ey * ey <= rb * rb
    return cx * qx + b * qy <= ra


@njit(cache=True, inline="always")
def _inside_hull(rec, pu, pv):
    """Point in either end ellipse or in the trapezoid between their across-axis diameters."""
    du = pu - rec[SH_C0U]
    dv = pv - rec[SH_C0V]
    if rec[SH_Q0A] * du * du + 2.0 * rec[SH_Q0B] * du * dv + rec[SH_Q0C] * dv * dv <= 1.0:
        return True
    t = du * rec[SH_EU] + dv * rec[SH_EV]
    ln = rec[SH_LEN]
    if t >= 0.0 and t <= ln and ln > 1e-9:
        s = abs(dv * rec[SH_EU] - du * rec[SH_EV])
        if s <= rec[SH_W0] + (rec[SH_W1] - rec[SH_W0]) * (t / ln):
            return True
    du = pu - rec[SH_C1U]
    dv = pv - rec[SH_C1V]
    return rec[SH_Q1A] * du * du + 2.0 * rec[SH_Q1B] * du * dv + rec[SH_Q1C] * dv * dv <= 1.0


@njit(cache=True, inline="always")
def _shapes_of(seg_rot_n, seg_org_n, length, r0, r1, aspect, cp, mode, rec, box):
    """All segment records of one particle; ``box`` gets their union bounding box."""
    box[0] = np.inf
    box[1] = -np.inf
    box[2] = np.inf
    box[3] = -np.inf
    for s in range(length.shape[0]):
        _segment_shape(seg_rot_n[s], seg_org_n[s], length[s], r0[s], r1[s], aspect[s], cp, mode, rec[s])
        if rec[s, SH_VALID] > 0.0:
            box[0] = min(box[0], rec[s, SH_UMIN])
            box[1] = max(box[1], rec[s, SH_UMAX])
            box[2] = min(box[2], rec[s, SH_VMIN])
            box[3] = max(box[3], rec[s, SH_VMAX])


@njit(cache=True, inline="always")
def _inside_model(rec, order, box, mode, pu, pv):
    if pu < box[0] or pu > box[1] or pv < box[2] or pv > box[3]:
        return False
    for i in range(order.shape[0]):
        s = order[i]
        if rec[s, SH_VALID] == 0.0:
            continue
        if pu < rec[s, SH_UMIN] or pu > rec[s, SH_UMAX] or pv < rec[s, SH_VMIN] or pv > rec[s, SH_VMAX]:
            continue
        if mode == MODE_CAPSULE:
            if _inside_capsule(rec[s], pu, pv):
                return True
        elif _inside_hull(rec[s], pu, pv):
            return True
    return False


@njit(cache=True, fastmath=True)
def dual_kernel(seg_rot, seg_org, length, r0, r1, aspect, order, cp, mode, points, out):
    """Fraction of ``points (M, 2)`` inside the projected model, per particle, into ``out (N,)``."""
    n_states = seg_rot.shape[0]
    n_seg = length.shape[0]
    m = points.shape[0]
    for n in range(n_states):
        rec = np.empty((n_seg, SH_SIZE))
        box = np.empty(4)
        _shapes_of(seg_rot[n], seg_org[n], length, r0, r1, aspect, cp, mode, rec, box)
        hit = 0
        for j in range(m):
            if _inside_model(rec, order, box, mode, points[j, 0], points[j, 1]):
                hit += 1
        out[n] = hit / m if m > 0 else 1.0


@njit(cache=True)
def shapes_kernel(seg_rot, seg_org, length, r0, r1, aspect, cp, mode, out):
    """Segment records ``out (N, S, SH_SIZE)`` of a cloud (for inspection and drawing)."""
    box = np.empty(4)
    for n in range(seg_rot.shape[0]):
        _shapes_of(seg_rot[n], seg_org[n], length, r0, r1, aspect, cp, mode, out[n], box)


@njit(cache=True)
def mask_kernel(seg_rot_n, seg_org_n, length, r0, r1, aspect, order, cp, mode, scale, out):
    """Rasterise one particle's model image into ``out (h, w)`` uint8.

    Pixel (i, j) of ``out`` samples the full-resolution point
    ``((j + 0.5) * scale - 0.5, (i + 0.5) * scale - 0.5)``, the centre of the
    block of ``scale x scale`` pixels it stands for.
    """
    n_seg = length.shape[0]
    rec = np.empty((n_seg, SH_SIZE))
    box = np.empty(4)
    _shapes_of(seg_rot_n, seg_org_n, length, r0, r1, aspect, cp, mode, rec, box)
    h, w = out.shape
    for i in range(h):
        pv = (i + 0.5) * scale - 0.5
        for j in range(w):
            pu = (j + 0.5) * scale - 0.5
            out[i, j] = 1 if _inside_model(rec, order, box, mode, pu, pv) else 0


def point_grid(points: np.ndarray, cell: float = 16.0):
    """Bin points ``(M, 2)`` into square cells of ``cell`` pixels (CSR layout) for :func:`dual_grid_kernel`.

    Returns ``(sorted_points (M, 2), offsets (n_cells + 1,), origin (2,), cell, n_cols, n_rows)``;
    cell ``(i, j)`` (row, column) holds ``sorted_points[offsets[i * n_cols + j]:offsets[i * n_cols + j + 1]]``.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(pts) == 0:
        return pts.copy(), np.zeros(2, np.int64), np.zeros(2), float(cell), 1, 1
    origin = pts.min(0)
    ij = np.floor((pts - origin) / cell).astype(np.int64)
    n_cols = int(ij[:, 0].max()) + 1
    n_rows = int(ij[:, 1].max()) + 1
    key = ij[:, 1] * n_cols + ij[:, 0]
    order = np.argsort(key, kind="stable")
    counts = np.bincount(key, minlength=n_rows * n_cols)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    return np.ascontiguousarray(pts[order]), offsets, origin, float(cell), n_cols, n_rows


@njit(cache=True, fastmath=True)
def dual_grid_kernel(
    seg_rot, seg_org, length, r0, r1, aspect, order, cp, mode, points, offsets, origin, cell, n_cols, n_rows, out
):
    """As :func:`dual_kernel` with the points binned by :func:`point_grid`.

    Each segment visits only the points of the grid cells under its bounding
    box, so the cost grows with the points near a segment rather than with
    points x segments; a point already found inside is not tested again.
    """
    n_states = seg_rot.shape[0]
    n_seg = length.shape[0]
    m = points.shape[0]
    rec = np.empty((n_seg, SH_SIZE))
    box = np.empty(4)
    flag = np.zeros(m, np.uint8)
    inv = 1.0 / cell
    for n in range(n_states):
        _shapes_of(seg_rot[n], seg_org[n], length, r0, r1, aspect, cp, mode, rec, box)
        flag[:] = 0
        hit = 0
        for i in range(order.shape[0]):
            s = order[i]
            if rec[s, SH_VALID] == 0.0:
                continue
            umin, umax = rec[s, SH_UMIN], rec[s, SH_UMAX]
            vmin, vmax = rec[s, SH_VMIN], rec[s, SH_VMAX]
            # Clamp in float before int(): boxes of wild particles can be huge.
            c0 = max(0.0, min(n_cols - 1.0, np.floor((umin - origin[0]) * inv)))
            c1 = max(0.0, min(n_cols - 1.0, np.floor((umax - origin[0]) * inv)))
            q0 = max(0.0, min(n_rows - 1.0, np.floor((vmin - origin[1]) * inv)))
            q1 = max(0.0, min(n_rows - 1.0, np.floor((vmax - origin[1]) * inv)))
            if (
                umax < origin[0]
                or vmax < origin[1]
                or umin > origin[0] + n_cols * cell
                or vmin > origin[1] + n_rows * cell
            ):
                continue
            for q in range(int(q0), int(q1) + 1):
                row = q * n_cols
                for k in range(offsets[row + int(c0)], offsets[row + int(c1) + 1]):
                    if flag[k]:
                        continue
                    pu = points[k, 0]
                    pv = points[k, 1]
                    if pu < umin or pu > umax or pv < vmin or pv > vmax:
                        continue
                    if mode == MODE_CAPSULE:
                        ok = _inside_capsule(rec[s], pu, pv)
                    else:
                        ok = _inside_hull(rec[s], pu, pv)
                    if ok:
                        flag[k] = 1
                        hit += 1
        out[n] = hit / m if m > 0 else 1.0


# --------------------------------------------------------------------------
# Faster variants used by the terms (same tests, same values up to rounding)


@njit(cache=True, fastmath=True)
def silhouette_grouped_kernel(rot, org, gframe, gstart, pts, cp, img, out):
    """:func:`silhouette_kernel` (``facing=False``) with the points grouped by bone frame.

    gframe : (G,) bone frame of each group; gstart : (G + 1,) offsets of the
        groups in ``pts (M, 3)`` (points in their bone frame).

    Per particle and group the bone frame and the camera's rotation are
    composed once, so each point costs one affine map to camera coordinates
    instead of two; the lens distortion is skipped when the camera has none
    (its terms are then exactly zero). Writes D into ``out (N,)``.
    """
    n_states = rot.shape[0]
    m = pts.shape[0]
    h, w = img.shape
    umax = w - 0.5
    vmax = h - 0.5
    distorted = cp[17] != 0.0 or cp[18] != 0.0 or cp[19] != 0.0 or cp[20] != 0.0 or cp[21] != 0.0
    fx, sk, cx, fy, cy = cp[12], cp[13], cp[14], cp[15], cp[16]
    for n in range(n_states):
        acc = 0.0
        for g in range(gframe.shape[0]):
            f = gframe[g]
            r = rot[n, f]
            o = org[n, f]
            # A = R_cam @ r, b = R_cam @ o + t_cam
            a00 = cp[0] * r[0, 0] + cp[1] * r[1, 0] + cp[2] * r[2, 0]
            a01 = cp[0] * r[0, 1] + cp[1] * r[1, 1] + cp[2] * r[2, 1]
            a02 = cp[0] * r[0, 2] + cp[1] * r[1, 2] + cp[2] * r[2, 2]
            a10 = cp[3] * r[0, 0] + cp[4] * r[1, 0] + cp[5] * r[2, 0]
            a11 = cp[3] * r[0, 1] + cp[4] * r[1, 1] + cp[5] * r[2, 1]
            a12 = cp[3] * r[0, 2] + cp[4] * r[1, 2] + cp[5] * r[2, 2]
            a20 = cp[6] * r[0, 0] + cp[7] * r[1, 0] + cp[8] * r[2, 0]
            a21 = cp[6] * r[0, 1] + cp[7] * r[1, 1] + cp[8] * r[2, 1]
            a22 = cp[6] * r[0, 2] + cp[7] * r[1, 2] + cp[8] * r[2, 2]
            b0 = cp[0] * o[0] + cp[1] * o[1] + cp[2] * o[2] + cp[9]
            b1 = cp[3] * o[0] + cp[4] * o[1] + cp[5] * o[2] + cp[10]
            b2 = cp[6] * o[0] + cp[7] * o[1] + cp[8] * o[2] + cp[11]
            for j in range(gstart[g], gstart[g + 1]):
                px, py, pz = pts[j, 0], pts[j, 1], pts[j, 2]
                zc = a20 * px + a21 * py + a22 * pz + b2
                if zc <= NEAR:
                    acc += 1.0
                    continue
                xc = a00 * px + a01 * py + a02 * pz + b0
                yc = a10 * px + a11 * py + a12 * pz + b1
                if distorted:
                    u, v = _pixel(cp, xc, yc, zc)
                else:
                    iz = 1.0 / zc
                    x = xc * iz
                    y = yc * iz
                    u = fx * x + sk * y + cx
                    v = fy * y + cy
                if u > -0.5 and u < umax and v > -0.5 and v < vmax:
                    acc += 1.0 - img[int(v + 0.5), int(u + 0.5)]
                else:
                    acc += 1.0
        out[n] = acc / m if m > 0 else 1.0


@njit(cache=True, fastmath=True, error_model="numpy")
def dual_grid_hull_kernel(
    seg_rot, seg_org, length, r0, r1, aspect, order, cp, points, offsets, origin, cell, n_cols, n_rows, out
):
    """:func:`dual_grid_kernel` for the ``"hull"`` shape with a branch-free inner loop.

    Each segment tests every point of the grid rows under its bounding box
    (one contiguous run of the sorted points per row) with the same box,
    ellipse and trapezoid tests as :func:`_inside_hull`, OR-ed into a
    per-point flag without data-dependent branches, so that the loop
    vectorises; the hit count is the number of flags set.
    """
    n_states = seg_rot.shape[0]
    n_seg = length.shape[0]
    m = points.shape[0]
    rec = np.empty((n_seg, SH_SIZE))
    box = np.empty(4)
    flag = np.zeros(m, np.uint8)
    pu_all = np.ascontiguousarray(points[:, 0])
    pv_all = np.ascontiguousarray(points[:, 1])
    inv = 1.0 / cell
    for n in range(n_states):
        _shapes_of(seg_rot[n], seg_org[n], length, r0, r1, aspect, cp, MODE_HULL, rec, box)
        flag[:] = 0
        for i in range(order.shape[0]):
            s = order[i]
            if rec[s, SH_VALID] == 0.0:
                continue
            umin, umax = rec[s, SH_UMIN], rec[s, SH_UMAX]
            vmin, vmax = rec[s, SH_VMIN], rec[s, SH_VMAX]
            if (
                umax < origin[0]
                or vmax < origin[1]
                or umin > origin[0] + n_cols * cell
                or vmin > origin[1] + n_rows * cell
            ):
                continue
            c0 = max(0.0, min(n_cols - 1.0, np.floor((umin - origin[0]) * inv)))
            c1 = max(0.0, min(n_cols - 1.0, np.floor((umax - origin[0]) * inv)))
            q0 = max(0.0, min(n_rows - 1.0, np.floor((vmin - origin[1]) * inv)))
            q1 = max(0.0, min(n_rows - 1.0, np.floor((vmax - origin[1]) * inv)))
            c0u, c0v, c1u, c1v = rec[s, SH_C0U], rec[s, SH_C0V], rec[s, SH_C1U], rec[s, SH_C1V]
            q0a, q0b, q0c = rec[s, SH_Q0A], rec[s, SH_Q0B], rec[s, SH_Q0C]
            q1a, q1b, q1c = rec[s, SH_Q1A], rec[s, SH_Q1B], rec[s, SH_Q1C]
            eu, ev, w0, w1 = rec[s, SH_EU], rec[s, SH_EV], rec[s, SH_W0], rec[s, SH_W1]
            ln = rec[s, SH_LEN]
            has_trap = ln > 1e-9
            lnd = ln if has_trap else 1.0
            for q in range(int(q0), int(q1) + 1):
                row = q * n_cols
                for k in range(offsets[row + int(c0)], offsets[row + int(c1) + 1]):
                    pu = pu_all[k]
                    pv = pv_all[k]
                    du = pu - c0u
                    dv = pv - c0v
                    e0 = q0a * du * du + 2.0 * q0b * du * dv + q0c * dv * dv <= 1.0
                    t = du * eu + dv * ev
                    sd = abs(dv * eu - du * ev)
                    tr = (t >= 0.0) & (t <= ln) & has_trap & (sd <= w0 + (w1 - w0) * (t / lnd))
                    du1 = pu - c1u
                    dv1 = pv - c1v
                    e1 = q1a * du1 * du1 + 2.0 * q1b * du1 * dv1 + q1c * dv1 * dv1 <= 1.0
                    inb = (pu >= umin) & (pu <= umax) & (pv >= vmin) & (pv <= vmax)
                    flag[k] |= inb & (e0 | tr | e1)
        hit = 0
        for k in range(m):
            hit += flag[k]
        out[n] = hit / m if m > 0 else 1.0

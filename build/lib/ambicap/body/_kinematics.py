"""Compiled forward-kinematics kernel of the cone model (numba).

The maths is that of :mod:`ambicap.body.model`: ``R_root = Rz Ry Rx``, ball
joints ``Rx(s a) Ry(-f) Rz(s t)``, hinges about the bone's y axis, bone
origins chained from the root. Numpy spends most of its time on (N, 3, 3)
stacks of tiny matrices here, so one loop over the particles with the 3x3
products unrolled is about ten times faster; the model module keeps the public
interface and the tests check this kernel against products of elementary
rotations.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# Layout of the ``geom`` vector passed to the kernel.
G_TORSO, G_HEAD, G_SHOULDER_Y, G_SHOULDER_Z, G_HIP_Y, G_UPPER_ARM, G_FOREARM, G_HAND, G_THIGH, G_SHIN = range(10)


@njit(cache=True, inline="always")
def _root(yaw, pitch, roll, out):
    cy, sy = np.cos(yaw), np.sin(yaw)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cr, sr = np.cos(roll), np.sin(roll)
    out[0, 0] = cy * cp
    out[0, 1] = cy * sp * sr - sy * cr
    out[0, 2] = cy * sp * cr + sy * sr
    out[1, 0] = sy * cp
    out[1, 1] = sy * sp * sr + cy * cr
    out[1, 2] = sy * sp * cr - cy * sr
    out[2, 0] = -sp
    out[2, 1] = cp * sr
    out[2, 2] = cp * cr


@njit(cache=True, inline="always")
def _parent_times_ball(p, abd, flex, twist, side, out):
    """out = p @ Rx(side abd) Ry(-flex) Rz(side twist)."""
    a, b, c = side * abd, -flex, side * twist
    ca, sa = np.cos(a), np.sin(a)
    cb, sb = np.cos(b), np.sin(b)
    cc, sc = np.cos(c), np.sin(c)
    m00, m01, m02 = cb * cc, -cb * sc, sb
    m10, m11, m12 = ca * sc + sa * sb * cc, ca * cc - sa * sb * sc, -sa * cb
    m20, m21, m22 = sa * sc - ca * sb * cc, sa * cc + ca * sb * sc, ca * cb
    for r in range(3):
        p0, p1, p2 = p[r, 0], p[r, 1], p[r, 2]
        out[r, 0] = p0 * m00 + p1 * m10 + p2 * m20
        out[r, 1] = p0 * m01 + p1 * m11 + p2 * m21
        out[r, 2] = p0 * m02 + p1 * m12 + p2 * m22


@njit(cache=True, inline="always")
def _times_hinge_y(p, angle, out):
    """out = p @ Ry(angle)."""
    c, s = np.cos(angle), np.sin(angle)
    for r in range(3):
        out[r, 0] = p[r, 0] * c - p[r, 2] * s
        out[r, 1] = p[r, 1]
        out[r, 2] = p[r, 0] * s + p[r, 2] * c


@njit(cache=True)
def forward_kernel(x, geom, legs, joints, rot, org):
    """Fill ``joints (N, 17, 3)``, ``rot (N, F, 3, 3)``, ``org (N, F, 3)`` from ``x (N, D)``."""
    n = x.shape[0]
    for i in range(n):
        r0 = rot[i, 0]
        _root(x[i, 3], x[i, 4], x[i, 5], r0)
        for k in range(3):
            p = x[i, k]
            org[i, 0, k] = p
            joints[i, 0, k] = p
            joints[i, 1, k] = p + r0[k, 2] * geom[G_TORSO]
            joints[i, 2, k] = p + r0[k, 2] * (geom[G_TORSO] + geom[G_HEAD])
            joints[i, 11, k] = p + r0[k, 1] * geom[G_HIP_Y]
            joints[i, 14, k] = p - r0[k, 1] * geom[G_HIP_Y]
        for arm in range(2):
            side = 1.0 if arm == 0 else -1.0
            first = 6 + 4 * arm
            fu = 1 + 2 * arm
            j0 = 3 + 4 * arm  # shoulder, elbow, wrist, hand
            ru = rot[i, fu]
            rf = rot[i, fu + 1]
            _parent_times_ball(r0, x[i, first], x[i, first + 1], x[i, first + 2], side, ru)
            _times_hinge_y(ru, -x[i, first + 3], rf)
            for k in range(3):
                sh = x[i, k] + side * r0[k, 1] * geom[G_SHOULDER_Y] + r0[k, 2] * geom[G_SHOULDER_Z]
                el = sh - ru[k, 2] * geom[G_UPPER_ARM]
                org[i, fu, k] = sh
                org[i, fu + 1, k] = el
                joints[i, j0, k] = sh
                joints[i, j0 + 1, k] = el
                joints[i, j0 + 2, k] = el - rf[k, 2] * geom[G_FOREARM]
                joints[i, j0 + 3, k] = el - rf[k, 2] * geom[G_HAND]
        if legs:
            for leg in range(2):
                side = 1.0 if leg == 0 else -1.0
                first = 14 + 4 * leg
                ft = 5 + 2 * leg
                j0 = 11 + 3 * leg  # hip, knee, ankle
                rt = rot[i, ft]
                rs = rot[i, ft + 1]
                _parent_times_ball(r0, x[i, first], x[i, first + 1], x[i, first + 2], side, rt)
                _times_hinge_y(rt, x[i, first + 3], rs)
                for k in range(3):
                    hip = joints[i, j0, k]
                    kn = hip - rt[k, 2] * geom[G_THIGH]
                    org[i, ft, k] = hip
                    org[i, ft + 1, k] = kn
                    joints[i, j0 + 1, k] = kn
                    joints[i, j0 + 2, k] = kn - rs[k, 2] * geom[G_SHIN]
        else:
            for j in (12, 13, 15, 16):
                for k in range(3):
                    joints[i, j, k] = np.nan


@njit(cache=True)
def bone_points_kernel(rot, org, frame, points, out):
    """out[n, j] = org[n, frame[j]] + rot[n, frame[j]] @ points[j] for (N, M) points."""
    n_states = rot.shape[0]
    for n in range(n_states):
        for j in range(points.shape[0]):
            f = frame[j]
            px, py, pz = points[j, 0], points[j, 1], points[j, 2]
            for k in range(3):
                out[n, j, k] = org[n, f, k] + rot[n, f, k, 0] * px + rot[n, f, k, 1] * py + rot[n, f, k, 2] * pz


@njit(cache=True)
def segment_frames_kernel(rot, org, frame, basis, p0, out_rot, out_org):
    """Segment axes ``rot[frame] @ basis`` and origins ``org[frame] + rot[frame] @ p0``."""
    for n in range(rot.shape[0]):
        for s in range(frame.shape[0]):
            f = frame[s]
            for r in range(3):
                acc = org[n, f, r]
                for c in range(3):
                    acc += rot[n, f, r, c] * p0[s, c]
                    v = 0.0
                    for k in range(3):
                        v += rot[n, f, r, k] * basis[s, k, c]
                    out_rot[n, s, r, c] = v
                out_org[n, s, r] = acc

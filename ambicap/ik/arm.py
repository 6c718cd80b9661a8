"""Closed-form two-link inverse kinematics of an arm of the cone model.

Maths
-----
The arm is a two-link chain: shoulder ``S``, upper arm of length ``a``,
elbow hinge, and a forearm link of length ``b = forearm + hand_center * hand``
from the elbow to the hand centre (the hand keypoint lies on the forearm's
axis in the model). For a target hand ``H`` at distance ``d = |H - S|``
along the unit axis ``n``, the law of cosines gives the elbow flexion
(0 = straight)

    cos(elbow) = (d^2 - a^2 - b^2) / (2 a b),

clamped to the joint limits [0, 2.7]; a target out of reach (or too close)
then leaves the arm pointing at it with the reachable distance
``d' = sqrt(a^2 + b^2 + 2 a b cos(elbow))``. The elbow lies on a circle
about the shoulder-hand axis,

    E = S + a cos(alpha) n + a sin(alpha) (cos(phi) u + sin(phi) w),
    cos(alpha) = (a^2 + d'^2 - b^2) / (2 a d'),

with ``u`` the body's downward axis made orthogonal to ``n`` (so ``phi = 0``
is "elbow down", the swivel reference) and ``w = n x u`` oriented to the
subject's outside, so positive ``phi`` swings the elbow outwards.

The model composes the upper arm as ``R_u = R_root Rx(s abd) Ry(-flex) Rz(s twist)``
(``s = +1`` left, -1 right) with the bone along ``-z_u``, and the forearm as
``R_u Ry(-elbow)``, whose axis is ``-z_f = cos(elbow) (-z_u) + sin(elbow) x_u``.
So ``z_u = -(E - S) / a``, ``x_u`` is the forearm direction's component
orthogonal to the upper arm, ``y_u = z_u x x_u`` (the hinge axis), and the
three shoulder angles are the intrinsic XYZ Euler angles of
``R_root^T [x_u y_u z_u]`` (scipy.spatial.transform.Rotation.as_euler('XYZ')).
Euler angles have two solutions, ``(A, B, C)`` and ``(A + pi, pi - B, C + pi)``;
the one inside the joint limits (or, failing that, closest to them) is kept,
then clipped. A straight arm (sin(elbow) ~ 0) leaves the twist free: it is
taken from ``twist_hint`` (the previous estimate) and ``x_u`` follows.
"""

from __future__ import annotations

import numpy as np

from ..body import BodyModel

__all__ = ["two_link_arm", "arm_chain_lengths", "ball_angles"]

_STRAIGHT = 1e-3  # sin(elbow) below which the twist is taken from the hint


def arm_chain_lengths(model: BodyModel) -> tuple[float, float]:
    """Upper-arm length and elbow-to-hand-centre length (m)."""
    d = model.dimensions
    return d.upper_arm, d.forearm + d.hand_center * d.hand


def _unit(v):
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def two_link_arm(
    model: BodyModel,
    side: str,
    root_rot: np.ndarray,
    shoulder: np.ndarray,
    hand: np.ndarray,
    swivel: np.ndarray,
    twist_hint: np.ndarray | float = 0.0,
    hint: np.ndarray | None = None,
) -> np.ndarray:
    """Shoulder and elbow angles that put one hand at ``hand``.

    Parameters
    ----------
    model : the body model (lengths and joint limits).
    side : ``"l"`` or ``"r"``.
    root_rot : (K, 3, 3) torso rotations (body -> world).
    shoulder : (K, 3) shoulder positions (world, m).
    hand : (K, 3) or (3,) hand-centre targets (world, m).
    swivel : (K,) elbow swivel angles about the shoulder-hand axis (rad,
        0 = elbow down, positive = outwards).
    twist_hint : (K,) or scalar twist used when the arm is straight.
    hint : (3,) or (K, 3) shoulder angles (the previous estimate's): where both Euler solutions are inside
        the limits, the one nearer to it (:func:`ball_angles`).

    Returns
    -------
    (K, 4) ``abd, flex, twist, elbow`` within the joint limits.
    """
    from scipy.spatial.transform import Rotation  # noqa: PLC0415 - scipy.spatial: 0.1-0.2 s, on first use

    if side not in ("l", "r"):
        raise ValueError("side must be 'l' or 'r'")
    s = 1.0 if side == "l" else -1.0
    root_rot = np.asarray(root_rot, float).reshape(-1, 3, 3)
    k = root_rot.shape[0]
    shoulder = np.broadcast_to(np.asarray(shoulder, float), (k, 3))
    hand = np.broadcast_to(np.asarray(hand, float), (k, 3))
    swivel = np.broadcast_to(np.asarray(swivel, float), (k,))
    twist_hint = np.broadcast_to(np.asarray(twist_hint, float), (k,))
    a, b = arm_chain_lengths(model)
    i0 = model.dof_index[f"{side}_shoulder_abd"]
    lo, hi = model.lower[i0 : i0 + 4], model.upper[i0 : i0 + 4]

    v = hand - shoulder
    d = np.linalg.norm(v, axis=1)
    down = -root_rot[:, :, 2]
    out_dir = s * root_rot[:, :, 1]
    # A hand straight above or below the shoulder: "down" is the axis itself,
    # so the swivel reference falls back to the body's backward direction.
    n = np.where(d[:, None] > 1e-9, v / np.maximum(d, 1e-12)[:, None], down)
    ref = down - n * np.einsum("ki,ki->k", down, n)[:, None]
    back = -root_rot[:, :, 0]
    ref_b = back - n * np.einsum("ki,ki->k", back, n)[:, None]
    degenerate = np.linalg.norm(ref, axis=1) < 0.1
    u = _unit(np.where(degenerate[:, None], ref_b, ref))
    w = np.cross(n, u)
    w *= np.where(np.einsum("ki,ki->k", w, out_dir) < 0, -1.0, 1.0)[:, None]

    cos_e = np.clip((d**2 - a * a - b * b) / (2 * a * b), -1.0, 1.0)
    elbow = np.clip(np.arccos(cos_e), lo[3], hi[3])
    reach = np.sqrt(a * a + b * b + 2 * a * b * np.cos(elbow))
    cos_al = np.clip((a * a + reach**2 - b * b) / (2 * a * reach), -1.0, 1.0)
    sin_al = np.sqrt(1.0 - cos_al**2)
    radial = np.cos(swivel)[:, None] * u + np.sin(swivel)[:, None] * w
    upper_dir = cos_al[:, None] * n + sin_al[:, None] * radial  # shoulder -> elbow
    hand_pt = shoulder + reach[:, None] * n
    elbow_pt = shoulder + a * upper_dir
    fore_dir = _unit(hand_pt - elbow_pt)

    z_u = -upper_dir
    x_u = fore_dir - np.einsum("ki,ki->k", fore_dir, upper_dir)[:, None] * upper_dir
    straight = np.linalg.norm(x_u, axis=1) < _STRAIGHT
    x_u = _unit(x_u)
    y_u = np.cross(z_u, x_u)
    world = np.stack([x_u, y_u, z_u], axis=2)  # columns
    local = np.einsum("kji,kjl->kil", root_rot, world)  # R_root^T R_u

    if np.any(straight):
        # Build the straight arm's frame from its direction and the hinted twist:
        # Rx(A) Ry(B) Rz(C) e_z = (sin B, -sin A cos B, cos A cos B) = -u_local.
        ul = np.einsum("kji,kj->ki", root_rot[straight], upper_dir[straight])
        B = np.arcsin(np.clip(-ul[:, 0], -1.0, 1.0))
        A = np.arctan2(ul[:, 1], -ul[:, 2])
        C = s * twist_hint[straight]
        local[straight] = Rotation.from_euler("XYZ", np.stack([A, B, C], 1)).as_matrix()

    ang = ball_angles(local, s, lo[:3], hi[:3], hint)
    return np.concatenate([ang, elbow[:, None]], axis=1)


def ball_angles(local: np.ndarray, s: float, lo: np.ndarray, hi: np.ndarray, hint=None) -> np.ndarray:
    """``abd, flex, twist`` ``(K, 3)`` of a ball joint whose frame in its parent's is ``local`` ``(K, 3, 3)``.

    ``local = Rx(s abd) Ry(-flex) Rz(s twist)`` (``s`` +1 left, -1 right): of the two XYZ Euler solutions
    the one inside the limits ``lo``, ``hi`` ``(3,)`` (or closest to them), then clipped. Where both are
    inside, the first, or with ``hint`` ((3,) or (K, 3) angles) the one nearer to it: the two put the limb
    at the same place, but a cloud or a smoothed track mixing them averages angles about pi apart.
    """
    from scipy.spatial.transform import Rotation  # noqa: PLC0415 - scipy.spatial: 0.1-0.2 s, on first use

    eul = Rotation.from_matrix(local).as_euler("XYZ")
    sol1 = np.stack([s * eul[:, 0], -eul[:, 1], s * eul[:, 2]], 1)
    alt = np.stack([eul[:, 0] + np.pi, np.pi - eul[:, 1], eul[:, 2] + np.pi], 1)
    sol2 = np.stack([s * alt[:, 0], -alt[:, 1], s * alt[:, 2]], 1)
    sols = []
    for sol in (sol1, sol2):
        # Each angle's 2 pi alias nearest to the middle of its range.
        mid = 0.5 * (lo + hi)
        sol = mid + _wrap(sol - mid)
        viol = np.maximum(0.0, lo - sol) + np.maximum(0.0, sol - hi)
        sols.append((sol, viol.sum(1)))
    pick2 = sols[1][1] < sols[0][1]
    if hint is not None:
        hint = np.broadcast_to(np.asarray(hint, float), sols[0][0].shape)
        near = [np.abs(_wrap(sol - hint)).sum(1) for sol, _ in sols]
        pick2 |= (sols[1][1] <= sols[0][1]) & (sols[1][1] < 1e-9) & (near[1] < near[0])
    ang = np.where(pick2[:, None], sols[1][0], sols[0][0])
    return np.clip(ang, lo, hi)

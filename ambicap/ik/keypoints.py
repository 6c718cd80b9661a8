r"""A whole body from triangulated keypoints: torso pitch, pelvis height and leg folds solved, not assumed.

:func:`~ambicap.ik.ik_candidates` hangs the root below the head along an
upright torso (or the previous estimate's lean) and keeps the legs as they
were, so a body folding at the hips and knees (bending to the floor,
crouching) is never proposed. When a learned detector's keypoints are
triangulated (:class:`ambicap.cues.keypoints3d.Keypoints3D`, mapped onto
the model's own joint centres by :mod:`ambicap.cues.landmarks`), the
pelvis, hips, knees and ankles say where the torso and the legs are, and the
state follows in closed form.

Maths
-----
* **Torso**: the model's torso is rigid, pelvis ``P`` (root), neck
  ``P + L_t z`` and head ``P + (L_t + L_h) z`` on one axis ``z``; ``z`` is
  the direction of the sum of the pelvis-to-neck and pelvis-to-head vectors
  (the longer, the more weight), the left axis ``y`` the hips' ``l - r`` (or
  the shoulders') made orthogonal to ``z``, ``x = y \times z``.
  ``R = Rz(yaw) Ry(pitch) Rx(roll)`` gives ``pitch = -asin R_{20}``,
  ``yaw = atan2(R_{10}, R_{00})``, ``roll = atan2(R_{21}, R_{22})`` or the
  other solution ``(yaw + pi, pi - pitch, roll + pi)``: the one inside the
  limits, nearest the base state (the two meet at a pitch of 90 degrees);
  any pitch the joint limits allow (to 103 degrees) comes out.
* **Root**: the pelvis keypoint, or the mean of the hips, or, without
  either, the head less the torso along ``z``.
* **Legs**: with hip ``H`` (from the root), knee ``K`` and ankle ``A``,
  the knee flexion is the angle between the thigh ``K - H`` and the shin
  ``A - K``; the thigh frame has ``z_t = -(K - H)/|K - H|`` and ``x_t``
  opposite to the shin's component across the thigh (the model's shin swings
  backwards, ``Ry(+knee)``); the hip's three angles are the XYZ Euler angles
  of ``R^T [x_t\, y_t\, z_t]`` (:func:`ambicap.ik.arm.ball_angles`). A
  straight leg leaves the twist free (kept from the base state); a leg
  without its knee keeps the base state's angles, one without its ankle its
  knee flexion and twist.
* **Arms**: :func:`~ambicap.ik.arm.two_link_arm` to the hand keypoint, the
  elbow's swivel taken from the elbow keypoint when there is one (else the
  base state's).
* **Polish** (:func:`fit_keypoints`): a few damped Gauss-Newton steps on the
  joints' distances to the keypoints, inside the joint limits. The closed
  form clips what exceeds a limit (a thigh folded past the hip's 2.5 rad
  flexion under a torso pitched far forward, the model's segment lengths
  against the detector's); the least squares spreads it over the torso and
  the other joints. On ``bend`` (``--cues both``, 60 frames) it took the
  proposal's knee error from 124 to 80 mm and its ankle error from 123 to
  49 mm (left leg).

:func:`legs_to_ankles` re-solves both legs for given ankle positions (knee
forward, law of cosines), the refinement's torso stage plants its pitched
torsos' feet with it (:func:`ambicap.refine.limbs.torso_starts`).

The triangulated keypoints carry detector errors (a few cm where the
detector is right, decimetres where it confuses the limbs), so the result is
a proposal for the filter, weighed by the images like any other, not an
estimate.
"""

from __future__ import annotations

import numpy as np

from ..body import KEYPOINT_INDEX, BodyModel, root_rotation
from .arm import ball_angles, two_link_arm

__all__ = ["fit_keypoints", "legs_to_ankles", "state_from_keypoints"]

_K = KEYPOINT_INDEX


def _unit(v):
    n = np.linalg.norm(v)
    return v / n if n > 1e-9 else None


def _have(points, *names) -> bool:
    return all(np.isfinite(points[_K[n]]).all() for n in names)


def _torso(model: BodyModel, points: np.ndarray):
    """Root (3,), rotation (3, 3) of the torso, or None without a pelvis/head axis and a left axis."""
    d = model.dimensions
    p = points
    if _have(p, "pelvis"):
        pelvis = p[_K["pelvis"]]
    elif _have(p, "l_hip", "r_hip"):
        pelvis = 0.5 * (p[_K["l_hip"]] + p[_K["r_hip"]])
    else:
        pelvis = None
    tops = [(n, L) for n, L in (("neck", d.torso), ("head", d.torso + d.neck_to_head)) if _have(p, n)]
    if not tops:
        return None
    lateral = None
    for l_name, r_name in (("l_hip", "r_hip"), ("l_shoulder", "r_shoulder")):
        if _have(p, l_name, r_name):
            lateral = p[_K[l_name]] - p[_K[r_name]]
            break
    if lateral is None:
        return None
    if pelvis is None:
        if len(tops) < 2:
            return None
        z = _unit(p[_K["head"]] - p[_K["neck"]])
        if z is None:
            return None
        pelvis = p[_K["neck"]] - d.torso * z
    else:
        # Each top point as a direction from the pelvis, weighted by its distance (the head's is longer).
        z = _unit(sum(p[_K[n]] - pelvis for n, _ in tops))
        if z is None:
            return None
    y = _unit(lateral - z * (lateral @ z))
    if y is None:
        return None
    x = np.cross(y, z)
    return pelvis, np.stack([x, y, z], axis=1)


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def _euler_nearest(model: BodyModel, rot: np.ndarray, base: np.ndarray) -> np.ndarray:
    """``(yaw, pitch, roll)`` of ``rot = Rz(yaw) Ry(pitch) Rx(roll)``: of the two solutions (the second
    ``(yaw + pi, pi - pitch, roll + pi)``), one inside the joint limits, nearest to ``base``'s angles.

    A torso pitched near 90 degrees (deep bends) is where the two meet and yaw and roll trade off; the
    nearest keeps successive frames on one branch (a yaw turned by pi between frames, smoothed, is a
    body spun round).
    """
    pitch = -np.arcsin(np.clip(rot[2, 0], -1.0, 1.0))
    yaw, roll = np.arctan2(rot[1, 0], rot[0, 0]), np.arctan2(rot[2, 1], rot[2, 2])
    sols = np.array([[yaw, pitch, roll], [yaw + np.pi, np.pi - pitch, roll + np.pi]])
    sols[:, 0], sols[:, 2] = _wrap(sols[:, 0]), _wrap(sols[:, 2])
    lo, hi = model.lower[4:6], model.upper[4:6]
    outside = np.sum(np.maximum(0.0, lo - sols[:, 1:]) + np.maximum(0.0, sols[:, 1:] - hi), axis=1)
    near = np.abs(_wrap(sols[:, 0] - base[0])) + np.abs(sols[:, 1] - base[1]) + np.abs(_wrap(sols[:, 2] - base[2]))
    return sols[int(np.lexsort((near, outside > 1e-9))[0])]


def _set_leg(model: BodyModel, x: np.ndarray, rot: np.ndarray, hip, knee, ankle, side: str) -> None:
    """Set ``x``'s leg angles (in place) to point the thigh at ``knee`` and the shin at ``ankle`` (None: the
    knee's flexion and the twist stay); a straight leg keeps its twist (module docstring)."""
    s = 1.0 if side == "l" else -1.0
    i0 = model.dof_index[f"{side}_hip_abd"]
    lo, hi = model.lower[i0 : i0 + 4], model.upper[i0 : i0 + 4]
    thigh = _unit(knee - hip)
    shin = None if ankle is None else _unit(ankle - knee)
    if thigh is None or (ankle is not None and shin is None):
        return
    if shin is not None:
        x[i0 + 3] = np.clip(np.arccos(np.clip(thigh @ shin, -1.0, 1.0)), lo[3], hi[3])
        across = shin - thigh * (shin @ thigh)
        if np.linalg.norm(across) >= 1e-3:
            z_t, x_t = -thigh, -across / np.linalg.norm(across)
            local = rot.T @ np.stack([x_t, np.cross(z_t, x_t), z_t], axis=1)
            x[i0 : i0 + 3] = ball_angles(local[None], s, lo[:3], hi[:3], x[i0 : i0 + 3])[0]
            return
    # Rx(s abd) Ry(-flex) Rz(s twist) (0, 0, -1) = (sin flex, sin(s abd) cos flex, -cos(s abd) cos flex),
    # whatever the twist.
    t = rot.T @ thigh
    x[i0 : i0 + 2] = np.clip([s * np.arctan2(t[1], -t[2]), np.arcsin(np.clip(t[0], -1.0, 1.0))], lo[:2], hi[:2])


def _swivel(rot, shoulder, elbow, hand, side) -> float | None:
    """The elbow's swivel (convention of :func:`~ambicap.ik.arm.two_link_arm`) from the three points."""
    n = _unit(hand - shoulder)
    if n is None:
        return None
    down = -rot[:, 2]
    u = down - n * (down @ n)
    if np.linalg.norm(u) < 0.1:
        back = -rot[:, 0]
        u = back - n * (back @ n)
    u = _unit(u)
    w = np.cross(n, u)
    if w @ ((1.0 if side == "l" else -1.0) * rot[:, 1]) < 0:
        w = -w
    r = elbow - shoulder
    r = r - n * (r @ n)
    if np.linalg.norm(r) < 0.02:  # a straight arm: no swivel to read
        return None
    return float(np.arctan2(r @ w, r @ u))


def state_from_keypoints(model: BodyModel, points: np.ndarray, base: np.ndarray, polish: int = 4) -> np.ndarray | None:
    """The state ``(D,)`` that puts the model's joints on the keypoints ``points`` ``(17, 3)`` (NaN: missing).

    ``base`` (the previous estimate or the prior) supplies what the keypoints do not fix (a limb without
    its points, a straight limb's twist). None when the torso cannot be placed: it needs a neck or head,
    the pelvis (or both hips, or else both the neck and the head) and a left-right pair (hips or shoulders).
    ``polish``: Gauss-Newton steps of :func:`fit_keypoints` after the closed form (0: none). See the module
    docstring.
    """
    points = np.asarray(points, float).reshape(len(KEYPOINT_INDEX), 3)
    torso = _torso(model, points)
    if torso is None:
        return None
    root, rot = torso
    x = np.asarray(base, float).copy()
    x[0:3] = root
    x[3:6] = _euler_nearest(model, rot, x[3:6])
    x = model.clip(x[None])[0]
    rot = root_rotation(x[3], x[4], x[5])
    d = model.dimensions
    if model.kind == "full":
        for side, s in (("l", 1.0), ("r", -1.0)):
            if _have(points, f"{side}_knee"):
                hip = x[0:3] + s * rot[:, 1] * d.hip_width / 2
                ankle = points[_K[f"{side}_ankle"]] if _have(points, f"{side}_ankle") else None
                _set_leg(model, x, rot, hip, points[_K[f"{side}_knee"]], ankle, side)
    shoulders = model.joints(x[None])[0]
    for side in "lr":
        if not _have(points, f"{side}_hand"):
            continue
        i0 = model.dof_index[f"{side}_shoulder_abd"]
        sh = shoulders[_K[f"{side}_shoulder"]]
        hand = points[_K[f"{side}_hand"]]
        swivel = None
        if _have(points, f"{side}_elbow"):
            swivel = _swivel(rot, sh, points[_K[f"{side}_elbow"]], hand, side)
        if swivel is None:
            swivel = _swivel(rot, sh, shoulders[_K[f"{side}_elbow"]], shoulders[_K[f"{side}_hand"]], side)
        if swivel is None:
            swivel = 0.3
        arm = two_link_arm(model, side, rot[None], sh[None], hand[None], np.array([swivel]), x[i0 + 2], x[i0 : i0 + 3])
        x[i0 : i0 + 4] = arm[0]
    x = model.clip(x[None])[0]
    return fit_keypoints(model, x, points, polish) if polish else x


def fit_keypoints(model: BodyModel, x: np.ndarray, points: np.ndarray, steps: int = 4) -> np.ndarray:
    """``x`` moved by ``steps`` damped Gauss-Newton steps towards the keypoints ``points`` (NaN: missing).

    Least squares on the joints' distances, inside the joint limits (each step clipped, kept only when it
    lowers the sum): where the closed form clips an angle at its limit (a thigh folded past the hip's
    flexion limit under a torso pitched far forward), the torso and the other joints take up the rest.
    """
    ok = np.isfinite(points).all(axis=1)
    if ok.sum() < 4:
        return x
    target = points[ok]
    n = len(x)
    h = 1e-4

    def residual(cloud):
        return (model.joints(cloud)[:, ok] - target).reshape(len(cloud), -1)

    r = residual(x[None])[0]
    cost = float(r @ r)
    lam = 1e-3
    for _ in range(steps):
        cloud = np.repeat(x[None], n + 1, axis=0)
        cloud[1:] += np.eye(n) * h
        res = residual(cloud)
        jac = (res[1:] - res[0]).T / h
        a = jac.T @ jac
        g = jac.T @ res[0]
        for _ in range(4):
            step = np.linalg.solve(a + lam * np.diag(np.diag(a) + 1e-9), -g)
            y = model.clip((x + step)[None])[0]
            ry = residual(y[None])[0]
            if float(ry @ ry) < cost:
                x, cost, lam = y, float(ry @ ry), lam * 0.3
                break
            lam *= 10.0
        else:
            break
    return x


def legs_to_ankles(model: BodyModel, states: np.ndarray, ankles: np.ndarray) -> np.ndarray:
    """``states`` ``(K, D)`` with each leg re-solved to put its ankle at ``ankles`` ``(K, 2, 3)`` (left, right).

    The torso stays; the knee bends forward in the plane of the hip-ankle line and the body's forward
    axis (law of cosines on thigh and shin), so a moved pelvis keeps its feet planted: bending over
    folds the hips, coming down folds the knees. An ankle out of reach leaves the leg pointing at it.
    """
    states = np.array(np.atleast_2d(states), float)
    d = model.dimensions
    a, b = d.thigh, d.shin
    joints = model.joints(states)
    for k, x in enumerate(states):
        rot = root_rotation(x[3], x[4], x[5])
        for j, side in enumerate("lr"):
            hip = joints[k, _K[f"{side}_hip"]]
            v = ankles[k, j] - hip
            dist = float(np.clip(np.linalg.norm(v), 1e-6, a + b - 1e-6))
            n = v / max(np.linalg.norm(v), 1e-9)
            fwd = rot[:, 0] - n * (rot[:, 0] @ n)
            if np.linalg.norm(fwd) < 1e-3:
                fwd = rot[:, 2] - n * (rot[:, 2] @ n)
            fwd /= np.linalg.norm(fwd)
            cos_h = np.clip((a * a + dist * dist - b * b) / (2 * a * dist), -1.0, 1.0)
            knee = hip + a * (cos_h * n + np.sqrt(1.0 - cos_h**2) * fwd)
            ankle = knee + b * (hip + dist * n - knee) / max(np.linalg.norm(hip + dist * n - knee), 1e-9)
            _set_leg(model, x, rot, hip, knee, ankle, side)
    return model.clip(states)

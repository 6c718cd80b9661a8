"""Body configurations from a 3D head and hands (the IK of Fontmarty et al., ICIP 2008, 3.1).

The importance function of the paper draws particles around configurations
``x^D`` "computed from 3D possible positions of head and hands thanks to an
analytical Inverse-Kinematics algorithm", which the paper does not detail.

Maths and choices
-----------------
* Torso. The torso, neck and head are rigid, so
  ``head = root + R_root e_z (torso + neck_to_head)``: given the head and the
  torso's pitch and roll, the root follows, its height included. The torso is
  taken upright (pitch = roll = 0) or, with a previous estimate, with that
  estimate's pitch and roll (a slow-changing lean): three points cannot fix a
  lean together with two 3-DOF arms.
* Yaw. With both hands more than 10 cm apart horizontally, the body's
  left axis is taken along the horizontal ``l_hand - r_hand`` (the labels
  say which side is left); if the hands' mid-point then lies more than
  10 cm *behind* the head (crossed arms, hands behind the back) the opposite
  yaw is added, as a second hypothesis. The previous yaw is always added
  when a previous state is given (one hand raised forward and one hanging
  tilts the hand-hand line, and the previous yaw is then the better guess).
  Without both hands and without a previous state, ``n_yaw`` yaws are
  sampled uniformly.
  The depth-mirrored explanation of the same hands (labels swapped, body
  turned by pi) measured worse as extra candidates (``mirror``,
  docs/decisions/removed.md): the labelling emits both assignments already.
* Arms: :func:`~ambicap.ik.arm.two_link_arm` from the shoulder that the torso
  hypothesis places, the swivel sampled at ``n_swivel`` values spread over
  ``swivel_range`` (default -0.3 .. 1.2 rad: a little inwards to well
  outwards, where elbows are), the same swivel for both arms (mirror
  symmetric: pairing all combinations would square the count without
  better coverage), plus the previous swivel of each arm when a previous
  state is given. The previous twist is the hint for a straight arm.
* A missing hand keeps the previous estimate's arm angles (or the prior's);
  the legs always come from the previous estimate or the prior.
* Candidates are returned sorted by their forward-kinematics hand error
  (verification by FK), best first, all inside the joint limits.

K = n_yaws x (n_swivel + 1 if previous else n_swivel).
"""

from __future__ import annotations

import numpy as np

from ..body import KEYPOINT_INDEX, BodyModel, root_rotation
from .arm import two_link_arm

__all__ = ["ik_candidates", "torso_from_head", "yaw_hypotheses", "swivel_of"]

_HANDS = {"l": KEYPOINT_INDEX["l_hand"], "r": KEYPOINT_INDEX["r_hand"]}


def _yaw_of_left_axis(left: np.ndarray) -> float:
    # Body y (left) = (-sin yaw, cos yaw) in the horizontal plane.
    return float(np.arctan2(-left[0], left[1]))


def yaw_hypotheses(head, l_hand, r_hand, previous_yaw=None, n_yaw: int = 8) -> np.ndarray:
    """Torso yaws (rad) compatible with the head and hands (see the module docstring)."""
    yaws: list[float] = []
    if l_hand is not None and r_hand is not None:
        left = (np.asarray(l_hand, float) - np.asarray(r_hand, float))[:2]
        if np.linalg.norm(left) > 0.10:
            yaw = _yaw_of_left_axis(left)
            yaws.append(yaw)
            mid = 0.5 * (np.asarray(l_hand, float) + np.asarray(r_hand, float))[:2] - np.asarray(head, float)[:2]
            if mid @ np.array([np.cos(yaw), np.sin(yaw)]) < -0.10:
                yaws.append(yaw + np.pi)
    if previous_yaw is not None:
        p = float(previous_yaw)
        if all(abs((p - y + np.pi) % (2 * np.pi) - np.pi) > 0.05 for y in yaws):
            yaws.append(p)
    if not yaws:
        yaws = list(np.linspace(-np.pi, np.pi, n_yaw, endpoint=False))
    return (np.asarray(yaws) + np.pi) % (2 * np.pi) - np.pi


def torso_from_head(model: BodyModel, head, yaw, pitch=0.0, roll=0.0) -> tuple[np.ndarray, np.ndarray]:
    """Root positions ``(K, 3)`` and rotations ``(K, 3, 3)`` that put the head centre at ``head``."""
    yaw = np.atleast_1d(np.asarray(yaw, float))
    pitch = np.broadcast_to(np.asarray(pitch, float), yaw.shape)
    roll = np.broadcast_to(np.asarray(roll, float), yaw.shape)
    R = root_rotation(yaw, pitch, roll)
    d = model.dimensions
    root = np.asarray(head, float)[None] - R[:, :, 2] * (d.torso + d.neck_to_head)
    return root, R


def _shoulders(model: BodyModel, root, R, side):
    d = model.dimensions
    s = 1.0 if side == "l" else -1.0
    local = np.array([0.0, s * d.shoulder_width / 2, d.torso - d.shoulder_drop])
    return root + np.einsum("kij,j->ki", R, local)


def swivel_of(model: BodyModel, state: np.ndarray, side: str) -> float:
    """Swivel angle (rad, convention of :func:`two_link_arm`) of one arm in a state."""
    pose = model.forward(np.atleast_2d(state)[:1])
    j = pose.joints[0]
    R = pose.rotations[0, 0]
    s = 1.0 if side == "l" else -1.0
    sh = j[KEYPOINT_INDEX[f"{side}_shoulder"]]
    el = j[KEYPOINT_INDEX[f"{side}_elbow"]]
    ha = j[_HANDS[side]]
    n = ha - sh
    n /= max(np.linalg.norm(n), 1e-12)
    down = -R[:, 2]
    u = down - n * (down @ n)
    if np.linalg.norm(u) < 0.1:
        back = -R[:, 0]
        u = back - n * (back @ n)
    u /= max(np.linalg.norm(u), 1e-12)
    w = np.cross(n, u)
    if w @ (s * R[:, 1]) < 0:
        w = -w
    r = el - sh
    r -= n * (r @ n)
    return float(np.arctan2(r @ w, r @ u))


def _solve(model, head, hands, base, yaws, pitch, roll, sw):
    """All swivel combinations for each yaw; returns states (len(yaws) * n_sw, D) and FK hand errors."""
    n_sw = len(sw["l"])
    yaw_k = np.repeat(yaws, n_sw)
    root, R = torso_from_head(model, head, yaw_k, pitch, roll)
    k = len(yaw_k)
    out = np.tile(base, (k, 1))
    out[:, 0:3] = root
    out[:, 3] = yaw_k
    out[:, 4] = pitch
    out[:, 5] = roll
    for side in "lr":
        if hands[side] is None:
            continue
        i0 = model.dof_index[f"{side}_shoulder_abd"]
        out[:, i0 : i0 + 4] = two_link_arm(
            model,
            side,
            R,
            _shoulders(model, root, R, side),
            hands[side],
            np.tile(sw[side], len(yaws)),
            base[i0 + 2],
            base[i0 : i0 + 3],
        )
    out = model.clip(out)
    joints = model.forward(out).joints
    err = np.zeros(k)
    for side in "lr":
        if hands[side] is not None:
            err = np.maximum(err, np.linalg.norm(joints[:, _HANDS[side]] - hands[side], axis=1))
    return out, err


def ik_candidates(
    model: BodyModel,
    head,
    l_hand=None,
    r_hand=None,
    previous: np.ndarray | None = None,
    prior: np.ndarray | None = None,
    n_swivel: int = 5,
    swivel_range: tuple[float, float] = (-0.3, 1.2),
    n_yaw: int = 8,
    yaw_offsets=(0.0, -0.2, 0.2, -0.4, 0.4, -0.6, 0.6, -0.8, 0.8, -1.0, 1.0),
    rng: np.random.Generator | int | None = None,
    return_error: bool = False,
):
    """Candidate configurations ``(K, D)`` for a labelled head/hands hypothesis.

    Parameters
    ----------
    model : the body model.
    head : (3,) head centre (world, m).
    l_hand, r_hand : (3,) hand centres or None when not detected.
    previous : (D,) previous estimate (lean, yaw, missing arms, legs, swivels).
    prior : (D,) prior/default state (missing arms and legs without a
        previous estimate); defaults to ``model.default_state()``.
    n_swivel : swivel samples per arm.
    swivel_range : (min, max) swivel (rad, 0 = elbow down, + = outwards).
    n_yaw : yaws sampled when neither both hands nor a previous yaw fix it.
    yaw_offsets : offsets (rad) tried around each yaw hypothesis; the one
        whose arms reach the hands best (ties: the smallest offset) is kept.
    rng : when given, the swivel samples are jittered within their spacing
        (stratified), so that successive frames do not reuse the same grid.
    return_error : also return each candidate's FK hand error (m), ``(K,)``
        (the larger of the two hands; 0 when no hand is given).

    Returns
    -------
    (K, D) states inside the joint limits, best FK hand fit first.
    """
    head = np.asarray(head, float).reshape(3)
    hands = {
        "l": None if l_hand is None else np.asarray(l_hand, float).reshape(3),
        "r": None if r_hand is None else np.asarray(r_hand, float).reshape(3),
    }
    base = model.default_state() if prior is None else np.asarray(prior, float).copy()
    if previous is not None:
        previous = np.asarray(previous, float)
        base = previous.copy()
    pitch = 0.0 if previous is None else previous[4]
    roll = 0.0 if previous is None else previous[5]
    yaws = yaw_hypotheses(head, hands["l"], hands["r"], None if previous is None else previous[3], n_yaw)

    swivels = np.linspace(swivel_range[0], swivel_range[1], max(n_swivel, 1))
    if n_swivel == 1:
        swivels = np.array([0.5 * (swivel_range[0] + swivel_range[1])])
    if rng is not None and n_swivel > 1:
        rng = np.random.default_rng(rng)
        step = swivels[1] - swivels[0]
        swivels = swivels + (rng.random(len(swivels)) - 0.5) * step
    sw = {"l": swivels, "r": swivels}
    if previous is not None:
        sw = {side: np.append(swivels, swivel_of(model, previous, side)) for side in "lr"}
    n_sw = len(sw["l"])

    # Refine each yaw hypothesis: the hand-hand line is a rough cue, so the
    # offset (from yaw_offsets) whose best swivel reaches the hands best wins,
    # ties going to the smallest offset.
    offsets = np.asarray(yaw_offsets, float) if any(h is not None for h in hands.values()) else np.zeros(1)
    trial = (yaws[:, None] + offsets[None]).ravel()
    out, err = _solve(model, head, hands, base, trial, pitch, roll, sw)
    score = err.reshape(len(trial), n_sw).min(1) + 0.01 * np.abs(np.tile(offsets, len(yaws)))
    best = score.reshape(len(yaws), len(offsets)).argmin(1)
    keep = np.arange(len(yaws)) * len(offsets) + best
    rows = (keep[:, None] * n_sw + np.arange(n_sw)[None]).ravel()
    out, err = out[rows], err[rows]
    order = np.argsort(err, kind="stable")
    if return_error:
        return out[order], err[order]
    return out[order]

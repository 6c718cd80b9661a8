r"""IK candidates that keep the feet on the floor when the head is low (bending over, crouching).

:func:`~ambicap.ik.ik_candidates` places the root below the head along an
upright torso (or the previous estimate's lean) and takes the legs from the
previous estimate or the prior. When the subject bends to the floor, that
drives the pelvis, and the feet with it, through the floor (ankles 20-50 cm
below it on the ``reach`` scene with ground-truth cues), and nothing in the
filter's proposals offers the stooping or crouching body the images show.

Maths
-----
World floor ``Z = z_f``; a standing foot has its ankle ``h_a`` above it. The
head centre is ``L_t = torso + neck_to_head`` from the root (pelvis) along the
torso axis, pitched forward by ``p``; straight vertical legs put the pelvis at
``z_f + H_hip`` (``hip_height``). With the head at height ``z_h``:

* **stoop** (straight legs): ``cos p = (z_h - z_f - H_hip) / L_t``, the hips
  flexed by ``p`` so that the thighs stay vertical;
* **crouch** (torso as it was, pitch ``p_0``): the pelvis must come down by
  ``delta = z_f + H_hip - (z_h - L_t cos p_0)``; thigh and shin of about
  equal length folded by ``theta`` each (hip flexion ``theta + p_0``, knee
  ``2 theta``) shorten the leg by ``(thigh + shin)(1 - cos theta)``, so
  ``cos theta = 1 - delta / (thigh + shin)``;
* **half**: the pitch half the stoop's, the rest crouched.

Each variant is handed back to :func:`~ambicap.ik.ik_candidates` as the
``previous`` state, which re-solves the arms for its torso (yaw from the
hands, swivels sampled) and keeps its legs and lean. Only when the best IK
candidate has its lower ankle more than ``tolerance`` below its standing
height are they made; then they come first.
"""

from __future__ import annotations

import numpy as np

from ..body import KEYPOINT_INDEX, BodyModel
from .solver import ik_candidates

__all__ = ["floor_candidates", "support_height"]

_ANKLES = [KEYPOINT_INDEX["l_ankle"], KEYPOINT_INDEX["r_ankle"]]


def support_height(model: BodyModel, states: np.ndarray, floor_z: float = 0.0) -> np.ndarray:
    """Lower ankle's height above its standing height, ``(K,)`` m (0: a foot flat on the floor)."""
    joints = model.joints(np.atleast_2d(states))
    return joints[:, _ANKLES, 2].min(axis=1) - floor_z - model.dimensions.ankle_height


def _legs(model: BodyModel, state: np.ndarray, pitch: float, fold: float) -> np.ndarray:
    """``state`` with the torso pitched by ``pitch`` and both legs folded by ``fold`` under vertical thighs."""
    x = state.copy()
    x[model.dof_index["root_pitch"]] = pitch
    for side in "lr":
        x[model.dof_index[f"{side}_hip_abd"]] = 0.0
        x[model.dof_index[f"{side}_hip_twist"]] = 0.0
        x[model.dof_index[f"{side}_hip_flex"]] = pitch + fold
        x[model.dof_index[f"{side}_knee"]] = 2.0 * fold
    return model.clip(x[None])[0]


def floor_candidates(
    model: BodyModel,
    head,
    l_hand,
    r_hand,
    candidates: np.ndarray,
    previous: np.ndarray | None = None,
    n_swivel: int = 3,
    rng=None,
    floor_z: float = 0.0,
    tolerance: float = 0.05,
    rising: bool = False,
    fractions=(1.0, 0.5),
) -> np.ndarray:
    """Stooping, crouching and half-way candidates ``(K', D)`` for a low head (module docstring); ``(0, D)``
    when the best of ``candidates`` (IK output, best first) stands on the floor or the model has no legs.

    ``rising``: also when the best candidate's feet are more than ``tolerance`` above the floor (a body
    straightening up under a rising head, its legs still folded as they were). ``fractions``: the
    pitches tried, as fractions of the stoop's (each crouched the rest of the way), besides the best
    candidate's own.
    """
    if model.kind != "full" or len(candidates) == 0:
        return np.zeros((0, model.n_dof))
    best = np.asarray(candidates[0], float)
    support = support_height(model, best, floor_z)[0]
    if support >= -tolerance and not (rising and support > tolerance):
        return np.zeros((0, model.n_dof))
    d = model.dimensions
    z_h = float(np.asarray(head, float)[2]) - floor_z
    L_t = d.torso + d.neck_to_head
    p_max = model.upper[model.dof_index["root_pitch"]] - 0.1
    p_stoop = float(np.arccos(np.clip((z_h - d.hip_height) / L_t, np.cos(p_max), 1.0)))
    leg = d.thigh + d.shin
    variants = []
    for pitch in (*(f * p_stoop for f in fractions), float(best[model.dof_index["root_pitch"]])):
        drop = d.hip_height - (z_h - L_t * np.cos(pitch))
        fold = float(np.arccos(np.clip(1.0 - max(drop, 0.0) / leg, -1.0, 1.0)))
        variants.append(_legs(model, best, pitch, fold))
    out = [ik_candidates(model, head, l_hand, r_hand, previous=v, n_swivel=n_swivel, rng=rng) for v in variants]
    return np.concatenate(out)

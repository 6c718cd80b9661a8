r"""Searches that resolve the torso and the limbs after the local fit (issue 9).

The local fit (:mod:`ambicap.refine.local`) descends from the filter's
estimate, so a leg that the estimate put on the other leg's silhouette, or
forward where it is behind, or a torso upright where the subject bends over
under the same head, stays there: 400 particles cannot explore 22 DOF
jointly, and a 22-DOF descent does not leave the basin. The fit's cost is,
however, nearly separable by body part: with the torso fixed, a limb's four
angles :math:`q_\ell` move only that limb's model points and capsules. In
the spirit of partitioned sampling (J. MacCormick and M. Isard,
*Partitioned sampling, articulated objects, and interface-quality hand
tracking*, ECCV 2000) and of the hierarchical search of J. Deutscher and I.
Reid (*Articulated body motion capture by stochastic search*, IJCV 61,
2005), but deterministic, and torso first, then each limb:

**Torso** (:func:`torso_search`, ``torso_search``): the fit :math:`x^*` with
the root pitched by each of ``torso_pitches`` about the head centre (the
head stays on its cue, the thighs keep their direction in the world, the
arms are re-solved to their hands, :func:`torso_starts`), and each of those
with its feet planted at the support's height (the track's lower foot; the
knees folding as the pelvis comes down, straightening as it rises), is scored by the
fit's cost without its prior :math:`E` (:meth:`LocalRefiner.cost`); the
cheapest, when cheaper than :math:`x^*`, is fitted by a few full-state
steps and replaces :math:`x^*` when :math:`E < (1 - m) E(x^*)` (margin
:math:`m` = ``limb_margin``).

**Limbs** (:func:`limb_search`, ``limb_search``, ``limb_parts``), each limb
with the torso and the other limbs at :math:`x^*`:

1. starts (:func:`limb_starts`): for a leg a grid over hip abduction, hip
   flexion (about the torso's pitch, so the same thigh directions in the
   world for a body bent over) and knee (:data:`LEG_GRID`, twist as fitted) and the other leg's
   angles (the parametrisation is mirror-symmetric, so equal values are the
   mirror pose); for an arm the elbow swivelled about the shoulder-hand axis
   (:data:`ARM_SWIVELS`) with the hand kept (:func:`ambicap.ik.two_link_arm`);
2. each start is scored by the limb's **part cost** (:class:`PartCost`):
   the model-in-silhouette residuals of the limb's own points, the
   coverage residual of every foreground sample with its distance the nearer
   of the limb's capsules and of the rest's (computed once), and the joint
   terms. Its differences between two limb configurations are those of
   :math:`E` (up to the coverage's depth scale), at a fraction of a full
   evaluation: a row costs the limb's 3 capsules, not 16;
3. the ``limb_refine`` cheapest starts are fitted over the limb's angles by
   Levenberg-Marquardt on the part cost, all in one cloud
   (:func:`multi_start_lm`, ``limb_steps`` trial steps, no prior: a start is
   no belief about the limb);
4. the best replaces :math:`q_\ell` when it lowers :math:`E` by more than
   :math:`m E(x^*)`, so that an ambiguous view leaves the fit as it was.

Limbs changed together are kept together only if that beats the best single
change (two legs may claim the same silhouette). The refiner then takes
``limb_polish`` full-state steps with its prior at the new angles.

**Plausibility** (``thigh_rise_max``): no leg start, and no refined leg, may
raise its thigh more than 20 deg above the horizontal unless the fit had it
there (:func:`thigh_elevation`): with wrong cues a leg searched on its own
otherwise folds up onto foreground that the misplaced arms leave uncovered.

**When** (``search_trigger`` :math:`t`, :meth:`LocalRefiner._schedule`):
limb :math:`\ell`'s share :math:`E_\ell` of the fit's cost
(:func:`limb_costs`: its own points' silhouette residuals and the coverage
residuals of the samples nearest to its capsules) is compared with its
median :math:`\tilde E_\ell` over the last ``search_history`` calls; the
limb is searched when :math:`E_\ell > t \tilde E_\ell`, on its turn (every
``limb_every``-th call, limbs staggered), and after a jump of the estimate
(a re-initialisation); the torso likewise on the whole cost. Searching is
then the exception: most frames pay only for :func:`segment_distances`.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ambicap.body import KEYPOINT_INDEX
from ambicap.ik import swivel_of, torso_from_head, two_link_arm
from ambicap.ik.keypoints import legs_to_ankles

from ._kernels import each_capsule_distances, part_residuals

#: Grid of the leg starts: hip abduction, hip flexion, knee (rad); the twist stays as fitted.
LEG_GRID = ((-0.1, 0.35, 0.8), (-0.5, 0.0, 0.5, 1.0, 1.6), (0.1, 0.9, 1.8))
#: Elbow swivels (rad about the shoulder-hand axis, 0 = elbow down, + = outwards) of the arm starts,
#: each with the hand where the fit put it (:func:`ambicap.ik.two_link_arm`).
ARM_SWIVELS = (-0.8, -0.3, 0.2, 0.7, 1.2, 1.7, 2.3)

_ANKLES = [KEYPOINT_INDEX["l_ankle"], KEYPOINT_INDEX["r_ankle"]]

_LIMBS = {
    "legs": (("hip_abd", "hip_flex", "hip_twist", "knee"), ("thigh", "shin", "foot")),
    "arms": (("shoulder_abd", "shoulder_flex", "shoulder_twist", "elbow"), ("upper_arm", "forearm", "hand")),
}


@dataclass(frozen=True)
class Limb:
    """One limb of the search: its side and kind, DOFs (4,), the other side's, and its segments."""

    side: str
    kind: str  # "legs" or "arms"
    dofs: np.ndarray
    other: np.ndarray
    segments: np.ndarray


@dataclass(frozen=True, eq=False)
class FitGeometry:
    """What the searches read of the local fit's model (:attr:`LocalRefiner.geometry
    <ambicap.refine.LocalRefiner.geometry>`), fixed when the refiner is built.

    local : (M, 3) the fit's surface points, each in its segment's frame (m).
    segment : (M,) the segment index of each point.
    length : (S,) segment lengths (m).
    r0, r1 : (S,) capsule radii (m) at each segment's origin and end (the mean of an elliptic section's semi-axes).
    sigma_x : (D,) standard deviations of the fit's prior (m for the translations, rad for the angles).
    lower, upper : (D,) the solver's bounds (the joint limits; none on a circular DOF).
    limbs : the :class:`Limb` s searched (``RefineConfig.limb_parts``).
    """

    local: np.ndarray
    segment: np.ndarray
    length: np.ndarray
    r0: np.ndarray
    r1: np.ndarray
    sigma_x: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    limbs: tuple[Limb, ...]


def limb_dofs(model, parts) -> list[Limb]:
    """The :class:`Limb` of each side for each of ``parts`` (``"legs"``, ``"arms"``) that the model has."""
    out = []
    for part in parts:
        if part not in _LIMBS:
            raise ValueError(f"limb_parts: unknown limb {part!r} (choose from {sorted(_LIMBS)})")
        names, segments = _LIMBS[part]
        if any(f"l_{n}" not in model.dof_index for n in names):
            continue
        for side, other in (("l", "r"), ("r", "l")):
            out.append(
                Limb(
                    side,
                    part,
                    np.array([model.dof_index[f"{side}_{n}"] for n in names]),
                    np.array([model.dof_index[f"{other}_{n}"] for n in names]),
                    np.array([model.segment_names.index(f"{side}_{n}") for n in segments]),
                )
            )
    return out


def limb_starts(model, x: np.ndarray, limb: Limb, leg_grid=None) -> np.ndarray:
    """Starts ``(G, D)`` for one limb, every other DOF at ``x`` (module docstring), clipped to the limits.

    Legs: the grid :data:`LEG_GRID` (twist as in ``x``) and the other leg's angles. Arms: the swivels
    :data:`ARM_SWIVELS` with the hand kept where ``x`` has it.
    """
    dofs = limb.dofs
    if limb.kind == "legs":
        # Hip flexions about the torso's pitch: the grid's thigh directions are the same in the world for
        # a body bent over or crouching as for one standing (a thigh vertical under a torso at 80 degrees
        # has its hip flexed by 80 degrees).
        pitch = max(float(x[model.dof_index["root_pitch"]]), 0.0)
        grid = np.array([(a, f + pitch, x[dofs[2]], k) for a, f, k in itertools.product(*(leg_grid or LEG_GRID))])
        values = np.vstack([grid, x[limb.other][None]])
    else:
        pose = model.forward(x[None])
        joints = pose.joints[0]
        k = len(ARM_SWIVELS)
        values = two_link_arm(
            model,
            limb.side,
            np.repeat(pose.rotations[:1, 0], k, axis=0),
            joints[KEYPOINT_INDEX[f"{limb.side}_shoulder"]],
            joints[KEYPOINT_INDEX[f"{limb.side}_hand"]],
            np.array(ARM_SWIVELS),
            x[dofs[2]],
        )
    starts = np.repeat(x[None], len(values), axis=0)
    starts[:, dofs] = np.clip(values, model.lower[dofs], model.upper[dofs])
    return starts


class PartCost:
    """The fit's cost restricted to what the limbs' angles change, about a base state ``x`` (module docstring).

    For a cloud that differs from ``x`` in the angles of ``limbs`` only: the model-in-silhouette
    residuals of those limbs' points (the other points' are constant), the coverage residual of every
    foreground sample with its distance the nearer of the limbs' capsules and the rest's (the rest's
    computed once, at ``x``), the joint residuals (keypoints, head and hands, floor) and the prior on
    the limbs' angles. The coverage's depth scale is the base state's (a limb moves the median depth
    of the model's points by its share only). Differences of this cost between two such states equal
    those of :meth:`LocalRefiner.cost` up to that scale (``tests/test_limbs.py``).
    """

    def __init__(self, refiner, x: np.ndarray, context, limbs: list[Limb], base=None):
        self.refiner, self.context = refiner, context
        cameras = context[0]
        self.segments = np.concatenate([limb.segments for limb in limbs])
        self.dofs = np.concatenate([limb.dofs for limb in limbs])
        mask = np.isin(refiner.geometry.segment, self.segments)
        self.local, self.segment = refiner.geometry.local[mask], refiner.geometry.segment[mask]
        self.n_points = len(mask)  # the fit divides by the square root of all its points
        rest = np.setdiff1d(np.arange(len(refiner.model.segment_names)), self.segments)
        # per camera: (depth scale, distances of the samples to the rest's capsules (Ns,))
        base = base if base is not None else segment_distances(refiner, x, context)
        self.base = [(zbar, np.min(d[rest], axis=0)) for (zbar, d), _ in zip(base, cameras)]

    def residuals(self, states: np.ndarray, reference: np.ndarray) -> np.ndarray:
        """Residuals ``(K, R)`` (the prior's last, one per limb angle); ``reference`` (D,) or (K, D)."""
        refiner = self.refiner
        cfg = refiner.config
        cameras, observation, targets, keypoints = self.context
        pose = refiner.model.forward(states)
        world = refiner.model.to_world(pose, self.local, self.segment)
        org, ends = _ends(refiner, pose)
        seg = self.segments
        a3, b3, r0, r1 = org[:, seg], ends[:, seg], refiner.geometry.r0[seg], refiner.geometry.r1[seg]
        out = []
        for cam, (zbar, rest_d) in zip(cameras, self.base):
            r_sil, r_cov = part_residuals(
                cam.distance, observation.camera_vector(cam.index), world, a3, b3, r0, r1, cam.samples, rest_d,
                zbar, self.n_points, cfg.sigma_silhouette, cfg.sigma_coverage,
            )  # fmt: skip
            out.append(r_sil)
            if len(cam.samples):
                out.append(r_cov)
        out.extend(refiner.joint_residuals(refiner.joint_points(pose), observation, targets, keypoints))
        reference = np.broadcast_to(reference, states.shape)
        out.append((states[:, self.dofs] - reference[:, self.dofs]) / refiner.geometry.sigma_x[self.dofs])
        k = states.shape[0]
        return np.concatenate([r.reshape(k, -1) for r in out], axis=1)

    def cost(self, states: np.ndarray) -> np.ndarray:
        """Cost ``(K,)`` without the prior."""
        states = np.atleast_2d(states)
        return np.sum(self.residuals(states, states)[:, : -len(self.dofs)] ** 2, axis=1)


def segment_distances(refiner, x: np.ndarray, context) -> list[tuple[float, np.ndarray]]:
    """Per camera: the median depth (m) of the model points at ``x`` and each sample's distance (px) to each
    segment's capsule, ``(S, Ns)``."""
    model = refiner.model
    cameras, observation = context[0], context[1]
    pose = model.forward(x[None])
    world = model.to_world(pose, refiner.geometry.local, refiner.geometry.segment)
    org, ends = _ends(refiner, pose)
    out = []
    for cam in cameras:
        cp = observation.camera_vector(cam.index)
        _, z = observation.rig[cam.index].project(world, return_depth=True)
        per = each_capsule_distances(cp, org[0], ends[0], refiner.geometry.r0, refiner.geometry.r1, cam.samples)
        out.append((float(np.median(np.abs(z))), per))
    return out


def _ends(refiner, pose):
    rot, org = refiner.model.segment_frames(pose)
    return org, org + rot[..., :, 2] * refiner.geometry.length[None, :, None]


def multi_start_lm(part: PartCost, starts: np.ndarray, dofs: np.ndarray, steps: int, step: float = 1e-3):
    """Levenberg-Marquardt from each start ``(n, D)`` over its own angles ``dofs`` ``(n, d)``, all in one cloud.

    The solver of :meth:`LocalRefiner.solve` (forward differences, Marquardt's diagonal damping, each
    trial evaluated with its Jacobian), run for ``steps`` trial steps per start, each start with its own
    damping, on the cost without the prior. Returns the states ``(n, D)`` and their costs without the prior ``(n,)``.
    """
    refiner = part.refiner
    n, d = dofs.shape
    rows = np.arange(n)[:, None]
    lower, upper = refiner.geometry.lower[dofs], refiner.geometry.upper[dofs]
    reference = np.repeat(starts, d + 1, axis=0)
    n_prior = len(part.dofs)

    def batch(x):
        h = np.where(x[rows, dofs] + step > upper, -step, step)  # inwards at an upper bound
        cloud = np.repeat(x, d + 1, axis=0).reshape(n, d + 1, -1)
        cloud[rows, 1 + np.arange(d)[None], dofs] += h
        # Without the prior: a start of the grid is no belief about the limb, only a place to descend from.
        rs = part.residuals(cloud.reshape(n * (d + 1), -1), reference)[:, :-n_prior].reshape(n, d + 1, -1)
        return rs[:, 0], np.swapaxes((rs[:, 1:] - rs[:, :1]) / h[..., None], 1, 2)  # (n, R), (n, R, d)

    x = starts.copy()
    r, jac = batch(x)
    cost = np.sum(r * r, axis=1)
    damping = np.full(n, 1e-2)
    for _ in range(steps):
        g = np.einsum("nrd,nr->nd", jac, r)
        hess = np.einsum("nrd,nre->nde", jac, jac)
        diag = np.einsum("ndd->nd", hess) + 1e-9
        dx = np.linalg.solve(hess + damping[:, None, None] * (diag[:, :, None] * np.eye(d)), -g[..., None])[..., 0]
        x_new = x.copy()
        x_new[rows, dofs] = np.clip(x[rows, dofs] + dx, lower, upper)
        r_new, jac_new = batch(x_new)
        cost_new = np.sum(r_new * r_new, axis=1)
        ok = cost_new < cost
        x[ok], r[ok], jac[ok], cost[ok] = x_new[ok], r_new[ok], jac_new[ok], cost_new[ok]
        damping = np.where(ok, np.maximum(damping / 3.0, 1e-6), damping * 5.0)
    return x, cost


def limb_costs(refiner, r: np.ndarray, context, base) -> tuple[np.ndarray, float]:
    """Each limb's own share of the fit's cost ``(L,)`` and the whole cost without the prior, at a state ``x``.

    ``r``: the fit's residuals at ``x`` ``(R,)`` (the prior's D last, :meth:`LocalRefiner.residuals`).

    A limb's share: the squared model-in-silhouette residuals of its own points and the squared
    coverage residuals of the foreground samples whose nearest capsule is one of its segments
    (``base``: :func:`segment_distances` at ``x``). A leg on the other leg's silhouette leaves that
    silhouette's far part uncovered, nearest to it; a limb off the silhouette has its points outside.
    """
    cameras = context[0]
    sq = r * r
    seg_of = np.zeros(len(refiner.model.segment_names), int) - 1
    for i, limb in enumerate(refiner.geometry.limbs):
        seg_of[limb.segments] = i
    out = np.zeros(len(refiner.geometry.limbs))
    n_pts, row = len(refiner.geometry.segment), 0
    for cam, (_, d) in zip(cameras, base):
        owner = seg_of[refiner.geometry.segment]
        keep = owner >= 0
        np.add.at(out, owner[keep], sq[row : row + n_pts][keep])
        row += n_pts
        if len(cam.samples):
            owner = seg_of[np.argmin(d, axis=0)]
            keep = owner >= 0
            np.add.at(out, owner[keep], sq[row : row + len(cam.samples)][keep])
            row += len(cam.samples)
    return out, float(np.sum(sq[: len(sq) - len(refiner.geometry.sigma_x)]))


def limb_search(refiner, x: np.ndarray, context, limbs=None, base=None, cost=None) -> np.ndarray | None:
    """``x`` with limbs' angles replaced where the search (module docstring) finds clearly cheaper ones.

    ``limbs``: the :class:`Limb` s searched (all of the refiner's when None); ``base``
    (:func:`segment_distances` at ``x``) and ``cost`` (the fit's cost at ``x``) when already computed.
    Returns None when no limb changed.
    """
    cfg = refiner.config
    # The margin is a fraction of the whole cost (the per-part cost leaves out constant terms).
    cost = float(refiner.cost(x, context)[0]) if cost is None else cost
    margin = cfg.limb_margin * cost
    best = x.copy()
    changed = []
    base = segment_distances(refiner, x, context) if base is None else base
    for limb in refiner.geometry.limbs if limbs is None else limbs:
        # Each limb on its own, the others at x: its rows evaluate only its own points and capsules.
        part = PartCost(refiner, x, context, [limb], base)
        starts = limb_starts(refiner.model, x, limb, cfg.leg_grid)
        costs = part.cost(np.vstack([x[None], starts]))
        costs[1:][_raised(refiner, x, starts, limb)] = np.inf
        picked = starts[np.argsort(costs[1:])[: cfg.limb_refine]]
        dofs = np.repeat(limb.dofs[None], len(picked), axis=0)
        refined, refined_cost = multi_start_lm(part, picked, dofs, cfg.limb_steps, cfg.step)
        refined_cost[_raised(refiner, x, refined, limb)] = np.inf
        k = int(np.argmin(refined_cost))
        if refined_cost[k] < costs[0] - margin:
            best[limb.dofs] = refined[k, limb.dofs]
            changed.append((refined_cost[k] - costs[0], limb, refined[k]))
    if not changed:
        return None
    if len(changed) > 1:
        # Each limb was searched with the others at x; keep the combination only if it is cheaper
        # than the best single change (two legs may claim the same silhouette).
        single = min(changed, key=lambda c: c[0])
        one = x.copy()
        one[single[1].dofs] = single[2][single[1].dofs]
        both = refiner.cost(np.stack([best, one]), context)
        if both[1] < both[0]:
            best = one
    return best


def thigh_elevation(model, states: np.ndarray, side: str) -> np.ndarray:
    """Angle (rad) of the hip-to-knee direction above the horizontal (world Z up), ``(K,)``."""
    joints = model.joints(states)
    v = joints[:, KEYPOINT_INDEX[f"{side}_knee"]] - joints[:, KEYPOINT_INDEX[f"{side}_hip"]]
    return np.arcsin(np.clip(v[:, 2] / np.maximum(np.linalg.norm(v, axis=1), 1e-9), -1.0, 1.0))


def _raised(refiner, x: np.ndarray, states: np.ndarray, limb: Limb) -> np.ndarray:
    """Which of ``states`` (K, D) raise ``limb``'s thigh above ``thigh_rise_max`` and above its elevation at ``x``.

    With wrong image cues the rest of the body can be off the subject, and a leg searched on its own
    then finds its cheapest place on whatever foreground is left, folded up onto the arms' silhouette
    (docs/decisions/refinement.md, "Searching only what needs it"). A thigh above the horizontal is rare
    in the benchmark motions; the search may not go there, a descent still may (the guard refuses the
    search's jumps only). Legs only; all False for an arm.
    """
    limit = refiner.config.thigh_rise_max
    if limb.kind != "legs" or limit is None:
        return np.zeros(len(states), bool)
    up = thigh_elevation(refiner.model, states, limb.side)
    return (up > limit) & (up > thigh_elevation(refiner.model, x[None], limb.side)[0])


def torso_starts(model, x: np.ndarray, pitches, planted: float | None = None) -> np.ndarray:
    """``x`` with the torso pitched by each of ``pitches`` (rad) about the head centre, ``(P, D)``.

    The head stays where it is (:func:`ambicap.ik.torso_from_head`), the thighs keep their direction in
    the world (each hip flexion changed by the pitch), and each arm is re-solved to keep its hand at
    the same swivel (:func:`ambicap.ik.two_link_arm`; where the moved shoulder can no longer reach the
    hand, the arm points at it). ``planted`` (an ankle height, m): also each of them with the legs
    re-solved to put both ankles at that height (:func:`ambicap.ik.keypoints.legs_to_ankles`), ``(2P, D)``.
    """
    joints = model.joints(x[None])[0]
    pitch = np.clip(x[4] + np.asarray(pitches, float), model.lower[4], model.upper[4])
    root, rot = torso_from_head(model, joints[KEYPOINT_INDEX["head"]], np.full(len(pitch), x[3]), pitch, x[5])
    out = np.repeat(x[None], len(pitch), axis=0)
    out[:, :3], out[:, 4] = root, pitch
    for side in "lr":
        out[:, model.dof_index[f"{side}_hip_flex"]] += pitch - x[4]
    if planted is not None and model.kind == "full":
        # The same torsos with the feet at the support's height (below the moved hips, where the rigid
        # legs put them): the knees fold (crouching) or straighten (rising) to reach it.
        ankles = model.joints(out)[:, _ANKLES]
        ankles[:, :, 2] = planted
        out = np.vstack([out, legs_to_ankles(model, out, ankles)])
        rot = np.concatenate([rot, rot])
        pitch = np.concatenate([pitch, pitch])
    shoulders = model.joints(out)
    for side in "lr":
        i0 = model.dof_index[f"{side}_shoulder_abd"]
        out[:, i0 : i0 + 4] = two_link_arm(
            model,
            side,
            rot,
            shoulders[:, KEYPOINT_INDEX[f"{side}_shoulder"]],
            joints[KEYPOINT_INDEX[f"{side}_hand"]],
            np.full(len(pitch), swivel_of(model, x, side)),
            x[i0 + 2],
        )
    return model.clip(out)


def torso_search(refiner, x: np.ndarray, context, support: float | None = None) -> np.ndarray | None:
    """The torso stage before the limbs: the cheapest of :func:`torso_starts`, fitted, if clearly cheaper than ``x``.

    Only the cheapest start is fitted (``limb_polish`` + 1 full-state steps, its prior at the start) and
    only when it costs less than ``x`` before its fit; returns None when ``x`` stays. ``support``: the
    ankles' height where the subject stands (m), for the planted starts (None: the fit's lower ankle).
    """
    cfg = refiner.config
    if support is None and refiner.model.kind == "full":
        support = float(np.min(refiner.model.joints(x[None])[0][_ANKLES, 2]))
    starts = torso_starts(refiner.model, x, cfg.torso_pitches, planted=support)
    costs = refiner.cost(np.vstack([x[None], starts]), context)
    i = int(np.argmin(costs[1:]))
    if not costs[1 + i] < costs[0]:
        return None
    y = refiner.solve(starts[i], starts[i], context, max_nfev=cfg.limb_polish + 1)
    if float(refiner.cost(y, context)[0]) < (1.0 - cfg.limb_margin) * costs[0]:
        return y
    return None

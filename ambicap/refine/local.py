r"""Local refinement: a robust least-squares fit of one state to the frame's evidence.

Given the filter's estimate :math:`\hat x` (m, rad), the refined state is

.. math::

    x^* = \arg\min_{l \le x \le u} \sum_i w_i \, \rho\big(r_i(x)^2\big),

with joint limits :math:`l, u` as bounds, :math:`\rho` the soft-L1 loss
(:math:`\rho(s) = 2(\sqrt{1+s} - 1)`, quadratic near zero, linear for
outliers) applied to each image point and each part on its own, and
residuals, each in units of its own standard deviation (the image terms
weighted by one over their number of points, so that each camera's term is
a mean over its points):

* **model in the silhouette** (the smooth counterpart of 3.2.1): for M model
  surface points :math:`p_m(x)` projected into camera c,
  :math:`r = \mathrm{DT}_c(\pi_c(p_m)) \, z_m / (f_c \sigma_s \sqrt{M})`, where
  :math:`\mathrm{DT}_c` is the Euclidean distance (px) to the nearest
  foreground pixel (0 inside the silhouette) and :math:`z_m / f_c` turns
  pixels into metres at the point's depth;
* **silhouette covered by the model** (the counterpart of 3.2.2): for
  :math:`N_s` foreground samples :math:`s_j` of camera c, the distance (px)
  from :math:`s_j` to the nearest projected segment, each segment drawn as
  the 2D capsule between its projected end centres with the projected radii,
  :math:`r = \max(0, d_j) \, \bar z / (f_c \sigma_c \sqrt{N_s})`;
* **head and hands**: :math:`(J_k(x) - h_k) / \sigma_p` for the 3D positions
  :math:`h_k` of the hypothesis that best agrees with :math:`\hat x` (each
  part gated at ``gate`` metres, left/right taken in the order that fits
  :math:`\hat x` better);
* **learned 2D keypoints** (optional, issue 11: ``observation.cues["keypoints2d"]``):
  for camera c and keypoint j of confidence :math:`w_{cj}`, the pixel residual
  :math:`d = (\pi_c(J_j(x)) - u_{cj}) / s_c` (scale :math:`s_c` a fraction
  ``keypoint_scale`` of the person's size in the image, as in
  :class:`~ambicap.likelihood.KeypointTerm`) enters as the 2-vector
  :math:`d \sqrt{\lambda_k w_{cj} \log(1 + |d|^2) / |d|^2}`, whose square is
  the Cauchy loss :math:`\lambda_k w_{cj} \log(1 + |d|^2)` of the
  likelihood term: one wrong keypoint or camera has a bounded pull. Each
  camera's detection is taken as given or with left and right exchanged,
  whichever fits the start better by the likelihood's swap penalty. The
  heels and toes of a detection that has them are fitted the same way by a
  flat foot on the model's ankle (:func:`~ambicap.likelihood.keypoints.foot_points`,
  weight times ``keypoint_feet_weight``);
* **a prior at the start**: :math:`(x - x_0) / \sigma_x`, which keeps
  directions the images do not constrain where the filter put them; the
  start :math:`x_0` is the estimate :math:`\hat x`, or, for the full model,
  the estimate with the legs exchanged or straight when that costs clearly
  less (the silhouettes confuse a leg forward with the other leg forward).

After the fit, a torso stage and a per-limb search (:mod:`ambicap.refine.limbs`)
look for a clearly cheaper torso pitch and limb configurations that a descent
from the estimate cannot reach (a leg on the other leg's silhouette, a torso
bent over under the same head), and the fit is polished from what they find.

The Jacobian is taken by forward differences, all D perturbed states
evaluated as one ``(D+1, D)`` cloud, and the problem is solved by a few
Levenberg-Marquardt steps (Marquardt's diagonal damping, each step projected
onto the joint limits). Each trial state is evaluated together with its
perturbations, so an accepted step costs one batch and no extra evaluation;
``scipy.optimize.least_squares`` did the same in ten times the time, most of
it in its per-iteration SVD, which a 22-DOF normal-equation solve does not need.

References: C. Sminchisescu and B. Triggs, *Covariance scaled sampling for
monocular 3D body tracking*, CVPR 2001 (each sample paired with a local
optimisation); J. Gall, B. Rosenhahn, T. Brox and H.-P. Seidel, *Optimization
and filtering for human motion capture*, IJCV 87 (2010) (global stochastic
search followed by local optimisation).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ambicap._checks import count, non_negative, positive
from ambicap.body import KEYPOINT_INDEX, BodyModel
from ambicap.body.surface import sample_surface
from ambicap.likelihood import Observation
from ambicap.likelihood.keypoints import cauchy_cost, detection_arrays, model_points

from ._kernels import DistanceImage, camera_residuals
from ._kernels import robust as _robust
from .limbs import FitGeometry, limb_costs, limb_dofs, limb_search, segment_distances, torso_search

_PARTS = ("head", "l_hand", "r_hand")


@dataclass(frozen=True)
class RefineConfig:
    """Settings of :class:`LocalRefiner` (standard deviations in metres and radians)."""

    n_points: int = 200
    n_coverage: int = 150
    sigma_silhouette: float = 0.02
    sigma_coverage: float = 0.03
    sigma_parts: float = 0.03
    sigma_translation: float = 0.10
    sigma_angle: float = 0.35
    gate: float = 0.35
    max_nfev: int = 4  # Levenberg-Marquardt trial steps
    #: Stop once an accepted step lowers the cost by less than this fraction (0: run all trial steps): same
    #: accuracy, a trial step saved (docs/decisions/refinement.md, "Fewer refinement steps when converged").
    ftol: float = 0.01
    step: float = 1e-3
    #: Also start from the legs exchanged and from straight legs, keeping the cheapest start.
    leg_restarts: bool = True
    #: A start replaces the estimate only when it costs less by this fraction.
    restart_margin: float = 0.05
    #: After the fit, search each limb on its own (:mod:`ambicap.refine.limbs`): a grid of starts for the
    #: limb, the best few refined over the limb's angles alone, kept when clearly cheaper. Searched on
    #: every frame it triples the refinement's time, so only what needs it is searched (``search_trigger``;
    #: docs/decisions/refinement.md, "A search that resolves the torso and the limbs").
    limb_search: bool = True
    #: Limbs searched: any of "legs", "arms".
    limb_parts: tuple = ("legs", "arms")
    #: Grid starts refined per limb, their Levenberg-Marquardt trial steps, the margin a limb's new
    #: configuration must beat the fit's by, and the full-state trial steps after a change.
    limb_refine: int = 2
    limb_steps: int = 3
    limb_margin: float = 0.05
    limb_polish: int = 2
    #: Before the limbs, try the torso pitched about the head (:func:`ambicap.refine.limbs.torso_search`).
    #: On with ``limb_search`` (same measurements).
    torso_search: bool = True
    #: The leg grid of the limb search: (hip abductions, hip flexions, knees) in rad; None: ``LEG_GRID``.
    leg_grid: tuple | None = None
    #: The torso stage's pitches (rad) about the fit's, each start also with its feet planted at the
    #: support (:func:`ambicap.refine.limbs.torso_starts`); to +1.2 so that one search reaches a body bent
    #: to the floor from an upright fit (docs/decisions/learned-keypoints.md, "Deep bends and squats").
    torso_pitches: tuple = (-0.8, -0.4, 0.4, 0.8, 1.2)
    #: Search only what needs it (0: every limb and the torso on every searched call). With a trigger
    #: ``t`` > 0, a limb is searched when its own share of the cost (:func:`ambicap.refine.limbs.limb_costs`)
    #: exceeds ``t`` times its median over the last ``search_history`` searched calls, on its turn
    #: (every ``limb_every``-th call, the limbs staggered), and on the first call or after the estimate
    #: jumped (a re-initialisation); the torso likewise on the whole cost, every ``torso_every``-th call.
    #: On by default with ``t`` = 1.5, accuracy first; ``ambicap track --no-search`` turns both searches off
    #: (docs/decisions/refinement.md, "Searching only what needs it", "The searches on by default").
    search_trigger: float = 1.5
    limb_every: int = 16
    torso_every: int = 16
    search_history: int = 15
    #: The limb search may not raise a thigh above the horizontal by more than this (rad; None: no
    #: limit), unless the fit had it higher (:func:`ambicap.refine.limbs.thigh_elevation`).
    thigh_rise_max: float | None = 0.35
    seed: int = 0
    #: Weight of the learned 2D keypoints' Cauchy loss (0: left out); ``keypoint_scale`` its scale
    #: (fraction of the person's image size), ``keypoint_swap`` the cost (in loss units) of taking a
    #: camera's detection with left and right exchanged. 5 rather than the likelihood's 1: with 1 the
    #: silhouettes and the prior held the fit back (docs/decisions/learned-keypoints.md, "Refinement
    #: keypoint weight").
    keypoint_weight: float = 5.0
    keypoint_scale: float = 0.05
    keypoint_min_confidence: float = 0.3
    keypoint_swap: float = 3.0
    #: Factor on the weights of the detected heels and toes (0: left out), as ``KeypointTerm.feet_weight``.
    keypoint_feet_weight: float = 1.0

    def __post_init__(self):
        positive(self, "sigma_silhouette", "sigma_coverage", "sigma_parts", "sigma_translation", "sigma_angle")
        positive(self, "step", "gate", "keypoint_scale")
        non_negative(self, "keypoint_weight", "keypoint_swap", "keypoint_feet_weight", "search_trigger", "limb_margin")
        if not set(self.limb_parts) <= {"legs", "arms"}:
            raise ValueError(f"RefineConfig.limb_parts: choose among 'legs', 'arms', got {self.limb_parts!r}")
        count(self, 1, "limb_every", "torso_every", "search_history", "limb_refine", "limb_steps", "max_nfev")
        count(self, 0, "limb_polish", "n_coverage")
        count(self, 8, "n_points")
        if not (isinstance(self.ftol, int | float) and 0.0 <= self.ftol < 1.0):
            raise ValueError(f"RefineConfig.ftol must be in [0, 1), not {self.ftol!r}")


@dataclass
class _Camera:
    index: int
    focal: float
    distance: DistanceImage  # px to the nearest foreground pixel
    samples: np.ndarray  # (Ns, 2) foreground samples, px


@dataclass
class _Keypoints:
    index: int
    keep: np.ndarray  # (K,) keypoint indices used
    xy: np.ndarray  # (K, 2) px
    w: np.ndarray  # (K,) lambda * confidence
    s: float  # Cauchy scale, px


class LocalRefiner:
    """Refines one state against a frame's :class:`~ambicap.likelihood.Observation` (module docstring).

    Parameters
    ----------
    model : the body model of the states.
    config : the cost's weights and the solver's budget.

    Attributes
    ----------
    geometry : the fit's points, capsules, prior and bounds (:class:`~ambicap.refine.limbs.FitGeometry`),
        which the searches of :mod:`ambicap.refine.limbs` read.
    """

    def __init__(self, model: BodyModel, config: RefineConfig | None = None):
        self.model = model
        self.config = cfg = config or RefineConfig()
        surface = sample_surface(model, cfg.n_points, seed=cfg.seed)
        table = model.segment_table()
        self.geometry = FitGeometry(
            local=surface.local,
            segment=surface.segment,
            length=table["length"],
            # A capsule's radius for an elliptic section: the mean of its semi-axes.
            r0=table["r0"] * (1.0 + table["aspect"]) / 2.0,
            r1=table["r1"] * (1.0 + table["aspect"]) / 2.0,
            sigma_x=np.where(model.is_translation, cfg.sigma_translation, cfg.sigma_angle),
            lower=np.where(model.is_circular, -np.inf, model.lower),
            upper=np.where(model.is_circular, np.inf, model.upper),
            limbs=tuple(limb_dofs(model, cfg.limb_parts)),
        )
        self._feet = [i for i, n in enumerate(model.segment_names) if n.endswith("_foot")]
        self._legs = None
        if model.kind == "full":
            left = [model.dof_index[f"l_{d}"] for d in ("hip_abd", "hip_flex", "hip_twist", "knee")]
            right = [model.dof_index[f"r_{d}"] for d in ("hip_abd", "hip_flex", "hip_twist", "knee")]
            self._legs = (np.array(left), np.array(right))
        self._searches = 0  # searched calls, for the turns of search_trigger
        # limbs', then the torso's
        self._history: list[list[float]] = [[] for _ in range(len(self.geometry.limbs) + 1)]
        self._last: np.ndarray | None = None
        self._present = np.isfinite(model_points(model, model.forward(model.default_state()))[0]).all(1)

    # ---------------------------------------------------------------- evidence
    def _cameras(self, observation: Observation) -> list[_Camera]:
        out = []
        for c, (cam, sil) in enumerate(zip(observation.rig, observation.silhouettes)):
            fg = sil > 0.5
            if not fg.any():
                continue  # a camera that saw nothing says nothing about the pose
            # Over a window around the silhouette, widened to the whole image as soon as a point reads
            # beyond it: the distances are those of the whole image (ambicap.refine._kernels).
            distance = DistanceImage(fg)
            samples = observation.foreground[c]
            if len(samples) > self.config.n_coverage:
                samples = samples[:: int(np.ceil(len(samples) / max(1, self.config.n_coverage)))]
            out.append(_Camera(c, float(cam.K[0, 0]), distance, samples))
        return out

    def _keypoints(self, state: np.ndarray, observation: Observation) -> list[_Keypoints]:
        """Per camera with a detection, its keypoints as given or left/right exchanged, whichever fits ``state``."""
        cfg = self.config
        dets = observation.cues.get("keypoints2d") or []
        if cfg.keypoint_weight <= 0 or not dets:
            return []
        points = self.joint_points(self.model.forward(state))[0]
        out = []
        for c, det in enumerate(dets):
            if det is None:
                continue
            cam = observation.rig[c]
            xy, w, s, swap = detection_arrays(
                det, cfg.keypoint_min_confidence, cfg.keypoint_scale, self._present, cfg.keypoint_feet_weight
            )
            uv, depth = cam.project(points[None, : len(w)], return_depth=True)
            options = []
            for perm, penalty in ((np.arange(len(w)), 0.0), (swap, cfg.keypoint_swap)):
                wp = w[perm] * self._present[: len(w)]
                options.append((float(cauchy_cost(uv, depth, xy[perm], wp, s)[0]) + penalty, perm, wp))
            _, perm, wp = min(options, key=lambda o: o[0])
            keep = np.flatnonzero(wp > 0)
            if len(keep):
                out.append(_Keypoints(c, keep, xy[perm][keep], cfg.keypoint_weight * wp[keep], s))
        return out

    def _targets(self, state: np.ndarray, hypotheses: Sequence) -> dict[str, np.ndarray]:
        """Head and hand positions of the hypothesis closest to ``state``, gated, in the better l/r order."""
        joints = self.model.joints(state)[0]
        here = {p: joints[KEYPOINT_INDEX[p]] for p in _PARTS}
        best: dict[str, np.ndarray] = {}
        best_cost = np.inf
        for h in hypotheses:
            for swap in (False, True):
                left, right = (h.r_hand, h.l_hand) if swap else (h.l_hand, h.r_hand)
                parts = {"head": h.head, "l_hand": left, "r_hand": right}
                kept, cost = {}, 0.0
                for p, pos in parts.items():
                    if pos is None:
                        cost += self.config.gate
                        continue
                    d = float(np.linalg.norm(np.asarray(pos, float) - here[p]))
                    if d <= self.config.gate:
                        kept[p] = np.asarray(pos, float)
                        cost += d
                    else:
                        cost += self.config.gate
                if cost < best_cost:
                    best, best_cost = kept, cost
        return best

    # --------------------------------------------------------------- residuals
    def residuals(
        self,
        states: np.ndarray,
        cameras: list[_Camera],
        observation: Observation,
        targets: dict,
        reference: np.ndarray,
        keypoints: Sequence[_Keypoints] = (),
    ) -> np.ndarray:
        """Residuals ``(K, R)`` of a cloud ``(K, D)`` (module docstring); ``reference`` is (D,) or (K, D)."""
        cfg = self.config
        model = self.model
        states = np.atleast_2d(states)
        k = states.shape[0]
        pose = model.forward(states)
        world = model.to_world(pose, self.geometry.local, self.geometry.segment)  # (K, M, 3)
        rot, org = model.segment_frames(pose)
        ends = org + rot[..., :, 2] * self.geometry.length[None, :, None]  # (K, S, 3)
        out = []
        for cam in cameras:
            cp = observation.camera_vector(cam.index)
            r_sil, r_cov = camera_residuals(
                cam.distance,
                cp,
                world,
                org,
                ends,
                self.geometry.r0,
                self.geometry.r1,
                cam.samples,
                cfg.sigma_silhouette,
                cfg.sigma_coverage,
            )
            out.append(r_sil)
            if len(cam.samples):
                out.append(r_cov)
        out.extend(self.joint_residuals(self.joint_points(pose), observation, targets, keypoints))
        dx = states - reference
        dx[:, self.model.is_circular] = (dx[:, self.model.is_circular] + np.pi) % (2 * np.pi) - np.pi
        out.append(dx / self.geometry.sigma_x)
        return np.concatenate([r.reshape(k, -1) for r in out], axis=1)

    def joint_points(self, pose) -> np.ndarray:
        """What :meth:`joint_residuals` takes: the 17 keypoints, then the foot points when a detection has them."""
        if self.config.keypoint_feet_weight > 0 and self._present.shape[0] > pose.joints.shape[1]:
            return model_points(self.model, pose)
        return pose.joints

    def joint_residuals(self, joints: np.ndarray, observation: Observation, targets: dict, keypoints) -> list:
        """The residuals of the joints ``(K, J, 3)``: learned keypoints (J = 17, or 21 with the foot points of
        :meth:`joint_points`), head and hands (module docstring)."""
        cfg = self.config
        out = []
        for kp in keypoints:
            uv, z = observation.rig[kp.index].project(joints[:, kp.keep], return_depth=True)
            d = np.where((z > 0)[..., None], (uv - kp.xy) / kp.s, 1e3)  # (K, n, 2)
            e2 = np.maximum(np.sum(d * d, axis=-1), 1e-12)
            out.append(d * np.sqrt(kp.w * np.log1p(e2) / e2)[..., None])
        for p, pos in targets.items():
            out.append(_robust((joints[:, KEYPOINT_INDEX[p]] - pos) / cfg.sigma_parts))
        return out

    # ------------------------------------------------------------------ solver
    def refine(
        self, state: np.ndarray, observation: Observation, hypotheses: Sequence = (), support: float | None = None
    ) -> np.ndarray:
        """The refined state ``(D,)`` (m, rad), within the joint limits; ``state`` itself when nothing is seen.

        ``support``: the height (m) of the ankles where the subject stands (the track's lower foot), for the
        torso stage's planted starts (None: the fit's own lower ankle).
        """
        cfg = self.config
        x0 = np.asarray(state, float).reshape(-1)
        cameras = self._cameras(observation)
        keypoints = self._keypoints(x0, observation)
        if not cameras and not keypoints:
            return x0.copy()
        targets = self._targets(x0, hypotheses)
        x = np.clip(x0, self.geometry.lower, self.geometry.upper)
        if cfg.leg_restarts and self._legs is not None:
            x = self._best_start(x, cameras, observation, targets, x0, keypoints)
        # The prior holds the start (the estimate, or the restart that beat it).
        reference = x.copy()
        context = (cameras, observation, targets, keypoints)
        x, r = self.solve(x, reference, context, max_nfev=cfg.max_nfev, full=True)
        torso_on = cfg.torso_search and self.model.kind == "full"
        limbs_on = cfg.limb_search and bool(self.geometry.limbs)
        limbs, base, cost = None, None, None
        if (torso_on or limbs_on) and cfg.search_trigger > 0:
            torso_on, limbs, base, cost = self._schedule(x, r, x0, context, torso_on)
            limbs_on = limbs_on and bool(limbs)
        if torso_on:
            turned = torso_search(self, x, context, support)
            if turned is not None:
                x = reference = turned
                base = cost = None
        if limbs_on:
            searched = limb_search(self, x, context, limbs, base, cost)
            if searched is not None:
                # The prior now holds the limbs where the search put them (the rest at the start).
                reference = np.where(searched != x, searched, reference)
                x = self.solve(searched, reference, context, max_nfev=cfg.limb_polish)
        x[self.model.is_circular] = (x[self.model.is_circular] + np.pi) % (2 * np.pi) - np.pi
        out = self.model.clip(x[None])[0]
        self._last = out
        return out

    def _schedule(self, x: np.ndarray, r: np.ndarray, x0: np.ndarray, context, torso: bool):
        """Whether to search the torso, which limbs, and the shared set-up (``search_trigger``, RefineConfig).

        ``r``: the fit's residuals at ``x`` (the prior's last).
        """
        cfg = self.config
        base = segment_distances(self, x, context)
        shares, cost = limb_costs(self, r, context, base)
        # A first call or a jump of the estimate (a re-initialisation) searches everything.
        fresh = self._last is None or float(np.linalg.norm(x0[:3] - self._last[:3])) > 0.3
        n = self._searches
        self._searches += 1
        due = []
        for i, value in enumerate([*shares, cost]):
            h = self._history[i]
            every = cfg.torso_every if i == len(shares) else cfg.limb_every
            high = len(h) >= 3 and value > cfg.search_trigger * float(np.median(h))
            due.append(fresh or high or (n + i) % every == 0)
            h.append(float(value))
            del h[: -cfg.search_history]
        limbs = [limb for limb, d in zip(self.geometry.limbs, due) if d]
        return torso and due[-1], limbs, base, cost

    def cost(self, states: np.ndarray, context) -> np.ndarray:
        """Image and part cost ``(K,)`` of a cloud, without the prior (each state its own reference)."""
        cameras, observation, targets, keypoints = context
        states = np.atleast_2d(states)
        return np.sum(self.residuals(states, cameras, observation, targets, states, keypoints) ** 2, axis=1)

    def solve(
        self, x: np.ndarray, reference: np.ndarray, context, max_nfev: int, dofs=None, residuals=None, full=False
    ):
        """Levenberg-Marquardt from ``x`` with the prior at ``reference``, over ``dofs`` (all when None).

        ``residuals`` (cloud (K, D), reference -> (K, R)) replaces :meth:`residuals` (a per-part cost).
        Returns the state, and with ``full`` its residuals ``(R,)`` as well.
        """
        cfg = self.config
        cameras, observation, targets, keypoints = context
        if residuals is None:

            def residuals(cloud, reference):
                return self.residuals(cloud, cameras, observation, targets, reference, keypoints)

        dofs = np.arange(len(x)) if dofs is None else np.asarray(dofs)
        lower, upper = self.geometry.lower[dofs], self.geometry.upper[dofs]

        def batch(x):
            """Residuals at ``x`` (R,) and the forward-difference Jacobian there (R, d), one cloud of d + 1."""
            h = np.full(len(dofs), cfg.step)
            # Step inwards at an upper bound so that every perturbed state is feasible.
            h = np.where(x[dofs] + h > upper, -h, h)
            cloud = np.repeat(x[None, :], len(dofs) + 1, axis=0)
            cloud[1 + np.arange(len(dofs)), dofs] += h
            rs = residuals(cloud, reference)
            return rs[0], ((rs[1:] - rs[:1]) / h[:, None]).T

        # Levenberg-Marquardt with Marquardt's diagonal scaling; each trial point is evaluated with
        # its Jacobian in one batch, so an accepted step needs no further evaluation.
        x = x.copy()
        r, jac = batch(x)
        cost = float(r @ r)
        damping = 1e-2
        for _ in range(max_nfev):
            g = jac.T @ r
            hess = jac.T @ jac
            diag = np.diag(hess) + 1e-9
            dx = np.linalg.solve(hess + damping * np.diag(diag), -g)
            x_new = x.copy()
            x_new[dofs] = np.clip(x[dofs] + dx, lower, upper)
            r_new, jac_new = batch(x_new)
            cost_new = float(r_new @ r_new)
            if cost_new < cost:
                converged = cost_new > (1.0 - cfg.ftol) * cost
                x, r, jac, cost = x_new, r_new, jac_new, cost_new
                if converged:
                    break
                damping = max(damping / 3.0, 1e-6)
                if np.all(np.abs(dx) < 1e-4):
                    break
            else:
                damping *= 5.0
        return (x, r) if full else x

    def _leg_starts(self, x: np.ndarray) -> np.ndarray:
        """``x``, ``x`` with the legs exchanged (the parametrisation is mirror-symmetric), and straight legs.

        (Also starting from each leg's hip flexion mirrored or its knee straight was measured worse:
        docs/decisions/refinement.md, "Local refinement".)
        """
        assert self._legs is not None
        left, right = self._legs
        swapped = x.copy()
        swapped[left], swapped[right] = x[right], x[left]
        straight = x.copy()
        straight[left] = straight[right] = 0.0
        straight[left[-1]] = straight[right[-1]] = 0.1
        return np.clip(np.stack([x, swapped, straight]), self.geometry.lower, self.geometry.upper)

    def _best_start(self, x, cameras, observation, targets, reference, keypoints=()) -> np.ndarray:
        """The start of least cost among :meth:`_leg_starts` (the estimate unless another is clearly cheaper).

        The prior term is measured from each start itself, so that the starts compete on the images alone.
        """
        starts = self._leg_starts(x)
        # One cloud; each start is its own reference, so the prior term is zero for all of them.
        costs = np.sum(self.residuals(starts, cameras, observation, targets, starts, keypoints) ** 2, axis=1)
        best = int(np.argmin(costs))
        if best != 0 and costs[best] < (1.0 - self.config.restart_margin) * costs[0]:
            return starts[best]
        return x

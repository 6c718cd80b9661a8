"""The tracker: per-frame cues in, a body estimate out (Fontmarty et al. 2008, fig. 1 pipeline).

For every frame k the tracker

1. turns the silhouettes I_s of all cameras into an :class:`~ambicap.likelihood.Observation`
   (section 3.2: silhouette and dual-silhouette distances, multiplied over the
   cameras);
2. turns each labelled head/hands hypothesis into IK configurations x^D
   (section 3.1) with :func:`ambicap.ik.ik_candidates`, warm-started from the
   previous estimate;
3. runs one step of the chosen filter (:mod:`ambicap.filters`) with the
   likelihood closure and the candidates;
4. reports the weighted mean, the keypoints, and a confidence.

Choices the paper leaves open
-----------------------------
* Dynamics: the Table 2 variances (0.07 m^2, 0.1 rad^2) are per frame of a
  system running at about 1 Hz; at video rate they make the cloud wander
  26 cm a frame. They are scaled by ``dynamics_scale`` (default ``1/fps``,
  i.e. Table 2 read as variances per second of a Brownian motion).
* Prior x_0: a standing template at the point every camera looks at (the
  least-squares intersection of the optical axes), with the Table 2
  variances widened to 0.5 m^2 on the floor position so that a person
  anywhere near the centre of the room is within reach.
* A camera that delivered nothing gets an empty silhouette: its silhouette
  term is then the same for every particle and its dual term is skipped, so
  it carries no information instead of pulling the estimate away.
* No person: when no camera has foreground pixels and no head was found the
  frame gets no estimate; after ``lost_after`` such frames the filter is
  reset and re-initialises from the IK component when the person comes back.
* Default filter: ICONDENSATION, i.e. the hybrid filter's importance layer
  alone, the most accurate at equal likelihood budget in
  ``benchmarks/compare_filters.py``; ``filter="hybrid"`` runs the two-layer
  filter.
* The 3D head/hands detections also enter the likelihood (``parts``,
  :class:`~ambicap.likelihood.PartsTerm`), not only the proposal: without
  them an arm seen against the torso has no say in the weights.
* Learned 2D keypoints (optional, issue 11): when a detector's keypoints are
  given, their robust triangulation is the first head/hands hypothesis and the
  detections (left/right swaps repaired) enter the likelihood
  (:class:`~ambicap.likelihood.KeypointTerm`) and the refinement.
* Confidence (:mod:`ambicap.tracker.confidence`): the log-odds of a good frame
  from the silhouettes' fit and the agreement of the estimate's head and hands
  with the first hypothesis, averaged with those of the learned keypoints'
  reprojection when there are detections; a frame below ``unreliable_below``
  is flagged unreliable.

Defaults of the cue-related settings (``parts``, ``headless_from_previous``
on, ``unreliable_below = 0.5``) and the cue front end's feedback
(:meth:`~ambicap.cues.CueExtractor.feedback`) were chosen from end-to-end runs; the figures, with
their commands, are in ``docs/decisions/cues.md`` and ``docs/decisions/outputs.md``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ambicap._checks import FieldError
from ambicap.body import DEFAULT_DIMENSIONS, KEYPOINT_INDEX, BodyDimensions, BodyModel
from ambicap.cameras import CameraRig
from ambicap.cues.facing import facing_from_rig
from ambicap.cues.keypoints3d import Keypoints3D, triangulate_keypoints
from ambicap.filters import FrameEvidence, RandomWalk, filter_names, filter_spec, make_filter
from ambicap.filters.dynamics import table2_variances
from ambicap.ik import ik_candidates, state_from_keypoints
from ambicap.ik.floor import floor_candidates
from ambicap.likelihood import Observation, default_likelihood
from ambicap.refine import LocalRefiner, RefineConfig
from ambicap.timing import StageTimer

from .confidence import (
    FrameQuality,
    confidence_score,
    keypoint_residual,
    parts_distance,
    silhouette_fit,
)

#: Estimates over which the track's support (its lower foot's height) is the median, and how far (m) the
#: IK's feet must be off it for the support candidates: more than a walk's head rises and falls in a
#: stride (4-5 cm; docs/decisions/learned-keypoints.md, "Deep bends and squats").
SUPPORT_FRAMES = 60
SUPPORT_TOLERANCE = 0.10
_ANKLES = [KEYPOINT_INDEX["l_ankle"], KEYPOINT_INDEX["r_ankle"]]

if TYPE_CHECKING:
    from ambicap.cues import FrameCues, HeadHandsHypothesis

#: accepted ``TrackerConfig.filter`` names -> canonical filter name (from :data:`ambicap.filters.FILTER_SPECS`)
FILTER_NAMES = {name: filter_spec(name).name for name in filter_names()}

#: ``TrackerConfig`` fields that are options of the filters taking them
_FIELD_OPTIONS = {
    "alpha": "alpha",
    "beta": "beta",
    "reinit_drop": "reinit_drop",
    "switch_margin": "switch_margin",
    "lam": "lam",
    "apf_layers": "n_layers",
}
#: filter parameters the tracker sets itself
_TRACKER_SET = ("dynamics", "n_particles", "seed", "prior_mean", "prior_var", "initial_state")


#: fewest and most particles a tracker accepts; memory bounds the usable count further (:mod:`ambicap.app.limits`)
MIN_PARTICLES = 10
MAX_PARTICLES = 200_000
#: integer fields -> their smallest value
_INT_MINIMA = {
    "particles": MIN_PARTICLES,
    "seed": 0,
    "n_points": 1,
    "n_foreground": 1,
    "apf_layers": 1,
    "max_hypotheses": 1,
    "n_swivel": 1,
    "max_candidates": 1,
    "lost_after": 1,
    "facing_prior_frames": 0,
}
#: real fields -> (lowest, highest, both bounds excluded)
_REAL_RANGES = {
    "sigma_s1": (0.0, np.inf, True),
    "sigma_s2": (0.0, np.inf, True),
    "sigma_p": (0.0, np.inf, True),
    "keypoint_weight": (0.0, np.inf, True),
    "keypoint_scale": (0.0, np.inf, True),
    "dynamics_scale": (0.0, np.inf, True),
    "lam": (0.0, np.inf, False),
    "alpha": (0.0, 1.0, False),
    "beta": (0.0, 1.0, False),
    "reinit_drop": (0.0, np.inf, False),
    "switch_margin": (0.0, np.inf, False),
    "unreliable_below": (0.0, 1.0, False),
    "subject_height": (0.5, 2.6, True),  # m, as BodyDimensions.scaled accepts
}
_OPTIONAL_REALS = ("dynamics_scale", "subject_height")
#: infinity switches these off (the filters' tests run so)
_INFINITE_OK = ("reinit_drop", "switch_margin")


class ConfigError(FieldError):
    """A :class:`TrackerConfig` field has a value it cannot take.

    ``field`` names the field, ``reason`` says what is wrong with it; the message is
    ``"TrackerConfig.<field>: <reason>"``.
    """

    prefix = "TrackerConfig."


def _is_int(v) -> bool:
    return isinstance(v, int | np.integer) and not isinstance(v, bool)


def _json_value(v) -> bool:
    if v is None or isinstance(v, bool | int | float | str):
        return True
    return isinstance(v, list | tuple) and all(_json_value(x) for x in v)


@dataclass
class TrackerConfig:
    """Settings of :class:`Tracker` (defaults from the paper's Table 2 where it gives one).

    ``filter`` is a name of :data:`FILTER_NAMES` (``hybrid``, ``apf``, ``sir``,
    ``icond`` and their long forms); ``filter_options`` are extra keyword
    options of that filter's constructor (e.g. ``{"lam": 1.0, "n_layer2": 200}``
    for ``hybrid``), JSON values only, checked against the filter's
    parameters (see :meth:`resolved_filter_options`). The estimate of a frame is the
    cloud's weighted mean (Table 1's mu_k), locally refined with ``refine`` on.
    """

    model: str = "full"
    filter: str = "icond"
    particles: int = 400
    seed: int = 0
    subject_height: float | None = None
    n_points: int = 300
    n_foreground: int = 300
    sigma_s1: float = 0.2
    sigma_s2: float = 0.4
    parts: bool = True
    #: Weight particles by the facing the cues tell (:class:`~ambicap.likelihood.FacingTerm`).
    facing: bool = True
    #: Frames at the start of a track during which, without a facing from the cues, the subject is
    #: taken to face the cameras (:func:`ambicap.cues.facing.facing_from_rig`); 0: never.
    facing_prior_frames: int = 15
    sigma_p: float = 0.05
    #: Learned 2D keypoints (``step(..., keypoints2d=...)``): their robust reprojection term
    #: (:class:`~ambicap.likelihood.KeypointTerm`) in the likelihood and the refinement, and their
    #: triangulation as the first head/hands hypothesis. Without detections this changes nothing.
    keypoints: bool = True
    #: Weight of the keypoint term, nats per unit of confidence-weighted Cauchy loss.
    keypoint_weight: float = 1.0
    #: Cauchy scale of the keypoint residuals, as a fraction of the person's size in each image.
    keypoint_scale: float = 0.05
    dynamics_scale: float | None = None
    lam: float = 3.0
    alpha: float = 0.5
    beta: float = 0.4
    apf_layers: int = 5
    reinit_drop: float = 4.0
    switch_margin: float = 1.0
    max_hypotheses: int = 3
    n_swivel: int = 3
    max_candidates: int = 60
    headless_from_previous: bool = True
    lost_after: int = 5
    unreliable_below: float = 0.5
    #: Refine each estimate by a local least-squares fit (:mod:`ambicap.refine`) and recentre the cloud on it.
    refine: bool = True
    #: Fields of :class:`~ambicap.refine.RefineConfig` (weights, points, solver budget).
    refine_options: dict = field(default_factory=dict)
    #: Further constructor arguments of the filter (e.g. ``{"layer2_proposal": "global"}`` for the hybrid
    #: filter), checked against its options; they override those derived from the fields above.
    filter_options: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.model not in ("full", "upper"):
            raise ConfigError("model", f"must be 'full' or 'upper', not {self.model!r}")
        if self.filter not in FILTER_NAMES:
            raise ConfigError("filter", f"must be one of {', '.join(FILTER_NAMES)}, not {self.filter!r}")
        self._check_numbers()
        self.filter_options = dict(self.filter_options)
        for key, value in self.filter_options.items():
            if key in _TRACKER_SET:
                raise ValueError(f"TrackerConfig.filter_options: {key!r} is set by the tracker, not an option")
            if not _json_value(value):
                raise ValueError(f"TrackerConfig.filter_options[{key!r}] must be a JSON number, string or list")
        for name in ("refine", "facing", "keypoints"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(name, f"must be True or False, not {getattr(self, name)!r}")
        self.refine_options = dict(self.refine_options)
        try:
            RefineConfig(**self.refine_options)
        except (TypeError, ValueError) as e:
            raise ConfigError("refine_options", str(e)) from None
        try:
            filter_spec(self.filter).check_options(self.filter_options)
        except TypeError as e:
            raise ValueError(f"TrackerConfig.filter_options: {e}") from None

    def _check_numbers(self) -> None:
        """Counts are integers of their range (:data:`_INT_MINIMA`), reals numbers of theirs (:data:`_REAL_RANGES`)."""
        for name, low in _INT_MINIMA.items():
            value = getattr(self, name)
            if not _is_int(value):
                raise ConfigError(name, f"must be an integer, not {value!r}")
            if value < low:
                if name == "particles":
                    raise ConfigError(name, f"need at least {low} particles, not {value}")
                raise ConfigError(name, f"must be {'non-negative' if low == 0 else f'at least {low}'}, not {value}")
        if self.particles > MAX_PARTICLES:
            raise ConfigError("particles", f"at most {MAX_PARTICLES} particles are supported, not {self.particles}")
        for name, (lo, hi, open_interval) in _REAL_RANGES.items():
            value = getattr(self, name)
            if value is None and name in _OPTIONAL_REALS:
                continue
            if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
                raise ConfigError(name, f"must be a number, not {value!r}")
            inside = lo < value < hi if open_interval else lo <= value <= hi
            if np.isnan(value) or not (inside or (np.isinf(value) and name in _INFINITE_OK)):
                bound = f"above {lo:g}" if open_interval else f"at least {lo:g}"
                if np.isfinite(hi):
                    bound += f" and below {hi:g}" if open_interval else f" and at most {hi:g}"
                raise ConfigError(name, f"must be a number {bound}, not {value!r}")

    def resolved_filter_options(self) -> dict:
        """Options given to the filter's constructor: the fields that apply to it, then ``filter_options``.

        ``lam`` applies to ``hybrid``; ``alpha``, ``beta``, ``reinit_drop`` and
        ``switch_margin`` to ``hybrid`` and ``icond``; ``apf_layers`` to
        ``apf`` (as ``n_layers``). ``filter_options`` overrides them.
        """
        accepted = filter_spec(self.filter).options
        opts = {opt: getattr(self, f) for f, opt in _FIELD_OPTIONS.items() if opt in accepted}
        opts.update(self.filter_options)
        return opts

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass
class TrackStep:
    """The tracker's output for one frame.

    state : (D,) estimate (weighted mean), or None when no person was seen.
    joints : (17, 3) keypoints of ``state`` (world, m), or None.
    confidence : in [0, 1] (see the module docstring); 0 without estimate.
    unreliable : confidence below the configured threshold.
    reinitialised : the filter rebuilt its cloud from the IK/prior components.
    n_candidates : IK configurations offered to the filter.
    timings : stage -> ms.
    cpu_ms : this thread's CPU time in :meth:`Tracker.step`, ms, as :meth:`ambicap.Pipeline.step` measures
        it (0 otherwise): unlike the wall-clock ``timings``, the load of other processes does not count.
    cues : the frame's :class:`~ambicap.cues.FrameCues` when a :class:`~ambicap.Pipeline` made the step.
    keypoints3d : the triangulated learned keypoints of the frame, or None without detections.
    quality : the evidence ``confidence`` is computed from (:class:`~ambicap.tracker.confidence.FrameQuality`),
        None without estimate.
    """

    state: np.ndarray | None
    joints: np.ndarray | None
    confidence: float
    unreliable: bool
    reinitialised: bool = False
    n_candidates: int = 0
    timings: dict = field(default_factory=dict)
    cpu_ms: float = 0.0
    cues: FrameCues | None = None
    keypoints3d: Keypoints3D | None = None
    quality: FrameQuality | None = None


def capture_centre(rig: CameraRig) -> np.ndarray:
    """Floor point (x, y) under the rig's convergence point (the cameras' mean position if undefined)."""
    x = rig.convergence_point()
    return (rig.centers.mean(0) if x is None else x)[:2]


class Tracker:
    """One subject, one filter, frame after frame.

    Parameters
    ----------
    rig : cameras matching the silhouette images given to :meth:`step`
        (the cue front end's working-size rig).
    fps : frame rate of the input (for the dynamics).
    config : :class:`TrackerConfig`.
    dimensions : body dimensions of the model (default: the template, scaled
        to ``config.subject_height`` when given).
    """

    def __init__(
        self, rig: CameraRig, fps: float, config: TrackerConfig | None = None, dimensions: BodyDimensions | None = None
    ):
        self.config = cfg = config or TrackerConfig()
        self.rig = rig
        self.fps = float(fps)
        if dimensions is None:
            dimensions = (
                DEFAULT_DIMENSIONS if cfg.subject_height is None else DEFAULT_DIMENSIONS.scaled(cfg.subject_height)
            )
        self.model = BodyModel(dimensions, cfg.model)
        # The refinement fits the keypoints with the likelihood's scale, unless its options say otherwise.
        refine_kw = {"keypoint_scale": cfg.keypoint_scale, **({} if cfg.keypoints else {"keypoint_weight": 0.0})}
        refine_kw.update(cfg.refine_options)
        self.refiner = LocalRefiner(self.model, RefineConfig(**refine_kw)) if cfg.refine else None
        self.likelihood = default_likelihood(
            self.model,
            cfg.n_points,
            cfg.sigma_s1,
            cfg.sigma_s2,
            parts=cfg.parts,
            sigma_p=cfg.sigma_p,
            facing=cfg.facing,
            keypoints=cfg.keypoints,
            keypoint_weight=cfg.keypoint_weight,
            keypoint_scale=cfg.keypoint_scale,
        )
        scale = cfg.dynamics_scale if cfg.dynamics_scale is not None else 1.0 / self.fps
        self.dynamics = RandomWalk.for_model(self.model, scale=scale)
        cx, cy = capture_centre(rig)
        self.prior_mean = self.model.default_state(position=(cx, cy, None))
        prior_var = table2_variances(self.model)
        prior_var[:2] = 0.5
        self.filter = make_filter(
            cfg.filter,
            self.model,
            n_particles=cfg.particles,
            dynamics=self.dynamics,
            seed=cfg.seed,
            prior_mean=self.prior_mean,
            prior_var=prior_var,
            **cfg.resolved_filter_options(),
        )
        self.previous: np.ndarray | None = None
        self._support: list[float] = []  # lower ankle's height of the last SUPPORT_FRAMES estimates (m)
        self._age = 0  # frames estimated since the start of the track
        self._missing = 0
        self._frame = 0

    def reset(self) -> None:
        """Forget the subject: the next frame re-initialises from the cues."""
        self.filter.reset(self.config.seed + self._frame)
        self.previous = None
        self._age = 0
        self._support = []

    # ------------------------------------------------------------------ cues
    def candidates(
        self, hypotheses: Sequence[HeadHandsHypothesis], keypoints3d: Keypoints3D | None = None
    ) -> np.ndarray:
        """IK configurations ``(K, D)`` for the best labelled hypotheses.

        With triangulated learned keypoints, the body they describe comes first
        (:func:`ambicap.ik.state_from_keypoints`: torso pitch, pelvis height and leg folds from the
        pelvis, hips, knees and ankles), then its arms re-solved at the sampled swivels.
        """
        cfg = self.config
        out = []
        if keypoints3d is not None:
            base = self.prior_mean if self.previous is None else self.previous
            body = state_from_keypoints(self.model, keypoints3d.xyz, base)
            if body is not None:
                hyp = keypoints3d.hypothesis()
                out.append(body[None])
                if hyp is not None and hyp.head is not None:
                    out.append(
                        ik_candidates(
                            self.model,
                            hyp.head,
                            hyp.l_hand,
                            hyp.r_hand,
                            previous=body,
                            n_swivel=cfg.n_swivel,
                            rng=self._frame,
                        )
                    )
        prev_head = None
        if cfg.headless_from_previous and self.previous is not None:
            prev_head = self.model.joints(self.previous)[0][KEYPOINT_INDEX["head"]]
        for hyp in list(hypotheses)[: cfg.max_hypotheses]:
            head = hyp.head
            if head is None:
                if prev_head is None or (hyp.l_hand is None and hyp.r_hand is None):
                    continue
                head = prev_head
            k = ik_candidates(
                self.model,
                head,
                hyp.l_hand,
                hyp.r_hand,
                previous=self.previous,
                prior=self.prior_mean,
                n_swivel=cfg.n_swivel,
                rng=self._frame,
            )
            if self._support:
                # The track's floor: where its lower foot has been (median of the last SUPPORT_FRAMES
                # estimates), not the calibration's Z = 0 (a treadmill or a platform is above it). A head
                # that drops or rises under feet held there offers the stooping, crouching and straightened
                # bodies that keep them there, after the IK's own.
                floor_z = float(np.median(self._support)) - self.model.dimensions.ankle_height
                low = floor_candidates(
                    self.model,
                    head,
                    hyp.l_hand,
                    hyp.r_hand,
                    k,
                    self.previous,
                    cfg.n_swivel,
                    self._frame,
                    floor_z=floor_z,
                    tolerance=SUPPORT_TOLERANCE,
                    rising=True,
                    fractions=(1.0, 0.75, 0.5, 0.25),
                )
                k = np.concatenate([k, low])
            out.append(k)
        if not out:
            return np.zeros((0, self.model.n_dof))
        cand = np.concatenate(out)
        return cand[: cfg.max_candidates]

    def triangulate(self, keypoints2d: Sequence | None) -> Keypoints3D | None:
        """Robust triangulation of a frame's detections (None without any, or with the keypoint cue off)."""
        if not self.config.keypoints or not keypoints2d or all(d is None for d in keypoints2d):
            return None
        reference = None if self.previous is None else self.model.joints(self.previous)[0]
        return triangulate_keypoints(self.rig, keypoints2d, reference=reference)

    def observation(
        self,
        silhouettes,
        hypotheses: Sequence[HeadHandsHypothesis] = (),
        facing: tuple | None = None,
        keypoints2d: Sequence | None = None,
    ) -> Observation:
        sil = []
        for cam, s in zip(self.rig, silhouettes):
            if s is None:
                s = np.zeros((cam.height, cam.width), np.float32)
            sil.append(s)
        cues = {"parts": list(hypotheses)[: self.config.max_hypotheses], "facing": facing}
        if keypoints2d and self.config.keypoints:
            cues["keypoints2d"] = list(keypoints2d)
        return Observation.from_silhouettes(self.rig, sil, self.config.n_foreground, seed=self._frame, cues=cues)

    def quality(self, state: np.ndarray, joints: np.ndarray, obs: Observation, hypotheses) -> FrameQuality:
        """The evidence of the frame's estimate that its confidence is computed from (:mod:`.confidence`)."""
        dets = obs.cues.get("keypoints2d") or []
        cams = [len(f) > 0 or (c < len(dets) and dets[c] is not None) for c, f in enumerate(obs.foreground)]
        return FrameQuality(
            silhouette=silhouette_fit(self.likelihood, self.model, state, obs),
            keypoints=keypoint_residual(self.rig, joints, dets),
            parts_m=parts_distance(joints, hypotheses[0] if len(hypotheses) else None),
            cameras=int(np.sum(cams)),
        )

    # ------------------------------------------------------------------ step
    def step(
        self,
        silhouettes,
        hypotheses: Sequence[HeadHandsHypothesis] = (),
        facing: tuple | None = None,
        keypoints2d: Sequence | None = None,
    ) -> TrackStep:
        """Track one frame.

        Parameters
        ----------
        silhouettes : per camera (H, W) float silhouette in [0, 1] (or 0/255),
            or None for a camera that delivered nothing.
        hypotheses : labelled head/hands hypotheses, best first
            (:class:`~ambicap.cues.HeadHandsHypothesis`: ``head``, ``l_hand``, ``r_hand``, each (3,) or None).
        facing : ``(direction (3,), confidence)`` of the subject's front from the cues
            (:attr:`ambicap.cues.FrameCues.facing`), or None.
        keypoints2d : per camera a learned detector's :class:`~ambicap.cues.keypoints2d.Keypoints2D`
            (pixels of this tracker's rig) or None; empty or None: no learned cue. Their robust
            triangulation (:func:`~ambicap.cues.keypoints3d.triangulate_keypoints`, left/right swaps
            repaired) gives the first hypothesis, before ``hypotheses``, and the repaired detections
            enter the likelihood and the refinement.
        """
        cfg = self.config
        timer = StageTimer()
        with timer("ik_ms"):
            self._frame += 1
            kp3d = self.triangulate(keypoints2d)
            if kp3d is not None:
                keypoints2d = kp3d.repaired()
                hyp = kp3d.hypothesis()
                hypotheses = ([hyp] if hyp is not None else []) + list(hypotheses)
            if facing is None and cfg.facing and self._age < cfg.facing_prior_frames:
                where = self.prior_mean[:3] if self.previous is None else self.previous[:3]
                facing = (*facing_from_rig(self.rig, where), 0.5)  # a body 60 degrees off pays too
            obs = self.observation(silhouettes, hypotheses, facing, keypoints2d)
            seen = any(len(f) > 0 for f in obs.foreground) or kp3d is not None
            cand = self.candidates(hypotheses, kp3d)
        if not seen and len(cand) == 0:
            self._missing += 1
            if self._missing == cfg.lost_after:
                self.reset()
            timer.add("filter_ms", 0.0)
            return TrackStep(None, None, 0.0, True, timings=timer.ms, keypoints3d=kp3d)
        self._missing = 0
        with timer("filter_ms"):
            est = self.filter.step(FrameEvidence(lambda x: self.likelihood(x, obs), cand))
        state = est.mean
        if self.refiner is not None:
            with timer("refine_ms"):
                support = float(np.median(self._support)) if self._support else None
                refined = self.refiner.refine(state, obs, hypotheses, support)
                self.filter.recentre(refined - state)
                state = refined
        with timer("estimate_ms"):
            self.previous = state
            if self.model.kind == "full":
                self._support.append(float(np.min(self.model.joints(state)[0][_ANKLES, 2])))
                del self._support[:-SUPPORT_FRAMES]
            self._age += 1
            joints = self.model.joints(state)[0]
            quality = self.quality(state, joints, obs, hypotheses)
            conf = confidence_score(quality)
        return TrackStep(
            state,
            joints,
            conf,
            conf < cfg.unreliable_below,
            bool(est.reinitialised),
            len(cand),
            timer.ms,
            keypoints3d=kp3d,
            quality=quality,
        )

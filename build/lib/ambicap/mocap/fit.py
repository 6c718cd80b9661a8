"""Fit the cone body model's states to mocap keypoints, frame by frame.

Maths
-----
For each frame t the state is the bounded nonlinear least-squares solution

    x_t = argmin_x  sum_k w_k^2 |J_k(x) - y_{t,k}|^2  +  lambda^2 |A (x - x_{t-1})|^2
          subject to  lower <= x <= upper  (yaw unbounded),

where ``J_k`` is keypoint k of :meth:`ambicap.body.BodyModel.joints`, ``y`` the
mocap keypoints (NaN keypoints dropped), ``w_k`` per-keypoint weights (head
and hands lower: they are the least certain mocap points, built rather than
measured, see :mod:`ambicap.mocap.mapping`) and the small damping term
(``A`` selects the angles) keeps directions the keypoints do not observe,
such as the twist of a straight arm, from wandering. It is solved with
``scipy.optimize.least_squares`` (trust-region reflective; Branch, Coleman &
Li, SIAM J. Sci. Comput. 21, 1999), warm-started from the previous frame.
The Jacobian is by forward differences, all D perturbed states evaluated in
one batched call of the compiled forward kinematics. Yaw is left unbounded in
the solver so that a subject turning through ±pi is not stopped at a bound;
it is wrapped to [-pi, pi) afterwards while the next frame's start keeps the
unwrapped value (no seam jump).

The first frame (and any frame whose fit comes out poor) starts from an
analytic guess: root at the pelvis keypoint, yaw from the left-right line of
hips and shoulders (body y axis = subject's left), pitch and roll from the
pelvis -> neck axis; then a few restarts of the limbs and yaw keep the best.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares
from tqdm import tqdm

from ambicap.body import KEYPOINT_INDEX, KEYPOINTS, BodyDimensions, BodyModel
from ambicap.body.model import ModelKind

from .bvh import load_bvh
from .clip import MocapClip
from .mapping import clip_keypoints, dimensions_from_keypoints

#: Default per-keypoint weights (KEYPOINTS order).
DEFAULT_WEIGHTS = np.array([0.5 if k in ("head", "l_hand", "r_hand") else 1.0 for k in KEYPOINTS])


@dataclass
class FitResult:
    """Per-frame fit of a keypoint sequence.

    states : (T, D) fitted states (m, rad), inside the model's limits.
    residual_mm : (T,) mean distance between fitted and target keypoints
        (valid keypoints, unweighted), mm.
    joints : (T, 17, 3) fitted model keypoints, m.
    n_eval : (T,) function evaluations used per frame.
    seconds : wall time of the whole fit, s.
    """

    states: np.ndarray
    residual_mm: np.ndarray
    joints: np.ndarray
    n_eval: np.ndarray
    seconds: float


@dataclass
class MotionFit:
    """A mocap clip resampled and fitted: ground truth plus model states.

    name, source_path : clip name and file.
    fps : frame rate of ``times``/``keypoints``/``states`` (the target rate).
    times : (T,) s from the clip start.
    keypoints : (T, 17, 3) mocap keypoints (ground truth), m; NaN where the
        skeleton lacks a keypoint.
    states : (T, D) fitted states; ``dims`` the body dimensions used; ``kind``
        the model kind.
    residual_mm : (T,) per-frame mean keypoint distance, mm.
    """

    name: str
    fps: float
    times: np.ndarray
    keypoints: np.ndarray
    states: np.ndarray
    dims: BodyDimensions
    kind: ModelKind
    residual_mm: np.ndarray
    source_path: Path | None = None
    fit_seconds: float = 0.0
    extra: dict = field(default_factory=dict)

    @property
    def model(self) -> BodyModel:
        return BodyModel(self.dims, self.kind)

    def __len__(self) -> int:
        return len(self.times)

    def looped(self, n_frames: int) -> MotionFit:
        """Exactly ``n_frames`` frames: cut, or played forwards then backwards.

        A clip shorter than a requested scene is extended by reversing it at
        each end (ping-pong), which keeps the motion continuous; the times go
        on increasing at ``fps``.
        """
        if n_frames < 1:
            raise ValueError("n_frames must be positive")
        n = len(self.times)
        if n == 1:
            idx = np.zeros(n_frames, int)
        else:
            period = 2 * (n - 1)
            k = np.arange(n_frames) % period
            idx = np.where(k < n, k, period - k)
        return replace(
            self,
            times=np.arange(n_frames) / self.fps,
            keypoints=self.keypoints[idx],
            states=self.states[idx],
            residual_mm=self.residual_mm[idx],
            extra={**self.extra, "looped_from": n} if n_frames > n else self.extra,
        )


def _unit(v):
    return v / np.linalg.norm(v)


def initial_state(model: BodyModel, keypoints: np.ndarray) -> np.ndarray:
    """Analytic guess for one frame: root pose from pelvis, hips, shoulders, neck; limbs relaxed.

    Parameters
    ----------
    keypoints : (17, 3) one frame, m (NaN allowed except pelvis and shoulders).

    Returns
    -------
    (D,) state inside the limits.
    """
    kp = np.asarray(keypoints, float)
    x = model.default_state()
    x[:3] = kp[KEYPOINT_INDEX["pelvis"]]
    left = np.zeros(3)
    for a, b in (("l_shoulder", "r_shoulder"), ("l_hip", "r_hip")):
        d = kp[KEYPOINT_INDEX[a]] - kp[KEYPOINT_INDEX[b]]
        if np.all(np.isfinite(d)):
            left += _unit(d)
    # Body y is the subject's left, so yaw = heading of "left" minus 90 deg.
    x[3] = np.arctan2(left[1], left[0]) - np.pi / 2
    up = kp[KEYPOINT_INDEX["neck"]] - kp[KEYPOINT_INDEX["pelvis"]]
    if np.all(np.isfinite(up)) and np.linalg.norm(up) > 0:
        up = _unit(up)
        c, s = np.cos(x[3]), np.sin(x[3])
        fwd, lat = up[0] * c + up[1] * s, -up[0] * s + up[1] * c
        x[4] = np.arctan2(fwd, up[2])
        x[5] = np.arctan2(-lat, np.hypot(fwd, up[2]))
    x[3] = (x[3] + np.pi) % (2 * np.pi) - np.pi
    return model.clip(x)


class _FrameProblem:
    """Residuals and batched finite-difference Jacobian for one frame."""

    def __init__(self, model: BodyModel, weights: np.ndarray, damping: float, step: float = 1e-6):
        self.model = model
        self.w = weights
        self.damping = damping
        self.step = step
        self.angle = ~model.is_translation
        self.eye = np.eye(model.n_dof) * step

    def set_target(self, target: np.ndarray, prior: np.ndarray):
        self.valid = np.all(np.isfinite(target), axis=-1) & self._model_valid
        self.target = target[self.valid]
        self.wv = self.w[self.valid][:, None]
        self.prior = prior

    def prepare(self):
        self._model_valid = np.all(np.isfinite(self.model.joints(self.model.default_state())[0]), axis=-1)

    def _res(self, joints: np.ndarray, x: np.ndarray) -> np.ndarray:
        # joints (N, 17, 3), x (N, D) -> (N, M)
        r = ((joints[:, self.valid] - self.target) * self.wv).reshape(len(x), -1)
        reg = self.damping * (x[:, self.angle] - self.prior[self.angle])
        return np.concatenate([r, reg], axis=1)

    def fun(self, x):
        xx = x[None]
        return self._res(self.model.joints(xx), xx)[0]

    def jac(self, x):
        xs = np.vstack([x, x + self.eye])
        r = self._res(self.model.joints(xs), xs)
        return ((r[1:] - r[0]) / self.step).T


def fit_states(
    keypoints: np.ndarray,
    model: BodyModel,
    *,
    weights: np.ndarray | None = None,
    damping: float = 3e-3,
    max_nfev: int = 40,
    restarts: int = 6,
    refit_mm: float = 40.0,
    seed: int = 0,
    progress: bool = False,
) -> FitResult:
    """Fit the model to a keypoint sequence, one frame after the other.

    Parameters
    ----------
    keypoints : (T, 17, 3) targets, m (NaN keypoints are ignored).
    model : the body model (its dimensions should match the keypoints).
    weights : (17,) per-keypoint weights; default :data:`DEFAULT_WEIGHTS`.
    damping : weight (m/rad) of the pull towards the previous frame's angles.
    max_nfev : cap on function evaluations per frame and start.
    restarts : extra starts tried on the first frame (and on poor frames).
    refit_mm : a frame whose warm-started residual exceeds this (mm) is also
        tried from the analytic guess and restarts; the best is kept.
    seed : for the random restarts.
    progress : show a progress bar over the frames.

    Returns
    -------
    FitResult.
    """
    kp = np.asarray(keypoints, float)
    if kp.ndim != 3 or kp.shape[1:] != (len(KEYPOINTS), 3):
        raise ValueError(f"keypoints must be (T, {len(KEYPOINTS)}, 3), got {kp.shape}")
    n, d = kp.shape[0], model.n_dof
    w = DEFAULT_WEIGHTS if weights is None else np.asarray(weights, float)
    prob = _FrameProblem(model, w, damping)
    prob.prepare()
    lo = model.lower.copy()
    hi = model.upper.copy()
    lo[model.is_circular], hi[model.is_circular] = -np.inf, np.inf
    eps = 1e-9
    x_scale = np.where(model.is_translation, 0.1, 0.3)
    rng = np.random.default_rng(seed)

    states = np.empty((n, d))
    n_eval = np.zeros(n, int)
    t0 = time.perf_counter()

    def solve(x0):
        x0 = np.clip(x0, lo + eps, hi - eps)
        sol = least_squares(
            prob.fun,
            x0,
            jac=prob.jac,
            bounds=(lo, hi),
            x_scale=x_scale,
            method="trf",
            max_nfev=max_nfev,
            ftol=1e-10,
            xtol=1e-10,
            gtol=1e-10,
        )
        return sol.x, sol.nfev

    def mean_err(x):
        j = model.joints(x[None])[0][prob.valid]
        return float(np.mean(np.linalg.norm(j - prob.target, axis=-1)))

    def starts(target, around):
        base = initial_state(model, target)
        out = [base]
        for k in range(restarts):
            x = base.copy() if k % 2 == 0 or around is None else around.copy()
            x[3] += rng.normal(0, 0.4) if k else np.pi  # one start facing the other way
            x[6:] = rng.uniform(model.lower[6:], model.upper[6:]) * 0.5 + x[6:] * 0.5
            out.append(x)
        return out

    prev = None
    for t in tqdm(range(n), desc="fitting mocap", unit="frame", disable=not progress, leave=False):
        target = kp[t]
        prob.set_target(target, prev if prev is not None else initial_state(model, target))
        if not prob.valid.any():
            raise ValueError(f"frame {t} has no valid keypoints")
        best, best_err, evals = None, np.inf, 0
        if prev is not None:
            best, evals = solve(prev)
            best_err = mean_err(best)
        if prev is None or best_err * 1e3 > refit_mm:
            for x0 in starts(target, prev):
                x, ne = solve(x0)
                evals += ne
                e = mean_err(x)
                if e < best_err:
                    best, best_err = x, e
        n_eval[t] = evals
        prev = best
        states[t] = best

    states = model.clip(states)
    joints = model.joints(states)
    diff = np.linalg.norm(joints - kp, axis=-1)
    residual = np.nanmean(np.where(np.isfinite(diff), diff, np.nan), axis=1) * 1e3
    return FitResult(states, residual, joints, n_eval, time.perf_counter() - t0)


def resample_keypoints(keypoints: np.ndarray, fps: float, target_fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Linear interpolation of a keypoint sequence to another frame rate.

    Parameters
    ----------
    keypoints : (T, K, 3) at ``fps``.
    target_fps : output rate.

    Returns
    -------
    times : (T',) s, ``0, 1/target_fps, ...`` up to the last input frame.
    keypoints : (T', K, 3); NaN stays NaN.
    """
    kp = np.asarray(keypoints, float)
    t_in = np.arange(kp.shape[0]) / fps
    t_out = np.arange(0.0, t_in[-1] + 1e-9, 1.0 / target_fps)
    pos = t_out * fps
    i0 = np.clip(np.floor(pos).astype(int), 0, kp.shape[0] - 1)
    i1 = np.minimum(i0 + 1, kp.shape[0] - 1)
    a = (pos - i0)[:, None, None]
    return t_out, (1 - a) * kp[i0] + a * kp[i1]


def fit_clip(
    clip: MocapClip | str | Path,
    kind: ModelKind = "full",
    *,
    frames: slice | None = None,
    target_fps: float | None = None,
    dims: BodyDimensions | None = None,
    **fit_kwargs,
) -> MotionFit:
    """Load (if needed), map, resample and fit a mocap clip.

    Parameters
    ----------
    clip : a :class:`MocapClip` or a BVH path (loaded with defaults).
    kind : ``"full"`` or ``"upper"`` body model (upper-body skeletons need
        ``"upper"``).
    frames : which output frames to fit, applied after resampling, e.g.
        ``slice(0, 300)`` or ``slice(None, None, 2)``.
    target_fps : resample the keypoints to this rate first (scenes render at
        video rate); default keeps the clip's rate.
    dims : body dimensions; default measured from the whole clip's keypoints.
    fit_kwargs : passed to :func:`fit_states`.

    Returns
    -------
    MotionFit.
    """
    if not isinstance(clip, MocapClip):
        clip = load_bvh(clip)
    kp = clip_keypoints(clip)
    if kind == "full" and np.isnan(kp[:, KEYPOINT_INDEX["l_knee"]]).all():
        raise ValueError(f"{clip.name}: skeleton has no legs; use the upper-body model (--model upper, kind='upper')")
    if dims is None:
        dims = dimensions_from_keypoints(kp)
    fps = clip.fps
    times = np.arange(kp.shape[0]) / fps
    if target_fps is not None:
        times, kp = resample_keypoints(kp, fps, target_fps)
        fps = float(target_fps)
    if frames is not None:
        times, kp = times[frames], kp[frames]
    if kp.shape[0] == 0:
        raise ValueError(f"{clip.name}: no frames selected")
    model = BodyModel(dims, kind)
    res = fit_states(kp, model, **fit_kwargs)
    return MotionFit(
        name=clip.name,
        fps=fps,
        times=times,
        keypoints=kp,
        states=res.states,
        dims=dims,
        kind=kind,
        residual_mm=res.residual_mm,
        source_path=clip.source_path,
        fit_seconds=res.seconds,
        extra={"n_eval": res.n_eval},
    )

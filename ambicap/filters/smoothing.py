r"""Zero-phase low-pass smoothing of a recorded state trajectory (offline, after tracking).

A tracked trajectory jitters from frame to frame: every frame's estimate is a
Monte-Carlo mean of a few hundred particles. For recorded input the whole
trajectory is known at the end, so it can be smoothed without lag, as
Pose2Sim does with its 3D coordinates (``Pose2Sim/filtering.py``, default
Butterworth, order 4, 6 Hz).

Filter
------
A Butterworth low-pass of order ``n`` and cutoff :math:`f_c` (Hz) at the
input rate :math:`f_s`, designed as second-order sections
(``scipy.signal.butter(n, f_c, fs=f_s, output="sos")``), applied forwards and
backwards (``scipy.signal.sosfiltfilt``; Gustafsson, IEEE TSP 1996, for the
initial conditions). The forward-backward pass has zero phase, so the
smoothed trajectory does not lag the raw one, and its magnitude response is
the square of the filter's: :math:`|H(f)|^2 = 1 / (1 + (f / f_c)^{2n})`,
-6 dB at :math:`f_c`. Human movement has little power above 6 Hz (Winter,
*Biomechanics and Motor Control of Human Movement*, 4th ed. 2009, ch. 2),
the jitter of a particle filter is broadband, so most of what is removed is
noise. The cutoff must lie below the Nyquist frequency :math:`f_s / 2`
(:func:`check_cutoff`).

What is smoothed
----------------
* The DOF states ``(T, D)`` (m, rad), not the joints: the joints, the TRC and
  the BVH are then all computed from the smoothed states by forward
  kinematics and agree with each other and with the model's segment lengths
  (smoothing joint positions one by one changes bone lengths).
* Circular DOFs (the root yaw) are unwrapped along time first
  (``numpy.unwrap``), smoothed, and wrapped back to :math:`(-\pi, \pi]`, so a
  turn through :math:`\pm\pi` is not a jump of :math:`2\pi`.
* Each *run* of consecutive estimated frames is smoothed on its own: frames
  without an estimate stay empty (gaps are not bridged), and a frame where
  the filter re-initialised *and the body jumped* (mean keypoint
  displacement from the frame before above :data:`JUMP_M`, 0.2 m: 6 m/s at
  30 fps, beyond any whole-body motion) starts a new run: the state jumps
  there on purpose, and a low-pass across it would smear the wrong pose into
  the right one. Not every re-initialisation: the tracker re-initialises
  in 20 to 75 % of the frames (the cues outbid the track by a nat, mostly
  within 0.2 m of the frame before), and splitting at each left most frames
  raw (figures in ``docs/decisions/refinement.md``, "Smoothing").
  A frame where an angle jumps by more than :data:`ANGLE_JUMP_RAD` starts a
  run too (:func:`angle_breaks`: the estimate changed between two Euler
  triples of one rotation).
* The padding of ``sosfiltfilt`` (odd extension, ``3 (2 S + 1)`` samples for
  S sections: 15 for order 4) is shortened to ``len(run) - 1`` on shorter
  runs; runs of fewer than :data:`MIN_RUN` frames stay raw (the edge
  transients would then be most of the run).
* Joint limits: the low-pass of a trajectory inside its limits can overshoot
  them slightly near a limit (the Butterworth step response rings by a few
  per cent); the result is clipped by ``clip`` when one is given
  (``BodyModel.clip``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "ANGLE_JUMP_RAD",
    "ButterworthSmoother",
    "JUMP_M",
    "MIN_RUN",
    "angle_breaks",
    "check_cutoff",
    "jump_breaks",
    "runs_of",
    "smooth_states",
]

#: shortest run (frames) that is smoothed; shorter runs stay raw
MIN_RUN = 4

#: a re-initialisation splits the trajectory when the keypoints move this much on average from the frame before, m
JUMP_M = 0.2


def jump_breaks(joints: np.ndarray, reinitialised: np.ndarray, threshold_m: float = JUMP_M) -> np.ndarray:
    """Frames ``(T,)`` bool that start a new run: re-initialisations where the body jumped.

    joints : (T, K, 3) keypoints, m, NaN where not estimated.
    reinitialised : (T,) bool, the filter re-initialised there.
    threshold_m : mean keypoint displacement from the previous frame above which a re-initialisation is a
        jump (0 splits at every re-initialisation, ``inf`` at none). Frames after a gap start a run anyway.
    """
    j = np.asarray(joints, float)
    move = np.full(len(j), np.inf)  # the first frame, and frames after a gap, count as jumps
    if len(j) > 1:
        step = np.linalg.norm(j[1:] - j[:-1], axis=-1)  # (T - 1, K)
        known = np.isfinite(step)
        n = known.sum(axis=1)
        mean = np.where(n > 0, np.where(known, step, 0.0).sum(axis=1) / np.maximum(n, 1), np.inf)
        move[1:] = mean
    return np.asarray(reinitialised, bool) & (move > threshold_m)


#: rad: an angle DOF that changes by more than this between consecutive frames starts a new run
#: (:func:`angle_breaks`): 30 rad/s at 30 fps, far beyond a joint's own motion but the size of a jump
#: between two Euler triples of one rotation (pi apart) that the estimate can take in turn.
ANGLE_JUMP_RAD = 1.0


def angle_breaks(
    states: Sequence[np.ndarray | None],
    angles: np.ndarray,
    circular: np.ndarray | None = None,
    threshold_rad: float = ANGLE_JUMP_RAD,
) -> np.ndarray:
    """Frames ``(T,)`` bool where some angle DOF jumped by more than ``threshold_rad`` from the frame before.

    states : per frame ``(D,)`` state or None. angles : ``(D,)`` bool, the angle DOFs (rad). circular :
    ``(D,)`` bool, those compared modulo 2 pi. A ball joint's rotation has two Euler triples (about pi apart
    in each angle) that give the same joints; an estimate that takes them in turn is right frame by frame,
    but a low-pass across the change would pass through rotations that neither frame had. So the run is
    split there (``docs/decisions/refinement.md``, "Smoothing across two Euler branches").
    """
    out = np.zeros(len(states), bool)
    angles = np.asarray(angles, bool)
    circ = np.zeros_like(angles) if circular is None else np.asarray(circular, bool)
    prev = None
    for i, s in enumerate(states):
        x = None if s is None else np.asarray(s, float).ravel()
        if x is not None and prev is not None:
            d = np.abs(x - prev)
            d[circ] = np.abs(np.angle(np.exp(1j * (x[circ] - prev[circ]))))
            out[i] = bool((d[angles] > threshold_rad).any())
        prev = x
    return out


def check_cutoff(cutoff_hz: float, fps: float) -> str | None:
    """``None`` if ``cutoff_hz`` is usable at ``fps``, else a one-line reason (cutoff at or above Nyquist)."""
    if not fps > 0:
        return f"the input rate {fps!r} frames/s is not positive"
    if not cutoff_hz < fps / 2:
        return (
            f"the smoothing cutoff {cutoff_hz:g} Hz is at or above the Nyquist frequency {fps / 2:g} Hz "
            f"of the {fps:g} frames/s input"
        )
    return None


def runs_of(valid: np.ndarray, breaks: np.ndarray | None = None) -> list[tuple[int, int]]:
    """Half-open index ranges ``[a, b)`` of consecutive ``valid`` frames, a ``breaks`` frame starting a new one.

    valid : (T,) bool, the frame has an estimate.
    breaks : (T,) bool or None, the frame starts a new run (a re-initialisation).
    """
    valid = np.asarray(valid, bool)
    starts = valid.copy()
    starts[1:] &= ~valid[:-1]
    if breaks is not None:
        starts |= valid & np.asarray(breaks, bool)
    first = np.flatnonzero(starts)
    out = []
    for k, a in enumerate(first):
        stop = first[k + 1] if k + 1 < len(first) else len(valid)
        b = a + 1
        while b < stop and valid[b]:
            b += 1
        out.append((int(a), int(b)))
    return out


@dataclass(frozen=True)
class ButterworthSmoother:
    """Zero-phase Butterworth low-pass of state trajectories (see the module docstring).

    order : filter order (4, as Pose2Sim).
    cutoff_hz : cutoff frequency, Hz (6, as Pose2Sim).
    """

    order: int = 4
    cutoff_hz: float = 6.0

    def __post_init__(self):
        if isinstance(self.order, bool) or not isinstance(self.order, int | np.integer) or self.order < 1:
            raise ValueError(f"smoothing order must be a positive integer, not {self.order!r}")
        if isinstance(self.cutoff_hz, bool) or not (
            isinstance(self.cutoff_hz, int | float | np.integer | np.floating) and self.cutoff_hz > 0
        ):
            raise ValueError(f"smoothing cutoff must be a positive number of Hz, not {self.cutoff_hz!r}")

    def describe(self, applied: bool) -> dict:
        """The record of ``run.json``: ``{"method", "order", "cutoff_hz", "applied"}``."""
        return {"method": "butterworth", "order": int(self.order), "cutoff_hz": self.cutoff_hz, "applied": applied}

    def smooth(
        self,
        states: np.ndarray,
        fps: float,
        circular: np.ndarray | None = None,
        breaks: np.ndarray | None = None,
        clip: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> np.ndarray:
        """Smoothed copy of ``states`` ``(T, D)`` sampled at ``fps``; NaN rows (no estimate) stay NaN.

        circular : (D,) bool, DOFs unwrapped before and wrapped after (the root yaw).
        breaks : (T,) bool, frames that start a new run (re-initialisations).
        clip : maps ``(n, D)`` states into the admissible set (``BodyModel.clip``), or None.

        Raises ``ValueError`` (from :func:`check_cutoff`) when the cutoff is not below Nyquist.
        """
        from scipy.signal import butter, sosfiltfilt

        reason = check_cutoff(float(self.cutoff_hz), float(fps))
        if reason is not None:
            raise ValueError(reason)
        x = np.array(states, float, copy=True)
        if x.ndim != 2:
            raise ValueError(f"states must be (T, D), got shape {x.shape}")
        circ = np.zeros(x.shape[1], bool) if circular is None else np.asarray(circular, bool)
        sos = butter(int(self.order), float(self.cutoff_hz), btype="low", fs=float(fps), output="sos")
        default_pad = 3 * (2 * len(sos) + 1)
        valid = np.all(np.isfinite(x), axis=1)
        for a, b in runs_of(valid, breaks):
            n = b - a
            if n < MIN_RUN:
                continue
            seg = x[a:b].copy()
            seg[:, circ] = np.unwrap(seg[:, circ], axis=0)
            seg = sosfiltfilt(sos, seg, axis=0, padtype="odd", padlen=min(default_pad, n - 1))
            seg[:, circ] = (seg[:, circ] + np.pi) % (2 * np.pi) - np.pi
            x[a:b] = clip(seg) if clip is not None else seg
        return x


def smooth_states(
    states: Sequence[np.ndarray | None],
    fps: float,
    smoother: ButterworthSmoother | None = None,
    circular: np.ndarray | None = None,
    breaks: Sequence[bool] | None = None,
    clip: Callable[[np.ndarray], np.ndarray] | None = None,
) -> list[np.ndarray | None]:
    """:meth:`ButterworthSmoother.smooth` on a list of per-frame states, ``None`` for frames without one."""
    smoother = smoother or ButterworthSmoother()
    dims = {np.asarray(s).shape[-1] for s in states if s is not None}
    if not dims:
        return list(states)
    if len(dims) != 1:
        raise ValueError(f"states of different sizes {sorted(dims)}")
    (d,) = dims
    x = np.array([np.full(d, np.nan) if s is None else np.asarray(s, float).ravel() for s in states])
    out = smoother.smooth(x, fps, circular, None if breaks is None else np.asarray(breaks, bool), clip)
    return [None if s is None else out[i] for i, s in enumerate(states)]

"""The rows of a run kept in memory, and their smoothing (:mod:`ambicap.app.smoothing`).

:class:`TrackedRows` is what :class:`~ambicap.app.smoothing.SmoothingCollector` smooths and
rewrites the outputs from, and what :class:`~ambicap.app.collectors.TrajectoryPlot` keeps to draw
the same smoothed joints: each collector keeps its own rows, so neither depends on the other.
"""

from __future__ import annotations

import numpy as np

from ambicap.filters.smoothing import JUMP_M, ButterworthSmoother, angle_breaks, jump_breaks, smooth_states

__all__ = ["TrackedRows", "model_joints"]


def model_joints(model, states: list[np.ndarray | None]) -> list[np.ndarray | None]:
    """Per frame the ``(17, 3)`` joints (m) of ``model`` in ``states`` ((D,) each), None where the state is None."""
    est = [i for i, s in enumerate(states) if s is not None]
    joints: list[np.ndarray | None] = [None] * len(states)
    if est:
        all_joints = model.joints(np.array([states[i] for i in est]))
        for k, i in enumerate(est):
            joints[i] = all_joints[k]
    return joints


class TrackedRows:
    """The per-frame rows of a run as the smoothing needs them, kept in memory.

    rows : per input frame ``(frame, time_s, state (D,) or None, confidence or None, cameras_ok)``.
    reinit : per frame, whether the filter re-initialised there (a smoothing run may break there).
    joints : per frame the raw ``(17, 3)`` joints, m (NaN without estimate).
    """

    def __init__(self) -> None:
        self.rows: list[tuple[int, float, np.ndarray | None, float | None, int | None]] = []
        self.reinit: list[bool] = []
        self.joints: list[np.ndarray] = []

    def __len__(self) -> int:
        return len(self.rows)

    def add(self, frame) -> None:
        """One :class:`~ambicap.app.collectors.FrameRecord` (this module imports no collector: they import it)."""
        state = frame.state
        conf = frame.step.confidence if frame.estimated else None
        state = None if state is None else np.array(state, float)
        self.rows.append((frame.index, frame.t, state, conf, frame.cameras_ok))
        self.reinit.append(bool(frame.estimated and frame.step.reinitialised))
        self.joints.append(np.full((17, 3), np.nan) if frame.joints is None else np.asarray(frame.joints, float))

    def keep_every(self, k: int) -> None:
        """Keep every ``k``-th row (the first included): a thinned record, no longer one to smooth."""
        self.rows, self.reinit, self.joints = self.rows[::k], self.reinit[::k], self.joints[::k]

    def smoothed_states(
        self, model, fps: float, smoother: ButterworthSmoother, jump_m: float = JUMP_M
    ) -> list[np.ndarray | None]:
        """Per frame the smoothed (D,) state of ``model`` (None without estimate): runs of estimated frames
        on their own, broken at a re-initialisation that jumps more than ``jump_m`` (m) and at angle wraps."""
        states = [r[2] for r in self.rows]
        return smooth_states(
            states,
            fps,
            smoother,
            circular=model.is_circular,
            breaks=jump_breaks(np.array(self.joints), np.array(self.reinit), jump_m)
            | angle_breaks(states, ~model.is_translation, model.is_circular),
            clip=model.clip,
        )

"""What the tracker reads from a labelled head/hands hypothesis.

The tracker (:class:`ambicap.tracker.Tracker`), the IK (:func:`ambicap.ik.ik_candidates`,
through the tracker) and the parts likelihood (:class:`ambicap.likelihood.PartsTerm`) need
only the 3D positions of the head and the two hands (world frame, metres; None when the
part was not observed) and the hypothesis's score. Any object with these attributes is a
hypothesis: the cue front end's :class:`ambicap.cues.Hypothesis` and the ground-truth
:class:`ambicap.eval.Part3D` are two.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class HeadHandsHypothesis(Protocol):
    """A labelled head/hands hypothesis.

    head, l_hand, r_hand : (3,) world positions (m), or None for a part not observed.
    score : log-score, higher is better (comparable within a frame only).
    """

    @property
    def head(self) -> np.ndarray | None: ...

    @property
    def l_hand(self) -> np.ndarray | None: ...

    @property
    def r_hand(self) -> np.ndarray | None: ...

    @property
    def score(self) -> float: ...

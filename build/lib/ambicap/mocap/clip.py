"""A motion-capture clip as world joint positions: the container every mocap reader returns.

Conventions: positions in metres, world Z up, the subject standing on the
floor (z = 0) and, by default, centred on the origin in x, y (see
:func:`ambicap.mocap.bvh.load_bvh`). Frame ``i`` is at time ``i / fps``
seconds from the clip start, ``fps`` being the true frame rate, which some
files misstate (:func:`~ambicap.mocap.bvh.load_bvh` corrects the known
cases). End sites are joints named ``<leaf joint>_End``, so that one
(T, J, 3) array holds the whole skeleton.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["MocapClip"]


@dataclass
class MocapClip:
    """A motion-capture clip as world joint positions.

    Attributes
    ----------
    name : clip name (file stem).
    fps : true frame rate, frames per second.
    joint_names : J names; end sites are named ``<leaf joint>_End``.
    positions : (T, J, 3) world positions, m, Z up, subject on the floor.
    source_path : the BVH file.
    family : skeleton family key (see :data:`ambicap.mocap.mapping.FAMILIES`).
    units_m : metres per BVH unit used.
    start_frame : index in the file of ``positions[0]``.
    parents : (J,) index of each joint's parent (-1 for the root).
    """

    name: str
    fps: float
    joint_names: tuple[str, ...]
    positions: np.ndarray
    source_path: Path
    family: str = ""
    units_m: float = 1.0
    start_frame: int = 0
    parents: np.ndarray = field(default_factory=lambda: np.zeros(0, int))

    @property
    def n_frames(self) -> int:
        return self.positions.shape[0]

    @property
    def times(self) -> np.ndarray:
        """(T,) time of every frame from the clip start, s."""
        return np.arange(self.n_frames) / self.fps

    def joint(self, name: str) -> np.ndarray:
        """(T, 3) trajectory of one joint, m."""
        try:
            return self.positions[:, self.joint_names.index(name)]
        except ValueError:
            raise KeyError(f"{self.name}: no joint {name!r}") from None

"""Oracle cues: silhouettes and head/hand positions read from a folder instead of measured in the images.

To measure the estimator (IK, likelihood, filter) apart from the image cues,
:class:`OracleCues` stands in for :class:`~ambicap.cues.CueExtractor` and
gives, per frame, what its ``process`` gives to the tracker: one silhouette
per camera at the working size of the rig it is bound to, and one labelled
head/hands hypothesis. The folder holds

* ``silhouettes/<camera>/NNNNNN.png``: 0/255 person masks, the frame number
  zero-padded to 6 digits; the folder names are matched with the rig's
  camera names as the inputs' files are (:func:`ambicap.io.naming.normalise_name`:
  ``cam_01`` is ``cam01``). A mask of another size than the working image is
  resized with nearest-neighbour interpolation (a mask stays a mask). A
  missing file means that the camera delivered nothing that frame.
* ``joints.csv``: a ``frame`` column and ``head_x, head_y, head_z, l_hand_x,
  ..., r_hand_z`` (world, m); other columns are ignored and an empty cell
  means the part was not detected.

A synthetic scene's ``groundtruth/`` folder has this layout. Gaussian noise of
``noise_m`` metres per axis is added to the positions, and each hand is
dropped with probability ``miss_rate`` (a hand hidden by the body), from one
generator seeded with ``seed``, drawn in a fixed order per frame (head, left
hand, right hand: three normals each, then one uniform for each hand), so that
a seed gives the same cues whatever the noise level.
"""

from __future__ import annotations

import csv
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ambicap.cameras import CameraRig
from ambicap.io.errors import InputError
from ambicap.io.naming import normalise_name

from .extractor import FrameCues

__all__ = ["OracleCues", "Part3D", "PARTS", "read_parts_csv"]

log = logging.getLogger("ambicap")

#: The parts of a hypothesis, in the order of the noise draws.
PARTS: tuple[str, str, str] = ("head", "l_hand", "r_hand")


@dataclass
class Part3D:
    """A labelled head/hands hypothesis given from outside (a :class:`~ambicap.cues.HeadHandsHypothesis`).

    head, l_hand, r_hand : (3,) world positions (m), or None for a part not detected.
    score : log-score (0: there is a single hypothesis per frame).
    """

    head: np.ndarray | None
    l_hand: np.ndarray | None
    r_hand: np.ndarray | None
    score: float = 0.0


def read_parts_csv(path) -> dict[int, np.ndarray]:
    """Head and hand positions of a joints CSV: frame number -> (3, 3) rows head, l_hand, r_hand (m, NaN: missing).

    The columns are found by name (``frame``, ``head_x`` ... ``r_hand_z``); others are ignored.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file (the oracle needs joints.csv)", field="oracle")
    with open(path, newline="") as f:
        rows = csv.reader(f)
        header = [h.strip() for h in next(rows, [])]
        wanted = ["frame"] + [f"{p}_{a}" for p in PARTS for a in "xyz"]
        missing = [c for c in wanted if c not in header]
        if missing:
            raise InputError(f"{path}: no column(s) {', '.join(missing)} (needs frame, head_x ... r_hand_z)", "oracle")
        cols = [header.index(c) for c in wanted]
        out: dict[int, np.ndarray] = {}
        for line, row in enumerate(rows, start=2):
            if not row:
                continue
            try:
                cells = [row[i].strip() if i < len(row) else "" for i in cols]
                frame = int(float(cells[0]))
                xyz = np.array([float(c) if c else np.nan for c in cells[1:]]).reshape(3, 3)
            except ValueError as exc:
                raise InputError(f"{path}: line {line}: not a number ({exc})", field="oracle") from None
            out[frame] = xyz
    return out


class OracleCues:
    """Cues of a folder of silhouettes and head/hand positions, in place of the image cue front end.

    Parameters
    ----------
    folder : the folder (``silhouettes/<camera>/NNNNNN.png`` and ``joints.csv``), e.g. a scene's ``groundtruth/``.
    noise_m : standard deviation of the Gaussian noise added to each coordinate of the positions, m.
    miss_rate : probability that a hand is dropped in a frame.
    seed : seed of the noise.
    rig : the working-size rig the silhouettes are given for (or bind it later with :meth:`for_rig`,
        as :class:`~ambicap.Pipeline` does).
    interpolation : OpenCV interpolation of masks of another size than the working one
        (nearest by default; the float mask is resized, so ``cv2.INTER_AREA`` gives fractional edges).
    """

    def __init__(
        self,
        folder,
        noise_m: float = 0.0,
        miss_rate: float = 0.0,
        seed: int = 0,
        rig: CameraRig | None = None,
        interpolation: int = cv2.INTER_NEAREST,
    ):
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise InputError(f"oracle folder {self.folder} does not exist", field="oracle")
        if noise_m < 0 or not 0.0 <= miss_rate <= 1.0:
            raise ValueError(f"oracle noise must be >= 0 m and miss rate in [0, 1], got {noise_m}, {miss_rate}")
        self.noise_m = float(noise_m)
        self.miss_rate = float(miss_rate)
        self.interpolation = interpolation
        self.rng = np.random.default_rng(seed)
        self.parts = read_parts_csv(self.folder / "joints.csv")
        self.rig: CameraRig | None = None
        self.folders: list[Path] = []
        self._next = 0
        self._warned: set[str] = set()
        if rig is not None:
            self.for_rig(rig)

    def for_rig(self, rig: CameraRig) -> OracleCues:
        """Bind to the working-size rig (its camera names find the silhouette folders); returns self."""
        root = self.folder / "silhouettes"
        subdirs = sorted(p for p in root.iterdir() if p.is_dir()) if root.is_dir() else []
        by_key: dict[str, list[Path]] = {}
        for p in subdirs:
            by_key.setdefault(normalise_name(p.name), []).append(p)
        folders = []
        for name in rig.names:
            exact = [p for p in subdirs if p.name == name]
            hits = exact or by_key.get(normalise_name(name), [])
            if len(hits) != 1:
                found = [p.name for p in subdirs]
                raise InputError(
                    f"{root}: no silhouette folder for camera {name} (folders: {found or 'none'})", field="oracle"
                )
            folders.append(hits[0])
        self.rig, self.folders = rig, folders
        return self

    # ------------------------------------------------------------- per frame
    def mask(self, c: int, index: int) -> np.ndarray | None:
        """Camera ``c``'s (H, W) float32 mask of frame ``index`` at the working size, in {0, 1}; None if no file."""
        assert self.rig is not None, "OracleCues: bind a rig first (for_rig)"
        path = self.folders[c] / f"{index:06d}.png"
        img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE) if path.is_file() else None
        if img is None:
            return None
        m = (img > 127).astype(np.float32)
        cam = self.rig[c]
        if m.shape != (cam.height, cam.width):
            m = np.asarray(cv2.resize(m, (cam.width, cam.height), interpolation=self.interpolation), np.float32)
        return m

    def silhouettes(self, index: int) -> list[np.ndarray | None]:
        """Per camera the mask of frame ``index`` (None, with a warning once per camera, where its file is missing)."""
        assert self.rig is not None, "OracleCues: bind a rig first (for_rig)"
        out = []
        for c, name in enumerate(self.rig.names):
            m = self.mask(c, index)
            if m is None and name not in self._warned:
                self._warned.add(name)
                log.warning(
                    "oracle: no silhouette %s for frame %d: camera %s delivers nothing in such frames",
                    self.folders[c] / f"{index:06d}.png",
                    index,
                    name,
                )
            out.append(m)
        return out

    def hypothesis(self, index: int) -> Part3D:
        """The head and hands of frame ``index`` with their noise (a part without a position is None)."""
        xyz = self.parts.get(int(index))
        parts = {}
        for k, name in enumerate(PARTS):
            p = (xyz[k] if xyz is not None else np.full(3, np.nan)) + self.rng.normal(0, self.noise_m, 3)
            missing = name != "head" and self.rng.random() < self.miss_rate
            parts[name] = None if missing or not np.all(np.isfinite(p)) else p
        return Part3D(parts["head"], parts["l_hand"], parts["r_hand"])

    def process(self, frames=None, t: float | None = None, index: int | None = None) -> FrameCues:
        """The cues of frame ``index`` as :meth:`CueExtractor.process <ambicap.cues.CueExtractor.process>` gives them.

        ``frames`` (the camera images) and ``t`` are not used; without ``index`` the
        frames are counted from 0 in calls.
        """
        t0 = time.perf_counter()
        if index is None:
            index = self._next
        self._next = index + 1
        sil = self.silhouettes(index)
        hyp = self.hypothesis(index)
        n = len(sil)
        found = hyp.head is not None or hyp.l_hand is not None or hyp.r_hand is not None
        return FrameCues(
            silhouettes=sil,
            skin=[None] * n,
            blobs_2d=[[] for _ in range(n)],
            blobs_3d=[],
            hypotheses=[hyp] if found else [],
            timings={"total": 1e3 * (time.perf_counter() - t0)},
            valid=[s is not None for s in sil],
            images=[None] * n,
        )

"""The cue modes of the front end and what the learned one adds to a frame (issue 11).

``CueConfig.cues``:

* ``"auto"`` (default): ``"both"`` where MediaPipe imports, else ``"paper"``
  (:func:`resolve_cues`; the front end resolves it once, logs which, and
  records the resolved mode);
* ``"paper"``: the paper's cues alone (background-subtraction
  silhouettes, skin blobs triangulated to head/hands; no trained network);
* ``"learned"``: a 2D pose detector (:class:`~ambicap.cues.keypoints2d.KeypointDetector`,
  by default MediaPipe Pose, :mod:`ambicap.cues.mediapipe_pose`, the optional
  ``learned`` extra) runs on each camera's working-size image; its keypoints
  fill :attr:`~ambicap.cues.FrameCues.keypoints2d` and the tracker's head/hands
  hypotheses come from their triangulation only (the skin hypotheses, and so
  the front end's skin blobs, apex, labelling and facing cue, are skipped;
  ``FrameCues.facing`` is None); the silhouette is the detector's person mask, thresholded
  (``learned_silhouette="mask"``), or that mask fused with the
  background-subtraction silhouette (``"fused"``), or the latter alone
  (``"background"``);
* ``"both"``: the paper's cues and the learned ones (skin hypotheses kept
  after the keypoint hypothesis, silhouettes fused by default).

Fusion (``"fused"``): :math:`I_s = (I_{bg} + [m > t]) / 2`, i.e. 1 where the
background subtraction and the mask agree on the person, 1/2 where only one
says so, 0 elsewhere: the silhouette term charges a model point on a contested
pixel half, and the dual term draws its foreground samples (``I_s > 0.5``)
only where both agree.
"""

from __future__ import annotations

import copy
import logging
from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor

import numpy as np

from .keypoints2d import KeypointDetector, Keypoints2D
from .mediapipe_pose import INSTALL_HINT, import_mediapipe, mediapipe_available

log = logging.getLogger(__name__)

__all__ = [
    "CUE_CHOICES",
    "CUE_MODES",
    "LEARNED_SILHOUETTES",
    "DetectorSet",
    "check_cue_mode",
    "default_silhouette",
    "fuse_silhouette",
    "learned_available",
    "require_learned",
    "resolve_cues",
]

CUE_MODES = ("paper", "learned", "both")
#: what a user may ask for: a mode, or "auto"
CUE_CHOICES = ("auto", *CUE_MODES)
LEARNED_SILHOUETTES = ("mask", "fused", "background")
#: what ``learned_silhouette=None`` means in each mode
_DEFAULT_SILHOUETTE = {"paper": "background", "learned": "mask", "both": "fused"}


def check_cue_mode(cues: str, learned_silhouette: str | None) -> None:
    """ValueError (one line) for an unknown cue mode or silhouette source."""
    if cues not in CUE_CHOICES:
        raise ValueError(f"cues must be one of {', '.join(CUE_CHOICES)}, not {cues!r}")
    if learned_silhouette is not None and learned_silhouette not in LEARNED_SILHOUETTES:
        raise ValueError(
            f"learned_silhouette must be one of {', '.join(LEARNED_SILHOUETTES)} or None, not {learned_silhouette!r}"
        )


def resolve_cues(cues: str, detector=None) -> tuple[str, str]:
    """The cue mode that runs for ``cues`` and why: ``(mode, reason)``.

    ``"auto"`` is ``"both"`` when a ``detector`` is given or MediaPipe imports, else ``"paper"``
    (the reason then names the command that installs the learned cue); any other mode is itself.
    """
    if cues != "auto":
        return cues, "asked for"
    if detector is not None:
        return "both", "a keypoint detector was given"
    try:
        import_mediapipe()
    except ImportError:
        return "paper", f"MediaPipe is not installed; for the learned keypoints: {INSTALL_HINT}"
    return "both", "MediaPipe is installed"


def default_silhouette(cues: str, learned_silhouette: str | None) -> str:
    """The silhouette source of a mode (``learned_silhouette`` when given)."""
    return learned_silhouette or _DEFAULT_SILHOUETTE[cues]


def learned_available() -> bool:
    """True when MediaPipe is installed (:func:`~ambicap.cues.mediapipe_pose.mediapipe_available`)."""
    return mediapipe_available()


def require_learned() -> None:
    """Raise an ImportError naming the install command when MediaPipe is not installed."""
    try:
        import_mediapipe()
    except ImportError as exc:
        raise ImportError(f"--cues learned/both needs MediaPipe, which is not installed: {exc}") from None


class DetectorSet:
    """One :class:`KeypointDetector` per camera (a video-mode detector tracks one camera's frames).

    ``detector``: None (MediaPipe Pose, one per camera, built here), a detector
    (used for every camera), or a sequence of them in camera order. A deep copy
    of the set (the front end's copy that sizes the body) shares the detectors:
    a detector's graph cannot be copied, and a video-mode one re-detects when
    the frames it is given jump.

    With a distinct detector per camera, the cameras' detections run in worker
    threads (one per camera): MediaPipe's graph runs in C++ and releases the
    GIL, so the cameras overlap each other and, through :meth:`submit`, the
    front end's own stages. One detector shared by all cameras runs in the
    caller's thread, in camera order (it may keep state between calls).
    ``threads``: worker threads (None: one per camera; 0: none, every detection
    in the caller's thread at :meth:`submit`).

    A detection that raises, or returns something that is not a usable
    :class:`~ambicap.cues.keypoints2d.Keypoints2D` (wrong shapes, no finite
    keypoint, a mask of another size than the image), counts as "nobody found"
    for that camera and frame: the other cues go on. Such frames are counted per
    camera in :attr:`failures` (the run log records them) and logged once per camera.
    """

    def __init__(
        self,
        n_cameras: int,
        detector: KeypointDetector | Sequence[KeypointDetector] | None = None,
        threads: int | None = None,
    ):
        if detector is None:
            require_learned()
            from .mediapipe_pose import MediaPipePoseDetector  # noqa: PLC0415 - optional extra

            self.detectors: list = [MediaPipePoseDetector() for _ in range(n_cameras)]
        elif isinstance(detector, Sequence):
            if len(detector) != n_cameras:
                raise ValueError(f"{len(detector)} detectors for {n_cameras} cameras")
            self.detectors = list(detector)
        else:
            self.detectors = [detector] * n_cameras
        for d in self.detectors:
            if not isinstance(d, KeypointDetector):
                raise TypeError(f"a keypoint detector needs a detect(image) method, got {type(d).__name__}")
        distinct = len({id(d) for d in self.detectors}) == len(self.detectors)
        n = len(self.detectors) if threads is None else int(threads)
        self._pool = ThreadPoolExecutor(n) if distinct and n > 0 else None
        #: per camera, the frames whose detection raised or gave an unusable result
        self.failures = [0] * len(self.detectors)

    def _detect(self, camera: int, image: np.ndarray) -> Keypoints2D | None:
        """Camera ``camera``'s detection, with a failure or an unusable result read as None (counted)."""
        try:
            det = self.detectors[camera].detect(image)
            problem = None if det is None else _unusable(det, image.shape[:2])
        except Exception as exc:  # a detector's own fault must not stop the other cues
            det, problem = None, f"{type(exc).__name__}: {(str(exc).splitlines() or [''])[0]}"
        if problem is None:
            return det
        if self.failures[camera] == 0:
            log.warning(
                "camera %d: keypoint detection failed (%s); that camera's frame goes on without it", camera, problem
            )
        self.failures[camera] += 1
        return None

    def __deepcopy__(self, memo) -> DetectorSet:
        return copy.copy(self)

    def submit(self, camera: int, image: np.ndarray | None) -> Future:
        """Start camera ``camera``'s detection in ``image``; ``.result()`` is what :meth:`detect` gives for it.

        A camera's detections must be collected in the order they were submitted
        (a video-mode detector tracks its camera's frames in turn).
        """
        if image is None or self._pool is None:
            done: Future = Future()
            done.set_result(None if image is None else self._detect(camera, image))
            return done
        return self._pool.submit(self._detect, camera, image)

    def detect(self, images: Sequence[np.ndarray | None]) -> list[Keypoints2D | None]:
        """Per camera the detection in its image (None: no image or nobody found)."""
        if len(images) != len(self.detectors):
            raise ValueError(f"{len(images)} images for {len(self.detectors)} cameras")
        futures = [self.submit(c, img) for c, img in enumerate(images)]
        return [f.result() for f in futures]

    def close(self) -> None:
        """Stop the worker threads and release every detector that has a ``close``."""
        if self._pool is not None:
            self._pool.shutdown()
        for d in {id(d): d for d in self.detectors}.values():
            if hasattr(d, "close"):
                d.close()

    def __enter__(self) -> DetectorSet:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _unusable(det, image_hw: tuple[int, int]) -> str | None:
    """Why a detector's result cannot be used (None: it can)."""
    if not isinstance(det, Keypoints2D):
        return f"returned a {type(det).__name__}, not Keypoints2D"
    if not (np.isfinite(det.xy).all(1) & (det.confidence > 0)).any():
        return "no finite keypoint"
    if not np.isfinite(det.confidence).all():
        return "non-finite confidences"
    if det.mask is not None and np.shape(det.mask) != tuple(image_hw):
        return f"a person mask of {np.shape(det.mask)} for an image of {tuple(image_hw)}"
    return None


def fuse_silhouette(
    background: np.ndarray | None, det: Keypoints2D | None, source: str, threshold: float = 0.5
) -> np.ndarray | None:
    """One camera's silhouette ``I_s`` (float32 in [0, 1]) from the background one and the detector's mask.

    Without a mask (no detection, or a detector that gives none) the background silhouette is kept.
    """
    if source == "background" or background is None or det is None or det.mask is None:
        return background
    mask = np.asarray(det.mask, np.float32)
    if mask.shape != background.shape:
        raise ValueError(f"person mask is {mask.shape}, silhouette is {background.shape}")
    person = (mask > threshold).astype(np.float32)
    if source == "mask":
        return person
    return np.float32(0.5) * (background + person)

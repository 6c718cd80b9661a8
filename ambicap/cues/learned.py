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

Fewer detections a frame (``CueConfig.detect_every``, ``detect_crop``; figures in
docs/decisions/speed.md, "Fewer and smaller detections"): the detector is the
largest cost of a frame of ``both``, and a model-based filter does not need every
camera's keypoints every frame. :meth:`DetectorSet.plan` decides per frame which
cameras detect (round robin, camera ``c`` on the frames ``n`` with ``(n + c) %
detect_every == 0``; the others' keypoints are None for that frame, so the
keypoint term and the triangulation skip them) and on what: the whole image, or
(``detect_crop``) a square around the projection of the previous estimate that
the feedback brought (:class:`Crop`), whose keypoints and mask are mapped back
to the whole image's pixels. The whole image again after a camera's detection
found nobody, and wherever there is no estimate.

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
from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numpy as np

from .keypoints2d import KeypointDetector, Keypoints2D
from .mediapipe_pose import INSTALL_HINT, import_mediapipe, mediapipe_available

log = logging.getLogger(__name__)

__all__ = [
    "CUE_CHOICES",
    "CUE_MODES",
    "LEARNED_SILHOUETTES",
    "Crop",
    "DetectorSet",
    "Job",
    "check_cue_mode",
    "check_schedule",
    "crop_around",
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


def check_schedule(every: int, crop: int | None) -> None:
    """ValueError (one line) for a detection schedule that cannot run (``CueConfig.detect_every``, ``detect_crop``)."""
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise ValueError(f"detect_every must be a whole number >= 1, not {every!r}")
    if crop is not None and (isinstance(crop, bool) or not isinstance(crop, (int, np.integer)) or crop < 64):
        raise ValueError(f"detect_crop must be None or a whole number of px >= 64, not {crop!r}")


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


#: margin of a crop around the estimate's projection, as a fraction of the projection's longer side
#: on each side (the body moves between frames; MediaPipe's own region of interest is 1.25 times the body)
CROP_MARGIN = 0.2


@dataclass(frozen=True)
class Crop:
    """A square window of a camera's image, resized to ``size`` x ``size`` px for the detector.

    ``x0``, ``y0``: its top-left corner and ``side`` its width, in px of the whole image (it may
    reach past the image's border: those pixels are black in the crop).
    """

    x0: float
    y0: float
    side: float
    size: int

    @property
    def scale(self) -> float:
        """Crop pixels per image pixel."""
        return self.size / self.side

    def matrix(self) -> np.ndarray:
        """(2, 3) affine map from the image's pixels to the crop's."""
        s = self.scale
        return np.array([[s, 0.0, -self.x0 * s], [0.0, s, -self.y0 * s]])

    def cut(self, image: np.ndarray) -> np.ndarray:
        """The (size, size[, 3]) crop of ``image`` (area interpolation when it shrinks)."""
        flags = cv2.INTER_AREA if self.scale < 1.0 else cv2.INTER_LINEAR
        return cv2.warpAffine(image, self.matrix(), (self.size, self.size), flags=flags, borderMode=cv2.BORDER_CONSTANT)

    def to_image(self, det: Keypoints2D, image_hw: tuple[int, int]) -> Keypoints2D:
        """A detection in the crop in the whole image's pixels (the mask is 0 outside the crop)."""
        s, off = self.scale, np.array([self.x0, self.y0])
        mask = None
        if det.mask is not None:
            h, w = image_hw
            flags = cv2.WARP_INVERSE_MAP | cv2.INTER_LINEAR
            mask = cv2.warpAffine(np.asarray(det.mask, np.float32), self.matrix(), (w, h), flags=flags)
        feet = None if det.feet_xy is None else det.feet_xy / s + off
        return Keypoints2D(det.xy / s + off, det.confidence, mask, feet, det.feet_confidence)


def crop_around(mask: np.ndarray | None, size: int, margin: float = CROP_MARGIN) -> Crop | None:
    """The square :class:`Crop` around the non-zero pixels of ``mask`` (H, W), ``margin`` of its longer side
    added on each side; None when ``mask`` is None or empty."""
    if mask is None:
        return None
    x, y, w, h = cv2.boundingRect(np.ascontiguousarray(mask, np.uint8))
    if w == 0 or h == 0:
        return None
    side = max(w, h) * (1.0 + 2.0 * margin)
    return Crop(x + 0.5 * w - 0.5 * side, y + 0.5 * h - 0.5 * side, side, int(size))


class Job(NamedTuple):
    """What a camera's detector does in a frame (:meth:`DetectorSet.plan`): ``due`` (detect at all) and
    ``crop`` (None: the whole image)."""

    due: bool = True
    crop: Crop | None = None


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

    ``every``: each camera detects on every ``every``-th frame of :meth:`plan`, the
    cameras in turn; ``crop``: the side (px) of the square crop around the
    estimate's projection a detection is given (None: the whole image). With
    ``crop``, the MediaPipe detectors built here do not smooth their person mask
    over time (MediaPipe's smoothing refuses images of changing size, and
    successive crops' masks are in different pixels).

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
        every: int = 1,
        crop: int | None = None,
    ):
        check_schedule(every, crop)
        if detector is None:
            require_learned()
            from .mediapipe_pose import MediaPipePoseDetector  # noqa: PLC0415 - optional extra

            smooth = None if crop is None else False
            self.detectors: list = [MediaPipePoseDetector(smooth_segmentation=smooth) for _ in range(n_cameras)]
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
        self.every = int(every)
        self.crop = crop
        self._frame = 0
        #: per camera, whether its last detection found nobody (its next one is on the whole image)
        self._lost = [True] * len(self.detectors)

    def plan(self, body_masks: Sequence[np.ndarray | None] | None = None) -> list[Job]:
        """This frame's :class:`Job` per camera; each call is a new frame.

        ``body_masks``: per camera the (H, W) projection of the previous estimate in the
        image the detector will get (the front end's feedback), or None; with ``crop``, a
        camera whose last detection found someone detects in the :func:`crop_around` it.
        """
        frame, self._frame = self._frame, self._frame + 1
        jobs = []
        for c in range(len(self.detectors)):
            due = (frame + c) % self.every == 0
            crop = None
            if due and self.crop is not None and body_masks is not None and not self._lost[c]:
                crop = crop_around(body_masks[c], self.crop)
            jobs.append(Job(due, crop))
        return jobs

    def _detect(self, camera: int, image: np.ndarray, crop: Crop | None = None) -> Keypoints2D | None:
        """Camera ``camera``'s detection (in ``crop`` of ``image``, mapped back to ``image``'s pixels), with a
        failure or an unusable result read as None (counted)."""
        seen = image if crop is None else crop.cut(image)
        try:
            det = self.detectors[camera].detect(seen)
            problem = None if det is None else _unusable(det, seen.shape[:2])
        except Exception as exc:  # a detector's own fault must not stop the other cues
            det, problem = None, f"{type(exc).__name__}: {(str(exc).splitlines() or [''])[0]}"
        self._lost[camera] = det is None or problem is not None
        if problem is None:
            return det if det is None or crop is None else crop.to_image(det, image.shape[:2])
        if self.failures[camera] == 0:
            log.warning(
                "camera %d: keypoint detection failed (%s); that camera's frame goes on without it", camera, problem
            )
        self.failures[camera] += 1
        return None

    def __deepcopy__(self, memo) -> DetectorSet:
        # The copy (the front end's that sizes the body from frames spread over the clip) detects in
        # every camera's whole image: it triangulates each frame's keypoints, and has no feedback.
        dup = copy.copy(self)
        dup.every, dup.crop, dup._lost = 1, None, list(self._lost)
        return dup

    def submit(self, camera: int, image: np.ndarray | None, job: Job | None = None) -> Future:
        """Start camera ``camera``'s detection in ``image`` as ``job`` says (None: due, the whole image);
        ``.result()`` is what :meth:`detect` gives for it (None when the job is not due).

        A camera's detections must be collected in the order they were submitted
        (a video-mode detector tracks its camera's frames in turn).
        """
        job = job or Job()
        if image is None or not job.due or self._pool is None:
            done: Future = Future()
            done.set_result(None if image is None or not job.due else self._detect(camera, image, job.crop))
            return done
        return self._pool.submit(self._detect, camera, image, job.crop)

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

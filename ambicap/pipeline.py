"""The whole capture for one person: images of calibrated cameras in, a body estimate out, frame after frame.

A :class:`Pipeline` chains the two halves of Fontmarty, Lerasle & Danes
(ICIP 2008, fig. 1):

1. :class:`~ambicap.cues.CueExtractor` on the calibration rig: silhouettes
   from background subtraction and labelled 3D head/hands hypotheses from
   skin blobs (sections 3.1, 3.2, 4.1); it works on images resized to a
   working size, with cameras scaled to match (its *working rig*);
2. :class:`~ambicap.tracker.Tracker` on that working rig: IK proposals, the
   silhouette likelihood and the particle filter;
3. what the estimate tells the cue front end, as one value
   (:class:`~ambicap.cues.CueFeedback`, :meth:`~ambicap.cues.CueExtractor.feedback`): its head and
   hands for the blob tracks, its facing for the left/right vote, its projection for the background
   update. Data flows one way: no stage writes into another's objects.

A *cue source* can stand in for the image cues: any object with
``for_rig(working_rig)`` (bind, returns the source) and ``process(frames, t, index)``
returning a :class:`~ambicap.cues.FrameCues`, such as
:class:`~ambicap.cues.oracle.OracleCues` (silhouettes and head/hand positions
read from a folder, to measure the estimator apart from the cues). The
tracker, its working rig and the feedback are then unchanged.

Images are given per camera name, as a :class:`~ambicap.io.MultiCameraInput`
yields them; :meth:`Pipeline.from_inputs` builds a pipeline for such an input
and initialises its background (the input's empty frames where it has them,
else frames spread over the clip).

Body size
---------
The model is the template scaled to the subject's stature
(:meth:`~ambicap.body.BodyDimensions.scaled`), decided once before the
pipeline is built (:meth:`Pipeline.from_inputs`), the stature coming from, in
this order: ``TrackerConfig.subject_height`` (``--height``); an estimate
(:func:`estimate_size`, :mod:`ambicap.body.size`: the top of the head in the
silhouettes over many frames; with a learned detector, the lengths of the long
bones between its triangulated keypoints,
:class:`~ambicap.cues.keypoints3d.KeypointSize`, which do not change when the
subject bends) from the cues of ``size_frames`` frames spread over a file
input (the background samples when they were read, else a second, skipping
read with ``reopen``; for a cue source, its frames at spread indices), or, for
a live input (or one without ``reopen``), of its first second, read ahead
through a :class:`ReplayingInput` that then yields those frames again, so that
every frame is tracked. The cues of the estimate come from a copy of the cue
front end (or of the cue source), so its tracks and adaptive models (the cue
source's noise draws) are left as they are. Every output sees one model from
the first frame on. :attr:`Pipeline.size_info` says where the dimensions came
from (``source``: ``subject_height``, ``estimated``, ``template``, ``given``)
and, for an estimate, the stature (``stature_m``, within 2 cm on the synthetic
subjects), the height tracked with (``height_m``: by default the top of the
head in motion, a few cm under the stature, which the tracker fits better
while its legs stay straighter than the subject's; :data:`MODEL_HEIGHT`), the
frames it used and their spread, and ``floor_estimate_m``: the height of the
silhouettes' lowest points (:meth:`SizeEstimator.floor_estimate`), with an
info line when it is far from the calibration's ``Z = 0``.
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import time
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ambicap.body import DEFAULT_DIMENSIONS, KEYPOINT_INDEX, BodyDimensions, BodyModel
from ambicap.body.size import SizeEstimator
from ambicap.cameras import CameraRig
from ambicap.cues import CueConfig, CueExtractor, CueFeedback, FrameCues
from ambicap.cues.facing import body_front
from ambicap.cues.keypoints3d import KeypointSize, triangulate_keypoints
from ambicap.timing import StageTimer
from ambicap.tracker import Tracker, TrackerConfig, TrackStep

if TYPE_CHECKING:
    from ambicap.io import MultiCameraInput

log = logging.getLogger("ambicap")

#: Keypoints of the estimate fed back to the cue front end's head/hand tracks, in its argument order.
FEEDBACK_KEYPOINTS: tuple[str, str, str] = ("head", "l_hand", "r_hand")


class Pipeline:
    """Cue front end + tracker + feedback for one subject.

    Parameters
    ----------
    rig : the calibrated cameras (calibration image sizes), in the order of the cues.
    fps : frame rate of the input, frames/s (for the dynamics).
    cues : :class:`~ambicap.cues.CueConfig` (default: BGR frames, ``fps`` as its time step).
    tracker : :class:`~ambicap.tracker.TrackerConfig` (default settings).
    footage_sizes : per camera (w, h) of the delivered frames when known in advance
        (default: the calibration's). The tracker's cameras are fixed when the
        pipeline is built, so give them when the footage differs from the calibration.
    cue_source : a cue source in place of the image cues (see the module docstring),
        e.g. :class:`~ambicap.cues.oracle.OracleCues`; bound here to the working rig.
    dimensions : body dimensions of the model (default: the template, scaled to
        ``tracker.subject_height`` when given); :meth:`from_inputs` estimates them.
    detector : the 2D keypoint detector of ``cues.cues`` "learned" / "both" (see
        :class:`~ambicap.cues.CueExtractor`; None: MediaPipe Pose). Its keypoints go to the tracker.
    size_info : what ``dimensions`` came from (:attr:`size_info`; default: ``given``, or the
        subject height or template when no dimensions are given).
    extractor : a cue front end already built for ``rig`` (its background initialised), in place of
        one built from ``cues``, ``footage_sizes`` and ``detector`` (:meth:`from_inputs` sizes the
        body with a copy of it before the tracker is built).
    """

    def __init__(
        self,
        rig: CameraRig,
        fps: float,
        cues: CueConfig | None = None,
        tracker: TrackerConfig | None = None,
        footage_sizes: Sequence[tuple[int, int] | None] | None = None,
        cue_source: Any = None,
        dimensions: BodyDimensions | None = None,
        detector: Any = None,
        *,
        size_info: dict | None = None,
        extractor: CueExtractor | None = None,
    ):
        if extractor is None:
            extractor = CueExtractor(rig, cues or CueConfig(fps=fps), footage_sizes=footage_sizes, detector=detector)
        self._extractor = extractor
        self._tracker = Tracker(self._extractor.rig, fps, tracker, dimensions=dimensions)
        self._source = None if cue_source is None else cue_source.for_rig(self._extractor.rig)
        self._feedback_index = [KEYPOINT_INDEX[k] for k in FEEDBACK_KEYPOINTS]
        cfg = self._tracker.config
        #: where the model's dimensions came from (run.json's ``model.size``; see the module docstring)
        self.size_info: dict
        if size_info is not None:
            self.size_info = dict(size_info)
        elif cfg.subject_height is not None:
            self.size_info = {"source": "subject_height", "height_m": float(cfg.subject_height)}
        elif dimensions is not None:
            self.size_info = {"source": "given", "height_m": dimensions.height}
        else:
            self.size_info = {"source": "template", "height_m": self._tracker.model.dimensions.height}

    @classmethod
    def from_inputs(
        cls,
        inp: MultiCameraInput | ReplayingInput,
        tracker: TrackerConfig | None = None,
        cues: CueConfig | None = None,
        *,
        cameras: Sequence[str] | None = None,
        background_samples: Mapping[str, Sequence[np.ndarray]] | None = None,
        background_frames: int = 25,
        reopen=None,
        cue_source: Any = None,
        size_frames: int = 25,
        live_size_frames: int | None = None,
        detector: Any = None,
    ) -> Pipeline:
        """A pipeline for the cameras of an opened input, its background initialised, its model sized.

        The body size is decided first (see the module docstring), then the pipeline is built with it.

        Parameters
        ----------
        inp : opened inputs (:func:`ambicap.io.open_inputs`); a :class:`ReplayingInput` around them
            where the size comes from the first frames (no ``reopen``, no background samples, no cue
            source, no ``tracker.subject_height``): they are read ahead here, and iterating the
            wrapper yields them again before the rest.
        tracker : tracker settings.
        cues : cue settings (default: the input's Bayer pattern and frame rate).
        cameras : the cameras to track with (default: all of the input's).
        background_samples : camera -> frames of the clip to learn a background from,
            for cameras the input has no empty frame of (default: read with
            :func:`background_samples` when ``reopen`` is given).
        background_frames, reopen : see :func:`background_samples`.
        cue_source : a cue source in place of the image cues (no background is then learned).
        size_frames : frames spread over a file input to estimate the subject's height from
            (see the module docstring; 0: keep the template), unless ``tracker.subject_height`` is given.
        live_size_frames : without such frames (a live input, no ``reopen``), the first frames,
            read ahead, that the estimate is made from (default: one second).
        detector : the keypoint detector of the learned cue modes (None: MediaPipe Pose).

        Raises
        ------
        ValueError : the size comes from the first frames and ``inp`` is not a :class:`ReplayingInput`.
        """
        names = list(cameras if cameras is not None else inp.camera_names)
        cue_config = cues or CueConfig(bayer=inp.bayer, fps=inp.fps)
        rig = CameraRig([inp.rig[n] for n in names])
        sizes = footage_sizes_of(inp, names)
        kind = (tracker or TrackerConfig()).model
        estimate = size_frames > 0 and (tracker is None or tracker.subject_height is None)
        extractor = CueExtractor(rig, cue_config, footage_sizes=sizes, detector=detector)
        size = None
        if cue_source is not None:
            source = cue_source.for_rig(extractor.rig)
            if estimate:
                size = size_from_source(source, spread_indices(inp, size_frames), extractor.rig, kind)
        else:
            if background_samples is None and any(n not in inp.backgrounds for n in names):
                background_samples = background_samples_of(inp, reopen, background_frames)
            initialise_background(extractor, inp, names, background_samples)
            if estimate:
                frames = synchronised_frames(background_samples, names)
                if frames is None and reopen is not None:
                    frames = synchronised_frames(background_samples_of(inp, reopen, size_frames), names)
                if frames is not None:
                    size = size_from_frames(extractor, frames, kind, f"{len(frames)} frames spread over the clip")
                else:
                    first = _read_ahead(inp, live_size_frames or max(1, round(inp.fps)))
                    images, times = [f[2] for f in first], [f[1] for f in first]
                    size = size_from_frames(extractor, images, kind, "the first frames", times=times)
        return cls(
            rig,
            inp.fps,
            cue_config,
            tracker,
            footage_sizes=sizes,
            cue_source=cue_source,
            dimensions=None if size is None else size.dimensions,
            detector=detector,
            size_info=None if size is None else size.info,
            extractor=extractor,
        )

    # ------------------------------------------------------------ properties
    @property
    def rig(self) -> CameraRig:
        """The calibrated cameras (calibration image sizes)."""
        return self._extractor.calib_rig

    @property
    def working_rig(self) -> CameraRig:
        """The cameras at the working size: they match ``step.cues.silhouettes`` and the tracker."""
        return self._extractor.rig

    @property
    def cameras(self) -> list[str]:
        """Camera names, in the order of the cues."""
        return list(self._extractor.calib_rig.names)

    @property
    def model(self) -> BodyModel:
        """The tracked body model (its ``dof_names``, ``joints(state)``, dimensions)."""
        return self._tracker.model

    @property
    def fps(self) -> float:
        return self._tracker.fps

    @property
    def config(self) -> TrackerConfig:
        return self._tracker.config

    @property
    def cue_config(self) -> CueConfig:
        return self._extractor.config

    @property
    def extractor(self) -> CueExtractor:
        """The cue front end (for its debug drawing and per-camera state)."""
        return self._extractor

    @property
    def cue_source(self) -> Any:
        """The cue source in place of the image cues, or None (the extractor's cues)."""
        return self._source

    @property
    def tracker(self) -> Tracker:
        """The tracker (its filter, prior and likelihood)."""
        return self._tracker

    # ------------------------------------------------------------ background
    def set_background(self, camera: str | int, image: np.ndarray) -> None:
        """Initialise one camera's background from an empty frame (camera name or index)."""
        self._extractor.set_background(camera, image)

    def learn_background(
        self, images_per_camera: Mapping[str, Sequence[np.ndarray]] | Sequence[Sequence[np.ndarray] | None]
    ) -> None:
        """Learn backgrounds from frames of the clip (the person may be in all of them).

        ``images_per_camera``: camera name -> frames (>= 5 recommended), or a list in
        camera order with None for a camera to leave as it is.
        """
        if isinstance(images_per_camera, Mapping):
            images_per_camera = [images_per_camera.get(n) for n in self.cameras]
        self._extractor.learn_background(images_per_camera)

    # ------------------------------------------------------------- per frame
    def cues(
        self, images: Mapping[str, np.ndarray | None], t: float | None = None, index: int | None = None
    ) -> FrameCues:
        """The cues of one synchronised set of images (camera name -> frame or None), time ``t`` in s.

        ``index`` is the frame number, which a cue source reads its cues by (the image cues ignore it).
        """
        frames = [images.get(n) for n in self.cameras]
        if self._source is not None:
            return self._source.process(frames, t=t, index=index)
        return self._extractor.process(frames, t=t)

    def step(
        self, images: Mapping[str, np.ndarray | None], t: float | None = None, index: int | None = None
    ) -> TrackStep:
        """Track one frame: camera name -> image (None or absent: no frame), time ``t`` in s, frame number ``index``.

        Returns the :class:`~ambicap.tracker.TrackStep` with its ``cues``; its
        ``timings`` hold ``cues_ms`` before the tracker's stages.
        """
        timer = StageTimer()
        with timer("cues_ms"):
            cues = self.cues(images, t, index)
        facing = (cues.facing, cues.facing_confidence) if getattr(cues, "facing", None) is not None else None
        cpu0 = time.thread_time()
        step = self._tracker.step(cues.silhouettes, cues.hypotheses, facing, getattr(cues, "keypoints2d", None))
        step = dataclasses.replace(
            step, cues=cues, timings={**timer.ms, **step.timings}, cpu_ms=1e3 * (time.thread_time() - cpu0)
        )
        self._extractor.feedback(self.cue_feedback(step.joints, step.state))
        return step

    def cue_feedback(self, joints: np.ndarray | None, state: np.ndarray | None = None) -> CueFeedback:
        """What an estimate tells the cue front end (:class:`~ambicap.cues.CueFeedback`).

        ``joints``: the estimate's (17, 3) keypoints (world, m), None without an estimate; ``state``: its
        (D,) state, whose projection per camera the next background update leaves alone
        (``CueConfig.body_prior``; None: no projection).
        """
        ex = self._extractor
        masks = None
        if state is not None and ex.config.body_prior and self._source is None:
            import cv2

            from ambicap.likelihood import projected_mask

            # at half resolution (a quarter of the raster's time): the update dilates it by a margin anyway
            half = [projected_mask(self._tracker.model, state, cam, scale=2) for cam in ex.rig]
            masks = [cv2.resize(m, cam.size, interpolation=cv2.INTER_NEAREST) for m, cam in zip(half, ex.rig)]
        if joints is None:
            return CueFeedback(body_masks=masks)
        head, l_hand, r_hand = (joints[k] for k in self._feedback_index)
        # body_front: the hand labels consistent with the body's facing
        return CueFeedback(head, l_hand, r_hand, body_front(joints), masks)

    def feedback(self, joints: np.ndarray, state: np.ndarray | None = None) -> None:
        """Give the cue front end an estimate: its (17, 3) keypoints (world, m) and, optionally, its state (D,).

        :meth:`step` does it (:meth:`cue_feedback`); call it when stepping :attr:`tracker` with cues of your own.
        """
        self._extractor.feedback(self.cue_feedback(joints, state))

    def run(self, frames: Iterable[tuple[int, float, Mapping[str, np.ndarray | None]]]) -> Iterator[TrackStep]:
        """:meth:`step` over ``(index, t, images)`` tuples, as a :class:`~ambicap.io.MultiCameraInput` yields them."""
        for index, t, images in frames:
            yield self.step(images, t, index)


# ------------------------------------------------------------------ helpers on inputs
#: The model the pipeline tracks with, from a size estimate: ``"motion"``, the top of the subject's head
#: in motion (:attr:`~ambicap.body.size.SizeEstimate.height_in_motion`, a few cm under the stature), or
#: ``"stature"`` (:attr:`~ambicap.body.size.SizeEstimate.height`). ``"motion"`` measures better with the
#: floor term off (docs/decisions/body-size.md, "What the tracker is given"): the tracked legs are straighter than the
#: subject's, and a full-size model then puts its feet through the floor. ``--height`` is a stature.
MODEL_HEIGHT = "motion"

#: Statures (m) outside which an estimate is warned about (it is used: :class:`~ambicap.body.size.SizeParams`
#: ``height_range`` rejects only the impossible).
PLAUSIBLE_HEIGHT = (1.0, 2.1)


def size_doubt(est) -> str:
    """Why a :class:`~ambicap.body.size.SizeEstimate` is doubtful ('' when it is not): an unusual stature,
    few frames with a silhouette top, or none (the head centre's height and the template's ratio)."""
    if not PLAUSIBLE_HEIGHT[0] <= est.height <= PLAUSIBLE_HEIGHT[1]:
        return f"outside {PLAUSIBLE_HEIGHT[0]:.1f}-{PLAUSIBLE_HEIGHT[1]:.1f} m"
    if est.source != "silhouette top":
        return "no silhouette showed the top of the head (from the head centre's height)"
    if est.n_frames < 8:
        return f"only {est.n_frames} frames showed the top of the head"
    return ""


@dataclass(frozen=True)
class BodySize:
    """The body size a pipeline is built with (see the module docstring).

    dimensions : the model's :class:`~ambicap.body.BodyDimensions` (the template scaled, or the
        keypoints' bone lengths; the template itself when there was no estimate).
    info : what they came from, :attr:`Pipeline.size_info` (run.json's ``model.size``).
    """

    dimensions: BodyDimensions
    info: dict


def estimate_size(
    cue_frames: Iterable[FrameCues], rig: CameraRig, kind: str, frames: str, *, keypoints: bool = True
) -> BodySize:
    """The body size from the cues of some frames: the silhouettes' top of the head, or the keypoints' bone lengths.

    cue_frames : the :class:`~ambicap.cues.FrameCues` of the frames, at the cameras ``rig`` (a working rig).
    kind : the model's kind (``TrackerConfig.model``: "full" or "upper").
    frames : what the frames were, for the log and ``info["frames"]`` ("25 frames spread over the clip").
    keypoints : use the learned keypoints' bone lengths where the cues have keypoints.
    """
    estimator = SizeEstimator()
    kp_size = KeypointSize() if keypoints else None
    for cues in cue_frames:
        estimator.add_cues(cues, rig)
        if kp_size is not None:
            _add_keypoints(kp_size, cues, rig)
    return _size_of(estimator, kp_size, kind, frames)


def size_from_frames(
    extractor: CueExtractor,
    frames: Sequence[Mapping[str, np.ndarray | None]],
    kind: str,
    what: str,
    *,
    times: Sequence[float] | None = None,
) -> BodySize:
    """The body size from image sets (camera name -> image) through a copy of the cue front end ``extractor``.

    The copy leaves the front end's tracks and adaptive models as they are. ``times``: the frames' time
    stamps, s (default: the front end's frame counter); ``kind``, ``what``: see :func:`estimate_size`.
    """
    ex = copy.deepcopy(extractor)
    cameras = list(ex.calib_rig.names)
    stamps = [None] * len(frames) if times is None else list(times)
    cues = (ex.process([images.get(c) for c in cameras], t=t) for images, t in zip(frames, stamps))
    return estimate_size(cues, ex.rig, kind, what)


def size_from_source(source: Any, indices: Sequence[int], rig: CameraRig, kind: str) -> BodySize:
    """The body size from a bound cue source's frames ``indices``, through a copy of it (its noise draws are kept)."""
    copied = copy.deepcopy(source)
    cues = (copied.process(None, index=int(i)) for i in indices)
    return estimate_size(cues, rig, kind, f"{len(indices)} frames spread over the clip", keypoints=False)


def _add_keypoints(kp_size: KeypointSize, cues: FrameCues, rig: CameraRig) -> None:
    dets = getattr(cues, "keypoints2d", None)
    if dets and any(d is not None for d in dets):
        kp_size.add(triangulate_keypoints(rig, dets))


def _size_of(estimator: SizeEstimator, kp_size: KeypointSize | None, kind: str, frames: str) -> BodySize:
    """The body size from what ``estimator`` and ``kp_size`` gathered over ``frames`` (no estimate: the template)."""
    floor = estimator.floor_estimate()
    if floor is not None and abs(floor) > estimator.params.floor_warn_m:
        # An info line, not a warning: the estimate reads centimetres to decimetres off on fragmented
        # silhouettes (the real sequence: -0.72 m from cam01+cam02).
        log.info(
            "the floor: the silhouettes' lowest points are at Z = %.2f m, far from the calibration's Z = 0 "
            "(is Z up, with the origin on the floor?)",
            floor,
        )
    template = BodyModel(DEFAULT_DIMENSIONS, kind)
    kp = (
        None
        if kp_size is None
        else kp_size.dimensions(DEFAULT_DIMENSIONS, template.joints(template.default_state())[0])
    )
    if kp is not None:
        # Bone lengths of the learned keypoints: they do not depend on the pose (bending, jumping).
        dims, height, n = kp
        log.info("body size: %.3f m from %s (keypoint bone lengths, %d frames)", height, frames, n)
        info = {
            "source": "estimated",
            "frames": frames,
            "height_m": dims.height,
            "method": "keypoint bones",
            "floor_estimate_m": floor,
            "n_frames": n,
        }
        return BodySize(dims, info)
    est = estimator.estimate()
    if est is None:
        log.warning(
            "body size: no estimate from %s (%d frames with a head); tracking with the template of %.2f m "
            "(give --height)",
            frames,
            len(estimator.head_heights),
            DEFAULT_DIMENSIONS.height,
        )
        return BodySize(
            DEFAULT_DIMENSIONS, {"source": "template", "height_m": DEFAULT_DIMENSIONS.height, "frames": frames}
        )
    tracked = est.height if MODEL_HEIGHT == "stature" or est.height_in_motion is None else est.height_in_motion
    log.info(
        "body size: stature %.3f m from %s (%s, %d frames); tracking with %.3f m (%s)",
        est.height,
        frames,
        est.source,
        est.n_frames,
        tracked,
        "the stature" if tracked == est.height else "the top of the head in motion",
    )
    doubt = size_doubt(est)
    if doubt:
        log.warning("body size: %.2f m from %s, %s: check it, or give --height", est.height, frames, doubt)
    info = {"source": "estimated", "frames": frames, **est.as_dict(), "floor_estimate_m": floor}
    info.update(stature_m=est.height, height_m=tracked)
    return BodySize(DEFAULT_DIMENSIONS.scaled(tracked), info)


class ReplayingInput:
    """An input whose first frames can be read ahead: iterating it yields them, then the rest of the same pass.

    Wraps a :class:`~ambicap.io.MultiCameraInput` (every other attribute is the wrapped input's) for
    :meth:`Pipeline.from_inputs`, which sizes the body of a live input from its first second
    (:meth:`read_ahead`); the run then iterates the wrapper and tracks every frame, those included.
    A live camera cannot deliver a frame twice, and a video file is not read back: the frames read
    ahead are kept in memory (one second of images per camera).
    """

    def __init__(self, inp: MultiCameraInput):
        self.inner = inp
        self._pass: Iterator | None = None
        self._buffer: list[tuple[int, float, dict[str, np.ndarray | None]]] = []

    def read_ahead(self, n: int) -> list[tuple[int, float, dict[str, np.ndarray | None]]]:
        """The first ``n`` frames ``(index, t, images)`` (fewer when the input ends before), kept for the iteration."""
        if self._pass is None:
            self._pass = iter(self.inner)
        while len(self._buffer) < n:
            try:
                self._buffer.append(next(self._pass))
            except StopIteration:
                break
        return list(self._buffer[:n])

    def __iter__(self) -> Iterator[tuple[int, float, dict[str, np.ndarray | None]]]:
        rest = self._pass if self._pass is not None else iter(self.inner)
        buffered, self._buffer, self._pass = self._buffer, [], None
        yield from buffered
        yield from rest

    def __len__(self) -> int:
        return len(self.inner)

    def __getattr__(self, name: str):
        return getattr(self.inner, name)

    def __repr__(self) -> str:
        return f"ReplayingInput({self.inner!r}, {len(self._buffer)} frame(s) read ahead)"


def _read_ahead(inp, n: int) -> list[tuple[int, float, dict[str, np.ndarray | None]]]:
    if not isinstance(inp, ReplayingInput):
        raise ValueError(
            "Pipeline.from_inputs: without reopen or background samples the body size comes from the first "
            "frames, read ahead: give it ReplayingInput(inp) and iterate that (or give reopen, size_frames=0 "
            "or TrackerConfig.subject_height)"
        )
    return inp.read_ahead(n)


def footage_sizes_of(inp: MultiCameraInput, cameras: Sequence[str]) -> list[tuple[int, int]]:
    """Per camera (w, h) of the frames ``inp`` delivers: padded frames have the calibration's size."""
    return [inp.rig[n].size if inp.pad_to_calibration else inp.image_sizes[n] for n in cameras]


def spread_indices(inp: MultiCameraInput, n: int) -> list[int]:
    """``n`` frame numbers spread over the whole of a file input (its first ``n`` for an input of unknown length)."""
    total = getattr(inp, "common_length", None) or inp.n_frames or n
    return list(range(0, total, max(1, total // n)))[:n]


def synchronised_frames(
    samples: Mapping[str, Sequence[np.ndarray]] | None, cameras: Sequence[str]
) -> list[dict[str, np.ndarray]] | None:
    """The frames of :func:`background_samples_of` as synchronised sets, or None (none, or a camera missed some)."""
    if not samples or any(n not in samples for n in cameras):
        return None
    counts = {len(samples[n]) for n in cameras}
    if len(counts) != 1 or 0 in counts:
        return None
    return [{n: samples[n][i] for n in cameras} for i in range(counts.pop())]


def background_samples_of(inp: MultiCameraInput, reopen, n: int) -> dict[str, list[np.ndarray]] | None:
    """``n`` frames per camera spread over the whole of a file input, read by a second, skipping pass.

    ``reopen(frames: slice) -> MultiCameraInput`` opens the same inputs again.
    Returns camera name -> frames, or None for a live input or without ``reopen``
    (the cue front end then learns from the first frames of the stream).
    """
    # Spread over the whole clip, not only the frames asked for: a person who
    # stands still through a short range would otherwise become background.
    log.info("no empty background frames: learning the background from %d frames of the clip", n)
    total = getattr(inp, "common_length", None) or inp.n_frames
    if reopen is None or total is None or total < 2:
        return None
    step = max(1, total // n)
    # The same inputs again: their warnings were already given once.
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        second = reopen(slice(0, total, step))
    finally:
        log.setLevel(level)
    per_cam: dict[str, list[np.ndarray]] = {name: [] for name in inp.camera_names}
    try:
        for _, _, images in second:
            for name in inp.camera_names:
                if images.get(name) is not None:
                    per_cam[name].append(images[name])
    finally:
        second.close()
    return per_cam


def initialise_background(
    extractor: CueExtractor,
    inp: MultiCameraInput,
    cameras: Sequence[str],
    samples: Mapping[str, Sequence[np.ndarray]] | None,
) -> None:
    """The input's empty frames where it has them, else a background learned from ``samples``."""
    have = {n: inp.backgrounds[n] for n in cameras if n in inp.backgrounds}
    for n, img in have.items():
        extractor.set_background(n, img)
    missing = [n for n in cameras if n not in have]
    if missing and samples is not None:
        extractor.learn_background([samples[n] if n in missing else None for n in cameras])


def extractor_for_inputs(
    inp: MultiCameraInput,
    cameras: Sequence[str],
    config: CueConfig | None = None,
    background_samples: Mapping[str, Sequence[np.ndarray]] | None = None,
) -> CueExtractor:
    """A cue front end alone for some cameras of ``inp``, its background initialised."""
    names = list(cameras)
    cfg = config or CueConfig(bayer=inp.bayer, fps=inp.fps)
    ex = CueExtractor(CameraRig([inp.rig[n] for n in names]), cfg, footage_sizes=footage_sizes_of(inp, names))
    initialise_background(ex, inp, names, background_samples)
    return ex

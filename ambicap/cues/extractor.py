"""The image-cue front end: frames of every camera in, silhouettes, skin maps, 3D head/hand hypotheses out.

Pipeline (Fontmarty, Lerasle & Danes, ICIP 2008, sections 3.1, 3.2 and 4.1)
per camera: Bayer -> BGR, downsampling to the working size (intrinsics
scaled to match), white balance (:mod:`ambicap.cues.preprocess`); background
subtraction with shadow/highlight suppression fused with the skin look-up
(:mod:`ambicap.cues.background`, :mod:`ambicap.cues.skin`); clean-up; skin
blobs. Across cameras: epipolar matching and triangulation of blobs
(:mod:`ambicap.cues.blobs`), counting the cameras that should see them on
their silhouette and do not (:mod:`ambicap.cues.plausibility`), the head from the apex of the silhouettes, which
needs no skin (:mod:`ambicap.cues.apex`: a camera behind the person sees hair,
not a face), then labelled head/hand hypotheses with simple tracking
(:mod:`ambicap.cues.labelling`). The silhouettes ``I_s`` feed the likelihoods
of section 3.2, the hypotheses the importance function of 3.1.
With ``CueConfig.cues`` "learned" or "both" a 2D pose detector also runs on
each working-size image (:mod:`ambicap.cues.learned`: keypoints, person mask).

Sizes given in metres (blob radii, the torso-splitting disc) are turned into
pixels with each camera's focal length and its distance to the point nearest
to all optical axes (the likely subject position), so the defaults hold for
any rig.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass

import cv2
import numpy as np

from ambicap.cameras import CameraRig
from ambicap.timing import StageTimer

from .apex import silhouette_apex, triangulate_apex
from .background import BackgroundModel, clean_mask
from .blobs import Blob2D, Blob3D, MatchParams, find_blobs, match_blobs, reference_depths, reference_point
from .config import CueConfig, CueFeedback, FrameCues
from .facing import MotionFacing, SideVote, combine_facings, face_scores, facing_from_faces
from .labelling import BlobTracker, Hypothesis, label_blobs
from .learned import DetectorSet, default_silhouette, fuse_silhouette, resolve_cues
from .people import PersonRegions
from .plausibility import off_silhouettes
from .preprocess import camera_for_footage, grey_world_gains, resize_to, to_bgr, working_size
from .segmentation import (
    fill_holes,
    prior_protected_region,
    protected_region,
    relearn_after_repair,
    repair_learned_background,
)
from .skin import SkinModel

__all__ = ["CueConfig", "CueExtractor", "CueFeedback", "FrameCues"]

log = logging.getLogger(__name__)

#: keys of ``FrameCues.timings`` (ms), in this order; "apex" adds the 2D and 3D apex stages
_STAGES = (
    "preprocess",
    "background_skin",
    "cleanup",
    "blobs_2d",
    "blobs_3d",
    "apex",
    "labelling",
    "update",
    "keypoints",
    "total",
)


@dataclass
class _CameraCues:
    """One camera's cues of a frame (working size): silhouette in {0, 1}, uint8 skin and foreground."""

    silhouette: np.ndarray
    skin: np.ndarray
    blobs: list
    image: np.ndarray
    foreground: np.ndarray
    wb: np.ndarray
    apex: object
    display: np.ndarray | None = None  # the white-balanced image, when the detector needed it


class CueExtractor:
    """Front end of the tracker: see the module docstring.

    Parameters
    ----------
    rig : calibrated rig (calibration image sizes).
    config : :class:`CueConfig`.
    backgrounds : optional per camera (list in rig order or {name: image}) empty frame, any
        supported frame format and size; cameras without one learn from the sequence.
    footage_sizes : optional per camera (w, h) of the delivered frames, when known in advance
        (otherwise taken from the first frame of each camera).
    detector : with ``config.cues`` "learned" or "both" (or "auto" resolved to "both"), the 2D keypoint detector
        (:class:`~ambicap.cues.keypoints2d.KeypointDetector`, one for all cameras or a list per camera);
        None builds MediaPipe Pose (ImportError naming ``make install-learned`` when it is missing).

    Attributes
    ----------
    rig : the working-size rig: its cameras match the silhouette images.
    blob_tracks : the head and hand tracks of the labelling (:class:`~ambicap.cues.labelling.BlobTracker`;
        not the body tracker, :class:`ambicap.tracker.Tracker`).
    """

    def __init__(
        self, rig: CameraRig, config: CueConfig | None = None, backgrounds=None, footage_sizes=None, detector=None
    ):
        if not isinstance(rig, CameraRig):
            raise TypeError(f"CueExtractor needs a CameraRig, got {type(rig).__name__}")
        cfg = config or CueConfig()
        n = len(rig)
        auto = cfg.cues == "auto"
        if auto:
            mode, why = resolve_cues(cfg.cues, detector)
            log.info("cues: %s (%s)", mode, why)
            cfg = dataclasses.replace(cfg, cues=mode)
        try:
            self._detectors = None if cfg.cues == "paper" else DetectorSet(n, detector, cfg.detector_threads)
        except Exception as exc:
            if not auto or isinstance(exc, (TypeError, ValueError)):
                raise  # asked for by name, or a detector argument that is wrong: the caller's error
            # MediaPipe imports but its graph cannot be built (a broken install): the paper's cues
            log.warning("cues: paper (the keypoint detector could not start: %s: %s)", type(exc).__name__, exc)
            cfg = dataclasses.replace(cfg, cues="paper")
            self._detectors = None
        self.config = cfg
        self.calib_rig = rig
        sm = cfg.skin_model
        self.skin_model = sm.copy() if isinstance(sm, SkinModel) else SkinModel.load(sm)
        self.blob_tracks = BlobTracker(cfg.label.max_misses)
        self.side_vote = SideVote(cfg.facing)
        self.motion_facing = MotionFacing(cfg.facing)
        self._facing: np.ndarray | None = None
        self._facing_conf = 0.0
        self._body_facing: np.ndarray | None = None  # the tracked body's front (CueFeedback.body_facing)
        self._footage: list = [None] * n
        self._cams = list(rig.cameras)
        self._bg: list[BackgroundModel | None] = [None] * n
        self._wb: list[np.ndarray | None] = [None] * n
        self._prev_image: list[np.ndarray | None] = [None] * n
        self._prior: list[np.ndarray | None] = [None] * n
        self._empty_bg = [False] * n  # per camera: background from an empty frame (set_background)
        self._last_t: float | None = None
        self._frame_index = 0
        self._warned_boot = False
        self._regions: PersonRegions | None = None  # the tracked person's region per camera (set_initial_regions)
        for c in range(n):
            size = None if footage_sizes is None else footage_sizes[c]
            self._setup_camera(c, tuple(size) if size is not None else rig[c].size)
        if backgrounds is not None:
            items = backgrounds.items() if isinstance(backgrounds, dict) else zip(rig.names, backgrounds)
            for name, img in items:
                if img is not None:
                    self.set_background(rig.index(name), img)

    # ---------------------------------------------------------------- set-up
    def _setup_camera(self, c: int, footage_size: tuple) -> None:
        cfg = self.config
        cam = camera_for_footage(self.calib_rig[c], footage_size)
        ws = working_size(footage_size, cfg.working_box)
        self._footage[c] = tuple(footage_size)
        self._cams[c] = cam.resized(ws)
        self._bg[c] = BackgroundModel(ws, cfg.background)
        self._wb[c] = None if cfg.white_balance != "fixed" else np.asarray(cfg.wb_gains, np.float32)
        self._rebuild_rig()

    def _rebuild_rig(self) -> None:
        cfg = self.config
        self.rig = CameraRig(self._cams)
        self._F: dict = {}
        depth = reference_depths(self.rig)
        self._ref_depth = depth
        self._m2px = np.array([cam.K[0, 0] for cam in self.rig]) / depth
        mp = cfg.match
        if cfg.room_lo is not None and cfg.room_hi is not None:
            lo, hi = cfg.room_lo, cfg.room_hi
        else:
            # The cameras' box grown to hold 2.5 m around the point they all look at.
            C = self.rig.centers
            X = reference_point(self.rig)
            pts = C if X is None else np.vstack([C, X[None] - 2.5, X[None] + 2.5])
            lo = (pts[:, 0].min() - 0.5, pts[:, 1].min() - 0.5, -0.3)
            hi = (pts[:, 0].max() + 0.5, pts[:, 1].max() + 0.5, max(2.6, C[:, 2].max() + 0.8))
        self._match = MatchParams(
            mp.epi_px,
            mp.epi_radius,
            mp.reproj_px,
            mp.reproj_radius,
            mp.max_radius_m,
            tuple(lo),
            tuple(hi),
            mp.max_blobs_3d,
            mp.surface_offset,
        )

    def _prepare(self, c: int, frame: np.ndarray, colour: bool = False) -> np.ndarray:
        """Working-size BGR (before white balance) of one raw frame; re-derives the camera if its size changed.

        ``colour``: a 3-channel frame is BGR even in a Bayer set-up (empty background frames are stored so).
        """
        frame = np.asarray(frame)
        bayer = None if (colour and frame.ndim == 3) else self.config.bayer
        bgr = to_bgr(frame, bayer)
        size = (bgr.shape[1], bgr.shape[0])
        if size != self._footage[c]:
            ready = self._bg[c].ready
            self._setup_camera(c, size)
            if ready:
                log.warning(
                    "camera %s: frame size changed to %dx%d; background model reset", self.calib_rig[c].name, *size
                )
        return resize_to(bgr, self._cams[c].size)

    def _gains(self, c: int, small: np.ndarray) -> np.ndarray:
        mode = self.config.white_balance
        if mode == "none":
            return np.ones(3, np.float32)
        if mode == "fixed":
            return self._wb[c]
        if mode == "greyworld-dynamic" or self._wb[c] is None:
            self._wb[c] = grey_world_gains(small)
        return self._wb[c]

    @staticmethod
    def _apply_wb(small: np.ndarray, wb: np.ndarray) -> np.ndarray:
        if np.all(wb == 1.0):
            return small
        return cv2.transform(small, np.diag(wb.astype(np.float64)))  # saturates to uint8

    def set_background(self, camera, image: np.ndarray) -> None:
        """Initialise one camera's background from an empty frame (index or name)."""
        c = camera if isinstance(camera, int) else self.calib_rig.index(camera)
        small = self._prepare(c, image, colour=True)
        wb = self._gains(c, small)
        self._bg[c].initialise([self._apply_wb(small, wb)])
        self._empty_bg[c] = True

    def learn_background(self, frames_per_camera, refine: bool = True) -> None:
        """Background learned from frames of the sequence (the person may be in all of them).

        Parameters
        ----------
        frames_per_camera : per camera (rig order) a list of frames spread over the clip (>= 5
            recommended), or None to leave that camera as it is.
        refine : a second pass with the person (foreground of the first model, dilated) excluded
            from the per-pixel median (see :mod:`ambicap.cues.background`).
        """
        cfg = self.config
        for c, frames in enumerate(frames_per_camera):
            if not frames:
                continue
            small = [self._prepare(c, f) for f in frames if f is not None]
            if not small:
                continue
            wb = self._gains(c, small[0])
            stack = [self._apply_wb(s, wb) for s in small]
            bgm = self._bg[c]
            bgm.initialise(stack)
            self._empty_bg[c] = False
            if refine and len(stack) >= 3:
                k = max(3, int(round(2 * cfg.person_margin_m * self._m2px[c])) | 1)
                ker = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
                excl, fgs = [], []
                for s in small:
                    fg, _ = bgm.subtract(s, wb, self.skin_model.lut)
                    fg = clean_mask(fg, self._min_area(c))
                    fgs.append(fg)
                    excl.append(cv2.dilate(fg, ker) > 0)
                bgm.initialise(stack, exclude=np.stack(excl))
                if cfg.repair_burn_in:
                    self._repair_burn_in(c, fgs, stack)
                    if cfg.relearn_px_m:
                        px = int(round(2 * cfg.relearn_px_m * self._m2px[c]))
                        relearn_after_repair(bgm, stack, small, wb, self.skin_model.lut, self._min_area(c), px)

    def _protected(self, c: int, v: _CameraCues) -> np.ndarray:
        """Pixels camera ``c``'s background must not learn from this frame (:func:`protected_region`)."""
        cfg = self.config
        m2px = self._m2px[c]
        margin = int(round(2 * cfg.person_margin_m * m2px))
        prev, self._prev_image[c] = self._prev_image[c], v.image
        # Only a background learned with the person in view has ghosts to absorb; over one learned from an
        # empty frame the prior would only risk fading a still limb the estimate misses.
        prior = self._prior[c] if cfg.body_prior and not self._empty_bg[c] else None
        if prior is not None and prior.shape == v.foreground.shape:
            return prior_protected_region(v.foreground, v.image, prev, prior, margin)
        return protected_region(v.foreground, margin)

    def _fill_holes(self, c: int, fg: np.ndarray, roi) -> np.ndarray:
        """Camera ``c``'s silhouette with its enclosed holes under ``CueConfig.fill_holes_m2`` filled."""
        a = self.config.fill_holes_m2
        return fg if a <= 0 or roi is None else fill_holes(fg, int(a * self._m2px[c] ** 2), roi)

    def _repair_burn_in(self, c: int, foregrounds: list, frames: list) -> None:
        """Inpaint the person burned into camera ``c``'s learned background (:mod:`ambicap.cues.segmentation`)."""
        n = repair_learned_background(
            self._bg[c],
            foregrounds,
            frames,
            self.skin_model.lut,
            self._m2px[c],
            self.config.burn_close_m,
            self.config.burn_dark,
        )
        if n:
            log.info("camera %s: %d background pixels showed the person; inpainted", self.rig[c].name, n)

    @staticmethod
    def _body_center(fg: np.ndarray, roi) -> np.ndarray:
        x0, y0, x1, y1 = roi
        m = cv2.moments(fg[y0:y1, x0:x1], binaryImage=True)
        if m["m00"] <= 0:
            return np.array([(x0 + x1) / 2.0, (y0 + y1) / 2.0])
        return np.array([m["m10"] / m["m00"] + x0, m["m01"] / m["m00"] + y0])

    def _min_area(self, c: int) -> int:
        w, h = self._cams[c].size
        return max(8, int(self.config.background.min_area_frac * w * h))

    def reset_tracking(self) -> None:
        """Forget the head/hand tracks (e.g. after a cut)."""
        self.blob_tracks.reset()
        self.side_vote.reset()
        self.motion_facing.reset()
        self._last_t = None

    def feedback(self, fb: CueFeedback) -> None:
        """Take what the tracked body tells after a frame (:class:`CueFeedback`) for the next frame's cues.

        * ``head``, ``l_hand``, ``r_hand`` (world, m) seed the blob tracks for continuity: only parts
          whose blob track is lost (no position) are seeded with the estimate; live tracks keep
          following the blobs. Overwriting live tracks locks a wrong left/right choice of the filter
          into the labeller: the track of "left" sits on the right hand's blob, the continuity term
          then labels that blob "left" in the next frame, and the parts term keeps the filter there
          (``docs/decisions/removed.md``, ``CueConfig.feedback``);
        * ``body_facing`` (unless None) is the left/right vote's facing when the cues tell none
          (``body_facing`` of :meth:`ambicap.cues.facing.SideVote.update`);
        * ``body_masks``: the tracked body's projection per camera, which the next frame's background
          update leaves alone with ``CueConfig.body_prior``
          (:func:`ambicap.cues.segmentation.prior_protected_region`); None: none.
        """
        self._seed_tracks(fb.head, fb.l_hand, fb.r_hand)
        if fb.body_facing is not None:
            self._body_facing = np.asarray(fb.body_facing, float)
        self._prior = [None] * len(self._cams) if fb.body_masks is None else list(fb.body_masks)
        if self._regions is not None:
            self._regions.follow(fb.body_masks, self._m2px)

    # ---------------------------------------------------------------- the tracked person (ambicap.cues.people)
    def set_initial_regions(self, boxes: list | None) -> None:
        """The tracked person's region per camera (rig order, working-size (x0, y0, x1, y1) pixels or None).

        Until the body is tracked (a :class:`CueFeedback` with ``body_masks``), silhouette pixels outside
        a camera's box are left out of its silhouette; the detector gets its image with everything outside
        the box greyed, the box following the tracked body's projection once there is one
        (:class:`ambicap.cues.people.PersonRegions`). None: no region (one person in view).
        """
        if boxes is not None and len(boxes) != len(self._cams):
            raise ValueError(f"{len(boxes)} regions for {len(self._cams)} cameras")
        self._regions = None if boxes is None else PersonRegions(boxes)

    def foregrounds(self, frames) -> list:
        """Per camera the cleaned (H, W) uint8 foreground (working size) of ``frames`` (rig order, None: none),
        leaving every model as it is (what :func:`ambicap.cues.people.choose_person` looks at)."""
        out: list = []
        for c, frame in enumerate(frames):
            if frame is None or not self._bg[c].ready:
                out.append(None)
                continue
            small = self._prepare(c, frame)
            fg, _ = self._bg[c].subtract(small, self._gains(c, small), self.skin_model.lut)
            out.append(clean_mask(fg, self._min_area(c)))
        return out

    def _seed_tracks(self, head, l_hand, r_hand) -> None:
        """The lost blob tracks seeded with the estimate's head and hands (None: no news)."""
        head, l_hand, r_hand = (
            x if self.blob_tracks.pos[p] is None else None
            for p, x in zip(("head", "l_hand", "r_hand"), (head, l_hand, r_hand))
        )
        self.blob_tracks.feedback(head, l_hand, r_hand)

    # ---------------------------------------------------------------- per frame
    def process(self, frames, t: float | None = None) -> FrameCues:
        """Cues of one synchronised set of frames.

        Parameters
        ----------
        frames : list (rig order) of frames: (H, W, 3) uint8 BGR, (H, W) Bayer raw or grey, or None
            for a camera that delivered nothing.
        t : time stamp, s (default: frame counter / fps).

        Returns
        -------
        FrameCues
        """
        C = len(self.calib_rig)
        if len(frames) != C:
            raise ValueError(f"process() needs {C} frames (one per camera, None for missing), got {len(frames)}")
        timer = StageTimer()
        for stage in _STAGES:
            timer.add(stage, 0.0)
        # The learned detector starts on each camera's image as soon as it is prepared and runs in
        # worker threads (DetectorSet.submit) while this thread does the paper's stages.
        pending: list = [None] * C
        start = None if self._detectors is None else self._start_detection(pending)
        # "learned" drops the skin hypotheses: their stages (blobs, apex, labelling, the face cue on them)
        # are skipped; only the background silhouette and its model's update remain of the paper's cues.
        paper = self.config.cues != "learned"
        with timer("total"):
            views = [self._camera_cues(c, frame, timer, start, paper) for c, frame in enumerate(frames)]
            blobs, b3, hyps = self._paper_stages(views, t, timer) if paper else ([[] for _ in views], [], [])
            if not paper:
                self._facing, self._facing_conf = None, 0.0
            with timer("update"):
                self._update_models(views)
        skins = [None if v is None else v.skin for v in views]
        skin_f = [None if s is None else s.astype(np.float32) * np.float32(1.0 / 255.0) for s in skins]
        disp = [
            None if v is None else (v.display if v.display is not None else self._apply_wb(v.image, v.wb))
            for v in views
        ]
        sils = [None if v is None else v.silhouette for v in views]
        keypoints: list = []
        if self._detectors is not None:
            with timer("keypoints"):  # the wait for the detections still running after the paper's stages
                keypoints, sils, hyps = self._learned(pending, sils, hyps)
            timer.add("total", timer.ms["keypoints"])
        return FrameCues(
            sils,
            skin_f,
            blobs,
            b3,
            hyps,
            dict(timer.ms),
            [v is not None for v in views],
            disp,
            [None if v is None else v.apex for v in views],
            self._facing,
            self._facing_conf,
            keypoints,
        )

    def _paper_stages(self, views: list, t: float | None, timer: StageTimer) -> tuple[list, list, list]:
        """Blobs matched in 3D, the apex head and the labelled hypotheses of a frame (the paper's skin cue)."""
        with timer("blobs_3d"):
            blobs = [[] if v is None else v.blobs for v in views]
            n_valid = sum(v is not None for v in views)
            b3 = match_blobs(self.rig, blobs, self._match, self._F) if n_valid >= 2 else []
            if self.config.silhouette_check_m is not None and b3:
                fgs = [None if v is None else v.foreground for v in views]
                for b, n_off in zip(b3, off_silhouettes(self.rig, b3, fgs, self.config.silhouette_check_m)):
                    b.off_silhouette = n_off
        with timer("apex"):
            b3 = b3 + self._apex_head(views)
        with timer("labelling"):
            hyps = self._label(b3, t, views)
        return blobs, b3, hyps

    @property
    def detection_failures(self) -> dict[str, int]:
        """Camera name -> frames whose keypoint detection raised or was unusable (empty without a detector)."""
        if self._detectors is None:
            return {}
        return {cam.name: n for cam, n in zip(self.calib_rig, self._detectors.failures) if n}

    def _start_detection(self, pending: list):
        """Callback of :meth:`_camera_cues`: start camera ``c``'s detection in its display image."""
        detectors = self._detectors
        assert detectors is not None

        regions = self._regions

        def start(c: int, display: np.ndarray) -> None:
            pending[c] = detectors.submit(c, display if regions is None else regions.detector_image(c, display))

        return start

    def _learned(self, pending: list, silhouettes: list, hyps: list) -> tuple[list, list, list]:
        """The learned cue (:mod:`ambicap.cues.learned`): keypoints, silhouettes with the person mask, hypotheses."""
        cfg = self.config
        keypoints = [None if f is None else f.result() for f in pending]
        source = default_silhouette(cfg.cues, cfg.learned_silhouette)
        sils = [fuse_silhouette(s, k, source, cfg.mask_threshold) for s, k in zip(silhouettes, keypoints)]
        return keypoints, sils, ([] if cfg.cues == "learned" else hyps)

    def _camera_cues(self, c: int, frame, timer: StageTimer, start=None, paper: bool = True) -> _CameraCues | None:
        """Silhouette, skin, blobs and apex of one camera's frame (None if it delivered nothing).

        ``start(c, display)``, when given, is called with the white-balanced working-size image as soon
        as it exists (the learned detector's input).
        """
        cfg = self.config
        if frame is None or (hasattr(frame, "size") and frame.size == 0):
            return None
        with timer("preprocess"):
            small = self._prepare(c, frame)
            wb = self._gains(c, small)
            display = None
            if start is not None:
                display = self._apply_wb(small, wb)
                start(c, display)
        bgm = self._bg[c]
        with timer("background_skin"):
            if not bgm.ready or bgm.bootstrapping:
                if not bgm.ready and not self._warned_boot:
                    self._warned_boot = True
                    log.warning(
                        "no background frames: learning the background from the stream; "
                        "the first frames give incomplete silhouettes"
                    )
                bgm.bootstrap_from_stream(self._apply_wb(small, wb), cfg.bootstrap_frames, every=3)
            fg, skin = bgm.subtract(small, wb, self.skin_model.lut)
        with timer("cleanup"):
            if self._regions is not None:  # the first frames: only the chosen person (ambicap.cues.people)
                fg = self._regions.gate(c, fg)
            fg, roi = clean_mask(fg, self._min_area(c), return_bbox=True)
            fg = self._fill_holes(c, fg, roi)
            cv2.bitwise_and(skin, fg, dst=skin)
            sil = fg.astype(np.float32)
            sil *= np.float32(1.0 / 255.0)
        with timer("blobs_2d"):
            bl = [] if roi is None or not paper else self._skin_blobs(c, skin, fg, roi)
        with timer("apex"):
            ap = None
            if paper and cfg.apex.enabled and roi is not None:
                ap = silhouette_apex(fg, self._cams[c], float(self._ref_depth[c]), roi, cfg.apex)
        return _CameraCues(sil, skin, bl, small, fg, wb, ap, display)

    def _skin_blobs(self, c: int, skin: np.ndarray, fg: np.ndarray, roi) -> list[Blob2D]:
        """Skin blobs of one camera inside the silhouette's bounding box, sizes from metres to pixels."""
        cfg = self.config
        m2px = self._m2px[c]
        r_min = cfg.min_blob_radius_m * m2px
        return find_blobs(
            skin,
            threshold=int(round(255 * cfg.skin_threshold)),
            min_area=max(4, int(np.pi * r_min * r_min)),
            large_area=np.pi * (cfg.large_radius_m * m2px) ** 2,
            open_px=cfg.open_m * m2px,
            hand_px=cfg.hand_m * m2px,
            close_px=cfg.skin_close_m * m2px,
            fg=fg,
            roi=roi,
            body_center=self._body_center(fg, roi),
        )

    def _apex_head(self, views: list[_CameraCues | None]) -> list[Blob3D]:
        """The head from the silhouette apexes, as a one-element list (empty if under two cameras see one)."""
        cfg = self.config
        apexes = [None if v is None else v.apex for v in views]
        if cfg.apex.enabled and sum(a is not None for a in apexes) >= 2:
            fgs = [None if v is None else v.foreground for v in views]
            hb = triangulate_apex(self.rig, apexes, fgs, cfg.apex)
            if hb is not None:
                return [hb]
        return []

    def _label(self, b3: list[Blob3D], t: float | None, views: list) -> list[Hypothesis]:
        """Labelled head/hand hypotheses of the frame at time ``t`` (s), and the blob tracks moved on.

        The facing from the face cue votes on the left/right labels of the hand tracks
        (:class:`ambicap.cues.facing.SideVote`); when the vote turns, the two hand tracks and every
        hypothesis of the frame exchange their hands.
        """
        cfg = self.config
        if t is None:
            t = self._frame_index / cfg.fps
        dt = 1.0 / cfg.fps if self._last_t is None else max(1e-3, float(t) - self._last_t)
        self._last_t = float(t)
        self._frame_index += 1
        hyps = label_blobs(b3, self.blob_tracks, dt, cfg.label)
        self._facing, self._facing_conf = None, 0.0
        if self.blob_tracks.pos["l_hand"] is None and self.blob_tracks.pos["r_hand"] is None:
            self.side_vote.reset()
        if cfg.facing is not None:
            head = hyps[0].head if hyps else None
            motion = self.motion_facing.update(float(t), head)
            face: tuple = (None, 0.0)
            if head is not None:
                skins = [None if v is None else v.skin for v in views]
                fgs = [None if v is None else v.foreground for v in views]
                scores = face_scores(self.rig, head, skins, cfg.facing.head_m, fgs)
                face = facing_from_faces(self.rig, head, scores, cfg.facing.hair_max, cfg.facing.face_min)
            self._facing, self._facing_conf = combine_facings(face, motion)
            if hyps and self.side_vote.update(hyps[0], self._facing, self._facing_conf, self._body_facing):
                self.blob_tracks.swap_hands()
                for h in hyps:
                    h.l_hand, h.r_hand, h.l_blob, h.r_blob = h.r_hand, h.l_hand, h.r_blob, h.l_blob
        self.blob_tracks.update(hyps[0] if hyps else None, dt)
        return hyps

    def _update_models(self, views: list[_CameraCues | None]) -> None:
        """Background update away from the (dilated) person."""
        for c, v in enumerate(views):
            if v is None:
                continue
            person = self._protected(c, v)
            self._bg[c].update(v.image, v.wb, person)

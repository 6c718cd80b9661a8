"""Settings of the cue front end and the cues it returns for one frame.

:class:`CueConfig` gathers the parameters of every stage of
:class:`ambicap.cues.extractor.CueExtractor` (Fontmarty, Lerasle & Danes,
ICIP 2008, sections 3.1, 3.2 and 4.1); :class:`FrameCues` is what it returns
per synchronised frame: the silhouettes ``I_s`` of section 3.2 and the labelled
head/hand hypotheses of section 3.1; :class:`CueFeedback` is what the tracked body
tells it back after the frame (fig. 1's loop from the filter to the cues).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .apex import ApexParams
from .background import BackgroundParams
from .blobs import MatchParams
from .facing import FacingParams
from .labelling import Hypothesis, LabelParams
from .learned import check_cue_mode
from .people import check_person

__all__ = ["CueConfig", "FrameCues", "WB_MODES"]

#: white-balance modes of :attr:`CueConfig.white_balance`
WB_MODES = ("none", "greyworld", "greyworld-dynamic", "fixed")


@dataclass
class CueConfig:
    """Settings of the cue front end.

    Attributes
    ----------
    working_box : (w, h) landscape box the working images fit in (portrait footage uses (h, w)).
    bayer : Bayer pattern of single-channel raw frames ("BG", "RGGB", ...); None: frames are BGR
        (a single-channel frame is then grey).
    white_balance : "none", "greyworld" (gains from the first frame or background, then frozen),
        "greyworld-dynamic" (every frame) or "fixed" (``wb_gains``).
    wb_gains : (B, G, R) gains for "fixed".
    background : :class:`BackgroundParams`.
    bootstrap_frames : frames buffered for a background learned from the stream when none is given.
    skin_model : a :class:`SkinModel`, a path to an ``.npz``, or None for the shipped model.
    skin_threshold : skin probability above which a pixel belongs to a blob.
    min_blob_radius_m : smallest blob (equivalent radius), m.
    large_radius_m : blobs bigger than a disc of this radius are split (bare torso), m.
    open_m : opening disc diameter that cuts limbs and head off a large blob, m.
    hand_m : radius of a limb-tip part, m.
    skin_close_m : closing disc diameter that rejoins a limb's skin broken at the wrist, m (0: none).
    person_margin_m : the background is not updated within this distance of the silhouette, m.
    room_lo, room_hi : room volume (m); None derives it from the camera centres.
    match : :class:`MatchParams`; label : :class:`LabelParams`.
    apex : :class:`ApexParams` of the silhouette-apex head cue (``enabled=False`` turns it off).
    fps : frame rate used for the tracking time step when ``process`` gets no time.
    silhouette_check_m : a 3D skin blob should project within this distance (m) of the silhouette
        in every camera it falls in; each camera it misses costs ``label.w_off_silhouette``
        (:mod:`ambicap.cues.plausibility`); None turns the check off.
    facing : :class:`ambicap.cues.facing.FacingParams` of the face cue and the left/right vote
        of the hand tracks; None turns both off.
    repair_burn_in : in a background learned from the clip, inpaint the person burned in where
        they stood through most of the learning frames (:mod:`ambicap.cues.segmentation`).
    burn_close_m, burn_dark : that repair's closing of the skin parts (m at the subject distance) and the
        brightness |E| / sqrt(3) below which what the closing encloses is the person too (clothes, hair):
        0.5 m and 100 DN take in the black shorts and the cap of the real sequence (0.2 m and 60 DN left
        them burned in; docs/decisions/cues.md, "Whole silhouettes on the real sequence").
    relearn_px_m : after that repair, the masked median again with the repaired model's foreground
        (dilated by this, m) excluded (:func:`ambicap.cues.segmentation.relearn_after_repair`): the
        frames in which the person left a pixel are its samples now; None: no second pass.
    fill_holes_m2 : holes enclosed by the silhouette smaller than this area (m^2 at the subject
        distance) are filled; 0: none.
    body_prior : where the background was learned from the clip (no empty frame), the background
        update protects the tracked body's projection (``CueFeedback.body_masks``) and moving
        foreground, and learns still foreground away from the body (ghosts of the learning frames,
        someone standing still); without a projection (first frame, lost track) or over an empty-frame
        background it protects the foreground near the subject as before (on the synthetic scenes,
        which have empty frames, the prior cost MPJPE: still limbs the estimate missed faded).
    cues : "auto" (default: "both" where MediaPipe imports, else "paper"; resolved by the
        :class:`~ambicap.cues.CueExtractor`, whose ``config`` holds the mode that runs), "paper" (the
        paper's cues alone), "learned" (a 2D pose detector's keypoints and person mask; no skin
        hypotheses) or "both" (:mod:`ambicap.cues.learned`).
    learned_silhouette : with a detector, "mask", "fused" or "background" (None: "mask" for
        "learned", "fused" for "both"); ``mask_threshold`` thresholds the person mask.
    detector_threads : worker threads of the detectors (None: one per camera; 0: in the calling thread).
    person : which of the people in view is tracked (:mod:`ambicap.cues.people`): "auto" (the one the
        most cameras see, nearest the centre of their common view) or "X,Y", the one nearest that floor
        point (world, m) at the start; chosen before tracking by :meth:`ambicap.Pipeline.from_inputs`.
    """

    working_box: tuple = (640, 480)
    bayer: str | None = None
    white_balance: str = "none"
    wb_gains: tuple = (1.0, 1.0, 1.0)
    background: BackgroundParams = field(default_factory=BackgroundParams)
    bootstrap_frames: int = 15
    skin_model: object = None
    skin_threshold: float = 0.5
    min_blob_radius_m: float = 0.025
    large_radius_m: float = 0.15
    open_m: float = 0.15
    hand_m: float = 0.07
    skin_close_m: float = 0.035
    person_margin_m: float = 0.15
    room_lo: tuple | None = None
    room_hi: tuple | None = None
    # The extractor sets the match's room from room_lo / room_hi (or the cameras): no setting of its own.
    match: MatchParams = field(default_factory=MatchParams, metadata={"omit": ("room_lo", "room_hi")})
    label: LabelParams = field(default_factory=LabelParams)
    apex: ApexParams = field(default_factory=ApexParams)
    fps: float = 30.0
    silhouette_check_m: float | None = 0.06
    facing: FacingParams | None = field(default_factory=FacingParams)
    repair_burn_in: bool = True
    relearn_px_m: float | None = 0.05
    burn_close_m: float = 0.5
    burn_dark: float = 100.0
    fill_holes_m2: float = 0.01
    body_prior: bool = True
    cues: str = "auto"
    learned_silhouette: str | None = None
    detector_threads: int | None = None
    mask_threshold: float = 0.5
    person: str = "auto"

    def __post_init__(self) -> None:
        check_cue_mode(self.cues, self.learned_silhouette)
        check_person(self.person)
        if not 0.0 < self.mask_threshold < 1.0:
            raise ValueError(f"mask_threshold must be in (0, 1), got {self.mask_threshold}")
        if self.white_balance not in WB_MODES:
            raise ValueError(f"white_balance must be one of {WB_MODES}, got {self.white_balance!r}")
        if not 0.0 < self.skin_threshold < 1.0:
            raise ValueError(f"skin_threshold must be in (0, 1), got {self.skin_threshold}")
        if self.fps <= 0:
            raise ValueError(f"fps must be positive, got {self.fps}")


@dataclass
class FrameCues:
    """Cues of one synchronised frame.

    Attributes
    ----------
    silhouettes : per camera (H, W) float32 in {0, 1} (the segmented image ``I_s``), None for a
        camera that delivered no frame.
    skin : per camera (H, W) float32 skin probability restricted to the silhouette, or None.
    blobs_2d : per camera list of :class:`Blob2D` (working-size pixels).
    blobs_3d : list of :class:`Blob3D` (world, m); the skin blobs, then at most one of kind
        "apex" (the head centre from the top of the silhouettes, ``views`` = {camera: -1}).
    hypotheses : list of :class:`Hypothesis`, best first (empty when nothing was found).
    timings : stage -> milliseconds: ``preprocess``, ``background_skin``, ``cleanup``, ``blobs_2d``,
        ``blobs_3d``, ``apex``, ``labelling``, ``update``,
        ``keypoints`` and ``total`` (the CLI and benchmarks print them).
    valid : per camera, whether it delivered a frame.
    images : per camera working-size white-balanced BGR uint8 image (or None), for display.
    apex_2d : per camera :class:`ambicap.cues.apex.Apex2D` (top of the silhouette) or None.
    facing : (3,) horizontal unit vector (world) of the subject's front from the face cue
        (:mod:`ambicap.cues.facing`), or None when it cannot be told; ``facing_confidence`` its
        weight (0 = unknown; about 0.3 and more for a face seen by one camera and hair by another).
    keypoints2d : per camera :class:`~ambicap.cues.keypoints2d.Keypoints2D` of a learned detector
        (working-size pixels) or None; empty when no detector runs (the paper's cues alone).
    """

    silhouettes: list
    skin: list
    blobs_2d: list
    blobs_3d: list
    hypotheses: list
    timings: dict
    valid: list
    images: list
    apex_2d: list = field(default_factory=list)
    facing: np.ndarray | None = None
    facing_confidence: float = 0.0
    keypoints2d: list = field(default_factory=list)

    @property
    def best(self) -> Hypothesis | None:
        """The best hypothesis, or None."""
        return self.hypotheses[0] if self.hypotheses else None


@dataclass(frozen=True)
class CueFeedback:
    """What the tracked body tells the cue front end after a frame (:meth:`CueExtractor.feedback
    <ambicap.cues.extractor.CueExtractor.feedback>` takes it; :class:`ambicap.Pipeline` builds it).

    Attributes
    ----------
    head, l_hand, r_hand : (3,) world positions (m) of the estimate's head and hands, or None (no
        estimate): they seed the blob tracks that are lost.
    body_facing : (3,) horizontal unit front of the estimate (:func:`ambicap.cues.facing.body_front`),
        the left/right vote's facing when the cues tell none; None keeps the previous one.
    body_masks : per camera (working size, rig order) the (H, W) uint8 projection of the estimate, which
        the next background update leaves alone (``CueConfig.body_prior``), or None (none).
    """

    head: np.ndarray | None = None
    l_hand: np.ndarray | None = None
    r_hand: np.ndarray | None = None
    body_facing: np.ndarray | None = None
    body_masks: list | None = None

"""Image cues: silhouettes from background subtraction, skin blobs, 3D head/hand hypotheses.

Implements the measurement front end of Fontmarty, Lerasle & Danes (ICIP
2008): the segmented silhouette image ``I_s`` per camera (section 3.2) and
the 3D positions of head and hands from triangulated skin blobs (section 3.1),
with the head also taken from the top of the silhouettes when no face is seen,
after Bayer demosaicing, downsampling and white balance (section 4.1); the
subject's facing from the face and the direction of motion decides the
left/right labels of the hand tracks (:mod:`ambicap.cues.facing`). See
:mod:`ambicap.cues.extractor` for the pipeline.
"""

from .apex import Apex2D, ApexParams, silhouette_apex, triangulate_apex
from .background import BackgroundModel, BackgroundParams, clean_mask, masked_median
from .blobs import Blob2D, Blob3D, MatchParams, find_blobs, match_blobs
from .config import CueConfig, CueFeedback, FrameCues
from .extractor import CueExtractor
from .facing import FacingParams
from .hypothesis import HeadHandsHypothesis
from .labelling import BlobTracker, Hypothesis, LabelParams, arm_reach, label_blobs
from .preprocess import camera_for_footage, demosaic, grey_world_gains, working_size
from .skin import SkinModel

__all__ = [
    "Apex2D",
    "ApexParams",
    "silhouette_apex",
    "triangulate_apex",
    "BackgroundModel",
    "BackgroundParams",
    "Blob2D",
    "Blob3D",
    "BlobTracker",
    "CueConfig",
    "CueExtractor",
    "CueFeedback",
    "FacingParams",
    "FrameCues",
    "HeadHandsHypothesis",
    "Hypothesis",
    "LabelParams",
    "MatchParams",
    "SkinModel",
    "arm_reach",
    "camera_for_footage",
    "clean_mask",
    "demosaic",
    "find_blobs",
    "grey_world_gains",
    "label_blobs",
    "masked_median",
    "match_blobs",
    "working_size",
]

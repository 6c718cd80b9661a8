"""Body model: keypoints, dimensions, the 22/14-DOF cone model and its surface."""

from .dimensions import DEFAULT_DIMENSIONS, BodyDimensions
from .keypoints import BONE_INDEX, BONES, KEYPOINT_INDEX, KEYPOINTS, keypoint_columns
from .model import DOF_NAMES_FULL, BodyModel, Pose, Segment, ball_joint_rotation, root_rotation
from .surface import SurfaceSamples, sample_surface, segment_areas

__all__ = [
    "BONES",
    "BONE_INDEX",
    "BodyDimensions",
    "BodyModel",
    "DEFAULT_DIMENSIONS",
    "DOF_NAMES_FULL",
    "KEYPOINTS",
    "KEYPOINT_INDEX",
    "Pose",
    "Segment",
    "SurfaceSamples",
    "ball_joint_rotation",
    "keypoint_columns",
    "root_rotation",
    "sample_surface",
    "segment_areas",
]

"""The tracker that ties cues, IK, likelihood and filter together, frame after frame."""

from .groundtruth import GroundTruthCues, Part3D
from .tracker import FILTER_NAMES, Tracker, TrackerConfig, TrackStep, capture_centre

__all__ = ["FILTER_NAMES", "GroundTruthCues", "Part3D", "TrackStep", "Tracker", "TrackerConfig", "capture_centre"]

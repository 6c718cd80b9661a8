"""The tracker that ties cues, IK, likelihood and filter together, frame after frame."""

from .tracker import FILTER_NAMES, Tracker, TrackerConfig, TrackStep, capture_centre

__all__ = ["FILTER_NAMES", "TrackStep", "Tracker", "TrackerConfig", "capture_centre"]

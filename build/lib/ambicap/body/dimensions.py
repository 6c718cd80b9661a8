"""Body dimensions: segment lengths and cone radii of the articulated model.

The model of Fontmarty, Lerasle and Danès (ICIP 2008, section 4.1) is a
template of truncated cones. Its dimensions are parameters here, not constants,
because a real subject rarely matches the template: the tracker starts from
:data:`DEFAULT_DIMENSIONS` (an adult of about 1.75 m) or from
``DEFAULT_DIMENSIONS.scaled(height_m)``, and the mocap fitter takes the segment
lengths from the mocap skeleton.

All lengths and radii are in metres. Radii are the semi-axis of a segment's
cross-section along the body's lateral (left-right) direction; ``*_aspect`` is
the ratio of the other semi-axis to that one (the torso is wider than deep, so
its aspect is below 1; a hand is flat, so its aspect is well above 1 when
measured across the palm). Anthropometric ratios follow Winter, *Biomechanics
and Motor Control of Human Movement* (4th ed., 2009), fig. 4.1, rounded.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class BodyDimensions:
    """Segment lengths and radii of the cone model (metres).

    Lengths
    -------
    torso : mid-hip point (pelvis keypoint) to the base of the neck.
    neck_to_head : base of the neck to the centre of the head.
    head_radius : half the head's width; the head reaches ``1.2 * head_radius``
        above its centre.
    shoulder_width, hip_width : distance between the two shoulder (hip) joints.
    shoulder_drop : how far the shoulder joints sit below the neck point.
    upper_arm, forearm : shoulder-elbow and elbow-wrist lengths.
    hand : wrist to finger tips; the hand keypoint is at ``hand_center * hand``.
    thigh, shin : hip-knee and knee-ankle lengths.
    foot : heel-to-toe length; ``ankle_height`` is the ankle above the sole.
    """

    torso: float = 0.52
    neck_to_head: float = 0.16
    head_radius: float = 0.095
    shoulder_width: float = 0.36
    shoulder_drop: float = 0.03
    hip_width: float = 0.18
    upper_arm: float = 0.29
    forearm: float = 0.26
    hand: float = 0.18
    hand_center: float = 0.45
    thigh: float = 0.45
    shin: float = 0.43
    foot: float = 0.24
    ankle_height: float = 0.07

    # Cross-section semi-axes (lateral), proximal -> distal.
    pelvis_radius: float = 0.17
    chest_radius: float = 0.17
    waist_radius: float = 0.145
    torso_aspect: float = 0.62
    neck_radius: float = 0.055
    upper_arm_radius: tuple[float, float] = (0.05, 0.04)
    forearm_radius: tuple[float, float] = (0.04, 0.03)
    hand_radius: float = 0.02
    hand_aspect: float = 2.2
    thigh_radius: tuple[float, float] = (0.08, 0.055)
    shin_radius: tuple[float, float] = (0.05, 0.038)
    foot_radius: float = 0.045
    foot_aspect: float = 0.75

    @property
    def height(self) -> float:
        """Standing height implied by the dimensions (sole to top of head), m."""
        return self.ankle_height + self.shin + self.thigh + self.torso + self.neck_to_head + 1.2 * self.head_radius

    @property
    def hip_height(self) -> float:
        """Height of the pelvis keypoint above the floor when standing, m."""
        return self.ankle_height + self.shin + self.thigh

    def scaled(self, height_m: float) -> BodyDimensions:
        """The same proportions scaled uniformly to a standing height (m)."""
        if not 0.5 < height_m < 2.6:
            raise ValueError(f"implausible body height {height_m!r} m (expected 0.5-2.6)")
        return self.scaled_by(height_m / self.height)

    def scaled_by(self, factor: float) -> BodyDimensions:
        """Every length and radius multiplied by ``factor`` (ratios kept)."""
        ratios = {"torso_aspect", "hand_aspect", "foot_aspect", "hand_center"}
        changes: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name in ratios:
                continue
            changes[f.name] = tuple(x * factor for x in v) if isinstance(v, tuple) else v * factor
        return dataclasses.replace(self, **changes)

    def replace(self, **changes) -> BodyDimensions:
        """A copy with some fields changed (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict:
        return {
            f.name: list(getattr(self, f.name)) if isinstance(getattr(self, f.name), tuple) else getattr(self, f.name)
            for f in dataclasses.fields(self)
        }

    @classmethod
    def from_dict(cls, values: dict) -> BodyDimensions:
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = set(values) - known
        if unknown:
            raise ValueError(f"unknown body dimension(s): {', '.join(sorted(unknown))}")
        converted: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else float(v) for k, v in values.items()}
        return cls(**converted)


DEFAULT_DIMENSIONS = BodyDimensions()

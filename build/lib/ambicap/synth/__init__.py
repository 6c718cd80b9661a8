"""Synthetic multi-camera scenes of the cone body model in a cluttered room.

``room_cameras`` places a rig, ``Renderer`` ray casts the subject and the room
(:mod:`ambicap.synth.render`), and ``generate_scene`` writes a scene folder
(see :mod:`ambicap.io.scene` for its layout) with ground truth.
"""

from .appearance import SKIN_TONES, Appearance
from .cameras import room_cameras
from .render import Renderer, RenderResult
from .room import Box, Room, Sphere, build_room
from .sensor import bayer_code, bayer_mosaic, demosaic, finish_image, lighting_gains

__all__ = [
    "Appearance",
    "Box",
    "Renderer",
    "RenderResult",
    "Room",
    "SKIN_TONES",
    "Sphere",
    "bayer_code",
    "bayer_mosaic",
    "build_room",
    "demosaic",
    "finish_image",
    "lighting_gains",
    "room_cameras",
]

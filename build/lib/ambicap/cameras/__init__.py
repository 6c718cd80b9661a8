"""Camera models, multi-camera rigs and calibration file I/O.

``Camera`` implements the pinhole model with OpenCV's radial-tangential
distortion (OpenCV calib3d documentation); ``CameraRig`` adds batched
projection and linear DLT triangulation (Hartley & Zisserman, *Multiple View
Geometry*, 2nd ed., 12.2); ``calibration_io`` reads Pose2Sim/anipose TOML,
Qualisys ``.qca.txt`` and EasyMocap ``intri.yml``/``extri.yml``
(``easymocap_io``); ``validate`` holds the plausibility rules every reader
applies to the cameras it reads.
"""

from .calibration_io import (
    CalibrationError,
    load_calibration,
    read_easymocap,
    read_qca,
    read_toml,
    save_calibration,
    write_easymocap,
    write_toml,
)
from .camera import Camera
from .rig import CameraRig
from .validate import validate_camera, validate_rig

__all__ = [
    "Camera",
    "CameraRig",
    "CalibrationError",
    "load_calibration",
    "save_calibration",
    "read_toml",
    "write_toml",
    "read_qca",
    "read_easymocap",
    "write_easymocap",
    "validate_camera",
    "validate_rig",
]

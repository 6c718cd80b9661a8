"""Input/output: scene folders (frames, calibration, ground truth) and CSV keypoint files."""

from .scene import (
    Scene,
    SceneError,
    SceneWriter,
    load_scene,
    read_joints_csv,
    read_states_csv,
    write_joints_csv,
    write_states_csv,
)

__all__ = [
    "Scene", "SceneError", "SceneWriter", "load_scene", "read_joints_csv", "read_states_csv",
    "write_joints_csv", "write_states_csv",
]  # fmt: skip

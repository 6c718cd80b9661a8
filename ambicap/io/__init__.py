"""Input/output: scene folders, multi-camera inputs of the tracker, and its streaming result writers."""

from .bvh_writer import BvhWriter
from .inputs import InputError, MultiCameraInput, open_inputs, real_sequence_path
from .outputs import (
    JointsWriter,
    OverlayWriter,
    RunLog,
    StatesWriter,
    TrcWriter,
    plot_trajectories,
    project_skeleton,
    read_trc,
)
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
    "Scene",
    "SceneError",
    "SceneWriter",
    "load_scene",
    "read_joints_csv",
    "read_states_csv",
    "write_joints_csv",
    "write_states_csv",
    "InputError",
    "MultiCameraInput",
    "open_inputs",
    "real_sequence_path",
    "JointsWriter",
    "StatesWriter",
    "TrcWriter",
    "BvhWriter",
    "RunLog",
    "OverlayWriter",
    "project_skeleton",
    "plot_trajectories",
    "read_trc",
]

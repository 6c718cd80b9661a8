"""Input/output: scene folders, multi-camera inputs of the tracker, and its streaming result writers.

Inputs: :mod:`~ambicap.io.sources` (one frame source per camera),
:mod:`~ambicap.io.naming` (camera names <-> files), :mod:`~ambicap.io.size_policy`
(frames not of the calibration's size), :mod:`~ambicap.io.multicam`
(:func:`open_inputs`, the synchronised :class:`MultiCameraInput`),
:mod:`~ambicap.io.scene` (the scene folder), :mod:`~ambicap.io.tables` (its
keypoint and state CSV tables). Errors (:mod:`~ambicap.io.errors`):
:class:`InputError`, :class:`FileFormatError` and its :class:`SceneError`,
each one line naming the file or camera. Outputs: :mod:`~ambicap.io.outputs`
(CSV, TRC, run.json) and :mod:`~ambicap.io.bvh_writer`. Drawing (overlay
videos, plots) is in :mod:`ambicap.viz`, which imports this package, never the
reverse.
"""

from .bvh_writer import BvhWriter
from .errors import FileFormatError, InputError
from .multicam import MultiCameraInput, open_inputs, real_sequence_path
from .outputs import AnglesWriter, JointsWriter, RunLog, StatesWriter, TrcWriter, read_trc
from .scene import Scene, SceneError, SceneWriter, load_scene
from .tables import read_joints_csv, read_states_csv, write_joints_csv, write_states_csv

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
    "FileFormatError",
    "MultiCameraInput",
    "open_inputs",
    "real_sequence_path",
    "JointsWriter",
    "AnglesWriter",
    "StatesWriter",
    "TrcWriter",
    "BvhWriter",
    "RunLog",
    "read_trc",
]

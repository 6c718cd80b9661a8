"""CSV tables of keypoints and model states: ``frame,time_s,<columns>``, one row per frame.

``joints.csv`` holds ``frame,time_s,pelvis_x,pelvis_y,pelvis_z,...`` (the 17
keypoints of :data:`ambicap.body.KEYPOINTS`, m, world, Z up, then any extra
columns), ``states.csv`` ``frame,time_s,<dof names>`` (m, rad). They are the
ground truth of a scene folder (:mod:`ambicap.io.scene`) and the results of a
tracking run (:mod:`ambicap.io.outputs` streams the same layout).

CSV files are plain comma-separated text with a header row, written with
``%.9g`` floats, so that values survive a round trip to float32 precision or
better. Reading one, an empty field is NaN (values may be NaN or infinite, as
written); a row of another length than the header, a field that is not a
number, a frame number that is not an integer >= 0 or a time that is not
finite is a :class:`SceneError` naming the file, the line and the column.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

import numpy as np

from ..body.keypoints import KEYPOINTS, keypoint_columns
from .errors import SceneError

__all__ = ["write_joints_csv", "read_joints_csv", "write_states_csv", "read_states_csv"]

_FMT = "%.9g"
_MAX_FRAME = 2**53  # larger frame numbers are not exact in the float64 columns


def _write_table(path, header: list[str], frames, times, values: np.ndarray, extra_columns=None):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    T = values.shape[0]
    frames = np.arange(T) if frames is None else np.asarray(frames, int)
    times = np.asarray(times, float)
    if frames.shape != (T,) or times.shape != (T,):
        raise ValueError(f"frames and times must have shape ({T},), got {frames.shape} and {times.shape}")
    cols = [values]
    names = list(header)
    for name, col in (extra_columns or {}).items():
        col = np.asarray(col, float).reshape(T, -1)
        cols.append(col)
        names += [name] if col.shape[1] == 1 else [f"{name}_{k}" for k in range(col.shape[1])]
    data = np.concatenate(cols, axis=1)
    with open(path, "w", newline="") as f:
        f.write(",".join(["frame", "time_s"] + names) + "\n")
        for i in range(T):
            f.write(f"{frames[i]},{_FMT % times[i]}," + ",".join(_FMT % v for v in data[i]) + "\n")


def _read_table(path) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
    """``(column names after time_s, frames (T,) int, times (T,) s, values (T, C))`` of a CSV table.

    Empty fields (and ``nan``) are NaN; blank lines are skipped. A field that
    is not a number, a frame number that is not an integer >= 0, a time that
    is not finite or a row whose length is not the header's is a
    :class:`SceneError` naming the file, the line and the column.
    """
    path = Path(path)
    if not path.is_file():
        raise SceneError(f"missing file: {path}")
    try:
        with open(path, newline="", encoding="utf-8") as f:
            reader = csv.reader(f)
            rows, lines = [], []
            for r in reader:
                if r:
                    rows.append(r)
                    lines.append(reader.line_num)
    except UnicodeDecodeError as e:
        raise SceneError(f"{path}: not UTF-8 text (byte 0x{e.object[e.start]:02x} at offset {e.start})") from None
    except csv.Error as e:  # a NUL byte, an unterminated quote, an oversized field
        raise SceneError(f"{path}: not a CSV table ({e})") from None
    if not rows or rows[0][:2] != ["frame", "time_s"]:
        raise SceneError(f"{path}: expected a header starting with 'frame,time_s'")
    names = rows[0]
    for r, line in zip(rows[1:], lines[1:]):
        if len(r) != len(names):
            raise SceneError(f"{path}: line {line} has {len(r)} fields but the header has {len(names)}")
    try:
        cells = [[float(v) if v not in ("", "nan", "NaN") else np.nan for v in r] for r in rows[1:]]
    except ValueError:
        _raise_bad_cell(path, names, rows[1:], lines[1:])
    data = np.array(cells, float).reshape(len(cells), len(names))
    if not np.all(np.isfinite(data[:, :2])):
        _raise_bad_cell(path, names, rows[1:], lines[1:])
    frames = data[:, 0]
    bad = np.flatnonzero((frames != np.round(frames)) | (frames < 0) | (frames > _MAX_FRAME))
    if bad.size:
        i = bad[0]
        raise SceneError(
            f"{path}: line {lines[1 + i]}, column 'frame': not a frame number (an integer >= 0): {rows[1 + i][0]!r}"
        )
    return names[2:], frames.astype(int), data[:, 1], data[:, 2:]


def _raise_bad_cell(path: Path, names: list[str], rows: list[list[str]], lines: list[int]) -> NoReturn:
    """The :class:`SceneError` of the first field that is not a number (a finite one in frame and time_s)."""
    for r, line in zip(rows, lines):
        for j, v in enumerate(r):
            try:
                x = float(v) if v not in ("", "nan", "NaN") else np.nan
            except ValueError:
                raise SceneError(f"{path}: line {line}, column {names[j]!r}: not a number: {v!r}") from None
            if j < 2 and not math.isfinite(x):
                raise SceneError(f"{path}: line {line}, column {names[j]!r}: not a finite number: {v!r}")
    raise AssertionError("no bad cell")  # pragma: no cover


def write_joints_csv(path, joints: np.ndarray, times: np.ndarray, frames=None, extra_columns=None) -> None:
    """Write keypoints to ``frame,time_s,pelvis_x,pelvis_y,pelvis_z,...``.

    Parameters
    ----------
    path : output file.
    joints : (T, 17, 3) keypoints in :data:`KEYPOINTS` order (m, world); NaN allowed.
    times : (T,) times (s).
    frames : (T,) frame numbers (default 0..T-1).
    extra_columns : optional {name: (T,) or (T, k)} appended columns.
    """
    joints = np.asarray(joints, float)
    if joints.ndim != 3 or joints.shape[1:] != (len(KEYPOINTS), 3):
        raise ValueError(f"joints must have shape (T, {len(KEYPOINTS)}, 3), got {joints.shape}")
    _write_table(path, list(keypoint_columns()), frames, times, joints.reshape(len(joints), -1), extra_columns)


def read_joints_csv(path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read a joints CSV: ``(frames (T,) int, times (T,) s, joints (T, 17, 3) m)``.

    Extra columns after the keypoints are ignored.
    """
    header, frames, times, data = _read_table(path)
    cols = list(keypoint_columns())
    if header[: len(cols)] != cols:
        raise SceneError(f"{path}: columns do not match the 17 keypoints (pelvis_x, pelvis_y, ...)")
    return frames, times, data[:, : len(cols)].reshape(-1, len(KEYPOINTS), 3)


def write_states_csv(path, states: np.ndarray, times: np.ndarray, dof_names: Sequence[str], frames=None) -> None:
    """Write model states ``(T, D)`` to ``frame,time_s,<dof names>`` (m, rad)."""
    states = np.asarray(states, float)
    if states.ndim != 2 or states.shape[1] != len(dof_names):
        raise ValueError(f"states must have shape (T, {len(dof_names)}), got {states.shape}")
    _write_table(path, list(dof_names), frames, times, states)


def read_states_csv(path) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """Read a states CSV: ``(frames (T,), times (T,), states (T, D), dof_names)``."""
    header, frames, times, data = _read_table(path)
    return frames, times, data, header

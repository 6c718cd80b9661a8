"""Streaming result writers of a tracking run: CSV, TRC, BVH, run.json, overlay videos, trajectory plot.

Every writer writes as the run goes (one row per input frame, flushed), so a
run that is killed keeps every frame it finished.

Files
-----
``joints.csv``
    ``frame,time_s,pelvis_x,pelvis_y,pelvis_z,...,r_ankle_z,confidence``: the
    17 keypoints of :data:`ambicap.body.KEYPOINTS` (m, world, Z up) and a
    confidence in [0, 1]; empty fields where nothing was estimated. The layout
    is that of :func:`ambicap.io.scene.write_joints_csv` plus one column, so
    :func:`ambicap.io.scene.read_joints_csv` reads it back (NaN for empty fields).
``states.csv``
    ``frame,time_s,<dof names>`` (m, rad), as :func:`ambicap.io.scene.write_states_csv`.
TRC (``*.trc``)
    OpenSim's marker file as Pose2Sim writes it (``Pose2Sim/common.py``
    ``make_trc``; OpenSim documentation "Marker (.trc) files"): tab-separated,
    header lines ``PathFileType 4 (X/Y/Z) <file>``, the
    ``DataRate CameraRate NumFrames NumMarkers Units OrigDataRate
    OrigDataStartFrame OrigNumFrames`` keys and their values, the
    ``Frame# Time <marker> ...`` row and the ``X1 Y1 Z1 ...`` row, then one
    row per frame: ``Frame#`` (1-based: input frame + 1), ``Time`` (s), x y z
    per marker; a missing marker is written ``NaN`` (OpenSim reads it as
    missing, and whitespace-splitting readers stay aligned). OpenSim is Y up:
    with ``y_up=True`` (default) the axes are changed like Pose2Sim's
    ``zup2yup``, ``(X, Y, Z)_trc = (y, z, x)_world`` (a cyclic permutation, so
    a proper rotation; the world's Z-up becomes Y-up). Units "m" (default) or
    "mm". The header counts are kept up to date in place (see
    :mod:`ambicap.io._streaming`).
BVH
    See :mod:`ambicap.io.bvh_writer` (:class:`BvhWriter`).
``run.json``
    :class:`RunLog`: inputs, parameters, software versions, per-stage
    timings, processing rate, status; rewritten atomically (temporary file +
    ``os.replace``) every ``every`` frames and at close.
``overlay/<camera>.mp4``
    :class:`OverlayWriter`: each view with the model drawn over it (mp4v; an
    mp4 is only readable once closed, so a killed run may lose its overlays but
    never the CSV/TRC/BVH results; pass ``ext=".avi"`` for MJPG files that
    stay readable when cut short).
``trajectories.png``
    :func:`plot_trajectories`.
"""

from __future__ import annotations

import json
import logging
import os
import platform
import time
from collections.abc import Callable, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path

import cv2
import numpy as np

from ..body.keypoints import BONES, KEYPOINT_INDEX, KEYPOINTS, keypoint_columns
from ._json import json_default
from ._streaming import Closing, CountedHeaderFile
from .bvh_writer import BvhWriter

__all__ = [
    "JointsWriter",
    "StatesWriter",
    "TrcWriter",
    "BvhWriter",
    "RunLog",
    "OverlayWriter",
    "project_skeleton",
    "plot_trajectories",
    "read_trc",
    "ZUP_TO_TRC_YUP",
]

log = logging.getLogger("ambicap")

_FMT = "%.9g"  # as ambicap.io.scene

#: Pose2Sim's zup2yup: (X, Y, Z)_trc = (y, z, x)_world.
ZUP_TO_TRC_YUP = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])


def _num(v: float) -> str:
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return "" if not np.isfinite(v) else _FMT % v


# ------------------------------------------------------------------ CSV
class _CsvWriter(Closing):
    def __init__(self, path, columns: Sequence[str], fsync: bool = False):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.columns = ["frame", "time_s"] + list(columns)
        self._fsync = fsync
        self._f = open(self.path, "w", newline="")
        self._f.write(",".join(self.columns) + "\n")
        self._f.flush()
        self.rows = 0

    def _row(self, frame: int, time_s: float, values: Sequence[float]) -> None:
        if self._f.closed:
            raise ValueError(f"{self.path} is closed")
        if len(values) != len(self.columns) - 2:
            raise ValueError(f"{self.path}: expected {len(self.columns) - 2} values, got {len(values)}")
        self._f.write(f"{int(frame)},{_FMT % float(time_s)}," + ",".join(_num(v) for v in values) + "\n")
        self._f.flush()
        if self._fsync:
            os.fsync(self._f.fileno())
        self.rows += 1

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()


class JointsWriter(_CsvWriter):
    """Stream ``joints.csv``: one row per input frame, flushed.

    Parameters
    ----------
    path : output file.
    fsync : also ``os.fsync`` every row (survives power loss, not only a kill).
    """

    def __init__(self, path, fsync: bool = False):
        super().__init__(path, list(keypoint_columns()) + ["confidence", "cameras_ok"], fsync)

    def write(
        self,
        frame: int,
        time_s: float,
        joints: np.ndarray | None = None,
        confidence: float | None = None,
        cameras_ok: int | None = None,
    ) -> None:
        """Append frame ``frame`` at ``time_s`` (s).

        Parameters
        ----------
        joints : (17, 3) keypoints (m, world) or None when nothing was
            estimated (skipped or corrupt frame, no person); NaN entries are
            written as empty fields.
        confidence : in [0, 1] (clipped), or None (empty).
        cameras_ok : how many cameras delivered a usable image for this frame
            (marks frames with corrupt, empty or missing images), or None.
        """
        if joints is None:
            vals = np.full(len(KEYPOINTS) * 3, np.nan)
        else:
            j = np.asarray(joints, float)
            if j.shape != (len(KEYPOINTS), 3):
                raise ValueError(f"joints must have shape ({len(KEYPOINTS)}, 3), got {j.shape}")
            vals = j.ravel()
        c = np.nan if confidence is None else float(np.clip(confidence, 0.0, 1.0))
        n = np.nan if cameras_ok is None else int(cameras_ok)
        self._row(frame, time_s, list(vals) + [c, n])


class StatesWriter(_CsvWriter):
    """Stream ``states.csv`` with named DOF columns (m, rad), one row per input frame."""

    def __init__(self, path, dof_names: Sequence[str], fsync: bool = False):
        self.dof_names = list(dof_names)
        super().__init__(path, self.dof_names, fsync)

    def write(self, frame: int, time_s: float, state: np.ndarray | None = None) -> None:
        """Append a state ``(D,)``, or empty fields for None."""
        vals = np.full(len(self.dof_names), np.nan) if state is None else np.asarray(state, float).ravel()
        self._row(frame, time_s, list(vals))


# ------------------------------------------------------------------ TRC
class TrcWriter(Closing):
    """Stream an OpenSim/Pose2Sim TRC marker file (see the module docstring).

    Parameters
    ----------
    path : output ``.trc`` file.
    fps : data rate (Hz).
    marker_names : marker names (default: the 17 keypoints).
    units : "m" or "mm".
    y_up : rotate ambicap's Z-up world to OpenSim's Y-up as Pose2Sim does.
    """

    def __init__(self, path, fps: float, marker_names: Sequence[str] = KEYPOINTS, units: str = "m", y_up: bool = True):
        if units not in ("m", "mm"):
            raise ValueError(f"TRC units must be 'm' or 'mm', not {units!r}")
        if not fps > 0:
            raise ValueError(f"fps must be positive, not {fps}")
        self.markers = list(marker_names)
        self.fps = float(fps)
        self.units = units
        self.scale = 1000.0 if units == "mm" else 1.0
        self.M = ZUP_TO_TRC_YUP if y_up else np.eye(3)
        self.path = Path(path)
        self._file: CountedHeaderFile | None = None  # opened at the first frame (its number is in the header)

    def _open(self, start_frame: int) -> None:
        rate = f"{self.fps:g}"
        n = len(self.markers)
        name, units, start = self.path.name, self.units, str(int(start_frame) + 1)

        def header(count: str) -> str:
            lines = [
                f"PathFileType\t4\t(X/Y/Z)\t{name}",
                "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
                "\t".join([rate, rate, count, str(n), units, rate, start, count]),
                "Frame#\tTime\t" + "\t\t\t".join(self.markers) + "\t\t",
                "\t\t" + "\t".join(f"X{i + 1}\tY{i + 1}\tZ{i + 1}" for i in range(n)),
            ]
            return "\n".join(lines) + "\n"

        self._file = CountedHeaderFile(self.path, header)

    def write(self, frame: int, time_s: float, points: np.ndarray | None) -> None:
        """Append one frame: ``points`` (M, 3) in m, world (NaN or None: missing)."""
        m = len(self.markers)
        if points is None:
            p = np.full((m, 3), np.nan)
        else:
            p = np.asarray(points, float)
            if p.shape != (m, 3):
                raise ValueError(f"points must have shape ({m}, 3), got {p.shape}")
        if self._file is None:
            self._open(frame)
        q = (p @ self.M.T) * self.scale
        vals = "\t".join("NaN" if not np.isfinite(v) else _FMT % v for v in q.ravel())
        self._file.write_row(f"{int(frame) + 1}\t{_FMT % float(time_s)}\t{vals}")

    @property
    def frames_written(self) -> int:
        return 0 if self._file is None else self._file.count

    def close(self) -> None:
        if self._file is None:
            self._open(0)
        self._file.close()


def read_trc(path) -> tuple[dict, list[str], np.ndarray, np.ndarray, np.ndarray]:
    """Minimal TRC reader: ``(header dict, marker names, frame numbers (T,), times (T,), points (T, M, 3))``.

    Points are as stored (file units and axes); empty or ``NaN`` fields give NaN.
    """
    path = Path(path)
    with open(path) as f:
        lines = f.read().split("\n")
    if len(lines) < 5 or not lines[0].startswith("PathFileType"):
        raise ValueError(f"{path}: not a TRC file (no PathFileType line)")
    header = dict(zip(lines[1].split("\t"), lines[2].split("\t")))
    names = [n for n in lines[3].split("\t")[2:] if n.strip()]
    rows = [ln.split("\t") for ln in lines[5:] if ln.strip()]
    m = len(names)
    data = np.array(
        [[float(v) if v.strip() else np.nan for v in (r + [""] * (2 + 3 * m - len(r)))[: 2 + 3 * m]] for r in rows],
        float,
    ).reshape(-1, 2 + 3 * m)
    return header, names, data[:, 0].astype(int), data[:, 1], data[:, 2:].reshape(-1, m, 3)


# ------------------------------------------------------------------ run.json
class RunLog:
    """``run.json``: what a run read, how it was set up, how long each stage took.

    Parameters
    ----------
    path : output file.
    every : rewrite the file every this many frames (and at close).
    **initial : entries to record at once (``inputs=..., parameters=...``).

    Use :meth:`set` / :meth:`update` for entries, :meth:`stage` (a context
    manager) or :meth:`add_time` for per-stage timings (seconds, summed over
    frames), :meth:`frame_done` once per frame, :meth:`close` at the end
    (status "complete", or "failed"/"interrupted" with a message). The file is
    always replaced atomically, so a reader never sees half of it.
    """

    def __init__(self, path, every: int = 25, **initial):
        from .. import __version__

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.every = max(1, int(every))
        self._t0 = time.perf_counter()
        self.data: dict = {
            "status": "running",
            "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "software": {
                "ambicap": __version__,
                "python": platform.python_version(),
                "numpy": np.__version__,
                "opencv": cv2.__version__,
                "platform": platform.platform(),
            },
            "inputs": {},
            "parameters": {},
            "frames_done": 0,
            "timings_s": {},
            "timing_counts": {},
        }
        self.data.update(initial)
        self.write()

    def set(self, key: str, value) -> None:
        self.data[key] = value

    def update(self, **entries) -> None:
        self.data.update(entries)

    def add_time(self, stage: str, seconds: float) -> None:
        t = self.data["timings_s"]
        t[stage] = t.get(stage, 0.0) + float(seconds)
        c = self.data["timing_counts"]
        c[stage] = c.get(stage, 0) + 1

    @contextmanager
    def stage(self, name: str):
        """``with runlog.stage("cues"): ...`` adds the elapsed time to stage ``name``."""
        t = time.perf_counter()
        try:
            yield
        finally:
            self.add_time(name, time.perf_counter() - t)

    def frame_done(self, n: int = 1) -> None:
        self.data["frames_done"] += int(n)
        if self.data["frames_done"] % self.every == 0:
            self.write()

    def write(self) -> None:
        """Rewrite ``run.json`` atomically now."""
        elapsed = time.perf_counter() - self._t0
        self.data["elapsed_s"] = elapsed
        n = self.data["frames_done"]
        self.data["processing_fps"] = n / elapsed if elapsed > 0 and n else None
        counts = self.data["timing_counts"]
        self.data["timings_per_call_ms"] = {
            k: 1000.0 * v / counts[k] for k, v in self.data["timings_s"].items() if counts.get(k)
        }
        tmp = self.path.with_name(self.path.name + ".tmp")
        tmp.write_text(json.dumps(self.data, indent=2, default=json_default))
        os.replace(tmp, self.path)

    def close(self, status: str = "complete", message: str | None = None) -> None:
        self.data["status"] = status
        if message:
            self.data["message"] = message
        self.data["finished"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        self.write()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.close("complete")
        elif issubclass(exc_type, KeyboardInterrupt):
            self.close("interrupted")
        else:
            self.close("failed", f"{exc_type.__name__}: {exc}")
        return False


# ------------------------------------------------------------------ overlays
def project_skeleton(rig, joints: np.ndarray) -> dict[str, np.ndarray]:
    """Pixels of the 17 keypoints in every camera: ``{camera: (17, 2)}``, NaN behind a camera or for NaN joints."""
    j = np.asarray(joints, float)
    out = {}
    for cam in rig:
        uv, z = cam.project(j, return_depth=True)
        uv = np.where((z > 0)[:, None], uv, np.nan)
        out[cam.name] = uv
    return out


class OverlayWriter(Closing):
    """Write ``overlay/<camera>.mp4``: each input view with the model drawn over it.

    Parameters
    ----------
    out_dir : run folder; videos go to ``out_dir/overlay/``.
    rig : CameraRig (camera names, sizes of missing frames, projection).
    fps : frame rate of the videos (Hz).
    scale : resize factor of the written frames (e.g. 0.5 for smaller files).
    bayer : OpenCV Bayer pattern of raw single-channel frames (demosaiced for display).
    ext : ".mp4" (mp4v) or ".avi" (MJPG, readable even when the run is killed).

    A missing image (None) gives a dark grey frame, so the videos stay in step
    with the input.
    """

    def __init__(self, out_dir, rig, fps: float, scale: float = 1.0, bayer: str | None = None, ext: str = ".mp4"):
        if ext not in (".mp4", ".avi"):
            raise ValueError(f"overlay extension must be .mp4 or .avi, not {ext!r}")
        self.dir = Path(out_dir) / "overlay"
        self.dir.mkdir(parents=True, exist_ok=True)
        self.rig = rig
        self.fps = float(fps)
        self.scale = float(scale)
        self.bayer = bayer
        self.ext = ext
        self._writers: dict[str, cv2.VideoWriter] = {}
        self._size: dict[str, tuple[int, int]] = {}
        self.frames_written = 0

    def path(self, camera: str) -> Path:
        return self.dir / f"{camera}{self.ext}"

    def _to_bgr(self, img: np.ndarray) -> np.ndarray:
        if img.ndim == 2:
            code = getattr(cv2, f"COLOR_Bayer{self.bayer}2BGR") if self.bayer else cv2.COLOR_GRAY2BGR
            return cv2.cvtColor(img, code)
        return img

    def _writer(self, camera: str, w: int, h: int) -> cv2.VideoWriter:
        vw = self._writers.get(camera)
        if vw is None:
            fourcc = cv2.VideoWriter_fourcc(*("mp4v" if self.ext == ".mp4" else "MJPG"))
            vw = cv2.VideoWriter(str(self.path(camera)), fourcc, self.fps, (w, h), isColor=True)
            if not vw.isOpened():
                raise OSError(f"OpenCV cannot open a video writer for {self.path(camera)}")
            self._writers[camera] = vw
            self._size[camera] = (w, h)
        return vw

    def write(
        self,
        index: int,
        images: Mapping[str, np.ndarray | None],
        skeleton: Mapping[str, np.ndarray] | np.ndarray | None = None,
        outline: Mapping[str, object] | None = None,
        draw: Callable[[str, np.ndarray], np.ndarray] | None = None,
        label: str | None = None,
    ) -> None:
        """Draw and append one frame for every camera of the rig.

        Parameters
        ----------
        index : frame number (written in the corner with ``label``).
        images : {camera: image or None}.
        skeleton : {camera: (17, 2) pixels}, or (17, 3) world keypoints
            projected here with the rig; None draws no skeleton.
        outline : {camera: (H, W) bool mask, or a list of (K, 2) pixel polygons}
            of the projected model silhouette (drawn as a thin outline).
        draw : callable ``draw(camera, image) -> image`` applied last
            (e.g. the tracker's own drawing).
        label : text shown with the frame number.
        """
        from ..viz import draw_skeleton

        if skeleton is not None and not isinstance(skeleton, Mapping):
            skeleton = project_skeleton(self.rig, skeleton)
        text = f"{index}" + (f" {label}" if label else "")
        for cam in self.rig:
            name = cam.name
            img = images.get(name)
            if img is None:
                frame = np.full((cam.height, cam.width, 3), 40, np.uint8)
            else:
                frame = self._to_bgr(img).copy()
            if outline is not None and outline.get(name) is not None:
                o = outline[name]
                if isinstance(o, np.ndarray) and o.ndim == 2 and o.shape[:2] == frame.shape[:2] and o.dtype == bool:
                    contours, _ = cv2.findContours(o.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
                else:
                    contours = [np.round(np.asarray(p, float)).astype(np.int32).reshape(-1, 1, 2) for p in o]
                cv2.polylines(frame, contours, True, (80, 255, 80), 1, cv2.LINE_AA)
            if skeleton is not None and skeleton.get(name) is not None:
                frame = draw_skeleton(frame, skeleton[name], thickness=max(1, round(2 / max(self.scale, 1e-3))))
            if draw is not None:
                frame = draw(name, frame)
            cv2.putText(frame, text, (8, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (0, 0, 0), 3, cv2.LINE_AA)
            cv2.putText(frame, text, (8, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (255, 255, 255), 1, cv2.LINE_AA)
            if self.scale != 1.0:
                frame = cv2.resize(
                    frame,
                    (max(2, round(frame.shape[1] * self.scale)), max(2, round(frame.shape[0] * self.scale))),
                    interpolation=cv2.INTER_AREA,
                )
            w, h = self._size.get(name, (frame.shape[1], frame.shape[0]))
            if (frame.shape[1], frame.shape[0]) != (w, h):
                frame = cv2.resize(frame, (w, h), interpolation=cv2.INTER_AREA)
            self._writer(name, w, h).write(np.ascontiguousarray(frame))
        self.frames_written += 1

    def close(self) -> None:
        for vw in self._writers.values():
            vw.release()
        self._writers.clear()


# ------------------------------------------------------------------ plot
def plot_trajectories(
    joints: np.ndarray, times: np.ndarray, path, n_instants: int = 5, title: str | None = None
) -> Path:
    """Write ``trajectories.png``: the 3D skeleton at a few instants, head and hand paths, a top view.

    Parameters
    ----------
    joints : (T, 17, 3) keypoints (m, world, Z up); NaN rows (frames without an estimate) are skipped.
    times : (T,) time stamps (s).
    path : output PNG.
    n_instants : number of skeletons drawn, evenly spaced over the valid frames.
    title : figure title.

    Returns
    -------
    Path of the written file. Left limbs are orange, right limbs blue, the
    centre line grey; axes in metres.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    J = np.asarray(joints, float)
    t = np.asarray(times, float)
    if J.ndim != 3 or J.shape[1:] != (len(KEYPOINTS), 3):
        raise ValueError(f"joints must have shape (T, {len(KEYPOINTS)}, 3), got {J.shape}")
    if t.shape != (len(J),):
        raise ValueError(f"times must have shape ({len(J)},), got {t.shape}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    valid = np.flatnonzero(np.isfinite(J[:, KEYPOINT_INDEX["pelvis"]]).all(axis=1))
    fig = Figure(figsize=(13, 5.5), dpi=100)
    FigureCanvasAgg(fig)
    ax3 = fig.add_subplot(1, 3, 1, projection="3d")
    axp = fig.add_subplot(1, 3, 2, projection="3d")
    axt = fig.add_subplot(1, 3, 3)
    colour = lambda a, b: "tab:orange" if "l_" in a[:2] + b[:2] else ("tab:blue" if "r_" in a[:2] + b[:2] else "0.4")  # noqa: E731
    tracks = {"head": "k", "l_hand": "tab:orange", "r_hand": "tab:blue"}
    if len(valid):
        inst = valid[np.unique(np.linspace(0, len(valid) - 1, max(1, n_instants)).round().astype(int))]
        for k, f in enumerate(inst):
            alpha = 0.35 + 0.65 * (k + 1) / len(inst)
            for a, b in BONES:
                p, q = J[f, KEYPOINT_INDEX[a]], J[f, KEYPOINT_INDEX[b]]
                if np.all(np.isfinite(p)) and np.all(np.isfinite(q)):
                    ax3.plot(*np.stack([p, q]).T, color=colour(a, b), alpha=alpha, lw=2)
            ax3.text(*J[f, KEYPOINT_INDEX["head"]] + [0, 0, 0.15], f"{t[f]:.2f} s", fontsize=7, ha="center")
        for name, c in tracks.items():
            P = J[:, KEYPOINT_INDEX[name]]
            axp.plot(*P.T, color=c, lw=1.2, label=name)
            axt.plot(P[:, 0], P[:, 1], color=c, lw=1.2, label=name)
        axt.plot(J[:, 0, 0], J[:, 0, 1], color="0.5", lw=1, ls="--", label="pelvis")
        pts = J[valid].reshape(-1, 3)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        lo, hi = pts.min(0), pts.max(0)
        mid, half = (lo + hi) / 2, max(0.5, float((hi - lo).max()) / 2 + 0.1)
        for ax in (ax3, axp):
            ax.set_xlim(mid[0] - half, mid[0] + half)
            ax.set_ylim(mid[1] - half, mid[1] + half)
            ax.set_zlim(max(0.0, mid[2] - half) if lo[2] >= 0 else mid[2] - half, mid[2] + half)
    else:
        ax3.text2D(0.5, 0.5, "no frame estimated", transform=ax3.transAxes, ha="center")
    for ax, name in ((ax3, "skeleton at a few instants"), (axp, "head and hand paths")):
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        ax.set_title(name, fontsize=10)
    axt.set_xlabel("x (m)")
    axt.set_ylabel("y (m)")
    axt.set_aspect("equal", adjustable="datalim")
    axt.set_title("top view", fontsize=10)
    axt.grid(alpha=0.3)
    if len(valid):
        axt.legend(fontsize=8, loc="best")
    fig.suptitle(title or f"{len(valid)} of {len(J)} frames estimated (left orange, right blue)", fontsize=11)
    fig.tight_layout()
    fig.savefig(path)
    return path

"""A 3D view of a tracking run: ``ambicap.rrd`` for the Rerun viewer (rerun-sdk, the ``viewer`` extra).

Rerun (rerun.io) records time-indexed entities into an ``.rrd`` file that
its viewer (native, or web with ``--web-viewer``) plays back. We log with
the SDK's archetypes only; nothing of the file format is written here.

Entities (world frame, metres, Z up: ``rr.ViewCoordinates.RIGHT_HAND_Z_UP``)
------------------------------------------------------------------------------
``world/cameras/<name>``
    static: ``rr.Transform3D`` camera -> world (translation = camera centre
    ``C = -R^T t``, rotation ``R^T``, with ``x_cam = R x_world + t`` of
    :class:`ambicap.cameras.Camera`) and ``rr.Pinhole`` (``K`` of the
    downscaled image, its resolution, OpenCV axes ``RDF``): the viewer draws
    it as a frustum named after the camera. ``world/camera_names`` holds a
    labelled point at each centre, so the names show in the 3D view too.
``world/cameras/<name>/image``
    per frame: the camera's image (the cue front end's working image when
    there is one, else the input), scaled so that its long side is at most
    ``max_side`` px, JPEG (``rr.EncodedImage``) to keep the file small.
``world/cameras/<name>/silhouette``
    per frame: the outer contours of the foreground silhouette
    (``cv2.findContours``, simplified to 1 px, ``rr.LineStrips2D``).
``world/cameras/<name>/model``
    per frame: the estimated skeleton projected into the camera (pinhole
    with the calibration's distortion, :meth:`ambicap.cameras.Camera.project`).
``world/skeleton/bones``, ``world/skeleton/joints``
    per frame: the 17 keypoints (``rr.Points3D``) and the bones of
    :data:`ambicap.body.BONES` (``rr.LineStrips3D``); a frame without
    estimate clears them (``rr.Clear``).
``world/paths/<head|l_hand|r_hand>``
    per frame: the last ``trail`` estimated positions of the keypoint
    (``rr.LineStrips3D``; a bounded trail keeps the file linear in the
    frame count); at the end the whole path, static.

Timelines: ``frame`` (the input frame number, a sequence) and ``time`` (s,
a duration). While tracking, :class:`RerunCollector` streams into the file
(``RecordingStream.save``), so a killed run leaves a file the viewer and
``rerun.chunk.RrdReader`` read up to the last complete message.
:func:`build_recording` makes the same file afterwards from ``joints.csv``,
``run.json`` and the calibration (cameras, skeleton, paths, the projected
model; no image or silhouette, which the run did not keep).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np

from ambicap.body.keypoints import BONE_INDEX, KEYPOINT_INDEX

__all__ = ["ExtraMissing", "RerunCollector", "RecordingLogger", "build_recording", "require_rerun", "view"]

INSTALL_HINT = "pip install 'ambicap[viewer]' (or: pip install 'rerun-sdk>=0.20')"
PATH_KEYPOINTS = ("head", "l_hand", "r_hand")


class ExtraMissing(ValueError):
    """An optional dependency is not installed; the message says how to install it."""


def require_rerun():
    """The ``rerun`` module, or :class:`ExtraMissing` with the install command."""
    try:
        import rerun
    except ImportError:
        raise ExtraMissing(f"the 3D viewer needs rerun-sdk, which is not installed: {INSTALL_HINT}") from None
    return rerun


def _display_rig(rig, max_side: float) -> list:
    """The cameras of ``rig`` resized so that the long side of each image is at most ``max_side`` px."""
    out = []
    for cam in rig:
        s = min(1.0, max_side / max(cam.size))
        out.append(cam.resized((max(1, round(cam.size[0] * s)), max(1, round(cam.size[1] * s)))))
    return out


class RecordingLogger:
    """Log a run into a Rerun recording (see the module docstring for the entities).

    Parameters
    ----------
    path : the ``.rrd`` file, written as the logging goes.
    rig : the calibrated cameras to show (an iterable of :class:`~ambicap.cameras.Camera`).
    max_side : long side of the logged images, px.
    trail : frames of the head and hand paths shown at each instant.
    jpeg_quality : 0-100.
    """

    def __init__(self, path, rig, max_side: float = 320.0, trail: int = 50, jpeg_quality: int = 75):
        rr = require_rerun()
        self.rr = rr
        self.path = Path(path)
        self.cameras = _display_rig(rig, max_side)
        self.trail = int(trail)
        self.jpeg_quality = int(jpeg_quality)
        self.paths: dict[str, list[np.ndarray]] = {k: [] for k in PATH_KEYPOINTS}
        self.n_frames = 0
        self.rec = rr.RecordingStream("ambicap")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.rec.save(str(self.path))
        self._log_static()

    def _log_static(self) -> None:
        rr, rec = self.rr, self.rec
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for cam in self.cameras:
            rec.log(
                f"world/cameras/{cam.name}",
                rr.Transform3D(translation=cam.center, mat3x3=cam.R.T),
                rr.Pinhole(image_from_camera=cam.K, resolution=list(cam.size), camera_xyz=rr.ViewCoordinates.RDF),
                static=True,
            )
        centres = np.array([cam.center for cam in self.cameras])
        rec.log(
            "world/camera_names",
            rr.Points3D(centres, labels=[c.name for c in self.cameras], show_labels=True),
            static=True,
        )

    def log_frame(
        self,
        index: int,
        t: float,
        joints: np.ndarray | None,
        images: dict | None = None,
        silhouettes: dict | None = None,
    ) -> None:
        """Log input frame ``index`` at ``t`` (s).

        joints : (17, 3) keypoints (world, m), or None without estimate.
        images : camera -> BGR (or grey) uint8 image of any size, or None.
        silhouettes : camera -> (H, W) foreground mask (non-zero: foreground), any size, or None.
        """
        rr, rec = self.rr, self.rec
        rec.set_time("frame", sequence=int(index))
        rec.set_time("time", duration=float(t))
        self.n_frames += 1
        ok = joints is not None and bool(np.isfinite(joints).any())
        if ok:
            j = np.asarray(joints, float)
            bones = [j[[a, b]] for a, b in BONE_INDEX if np.isfinite(j[[a, b]]).all()]
            rec.log("world/skeleton/joints", rr.Points3D(np.nan_to_num(j), radii=0.02))
            rec.log("world/skeleton/bones", rr.LineStrips3D(bones, radii=0.01))
        else:
            rec.log("world/skeleton", rr.Clear(recursive=True))
        for name in PATH_KEYPOINTS:
            if ok and np.isfinite(joints[KEYPOINT_INDEX[name]]).all():
                self.paths[name].append(np.asarray(joints[KEYPOINT_INDEX[name]], float))
            tail = self.paths[name][-self.trail :]
            if len(tail) >= 2:
                rec.log(f"world/paths/{name}", rr.LineStrips3D([np.array(tail)], radii=0.005))
        for cam in self.cameras:
            base = f"world/cameras/{cam.name}"
            image = (images or {}).get(cam.name)
            if image is not None:
                small = cv2.resize(image, cam.size, interpolation=cv2.INTER_AREA)
                good, jpeg = cv2.imencode(".jpg", small, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
                if good:
                    rec.log(f"{base}/image", rr.EncodedImage(contents=jpeg.tobytes(), media_type="image/jpeg"))
            mask = (silhouettes or {}).get(cam.name)
            if mask is not None:
                rec.log(f"{base}/silhouette", rr.LineStrips2D(_contours(mask, cam.size), radii=0.5))
            if ok:
                uv, z = cam.project(np.nan_to_num(np.asarray(joints, float)), return_depth=True)
                uv = np.where((z > 0)[:, None] & np.isfinite(np.asarray(joints, float)).all(1)[:, None], uv, np.nan)
                strips = [uv[[a, b]] for a, b in BONE_INDEX if np.isfinite(uv[[a, b]]).all()]
                rec.log(f"{base}/model", rr.LineStrips2D(strips, radii=1.0, colors=[255, 64, 32]))
            else:
                rec.log(f"{base}/model", rr.Clear(recursive=False))

    def close(self) -> None:
        """Log the whole head and hand paths (static) and finish the file."""
        for name, points in self.paths.items():
            if len(points) >= 2:
                self.rec.log(f"world/paths/{name}/full", self.rr.LineStrips3D([np.array(points)]), static=True)
        self.rec.flush()
        self.rec.disconnect()


def _contours(mask: np.ndarray, size: tuple[int, int]) -> list[np.ndarray]:
    """Closed outer contours of ``mask`` resized to ``size`` (w, h): a list of (N, 2) pixel arrays."""
    m = cv2.resize((np.asarray(mask) > 0).astype(np.uint8), size, interpolation=cv2.INTER_NEAREST)
    found, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    out = []
    for c in found:
        c = cv2.approxPolyDP(c, 1.0, True).reshape(-1, 2).astype(np.float32)
        if len(c) >= 3:
            out.append(np.vstack([c, c[:1]]))
    return out


class RerunCollector:
    """Collector of :func:`ambicap.app.track` streaming ``ambicap.rrd`` (see :mod:`ambicap.app.collectors`).

    Shows the tracked cameras of the pipeline; images and silhouettes are those of the frame's
    cues (working size) when the pipeline made cues, else the input images.
    """

    def __init__(self, filename: str = "ambicap.rrd", max_side: float = 320.0):
        require_rerun()  # fail before any work
        self.filename = filename
        self.max_side = max_side
        self._log: RecordingLogger | None = None
        self._names: list[str] = []

    def open(self, context) -> None:
        rig = context.pipeline.rig
        self._names = list(context.pipeline.cameras)
        self._log = RecordingLogger(context.out_dir / self.filename, [rig[n] for n in self._names], self.max_side)

    def write(self, frame) -> None:
        assert self._log is not None
        cues = frame.step.cues if frame.step is not None else None
        images, silhouettes = dict(frame.images), None
        if cues is not None:
            images = {n: im for n, im in zip(self._names, cues.images) if im is not None} or images
            silhouettes = {n: s for n, s in zip(self._names, cues.silhouettes) if s is not None}
        self._log.log_frame(frame.index, frame.t, frame.joints, images, silhouettes)

    def close(self, summary) -> None:
        if self._log is not None:
            self._log.close()


def build_recording(run_dir, path=None, max_side: float = 320.0) -> Path:
    """``ambicap.rrd`` of a run made without ``--rrd``, from its ``joints.csv``, ``run.json`` and calibration.

    The calibration is the file ``run.json`` names (``inputs.calibration``, as given when the
    run was made: relative to the current folder, else to the run folder) restricted to the
    run's cameras. Returns the path written (``path`` or ``RUN_DIR/ambicap.rrd``).
    """
    from ambicap.cameras import load_calibration
    from ambicap.io import InputError, read_joints_csv

    run = Path(run_dir)
    try:
        info = json.loads((run / "run.json").read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"{run / 'run.json'}: cannot read the run's log ({exc})", field="run_dir") from None
    inputs = info.get("inputs") or {}
    calib = inputs.get("calibration")
    if not calib:
        raise InputError(f"{run / 'run.json'} names no calibration file", field="run_dir")
    calib_path = Path(calib)
    if not calib_path.exists() and (run / calib_path).exists():
        calib_path = run / calib_path
    if not calib_path.exists():
        raise InputError(f"calibration {calib} named in {run / 'run.json'} is not there", field="run_dir")
    rig = load_calibration(calib_path)
    names = [n for n in (info.get("cameras") or list((inputs.get("cameras") or {}).keys())) if n in rig.names]
    frames, times, joints = read_joints_csv(run / "joints.csv")
    out = Path(path) if path else run / "ambicap.rrd"
    logger = RecordingLogger(out, [rig[n] for n in (names or rig.names)], max_side)
    for index, t, j in zip(frames, times, joints):
        logger.log_frame(int(index), float(t), j if np.isfinite(j).any() else None)
    logger.close()
    return out


def check_recording(path) -> None:
    """Raise :class:`~ambicap.io.InputError` (one line) unless ``path`` starts as a recording of this Rerun.

    An ``.rrd`` starts with ``RRF2`` and the version of the SDK that wrote it (four bytes: major,
    minor, patch, suffix); the viewer opens only recordings of its own major.minor version.
    """
    import rerun

    from ambicap.io import InputError

    path = Path(path)
    rebuild = f"remove it and run ambicap view {path.parent} again to build it from joints.csv"
    try:
        with open(path, "rb") as f:
            head = f.read(8)
    except OSError as exc:
        raise InputError(f"{path}: cannot read the recording ({exc.strerror or exc})") from None
    if len(head) < 8 or not head.startswith(b"RRF"):
        raise InputError(f"{path}: not a Rerun recording (no RRF header); {rebuild}")
    written = ".".join(str(b) for b in head[4:7])
    ours = rerun.__version__.split(".")[:2]
    if [str(b) for b in head[4:6]] != ours:
        raise InputError(
            f"{path}: a recording of Rerun {written}, the installed viewer is {rerun.__version__}; {rebuild}"
        )


def view(run_dir, web: bool = False, port: int = 9090, dry_run: bool = False) -> list[str]:
    """Open ``RUN_DIR/ambicap.rrd`` in the Rerun viewer, building it first when the run has none.

    web : serve Rerun's web viewer on ``port`` (for a machine without a display) instead of the
        native viewer. dry_run : build the file and return the command without running it.
    Returns the viewer command.
    """
    require_rerun()
    run = Path(run_dir)
    rrd = run / "ambicap.rrd"
    if not rrd.exists():
        from ambicap.io import InputError

        if not (run / "joints.csv").exists():
            raise InputError(f"{run}: no ambicap.rrd and no joints.csv (is it the output folder of ambicap track?)")
        print(f"{rrd.name} not found in {run}: building it from joints.csv, run.json and the calibration")
        build_recording(run)
    else:
        check_recording(rrd)
    cmd = [sys.executable, "-m", "rerun", str(rrd)]
    if web:
        cmd += ["--web-viewer", "--web-viewer-port", str(port)]
        # Rerun prints the address to open (the page on ``port``, its data through a gRPC proxy on 9876).
        print(f"serving Rerun's web viewer on port {port} (Ctrl-C to stop)")
    if not dry_run:
        subprocess.run(cmd, check=False)
    return cmd


if __name__ == "__main__":  # python -m ambicap.viz.rerun_view RUN_DIR: build the recording
    print(build_recording(sys.argv[1]))

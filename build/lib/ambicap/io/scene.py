"""The scene folder: multi-camera frames, calibration and ground truth (the tracker's input).

Layout (the contract between the synthesiser, real recordings and the tracker)::

    scene/
      calibration.toml          Pose2Sim TOML (ambicap.cameras.save_calibration), metres
      videos/<camera>.mp4       mp4v-encoded BGR video, one frame per time step
      images/<camera>/000000.png  (instead of videos/, when format = "images")
      background/<camera>.png   one empty frame per camera (BGR, noise free)
      groundtruth/joints.csv    frame,time_s,pelvis_x,pelvis_y,pelvis_z,...  (17 keypoints, m, world, Z up)
      groundtruth/states.csv    frame,time_s,<dof names>  (m, rad; model of scene.json)
      groundtruth/silhouettes/<camera>/000000.png   optional 0/255 masks of the visible subject
      scene.json                metadata (below)

``scene.json`` is optional metadata. A folder without it (a user's own
recording laid out as above) is read from its other files: the cameras are
the calibration's cameras that have a video (or an image folder), matched by
name as :mod:`ambicap.io.naming` does (``videos/cam01.mp4`` is calibration
camera ``cam_01``), in calibration order; the frame rate is the first video's
(30 Hz for image folders, with a warning) and the length the shortest
video's. The same is done for ``fps`` or ``cameras`` missing from a
``scene.json``. A folder without ``calibration.toml`` may be a Pose2Sim
trial (``calibration/Calib*.toml`` in it, or in a parent when it holds a
``Config.toml``; ``videos/``): it is read the same way with that
calibration (:mod:`ambicap.io.pose2sim`).

``scene.json`` as written by :class:`SceneWriter` holds ``fps``, ``n_frames`` (frames planned),
``frames_written``, ``complete`` (false until the writer closed cleanly),
``cameras`` (names, in rig order), ``format`` ("video" or "images"),
``video_ext``, ``bayer`` (None, or the OpenCV pattern name of single-channel
raw frames, see :mod:`ambicap.imaging.bayer`), ``model_kind``,
``subject_dimensions`` (:meth:`BodyDimensions.as_dict`), ``dropped``
(``{camera: [frame, ...]}``), ``config`` and ``software`` ({"ambicap": version}).
A ``videos`` entry (``{camera: file name}``) names video files that are not
``<camera><video_ext>`` (one file for two cameras is an error). The fields
the reader uses are checked: ``fps`` a positive number, ``cameras`` a list of
distinct names, ``n_frames``/``frames_written`` integers >= 0 or null,
``dropped`` lists of frame numbers, ``bayer`` null or a pattern, ``format``,
``video_ext``, ``complete`` of their types; anything else, or a file that is
not UTF-8 JSON, is a :class:`SceneError` naming the file and the field.

Frame ``i`` is at ``time_s = i / fps``. A dropped frame is *missing* from an
image sequence (its file is absent) and *black* (or a duplicate of the
previous frame) in a video, so that videos stay synchronised; either way it
is listed in ``dropped``. :meth:`Scene.frames` yields ``None`` for a missing
image file and the decoded frame otherwise (a tracker must cope with black
or repeated frames as with a real camera; ``dropped`` is for evaluation).

The ground-truth CSV tables are read and written by :mod:`ambicap.io.tables`
(re-exported here).
"""

from __future__ import annotations

import json
import logging
import math
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..imaging.bayer import demosaic as demosaic_bayer
from ..imaging.bayer import pattern_name
from ._json import json_default
from .errors import SceneError
from .naming import IMAGE_EXTENSIONS, VIDEO_EXTENSIONS, normalise_name
from .tables import read_joints_csv, read_states_csv, write_joints_csv, write_states_csv

__all__ = [
    "SceneError",
    "SceneWriter",
    "Scene",
    "load_scene",
    "write_joints_csv",
    "read_joints_csv",
    "write_states_csv",
    "read_states_csv",
]

log = logging.getLogger("ambicap")

_DEFAULT_FPS = 30.0  # frame rate of a scene of image folders without scene.json


# --------------------------------------------------------------------- writer
class SceneWriter:
    """Writes a scene folder incrementally, frame by frame.

    Video writers open lazily on each camera's first frame and every frame is
    written as it comes, so a killed run leaves a readable prefix
    (``scene.json`` says ``complete: false`` until :meth:`close`). Use as a
    context manager.

    Parameters
    ----------
    path : scene folder (created).
    rig : CameraRig; its calibration is written at once.
    fps : frame rate (Hz).
    format : "video" (``videos/<camera>.mp4``, mp4v) or "images" (PNG sequences).
    bayer : None or the OpenCV Bayer pattern of single-channel raw frames.
    metadata : extra entries for ``scene.json``.
    n_frames : frames planned (for the metadata).
    drop_mode : "black" or "duplicate": what a video gets for a dropped frame.
    """

    def __init__(
        self,
        path,
        rig,
        fps: float,
        format: str = "video",
        bayer: str | None = None,
        metadata: dict | None = None,
        n_frames: int | None = None,
        drop_mode: str = "black",
    ):
        from .. import __version__
        from ..cameras import save_calibration

        if format not in ("video", "images"):
            raise ValueError(f"format must be 'video' or 'images', not {format!r}")
        if drop_mode not in ("black", "duplicate"):
            raise ValueError(f"drop_mode must be 'black' or 'duplicate', not {drop_mode!r}")
        self.path = Path(path)
        self.path.mkdir(parents=True, exist_ok=True)
        self.rig = rig
        self.names = list(rig.names)
        self.fps = float(fps)
        self.format = format
        self.bayer = bayer
        self.drop_mode = drop_mode
        self._writers: dict[str, cv2.VideoWriter] = {}
        self._last: dict[str, np.ndarray] = {}
        self.dropped: dict[str, list[int]] = {n: [] for n in self.names}
        self.frames_written = 0
        save_calibration(rig, self.path / "calibration.toml")
        self.meta = {
            "fps": self.fps,
            "n_frames": n_frames,
            "frames_written": 0,
            "complete": False,
            "cameras": self.names,
            "image_size": {c.name: list(c.size) for c in rig},
            "format": format,
            "video_ext": ".mp4",
            "video_codec": "mp4v",
            "bayer": bayer,
            "dropped": self.dropped,
            "software": {"ambicap": __version__, "opencv": cv2.__version__},
        }
        self.meta.update(metadata or {})
        self._write_meta()

    def _write_meta(self):
        self.meta["frames_written"] = self.frames_written
        self.meta["dropped"] = self.dropped
        tmp = self.path / "scene.json.tmp"
        tmp.write_text(json.dumps(self.meta, indent=2, default=json_default))
        os.replace(tmp, self.path / "scene.json")  # atomic, so a kill never leaves half a file

    def write_background(self, camera: str, image: np.ndarray) -> None:
        """Write ``background/<camera>.png``."""
        d = self.path / "background"
        d.mkdir(exist_ok=True)
        if not cv2.imwrite(str(d / f"{camera}.png"), image):
            raise SceneError(f"could not write {d / f'{camera}.png'}")

    def write_groundtruth(self, times, joints=None, states=None, dof_names=None) -> None:
        """Write ``groundtruth/joints.csv`` and/or ``groundtruth/states.csv``."""
        gt = self.path / "groundtruth"
        if joints is not None:
            write_joints_csv(gt / "joints.csv", joints, times)
        if states is not None:
            write_states_csv(gt / "states.csv", states, times, dof_names)

    def _video(self, camera: str, shape) -> cv2.VideoWriter:
        w = self._writers.get(camera)
        if w is None:
            d = self.path / "videos"
            d.mkdir(exist_ok=True)
            h, wd = shape[:2]
            w = cv2.VideoWriter(
                str(d / f"{camera}.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), self.fps, (wd, h), isColor=True
            )
            if not w.isOpened():
                raise SceneError(f"OpenCV could not open an mp4v writer for {d / f'{camera}.mp4'}")
            self._writers[camera] = w
        return w

    def write_frame(self, index: int, images: dict, masks: dict | None = None) -> None:
        """Write frame ``index`` of every camera.

        Parameters
        ----------
        index : frame number (frames must come in order, from 0).
        images : {camera: image or None}; None marks a dropped frame. Images
            are (H, W, 3) uint8 BGR, or (H, W) uint8 raw Bayer mosaics.
        masks : optional {camera: (H, W) bool} silhouettes to write.
        """
        for name in self.names:
            img = images.get(name)
            if img is None:
                self.dropped[name].append(int(index))
            if self.format == "images":
                if img is not None:
                    d = self.path / "images" / name
                    d.mkdir(parents=True, exist_ok=True)
                    cv2.imwrite(str(d / f"{index:06d}.png"), img)
            else:
                cam = self.rig[name]
                shape = (cam.size[1], cam.size[0])
                if img is None:
                    prev = self._last.get(name)
                    img = prev if (self.drop_mode == "duplicate" and prev is not None) else np.zeros(shape, np.uint8)
                self._last[name] = img
                frame = img if img.ndim == 3 else cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
                self._video(name, frame.shape).write(frame)
            if masks and masks.get(name) is not None:
                d = self.path / "groundtruth" / "silhouettes" / name
                d.mkdir(parents=True, exist_ok=True)
                cv2.imwrite(str(d / f"{index:06d}.png"), masks[name].astype(np.uint8) * 255)
        self.frames_written = int(index) + 1
        # Metadata is refreshed now and then so that a killed run keeps an accurate count.
        if self.frames_written % 25 == 0:
            self._write_meta()

    def close(self, complete: bool = True) -> None:
        for w in self._writers.values():
            w.release()
        self._writers.clear()
        self.meta["complete"] = bool(complete)
        self._write_meta()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        self.close(complete=exc_type is None)
        return False


# --------------------------------------------------------------------- reader
@dataclass
class Scene:
    """A scene folder opened for reading (see the module docstring for its layout).

    Attributes: ``path``, ``meta`` (scene.json), ``rig``, ``calibration_path`` (the file the
    rig was read from: ``calibration.toml``, or a Pose2Sim trial's ``calibration/Calib*.toml``),
    ``camera_names``, ``fps``, ``n_frames`` (frames available), ``dropped``, ``bayer``.
    """

    path: Path
    meta: dict
    rig: object
    calibration_path: Path | None = None

    @property
    def camera_names(self) -> list[str]:
        return list(self.meta["cameras"])

    @property
    def fps(self) -> float:
        return float(self.meta["fps"])

    @property
    def n_frames(self) -> int:
        n = self.meta.get("frames_written")
        return int(n if n is not None else self.meta.get("n_frames") or 0)

    def __len__(self) -> int:
        return self.n_frames

    @property
    def dropped(self) -> dict[str, list[int]]:
        return {k: list(v) for k, v in (self.meta.get("dropped") or {}).items()}

    @property
    def bayer(self) -> str | None:
        return self.meta.get("bayer")

    @property
    def complete(self) -> bool:
        """False for a scene whose writer did not close cleanly (a killed run: a readable prefix)."""
        return bool(self.meta.get("complete", True))

    @property
    def times(self) -> np.ndarray:
        return np.arange(self.n_frames) / self.fps

    @property
    def format(self) -> str:
        """ "video" (``videos/``) or "images" (``images/<camera>/``)."""
        return self.meta.get("format", "video")

    def video_path(self, camera: str) -> Path:
        """The video file of ``camera`` (``videos/<camera><video_ext>`` unless ``scene.json`` names it)."""
        name = (self.meta.get("videos") or {}).get(camera) or f"{camera}{self.meta.get('video_ext', '.mp4')}"
        return self.path / "videos" / name

    def image_folder(self, camera: str) -> Path:
        """The image folder of ``camera`` (``images/<camera>/`` unless ``scene.json`` names it)."""
        return self.path / "images" / ((self.meta.get("image_folders") or {}).get(camera) or camera)

    def _need(self, p: Path) -> Path:
        if not p.exists():
            raise SceneError(f"missing {'folder' if not p.suffix else 'file'}: {p}")
        return p

    def background(self, camera: str) -> np.ndarray:
        """Empty frame of ``camera``, (H, W, 3) uint8 BGR."""
        p = self._need(self.path / "background" / f"{camera}.png")
        img = _imread(p, cv2.IMREAD_UNCHANGED)
        if img is None:
            raise SceneError(f"unreadable image: {p}")
        return img

    def backgrounds(self) -> dict[str, np.ndarray]:
        return {n: self.background(n) for n in self.camera_names}

    def joints(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ground-truth keypoints: ``(frames, times, joints (T, 17, 3))``."""
        return read_joints_csv(self.path / "groundtruth" / "joints.csv")

    def states(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
        """Ground-truth model states: ``(frames, times, states (T, D), dof_names)``."""
        return read_states_csv(self.path / "groundtruth" / "states.csv")

    def silhouette(self, camera: str, index: int) -> np.ndarray | None:
        """Ground-truth mask (bool) of frame ``index``, or None if not written."""
        p = self.path / "groundtruth" / "silhouettes" / camera / f"{index:06d}.png"
        if not p.is_file():
            return None
        img = _imread(p, cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise SceneError(f"unreadable image: {p}")
        return img > 127

    def _decode(self, img: np.ndarray | None) -> np.ndarray | None:
        if img is not None and self.bayer and img.ndim == 3:
            img = img[..., 0].copy()  # a raw mosaic stored in a colour video
        return img

    def frames(
        self, cameras: Sequence[str] | None = None, start: int = 0, stop: int | None = None, demosaic: bool = False
    ) -> Iterator[tuple[int, dict[str, np.ndarray | None]]]:
        """Iterate over synchronised frames.

        Yields
        ------
        (index, {camera: image or None}) for ``start <= index < stop``; images
        are (H, W, 3) uint8 BGR, or (H, W) raw mosaics for a Bayer scene
        unless ``demosaic``; None where an image file is missing (dropped).
        """
        names = list(cameras) if cameras is not None else self.camera_names
        stop = self.n_frames if stop is None else min(stop, self.n_frames)
        pattern = self.bayer if demosaic else None
        caps = {}
        if self.format == "video":
            for n in names:
                p = self._need(self.video_path(n))
                cap = cv2.VideoCapture(str(p))
                if not cap.isOpened():
                    raise SceneError(f"OpenCV cannot open video: {p}")
                if start:
                    cap.set(cv2.CAP_PROP_POS_FRAMES, start)
                caps[n] = cap
        else:
            for n in names:
                self._need(self.image_folder(n))
        try:
            for i in range(start, stop):
                out = {}
                for n in names:
                    if caps:
                        ok, img = caps[n].read()
                        img = img if ok else None
                    else:
                        p = self.image_folder(n) / f"{i:06d}.png"
                        img = _imread(p, cv2.IMREAD_UNCHANGED) if p.is_file() else None
                    img = self._decode(img)
                    if img is not None and pattern:
                        img = demosaic_bayer(img, pattern)
                    out[n] = img
                yield i, out
        finally:
            for cap in caps.values():
                cap.release()

    def read_frame(self, index: int, demosaic: bool = False) -> dict[str, np.ndarray | None]:
        """Frame ``index`` of every camera (random access; seeks in videos)."""
        if not 0 <= index < self.n_frames:
            raise IndexError(f"frame {index} out of range 0..{self.n_frames - 1}")
        return next(self.frames(start=index, stop=index + 1, demosaic=demosaic))[1]


def load_scene(path) -> Scene:
    """Open a scene folder; raises :class:`SceneError` naming what is missing.

    ``scene.json`` is optional (see the module docstring): without it, or
    without its ``fps`` or ``cameras``, they are taken from the videos (or
    image folders) and the calibration.
    """
    from ..cameras import load_calibration

    path = Path(path)
    if not path.is_dir():
        raise SceneError(f"scene folder not found: {path}")
    mp = path / "scene.json"
    meta = _read_meta(mp) if mp.is_file() else {}
    cp = path / "calibration.toml"
    if not cp.is_file():
        cp = _trial_calibration(path, cp)
    rig = load_calibration(cp)
    if "cameras" not in meta or "fps" not in meta:
        meta = {**_derive_meta(path, rig, meta, cp), **meta}
    missing = [n for n in meta["cameras"] if n not in rig]
    if missing:
        raise SceneError(f"{mp}: field 'cameras': no calibration for camera(s) {missing} in {cp}")
    return Scene(path, meta, rig.select(meta["cameras"]) if hasattr(rig, "select") else rig, cp)


def _trial_calibration(path: Path, scene_calib: Path) -> Path:
    """The calibration of a Pose2Sim trial folder (:mod:`ambicap.io.pose2sim`); SceneError when there is none."""
    from .pose2sim import find_trial_calibration, session_trials, trial_summary

    found = find_trial_calibration(path)
    if found is None:
        raise SceneError(
            f"missing file: {scene_calib} (nor is {path} a Pose2Sim trial: no calibration/Calib*.toml in it"
            + (" or its parents)" if (path / "Config.toml").is_file() else ")")
        )
    if not (path / "videos").is_dir() and not (path / "images").is_dir():
        trials = session_trials(path)
        if trials:
            raise SceneError(
                f"{path} is a Pose2Sim session of {len(trials)} trial(s) ({trial_summary(trials)}): "
                "give one trial folder, or all of them to ambicap batch"
            )
        raise SceneError(f"missing folder: {path / 'videos'} (the videos of the Pose2Sim trial {path})")
    log.debug("%s: Pose2Sim trial, calibration %s", path, found)
    return found


def _read_meta(mp: Path) -> dict:
    """``scene.json``, its types checked: one line naming the file and the field otherwise."""
    try:
        meta = json.loads(mp.read_text(encoding="utf-8"))
    except UnicodeDecodeError as e:
        raise SceneError(f"{mp}: not UTF-8 text (byte 0x{e.object[e.start]:02x} at offset {e.start})") from None
    except json.JSONDecodeError as e:
        raise SceneError(f"{mp}: invalid JSON ({e})") from None
    if not isinstance(meta, dict):
        raise SceneError(f"{mp}: expected a JSON object, got {type(meta).__name__}")

    def bad(key: str, what: str):
        value = repr(meta[key])
        value = value if len(value) <= 60 else value[:57] + "..."
        return SceneError(f"{mp}: field {key!r} must be {what}, not {value}")

    if "fps" in meta:
        fps = meta["fps"]
        if not (_is_number(fps) and math.isfinite(fps) and fps > 0):
            raise bad("fps", "a positive number (frames per second)")
    if "cameras" in meta:
        cams = meta["cameras"]
        if not isinstance(cams, list) or not cams or not all(isinstance(c, str) and c for c in cams):
            raise bad("cameras", "a non-empty list of camera names")
        if len(set(cams)) != len(cams):
            raise SceneError(f"{mp}: field 'cameras' names a camera twice: {cams}")
    if meta.get("format", "video") not in ("video", "images"):
        raise bad("format", "'video' or 'images'")
    for key in ("videos", "image_folders"):
        if key in meta:
            files = meta[key]
            if not isinstance(files, dict) or not all(isinstance(v, str) and v for v in files.values()):
                raise bad(key, "a map of camera names to file names")
            _check_distinct_files(mp, key, files)
    for key in ("n_frames", "frames_written"):
        n = meta.get(key)
        if n is not None and not (isinstance(n, int) and not isinstance(n, bool) and n >= 0):
            raise bad(key, "a number of frames (an integer >= 0) or null")
    dropped = meta.get("dropped")
    if dropped is not None and not (
        isinstance(dropped, dict)
        and all(
            isinstance(v, list) and all(isinstance(i, int) and not isinstance(i, bool) for i in v)
            for v in dropped.values()
        )
    ):
        raise bad("dropped", "a map of camera names to lists of frame numbers")
    bayer = meta.get("bayer")
    if bayer is not None and not (isinstance(bayer, str) and _is_bayer_pattern(bayer)):
        raise bad("bayer", "null or a Bayer pattern (BG, GB, RG, GR or RGGB, GRBG, BGGR, GBRG)")
    if "video_ext" in meta and not isinstance(meta["video_ext"], str):
        raise bad("video_ext", "a file extension such as '.mp4'")
    if "complete" in meta and not isinstance(meta["complete"], bool):
        raise bad("complete", "true or false")
    return meta


def _imread(p: Path, flags: int) -> np.ndarray | None:
    """``cv2.imread``, None for a file it cannot decode (some broken files raise instead of returning None)."""
    try:
        img = cv2.imread(str(p), flags)
    except cv2.error:
        return None
    return img if img is not None and img.size else None


def _is_bayer_pattern(name: str) -> bool:
    try:
        pattern_name(name)
    except ValueError:
        return False
    return True


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _check_distinct_files(where, key: str, files: Mapping[str, str]) -> None:
    """One file given for two cameras is a mistake (the same view twice), not a rig: say which."""
    seen: dict[str, str] = {}
    for cam, name in files.items():
        if name in seen:
            raise SceneError(f"{where}: field {key!r} gives the same file {name!r} for cameras {seen[name]} and {cam}")
        seen[name] = cam


def _derive_meta(path: Path, rig, meta: dict, calib_path: Path) -> dict:
    """Cameras, frame rate and length of a scene folder from its files (no ``scene.json``, or one without them)."""
    videos_dir, images_dir = path / "videos", path / "images"
    fmt = meta.get("format") or ("video" if videos_dir.is_dir() or not images_dir.is_dir() else "images")
    if fmt == "video":
        if not videos_dir.is_dir():
            raise SceneError(f"missing folder: {videos_dir} (and no scene.json describing the scene)")
        files = sorted(p for p in videos_dir.iterdir() if p.is_file() and p.suffix.lower() in VIDEO_EXTENSIONS)
    else:
        files = sorted(p for p in images_dir.iterdir() if p.is_dir()) if images_dir.is_dir() else []
    where = videos_dir if fmt == "video" else images_dir
    if not files:
        raise SceneError(f"{where}: no {'video files' if fmt == 'video' else 'image folders'} of the cameras")
    wanted = list(meta["cameras"]) if "cameras" in meta else list(rig.names)
    pairs = _matching_files(wanted, files)
    if not pairs:
        raise SceneError(f"{where}: no file matches a camera of {calib_path} (cameras {wanted})")
    by_camera = {cam: files[j] for cam, j in pairs}
    cameras = [c for c in wanted if c in by_camera]
    derived: dict = {"cameras": cameras, "format": fmt, "bayer": None, "dropped": {}, "complete": True}
    if fmt == "video":
        derived["videos"] = {c: by_camera[c].name for c in cameras}
        rates, lengths = _video_rates_and_lengths([by_camera[c] for c in cameras])
        if rates and len({round(r, 3) for r in rates}) > 1:
            log.warning("%s: videos of different frame rates %s: using %g Hz", videos_dir, rates, rates[0])
        fps = rates[0] if rates else None
        n = min(lengths) if lengths else 0
    else:
        derived["image_folders"] = {c: by_camera[c].name for c in cameras}
        fps = None
        n = max((_image_count(by_camera[c]) for c in cameras), default=0)
    if fps is None and "fps" not in meta:
        log.warning("%s: no frame rate known (no scene.json): assuming %g Hz", path, _DEFAULT_FPS)
        fps = _DEFAULT_FPS
    derived["fps"] = fps
    derived["n_frames"] = derived["frames_written"] = n
    return derived


def _matching_files(cameras: Sequence[str], files: Sequence[Path]) -> list[tuple[str, int]]:
    """``(camera, file index)`` of the files named as exactly one camera (exact stem, else normalised name).

    Files that match no camera (a stray clip) are left out rather than
    guessed at: without ``scene.json`` nothing says which camera they are.
    """
    keys: dict[str, list[str]] = {}
    for c in cameras:
        keys.setdefault(normalise_name(c), []).append(c)
    pairs: list[tuple[str, int]] = []
    used: set[str] = set()
    for j, p in enumerate(files):
        hits = [c for c in cameras if c == p.stem] or keys.get(normalise_name(p.name), [])
        if len(hits) == 1 and hits[0] not in used:
            pairs.append((hits[0], j))
            used.add(hits[0])
    return pairs


def _video_rates_and_lengths(paths: Sequence[Path]) -> tuple[list[float], list[int]]:
    rates, lengths = [], []
    for p in paths:
        cap = cv2.VideoCapture(str(p))
        if not cap.isOpened():
            raise SceneError(f"OpenCV cannot open video: {p}")
        fps = float(cap.get(cv2.CAP_PROP_FPS))
        n = int(round(cap.get(cv2.CAP_PROP_FRAME_COUNT)))
        cap.release()
        if fps > 0:
            rates.append(fps)
        if n > 0:
            lengths.append(n)
    return rates, lengths


def _image_count(folder: Path) -> int:
    """Frames of an image folder of ``000000.png``-style files: the highest number + 1."""
    nums = [int(p.stem) for p in folder.iterdir() if p.suffix.lower() in IMAGE_EXTENSIONS and p.stem.isdigit()]
    return max(nums) + 1 if nums else 0

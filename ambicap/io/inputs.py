"""Multi-camera input for the tracker: calibration + one frame source per camera, synchronised.

What it implements
------------------
:func:`open_inputs` opens a scene folder (:mod:`ambicap.io.scene`) or a
calibration file plus video files / image-sequence folders / live camera
indices, matches the calibration's cameras to the sources, reconciles image
sizes with the calibration and yields synchronised frames::

    inp = open_inputs(calib="Calib.toml", videos=["cam01.mp4", "cam02.mp4"])
    for index, time_s, images in inp:      # images: {camera: ndarray or None}
        ...
    inp.close()

Sources
-------
* a video file (anything OpenCV's ``cv2.VideoCapture`` decodes); frames are
  BGR uint8;
* a folder of images (``.png``, ``.jpg``, ``.jpeg``, ``.bmp``, ``.tif``,
  ``.tiff``), in natural sort order. When every file name ends with a number
  (``000123.png``) the number is the frame index, so a missing file is a
  missing frame (``None``), as in a scene folder;
* a live camera: an integer string such as ``"0"`` (``cv2.VideoCapture(0)``);
  its time stamps are wall-clock seconds since the first frame and
  ``n_frames`` is None;
* a scene folder (``scene=``): its ``calibration.toml`` and its
  ``videos/<camera>.<ext>`` or ``images/<camera>/`` (raw single-channel frames
  for a Bayer scene, see ``bayer``).

Calibration files are read by :func:`ambicap.cameras.load_calibration`
(Pose2Sim / anipose TOML, Qualisys ``.qca.txt``, EasyMocap ``intri.yml`` +
``extri.yml``).

Camera <-> source matching
--------------------------
Names are compared after normalisation: lower case, alphanumerics only,
``camera`` shortened to ``cam``, leading zeros of digit runs dropped, so
``cam01.mp4``, ``cam_01``, ``Cam1`` and ``camera01`` are one camera. When
every source matches a distinct calibration camera the match is by name
(fewer sources than calibration cameras select that subset). Otherwise, with
as many sources as cameras, the unmatched ones are paired in order, with a
warning. ``cameras=`` selects (and orders) a subset of the calibration's
cameras first. A mismatch that cannot be resolved is an :class:`InputError`
naming both lists. The mapping is logged (logger ``"ambicap"``, INFO).

Image size policy
-----------------
For each camera whose source size ``(w, h)`` differs from the calibration's
``(W, H)`` a warning is logged once, and:

* if every axis differs by at most 2 % (e.g. 1080 vs 1088 in the shipped real
  sequence: encoder padding or cropping), the image was cropped or padded at
  the right/bottom: the calibration's intrinsics *and size* are kept for
  projection (``rig``), the actual size is reported in ``image_sizes``
  (with ``pad_to_calibration=True`` each frame is padded with black or cropped
  at the right/bottom to the calibration size instead);
* else, if the aspect ratios agree within 1 %, the video was resized: the
  camera is replaced by :meth:`Camera.resized` (intrinsics scaled);
* otherwise it is an :class:`InputError`.

Length and frame rate
---------------------
Sources of different lengths are tracked over their common part (the
shortest), with a warning; different frame rates give a warning and the first
camera's rate is used for every time stamp, ``time_s = index / fps``. Image
folders have no rate of their own: ``fps=`` sets it (default: the videos'
rate, else 30 Hz with a warning).

Bad frames
----------
A frame that cannot be decoded, or is all zero, is ``None`` for that camera,
with a warning (the first one per camera, then one summary per 100 more). A
video whose ``read()`` fails before the common length has stopped delivering:
it gives ``None`` from then on, with one warning, while the other cameras go
on. Iteration ends at the common length, at ``frames``' stop, or when every
source has ended. Per-camera counts are in :attr:`MultiCameraInput.stats`.

Decoding ahead
--------------
File inputs (videos, image folders) are decoded by a reader thread up to two
frames ahead of the consumer (``MultiCameraInput.prefetch``, default True),
so that decoding overlaps the processing of the previous frame; the frames,
their order and the bad-frame handling are those of a plain loop. Live
cameras are read when the consumer asks.

Errors are :class:`InputError` (a ``ValueError``) with a one-line message
naming the file or camera.

References: OpenCV ``cv::VideoCapture`` (videoio) documentation; Pose2Sim
calibration TOML layout (github.com/perfanalytics/pose2sim).
"""

from __future__ import annotations

import logging
import queue
import re
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

__all__ = [
    "InputError",
    "MultiCameraInput",
    "open_inputs",
    "normalise_name",
    "match_cameras",
    "parse_frames",
    "real_sequence_path",
    "IMAGE_EXTENSIONS",
]

log = logging.getLogger("ambicap")

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
_CROP_TOL = 0.02  # per-axis relative size difference treated as cropping/padding
_ASPECT_TOL = 0.01  # aspect-ratio difference treated as a resize
_DEFAULT_FPS = 30.0
_SUMMARY_EVERY = 100  # rate limit of repeated bad-frame warnings (one per this many)
_PREFETCH = 2  # frames decoded ahead by the reader thread of file inputs


class InputError(ValueError):
    """An input (calibration, video, image folder, camera selection) is missing or inconsistent."""


def real_sequence_path() -> Path:
    """Folder of the shipped real sequence (Pose2Sim balancing trial, 4 cameras, 100 frames, 60 fps).

    Holds ``videos/cam01.mp4`` .. ``cam04.mp4``, ``calibration/Calib.toml`` and
    ``calibration/Calib.qca.txt``; see its ``README.md``.
    """
    return Path(__file__).resolve().parent.parent / "data" / "real" / "pose2sim_balancing"


# ------------------------------------------------------------------ helpers
def normalise_name(name: str) -> str:
    """Key used to match a camera name with a file name.

    ``Path(name).stem`` for names with a known media suffix, lower case,
    alphanumerics only, ``camera`` -> ``cam``, leading zeros of digit runs
    dropped: ``"cam01.mp4"``, ``"cam_01"``, ``"Cam1"``, ``"camera01"`` all give
    ``"cam1"``.
    """
    s = str(name)
    p = Path(s)
    if p.suffix.lower() in IMAGE_EXTENSIONS + (".mp4", ".avi", ".mov", ".mkv", ".webm", ".m4v", ".mpg", ".mpeg"):
        s = p.stem
    else:
        s = p.name or s
    s = re.sub(r"[^0-9a-z]", "", s.lower())
    s = s.replace("camera", "cam")
    return re.sub(r"\d+", lambda m: str(int(m.group())), s)


def parse_frames(frames) -> slice:
    """A frame range as a slice: None (all), a slice, ``"A:B"``, ``"A:B:S"``, ``"A:"`` or ``":B"``."""
    if frames is None:
        return slice(0, None, 1)
    if isinstance(frames, slice):
        s = frames
    elif isinstance(frames, str):
        parts = frames.strip().split(":")
        if len(parts) not in (2, 3):
            raise InputError(f"frame range must look like A:B or A:B:S, not {frames!r}")
        try:
            vals = [int(p) if p.strip() else None for p in parts]
        except ValueError:
            raise InputError(f"frame range must look like A:B or A:B:S with integers, not {frames!r}") from None
        s = slice(*vals)
    else:
        raise InputError(f"frames must be a slice or an 'A:B' string, not {frames!r}")
    start = 0 if s.start is None else int(s.start)
    step = 1 if s.step is None else int(s.step)
    if start < 0 or (s.stop is not None and s.stop < 0):
        raise InputError(f"frame range {frames!r}: negative frame numbers are not supported")
    if step <= 0:
        raise InputError(f"frame range {frames!r}: the step must be positive")
    if s.stop is not None and s.stop <= start:
        raise InputError(f"frame range {frames!r} is empty")
    return slice(start, s.stop, step)


def _natural_key(p: Path):
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", p.name)]


def match_cameras(camera_names: Sequence[str], source_names: Sequence[str]) -> tuple[list[tuple[str, int]], str]:
    """Pair calibration cameras with sources by normalised name, else by order.

    Parameters
    ----------
    camera_names : names of the calibration cameras (candidates), in rig order.
    source_names : names (file names, folder names, camera indices) of the sources.

    Returns
    -------
    pairs : [(camera name, source index), ...] in source order.
    how : "name", "partial" (some by name, the rest in order) or "order".

    Raises
    ------
    InputError
        When the sources cannot be matched (more sources than cameras, or fewer
        sources whose names do not all match), naming both lists.
    """
    cams = list(camera_names)
    srcs = list(source_names)
    ckeys = [normalise_name(c) for c in cams]
    skeys = [normalise_name(s) for s in srcs]
    by_key: dict[str, int] = {}
    for i, k in enumerate(ckeys):
        by_key[k] = -1 if k in by_key else i  # -1: ambiguous key
    matched: dict[int, int] = {}  # source index -> camera index
    used: set[int] = set()
    for j, (s, k) in enumerate(zip(srcs, skeys)):
        i = cams.index(s) if s in cams else by_key.get(k, -1)
        if i >= 0 and i not in used and skeys.count(k) == 1:
            matched[j] = i
            used.add(i)
    if len(matched) == len(srcs):
        return [(cams[matched[j]], j) for j in range(len(srcs))], "name"
    if len(srcs) == len(cams):
        rest = iter(i for i in range(len(cams)) if i not in used)
        pairs = [(cams[matched[j]] if j in matched else cams[next(rest)], j) for j in range(len(srcs))]
        return pairs, ("partial" if matched else "order")
    raise InputError(
        f"cannot match {len(srcs)} input(s) {srcs} to the {len(cams)} calibration camera(s) {cams}: "
        f"name the cameras with --cameras (in the order of the inputs) or rename the files"
    )


# ------------------------------------------------------------------ sources
class _Source:
    """One camera's frames. ``read(index)`` is called with increasing indices."""

    kind = "?"
    path: str = ""
    n_frames: int | None = None
    fps: float | None = None
    size: tuple[int, int] = (0, 0)

    def read(self, index: int) -> tuple[np.ndarray | None, str]:
        """``(image, status)`` with status "ok", "corrupt", "missing" or "ended"."""
        raise NotImplementedError

    def close(self) -> None:
        pass

    def describe(self) -> dict:
        return {
            "kind": self.kind,
            "path": self.path,
            "n_frames": self.n_frames,
            "fps": self.fps,
            "size": list(self.size),
        }


class _VideoSource(_Source):
    kind = "video"

    def __init__(self, path: Path | int, live: bool = False):
        self.live = live
        self.kind = "live" if live else "video"
        self.path = str(path)
        self.cap = cv2.VideoCapture(int(path) if live else str(path))
        if not self.cap.isOpened():
            what = "camera" if live else "video"
            raise InputError(
                f"OpenCV cannot open {what} {self.path}" + ("" if live else " (unreadable or not a video)")
            )
        self.fps = float(self.cap.get(cv2.CAP_PROP_FPS)) or None
        n = int(round(self.cap.get(cv2.CAP_PROP_FRAME_COUNT)))
        self.n_frames = None if live else (n if n > 0 else None)
        w, h = int(self.cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(self.cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        self._pending: np.ndarray | None = None
        if w <= 0 or h <= 0 or (not live and self.n_frames is None):
            ok, img = self.cap.read()
            if not ok or img is None:
                raise InputError(f"video {self.path} has no decodable frame")
            h, w = img.shape[:2]
            self._pending = img
        self.size = (w, h)
        self._pos = 0  # index of the next frame the capture returns
        self._ended = False

    def read(self, index: int):
        if self._ended:
            return None, "ended"
        while self._pos < index:  # frames skipped by a step or a start: grab without decoding
            if self._pending is not None:
                self._pending = None
            elif not self.cap.grab():
                self._ended = True
                return None, "ended"
            self._pos += 1
        if self._pending is not None:
            ok, img = True, self._pending
            self._pending = None
        else:
            ok, img = self.cap.read()
        if not ok:
            self._ended = True
            return None, "ended"
        self._pos += 1
        return (img, "ok") if img is not None and img.size else (None, "corrupt")

    def close(self):
        self.cap.release()


class _ImageFolderSource(_Source):
    kind = "images"

    def __init__(self, folder: Path, start_number: int | None = None, n_frames: int | None = None):
        self.path = str(folder)
        files = sorted(
            (p for p in folder.iterdir() if p.suffix.lower() in IMAGE_EXTENSIONS and p.is_file()), key=_natural_key
        )
        if not files:
            raise InputError(f"image folder {folder} holds no {'/'.join(e[1:] for e in IMAGE_EXTENSIONS[:3])} files")
        nums = [re.search(r"(\d+)$", p.stem) for p in files]
        self.files: dict[int, Path]
        if all(nums) and len({int(m.group(1)) for m in nums}) == len(files):
            values = [int(m.group(1)) for m in nums]
            first = min(values) if start_number is None else int(start_number)
            self.files = {v - first: p for v, p in zip(values, files) if v >= first}
        else:
            self.files = dict(enumerate(files))
        self.n_frames = n_frames if n_frames is not None else (max(self.files) + 1 if self.files else 0)
        self.fps = None
        self.size = (0, 0)
        for k in sorted(self.files):
            img = _imread(self.files[k])
            if img is not None:
                self.size = (img.shape[1], img.shape[0])
                break
        if self.size == (0, 0):
            raise InputError(f"image folder {folder}: no image can be decoded")

    def read(self, index: int):
        if self.n_frames is not None and index >= self.n_frames:
            return None, "ended"
        p = self.files.get(index)
        if p is None:
            return None, "missing"
        img = _imread(p)
        return (img, "ok") if img is not None else (None, "corrupt")


def _imread(path: Path) -> np.ndarray | None:
    try:
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    except cv2.error:
        return None
    if img is None or img.size == 0:
        return None
    if img.dtype == np.uint16:
        img = (img >> 8).astype(np.uint8)
    if img.ndim == 3 and img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    return img


def _open_source(spec, *, what: str = "input") -> _Source:
    if isinstance(spec, int) or (isinstance(spec, str) and spec.strip().isdigit()):
        return _VideoSource(int(spec), live=True)
    p = Path(spec)
    if not p.exists():
        raise InputError(f"{what} not found: {p}")
    if p.is_dir():
        return _ImageFolderSource(p)
    if p.stat().st_size == 0:
        raise InputError(f"video {p} is empty (0 bytes)")
    return _VideoSource(p)


# ------------------------------------------------------------------ the input
@dataclass
class _CamState:
    corrupt: int = 0
    missing: int = 0
    black: int = 0
    ended_at: int | None = None
    delivered: int = 0
    _reported: dict = field(default_factory=dict)


class MultiCameraInput:
    """Synchronised frames of several calibrated cameras (see the module docstring).

    Iterate with ``for index, time_s, images in inp``: ``index`` is the frame
    number in the sources (int), ``time_s`` its time (s), ``images`` a dict
    ``{camera: (H, W, 3) uint8 BGR, (H, W) uint8 raw mosaic for Bayer, or None}``
    in :attr:`camera_names` order.

    Attributes
    ----------
    rig : CameraRig after the size policy (the cameras used for projection).
    camera_names : list of str, rig order.
    fps : frame rate used for the time stamps (Hz).
    n_frames : frames the iteration yields at most (common part, frame range
        applied), or None for live cameras.
    image_sizes : {camera: (width, height)} actual image size of each source.
    size_policy : {camera: "same" | "cropped" | "resized"}.
    mapping : {camera: source description (path or camera index)}.
    bayer : None or the OpenCV Bayer pattern of raw frames (scene folders).
    backgrounds : {camera: image} empty frames (possibly empty dict).
    calibration : path of the calibration file (str).
    sources : JSON-ready description for run.json.
    stats : per-camera counts of bad frames (filled as the run goes).
    """

    def __init__(
        self,
        rig,
        sources: dict[str, _Source],
        fps: float,
        frame_range: slice,
        calibration: str,
        mapping_how: str,
        size_policy: dict,
        image_sizes: dict,
        bayer=None,
        backgrounds=None,
        live: bool = False,
        pad_to_calibration: bool = False,
        scene: str | None = None,
        calib_sizes: dict | None = None,
    ):
        self.rig = rig
        self.camera_names = list(rig.names)
        self._sources = sources
        self.fps = float(fps)
        self.calibration = str(calibration)
        self.size_policy = size_policy
        self.image_sizes = image_sizes
        self.bayer = bayer
        self.backgrounds = backgrounds or {}
        self.live = live
        self.pad_to_calibration = pad_to_calibration
        self.mapping = {n: sources[n].path for n in self.camera_names}
        self.mapping_how = mapping_how
        self._scene = scene
        self._calib_sizes = calib_sizes or {n: tuple(c.size) for n, c in zip(self.camera_names, rig)}
        lengths = [s.n_frames for s in sources.values() if s.n_frames is not None]
        self.common_length = None if live or not lengths else min(lengths)
        self.start = frame_range.start
        self.step = frame_range.step
        stop = frame_range.stop
        if self.common_length is not None:
            if self.start >= self.common_length:
                raise InputError(f"frame range starts at {self.start} but the inputs have {self.common_length} frames")
            stop = self.common_length if stop is None else min(stop, self.common_length)
        self.stop = stop
        self.n_frames = None if stop is None else len(range(self.start, stop, self.step))
        self.stats = {n: _CamState() for n in self.camera_names}
        self._closed = False
        self._t0: float | None = None
        # File inputs are decoded by a reader thread a few frames ahead
        # (decoding then overlaps the processing; same frames, same order).
        self.prefetch = True
        self._reader_thread = None

    # -------------------------------------------------------------- describe
    @property
    def sources(self) -> dict:
        """JSON-ready description of the inputs (for run.json)."""
        cams = {}
        for n in self.camera_names:
            d = self._sources[n].describe()
            d.update(
                calibration_size=list(self._calib_sizes[n]),
                image_size=list(self.image_sizes[n]),
                size_policy=self.size_policy[n],
            )
            cams[n] = d
        return {
            "scene": self._scene,
            "calibration": self.calibration,
            "cameras": cams,
            "matched_by": self.mapping_how,
            "fps": self.fps,
            "frames": {
                "start": self.start,
                "stop": self.stop,
                "step": self.step,
                "n_frames": self.n_frames,
                "common_length": self.common_length,
            },
            "bayer": self.bayer,
        }

    def summary(self) -> dict:
        """Per-camera bad-frame counts so far, for run.json."""
        return {
            n: {
                "delivered": s.delivered,
                "corrupt": s.corrupt,
                "missing": s.missing,
                "black": s.black,
                "ended_at": s.ended_at,
            }
            for n, s in self.stats.items()
        }

    def __repr__(self) -> str:
        return f"MultiCameraInput(cameras={self.camera_names}, fps={self.fps:g}, n_frames={self.n_frames})"

    def __len__(self) -> int:
        if self.n_frames is None:
            raise TypeError("a live input has no length")
        return self.n_frames

    # ------------------------------------------------------------- iteration
    def _warn_bad(self, cam: str, kind: str, index: int, count: int, what: str) -> None:
        if count == 1:
            log.warning(
                "camera %s: %s at frame %d (%s); using None for it (further ones summarised)",
                cam,
                what,
                index,
                self.mapping[cam],
            )
        elif count % _SUMMARY_EVERY == 0:
            log.warning("camera %s: %d frames so far %s (last at frame %d)", cam, count, what, index)

    def _fit(self, cam: str, img: np.ndarray) -> np.ndarray:
        W, H = self.rig[cam].size
        h, w = img.shape[:2]
        if (w, h) == (W, H):
            return img
        out = np.zeros((H, W) + img.shape[2:], img.dtype)
        out[: min(h, H), : min(w, W)] = img[:H, :W]
        return out

    def _read_one(self, cam: str, index: int):
        img, status = self._sources[cam].read(index)
        if status == "ok" and img is not None and not img.any():
            status = "black"
        return img, status

    def _reader(self, out: queue.Queue, stop: threading.Event) -> None:
        """Reader thread of a file input: decodes the frames of the range in order, ahead of the consumer.

        Puts ``(index, {camera: (img, status)})`` and a final ``None``; a
        camera that ended is not read again (its later frames are ``ended``).
        """
        ended: set[str] = set()
        frame = None
        try:
            for index in range(self.start, self.stop, self.step):
                frame = {}
                for cam in self.camera_names:
                    if cam in ended:
                        frame[cam] = (None, "ended")
                        continue
                    frame[cam] = self._read_one(cam, index)
                    if frame[cam][1] == "ended":
                        ended.add(cam)
                while not stop.is_set():
                    try:
                        out.put((index, frame), timeout=0.1)
                        break
                    except queue.Full:
                        continue
                if stop.is_set() or len(ended) == len(self.camera_names):
                    break
        except BaseException as exc:  # handed to the consumer, raised there
            frame = exc
        finally:
            while not stop.is_set():
                try:
                    out.put(frame if isinstance(frame, BaseException) else None, timeout=0.1)
                    break
                except queue.Full:
                    continue

    def _frames(self):
        """``(index, {camera: (img, status)})`` of the frame range; decoded by a reader thread for file inputs."""
        if self.live or self.stop is None or not self.prefetch:
            index = self.start
            while self.stop is None or index < self.stop:
                yield index, None
                index += self.step
            return
        q: queue.Queue = queue.Queue(maxsize=_PREFETCH)
        stop = threading.Event()
        th = threading.Thread(target=self._reader, args=(q, stop), name="ambicap-reader", daemon=True)
        self._reader_thread = (th, stop)
        th.start()
        try:
            while True:
                item = q.get()
                if item is None:
                    return
                if isinstance(item, BaseException):
                    raise item
                yield item
        finally:
            self._stop_reader()

    def _stop_reader(self) -> None:
        if self._reader_thread is not None:
            th, stop = self._reader_thread
            stop.set()
            th.join()
            self._reader_thread = None

    def __iter__(self) -> Iterator[tuple[int, float, dict[str, np.ndarray | None]]]:
        if self._closed:
            raise InputError("input already closed")
        for index, frame in self._frames():
            images: dict[str, np.ndarray | None] = {}
            n_ended = 0
            for cam in self.camera_names:
                st = self.stats[cam]
                if st.ended_at is not None:
                    images[cam] = None
                    n_ended += 1
                    continue
                img, status = frame[cam] if frame is not None else self._read_one(cam, index)
                if status == "ok":
                    if self.bayer and img.ndim == 3:
                        img = np.ascontiguousarray(img[..., 0])  # a raw mosaic stored in a colour video
                    if self.pad_to_calibration:
                        img = self._fit(cam, img)
                    st.delivered += 1
                    images[cam] = img
                    continue
                images[cam] = None
                if status == "ended":
                    st.ended_at = index
                    n_ended += 1
                    if self.common_length is not None and index < self.common_length:
                        log.warning(
                            "camera %s stopped delivering at frame %d of %d (%s); None from then on",
                            cam,
                            index,
                            self.common_length,
                            self.mapping[cam],
                        )
                    elif self.live:
                        log.warning("camera %s stopped delivering at frame %d; None from then on", cam, index)
                elif status == "corrupt":
                    st.corrupt += 1
                    self._warn_bad(cam, status, index, st.corrupt, "undecodable or corrupt frame")
                elif status == "missing":
                    st.missing += 1
                    self._warn_bad(cam, status, index, st.missing, "missing frame file")
                elif status == "black":
                    st.black += 1
                    self._warn_bad(cam, status, index, st.black, "empty (all-zero) frame")
            if n_ended == len(self.camera_names):
                if self.common_length is not None and index < self.common_length:
                    log.warning(
                        "every camera stopped delivering at frame %d (expected %d frames); stopping",
                        index,
                        self.common_length,
                    )
                break
            if self.live:
                now = time.monotonic()
                self._t0 = now if self._t0 is None else self._t0
                t = now - self._t0
            else:
                t = index / self.fps
            yield index, t, images

    def close(self) -> None:
        """Release the video captures (idempotent)."""
        self._stop_reader()
        for s in self._sources.values():
            s.close()
        self._closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


# ------------------------------------------------------------------ size policy
def _size_policy(cam, size: tuple[int, int], where: str):
    """``(camera for projection, policy)`` for a source of ``size`` (see the module docstring)."""
    W, H = cam.size
    w, h = size
    if (w, h) == (W, H):
        return cam, "same"
    dx, dy = abs(w - W) / W, abs(h - H) / H
    if dx <= _CROP_TOL and dy <= _CROP_TOL:
        log.warning(
            "camera %s: image is %dx%d but the calibration says %dx%d (%s); a few pixels of "
            "padding/cropping: keeping the calibration's intrinsics and principal point",
            cam.name,
            w,
            h,
            W,
            H,
            where,
        )
        return cam, "cropped"
    if abs((w / h) / (W / H) - 1.0) <= _ASPECT_TOL:
        log.warning(
            "camera %s: image is %dx%d but the calibration says %dx%d (%s); same aspect ratio: "
            "the video was resized, scaling the intrinsics by %.4g",
            cam.name,
            w,
            h,
            W,
            H,
            where,
            w / W,
        )
        return cam.resized((w, h)), "resized"
    raise InputError(
        f"camera {cam.name}: image size {w}x{h} ({where}) does not fit the calibration's {W}x{H} "
        f"(neither a resize nor a few pixels of cropping): wrong calibration or wrong video?"
    )


def _load_calibration(calib):
    from ..cameras import load_calibration

    try:
        return load_calibration(calib)
    except (ValueError, OSError) as e:  # CalibrationError is a ValueError
        raise InputError(str(e).splitlines()[0] if str(e) else f"cannot read calibration {calib}") from None


def _load_backgrounds(background, names: Sequence[str]) -> dict[str, np.ndarray]:
    if background is None:
        return {}
    if isinstance(background, Mapping):
        items = {n: Path(p) for n, p in background.items()}
    else:
        folder = Path(background)
        if not folder.is_dir():
            raise InputError(f"background folder not found: {folder}")
        files = [p for p in folder.iterdir() if p.suffix.lower() in IMAGE_EXTENSIONS]
        keys = {normalise_name(p.name): p for p in files}
        items = {}
        for n in names:
            p = next((f for f in files if f.stem == n), None) or keys.get(normalise_name(n))
            if p is None:
                log.warning("no background image for camera %s in %s", n, folder)
            else:
                items[n] = p
    out = {}
    for n, p in items.items():
        img = _imread(p)
        if img is None:
            raise InputError(f"background image {p} (camera {n}) is missing or unreadable")
        out[n] = img
    return out


# ------------------------------------------------------------------ entry point
def open_inputs(
    scene=None,
    calib=None,
    videos=None,
    cameras=None,
    frames=None,
    background=None,
    fps: float | None = None,
    pad_to_calibration: bool = False,
) -> MultiCameraInput:
    """Open the tracker's inputs.

    Parameters
    ----------
    scene : scene folder (``ambicap.io.scene`` layout); exclusive with ``calib``/``videos``.
    calib : calibration file (any format of :func:`ambicap.cameras.load_calibration`).
    videos : sequence of sources, one per camera: video files, image folders,
        or live camera indices (``"0"``).
    cameras : calibration camera names to use (a list or a comma-separated
        string), in the order of ``videos`` when names do not match.
    frames : None, a slice or an ``"A:B"`` / ``"A:B:S"`` string (frame numbers of the sources).
    background : a folder of ``<camera>.png`` empty frames, or ``{camera: path}``;
        for a scene its ``background/`` folder is used when present.
    fps : frame rate for sources without one (image folders); overrides it
        for videos when given (Hz).
    pad_to_calibration : pad/crop frames of "cropped" cameras to the calibration size.

    Returns
    -------
    MultiCameraInput

    Raises
    ------
    InputError
        Missing/unreadable file, unknown camera, unmatched sources, impossible size.
    """
    frame_range = parse_frames(frames)
    if isinstance(cameras, str):
        cameras = [c.strip() for c in cameras.split(",") if c.strip()]
    bayer = None
    scene_path = None
    if scene is not None:
        from .scene import SceneError, load_scene

        if calib is not None or videos:
            raise InputError("give either a scene folder or --calib with --videos, not both")
        try:
            sc = load_scene(scene)
        except SceneError as e:
            raise InputError(str(e)) from None
        scene_path = str(sc.path)
        calib_path = sc.path / "calibration.toml"
        full_rig = sc.rig
        bayer = sc.bayer
        fps = sc.fps if fps is None else fps
        names = _select(full_rig.names, cameras, calib_path) if cameras else list(sc.camera_names)
        src: dict[str, _Source] = {}
        try:
            for n in names:
                if sc.meta.get("format", "video") == "video":
                    p = sc.path / "videos" / f"{n}{sc.meta.get('video_ext', '.mp4')}"
                    src[n] = _open_source(p, what=f"video of camera {n}")
                else:
                    p = sc.path / "images" / n
                    if not p.is_dir():
                        raise InputError(f"image folder of camera {n} not found: {p}")
                    src[n] = _ImageFolderSource(p, start_number=0, n_frames=sc.n_frames)
        except InputError:
            for s in src.values():
                s.close()
            raise
        how = "scene"
        if background is None and (sc.path / "background").is_dir():
            background = sc.path / "background"
        rig = full_rig.select(names)
    else:
        if calib is None:
            raise InputError("no calibration: give a scene folder or --calib FILE")
        if not videos:
            raise InputError("no inputs: give --videos (video files, image folders or camera indices)")
        calib_path = Path(calib)
        full_rig = _load_calibration(calib_path)
        videos = [videos] if isinstance(videos, (str, Path, int)) else list(videos)
        candidates = _select(full_rig.names, cameras, calib_path) if cameras else list(full_rig.names)
        src_names = [str(v) for v in videos]
        if cameras and len(candidates) == len(videos):
            pairs, how = match_cameras(candidates, src_names)
        elif cameras and len(videos) > len(candidates):
            pairs, how = _pick_sources(candidates, src_names)
        else:
            pairs, how = match_cameras(candidates, src_names)
        src = {}
        try:
            for cam, j in pairs:
                src[cam] = _open_source(videos[j], what=f"input of camera {cam}")
        except InputError:
            for s in src.values():
                s.close()
            raise
        names = [c for c, _ in pairs]
        if cameras:  # keep the order the user asked for
            names = [c for c in candidates if c in src]
        if how in ("order", "partial"):
            log.warning(
                "input names %s do not all match the calibration cameras %s: matched %s",
                [Path(v).name for v in src_names],
                list(candidates),
                "by order" if how == "order" else "partly by name, the rest by order",
            )
        rig = full_rig.select(names)
    for n in names:
        log.info("camera %s <- %s", n, src[n].path)

    # sizes
    cams, policy, sizes, calib_sizes = [], {}, {}, {}
    try:
        for c in rig:
            size = src[c.name].size
            cam, pol = _size_policy(c, size, src[c.name].path)
            cams.append(cam)
            policy[c.name], sizes[c.name], calib_sizes[c.name] = pol, tuple(size), tuple(c.size)
    except InputError:
        for s in src.values():
            s.close()
        raise
    from ..cameras import CameraRig

    rig = CameraRig(cams)

    # lengths and rates
    lengths = {n: src[n].n_frames for n in names if src[n].n_frames is not None}
    if len(set(lengths.values())) > 1:
        log.warning(
            "inputs have different lengths %s: tracking the common part (%d frames)", lengths, min(lengths.values())
        )
    rates = {n: src[n].fps for n in names if src[n].fps}
    if fps is None:
        if rates:
            fps = rates[names[0]] if names[0] in rates else next(iter(rates.values()))
            if len({round(r, 3) for r in rates.values()}) > 1:
                log.warning(
                    "inputs have different frame rates %s: using %g Hz (camera %s) for the time stamps",
                    rates,
                    fps,
                    names[0] if names[0] in rates else next(iter(rates)),
                )
        else:
            fps = _DEFAULT_FPS
            log.warning("no frame rate known for the inputs (image folders): assuming %g Hz (set fps)", fps)
    if not fps > 0:
        raise InputError(f"frame rate must be positive, not {fps}")
    live = any(isinstance(s, _VideoSource) and s.live for s in src.values())
    try:
        backgrounds = _load_backgrounds(background, names)
    except InputError:
        for s in src.values():
            s.close()
        raise
    inp = MultiCameraInput(
        rig,
        src,
        fps,
        frame_range,
        str(calib_path),
        how,
        policy,
        sizes,
        bayer=bayer,
        backgrounds=backgrounds,
        live=live,
        pad_to_calibration=pad_to_calibration,
        scene=scene_path,
        calib_sizes=calib_sizes,
    )
    return inp


def _select(all_names: Sequence[str], wanted: Sequence[str], calib_path) -> list[str]:
    """Resolve ``--cameras`` names against the calibration (exact, then normalised)."""
    all_names = list(all_names)
    keys = {}
    for n in all_names:
        keys.setdefault(normalise_name(n), []).append(n)
    out = []
    for w in wanted:
        if w in all_names:
            out.append(w)
            continue
        hits = keys.get(normalise_name(w), [])
        if len(hits) != 1:
            raise InputError(f"camera {w!r} is not in the calibration {calib_path} (cameras: {all_names})")
        out.append(hits[0])
    if len(set(out)) != len(out):
        raise InputError(f"--cameras names a camera twice: {list(wanted)}")
    return out


def _pick_sources(cams: Sequence[str], srcs: Sequence[str]) -> tuple[list[tuple[str, int]], str]:
    """More sources than selected cameras: the sources must be found by name."""
    keys = [normalise_name(s) for s in srcs]
    pairs = []
    for c in cams:
        k = normalise_name(c)
        hits = [j for j, s in enumerate(keys) if s == k]
        if len(hits) != 1:
            raise InputError(
                f"cannot tell which of the inputs {list(srcs)} is camera {c} "
                f"(--cameras {list(cams)}): give one input per selected camera"
            )
        pairs.append((c, hits[0]))
    log.info("using %d of the %d inputs (by name): %s", len(pairs), len(srcs), [srcs[j] for _, j in pairs])
    return pairs, "name"

"""Multi-camera input of the tracker: calibration + one frame source per camera, synchronised.

What it implements
------------------
:func:`open_inputs` opens a scene folder (:mod:`ambicap.io.scene`) or a
calibration file plus video files / image-sequence folders / live camera
indices (:mod:`ambicap.io.sources`), matches the calibration's cameras to
the sources (:mod:`ambicap.io.naming`), reconciles image sizes with the
calibration and yields synchronised frames::

    inp = open_inputs(calib="Calib.toml", videos=["cam01.mp4", "cam02.mp4"])
    for index, time_s, images in inp:      # images: {camera: ndarray or None}
        ...
    inp.close()

A scene folder gives its ``calibration.toml`` and its
``videos/<camera>.<ext>`` or ``images/<camera>/`` (raw single-channel frames
for a Bayer scene, see ``bayer``). Calibration files are read by
:func:`ambicap.cameras.load_calibration` (Pose2Sim / anipose TOML, Qualisys
``.qca.txt``, EasyMocap ``intri.yml`` + ``extri.yml``). The camera <-> source
mapping is logged (logger ``"ambicap"``, INFO).

Image sizes
-----------
A source whose size differs from the calibration's is handled by
:mod:`ambicap.io.size_policy` (kept as a few pixels of cropping/padding,
taken as a resize, or an :class:`InputError`). A background image must have
the size of its camera's frames (as read, or as delivered with
``pad_to_calibration``); any other size is an :class:`InputError`.

Length and frame rate
---------------------
Sources of different lengths are tracked over their common part (the
shortest), with a warning; different frame rates give a warning and the first
camera's rate is used for every time stamp, ``time_s = index / fps``. Image
folders have no rate of their own: ``fps=`` sets it (default: the videos'
rate, else 30 Hz with a warning). Live cameras' time stamps are wall-clock
seconds since the first frame.

Cameras not started together: :meth:`MultiCameraInput.set_offsets` delivers
camera c's frame ``k + offset_c`` with frame ``k`` (integer frames; the common
length shrinks, frames with no counterpart at the ends are dropped);
:mod:`ambicap.io.sync` estimates the offsets from the motion each camera sees.

Bad frames
----------
A frame that cannot be decoded, is all zero, or is not of the shape of the
camera's first frame (a source whose frames change size) is ``None`` for that
camera, with a warning (the first one per camera, then one summary per 100
more). A video whose ``read()`` fails before the common length has stopped
delivering (from its first frame on: a camera that delivers nothing): it
gives ``None`` from then on, with one warning, while the other cameras go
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
naming the file or camera, and the input it is about in ``field``.

References: OpenCV ``cv::VideoCapture`` (videoio) documentation; Pose2Sim
calibration TOML layout (github.com/perfanalytics/pose2sim).
"""

from __future__ import annotations

import logging
import math
import queue
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError
from .naming import (
    IMAGE_EXTENSIONS,
    check_distinct_sources,
    match_cameras,
    normalise_name,
    parse_camera_selection,
    pick_sources,
    select_cameras,
)
from .size_policy import fit_to_size, size_policy
from .sources import FrameSource, ImageFolderSource, VideoSource, imread, open_source, parse_frames

__all__ = ["InputError", "MultiCameraInput", "open_inputs", "real_sequence_path"]

log = logging.getLogger("ambicap")

_DEFAULT_FPS = 30.0
_SUMMARY_EVERY = 100  # rate limit of repeated bad-frame warnings (one per this many)
_PREFETCH = 2  # frames decoded ahead by the reader thread of file inputs


def real_sequence_path() -> Path:
    """Folder of the shipped real sequence (Pose2Sim balancing trial, 4 cameras, 100 frames, 60 fps).

    Holds ``videos/cam01.mp4`` .. ``cam04.mp4``, ``calibration/Calib.toml`` and
    ``calibration/Calib.qca.txt``; see its ``README.md``.
    """
    return Path(__file__).resolve().parent.parent / "data" / "real" / "pose2sim_balancing"


# ------------------------------------------------------------------ the input
@dataclass
class _CamState:
    corrupt: int = 0
    missing: int = 0
    black: int = 0
    wrong_size: int = 0
    shape: tuple | None = None  # of the camera's first decoded frame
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
        sources: dict[str, FrameSource],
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
        self._frame_range = frame_range
        self.sync: dict | None = None  # how the offsets were found (run.json), set by the caller
        self.set_offsets({})
        self.stats = {n: _CamState() for n in self.camera_names}
        self._closed = False
        self._t0: float | None = None
        # File inputs are decoded by a reader thread a few frames ahead
        # (decoding then overlaps the processing; same frames, same order).
        self.prefetch = True
        self._reader_thread = None

    def set_offsets(self, offsets: Mapping[str, int]) -> None:
        """Deliver camera c's frame ``k + offsets[c]`` with frame ``k`` (cameras not started together).

        ``k`` counts the frames of a camera with offset 0; frames with no counterpart
        in every camera (at the ends) are dropped: ``k`` runs over
        ``[max(0, -min offset), min_c(n_c - offset_c))``, the frame range applied within.
        """
        self.offsets = {n: int(offsets.get(n, 0)) for n in self.camera_names}
        lengths = [s.n_frames - self.offsets[n] for n, s in self._sources.items() if s.n_frames is not None]
        self.common_length = None if self.live or not lengths else min(lengths)
        first = max(0, -min(self.offsets.values()))
        fr = self._frame_range
        self.start, self.step, stop = max(fr.start, first), fr.step, fr.stop
        if self.common_length is not None:
            if self.start >= self.common_length:
                shifted = f" with the offsets {self.offsets}" if any(self.offsets.values()) else ""
                raise InputError(
                    f"frame range starts at {self.start} but the inputs have {self.common_length} frames{shifted}",
                    field="offsets" if shifted else "frames",
                )
            stop = self.common_length if stop is None else min(stop, self.common_length)
        self.stop = stop
        self.n_frames = None if stop is None else len(range(self.start, stop, self.step))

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
            "offsets": dict(self.offsets),
            "sync": self.sync,
        }

    def summary(self) -> dict:
        """Per-camera bad-frame counts so far, for run.json."""
        return {
            n: {
                "delivered": s.delivered,
                "corrupt": s.corrupt,
                "missing": s.missing,
                "black": s.black,
                "wrong_size": s.wrong_size,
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

    def _read_one(self, cam: str, index: int):
        img, status = self._sources[cam].read(index + self.offsets[cam])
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
                    # A source whose frames change size (clips joined, a mixed image folder)
                    # would break every per-camera image of later stages.
                    st.shape = img.shape if st.shape is None else st.shape
                    status = "ok" if img.shape == st.shape else "wrong_size"
                if status == "ok":
                    if self.bayer and img.ndim == 3:
                        img = np.ascontiguousarray(img[..., 0])  # a raw mosaic stored in a colour video
                    if self.pad_to_calibration:
                        img = fit_to_size(img, self.rig[cam].size)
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
                elif status == "wrong_size":
                    st.wrong_size += 1
                    what = f"frame of shape {img.shape}, not the {st.shape} of its first frame"
                    self._warn_bad(cam, status, index, st.wrong_size, what)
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


def _load_calibration(calib):
    from ..cameras import load_calibration

    try:
        return load_calibration(calib)
    except (ValueError, OSError) as e:  # CalibrationError is a ValueError
        raise InputError(
            str(e).splitlines()[0] if str(e) else f"cannot read calibration {calib}", field="calib"
        ) from None


def _load_backgrounds(background, names: Sequence[str], sizes: Mapping[str, Sequence[tuple[int, int]]]):
    """``{camera: image}`` of a background folder or ``{camera: path}``; ``sizes``: the allowed (w, h) per camera."""
    if background is None:
        return {}
    if isinstance(background, Mapping):
        items = {n: Path(p) for n, p in background.items()}
    else:
        folder = Path(background)
        if not folder.is_dir():
            raise InputError(f"background folder not found: {folder}", field="background")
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
        img = imread(p)
        if img is None:
            raise InputError(f"background image {p} (camera {n}) is missing or unreadable", field="background")
        size = (img.shape[1], img.shape[0])
        allowed = sizes.get(n)
        if allowed and size not in allowed:
            raise InputError(
                f"background image {p} (camera {n}) is {size[0]}x{size[1]} but the camera's frames are "
                + " or ".join(f"{w}x{h}" for w, h in dict.fromkeys(allowed)),
                field="background",
            )
        out[n] = img
    return out


def _scene_sources(sc, names: Sequence[str], stack: ExitStack) -> dict[str, FrameSource]:
    paths = {n: sc.video_path(n) if sc.format == "video" else sc.image_folder(n) for n in names}
    check_distinct_sources(paths, field="scene")
    src: dict[str, FrameSource] = {}
    for n in names:
        if sc.format == "video":
            src[n] = open_source(sc.video_path(n), what=f"video of camera {n}")
        else:
            p = sc.image_folder(n)
            if not p.is_dir():
                raise InputError(f"image folder of camera {n} not found: {p}", field="scene")
            src[n] = ImageFolderSource(p, start_number=0, n_frames=sc.n_frames)
        stack.callback(src[n].close)
    return src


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
        Missing/unreadable file, unknown camera, unmatched sources, impossible
        size; its ``field`` names the parameter the problem is about.
    """
    frame_range = parse_frames(frames)
    cameras = parse_camera_selection(cameras)
    bayer = None
    scene_path = None
    # Every source opened so far is closed again if a later step fails.
    with ExitStack() as stack:
        if scene is not None:
            from .scene import SceneError, load_scene

            if calib is not None or videos:
                raise InputError("give either a scene folder or a calibration with videos, not both", field="scene")
            try:
                sc = load_scene(scene)
            except SceneError as e:
                raise InputError(str(e), field="scene") from None
            scene_path = str(sc.path)
            calib_path = sc.calibration_path or sc.path / "calibration.toml"
            full_rig = sc.rig
            bayer = sc.bayer
            fps = sc.fps if fps is None else fps
            names = select_cameras(full_rig.names, cameras, calib_path) if cameras else list(sc.camera_names)
            src = _scene_sources(sc, names, stack)
            how = "scene"
            if background is None and (sc.path / "background").is_dir():
                background = sc.path / "background"
            rig = full_rig.select(names)
        else:
            if calib is None:
                raise InputError("no calibration: give a scene folder or a calibration file", field="calib")
            if not videos:
                raise InputError(
                    "no inputs: give video files, image folders or camera indices, one per camera", field="videos"
                )
            calib_path = Path(calib)
            full_rig = _load_calibration(calib_path)
            videos = [videos] if isinstance(videos, (str, Path, int)) else list(videos)
            candidates = select_cameras(full_rig.names, cameras, calib_path) if cameras else list(full_rig.names)
            src_names = [str(v) for v in videos]
            try:
                if cameras and len(videos) > len(candidates):
                    pairs, how = pick_sources(candidates, src_names)
                else:
                    pairs, how = match_cameras(candidates, src_names)
            except InputError:
                # An input given twice is why names did not match: say that instead.
                check_distinct_sources({str(j + 1): v for j, v in enumerate(videos)}, what="inputs")
                raise
            check_distinct_sources({cam: videos[j] for cam, j in pairs})
            src = {}
            for cam, j in pairs:
                src[cam] = open_source(videos[j], what=f"input of camera {cam}")
                stack.callback(src[cam].close)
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
        for c in rig:
            size = src[c.name].size
            cam, pol = size_policy(c, size, src[c.name].path)
            cams.append(cam)
            policy[c.name], sizes[c.name], calib_sizes[c.name] = pol, tuple(size), tuple(c.size)
        from ..cameras import CameraRig

        rig = CameraRig(cams)

        # lengths and rates
        lengths = {n: src[n].n_frames for n in names if src[n].n_frames is not None}
        if len(set(lengths.values())) > 1:
            log.warning(
                "inputs have different lengths %s: tracking the common part (%d frames)",
                lengths,
                min(lengths.values()),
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
        if isinstance(fps, bool) or not isinstance(fps, (int, float, np.number)) or not 0 < fps < math.inf:
            raise InputError(f"frame rate must be a positive number (Hz), not {fps!r}", field="fps")
        live = any(isinstance(s, VideoSource) and s.live for s in src.values())
        # A background is compared with the frames as they are read, or as they
        # are delivered when padded to the calibration size.
        allowed = {n: [sizes[n]] + ([rig[n].size] if pad_to_calibration else []) for n in names}
        backgrounds = _load_backgrounds(background, names, allowed)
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
        stack.pop_all()  # the input owns its sources now
    return inp

"""Frame sources: one camera's frames from a video file, an image folder or a live camera.

* :class:`VideoSource`: a video file (anything OpenCV's ``cv2.VideoCapture``
  decodes; frames are BGR uint8), or a live camera given by its index
  (``"0"``: ``cv2.VideoCapture(0)``; ``n_frames`` is None);
* :class:`ImageFolderSource`: a folder of images (``.png``, ``.jpg``,
  ``.jpeg``, ``.bmp``, ``.tif``, ``.tiff``) in natural sort order. When every
  file name ends with a number (``000123.png``) the number is the frame index,
  so a missing file is a missing frame, as in a scene folder. 16-bit images
  are reduced to 8 bits, BGRA to BGR.

``read(index)`` is called with increasing indices and returns ``(image,
status)``, status "ok", "corrupt" (cannot be decoded), "missing" (no file for
that index) or "ended"; frames skipped by a step are grabbed without being
decoded. :func:`parse_frames` reads a frame range. Errors are
:class:`~ambicap.io.errors.InputError` naming the file or camera.

Reference: OpenCV ``cv::VideoCapture`` (videoio) documentation.
"""

from __future__ import annotations

import re
from pathlib import Path

import cv2
import numpy as np

from .errors import InputError
from .naming import IMAGE_EXTENSIONS

__all__ = ["FrameSource", "VideoSource", "ImageFolderSource", "open_source", "imread", "parse_frames"]


def _natural_key(p: Path):
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", p.name)]


class FrameSource:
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


class VideoSource(FrameSource):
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


class ImageFolderSource(FrameSource):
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
            img = imread(self.files[k])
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
        img = imread(p)
        return (img, "ok") if img is not None else (None, "corrupt")


def imread(path: Path) -> np.ndarray | None:
    """An image file as 8-bit BGR or single-channel, or None when it cannot be decoded."""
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


def open_source(spec, *, what: str = "input") -> FrameSource:
    """The source of ``spec``: a camera index (int or digit string), an image folder or a video file."""
    if isinstance(spec, int) or (isinstance(spec, str) and spec.strip().isdigit()):
        return VideoSource(int(spec), live=True)
    p = Path(spec)
    if not p.exists():
        raise InputError(f"{what} not found: {p}")
    if p.is_dir():
        return ImageFolderSource(p)
    if p.stat().st_size == 0:
        raise InputError(f"video {p} is empty (0 bytes)")
    return VideoSource(p)


def parse_frames(frames) -> slice:
    """A frame range as a slice: None (all), a slice, ``"A:B"``, ``"A:B:S"``, ``"A:"`` or ``":B"``."""
    if frames is None:
        return slice(0, None, 1)
    if isinstance(frames, slice):
        s = frames
    elif isinstance(frames, str):
        parts = frames.strip().split(":")
        if len(parts) not in (2, 3):
            raise InputError(f"frame range must look like A:B or A:B:S, not {frames!r}", field="frames")
        try:
            vals = [int(p) if p.strip() else None for p in parts]
        except ValueError:
            raise InputError(
                f"frame range must look like A:B or A:B:S with integers, not {frames!r}", field="frames"
            ) from None
        s = slice(*vals)
    else:
        raise InputError(f"frames must be a slice or an 'A:B' string, not {frames!r}", field="frames")
    if not all(
        v is None or (isinstance(v, (int, np.integer)) and not isinstance(v, bool)) for v in (s.start, s.stop, s.step)
    ):
        raise InputError(f"frame range {frames!r}: frame numbers must be integers", field="frames")
    start = 0 if s.start is None else int(s.start)
    step = 1 if s.step is None else int(s.step)
    if start < 0 or (s.stop is not None and s.stop < 0):
        raise InputError(f"frame range {frames!r}: negative frame numbers are not supported", field="frames")
    if step <= 0:
        raise InputError(f"frame range {frames!r}: the step must be positive", field="frames")
    if s.stop is not None and s.stop <= start:
        raise InputError(f"frame range {frames!r} is empty", field="frames")
    return slice(start, s.stop, step)

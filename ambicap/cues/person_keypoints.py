"""MediaPipe keypoints of a person in synchronised videos, for calibrating cameras from a person.

:func:`detect_person_keypoints` is the detection half of ``ambicap calibrate --from-person``; the
geometry (relative poses, bundle adjustment, scale and floor) is
:func:`ambicap.cameras.from_person.calibrate_from_keypoints`, which needs no detector.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping

import cv2
import numpy as np

from ambicap.body.keypoints import KEYPOINTS
from ambicap.cameras.validate import CalibrationError

log = logging.getLogger(__name__)

__all__ = ["detect_person_keypoints"]


def detect_person_keypoints(
    sources: Mapping[str, object], step: int = 1, max_frames: int | None = None, max_side: int = 640
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], dict[str, tuple[int, int]]]:
    """MediaPipe Pose keypoints in every ``step``-th frame of synchronised videos or image folders.

    Returns
    -------
    xy : {camera: (F, 17, 2) pixels of the full-size frames, NaN where not detected}.
    confidence : {camera: (F, 17) in [0, 1]}.
    size : {camera: (width, height) of its frames}.
    """
    from .mediapipe_pose import MediaPipePoseDetector

    xy, conf, size = {}, {}, {}
    for name, src in sources.items():
        rows_xy, rows_c = [], []
        with MediaPipePoseDetector(max_side=max_side) as det:
            for n, image in enumerate(_colour_frames(src, step)):
                if max_frames is not None and n >= max_frames:
                    break
                size[name] = (image.shape[1], image.shape[0])
                kp = det.detect(image)
                if kp is None:
                    rows_xy.append(np.full((len(KEYPOINTS), 2), np.nan))
                    rows_c.append(np.zeros(len(KEYPOINTS)))
                else:
                    rows_xy.append(kp.xy)
                    rows_c.append(kp.confidence)
        xy[name], conf[name] = np.array(rows_xy), np.array(rows_c)
    frames = {len(v) for v in xy.values()}
    if len(frames) > 1:
        n = min(frames)
        log.warning("the videos have different lengths: using their first %d frames", n)
        xy = {k: v[:n] for k, v in xy.items()}
        conf = {k: v[:n] for k, v in conf.items()}
    return xy, conf, size


def _colour_frames(path, step: int):
    """BGR frames of a video or an image folder (sorted by name), every ``step``-th (the detector wants colour)."""
    from pathlib import Path

    from ambicap.cameras.boards import _IMAGE_SUFFIXES

    path = Path(path)
    if not path.exists():
        raise CalibrationError(f"{path}: no such file or folder")
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix.lower() in _IMAGE_SUFFIXES)
        if not files:
            raise CalibrationError(f"{path}: folder holds no images")
        for f in files[::step]:
            img = cv2.imread(str(f), cv2.IMREAD_COLOR)
            if img is None:
                raise CalibrationError(f"{f}: cannot read the image")
            yield img
        return
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise CalibrationError(f"{path}: cannot open the video")
    try:
        i = 0
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            if i % step == 0:
                yield frame
            i += 1
        if i == 0:
            raise CalibrationError(f"{path}: the video has no readable frame")
    finally:
        cap.release()

"""MediaPipe keypoints of a person in synchronised videos, for calibrating cameras from a person.

:func:`detect_person_keypoints` is the detection half of ``ambicap calibrate --from-person``; the
geometry (relative poses, bundle adjustment, scale and floor) is
:func:`ambicap.cameras.from_person.calibrate_from_keypoints`, which needs no detector.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping

import numpy as np

from ambicap.body.keypoints import KEYPOINTS
from ambicap.cameras.boards import read_frames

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
            for n, (_, image) in enumerate(read_frames(src, step, colour=True)):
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

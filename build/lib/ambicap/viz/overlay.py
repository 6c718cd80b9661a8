"""Overlay videos of a tracking run: each camera's view with the model drawn over it.

``overlay/<camera>.mp4`` (:class:`OverlayWriter`, mp4v; an mp4 is only
readable once closed, so a killed run may lose its overlays but never the
CSV/TRC/BVH results; pass ``ext=".avi"`` for MJPG files that stay readable
when cut short). Raw Bayer frames are demosaiced for display
(:func:`ambicap.imaging.bayer.demosaic`, pattern given as ``bayer=``), other
single-channel frames are shown grey. Keypoints are projected with the
calibrated cameras (:func:`project_skeleton`) and drawn by
:func:`ambicap.viz.draw.draw_skeleton`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import cv2
import numpy as np

from ambicap.imaging.bayer import demosaic
from ambicap.io._streaming import Closing

from .draw import draw_skeleton

__all__ = ["OverlayWriter", "project_skeleton"]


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
    bayer : Bayer pattern of raw single-channel frames (demosaiced for display); None: they are grey.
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
            return demosaic(img, self.bayer) if self.bayer else cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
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

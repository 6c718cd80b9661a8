"""Debug run of the cue front end: overlays per camera and a CSV of the 3D head/hand hypotheses.

``run_cues`` reads a scene folder (:func:`ambicap.io.scene.load_scene`) or a
calibration file plus videos / image folders, learns or loads the background,
processes the chosen frames and writes

* ``<out>/overlays/<camera>/%06d.png``: the working image with the silhouette
  outline (green), 2D skin blobs (yellow boxes; large torso blobs magenta, their
  parts cyan) and the projected 3D blobs of the best hypothesis, labelled
  H / L / R (head, left, right hand; "Ha" when the head comes from the
  silhouette apex, :mod:`ambicap.cues.apex`), the silhouette apex (magenta
  triangle) with an arrow along the image direction of world up;
* ``<out>/hypotheses.csv``: ``frame, rank, score, head_x..z, l_hand_x..z,
  r_hand_x..z, head_source`` (m, world; empty where a part is missing;
  ``head_source`` "skin" or "apex");
* ``<out>/timings.csv``: per frame the stage timings (ms).

Without background frames the background is learned from frames spread over
the clip with a person-excluding masked median (see
:mod:`ambicap.cues.background`).
"""

from __future__ import annotations

import csv
import logging
import re
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from .extractor import CueConfig, CueExtractor, FrameCues

__all__ = ["run_cues", "draw_overlay", "open_sources"]

log = logging.getLogger(__name__)

_COL = {"head": (0, 0, 255), "l_hand": (0, 140, 255), "r_hand": (255, 200, 0)}
_TAG = {"head": "H", "l_hand": "L", "r_hand": "R"}


def draw_overlay(image: np.ndarray, cues: FrameCues, c: int, rig, max_hyp: int = 1) -> np.ndarray:
    """Overlay of camera ``c`` for one frame (see module docstring); (H, W, 3) uint8."""
    out = image.copy()
    sil = cues.silhouettes[c]
    if sil is not None:
        cnts, _ = cv2.findContours((sil > 0.5).astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        cv2.drawContours(out, cnts, -1, (0, 255, 0), 1)
    for b in cues.blobs_2d[c]:
        x, y, w, h = b.bbox
        col = {"large": (255, 0, 255), "part": (255, 255, 0)}.get(b.kind, (0, 255, 255))
        cv2.rectangle(out, (x, y), (x + w - 1, y + h - 1), col, 1)
        cv2.circle(out, (int(round(b.center[0])), int(round(b.center[1]))), 2, col, -1)
    ap = cues.apex_2d[c] if c < len(cues.apex_2d) else None
    if ap is not None:
        p0 = tuple(int(v) for v in ap.point.round())
        cv2.drawMarker(out, p0, (255, 0, 255), cv2.MARKER_TRIANGLE_UP, 10, 1)
        a0 = ap.centroid
        a1 = a0 + ap.up * 0.3 * ap.px_per_m
        cv2.arrowedLine(out, tuple(int(v) for v in a0.round()), tuple(int(v) for v in a1.round()), (255, 0, 255), 1,
                        tipLength=0.25)  # fmt: skip
    cam = rig[c]
    for b in cues.blobs_3d:
        uv, z = cam.project(b.position[None], return_depth=True)
        if z[0] > 0 and np.all(np.abs(uv) < 1e5):
            cv2.drawMarker(out, tuple(int(v) for v in uv[0].round()), (200, 200, 200), cv2.MARKER_TILTED_CROSS, 8, 1)
    for rank, hyp in enumerate(cues.hypotheses[:max_hyp]):
        for part in ("head", "l_hand", "r_hand"):
            x = getattr(hyp, part)
            if x is None:
                continue
            uv, z = cam.project(np.asarray(x)[None], return_depth=True)
            if z[0] <= 0 or not np.all(np.abs(uv) < 1e5):
                continue
            p = tuple(int(v) for v in uv[0].round())
            cv2.circle(out, p, 6 if rank == 0 else 4, _COL[part], 2 if rank == 0 else 1)
            tag = _TAG[part] + ("a" if part == "head" and getattr(hyp, "head_source", None) == "apex" else "")
            cv2.putText(out, tag, (p[0] + 7, p[1] - 4), cv2.FONT_HERSHEY_SIMPLEX, 0.45, _COL[part], 1, cv2.LINE_AA)
    cv2.putText(out, f"{cam.name}  {cues.timings.get('total', 0):.1f} ms", (5, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                (255, 255, 255), 1, cv2.LINE_AA)  # fmt: skip
    return out


def _norm(name: str) -> str:
    return re.sub(r"[^a-z0-9]", "", name.lower())


def _match_names(rig, names: list[str]) -> dict:
    """Map camera names to source names ignoring case and separators (cam_01 <-> cam01)."""
    out = {}
    for cam in rig.names:
        hits = [n for n in names if _norm(n) == _norm(cam)]
        if not hits:
            digits = re.sub(r"\D", "", cam).lstrip("0")
            hits = [n for n in names if digits and re.sub(r"\D", "", n).lstrip("0") == digits]
        if hits:
            out[cam] = hits[0]
    return out


class _Videos:
    """Frame sources by camera name: video files or image folders, read sequentially with random access."""

    def __init__(self, paths: dict):
        self.paths = {k: Path(v) for k, v in paths.items()}
        self._caps: dict = {}
        self._pos: dict = {}
        self.n_frames = None
        for k, p in self.paths.items():
            if p.is_dir():
                n = len([f for f in p.iterdir() if f.suffix.lower() in (".png", ".jpg", ".jpeg", ".bmp", ".tif")])
            else:
                cap = cv2.VideoCapture(str(p))
                if not cap.isOpened():
                    raise ValueError(f"OpenCV cannot open video {p}")
                n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
                cap.release()
            self.n_frames = n if self.n_frames is None else min(self.n_frames, n)

    def read(self, name: str, i: int):
        p = self.paths[name]
        if p.is_dir():
            files = sorted(f for f in p.iterdir() if f.suffix.lower() in (".png", ".jpg", ".jpeg", ".bmp", ".tif"))
            return cv2.imread(str(files[i]), cv2.IMREAD_UNCHANGED) if i < len(files) else None
        cap = self._caps.get(name)
        if cap is None or self._pos.get(name) != i:
            if cap is None:
                cap = cv2.VideoCapture(str(p))
                self._caps[name] = cap
            cap.set(cv2.CAP_PROP_POS_FRAMES, i)
        ok, img = cap.read()
        self._pos[name] = i + 1
        return img if ok else None

    def close(self):
        for c in self._caps.values():
            c.release()
        self._caps.clear()


def open_sources(source, cameras=None):
    """(rig, frame reader, n_frames, backgrounds or None, fps, bayer) for a scene folder or (calibration, videos).

    ``source`` is a scene folder path, or a tuple ``(calibration file or CameraRig, videos)`` where
    ``videos`` is a folder of ``<camera>.mp4`` / image sub-folders, or a {camera: path} mapping.
    """
    from ambicap.cameras import CameraRig, load_calibration

    if isinstance(source, (str, Path)) and (Path(source) / "scene.json").is_file():
        from ambicap.io.scene import load_scene

        sc = load_scene(source)
        rig = sc.rig
        if cameras:
            rig = rig.select(list(cameras))
        names = rig.names
        src = {}
        sub = "videos" if sc.meta.get("format", "video") == "video" else "images"
        for n in names:
            src[n] = sc.path / sub / (f"{n}{sc.meta.get('video_ext', '.mp4')}" if sub == "videos" else n)
        reader = _Videos(src)
        try:
            bgs = [sc.background(n) for n in names]
        except Exception:  # noqa: BLE001 - real scenes may have no backgrounds
            bgs = None
        return rig, reader, min(reader.n_frames or 0, sc.n_frames), bgs, sc.fps, sc.bayer, names
    if not isinstance(source, (tuple, list)) or len(source) != 2:
        raise ValueError("source must be a scene folder or a (calibration, videos) pair")
    calib, videos = source
    rig = calib if isinstance(calib, CameraRig) else load_calibration(calib)
    if isinstance(videos, dict):
        paths = {str(k): Path(v) for k, v in videos.items()}
    else:
        vdir = Path(videos)
        if not vdir.is_dir():
            raise ValueError(f"video folder not found: {vdir}")
        paths = {f.stem: f for f in sorted(vdir.iterdir()) if f.suffix.lower() in (".mp4", ".avi", ".mov", ".mkv") or f.is_dir()}
    m = _match_names(rig, list(paths))
    if cameras:
        want = list(cameras)
        sel = []
        for w in want:
            hit = [c for c in rig.names if c == w or _norm(c) == _norm(w) or m.get(c) == w]
            if not hit:
                raise ValueError(f"camera {w!r} not in the calibration ({rig.names})")
            sel.append(hit[0])
        rig = rig.select(sel)
    missing = [c for c in rig.names if c not in m]
    if missing:
        raise ValueError(f"no video for camera(s) {missing} among {sorted(paths)}")
    reader = _Videos({c: paths[m[c]] for c in rig.names})
    return rig, reader, reader.n_frames or 0, None, 30.0, None, rig.names


def run_cues(source, out_dir, frames=None, cameras=None, config: CueConfig | None = None,
             background_frames: int = 25, overlays: bool = True, progress: bool = True) -> dict:  # fmt: skip
    """Run the cue front end over a sequence and write overlays and CSVs.

    Parameters
    ----------
    source : scene folder, or ``(calibration path or CameraRig, video folder or {camera: path})``.
    out_dir : output folder (created).
    frames : iterable of frame indices, a ``slice``, or None for all.
    cameras : camera names to use (default all), e.g. ``["cam_01", "cam_02"]``.
    config : :class:`CueConfig` (default: from the scene's Bayer pattern and fps).
    background_frames : frames spread over the clip used to learn the background when the source has
        no empty frames.
    overlays : write the overlay PNGs.
    progress : tqdm progress bar.

    Returns
    -------
    dict with ``n_frames``, ``cameras``, ``detection`` (fraction of frames with a head, with >= 1 hand),
    ``timing_ms`` (median per stage) and ``out_dir``.
    """
    rig, reader, n, bgs, fps, bayer, names = open_sources(source, cameras)
    if n <= 0:
        raise ValueError("the source has no frames")
    if config is None:
        config = CueConfig(bayer=bayer, fps=fps)
    if isinstance(frames, slice):
        idx = list(range(n))[frames]
    elif frames is None:
        idx = list(range(n))
    else:
        idx = [int(i) for i in frames if 0 <= int(i) < n]
    if not idx:
        raise ValueError(f"no frames selected (the source has {n})")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ex = CueExtractor(rig, config, backgrounds=bgs)
    if bgs is None:
        pick = np.unique(np.linspace(0, n - 1, min(background_frames, n)).round().astype(int))
        ex.learn_background([[reader.read(nm, int(i)) for i in pick] for nm in names])
    rows, trows = [], []
    det_head = det_hand = 0
    for i in tqdm(idx, desc="cues", unit="frame", disable=not progress):
        imgs = [reader.read(nm, i) for nm in names]
        cues = ex.process(imgs, t=i / fps)
        for r, h in enumerate(cues.hypotheses):
            row = [i, r, f"{h.score:.3f}"]
            for x in (h.head, h.l_hand, h.r_hand):
                row += ["", "", ""] if x is None else [f"{v:.4f}" for v in x]
            rows.append(row + [h.head_source or ""])
        b = cues.best
        det_head += b is not None and b.head is not None
        det_hand += b is not None and (b.l_hand is not None or b.r_hand is not None)
        trows.append([i] + [f"{cues.timings[k]:.3f}" for k in sorted(cues.timings)])
        if overlays:
            for c, nm in enumerate(names):
                if cues.images[c] is None:
                    continue
                d = out / "overlays" / nm
                d.mkdir(parents=True, exist_ok=True)
                cv2.imwrite(str(d / f"{i:06d}.png"), draw_overlay(cues.images[c], cues, c, ex.rig))
    reader.close()
    hdr = ["frame", "rank", "score"] + [f"{p}_{a}" for p in ("head", "l_hand", "r_hand") for a in "xyz"] + ["head_source"]
    with open(out / "hypotheses.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(hdr)
        w.writerows(rows)
    keys = sorted(cues.timings)
    with open(out / "timings.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["frame"] + [f"{k}_ms" for k in keys])
        w.writerows(trows)
    tarr = np.array([[float(v) for v in r[1:]] for r in trows])
    return {
        "n_frames": len(idx),
        "cameras": names,
        "detection": {"head": det_head / len(idx), "hand": det_hand / len(idx)},
        "timing_ms": {k: float(np.median(tarr[:, j])) for j, k in enumerate(keys)},
        "out_dir": str(out),
    }

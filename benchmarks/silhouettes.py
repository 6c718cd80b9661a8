"""Silhouettes against ground truth on the synthetic scenes, and on the real sequence, per method.

Synthetic scenes (:mod:`benchmarks.scenes`): per camera and frame where the true mask
has more than 50 pixels, IoU of a method's silhouette with
``groundtruth/silhouettes/<camera>/NNNNNN.png`` (resized to the working size,
nearest neighbour); per scene the mean and the 10th percentile.

Methods, all at the working size (:func:`ambicap.cues.preprocess.working_size`)
and with the same clean-up (:func:`ambicap.cues.background.clean_mask`):

* ``ours``: the cue front end's silhouettes (:class:`ambicap.cues.CueExtractor`);
* ``mog2``, ``knn``: OpenCV's ``BackgroundSubtractorMOG2`` / ``KNN``
  (Zivkovic 2004, Zivkovic & van der Heijden 2006; shadow detection on,
  shadows counted as background), taught the same frames as our model
  (``--learn``: the clip's spread frames; else each scene's empty frames,
  repeated), then run with their default learning rate.

``--learn``: every method learns its background from 25 frames spread over
the clip (as ``ambicap track`` does without empty frames) instead of the
empty frames.

Real sequence (``--real``; ``ambicap/data/real/pose2sim_balancing``, no
empty frame: backgrounds from 25 frames spread over the clip): overlays of
frames 10, 50 and 90 of cam01..cam04 per method
(``<results>/<name>_real_<method>.png``, or ``--png-dir``); with
``--mask-iou`` each method's IoU, precision and recall per camera against
MediaPipe's person mask (the ``learned`` extra; an independent reference,
itself imperfect: soft at the outline), the masks cached in ``<results>``;
with ``--holdout`` the held-out camera IoU of ``ambicap evaluate`` (default
cam_03 held out, cam01 + cam02 tracked; ``--pair 3,4,1`` tracks cam03 +
cam04 and holds cam_01 out; ``--seeds``), with ``--mask-iou`` also the same
runs' model against the held-out camera's MediaPipe mask (a check that does
not depend on our own segmentation of that camera).

Used by :mod:`benchmarks.eval_cues` (``--methods``, ``--learn``, ``--real``, ``--mask-iou``,
``--holdout``), which writes the figures.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import cv2
import numpy as np

from ambicap.cues import CueConfig, CueExtractor
from ambicap.cues.background import clean_mask
from ambicap.cues.preprocess import resize_to, to_bgr, working_size

from ._common import results_dir

FRAMES = 60
LEARN_FRAMES = 25
METHODS = ("ours", "mog2", "knn")
REAL_FRAMES = (10, 50, 90)


class OpenCVSubtractor:
    """One camera's OpenCV background subtractor (``kind`` "mog2" or "knn") with our clean-up.

    ``teach(frames)`` feeds frames as pure background (learning rate 1 for the
    first, then a running average over them, repeated to at least 20 updates so
    the mixture settles); ``__call__`` segments a frame at the default learning rate.
    """

    def __init__(self, kind: str, min_area: int):
        if kind == "mog2":
            self.sub = cv2.createBackgroundSubtractorMOG2(history=500, varThreshold=16, detectShadows=True)
        elif kind == "knn":
            self.sub = cv2.createBackgroundSubtractorKNN(history=500, dist2Threshold=400.0, detectShadows=True)
        else:
            raise ValueError(f"unknown OpenCV subtractor {kind!r}")
        self.min_area = min_area

    def teach(self, frames) -> None:
        frames = list(frames)
        reps = max(1, -(-20 // len(frames)))
        k = 0
        for _ in range(reps):
            for f in frames:
                self.sub.apply(f, learningRate=1.0 if k == 0 else 1.0 / (k + 1))
                k += 1

    def __call__(self, frame: np.ndarray) -> np.ndarray:
        fg = self.sub.apply(frame)
        fg = np.where(fg == 255, 255, 0).astype(np.uint8)  # 127 = shadow: background
        return clean_mask(fg, self.min_area)


def _small(frame: np.ndarray | None, bayer: str | None, box=(640, 480)) -> np.ndarray | None:
    if frame is None:
        return None
    bgr = to_bgr(np.asarray(frame), bayer if np.asarray(frame).ndim == 2 else None)
    return resize_to(bgr, working_size((bgr.shape[1], bgr.shape[0]), box))


def _spread(n_total: int, n: int = LEARN_FRAMES) -> list[int]:
    return list(range(0, n_total, max(1, n_total // n)))[:n]


def run_methods(rig, names, bayer, fps, frame_iter, backgrounds, learn_frames, methods, config=None):
    """Silhouettes of each method for each frame of ``frame_iter`` ((index, {camera: raw frame})).

    ``backgrounds``: {camera: empty frame} or None; ``learn_frames``: per camera raw frames of the clip
    to learn from (used when ``backgrounds`` is None). Yields (index, {method: [mask per camera or None]},
    {method: ms}).
    """
    cfg = config or CueConfig(bayer=bayer, fps=fps)
    ours = None
    if "ours" in methods:
        ours = CueExtractor(rig, cfg, backgrounds=backgrounds)
        if backgrounds is None:
            ours.learn_background([learn_frames[n] for n in names])
    cv_subs: dict = {}
    for m in methods:
        if m == "ours":
            continue
        subs = []
        for n in names:
            teach = [backgrounds[n]] if backgrounds is not None else learn_frames[n]
            small = [s for s in (_small(f, bayer) for f in teach) if s is not None]
            w, h = small[0].shape[1], small[0].shape[0]
            s = OpenCVSubtractor(m, max(8, int(cfg.background.min_area_frac * w * h)))
            s.teach(small)
            subs.append(s)
        cv_subs[m] = subs
    for i, fr in frame_iter:
        out, ms = {}, {}
        if ours is not None:
            t0 = time.perf_counter()
            cues = ours.process([fr[n] for n in names], t=i / fps)
            ms["ours"] = 1e3 * (time.perf_counter() - t0)
            out["ours"] = [None if s is None else s > 0.5 for s in cues.silhouettes]
        for m, subs in cv_subs.items():
            t0 = time.perf_counter()
            masks = []
            for c, n in enumerate(names):
                small = _small(fr[n], bayer)
                masks.append(None if small is None else subs[c](small) > 0)
            ms[m] = 1e3 * (time.perf_counter() - t0)
            out[m] = masks
        yield i, out, ms


def _config(bayer, fps, bg_set: dict | None) -> CueConfig:
    from ambicap.cues.background import BackgroundParams

    return CueConfig(bayer=bayer, fps=fps, background=BackgroundParams(**(bg_set or {})))


def evaluate_scene(path: Path, frames: int, methods, learn: bool = False, bg_set: dict | None = None) -> dict:
    """Per method: IoU mean, median, 10th percentile over camera-frames, and ms per frame."""
    from ambicap.io.scene import load_scene

    sc = load_scene(path)
    names = sc.camera_names
    learn_frames = None
    if learn:
        idx = set(_spread(min(sc.n_frames, frames)))
        learn_frames = {n: [] for n in names}
        for i, fr in sc.frames(stop=frames):
            if i in idx:
                for n in names:
                    if fr[n] is not None:
                        learn_frames[n].append(fr[n])
    bgs = None if learn else sc.backgrounds()
    ious: dict = {m: [] for m in methods}
    times: dict = {m: [] for m in methods}
    cfg = _config(sc.bayer, sc.fps, bg_set)
    it = sc.frames(stop=frames)
    for i, out, ms in run_methods(sc.rig, names, sc.bayer, sc.fps, it, bgs, learn_frames, methods, cfg):
        for m, masks in out.items():
            times[m].append(ms[m])
            for c, n in enumerate(names):
                gt, s = sc.silhouette(n, i), masks[c]
                if gt is None or s is None or i in sc.dropped.get(n, []):
                    continue
                g = cv2.resize(gt.astype(np.uint8), s.shape[::-1], interpolation=cv2.INTER_NEAREST) > 0
                if g.sum() > 50:
                    ious[m].append((g & s).sum() / max(1, (g | s).sum()))
    res = {}
    for m in methods:
        v = np.asarray(ious[m], float)
        res[m] = {
            "iou_mean": float(v.mean()) if len(v) else None,
            "iou_median": float(np.median(v)) if len(v) else None,
            "iou_p10": float(np.percentile(v, 10)) if len(v) else None,
            "n": len(v),
            "ms_per_frame": float(np.median(times[m])) if times[m] else None,
        }
    return res


# ------------------------------------------------------------------ real sequence
def _real_inputs():
    from ambicap.io.multicam import open_inputs, real_sequence_path

    p = real_sequence_path()
    videos = [p / "videos" / f"cam0{i}.mp4" for i in range(1, 5)]
    return open_inputs(calib=p / "calibration" / "Calib.toml", videos=videos)


def person_masks(raw: dict, names: list, sizes: list, cache: Path) -> list[np.ndarray]:
    """Per camera (T, h, w) bool MediaPipe person masks (> 0.5) at the working sizes, cached in ``cache``."""
    f = cache / "real_person_masks.npz"
    T = len(raw[names[0]])
    if f.exists():
        z = np.load(f)
        masks = [z[f"m{c}"] for c in range(len(names))]
        if all(m.shape == (T, h, w) for m, (w, h) in zip(masks, sizes)):
            return masks
    from ambicap.cues.mediapipe_pose import MediaPipePoseDetector

    masks = []
    for n, (w, h) in zip(names, sizes):
        det, m = MediaPipePoseDetector(max_side=640), np.zeros((T, h, w), bool)
        for t in range(T):
            k = det.detect(raw[n][t])
            if k is not None and k.mask is not None:
                m[t] = cv2.resize(k.mask, (w, h), interpolation=cv2.INTER_AREA) > 0.5
        det.close()
        masks.append(m)
    cache.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(f, **{f"m{c}": m for c, m in enumerate(masks)})
    return masks


def real_sequence(methods, out_dir: Path, name: str, frames=REAL_FRAMES, mask_iou: bool = False) -> dict:
    """Overlay PNGs (rows: frames, columns: cam01..cam04; the silhouette in red) per method, and with
    ``mask_iou`` each method's IoU, precision and recall against MediaPipe's person mask per camera
    (mean over the frames where the mask has over 100 pixels; MediaPipe is the ``learned`` extra)."""
    from ambicap.cameras import CameraRig

    inp = _real_inputs()
    names = list(inp.camera_names)
    raw = {n: [] for n in names}
    for _, _, images in inp:
        for n in names:
            raw[n].append(images[n])
    inp.close()
    total = len(raw[names[0]])
    learn = {n: [raw[n][i] for i in _spread(total)] for n in names}
    rig = CameraRig([inp.rig[n] for n in names])
    cfg = CueConfig(fps=inp.fps)
    sizes = [working_size((raw[n][0].shape[1], raw[n][0].shape[0]), cfg.working_box) for n in names]
    masks = person_masks(raw, names, sizes, results_dir()) if mask_iou else None
    wanted = set(frames)
    shown: dict = {m: {} for m in methods}
    scores: dict = {m: [[] for _ in names] for m in methods}
    images: dict = {}
    it = ((i, {n: raw[n][i] for n in names}) for i in range(total))
    for i, out, _ in run_methods(rig, names, None, inp.fps, it, None, learn, methods, cfg):
        if i in wanted:
            images[i] = [_small(raw[n][i], None) for n in names]
            for m in methods:
                shown[m][i] = out[m]
        if masks is not None:
            for m in methods:
                for c, s in enumerate(out[m]):
                    g = masks[c][i]
                    if s is not None and g.sum() > 100:
                        inter = float((s & g).sum())
                        scores[m][c].append((inter / max(1, (s | g).sum()), inter / max(1, s.sum()), inter / g.sum()))
    paths = {}
    out_dir.mkdir(parents=True, exist_ok=True)
    for m in methods:
        rows = []
        for i in frames:
            tiles = []
            for c in range(len(names)):
                im = images[i][c].copy()
                s = shown[m][i][c]
                if s is not None:
                    im[s] = (0.45 * im[s] + np.array([0, 0, 140])).astype(np.uint8)
                    cnt, _ = cv2.findContours(s.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
                    cv2.drawContours(im, cnt, -1, (0, 255, 255), 1)
                im = cv2.resize(im, (180, 320), interpolation=cv2.INTER_AREA)
                cv2.putText(im, f"{names[c]} f{i}", (5, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1)
                tiles.append(im)
            rows.append(np.hstack(tiles))
        p = out_dir / f"{name}_real_{m}.png"
        cv2.imwrite(str(p), np.vstack(rows))
        paths[m] = str(p)
    res: dict = {"overlays": paths}
    if masks is not None:
        res["mask_iou"] = {}
        for m in methods:
            per = {}
            for c, n in enumerate(names):
                v = np.asarray(scores[m][c], float).reshape(-1, 3)
                per[n] = {
                    "iou_mean": float(v[:, 0].mean()),
                    "iou_p10": float(np.percentile(v[:, 0], 10)),
                    "precision": float(v[:, 1].mean()),
                    "recall": float(v[:, 2].mean()),
                    "n": len(v),
                }
            allv = np.concatenate([np.asarray(scores[m][c], float).reshape(-1, 3) for c in range(len(names))])
            per["all"] = {
                "iou_mean": float(allv[:, 0].mean()),
                "iou_p10": float(np.percentile(allv[:, 0], 10)),
                "precision": float(allv[:, 1].mean()),
                "recall": float(allv[:, 2].mean()),
                "n": len(allv),
            }
            res["mask_iou"][m] = per
    return res


def mask_table(mask_iou: dict) -> str:
    """Markdown: per method and camera, IoU mean / p10, precision, recall against the MediaPipe mask."""
    lines = ["| method | camera | IoU mean | IoU p10 | precision | recall |", "|---|---|---|---|---|---|"]
    for m, per in mask_iou.items():
        for cam, v in per.items():
            lines.append(
                f"| {m} | {cam} | {v['iou_mean']:.3f} | {v['iou_p10']:.3f} | {v['precision']:.3f} | {v['recall']:.3f} |"
            )
    return "\n".join(lines)


def real_holdout(out: Path, seed: int = 0, pair=(1, 2, 3)) -> float | None:
    """``ambicap evaluate`` on the real sequence, cameras ``pair[:2]`` tracked, ``pair[2]`` held out (numbers
    1-4; default cam01 + cam02 tracked, cam_03 held out): its held-out IoU."""
    import contextlib
    import io

    from ambicap.cli import main as cli_main
    from ambicap.io.multicam import real_sequence_path

    p = real_sequence_path()
    args = ["evaluate", "--calib", str(p / "calibration" / "Calib.toml"), "--videos"]
    args += [str(p / "videos" / f"cam0{i}.mp4") for i in pair]
    args += ["--holdout", f"cam_0{pair[2]}", "--no-video", "--out", str(out), "--seed", str(seed)]
    with contextlib.redirect_stdout(io.StringIO()):
        cli_main(args)
    run = json.loads((out / "run.json").read_text())
    return run.get("holdout_iou") or (run.get("summary") or {}).get("holdout_iou")


def holdout_vs_person_mask(out: Path, held: int) -> float:
    """Median over frames of the IoU of a run's model (``out/states.csv``), projected into camera ``held``
    (1-4), with that camera's MediaPipe person mask: the held-out check without our own segmentation."""
    from ambicap.body import BodyDimensions, BodyModel
    from ambicap.io.tables import read_states_csv
    from ambicap.likelihood import projected_mask
    from ambicap.pipeline import extractor_for_inputs

    inp = _real_inputs()
    names = list(inp.camera_names)
    camera = extractor_for_inputs(inp, [names[held - 1]]).rig[0]
    raw = {n: [] for n in names}
    for _, _, images in inp:
        for n in names:
            raw[n].append(images[n])
    inp.close()
    cfg = CueConfig()
    sizes = [working_size((raw[n][0].shape[1], raw[n][0].shape[0]), cfg.working_box) for n in names]
    masks = person_masks(raw, names, sizes, results_dir())[held - 1]
    run = json.loads((out / "run.json").read_text())
    model = BodyModel(BodyDimensions.from_dict(run["model"]["dimensions"]), run["model"]["kind"])
    frames, _, states, _ = read_states_csv(out / "states.csv")
    ious = []
    for f, st in zip(frames, states):
        if not np.all(np.isfinite(st)):
            continue
        m = projected_mask(model, st, camera) > 0
        g = masks[int(f)]
        if g.shape != m.shape:
            g = cv2.resize(g.astype(np.uint8), m.shape[::-1], interpolation=cv2.INTER_NEAREST) > 0
        if g.sum() > 100:
            ious.append(float((m & g).sum() / (m | g).sum()))
    return float(np.median(ious)) if ious else float("nan")


def table(results: dict, methods) -> str:
    """Markdown table: per scene, per method IoU mean / p10."""
    head = "| scene | " + " | ".join(f"{m} mean | {m} p10" for m in methods) + " |"
    lines = [head, "|---|" + "---|---|" * len(methods)]
    for s, r in results.items():
        cells = []
        for m in methods:
            v = r.get(m, {})
            cells += [
                "-" if v.get("iou_mean") is None else f"{v['iou_mean']:.3f}",
                "-" if v.get("iou_p10") is None else f"{v['iou_p10']:.3f}",
            ]
        lines.append(f"| {s} | " + " | ".join(cells) + " |")
    return "\n".join(lines)

"""``ambicap track``: inputs -> cues -> tracker -> outputs, written as the run goes.

One pass over the synchronised frames of a :class:`~ambicap.io.MultiCameraInput`:

1. background: the scene's empty frames when there are some, else learned
   from ``background_frames`` frames spread over the clip (a second,
   skipping read of the files; live cameras bootstrap from their first frames);
2. per frame, :class:`~ambicap.cues.CueExtractor` (silhouettes, skin blobs,
   labelled 3D head/hands), :class:`~ambicap.tracker.Tracker` (IK, likelihood,
   filter), the estimate fed back to the blob tracker;
3. ``joints.csv``, ``states.csv``, TRC, BVH rows flushed per frame, overlay
   videos (unless ``no_video``), ``run.json`` rewritten every 25 frames and at
   the end, ``trajectories.png`` at the end.

With ``holdout`` a camera is left out of tracking and used to measure the
result: its silhouette comes from a cue front end of its own, and the IoU
between it and the model projected with the estimate is written per frame to
``holdout.csv``. ``realtime`` drops frames whenever processing falls behind
the input's frame rate (their rows stay empty).
"""

from __future__ import annotations

import csv
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from ambicap import __version__
from ambicap.cameras import CameraRig
from ambicap.cues import CueConfig, CueExtractor
from ambicap.io import BvhWriter, InputError, JointsWriter, MultiCameraInput, RunLog, StatesWriter, TrcWriter
from ambicap.likelihood import projected_mask
from ambicap.viz import OverlayWriter, plot_trajectories

from .tracker import Tracker, TrackerConfig

log = logging.getLogger("ambicap")


@dataclass
class RunSummary:
    """What a tracking run did (also written to run.json)."""

    out_dir: Path
    n_frames: int = 0
    n_estimated: int = 0
    n_unreliable: int = 0
    unreliable_frames: list = field(default_factory=list)
    n_dropped: int = 0
    fps: float = 0.0
    stage_ms: dict = field(default_factory=dict)
    holdout_iou: float | None = None

    def lines(self) -> list[str]:
        out = [
            f"frames tracked  {self.n_estimated} of {self.n_frames} with an estimate"
            + (f", {self.n_dropped} dropped to keep up" if self.n_dropped else ""),
            f"speed           {self.fps:.1f} frames/s",
            "per stage       " + ", ".join(f"{k} {v:.1f} ms" for k, v in self.stage_ms.items()),
            f"unreliable      {self.n_unreliable} frame(s)"
            + (f": {_ranges(self.unreliable_frames)}" if self.unreliable_frames else ""),
        ]
        if self.holdout_iou is not None:
            out.append(f"held-out IoU    {self.holdout_iou:.3f} (median over frames)")
        out.append(f"results in      {self.out_dir}")
        return out


def _ranges(frames: list[int], limit: int = 12) -> str:
    if not frames:
        return ""
    runs, start, prev = [], frames[0], frames[0]
    for f in frames[1:] + [None]:
        if f is not None and f == prev + 1:
            prev = f
            continue
        runs.append(f"{start}" if start == prev else f"{start}-{prev}")
        if f is not None:
            start = prev = f
    text = ", ".join(runs[:limit])
    return text + (f" and {len(runs) - limit} more" if len(runs) > limit else "")


def _spread_frames(inp: MultiCameraInput, reopen, n: int) -> list[list[np.ndarray]] | None:
    """``n`` frames per camera spread over the whole of a file input, read by a second, skipping pass."""
    # Spread over the whole clip, not only the frames asked for: a person who
    # stands still through a short range would otherwise become background.
    total = getattr(inp, "common_length", None) or inp.n_frames
    if reopen is None or total is None or total < 2:
        return None
    step = max(1, total // n)
    # The same inputs again: their warnings were already given once.
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        second = reopen(slice(0, total, step))
    finally:
        log.setLevel(level)
    per_cam: list[list[np.ndarray]] = [[] for _ in inp.camera_names]
    try:
        for _, _, images in second:
            for c, name in enumerate(inp.camera_names):
                if images.get(name) is not None:
                    per_cam[c].append(images[name])
    finally:
        second.close()
    return per_cam


def _extractor(inp: MultiCameraInput, names: list[str], fps: float, background_frames: int, learned):
    rig = CameraRig([inp.rig[n] for n in names])
    # Padded frames have the calibration's size; others their own.
    sizes = [inp.rig[n].size if inp.pad_to_calibration else inp.image_sizes[n] for n in names]
    ex = CueExtractor(rig, CueConfig(bayer=inp.bayer, fps=fps), footage_sizes=sizes)
    bgs = {n: inp.backgrounds[n] for n in names if n in inp.backgrounds}
    for n, img in bgs.items():
        ex.set_background(n, img)
    missing = [n for n in names if n not in bgs]
    if missing and learned is not None:
        ex.learn_background([learned[inp.camera_names.index(n)] if n in missing else None for n in names])
    return ex


def track(
    inp: MultiCameraInput,
    out_dir,
    config: TrackerConfig | None = None,
    *,
    no_video: bool = False,
    realtime: bool = False,
    holdout: str | None = None,
    background_frames: int = 25,
    progress: bool = True,
    name: str = "ambicap",
    reopen=None,
) -> RunSummary:
    """Track every frame of ``inp`` and write the results to ``out_dir``.

    Parameters
    ----------
    inp : opened inputs (:func:`ambicap.io.open_inputs`).
    out_dir : output folder (created).
    config : tracker settings.
    no_video : skip the overlay videos.
    realtime : drop frames when processing falls behind the input rate.
    holdout : a camera name to leave out of tracking and evaluate on.
    background_frames : frames spread over the clip to learn the background from
        when the input has no empty frames.
    progress : show a progress bar.
    name : base name of the TRC and BVH files.
    reopen : ``reopen(frames: slice) -> MultiCameraInput`` opening the same
        inputs again, used to learn the background from frames spread over
        the clip (None: bootstrap from the first frames of the stream).

    Returns
    -------
    RunSummary
    """
    cfg = config or TrackerConfig()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = list(inp.camera_names)
    if holdout is not None:
        if holdout not in names:
            raise InputError(f"holdout camera {holdout!r} is not one of the cameras {names}", field="holdout")
        names = [n for n in names if n != holdout]
    if len(names) < 2:
        raise ValueError(f"tracking needs at least 2 cameras, got {names}")

    learned = None
    if any(n not in inp.backgrounds for n in inp.camera_names):
        log.info("no empty background frames: learning the background from %d frames of the clip", background_frames)
        learned = _spread_frames(inp, reopen, background_frames)
    ex = _extractor(inp, names, inp.fps, background_frames, learned)
    ex_hold = _extractor(inp, [holdout], inp.fps, background_frames, learned) if holdout else None
    tracker = Tracker(ex.rig, inp.fps, cfg)
    model = tracker.model

    run = RunLog(
        out / "run.json",
        software=f"ambicap {__version__}",
        inputs=inp.sources,
        cameras=names,
        holdout=holdout,
        parameters=cfg.as_dict(),
        no_video=no_video,
        realtime=realtime,
        model={"kind": model.kind, "dof_names": list(model.dof_names), "dimensions": model.dimensions.as_dict()},
    )
    joints_w = JointsWriter(out / "joints.csv")
    states_w = StatesWriter(out / "states.csv", model.dof_names)
    trc_w = TrcWriter(out / f"{name}.trc", inp.fps)
    bvh_w = BvhWriter(out / f"{name}.bvh", model, inp.fps)
    all_rig = CameraRig([inp.rig[n] for n in inp.camera_names])
    # Overlays at about 640 px on the long side: full-HD videos cost more to
    # encode than the tracking itself.
    scale = min(1.0, 640.0 / max(max(c.size) for c in all_rig))
    overlay = None if no_video else OverlayWriter(out, all_rig, inp.fps, scale=scale, bayer=inp.bayer)
    hold_f = open(out / "holdout.csv", "w", newline="") if holdout else None
    hold_csv = csv.writer(hold_f) if hold_f else None
    if hold_csv:
        hold_csv.writerow(["frame", "time_s", "iou"])

    summary = RunSummary(out)
    stage_tot: dict[str, float] = {}
    all_joints, all_times, ious = [], [], []
    wall0 = time.perf_counter()
    bar = tqdm(total=inp.n_frames, desc="tracking", unit="frame", disable=not progress)
    status = "failed"
    try:
        for index, t, images in inp:
            summary.n_frames += 1
            bar.update(1)
            behind = realtime and (time.perf_counter() - wall0) > (summary.n_frames / inp.fps)
            step = None
            if behind:
                summary.n_dropped += 1
            else:
                t0 = time.perf_counter()
                cues = ex.process([images.get(n) for n in names], t=t)
                t1 = time.perf_counter()
                step = tracker.step(cues.silhouettes, cues.hypotheses)
                stage_tot["cues"] = stage_tot.get("cues", 0.0) + 1e3 * (t1 - t0)
                for k, v in step.timings.items():
                    key = k.removesuffix("_ms")
                    stage_tot[key] = stage_tot.get(key, 0.0) + v
                if step.state is not None:
                    j = step.joints
                    ex.feedback(j[2], j[6], j[10])
            t2 = time.perf_counter()
            est = step is not None and step.state is not None
            n_ok = sum(images.get(n) is not None for n in names)
            joints_w.write(index, t, step.joints if est else None, step.confidence if est else None, n_ok)
            states_w.write(index, t, step.state if est else None)
            trc_w.write(index, t, step.joints if est else None)
            bvh_w.write(step.state if est else None)
            if est:
                summary.n_estimated += 1
                all_joints.append(step.joints)
                all_times.append(t)
                if step.unreliable:
                    summary.n_unreliable += 1
                    summary.unreliable_frames.append(index)
            if hold_csv is not None:
                iou = ""
                if est:
                    hc = ex_hold.process([images.get(holdout)], t=t)
                    sil = hc.silhouettes[0]
                    if sil is not None:
                        pm = projected_mask(model, step.state, ex_hold.rig[0]) > 0
                        fg = sil > 0.5
                        union = np.count_nonzero(pm | fg)
                        iou = np.count_nonzero(pm & fg) / union if union else ""
                        if iou != "":
                            ious.append(iou)
                hold_csv.writerow([index, f"{t:.4f}", f"{iou:.4f}" if iou != "" else ""])
                hold_f.flush()
            if overlay is not None:
                overlay.write(
                    index,
                    images,
                    skeleton=step.joints if est else None,
                    label=("" if est else "no estimate") + (" unreliable" if est and step.unreliable else ""),
                )
            stage_tot["output"] = stage_tot.get("output", 0.0) + 1e3 * (time.perf_counter() - t2)
            run.frame_done()
            done = max(1, summary.n_frames - summary.n_dropped)
            bar.set_postfix(fps=f"{summary.n_frames / (time.perf_counter() - wall0):.1f}", refresh=False)
            run.update(
                frames=summary.n_frames,
                estimated=summary.n_estimated,
                stage_ms={k: v / done for k, v in stage_tot.items()},
            )
        status = "complete"
    except KeyboardInterrupt:
        status = "interrupted"
        raise
    finally:
        bar.close()
        elapsed = time.perf_counter() - wall0
        done = max(1, summary.n_frames - summary.n_dropped)
        summary.fps = summary.n_frames / elapsed if elapsed > 0 else 0.0
        summary.stage_ms = {k: v / done for k, v in stage_tot.items()}
        if ious:
            summary.holdout_iou = float(np.median(ious))
        for w in (joints_w, states_w, trc_w, bvh_w):
            w.close()
        if overlay is not None:
            overlay.close()
        if hold_f:
            hold_f.close()
        if all_joints:
            try:
                plot_trajectories(np.array(all_joints), np.array(all_times), out / "trajectories.png")
            except Exception as exc:  # a plot must never cost the results
                log.warning("could not draw trajectories.png: %s", exc)
        run.update(
            frames=summary.n_frames,
            estimated=summary.n_estimated,
            unreliable=summary.unreliable_frames,
            dropped=summary.n_dropped,
            fps=summary.fps,
            stage_ms=summary.stage_ms,
            holdout_iou=summary.holdout_iou,
            input_stats=inp.summary(),
        )
        run.close(status)
    return summary


def run_cues(
    inp: MultiCameraInput,
    out_dir,
    *,
    reopen=None,
    background_frames: int = 25,
    overlays: bool = True,
    progress: bool = True,
) -> dict:
    """The cue front end alone (``ambicap cues``): overlays and hypotheses, written as the run goes.

    Writes ``overlays/<camera>/%06d.png`` (:func:`ambicap.cues.debug.draw_overlay`),
    ``hypotheses.csv`` (:data:`ambicap.cues.debug.HYPOTHESIS_COLUMNS`, every
    hypothesis of every frame, best first) and ``timings.csv`` (ms per stage).

    Returns
    -------
    dict with ``n_frames``, ``cameras``, ``detection`` (fraction of frames whose
    best hypothesis has a head, at least one hand) and ``timing_ms`` (median per stage).
    """
    from ambicap.cues.debug import HYPOTHESIS_COLUMNS, draw_overlay, hypothesis_row

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = list(inp.camera_names)
    learned = None
    if any(n not in inp.backgrounds for n in names):
        log.info("no empty background frames: learning the background from %d frames of the clip", background_frames)
        learned = _spread_frames(inp, reopen, background_frames)
    ex = _extractor(inp, names, inp.fps, background_frames, learned)
    n = det_head = det_hand = 0
    timings: list[dict] = []
    keys: list[str] | None = None
    with open(out / "hypotheses.csv", "w", newline="") as fh, open(out / "timings.csv", "w", newline="") as ft:
        hyp_csv, time_csv = csv.writer(fh), csv.writer(ft)
        hyp_csv.writerow(HYPOTHESIS_COLUMNS)
        for index, t, images in tqdm(inp, total=inp.n_frames, desc="cues", unit="frame", disable=not progress):
            cues = ex.process([images.get(c) for c in names], t=t)
            n += 1
            for rank, h in enumerate(cues.hypotheses):
                hyp_csv.writerow(hypothesis_row(index, rank, h))
            best = cues.best
            det_head += best is not None and best.head is not None
            det_hand += best is not None and (best.l_hand is not None or best.r_hand is not None)
            if keys is None:
                keys = sorted(cues.timings)
                time_csv.writerow(["frame"] + [f"{k}_ms" for k in keys])
            time_csv.writerow([index] + [f"{cues.timings.get(k, float('nan')):.3f}" for k in keys])
            timings.append(cues.timings)
            fh.flush()
            ft.flush()
            if overlays:
                for c, name in enumerate(names):
                    if cues.images[c] is None:
                        continue
                    d = out / "overlays" / name
                    d.mkdir(parents=True, exist_ok=True)
                    cv2.imwrite(str(d / f"{index:06d}.png"), draw_overlay(cues.images[c], cues, c, ex.rig))
    if n == 0:
        raise ValueError("the inputs delivered no frame")
    return {
        "n_frames": n,
        "cameras": names,
        "detection": {"head": det_head / n, "hand": det_hand / n},
        "timing_ms": {k: float(np.median([tm.get(k, np.nan) for tm in timings])) for k in (keys or [])},
        "out_dir": str(out),
    }

"""``ambicap track``: inputs -> :class:`~ambicap.Pipeline` -> collectors, written as the run goes.

One pass over the synchronised frames of a :class:`~ambicap.io.MultiCameraInput`:

1. background: the input's empty frames when there are some, else learned
   from ``background_frames`` frames spread over the clip (a second,
   skipping read of the files, :func:`ambicap.pipeline.background_samples_of`;
   live cameras bootstrap from their first frames);
2. the body size, decided before the pipeline is built (:mod:`ambicap.pipeline`): from frames
   spread over a file clip, or from a live input's first second, read ahead and then tracked
   like the others (:class:`~ambicap.pipeline.ReplayingInput`);
3. per frame, the pipeline's step (cues, IK, likelihood, filter, feedback);
4. every frame handed to the collectors (:mod:`ambicap.app.collectors`):
   ``joints.csv``, ``states.csv``, ``confidence.csv``, TRC, BVH rows flushed per frame, overlay
   videos (unless ``no_video``), ``run.json`` rewritten every 25 frames and at
   the end, ``trajectories.png`` at the end, and those given in ``collect``.

With ``oracle`` (a folder such as a scene's ``groundtruth/``) the image cues are
replaced by the silhouettes and head/hand positions read from it
(:class:`ambicap.cues.oracle.OracleCues`, ``oracle_noise`` m of Gaussian noise
seeded from the tracker's seed), to measure the estimator apart from the cues.

Before any work, every argument is checked, each check in one place: the settings by their
sections (:mod:`ambicap.app.config`), the held-out camera (:func:`tracked_cameras`), the cue mode's
extra (:func:`check_cues_available`) and the particle count against the memory available
(:mod:`ambicap.app.limits`); the command line adds none of its own. A frame counts (``RunSummary.n_frames``,
``frames_written`` of ``run.json``) once every collector has written it;
Ctrl-C and SIGTERM wait for that and end the run with status
``interrupted`` / ``terminated``, every file closed (:mod:`ambicap.app.signals`).
A collector that fails to close (an end-of-run extra such as the plot) is a
warning in the summary and in ``run.json``, never a lost result.
Each collector keeps its own results (the held-out IoU, the smoothing): the loop
gathers them after the collector opens and after it closes
(:meth:`~ambicap.app.RunSummary.gather`) into ``run.json`` and the printed summary.
An output folder that fills up or stops accepting writes ends the run with status
``failed`` and an :class:`~ambicap.io.storage.OutputError` (one line naming
the folder and the room needed); every file is first cut back to the frames
counted, and ``run.json`` records the frames each file holds (``files``).

With ``holdout`` a camera is left out of tracking and used to measure the
result (:class:`ambicap.app.HoldoutIoU`, ``holdout.csv``). ``realtime`` drops
frames whenever processing falls behind the input's frame rate (their rows
stay empty). Per-stage milliseconds (:class:`~ambicap.timing.StageTimer`) are
means over the processed frames.
"""

from __future__ import annotations

import csv
import dataclasses
import logging
import time
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from ambicap.cues import CueConfig
from ambicap.cues import learned as learned_cues
from ambicap.filters.smoothing import ButterworthSmoother
from ambicap.io import MultiCameraInput
from ambicap.io.c3d_writer import C3dCollector
from ambicap.io.storage import OutputError, free_bytes, is_output_fault, output_error, repair_outputs
from ambicap.pipeline import Pipeline, ReplayingInput, background_samples_of, extractor_for_inputs
from ambicap.timing import StageTimer
from ambicap.tracker import TrackerConfig

from .collectors import (
    BvhCollector,
    Collector,
    ConfidenceCollector,
    FrameRecord,
    JointsCollector,
    OverlayCollector,
    PersonCollector,
    RunContext,
    RunLogCollector,
    StatesCollector,
    TrajectoryPlot,
    TrcCollector,
)
from .config import MissingExtraError, RunConfig, SettingError, check_background_frames, recorded_config
from .limits import check_particle_memory
from .signals import RunTerminated, StopSignals, stop_signals
from .smoothing import SmoothingCollector
from .summary import RunSummary
from .warmup import ensure_compiled

log = logging.getLogger("ambicap")

#: default cutoff of the end-of-run smoother, Hz (Pose2Sim's)
DEFAULT_CUTOFF_HZ = 6.0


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
    collect: Sequence[Collector] = (),
    oracle=None,
    oracle_noise: float = 0.0,
    smooth: bool | None = None,
    smooth_cutoff: float = DEFAULT_CUTOFF_HZ,
    c3d: bool = True,
    marker_names: str = "ambicap",
    cues: str | CueConfig = "auto",
    detector=None,
    run_config: RunConfig | None = None,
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
    collect : more collectors (:class:`~ambicap.app.collectors.Collector`), given every
        frame after the built-in writers.
    oracle : folder of silhouettes and head/hand positions to use instead of the image cues
        (:class:`~ambicap.cues.oracle.OracleCues`), or None.
    oracle_noise : standard deviation of the noise added to the oracle's positions, m.
    c3d : also write ``<name>.c3d`` (:class:`~ambicap.io.c3d_writer.C3dCollector`).
    marker_names : names of the TRC and C3D markers: "ambicap" (the 17 keypoints) or "pose2sim"
        (Pose2Sim's HALPE_26 markers where its model expects them, :func:`ambicap.io.pose2sim.marker_points`).
    smooth : at the end of a complete run, smooth the states with a zero-phase Butterworth low-pass
        and rewrite joints, states, TRC and BVH from them (:mod:`ambicap.app.smoothing`); None (default):
        on for files, off for live cameras (``inp.live``).
    smooth_cutoff : the low-pass cutoff, Hz (default 6, as Pose2Sim); at or above the Nyquist frequency of
        the input rate the outputs stay raw, with a warning.
    cues : the cue mode, "auto" (default: "both" where MediaPipe imports, else "paper", with an INFO
        line saying which), "paper", "learned" or "both" (:mod:`ambicap.cues.learned`; the mode that
        ran is recorded in ``run.json``); "learned" and "both" need MediaPipe (``make install-learned``)
        unless ``detector`` is given. A :class:`~ambicap.cues.CueConfig` sets every cue option
        (its ``fps`` and, when None, ``bayer`` are taken from the input).
    detector : the 2D keypoint detector of those modes (None: MediaPipe Pose).
    run_config : the :class:`~ambicap.app.config.RunConfig` these arguments come from
        (:meth:`~ambicap.app.config.RunConfig.track_arguments`), for the settings that do not reach
        track() (cameras, frames, synchronisation, extra outputs). ``run.json``'s ``config`` records
        every section as the run used it (:func:`~ambicap.app.config.recorded_config`), which
        ``ambicap track --config RUN/run.json`` reads back.

    Returns
    -------
    RunSummary
    """
    cfg = config or TrackerConfig()
    if isinstance(cues, CueConfig):
        cue_config = dataclasses.replace(cues, bayer=cues.bayer or inp.bayer, fps=inp.fps)
    else:
        cue_config = CueConfig(bayer=inp.bayer, fps=inp.fps, cues=cues)  # ValueError naming a wrong mode
    if oracle is not None and cue_config.cues == "auto":
        cue_config = dataclasses.replace(cue_config, cues="paper")  # the oracle replaces the image cues
    if smooth is None:
        smooth = not inp.live
    record = dict(
        no_video=no_video,
        realtime=realtime,
        holdout=holdout,
        background_frames=background_frames,
        oracle=oracle,
        oracle_noise=oracle_noise,
        smooth=smooth,
        smooth_cutoff=smooth_cutoff,
        c3d=c3d,
        marker_names=marker_names,
    )
    # Every check before any work, each in one place: the settings' own (their sections, as run.json
    # records them: background_frames, oracle_noise, marker_names, the cutoff), then those of the inputs.
    recorded_config(run_config, cfg, cue_config, **record)
    smoother = ButterworthSmoother(cutoff_hz=smooth_cutoff)
    check_cues_available(cue_config.cues, detector)
    names = tracked_cameras(inp.camera_names, holdout)
    check_particle_memory(cfg, len(names))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ensure_compiled(track)  # a first run's frame rate is the tracker's, not numba's compiler's
    with stop_signals() as signals:
        return _track(
            inp,
            out,
            cfg,
            names,
            signals,
            no_video=no_video,
            realtime=realtime,
            holdout=holdout,
            background_frames=background_frames,
            progress=progress,
            name=name,
            reopen=reopen,
            collect=collect,
            oracle=oracle,
            oracle_noise=oracle_noise,
            smoother=smoother if smooth else None,
            c3d=c3d,
            marker_names=marker_names,
            cue_config=cue_config,
            detector=detector,
            record=lambda cues: recorded_config(run_config, cfg, cues, **record).to_dict(),
        )


def _track(
    inp: MultiCameraInput,
    out: Path,
    cfg: TrackerConfig,
    names: list[str],
    signals: StopSignals,
    *,
    no_video: bool,
    realtime: bool,
    holdout: str | None,
    background_frames: int,
    progress: bool,
    name: str,
    reopen,
    collect: Sequence[Collector],
    oracle,
    oracle_noise: float,
    smoother: ButterworthSmoother | None,
    c3d: bool,
    marker_names: str = "ambicap",
    cue_config: CueConfig | None = None,
    detector=None,
    record=None,
) -> RunSummary:
    """:func:`track` once its arguments are checked, with Ctrl-C and SIGTERM handled by ``signals``."""
    samples = None
    source = None
    if oracle is not None:
        from ambicap.cues.oracle import OracleCues

        source = OracleCues(oracle, noise_m=oracle_noise, seed=cfg.seed)
    elif any(n not in inp.backgrounds for n in inp.camera_names):
        samples = background_samples_of(inp, reopen, background_frames)
    # A live input's body size comes from its first second, read ahead: the loop tracks those frames first.
    frames = ReplayingInput(inp)
    pipeline = Pipeline.from_inputs(
        frames,
        cfg,
        cue_config,
        cameras=names,
        background_samples=samples,
        cue_source=source,
        reopen=reopen,
        detector=detector,
    )

    summary = RunSummary(
        out, cues="oracle" if oracle is not None else pipeline.cue_config.cues, unreliable_below=cfg.unreliable_below
    )
    collectors: list[Collector] = [JointsCollector(), StatesCollector(), TrcCollector(marker_names), BvhCollector()]
    collectors += [ConfidenceCollector(), PersonCollector()]
    if c3d:
        collectors.append(C3dCollector(marker_names=marker_names))
    # run.json has these entries in every run: the collector, where it runs, gives its own results
    summary.entries.update(smoothing={"method": "none", "applied": False}, holdout_iou=None)
    if smoother is not None:
        # after the four writers: it rewrites their files once they are closed
        collectors.append(SmoothingCollector(smoother, marker_names=marker_names))
    if not no_video:
        collectors.append(OverlayCollector())
    if holdout is not None:
        # The one evaluation tool of the run loop, imported only when asked for.
        from ambicap.app.holdout import HoldoutIoU

        collectors.append(HoldoutIoU(holdout))
    collectors += [TrajectoryPlot(smoother=smoother), *collect]
    # Last: it writes the per-frame figures and, at the end, the results the others gave the summary.
    run_log = RunLogCollector(config=record(pipeline.cue_config) if record is not None else None)

    timer = StageTimer()
    context = RunContext(out, inp, pipeline, name, holdout, samples, no_video, realtime, summary, timer)
    summary.status = "failed"
    opened: list[Collector] = []
    free_at_start = free_bytes(out)
    try:
        for c in [*collectors, run_log]:
            c.open(context)
            opened.append(c)
            summary.gather(c)
    except BaseException as exc:
        summary.status, summary.message = _stopped(exc)
        fault = _output_fault(exc, out, summary, inp, free_at_start)
        _close_all(opened, summary)
        if fault is not None:
            raise fault from exc
        raise

    wall0 = time.perf_counter()
    bar = tqdm(total=inp.n_frames, desc="tracking", unit="frame", disable=not progress)
    try:
        for index, t, images in frames:
            bar.update(1)
            behind = realtime and (time.perf_counter() - wall0) > ((summary.n_frames + 1) / inp.fps)
            step = None
            if not behind:
                step = pipeline.step(images, t, index)
                for k, v in step.timings.items():
                    timer.add(k.removesuffix("_ms"), v)
            frame = FrameRecord(index, t, images, step, sum(images.get(n) is not None for n in names))
            # A frame is counted once every collector has it: Ctrl-C and SIGTERM wait for the end of the block.
            with signals.deferred():
                with timer("output"):
                    for c in collectors:
                        c.write(frame)
                summary.n_frames += 1
                summary.n_dropped += int(behind)
                if frame.estimated:
                    summary.n_estimated += 1
                    summary.confidences.append(float(step.confidence))
                    if step.unreliable:
                        summary.n_unreliable += 1
                        summary.unreliable_frames.append(index)
                run_log.write(frame)
            bar.set_postfix(fps=f"{summary.n_frames / (time.perf_counter() - wall0):.1f}", refresh=False)
        summary.status = "complete"
    except BaseException as exc:
        summary.status, summary.message = _stopped(exc)
        fault = _output_fault(exc, out, summary, inp, free_at_start)
        if fault is not None:
            raise fault from exc  # after the files are closed and cut back (finally)
        raise
    finally:
        bar.close()
        elapsed = time.perf_counter() - wall0
        summary.fps = summary.n_frames / elapsed if elapsed > 0 else 0.0
        summary.stage_ms = summary.per_frame_ms(timer)
        for camera, n in pipeline.extractor.detection_failures.items():
            summary.warnings.append(f"keypoint detection failed on {n} frame(s) of {camera}; they used the other cues")
        _close_all(opened, summary)
    return summary


def _stopped(exc: BaseException) -> tuple[str, str | None]:
    """The run's status and message after ``exc`` ended it."""
    if isinstance(exc, RunTerminated):
        return "terminated", str(exc)
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted", None
    return "failed", f"{type(exc).__name__}: {exc}"


def _output_fault(exc: BaseException, out: Path, summary: RunSummary, inp, free_at_start) -> OutputError | None:
    """The :class:`~ambicap.io.storage.OutputError` of a full or unwritable ``out`` (None for other errors).

    It becomes the run's message, and marks the summary so that :func:`_close_all` cuts the files back.
    """
    if isinstance(exc, OutputError):
        fault = exc
    elif is_output_fault(exc):
        assert isinstance(exc, OSError)
        fault = output_error(exc, out, summary.n_frames, inp.n_frames if not inp.live else None, free_at_start)
    else:
        return None
    summary.message = str(fault)
    summary.files = {}  # filled by _close_all: the frames each file holds
    return fault


def _close_all(collectors: Sequence[Collector], summary: RunSummary) -> None:
    """Close every collector, in order; one that fails is reported in the summary and the others still close.

    After a full or unwritable output folder (``summary.files`` set by :func:`_output_fault`), the files
    are cut back to the frames counted before ``run.json``, closed last, says so
    (:func:`ambicap.io.storage.repair_outputs`).
    """
    short: list[Collector] = []  # those that could not finish for want of room or rights
    for c in collectors:
        if isinstance(c, RunLogCollector) and summary.files is not None:
            notes = _repair(summary)
            # cutting back and removing what was cut off made room: a file written whole at close
            # (the C3D) gets one more try
            for d in short:
                try:
                    d.close(summary)
                except Exception as exc:
                    notes.append(f"{type(d).__name__} could not finish: {type(exc).__name__}: {exc}")
                    continue
                notes = list(dict.fromkeys(notes + _repair(summary)))
            summary.warnings += notes
        try:
            c.close(summary)
            summary.gather(c)
        except Exception as exc:  # an output that cannot be finished must not cost the others
            if summary.files is not None and is_output_fault(exc):
                short.append(c)  # the run already failed for this reason
                continue
            text = f"{type(c).__name__} could not finish: {type(exc).__name__}: {exc}"
            log.warning("%s", text)
            summary.warnings.append(text)


def _repair(summary: RunSummary) -> list[str]:
    """Cut the files of a failed run back to its frames; record what each holds; the lines to warn."""
    summary.files, notes = repair_outputs(summary.out_dir, summary.n_frames)
    return notes


def tracked_cameras(cameras: Sequence[str], holdout: str | None) -> list[str]:
    """The cameras that track: ``cameras`` but the held-out one, at least 2.

    Raises :class:`~ambicap.app.config.SettingError` (field ``holdout``) for a held-out camera that is not
    one of ``cameras`` or that leaves fewer than 2, ValueError for fewer than 2 cameras in all.
    """
    names = list(cameras)
    if holdout is None:
        if len(names) < 2:
            raise ValueError(f"tracking needs at least 2 cameras, got {names}")
        return names
    if holdout not in names:
        raise SettingError("holdout", f"camera {holdout!r} is not one of the cameras {names}")
    tracked = [n for n in names if n != holdout]
    if len(tracked) < 2:
        raise SettingError("holdout", f"{holdout} leaves {len(tracked)} camera(s) to track with; tracking needs 2")
    return tracked


def check_cues_available(cues: str, detector=None) -> None:
    """Raise :class:`~ambicap.app.config.MissingExtraError` (field ``cues``) when the cue mode ``cues`` needs
    MediaPipe (``learned``, ``both``, without a ``detector`` of its own) and it is not installed."""
    if cues not in ("learned", "both") or detector is not None:
        return
    try:
        learned_cues.require_learned()
    except ImportError as exc:
        raise MissingExtraError("cues", str(exc).removeprefix("--cues ")) from None


def open_for_tracking(
    *,
    scene=None,
    calib=None,
    videos=None,
    cameras=None,
    background=None,
    frames=None,
    bayer: str | None = None,
):
    """Open inputs as ``ambicap track`` does, and a ``reopen`` for learning the background.

    The arguments are those of :func:`ambicap.io.open_inputs` (a scene folder, or a
    calibration file with videos). Frames of "cropped" cameras (a few pixels of encoder
    padding) are padded back to the calibration's size so that every later stage sees one
    size. ``bayer``: the inputs are raw Bayer frames of this pattern.

    Returns
    -------
    (inp, reopen) : the opened :class:`~ambicap.io.MultiCameraInput` (close it) and
        ``reopen(frames: slice)`` opening the same inputs again.
    """
    from ambicap.io import open_inputs

    kwargs = dict(
        scene=scene, calib=calib, videos=videos, cameras=cameras, background=background, pad_to_calibration=True
    )
    inp = open_inputs(frames=frames, **kwargs)
    if bayer:
        inp.bayer = bayer

    return inp, (lambda selection: open_inputs(frames=selection, **kwargs))


def track_files(out_dir, config: TrackerConfig | None = None, *, inputs: dict, **options) -> RunSummary:
    """Open ``inputs`` (the keyword arguments of :func:`open_for_tracking`), :func:`track` them, close them.

    ``options`` go to :func:`track` (``no_video``, ``holdout``, ``collect``, ...).
    """
    inp, reopen = open_for_tracking(**inputs)
    try:
        return track(inp, out_dir, config, reopen=reopen, **options)
    finally:
        inp.close()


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

    check_background_frames(background_frames)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = list(inp.camera_names)
    samples = None
    if any(n not in inp.backgrounds for n in names):
        samples = background_samples_of(inp, reopen, background_frames)
    ex = extractor_for_inputs(inp, names, background_samples=samples)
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

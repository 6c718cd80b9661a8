"""The ``ambicap`` command line: one subcommand per job.

Every error a user can cause (a wrong path, a broken calibration or BVH file,
a bad option value) ends in a one-line message naming the file, camera or
option, and exit status 2. Anything else is an internal error: one line
``ambicap: internal error: <type>: <message>`` and exit status 1. ``--debug``
(or the environment variable ``AMBICAP_DEBUG=1``) shows the traceback
instead. Ctrl-C exits with 130, SIGTERM with 143, the files written so far
kept and closed (:mod:`ambicap.app.signals`).
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path

from ambicap import __version__
from ambicap.cli_common import (
    _FLAG_SETTINGS,
    CUE_CHOICES,
    EXIT_INTERNAL,
    EXIT_NOT_COMPLETE,
    EXIT_USAGE,
    PERSON_HELP,
    UsageError,
    _check_out_dir,
    _count,
    _person,
    _real,
    _run_config,
    _write_config,
)

log = logging.getLogger("ambicap")


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (usage is in ``--help``)."""

    def error(self, message: str):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


# ---------------------------------------------------------------- calibration
def _cmd_calib(args: argparse.Namespace) -> int:
    from ambicap.cameras import load_calibration, save_calibration

    rig = load_calibration(args.file, units=args.units)
    if args.action == "show":
        print(f"{args.file}: {len(rig)} camera(s)")
        for cam in rig:
            fx, fy, cx, cy = cam.K[0, 0], cam.K[1, 1], cam.K[0, 2], cam.K[1, 2]
            c = cam.center
            print(
                f"  {cam.name:>10s}  {cam.width}x{cam.height}  f=({fx:.1f}, {fy:.1f}) px  "
                f"c=({cx:.1f}, {cy:.1f}) px  centre=({c[0]:+.3f}, {c[1]:+.3f}, {c[2]:+.3f}) m"
            )
        return 0
    if not args.output:
        raise UsageError("calib convert needs an output path")
    save_calibration(rig, args.output)
    print(f"wrote {args.output} ({len(rig)} cameras)")
    return 0


# ---------------------------------------------------------------------- mocap
def _cmd_mocap(args: argparse.Namespace) -> int:
    import numpy as np

    from ambicap.mocap import default_motion_path, fit_clip

    path = Path(args.bvh) if args.bvh else default_motion_path()
    frames = slice(0, args.frames) if args.frames else None
    fit = fit_clip(path, kind=args.model, target_fps=args.fps, frames=frames, progress=True)
    r = fit.residual_mm
    print(
        f"{path.name}: {len(r)} frames at {fit.fps:g} fps, {fit.model.kind} model; fit residual "
        f"mean {np.mean(r):.1f} mm, 95th percentile {np.percentile(r, 95):.1f} mm, max {np.max(r):.1f} mm"
    )
    if args.out:
        from ambicap.io.scene import write_joints_csv, write_states_csv

        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        write_joints_csv(out / "joints.csv", fit.keypoints, fit.times)
        write_states_csv(out / "states.csv", fit.states, fit.times, fit.model.dof_names)
        print(f"wrote {out / 'joints.csv'} (mocap keypoints) and {out / 'states.csv'} (fitted states)")
    return 0


# ---------------------------------------------------------------------- synth
def _parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise UsageError(f"--size must look like 640x480, not {text!r}") from None
    if w < 16 or h < 16:
        raise UsageError(f"--size {text} is too small")
    if w > _MAX_SIDE or h > _MAX_SIDE:
        raise UsageError(f"--size {text} is too large (at most {_MAX_SIDE} pixels a side)")
    return w, h


_DISTRACTORS = ("skin", "occluder", "drop")
_MAX_SIDE = 8192  # px: a rendered frame is held in memory with its depth and label buffers


def _parse_distractors(text: str | None) -> set[str]:
    if not text:
        return set()
    items = {t.strip() for t in text.split(",") if t.strip()}
    unknown = items - set(_DISTRACTORS)
    if unknown:
        raise UsageError(f"unknown distractor(s) {', '.join(sorted(unknown))}; choose from {', '.join(_DISTRACTORS)}")
    return items


def make_scene(args: argparse.Namespace, out: Path, appearance=None) -> Path:
    """The scene options -> :func:`ambicap.synth.recipes.scene_from_mocap` (shared by synth and demo).

    ``appearance``: the subject's :class:`~ambicap.synth.appearance.Appearance` (None: random from ``--seed``).
    """
    size = _parse_size(args.size)
    distractors = _parse_distractors(args.distractors)
    subject = None if args.subject == "mocap" else _parse_subject(args.subject)
    if args.frames < 1:
        raise UsageError("--frames must be positive")

    from ambicap.mocap import default_motion_path
    from ambicap.synth.recipes import scene_from_mocap
    from ambicap.synth.scene import SceneConfig

    config = SceneConfig(
        n_cameras=args.cameras,
        size=size,
        subject=subject,
        appearance=appearance,
        noise_sigma=args.noise,
        blur=0.5 if args.blur else 0.0,
        bayer=args.bayer,
        lighting_drift=0.15 if args.drift else 0.0,
        color_drift=0.08 if args.drift else 0.0,
        skin_distractors="skin" in distractors,
        occluder="box" if "occluder" in distractors else None,
        drop_probability=0.05 if "drop" in distractors else 0.0,
        output="images" if args.bayer else args.format,
        seed=args.seed,
    )
    if args.bayer and args.format == "video":
        log.info("raw Bayer frames are written as PNG images (lossy video would damage the mosaic)")
    motion = Path(args.motion) if args.motion else default_motion_path()
    return scene_from_mocap(
        motion,
        out,
        config,
        kind=args.model,
        frames=args.frames,
        fps=args.fps,
        start_s=args.start or 0.0,
        progress=True,
    )


def _parse_subject(text: str):
    presets = ("default", "tall", "short", "stocky", "slim", "child")
    if text in presets:
        return text
    try:
        height = float(text)
    except ValueError:
        raise UsageError(f"--subject must be mocap, {', '.join(presets)} or a height in metres, not {text!r}") from None
    if not 0.8 <= height <= 2.3:
        raise UsageError(f"--subject height {height} m is implausible (0.8-2.3)")
    return height


def _add_scene_options(p: argparse.ArgumentParser, frames: int, fps: float = 25.0) -> None:
    g = p.add_argument_group("scene")
    g.add_argument("--motion", metavar="BVH", help="mocap clip driving the subject (default: the shipped walk)")
    g.add_argument("--cameras", type=_count(2), default=2, help="number of cameras, 2 or more (default 2)")
    g.add_argument("--frames", type=_count(1), default=frames, help=f"number of frames (default {frames})")
    g.add_argument(
        "--start", type=_real(0.0), default=0.0, help="start time in the clip after its T-pose, s (default 0)"
    )
    g.add_argument("--fps", type=_real(0.0, above=True), default=fps, help=f"video frame rate (default {fps:g})")
    g.add_argument("--size", default="640x480", help="image size WxH (default 640x480)")
    g.add_argument("--model", choices=("full", "upper"), default="full", help="body model fitted to the clip")
    g.add_argument(
        "--subject",
        default="mocap",
        help="rendered body: mocap (the clip's own proportions), default (the tracker's template), "
        "tall, short, stocky, slim, child, or a height in metres (default: mocap)",
    )
    g.add_argument("--noise", type=_real(0.0), default=2.0, help="sensor noise sigma, grey levels (default 2)")
    g.add_argument("--blur", action="store_true", help="motion blur")
    g.add_argument("--bayer", metavar="PATTERN", choices=("BG", "GB", "RG", "GR"), help="write raw Bayer frames")
    g.add_argument("--drift", action="store_true", help="slow lighting drift")
    g.add_argument("--distractors", metavar="LIST", help="comma list of: skin, occluder, drop")
    g.add_argument("--format", choices=("video", "images"), default="video", help="videos/*.mp4 or images/*/")
    g.add_argument("--seed", type=_count(0), default=0, help="random seed, a non-negative integer (default 0)")


def _cmd_synth(args: argparse.Namespace) -> int:
    if args.cameras < 2:
        raise UsageError("--cameras must be 2 or more")
    out = make_scene(args, Path(args.out))
    print(f"wrote scene to {out}")
    return 0


# ---------------------------------------------------------------------- track
def _open_track_inputs(args, run=None):
    """Open the inputs of the command line; ``run`` (a RunConfig) chooses cameras, frames, Bayer pattern, sync."""
    from ambicap.app import open_for_tracking

    if args.scene and (args.calib or args.videos):
        raise UsageError("give either SCENE_DIR or --calib with --videos, not both")
    if not args.scene and not (args.calib and args.videos):
        raise UsageError("give a scene folder, or --calib FILE --videos V1 V2 [...]")
    chosen = (
        run.input_arguments() if run is not None else dict(cameras=args.cameras, frames=args.frames, bayer=args.bayer)
    )
    inp, reopen = open_for_tracking(
        scene=args.scene, calib=args.calib, videos=args.videos, background=args.background, **chosen
    )
    if run is not None:
        sync, offsets_text = run.run.sync, run.run.offsets
    else:
        sync, offsets_text = getattr(args, "sync", None), getattr(args, "offsets", None)
    if not sync and not offsets_text:
        return inp, reopen
    from ambicap.io.sync import estimate_offsets, parse_offsets

    try:
        if offsets_text:
            offsets = parse_offsets(offsets_text, inp.camera_names)
        else:
            found = estimate_offsets(reopen, inp.camera_names, inp.fps, inp.common_length)
            print(found.line())
            offsets, inp.sync = found.offsets, found.describe()
        inp.set_offsets(offsets)
    except BaseException:
        inp.close()
        raise
    print("frame offsets: " + ", ".join(f"{c}={d:+d}" for c, d in offsets.items()))

    def reopen_shifted(selection):
        again = reopen(selection)
        again.set_offsets(offsets)
        return again

    return inp, reopen_shifted


def _cmd_track(args: argparse.Namespace) -> int:
    from ambicap.app import track

    # option errors before any file is opened: the configuration checks every setting; track() checks the
    # rest (the held-out camera, the cue mode's extra, the memory) before it creates the output folder
    rc = _run_config(args)
    if args.write_config:
        return _write_config(rc, args.write_config)
    if args.command == "evaluate" and not rc.run.holdout:
        raise UsageError("evaluate needs --holdout CAMERA (a camera left out of tracking), or [run] holdout")
    options = rc.track_arguments()
    out = Path(args.out) if args.out else (Path(args.scene) / "track" if args.scene else Path("ambicap-track"))
    _check_out_dir(out)
    collect = _extra_collectors(rc)
    inp, reopen = _open_track_inputs(args, rc)
    try:
        print(f"tracking {len(inp.camera_names)} cameras ({', '.join(inp.camera_names)}) at {inp.fps:g} fps -> {out}")
        summary = track(inp, out, reopen=reopen, collect=collect, **options)
    finally:
        inp.close()
    print("\n".join(summary.lines()))
    if args.scene:
        _report_groundtruth(Path(args.scene), out)
    return 0


def _extra_collectors(rc) -> list:
    """The Rerun writer (``[outputs] rrd``, ``--rrd``) of ``ambicap track`` (the C3D is one of ``track()``'s own)."""
    collect: list = []
    if rc.outputs.rrd:
        from ambicap.viz.rerun_view import RerunCollector

        collect.append(RerunCollector())  # says how to install rerun-sdk, before any work, when it is missing
    return collect


def _report_groundtruth(scene_dir: Path, out: Path) -> dict | None:
    """MPJPE of a run against a scene's ground truth, printed; None without it. Never fails the run."""
    from ambicap.eval import groundtruth_mpjpe

    try:
        res = groundtruth_mpjpe(scene_dir, out / "joints.csv")
    except Exception as exc:  # the tracking results are written: a bad ground truth must not fail the run
        log.warning("could not compare with the ground truth of %s: %s", scene_dir, exc)
        return None
    if res is None:
        if (scene_dir / "groundtruth" / "joints.csv").exists():
            print("no estimated frame to compare with the ground truth")
        return None
    print(
        f"MPJPE vs ground truth: mean {res['mpjpe_mean_mm']:.0f} mm, median {res['mpjpe_median_mm']:.0f} mm "
        f"over {res['frames']} frames"
    )
    return res


def _cmd_status(args: argparse.Namespace) -> int:
    from ambicap.app import run_status

    status = run_status(args.run_dir)
    print(status.line())
    return 0 if status.state == "complete" else EXIT_NOT_COMPLETE


def _cmd_evaluate(args: argparse.Namespace) -> int:
    return _cmd_track(args)  # which checks that a camera is held out


def _cmd_cues(args: argparse.Namespace) -> int:
    from ambicap.app import run_cues

    _check_out_dir(Path(args.out))
    inp, reopen = _open_track_inputs(args)
    try:
        res = run_cues(inp, args.out, reopen=reopen)
    finally:
        inp.close()
    det = res["detection"]
    print(
        f"{res['n_frames']} frames, cameras {', '.join(res['cameras'])}: head found in {100 * det['head']:.0f} % "
        f"of frames, at least one hand in {100 * det['hand']:.0f} %; "
        f"total {res['timing_ms'].get('total', float('nan')):.1f} ms/frame"
    )
    print(f"overlays and hypotheses.csv in {res['out_dir']}")
    return 0


def _add_input_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "scene",
        nargs="?",
        help="scene folder (calibration.toml, videos/, background/) or Pose2Sim trial folder "
        "(calibration/Calib*.toml in it or, with a Config.toml, in a parent; videos/)",
    )
    p.add_argument("--calib", help="calibration file (Pose2Sim/anipose TOML, Qualisys .qca.txt, EasyMocap)")
    p.add_argument("--videos", nargs="+", metavar="V", help="video files, image folders or camera indices")
    p.add_argument("--cameras", help="comma list of calibration cameras to use (default: all that match)")
    p.add_argument("--frames", metavar="A:B", help="frame range, e.g. 0:100")


def _add_track_options(p: argparse.ArgumentParser) -> None:
    # The defaults of the options that set a configuration setting are None: given, they override --config.
    _add_input_options(p)
    p.add_argument("--out", help="output folder (default SCENE/track or ./ambicap-track)")
    p.add_argument(
        "--config",
        metavar="FILE",
        help="settings of every stage: a TOML file (template: --write-config) or a run's run.json, which runs "
        "again with its settings; the options given here override it",
    )
    p.add_argument(
        "--write-config",
        metavar="FILE",
        help="write every setting (the defaults, with --config and the options given), commented, to FILE "
        "('-': print it) and exit",
    )
    p.add_argument("--model", choices=("full", "upper"), help="22-DOF body (full, default) or 14-DOF upper body")
    p.add_argument(
        "--filter",
        choices=("hybrid", "apf", "sir", "icond"),
        help="particle filter: icond (default, the most accurate at equal cost in "
        "benchmarks/compare_filters.py), hybrid (the paper's two layers), apf, sir",
    )
    p.add_argument("--particles", type=int, help="particles (default 400; 10 to 200000, as memory allows)")
    p.add_argument(
        "--search",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="after the local fit, search the torso's pitch and each limb from many starts, where "
        "a part's cost says it needs it (ambicap/refine/limbs.py; on by default, about 6 ms a frame; "
        "--no-search turns it off)",
    )
    p.add_argument(
        "--height",
        type=float,
        default=None,
        help="subject height in m (default: estimated from the cues, else the template 1.74 m)",
    )
    p.add_argument("--background", help="folder of <camera>.png empty frames")
    p.add_argument("--bayer", choices=("BG", "GB", "RG", "GR"), help="inputs are raw Bayer frames of this pattern")
    p.add_argument("--seed", type=int, help="random seed, a non-negative integer (default 0)")
    p.add_argument(
        "--background-frames",
        type=int,
        metavar="N",
        help="without --background: learn the background from N frames spread over the clip (default 25)",
    )
    p.add_argument(
        "--sync",
        choices=("auto",),
        help="cameras not started together: estimate a frame offset per camera from the motion they see "
        "(cross-correlation over the first 10 s, offsets up to 2 s), print and use them",
    )
    p.add_argument(
        "--offsets",
        metavar="CAM=N,...",
        help="frame offsets per camera, e.g. cam01=0,cam02=3: camera cam02's frame k+3 goes with frame k "
        "(cameras left out: 0)",
    )
    p.add_argument(
        "--cues",
        choices=CUE_CHOICES,
        help="image cues: auto (default: both where MediaPipe is installed, else paper; `ambicap doctor` tells), "
        "paper (the paper's silhouettes and skin blobs, no trained network), learned (MediaPipe Pose 2D keypoints "
        "and person mask; needs the learned extra), or both",
    )
    p.add_argument("--person", type=_person, metavar="auto|X,Y", help=PERSON_HELP)
    p.add_argument("--realtime", action="store_true", default=None, help="drop frames to keep up with the input rate")
    p.add_argument("--no-video", action="store_true", default=None, help="skip the overlay videos")
    p.add_argument("--no-c3d", action="store_true", default=None, help="skip ambicap.c3d (markers in mm, Z up)")
    p.add_argument(
        "--marker-names",
        choices=("ambicap", "pose2sim"),
        help="names of the TRC and C3D markers: ambicap's 17 keypoints (default), or Pose2Sim's "
        "HALPE_26 markers where its model expects them (Head at the top of the head, Nose, heels and toes)",
    )
    p.add_argument(
        "--rrd", action="store_true", default=None, help="also write ambicap.rrd for the Rerun viewer (extra 'viewer')"
    )
    p.add_argument(
        "--oracle",
        metavar="DIR",
        help="use the silhouettes/<camera>/NNNNNN.png and joints.csv (head, hands) of DIR instead of "
        "the image cues, e.g. SCENE/groundtruth (measures the estimator alone)",
    )
    p.add_argument(
        "--oracle-noise", type=float, metavar="M", help="Gaussian noise on the oracle positions, m (default 0)"
    )
    p.add_argument(
        "--smooth",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="at the end, smooth the poses with a zero-phase Butterworth low-pass and rewrite the outputs "
        "(default: on for files, off for live cameras)",
    )
    p.add_argument(
        "--smooth-cutoff",
        type=float,
        metavar="HZ",
        help="cutoff of the smoothing low-pass, Hz, below half the frame rate (default 6, as Pose2Sim)",
    )


# ----------------------------------------------------------------------- demo
def _cmd_demo(args: argparse.Namespace) -> int:
    from ambicap import TrackerConfig
    from ambicap.app import track_files
    from ambicap.io import real_sequence_path
    from ambicap.io.scene import read_joints_csv
    from ambicap.synth.appearance import Appearance
    from ambicap.viz.scene_sheet import scene_contact_sheet

    out = Path(args.out)
    args.motion = None
    print("1/3  rendering a synthetic two-camera scene from the shipped walk clip")
    # The renderer's default outfit, not a random draw from --seed: a random one may put trousers of
    # the floor's hue over it, a known limit of the cues that a first run should not show
    # (docs/decisions/cues.md, "Dark clothes over a floor of similar hue: the demo scene").
    scene_dir = make_scene(args, out / "scene", appearance=Appearance())
    sheet = scene_contact_sheet(scene_dir, out / "contact_sheet.png", n_times=4)

    print("2/3  tracking it (no initialisation given)")
    cfg = TrackerConfig(seed=args.seed)
    synth = track_files(out / "track_synthetic", cfg, inputs=dict(scene=scene_dir))
    print("\n".join("     " + line for line in synth.lines()))
    gt = _report_groundtruth(scene_dir, out / "track_synthetic")
    _, _, est = read_joints_csv(out / "track_synthetic" / "joints.csv")
    tracked_sheet = scene_contact_sheet(scene_dir, out / "track_synthetic" / "contact_sheet.png", n_times=4, joints=est)

    real = real_sequence_path()
    real_summary = None
    if real.is_dir():
        print("3/3  tracking the real four-camera sequence with cam01 + cam02 (Pose2Sim demo data)")
        videos = [real / "videos" / "cam01.mp4", real / "videos" / "cam02.mp4"]
        real_summary = track_files(
            out / "track_real",
            cfg,
            inputs=dict(calib=real / "calibration" / "Calib.toml", videos=videos, frames=f"0:{args.real_frames}"),
        )
        print("\n".join("     " + line for line in real_summary.lines()))

    print(f"\nDemo written to {out.resolve()}:")
    print(f"  scene folder        {scene_dir}")
    print(f"  contact sheet       {sheet}  (ground truth drawn over the frames)")
    print(f"  synthetic tracking  {out / 'track_synthetic'}  (joints.csv, .trc, .bvh, overlay/, {tracked_sheet.name})")
    if gt:
        print(f"                      MPJPE {gt['mpjpe_mean_mm']:.0f} mm mean, {synth.fps:.1f} frames/s")
    if real_summary:
        print(f"  real tracking       {out / 'track_real'}  (overlay/cam_01.mp4 shows the estimate)")
    return 0


# ---------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="ambicap",
        description="Markerless motion capture from two or more calibrated ambient cameras.",
    )
    parser.add_argument("--version", action="version", version=f"ambicap {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks (also: AMBICAP_DEBUG=1)")
    parser.add_argument("-v", "--verbose", action="store_true", help="more log output")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("demo", help="render a synthetic two-camera scene from the shipped clip and a contact sheet")
    p.add_argument("--out", default="ambicap-demo", help="output folder (default ./ambicap-demo)")
    # 30 fps: the benchmarks' rate, and the shipped walk (3.4 s) then covers the 100 frames without
    # being played back and forth (docs/decisions/cues.md, the demo scene).
    _add_scene_options(p, frames=100, fps=30.0)
    p.add_argument(
        "--real-frames", type=_count(1), default=100, metavar="N", help="frames of the real sequence (default 100)"
    )
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("synth", help="render a synthetic multi-camera scene with ground truth")
    p.add_argument("--out", required=True, help="scene folder to write")
    _add_scene_options(p, frames=200)
    p.set_defaults(func=_cmd_synth)

    p = sub.add_parser("track", help="track the person in a scene folder or in calibrated videos")
    _add_track_options(p)
    p.set_defaults(func=_cmd_track)

    p = sub.add_parser("evaluate", help="track with one camera held out and measure the IoU in it")
    _add_track_options(p)
    p.add_argument(
        "--holdout", metavar="CAM", help="camera left out of tracking, used for the IoU (required here or in --config)"
    )
    p.set_defaults(func=_cmd_evaluate)

    p = sub.add_parser("status", help="how a tracking run ended (or whether it still runs) and the frames it wrote")
    p.add_argument("run_dir", metavar="RUN_DIR", help="output folder of ambicap track (holds run.json)")
    p.description = (
        "States: complete, interrupted (Ctrl-C), terminated (SIGTERM), failed, running, killed (run.json says "
        "running but its process is gone). Exit status 0 when complete, 3 otherwise."
    )
    p.set_defaults(func=_cmd_status)

    from ambicap.cli_batch import add_view_batch_parsers

    add_view_batch_parsers(sub, _count)

    p = sub.add_parser("cues", help="image cues only: silhouettes, skin blobs, 3D head/hands, debug overlays")
    _add_input_options(p)
    p.add_argument("--background", help="folder of <camera>.png empty frames")
    p.add_argument("--bayer", choices=("BG", "GB", "RG", "GR"), help="inputs are raw Bayer frames of this pattern")
    p.add_argument("--out", required=True, help="output folder for overlays and hypotheses.csv")
    p.set_defaults(func=_cmd_cues)

    p = sub.add_parser("mocap", help="fit the body model to a BVH clip and report the residual")
    p.add_argument("bvh", nargs="?", help="BVH file (default: the shipped walk)")
    p.add_argument("--model", choices=("full", "upper"), default="full")
    p.add_argument(
        "--fps", type=_real(0.0, above=True), default=30.0, help="resample to this rate before fitting (default 30)"
    )
    p.add_argument("--frames", type=_count(1), default=None, help="fit at most this many frames")
    p.add_argument("--out", help="folder for joints.csv (mocap keypoints) and states.csv (fitted states)")
    p.set_defaults(func=_cmd_mocap)

    p = sub.add_parser("calib", help="show or convert a calibration file")
    p.add_argument("action", choices=("show", "convert"))
    p.add_argument("file", help="Pose2Sim/anipose TOML, Qualisys .qca.txt, or EasyMocap intri/extri folder")
    p.add_argument("output", nargs="?", help="output file for convert (Pose2Sim TOML, or a folder for EasyMocap)")
    p.add_argument(
        "--units", choices=("m", "cm", "mm"), default="m", help="length unit of the file's translations (default m)"
    )
    p.set_defaults(func=_cmd_calib)

    from ambicap.cli_calibrate import add_calibrate_parser

    add_calibrate_parser(sub, _count)
    return parser


def main(argv: list[str] | None = None) -> int:
    from ambicap.app.signals import EXIT_INTERRUPTED, EXIT_TERMINATED, RunTerminated, stop_signals

    parser = build_parser()
    args = parser.parse_args(argv)
    debug = args.debug or os.environ.get("AMBICAP_DEBUG", "").strip() not in ("", "0")
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO, format="%(levelname)s: %(message)s")
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        with stop_signals():
            return int(args.func(args) or 0)
    except RunTerminated:
        print("ambicap: terminated; files written so far are kept", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print("ambicap: interrupted; files written so far are kept", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (ValueError, OSError) as exc:
        if debug:
            raise
        print(f"ambicap {args.command}: error: {_error_line(exc, args)}", file=sys.stderr)
        return EXIT_USAGE
    except MemoryError as exc:
        if debug:
            raise
        detail = f" ({_first_line(exc)})" if str(exc) else ""
        print(f"ambicap {args.command}: error: out of memory{detail}; try fewer particles or frames", file=sys.stderr)
        return EXIT_USAGE
    except Exception as exc:
        if debug:
            raise
        print(
            f"ambicap: internal error: {type(exc).__name__}: {_first_line(exc)} (rerun with --debug for the traceback)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL


# The library names the input or setting a problem is about (InputError.field, ConfigError.field,
# SettingError.field) in its own terms; the command line says which of its options that is, or, for a
# setting that came from the --config file, the file's table and key.
_FIELD_OPTIONS = {
    "calib": "--calib",
    "videos": "--videos",
    "background": "--background",
    "address": "--address",
    "out": "--out",
    "inputs": "SCENE_OR_TRIAL",
}

#: a setting's field -> (the option that sets it, its table, its key) (:data:`ambicap.cli_common._FLAG_SETTINGS`)
_SETTING_FIELDS = {
    name: (dest, section, name) for dest, settings in _FLAG_SETTINGS.items() for section, name, _ in settings
}


def _error_line(exc: BaseException, args: argparse.Namespace | None = None) -> str:
    """The one-line message of a library error, prefixed with the option it is about.

    An error that names its field in its own message (``ConfigError.reason``) gives that reason
    after the option, without the library's name of the field. A setting the command line did not
    give but ``--config`` may have is named by the file, its table and its key.
    """
    field = getattr(exc, "field", None) or ""
    reason = getattr(exc, "reason", None)
    setting = _SETTING_FIELDS.get(field)
    config = getattr(args, "config", None)
    if setting is not None and config and getattr(args, setting[0], None) is None:
        dest, section, key = setting
        return f"{config}: [{section}] {key}: {reason or _first_line(exc)}"
    option = f"--{setting[0].replace('_', '-')}" if setting is not None else _FIELD_OPTIONS.get(field)
    text = reason if option and reason else _first_line(exc)
    return f"{option}: {text}" if option else text


def _first_line(exc: BaseException) -> str:
    lines = str(exc).splitlines()
    return lines[0] if lines and lines[0].strip() else type(exc).__name__


if __name__ == "__main__":
    sys.exit(main())

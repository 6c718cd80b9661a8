"""The ``ambicap view``, ``batch``, ``doctor`` and ``kinematics`` subcommands (the Rerun viewer, batches on Dask
distributed, which optional parts this installation can use, OpenSim scaling and inverse kinematics of a run).

The work is in :mod:`ambicap.viz.rerun_view`, :mod:`ambicap.app.batch`, :mod:`ambicap.app.doctor` and
:mod:`ambicap.app.kinematics`; this
module parses the options and prints, with the error conventions of :mod:`ambicap.cli`.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from ambicap.cli_common import CUE_CHOICES, PERSON_HELP, _person

__all__ = ["add_view_batch_parsers"]


def _cmd_view(args: argparse.Namespace) -> int:
    from ambicap.viz.rerun_view import view

    print(" ".join(view(args.run_dir, web=args.web, port=args.port, dry_run=args.dry_run)))
    return 0


def _cmd_batch(args: argparse.Namespace) -> int:
    from ambicap.app.batch import batch
    from ambicap.app.track import check_cues_available
    from ambicap.cli_common import EXIT_NOT_COMPLETE, _check_out_dir, _run_config

    rc = _run_config(args)  # the --config file and the options given: errors before any job
    _check_out_dir(Path(args.out))
    if rc.outputs.rrd:
        from ambicap.viz.rerun_view import require_rerun

        require_rerun()
    check_cues_available(rc.cues.cues)  # each job's track() checks it too, but only once the batch has started
    options = rc.track_arguments()
    config = dataclasses.asdict(options.pop("config"))
    options.pop("c3d")  # the job adds its C3D writer itself (c3d= below)
    rows = batch(
        args.inputs,
        args.out,
        address=args.address,
        workers=args.workers,
        threads=args.threads,
        config=config,
        options=options,
        frames=rc.run.frames,
        c3d=rc.outputs.c3d,
        rrd=rc.outputs.rrd,
    )
    failed = [r["name"] for r in rows if r["status"] != "complete"]
    print(f"{len(rows) - len(failed)} of {len(rows)} input(s) complete; summary in {Path(args.out) / 'batch.csv'}")
    if failed:
        print(f"not complete: {', '.join(failed)}", file=sys.stderr)
    return EXIT_NOT_COMPLETE if failed else 0


def _cmd_doctor(args: argparse.Namespace) -> int:
    from ambicap import __version__
    from ambicap.app.doctor import check_installation, report_lines

    print(f"ambicap {__version__}")
    print("\n".join(report_lines(check_installation())))
    return 0


def _cmd_kinematics(args: argparse.Namespace) -> int:
    from ambicap.app.kinematics import kinematics

    r = kinematics(args.run_dir, height=args.height, mass=args.mass, progress=not args.quiet)
    print(
        f"scaled to {r.scaled_height_m:.3f} m ({r.height_m:.3f} m given), {r.mass_kg:g} kg: {r.scaled_model}; "
        f"{r.frames} frames of joint angles: {r.motion}; marker error RMS {1e3 * r.rms_error_m:.1f} mm "
        f"(largest {1e3 * r.max_error_m:.0f} mm): {r.marker_errors}"
    )
    return 0


def add_view_batch_parsers(sub, count) -> None:
    """Add ``view``, ``batch``, ``doctor`` and ``kinematics`` to the subcommand parsers ``sub``; ``count(low)``
    is the CLI's integer type."""
    p = sub.add_parser("view", help="open a run in the Rerun 3D viewer (builds ambicap.rrd when the run has none)")
    p.add_argument("run_dir", metavar="RUN_DIR", help="output folder of ambicap track")
    p.add_argument("--web", action="store_true", help="serve Rerun's web viewer instead (no display needed)")
    p.add_argument("--port", type=count(1), default=9090, help="port of the web viewer (default 9090)")
    p.add_argument("--dry-run", action="store_true", help="build the recording, print the viewer command, exit")
    p.set_defaults(func=_cmd_view)

    p = sub.add_parser("batch", help="track many scenes or trials, one job each, on Dask distributed")
    p.add_argument("inputs", nargs="+", metavar="SCENE_OR_TRIAL", help="scene folders or trial folders")
    p.add_argument("--out", required=True, help="batch folder: one sub-folder per input and batch.csv")
    p.add_argument("--address", metavar="SCHEDULER", help="scheduler of an existing cluster (default: a local one)")
    p.add_argument("--workers", type=count(1), help="local worker processes (default: half the cores)")
    p.add_argument("--threads", type=count(1), help="threads per job (default: cores / workers; 1 with --address)")
    # Defaults of None: given, these options override the --config file (ambicap.cli_common._run_config).
    p.add_argument(
        "--config",
        metavar="FILE",
        help="settings of every job: a TOML file (template: ambicap track --write-config) or a run's run.json",
    )
    p.add_argument("--frames", metavar="A:B", help="frame range of every input")
    p.add_argument("--model", choices=("full", "upper"), help="body model (default full)")
    p.add_argument("--filter", choices=("hybrid", "apf", "sir", "icond"), help="particle filter (default icond)")
    p.add_argument("--particles", type=int, help="particles (default 400)")
    p.add_argument("--height", type=float, help="subject height in m (default: estimated from the cues)")
    p.add_argument("--seed", type=int, help="random seed (default 0)")
    p.add_argument(
        "--cues",
        choices=CUE_CHOICES,
        help="image cues of every job (default auto: both where MediaPipe is installed, else paper)",
    )
    p.add_argument("--person", type=_person, metavar="auto|X,Y", help=PERSON_HELP)
    p.add_argument("--no-video", action="store_true", default=None, help="skip the overlay videos")
    p.add_argument("--no-c3d", action="store_true", default=None, help="skip ambicap.c3d")
    p.add_argument("--rrd", action="store_true", default=None, help="also write ambicap.rrd (extra 'viewer')")
    p.set_defaults(func=_cmd_batch)

    p = sub.add_parser("kinematics", help="OpenSim scaling and inverse kinematics of a run's TRC (extra 'opensim')")
    p.add_argument("run_dir", metavar="RUN_DIR", help="output folder of ambicap track")
    p.add_argument("--height", type=float, default=None, help="stature in m (default: run.json's)")
    p.add_argument("--mass", type=float, default=70.0, help="body mass in kg (default 70)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_kinematics)

    p = sub.add_parser("doctor", help="which optional parts (learned cue, viewer, batch) are usable here, and why not")
    p.set_defaults(func=_cmd_doctor)

"""The ``ambicap calibrate`` subcommand: board videos per camera -> a Pose2Sim calibration TOML (or intrinsics only).

The method is in :mod:`ambicap.cameras.calibrate`; this module turns the
command line's paths into ``{camera: source}`` (camera names from file and
folder names, matched across options with :func:`ambicap.io.naming.normalise_name`,
so ``cam01.mp4`` and ``cam_01.png`` are one camera) and prints the report.
Errors are one line naming the option and the file (``UsageError``, or the
library's :class:`~ambicap.cameras.validate.CalibrationError`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["add_calibrate_parser", "run_calibrate"]


class UsageError(ValueError):
    """A problem with the paths given on the command line."""


def _camera_sources(paths: list[str], option: str, images_are_cameras: bool) -> dict[str, Path]:
    """{camera name: source} from the paths of one option.

    One folder holding per-camera entries (``<cam>.mp4`` videos, ``<cam>/`` image folders, ``<cam>.png``
    images), or several paths, one per camera, named by camera. A folder of images alone is one camera's
    image sequence, except for ``--floor`` (``images_are_cameras``), where each image is a camera's view.
    """
    from ambicap.io.naming import IMAGE_EXTENSIONS, VIDEO_EXTENSIONS

    media = IMAGE_EXTENSIONS + VIDEO_EXTENSIONS
    entries = [Path(p) for p in paths]
    for e in entries:
        if not e.exists():
            raise UsageError(f"{option}: {e}: no such file or folder")
    if len(entries) == 1 and entries[0].is_dir():
        inner = sorted(
            q for q in entries[0].iterdir() if q.is_dir() or (q.suffix.lower() in media and not q.name.startswith("."))
        )
        has_images_only = inner and all(q.suffix.lower() in IMAGE_EXTENSIONS for q in inner)
        if inner and (images_are_cameras or not has_images_only):
            entries = inner
    out: dict[str, Path] = {}
    for e in entries:
        name = e.stem if e.suffix.lower() in media else e.name
        if name in out:
            raise UsageError(f"{option}: two sources for camera {name}: {out[name]} and {e}")
        out[name] = e
    if not out:
        raise UsageError(f"{option}: no videos, image folders or images in {', '.join(paths)}")
    return out


def _match_to(cams: list[str], sources: dict[str, Path], option: str) -> dict[str, Path]:
    """Rename the sources of an option to the rig's camera names (``cam01`` = ``cam_01`` = ``Cam1``)."""
    from ambicap.io.naming import normalise_name

    keys = {normalise_name(c): c for c in cams}
    out = {}
    for name, src in sources.items():
        cam = name if name in cams else keys.get(normalise_name(name))
        if cam is None:
            raise UsageError(f"{option}: {src} is for camera {name!r}, which has no extrinsics source ({cams})")
        out[cam] = src
    return out


def run_calibrate(args: argparse.Namespace) -> int:
    """``ambicap calibrate``: detect, calibrate, write the calibration and print the per-camera report."""
    from ambicap.cameras import load_calibration, save_calibration
    from ambicap.cameras.boards import parse_board
    from ambicap.cameras.calibrate import calibrate

    if args.from_person:
        return _run_from_person(args)
    if not args.board:
        raise UsageError("--board is required (or --from-person with --intrinsics FILE.toml for no board at all)")
    board = _board(args.board, parse_board)
    if not args.extrinsics:
        return _run_intrinsics_only(args, board)
    extrinsics = _camera_sources(args.extrinsics, "--extrinsics", False)
    cams = list(extrinsics)
    intrinsics: dict[str, object]
    if args.intrinsics and len(args.intrinsics) == 1 and args.intrinsics[0].lower().endswith(".toml"):
        known = load_calibration(args.intrinsics[0])
        intrinsics = {}
        for cam in cams:
            hit = _match_to([c.name for c in known], {cam: Path(cam)}, "--intrinsics")
            intrinsics[cam] = known[next(iter(hit))]
    elif args.intrinsics:
        intrinsics = dict(_match_to(cams, _camera_sources(args.intrinsics, "--intrinsics", False), "--intrinsics"))
        missing = [c for c in cams if c not in intrinsics]
        if missing:
            raise UsageError(f"--intrinsics: no source for camera(s) {', '.join(missing)}")
        intrinsics = {c: intrinsics[c] for c in cams}
    else:
        intrinsics = dict(extrinsics)  # the extrinsics videos also give the intrinsics
    floor = _match_to(cams, _camera_sources(args.floor, "--floor", True), "--floor") if args.floor else None
    rig, report = calibrate(
        board,
        intrinsics,
        extrinsics,
        floor,
        step=args.step,
        min_views=args.min_views,
        fix_k3=not args.k3,
        refine_intrinsics=args.refine_intrinsics,
    )
    save_calibration(rig, args.out)
    for line in report.lines():
        print(f"  {line}")
    print(f"wrote {args.out} ({len(rig)} cameras, board {board})")
    return 0


def _board(text: str, parse_board):
    """The ``--board`` spec parsed, its error naming the option (the library's message says "board ...: why")."""
    from ambicap.cameras.validate import CalibrationError

    try:
        return parse_board(text)
    except CalibrationError as exc:
        why = str(exc).split(": ", 1)[-1]
        raise UsageError(f"--board {text}: {why}") from None


def _run_intrinsics_only(args: argparse.Namespace, board) -> int:
    """``ambicap calibrate`` without ``--extrinsics``: each camera's intrinsics from its own board views."""
    from ambicap.cameras import CameraRig, save_calibration
    from ambicap.cameras.calibrate import calibrate_cameras

    if not args.intrinsics:
        raise UsageError("give --intrinsics (board views per camera), --extrinsics (synchronised board videos) or both")
    if len(args.intrinsics) == 1 and args.intrinsics[0].lower().endswith(".toml"):
        raise UsageError("--intrinsics: a calibration file only gives intrinsics to --extrinsics; give board views")
    if args.floor:
        raise UsageError("--floor sets the world frame of the extrinsics: it needs --extrinsics")
    sources = _camera_sources(args.intrinsics, "--intrinsics", False)
    cameras, report = calibrate_cameras(board, sources, step=args.step, min_views=args.min_views, fix_k3=not args.k3)
    save_calibration(CameraRig(list(cameras.values())), args.out)
    for line in report.lines():
        print(f"  {line}")
    for name, used in report.intrinsic_used.items():
        print(f"  {name}: views used (frame indices of {report.frames_read[name]}): {', '.join(map(str, used))}")
    print(
        f"wrote {args.out} ({len(cameras)} cameras, board {board}; intrinsics only, every pose the identity: "
        "give it as --intrinsics with --extrinsics to place the cameras)"
    )
    return 0


def _run_from_person(args: argparse.Namespace) -> int:
    """``ambicap calibrate --from-person VIDEOS``: extrinsics from a person's keypoints, intrinsics from a file."""
    from ambicap.cameras import CameraRig, load_calibration, save_calibration
    from ambicap.cameras.from_person import calibrate_from_keypoints
    from ambicap.cues.learned import require_learned
    from ambicap.cues.person_keypoints import detect_person_keypoints
    from ambicap.cues.preprocess import camera_for_footage

    if args.extrinsics or args.floor:
        raise UsageError("--from-person replaces --extrinsics and --floor: give one or the other")
    if not (args.intrinsics and len(args.intrinsics) == 1 and args.intrinsics[0].lower().endswith(".toml")):
        raise UsageError("--from-person needs --intrinsics FILE.toml (e.g. written by calibrate --intrinsics alone)")
    if args.height is None:
        raise UsageError("--from-person needs --height, the person's stature in metres (it sets the scale)")
    if not 0.8 <= args.height <= 2.3:
        raise UsageError(f"--height {args.height} m is implausible (0.8-2.3)")
    try:
        require_learned()
    except ImportError as exc:
        raise UsageError(str(exc).replace("--cues learned/both", "--from-person")) from None
    sources = _camera_sources(args.from_person, "--from-person", False)
    known = load_calibration(args.intrinsics[0])
    intr = {}
    for cam in sources:
        hit = _match_to([c.name for c in known], {cam: Path(cam)}, "--intrinsics")
        intr[cam] = known[next(iter(hit))]
    xy, conf, size = detect_person_keypoints(sources, step=args.step, max_frames=args.max_frames)
    cams = {}
    for name, cam in intr.items():
        if name not in size:
            raise UsageError(f"--from-person: {sources[name]}: no frame could be read")
        try:
            cams[name] = camera_for_footage(cam, size[name])
        except ValueError as exc:
            raise UsageError(f"--from-person: camera {name}: {exc}") from None
    rig, report = calibrate_from_keypoints(cams, xy, conf, args.height)
    save_calibration(CameraRig(list(rig)), args.out)
    for line in report.lines():
        print(f"  {line}")
    print(f"wrote {args.out} ({len(rig)} cameras from the person's keypoints; world: Z up along the person, floor z=0)")
    return 0


def add_calibrate_parser(sub, _count) -> None:
    """Add ``calibrate`` to the subcommands ``sub``; ``_count`` is the CLI's integer argument type."""
    p = sub.add_parser(
        "calibrate", help="calibrate the cameras from board videos (intrinsics, extrinsics, floor) or a person"
    )
    p.description = (
        "Each of --intrinsics/--extrinsics/--floor is a folder with one entry per camera (<cam>.mp4, a <cam>/ "
        "folder of images, or for --floor <cam>.png) or a list of such paths. The extrinsics videos must be "
        "synchronised (frame i of every camera is the same instant). Writes Pose2Sim TOML (or EasyMocap yml for a "
        "folder). World frame: the floor board, X along its squares, Z up, origin at its first corner. With "
        "--intrinsics alone, writes each camera's intrinsics and image size (poses the identity), its RMS and a "
        "warning where the views cover the image poorly."
    )
    p.add_argument(
        "--board",
        help="charuco:SXxSY:SQUARE_M:MARKER_M:DICT (e.g. charuco:7x5:0.04:0.03:DICT_4X4_50) "
        "or checkerboard:SXxSY:SQUARE_M (numbers of squares, lengths in metres)",
    )
    p.add_argument(
        "--extrinsics",
        nargs="+",
        metavar="PATH",
        help="synchronised board videos (without them: intrinsics only, from --intrinsics)",
    )
    p.add_argument(
        "--intrinsics",
        nargs="+",
        metavar="PATH",
        help="board videos per camera for the intrinsics, or a calibration TOML to take them from "
        "(default: the extrinsics videos)",
    )
    p.add_argument("--floor", nargs="+", metavar="PATH", help="images or videos of the board lying on the floor")
    p.add_argument(
        "--from-person",
        nargs="+",
        metavar="PATH",
        help="synchronised videos of one person instead of board videos: extrinsics from their MediaPipe keypoints "
        "(needs --intrinsics FILE.toml and --height)",
    )
    p.add_argument("--height", type=float, help="with --from-person: the person's stature, m (sets the scale)")
    p.add_argument("--max-frames", type=_count(2), help="with --from-person: frames to use (after --step)")
    p.add_argument("--out", required=True, help="calibration file to write (.toml) or EasyMocap folder")
    p.add_argument("--step", type=_count(1), default=1, help="use every N-th frame (default 1)")
    p.add_argument("--min-views", type=_count(3), default=5, help="board views a camera needs for intrinsics (5)")
    p.add_argument("--k3", action="store_true", help="also estimate the k3 distortion term (default fixed at 0)")
    p.add_argument(
        "--refine-intrinsics", action="store_true", help="let the bundle adjustment adjust the intrinsics too"
    )
    p.set_defaults(func=run_calibrate)

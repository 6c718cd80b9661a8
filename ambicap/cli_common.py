"""What the command-line modules share: exit statuses, the usage error, option types, option checks.

(:mod:`ambicap.cli` and the subcommand modules beside it import this; it imports none of them.)
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

EXIT_USAGE = 2  # an error of the user's input
EXIT_INTERNAL = 1  # a bug: an exception no input should cause
EXIT_NOT_COMPLETE = 3  # ``ambicap status`` of a run that did not complete


class UsageError(ValueError):
    """A problem with the command line itself."""


def _count(low: int):
    """argparse type: an integer of at least ``low``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer, not {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(
                f"must be {'non-negative' if low == 0 else f'at least {low}'}, not {value}"
            )
        return value

    return parse


def _real(low: float, *, above: bool = False):
    """argparse type: a finite number of at least ``low`` (``above``: greater than ``low``)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a number, not {text!r}") from None
        if not math.isfinite(value) or value < low or (above and value == low):
            bound = "positive" if above and low == 0 else ("non-negative" if low == 0 else f"at least {low:g}")
            raise argparse.ArgumentTypeError(f"must be a finite {bound} number, not {text!r}")
        return value

    return parse


def _person(text: str) -> str:
    """argparse type of ``--person``: ``auto`` or a floor point ``X,Y`` (m), as ``CueConfig.person`` takes it.

    (The check of :func:`ambicap.cues.people.parse_person`, spelled out so that building the parser imports no
    cue code.)"""
    text = text.strip()
    if text == "auto":
        return text
    parts = text.split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 2 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"must be auto or a floor point X,Y in metres, not {text!r}")
    return f"{values[0]:g},{values[1]:g}"


#: help of ``--person`` (ambicap track, evaluate, batch)
PERSON_HELP = (
    "who is tracked with several people in view: auto (default: the person the most cameras see, nearest the "
    "centre of their common view) or X,Y, the person nearest that floor point (world, m) at the start"
)


def _csv_tuple(text: str) -> tuple:
    return tuple(t.strip() for t in text.split(","))


#: Options of the commands that track -> the RunConfig settings they set, (section, field, how): given on
#: the command line (not None: their argparse default is None), they override the --config file.
_FLAG_SETTINGS = {
    "cameras": (("run", "cameras", _csv_tuple),),
    "frames": (("run", "frames", None),),
    "background_frames": (("run", "background_frames", None),),
    "sync": (("run", "sync", None),),
    "offsets": (("run", "offsets", None),),
    "holdout": (("run", "holdout", None),),
    "realtime": (("run", "realtime", None),),
    "oracle": (("run", "oracle", lambda path: str(Path(path).resolve())),),  # run.json's config reruns anywhere
    "oracle_noise": (("run", "oracle_noise", None),),
    "bayer": (("cues", "bayer", None),),
    "cues": (("cues", "cues", None),),
    "person": (("cues", "person", None),),
    "model": (("tracker", "model", None),),
    "filter": (("tracker", "filter", None),),
    "particles": (("tracker", "particles", None),),
    "seed": (("tracker", "seed", None),),
    "height": (("tracker", "subject_height", None),),
    "search": (("refine", "torso_search", None), ("refine", "limb_search", None)),
    "no_video": (("outputs", "video", lambda given: not given),),
    "no_c3d": (("outputs", "c3d", lambda given: not given),),
    "rrd": (("outputs", "rrd", None),),
    "marker_names": (("outputs", "marker_names", None),),
    "smooth": (("smoothing", "enabled", None),),
    "smooth_cutoff": (("smoothing", "cutoff_hz", None),),
}


def _run_config(args):
    """The :class:`~ambicap.app.config.RunConfig` of a command that tracks: its ``--config`` file (or the
    defaults) with the options given on the command line over it.

    A bad value in the file is one line naming the file, the table and the key; a bad option value the
    error of the settings class, whose ``field`` :func:`ambicap.cli._error_line` turns into the option.
    """
    from ambicap.app.config import RunConfig, load_config

    path = getattr(args, "config", None)
    base = load_config(path) if path else RunConfig()
    changes: dict[str, dict] = {}
    for dest, settings in _FLAG_SETTINGS.items():
        value = getattr(args, dest, None)
        if value is None:
            continue
        for section, name, how in settings:
            changes.setdefault(section, {})[name] = how(value) if how else value
    return base.replace(**changes)


def _tracker_config(args):
    """The :class:`~ambicap.TrackerConfig` of a command that tracks (:func:`_run_config`)."""
    return _run_config(args).tracker_config()


def _write_config(rc, target: str) -> int:
    """``--write-config FILE``: the configuration (the defaults, with the file and the options given) as
    commented TOML; ``-`` prints it."""
    from ambicap.app.config import config_text

    text = config_text(rc)
    if target == "-":
        print(text, end="")
        return 0
    path = Path(target)
    if path.is_dir():
        raise UsageError(f"--write-config: {path} is a folder")
    path.write_text(text, encoding="utf-8")
    print(f"wrote {path} (every setting, commented; use it with --config {path})")
    return 0


#: ``--cues`` of the commands that track (:data:`ambicap.cues.learned.CUE_CHOICES`, spelled out here so that
#: building the parser imports no cue code)
CUE_CHOICES = ("auto", "paper", "learned", "both")


def _check_out_dir(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out: {out} exists and is not a folder")

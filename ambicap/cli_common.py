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


def _tracker_config(args):
    from ambicap import TrackerConfig

    search = getattr(args, "search", None)
    refine_options = {} if search is None else {"torso_search": search, "limb_search": search}
    return TrackerConfig(
        model=args.model,
        filter=args.filter,
        particles=args.particles,
        seed=args.seed,
        subject_height=args.height,
        refine_options=refine_options,
    )


#: ``--cues`` of the commands that track (:data:`ambicap.cues.learned.CUE_CHOICES`, spelled out here so that
#: building the parser imports no cue code)
CUE_CHOICES = ("auto", "paper", "learned", "both")


def _check_cues(mode: str) -> None:
    """The learned cue modes need MediaPipe: a one-line usage error naming the install command otherwise."""
    if mode in ("paper", "auto"):
        return
    from ambicap.cues.learned import require_learned

    try:
        require_learned()
    except ImportError as exc:
        raise UsageError(str(exc)) from None


def _check_out_dir(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out: {out} exists and is not a folder")

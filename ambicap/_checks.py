"""The checks the settings classes' ``__post_init__`` share: each raises a ValueError naming ``Class.field``.

Every settings class of :class:`~ambicap.cues.CueConfig` (and the tracker's and the refinement's) is a
dataclass that checks its fields when built, so a bad value fails where it is given (a ``--config`` file
names its table and key, :mod:`ambicap.app.config_io`), not frames later inside a kernel.
"""

from __future__ import annotations

import math
import numbers


class FieldError(ValueError):
    """A setting ``field`` has a value it cannot take, ``reason`` says why; the message is ``prefix + field: reason``.

    The common base of :class:`ambicap.tracker.ConfigError` (prefix ``TrackerConfig.``) and
    :class:`ambicap.app.config.SettingError` (no prefix): the command line turns ``field`` into its option.
    """

    prefix = ""

    def __init__(self, field: str, reason: str):
        super().__init__(f"{self.prefix}{field}: {reason}")
        self.field = field
        self.reason = reason

    def __reduce__(self):
        return type(self), (self.field, self.reason)


def _fail(obj, name: str, what: str) -> None:
    raise ValueError(f"{type(obj).__name__}.{name} must be {what}, not {getattr(obj, name)!r}")


def _real(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and not math.isnan(value)


def positive(obj, *names: str) -> None:
    """Each field ``names`` of ``obj`` is a number above 0."""
    for name in names:
        v = getattr(obj, name)
        if not (_real(v) and v > 0):
            _fail(obj, name, "positive")


def non_negative(obj, *names: str) -> None:
    """Each field ``names`` of ``obj`` is a number of at least 0."""
    for name in names:
        v = getattr(obj, name)
        if not (_real(v) and v >= 0):
            _fail(obj, name, "non-negative")


def fraction(obj, *names: str) -> None:
    """Each field ``names`` of ``obj`` is a number in [0, 1]."""
    for name in names:
        v = getattr(obj, name)
        if not (_real(v) and 0 <= v <= 1):
            _fail(obj, name, "in [0, 1]")


def count(obj, low: int, *names: str) -> None:
    """Each field ``names`` of ``obj`` is an integer of at least ``low``."""
    for name in names:
        v = getattr(obj, name)
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < low:
            _fail(obj, name, f"an integer of at least {low}")


def ordered(obj, lo: str, hi: str) -> None:
    """Field ``lo`` of ``obj`` is a number below field ``hi``."""
    a, b = getattr(obj, lo), getattr(obj, hi)
    if not (_real(a) and _real(b) and a < b):
        _fail(obj, lo, f"a number below {hi} ({b!r})")

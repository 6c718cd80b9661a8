"""Ctrl-C and SIGTERM during a run: stop between frames, close the files, say why.

Python turns SIGINT into :class:`KeyboardInterrupt` wherever the main thread
is; SIGTERM, by default, ends the process at once, with ``run.json`` left at
``status: running`` and buffered rows lost. :func:`stop_signals` turns both
into exceptions (SIGTERM into :class:`RunTerminated`, a
:class:`KeyboardInterrupt`, so that every handler of Ctrl-C also handles it)
and, inside :meth:`StopSignals.deferred`, holds them until the block ends:
the run loop writes a frame to every collector inside it, so an interruption
never leaves a frame in some files and not in others, and the frame count of
``run.json`` equals the rows of ``joints.csv``.

Signal handlers can only be installed from the main thread; elsewhere
:func:`stop_signals` leaves the handlers as they are (and Ctrl-C as Python
delivers it).
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["RunTerminated", "StopSignals", "stop_signals", "EXIT_INTERRUPTED", "EXIT_TERMINATED"]

#: exit statuses of a command stopped by SIGINT, SIGTERM (128 + the signal number, as a shell reports them)
EXIT_INTERRUPTED = 128 + signal.SIGINT
EXIT_TERMINATED = 128 + signal.SIGTERM


class RunTerminated(KeyboardInterrupt):
    """The process received SIGTERM (``signum``)."""

    def __init__(self, signum: int = signal.SIGTERM):
        super().__init__(f"terminated by signal {signal.Signals(signum).name}")
        self.signum = signum


class StopSignals:
    """SIGINT/SIGTERM handler of :func:`stop_signals`: raises at once, or after a :meth:`deferred` block."""

    def __init__(self) -> None:
        self._depth = 0
        self._pending: int | None = None

    def __call__(self, signum, frame) -> None:
        if self._depth:
            # A second Ctrl-C while a frame is written keeps the first reason.
            self._pending = self._pending or signum
            return
        self._raise(signum)

    @staticmethod
    def _raise(signum: int) -> None:
        if signum == signal.SIGINT:
            raise KeyboardInterrupt
        raise RunTerminated(signum)

    @contextmanager
    def deferred(self) -> Iterator[None]:
        """Hold SIGINT/SIGTERM until the block is done, then raise for the first one received."""
        self._depth += 1
        try:
            yield
        finally:
            self._depth -= 1
        if not self._depth and self._pending is not None:
            signum, self._pending = self._pending, None
            self._raise(signum)


@contextmanager
def stop_signals() -> Iterator[StopSignals]:
    """Install a :class:`StopSignals` for SIGINT and SIGTERM for the block (main thread only), then restore."""
    handler = StopSignals()
    if threading.current_thread() is not threading.main_thread():
        yield handler
        return
    # A signal the parent made the process ignore (``nohup``, a background job) stays ignored.
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    previous = {s: h for s, h in previous.items() if h is not signal.SIG_IGN}
    for s in previous:
        signal.signal(s, handler)
    try:
        yield handler
    finally:
        for s, h in previous.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)

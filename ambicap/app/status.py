"""Whether a tracking run finished, and how many frames it wrote: read back from its output folder.

``run.json`` (:class:`~ambicap.io.RunLog`) says how a run ended: ``complete``,
``interrupted`` (Ctrl-C), ``terminated`` (SIGTERM) or ``failed`` (an error,
with its ``message``). A run killed outright (SIGKILL, power loss, the
out-of-memory killer) cannot say so: its ``run.json`` stays at ``running``.
:func:`run_status` tells the two apart from the process ``run.json`` names
(``pid``, ``host``, ``process_start``): on the same host, a process that no
longer exists, is a zombie, or is another process with the same pid (another
start time) means ``killed``; on another host it cannot be decided and the
run is reported ``running``.

Frames written: for a run that ended, ``frames_written`` of ``run.json``
(every output file holds those frames). For a running or killed run that
counter lags (``run.json`` is rewritten every few frames), so the complete
rows of ``joints.csv`` and ``states.csv`` are counted instead, the smaller
of the two (a frame is in every file or in neither).
"""

from __future__ import annotations

import json
import os
import socket
from dataclasses import dataclass
from pathlib import Path

from ambicap.io import InputError

__all__ = ["RunStatus", "run_status", "STATES"]

#: every state :func:`run_status` reports
STATES = ("complete", "interrupted", "terminated", "failed", "running", "killed")


@dataclass
class RunStatus:
    """What :func:`run_status` found.

    run_dir : the output folder.
    state : one of :data:`STATES`.
    frames_written : frames every output file holds.
    pid, host : the process that ran it (None in logs of older versions).
    started, updated, finished : local times from ``run.json`` (ISO 8601), None when absent.
    message : the error of a failed run, the signal of a terminated one.
    """

    run_dir: Path
    state: str
    frames_written: int
    pid: int | None = None
    host: str | None = None
    started: str | None = None
    updated: str | None = None
    finished: str | None = None
    message: str | None = None

    @property
    def finished_ok(self) -> bool:
        """The run went through every frame of its input."""
        return self.state == "complete"

    def line(self) -> str:
        """One line for a person: folder, state, frames, and who or what ended it."""
        text = f"{self.run_dir}: {self.state}, {self.frames_written} frame(s) written"
        if self.state in ("running", "killed") and self.pid is not None:
            text += f" (pid {self.pid} on {self.host}, last update {self.updated or self.started})"
        elif self.finished:
            text += f" (finished {self.finished})"
        if self.message:
            text += f": {self.message}"
        return text


def run_status(run_dir) -> RunStatus:
    """The state of the run whose outputs are in ``run_dir`` (see the module docstring).

    Raises :class:`~ambicap.io.InputError` when ``run_dir`` holds no readable ``run.json``.
    """
    out = Path(run_dir)
    path = out / "run.json"
    if not path.is_file():
        raise InputError(f"{out} has no run.json: not the output folder of a tracking run")
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{path} cannot be read: {exc}") from None
    if not isinstance(data, dict) or "status" not in data:
        raise InputError(f"{path} is not a run log (no 'status')")
    state = data["status"]
    if state not in STATES or state == "killed":  # "killed" is never written, only told
        raise InputError(f"{path}: 'status' is {state!r}, not one of {', '.join(s for s in STATES if s != 'killed')}")
    pid = _count(path, data, "pid", minimum=1)
    start = _count(path, data, "process_start", minimum=-(2**63))  # only compared with the process's own
    host = data.get("host")
    if host is not None and not isinstance(host, str):
        raise InputError(f"{path}: 'host' is {host!r}, not a host name")
    if state == "running" and pid is not None and host == socket.gethostname():
        if not _alive(pid, start):
            state = "killed"
    if state in ("running", "killed"):
        frames = _rows_in_every_file(out)
    else:
        frames = _count(path, data, "frames_written") or _count(path, data, "frames_done") or 0
    text = {k: (None if data.get(k) is None else str(data[k])) for k in ("started", "updated", "finished", "message")}
    return RunStatus(out, state, frames, pid=pid, host=host, **text)


def _count(path: Path, data: dict, key: str, minimum: int = 0) -> int | None:
    """``data[key]`` as an integer >= ``minimum``, None when absent; an :class:`InputError` naming it otherwise."""
    v = data.get(key)
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, int) or v < minimum or v > 2**63:
        rule = "an integer" if minimum < 0 else f"an integer >= {minimum}"
        raise InputError(f"{path}: {key!r} is {v!r}, not {rule}")
    return v


def _alive(pid: int, start: int | None) -> bool:
    """Process ``pid`` exists, is not a zombie, and (when ``start`` is known) is the one started then."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass  # another user's process: it exists
    except OverflowError:  # a pid larger than the kernel's: no such process
        return False
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True  # no /proc: the pid exists, that is all one can tell
    fields = text[text.rindex(")") + 2 :].split()
    if fields[0] in ("Z", "X"):
        return False
    return start is None or int(fields[19]) == int(start)


def _rows_in_every_file(out: Path) -> int:
    """Complete data rows (newline-terminated, after the header) in the smaller of joints.csv and states.csv."""
    counts = []
    for name in ("joints.csv", "states.csv"):
        p = out / name
        if p.is_file():
            data = p.read_bytes()
            counts.append(max(0, data.count(b"\n") - 1))
    return min(counts) if counts else 0

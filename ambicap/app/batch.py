"""``ambicap batch``: one tracking job per scene or trial, run on Dask distributed (the ``batch`` extra).

Each input (a scene folder of ``ambicap synth``, or a trial folder holding a
calibration ``calibration/*.toml`` or ``Calib*.toml`` and ``videos/``, as
Pose2Sim lays them out) is one job: :func:`ambicap.app.track_files` into
``OUT/<name>/``, with the same outputs as ``ambicap track``. The jobs run on
``distributed`` (Dask's scheduler, docs.dask.org/en/stable/deploying.html):
a ``LocalCluster`` of ``workers`` processes with one thread each by default,
or an existing cluster given its scheduler ``address``
(``tcp://host:8786``), whose workers must be able to import ambicap and
read the input paths.

Choices
-------
* A job is a pure function of its spec (:func:`run_job`) that never raises:
  an error is returned in its row, so no exception object has to be pickled
  back; a worker lost under a job (killed, out of memory) surfaces as the
  future's exception instead. Either way the job is submitted once more
  (``retries``, default 1) and the others go on.
* A rerun skips inputs whose ``OUT/<name>/run.json`` says ``complete``
  (:func:`ambicap.app.run_status`), so an interrupted batch resumes; an
  ``interrupted``, ``failed`` or ``killed`` run is tracked again.
* Thread counts: numba, OpenCV and BLAS each start a thread per core by
  default, so ``N`` workers on ``C`` cores would run ``N x C`` threads. Each
  job gets ``threads = max(1, C // N)`` (local cluster; ``threads``
  otherwise, default 1): the local workers start with ``NUMBA_NUM_THREADS``,
  ``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS``, ``MKL_NUM_THREADS`` set
  (read once at import), and every job also sets the runtime limits
  (``numba.set_num_threads``, ``cv2.setNumThreads``, ``threadpoolctl`` when
  installed), which is all that can be done on a cluster started elsewhere.
* ``OUT/batch.csv`` (:data:`BATCH_COLUMNS`) is rewritten (temporary file +
  ``os.replace``) after every job, so it is whole at any time. Its ``note``
  says when a job found its folder left by an attempt that was killed (a
  worker lost under it: Dask runs the job again on another worker; or a
  batch killed with its scheduler): the folder is then written again from
  its first frame, and until that attempt ends ``run.json`` says
  ``running``, never ``complete``.
* One batch at a time per ``OUT``: ``OUT/.batch.lock`` holds the pid, host
  and start time of the batch using it (created with ``O_EXCL``); a second
  batch is refused with one line naming them. A lock whose process is gone
  (same host) is stale and taken over. A job whose folder is being written
  by a live process on this host (an orphaned worker of a killed batch) is
  refused too, rather than written by two processes.
* ``address``: a scheduler that does not answer within ``connect_timeout_s``
  (5 s) is one line naming it.
"""

from __future__ import annotations

import csv
import json
import logging
import os
import socket
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ambicap.io import InputError

__all__ = ["BATCH_COLUMNS", "batch", "resolve_input", "run_job", "thread_env"]

#: columns of ``batch.csv``
BATCH_COLUMNS = ("name", "input", "status", "frames", "fps", "mean_confidence", "attempts", "error", "note")
LOCK = ".batch.lock"
log = logging.getLogger("ambicap")
INSTALL_HINT = "pip install 'ambicap[batch]' (or: pip install 'dask[distributed]>=2024.1')"


def resolve_input(path) -> dict:
    """The inputs of :func:`ambicap.app.open_for_tracking` for a scene or trial folder.

    A folder with ``calibration.toml`` is a scene; else the first of ``calibration/*.toml``,
    ``calibration/*.qca.txt``, ``Calib*.toml`` with the files of ``videos/`` is a trial.
    Raises :class:`~ambicap.io.InputError` naming the folder otherwise.
    """
    p = Path(path)
    if not p.is_dir():
        raise InputError(f"{p}: not a folder (give scene or trial folders)", field="inputs")
    if (p / "calibration.toml").exists():
        return {"scene": str(p)}
    calibs = (
        sorted((p / "calibration").glob("*.toml")) + sorted((p / "calibration").glob("*.qca.txt"))
        if (p / "calibration").is_dir()
        else []
    ) + sorted(p.glob("Calib*.toml"))
    videos = []
    if (p / "videos").is_dir():
        videos = sorted(v for v in (p / "videos").iterdir() if not v.name.startswith("."))
    if not calibs or not videos:
        raise InputError(
            f"{p}: neither a scene (calibration.toml) nor a trial (calibration/*.toml and videos/)", field="inputs"
        )
    return {"calib": str(calibs[0]), "videos": [str(v) for v in videos]}


def job_names(paths: Sequence) -> list[str]:
    """One output folder name per input: the folder's name, made unique with ``-2``, ``-3``, ..."""
    names: list[str] = []
    for path in paths:
        base = Path(path).resolve().name or "input"
        name, k = base, 2
        while name in names:
            name, k = f"{base}-{k}", k + 1
        names.append(name)
    return names


def thread_env(threads: int) -> dict[str, str]:
    """Environment variables limiting numba, OpenMP and BLAS to ``threads`` threads."""
    n = str(max(1, int(threads)))
    return {k: n for k in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}


def _limit_threads(threads: int) -> None:
    """Runtime thread limits of this process (a worker started without :func:`thread_env`)."""
    import cv2
    import numba

    cv2.setNumThreads(threads)
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return
    threadpool_limits(threads)


def _mean_confidence(run_dir: Path) -> float:
    try:
        with open(run_dir / "joints.csv", newline="") as fh:
            values = [row.get("confidence") for row in csv.DictReader(fh)]
    except OSError:
        return float("nan")
    conf = [float(v) for v in values if v not in (None, "")]
    return float(np.mean(conf)) if conf else float("nan")


def _row_of_finished(name: str, source: str, run_dir: Path, status: str, attempts: int, error: str = "") -> dict:
    """A ``batch.csv`` row from the files a run left."""
    try:
        info = json.loads((run_dir / "run.json").read_text())
    except (OSError, ValueError):
        info = {}
    return {
        "name": name,
        "input": source,
        "status": status,
        "frames": info.get("frames_written", info.get("frames", 0)),
        "fps": info.get("fps"),
        "mean_confidence": _mean_confidence(run_dir),
        "attempts": attempts,
        "error": error,
    }


def run_job(spec: dict) -> dict:
    """Track one input (on a worker): ``spec`` holds ``name``, ``input``, ``out_dir``, ``config``
    (:class:`~ambicap.TrackerConfig` fields), ``options`` (keyword arguments of :func:`ambicap.app.track`:
    ``no_video``, ...), ``c3d``, ``rrd``, ``threads`` and ``attempt``. Returns its ``batch.csv`` row; never raises.
    """
    from ambicap.tracker import TrackerConfig

    from .track import track_files

    run_dir = Path(spec["out_dir"])
    note = ""
    try:
        note = _left_by(run_dir)
        _limit_threads(int(spec.get("threads", 1)))
        collect: list = []
        if spec.get("rrd"):
            from ambicap.viz.rerun_view import RerunCollector

            collect.append(RerunCollector())
        inputs = resolve_input(spec["input"])
        if spec.get("frames"):
            inputs["frames"] = spec["frames"]
        summary = track_files(
            run_dir,
            TrackerConfig(**spec.get("config", {})),
            inputs=inputs,
            progress=False,
            collect=collect,
            c3d=bool(spec.get("c3d", True)),  # track() writes ambicap.c3d itself: one writer, not two
            **spec.get("options", {}),
        )
        return _row_of_finished(spec["name"], spec["input"], run_dir, summary.status, spec["attempt"]) | {
            "frames": summary.n_frames,
            "fps": summary.fps,
            "note": note,
        }
    except Exception as exc:  # reported in batch.csv and retried; the other jobs go on
        lines = str(exc).splitlines()
        error = f"{type(exc).__name__}: {lines[0] if lines else ''}"
        return _row_of_finished(spec["name"], spec["input"], run_dir, "failed", spec["attempt"], error) | {"note": note}


def _left_by(run_dir: Path) -> str:
    """What an earlier attempt left in ``run_dir`` (the ``note`` of ``batch.csv``); raises if one still writes it."""
    from .status import run_status

    try:
        st = run_status(run_dir)
    except (InputError, OSError, ValueError):
        return ""
    if st.state == "running" and st.host == socket.gethostname():
        raise InputError(f"{run_dir} is being written by process {st.pid} on {st.host}; not written twice")
    if st.state in ("killed", "running"):
        return f"an earlier attempt (pid {st.pid} on {st.host}) was killed after {st.frames_written} frame(s); redone"
    return ""


class BatchLock:
    """``OUT/.batch.lock``: one batch per output folder (see the module docstring); a context manager."""

    def __init__(self, out: Path):
        self.path = Path(out) / LOCK
        self.held = False

    def __enter__(self) -> BatchLock:
        from ambicap.io.outputs import process_start_time

        from .status import _alive

        me = {"pid": os.getpid(), "host": socket.gethostname(), "process_start": process_start_time(os.getpid())}
        me["started"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                try:
                    other = json.loads(self.path.read_text())
                    pid, host = int(other["pid"]), str(other["host"])
                    start = other.get("process_start")
                    start = start if isinstance(start, int) else None
                    gone = host == me["host"] and not _alive(pid, start)
                except (OSError, ValueError, KeyError, TypeError):
                    other, pid, host, gone = None, None, None, True  # half written, or not ours: stale
                if other is not None and not gone:
                    raise InputError(
                        f"{self.path.parent} is in use by another ambicap batch (pid {pid} on {host}, "
                        f"since {other.get('started')}); wait for it, or remove {self.path} if it is gone",
                        field="out",
                    ) from None
                log.info("taking over the stale lock %s (pid %s on %s is gone)", self.path, pid, host)
                try:
                    self.path.unlink()
                except FileNotFoundError:
                    pass
                continue
            with os.fdopen(fd, "w") as fh:
                json.dump(me, fh)
            self.held = True
            return self
        raise InputError(f"{self.path}: another batch took the lock at the same moment", field="out")

    def __exit__(self, *exc) -> None:
        if self.held:
            try:
                self.path.unlink()
            except OSError:
                pass
            self.held = False


def _write_rows(path: Path, rows: list[dict]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=BATCH_COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{r[k]:.4g}" if isinstance(r.get(k), float) else r.get(k, "")) for k in BATCH_COLUMNS})
    os.replace(tmp, path)


def batch(
    inputs: Sequence,
    out_dir,
    *,
    address: str | None = None,
    workers: int | None = None,
    threads: int | None = None,
    config: dict | None = None,
    options: dict | None = None,
    frames: str | None = None,
    c3d: bool = True,
    rrd: bool = False,
    retries: int = 1,
    progress: bool = True,
    connect_timeout_s: float = 5.0,
) -> list[dict]:
    """Track every input on Dask distributed; returns the rows of ``OUT/batch.csv`` (see the module docstring).

    Parameters
    ----------
    inputs : scene or trial folders (:func:`resolve_input`), checked before any job starts.
    out_dir : batch folder; job ``k`` writes ``out_dir/<name k>/``.
    address : scheduler of an existing cluster, or None for a local cluster.
    workers : local worker processes (default: cores // 2, at least 1; ignored with ``address``).
    threads : threads of each job (default: cores // workers locally, 1 on an existing cluster).
    config : :class:`~ambicap.TrackerConfig` fields (``particles``, ``filter``, ...).
    options : more keyword arguments of :func:`ambicap.app.track` (``no_video``, ``background_frames``).
    frames : frame range ``A:B`` of every input.
    c3d, rrd : write ``ambicap.c3d`` / ``ambicap.rrd`` in each run.
    retries : submissions after a failure.
    connect_timeout_s : seconds to wait for the scheduler at ``address``.
    """
    try:
        import distributed  # noqa: F401  (the extra is there)
    except ImportError:
        raise InputError(f"ambicap batch needs dask distributed, which is not installed: {INSTALL_HINT}") from None
    if not inputs:
        raise InputError("give at least one scene or trial folder", field="inputs")
    for p in inputs:
        resolve_input(p)  # every input checked before any job
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with BatchLock(out):
        return _batch(
            inputs,
            out,
            address,
            workers,
            threads,
            config,
            options,
            frames,
            c3d,
            rrd,
            retries,
            progress,
            connect_timeout_s,
        )


def _batch(
    inputs, out, address, workers, threads, config, options, frames, c3d, rrd, retries, progress, connect_timeout_s
) -> list[dict]:
    """:func:`batch` with its inputs checked and ``out`` locked."""
    from distributed import Client, LocalCluster, as_completed
    from tqdm import tqdm

    from .status import run_status

    names = job_names(inputs)
    cores = os.cpu_count() or 1
    n_workers = max(1, int(workers or cores // 2))
    per_job = int(threads or (max(1, cores // n_workers) if address is None else 1))

    rows: dict[str, dict] = {}
    specs = []
    for name, path in zip(names, inputs):
        run_dir = out / name
        try:
            done = run_status(run_dir).state == "complete"
        except (InputError, OSError, ValueError):
            done = False
        if done:
            rows[name] = _row_of_finished(name, str(path), run_dir, "complete", 0) | {"error": "skipped: complete"}
            continue
        specs.append(
            dict(
                name=name,
                input=str(path),
                out_dir=str(run_dir),
                config=dict(config or {}),
                options=dict(options or {}),
                frames=frames,
                c3d=c3d,
                rrd=rrd,
                threads=per_job,
                attempt=1,
            )
        )
    order = {n: k for k, n in enumerate(names)}

    def save() -> list[dict]:
        ordered = sorted(rows.values(), key=lambda r: order[r["name"]])
        _write_rows(out / "batch.csv", ordered)
        return ordered

    if not specs:
        return save()
    # Dask's own INFO lines (scheduler and worker start/stop) would drown the progress bar.
    for logger in ("distributed", "distributed.scheduler", "distributed.nanny", "distributed.worker"):
        logging.getLogger(logger).setLevel(logging.WARNING)
    cluster = None
    if address is None:
        cluster = LocalCluster(
            n_workers=min(n_workers, len(specs)),
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            env=thread_env(per_job),
        )
    if cluster is not None:
        client = Client(cluster)
    else:
        try:
            client = Client(address, timeout=connect_timeout_s)
        except (Exception, MemoryError) as exc:
            # a host that does not answer, a refused port, a malformed address, or something else listening
            # there (its bytes read as a Dask message can ask for exabytes)
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise InputError(
                f"no Dask scheduler answers at {address} within {connect_timeout_s:g} s ({reason})", field="address"
            ) from None
    try:
        futures = {client.submit(run_job, s, key=f"ambicap-{s['name']}-1", pure=False): s for s in specs}
        bar = tqdm(total=len(specs), desc="batch", unit="job", disable=not progress)
        pending = as_completed(list(futures))
        for fut in pending:
            spec = futures.pop(fut)
            try:
                row = fut.result()
            except Exception as exc:  # the worker died under the job
                row = _row_of_finished(spec["name"], spec["input"], Path(spec["out_dir"]), "failed", spec["attempt"])
                row["error"] = f"{type(exc).__name__}: {exc}".splitlines()[0]
            if row["status"] != "complete" and spec["attempt"] <= retries:
                bar.write(f"{spec['name']}: {row['status']} ({row['error']}); retrying", file=sys.stderr)
                again = spec | {"attempt": spec["attempt"] + 1}
                new = client.submit(run_job, again, key=f"ambicap-{spec['name']}-{again['attempt']}", pure=False)
                futures[new] = again
                pending.add(new)
                continue
            if row["status"] != "complete":
                bar.write(f"{spec['name']}: {row['status']} ({row['error']})", file=sys.stderr)
            rows[spec["name"]] = row
            save()
            bar.update(1)
        bar.close()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return save()

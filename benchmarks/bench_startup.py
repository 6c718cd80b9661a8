"""Time from start to the first tracked frame (issue 9: "today 2-3.6 s ... aim under 1 s").

A fresh Python process (cold imports, warm numba cache: numba's on-disk
cache is filled by the first run on a machine, so the first invocation is
run and discarded unless ``--cold``) opens the benchmark scene of
:mod:`benchmarks.bench_tracker` (2 x 640x480), builds the
:class:`~ambicap.Pipeline` as ``ambicap track`` does and tracks one frame. It
prints the wall time of each phase:

* ``import``: ``import ambicap`` and the tracking path's modules;
* ``open``: opening the inputs (video decoders, calibration);
* ``background``: reading the background samples (the scene's empty frames
  when it has them, else frames spread over the clip) and learning the model;
* ``pipeline``: the rest of :meth:`Pipeline.from_inputs` (size estimate, the
  tracker, its likelihood and filter), split (``of which``) into reading the
  size estimate's frames, its cues and the construction of the pipeline;
* ``first_frame``: decoding and tracking the first frame (first calls of
  numba kernels included);
* ``second_frame``: the next frame, for comparison with the steady state.

Two inputs: the scene with its empty background frames (``--background
given``, like a live rig whose operator grabbed an empty frame) and without
(``learned``: the background is learned from frames spread over the clip).
Writes ``benchmarks/results/bench_startup.json``.

``--baseline TREE`` runs another source tree (e.g. ``git archive main | tar -x
-C /tmp/base``) alternately with this one on the same scene, for a before/after
under the same load (its numba cache is filled by its own first run).

Run: .venv/bin/python -m benchmarks.bench_startup [--repeat 3] [--baseline TREE] [--modes given,learned] [--smoke]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

from ._common import results_dir, write_json

PHASES = ("import", "open", "background", "pipeline", "first_frame", "second_frame", "total")
#: Parts of ``pipeline``: reading the size-estimate frames (given background: spread frames
#: decoded again), the size estimate's cues, building the pipeline (tracker, likelihood,
#: filter, the first numba calls of the model); the rest is the background's initialisation.
INSIDE = ("pipeline.size_read", "pipeline.size_cues", "pipeline.construct")

#: Run in the child process; prints one JSON line of phase -> seconds.
_CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
import ambicap
from ambicap import TrackerConfig
from ambicap.app.track import open_for_tracking
from ambicap.pipeline import Pipeline, background_samples_of
t_import = time.perf_counter()
import ambicap.pipeline as _pl
inside = {"size_read": 0.0, "size_cues": 0.0, "construct": 0.0}
def _timed(owner, name, key):
    f = getattr(owner, name)
    def wrapper(*a, **k):
        t = time.perf_counter()
        try:
            return f(*a, **k)
        finally:
            inside[key] += time.perf_counter() - t
    setattr(owner, name, wrapper)
scene, learned = sys.argv[1], sys.argv[2] == "learned"
inp, reopen = open_for_tracking(scene=scene)
if learned:
    inp.backgrounds.clear()
t_open = time.perf_counter()
samples = background_samples_of(inp, reopen, 25) if learned else None
cfg = TrackerConfig()
names = list(inp.camera_names)
t_bg = time.perf_counter()
_timed(_pl, "background_samples_of", "size_read")
if hasattr(_pl, "size_from_frames"):  # the cue front end is built before the pipeline, which is built sized
    _timed(_pl, "size_from_frames", "size_cues")
    _timed(_pl, "CueExtractor", "construct")
else:  # an older --baseline tree: the pipeline built its front end, then sized its model
    _timed(Pipeline, "estimate_size_from_frames", "size_cues")
_timed(Pipeline, "__init__", "construct")
pipeline = Pipeline.from_inputs(inp, cfg, cameras=names, background_samples=samples, reopen=reopen)
t_pipe = time.perf_counter()
it = iter(inp)
marks = []
for k in range(2):
    index, t, frames = next(it)
    pipeline.step(frames, t)
    marks.append(time.perf_counter())
inp.close()
print(json.dumps({"import": t_import - t0, "open": t_open - t_import, "background": t_bg - t_open,
                  "pipeline": t_pipe - t_bg, "first_frame": marks[0] - t_pipe,
                  "second_frame": marks[1] - marks[0], "total": marks[0] - t0, "module": ambicap.__file__,
                  **{"pipeline." + k: v for k, v in inside.items()}}))
"""


def run_child(scene: Path, mode: str, root: Path | None = None) -> dict:
    """Phase -> seconds of one fresh process running the code under ``root`` (default: this tree)."""
    env = dict(os.environ)
    root = root or Path(__file__).resolve().parents[1]
    env["PYTHONPATH"] = str(root) + os.pathsep + env.get("PYTHONPATH", "")
    # cwd=root: ``python -c`` puts the working folder first on sys.path, ahead of PYTHONPATH.
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, str(Path(scene).resolve()), mode],
        capture_output=True,
        text=True,
        env=env,
        cwd=str(root),
        check=False,
    )
    if out.returncode != 0:
        raise SystemExit(f"start-up child failed:\n{out.stderr[-2000:]}")
    figures = json.loads(out.stdout.strip().splitlines()[-1])
    if not Path(figures.pop("module")).resolve().is_relative_to(Path(root).resolve()):
        raise SystemExit(f"start-up child imported ambicap from outside {root}")
    return figures


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="fresh processes per input, report medians")
    ap.add_argument("--cold", action="store_true", help="keep the first run (numba cache maybe empty)")
    ap.add_argument("--scene", type=Path, default=None, help="scene folder (default: bench_tracker's, cached)")
    ap.add_argument("--smoke", action="store_true", help="one run of each, a short scene")
    ap.add_argument(
        "--baseline",
        type=Path,
        default=None,
        help="another source tree (e.g. a `git archive` of main) run alternately with this one, same scene",
    )
    ap.add_argument("--modes", default="given,learned", help="comma-separated inputs to time: given, learned")
    args = ap.parse_args(argv)
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    if not modes or any(m not in ("given", "learned") for m in modes):
        raise SystemExit(f"--modes {args.modes!r}: expected a comma-separated list of given, learned")
    if args.baseline is not None and not (args.baseline / "ambicap" / "__init__.py").is_file():
        raise SystemExit(f"--baseline {args.baseline}: no ambicap package there")
    from .bench_tracker import make_scene

    repeat = 1 if args.smoke else max(1, args.repeat)
    scene = args.scene or results_dir() / ("startup_scene_smoke" if args.smoke else "bench_tracker_scene")
    scene = make_scene(4 if args.smoke else 100, scene)
    figures: dict = {"scene": str(scene), "repeat": repeat}
    trees = {"this": None} if args.baseline is None else {"baseline": args.baseline.resolve(), "this": None}
    if args.baseline is not None:
        figures["baseline"] = str(args.baseline.resolve())
    for mode in modes:
        if not args.cold and not args.smoke:
            for root in trees.values():
                run_child(scene, mode, root)  # fills numba's cache and the OS file cache
        # Interleaved: the machine's load drifts, alternating the trees shares it out.
        runs: dict = {name: [] for name in trees}
        for _ in range(repeat):
            for name, root in trees.items():
                runs[name].append(run_child(scene, mode, root))
        for name in trees:
            med = {p: statistics.median(r[p] for r in runs[name]) for p in (*PHASES, *INSIDE)}
            key = mode if name == "this" else f"{mode}_baseline"
            figures[key] = {"median_s": med, "runs": runs[name]}
            label = "" if args.baseline is None else f" [{name}]"
            print(f"background {mode}{label}: " + "  ".join(f"{p} {1e3 * med[p]:.0f} ms" for p in PHASES))
            print("    of which " + "  ".join(f"{p} {1e3 * med[p]:.0f} ms" for p in INSIDE))
    path = write_json("bench_startup", figures)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()

"""Soak test: ``ambicap track --realtime`` on a live source that plays a scene in a loop, for N frames.

The source (:class:`LoopedScene`) holds the frames of a synthetic scene (rendered here, or
``--scene DIR``) and delivers them in a loop as a live camera does: frame ``k`` becomes
available at ``k / fps`` seconds of wall clock, so a tracker slower than the input drops
frames (``realtime``) and the source never waits for it. Every ``--every`` frames the run
records the resident memory (``/proc/self/statm``), the source's backlog (frames due by the
clock and not yet taken: the queue a camera buffer would hold) and the frames dropped; the open
file descriptors (``/proc/self/fd``) are counted before the run and after it. Writes
``results/soak/soak.json`` (``--out``: the folder).

    python -m benchmarks.soak --frames 100000      # an hour at 25 fps
    python -m benchmarks.soak                     # 300 frames (smoke)
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks._common import results_dir

PAGE = os.sysconf("SC_PAGE_SIZE")


def rss_mb() -> float:
    """Resident set size of this process, MB."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE / 1e6


def open_fds() -> int:
    return len(os.listdir("/proc/self/fd"))


class LoopedScene:
    """A live input playing the frames of an opened scene input in a loop, ``n_frames`` in all.

    Everything but the frames is the wrapped input's (rig, backgrounds, fps, ...); ``live`` is
    True (no end-of-run smoothing, as a camera). ``backlog`` is the number of frames due by the
    clock and not yet taken, sampled at each frame.
    """

    def __init__(self, inp, n_frames: int, paced: bool = True):
        self._inp = inp
        self._frames = [images for _, _, images in inp]
        self.n_frames = int(n_frames)
        self.live = True
        self.paced = paced
        self.backlog = 0

    def __getattr__(self, name):
        return getattr(self._inp, name)

    def __iter__(self):
        fps = self._inp.fps
        t0 = time.monotonic()
        for k in range(self.n_frames):
            due = t0 + k / fps
            now = time.monotonic()
            if self.paced and now < due:
                time.sleep(due - now)  # the camera's next frame is not there yet
                now = due
            self.backlog = max(0, int((now - t0) * fps) - k)
            yield k, now - t0, self._frames[k % len(self._frames)]

    def close(self) -> None:
        self._inp.close()


class Probe:
    """Collector sampling memory, backlog and drops every ``every`` frames."""

    def __init__(self, source: LoopedScene, every: int):
        self.source, self.every = source, every
        self.samples: list[dict] = []
        self._summary = None
        self._t0 = time.monotonic()

    def open(self, context) -> None:
        self._summary = context.summary

    def write(self, frame) -> None:
        if frame.index % self.every == 0:
            self.samples.append(
                {
                    "frame": frame.index,
                    "wall_s": round(time.monotonic() - self._t0, 2),
                    "rss_mb": round(rss_mb(), 2),
                    "backlog": self.source.backlog,
                    "dropped": self._summary.n_dropped,
                }
            )

    def close(self, summary) -> None:
        pass


def _scene(folder: Path, frames: int) -> Path:
    from ambicap.body import BodyModel
    from ambicap.synth.scene import SceneConfig, generate_scene

    model = BodyModel()
    x = np.tile(model.default_state(), (frames, 1))
    t = np.linspace(0, 2 * np.pi, frames, endpoint=False)
    x[:, 0] = 0.3 * np.sin(t)  # a loop that ends where it starts
    for side, s in (("l", 1), ("r", -1)):
        x[:, model.dof_index[f"{side}_shoulder_flex"]] = 0.4 * s * np.sin(t)
        x[:, model.dof_index[f"{side}_hip_flex"]] = -0.3 * s * np.sin(t)
    cfg = SceneConfig(n_cameras=2, seed=1, size=(160, 120), noise_sigma=1.0)
    return generate_scene(x, model, 25.0, folder / "loop", cfg, progress=False)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=300, help="frames to track (default 300)")
    ap.add_argument("--every", type=int, default=None, help="sample every K frames (default frames / 50)")
    ap.add_argument("--scene", type=Path, help="scene folder to loop (default: a 50-frame scene rendered here)")
    ap.add_argument("--particles", type=int, default=100)
    ap.add_argument("--cues", default="paper")
    ap.add_argument("--unpaced", action="store_true", help="deliver frames as fast as they are taken")
    ap.add_argument("--out", type=Path, help="results folder (default results/soak)")
    args = ap.parse_args(argv)
    if args.frames < 1:
        ap.error("--frames must be at least 1")
    every = max(1, args.every or args.frames // 50)

    from ambicap.app import track
    from ambicap.io import open_inputs
    from ambicap.tracker import TrackerConfig

    out = args.out or results_dir() / "soak"
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="ambicap-soak-") as tmp:
        scene = args.scene or _scene(Path(tmp), 50)
        inp = open_inputs(scene=scene)
        source = LoopedScene(inp, args.frames, paced=not args.unpaced)
        probe = Probe(source, every)
        fds_before, rss_before = open_fds(), rss_mb()
        t0 = time.monotonic()
        try:
            summary = track(
                source,
                Path(tmp) / "run",
                TrackerConfig(particles=args.particles),
                cues=args.cues,
                realtime=True,
                progress=False,
                collect=[probe],
            )
        finally:
            source.close()
        wall = time.monotonic() - t0
        fds_after, rss_after = open_fds(), rss_mb()
        run_bytes = sum(p.stat().st_size for p in (Path(tmp) / "run").rglob("*") if p.is_file())
    s = probe.samples
    half = s[len(s) // 2 :] if len(s) >= 4 else s
    report = {
        "frames": args.frames,
        "every": every,
        "fps_input": inp.fps,
        "wall_s": round(wall, 1),
        "cpu_s": round(time.process_time(), 1),
        "tracked": summary.n_frames - summary.n_dropped,
        "dropped": summary.n_dropped,
        "status": summary.status,
        "rss_mb": {"before": round(rss_before, 1), "after": round(rss_after, 1)},
        "rss_growth_second_half_mb": round(half[-1]["rss_mb"] - half[0]["rss_mb"], 2) if half else None,
        "backlog_max": max((x["backlog"] for x in s), default=0),
        "open_fds": {"before": fds_before, "after": fds_after},
        "output_bytes": run_bytes,
        "samples": s,
    }
    (out / "soak.json").write_text(json.dumps(report, indent=1))
    print(
        f"{args.frames} frames in {wall:.0f} s: {report['tracked']} tracked, {report['dropped']} dropped; "
        f"RSS {rss_before:.0f} -> {rss_after:.0f} MB (second half {report['rss_growth_second_half_mb']:+.1f} MB); "
        f"fds {fds_before} -> {fds_after}; results in {out / 'soak.json'}"
    )
    return report


if __name__ == "__main__":
    main()

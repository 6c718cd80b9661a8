"""Accuracy of ``--sync auto``'s offset estimate (:mod:`ambicap.io.sync`) on real and independent scenes.

For each clip: the offsets found on the clip as recorded, then those found
when the last camera's motion signal is shifted by a known number of frames
(equivalent to a camera started that many frames earlier or later, without
re-encoding). Prints one line per case: shift, offset found, correlation peak.

    python -m benchmarks.eval_sync            # real sequence + the two independent scenes
    python -m benchmarks.eval_sync --smoke    # one independent scene, 40 frames
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

import numpy as np

from ambicap.io import open_inputs, real_sequence_path
from ambicap.io.sync import clean_signal, estimate_offsets, motion_signal, offsets_by_correlation

INDEPENDENT = Path("/work/shared/data/synthetic_independent")
SHIFTS = (-7, -3, 3, 7)


def cases(smoke: bool) -> dict[str, dict]:
    real = real_sequence_path()
    out = {
        "real": dict(
            calib=str(real / "calibration/Calib.toml"), videos=[str(real / f"videos/cam0{i}.mp4") for i in range(1, 5)]
        ),
        "jumpturn2": dict(scene=str(INDEPENDENT / "jumpturn2")),
        "pointing3": dict(scene=str(INDEPENDENT / "pointing3")),
    }
    out = {k: v for k, v in out.items() if "scene" not in v or Path(v["scene"]).is_dir()}
    return {k: out[k] for k in list(out)[-1:]} if smoke else out


def evaluate(name: str, inputs: dict, frames: str | None) -> list[str]:
    inp = open_inputs(frames=frames, **inputs)
    lines = []
    found = estimate_offsets(
        lambda sel: open_inputs(frames=sel, **inputs), inp.camera_names, inp.fps, inp.n_frames or inp.common_length
    )
    lines.append(f"{name} as recorded: {found.line()}")
    images: dict[str, list] = {c: [] for c in inp.camera_names}
    for _, _, frame in inp:
        for c in inp.camera_names:
            images[c].append(frame[c])
    inp.close()
    signals = {c: clean_signal(motion_signal(f), round(inp.fps)) for c, f in images.items()}
    other = inp.camera_names[-1]
    for shift in SHIFTS:
        s = dict(signals)
        s[other] = signals[other][-shift:] if shift < 0 else np.concatenate([np.full(shift, np.nan), signals[other]])
        offsets, peaks = offsets_by_correlation(s, max_offset=round(2 * inp.fps))
        lines.append(f"  {other} shifted {shift:+d}: found {offsets[other]:+d} (peak {peaks[other]:.2f})")
    return lines


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--smoke", action="store_true", help="one scene, 40 frames")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.ERROR)
    for name, inputs in cases(args.smoke).items():
        print("\n".join(evaluate(name, inputs, "0:40" if args.smoke else None)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""A truncated or empty BVH file is a one-line MocapError, never a hang (bvhio loops on some)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

from ambicap.mocap import default_motion_path


def test_truncated_bvh_files_fail_fast_with_one_line(tmp_path):
    data = default_motion_path().read_bytes()
    motion = data.index(b"MOTION")
    cuts = [0, 1, 9, 10, 200, motion // 2, motion - 1, motion, motion + 7, motion + 20, motion + 40, motion + 400]
    for i, cut in enumerate(cuts):
        (tmp_path / f"cut{i:02d}.bvh").write_bytes(data[:cut])
    script = textwrap.dedent(
        f"""
        from pathlib import Path
        from ambicap.mocap import MocapError, load_bvh
        for p in sorted(Path({str(tmp_path)!r}).glob("cut*.bvh")):
            try:
                load_bvh(p)
                print(p.name, "loaded")
            except MocapError as e:
                assert "\\n" not in str(e) and p.name in str(e), str(e)
                print(p.name, "error")
        """
    )
    # In a subprocess with a timeout: a hang must fail the test, not stall the suite.
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    results = dict(line.split() for line in out.stdout.splitlines())
    assert len(results) == len(cuts)
    assert all(v == "error" for v in results.values()), results

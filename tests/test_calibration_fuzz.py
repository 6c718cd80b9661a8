"""Property-based fuzzing of the calibration readers (hypothesis).

Each test takes a valid file of one format (the shipped Pose2Sim
``Calib.toml`` and Qualisys ``Calib.qca.txt``, and an ``intri.yml`` /
``extri.yml`` pair written by :func:`ambicap.cameras.write_easymocap`),
applies a few random mutations (truncation, inserted or flipped bytes
including non-UTF-8 ones, a deleted line or XML attribute, a number replaced
by NaN/inf/1e300/-1/0/"abc"..., a list element deleted or duplicated) and
asserts the reader either returns a rig whose cameras pass
:func:`ambicap.cameras.validate_rig` with finite parameters, or raises
:class:`~ambicap.cameras.CalibrationError` whose message is one line naming
the file; any other exception fails the test. EasyMocap mutants are also
read in a separate interpreter, in batches, so that a crash at exit
(SIGSEGV/SIGABRT from ``cv2.FileStorage``) shows as a non-zero status.
"""

from __future__ import annotations

import functools
import os
import re
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ambicap.cameras import CalibrationError, load_calibration, validate_rig, write_easymocap

REPO = Path(__file__).resolve().parents[1]
SHIPPED = REPO / "ambicap" / "data" / "real" / "pose2sim_balancing" / "calibration"
FUZZ = settings(max_examples=200, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])

_NUMBER = re.compile(rb"-?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?")
_LIST_ITEM = re.compile(rb",\s*-?[\d.]+(?:[eE][-+]?\d+)?")
_XML_ATTR = re.compile(rb'\s[A-Za-z_]\w*="[^"]*"')
REPLACEMENTS = [b"nan", b".nan", b"NaN", b"inf", b"-inf", b".inf", b"1e300", b"-1e300", b"-1", b"0", b"abc", b"1e30"]
REPLACEMENTS += [b"2e9", b"1e6", b"1e-300", b'"x"', b"[1, 2]", b"3.0"]
ODD_BYTES = [b"\xff", b"\xfe", b"\xc3", b"\xe2\x82", b"\x00", b"\x80", b"\n", b"[", b"{", b'"', b"<", b"&", b":"]

mutation = st.one_of(
    st.tuples(st.just("truncate"), st.floats(0, 1)),
    st.tuples(st.just("insert"), st.floats(0, 1), st.sampled_from(ODD_BYTES) | st.binary(min_size=1, max_size=3)),
    st.tuples(st.just("flip"), st.floats(0, 1), st.integers(1, 255)),
    st.tuples(st.just("delete_line"), st.floats(0, 1)),
    st.tuples(st.just("delete_attr"), st.floats(0, 1)),
    st.tuples(st.just("number"), st.floats(0, 1), st.sampled_from(REPLACEMENTS)),
    st.tuples(st.just("delete_item"), st.floats(0, 1)),
    st.tuples(st.just("duplicate_item"), st.floats(0, 1)),
)
mutations = st.lists(mutation, min_size=1, max_size=3)


def _pick(n: int, frac: float) -> int:
    return min(n - 1, int(frac * n))


def mutate(data: bytes, ops) -> bytes:
    """Apply the mutations ``ops`` (drawn from ``mutation``) to a file's bytes."""
    for op in ops:
        kind, frac = op[0], op[1]
        if not data:
            return data
        if kind == "truncate":
            data = data[: int(frac * len(data))]
        elif kind == "insert":
            i = int(frac * len(data))
            data = data[:i] + op[2] + data[i:]
        elif kind == "flip":
            i = _pick(len(data), frac)
            data = data[:i] + bytes([data[i] ^ op[2]]) + data[i + 1 :]
        elif kind == "delete_line":
            lines = data.split(b"\n")
            del lines[_pick(len(lines), frac)]
            data = b"\n".join(lines)
        else:
            pattern = {"number": _NUMBER, "delete_attr": _XML_ATTR}.get(kind, _LIST_ITEM)
            found = list(pattern.finditer(data))
            if not found:
                continue
            m = found[_pick(len(found), frac)]
            new = {"number": op[2] if kind == "number" else b"", "duplicate_item": m.group() * 2}.get(kind, b"")
            data = data[: m.start()] + new + data[m.end() :]
    return data


def check_outcome(read, names: list[str]) -> str:
    """Read a mutant; it must give a valid rig or a one-line CalibrationError naming one of ``names``."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            rig = read()
        except CalibrationError as exc:
            msg = str(exc)
            assert msg and "\n" not in msg, msg
            assert any(n in msg for n in names), msg
            return "error"
    validate_rig(rig)
    for cam in rig:
        for arr in (cam.K, cam.dist, cam.R, cam.t, np.asarray(cam.size, dtype=float)):
            assert np.all(np.isfinite(arr)), cam
    return "ok"


@functools.cache
def yml_pair() -> tuple[bytes, bytes]:
    with tempfile.TemporaryDirectory() as d:
        intri, extri = write_easymocap(load_calibration(SHIPPED / "Calib.toml"), d)
        return intri.read_bytes(), extri.read_bytes()


@FUZZ
@given(ops=mutations)
def test_fuzz_toml(ops):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "Calib.toml"
        p.write_bytes(mutate((SHIPPED / "Calib.toml").read_bytes(), ops))
        check_outcome(lambda: load_calibration(p), [str(p)])


@FUZZ
@given(ops=mutations)
def test_fuzz_qca(ops):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "Calib.qca.txt"
        p.write_bytes(mutate((SHIPPED / "Calib.qca.txt").read_bytes(), ops))
        check_outcome(lambda: load_calibration(p), [str(p)])


yml_mutants = st.tuples(st.sampled_from(["intri.yml", "extri.yml", "both"]), mutations, mutations)


def _write_yml_mutant(folder: Path, spec) -> None:
    which, ops_i, ops_e = spec
    intri, extri = yml_pair()
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "intri.yml").write_bytes(mutate(intri, ops_i) if which in ("intri.yml", "both") else intri)
    (folder / "extri.yml").write_bytes(mutate(extri, ops_e) if which in ("extri.yml", "both") else extri)


@FUZZ
@given(spec=yml_mutants)
def test_fuzz_easymocap(spec):
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d) / "calib"
        _write_yml_mutant(folder, spec)
        check_outcome(lambda: load_calibration(folder), [str(folder / "intri.yml"), str(folder / "extri.yml")])


_BATCH_SCRIPT = """
import sys, warnings
from ambicap.cameras import CalibrationError, load_calibration
warnings.simplefilter("ignore")
kept = []  # errors and their tracebacks stay alive until the interpreter exits
for folder in sys.argv[1:]:
    try:
        load_calibration(folder)
        print("ok")
    except CalibrationError as exc:
        kept.append(exc)
        print("error", len(str(exc).splitlines()))
"""


@settings(max_examples=4, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(batch=st.lists(yml_mutants, min_size=40, max_size=40))
def test_fuzz_easymocap_subprocess_exits_cleanly(batch):
    with tempfile.TemporaryDirectory() as d:
        folders = [Path(d) / f"m{i:02d}" for i in range(len(batch))]
        for folder, spec in zip(folders, batch):
            _write_yml_mutant(folder, spec)
        proc = subprocess.run(
            [sys.executable, "-c", _BATCH_SCRIPT, *map(str, folders)],
            capture_output=True,
            text=True,
            timeout=120,
            cwd=REPO,
            env={**os.environ, "PYTHONPATH": str(REPO)},
        )
    assert proc.returncode == 0, f"status {proc.returncode}: {proc.stderr[-2000:]}"
    lines = proc.stdout.splitlines()
    assert len(lines) == len(batch), proc.stdout
    assert all(line in ("ok", "error 1") for line in lines), proc.stdout

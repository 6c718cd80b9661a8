"""The command line: help, subcommands, one-line errors without tracebacks."""

import subprocess
import sys
from pathlib import Path

import pytest

from ambicap.cli import build_parser, main

DATA = Path(__file__).parent / "data"
SUBCOMMANDS = ("demo", "synth", "mocap", "calib")


def run(*args):
    return subprocess.run([sys.executable, "-m", "ambicap.cli", *args], capture_output=True, text=True, timeout=120)


def test_help_lists_subcommands():
    r = run("--help")
    assert r.returncode == 0
    for name in SUBCOMMANDS:
        assert name in r.stdout


@pytest.mark.parametrize("name", SUBCOMMANDS)
def test_each_subcommand_has_help(name):
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args([name, "--help"])
    assert e.value.code == 0


def test_calib_show_and_convert(tmp_path, capsys):
    assert main(["calib", "show", str(DATA / "calibration" / "Calib.qca.txt")]) == 0
    out = capsys.readouterr().out
    assert "4 camera(s)" in out and "cam_01" in out
    target = tmp_path / "c.toml"
    assert main(["calib", "convert", str(DATA / "calibration" / "Calib.qca.txt"), str(target)]) == 0
    assert target.exists()
    assert main(["calib", "show", str(target)]) == 0


@pytest.mark.parametrize(
    "args, words",
    [
        (("calib", "show", "missing.toml"), "not found"),
        (("mocap", "missing.bvh"), "missing.bvh"),
        (("synth", "--out", "x", "--cameras", "1"), "--cameras"),
        (("synth", "--out", "x", "--size", "big"), "--size"),
        (("synth", "--out", "x", "--distractors", "aliens"), "aliens"),
    ],
)
def test_bad_input_gives_one_line_error(args, words):
    r = run(*args)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip() and "%|" not in ln]
    assert len(lines) == 1 and words in lines[0], r.stderr


def test_mocap_fits_the_shipped_clip(capsys):
    assert main(["mocap", "--frames", "20"]) == 0
    out = capsys.readouterr().out
    assert "cmu_07_03_walk" in out and "residual mean" in out

"""Bad input found by fuzzing: option values, internal errors, memory, interrupted runs, failing extras.

The command line's promise: one line naming the file, camera or option, never a traceback, and a
run's results are never lost; ``run.json`` says whether the run finished and how many frames
every output file holds (:func:`ambicap.app.run_status`).
"""

import json
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from ambicap.app import RunStatus, check_particle_memory, max_particles, run_status, track
from ambicap.body import BodyModel
from ambicap.cli import main
from ambicap.io import open_inputs
from ambicap.synth.scene import SceneConfig, generate_scene
from ambicap.tracker import TrackerConfig
from ambicap.tracker.tracker import MAX_PARTICLES, ConfigError

MODEL = BodyModel()


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    states = np.repeat(MODEL.default_state()[None], 40, 0)
    states[:, 0] = np.linspace(0.0, 0.3, 40)
    cfg = SceneConfig(size=(160, 120), noise_sigma=1.0, seed=4, write_silhouettes=False)
    return generate_scene(states, MODEL, 25.0, tmp_path_factory.mktemp("bad") / "s", cfg, progress=False)


def one_error_line(capsys) -> str:
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip() and "%|" not in ln]
    assert len(err) == 1, err
    assert "Traceback" not in err[0]
    return err[0]


# ------------------------------------------------------------------ option values
@pytest.mark.parametrize(
    "options, words",
    [
        (("--seed", "-1"), "--seed: must be non-negative"),
        (("--seed", "x"), "--seed"),
        (("--particles", "0"), "--particles: need at least 10"),
        (("--particles", "-5"), "--particles: need at least 10"),
        (("--particles", "abc"), "--particles"),
        (("--particles", "1000000000"), f"--particles: at most {MAX_PARTICLES}"),
        (("--height", "-1"), "--height"),
        (("--height", "nan"), "--height"),
        (("--frames", "5:2"), "--frames"),
        (("--frames", "-3:"), "--frames"),
        (("--background-frames", "0"), "--background-frames"),
        (("--model", "legs"), "--model"),
    ],
)
def test_bad_track_option_gives_one_line_naming_it(tmp_path, capsys, options, words):
    # the options are checked before the inputs: the scene folder need not exist
    assert exit_code(["track", str(tmp_path / "scene"), "--out", str(tmp_path / "o"), *options]) == 2
    line = one_error_line(capsys)
    assert line.startswith("ambicap track: error:") and words in line, line
    assert not (tmp_path / "o").exists()


def exit_code(argv) -> int:
    """``main(argv)``, or the status of the SystemExit argparse raises."""
    try:
        return main(argv)
    except SystemExit as e:
        return int(e.code)


@pytest.mark.parametrize(
    "args, words",
    [
        (("synth", "--out", "x", "--fps", "0"), "--fps"),
        (("synth", "--out", "x", "--frames", "0"), "--frames"),
        (("synth", "--out", "x", "--seed", "-1"), "--seed"),
        (("synth", "--out", "x", "--noise", "-2"), "--noise"),
        (("synth", "--out", "x", "--start", "inf"), "--start"),
        (("synth", "--out", "x", "--size", "90000x90000"), "--size"),
        (("demo", "--cameras", "1"), "--cameras"),
        (("mocap", "--fps", "0"), "--fps"),
        (("mocap", "--frames", "-1"), "--frames"),
        (("calib", "show", "c.toml", "--units", "feet"), "--units"),
        (("status", "no_such_run"), "no run.json"),
    ],
)
def test_bad_option_of_other_subcommands_gives_one_line(capsys, args, words):
    assert exit_code(list(args)) == 2
    line = one_error_line(capsys)
    assert words in line, line


def test_tracker_config_names_the_field():
    for kw, field in [
        (dict(seed=-1), "seed"),
        (dict(seed=1.5), "seed"),
        (dict(particles=True), "particles"),
        (dict(subject_height=3.0), "subject_height"),
        (dict(sigma_s1=0.0), "sigma_s1"),
        (dict(alpha=1.5), "alpha"),
        (dict(unreliable_below=float("nan")), "unreliable_below"),
        (dict(lost_after=0), "lost_after"),
    ]:
        with pytest.raises(ConfigError, match=f"TrackerConfig.{field}") as e:
            TrackerConfig(**kw)
        assert e.value.field == field
    TrackerConfig(seed=2**40, reinit_drop=np.inf, switch_margin=np.inf, subject_height=1.6)


# ------------------------------------------------------------------ internal errors
def test_an_internal_error_is_one_line_and_debug_shows_it(monkeypatch, capsys):
    import ambicap.cli as cli

    def broken(args):
        raise TypeError("unsupported operand type(s) for +: 'int' and 'NoneType'")

    monkeypatch.setattr(cli, "_cmd_calib", broken)  # build_parser() reads it when main() calls it
    monkeypatch.delenv("AMBICAP_DEBUG", raising=False)
    assert main(["calib", "show", "x.toml"]) == 1
    line = one_error_line(capsys)
    assert line.startswith("ambicap: internal error: TypeError: unsupported operand") and "--debug" in line
    with pytest.raises(TypeError):
        main(["--debug", "calib", "show", "x.toml"])
    monkeypatch.setenv("AMBICAP_DEBUG", "1")
    with pytest.raises(TypeError):
        main(["calib", "show", "x.toml"])


# ------------------------------------------------------------------ memory
def test_particles_are_bounded_by_memory():
    gib = 2**30
    icond, hybrid = TrackerConfig(particles=100_000), TrackerConfig(filter="hybrid", particles=100_000)
    # the hybrid filter's layer 2 holds an (N, N) mixture density: it is bounded far lower
    assert max_particles(hybrid, 2, 8 * gib) < 20_000 < max_particles(icond, 2, 8 * gib)
    check_particle_memory(icond, 2, 8 * gib)
    with pytest.raises(ConfigError, match="use at most") as e:
        check_particle_memory(hybrid, 2, 8 * gib)
    assert e.value.field == "particles"
    with pytest.raises(ConfigError, match="GiB"):
        check_particle_memory(icond, 4, 64 * 2**20)


def test_too_many_particles_fail_before_any_work(scene, tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["track", str(scene), "--filter", "hybrid", "--particles", str(MAX_PARTICLES), "--out", str(out)]) == 2
    line = one_error_line(capsys)
    assert "--particles:" in line and "GiB" in line and "use at most" in line
    assert not out.exists()


# ------------------------------------------------------------------ interrupted runs
def start_track(scene, out):
    # SIGINT is restored to its default so that Python turns it into KeyboardInterrupt even when
    # the test runner itself ignores it (a background job).
    return subprocess.Popen(
        [sys.executable, "-m", "ambicap.cli", "track", str(scene), "--particles", "600", "--no-video"]
        + ["--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def rows(path) -> int:
    return max(0, path.read_text().count("\n") - 1) if path.exists() else 0


#: how long a run may take to write its first frames before the test stops waiting (a stuck run must
#: not hang the suite); not a speed requirement: the test goes on, and fails on what the run did
WAIT_CAP_S = 900.0


def wait_for_rows(proc, path, frames: int) -> None:
    """Until ``path`` has ``frames`` rows, the process has ended, or :data:`WAIT_CAP_S` has passed."""
    deadline = time.monotonic() + WAIT_CAP_S
    while rows(path) < frames and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert proc.poll() is None, proc.communicate()  # still running, so that the signal interrupts it


def signal_after_a_few_frames(proc, out, signum, frames=3):
    wait_for_rows(proc, out / "joints.csv", frames)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=120)
    return proc.returncode, err


@pytest.mark.parametrize(
    "signum, code, state", [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")]
)
def test_ctrl_c_and_sigterm_leave_a_consistent_run(scene, tmp_path, signum, code, state):
    out = tmp_path / "run"
    rc, err = signal_after_a_few_frames(start_track(scene, out), out, signum)
    assert rc == code, err
    assert "Traceback" not in err and "files written so far are kept" in err
    run = json.loads((out / "run.json").read_text())
    n = rows(out / "joints.csv")
    assert 3 <= n < 40
    assert run["status"] == state
    assert run["frames_written"] == run["frames"] == n == rows(out / "states.csv")
    trc_rows = (out / "ambicap.trc").read_text().splitlines()[5:]
    assert len([r for r in trc_rows if r.strip()]) == n
    status = run_status(out)
    assert (status.state, status.frames_written) == (state, n)
    assert status.pid == run["pid"] and status.host == socket.gethostname()


def test_a_killed_run_is_told_from_a_running_one(scene, tmp_path, capsys):
    out = tmp_path / "run"
    proc = start_track(scene, out)
    wait_for_rows(proc, out / "joints.csv", 3)
    assert run_status(out).state == "running"
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    run = json.loads((out / "run.json").read_text())
    assert run["status"] == "running" and run["pid"] == proc.pid and run["updated"]
    status = run_status(out)
    assert status.state == "killed"
    assert status.frames_written == min(rows(out / "joints.csv"), rows(out / "states.csv")) >= 3
    assert main(["status", str(out)]) == 3
    assert "killed" in capsys.readouterr().out


def test_run_status_of_a_reused_pid_and_of_another_host(tmp_path):
    (tmp_path / "joints.csv").write_text("frame,time_s\n0,0\n1,0.04\n2,0.0")  # the last row is cut off
    log = {"status": "running", "pid": os.getpid(), "host": socket.gethostname(), "process_start": -1}
    (tmp_path / "run.json").write_text(json.dumps(log))
    status = run_status(tmp_path)
    assert isinstance(status, RunStatus) and status.state == "killed" and status.frames_written == 2
    log.update(host="elsewhere", process_start=None)
    (tmp_path / "run.json").write_text(json.dumps(log))
    assert run_status(tmp_path).state == "running"
    (tmp_path / "run.json").write_text(json.dumps({"status": "failed", "frames_written": 7, "message": "E: x"}))
    assert run_status(tmp_path).line().endswith("7 frame(s) written: E: x")
    (tmp_path / "run.json").write_text("{")
    with pytest.raises(ValueError, match="run.json cannot be read"):
        run_status(tmp_path)


# ------------------------------------------------------------------ work done, then failure
def test_a_malformed_ground_truth_only_warns(scene, tmp_path, caplog):
    import shutil

    copy = tmp_path / "scene"
    shutil.copytree(scene, copy)
    (copy / "groundtruth" / "joints.csv").write_text("frame,time_s,pelvis_x\n0,zero,abc\n1,2\n")
    out = tmp_path / "o"
    assert main(["track", str(copy), "--frames", "0:4", "--particles", "50", "--no-video", "--out", str(out)]) == 0
    assert "could not compare with the ground truth" in caplog.text and "joints.csv" in caplog.text
    assert rows(out / "joints.csv") == 4 and json.loads((out / "run.json").read_text())["status"] == "complete"


def test_failing_extras_never_fail_the_run(scene, tmp_path, monkeypatch):
    import ambicap.app.collectors as collectors

    def no_plot(*args, **kwargs):
        raise RuntimeError("no display")

    class BrokenAtTheEnd:
        def open(self, context):
            pass

        def write(self, frame):
            pass

        def close(self, summary):
            raise OSError("disk quota exceeded")

    monkeypatch.setattr(collectors, "plot_trajectories", no_plot)
    with open_inputs(scene=scene, frames="0:4") as inp:
        summary = track(
            inp, tmp_path / "o", TrackerConfig(particles=50), no_video=True, progress=False, collect=[BrokenAtTheEnd()]
        )
    assert summary.status == "complete" and any("disk quota" in w for w in summary.warnings)
    run = json.loads((tmp_path / "o" / "run.json").read_text())
    assert run["status"] == "complete" and run["frames_written"] == 4 and run["warnings"]
    assert rows(tmp_path / "o" / "joints.csv") == 4 and not (tmp_path / "o" / "trajectories.png").exists()


def test_an_output_path_that_is_a_file_and_a_holdout_leaving_one_camera(scene, tmp_path, capsys):
    blocker = tmp_path / "out.txt"
    blocker.write_text("")
    assert main(["track", str(scene), "--out", str(blocker)]) == 2
    assert one_error_line(capsys).endswith(f"--out: {blocker} exists and is not a folder")
    assert main(["cues", str(scene), "--out", str(blocker)]) == 2
    assert "--out:" in one_error_line(capsys)
    assert main(["evaluate", str(scene), "--holdout", "cam01", "--out", str(tmp_path / "o")]) == 2
    assert "--holdout: cam01 leaves 1 camera(s)" in one_error_line(capsys)
    # the same check (track()'s) names the file's table and key when the setting came from --config
    config = tmp_path / "run.toml"
    config.write_text('[run]\nholdout = "cam01"\n')
    assert main(["track", str(scene), "--config", str(config), "--out", str(tmp_path / "o")]) == 2
    line = one_error_line(capsys)
    assert line.endswith(f"{config}: [run] holdout: cam01 leaves 1 camera(s) to track with; tracking needs 2"), line
    assert not (tmp_path / "o").exists()

"""The end-of-run smoother: zero lag, circular yaw, gaps and re-initialisations, and the rewritten outputs."""

import numpy as np
import pytest

from ambicap.body.angles import joint_angles
from ambicap.filters.smoothing import MIN_RUN, ButterworthSmoother, check_cutoff, runs_of, smooth_states

FPS = 30.0


def _noisy_track(T=300, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(T) / FPS
    clean = np.stack([0.3 * np.sin(2 * np.pi * 0.7 * t), 0.1 * np.cos(2 * np.pi * 1.3 * t) + 0.05 * t], axis=1)
    return t, clean, clean + rng.normal(0.0, 0.02, clean.shape)


def test_smoothing_removes_noise_without_lag():
    _, clean, noisy = _noisy_track()
    out = ButterworthSmoother().smooth(noisy, FPS)
    err_raw = np.sqrt(np.mean((noisy - clean) ** 2))
    err_smooth = np.sqrt(np.mean((out - clean) ** 2))
    assert err_smooth < 0.7 * err_raw  # white noise keeps about 6/15 of its variance below 6 Hz
    for d in range(clean.shape[1]):
        a, b = clean[:, d] - clean[:, d].mean(), out[:, d] - out[:, d].mean()
        lags = np.arange(-10, 11)
        xc = [np.dot(a[max(0, -k) : len(a) - max(0, k)], b[max(0, k) : len(b) - max(0, -k)]) for k in lags]
        assert lags[int(np.argmax(xc))] == 0


def test_circular_dof_unwrapped_through_pi():
    t = np.arange(120) / FPS
    yaw = (2.0 + 1.5 * t + np.pi) % (2 * np.pi) - np.pi  # a steady turn crossing +-pi
    out = ButterworthSmoother().smooth(yaw[:, None], FPS, circular=np.array([True]))[:, 0]
    d = (out - yaw + np.pi) % (2 * np.pi) - np.pi
    assert np.max(np.abs(d)) < 1e-3
    assert np.all((out > -np.pi - 1e-12) & (out <= np.pi + 1e-12))


def test_gaps_stay_gaps_and_runs_are_separate():
    _, _, noisy = _noisy_track(100)
    x = noisy.copy()
    short = slice(72, 72 + MIN_RUN - 1)
    x[40:45] = np.nan
    x[70:72] = np.nan
    x[short] += 5.0  # a run too short to smooth: stays raw
    x[short.stop : short.stop + 2] = np.nan
    x[short.stop + 2 :] -= 3.0
    assert runs_of(np.isfinite(x[:, 0])) == [(0, 40), (45, 70), (72, short.stop), (short.stop + 2, 100)]
    out = ButterworthSmoother().smooth(x, FPS)
    assert np.array_equal(np.isnan(out), np.isnan(x))
    assert np.array_equal(out[short], x[short])
    # nothing of the later runs (offsets +5, -3) leaks into the first two
    assert np.max(np.abs(out[:70][np.isfinite(out[:70, 0])] - noisy[:70][np.isfinite(out[:70, 0])])) < 0.1


def test_reinitialisation_starts_a_new_run():
    valid = np.ones(20, bool)
    valid[5] = False
    breaks = np.zeros(20, bool)
    breaks[12] = True
    assert runs_of(valid, breaks) == [(0, 5), (6, 12), (12, 20)]
    x = np.zeros((40, 1))
    x[20:] = 1.0  # a re-initialisation jumps
    out = ButterworthSmoother().smooth(x, FPS, breaks=np.arange(40) == 20)
    assert np.array_equal(out, x)  # constant runs are unchanged, the step is not smeared
    smeared = ButterworthSmoother().smooth(x, FPS)
    assert not np.allclose(smeared, x)


def test_nyquist_and_options():
    assert check_cutoff(6.0, 30.0) is None
    reason = check_cutoff(15.0, 30.0)
    assert reason is not None and "Nyquist" in reason and "\n" not in reason
    with pytest.raises(ValueError, match="Nyquist"):
        ButterworthSmoother(cutoff_hz=20.0).smooth(np.zeros((50, 1)), 30.0)
    with pytest.raises(ValueError, match="cutoff"):
        ButterworthSmoother(cutoff_hz=0.0)
    with pytest.raises(ValueError, match="order"):
        ButterworthSmoother(order=0)


def test_smooth_states_list_keeps_none():
    _, _, noisy = _noisy_track(60)
    states = [None if i in (10, 11) else noisy[i] for i in range(60)]
    out = smooth_states(states, FPS)
    assert out[10] is None and out[11] is None
    assert all(o is not None and o.shape == (2,) for i, o in enumerate(out) if i not in (10, 11))


# ---------------------------------------------------------------- end to end: the rewritten outputs


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    from ambicap.body import BodyModel
    from ambicap.synth.scene import SceneConfig, generate_scene

    model = BodyModel()
    n = 16
    x = np.tile(model.default_state(), (n, 1))
    x[:, 0] = np.linspace(0, 0.4, n)
    x[:, model.dof_index["l_shoulder_flex"]] = 0.4 * np.sin(np.linspace(0, 2 * np.pi, n))
    out = tmp_path_factory.mktemp("scene")
    return generate_scene(x, model, 25.0, out / "s", SceneConfig(n_cameras=2, seed=3, noise_sigma=1.0), progress=False)


class _Recorder:
    """Keeps the raw states the collectors are given; optionally fails at frame ``fail_at``."""

    def __init__(self, fail_at=None):
        self.states, self.fail_at = [], fail_at

    def open(self, context):
        pass

    def write(self, frame):
        if frame.index == self.fail_at:
            raise RuntimeError("stop here")
        self.states.append(frame.state)

    def close(self, summary):
        pass


def _run(scene, out, **options):
    from ambicap.app import track
    from ambicap.io import open_inputs
    from ambicap.tracker import TrackerConfig

    inp = open_inputs(scene=scene)
    try:
        return track(inp, out, TrackerConfig(particles=100), no_video=True, progress=False, **options)
    finally:
        inp.close()


def _read_states(path):
    rows = [ln.split(",") for ln in path.read_text().splitlines()[1:]]
    return np.array([[float(v) if v else np.nan for v in r[2:]] for r in rows])


def test_smoothed_outputs_agree_with_each_other(scene, tmp_path):
    import json

    import bvhio

    from ambicap.body import BodyDimensions, BodyModel
    from ambicap.io.outputs import ZUP_TO_TRC_YUP, read_trc
    from ambicap.io.scene import read_joints_csv

    rec = _Recorder()
    out = tmp_path / "run"
    _run(scene, out, collect=[rec])
    run = json.loads((out / "run.json").read_text())
    assert run["smoothing"] == {"method": "butterworth", "order": 4, "cutoff_hz": 6.0, "applied": True}
    states = _read_states(out / "states.csv")
    raw = np.array(rec.states, float)
    assert states.shape == raw.shape and np.isfinite(states).all()
    assert not np.allclose(states, raw, atol=1e-6)  # smoothed
    # smoothing moves the trajectory little: the jitter, not the motion
    assert np.max(np.abs(states[:, :3] - raw[:, :3])) < 0.15
    model = BodyModel(BodyDimensions.from_dict(run["model"]["dimensions"]), run["model"]["kind"])
    _, _, joints = read_joints_csv(out / "joints.csv")
    assert np.allclose(joints, model.joints(states), atol=1e-6)
    # angles.csv follows the smoothed joints, not the raw ones
    assert np.allclose(_read_states(out / "angles.csv"), joint_angles(joints), atol=1e-5)
    assert not np.allclose(_read_states(out / "angles.csv"), joint_angles(model.joints(raw)), atol=1e-3)
    _, names, _, _, trc = read_trc(out / "ambicap.trc")
    assert np.allclose(trc @ ZUP_TO_TRC_YUP, joints, atol=1e-6)  # TRC axes back to the world's
    assert bvhio.readAsBvh(str(out / "ambicap.bvh")).FrameCount == len(states)
    assert not (out / ".smoothing.tmp").exists()


def test_no_smooth_keeps_the_raw_rows_and_says_so(scene, tmp_path):
    import json

    from ambicap.io.scene import read_joints_csv

    rec = _Recorder()
    _run(scene, tmp_path / "raw", collect=[rec], smooth=False)
    states = _read_states(tmp_path / "raw" / "states.csv")
    assert np.allclose(states, np.array(rec.states, float), atol=1e-7)
    _, _, joints = read_joints_csv(tmp_path / "raw" / "joints.csv")
    assert np.allclose(_read_states(tmp_path / "raw" / "angles.csv"), joint_angles(joints), atol=1e-5)
    assert json.loads((tmp_path / "raw" / "run.json").read_text())["smoothing"] == {"method": "none", "applied": False}


def test_a_run_that_stops_keeps_the_raw_rows(scene, tmp_path):
    import json

    rec = _Recorder(fail_at=9)
    with pytest.raises(RuntimeError):
        _run(scene, tmp_path / "stopped", collect=[rec])
    run = json.loads((tmp_path / "stopped" / "run.json").read_text())
    assert run["status"] == "failed" and run["smoothing"]["applied"] is False
    states = _read_states(tmp_path / "stopped" / "states.csv")
    assert len(states) == 10  # frame 9 reached the built-in writers before the failing collector
    assert np.allclose(states[:9], np.array(rec.states, float), atol=1e-7)


def test_cutoff_above_nyquist_is_one_warning(scene, tmp_path):
    import json

    summary = _run(scene, tmp_path / "nyq", smooth_cutoff=13.0)  # the scene is 25 fps
    assert any("Nyquist" in w for w in summary.warnings)
    run = json.loads((tmp_path / "nyq" / "run.json").read_text())
    assert run["smoothing"]["applied"] is False and "Nyquist" in run["smoothing"]["reason"]


@pytest.mark.parametrize("value", ["0", "-3", "nan", "inf", "abc"])
def test_bad_smooth_cutoff_is_one_line_naming_it(tmp_path, capsys, value):
    from ambicap.cli import main

    try:
        code = main(["track", str(tmp_path / "scene"), "--out", str(tmp_path / "o"), "--smooth-cutoff", value])
    except SystemExit as e:
        code = int(e.code)
    assert code == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and "--smooth-cutoff" in err[0] and "Traceback" not in err[0], err
    assert not (tmp_path / "o").exists()


def test_smooth_options_parse():
    from ambicap.cli import build_parser

    p = build_parser()
    assert p.parse_args(["track", "s"]).smooth is None
    assert p.parse_args(["track", "s", "--no-smooth"]).smooth is False
    args = p.parse_args(["track", "s", "--smooth", "--smooth-cutoff", "4"])
    assert args.smooth is True and args.smooth_cutoff == 4.0


def test_jitter_is_zero_on_uniform_motion_and_measures_noise():
    from ambicap.eval import jitter

    rng = np.random.default_rng(0)
    steady = np.zeros((50, 17, 3)) + np.arange(50)[:, None, None] * np.array([0.01, -0.02, 0.0])
    assert jitter(steady) == pytest.approx(0.0, abs=1e-12)
    noisy = steady + rng.normal(0.0, 0.01, steady.shape)
    # the second difference of white noise of sd s has sd sqrt(6) s per axis; its 3-D norm has mean 1.596 of that
    assert jitter(noisy) == pytest.approx(0.01 * np.sqrt(6) * 1.596, rel=0.1)
    noisy[20] = np.nan  # frames 19-21 lose their triples
    assert np.isfinite(jitter(noisy))
    assert np.isnan(jitter(np.full((10, 17, 3), np.nan)))


def test_only_reinitialisations_that_jump_split_the_trajectory():
    from ambicap.filters.smoothing import jump_breaks

    joints = np.zeros((6, 17, 3))
    joints[3:] += 0.5  # the body jumps 0.5 m at frame 3
    joints[4:] += 0.05  # and moves 5 cm at frame 4
    joints[5] = np.nan
    reinit = np.array([True, False, True, True, True, True])
    assert list(jump_breaks(joints, reinit)) == [True, False, False, True, False, True]
    assert list(jump_breaks(joints, reinit, 0.0)) == [True, False, False, True, True, True]
    assert not jump_breaks(joints, reinit, np.inf)[1:5].any()


def test_a_jump_between_euler_branches_splits_the_run():
    from ambicap.filters.smoothing import angle_breaks

    t = np.arange(60) / 30.0
    x = np.zeros((60, 5))
    x[:, 0] = 0.5 * t  # a translation moving steadily: never a break
    x[:, 3] = 0.8 * np.sin(2 * np.pi * 1.5 * t)  # a fast joint, 7.5 rad/s at most: 0.25 rad a frame
    x[30:, 4] = np.pi - 0.1  # the other Euler triple of the same rotation from frame 30 on
    x[:, 4] += 0.05 * np.sin(t)
    x[:, 2] = np.where(np.arange(60) % 2, 3.0, -3.0)  # translations are not angles, whatever they do
    angles = np.array([False, False, False, True, True])
    breaks = angle_breaks(list(x), angles)
    assert np.flatnonzero(breaks).tolist() == [30]
    # circular DOFs compare modulo 2 pi: a yaw through +-pi is not a jump
    yaw = np.where(np.arange(60) < 20, np.pi - 0.01, -np.pi + 0.01)
    assert not angle_breaks(list(yaw[:, None]), np.array([True]), circular=np.array([True])).any()
    # with the break, a low-pass does not smear the jump into the frames around it
    states = [s for s in x[:, 3:]]
    smoothed = np.array(smooth_states(states, 30.0, breaks=angle_breaks(states, np.array([True, True]))))
    across = np.array(smooth_states(states, 30.0))
    assert np.abs(smoothed[25:36, 1] - x[25:36, 4]).max() < 0.05
    assert np.abs(across[25:36, 1] - x[25:36, 4]).max() > 0.5


@pytest.mark.parametrize("plot_first", [True, False])
def test_the_plot_draws_the_smoothed_joints_whatever_the_collector_order(tmp_path, monkeypatch, plot_first):
    """The trajectories plot smooths its own rows: placed before the smoothing collector (or after it), it
    draws the joints the rewritten joints.csv holds."""
    from types import SimpleNamespace

    import ambicap.app.collectors as collectors
    from ambicap.app.collectors import FrameRecord, TrajectoryPlot
    from ambicap.app.smoothing import SmoothingCollector
    from ambicap.app.summary import RunSummary
    from ambicap.body import BodyModel
    from ambicap.io.scene import read_joints_csv

    drawn = {}
    monkeypatch.setattr(collectors, "plot_trajectories", lambda joints, times, path: drawn.update(j=joints, t=times))
    model = BodyModel()
    rng = np.random.default_rng(0)
    x = np.tile(model.default_state(), (20, 1))
    x[:, 0] = np.linspace(0, 0.4, 20) + rng.normal(0, 0.01, 20)
    x[:, model.dof_index["l_shoulder_flex"]] = 0.4 * np.sin(np.linspace(0, 2 * np.pi, 20)) + rng.normal(0, 0.05, 20)
    summary = RunSummary(tmp_path)
    pipeline = SimpleNamespace(model=model)
    ctx = SimpleNamespace(out_dir=tmp_path, name="run", fps=25.0, pipeline=pipeline, summary=summary)
    smoothing, plot = SmoothingCollector(ButterworthSmoother()), TrajectoryPlot(smoother=ButterworthSmoother())
    order = [plot, smoothing] if plot_first else [smoothing, plot]
    for c in order:
        c.open(ctx)
    for i, state in enumerate(x):
        step = SimpleNamespace(
            state=state, joints=model.joints(state).reshape(17, 3), confidence=0.9, reinitialised=i == 0
        )
        frame = FrameRecord(index=i, t=i / 25.0, images={}, step=None if i == 7 else step, cameras_ok=2)
        for c in order:
            c.write(frame)
    summary.status = "complete"
    for c in order:
        c.close(summary)
    frames, times, joints = read_joints_csv(tmp_path / "joints.csv")
    est = ~np.isnan(joints).any(axis=(1, 2))
    assert est.sum() == 19 and len(drawn["j"]) == 19
    # joints.csv is written to its precision
    assert np.allclose(drawn["j"], joints[est], atol=1e-6) and np.allclose(drawn["t"], times[est])
    assert not np.allclose(drawn["j"], model.joints(np.delete(x, 7, axis=0)), atol=1e-4)  # smoothed, not raw

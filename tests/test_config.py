"""The one configuration file (ambicap.app.config): template, round trips, one-line errors, command line, reruns."""

import dataclasses
import inspect
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ambicap.app import track
from ambicap.app.config import ConfigFileError, RunConfig, config_text, load_config
from ambicap.app.config_io import build
from ambicap.cli import build_parser, main
from ambicap.cli_common import _run_config


def write(tmp_path: Path, text: str, name: str = "run.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def error_of(path: Path) -> str:
    with pytest.raises(ConfigFileError) as e:
        load_config(path)
    text = str(e.value)
    assert "\n" not in text and text.startswith(f"{path}:"), text
    return text


def changed_config() -> RunConfig:
    """A configuration with settings changed in every section, a None sub-section and nested tuples among them."""
    rc = RunConfig()
    return rc.replace(
        run={"cameras": ("cam01", "cam02"), "frames": "0:3", "background_frames": 7, "oracle_noise": 0.01},
        cues={"skin_threshold": 0.6, "facing": None, "working_box": (320, 240), "bayer": "BG"},
        tracker={"filter": "hybrid", "particles": 123, "seed": 4, "subject_height": 1.8, "reinit_drop": np.inf},
        refine={"max_nfev": 2, "leg_grid": ((0.0, 0.3), (0.1,), (0.5, 1.0)), "thigh_rise_max": None},
        filter={"n_layer2": 50, "layer2_proposal": "global"},
        outputs={"video": False, "marker_names": "pose2sim"},
        smoothing={"enabled": False, "cutoff_hz": 4.0},
    )


# ------------------------------------------------------------------------------- round trips
def test_the_template_reads_back_to_the_defaults(tmp_path):
    text = config_text()
    assert load_config(write(tmp_path, text)).to_dict() == RunConfig().to_dict()
    # every setting is in it, and the settings' own documentation is its comments
    for section, values in RunConfig().to_dict().items():
        assert f"[{section}]" in text
        if isinstance(values, dict):
            for key, value in values.items():
                assert f"\n{key} = " in text or isinstance(value, dict), (section, key)
    assert "# chromaticity distortion threshold, in sigmas." in text  # BackgroundParams' docstring
    assert "# Weight of the keypoint term" in text  # a #: comment of TrackerConfig
    assert "#   n_layer2 = " in text  # the hybrid filter's options, listed under [filter]


def test_a_changed_configuration_round_trips_through_toml_and_json(tmp_path):
    rc = changed_config()
    back = load_config(write(tmp_path, config_text(rc)))
    assert back.to_dict() == rc.to_dict()
    assert back.cues.facing is None and back.refine.leg_grid == ((0.0, 0.3), (0.1,), (0.5, 1.0))
    assert back.tracker.reinit_drop == np.inf and back.run.cameras == ("cam01", "cam02")
    cfg = back.tracker_config()
    assert cfg.refine_options == {"max_nfev": 2, "leg_grid": ((0.0, 0.3), (0.1,), (0.5, 1.0)), "thigh_rise_max": None}
    assert cfg.filter_options == {"n_layer2": 50, "layer2_proposal": "global"} and cfg.particles == 123
    as_json = write(tmp_path, json.dumps({"status": "complete", "config": rc.to_dict()}), "run.json")
    assert load_config(as_json).to_dict() == rc.to_dict()
    # without comments it is the same configuration
    assert load_config(write(tmp_path, config_text(rc, comments=False), "bare.toml")).to_dict() == rc.to_dict()


def test_the_filter_options_listed_in_the_template_are_those_the_filter_takes(tmp_path):
    import re

    from ambicap.filters import FILTER_SPECS

    text = config_text()
    for spec in FILTER_SPECS:
        block = re.search(rf"^# filter {'/'.join(spec.names)}:\n((?:#   .*\n)+)", text, re.M)
        assert block, spec.name
        options = "".join(line[4:] + "\n" for line in block.group(1).splitlines())
        rc = load_config(write(tmp_path, f"[tracker]\nfilter = {spec.name!r}\n\n[filter]\n{options}"))
        cfg = rc.tracker_config()
        assert set(cfg.filter_options) <= set(spec.options) and cfg.filter_options
        # as listed, they are the values the filter gets without them (from [tracker], else its own defaults)
        derived = dataclasses.replace(cfg, filter_options={}).resolved_filter_options()
        for name, value in cfg.filter_options.items():
            expected = derived.get(name, spec.defaults[name])
            assert value == (list(expected) if isinstance(expected, tuple) else expected), (spec.name, name)


def test_keys_left_out_keep_their_defaults(tmp_path):
    rc = load_config(write(tmp_path, "[tracker]\nparticles = 800\n\n[cues.background]\ntau_cd = 5\n"))
    expected = RunConfig().to_dict()
    expected["tracker"]["particles"] = 800
    expected["cues"]["background"]["tau_cd"] = 5.0
    assert rc.to_dict() == expected
    assert isinstance(rc.cues.background.tau_cd, float)  # an integer in the file, a float setting


def test_the_loader_walks_any_settings_class():
    """Fields come from the classes: a class the loader has never seen reads with nested tables and None."""

    @dataclasses.dataclass
    class Inner:
        size: float = 1.0
        names: tuple = ("a",)

    @dataclasses.dataclass
    class Outer:
        count: int = 1
        inner: Inner | None = dataclasses.field(default_factory=Inner)
        label: str | None = "x"

    got = build(Outer, {"count": 3, "inner": {"names": ["b", "c"]}, "label": "none"}, "f.toml")
    assert got == Outer(3, Inner(1.0, ("b", "c")), None)
    assert build(Outer, {"inner": "none"}, "f.toml").inner is None
    with pytest.raises(ConfigFileError, match=r"^f.toml: \[inner\] unknown key 'nmes' \(did you mean 'names'\?\)$"):
        build(Outer, {"inner": {"nmes": []}}, "f.toml")


# ------------------------------------------------------------------------------------ errors
@pytest.mark.parametrize(
    "text, words",
    [
        ("[tracker]\nparticles = 3\n", "[tracker] particles: need at least 10 particles, not 3"),
        ("[tracker]\nparticles = 3.5\n", "[tracker] particles: expected an integer, got float 3.5"),
        ("[tracker]\nsubject_height = 9.0\n", "[tracker] subject_height: must be a number above 0.5"),
        ("[tracker]\nfilter = 'kalman'\n", "[tracker] filter: must be one of"),
        ("[cues]\nfoo = 1\n", "[cues] unknown key 'foo'"),
        ("[cues]\nfsp = 1\n", "[cues] unknown key 'fsp' (did you mean 'fps'?)"),
        ("[cues]\nmask_threshold = 2\n", "[cues] mask_threshold must be in (0, 1)"),
        ("[cues]\nworking_box = 3\n", "[cues] working_box: expected an array, got int 3"),
        ("[cues.background]\ntau_cd = 'x'\n", "[cues.background] tau_cd: expected a number, got str 'x'"),
        ("[cues.facing]\nd0 = true\n", "[cues.facing] d0: expected a number, got bool True"),
        ("[cues.background]\nrate = 0\n", "[cues.background] rate must be in (0, 1], not 0.0"),
        ("[cues.label]\nmax_misses = 0\n", "[cues.label] max_misses must be an integer of at least 1, not 0"),
        ("[cues.facing]\ndecay = 1.5\n", "[cues.facing] decay must be in [0, 1], not 1.5"),
        ("[cues.apex]\nz_lo = 3.0\n", "[cues.apex] z_lo must be a number below z_hi (2.3), not 3.0"),
        ("[cues.match]\nepi_px = -1\n", "[cues.match] epi_px must be positive, not -1.0"),
        # the extractor sets the match's room from [cues] room_lo / room_hi: no key of its own
        ("[cues.match]\nroom_lo = [0, 0, 0]\n", "[cues.match] unknown key 'room_lo'"),
        ("[refine]\nsigma_parts = 0\n", "[refine] sigma_parts must be positive"),
        ("[filter]\nlam = 2\n", "[filter] unknown key 'lam' for filter 'icondensation'"),
        ("[tracker]\nfilter = 'hybrid'\n[filter]\nn_layer = 3\n", "(did you mean 'n_layer2'?)"),
        ("[filter]\nprior_mean = 1\n", "[filter] 'prior_mean' is set by the tracker"),
        ("[tracker]\nrefine_options = {}\n", "[tracker] unknown key 'refine_options'"),
        ("[run]\nbackground_frames = 0\n", "[run] background_frames: must be at least 1, not 0"),
        ("[run]\nsync = 'auto'\noffsets = 'cam01=2'\n", "[run] offsets: give either --sync auto or --offsets"),
        ("[smoothing]\ncutoff_hz = -1\n", "[smoothing] cutoff_hz: must be a positive finite number"),
        ("[outputs]\nvideo = 'yes'\n", "[outputs] video: expected true or false"),
        ("[runs]\n", "unknown section [runs] (did you mean [run]?)"),
        ("run = 3\n", "[run] expected a table of settings"),
    ],
)
def test_a_bad_setting_is_one_line_naming_the_file_table_and_key(tmp_path, text, words):
    path = write(tmp_path, text)
    line = error_of(path)
    assert words in line, line


def test_bad_syntax_names_the_line(tmp_path):
    line = error_of(write(tmp_path, "[tracker]\nparticles = 800\nseed = \n"))
    assert "not valid TOML" in line and "line 3" in line, line
    line = error_of(write(tmp_path, '{"config": {"tracker": }', "run.json"))
    assert "not valid JSON" in line and "line 1" in line, line
    assert "no such configuration file" in error_of(tmp_path / "missing.toml")
    assert "without 'config'" in error_of(write(tmp_path, '{"status": "complete"}', "old.json"))


_TEMPLATE = config_text(changed_config())


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.integers(0, len(_TEMPLATE)), length=st.integers(0, 12), junk=st.text(max_size=8))
def test_a_garbled_file_loads_or_is_one_line(tmp_path, cut, length, junk):
    text = _TEMPLATE[:cut] + junk + _TEMPLATE[cut + length :]
    path = write(tmp_path, text)
    try:
        load_config(path)
    except ConfigFileError as e:
        assert "\n" not in str(e) and str(e).startswith(f"{path}:"), str(e)


# ------------------------------------------------------------------------------ command line
def test_track_write_config_writes_the_template(tmp_path, capsys):
    target = tmp_path / "run.toml"
    assert main(["track", "--write-config", str(target)]) == 0
    assert target.read_text() == config_text()
    assert main(["track", "--write-config", "-"]) == 0
    assert capsys.readouterr().out.endswith(config_text())


def test_options_given_override_the_file_and_the_others_do_not(tmp_path, capsys):
    path = write(tmp_path, "[tracker]\nparticles = 800\nseed = 7\n[refine]\nmax_nfev = 2\n[outputs]\nvideo = false\n")
    parse = build_parser().parse_args
    rc = _run_config(parse(["track", "scene", "--config", str(path)]))
    assert (rc.tracker.particles, rc.tracker.seed, rc.refine.max_nfev, rc.outputs.video) == (800, 7, 2, False)
    rc = _run_config(parse(["track", "scene", "--config", str(path), "--particles", "90", "--no-search"]))
    assert (rc.tracker.particles, rc.tracker.seed, rc.refine.max_nfev) == (90, 7, 2)
    assert rc.refine.limb_search is False and rc.refine.torso_search is False
    rc = _run_config(parse(["track", "scene", "--cameras", "cam01,cam02", "--no-c3d", "--smooth-cutoff", "4"]))
    assert rc.run.cameras == ("cam01", "cam02") and rc.outputs.c3d is False and rc.smoothing.cutoff_hz == 4.0
    # the written configuration is the file's with the options given over it
    assert main(["track", "--config", str(path), "--seed", "3", "--write-config", "-"]) == 0
    out = capsys.readouterr().out
    assert "\nparticles = 800\n" in out and "\nseed = 3\n" in out and "\nmax_nfev = 2\n" in out
    # batch shares the options and the file
    rc = _run_config(parse(["batch", "a", "--out", "o", "--config", str(path), "--seed", "1"]))
    assert (rc.tracker.particles, rc.tracker.seed) == (800, 1)


def test_a_bad_file_or_option_is_one_line_from_the_command_line(tmp_path, capsys):
    path = write(tmp_path, "[tracker]\nparticles = 3\n")
    assert main(["track", str(tmp_path), "--config", str(path), "--out", str(tmp_path / "o")]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert err == [f"ambicap track: error: {path}: [tracker] particles: need at least 10 particles, not 3"], err
    good = write(tmp_path, "[tracker]\nparticles = 800\n", "good.toml")
    assert main(["track", str(tmp_path), "--config", str(good), "--particles", "3", "--out", str(tmp_path / "o")]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and "--particles: need at least 10" in err[0], err
    assert main(["evaluate", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "--holdout" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_the_run_defaults_are_those_of_track():
    """The [run], [outputs] and [smoothing] defaults are track()'s: a file that leaves them out changes nothing."""
    params = inspect.signature(track).parameters
    for name, value in RunConfig().track_arguments().items():
        if name in ("config", "cues", "run_config"):
            continue
        assert params[name].default == value, name


# ---------------------------------------------------------------------------------- reruns
@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    from ambicap.body import BodyModel
    from ambicap.synth.scene import SceneConfig, generate_scene

    model = BodyModel()
    states = np.repeat(model.default_state()[None], 5, 0)
    states[:, 0] = np.linspace(0.0, 0.2, 5)
    cfg = SceneConfig(size=(160, 120), noise_sigma=1.0, seed=3, write_silhouettes=False)
    return generate_scene(states, model, 25.0, tmp_path_factory.mktemp("cfg") / "s", cfg, progress=False)


def test_a_run_reruns_from_its_run_json_with_the_same_settings(scene, tmp_path):
    custom = write(tmp_path, "[refine]\nmax_nfev = 2\n[cues]\nskin_threshold = 0.6\n[outputs]\nvideo = false\n")
    first, again, other = tmp_path / "first", tmp_path / "again", tmp_path / "other"
    common = ["--cues", "paper", "--frames", "0:4"]
    assert (
        main(
            [
                "track",
                str(scene),
                "--config",
                str(custom),
                "--particles",
                "60",
                "--seed",
                "5",
                *common,
                "--out",
                str(first),
            ]
        )
        == 0
    )
    recorded = json.loads((first / "run.json").read_text())["config"]
    assert recorded["tracker"]["particles"] == 60 and recorded["refine"]["max_nfev"] == 2
    assert recorded["cues"]["skin_threshold"] == 0.6 and recorded["run"]["frames"] == "0:4"
    assert recorded["smoothing"]["enabled"] is True  # decided: on for files
    assert main(["track", str(scene), "--config", str(first / "run.json"), "--out", str(again)]) == 0
    assert json.loads((again / "run.json").read_text())["config"] == recorded
    assert not (again / "overlay").exists()
    assert (again / "states.csv").read_text() == (first / "states.csv").read_text()
    # the settings matter: the same run with another seed is another result
    assert main(["track", str(scene), "--config", str(first / "run.json"), "--seed", "6", "--out", str(other)]) == 0
    assert (other / "states.csv").read_text() != (first / "states.csv").read_text()


def test_track_called_from_python_records_its_configuration(scene, tmp_path):
    """track() called from Python records its own arguments; a RunConfig's track_arguments() run the same."""
    from ambicap.io import open_inputs

    rc = RunConfig().replace(cues={"cues": "paper", "facing": None}, tracker={"particles": 40})
    inp = open_inputs(scene=scene, frames="0:2")
    try:
        track(inp, tmp_path / "r", progress=False, **rc.track_arguments())
    finally:
        inp.close()
    recorded = load_config(tmp_path / "r" / "run.json")
    assert recorded.cues.facing is None and recorded.tracker.particles == 40
    assert recorded.cues.fps == 25.0  # the input's rate, as the run used it

"""One configuration file for every stage of a run: :class:`RunConfig`, read from TOML or a run's ``run.json``.

A :class:`RunConfig` holds one section per stage, each the settings object that stage already takes:

* ``[run]`` :class:`RunSettings`: which cameras and frames, the background, synchronisation, the
  held-out camera, real time, the oracle cues (the settings of :func:`ambicap.app.track` and of the
  inputs that the command line sets);
* ``[cues]`` :class:`~ambicap.cues.CueConfig`, its nested settings as sub-tables (``[cues.background]``,
  ``[cues.match]``, ...);
* ``[tracker]`` :class:`~ambicap.tracker.TrackerConfig` (but for ``refine_options`` and ``filter_options``,
  which are the next two sections);
* ``[refine]`` :class:`~ambicap.refine.RefineConfig`: the fields that differ from its defaults become
  ``TrackerConfig.refine_options``;
* ``[filter]``: options of the ``[tracker]`` filter's constructor (``TrackerConfig.filter_options``),
  checked against that filter (:mod:`ambicap.filters.registry`);
* ``[outputs]`` :class:`OutputSettings` and ``[smoothing]`` :class:`SmoothingSettings`.

Reading is generic: it walks the fields of the section classes (dataclasses), nested ones as
sub-tables, and converts by the fields' annotations (tuples, ``X | None``, bool, int, float, str), so a
field added to or removed from a settings class needs no change here. A key left out keeps its
default. TOML has no null: the string ``"none"`` stands for None wherever a setting may be None (JSON
files use null). Every error is one line naming the file, the table and the key
(``run.toml: [tracker] particles: need at least 10 particles, not 3``); an unknown key suggests the
nearest known one.

Writing: :func:`config_text` renders a configuration as commented TOML, the comments taken from the
settings classes' own field documentation (``#:`` comments and the docstring's ``name : text``
entries); values are formatted by ``tomli_w``. ``ambicap track --write-config FILE`` writes it.
:func:`ambicap.app.track` records the configuration a run used under ``config`` in ``run.json``,
which :func:`load_config` reads back, so ``ambicap track --config OLD/run.json`` runs with the same
settings.
"""

from __future__ import annotations

import dataclasses
import json
import math
import numbers
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ambicap._checks import FieldError
from ambicap.cues import CueConfig
from ambicap.filters import filter_spec
from ambicap.io.sources import parse_frames
from ambicap.io.sync import parse_offsets
from ambicap.refine import RefineConfig
from ambicap.tracker import TrackerConfig

from .config_io import NONE, ConfigFileError, build, plain, suggest, toml_text, toml_value

__all__ = [
    "ConfigFileError",
    "MissingExtraError",
    "OutputSettings",
    "RunConfig",
    "RunSettings",
    "SettingError",
    "SmoothingSettings",
    "config_text",
    "load_config",
    "recorded_config",
    "save_config",
]


class SettingError(FieldError):
    """A setting has a value it cannot take: ``field`` names it, ``reason`` says why."""


class MissingExtraError(SettingError, ImportError):
    """A setting asks for an optional part that is not installed (a :class:`SettingError` and an ImportError)."""


def check_background_frames(n) -> None:
    """Raise :class:`SettingError` (``background_frames``) unless ``n`` is a positive integer."""
    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
        raise SettingError("background_frames", f"must be at least 1, not {n!r}")


def _positive_finite(name: str, value: float) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or value <= 0:
        raise SettingError(name, f"must be a positive finite number, not {value!r}")


@dataclass(frozen=True)
class RunSettings:
    """``[run]``: the inputs' selection and how the run goes.

    Attributes
    ----------
    cameras : calibration cameras to use, e.g. ["cam_01", "cam_02"]; "none": all that match the inputs.
    frames : frame range "A:B" (or "A:B:S") of the inputs; "none": every frame.
    background_frames : without empty frames, learn the background from this many frames spread over the clip.
    sync : "auto": estimate a frame offset per camera from the motion it sees; "none": frames as read.
    offsets : frame offsets per camera, "cam01=0,cam02=3" (cameras left out: 0); "none": no offsets.
    holdout : a camera left out of tracking and used to measure the result (its IoU); "none": no camera.
    realtime : drop frames whenever processing falls behind the input's frame rate.
    oracle : a folder of ground-truth silhouettes and head/hand positions (a scene's groundtruth/) used
        instead of the image cues, to measure the estimator alone (a relative path is from the current
        folder); "none": the image cues.
    oracle_noise : standard deviation of the noise added to the oracle's positions, m.
    """

    cameras: tuple | None = None
    frames: str | None = None
    background_frames: int = 25
    sync: str | None = None
    offsets: str | None = None
    holdout: str | None = None
    realtime: bool = False
    oracle: str | None = None
    oracle_noise: float = 0.0

    def __post_init__(self):
        check_background_frames(self.background_frames)
        try:  # their syntax; whether the cameras and frames exist is for the inputs, once opened
            parse_frames(self.frames)
            if self.offsets:
                parse_offsets(self.offsets)
        except ValueError as e:
            raise SettingError(getattr(e, "field", None) or "frames", str(e)) from None
        if self.sync not in (None, "auto"):
            raise SettingError("sync", f"must be 'auto' or none, not {self.sync!r}")
        if self.sync and self.offsets:
            raise SettingError("offsets", "give either --sync auto or --offsets ([run] sync or offsets), not both")
        noise = self.oracle_noise
        if isinstance(noise, bool) or not isinstance(noise, int | float) or not noise >= 0 or not math.isfinite(noise):
            raise SettingError("oracle_noise", f"must be a non-negative number of m, not {noise!r}")


@dataclass(frozen=True)
class OutputSettings:
    """``[outputs]``: which files a run writes beside joints.csv, states.csv, the TRC and the BVH.

    Attributes
    ----------
    video : the overlay videos (overlay/<camera>.mp4).
    c3d : ambicap.c3d (markers in mm, Z up).
    rrd : ambicap.rrd for the Rerun viewer (extra 'viewer').
    marker_names : names of the TRC and C3D markers: "ambicap" (the 17 keypoints) or "pose2sim" (the 15
        keypoints that have a Pose2Sim name).
    """

    video: bool = True
    c3d: bool = True
    rrd: bool = False
    marker_names: str = "ambicap"

    def __post_init__(self):
        if self.marker_names not in ("ambicap", "pose2sim"):
            raise SettingError("marker_names", f"must be 'ambicap' or 'pose2sim', not {self.marker_names!r}")


@dataclass(frozen=True)
class SmoothingSettings:
    """``[smoothing]``: the zero-phase Butterworth low-pass applied to the poses at the end of a run.

    Attributes
    ----------
    enabled : smooth and rewrite the outputs; "none": on for files, off for live cameras.
    cutoff_hz : the low-pass cutoff, Hz (6, as Pose2Sim), below half the frame rate.
    """

    enabled: bool | None = None
    cutoff_hz: float = 6.0

    def __post_init__(self):
        _positive_finite("cutoff_hz", self.cutoff_hz)


#: TrackerConfig fields that are sections of their own in a RunConfig
_TRACKER_SECTIONS = {"refine_options": "refine", "filter_options": "filter"}


@dataclass(frozen=True)
class RunConfig:
    """Every setting of a run, one section per stage (see the module docstring).

    Attributes
    ----------
    run : the inputs' selection and how the run goes (RunSettings).
    cues : the cue front end: colour, background subtraction, skin blobs, labelling, the learned
        keypoints (CueConfig; its nested settings are the tables below it). fps and, when "none",
        bayer are taken from the inputs.
    tracker : the body model, the likelihood and the particle filter (TrackerConfig).
    refine : the local fit of each estimate and its torso and limb searches (RefineConfig).
        keypoint_scale and keypoint_weight left at these defaults follow [tracker] keypoint_scale and
        keypoints.
    filter : options of the [tracker] filter's constructor (none by default); those it takes are listed
        below, with the value they have now.
    outputs : which files a run writes (OutputSettings).
    smoothing : the low-pass applied to the poses at the end of a run (SmoothingSettings).
    """

    run: RunSettings = field(default_factory=RunSettings)
    cues: CueConfig = field(default_factory=CueConfig)
    tracker: TrackerConfig = field(default_factory=TrackerConfig, metadata={"omit": tuple(_TRACKER_SECTIONS)})
    refine: RefineConfig = field(default_factory=RefineConfig)
    filter: dict = field(default_factory=dict)
    outputs: OutputSettings = field(default_factory=OutputSettings)
    smoothing: SmoothingSettings = field(default_factory=SmoothingSettings)

    def __post_init__(self):
        if self.tracker.refine_options or self.tracker.filter_options:
            raise SettingError("tracker", "give refine_options and filter_options as the refine and filter sections")
        spec = filter_spec(self.tracker.filter)
        for key in self.filter:
            if key not in spec.options:
                raise SettingError(
                    "filter", f"unknown key {key!r} for filter {spec.name!r}{suggest(key, spec.options)}"
                )
        try:
            self.tracker_config()
        except ValueError as e:
            where = "refine" if getattr(e, "field", None) == "refine_options" else "filter"
            reason = getattr(e, "reason", None) or re.sub(r"^TrackerConfig\.filter_options(\[.*?\])?:?\s*", "", str(e))
            raise SettingError(where, reason) from None

    def tracker_config(self) -> TrackerConfig:
        """The :class:`~ambicap.tracker.TrackerConfig` of the run: ``[tracker]``, with ``[refine]``'s changes
        from the refinement's defaults as ``refine_options`` and ``[filter]`` as ``filter_options``."""
        default = RefineConfig()
        changed = {
            f.name: getattr(self.refine, f.name)
            for f in dataclasses.fields(RefineConfig)
            if getattr(self.refine, f.name) != getattr(default, f.name)
        }
        return dataclasses.replace(self.tracker, refine_options=changed, filter_options=dict(self.filter))

    def track_arguments(self) -> dict:
        """Keyword arguments of :func:`ambicap.app.track` (``config``, ``cues``, ... and ``run_config``)."""
        r, o, s = self.run, self.outputs, self.smoothing
        return dict(
            config=self.tracker_config(),
            cues=self.cues,
            no_video=not o.video,
            realtime=r.realtime,
            holdout=r.holdout,
            background_frames=r.background_frames,
            oracle=r.oracle,
            oracle_noise=r.oracle_noise,
            smooth=s.enabled,
            smooth_cutoff=s.cutoff_hz,
            c3d=o.c3d,
            marker_names=o.marker_names,
            run_config=self,
        )

    def input_arguments(self) -> dict:
        """Keyword arguments of :func:`ambicap.app.open_for_tracking` it sets (``cameras``, ``frames``, ``bayer``)."""
        cameras = list(self.run.cameras) if self.run.cameras is not None else None
        return dict(cameras=cameras, frames=self.run.frames, bayer=self.cues.bayer)

    def replace(self, **sections: dict) -> RunConfig:
        """A copy with the given fields of each section replaced: ``rc.replace(tracker={"particles": 800})``.

        Each changed section is checked again (its ``__post_init__``): an error is raised as the section's
        class raises it, naming the field.
        """
        changes: dict[str, Any] = {}
        for name, values in sections.items():
            if not values:
                continue
            current = getattr(self, name)
            changes[name] = (
                {**current, **values} if isinstance(current, dict) else dataclasses.replace(current, **values)
            )
        return dataclasses.replace(self, **changes) if changes else self

    def to_dict(self) -> dict:
        """Every section as plain JSON values (tuples as lists, None as None)."""
        return plain(self)

    @classmethod
    def from_dict(cls, data: dict, source: str = "configuration") -> RunConfig:
        """A configuration from nested tables (TOML or JSON); ``source`` names the file in the errors.

        Raises :class:`ConfigFileError` (one line: ``source: [table] key: reason``).
        """
        return build(cls, data, source)


def recorded_config(
    given: RunConfig | None,
    config: TrackerConfig,
    cues: CueConfig,
    **run: Any,
) -> RunConfig:
    """The configuration a run used, for ``run.json``: the sections from what :func:`ambicap.app.track` runs with.

    ``config`` and ``cues`` are the tracker's and the cue front end's settings as they run (the cue mode
    resolved); ``run`` holds track()'s ``no_video``, ``realtime``, ``holdout``, ``background_frames``,
    ``oracle``, ``oracle_noise``, ``smooth`` (decided: True or False), ``smooth_cutoff``, ``c3d`` and
    ``marker_names``. What track() does not see (the cameras and frames chosen, synchronisation, extra
    outputs) comes from ``given``, the configuration the run was started from, when there is one.
    """
    base = given or RunConfig()
    refine = RefineConfig(**config.refine_options)
    tracker = dataclasses.replace(config, refine_options={}, filter_options={})
    return dataclasses.replace(
        base,
        run=dataclasses.replace(
            base.run,
            holdout=run["holdout"],
            realtime=bool(run["realtime"]),
            background_frames=run["background_frames"],
            oracle=None if run["oracle"] is None else str(run["oracle"]),
            oracle_noise=float(run["oracle_noise"]),
        ),
        cues=cues,
        tracker=tracker,
        refine=refine,
        filter=dict(config.filter_options),
        outputs=dataclasses.replace(
            base.outputs, video=not run["no_video"], c3d=bool(run["c3d"]), marker_names=run["marker_names"]
        ),
        smoothing=SmoothingSettings(enabled=bool(run["smooth"]), cutoff_hz=float(run["smooth_cutoff"])),
    )


# ------------------------------------------------------------------------------------------- files
def load_config(path) -> RunConfig:
    """Read a configuration: a TOML file, or a JSON file (a run's ``run.json``: its ``config``).

    Raises :class:`ConfigFileError` with one line naming the file (and the line of a syntax error,
    or the table and key of a bad value).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigFileError(f"{p}: no such configuration file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigFileError(f"{p}: cannot read it ({e})") from None
    if p.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise ConfigFileError(f"{p}: not valid JSON: {e.msg} (at line {e.lineno}, column {e.colno})") from None
        if isinstance(data, dict) and "status" in data and "config" not in data:
            raise ConfigFileError(f"{p}: a run.json without 'config' (written by an older ambicap)")
        if isinstance(data, dict) and isinstance(data.get("config"), dict):
            data = data["config"]
    else:
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise ConfigFileError(f"{p}: not valid TOML: {e}") from None
    if not isinstance(data, dict):
        raise ConfigFileError(f"{p}: expected tables of settings, got {type(data).__name__}")
    return RunConfig.from_dict(data, source=str(p))


def save_config(config: RunConfig, path, *, comments: bool = True) -> Path:
    """Write ``config`` as TOML (:func:`config_text`) to ``path``; returns the path."""
    p = Path(path)
    p.write_text(config_text(config, comments=comments), encoding="utf-8")
    return p


def config_text(config: RunConfig | None = None, *, comments: bool = True) -> str:
    """``config`` (default: the defaults) as TOML, commented from the settings' documentation unless not ``comments``.

    This is the reference of every setting (``ambicap track --write-config FILE``); :func:`load_config`
    reads it back to the same configuration.
    """
    from ambicap import __version__

    config = config or RunConfig()
    header = [
        f"# ambicap {__version__} configuration: every setting of a run, one table per stage.",
        "# ambicap track SCENE --config FILE (also evaluate, batch): options given on the command line override it.",
        f"# A key left out keeps its default; {NONE!r} stands for an unset value (TOML has no null). A run's",
        "# run.json holds the configuration it used: --config OLD_RUN/run.json runs again with the same settings.",
        "",
    ]
    lines = toml_text(config, extra=_filter_options if comments else None)
    if not comments:
        header, lines = [], [ln for ln in lines if not ln.startswith("#")]
    return "\n".join(header + lines).lstrip("\n") + "\n"


def _filter_options(table: str, value) -> list[str]:
    """Comment lines listing each filter's options with the value they have under the default ``[tracker]``."""
    if table != "filter":
        return []

    from ambicap.filters import FILTER_SPECS

    lines = []
    for spec in FILTER_SPECS:
        resolved = TrackerConfig(filter=spec.name).resolved_filter_options()
        defaults = spec.defaults
        items = []
        for name in spec.options:
            current = resolved.get(name, defaults.get(name))
            try:  # the tracker sets some options itself (the cloud size, the prior, ...): those are not listed
                TrackerConfig(filter=spec.name, filter_options={name: current})
            except ValueError:
                continue
            items.append(f"{name} = {toml_value(plain(current))}")
        names = "/".join(spec.names)
        lines += [f"# filter {names}:", *(f"#   {item}" for item in items)]
    return lines

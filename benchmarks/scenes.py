"""The benchmarks' scenes, in one registry: name -> how the scene is made (or where it lies).

Two kinds of scene:

* rendered here, by :func:`ambicap.synth.recipes.scene_from_mocap` from a mocap clip of the shared
  data folder (``benchmarks._common.SHARED_MOCAP``; without it, or without the clip, the shipped
  walk drives the scene), with :class:`ambicap.synth.scene.SceneConfig` fields, cached in a folder
  per scene (``<cache>/<name>``) so that reruns skip rendering;
* rendered by another renderer, read from ``<shared data>/synthetic_independent/<name>`` (skipped
  when absent).

Groups (:data:`GROUPS`): ``accuracy`` (:mod:`benchmarks.eval_accuracy`'s six scenes of ours, 30 fps,
640x480), ``independent`` (the other renderer's two), ``size`` (the shipped walk for each subject
preset, :mod:`benchmarks.eval_size`), ``cues`` (:mod:`benchmarks.eval_cues`' hard scenes: Bayer
frames, distractors, an occluder, dropped frames, short sleeves, distant cameras), ``upper`` (a
scene for the upper-body model) and ``speed`` (the 25 fps walk of :mod:`benchmarks.bench_tracker`).

======== =========== ===================================== ========= ======= ============================
scene    group       clip                                  subject   cameras other
======== =========== ===================================== ========= ======= ============================
walk     accuracy    shipped ``cmu_07_03_walk_daz.bvh``    short     2
drink    accuracy    ``cmu_62_12_drink_daz.bvh``, 2 s      tall      3       skin distractors
reach    accuracy    ``cmu_02_06_bend_scoop_lift_arm``, 1s child     2
dance    accuracy    ``cmu_05_14_dance_daz.bvh``, 1 s      stocky    3
bend     accuracy    ``cmu_02_06_bend_scoop_lift_arm``     default   2       from 0.5 s
squat    accuracy    ``cmu_02_06_bend_scoop_lift_arm``     slim      2       from 3.2 s
======== =========== ===================================== ========= ======= ============================
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from ._common import SHARED_DATA, SHARED_MOCAP

#: The other renderer's scenes (``<name>/calibration.toml``, videos, backgrounds, ground truth).
INDEPENDENT_DIR = SHARED_DATA / "synthetic_independent"
#: SceneConfig fields every rendered scene starts from (a scene's ``config`` overrides them).
BASE_CONFIG = {"n_cameras": 2, "output": "video", "seed": 1}


@dataclass(frozen=True)
class Scene:
    """One registry entry.

    name : the registry key and the cache folder's name.
    group : see the module docstring.
    clip : file name in the shared mocap folder; None: the shipped walk.
    start_s : where in the clip the scene starts, s (0 when the shipped walk stands in for a missing clip).
    config : :class:`~ambicap.synth.scene.SceneConfig` fields over :data:`BASE_CONFIG` (``size`` as a tuple).
    fps : the rendered frame rate, Hz.
    model : ``"full"`` or ``"upper"``, the body model the scene is tracked with.
    independent : the scene is the other renderer's (read from :data:`INDEPENDENT_DIR`, never rendered).
    """

    name: str
    group: str
    clip: str | None = None
    start_s: float = 0.0
    config: dict = field(default_factory=dict)
    fps: float = 30.0
    model: str = "full"
    independent: bool = False

    @property
    def folder(self) -> Path | None:
        """The independent scene's folder, or None (absent, or a scene of ours)."""
        path = INDEPENDENT_DIR / self.name
        return path if self.independent and (path / "calibration.toml").exists() else None


_VGA = {"size": (640, 480)}
_BEND = "cmu_02_06_bend_scoop_lift_arm_ccrig.bvh"

SCENES: dict[str, Scene] = {
    s.name: s
    for s in (
        Scene("jumpturn2", "independent", independent=True),
        Scene("pointing3", "independent", independent=True),
        Scene("walk", "accuracy", None, 0.0, {**_VGA, "subject": "short"}),
        Scene(
            "drink",
            "accuracy",
            "cmu_62_12_drink_daz.bvh",
            2.0,
            {**_VGA, "subject": "tall", "n_cameras": 3, "skin_distractors": True},
        ),
        Scene("reach", "accuracy", _BEND, 1.0, {**_VGA, "subject": "child"}),
        Scene(
            "dance",
            "accuracy",
            "cmu_05_14_dance_daz.bvh",
            1.0,
            {**_VGA, "subject": "stocky", "n_cameras": 3, "seed": 2},
        ),
        # An adult bending over to the floor from standing (torso pitched to 84 degrees, head at 0.74 m) and rising.
        Scene("bend", "accuracy", _BEND, 0.5, {**_VGA, "subject": "default", "seed": 3}),
        # The clip's deepest crouch (knees flexed to 120 degrees, pelvis at 0.53 m, torso at 73 degrees): none of
        # the shared clips squats or kneels upright (moving_stool stoops with the knees under 70 degrees).
        Scene("squat", "accuracy", _BEND, 3.2, {**_VGA, "subject": "slim", "seed": 4}),
        *(
            Scene(subject, "size", None, 0.0, {**_VGA, "subject": subject})
            for subject in ("child", "short", "stocky", "default", "slim", "tall")
        ),
        Scene("clean", "cues", config={"noise_sigma": 1.0, "seed": 1}),
        Scene(
            "distractors",
            "cues",
            config={
                "noise_sigma": 4.0,
                "skin_distractors": True,
                "occluder": "box",
                "bayer": "BG",
                "lighting_drift": 0.1,
                "color_drift": 0.05,
                "drop_probability": 0.05,
                "seed": 2,
            },
        ),
        Scene(
            "sleeves",
            "cues",
            config={"n_cameras": 3, "short_sleeves": True, "skin_distractors": True, "noise_sigma": 3.0, "seed": 4},
        ),
        Scene("distant", "cues", config={"camera_radius": 6.0, "fov_deg": 50.0, "noise_sigma": 2.0, "seed": 5}),
        Scene("pointing", "upper", "tum_pointing_0.bvh", 4.0, dict(_VGA), model="upper"),
        Scene("speed", "speed", config={"seed": 3}, fps=25.0),
    )
}

#: group -> its scenes' names, in registry order
GROUPS: dict[str, tuple[str, ...]] = {}
for _s in SCENES.values():
    GROUPS[_s.group] = (*GROUPS.get(_s.group, ()), _s.name)
#: the scenes of the accuracy benchmarks by default: the other renderer's, then ours
DEFAULT_TRACKING = (*GROUPS["independent"], *GROUPS["accuracy"])


def default_cache() -> Path:
    """``<results>/scenes``: where the rendered scenes are kept between runs."""
    from ._common import results_dir

    return results_dir() / "scenes"


def check_names(names, allowed=None) -> list[str]:
    """``names`` (a comma string or a list) as a list, or SystemExit naming the unknown ones."""
    names = [n for n in (names.split(",") if isinstance(names, str) else names) if n]
    allowed = SCENES if allowed is None else allowed
    unknown = [n for n in names if n not in allowed]
    if unknown:
        raise SystemExit(f"--scenes: unknown {', '.join(unknown)}; choose from {', '.join(allowed)}")
    return names


def scene_path(name: str, frames: int, cache: Path | None = None) -> Path | None:
    """The folder of scene ``name`` with at least ``frames`` frames: ``<cache>/<name>``, rendered (once) if ours.

    None for an independent scene that is absent.
    """
    scene = SCENES[name]
    if scene.independent:
        return scene.folder
    return render(name, frames, Path(cache or default_cache()) / name)


def render(name: str, frames: int, out: Path) -> Path:
    """Render scene ``name`` (one of ours) with ``frames`` frames into ``out``, unless it is there already.

    A cached scene with fewer frames, or from an older renderer (``scene.json``'s
    ``renderer_version``), is rendered again.
    """
    from ambicap.io.scene import load_scene
    from ambicap.mocap import default_motion_path
    from ambicap.synth.recipes import scene_from_mocap
    from ambicap.synth.scene import RENDERER_VERSION, SceneConfig

    scene, out = SCENES[name], Path(out)
    if scene.independent:
        raise ValueError(f"scene {name!r} is the other renderer's: it is read, not rendered")
    if (out / "scene.json").exists():
        cached = load_scene(out)
        if cached.n_frames >= frames and cached.meta.get("renderer_version") == RENDERER_VERSION:
            return out
    clip, start = (SHARED_MOCAP / scene.clip, scene.start_s) if scene.clip else (None, 0.0)
    if clip is None or not clip.exists():
        clip, start = default_motion_path(), 0.0
    cfg = SceneConfig(**{**BASE_CONFIG, **scene.config})
    return scene_from_mocap(clip, out, cfg, kind=scene.model, frames=frames, fps=scene.fps, start_s=start)


def render_mocap(clip, kind: str, frames: int, out: Path, start_s: float = 0.0, fps: float = 25.0, **config) -> Path:
    """A synthetic scene of ``frames`` frames from a mocap clip outside the registry, cached in ``out``.

    ``config`` goes to :class:`ambicap.synth.scene.SceneConfig` over :data:`BASE_CONFIG`.
    """
    from ambicap.io.scene import load_scene
    from ambicap.synth.recipes import scene_from_mocap
    from ambicap.synth.scene import RENDERER_VERSION, SceneConfig

    out = Path(out)
    if (out / "scene.json").exists():
        cached = load_scene(out)
        if cached.n_frames >= frames and cached.meta.get("renderer_version") == RENDERER_VERSION:
            return out
    cfg = SceneConfig(**{**BASE_CONFIG, **config})
    return scene_from_mocap(clip, out, cfg, kind=kind, frames=frames, fps=fps, start_s=start_s)


def scene_paths(names, frames: int, cache: Path | None = None) -> dict[str, Path]:
    """Scene name -> folder for each of ``names`` (rendering ours once); absent independent scenes left out."""
    out = {}
    for name in check_names(names):
        path = scene_path(name, frames, cache)
        if path is not None:
            out[name] = path
    return out


def subject_height(scene_dir: Path) -> float | None:
    """The rendered subject's stature (m) from ``scene.json``'s ``subject_height_m``, or None."""
    meta = Path(scene_dir) / "scene.json"
    if not meta.exists():
        return None
    h = json.loads(meta.read_text()).get("subject_height_m")
    return None if h is None else float(h)

"""Synthetic scene generation: configuration, subject presets, the render-and-write loop.

A scene is a subject (the cone model driven by a state sequence, e.g. fitted
to mocap) seen by a rig of room cameras (:func:`room_cameras`) in a seeded
cluttered room, rendered by ray casting (:mod:`ambicap.synth.render`), passed
through a simple sensor model (:mod:`ambicap.synth.sensor`: lighting drift,
optional motion blur by averaging sub-frame renders over the exposure,
Gaussian noise, optional Bayer mosaic) and written frame by frame to a scene
folder (:mod:`ambicap.io.scene`) with its ground truth.

Motion blur: with exposure fraction ``b`` of the frame interval, frame ``i``
averages renders at states linearly interpolated at ``i + s`` for ``K``
offsets ``s`` evenly spaced in ``[-b/2, b/2]`` (a box shutter;
angles interpolated on the shortest arc). The ground truth (joints, mask)
is that of the frame's own state.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from ..body import DEFAULT_DIMENSIONS, KEYPOINT_INDEX, BodyDimensions
from ..io.scene import SceneWriter
from .appearance import Appearance
from .cameras import room_cameras
from .render import Renderer
from .room import build_room
from .sensor import bayer_mosaic, lighting_gains

__all__ = [
    "RENDERER_VERSION",
    "SceneConfig",
    "SUBJECT_PRESETS",
    "subject_dimensions",
    "generate_scene",
    "interpolate_states",
    "floor_lift",
    "support_heights",
]

_RADII = (
    "pelvis_radius",
    "chest_radius",
    "waist_radius",
    "neck_radius",
    "upper_arm_radius",
    "forearm_radius",
    "thigh_radius",
    "shin_radius",
)


def _thicker(d: BodyDimensions, factor: float) -> BodyDimensions:
    ch = {}
    for n in _RADII:
        v = getattr(d, n)
        ch[n] = tuple(x * factor for x in v) if isinstance(v, tuple) else v * factor
    return d.replace(**ch)


#: Bumped when a change of the renderer or of the scene recipe changes what a scene folder holds, so that
#: caches of rendered scenes (benchmarks) know to render again. 2: end caps of their nominal depth, the
#: head's apex at the stature, feet kept on the floor (:func:`floor_lift`).
RENDERER_VERSION = 2

#: Named subjects: height (m) and girth factor relative to the template.
SUBJECT_PRESETS: dict[str, tuple[float, float]] = {
    "default": (DEFAULT_DIMENSIONS.height, 1.0),
    "tall": (1.92, 1.0),
    "short": (1.55, 1.0),
    "stocky": (1.70, 1.3),
    "slim": (1.78, 0.82),
    "child": (1.25, 0.85),
}


def subject_dimensions(subject) -> BodyDimensions:
    """Body dimensions of a subject given as a preset name, a height (m) or dimensions."""
    if isinstance(subject, BodyDimensions):
        return subject
    if isinstance(subject, (int, float)):
        return DEFAULT_DIMENSIONS.scaled(float(subject))
    if subject not in SUBJECT_PRESETS:
        raise ValueError(f"unknown subject {subject!r}: use a height in m or one of {sorted(SUBJECT_PRESETS)}")
    h, g = SUBJECT_PRESETS[subject]
    d = DEFAULT_DIMENSIONS if subject == "default" else DEFAULT_DIMENSIONS.scaled(h)
    return _thicker(d, g) if g != 1.0 else d


@dataclass
class SceneConfig:
    """Everything that defines a synthetic scene besides the motion.

    Cameras: ``n_cameras``, ``size`` (w, h), ``fov_deg``, ``camera_radius``
    (m), ``camera_height`` (m), ``spread_deg`` (azimuth between cameras),
    ``camera_jitter`` (random perturbation of placement).
    Timing: ``fps`` (None: the ``fps`` argument of :func:`generate_scene`).
    Sensor: ``noise_sigma`` (DN), ``blur`` (exposure as a fraction of the
    frame interval, 0 = none) with ``blur_subframes`` renders, ``bayer`` (None
    or an OpenCV pattern "BG", "GB", "RG", "GR"), ``lighting_drift`` (gain
    amplitude, e.g. 0.15), ``color_drift`` (colour temperature amplitude),
    ``drift_period_s``.
    Subject: ``subject`` (None = the model's own dimensions, a preset name, a
    height in m or a BodyDimensions), ``appearance`` (None = random from the
    seed), ``short_sleeves`` (None = random).
    Room and distractors: ``clutter``, ``shadow``, ``skin_distractors``,
    ``occluder`` (None, "box" or "pillar") in front of camera
    ``occluder_camera`` (index), dropped frames as ``drop_frames``
    ({camera: [frames]}) and/or ``drop_probability`` for the cameras in
    ``drop_cameras`` (default: the last one), ``drop_mode`` for videos.
    Output: ``output`` "video" or "images", ``write_silhouettes``.
    Floor: ``feet_on_floor`` moves the body up or down in each frame so that
    its feet touch the floor as the motion's own body does (:func:`floor_lift`).
    """

    n_cameras: int = 2
    size: tuple = (640, 480)
    fov_deg: float = 60.0
    camera_radius: float = 3.5
    camera_height: float = 2.5
    spread_deg: float = 90.0
    camera_jitter: bool = True
    fps: float | None = None
    noise_sigma: float = 2.0
    blur: float = 0.0
    blur_subframes: int = 3
    bayer: str | None = None
    lighting_drift: float = 0.0
    color_drift: float = 0.0
    drift_period_s: float = 20.0
    subject: object = None
    appearance: Appearance | None = None
    short_sleeves: bool | None = None
    clutter: bool = True
    shadow: bool = True
    skin_distractors: bool = False
    occluder: str | None = None
    occluder_camera: int = 0
    drop_frames: dict | None = None
    drop_probability: float = 0.0
    drop_cameras: tuple | None = None
    drop_mode: str = "black"
    cap_depth: float = 0.6
    feet_on_floor: bool = True
    output: str = "video"
    write_silhouettes: bool = True
    seed: int = 0

    def as_dict(self) -> dict:
        d = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if hasattr(v, "as_dict"):
                v = v.as_dict()
            elif isinstance(v, tuple):
                v = list(v)
            d[f.name] = v
        return d


def support_heights(model, states: np.ndarray) -> np.ndarray:
    """Height (m) of the lower ankle above its standing height in each state, ``(T,)``.

    The ankles, not the lowest point of the feet: the model's foot is rigid on
    the shin, so a shin leaning back in a stride dips its toe 4-6 cm below the
    sole of a flat foot, where a real foot would flex.
    """
    joints = model.joints(np.atleast_2d(np.asarray(states, float)))
    ankles = [KEYPOINT_INDEX["l_ankle"], KEYPOINT_INDEX["r_ankle"]]
    return joints[:, ankles, 2].min(axis=1) - model.dimensions.ankle_height


def floor_lift(model, states: np.ndarray, drawn=None, contact_quantile: float = 0.5) -> np.ndarray:
    """Per-frame vertical shift (m, ``(T,)``) that puts the feet of ``drawn`` on the floor as ``model``'s are.

    A mocap fit keeps the clip's root height, and another subject (``drawn``,
    other dimensions) in the same joint angles has its feet elsewhere: a
    shorter subject bending as an adult does sank its ankles up to 20 cm
    into the floor, and the fitted model's feet themselves sit a few
    centimetres in or above it. With ``s_t`` the support height of ``model``
    in frame t (:func:`support_heights`) and ``s'_t`` that of ``drawn`` (same
    states), the target is ``g_t = max(0, s_t - q(s))``, ``q`` the
    ``contact_quantile`` over the frames (the motion's contact level), so a
    foot in support stands on the floor, a jump keeps its height and no ankle
    goes below its standing height; the shift is ``g_t - s'_t``.
    """
    drawn = model if drawn is None else drawn
    states = np.atleast_2d(np.asarray(states, float))
    own = support_heights(model, states)
    target = np.maximum(0.0, own - np.quantile(own, contact_quantile))
    return target - support_heights(drawn, states)


def interpolate_states(states: np.ndarray, t: np.ndarray, circular: np.ndarray) -> np.ndarray:
    """States at fractional frame indices ``t`` (clamped to the sequence), (K, D)."""
    T = len(states)
    t = np.clip(np.asarray(t, float), 0, T - 1)
    i0 = np.minimum(np.floor(t).astype(int), T - 1)
    i1 = np.minimum(i0 + 1, T - 1)
    w = (t - i0)[:, None]
    d = states[i1] - states[i0]
    d[:, circular] = (d[:, circular] + np.pi) % (2 * np.pi) - np.pi  # shortest arc for yaw
    return states[i0] + w * d


def generate_scene(
    states,
    model,
    fps: float | None,
    out_dir,
    config: SceneConfig | None = None,
    joints_gt=None,
    progress: bool = True,
    rig=None,
) -> Path:
    """Render a state sequence from every camera and write the scene folder.

    Parameters
    ----------
    states : (T, D) model states (m, rad), one per frame.
    model : BodyModel the states belong to. If ``config.subject`` is set, the
        subject is drawn with those dimensions instead; with ``config.feet_on_floor``
        the root height is shifted in each frame so that the feet stay on the
        floor (:func:`floor_lift`).
    fps : frame rate (Hz); None uses ``config.fps`` (or 30).
    out_dir : scene folder to write.
    config : SceneConfig (default ``SceneConfig()``).
    joints_gt : optional (T, 17, 3) ground-truth keypoints (m, world) to
        write; default the forward kinematics of the drawn model.
    progress : show a tqdm progress bar.
    rig : optional CameraRig (default :func:`room_cameras` from the config).

    Returns
    -------
    Path of the scene folder.
    """
    cfg = config or SceneConfig()
    fps = float(fps if fps is not None else (cfg.fps or 30.0))
    states = np.atleast_2d(np.asarray(states, float))
    if states.shape[1] != model.n_dof:
        raise ValueError(f"states have {states.shape[1]} columns, the model has {model.n_dof} DOF")
    T = len(states)
    rng = np.random.default_rng(cfg.seed)
    drawn = model if cfg.subject is None else model.with_dimensions(subject_dimensions(cfg.subject))
    lift = np.zeros(T)
    if cfg.feet_on_floor and drawn.kind == "full":
        lift = floor_lift(model, states, drawn)
    states = states.copy()
    states[:, 2] += lift
    model = drawn
    if joints_gt is None:
        joints_gt = model.joints(states)
    else:
        # The given truth belongs to the clip's own body: it moves with it (a vertical shift per frame).
        joints_gt = np.array(joints_gt, float)
        if joints_gt.shape == (T, 17, 3):
            joints_gt[:, :, 2] += lift[:, None]
    if joints_gt.shape != (T, 17, 3):
        raise ValueError(f"joints_gt must have shape ({T}, 17, 3), got {joints_gt.shape}")

    centre = np.nanmean(states[:, :2], axis=0)
    reach = float(np.max(np.linalg.norm(states[:, :2] - centre, axis=1))) + 0.6
    if rig is None:
        target = (centre[0], centre[1], 1.0)
        rig = room_cameras(
            cfg.n_cameras,
            cfg.camera_radius + max(0.0, reach - 1.0),
            cfg.camera_height,
            cfg.spread_deg,
            target,
            tuple(cfg.size),
            cfg.fov_deg,
            seed=int(rng.integers(1 << 30)) if cfg.camera_jitter else None,
        )
    appearance = cfg.appearance or Appearance.random(int(rng.integers(1 << 30)), cfg.short_sleeves)
    room = build_room(
        rig.centers,
        centre,
        reach,
        seed=int(rng.integers(1 << 30)),
        clutter=cfg.clutter,
        skin_distractors=cfg.skin_distractors,
        occluder=cfg.occluder,
        occluder_camera=cfg.occluder_camera,
        skin_tone=appearance.skin,
    )
    renderer = Renderer(rig, model, appearance, room, cap_depth=cfg.cap_depth, shadow=cfg.shadow)
    names = list(rig.names)

    drops: dict[str, set[int]] = {n: set() for n in names}
    for n, frames in (cfg.drop_frames or {}).items():
        if n not in drops:
            raise ValueError(f"drop_frames names unknown camera {n!r} (cameras: {names})")
        drops[n].update(int(f) for f in frames)
    if cfg.drop_probability > 0:
        for n in cfg.drop_cameras or names[-1:]:
            drops[n].update(np.flatnonzero(rng.random(T) < cfg.drop_probability).tolist())

    meta = {
        "renderer_version": RENDERER_VERSION,
        "model_kind": model.kind,
        "dof_names": list(model.dof_names),
        "subject_dimensions": model.dimensions.as_dict(),
        "subject_height_m": model.dimensions.height,
        "appearance": appearance.as_dict(),
        "room": room.as_dict(),
        "config": cfg.as_dict(),
        "planned_drops": {n: sorted(v) for n, v in drops.items()},
    }
    times = np.arange(T) / fps
    offsets = None
    if cfg.blur > 0 and cfg.blur_subframes > 1:
        offsets = np.linspace(-cfg.blur / 2, cfg.blur / 2, cfg.blur_subframes)
    out_dir = Path(out_dir)
    noise_seed = int(rng.integers(1 << 30))
    with SceneWriter(out_dir, rig, fps, cfg.output, cfg.bayer, meta, T, cfg.drop_mode) as writer:
        for c, n in enumerate(names):
            writer.write_background(n, renderer.background_image(c))
        writer.write_groundtruth(times, joints_gt, states, model.dof_names)
        for i in tqdm(range(T), desc=f"rendering {out_dir.name}", disable=not progress, unit="frame"):
            gain = lighting_gains(times[i], cfg.lighting_drift, cfg.drift_period_s, cfg.color_drift)
            sub = interpolate_states(states, i + offsets, model.is_circular) if offsets is not None else None
            images, masks = {}, {}
            for c, n in enumerate(names):
                res = renderer.render(states[i], c, sub, gain, cfg.noise_sigma, noise_seed + 7919 * i + c)
                img = res.image if cfg.bayer is None else bayer_mosaic(res.image, cfg.bayer)
                images[n] = None if i in drops[n] else img
                masks[n] = res.mask if cfg.write_silhouettes else None
            writer.write_frame(i, images, masks)
    return out_dir

"""Recipes that chain the mocap fit and the renderer into a scene folder.

:func:`scene_from_mocap` is what ``ambicap synth``, ``ambicap demo`` and the
benchmarks do: fit the body model to ``frames`` frames of a BVH clip
(:func:`ambicap.mocap.fit_clip`, resampled to ``fps``, from ``start_s`` on),
play it back and forth when the clip is shorter (:meth:`MotionFit.looped`),
and render it (:func:`ambicap.synth.scene.generate_scene`). The ground truth
is the mocap keypoints when the rendered body is the clip's own (``subject``
None), with the fitted model's keypoints where the skeleton lacks one;
another subject's truth is its forward kinematics.
"""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import numpy as np

from .scene import SceneConfig, generate_scene

log = logging.getLogger("ambicap")


def scene_from_mocap(
    clip,
    out,
    config: SceneConfig | None = None,
    *,
    kind: str = "full",
    frames: int,
    fps: float = 25.0,
    start_s: float = 0.0,
    progress: bool = False,
) -> Path:
    """Render ``frames`` frames of a mocap clip into the scene folder ``out``.

    Parameters
    ----------
    clip : BVH file (:func:`ambicap.mocap.default_motion_path` for the shipped walk).
    out : scene folder to write.
    config : :class:`~ambicap.synth.scene.SceneConfig` (its ``fps`` is set to the fit's).
    kind : body model fitted to the clip, ``"full"`` or ``"upper"``.
    frames : number of frames of the scene.
    fps : frame rate the clip is resampled to, frames/s.
    start_s : start time in the clip after its T-pose, s.
    progress : progress bars.

    Returns
    -------
    The scene folder.
    """
    from ambicap.mocap import fit_clip

    clip = Path(clip)
    first = round(start_s * fps)
    fit = fit_clip(clip, kind=kind, target_fps=fps, frames=slice(first, first + frames), progress=progress)
    if len(fit) < frames:
        log.warning(
            "%s gives %d frames at %g fps from %.2f s; playing it back and forth to make %d",
            clip.name,
            len(fit),
            fps,
            first / fps,
            frames,
        )
        fit = fit.looped(frames)
    log.info("motion %s: %d frames, fit residual %.1f mm", clip.name, len(fit.states), fit.residual_mm.mean())
    cfg = dataclasses.replace(config or SceneConfig(), fps=fit.fps)
    joints_gt = None
    if cfg.subject is None:
        fk = fit.model.joints(fit.states)
        joints_gt = np.where(np.isfinite(fit.keypoints), fit.keypoints, fk)
    return Path(generate_scene(fit.states, fit.model, fit.fps, out, cfg, joints_gt=joints_gt, progress=progress))

"""Training of the shipped skin histogram from labelled pixels of synthetic renders.

Maths
-----
Subjects with every skin tone of :data:`ambicap.synth.SKIN_TONES` (plus
random blends of neighbouring tones) are rendered in random cluttered rooms
(:class:`ambicap.synth.Renderer`, no skin-coloured distractors) at random
poses of the shipped walking clip, with random lighting gains (+-15 %
brightness, +-8 % colour temperature, :func:`ambicap.synth.lighting_gains`)
and sensor noise (sigma 0-5 DN). The renderer's per-pixel segment labels
give the ground truth: a pixel of the head, a hand or (short sleeves) a
forearm is *skin* when its rg chromaticity is closer to the subject's skin
albedo than to its hair, shirt or eye colours (the head carries hair and
eyes); every other person pixel and a random sample of room pixels are
*non-skin*. The counts feed :func:`ambicap.cues.skin.train_histograms`.

Run ``python -m ambicap.tools.train_skin`` to rebuild
``ambicap/data/skin/skin_model.npz`` (about a minute).
"""

from __future__ import annotations

import argparse
import logging

import numpy as np

from ambicap.cues.skin import DEFAULT_SKIN_MODEL, SkinModel, rg_chromaticity, train_histograms

__all__ = ["synthetic_training_pixels", "train_default_model"]

log = logging.getLogger(__name__)


def synthetic_training_pixels(
    n_subjects: int = 18, poses_per_subject: int = 4, seed: int = 0, size=(320, 240)
) -> tuple[np.ndarray, np.ndarray]:
    """Labelled skin / non-skin colours from synthetic renders.

    Returns
    -------
    skin : (Ns, 3) uint8 BGR; nonskin : (Nn, 3) uint8 BGR.
    """
    from ambicap.body import BodyModel
    from ambicap.mocap import default_motion_path, fit_clip
    from ambicap.synth import SKIN_TONES, Appearance, Renderer, build_room, lighting_gains, room_cameras

    rng = np.random.default_rng(seed)
    fit = fit_clip(default_motion_path(), kind="full", target_fps=10)
    states = fit.states
    model = BodyModel(fit.dims, "full")
    names = [s.name for s in model.segments]
    skin_segs = {names.index(n) for n in ("head", "l_hand", "r_hand") if n in names}
    fore = {names.index(n) for n in ("l_forearm", "r_forearm") if n in names}
    tones = np.asarray(SKIN_TONES, float)
    skin_px, non_px = [], []
    for s in range(n_subjects):
        k = s % len(tones)
        tone = tones[k]
        if s >= len(tones):
            j = min(k + 1, len(tones) - 1)
            tone = tone + rng.random() * (tones[j] - tone)
        app = Appearance.random(int(rng.integers(1 << 30)), short_sleeves=bool(s % 2))
        app.skin = tuple(float(v) for v in tone)
        centre = states[:, :2].mean(axis=0)
        rig = room_cameras(2, 3.5, 2.5, 90.0, (centre[0], centre[1], 1.0), size, 60.0, seed=int(rng.integers(1 << 30)))
        room = build_room(rig.centers, centre, 1.5, seed=int(rng.integers(1 << 30)), clutter=True)
        light = (rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6), 1.0)
        ren = Renderer(rig, model, app, room, light=light, ambient=float(rng.uniform(0.35, 0.55)))
        refs = rg_chromaticity(np.array([app.skin, app.hair, app.shirt, (40, 35, 35)], float))
        for _ in range(poses_per_subject):
            st = states[int(rng.integers(len(states)))]
            for c in range(len(rig)):
                gain = lighting_gains(float(rng.uniform(0, 20)), 0.15, 20.0, 0.08)
                res = ren.render(st, c, None, gain, float(rng.uniform(0, 5)), int(rng.integers(1 << 30)))
                img, lab = res.image, res.labels
                person = lab >= 0
                cand = np.isin(lab, list(skin_segs | fore)) if len(fore) else np.isin(lab, list(skin_segs))
                px = img[cand]
                d = np.linalg.norm(rg_chromaticity(px)[:, None, :] - refs[None], axis=-1)
                is_skin = (np.argmin(d, axis=1) == 0) & (px.astype(int).sum(axis=1) > 60)
                skin_px.append(px[is_skin])
                non_px.append(px[~is_skin])
                non_px.append(img[person & ~cand])
                bgp = img[~person].reshape(-1, 3)
                non_px.append(bgp[rng.choice(len(bgp), size=min(len(bgp), 3000), replace=False)])
    return np.concatenate(skin_px), np.concatenate(non_px)


def train_default_model(path=DEFAULT_SKIN_MODEL, **kwargs) -> SkinModel:
    """Train on synthetic pixels and write the shipped model file."""
    skin, non = synthetic_training_pixels(**kwargs)
    hs, hn = train_histograms(skin, non)
    model = SkinModel(hs, hn)
    model.save(path)
    log.info("skin model: %d skin and %d non-skin pixels -> %s", len(skin), len(non), path)
    return model


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=str(DEFAULT_SKIN_MODEL))
    ap.add_argument("--subjects", type=int, default=18)
    ap.add_argument("--poses", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    train_default_model(a.out, n_subjects=a.subjects, poses_per_subject=a.poses, seed=a.seed)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

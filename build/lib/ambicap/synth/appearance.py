"""Appearance of the synthetic subject: clothes, skin, hair, shoes, and their shading.

Maths
-----
Each visible surface point gets an albedo ``rho`` (BGR, 0-255) from its
segment's material and a procedural texture evaluated in the segment's own
coordinates (local z along the cone in metres, section angle theta), so the
texture moves rigidly with the limb. The shirt carries stripes (a square wave
in the torso height), the trousers a denim-like value noise on a 1 cm grid,
skin a faint noise; hair covers the top and back of the head, and two dark
eye spots and a mouth mark the face so that the head has a front.

Shading is Lambertian (Lambert 1760; Shirley & Marschner, *Fundamentals of
Computer Graphics*, 3rd ed., 10.1) with an ambient term and a weak "camera
headlight" term that keeps back-lit limbs readable:

    I = rho * (ambient + diffuse * max(0, n . l) + fill * max(0, -n . d))

with ``n`` the unit normal, ``l`` the unit direction towards the light and
``d`` the viewing ray. Value noise uses an integer hash (Wang/"xxhash"-style
multiply-xorshift), evaluated on lattice cells, so no texture images are
stored.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

__all__ = ["Appearance", "SKIN_TONES", "hash_noise", "person_albedo", "lambert"]

#: A range of skin tones, BGR 0-255, from light to dark (chosen by eye from
#: the Fitzpatrick scale swatches).
SKIN_TONES: tuple[tuple[float, float, float], ...] = (
    (189, 208, 243),
    (160, 190, 232),
    (130, 170, 222),
    (105, 145, 198),
    (75, 110, 160),
    (50, 75, 110),
)
_HAIR = ((20, 25, 30), (30, 50, 80), (40, 80, 140), (90, 140, 190), (60, 60, 65))
_SHIRTS = ((40, 40, 200), (180, 90, 30), (60, 150, 60), (30, 160, 220), (140, 60, 130), (200, 200, 200), (120, 60, 20))
_TROUSERS = ((110, 60, 30), (40, 40, 40), (80, 110, 140), (60, 80, 60), (130, 90, 70))
_SHOES = ((25, 25, 25), (230, 230, 230), (40, 60, 100))


def hash_noise(i: np.ndarray | int, j: np.ndarray | int, seed: int = 0) -> np.ndarray:
    """Uniform [0, 1) pseudo-random value per integer lattice cell ``(i, j)`` (broadcast)."""
    h = (np.asarray(i, np.int64) * 374761393 + np.asarray(j, np.int64) * 668265263 + seed * 1442695041) & 0xFFFFFFFF
    h = ((h ^ (h >> 13)) * 1274126177) & 0xFFFFFFFF
    h = h ^ (h >> 16)
    return h.astype(np.float64) / 4294967296.0


@dataclass
class Appearance:
    """Colours (BGR, 0-255) and texture parameters of the subject.

    ``pattern`` is "stripes", "checks" or "plain" for the shirt;
    ``stripe_period`` in metres; ``short_sleeves`` shows skin on the forearms.
    """

    skin: tuple = SKIN_TONES[1]
    hair: tuple = _HAIR[0]
    shirt: tuple = _SHIRTS[0]
    shirt_stripe: tuple = (230, 230, 230)
    trousers: tuple = _TROUSERS[0]
    shoes: tuple = _SHOES[0]
    pattern: str = "stripes"
    stripe_period: float = 0.08
    short_sleeves: bool = False
    seed: int = 0
    extra: dict = field(default_factory=dict)

    @classmethod
    def random(cls, seed: int | None = None, short_sleeves: bool | None = None) -> Appearance:
        """A random but plausible outfit and skin tone."""
        rng = np.random.default_rng(seed)

        def pick(options):
            c = np.asarray(options[rng.integers(len(options))], float)
            return tuple(float(v) for v in np.clip(c + rng.normal(0, 8, 3), 0, 255))

        shirt = pick(_SHIRTS)
        stripe = tuple(float(v) for v in np.clip(0.45 * np.asarray(shirt) + rng.uniform(60, 140, 3), 0, 255))
        return cls(
            skin=pick(SKIN_TONES),
            hair=pick(_HAIR),
            shirt=shirt,
            shirt_stripe=stripe,
            trousers=pick(_TROUSERS),
            shoes=pick(_SHOES),
            pattern=("stripes", "checks", "plain")[rng.integers(3)],
            stripe_period=float(rng.uniform(0.05, 0.12)),
            short_sleeves=bool(rng.random() < 0.5) if short_sleeves is None else bool(short_sleeves),
            seed=int(rng.integers(1 << 30)),
        )

    def as_dict(self) -> dict:
        d = asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}

    @classmethod
    def from_dict(cls, d: dict) -> Appearance:
        fields: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}
        return cls(**fields)


# Material ids of the person's surface.
SHIRT, TROUSERS, SKIN, HAIR, SHOES = range(5)


def _segment_info(model):
    """Per-segment base material and z offset that makes torso stripes continuous."""
    base, offset = [], []
    for s in model.segments:
        n = s.name
        if n in ("thorax", "l_upper_arm", "r_upper_arm", "l_forearm", "r_forearm"):
            m = SHIRT
        elif n in ("pelvis", "l_thigh", "r_thigh", "l_shin", "r_shin"):
            m = TROUSERS
        elif n in ("l_foot", "r_foot"):
            m = SHOES
        else:
            m = SKIN
        base.append(m)
        offset.append(float(s.p0[2]) if s.frame == 0 else 0.0)
    return np.array(base), np.array(offset), [s.name for s in model.segments]


def person_albedo(model, appearance: Appearance, seg: np.ndarray, tex: np.ndarray) -> np.ndarray:
    """Albedo of person surface points.

    Parameters
    ----------
    model : BodyModel whose segments were cast.
    appearance : the outfit.
    seg : (M,) segment index per point.
    tex : (M, 2) local z (m) and section angle theta (rad) per point.

    Returns
    -------
    (M, 3) float32 BGR albedo, 0-255.
    """
    base, offset, names = _segment_info(model)
    length = np.array([s.length for s in model.segments])
    z = tex[:, 0].astype(np.float64)
    th = tex[:, 1].astype(np.float64)
    zn = z / length[seg]
    mat = base[seg].copy()
    idx = {n: i for i, n in enumerate(names)}
    # The pelvis cone carries the belt line: shirt above, trousers below.
    if "pelvis" in idx:
        mat[(seg == idx["pelvis"]) & (zn > 0.55)] = SHIRT
    if appearance.short_sleeves:
        for n in ("l_forearm", "r_forearm"):
            if n in idx:
                mat[(seg == idx[n]) & (zn > 0.12)] = SKIN
    head = seg == idx.get("head", -1)
    c = np.cos(th)
    hair = head & ((zn > 0.8) | ((c < -0.2) & (zn > 0.35)) | ((c < 0.3) & (zn > 0.68)))
    mat[hair] = HAIR

    out = np.empty((len(seg), 3))
    colours = np.array(
        [appearance.shirt, appearance.trousers, appearance.skin, appearance.hair, appearance.shoes], float
    )
    out[:] = colours[mat]
    sd = appearance.seed

    m = mat == SHIRT
    if m.any():
        h = z[m] + offset[seg[m]]
        if appearance.pattern == "stripes":
            band = (np.floor(h / appearance.stripe_period) % 2) == 1
        elif appearance.pattern == "checks":
            band = ((np.floor(h / appearance.stripe_period) + np.floor(th[m] * 4 / np.pi)) % 2) == 1
        else:
            band = np.zeros(m.sum(), bool)
        sh = out[m]
        sh[band] = appearance.shirt_stripe
        sh *= (0.92 + 0.16 * hash_noise(np.floor(h / 0.01), np.floor(th[m] * 12), sd))[:, None]
        out[m] = sh
    m = mat == TROUSERS
    if m.any():
        # Denim-like: fine noise plus darker side seams.
        n1 = hash_noise(np.floor(z[m] / 0.008), np.floor(th[m] * 40), sd + 1)
        seam = np.abs(np.abs(th[m]) - np.pi / 2) < 0.08
        out[m] *= ((0.85 + 0.25 * n1) * np.where(seam, 0.7, 1.0))[:, None]
    m = mat == SKIN
    if m.any():
        out[m] *= (0.95 + 0.08 * hash_noise(np.floor(z[m] / 0.01), np.floor(th[m] * 20), sd + 2))[:, None]
        fm = m & head
        if fm.any():
            # Eyes and mouth on the front of the head (theta = 0 faces forward).
            eyes = (np.abs(zn - 0.56) < 0.04) & (np.abs(np.abs(th) - 0.38) < 0.12)
            mouth = (np.abs(zn - 0.3) < 0.022) & (np.abs(th) < 0.22)
            out[fm & eyes] = (40, 35, 35)
            out[fm & mouth] = np.asarray(appearance.skin) * 0.55
    m = mat == HAIR
    if m.any():
        out[m] *= (0.8 + 0.4 * hash_noise(np.floor(z[m] / 0.02), np.floor(th[m] * 60), sd + 3))[:, None]
    m = mat == SHOES
    if m.any():
        out[m & (zn > 0.9)] *= 0.8
    return out.astype(np.float32)


def lambert(albedo, normal, view, light, ambient=0.4, diffuse=0.65, fill=0.2):
    """Shaded colour ``albedo * (ambient + diffuse max(0, n.l) + fill max(0, -n.d))``.

    Parameters
    ----------
    albedo : (M, 3) BGR 0-255.
    normal : (M, 3) unit normals (world).
    view : (M, 3) unit viewing directions (camera to point), or None.
    light : (3,) unit direction towards the light.

    Returns
    -------
    (M, 3) float32 BGR (may exceed 255 before clipping).
    """
    ndl = np.clip(normal @ np.asarray(light, normal.dtype), 0.0, None)
    shade = ambient + diffuse * ndl
    if view is not None and fill:
        shade = shade + fill * np.clip(-np.einsum("ij,ij->i", normal, view), 0.0, None)
    return (albedo * shade[:, None]).astype(np.float32)

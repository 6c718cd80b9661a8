"""A cluttered indoor room of boxes and spheres: its layout and its surfaces' look.

The room is the inside of an axis-aligned box (floor at z = 0) holding
oriented boxes (furniture, shelves, books, posters, an optional occluder) and
spheres (a ball). Each box and the room carry a texture name and a base
colour; the textures themselves are evaluated when the empty room is ray cast
and shaded (:func:`ambicap.synth.background.render_background`).

Furniture is placed at random (seeded) along the walls, away from the
subject's area and from the cameras; "distractors" add skin-coloured objects
(a poster with a skin-toned oval, a peach box, a ball) and a partial occluder
(a cabinet or a pillar) on the line between one camera and the subject.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .appearance import SKIN_TONES

__all__ = ["Box", "Room", "Sphere", "build_room"]


@dataclass
class Box:
    """An oriented box: centre (3,) m, half sizes (3,) m along its own axes, yaw (rad).

    ``texture`` is "plain", "wood", "poster", "books" or "skin"; ``colour`` BGR 0-255.
    """

    centre: tuple
    half: tuple
    yaw: float = 0.0
    colour: tuple = (150, 150, 150)
    texture: str = "plain"
    seed: int = 0
    label: str = ""

    def rotation(self) -> np.ndarray:
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass
class Sphere:
    centre: tuple
    radius: float
    colour: tuple = (150, 150, 150)
    label: str = ""


@dataclass
class Room:
    """Room corners ``lo``/``hi`` (m), its surfaces' look, and its contents."""

    lo: tuple
    hi: tuple
    floor: str = "wood"
    floor_colour: tuple = (70, 110, 150)
    wall_colours: tuple = ((200, 215, 220),) * 4
    ceiling_colour: tuple = (235, 235, 235)
    boxes: list = field(default_factory=list)
    spheres: list = field(default_factory=list)
    seed: int = 0

    def as_dict(self) -> dict:
        return {
            "lo": list(self.lo),
            "hi": list(self.hi),
            "floor": self.floor,
            "boxes": [
                dict(
                    label=b.label,
                    centre=list(map(float, b.centre)),
                    half=list(map(float, b.half)),
                    yaw=float(b.yaw),
                    texture=b.texture,
                )
                for b in self.boxes
            ],
            "spheres": [
                dict(label=s.label, centre=list(map(float, s.centre)), radius=float(s.radius)) for s in self.spheres
            ],
        }


def _rand_colour(rng, lo=40, hi=220):
    return tuple(float(v) for v in rng.uniform(lo, hi, 3))


def build_room(
    camera_centres: np.ndarray,
    subject_xy=(0.0, 0.0),
    subject_radius: float = 1.0,
    seed: int | None = 0,
    clutter: bool = True,
    skin_distractors: bool = False,
    occluder: str | None = None,
    occluder_camera: int = 0,
    skin_tone=None,
) -> Room:
    """A seeded room around the cameras and the subject.

    Parameters
    ----------
    camera_centres : (C, 3) camera centres (m); the room encloses them.
    subject_xy : (2,) centre of the subject's working area (m).
    subject_radius : radius of that area kept free of furniture (m).
    seed : random seed of the layout and colours.
    clutter : add furniture, shelves and posters.
    skin_distractors : add skin-coloured objects (poster, box, ball).
    occluder : None, "box" (a cabinet hiding the legs) or "pillar", placed
        between camera ``occluder_camera`` and the subject.
    skin_tone : BGR colour of the skin distractors (default: a mid tone).
    """
    rng = np.random.default_rng(seed)
    cams = np.asarray(camera_centres, float).reshape(-1, 3)
    sx, sy = map(float, subject_xy)
    ext = np.max(np.abs(cams[:, :2] - [sx, sy]), axis=0) + 0.6
    ext = np.maximum(ext, subject_radius + 1.8)
    lo = (sx - ext[0], sy - ext[1], 0.0)
    hi = (sx + ext[0], sy + ext[1], max(2.8, float(cams[:, 2].max()) + 0.4))
    wall_base = np.array(_rand_colour(rng, 150, 230))
    room = Room(
        lo=lo,
        hi=hi,
        floor=("wood", "tiles")[rng.integers(2)],
        floor_colour=_rand_colour(rng, 60, 170),
        wall_colours=tuple(tuple(np.clip(wall_base + rng.normal(0, 12, 3), 0, 255)) for _ in range(4)),
        seed=int(rng.integers(1 << 30)),
    )

    def free(x, y, r):
        # Keep furniture off the subject's area and out from under the cameras.
        if np.hypot(x - sx, y - sy) < subject_radius + r:
            return False
        return bool(np.all(np.hypot(cams[:, 0] - x, cams[:, 1] - y) > 0.5 + r))

    def along_wall(wall, s, depth):
        """Centre (x, y) and yaw of a thing of given depth against a wall at fraction s."""
        if wall == 0:  # x = lo
            return lo[0] + depth, lo[1] + s * (hi[1] - lo[1]), -np.pi / 2
        if wall == 1:  # x = hi
            return hi[0] - depth, lo[1] + s * (hi[1] - lo[1]), np.pi / 2
        if wall == 2:  # y = lo
            return lo[0] + s * (hi[0] - lo[0]), lo[1] + depth, 0.0
        return lo[0] + s * (hi[0] - lo[0]), hi[1] - depth, np.pi

    boxes = room.boxes
    if clutter:
        # Posters: thin boxes on the walls, one slot each so they don't overlap.
        for wall in range(4):
            for s in np.linspace(0.15, 0.85, 3)[rng.permutation(3)[: rng.integers(1, 3)]]:
                w, h = rng.uniform(0.35, 0.8), rng.uniform(0.4, 0.9)
                x, y, yaw = along_wall(wall, s + rng.uniform(-0.05, 0.05), 0.006)
                boxes.append(
                    Box(
                        (x, y, rng.uniform(1.2, 1.8)),
                        (w / 2, 0.006, h / 2),
                        yaw,
                        _rand_colour(rng),
                        "poster",
                        int(rng.integers(1 << 30)),
                        "poster",
                    )
                )
        # Furniture against the walls: shelves with books, a cabinet, a sofa-like block, a table.
        kinds = ["shelf", "cabinet", "table", "sofa", "shelf", "cabinet"]
        for kind in kinds:
            for _ in range(20):
                wall = int(rng.integers(4))
                s = rng.uniform(0.1, 0.9)
                if kind == "shelf":
                    w, d, h = rng.uniform(0.7, 1.1), 0.32, rng.uniform(1.5, 2.0)
                elif kind == "cabinet":
                    w, d, h = rng.uniform(0.5, 0.9), 0.45, rng.uniform(0.6, 1.0)
                elif kind == "sofa":
                    w, d, h = rng.uniform(1.4, 1.9), 0.8, 0.45
                else:
                    w, d, h = rng.uniform(1.0, 1.4), rng.uniform(0.6, 0.8), 0.74
                gap = 0.02 if kind != "table" else rng.uniform(0.05, 0.6)
                x, y, yaw = along_wall(wall, s, d / 2 + gap)
                if not free(x, y, 0.5 * np.hypot(w, d)):
                    continue
                R = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
                _add_furniture(boxes, kind, np.array([x, y]), R, yaw, w, d, h, rng)
                break
    if skin_distractors:
        tone = np.asarray(SKIN_TONES[2] if skin_tone is None else skin_tone, float)
        # A poster with a skin-toned face/oval, on the wall facing the first camera.
        c0 = cams[occluder_camera % len(cams)]
        away = np.array([sx, sy]) - c0[:2]
        wall = (1 if away[0] > 0 else 0) if abs(away[0]) >= abs(away[1]) else (3 if away[1] > 0 else 2)
        x, y, yaw = along_wall(wall, rng.uniform(0.3, 0.7), 0.008)
        boxes.append(
            Box(
                (x, y, 1.45),
                (0.35, 0.008, 0.45),
                yaw,
                tuple(tone),
                "skinposter",
                int(rng.integers(1 << 30)),
                "skin_poster",
            )
        )
        # A peach box and a ball on the floor, beside the subject's area.
        ang = np.arctan2(-away[1], -away[0]) + np.pi  # behind the subject as seen from that camera
        for k, off in enumerate((0.7, -0.7)):
            px = sx + (subject_radius + 0.5) * np.cos(ang + off)
            py = sy + (subject_radius + 0.5) * np.sin(ang + off)
            if k == 0:
                boxes.append(
                    Box(
                        (px, py, 0.25),
                        (0.22, 0.2, 0.25),
                        float(rng.uniform(0, np.pi)),
                        tuple(np.clip(tone * 1.05, 0, 255)),
                        "skin",
                        0,
                        "skin_box",
                    )
                )
            else:
                room.spheres.append(Sphere((px, py, 0.13), 0.13, tuple(np.clip(tone * 0.95, 0, 255)), "skin_ball"))
    if occluder:
        c0 = cams[occluder_camera % len(cams)]
        v = c0[:2] - [sx, sy]
        dist = np.linalg.norm(v)
        u = v / dist
        perp = np.array([-u[1], u[0]])
        yaw = float(np.arctan2(u[1], u[0]) + np.pi / 2)
        if occluder == "pillar":
            p = np.array([sx, sy]) + u * min(1.2, 0.4 * dist) + perp * 0.15
            boxes.append(
                Box((p[0], p[1], hi[2] / 2), (0.15, 0.15, hi[2] / 2), yaw, (150, 150, 160), "plain", 0, "occluder")
            )
        else:
            p = np.array([sx, sy]) + u * min(1.2, 0.4 * dist)
            boxes.append(Box((p[0], p[1], 0.5), (0.35, 0.2, 0.5), yaw, (60, 90, 120), "wood", 1, "occluder"))
    return room


def _add_furniture(boxes, kind, c, R, yaw, w, d, h, rng):
    """Boxes of one piece of furniture centred at ``c`` (xy), local x along the wall."""

    def at(lx, ly):
        p = c + R @ [lx, ly]
        return float(p[0]), float(p[1])

    wood = _rand_colour(rng, 40, 160)
    if kind == "shelf":
        boxes.append(
            Box(
                (*at(0, 0.02), h / 2),
                (w / 2, d / 2 - 0.02, h / 2),
                yaw,
                wood,
                "wood",
                int(rng.integers(1 << 30)),
                "shelf",
            )
        )
        n_rows = int(h // 0.4)
        for r in range(n_rows):
            z0 = 0.05 + r * 0.4
            x = -w / 2 + 0.04
            while x < w / 2 - 0.08:
                bw = rng.uniform(0.025, 0.06)
                bh = rng.uniform(0.2, 0.33)
                boxes.append(
                    Box(
                        (*at(x + bw / 2, -d / 2 + 0.01), z0 + bh / 2),
                        (bw / 2, 0.012, bh / 2),
                        yaw,
                        _rand_colour(rng, 20, 230),
                        "plain",
                        0,
                        "book",
                    )
                )
                x += bw + rng.uniform(0.0, 0.01)
    elif kind == "cabinet":
        boxes.append(
            Box((*at(0, 0), h / 2), (w / 2, d / 2, h / 2), yaw, wood, "wood", int(rng.integers(1 << 30)), "cabinet")
        )
    elif kind == "sofa":
        col = _rand_colour(rng, 30, 200)
        boxes.append(Box((*at(0, 0), h / 2), (w / 2, d / 2, h / 2), yaw, col, "plain", 0, "sofa"))
        boxes.append(Box((*at(0, d / 2 - 0.1), 0.6), (w / 2, 0.1, 0.3), yaw, col, "plain", 0, "sofa"))
    else:
        boxes.append(
            Box((*at(0, 0), h - 0.02), (w / 2, d / 2, 0.02), yaw, wood, "wood", int(rng.integers(1 << 30)), "table")
        )
        for lx in (-w / 2 + 0.04, w / 2 - 0.04):
            for ly in (-d / 2 + 0.04, d / 2 - 0.04):
                boxes.append(
                    Box(
                        (*at(lx, ly), (h - 0.04) / 2),
                        (0.025, 0.025, (h - 0.04) / 2),
                        yaw,
                        wood,
                        "plain",
                        0,
                        "table_leg",
                    )
                )

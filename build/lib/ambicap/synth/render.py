"""Ray-cast rendering of the cone body model in a room, for every camera of a rig.

Maths
-----
Every camera pixel ``(u, v)`` has a world ray ``X(t) = C + t d`` (``C`` the
camera centre, ``d`` a unit direction), obtained once per camera through the
inverse of OpenCV's distortion model (:meth:`ambicap.cameras.Camera.rays`),
so that the images are consistent with the calibration written next to them.
The intersections of these rays with the truncated cones and their end caps,
and with the room's boxes and spheres, are the compiled kernels of
:mod:`ambicap.synth._kernels` (the surfaces and their equations are given
there).

Only pixels in the person's projected bounding box are cast: each cone's
bounding sphere (centre at mid-axis, radius covering the caps and the wider
section) projects to within ``f r / (z - r)`` pixels of its centre's image
(``f`` the larger focal length, ``z`` the centre's depth), padded by a few
pixels. The empty room is rendered once per camera
(:func:`ambicap.synth.background.render_background`); the subject is
composited over it by depth, so furniture nearer than the subject hides it,
and shaded with the Lambert model of :mod:`ambicap.synth.appearance`. Motion
blur averages the composited colour of sub-frame states; the silhouette,
labels and depth are those of the frame's own state. A soft contact shadow
(a Gaussian of 0.16 m on the floor pixels around the pelvis, fainter as the
pelvis rises) darkens the room under the subject.

End caps: each cone's end discs are drawn as half-ellipsoids of depth
``cap_depth`` times the end radius (rounder limb ends than the tracker's flat
discs). The head's cone is shortened by its top cap's depth so that the apex
of the drawn head is the model's stature (``BodyDimensions.height``: the top
of the head 1.2 head radii above its centre); otherwise the renderer draws a
subject 4-6 cm taller than its metadata says.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._kernels import cast_cones, cast_room
from .appearance import Appearance, lambert, person_albedo
from .background import render_background
from .room import Room, build_room
from .sensor import finish_image

__all__ = [
    "cast_cones",
    "cast_room",
    "pixel_rays",
    "segment_bounds",
    "person_bbox",
    "Renderer",
    "RenderResult",
]


def pixel_rays(camera) -> np.ndarray:
    """Unit world ray directions of every pixel centre of ``camera``.

    Returns
    -------
    (H, W, 3) float64 directions (world); pixels outside the invertible
    region of the distortion model are NaN (they never hit anything).
    """
    w, h = camera.size
    uu, vv = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    _, d = camera.rays(np.stack([uu, vv], -1))
    return np.ascontiguousarray(d)


def segment_bounds(rot, org, length, r0, r1, aspect, cap_depth):
    """Bounding spheres of the cones of one pose.

    Parameters
    ----------
    rot, org : (S, 3, 3), (S, 3) segment frames (world, m).
    length, r0, r1, aspect : (S,) cone parameters (m).
    cap_depth : float, cap depth factor ``c``.

    Returns
    -------
    centres (S, 3) m, radii (S,) m.
    """
    centres = org + rot[:, :, 2] * (0.5 * length)[:, None]
    rmax = np.maximum(r0, r1)
    half = 0.5 * length + cap_depth * rmax
    radii = np.sqrt(half**2 + (np.maximum(aspect, 1.0) * rmax) ** 2)
    return centres, radii


def person_bbox(camera, centres, radii, pad: int = 3):
    """Pixel box ``(x0, y0, x1, y1)`` (x1, y1 exclusive) holding the projected spheres.

    Returns None when nothing can be visible; the whole image when a sphere
    reaches behind the camera (no projection bound exists then).
    """
    w, h = camera.size
    uv, z = camera.project(centres, return_depth=True)
    if np.any(z - radii < 0.05):
        if np.all(z + radii < 0.05):
            return None
        return 0, 0, w, h
    f = max(camera.K[0, 0], camera.K[1, 1])
    # A sphere's image is at most f r / (z - r) from its projected centre.
    rpx = f * radii / (z - radii) + pad
    x0 = int(np.floor(np.min(uv[:, 0] - rpx)))
    x1 = int(np.ceil(np.max(uv[:, 0] + rpx))) + 1
    y0 = int(np.floor(np.min(uv[:, 1] - rpx)))
    y1 = int(np.ceil(np.max(uv[:, 1] + rpx))) + 1
    x0, y0 = max(x0, 0), max(y0, 0)
    x1, y1 = min(x1, w), min(y1, h)
    if x0 >= x1 or y0 >= y1:
        return None
    return x0, y0, x1, y1


# ---------------------------------------------------------------------------
# High-level renderer: person layer, compositing over the room, sensor effects.
# ---------------------------------------------------------------------------


@dataclass
class RenderResult:
    """One rendered camera frame.

    image : (H, W, 3) uint8 BGR (OpenCV order).
    mask : (H, W) bool, ground-truth silhouette (visible person pixels, i.e.
        after occlusion by furniture).
    labels : (H, W) int16 segment index of the visible person pixel, -1 elsewhere.
    depth : (H, W) float32 ray distance to the visible person surface (m), inf elsewhere.
    """

    image: np.ndarray
    mask: np.ndarray
    labels: np.ndarray
    depth: np.ndarray


def _unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


class Renderer:
    """Renders the cone model in a room for every camera of a rig.

    Parameters
    ----------
    rig : CameraRig (or sequence of Camera).
    model : BodyModel to draw.
    appearance : the subject's look (default: ``Appearance()``).
    room : the room (default: a plain room from :func:`build_room`).
    light : (3,) direction towards the light (world, normalised here).
    ambient : ambient shading term in [0, 1].
    cap_depth : end-cap depth factor of the cones (0 = flat discs as in the
        tracker's model, 1 = hemispheres).
    shadow : draw a soft contact shadow under the subject.
    """

    def __init__(
        self,
        rig,
        model,
        appearance: Appearance | None = None,
        room: Room | None = None,
        light=(0.35, 0.25, 1.0),
        ambient: float = 0.45,
        cap_depth: float = 0.6,
        shadow: bool = True,
    ):
        self.cameras = list(rig)
        self.model = model
        self.appearance = appearance or Appearance()
        if room is None:
            room = build_room(np.array([c.center for c in self.cameras]), clutter=False)
        self.room = room
        self.light = _unit(light)
        self.ambient = float(ambient)
        self.cap_depth = float(cap_depth)
        self.shadow = bool(shadow)
        tab = model.segment_table()
        self._length = np.ascontiguousarray(tab["length"], float)
        self._r0 = np.ascontiguousarray(tab["r0"], float)
        self._r1 = np.ascontiguousarray(tab["r1"], float)
        self._aspect = np.ascontiguousarray(tab["aspect"], float)
        if "head" in model.segment_names:
            # The domed end cap reaches ``cap_depth * r1`` beyond the cone's end disc; the model's head
            # cone ends at the nominal top of the head (1.2 head radii above its centre, the stature of
            # :class:`~ambicap.body.BodyDimensions`), so it is shortened by that depth: the drawn head's
            # apex is the stature the scene's metadata states (0.54 head radii, 4-5 cm, above it otherwise).
            k = model.segment_names.index("head")
            self._length[k] -= self.cap_depth * self._r1[k]
        self._dirs = [pixel_rays(c) for c in self.cameras]
        self._bg = [render_background(room, c, d, self.light, self.ambient) for c, d in zip(self.cameras, self._dirs)]
        self._is_floor = [(b["obj"] == -1) & (b["face"] == 5) for b in self._bg]

    # ------------------------------------------------------------ background
    def background_float(self, cam: int) -> np.ndarray:
        """Noise-free background of camera ``cam``, (H, W, 3) float32 BGR."""
        return self._bg[cam]["colour"]

    def background_image(self, cam: int, gain=(1.0, 1.0, 1.0), noise_sigma: float = 0.0, seed: int = 0) -> np.ndarray:
        """The empty room seen by camera ``cam``, (H, W, 3) uint8 BGR."""
        return finish_image(self._bg[cam]["colour"], gain, noise_sigma, seed)

    # ---------------------------------------------------------------- person
    def person_layer(self, state: np.ndarray, cam: int):
        """Ray cast the person for one camera.

        Returns
        -------
        None when the person is not in view, else ``(box, colour, depth, seg)``
        with ``box = (x0, y0, x1, y1)`` and, over that box, colour (h, w, 3)
        float32 shaded BGR, depth (h, w) float32 (m, inf = miss) and seg
        (h, w) int16 (-1 = miss).
        """
        rot, org = self.model.segment_frames(np.asarray(state, float)[None])
        rot, org = np.ascontiguousarray(rot[0]), np.ascontiguousarray(org[0])
        bc, br = segment_bounds(rot, org, self._length, self._r0, self._r1, self._aspect, self.cap_depth)
        camera = self.cameras[cam]
        box = person_bbox(camera, bc, br)
        if box is None:
            return None
        x0, y0, x1, y1 = box
        h, w = y1 - y0, x1 - x0
        depth = np.empty((h, w), np.float32)
        seg = np.empty((h, w), np.int16)
        normal = np.empty((h, w, 3), np.float32)
        tex = np.empty((h, w, 2), np.float32)
        cast_cones(
            np.asarray(camera.center, float),
            self._dirs[cam],
            x0,
            y0,
            x1,
            y1,
            rot,
            org,
            self._length,
            self._r0,
            self._r1,
            self._aspect,
            self.cap_depth,
            bc,
            br,
            depth,
            seg,
            normal,
            tex,
        )
        colour = np.zeros((h, w, 3), np.float32)
        hit = seg >= 0
        if hit.any():
            alb = person_albedo(self.model, self.appearance, seg[hit].astype(np.int64), tex[hit])
            view = self._dirs[cam][y0:y1, x0:x1][hit]
            colour[hit] = lambert(
                alb,
                normal[hit].astype(np.float64),
                view,
                self.light,
                ambient=self.ambient,
                diffuse=0.95 - self.ambient,
                fill=0.2,
            )
        return box, colour, depth, seg

    def _shadow(self, state, cam):
        """Box and multiplicative factor (h, w) of the contact shadow, or None."""
        camera = self.cameras[cam]
        c = np.array([state[0], state[1], self.room.lo[2]])
        radius = 0.45
        ang = np.linspace(0, 2 * np.pi, 12, endpoint=False)
        ring = c + radius * np.stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)], 1)
        uv, z = camera.project(ring, return_depth=True)
        if np.any(z <= 0.05):
            return None
        w, h = camera.size
        x0, y0 = max(int(np.floor(uv[:, 0].min())), 0), max(int(np.floor(uv[:, 1].min())), 0)
        x1, y1 = min(int(np.ceil(uv[:, 0].max())) + 1, w), min(int(np.ceil(uv[:, 1].max())) + 1, h)
        if x0 >= x1 or y0 >= y1:
            return None
        pos = self._bg[cam]["pos"][y0:y1, x0:x1]
        d2 = (pos[..., 0] - c[0]) ** 2 + (pos[..., 1] - c[1]) ** 2
        # Fainter as the pelvis rises (a jump lifts the subject off its shadow).
        strength = 0.45 * np.clip(1.3 - 0.3 * state[2], 0.2, 1.0)
        fac = 1.0 - strength * np.exp(-d2 / (2 * 0.16**2))
        fac = np.where(self._is_floor[cam][y0:y1, x0:x1], fac, 1.0).astype(np.float32)
        return (x0, y0, x1, y1), fac

    def render(
        self,
        state: np.ndarray,
        cam: int = 0,
        substates=None,
        gain=(1.0, 1.0, 1.0),
        noise_sigma: float = 0.0,
        seed: int = 0,
        float_image: bool = False,
    ) -> RenderResult:
        """Render one camera frame of ``state``.

        Parameters
        ----------
        state : (D,) model state; it defines the mask, labels and depth.
        cam : camera index.
        substates : optional (K, D) states across the exposure; the colour
            image is their average (motion blur). ``state`` should be one of them.
        gain : (3,) BGR gains (lighting drift).
        noise_sigma : Gaussian noise std (digital numbers).
        seed : noise seed.
        float_image : return the noise-free float32 image instead of uint8.
        """
        bg = self._bg[cam]
        H, W = bg["depth"].shape
        img = bg["colour"].copy()
        mask = np.zeros((H, W), bool)
        labels = np.full((H, W), -1, np.int16)
        depth_out = np.full((H, W), np.inf, np.float32)
        if self.shadow:
            sh = self._shadow(np.asarray(state, float), cam)
            if sh is not None:
                (x0, y0, x1, y1), fac = sh
                img[y0:y1, x0:x1] *= fac[..., None]
        states = [np.asarray(state, float)] if substates is None else [np.asarray(s, float) for s in substates]
        layers = [self.person_layer(s, cam) for s in states]
        main = self.person_layer(np.asarray(state, float), cam) if substates is not None else layers[0]
        if main is not None:
            (x0, y0, x1, y1), _, dep, seg = main
            vis = (seg >= 0) & (dep < bg["depth"][y0:y1, x0:x1])
            mask[y0:y1, x0:x1] = vis
            labels[y0:y1, x0:x1] = np.where(vis, seg, -1)
            depth_out[y0:y1, x0:x1] = np.where(vis, dep, np.inf)
        boxes = [l[0] for l in layers if l is not None]
        if boxes:
            x0, y0 = min(b[0] for b in boxes), min(b[1] for b in boxes)
            x1, y1 = max(b[2] for b in boxes), max(b[3] for b in boxes)
            under = img[y0:y1, x0:x1]
            acc = np.zeros_like(under)
            for l in layers:
                frame = under.copy()
                if l is not None:
                    (a0, b0, a1, b1), col, dep, seg = l
                    sl = (slice(b0 - y0, b1 - y0), slice(a0 - x0, a1 - x0))
                    vis = (seg >= 0) & (dep < bg["depth"][b0:b1, a0:a1])
                    frame[sl][vis] = col[vis]
                acc += frame
            img[y0:y1, x0:x1] = acc / len(layers)
        if float_image:
            out = img * np.asarray(gain, np.float32)
        else:
            out = finish_image(img, gain, noise_sigma, seed)
        return RenderResult(out, mask, labels, depth_out)

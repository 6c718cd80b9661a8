"""Is an image point inside the projection of the cone model?

The dual silhouette distance (Fontmarty et al., ICIP 2008, section 3.2.2)
needs ``f(p, x) = 1`` when pixel ``p`` lies in the silhouette of the model in
configuration ``x``, for N_s points and every particle and camera: hundreds
of thousands of tests per frame, so the test is analytic and compiled.

Maths
-----
A segment is a convex truncated elliptic cone, so its image is the convex
hull of the images of its two end ellipses, and the model's image is the
union over segments (occlusion does not matter for a silhouette). Each end
ellipse ``c + a r cos(t) e_x + r sin(t) e_y`` is mapped by the perspective
projection of its centre ``c`` (lens distortion included) and, for its
semi-axes, by the pinhole Jacobian at ``c``,

    J = [[fx, s, -(fx x + s y)], [0, fy, -fy y]] / z_c,   (x, y) = (x_c, y_c) / z_c,

which gives an image ellipse ``c' + M [cos t, sin t]^T``, ``M = [U V]``
(2x2, pixels); ``w = |M^T n|`` is its half extent across the projected axis
(unit normal ``n``). Two shapes are offered:

* ``"capsule"`` (tapered capsule): the convex hull of the discs of radius
  ``w0``, ``w1`` centred at the projected end centres, tested with the
  signed distance of an "uneven capsule" (I. Quilez, 2D distance functions,
  iquilezles.org). Exact for circular limbs seen side-on; it overshoots by up
  to one radius beyond the end of a short wide segment seen side-on (the
  pelvis and thorax discs reach 17 cm past their ends, into the crotch and
  beside the neck).
* ``"hull"``: the union of the two image ellipses ``d^T (M M^T + eps I)^-1 d <= 1``
  (eps = 0.25 px^2 keeps an edge-on, degenerate section invertible) and of the
  trapezoid between their across-axis diameters. It is exact side-on (the
  ellipses are then the flat ends) and end-on (one ellipse holds the other),
  and in between misses only the slivers between the true tangent lines
  and the trapezoid; it never overshoots.

A segment with an end nearer than 5 cm to the camera is dropped from the
image (not clipped): room cameras never see the body that close.

Choice
------
``"hull"`` is the default: against the exact ray-cast silhouette of
:mod:`ambicap.synth.render` it is the most accurate (IoU about 0.99, the
capsule about 0.92) and, with its tighter bounding boxes, also the fastest;
a per-particle low-resolution rasterisation was both two orders of
magnitude slower and less accurate. ``benchmarks/bench_likelihood.py``
measures both; the table is in ``docs/decisions/speed.md``.
"""

from __future__ import annotations

import numpy as np

from ..body import BodyModel
from ._kernels import MODE_CAPSULE, MODE_HULL, SH_SIZE, camera_vector, mask_kernel, shapes_kernel

__all__ = ["DEFAULT_SHAPE", "SHAPES", "segment_order", "projected_mask", "projected_shapes"]

SHAPES = {"capsule": MODE_CAPSULE, "hull": MODE_HULL}

#: Default shape of a projected cone: "hull" (IoU 0.994 against the exact
#: silhouette, against 0.919 for "capsule", and faster; see the module docstring).
DEFAULT_SHAPE = "hull"


def shape_mode(shape: str) -> int:
    try:
        return SHAPES[shape]
    except KeyError:
        raise ValueError(f"unknown projected-cone shape {shape!r}; expected one of {sorted(SHAPES)}") from None


def segment_order(model: BodyModel) -> np.ndarray:
    """Segments by decreasing side area, so that the inside test stops early on most foreground points."""
    t = model.segment_table()
    area = t["length"] * (t["r0"] + t["r1"]) * np.maximum(t["aspect"], 1.0)
    return np.argsort(-area, kind="stable").astype(np.int64)


def _segment_arrays(model: BodyModel):
    t = model.segment_table()
    return (
        np.ascontiguousarray(t["length"], float),
        np.ascontiguousarray(t["r0"], float),
        np.ascontiguousarray(t["r1"], float),
        np.ascontiguousarray(t["aspect"], float),
    )


def projected_mask(
    model: BodyModel,
    state: np.ndarray,
    camera,
    shape: str = DEFAULT_SHAPE,
    scale: int = 1,
) -> np.ndarray:
    """The model's image in one camera as a ``(H // scale, W // scale)`` uint8 mask.

    ``scale > 1`` samples one full-resolution point at the centre of each
    ``scale x scale`` block (a low-resolution rasterisation).
    """
    rot, org = model.segment_frames(np.atleast_2d(state)[:1])
    w, h = camera.size
    out = np.zeros((h // scale, w // scale), np.uint8)
    mask_kernel(  # type: ignore[call-arg]  # numba Dispatcher stub, star-args
        np.ascontiguousarray(rot[0]),
        np.ascontiguousarray(org[0]),
        *_segment_arrays(model),
        segment_order(model),
        camera_vector(camera),
        shape_mode(shape),
        float(scale),
        out,
    )
    return out


def projected_shapes(model: BodyModel, states: np.ndarray, camera, shape: str = DEFAULT_SHAPE) -> np.ndarray:
    """Per-particle, per-segment 2D shape records ``(N, S, 20)`` (layout in ``_kernels.SH_*``)."""
    rot, org = model.segment_frames(np.atleast_2d(states))
    out = np.zeros((rot.shape[0], rot.shape[1], SH_SIZE))
    shapes_kernel(  # type: ignore[call-arg]  # numba Dispatcher stub, star-args
        np.ascontiguousarray(rot),
        np.ascontiguousarray(org),
        *_segment_arrays(model),
        camera_vector(camera),
        shape_mode(shape),
        out,
    )
    return out

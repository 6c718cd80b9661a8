"""Placement of synthetic room cameras around the subject.

Cameras sit on a circle of radius ``radius`` around ``target`` at height
``height``, consecutive cameras ``spread_deg`` apart in azimuth, centred on
the subject's front (world +x, where a zero-yaw subject faces), and look at
``target`` (so they look down at the subject, like wall-mounted room cameras).
Intrinsics are an ideal pinhole with square pixels and the principal point at
the image centre (:meth:`ambicap.cameras.Camera.look_at`); a seed adds small
random perturbations of placement and aim, as real installations have.
"""

from __future__ import annotations

import numpy as np

from ..cameras import Camera, CameraRig

__all__ = ["room_cameras"]


def room_cameras(
    n: int = 2,
    radius: float = 3.5,
    height: float = 2.5,
    spread_deg: float = 90.0,
    target=(0.0, 0.0, 1.0),
    size=(640, 480),
    fov_deg: float = 60.0,
    seed: int | None = None,
    azimuth_deg: float = 0.0,
    dist=None,
) -> CameraRig:
    """A rig of ``n`` cameras named cam01, cam02, ... around ``target``.

    Parameters
    ----------
    n : number of cameras.
    radius : horizontal distance of each camera from the target (m).
    height : camera height above the floor (m).
    spread_deg : azimuth between consecutive cameras (degrees).
    target : (3,) looked-at point (m).
    size : image (width, height) in pixels.
    fov_deg : horizontal field of view (degrees).
    seed : if given, jitter azimuth (+-8 deg), radius (+-0.2 m), height
        (+-0.15 m) and aim (+-0.1 m) reproducibly.
    azimuth_deg : azimuth of the middle of the fan (0 = in front of a
        zero-yaw subject, on the +x side).
    dist : optional OpenCV distortion coefficients given to every camera.

    Returns
    -------
    CameraRig
    """
    if n < 1:
        raise ValueError("room_cameras needs n >= 1")
    rng = np.random.default_rng(seed) if seed is not None else None
    tgt = np.asarray(target, float)
    cams = []
    for i in range(n):
        az = np.deg2rad(azimuth_deg + (i - (n - 1) / 2) * spread_deg)
        r, h, aim = radius, height, tgt.copy()
        if rng is not None:
            az += np.deg2rad(rng.uniform(-8, 8))
            r += rng.uniform(-0.2, 0.2)
            h += rng.uniform(-0.15, 0.15)
            aim = aim + rng.uniform(-0.1, 0.1, 3)
        pos = np.array([tgt[0] + r * np.cos(az), tgt[1] + r * np.sin(az), h])
        cams.append(
            Camera.look_at(f"cam{i + 1:02d}", tuple(pos), tuple(aim), fov=np.deg2rad(fov_deg), size=size, dist=dist)
        )
    return CameraRig(cams)

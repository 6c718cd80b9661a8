"""Silhouette distance and dual silhouette distance (Fontmarty et al., ICIP 2008, 3.2.1-3.2.2).

Maths
-----
With ``I_s`` the segmented silhouette image of a camera (values in [0, 1]):

* silhouette distance (3.2.1): N_p points ``p_i`` of the model's image,

      D_1 = (1 / N_p) sum_i (1 - I_s(p_i)),   log p(z^s1 | x) = -D_1^2 / (2 sigma_s1^2);

* dual silhouette distance (3.2.2): N_s points ``p_j`` drawn from the
  foreground of ``I_s`` (once per frame, see :class:`~.base.Observation`),

      D_2 = (1 / N_s) sum_j (1 - f(p_j, x)),   log p(z^s2 | x) = -D_2^2 / (2 sigma_s2^2),

  ``f = 1`` when ``p_j`` lies in the image of the model (:mod:`.inside`).

Each is evaluated in every camera and the log terms are summed over cameras
(the paper's "each measure is evaluated in both images", the cameras being
independent given the state). sigma_s1 = 0.2 and sigma_s2 = 0.4 (Table 2).
D_1 falls when the model covers background (the model is too big or
misplaced); D_2 falls when the silhouette is not explained by the model (the
model is too small or misplaced): together they penalise both errors.

Choices the paper leaves open
-----------------------------
* Model points: ``sample_surface(model, N_p)`` drawn once per model (fixed
  Sobol points in segment coordinates, moved with the segments), N_p = 300
  by default. All surface points are kept, not only the ones facing the
  camera (``facing=True`` is available): the model's silhouette is the
  union of the images of *all* its surface points, and every back-facing
  point of a convex cone projects inside that cone's own image, so culling
  back faces changes no membership and only halves the sample.
* A model point behind the camera or outside the image counts as
  background (``1 - I_s = 1``). Ignoring such points instead would let a
  particle that leaves the field of view score a perfect D_1 = 0.
* ``I_s`` is read at the nearest pixel: bilinear reading costs four lookups
  and soft silhouettes are already smooth.
* N_s = 300 foreground points per camera by default.
* The inside test: :data:`.inside.DEFAULT_SHAPE` (``"hull"``), see below.

Both terms run in compiled kernels (:mod:`._kernels`), the silhouette term
grouped by bone frame (one composed bone-to-camera map per group) and the
dual term with a branch-free hull test; their cost per cloud
(``benchmarks/bench_likelihood.py``) is in ``docs/decisions/speed.md``.
"""

from __future__ import annotations

import numpy as np

from ..body import BodyModel, sample_surface
from ._kernels import MODE_HULL, dual_grid_hull_kernel, dual_grid_kernel, silhouette_grouped_kernel, silhouette_kernel
from .base import Cloud, LikelihoodTerm, Observation
from .inside import DEFAULT_SHAPE, _segment_arrays, segment_order, shape_mode

__all__ = ["SilhouetteTerm", "DualSilhouetteTerm", "silhouette_distance", "dual_distance"]


class SilhouetteTerm(LikelihoodTerm):
    """Silhouette distance: model surface points read in the silhouette (3.2.1).

    Parameters
    ----------
    model : the body model.
    n_points : N_p, surface points drawn once (``sample_surface``).
    sigma : sigma_s1 of the Gaussian measure model.
    facing : keep only the points facing each camera (default False, see module doc).
    seed : seed of the surface sample.
    """

    name = "silhouette"

    def __init__(self, model: BodyModel, n_points: int = 300, sigma: float = 0.2, facing: bool = False, seed: int = 0):
        super().__init__(model)
        self.sigma = float(sigma)
        self.facing = bool(facing)
        self.samples = sample_surface(model, n_points, seed=seed)
        # Points and normals in their bone frames, so that the kernel does a
        # single rigid transform per point and particle.
        seg = self.samples.segment
        basis = model.segment_basis[seg]
        self._frame = np.ascontiguousarray(model.segment_frame[seg], dtype=np.int64)
        self._pts = np.ascontiguousarray(model.to_bone(self.samples.local, seg))
        self._nrm = np.ascontiguousarray(np.einsum("mij,mj->mi", basis, self.samples.normal))
        # The same points grouped by bone frame for the compiled kernel
        # (one composed bone-to-camera map per particle and group).
        by_frame = np.argsort(self._frame, kind="stable")
        frames, starts = np.unique(self._frame[by_frame], return_index=True)
        self._gframe = np.ascontiguousarray(frames, dtype=np.int64)
        self._gstart = np.ascontiguousarray(np.append(starts, len(by_frame)), dtype=np.int64)
        self._gpts = np.ascontiguousarray(self._pts[by_frame])

    def distances(self, cloud: Cloud, observation: Observation) -> np.ndarray:
        """D_1 per camera and particle, ``(C, N)``."""
        out = np.empty((len(observation.rig), len(cloud)))
        rot = np.ascontiguousarray(cloud.pose.rotations)
        org = np.ascontiguousarray(cloud.pose.origins)
        for c, cam in enumerate(observation.rig):
            if self.facing:
                silhouette_kernel(
                    rot,
                    org,
                    self._frame,
                    self._pts,
                    self._nrm,
                    observation.camera_vector(c),
                    cam.center,
                    observation.silhouettes[c],
                    self.facing,
                    out[c],
                )
            else:
                silhouette_grouped_kernel(
                    rot,
                    org,
                    self._gframe,
                    self._gstart,
                    self._gpts,
                    observation.camera_vector(c),
                    observation.silhouettes[c],
                    out[c],
                )
        return out

    def _evaluate(self, cloud: Cloud, observation: Observation) -> np.ndarray:
        d = self.distances(cloud, observation)
        return -(d**2).sum(0) / (2.0 * self.sigma**2)


class DualSilhouetteTerm(LikelihoodTerm):
    """Dual silhouette distance: foreground samples tested against the model's image (3.2.2).

    Parameters
    ----------
    model : the body model.
    sigma : sigma_s2 of the Gaussian measure model.
    shape : projected-cone shape of the inside test, ``"hull"`` or ``"capsule"``.
    cell : size (pixels) of the grid cells the foreground samples are binned in;
        each segment then visits only the samples under its bounding box
        (8 px measured fastest, identical values to the plain loop over
        points x segments; ``docs/decisions/speed.md``).
    """

    name = "dual"

    def __init__(self, model: BodyModel, sigma: float = 0.4, shape: str = DEFAULT_SHAPE, cell: float = 8.0):
        super().__init__(model)
        self.sigma = float(sigma)
        self.cell = float(cell)
        self.shape = shape
        self._mode = shape_mode(shape)
        self._seg = _segment_arrays(model)
        self._order = segment_order(model)

    def coverage(self, cloud: Cloud, observation: Observation) -> np.ndarray:
        """Mean of f over each camera's foreground samples, ``(C, N)`` (1 for an empty silhouette)."""
        out = np.ones((len(observation.rig), len(cloud)))
        for c in range(len(observation.rig)):
            pts = observation.foreground[c]
            if len(pts) == 0:
                continue
            if self._mode == MODE_HULL:
                dual_grid_hull_kernel(  # type: ignore[call-arg]  # numba Dispatcher stub, star-args
                    cloud.seg_rot,
                    cloud.seg_org,
                    *self._seg,
                    self._order,
                    observation.camera_vector(c),
                    *observation.foreground_grid(c, self.cell),
                    out[c],
                )
            else:
                dual_grid_kernel(  # type: ignore[call-arg]  # numba Dispatcher stub, star-args
                    cloud.seg_rot,
                    cloud.seg_org,
                    *self._seg,
                    self._order,
                    observation.camera_vector(c),
                    self._mode,
                    *observation.foreground_grid(c, self.cell),
                    out[c],
                )
        return out

    def distances(self, cloud: Cloud, observation: Observation) -> np.ndarray:
        """D_2 per camera and particle, ``(C, N)``."""
        return 1.0 - self.coverage(cloud, observation)

    def _evaluate(self, cloud: Cloud, observation: Observation) -> np.ndarray:
        d = self.distances(cloud, observation)
        return -(d**2).sum(0) / (2.0 * self.sigma**2)


def silhouette_distance(model: BodyModel, states: np.ndarray, observation: Observation, **kw) -> np.ndarray:
    """D_1 ``(C, N)`` of a cloud (convenience; builds a :class:`SilhouetteTerm`)."""
    term = SilhouetteTerm(model, **kw)
    return term.distances(Cloud(model, states), observation)


def dual_distance(model: BodyModel, states: np.ndarray, observation: Observation, **kw) -> np.ndarray:
    """D_2 ``(C, N)`` of a cloud (convenience; builds a :class:`DualSilhouetteTerm`)."""
    term = DualSilhouetteTerm(model, **kw)
    return term.distances(Cloud(model, states), observation)

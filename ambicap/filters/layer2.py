r"""The paper's future work for layer 2 of the hybrid filter: IK inside the layer.

Fontmarty et al. (ICIP 2008, section 5) plan "to incorporate the use of the
IK in the 2nd step of the filter to sharpen, once again, the state space
exploration" (and a Gaussian mixture instead of one Gaussian; that one was
measured no better than one Gaussian with IK at equal time and removed,
``docs/decisions/filters.md``). With ``layer2_ik`` (:mod:`.hybrid`, Table 1's
proposal :math:`\mathcal N(\mu_k, \lambda\Sigma_k)`), each layer-2 draw keeps
its torso and legs (the "rest" :math:`x_r`) and gets arms that put its hands
on the detected ones, from its own shoulders
(:func:`ambicap.ik.arm.two_link_arm`, with the swivel and twist of the
layer-1 mean :math:`\mu_k`), plus Gaussian noise of the IK components'
variances V. The proposal density stays known in closed form,

.. math::
   q(x) = \mathcal N\big(x_r;\ \mu_r,\ \lambda\Sigma_{rr}\big)\;
          \mathcal N\big(x_a;\ \mathrm{IK}(x_r),\ V\big),

so the layer keeps Table 1's exact weights
:math:`p(z \mid x)\, \hat p(x \mid z_{1:k-1}) / q(x)`. The detected hands are
read from the frame's IK candidates (the filter's only view of the cues):
the forward kinematics of the candidate whose head and hands are nearest the
layer-1 mean's. Without candidates the layer is drawn without IK.
"""

from __future__ import annotations

import numpy as np

from ..body import KEYPOINT_INDEX
from . import qmc

__all__ = ["ArmIK", "marginal_logpdf"]


def marginal_logpdf(x: np.ndarray, mu: np.ndarray, L: np.ndarray, circular: np.ndarray, dims) -> np.ndarray:
    """:math:`\\log \\mathcal N(x_d; \\mu_d, (LL^T)_{dd})` on the DOFs ``dims`` of each row of ``x``."""
    cov = (L @ L.T)[np.ix_(dims, dims)]
    return qmc.gaussian_logpdf(x[:, dims], mu[dims], np.linalg.cholesky(cov), circular[dims])


class ArmIK:
    """Arms put on the detected hands from each draw's own shoulders (module docstring)."""

    def __init__(self, model, var: np.ndarray):
        from ambicap.ik.solver import swivel_of

        self.model = model
        self._swivel_of = swivel_of
        self.sides = [s for s in ("l", "r") if f"{s}_shoulder_abd" in model.dof_index]
        self.arm = {s: model.dof_index[f"{s}_shoulder_abd"] + np.arange(4) for s in self.sides}
        self.arm_dims = np.concatenate([self.arm[s] for s in self.sides]) if self.sides else np.zeros(0, int)
        self.rest_dims = np.setdiff1d(np.arange(model.n_dof), self.arm_dims)
        self.var = np.asarray(var, float)[self.arm_dims]

    def targets(self, candidates: np.ndarray, mean: np.ndarray) -> dict | None:
        """Hands of the candidate nearest ``mean`` (head and hands), and the mean's swivels and twists."""
        if len(candidates) == 0 or not self.sides:
            return None
        kp = [KEYPOINT_INDEX[p] for p in ("head", "l_hand", "r_hand")]
        cj = self.model.joints(candidates)[:, kp]
        mj = self.model.joints(mean[None])[0, kp]
        best = int(np.argmin(np.linalg.norm(cj - mj[None], axis=2).sum(axis=1)))
        hands = {"l": cj[best, 1], "r": cj[best, 2]}
        return {s: (hands[s], self._swivel_of(self.model, mean, s), float(mean[self.arm[s][2]])) for s in self.sides}

    def arms(self, x: np.ndarray, targets: dict) -> np.ndarray:
        """IK arm angles ``(M, len(arm_dims))`` of draws ``x`` (M, D), from their torsos (rest dims only)."""
        from ambicap.ik.arm import two_link_arm

        pose = self.model.forward(x)
        out = []
        for s in self.sides:
            hand, swivel, twist = targets[s]
            shoulder = pose.joints[:, KEYPOINT_INDEX[f"{s}_shoulder"]]
            out.append(two_link_arm(self.model, s, pose.rotations[:, 0], shoulder, hand, swivel, twist))
        return np.concatenate(out, axis=1)

    def apply(self, x: np.ndarray, targets: dict, rng) -> tuple[np.ndarray, np.ndarray]:
        """Draws with their arms replaced by IK plus noise of variances ``var`` (a copy), and the IK arms."""
        y = x.copy()
        arms = self.arms(x, targets)
        y[:, self.arm_dims] = arms + rng.standard_normal((len(x), len(self.arm_dims))) * np.sqrt(self.var)
        return y, arms

    def log_conditional(self, x: np.ndarray, arms: np.ndarray) -> np.ndarray:
        """:math:`\\log \\mathcal N(x_a; \\mathrm{IK}(x_r), V)` of each draw, ``arms`` its IK arms."""
        d = x[:, self.arm_dims] - arms
        return -0.5 * np.sum(d * d / self.var + np.log(2 * np.pi * self.var), axis=1)

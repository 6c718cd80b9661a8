r"""The paper's future work for layer 2 of the hybrid filter: a Gaussian mixture, and IK inside the layer.

Fontmarty et al. (ICIP 2008, section 5) plan "to extend our filtering
strategy by using Gaussian mixture to approximate the posterior", and "to
incorporate the use of the IK in the 2nd step of the filter". Both are
proposals of layer 2 (:mod:`.hybrid`) with a density known in closed form,
so the layer keeps Table 1's exact weights
:math:`p(z \mid x)\, \hat p(x \mid z_{1:k-1}) / q(x)`.

**Mixture** (:func:`fit_mixture`, ``layer2_proposal="mixture"``). The layer-1
cloud, with the weights tempered to an ESS of at least ``fit_min_ess`` (as the
single Gaussian's spread, :mod:`.hybrid`), is split into at most K clusters
by a weighted k-means in the coordinates standardised by the cloud's spread:
the first centre is the heaviest particle, each next one the particle of
largest :math:`W_i d_i^2` (weighted farthest point), then three Lloyd
iterations. Component c gets the weight :math:`\pi_c` of its members, their
weighted mean and covariance; a component of few effective members
:math:`n_c` (its ESS) borrows the whole cloud's covariance,
:math:`\Sigma_c = (n_c S_c + \kappa \Sigma) / (n_c + \kappa)`, :math:`\kappa = 5`
(a covariance of two particles in 22 D says nothing about the other 20
directions), plus the variance floor. Layer 2 draws
:math:`M_c \approx \pi_c M` QMC points from each
:math:`\mathcal N(\mu_c, \lambda\Sigma_c)` and weighs them with the whole
mixture's density :math:`q(x) = \sum_c \pi_c \mathcal N(x; \mu_c, \lambda\Sigma_c)`
(deterministic-mixture weights).

**IK inside layer 2** (:class:`ArmIK`, ``layer2_ik=True``). Each layer-2
draw keeps its torso and legs (the "rest" :math:`x_r`) and gets arms that put
its hands on the detected ones, from its own shoulders
(:func:`ambicap.ik.arm.two_link_arm`, the swivel and twist of the layer-1
mean :math:`\mu_k`), plus Gaussian noise of the IK components' variances V:

.. math::
   q(x) = q_r(x_r)\; \mathcal N\big(x_a;\ \mathrm{IK}(x_r),\ V\big),

with :math:`q_r` the marginal of the Gaussian (or mixture) proposal on the
rest. The detected hands are read from the frame's IK candidates (the
filter's only view of the cues): the forward kinematics of the candidate
whose head and hands are nearest the layer-1 mean's. Without candidates the
layer is drawn without IK.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..body import KEYPOINT_INDEX
from . import qmc
from .annealed import survival_exponent
from .base import weighted_cov, weighted_mean
from .resampling import ess, exp_and_normalise

__all__ = ["Component", "fit_mixture", "draw_mixture", "mixture_logpdf", "ArmIK"]

#: members' weight of the whole cloud's covariance in a component's (see the module docstring)
KAPPA = 5.0


@dataclass
class Component:
    """One Gaussian of the layer-2 proposal: weight, mean ``(D,)``, Cholesky factor of its covariance (D, D)."""

    weight: float
    mean: np.ndarray
    chol: np.ndarray


def tempered_weights(lw: np.ndarray, min_ess: float) -> np.ndarray:
    """Normalised weights ``W^tau``, tau <= 1 the largest giving an ESS of at least ``min_ess``."""
    W = exp_and_normalise(lw)
    n = len(lw)
    if min_ess > 0 and ess(W) < min(min_ess, n):
        tau, _ = survival_exponent(lw, min(min_ess, n) / n, beta_max=1.0)
        W = exp_and_normalise(tau * lw)
    return W


def fit_mixture(
    x: np.ndarray, lw: np.ndarray, k: int, min_ess: float, floor: np.ndarray, circular: np.ndarray
) -> list[Component]:
    """Weighted k-means mixture of a cloud ``(N, D)`` with log-weights ``(N,)`` (module docstring)."""
    W = tempered_weights(lw, min_ess)
    mu = weighted_mean(x, W, circular)
    sigma = weighted_cov(x, W, mu, circular)
    scale = np.sqrt(np.diag(sigma) + floor)
    z = x / scale
    centres = [int(np.argmax(W))]
    d2 = np.sum((z - z[centres[0]]) ** 2, axis=1)
    for _ in range(1, k):
        score = W * d2
        j = int(np.argmax(score))
        if score[j] <= 0:
            break
        centres.append(j)
        d2 = np.minimum(d2, np.sum((z - z[j]) ** 2, axis=1))
    c = z[centres]
    for _ in range(3):
        label = np.argmin(((z[:, None, :] - c[None]) ** 2).sum(axis=2), axis=1)
        c = np.array([np.average(z[label == i], axis=0, weights=W[label == i] + 1e-300) for i in range(len(c))])
    out = []
    for i in range(len(c)):
        member = label == i
        wi = W[member]
        if wi.sum() <= 0:
            continue
        wn = wi / wi.sum()
        m = weighted_mean(x[member], wn, circular)
        n_eff = 1.0 / np.sum(wn * wn)
        s = weighted_cov(x[member], wn, m, circular)
        s = (n_eff * s + KAPPA * sigma) / (n_eff + KAPPA)
        L, _ = qmc.regularised_cholesky(s, floor)
        out.append(Component(float(wi.sum()), m, L))
    total = sum(comp.weight for comp in out)
    for comp in out:
        comp.weight /= total
    return out


def counts(weights: np.ndarray, m: int) -> np.ndarray:
    """``m`` draws split in proportion to ``weights`` (largest remainders)."""
    raw = np.asarray(weights) * m
    n = np.floor(raw).astype(int)
    rest = m - n.sum()
    if rest > 0:
        n[np.argsort(raw - n)[::-1][:rest]] += 1
    return n


def draw_mixture(comps: list[Component], m: int, lam: float, rng, method: str) -> np.ndarray:
    """``m`` draws ``(m, D)``, about ``weight * m`` QMC points of each component (covariance scaled by lam)."""
    if len(comps) == 1:
        return qmc.sample_gaussian(comps[0].mean, np.sqrt(lam) * comps[0].chol, m, rng, method)
    n = counts(np.array([c.weight for c in comps]), m)
    parts = [qmc.sample_gaussian(c.mean, np.sqrt(lam) * c.chol, int(k), rng, method) for c, k in zip(comps, n) if k]
    x = np.concatenate(parts)
    return x[rng.permutation(len(x))]


def mixture_logpdf(
    x: np.ndarray, comps: list[Component], lam: float, circular: np.ndarray, dims: np.ndarray | None = None
) -> np.ndarray:
    """:math:`\\log \\sum_c \\pi_c \\mathcal N(x; \\mu_c, \\lambda\\Sigma_c)`, marginal on ``dims`` when given."""
    terms = []
    for c in comps:
        if dims is None:
            L, mean, circ = np.sqrt(lam) * c.chol, c.mean, circular
            xs = x
        else:
            cov = lam * (c.chol @ c.chol.T)[np.ix_(dims, dims)]
            L, mean, circ = np.linalg.cholesky(cov), c.mean[dims], circular[dims]
            xs = x[:, dims]
        terms.append(np.log(c.weight) + qmc.gaussian_logpdf(xs, mean, L, circ))
    a = np.stack(terms)
    top = np.max(a, axis=0)
    return top + np.log(np.sum(np.exp(a - top), axis=0))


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

r"""ICONDENSATION (Isard and Blake, ECCV 1998): importance sampling from detections.

ICONDENSATION draws each particle from a three-component mixture, the
dynamics with probability alpha, an importance function built from a
detector with probability beta, and an initialisation prior with the rest,
and corrects with the weight

.. math::
   w_k^{(i)} \propto w_{k-1}^{(i)}
       \frac{p(z_k \mid x^{(i)})\, p(x^{(i)} \mid x_{k-1}^{(i)})}{q(x^{(i)} \mid x_{k-1}^{(i)}, z_k)} .

This is exactly layer 1 of the hybrid filter (Fontmarty et al., ICIP 2008,
Table 1 and section 3.1, where the detector is the IK from head and hands),
whose kernels are in :mod:`.layer1`: same mixture, same stratified
allocation, same resampling rule and (re)initialisation logic, one
likelihood evaluation per particle and frame. Isard and Blake weight
importance-sampled particles with the predictive mixture over the whole
previous cloud; like Table 1 we use each particle's own (resampled) ancestor
instead. :class:`~ambicap.filters.hybrid.HybridFilter` adds layer 2 to it.
"""

from __future__ import annotations

from . import layer1
from .base import Estimate, FrameEvidence, ParticleFilter
from .resampling import ess, exp_and_normalise

__all__ = ["ICondensationFilter"]


class ICondensationFilter(ParticleFilter):
    """The hybrid filter's importance-sampling layer alone (:mod:`.layer1`).

    Parameters (besides those of :class:`~ambicap.filters.base.ParticleFilter`; the defaults are
    :class:`~ambicap.tracker.TrackerConfig`'s)
    ----------
    alpha, beta : shares of the dynamics and IK components (prior ``1 - alpha - beta``).
    reinit_drop : collapse threshold, nats below the running reference of the best log-likelihood.
    switch_margin : re-initialise when the best IK draw beats the best propagated particle by more
        than this many nats (``inf``: never).
    """

    evals_per_particle = 1
    name = "icondensation"

    def __init__(
        self,
        model,
        dynamics=None,
        n_particles: int = 400,
        seed=None,
        *,
        alpha: float = 0.5,
        beta: float = 0.4,
        reinit_drop: float = 4.0,
        switch_margin: float = 1.0,
        prior_mean=None,
        prior_var=None,
        resampling: str = "systematic",
        initial_state=None,
    ):
        if not (0 <= alpha and 0 <= beta and alpha + beta <= 1):
            raise ValueError("need 0 <= alpha, 0 <= beta, alpha + beta <= 1")
        self.alpha, self.beta = float(alpha), float(beta)
        self.reinit_drop = float(reinit_drop)
        self.switch_margin = float(switch_margin)
        super().__init__(model, dynamics, n_particles, seed, prior_mean, prior_var, resampling, initial_state)

    def _on_reset(self) -> None:
        self.reference: float | None = None

    def _layer1(self, evidence: FrameEvidence):
        """The frame's candidates ``(K, D)``, the previous cloud (:class:`.layer1.Ancestors`) and layer 1."""
        cand = evidence.candidate_array(self.model.n_dof)
        prev = layer1.ancestors(self._previous(), self.prior.mean, self.n_particles, self.rng, self.resampling)
        l1 = layer1.sample(
            self.rng,
            lambda x: self._loglik(evidence, x),
            prev,
            cand,
            self.dynamics,
            self.prior,
            self.alpha,
            self.beta,
            self.reference,
            self.reinit_drop,
            self.switch_margin,
        )
        return cand, prev, l1

    def _info(self, cand, l1: layer1.Layer1) -> dict:
        """The layer's diagnostics (the reference as it was before this frame)."""
        return {
            "proportions": l1.proportions,
            "n_candidates": cand.shape[0],
            "collapsed": l1.collapsed,
            "outbid": l1.outbid,
            "best_dynamics_log_likelihood": l1.best_dyn,
            "reference": self.reference,
            "layer1_ess": ess(exp_and_normalise(l1.lw)),
            "layer1_max_log_likelihood": float(l1.ll.max()),
        }

    def step(self, evidence: FrameEvidence) -> Estimate:
        self._begin()
        cand, prev, l1 = self._layer1(evidence)
        info = self._info(cand, l1)
        self.reference = layer1.update_reference(self.reference, l1, prev.has_past)
        return self._estimate(l1.x, l1.lw, l1.ll, reinitialised=l1.reinit, **info)

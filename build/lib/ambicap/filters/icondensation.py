r"""ICONDENSATION (Isard and Blake, ECCV 1998): importance sampling from detections.

ICONDENSATION draws each particle from a three-component mixture, the
dynamics with probability alpha, an importance function built from a
detector with probability beta, and an initialisation prior with the rest,
and corrects with the weight

.. math::
   w_k^{(i)} \propto w_{k-1}^{(i)}
       \frac{p(z_k \mid x^{(i)})\, p(x^{(i)} \mid x_{k-1}^{(i)})}{q(x^{(i)} \mid x_{k-1}^{(i)}, z_k)} .

This is exactly layer 1 of the hybrid filter (Fontmarty et al., ICIP 2008,
section 3.1, where the detector is the IK from head and hands), so
:class:`ICondensationFilter` is :class:`~ambicap.filters.hybrid.HybridFilter`
with ``layer2=False``: same mixture, same stratified allocation, same
resampling rule and (re)initialisation logic, one likelihood evaluation per
particle and frame. Isard and Blake weight importance-sampled particles with
the predictive mixture over the whole previous cloud; like Table 1 we use
each particle's own (resampled) ancestor instead (see :mod:`.hybrid`).
"""

from __future__ import annotations

import numpy as np

from .hybrid import HybridFilter

__all__ = ["ICondensationFilter"]


class ICondensationFilter(HybridFilter):
    """The hybrid filter's importance-sampling layer alone.

    Takes the layer-1 options of :class:`~ambicap.filters.hybrid.HybridFilter`
    only; the layer-2 ones (``lam``, ``n_layer2``, ...) are not options of
    this filter and raise ``TypeError``.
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
        resample_threshold: float = 0.5,
        reinit_drop: float = 25.0,
        reference_rate: float = 0.2,
        ik_var=None,
        fit_min_ess: float = 10.0,
        switch_margin: float = np.inf,
        prior_mean=None,
        prior_var=None,
        resampling: str = "systematic",
        initial_state=None,
    ):
        super().__init__(
            model,
            dynamics,
            n_particles,
            seed,
            alpha=alpha,
            beta=beta,
            resample_threshold=resample_threshold,
            reinit_drop=reinit_drop,
            reference_rate=reference_rate,
            ik_var=ik_var,
            fit_min_ess=fit_min_ess,
            switch_margin=switch_margin,
            prior_mean=prior_mean,
            prior_var=prior_var,
            resampling=resampling,
            initial_state=initial_state,
            layer2=False,
        )

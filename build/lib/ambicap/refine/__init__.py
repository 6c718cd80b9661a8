"""Local refinement of the filter's estimate by deterministic optimisation of a smooth cost.

After the stochastic layers, Sminchisescu and Triggs (CVPR 2001), where the
paper's covariance-scaled sampling comes from, and Gall et al. (IJCV 2010)
pair the estimate with a local optimisation. :class:`LocalRefiner` does that
with a robust non-linear least-squares fit of the state to the frame's
silhouettes and head/hand positions (:mod:`ambicap.refine.local`).
"""

from .local import LocalRefiner, RefineConfig

__all__ = ["LocalRefiner", "RefineConfig"]

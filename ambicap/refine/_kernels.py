"""Compiled kernel of the refinement's coverage residual (:mod:`ambicap.refine.local`).

For every state k and foreground sample j, the distance (px) from the sample
to the nearest of the S projected capsules (2D segment a->b with radius
interpolated from ra to rb), clamped at 0 inside a capsule.
"""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True, fastmath=True)
def coverage_kernel(samples, a, b, ra, rb, out):  # pragma: no cover - compiled
    """samples (Ns, 2); a, b (K, S, 2); ra, rb (K, S); out (K, Ns) distances, px."""
    n_states, n_seg = a.shape[0], a.shape[1]
    n_samples = samples.shape[0]
    for k in range(n_states):
        for j in range(n_samples):
            sx = samples[j, 0]
            sy = samples[j, 1]
            best = np.inf
            for s in range(n_seg):
                ax = a[k, s, 0]
                ay = a[k, s, 1]
                dx = b[k, s, 0] - ax
                dy = b[k, s, 1] - ay
                ll = dx * dx + dy * dy
                t = 0.0
                if ll > 1e-9:
                    t = ((sx - ax) * dx + (sy - ay) * dy) / ll
                    t = min(1.0, max(0.0, t))
                px = sx - (ax + t * dx)
                py = sy - (ay + t * dy)
                d = np.sqrt(px * px + py * py) - (ra[k, s] + t * (rb[k, s] - ra[k, s]))
                if d < best:
                    best = d
            out[k, j] = best if best > 0.0 else 0.0

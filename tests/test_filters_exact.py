r"""Exactness of the filters' weights on a linear-Gaussian state-space model.

The model is a 2-D random walk observed in Gaussian noise,

.. math::
   x_1 \sim \mathcal N(m_0, P_0), \qquad
   x_k = x_{k-1} + v_k,\ v_k \sim \mathcal N(0, Q), \qquad
   y_k = x_k + e_k,\ e_k \sim \mathcal N(0, R),

whose filtering distribution :math:`p(x_k \mid y_{1:k})` is Gaussian with the
Kalman filter's mean and covariance (the filters draw the first frame from the
prior itself, so the Kalman filter starts with an update, no prediction). A
filter whose weights are right estimates that mean and those variances without
bias, up to the :math:`O(1/N)` bias of self-normalised importance sampling; so
the test runs each filter with ``N_RUNS`` seeds on one fixed observation
sequence and requires the mean over runs of each frame's posterior mean and
variance to be within ``Z`` standard errors (the spread over runs divided by
:math:`\sqrt{\mathrm{runs}}`) of the Kalman values, per frame and DOF and
averaged over them. The variances also get the bias of a self-normalised
weighted variance, :math:`\mathrm E[\hat\sigma^2] \approx \sigma^2 (1 - 1/\mathrm{ESS})`
for importance sampling, as an allowance of ``SN_BIAS / ESS`` (relative,
twice the one-frame value since a particle filter carries it over frames).

Finding: the hybrid filter's default layer 2 (covariance-scaled move with
``lam = 3``) gives posterior variances a few per cent low (0.95 to 0.98 of
Kalman's at N = 500 to 1000 in this model), within that
allowance: its move weights :math:`\pi(x') / \pi(x_{parent})` are
unbiased but heavy-tailed (for a Gaussian target and a proposal wider
than it, their second moment is infinite), so its ESS is low (about 1/8 of
the pooled 2N) and the self-normalisation bias is large. The same mode
with ``lam = 1`` is tested too; its ESS is higher.

Filters and modes tested, through the generic interface (a state-space
"model" with ``n_dof`` and limits far away, a ``RandomWalk``, a likelihood
closure and IK-like candidates as :class:`FrameEvidence`):

* SIR (the bootstrap filter);
* ICONDENSATION with its dynamics / detector / prior mixture; the
  "detections" are two candidates a frame (one near the observation, one
  wrong), so every component of the mixture draws particles;
* the hybrid filter with its default layer 2 (covariance-scaled QMC move,
  pooled with layer 1) and in the Table 1 mode (global
  :math:`\mathcal N(\mu, \lambda\Sigma)` redraw with exact weights, layer 2
  alone, plain weighted covariance).

What is not claimed exact, hence not tested here: the annealed filter (an
annealing optimiser, not a posterior approximation); and frames where the re-initialisation rules fire
(``reinit_drop``, ``switch_margin``): there the IK/prior mixture is taken as
the prior of the frame by design. The first frame is given no candidates, so
its re-initialisation draws from the prior alone and is the exact Bayes
update; on later frames the collapse rule is switched off
(``reinit_drop=inf``, and ``switch_margin=inf``) so that
a rare unlucky frame cannot swap the target.
"""

from types import SimpleNamespace

import numpy as np
import pytest

from ambicap.filters import FrameEvidence, HybridFilter, ICondensationFilter, RandomWalk, SIRFilter

D = 2
T = 6
Q = np.array([0.10, 0.05])  # random-walk variances per frame
R = np.array([0.05, 0.08])  # observation noise variances
M0 = np.array([0.3, -0.2])  # prior mean of x_1
P0 = np.array([0.5, 0.3])  # prior variances of x_1
N = 500
N_RUNS = 24
Z = 4.5  # standard errors allowed per frame and DOF (12 of them per moment and filter)
Z_POOLED = 4.0  # standard errors allowed on the average over frames and DOFs
SN_BIAS = 2.0  # allowance on variances, times 1 / ESS (see the module docstring)

#: a stand-in for the body model: what the filters read of it
MODEL = SimpleNamespace(
    n_dof=D,
    is_circular=np.zeros(D, bool),
    is_translation=np.ones(D, bool),
    lower=np.full(D, -1e6),
    upper=np.full(D, 1e6),
    default_state=lambda: M0.copy(),
)


def simulate(seed=0):
    """States ``(T, D)``, observations ``(T, D)`` and candidates ``(T, 2, D)``, one fixed sequence."""
    rng = np.random.default_rng(seed)
    x = np.empty((T, D))
    x[0] = M0 + rng.normal(0, np.sqrt(P0))
    for k in range(1, T):
        x[k] = x[k - 1] + rng.normal(0, np.sqrt(Q))
    y = x + rng.normal(0, np.sqrt(R), (T, D))
    near = y + rng.normal(0, 0.1, (T, D))
    wrong = y + np.array([0.8, -0.6])
    return x, y, np.stack([near, wrong], axis=1)


def kalman(y):
    """Filtering means and variances ``(T, D)`` (diagonal model: per DOF scalar filters)."""
    means, variances = np.empty((T, D)), np.empty((T, D))
    m, P = M0.copy(), P0.copy()
    for k in range(T):
        if k > 0:
            P = P + Q
        gain = P / (P + R)
        m = m + gain * (y[k] - m)
        P = (1 - gain) * P
        means[k], variances[k] = m, P
    return means, variances


def evidences(y, cand):
    out = []
    for k in range(T):

        def log_likelihood(x, yk=y[k]):
            return -0.5 * np.sum((x - yk) ** 2 / R, axis=1)

        out.append(FrameEvidence(log_likelihood, None if k == 0 else cand[k]))
    return out


def dynamics():
    return RandomWalk(Q, MODEL.is_circular, MODEL.lower, MODEL.upper)


def hybrid(seed, **options):
    return HybridFilter(
        MODEL, dynamics(), N, seed, prior_mean=M0, prior_var=P0, reinit_drop=np.inf, switch_margin=np.inf, **options
    )


#: Table 1 as printed: global N(mu, lambda Sigma) redraw, exact weights, layer 2 alone, plain weighted covariance
TABLE1 = dict(layer2_proposal="global", pool_layers=False, fit_min_ess=0)

FILTERS = {
    "sir": lambda seed: SIRFilter(MODEL, dynamics(), N, seed, prior_mean=M0, prior_var=P0),
    "icondensation": lambda seed: ICondensationFilter(
        MODEL, dynamics(), N, seed, prior_mean=M0, prior_var=P0, reinit_drop=np.inf, switch_margin=np.inf
    ),
    "hybrid-table1": lambda seed: hybrid(seed, **TABLE1),
    "hybrid-move-lam1": lambda seed: hybrid(seed, lam=1.0),
    "hybrid-default": lambda seed: hybrid(seed),
}


def moments(make):
    """Per-run posterior means, variances ``(N_RUNS, T, D)`` and ESS ``(N_RUNS, T)``."""
    _, y, cand = simulate()
    means, variances = np.empty((N_RUNS, T, D)), np.empty((N_RUNS, T, D))
    ess = np.empty((N_RUNS, T))
    for r in range(N_RUNS):
        f = make(100 + r)
        for k, est in enumerate(f.run(evidences(y, cand))):
            assert not est.reinitialised or k == 0
            means[r, k], variances[r, k], ess[r, k] = est.mean, np.diag(est.cov), est.ess
    return means, variances, ess


_MOMENTS: dict = {}


def cached_moments(name):
    if name not in _MOMENTS:
        _MOMENTS[name] = moments(FILTERS[name])
    return _MOMENTS[name]


def test_kalman_reference_is_the_bayes_posterior():
    """The reference itself: frame 1 against the closed-form product of two Gaussians."""
    _, y, _ = simulate()
    m, v = kalman(y)
    post_var = 1 / (1 / P0 + 1 / R)
    np.testing.assert_allclose(v[0], post_var)
    np.testing.assert_allclose(m[0], post_var * (M0 / P0 + y[0] / R))


@pytest.mark.parametrize("name", list(FILTERS))
def test_posterior_means_match_the_kalman_filter(name):
    """Each frame and DOF within ``Z`` SE; the standardised error averaged over them within ``Z_POOLED`` SE."""
    _, y, _ = simulate()
    km, kv = kalman(y)
    means, _, _ = cached_moments(name)
    se = means.std(0, ddof=1) / np.sqrt(N_RUNS)
    err = np.abs(means.mean(0) - km)
    assert np.all(err <= Z * se), f"{name}: mean off by {np.max(err / se):.1f} SE"
    pooled = ((means - km) / np.sqrt(kv)).mean(axis=(1, 2))  # per run
    z = pooled.mean() / (pooled.std(ddof=1) / np.sqrt(N_RUNS))
    assert abs(z) <= Z_POOLED, f"{name}: mean error averaged over frames and DOFs {z:.1f} SE"


@pytest.mark.parametrize("name", list(FILTERS))
def test_posterior_variances_match_the_kalman_filter(name):
    """Each frame and DOF within ``Z`` SE, the ratio to Kalman averaged over them within ``Z_POOLED`` SE.

    Both get the self-normalisation allowance ``SN_BIAS / ESS`` (relative).
    """
    _, y, _ = simulate()
    _, kv = kalman(y)
    _, variances, ess = cached_moments(name)
    allowance = SN_BIAS * np.mean(1.0 / ess, axis=0)[:, None]  # (T, 1), relative
    se = variances.std(0, ddof=1) / np.sqrt(N_RUNS)
    err = np.abs(variances.mean(0) - kv)
    assert np.all(err <= Z * se + allowance * kv), f"{name}: variance off by {np.max(err / se):.1f} SE"
    ratio = (variances / kv).mean(axis=(1, 2))  # per run
    se_ratio = ratio.std(ddof=1) / np.sqrt(N_RUNS)
    assert abs(ratio.mean() - 1.0) <= Z_POOLED * se_ratio + allowance.mean(), (
        f"{name}: posterior variance {ratio.mean():.3f} of Kalman's ({(ratio.mean() - 1) / se_ratio:.1f} SE)"
    )

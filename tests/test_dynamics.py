"""Constant-velocity dynamics: the drift, its bookkeeping, and the filters' weights with it."""

from types import SimpleNamespace

import numpy as np
import pytest

from ambicap.filters import (
    AnnealedFilter,
    ConstantVelocity,
    FrameEvidence,
    HybridFilter,
    ICondensationFilter,
    RandomWalk,
    SIRFilter,
    make_dynamics,
)

D = 2
MODEL = SimpleNamespace(
    n_dof=D,
    is_circular=np.zeros(D, bool),
    is_translation=np.ones(D, bool),
    lower=np.full(D, -1e6),
    upper=np.full(D, 1e6),
    default_state=lambda: np.zeros(D),
)


def _cv(q, damping=1.0, circular=None):
    circ = np.zeros(len(q), bool) if circular is None else circular
    return ConstantVelocity(np.asarray(q, float), circ, np.full(len(q), -1e6), np.full(len(q), 1e6), 1.0, damping)


def test_velocity_is_the_damped_difference_of_the_last_two_means():
    dyn = _cv([0.01, 0.01], damping=0.5)
    assert np.array_equal(dyn.velocity, np.zeros(2))
    dyn.observe(np.array([1.0, 2.0]))
    assert np.array_equal(dyn.velocity, np.zeros(2))  # one mean: no velocity yet
    dyn.observe(np.array([1.2, 1.6]))
    np.testing.assert_allclose(dyn.velocity, [0.1, -0.2])
    np.testing.assert_allclose(dyn.predicted(np.zeros((3, 2))), np.tile([0.1, -0.2], (3, 1)))
    dyn.recentre(np.array([0.2, 0.0]))  # the tracker moved the last estimate
    np.testing.assert_allclose(dyn.velocity, [0.2, -0.2])
    dyn.observe(np.array([5.0, 5.0]), reinitialised=True)  # the state jumped: forget the velocity
    assert np.array_equal(dyn.velocity, np.zeros(2))
    dyn.observe(np.array([5.1, 5.0]))
    np.testing.assert_allclose(dyn.velocity, [0.05, 0.0])
    dyn.reset()
    assert np.array_equal(dyn.velocity, np.zeros(2))


def test_yaw_velocity_is_wrapped():
    dyn = _cv([0.01], circular=np.array([True]))
    dyn.observe(np.array([np.pi - 0.05]))
    dyn.observe(np.array([-np.pi + 0.05]))  # a turn of +0.1 rad through pi
    np.testing.assert_allclose(dyn.velocity, [0.1])


def test_densities_and_samples_use_the_drift():
    rng = np.random.default_rng(0)
    dyn = _cv([0.02, 0.05])
    dyn.observe(np.array([0.0, 0.0]))
    dyn.observe(np.array([0.3, -0.1]))
    prev = rng.normal(size=(5, 2))
    x = dyn.sample(np.repeat(prev[:1], 20000, 0), rng)
    np.testing.assert_allclose(x.mean(0), prev[0] + [0.3, -0.1], atol=0.01)
    rw = RandomWalk(dyn.variances, dyn.circular, dyn.lower, dyn.upper)
    np.testing.assert_allclose(dyn.logpdf(x[:7], prev[0]), rw.logpdf(x[:7], prev[0] + dyn.velocity))
    # the predictive mixture is the mean of the per-component densities
    q = rng.normal(size=(4, 2))
    explicit = np.log(np.mean([np.exp(dyn.logpdf(q, p)) for p in prev], axis=0))
    np.testing.assert_allclose(dyn.logpdf_mixture(q, prev), explicit, rtol=1e-10)
    # no drift on request (the annealed filter's diffusion between layers)
    a = dyn.sample(prev, np.random.default_rng(1), drift=False)
    b = rw.sample(prev, np.random.default_rng(1))
    np.testing.assert_allclose(a, b)


def test_make_dynamics():
    from ambicap.body import BodyModel

    model = BodyModel()
    assert type(make_dynamics("random_walk", model, 0.04)) is RandomWalk
    cv = make_dynamics("constant_velocity", model, 0.04)
    assert isinstance(cv, ConstantVelocity) and np.allclose(cv.cov_diag, RandomWalk.for_model(model, 0.04).cov_diag)
    with pytest.raises(ValueError, match="dynamics"):
        make_dynamics("brownian", model)
    with pytest.raises(ValueError, match="damping"):
        _cv([0.1], damping=1.5)


# ---------------------------------------------- the filters' weights with a drift: exact on a linear-Gaussian model
Q = np.array([0.10, 0.05])
R = np.array([0.05, 0.08])
M0 = np.array([0.3, -0.2])
P0 = np.array([0.5, 0.3])
V0 = np.array([0.4, -0.3])  # the drift, fixed
T, N, N_RUNS, Z = 6, 500, 16, 4.5


class _FixedDrift(ConstantVelocity):
    """The constant-velocity dynamics with its drift held at ``V0``: a model with a known Kalman posterior."""

    def observe(self, mean, reinitialised=False):
        self.velocity = V0.copy()

    def reset(self):
        self.velocity = V0.copy()


def _simulate(seed=0):
    rng = np.random.default_rng(seed)
    x = np.empty((T, D))
    x[0] = M0 + rng.normal(0, np.sqrt(P0))
    for k in range(1, T):
        x[k] = x[k - 1] + V0 + rng.normal(0, np.sqrt(Q))
    y = x + rng.normal(0, np.sqrt(R), (T, D))
    return y, np.stack([y + rng.normal(0, 0.1, (T, D)), y + np.array([0.8, -0.6])], axis=1)


def _kalman(y):
    means = np.empty((T, D))
    m, P = M0.copy(), P0.copy()
    for k in range(T):
        if k > 0:
            m, P = m + V0, P + Q
        gain = P / (P + R)
        m, P = m + gain * (y[k] - m), (1 - gain) * P
        means[k] = m
    return means


def _evidences(y, cand):
    return [
        FrameEvidence(lambda x, yk=y[k]: -0.5 * np.sum((x - yk) ** 2 / R, axis=1), None if k == 0 else cand[k])
        for k in range(T)
    ]


FIXED = {
    "sir": lambda dyn, seed: SIRFilter(MODEL, dyn, N, seed, prior_mean=M0, prior_var=P0),
    "icondensation": lambda dyn, seed: ICondensationFilter(
        MODEL, dyn, N, seed, prior_mean=M0, prior_var=P0, reinit_drop=np.inf
    ),
    "hybrid-default": lambda dyn, seed: HybridFilter(
        MODEL, dyn, N, seed, prior_mean=M0, prior_var=P0, reinit_drop=np.inf
    ),
    "hybrid-table1": lambda dyn, seed: HybridFilter(
        MODEL,
        dyn,
        N,
        seed,
        prior_mean=M0,
        prior_var=P0,
        reinit_drop=np.inf,
        layer2_proposal="global",
        layer2_weights="exact",
        pool_layers=False,
        fit_min_ess=0,
    ),
}


@pytest.mark.parametrize("name", list(FIXED))
def test_filters_with_a_drift_match_the_kalman_filter(name):
    """With the drift held fixed the model is linear-Gaussian: the posterior means are Kalman's (each within Z SE).

    This checks that every density the filter evaluates (layer-1 mixture, target, layer-2 predictive) carries
    the drift its samples were drawn with; the same filters with the drift left out of one density miss by far.
    """
    y, cand = _simulate()
    km = _kalman(y)
    means = np.empty((N_RUNS, T, D))
    for r in range(N_RUNS):
        dyn = _FixedDrift(Q, MODEL.is_circular, MODEL.lower, MODEL.upper)
        for k, est in enumerate(FIXED[name](dyn, 200 + r).run(_evidences(y, cand))):
            means[r, k] = est.mean
    se = means.std(0, ddof=1) / np.sqrt(N_RUNS)
    err = np.abs(means.mean(0) - km)
    assert np.all(err <= Z * se + 1e-3), f"{name}: mean off by {np.max(err / se):.1f} SE"


# ---------------------------------------------- a target moving at constant velocity: the drift removes the lag
def _ramp(frames=40, seed=1):
    rng = np.random.default_rng(seed)
    truth = np.array([0.0, 1.0]) + np.outer(np.arange(frames), [0.05, -0.03])
    return truth, truth + rng.normal(0.0, 0.03, truth.shape)


MOVING = {
    "sir": lambda dyn: SIRFilter(MODEL, dyn, 300, 0, prior_mean=np.array([0.0, 1.0]), prior_var=np.full(D, 0.01)),
    "icondensation": lambda dyn: ICondensationFilter(
        MODEL, dyn, 300, 0, prior_mean=np.array([0.0, 1.0]), prior_var=np.full(D, 0.01), beta=0.0
    ),
    "hybrid": lambda dyn: HybridFilter(
        MODEL, dyn, 300, 0, prior_mean=np.array([0.0, 1.0]), prior_var=np.full(D, 0.01), beta=0.0
    ),
    "annealed": lambda dyn: AnnealedFilter(
        MODEL, dyn, 300, 0, prior_mean=np.array([0.0, 1.0]), prior_var=np.full(D, 0.01), n_layers=3
    ),
}


@pytest.mark.parametrize("name", list(MOVING))
def test_constant_velocity_follows_a_moving_target_without_lag(name):
    truth, y = _ramp()
    q = np.full(D, 0.0004)  # 2 cm a frame of random motion against 5.8 cm a frame of steady motion
    errors = {}
    for kind, dyn in (("rw", RandomWalk(q, MODEL.is_circular, MODEL.lower, MODEL.upper)), ("cv", _cv(q, 0.8))):
        f = MOVING[name](dyn)
        ev = [FrameEvidence(lambda x, yk=yk: -0.5 * np.sum((x - yk) ** 2, axis=1) / 0.03**2) for yk in y]
        est = np.array([e.mean for e in f.run(ev)])
        errors[kind] = np.mean(np.linalg.norm(est[10:] - truth[10:], axis=1))
    assert errors["cv"] < 0.7 * errors["rw"], errors

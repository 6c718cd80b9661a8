"""Filters: resampling kernels, QMC Gaussian draws, dynamics, and the four trackers.

The trackers run on a stand-in likelihood built from the body model alone: a
keypoint likelihood ``log p = -sum_k |FK(x)_k - J_k|^2 / (2 s^2)``, ``s = 5 cm``,
around noisy true keypoints (1 cm), and IK-like candidates made from the true
state with noise (plus a wrong, arms-swapped candidate; legs at the default
pose, since head and hands say nothing about them).
"""

import json

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from ambicap.body import BodyModel
from ambicap.eval import mpjpe as keypoint_mpjpe
from ambicap.filters import (
    FILTER_SPECS,
    FILTERS,
    AnnealedFilter,
    FrameEvidence,
    HybridFilter,
    ICondensationFilter,
    RandomWalk,
    SIRFilter,
    filter_spec,
    make_filter,
    particles_for_budget,
    qmc,
    resampling,
    survival_exponent,
    weighted_mean,
)
from ambicap.filters.dynamics import GaussianPrior, pairwise_sqdist
from ambicap.tracker.tracker import FILTER_NAMES as TRACKER_FILTERS
from ambicap.tracker.tracker import TrackerConfig

UPPER = BodyModel(kind="upper")
FULL = BodyModel(kind="full")
FPS = 25.0
S = 0.05  # stand-in likelihood scale, m


# ---------------------------------------------------------------- stand-ins
def sequence(model, T=30):
    """A smooth walk-and-turn with swinging arms (and legs), ``(T, D)``."""
    t = np.arange(T) / FPS
    X = np.repeat(model.default_state()[None], T, 0)
    ix = model.dof_index
    X[:, 0] = 0.5 + 0.5 * t
    X[:, 1] = 0.2 * np.sin(2 * np.pi * 0.5 * t)
    X[:, 3] = 0.3 + 0.4 * t
    X[:, 4] = 0.1 * np.sin(2 * np.pi * 0.6 * t)
    w = 2 * np.pi * 0.8 * t
    X[:, ix["l_shoulder_flex"]] = 0.6 * np.sin(w)
    X[:, ix["r_shoulder_flex"]] = -0.6 * np.sin(w)
    X[:, ix["l_shoulder_abd"]] = 0.3 + 0.2 * np.sin(w / 2)
    X[:, ix["r_shoulder_abd"]] = 0.3 + 0.2 * np.cos(w / 2)
    X[:, ix["l_elbow"]] = 0.6 + 0.4 * np.sin(w)
    X[:, ix["r_elbow"]] = 0.6 - 0.4 * np.sin(w)
    if model.kind == "full":
        X[:, ix["l_hip_flex"]] = 0.4 * np.sin(w)
        X[:, ix["r_hip_flex"]] = -0.4 * np.sin(w)
        X[:, ix["l_knee"]] = 0.4 + 0.3 * np.sin(w)
        X[:, ix["r_knee"]] = 0.4 - 0.3 * np.sin(w)
    return model.clip(X)


def keypoint_loglik(model, joints_obs, s=S):
    valid = np.all(np.isfinite(joints_obs), axis=1)
    jt = joints_obs[valid]

    def log_likelihood(x):
        return -np.sum((model.joints(x)[:, valid] - jt) ** 2, axis=(1, 2)) / (2 * s * s)

    return log_likelihood


def ik_candidates(model, x_true, rng):
    good = x_true.copy()
    good[:3] += rng.normal(0, 0.03, 3)
    good[3:6] += rng.normal(0, 0.05, 3)
    good[6:14] += rng.normal(0, 0.1, 8)
    if model.kind == "full":
        good[14:] = model.default_state()[14:]
    swapped = good.copy()
    swapped[6:10], swapped[10:14] = good[10:14].copy(), good[6:10].copy()
    return model.clip(np.stack([good, swapped]))


def evidences(model, X, seed=0, with_candidates=True, blank=()):
    rng = np.random.default_rng(seed)
    J = model.joints(X)
    out = []
    for k in range(len(X)):
        if k in blank:  # blank cameras: flat likelihood, nothing detected
            out.append(FrameEvidence(lambda x: np.zeros(len(x)), None))
            continue
        obs = J[k] + rng.normal(0, 0.01, J[k].shape)
        cands = ik_candidates(model, X[k], rng) if with_candidates else None
        out.append(FrameEvidence(keypoint_loglik(model, obs), cands))
    return out


def mpjpe(model, x, x_true):
    """Mean per-joint position error (m) between the keypoints of two states (:func:`ambicap.eval.mpjpe`)."""
    a, b = model.joints(np.stack([x, x_true]))
    return keypoint_mpjpe(a, b, model.kind)


def errors(model, estimates, X):
    return np.array([mpjpe(model, e.mean, X[k]) for k, e in enumerate(estimates)])


def dynamics(model):
    return RandomWalk.for_model(model, scale=1 / FPS)


WRONG_START = dict(position=(1.5, 0.6, None), yaw=1.3)  # ~1.1 m away, turned 1 rad
#: Collapse and switch thresholds for the stand-in likelihood (the filters' defaults are the tracker's,
#: for its silhouette likelihood, whose scale differs): 25 nats, and no switch to the cues.
STANDIN = dict(reinit_drop=25.0, switch_margin=np.inf)


# --------------------------------------------------------------- resampling
@pytest.mark.parametrize("scheme", ["systematic", "stratified", "multinomial"])
def test_resampling_counts_are_unbiased(scheme):
    W = np.array([0.02, 0.1, 0.3, 0.05, 0.13, 0.4])
    M, reps = 12, 3000
    rng = np.random.default_rng(0)
    counts = np.array([resampling.counts(resampling.resample(W, M, rng, scheme), len(W)) for _ in range(reps)])
    assert counts.sum(axis=1).tolist() == [M] * reps
    se = np.sqrt(M * W * (1 - W) / reps)  # multinomial standard error bounds all three
    np.testing.assert_array_less(np.abs(counts.mean(0) - M * W), 4 * se + 1e-9)


def test_systematic_has_low_variance():
    W = np.random.default_rng(1).dirichlet(np.ones(50))
    rng = np.random.default_rng(2)
    var = {}
    for scheme in ("systematic", "multinomial"):
        c = np.array([resampling.counts(resampling.resample(W, 50, rng, scheme), 50) for _ in range(1000)])
        var[scheme] = c.var(0).sum()
        if scheme == "systematic":  # each count is floor(M W) or one more
            assert np.all(c >= np.floor(50 * W) - 1e-9) and np.all(c <= np.ceil(50 * W) + 1e-9)
    assert var["systematic"] < 0.25 * var["multinomial"]


def test_ess_and_log_normalisation():
    assert resampling.ess(np.full(400, 1 / 400)) == pytest.approx(400)
    assert resampling.ess(np.eye(10)[3]) == pytest.approx(1)
    lw = np.array([-1e4, -1e4 - np.log(3), -np.inf])
    W = resampling.exp_and_normalise(lw)
    np.testing.assert_allclose(W, [0.75, 0.25, 0.0])
    assert resampling.log_sum_exp(lw) == pytest.approx(-1e4 + np.log(4 / 3))
    with pytest.raises(ValueError):
        resampling.normalise_log(np.full(3, -np.inf))


# ---------------------------------------------------------------------- QMC
def _spd(D, seed):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(D, D))
    return A @ A.T / D + 0.1 * np.eye(D)


def test_qmc_moments_match_and_beat_mc():
    D, M, lam = 22, 512, 3.0
    mu = np.linspace(-1, 1, D)
    C = lam * _spd(D, 0)
    L = np.linalg.cholesky(C)
    err = {"sobol": [], "mc": []}
    for seed in range(20):
        for method in err:
            x = qmc.sample_gaussian(mu, L, M, np.random.default_rng(seed), method)
            e_mu = np.linalg.norm(x.mean(0) - mu) / np.sqrt(np.trace(C))
            e_c = np.linalg.norm(np.cov(x.T) - C) / np.linalg.norm(C)
            err[method].append((e_mu, e_c))
    sob, mc = np.mean(err["sobol"], 0), np.mean(err["mc"], 0)
    assert sob[0] < 0.01 and sob[1] < 0.08  # the mean is matched far below the MC rate 1/sqrt(M) = 0.044
    assert sob[0] < 0.3 * mc[0]
    assert sob[1] < mc[1]


def test_qmc_reproducible_and_seeded():
    L = np.linalg.cholesky(_spd(14, 1))
    a = qmc.sample_gaussian(np.zeros(14), L, 400, 7)
    b = qmc.sample_gaussian(np.zeros(14), L, 400, 7)
    c = qmc.sample_gaussian(np.zeros(14), L, 400, 8)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert a.shape == (400, 14) and np.all(np.isfinite(a))


def test_gaussian_logpdf_and_regularised_cholesky():
    C = _spd(6, 2)
    mu = np.arange(6.0)
    x = np.random.default_rng(3).normal(size=(50, 6)) + mu
    L, _ = qmc.regularised_cholesky(C)
    np.testing.assert_allclose(qmc.gaussian_logpdf(x, mu, L), multivariate_normal(mu, C).logpdf(x), rtol=1e-10)
    # a collapsed cloud (rank 1) becomes positive definite with the floor
    v = np.ones(22)
    floor = qmc.variance_floor(FULL.is_translation)
    L, C_reg = qmc.regularised_cholesky(np.outer(v, v), floor)
    np.testing.assert_allclose(L @ L.T, C_reg, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(C_reg) >= floor.min() * 0.999)


# ----------------------------------------------------------------- dynamics
def test_random_walk_density_matches_scipy_and_wraps_yaw():
    dyn = RandomWalk.for_model(UPPER)  # Table 2 variances
    assert np.allclose(dyn.cov_diag[:3], 0.07) and np.allclose(dyn.cov_diag[3:], 0.1)
    rng = np.random.default_rng(0)
    prev = UPPER.default_state()
    x = prev + rng.normal(0, 0.2, (30, 14))
    ref = multivariate_normal(prev, np.diag(dyn.cov_diag)).logpdf(x)
    np.testing.assert_allclose(dyn.logpdf(x, prev), ref, rtol=1e-10)
    # yaw: pi - 0.05 against -pi + 0.05 is a 0.1 rad step, not 2 pi - 0.1
    a, b = prev.copy(), prev.copy()
    a[3], b[3] = np.pi - 0.05, -np.pi + 0.05
    c = prev.copy()
    c[3] = 0.1
    assert dyn.logpdf(a[None], b)[0] == pytest.approx(dyn.logpdf(c[None], prev)[0])
    s = dyn.sample(np.repeat(a[None], 2000, 0), rng)
    assert np.all(np.abs(s[:, 3]) <= np.pi) and np.all(UPPER.within_limits(s))


def test_scaled_dynamics_and_prior():
    dyn = RandomWalk.for_model(FULL, scale=0.04)
    np.testing.assert_allclose(dyn.cov_diag, 0.04 * np.where(FULL.is_translation, 0.07, 0.1))
    prior = GaussianPrior.around(FULL.default_state(), dyn)
    x = prior.sample(20000, np.random.default_rng(1))
    # away from the limits the prior samples have the prior's moments
    free = (~FULL.is_circular) & (FULL.default_state() - FULL.lower > 0.6) & (FULL.upper - FULL.default_state() > 0.6)
    np.testing.assert_allclose(x[:, free].var(0), dyn.cov_diag[free], rtol=0.05)
    ref = multivariate_normal(prior.mean, np.diag(prior.var)).logpdf(x[:10])
    np.testing.assert_allclose(prior.logpdf(x[:10]), ref, rtol=1e-10)


def test_predictive_mixture_matches_brute_force():
    dyn = RandomWalk.for_model(FULL, scale=0.04)
    rng = np.random.default_rng(4)
    prev = FULL.default_state() + rng.normal(0, 0.1, (40, 22))
    prev[:5, 3] = np.pi - 0.01  # yaw near the wrap
    x = FULL.default_state() + rng.normal(0, 0.1, (25, 22))
    x[:5, 3] = -np.pi + 0.02
    lw = rng.normal(size=40)
    W = np.exp(lw - np.logaddexp.reduce(lw))
    brute = np.log([np.sum(W * np.exp(dyn.logpdf(np.repeat(xi[None], 40, 0), prev))) for xi in x])
    np.testing.assert_allclose(dyn.logpdf_mixture(x, prev, lw), brute, rtol=1e-9)
    d2 = pairwise_sqdist(x, prev, dyn.cov_diag, dyn.circular)
    assert d2.shape == (25, 40) and np.all(d2 >= 0)


def test_circular_mean_of_yaw():
    x = np.zeros((2, 14))
    x[:, 3] = [np.pi - 0.1, -np.pi + 0.1]
    mu = weighted_mean(x, np.array([0.5, 0.5]), UPPER.is_circular)
    assert abs(abs(mu[3]) - np.pi) < 1e-9


# ------------------------------------------------------------------ filters
@pytest.mark.parametrize("model", [UPPER, FULL], ids=["upper", "full"])
def test_hybrid_tracks_from_a_wrong_start_with_candidates(model):
    X = sequence(model)
    ev = evidences(model, X, seed=0)
    start = model.default_state(**WRONG_START)
    assert mpjpe(model, start, X[0]) > 0.5
    f = HybridFilter(model, dynamics(model), 400, seed=1, initial_state=start, **STANDIN)
    est = f.run(ev)
    err = errors(model, est, X)
    # measured over seeds 0-3: under 100 mm by frame 0 or 1; mean 41-47 mm (upper), 57-64 mm (full)
    assert np.argmax(err < 0.1) <= 2
    assert np.mean(err[3:]) < 0.085
    assert np.median(err[3:]) < 0.085
    assert all(e.n_likelihood_evals >= 800 for e in est)
    e = est[-1]
    # both layers pooled: 2N weighted particles
    assert e.particles.shape == (800, model.n_dof) and np.isclose(np.exp(e.log_weights).sum(), 1)
    assert 1 <= e.ess <= 800 and np.all(np.linalg.eigvalsh(e.cov) > -1e-12)


@pytest.mark.parametrize("model", [UPPER, FULL], ids=["upper", "full"])
def test_hybrid_without_candidates_stays_on_track(model):
    X = sequence(model)
    ev = evidences(model, X, seed=2, with_candidates=False)
    f = HybridFilter(model, dynamics(model), 400, seed=3, initial_state=X[0], **STANDIN)
    err = errors(model, f.run(ev), X)
    # measured: mean 45-62 mm, max 62-100 mm over four seeds
    assert np.mean(err) < 0.08
    assert np.max(err) < 0.15


def test_hybrid_is_reproducible():
    X = sequence(UPPER, 8)
    ev = evidences(UPPER, X, seed=0)
    a = HybridFilter(UPPER, dynamics(UPPER), 200, seed=5, **STANDIN).run(ev)
    b = HybridFilter(UPPER, dynamics(UPPER), 200, seed=5, **STANDIN).run(ev)
    c = HybridFilter(UPPER, dynamics(UPPER), 200, seed=6, **STANDIN).run(ev)
    for ea, eb in zip(a, b):
        np.testing.assert_array_equal(ea.particles, eb.particles)
        np.testing.assert_array_equal(ea.mean, eb.mean)
    assert not np.allclose(a[-1].mean, c[-1].mean)
    f = HybridFilter(UPPER, dynamics(UPPER), 200, seed=5, **STANDIN)
    f.run(ev[:3])
    f.reset(seed=5)
    np.testing.assert_array_equal(f.run(ev)[-1].mean, a[-1].mean)


def test_hybrid_initialises_itself_from_candidates():
    X = sequence(UPPER, 6)
    f = HybridFilter(UPPER, dynamics(UPPER), 400, seed=0, **STANDIN)  # no initial state
    est = f.run(evidences(UPPER, X, seed=1))
    assert est[0].reinitialised and est[0].info["proportions"][0] == 0.0
    assert not est[-1].reinitialised
    assert mpjpe(UPPER, est[0].mean, X[0]) < 0.1


@pytest.mark.parametrize(
    "cls,n,kw",
    [
        (AnnealedFilter, 80, dict(n_layers=5)),
        (AnnealedFilter, 80, dict(n_layers=5, diffusion="particles")),
        (SIRFilter, 400, {}),
        (ICondensationFilter, 400, STANDIN),
    ],
    ids=["apf", "apf-particles", "sir", "icondensation"],
)
def test_other_filters_run_on_the_same_sequence(cls, n, kw):
    X = sequence(FULL, 12)
    ev = evidences(FULL, X, seed=0)
    f = cls(FULL, dynamics(FULL), n, seed=0, initial_state=X[0], **kw)
    est = f.run(ev)
    for e in est:
        assert np.all(np.isfinite(e.mean)) and np.all(np.isfinite(e.cov))
        assert e.n_likelihood_evals == f.evals_per_particle * n
        assert FULL.within_limits(e.particles).all()
    assert np.mean(errors(FULL, est, X)) < 0.2


def test_apf_exponents_give_the_target_survival():
    X = sequence(UPPER, 5)
    f = AnnealedFilter(UPPER, dynamics(UPPER), 200, seed=0, n_layers=6, initial_state=X[0])
    for e in f.run(evidences(UPPER, X, seed=0)):
        np.testing.assert_allclose(e.info["survival"], 0.5, atol=0.005)
        W = np.exp(e.log_weights)
        assert resampling.ess(W) / 200 == pytest.approx(0.5, abs=0.005)
        assert np.all(e.info["betas"] > 0)
    # flat likelihood: everybody survives at the largest exponent
    beta, surv = survival_exponent(np.zeros(50), 0.5, beta_max=1e3)
    assert beta == 1e3 and surv == pytest.approx(1.0)


def _recovery(model, cls, n, seed, **kw):
    """Frames after the evidence returns until MPJPE < 100 mm (blank frames 10-19)."""
    X = sequence(model, 32)
    ev = evidences(model, X, seed=seed, blank=range(10, 20))
    f = cls(model, dynamics(model), n, seed=seed, initial_state=X[0], **kw)
    est = f.run(ev)
    err = errors(model, est, X)
    return int(np.argmax(err[20:] < 0.1)) if np.any(err[20:] < 0.1) else 99, err, est


def test_hybrid_recovers_after_blank_frames():
    frames_h, err, est = _recovery(UPPER, HybridFilter, 400, seed=0, **STANDIN)
    assert err[19] > 0.2  # the track really was lost during the blank frames
    assert frames_h <= 2  # measured: 0 or 1 frame
    assert est[20].reinitialised
    assert np.mean(err[22:]) < 0.1
    # the APF at the same budget (5 layers x 160 = 800 evaluations) has no IK to fall back on
    frames_a, _, _ = _recovery(UPPER, AnnealedFilter, 160, seed=0, n_layers=5)
    assert frames_a >= frames_h


def test_collapse_detection_reinitialises():
    X = sequence(UPPER, 12)
    Y = X.copy()
    Y[6:, 0] += 1.0  # the subject "teleports" 1 m: the predicted cloud no longer explains the data
    Y[6:, 3] += 0.8
    ev = evidences(UPPER, Y, seed=1)
    f = HybridFilter(UPPER, dynamics(UPPER), 400, seed=2, initial_state=X[0], **STANDIN)
    est = f.run(ev)
    assert not any(e.reinitialised for e in est[1:6])
    assert est[6].reinitialised and est[6].info["collapsed"] and est[6].info["proportions"][0] == 0.0
    assert est[6].n_likelihood_evals > 800  # the dynamics share was redrawn
    assert mpjpe(UPPER, est[7].mean, Y[7]) < 0.1


def test_budget_helper():
    assert particles_for_budget(800, "hybrid") == 400
    assert particles_for_budget(800, "annealed", n_layers=5) == 160
    assert particles_for_budget(800, "apf", n_layers=10) == 80
    assert particles_for_budget(800, "sir") == 800 and particles_for_budget(800, "icondensation") == 800
    for kind in ("hybrid", "annealed", "sir", "icondensation"):
        f = make_filter(kind, UPPER, evals_per_frame=800, seed=0)
        assert f.n_particles * f.evals_per_particle == 800
    with pytest.raises(ValueError):
        particles_for_budget(800, "kalman")


def test_one_registry_names_every_filter():
    assert {spec.name for spec in FILTER_SPECS} == {"hybrid", "annealed", "sir", "icondensation"}
    for cli, name in (("hybrid", "hybrid"), ("apf", "annealed"), ("sir", "sir"), ("icond", "icondensation")):
        assert filter_spec(cli).name == name and TRACKER_FILTERS[cli] == name
        assert isinstance(make_filter(cli, UPPER, n_particles=10), filter_spec(cli).cls)
    assert FILTERS["condensation"] is SIRFilter


def test_a_filter_takes_only_its_own_options():
    with pytest.raises(TypeError, match="'icondensation' has no option 'lam'"):
        make_filter("icond", UPPER, n_particles=10, lam=1.0)
    with pytest.raises(TypeError, match="'sir' has no option 'n_layers'"):
        make_filter("sir", UPPER, evals_per_frame=800, n_layers=3)
    with pytest.raises(TypeError):
        ICondensationFilter(UPPER, n_particles=10, n_layer2=5)
    f = make_filter("hybrid", UPPER, n_particles=10, lam=1.0, n_layer2=4)
    assert (f.lam, f.n_layer2) == (1.0, 4)


def test_tracker_config_carries_filter_options():
    cfg = TrackerConfig(filter="hybrid", filter_options={"lam": 1.0, "n_layer2": 200})
    opts = cfg.resolved_filter_options()
    assert opts["lam"] == 1.0 and opts["n_layer2"] == 200 and opts["alpha"] == cfg.alpha
    assert json.loads(json.dumps(cfg.as_dict()))["filter_options"] == {"lam": 1.0, "n_layer2": 200}
    assert "lam" not in TrackerConfig(filter="icond").resolved_filter_options()
    assert TrackerConfig(filter="apf", apf_layers=3).resolved_filter_options() == {"n_layers": 3}
    for bad in (
        dict(filter="icond", filter_options={"lam": 1.0}),
        dict(filter="hybrid", filter_options={"seed": 1}),
        dict(filter="hybrid", filter_options={"lam": np.ones(3)}),
        dict(filter="kalman"),
    ):
        with pytest.raises(ValueError, match="TrackerConfig"):
            TrackerConfig(**bad)


def test_filter_defaults_are_the_tracker_defaults():
    """A filter built without options behaves as the tracker's default configuration builds it."""
    cfg = TrackerConfig()
    for name in ("hybrid", "icond"):
        f = make_filter(name, UPPER, n_particles=10)
        assert (f.alpha, f.beta, f.reinit_drop, f.switch_margin) == (
            cfg.alpha,
            cfg.beta,
            cfg.reinit_drop,
            cfg.switch_margin,
        )
    assert make_filter("hybrid", UPPER, n_particles=10).lam == cfg.lam
    assert make_filter("apf", UPPER, n_particles=10).n_layers == cfg.apf_layers


@pytest.mark.parametrize(
    "kw,n_out",
    [
        (dict(layer2_proposal="global", pool_layers=False, fit_min_ess=0.0), 200),  # Table 1
        (dict(layer2_proposal="global"), 400),
        (dict(lam=1.0), 400),  # default: local move, SMC-sampler weights
        (dict(lam=1.0, n_layer2=100), 300),
    ],
)
def test_hybrid_layer2_options(kw, n_out):
    X = sequence(UPPER, 12)
    ev = evidences(UPPER, X, seed=4)
    f = HybridFilter(UPPER, dynamics(UPPER), 200, seed=2, initial_state=X[0], **STANDIN, **kw)
    est = f.run(ev)
    n2 = kw.get("n_layer2", 200)
    assert all(e.n_likelihood_evals >= 200 + n2 for e in est)
    assert est[-1].particles.shape == (n_out, UPPER.n_dof)
    assert all(np.all(np.isfinite(e.mean)) and np.isclose(np.exp(e.log_weights).sum(), 1) for e in est)
    assert np.mean(errors(UPPER, est, X)) < 0.15


def test_hybrid_layer2_option_checks():
    with pytest.raises(ValueError, match="n_layer2"):
        HybridFilter(UPPER, dynamics(UPPER), 50, n_layer2=0)  # no layer 2 is ICONDENSATION
    with pytest.raises(TypeError, match="layer2_ik"):
        HybridFilter(UPPER, dynamics(UPPER), 50, layer2_ik=True)  # removed: no better at equal time
    with pytest.raises(ValueError, match="layer2_proposal"):
        HybridFilter(UPPER, dynamics(UPPER), 50, layer2_proposal="mixture")  # removed: no better at equal time
    with pytest.raises(TypeError, match="layer2_weights"):
        HybridFilter(UPPER, dynamics(UPPER), 50, layer2_weights="exact")  # the proposal decides the weights

"""The fast random-intercept fits against statsmodels, and known-answer checks of the bootstraps."""

import warnings

import numpy as np
import pytest

from pipeline.workflow import random_intercept as ri


def _simulate(rng, *, n_animals, per_animal, slope, animal_sd, residual_sd, intercept=1.0):
    groups = np.repeat(np.arange(n_animals), per_animal)
    x = rng.normal(0.0, 1.0, groups.size) + rng.normal(0.0, 1.0, n_animals)[groups]
    u = rng.normal(0.0, animal_sd, n_animals)[groups]
    y = intercept + slope * x + u + rng.normal(0.0, residual_sd, groups.size)
    return x, y, groups


@pytest.mark.parametrize("reml", [True, False])
def test_fit_matches_statsmodels_mixedlm(reml):
    import statsmodels.api as sm

    rng = np.random.default_rng(1)
    x, y, groups = _simulate(
        rng, n_animals=12, per_animal=5, slope=1.5, animal_sd=2.0, residual_sd=0.7
    )
    sums, _ = ri.group_sums(x, y, groups)
    fast = ri.fit_random_intercept(sums.take(np.arange(12)[None, :]), reml=reml)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = sm.MixedLM(y, sm.add_constant(x), groups=groups).fit(reml=reml)
    assert fast.slope[0] == pytest.approx(ref.fe_params[1], rel=1e-4)
    assert fast.intercept[0] == pytest.approx(ref.fe_params[0], rel=1e-4)
    assert fast.group_var[0] == pytest.approx(np.asarray(ref.cov_re)[0, 0], rel=5e-3)
    assert fast.residual_var[0] == pytest.approx(ref.scale, rel=5e-3)
    assert fast.loglik[0] == pytest.approx(ref.llf, abs=1e-4)


def test_zero_between_animal_variance_is_found_on_its_boundary():
    rng = np.random.default_rng(2)
    x = rng.normal(size=60)
    groups = np.repeat(np.arange(12), 5)
    # y's between-animal means scatter less than independent noise would make them
    y = 2.0 * x + rng.normal(0.0, 1.0, 60)
    y -= np.bincount(groups, y - 2.0 * x)[groups] / 5  # remove every animal's mean residual
    sums, _ = ri.group_sums(x, y, groups)
    fit = ri.fit_random_intercept(sums.take(np.arange(12)[None, :]))
    assert fit.group_var_on_boundary[0]
    assert fit.group_var[0] == 0.0


def test_mixed_slope_and_animal_variance_are_recovered():
    # known truth: slope 1.5, σu = 2, σe = 0.5; 40 animals × 6 observations
    rng = np.random.default_rng(3)
    slopes, animal_sds = [], []
    for _ in range(50):
        x, y, groups = _simulate(
            rng, n_animals=40, per_animal=6, slope=1.5, animal_sd=2.0, residual_sd=0.5
        )
        sums, _ = ri.group_sums(x, y, groups)
        fit = ri.fit_random_intercept(sums.take(np.arange(40)[None, :]), reml=True)
        slopes.append(fit.slope[0])
        animal_sds.append(np.sqrt(fit.group_var[0]))
    # the within-animal information gives the slope's s.e. ≈ σe / sqrt(Σ (x − x̄_animal)²) ≈ 0.5/sqrt(200)
    assert np.mean(slopes) == pytest.approx(1.5, abs=3 * 0.035 / np.sqrt(50))
    assert np.std(slopes) == pytest.approx(0.5 / np.sqrt(200), rel=0.3)
    assert np.mean(animal_sds) == pytest.approx(2.0, rel=0.1)


def test_likelihood_ratio_test_holds_its_size_under_the_null_and_rejects_a_real_slope():
    # 400 null data sets (slope 0): the χ²(1) LRT rejects about 5 %
    from scipy import stats

    rng = np.random.default_rng(4)
    p_null, p_alt = [], []
    for slope, out in ((0.0, p_null), (0.3, p_alt)):
        for _ in range(400):
            x, y, groups = _simulate(
                rng, n_animals=20, per_animal=5, slope=slope, animal_sd=1.0, residual_sd=1.0
            )
            sums, _ = ri.group_sums(x, y, groups)
            lr = ri.likelihood_ratio(sums.take(np.arange(20)[None, :]))[0]
            out.append(stats.chi2.sf(lr, 1))
    size = np.mean(np.asarray(p_null) < 0.05)
    assert 0.025 <= size <= 0.08  # binomial 400 × 0.05: s.d. 0.011
    assert np.mean(np.asarray(p_alt) < 0.05) > 0.8


def test_parametric_bootstrap_p_is_uniform_under_the_null():
    rng = np.random.default_rng(5)
    p_values = []
    for _ in range(150):
        x, y, groups = _simulate(
            rng, n_animals=5, per_animal=3, slope=0.0, animal_sd=1.0, residual_sd=1.0
        )
        sums, _ = ri.group_sums(x, y, groups)
        observed = sums.take(np.arange(5)[None, :])
        lr = ri.likelihood_ratio(observed)[0]
        simulated = ri.simulate_null(observed, x, groups, n_draws=199, rng=rng)
        reached = np.sum(ri.likelihood_ratio(simulated) >= lr - 1e-9)
        p_values.append((1 + reached) / 200)
    p_values = np.asarray(p_values)
    assert 0.01 <= np.mean(p_values < 0.05) <= 0.11  # 150 × 0.05: s.d. 0.018
    assert np.mean(p_values) == pytest.approx(0.5, abs=0.08)


def _coverage(statistic, truth, *, n_animals, per_animal, rng, replicates=200, resamples=499):
    hits = 0
    for _ in range(replicates):
        x, y, groups = _simulate(
            rng, n_animals=n_animals, per_animal=per_animal, slope=1.0, animal_sd=1.0,
            residual_sd=1.0,
        )  # fmt: skip
        sums, _ = ri.group_sums(x, y, groups)
        index = ri.cluster_resample(n_animals, n_resamples=resamples, rng=rng)
        low, high, _ = ri.percentile_interval(statistic(sums.take(index)))
        hits += low <= truth <= high
    return hits / replicates


def test_cluster_bootstrap_interval_of_the_ols_slope_covers_the_truth():
    # x = animal effect + within effect (variances 1 and 1), y = x + u + e: the pooled
    # OLS slope's target is exactly 1 because u and e are independent of x
    rng = np.random.default_rng(6)
    coverage = _coverage(
        lambda s: ri.pooled_slope_and_r(s)[0], 1.0, n_animals=40, per_animal=4, rng=rng
    )
    assert 0.89 <= coverage <= 0.99  # 200 × 0.95: s.d. 0.015


def test_cluster_bootstrap_interval_of_the_mixed_slope_covers_the_truth():
    rng = np.random.default_rng(7)
    coverage = _coverage(
        lambda s: ri.fit_random_intercept(s, reml=True).slope,
        1.0,
        n_animals=25,
        per_animal=4,
        rng=rng,
        replicates=150,
        resamples=299,
    )
    assert 0.88 <= coverage <= 0.99


def test_cluster_bootstrap_interval_of_r_covers_the_pooled_correlation():
    # var(x) = 2, cov(x, y) = 2, var(y) = 2 + var(u) + var(e) = 4 → ρ = 1/√2 (derivable truth)
    rng = np.random.default_rng(8)
    coverage = _coverage(
        lambda s: ri.pooled_slope_and_r(s)[1], 1 / np.sqrt(2), n_animals=30, per_animal=4, rng=rng
    )
    assert 0.89 <= coverage <= 0.99


def _direct_profile(x, y, groups, lam, *, with_slope, reml):
    """The profiled log-likelihood at variance ratio ``lam`` from the observations themselves.

    The textbook GLS on the full covariance ``σe²·(I + λ·Z·Zᵀ)`` (Z: the animals' indicator
    columns), none of the per-animal sums of the module under test.
    """
    animals = np.unique(groups)
    z = (groups[:, None] == animals[None, :]).astype(float)
    h = np.eye(len(y)) + lam * z @ z.T
    design = np.column_stack([np.ones_like(x), x]) if with_slope else np.ones((len(y), 1))
    h_inv = np.linalg.inv(h)
    xwx = design.T @ h_inv @ design
    beta = np.linalg.solve(xwx, design.T @ h_inv @ y)
    residual = y - design @ beta
    dof = len(y) - design.shape[1] if reml else len(y)
    sigma2 = residual @ h_inv @ residual / dof
    loglik = -0.5 * (dof * np.log(2 * np.pi * sigma2) + np.linalg.slogdet(h)[1] + dof)
    if reml:
        loglik -= 0.5 * np.linalg.slogdet(xwx)[1]
    return loglik, beta, sigma2


@pytest.mark.parametrize("with_slope", [True, False])
@pytest.mark.parametrize("reml", [True, False])
def test_profile_matches_the_gls_of_the_full_covariance_at_every_variance_ratio(with_slope, reml):
    rng = np.random.default_rng(11)
    # unequal animals (1 to 6 observations), so that the per-size sums have several sizes
    groups = np.repeat(np.arange(6), [1, 2, 2, 3, 5, 6])
    x = rng.normal(0.0, 1.0, groups.size) + rng.normal(0.0, 1.0, 6)[groups]
    y = 0.5 + 1.5 * x + rng.normal(0.0, 1.0, 6)[groups] + rng.normal(0.0, 0.5, groups.size)
    sums, _ = ri.group_sums(x, y, groups)
    parts = ri._collapse(sums.take(np.arange(6)[None, :]))
    grid = np.array([0.0, 1e-3, 0.37, 2.0, 55.0, 1e4])
    for lam in (grid, grid[None, :]):  # one grid for all replicates, or one per replicate
        loglik, beta0, beta1, sigma2 = ri._profile(
            parts, lam, with_slope=with_slope, reml=reml, estimates=True
        )
        for k, value in enumerate(grid):
            ll, beta, s2 = _direct_profile(x, y, groups, value, with_slope=with_slope, reml=reml)
            assert loglik[0, k] == pytest.approx(ll, rel=1e-10)
            assert sigma2[0, k] == pytest.approx(s2, rel=1e-10)
            assert beta0[0, k] == pytest.approx(beta[0], rel=1e-10)
            if with_slope:
                assert beta1[0, k] == pytest.approx(beta[1], rel=1e-10)
            else:
                assert np.isnan(beta1[0, k])


def test_an_absent_animal_changes_no_fit():
    rng = np.random.default_rng(12)
    x, y, groups = _simulate(
        rng, n_animals=5, per_animal=3, slope=1.0, animal_sd=1.0, residual_sd=1.0
    )
    sums, _ = ri.group_sums(x, y, groups)
    present = ri.fit_random_intercept(sums.take(np.array([[0, 1, 2, 3]])))
    # the fifth animal's sums zeroed: n = 0 marks it absent from the replicate
    padded = sums.take(np.array([[0, 1, 2, 3, 4]]))
    padded = ri.GroupSums(
        *(np.where(np.arange(5) < 4, getattr(padded, f), 0.0) for f in ri._SUM_FIELDS)
    )
    absent = ri.fit_random_intercept(padded)
    for field in ("slope", "intercept", "group_var", "residual_var", "loglik", "variance_ratio"):
        assert getattr(absent, field)[0] == pytest.approx(getattr(present, field)[0], rel=1e-12)


def test_each_replicate_is_fitted_as_if_alone_whatever_the_order_of_its_animals():
    rng = np.random.default_rng(13)
    x, y, groups = _simulate(
        rng, n_animals=4, per_animal=3, slope=1.0, animal_sd=1.0, residual_sd=1.0
    )
    sums, _ = ri.group_sums(x, y, groups)
    index = ri.cluster_resample(4, n_resamples=300, rng=rng)  # few distinct sets of 4 animals
    batch = ri.fit_random_intercept(sums.take(index), reml=True)
    for r in range(0, 300, 37):
        alone = ri.fit_random_intercept(sums.take(rng.permutation(index[r])[None, :]), reml=True)
        for field in (
            "slope",
            "intercept",
            "group_var",
            "residual_var",
            "loglik",
            "variance_ratio",
        ):
            assert getattr(batch, field)[r] == pytest.approx(getattr(alone, field)[0], rel=1e-9)


def test_a_resample_whose_predictor_does_not_vary_has_no_slope():
    # animal 0 has one observation: a resample of it alone has one x value, and no slope
    x = np.array([1.3, 0.2, 0.9, 1.7, 0.4, 1.1, 2.0])
    y = np.array([2.0, 0.7, 1.1, 2.6, 0.1, 1.9, 3.1])
    groups = np.array([0, 1, 1, 2, 2, 3, 3])
    sums, _ = ri.group_sums(x, y, groups)
    fits = ri.fit_random_intercept(sums.take(np.array([[0, 0, 0, 0], [0, 1, 2, 3]])), reml=True)
    assert np.isnan(fits.slope[0]) and np.isnan(fits.intercept[0])
    assert np.isfinite(fits.slope[1])


def test_no_replicates_give_empty_fits():
    x = np.arange(6.0)
    y = 2.0 * x + np.array([0.1, -0.2, 0.3, 0.0, 0.1, -0.1])
    sums, _ = ri.group_sums(x, y, np.array([0, 0, 1, 1, 2, 2]))
    none = sums.take(np.zeros((0, 3), dtype=int))
    assert ri.fit_random_intercept(none).slope.shape == (0,)
    assert ri.likelihood_ratio(none).shape == (0,)

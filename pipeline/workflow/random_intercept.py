"""A fast random-intercept linear model and the animal-level (cluster) bootstrap.

The model of :mod:`pipeline.workflow.stats`' mixed fits, ``y_ij = b0 + b1·x_ij + u_i + e_ij``
with ``u_i ~ N(0, σu²)`` per animal i and ``e_ij ~ N(0, σe²)``, has a likelihood that
depends on the data only through six sums per animal (n, Σx, Σy, Σx², Σxy, Σy²).
For a fixed variance ratio λ = σu²/σe² the fixed effects are a generalized least-squares
solution and σe² has a closed form, so the likelihood is profiled to one dimension and
maximized over λ on a grid (λ = 0 plus a log-spaced range, refined around the best point).
Done on arrays of shape ``(replicates, animals)`` it fits thousands of bootstrap
replicates at once: statsmodels' ``MixedLM`` takes about 0.1 s per fit, this about as
long for a thousand. The reported fit of a regression stays statsmodels' (with its
convergence and Hessian diagnostics); this module serves the likelihood-ratio tests
and the bootstraps, and is checked against ``MixedLM`` in the tests.

λ̂ = 0 means the between-animal variance is on its lower boundary; λ̂ at the grid's top
(``LAMBDA_MAX``) means the residual variance is (the within-animal scatter is explained
exactly).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The grid's range of the variance ratio σu²/σe² (beyond it: a variance on its boundary).
LAMBDA_MIN = 1e-8
LAMBDA_MAX = 1e8
_COARSE = np.concatenate(([0.0], np.logspace(np.log10(LAMBDA_MIN), np.log10(LAMBDA_MAX), 161)))


@dataclass(frozen=True)
class GroupSums:
    """Per-animal sums, arrays of shape ``(..., n_animals)`` (leading axes: replicates)."""

    n: np.ndarray
    sx: np.ndarray
    sy: np.ndarray
    sxx: np.ndarray
    sxy: np.ndarray
    syy: np.ndarray

    def take(self, index: np.ndarray) -> GroupSums:
        """The sums of the animals ``index`` (shape ``(replicates, n_animals)``), e.g. a resample."""
        return GroupSums(*(getattr(self, f)[index] for f in ("n", "sx", "sy", "sxx", "sxy", "syy")))

    def totals(self) -> tuple[np.ndarray, ...]:
        """N, Σx, Σy, Σx², Σxy, Σy² over the animals (last axis)."""
        return tuple(getattr(self, f).sum(axis=-1) for f in ("n", "sx", "sy", "sxx", "sxy", "syy"))


def group_sums(x: np.ndarray, y: np.ndarray, groups: np.ndarray) -> tuple[GroupSums, np.ndarray]:
    """The per-animal sums of observations ``(x, y)`` and the animal labels, in sorted order."""
    labels, codes = np.unique(np.asarray(groups).astype(str), return_inverse=True)
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)

    def per_group(values: np.ndarray) -> np.ndarray:
        return np.bincount(codes, weights=values, minlength=len(labels))

    sums = GroupSums(
        n=per_group(np.ones_like(x)),
        sx=per_group(x),
        sy=per_group(y),
        sxx=per_group(x * x),
        sxy=per_group(x * y),
        syy=per_group(y * y),
    )
    return sums, labels


@dataclass(frozen=True)
class RandomInterceptFits:
    """Maximum (restricted) likelihood fits, one per replicate (arrays of shape ``(replicates,)``).

    ``slope`` is NaN for the intercept-only model and where the predictor does not vary.
    """

    intercept: np.ndarray
    slope: np.ndarray
    group_var: np.ndarray
    residual_var: np.ndarray
    loglik: np.ndarray
    variance_ratio: np.ndarray

    @property
    def group_var_on_boundary(self) -> np.ndarray:
        return self.variance_ratio <= 0.0

    @property
    def residual_var_on_boundary(self) -> np.ndarray:
        return self.variance_ratio >= LAMBDA_MAX


def _profile(sums: GroupSums, lam: np.ndarray, *, with_slope: bool, reml: bool):
    """Profiled log-likelihood and estimates at variance ratios ``lam`` (shape ``(R, L)``)."""
    # a resample whose predictor does not vary has no slope: NaN, filtered by the callers
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return _profile_unchecked(sums, lam, with_slope=with_slope, reml=reml)


def _profile_unchecked(sums: GroupSums, lam: np.ndarray, *, with_slope: bool, reml: bool):
    n = sums.n[:, None, :]
    c = lam[..., None] / (1.0 + n * lam[..., None])  # (R, L, G)
    present = n > 0
    c = np.where(present, c, 0.0)
    sx, sy = sums.sx[:, None, :], sums.sy[:, None, :]
    a00 = (n - c * n * n).sum(-1)
    b0 = (sy - c * n * sy).sum(-1)
    yy = (sums.syy[:, None, :] - c * sy * sy).sum(-1)
    n_obs = sums.n.sum(-1)[:, None]
    if with_slope:
        a01 = (sx - c * n * sx).sum(-1)
        a11 = (sums.sxx[:, None, :] - c * sx * sx).sum(-1)
        b1 = (sums.sxy[:, None, :] - c * sx * sy).sum(-1)
        det = a00 * a11 - a01 * a01
        with np.errstate(divide="ignore", invalid="ignore"):
            beta0 = (a11 * b0 - a01 * b1) / det
            beta1 = (a00 * b1 - a01 * b0) / det
        rss = yy - (beta0 * b0 + beta1 * b1)
        logdet_xwx = np.log(np.where(det > 0, det, np.nan))
        p = 2
    else:
        beta0 = b0 / a00
        beta1 = np.full_like(beta0, np.nan)
        rss = yy - beta0 * b0
        logdet_xwx = np.log(a00)
        p = 1
    dof = n_obs - p if reml else n_obs
    rss = np.maximum(rss, 1e-300)
    sigma2 = rss / dof
    logdet_v = np.where(present, np.log1p(n * lam[..., None]), 0.0).sum(-1)
    loglik = -0.5 * (dof * np.log(2.0 * np.pi * sigma2) + logdet_v + dof)
    if reml:
        loglik = loglik - 0.5 * logdet_xwx
    return loglik, beta0, beta1, sigma2


def fit_random_intercept(
    sums: GroupSums, *, with_slope: bool = True, reml: bool = False
) -> RandomInterceptFits:
    """Fit ``y = b0 (+ b1·x) + u_animal + e`` by maximum (``reml=False``) or restricted likelihood.

    Parameters
    ----------
    sums : GroupSums
        Per-animal sums, arrays of shape ``(replicates, n_animals)``; an animal with
        ``n = 0`` is absent from that replicate.
    with_slope : bool
        Fit the slope (else the intercept-only model, the null of the slope's test).
    reml : bool
        Restricted maximum likelihood (statsmodels' default) instead of maximum likelihood.
        Likelihood-ratio tests of fixed effects need ML fits.

    Returns
    -------
    RandomInterceptFits
        Estimates and the maximized log-likelihood (with its constants, as statsmodels
        reports ``llf``) per replicate. The variance ratio is resolved to 0.0005 decades (0.1 %).
    """
    n_rep = sums.n.shape[0]
    coarse = np.broadcast_to(_COARSE, (n_rep, len(_COARSE)))
    ll, *_ = _profile(sums, coarse, with_slope=with_slope, reml=reml)
    ll = np.where(np.isfinite(ll), ll, -np.inf)
    best = np.argmax(ll, axis=1)
    best_lam = _COARSE[best]
    # refine around interior optima on the log scale, twice; λ = 0 and the grid's top stay
    interior = (best_lam > 0) & (best_lam < LAMBDA_MAX)
    lam = best_lam
    for half_width in (0.1, 0.005):
        centre = np.log10(np.where(lam > 0, lam, LAMBDA_MIN))
        steps = np.linspace(-half_width, half_width, 21)
        fine = np.clip(10.0 ** (centre[:, None] + steps[None, :]), LAMBDA_MIN, LAMBDA_MAX)
        fine = np.where(interior[:, None], fine, lam[:, None])
        ll_f, b0_f, b1_f, s2_f = _profile(sums, fine, with_slope=with_slope, reml=reml)
        ll_f = np.where(np.isfinite(ll_f), ll_f, -np.inf)
        k = np.argmax(ll_f, axis=1)
        rows = np.arange(n_rep)
        lam = fine[rows, k]
    sigma2 = s2_f[rows, k]
    return RandomInterceptFits(
        intercept=b0_f[rows, k],
        slope=b1_f[rows, k],
        group_var=lam * sigma2,
        residual_var=sigma2,
        loglik=ll_f[rows, k],
        variance_ratio=lam,
    )


def likelihood_ratio(sums: GroupSums) -> np.ndarray:
    """2·(ℓ_ML(slope) − ℓ_ML(no slope)) per replicate (≥ 0 up to the grid's resolution)."""
    full = fit_random_intercept(sums, with_slope=True, reml=False)
    null = fit_random_intercept(sums, with_slope=False, reml=False)
    return np.maximum(2.0 * (full.loglik - null.loglik), 0.0)


def simulate_null(
    sums: GroupSums, x: np.ndarray, codes: np.ndarray, *, n_draws: int, rng: np.random.Generator
) -> GroupSums:
    """Per-animal sums of ``n_draws`` data sets drawn from the ML intercept-only fit.

    ``sums`` (shape ``(1, n_animals)``) are the observed data's, ``x`` and ``codes``
    (animal index per observation) its design.

    The parametric bootstrap of the slope's likelihood-ratio test: the design
    (predictor values and animals) is kept, y is redrawn as ``b0 + u + e`` with the
    null model's estimates.
    """
    null = fit_random_intercept(sums, with_slope=False, reml=False)
    b0, su2, se2 = float(null.intercept[0]), float(null.group_var[0]), float(null.residual_var[0])
    n_groups = sums.n.shape[-1]
    u = rng.normal(0.0, np.sqrt(su2), size=(n_draws, n_groups))
    e = rng.normal(0.0, np.sqrt(se2), size=(n_draws, len(x)))
    y = b0 + u[:, codes] + e
    per_group = np.zeros((n_draws, n_groups))

    def add(values: np.ndarray) -> np.ndarray:
        out = per_group.copy()
        np.add.at(out, (slice(None), codes), values)
        return out

    return GroupSums(
        n=np.repeat(sums.n[:1], n_draws, axis=0),
        sx=np.repeat(sums.sx[:1], n_draws, axis=0),
        sy=add(y),
        sxx=np.repeat(sums.sxx[:1], n_draws, axis=0),
        sxy=add(y * x[None, :]),
        syy=add(y * y),
    )


def pooled_slope_and_r(sums: GroupSums) -> tuple[np.ndarray, np.ndarray]:
    """The OLS slope and Pearson r of all observations pooled, per replicate (NaN where undefined)."""
    n, sx, sy, sxx, sxy, syy = sums.totals()
    with np.errstate(divide="ignore", invalid="ignore"):
        cxx = sxx - sx * sx / n
        cyy = syy - sy * sy / n
        cxy = sxy - sx * sy / n
        tiny = 1e-12
        ok_x = cxx > tiny * np.maximum(sxx, tiny)
        ok_y = cyy > tiny * np.maximum(syy, tiny)
        slope = np.where(ok_x & (n >= 3), cxy / cxx, np.nan)
        r = np.where(ok_x & ok_y & (n >= 3), cxy / np.sqrt(cxx * cyy), np.nan)
    return slope, np.clip(r, -1.0, 1.0)


def cluster_resample(n_animals: int, *, n_resamples: int, rng: np.random.Generator) -> np.ndarray:
    """Animal indices of ``n_resamples`` cluster-bootstrap samples, shape ``(n_resamples, n_animals)``.

    Each sample draws ``n_animals`` animals with replacement; an animal drawn twice
    enters as two animals with all of its observations.
    """
    return rng.integers(0, n_animals, size=(n_resamples, n_animals))


def percentile_interval(values: np.ndarray, *, level: float = 0.95) -> tuple[float, float, int]:
    """The percentile interval of the finite ``values`` and how many there were."""
    finite = values[np.isfinite(values)]
    if len(finite) < 2:
        return float("nan"), float("nan"), len(finite)
    tail = 100.0 * (1.0 - level) / 2.0
    low, high = np.percentile(finite, [tail, 100.0 - tail])
    return float(low), float(high), len(finite)

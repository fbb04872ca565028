"""A fast random-intercept linear model and the animal-level (cluster) bootstrap.

The model of :mod:`pipeline.workflow.stats`' mixed fits, ``y_ij = b0 + b1·x_ij + u_i + e_ij``
with ``u_i ~ N(0, σu²)`` per animal i and ``e_ij ~ N(0, σe²)``, has a likelihood that
depends on the data only through six sums per animal (n, Σx, Σy, Σx², Σxy, Σy²).
For a fixed variance ratio λ = σu²/σe² the fixed effects are a generalized least-squares
solution and σe² has a closed form, so the likelihood is profiled to one dimension and
maximized over λ on a grid (λ = 0 plus a log-spaced range, refined around the best point).
Done on arrays of shape ``(replicates, animals)`` it fits thousands of bootstrap
replicates at once. λ enters through ``1/(1 + n·λ)`` per animal, so the sums over the
animals at every λ of the grid are taken over the distinct animal sizes n (products of
``(replicates, sizes)`` by ``(sizes, grid)`` arrays), and replicates holding the same animals
are fitted once (a cluster bootstrap of 4 animals has 35 distinct resamples): the 48 fits of
the bundled examples' statistics (2000 replicates each) take about 0.2 s, where statsmodels'
``MixedLM`` takes about 0.05 s per fit. The reported fit of a regression stays statsmodels'
(with its convergence and Hessian diagnostics); this module serves the likelihood-ratio tests
and the bootstraps, and is checked against ``MixedLM`` and against the GLS of the full
covariance matrix in the tests.

λ̂ = 0 means the between-animal variance is on its lower boundary; λ̂ at the grid's top
(``LAMBDA_MAX``) means the residual variance is (the within-animal scatter is explained
exactly).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

#: The grid's range of the variance ratio σu²/σe² (beyond it: a variance on its boundary).
LAMBDA_MIN = 1e-8
LAMBDA_MAX = 1e8
_COARSE = np.concatenate(([0.0], np.logspace(np.log10(LAMBDA_MIN), np.log10(LAMBDA_MAX), 161)))
_SUM_FIELDS = ("n", "sx", "sy", "sxx", "sxy", "syy")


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
        return GroupSums(*(getattr(self, f)[index] for f in _SUM_FIELDS))

    def totals(self) -> tuple[np.ndarray, ...]:
        """N, Σx, Σy, Σx², Σxy, Σy² over the animals (last axis)."""
        return tuple(getattr(self, f).sum(axis=-1) for f in _SUM_FIELDS)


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
        """Fits whose between-animal variance is on its boundary (zero)."""
        return self.variance_ratio <= 0.0

    @property
    def residual_var_on_boundary(self) -> np.ndarray:
        """Fits whose residual variance is on its boundary (the ratio at its upper limit)."""
        return self.variance_ratio >= LAMBDA_MAX


@dataclass(frozen=True)
class _Collapsed:
    """The λ-independent parts of the profiled likelihood, per replicate.

    With ``w = 1/(1 + n·λ)`` per animal, the weighted cross-products of the GLS solution
    split into a within-animal part that does not depend on λ and a between-animal part
    ``Σ w·t`` over the animals, with ``t = (n, Σx, Σy, (Σx)²/n, ΣxΣy/n, (Σy)²/n)``
    (``Σx² − c·(Σx)² = Σx² − (Σx)²/n + w·(Σx)²/n`` for ``c = λ/(1 + n·λ) = (1 − w)/n``).
    ``w`` depends on the animal only through its count n, so the between-animal terms are
    summed per distinct count: ``between[r, d]`` holds the sums of t over the animals of
    ``counts[d]`` observations and ``multiplicity[r, d]`` their number.
    """

    counts: np.ndarray  # (D,) the distinct animal sizes n > 0
    multiplicity: np.ndarray  # (R, D)
    between: np.ndarray  # (6, R, D): t summed per distinct size
    within: np.ndarray  # (3, R): Σx² − (Σx)²/n, Σxy − ΣxΣy/n, Σy² − (Σy)²/n summed over animals
    n_obs: np.ndarray  # (R,)


def _collapse(sums: GroupSums) -> _Collapsed:
    n = sums.n
    present = n > 0
    counts = np.unique(n[present])
    with np.errstate(divide="ignore"):
        inv_n = np.where(present, 1.0 / n, 0.0)
    sx, sy = sums.sx, sums.sy
    sx_n, sy_n = sx * inv_n, sy * inv_n
    # an animal's one-hot row of its size (all zero if absent)
    of_size = (n[..., None] == counts) & present[..., None]  # (R, G, D)
    terms = np.stack([n, sx, sy, sx * sx_n, sx * sy_n, sy * sy_n])  # (6, R, G)
    between = np.einsum("krg,rgd->krd", terms, of_size.astype(float))
    within = np.stack(
        [
            (sums.sxx - sx * sx_n).sum(-1),
            (sums.sxy - sx * sy_n).sum(-1),
            (sums.syy - sy * sy_n).sum(-1),
        ]
    )
    return _Collapsed(counts, of_size.sum(1).astype(float), between, within, n.sum(-1))


def _profile(
    parts: _Collapsed, lam: np.ndarray, *, with_slope: bool, reml: bool, estimates: bool = False
):
    """Profiled log-likelihood at variance ratios ``lam``: shape ``(L,)`` for every replicate or ``(R, L)``.

    Returns the log-likelihood, shape ``(R, L)``, and with ``estimates`` also β0, β1 and σe².
    """
    # a resample whose predictor does not vary has no slope: NaN, filtered by the callers
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return _profile_unchecked(parts, lam, with_slope=with_slope, reml=reml, estimates=estimates)


def _profile_unchecked(parts: _Collapsed, lam, *, with_slope, reml, estimates):
    n_lam = lam[..., None] * parts.counts  # (L, D) or (R, L, D)
    w = 1.0 / (1.0 + n_lam)
    if lam.ndim == 1:  # one grid for every replicate: (R, D) @ (D, L) products

        def over_animals(per_size: np.ndarray, weights: np.ndarray) -> np.ndarray:
            return per_size @ weights.T

    else:

        def over_animals(per_size: np.ndarray, weights: np.ndarray) -> np.ndarray:
            return np.einsum("rld,rd->rl", weights, per_size)

    between, within = parts.between, parts.within
    a00 = over_animals(between[0], w)
    b0 = over_animals(between[2], w)
    yy = within[2][:, None] + over_animals(between[5], w)
    n_obs = parts.n_obs[:, None]
    if with_slope:
        a01 = over_animals(between[1], w)
        a11 = within[0][:, None] + over_animals(between[3], w)
        b1 = within[1][:, None] + over_animals(between[4], w)
        det = a00 * a11 - a01 * a01
        beta0 = (a11 * b0 - a01 * b1) / det
        beta1 = (a00 * b1 - a01 * b0) / det
        rss = yy - (beta0 * b0 + beta1 * b1)
        logdet_xwx = np.log(np.where(det > 0, det, np.nan))
        p = 2
    else:
        beta0 = b0 / a00
        beta1 = None
        rss = yy - beta0 * b0
        logdet_xwx = np.log(a00)
        p = 1
    dof = n_obs - p if reml else n_obs
    sigma2 = np.maximum(rss, 1e-300) / dof
    logdet_v = over_animals(parts.multiplicity, np.log1p(n_lam))  # Σ log(1 + n·λ)
    loglik = -0.5 * (dof * np.log(2.0 * np.pi * sigma2) + logdet_v + dof)
    if reml:
        loglik = loglik - 0.5 * logdet_xwx
    if not estimates:
        return loglik
    if beta1 is None:
        beta1 = np.full_like(beta0, np.nan)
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
    distinct, inverse = _distinct_replicates(sums)
    fits = _fit_distinct(distinct, with_slope=with_slope, reml=reml)
    return RandomInterceptFits(*(getattr(fits, f.name)[inverse] for f in fields(fits)))


def _distinct_replicates(sums: GroupSums) -> tuple[GroupSums, np.ndarray]:
    """The replicates with different animals, and the index of each replicate among them.

    Replicates holding the same animals (in any order) have the same fit, so each is
    fitted once: a cluster bootstrap of a few animals draws few distinct sets (35 of
    4 animals), however many resamples it takes.
    """
    stacked = np.stack([getattr(sums, f) for f in _SUM_FIELDS])  # (6, R, G)
    # the animals of each replicate in one order (by n, then Σx, Σy, ...)
    order = np.lexsort(stacked[::-1], axis=-1)
    canonical = np.take_along_axis(stacked, order[None], axis=-1)
    n_fields, n_rep, n_animals = canonical.shape
    rows = canonical.transpose(1, 0, 2).reshape(n_rep, n_fields * n_animals)
    # rows sorted by one number each (much faster than sorting whole rows); equal numbers of
    # different rows, which the check finds, fall back to comparing whole rows
    key = rows @ np.sqrt(np.arange(2.0, rows.shape[1] + 2.0))
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    if not np.array_equal(rows[first][inverse], rows):
        _, first, inverse = np.unique(rows, axis=0, return_index=True, return_inverse=True)
    return GroupSums(*canonical[:, first]), inverse.reshape(-1)


def _fit_distinct(sums: GroupSums, *, with_slope: bool, reml: bool) -> RandomInterceptFits:
    parts = _collapse(sums)
    rows = np.arange(sums.n.shape[0])
    ll = _profile(parts, _COARSE, with_slope=with_slope, reml=reml)
    best_lam = _COARSE[np.argmax(np.where(np.isfinite(ll), ll, -np.inf), axis=1)]
    # refine around interior optima on the log scale, twice; λ = 0 and the grid's top stay
    interior = (best_lam > 0) & (best_lam < LAMBDA_MAX)
    lam = best_lam
    for half_width in (0.1, 0.005):
        centre = np.log10(np.where(lam > 0, lam, LAMBDA_MIN))
        steps = np.linspace(-half_width, half_width, 21)
        fine = np.clip(10.0 ** (centre[:, None] + steps[None, :]), LAMBDA_MIN, LAMBDA_MAX)
        fine = np.where(interior[:, None], fine, lam[:, None])
        ll = _profile(parts, fine, with_slope=with_slope, reml=reml)
        lam = fine[rows, np.argmax(np.where(np.isfinite(ll), ll, -np.inf), axis=1)]
    at_optimum = _profile(parts, lam[:, None], with_slope=with_slope, reml=reml, estimates=True)
    loglik, beta0, beta1, sigma2 = (a[:, 0] for a in at_optimum)
    if with_slope:
        # a replicate whose predictor does not vary has no slope (nor an intercept apart
        # from it); rounding would otherwise make up a finite one
        n, sx, _, sxx, _, _ = sums.totals()
        no_spread = ~_varies(n, sx, sxx)
        beta0 = np.where(no_spread, np.nan, beta0)
        beta1 = np.where(no_spread, np.nan, beta1)
    return RandomInterceptFits(
        intercept=beta0,
        slope=beta1,
        group_var=lam * sigma2,
        residual_var=sigma2,
        loglik=loglik,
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
        ok_x = _varies(n, sx, sxx)
        ok_y = _varies(n, sy, syy)
        slope = np.where(ok_x & (n >= 3), cxy / cxx, np.nan)
        r = np.where(ok_x & ok_y & (n >= 3), cxy / np.sqrt(cxx * cyy), np.nan)
    return slope, np.clip(r, -1.0, 1.0)


def _varies(n: np.ndarray, total: np.ndarray, total_sq: np.ndarray) -> np.ndarray:
    """Whether observations with count ``n``, sum ``total`` and sum of squares ``total_sq`` spread.

    Beyond rounding: the sum of squared deviations exceeds 1e-12 of the sum of squares.
    """
    tiny = 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        return (total_sq - total * total / n) > tiny * np.maximum(total_sq, tiny)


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

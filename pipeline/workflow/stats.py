"""The paper's statistics: Table 1 correlations and Table 2 regressions, and beyond.

Andrada et al. (2013), section 2.1.4 and Tables 1–2: Pearson correlations between
the model-based experimental parameters (α0, φ_leg0, φ0, ψ, k̂, GR) and linear
regressions of the significant pairs. Two levels of data are used, as in the
paper's Table 1 caption:

- the correlation between GR and k̂ uses every stance (n = 2 per trial, 36 in
  the paper);
- every other pair uses one value per trial (n = 18 in the paper), with GR, k̂
  and ψ taken as the mean of the trial's two stances ("two-step means").

Beyond the paper: the 18 trials come from 4 birds, so they are not independent.
:func:`regression_table` therefore also fits every regression as a linear mixed
model with the animal as a random intercept (statsmodels ``MixedLM``) and
reports both fits side by side.
"""

from __future__ import annotations

import warnings
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.errors import DataError
from pipeline.fileio import write_csv_atomic, write_text_atomic
from pipeline.workflow import random_intercept as ri

#: Symbols of the parameters, in the order of Table 1.
PARAMETER_LABELS: dict[str, str] = {
    "alpha0_deg": "Angle of attack (α0)",
    "phi_leg0_deg": "Aperture angle between legs (φleg0)",
    "phi0_deg": "Aperture angle between virtual legs (φ0)",
    "psi": "Leg compression (ψ)",
    "k_hat": "Dimensionless stiffness (k̂)",
    "gr": "Dimensionless speed (GR)",
}

#: Short symbols for equations.
PARAMETER_SYMBOLS: dict[str, str] = {
    "alpha0_deg": "α0",
    "phi_leg0_deg": "φleg0",
    "phi0_deg": "φ0",
    "psi": "ψ",
    "k_hat": "k̂",
    "gr": "GR",
}

#: The step-level parameters (one value per stance).
STEP_LEVEL = ("k_hat", "psi", "gr")

#: Table 2's eight regressions as (response, predictor).
PAPER_REGRESSIONS: tuple[tuple[str, str], ...] = (
    ("k_hat", "gr"),
    ("psi", "gr"),
    ("phi0_deg", "gr"),
    ("phi_leg0_deg", "gr"),
    ("phi0_deg", "k_hat"),
    ("phi0_deg", "psi"),
    ("phi_leg0_deg", "psi"),
    ("phi0_deg", "phi_leg0_deg"),
)


def significance_mark(p_value: float) -> str:
    """The paper's marks: ``"**"`` for p < 0.01, ``"*"`` for p < 0.05, else ``""``.

    Examples
    --------
    >>> significance_mark(0.004), significance_mark(0.03), significance_mark(0.2)
    ('**', '*', '')
    """
    if not np.isfinite(p_value):
        return ""
    if p_value < 0.01:
        return "**"
    if p_value < 0.05:
        return "*"
    return ""


def trial_level_table(
    steps: pd.DataFrame, trials: pd.DataFrame, *, accepted_only: bool = True
) -> pd.DataFrame:
    """One row per trial: its angles and the two-step means of k̂, ψ and GR.

    Parameters
    ----------
    steps : DataFrame
        The steps table (one row per stance) with ``trial_id``, ``k_hat``, ``psi``, ``gr``.
    trials : DataFrame
        The trials table with ``trial_id``, ``animal_id``, ``alpha0_deg``,
        ``phi_leg0_deg``, ``phi0_deg`` and ``accepted``.
    accepted_only : bool
        Keep only accepted trials (the paper's 18 steady grounded runs).

    Returns
    -------
    DataFrame
        ``trial_id``, ``animal_id``, the three angles (degrees), and ``k_hat``,
        ``psi``, ``gr`` as the mean over the trial's stances, plus ``n_steps``.
    """
    _require_columns(steps, ("trial_id", *STEP_LEVEL), name="steps table")
    _require_columns(
        trials,
        ("trial_id", "animal_id", "alpha0_deg", "phi_leg0_deg", "phi0_deg"),
        name="trials table",
    )
    chosen = trials
    if accepted_only and "accepted" in trials:
        chosen = trials[trials["accepted"].astype(bool)]
    means = steps.groupby("trial_id", sort=False)[list(STEP_LEVEL)].mean()
    means["n_steps"] = steps.groupby("trial_id", sort=False).size()
    columns = ["trial_id", "animal_id", "alpha0_deg", "phi_leg0_deg", "phi0_deg"]
    table = chosen[columns].merge(means, left_on="trial_id", right_index=True, how="inner")
    return table.reset_index(drop=True)


def step_level_table(
    steps: pd.DataFrame, trials: pd.DataFrame, *, accepted_only: bool = True
) -> pd.DataFrame:
    """One row per stance of the chosen trials, with the animal id attached."""
    _require_columns(steps, ("trial_id", *STEP_LEVEL), name="steps table")
    _require_columns(trials, ("trial_id", "animal_id"), name="trials table")
    chosen = trials
    if accepted_only and "accepted" in trials:
        chosen = trials[trials["accepted"].astype(bool)]
    keep = chosen[["trial_id", "animal_id"]]
    step_columns = [c for c in steps.columns if c != "animal_id"]
    return steps[step_columns].merge(keep, on="trial_id", how="inner").reset_index(drop=True)


def _level_of_pair(a: str, b: str) -> str:
    # Only pairs of two step-level parameters use every stance (GR–k̂ in the paper).
    return "step" if a in STEP_LEVEL and b in STEP_LEVEL and {a, b} == {"gr", "k_hat"} else "trial"


def _data_for_pair(
    a: str, b: str, trial_table: pd.DataFrame, step_table: pd.DataFrame
) -> pd.DataFrame:
    source = step_table if _level_of_pair(a, b) == "step" else trial_table
    return source[[a, b, "animal_id"]].dropna()


def correlation_table(
    trial_table: pd.DataFrame,
    step_table: pd.DataFrame,
    *,
    parameters: tuple[str, ...] = tuple(PARAMETER_LABELS),
    options: StatisticsOptions | None = None,
) -> pd.DataFrame:
    """Pearson correlations for every pair of ``parameters`` (long format), with cluster intervals.

    Parameters
    ----------
    trial_table, step_table : DataFrame
        From :func:`trial_level_table` and :func:`step_level_table`.
    parameters : tuple of str
        Column names, in the order of Table 1.
    options : StatisticsOptions, optional
        Bootstrap size, seed and level (defaults: the default settings').

    Returns
    -------
    DataFrame
        One row per unordered pair: ``a``, ``b``, ``level`` ("trial" or "step"),
        ``n``, ``n_animals``, ``r``, ``p_value`` (Pearson's t-test, which treats every
        row as independent), ``mark``, and ``r_ci_low``, ``r_ci_high``: the percentile
        interval of r over cluster-bootstrap resamples of the animals (all of an
        animal's rows together), ``bootstrap_resamples`` of them in which r was defined.
    """
    # SciPy submodules load only when this is called
    from scipy import stats as scipy_stats

    options = options or StatisticsOptions()
    rows = []
    for i, a in enumerate(parameters):
        for b in parameters[i + 1 :]:
            data = _data_for_pair(a, b, trial_table, step_table)
            n = len(data)
            n_animals = int(data["animal_id"].nunique())
            r = p = low = high = float("nan")
            resamples = 0
            if n >= 3 and data[a].std() > 0 and data[b].std() > 0:
                result = scipy_stats.pearsonr(data[a], data[b])
                r, p = float(result.statistic), float(result.pvalue)
                sums, labels = _cluster_design(data, a, b)
                rng = _pair_rng(options, "r", a, b)
                index = ri.cluster_resample(
                    len(labels), n_resamples=options.bootstrap_resamples, rng=rng
                )
                _, boot_r = ri.pooled_slope_and_r(sums.take(index))
                low, high, resamples = ri.percentile_interval(
                    boot_r, level=options.confidence_level
                )
            rows.append(
                {
                    "a": a,
                    "b": b,
                    "level": _level_of_pair(a, b),
                    "n": n,
                    "n_animals": n_animals,
                    "r": r,
                    "p_value": p,
                    "mark": significance_mark(p),
                    "r_ci_low": low,
                    "r_ci_high": high,
                    "bootstrap_resamples": resamples,
                }
            )
    return pd.DataFrame(rows, columns=CORRELATION_COLUMNS)


CORRELATION_COLUMNS = (
    "a",
    "b",
    "level",
    "n",
    "n_animals",
    "r",
    "p_value",
    "mark",
    "r_ci_low",
    "r_ci_high",
    "bootstrap_resamples",
)


def correlation_matrix(
    correlations: pd.DataFrame, *, parameters: tuple[str, ...] = tuple(PARAMETER_LABELS)
) -> pd.DataFrame:
    """Table 1 as numbers: the symmetric matrix of Pearson's r.

    Parameters
    ----------
    correlations : DataFrame
        The long table of :func:`correlation_table` (``a``, ``b``, ``r``, ...).
    parameters : tuple of str
        Rows and columns, in this order (default: Table 1's).

    Returns
    -------
    DataFrame
        Floats, index and columns named by the parameters' column names (``alpha0_deg``,
        ..., ``gr``), 1.0 on the diagonal and NaN where r is undefined. The p-values and
        intervals are in ``correlations``; :func:`correlation_matrix_display` is the
        printed layout with the paper's significance marks.
    """
    matrix = pd.DataFrame(np.nan, index=list(parameters), columns=list(parameters), dtype=float)
    matrix.index.name = "parameter"
    for p in parameters:
        matrix.loc[p, p] = 1.0
    for row in correlations.itertuples():
        if row.a in matrix.index and row.b in matrix.index:
            matrix.loc[row.a, row.b] = matrix.loc[row.b, row.a] = float(row.r)
    return matrix


def correlation_matrix_display(
    correlations: pd.DataFrame, *, parameters: tuple[str, ...] = tuple(PARAMETER_LABELS)
) -> pd.DataFrame:
    """Table 1's printed layout: r to three decimals with the marks of :func:`significance_mark`.

    For display only (Markdown, LaTeX, the report); compute with
    :func:`correlation_matrix` or the long ``correlations`` table.

    Returns
    -------
    DataFrame
        Strings: a first column ``Parameter`` (the parameters' names with their symbols),
        then one column per parameter symbol; ``"1"`` on the diagonal, ``"n/a"`` where r
        is undefined. The default integer index carries no meaning (write it with
        ``index=False``).
    """
    marks = {}
    for row in correlations.itertuples():
        marks[(row.a, row.b)] = marks[(row.b, row.a)] = row.mark
    numbers = correlation_matrix(correlations, parameters=parameters)
    cells = {}
    for b in parameters:
        column = []
        for a in parameters:
            r = numbers.loc[a, b]
            if a == b:
                column.append("1")
            elif not np.isfinite(r):
                column.append("n/a")
            else:
                column.append(f"{r:.3f}{marks.get((a, b), '')}")
        cells[PARAMETER_SYMBOLS.get(b, b)] = column
    return pd.DataFrame({"Parameter": [PARAMETER_LABELS.get(p, p) for p in parameters], **cells})


@dataclass(frozen=True)
class StatisticsOptions:
    """The statistics' options (the settings' ``[stats]`` table, see :func:`statistics_options`).

    Attributes
    ----------
    bootstrap_resamples : int
        Cluster-bootstrap resamples (animals drawn with replacement) per interval.
    parametric_bootstrap_resamples : int
        Data sets drawn from the null model for each mixed slope's p-value.
    seed : int
        Seeds every bootstrap (each pair gets its own stream, derived from its names).
    confidence_level : float
        Of the percentile intervals.
    significance_level : float
        Where OLS and mixed model "disagree in significance".
    min_animals_with_repeats : int
        A mixed fit needs at least this many animals with two or more observations.
    variance_boundary_share : float
        A variance component below this share of the total variance is on its boundary.
    max_hessian_condition : float
        Largest condition number of the log-likelihood's Hessian, each parameter scaled
        by its own curvature, of a fit called regular (larger: two parameters are not
        separable).
    max_group_variance_relative_se : float
        Largest standard error of the variance ratio between-animal / residual (the
        Hessian's variance parameter) relative to the ratio itself (larger: the
        likelihood is flat along it).
    """

    bootstrap_resamples: int = 1999
    parametric_bootstrap_resamples: int = 999
    seed: int = 20130
    confidence_level: float = 0.95
    significance_level: float = 0.05
    min_animals_with_repeats: int = 3
    variance_boundary_share: float = 1e-5
    max_hessian_condition: float = 1e8
    max_group_variance_relative_se: float = 10.0


def statistics_options(settings) -> StatisticsOptions:
    """:class:`StatisticsOptions` from the settings' ``[stats]`` table."""
    table = settings["stats"]
    names = StatisticsOptions.__dataclass_fields__
    return StatisticsOptions(**{k: table[k] for k in names if k in table})


def _pair_rng(options: StatisticsOptions, *names: str) -> np.random.Generator:
    # one stream per pair, independent of the order in which the pairs are computed
    key = [zlib.crc32(name.encode()) for name in names]
    return np.random.default_rng(np.random.SeedSequence([options.seed, *key]))


def _cluster_design(data: pd.DataFrame, x: str, y: str):
    return ri.group_sums(data[x].to_numpy(float), data[y].to_numpy(float), data["animal_id"])


#: Mixed-model statuses, from the first check that fails: not enough data, then diagnostics.
MIXED_STATUSES = (
    "ok",
    "too_few_points",
    "too_few_animals",
    "not_identifiable",
    "failed",
    "not_converged",
    "singular_hessian",
    "boundary",
    "few_repeated_animals",
)


@dataclass(frozen=True)
class MixedDiagnostics:
    """The checks of one mixed fit (each NaN/None where the fit was not attempted)."""

    converged: bool | None
    group_variance_on_boundary: bool | None
    residual_variance_on_boundary: bool | None
    hessian_condition: float
    group_variance_relative_se: float
    n_animals_repeated: int


@dataclass(frozen=True)
class RegressionFit:
    """One regression ``response = slope·predictor + intercept``, by OLS and by mixed model.

    The OLS p is the usual t-test; ``slope_ci_low/high`` a cluster-bootstrap interval
    of the OLS slope. The mixed model is statsmodels' REML fit with the animal as
    random intercept; its p-value (``mixed_p_value``) is a parametric bootstrap of the
    likelihood-ratio statistic of ML fits, ``mixed_p_lrt`` the same statistic against
    χ²(1); ``mixed_slope_ci_low/high`` a cluster-bootstrap interval of the REML slope.
    """

    response: str
    predictor: str
    level: str
    n: int
    n_animals: int
    slope: float
    intercept: float
    r_squared: float
    p_value: float
    slope_ci_low: float
    slope_ci_high: float
    mixed_slope: float
    mixed_intercept: float
    mixed_p_value: float
    mixed_p_lrt: float
    mixed_slope_ci_low: float
    mixed_slope_ci_high: float
    mixed_animal_sd: float
    mixed_residual_sd: float
    mixed_status: str
    diagnostics: MixedDiagnostics
    bootstrap_resamples: int

    def equation(self) -> str:
        """The fitted line as text, e.g. ``k̂ = 0.5GR + 2.1``."""
        unit = " [°]" if self.response.endswith("_deg") else ""
        y = PARAMETER_SYMBOLS.get(self.response, self.response)
        x = PARAMETER_SYMBOLS.get(self.predictor, self.predictor)
        sign = "+" if self.intercept >= 0 else "−"
        return f"{y} = {self.slope:.3g}{x} {sign} {abs(self.intercept):.3g}{unit}"


def _statsmodels_mixed_fit(x: np.ndarray, y: np.ndarray, groups: np.ndarray, options):
    """statsmodels' REML fit on standardized data, its diagnostics, and the estimates back in units."""
    # statsmodels (heavy) loads only when the models are fitted; its modules, not its api
    from statsmodels.regression.mixed_linear_model import MixedLM
    from statsmodels.tools.tools import add_constant

    mx, sx = float(np.mean(x)), float(np.std(x))
    my, sy = float(np.mean(y)), float(np.std(y))
    design = add_constant((x - mx) / sx)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = MixedLM((y - my) / sy, design, groups=groups)
        fit = model.fit(reml=True, method=["lbfgs", "powell"])
        hessian = model.hessian(fit.params_object)[0]
    del caught  # statsmodels' chatter (retries, boundary hints) is summarized by the checks
    converged = bool(fit.converged)
    group_var = float(np.asarray(fit.cov_re)[0, 0])
    residual_var = float(fit.scale)
    total = max(group_var + residual_var, 1e-300)
    information = -0.5 * (hessian + hessian.T)
    diagonal = np.diag(information)
    condition = float("inf")
    relative_se = float("inf")
    if np.all(np.isfinite(information)) and np.all(diagonal > 0):
        # scale-free: the information matrix in units of each parameter's curvature
        scaled = information / np.sqrt(np.outer(diagonal, diagonal))
        eigen = np.linalg.eigvalsh(scaled)
        if eigen.min() > 0:
            condition = float(eigen.max() / eigen.min())
            # the Hessian's variance parameter is the ratio between-animal / residual
            # variance (statsmodels profiles the residual variance out); its relative s.e.
            ratio = float(np.asarray(fit.params_object.cov_re)[0, 0])
            ratio_se = float(np.sqrt(np.linalg.inv(information)[-1, -1]))
            relative_se = ratio_se / max(ratio, 1e-300)
    slope = float(fit.fe_params[1]) * sy / sx
    estimates = {
        "slope": slope,
        "intercept": my + sy * float(fit.fe_params[0]) - slope * mx,
        "animal_sd": float(np.sqrt(max(group_var, 0.0))) * sy,
        "residual_sd": float(np.sqrt(max(residual_var, 0.0))) * sy,
    }
    checks = {
        "converged": converged,
        "group": group_var / total < options.variance_boundary_share,
        "residual": residual_var / total < options.variance_boundary_share,
        "condition": condition,
        "relative_se": relative_se,
    }
    return estimates, checks


def fit_regression(
    data: pd.DataFrame,
    response: str,
    predictor: str,
    *,
    level: str,
    options: StatisticsOptions | None = None,
) -> RegressionFit:
    """Ordinary least squares and a random-intercept mixed model of one pair, with diagnostics.

    Parameters
    ----------
    data : DataFrame
        Columns ``response``, ``predictor`` and ``animal_id``; rows with NaN are dropped.
    response, predictor : str
        Column names.
    level : str
        ``"trial"`` or ``"step"``, recorded with the result.
    options : StatisticsOptions, optional
        Bootstrap sizes, seed and diagnostic thresholds (defaults: the default settings').

    Returns
    -------
    RegressionFit
        ``mixed_status`` is ``"ok"`` only if the mixed fit is estimable and passes every
        diagnostic; otherwise the first reason, in the order of :data:`MIXED_STATUSES`:
        ``too_few_points`` (n < 3), ``too_few_animals`` (< 2), ``not_identifiable``
        (one observation per animal: the random intercept is the residual itself; no
        mixed fit), ``failed`` (a linear-algebra error), ``not_converged``,
        ``singular_hessian`` (the log-likelihood's Hessian not negative definite, worse
        conditioned than ``max_hessian_condition``, or flat along the between-animal
        variance: its s.e. above ``max_group_variance_relative_se`` times the estimate), ``boundary`` (the between-animal or
        the residual variance below ``variance_boundary_share`` of the total) and
        ``few_repeated_animals`` (fewer than ``min_animals_with_repeats`` animals with
        ≥ 2 observations). Each check is also a column of :func:`regression_table`. The numbers of a fit that is not ``ok`` are still
        reported, with their status.
    """
    # statsmodels (heavy) loads only when the models are fitted; its modules, not its api
    from statsmodels.regression.linear_model import OLS
    from statsmodels.tools.tools import add_constant

    options = options or StatisticsOptions()
    clean = data[[response, predictor, "animal_id"]].dropna()
    n = len(clean)
    n_animals = int(clean["animal_id"].nunique())
    counts = clean.groupby("animal_id").size()
    n_repeated = int((counts >= 2).sum())
    nan = float("nan")
    values = dict.fromkeys(
        (
            "slope",
            "intercept",
            "r_squared",
            "p_value",
            "slope_ci_low",
            "slope_ci_high",
            "mixed_slope",
            "mixed_intercept",
            "mixed_p_value",
            "mixed_p_lrt",
            "mixed_slope_ci_low",
            "mixed_slope_ci_high",
            "mixed_animal_sd",
            "mixed_residual_sd",
        ),
        nan,
    )
    diagnostics = MixedDiagnostics(None, None, None, nan, nan, n_repeated)
    resamples = 0
    x = clean[predictor].to_numpy(dtype=float)
    y = clean[response].to_numpy(dtype=float)
    if n < 3 or np.std(x) == 0:
        status = "too_few_points"
    else:
        ols = OLS(y, add_constant(x)).fit()
        values.update(
            slope=float(ols.params[1]),
            intercept=float(ols.params[0]),
            r_squared=float(ols.rsquared),
            p_value=float(ols.pvalues[1]),
        )
        sums, labels = _cluster_design(clean, predictor, response)
        rng = _pair_rng(options, response, predictor)
        index = ri.cluster_resample(len(labels), n_resamples=options.bootstrap_resamples, rng=rng)
        resampled = sums.take(index)
        boot_slope, _ = ri.pooled_slope_and_r(resampled)
        low, high, resamples = ri.percentile_interval(boot_slope, level=options.confidence_level)
        values.update(slope_ci_low=low, slope_ci_high=high)
        if n_animals < 2:
            status = "too_few_animals"
        elif n <= n_animals:
            status = "not_identifiable"
        else:
            status = "ok"
            try:
                estimates, checks = _statsmodels_mixed_fit(
                    x, y, clean["animal_id"].astype(str).to_numpy(), options
                )
            except (np.linalg.LinAlgError, ValueError):
                status = "failed"
            else:
                values.update(
                    mixed_slope=estimates["slope"],
                    mixed_intercept=estimates["intercept"],
                    mixed_animal_sd=estimates["animal_sd"],
                    mixed_residual_sd=estimates["residual_sd"],
                )
                diagnostics = MixedDiagnostics(
                    checks["converged"],
                    checks["group"],
                    checks["residual"],
                    checks["condition"],
                    checks["relative_se"],
                    n_repeated,
                )
                if not checks["converged"]:
                    status = "not_converged"
                elif not (
                    checks["condition"] <= options.max_hessian_condition
                    and checks["relative_se"] <= options.max_group_variance_relative_se
                ):
                    status = "singular_hessian"
                elif checks["group"] or checks["residual"]:
                    status = "boundary"
                elif n_repeated < options.min_animals_with_repeats:
                    status = "few_repeated_animals"
                values.update(_mixed_inference(sums, clean, predictor, index, rng, options))
    return RegressionFit(
        response=response,
        predictor=predictor,
        level=level,
        n=n,
        n_animals=n_animals,
        mixed_status=status,
        diagnostics=diagnostics,
        bootstrap_resamples=resamples,
        **values,
    )


def _mixed_inference(sums, clean, predictor, index, rng, options) -> dict:
    """The slope's likelihood-ratio p-values (χ² and parametric bootstrap) and its cluster interval."""
    # SciPy submodules load only when this is called
    from scipy import stats as scipy_stats

    observed = sums.take(np.arange(sums.n.shape[0])[None, :])
    lr = float(ri.likelihood_ratio(observed)[0])
    _, codes = np.unique(clean["animal_id"].astype(str).to_numpy(), return_inverse=True)
    x = clean[predictor].to_numpy(dtype=float)
    simulated = ri.simulate_null(
        observed, x, codes, n_draws=options.parametric_bootstrap_resamples, rng=rng
    )
    lr_null = ri.likelihood_ratio(simulated)
    # a draw's statistic within rounding of the observed one counts as reaching it
    reached = np.sum(lr_null >= lr - 1e-9 * max(lr, 1.0))
    boot = ri.fit_random_intercept(sums.take(index), with_slope=True, reml=True)
    low, high, _ = ri.percentile_interval(boot.slope, level=options.confidence_level)
    return {
        "mixed_p_lrt": float(scipy_stats.chi2.sf(lr, df=1)),
        "mixed_p_value": float((1 + reached) / (1 + len(lr_null))),
        "mixed_slope_ci_low": low,
        "mixed_slope_ci_high": high,
    }


def regression_table(
    trial_table: pd.DataFrame,
    step_table: pd.DataFrame,
    *,
    pairs: tuple[tuple[str, str], ...] = PAPER_REGRESSIONS,
    options: StatisticsOptions | None = None,
) -> pd.DataFrame:
    """Table 2: one linear regression per (response, predictor) pair, OLS beside MixedLM.

    Returns
    -------
    DataFrame
        ``model`` ("k̂–GR"), ``equation``, ``r_squared``, ``p_value``, ``n``, the
        coefficients and the OLS slope's cluster-bootstrap interval, the mixed model's
        ``mixed_slope``, ``mixed_intercept``, ``mixed_p_value`` (parametric bootstrap),
        ``mixed_p_lrt``, its interval, ``mixed_animal_sd``, ``mixed_residual_sd``,
        ``mixed_status`` and its diagnostics (``mixed_converged``,
        ``mixed_group_var_boundary``, ``mixed_residual_var_boundary``,
        ``mixed_hessian_condition``, ``n_animals_repeated``), ``n_animals`` and
        ``bootstrap_resamples`` (the resamples in which the slope was defined); see
        ``data_schemas/regressions.schema.json``.
    """
    rows = []
    for response, predictor in pairs:
        level = _level_of_pair(response, predictor)
        data = _data_for_pair(response, predictor, trial_table, step_table)
        fit = fit_regression(data, response, predictor, level=level, options=options)
        d = fit.diagnostics
        rows.append(
            {
                "model": f"{PARAMETER_SYMBOLS.get(response, response)}–{PARAMETER_SYMBOLS.get(predictor, predictor)}",
                "response": response,
                "predictor": predictor,
                "level": level,
                "equation": fit.equation() if np.isfinite(fit.slope) else "n/a",
                "slope": fit.slope,
                "intercept": fit.intercept,
                "r_squared": fit.r_squared,
                "p_value": fit.p_value,
                "slope_ci_low": fit.slope_ci_low,
                "slope_ci_high": fit.slope_ci_high,
                "n": fit.n,
                "n_animals": fit.n_animals,
                "n_animals_repeated": d.n_animals_repeated,
                "mixed_slope": fit.mixed_slope,
                "mixed_intercept": fit.mixed_intercept,
                "mixed_p_value": fit.mixed_p_value,
                "mixed_p_lrt": fit.mixed_p_lrt,
                "mixed_slope_ci_low": fit.mixed_slope_ci_low,
                "mixed_slope_ci_high": fit.mixed_slope_ci_high,
                "mixed_animal_sd": fit.mixed_animal_sd,
                "mixed_residual_sd": fit.mixed_residual_sd,
                "mixed_status": fit.mixed_status,
                "mixed_converged": d.converged,
                "mixed_group_var_boundary": d.group_variance_on_boundary,
                "mixed_residual_var_boundary": d.residual_variance_on_boundary,
                "mixed_hessian_condition": d.hessian_condition,
                "mixed_group_var_relative_se": d.group_variance_relative_se,
                "bootstrap_resamples": fit.bootstrap_resamples,
            }
        )
    return pd.DataFrame(rows)


def disagreement_notes(regressions: pd.DataFrame, *, significance_level: float = 0.05) -> list[str]:
    """One sentence per regression whose OLS and mixed-model slopes differ in sign or significance."""
    notes = []
    for row in regressions.itertuples():
        if not (np.isfinite(row.slope) and np.isfinite(row.mixed_slope)):
            continue
        sign_differs = np.sign(row.slope) != np.sign(row.mixed_slope)
        ols_significant = row.p_value < significance_level
        mixed_significant = row.mixed_p_value < significance_level
        if not (sign_differs or ols_significant != mixed_significant):
            continue
        what = []
        if sign_differs:
            what.append("sign")
        if ols_significant != mixed_significant:
            what.append(f"significance at {significance_level:g}")
        sentence = (
            f"{row.model}: the OLS slope ({row.slope:+.3g}, p = {format_p(row.p_value)}) and the "
            f"mixed-model slope ({row.mixed_slope:+.3g}, p = {format_p(row.mixed_p_value)}) "
            f"disagree in {' and '.join(what)}"
        )
        if row.mixed_status != "ok":
            sentence += f"; the mixed fit is not trustworthy either (status {row.mixed_status})"
        else:
            sentence += (
                "; the within-animal relation differs from the pooled one, so the OLS "
                "line mixes between-animal differences into the slope"
            )
        notes.append(sentence + ".")
    return notes


def format_p(p_value: float) -> str:
    """p as the paper prints it: ``"< 0.001"`` or three decimals.

    Examples
    --------
    >>> format_p(0.0002), format_p(0.0263)
    ('< 0.001', '0.026')
    """
    if not np.isfinite(p_value):
        return "n/a"
    return "< 0.001" if p_value < 0.001 else f"{p_value:.3f}"


def _number(value: float) -> str:
    return f"{value:.3g}" if np.isfinite(value) else "n/a"


def _interval(low: float, high: float) -> str:
    return f"[{low:.3g}, {high:.3g}]" if np.isfinite(low) and np.isfinite(high) else "n/a"


def regression_display(regressions: pd.DataFrame) -> pd.DataFrame:
    """Table 2's layout (model, equation, r², p, n) with intervals and the mixed-model columns."""
    return pd.DataFrame(
        {
            "Linear model": regressions["model"],
            "Regression's equation": regressions["equation"],
            "r²": regressions["r_squared"].map(lambda v: f"{v:.3f}" if np.isfinite(v) else "n/a"),
            "p-value": regressions["p_value"].map(format_p),
            "n": regressions["n"],
            "slope 95 % CI": [
                _interval(lo, hi)
                for lo, hi in zip(regressions["slope_ci_low"], regressions["slope_ci_high"])
            ],
            "mixed slope": regressions["mixed_slope"].map(_number),
            "mixed 95 % CI": [
                _interval(lo, hi)
                for lo, hi in zip(
                    regressions["mixed_slope_ci_low"], regressions["mixed_slope_ci_high"]
                )
            ],
            "mixed p": regressions["mixed_p_value"].map(format_p),
            "animal s.d.": regressions["mixed_animal_sd"].map(_number),
            "animals (≥ 2 obs.)": [
                f"{a} ({r})"
                for a, r in zip(regressions["n_animals"], regressions["n_animals_repeated"])
            ],
            "mixed status": regressions["mixed_status"],
        }
    )


def correlation_display(correlations: pd.DataFrame) -> pd.DataFrame:
    """Table 1's pairs in long format with their cluster-bootstrap intervals."""
    return pd.DataFrame(
        {
            "pair": [
                f"{PARAMETER_SYMBOLS.get(a, a)}–{PARAMETER_SYMBOLS.get(b, b)}"
                for a, b in zip(correlations["a"], correlations["b"])
            ],
            "r": [
                "n/a" if not np.isfinite(r) else f"{r:.3f}{m}"
                for r, m in zip(correlations["r"], correlations["mark"])
            ],
            "p-value": correlations["p_value"].map(format_p),
            "95 % CI (animals resampled)": [
                _interval(lo, hi)
                for lo, hi in zip(correlations["r_ci_low"], correlations["r_ci_high"])
            ],
            "n": correlations["n"],
            "animals": correlations["n_animals"],
        }
    )


def _require_columns(frame: pd.DataFrame, columns: tuple[str, ...], *, name: str) -> None:
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise DataError(name, f"missing column(s) {', '.join(repr(c) for c in missing)}")


def to_markdown(frame: pd.DataFrame, *, index: bool = False) -> str:
    """A GitHub-flavoured Markdown table (no optional dependency needed).

    With ``index=True`` the index is the first column, headed by the index's name
    (an unnamed index gets an empty header cell: name it, or keep it as a column).
    """
    table = frame.reset_index(names=frame.index.name or "") if index else frame
    header = "| " + " | ".join(str(c) for c in table.columns) + " |"
    rule = "|" + "|".join("---" for _ in table.columns) + "|"
    body = ["| " + " | ".join(str(v) for v in row) + " |" for row in table.itertuples(index=False)]
    return "\n".join([header, rule, *body]) + "\n"


#: The parameters' symbols as LaTeX (math mode), for :func:`latex_text`.
PARAMETER_LATEX: dict[str, str] = {
    "alpha0_deg": r"$\alpha_0$",
    "phi_leg0_deg": r"$\varphi_{\mathrm{leg},0}$",
    "phi0_deg": r"$\varphi_0$",
    "psi": r"$\psi$",
    "k_hat": r"$\hat{k}$",
    "gr": "GR",
}

# Longest first, so that "φleg0" is not read as "φ" followed by "leg0".
_LATEX_SYMBOLS: tuple[tuple[str, str], ...] = tuple(
    sorted(
        ((PARAMETER_SYMBOLS[name], PARAMETER_LATEX[name]) for name in PARAMETER_SYMBOLS),
        key=lambda pair: -len(pair[0]),
    )
)

# Characters the tables use, as LaTeX that pdfLaTeX reads without inputenc or fonts.
_LATEX_CHARACTERS: dict[str, str] = {
    "\\": r"\textbackslash{}",
    "&": r"\&",
    "%": r"\%",
    "_": r"\_",
    "#": r"\#",
    "$": r"\$",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
    "<": r"$<$",
    ">": r"$>$",
    "|": r"$|$",
    "α": r"$\alpha$",
    "φ": r"$\varphi$",
    "ψ": r"$\psi$",
    "ω": r"$\omega$",
    "²": r"$^{2}$",
    "°": r"$^{\circ}$",
    "±": r"$\pm$",
    "≥": r"$\geq$",
    "≤": r"$\leq$",
    "×": r"$\times$",
    "−": r"$-$",
    "–": "--",
    "—": "---",
    "’": "'",
    "\u00a0": "~",
}


def latex_text(value: object) -> str:
    r"""Text as pure-ASCII LaTeX: special characters escaped, the symbols as math macros.

    The parameters' symbols become :data:`PARAMETER_LATEX` (``α0`` → ``$\alpha_0$``), a
    letter with a combining circumflex becomes ``$\hat{x}$``, and the other characters
    of the tables (Greek letters, ², °, ≥, dashes) their macros. A character with no
    LaTeX form here is decomposed (``é`` → ``e``) or, failing that, written as ``?``,
    so the result is always ASCII.

    Examples
    --------
    >>> print(latex_text("φ0 = 7.96GR + 53.8 [°]"))
    $\varphi_0$ = 7.96GR + 53.8 [$^{\circ}$]
    >>> print(latex_text("r² of k̂–GR, 95 % CI"))
    r$^{2}$ of $\hat{k}$--GR, 95 \% CI
    """
    # unicodedata (stdlib) only matters for the rare character outside the table above
    import unicodedata

    text = unicodedata.normalize("NFC", str(value))
    pieces = []
    i = 0
    while i < len(text):
        symbol = next(((s, tex) for s, tex in _LATEX_SYMBOLS if text.startswith(s, i)), None)
        if symbol is not None:
            pieces.append(symbol[1])
            i += len(symbol[0])
            continue
        char = text[i]
        decomposed = unicodedata.normalize("NFD", char)
        if len(decomposed) == 2 and decomposed[1] == "\u0302" and decomposed[0].isascii():
            pieces.append(rf"$\hat{{{decomposed[0]}}}$")  # a precomposed ê, ŷ, ...
        elif i + 1 < len(text) and text[i + 1] == "\u0302" and char.isascii():
            pieces.append(rf"$\hat{{{char}}}$")
            i += 1
        elif char in _LATEX_CHARACTERS:
            pieces.append(_LATEX_CHARACTERS[char])
        elif char.isascii():
            pieces.append(char)
        else:
            ascii_form = decomposed.encode("ascii", "ignore").decode("ascii")
            pieces.append(ascii_form if ascii_form else "?")
        i += 1
    return "".join(pieces)


def to_latex(frame: pd.DataFrame, *, index: bool = False, caption: str = "") -> str:
    r"""A LaTeX ``table`` float: a booktabs ``tabular`` in pure ASCII (see :func:`latex_text`).

    It needs ``\usepackage{booktabs}`` in the document's preamble and nothing else
    (no ``inputenc``, no Unicode fonts). Columns of numbers are right-aligned, the
    others left-aligned.

    Parameters
    ----------
    frame : DataFrame
        Its column names are the header row.
    index : bool
        Also write the index as the first column (headed by the index's name).
    caption : str
        The float's caption (LaTeX numbers it: leave out a leading "Table N.").
    """
    table = frame.reset_index(names=frame.index.name or "") if index else frame
    align = "".join("r" if pd.api.types.is_numeric_dtype(table[c]) else "l" for c in table.columns)
    lines = [
        "% groundrun table; needs \\usepackage{booktabs}",
        r"\begin{table}",
        r"\centering",
    ]
    if caption:
        lines.append(rf"\caption{{{latex_text(caption)}}}")
    lines.append(r"\begin{tabular}{" + align + "}")
    lines.append(r"\toprule")
    lines.append(" & ".join(latex_text(c) for c in table.columns) + r" \\")
    lines.append(r"\midrule")
    for row in table.itertuples(index=False):
        lines.append(" & ".join(latex_text(v) for v in row) + r" \\")
    lines += [r"\bottomrule", r"\end{tabular}", r"\end{table}"]
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class StatisticsResult:
    """Everything :func:`compute_statistics` derives from a results folder's tables.

    Attributes
    ----------
    trial_table, step_table : DataFrame
        The data of the correlations and regressions (:func:`trial_level_table`,
        :func:`step_level_table`).
    correlations : DataFrame
        Table 1 in long format, numbers (:func:`correlation_table`).
    correlation_matrix : DataFrame
        Table 1 as a float matrix of r (:func:`correlation_matrix`).
    regressions : DataFrame
        Table 2 with the mixed models, numbers (:func:`regression_table`).
    options : StatisticsOptions
    """

    trial_table: pd.DataFrame
    step_table: pd.DataFrame
    correlations: pd.DataFrame
    correlation_matrix: pd.DataFrame
    regressions: pd.DataFrame
    options: StatisticsOptions = StatisticsOptions()

    @property
    def table1(self) -> pd.DataFrame:
        """Table 1's printed layout, strings with significance marks (:func:`correlation_matrix_display`)."""
        return correlation_matrix_display(self.correlations)

    @property
    def table2(self) -> pd.DataFrame:
        """Table 2's printed layout, strings (:func:`regression_display`)."""
        return regression_display(self.regressions)


def compute_statistics(
    steps: pd.DataFrame,
    trials: pd.DataFrame,
    *,
    pairs: tuple[tuple[str, str], ...] = PAPER_REGRESSIONS,
    accepted_only: bool = True,
    options: StatisticsOptions | None = None,
) -> StatisticsResult:
    """Table 1 and Table 2 (with mixed models and bootstrap intervals) from the steps and trials tables.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> gr = rng.uniform(0.8, 2.0, 12)
    >>> trials = pd.DataFrame({"trial_id": [f"T{i}" for i in range(6)], "animal_id": ["A", "B"] * 3,
    ...     "alpha0_deg": rng.normal(57, 3, 6), "phi_leg0_deg": rng.normal(60, 5, 6),
    ...     "phi0_deg": rng.normal(65, 5, 6), "accepted": True})
    >>> steps = pd.DataFrame({"trial_id": np.repeat(trials.trial_id.to_numpy(), 2), "k_hat": 1.2 * gr + 3.2,
    ...     "psi": 0.27 * gr + 0.88, "gr": gr})
    >>> result = compute_statistics(steps, trials)
    >>> row = result.regressions.set_index("model").loc["k̂–GR"]
    >>> round(float(row.slope), 6), int(row.n), row.mixed_status != "ok"
    (1.2, 12, True)
    """
    options = options or StatisticsOptions()
    trial_table = trial_level_table(steps, trials, accepted_only=accepted_only)
    step_table = step_level_table(steps, trials, accepted_only=accepted_only)
    correlations = correlation_table(trial_table, step_table, options=options)
    return StatisticsResult(
        trial_table=trial_table,
        step_table=step_table,
        correlations=correlations,
        correlation_matrix=correlation_matrix(correlations),
        regressions=regression_table(trial_table, step_table, pairs=pairs, options=options),
        options=options,
    )


def mixed_model_note(options: StatisticsOptions) -> str:
    """What Table 2's mixed-model columns, statuses and intervals mean."""
    return (
        "Mixed models: each regression refitted with the animal as a random intercept "
        "(statsmodels MixedLM, REML). Trials of one bird are not independent; where birds differ "
        "in their mean, the OLS slope mixes within-bird and between-bird variation and its "
        "p-value overstates the evidence. The mixed p is a parametric bootstrap "
        f"({options.parametric_bootstrap_resamples} data sets from the fit without the slope) of "
        "the likelihood-ratio statistic of ML fits, not a Wald z-test. The intervals are "
        f"{100 * options.confidence_level:g} % percentile intervals over "
        f"{options.bootstrap_resamples} cluster-bootstrap resamples of the animals (seed "
        f"{options.seed}); they include the scatter between trials and between animals, not the "
        "measurement uncertainty of each trial's parameters, and with few animals they are "
        "coarse (there are few distinct resamples). Status other than 'ok': "
        "'few_repeated_animals' — fewer than "
        f"{options.min_animals_with_repeats} animals with two or more observations; "
        "'boundary' — the between-animal or the residual variance estimated at zero; "
        "'singular_hessian' — the likelihood is flat in some direction (a standard error "
        "would be meaningless); 'not_converged'; 'not_identifiable' — one observation per "
        "animal. The numbers of such a fit are shown but are not evidence."
    )


def write_statistics(result: StatisticsResult, out_dir, *, fmt_digits: int = 3) -> list:
    """Write Table 1 and Table 2 as CSV, Markdown and LaTeX into ``out_dir`` (atomically).

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    out = Path(out_dir)
    written = [
        write_csv_atomic(out / "correlations.csv", result.correlations),
        write_csv_atomic(out / "regressions.csv", result.regressions),
        write_csv_atomic(out / "table1_correlations.csv", result.table1),
    ]
    n_trials = len(result.trial_table)
    n_steps = len(result.step_table)
    n_animals = result.trial_table["animal_id"].nunique()
    # LaTeX numbers its captions itself: the .tex files get the text without "Table N. ".
    caption1 = (
        f"Pearson correlations between model-based parameters (*: p < 0.05; **: p < 0.01). "
        f"n = {n_trials} trials from {n_animals} animals (GR–k̂: n = {n_steps} stances; otherwise "
        "two-step means of GR, k̂ and ψ)."
    )
    caption2 = "Linear regressions (OLS) beside mixed models with animal as random intercept."
    table1 = result.table1
    display = result.table2
    notes = disagreement_notes(
        result.regressions, significance_level=result.options.significance_level
    )
    table1_intervals = (
        f"{100 * result.options.confidence_level:g} % intervals: percentiles of r over "
        f"{result.options.bootstrap_resamples} cluster-bootstrap resamples of the animals "
        "(seed "
        f"{result.options.seed}). The p-values treat every row as independent; the intervals do not."
    )
    written.append(
        write_text_atomic(
            out / "table1_correlations.md",
            "Table 1. "
            + caption1
            + "\n\n"
            + to_markdown(table1)
            + "\n"
            + table1_intervals
            + "\n\n"
            + to_markdown(correlation_display(result.correlations)),
        )
    )
    written.append(
        write_text_atomic(
            out / "table1_correlations.tex",
            to_latex(table1, caption=caption1),
        )
    )
    written.append(
        write_text_atomic(
            out / "table2_regressions.md",
            "Table 2. "
            + caption2
            + "\n\n"
            + to_markdown(display)
            + "".join(f"\n{note}\n" for note in notes)
            + "\n"
            + mixed_model_note(result.options)
            + "\n",
        )
    )
    written.append(
        write_text_atomic(out / "table2_regressions.tex", to_latex(display, caption=caption2))
    )
    return written

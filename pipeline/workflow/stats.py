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
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.errors import DataError
from pipeline.fileio import write_csv_atomic, write_text_atomic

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
) -> pd.DataFrame:
    """Pearson correlations for every pair of ``parameters`` (long format).

    Parameters
    ----------
    trial_table, step_table : DataFrame
        From :func:`trial_level_table` and :func:`step_level_table`.
    parameters : tuple of str
        Column names, in the order of Table 1.

    Returns
    -------
    DataFrame
        One row per unordered pair: ``a``, ``b``, ``level`` ("trial" or "step"),
        ``n``, ``r``, ``p_value``, ``mark``.
    """
    # SciPy submodules load only when this is called
    from scipy import stats as scipy_stats

    rows = []
    for i, a in enumerate(parameters):
        for b in parameters[i + 1 :]:
            data = _data_for_pair(a, b, trial_table, step_table)
            n = len(data)
            if n >= 3 and data[a].std() > 0 and data[b].std() > 0:
                result = scipy_stats.pearsonr(data[a], data[b])
                r, p = float(result.statistic), float(result.pvalue)
            else:
                r, p = float("nan"), float("nan")
            rows.append(
                {
                    "a": a,
                    "b": b,
                    "level": _level_of_pair(a, b),
                    "n": n,
                    "r": r,
                    "p_value": p,
                    "mark": significance_mark(p),
                }
            )
    return pd.DataFrame(rows, columns=["a", "b", "level", "n", "r", "p_value", "mark"])


def correlation_matrix(
    correlations: pd.DataFrame, *, parameters: tuple[str, ...] = tuple(PARAMETER_LABELS)
) -> pd.DataFrame:
    """Table 1's layout: a symmetric matrix of ``r`` with significance marks, as strings."""
    labels = [PARAMETER_LABELS.get(p, p) for p in parameters]
    matrix = pd.DataFrame(
        "", index=labels, columns=[PARAMETER_SYMBOLS.get(p, p) for p in parameters]
    )
    for i in range(len(parameters)):
        matrix.iloc[i, i] = "1"
    index = {p: i for i, p in enumerate(parameters)}
    for row in correlations.itertuples():
        if row.a not in index or row.b not in index:
            continue
        text = "n/a" if not np.isfinite(row.r) else f"{row.r:.3f}{row.mark}"
        matrix.iloc[index[row.a], index[row.b]] = text
        matrix.iloc[index[row.b], index[row.a]] = text
    return matrix


@dataclass(frozen=True)
class RegressionFit:
    """One regression ``response = slope·predictor + intercept``, by OLS and by mixed model."""

    response: str
    predictor: str
    level: str
    n: int
    n_animals: int
    slope: float
    intercept: float
    r_squared: float
    p_value: float
    mixed_slope: float
    mixed_intercept: float
    mixed_p_value: float
    mixed_animal_sd: float
    mixed_status: str

    def equation(self) -> str:
        unit = " [°]" if self.response.endswith("_deg") else ""
        y = PARAMETER_SYMBOLS.get(self.response, self.response)
        x = PARAMETER_SYMBOLS.get(self.predictor, self.predictor)
        sign = "+" if self.intercept >= 0 else "−"
        return f"{y} = {self.slope:.3g}{x} {sign} {abs(self.intercept):.3g}{unit}"


def fit_regression(
    data: pd.DataFrame, response: str, predictor: str, *, level: str
) -> RegressionFit:
    """Ordinary least squares and a random-intercept mixed model of one pair.

    Parameters
    ----------
    data : DataFrame
        Columns ``response``, ``predictor`` and ``animal_id``; rows with NaN are dropped.
    response, predictor : str
        Column names.
    level : str
        ``"trial"`` or ``"step"``, recorded with the result.

    Returns
    -------
    RegressionFit
        The OLS slope, intercept, r² and p (of the slope), and the MixedLM slope,
        intercept, p and the animal random-intercept s.d.; ``mixed_status`` is
        ``"ok"``, ``"not_converged"``, ``"singular"`` (no between-animal variance
        estimable), ``"not_identifiable"`` (one observation per animal, so the
        random intercept cannot be told from the residual) or ``"too_few_animals"``.
        The mixed p-value is a Wald z-test, optimistic with as few animals as a
        typical study has (the paper's 4).
    """
    # statsmodels (heavy) loads only when the models are fitted
    import statsmodels.api as sm

    clean = data[[response, predictor, "animal_id"]].dropna()
    n = len(clean)
    n_animals = int(clean["animal_id"].nunique())
    nan = float("nan")
    if n < 3:
        return RegressionFit(
            response,
            predictor,
            level,
            n,
            n_animals,
            nan,
            nan,
            nan,
            nan,
            nan,
            nan,
            nan,
            nan,
            "too_few_points",
        )
    x = sm.add_constant(clean[predictor].to_numpy(dtype=float))
    y = clean[response].to_numpy(dtype=float)
    ols = sm.OLS(y, x).fit()
    slope, intercept = float(ols.params[1]), float(ols.params[0])
    mixed = (nan, nan, nan, nan)
    status = "too_few_animals"
    if n_animals >= 2 and n <= n_animals:
        # one observation per animal: the random intercept is the residual itself
        status = "not_identifiable"
    elif n_animals >= 2:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                model = sm.MixedLM(y, x, groups=clean["animal_id"].astype(str).to_numpy())
                fit = model.fit(reml=True, method=["lbfgs", "powell"])
                animal_var = float(np.asarray(fit.cov_re)[0, 0])
                mixed = (
                    float(fit.fe_params[1]),
                    float(fit.fe_params[0]),
                    float(fit.pvalues[1]),
                    float(np.sqrt(max(animal_var, 0.0))),
                )
                converged = bool(getattr(fit, "converged", True))
                status = "ok" if converged else "not_converged"
                if animal_var <= 1e-12 * max(float(np.var(y)), 1e-300):
                    status = "singular"
            except (np.linalg.LinAlgError, ValueError):
                status = "singular"
        del caught  # statsmodels' convergence chatter is summarized by mixed_status
    return RegressionFit(
        response,
        predictor,
        level,
        n,
        n_animals,
        slope,
        intercept,
        float(ols.rsquared),
        float(ols.pvalues[1]),
        *mixed,
        status,
    )


def regression_table(
    trial_table: pd.DataFrame,
    step_table: pd.DataFrame,
    *,
    pairs: tuple[tuple[str, str], ...] = PAPER_REGRESSIONS,
) -> pd.DataFrame:
    """Table 2: one linear regression per (response, predictor) pair, OLS beside MixedLM.

    Returns
    -------
    DataFrame
        ``model`` ("k̂–GR"), ``equation``, ``r_squared``, ``p_value``, ``n``, the
        coefficients, and the mixed model's ``mixed_slope``, ``mixed_intercept``,
        ``mixed_p_value``, ``mixed_animal_sd``, ``mixed_status``, ``n_animals``.
    """
    rows = []
    for response, predictor in pairs:
        level = _level_of_pair(response, predictor)
        data = _data_for_pair(response, predictor, trial_table, step_table)
        fit = fit_regression(data, response, predictor, level=level)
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
                "n": fit.n,
                "n_animals": fit.n_animals,
                "mixed_slope": fit.mixed_slope,
                "mixed_intercept": fit.mixed_intercept,
                "mixed_p_value": fit.mixed_p_value,
                "mixed_animal_sd": fit.mixed_animal_sd,
                "mixed_status": fit.mixed_status,
            }
        )
    return pd.DataFrame(rows)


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


def regression_display(regressions: pd.DataFrame) -> pd.DataFrame:
    """Table 2's layout (model, equation, r², p, n) with the mixed-model columns beside it."""
    return pd.DataFrame(
        {
            "Linear model": regressions["model"],
            "Regression's equation": regressions["equation"],
            "r²": regressions["r_squared"].map(lambda v: f"{v:.3f}" if np.isfinite(v) else "n/a"),
            "p-value": regressions["p_value"].map(format_p),
            "n": regressions["n"],
            "mixed slope": regressions["mixed_slope"].map(
                lambda v: f"{v:.3g}" if np.isfinite(v) else "n/a"
            ),
            "mixed p": regressions["mixed_p_value"].map(format_p),
            "animal s.d.": regressions["mixed_animal_sd"].map(
                lambda v: f"{v:.3g}" if np.isfinite(v) else "n/a"
            ),
            "animals": regressions["n_animals"],
            "mixed status": regressions["mixed_status"],
        }
    )


def _require_columns(frame: pd.DataFrame, columns: tuple[str, ...], *, name: str) -> None:
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise DataError(name, f"missing column(s) {', '.join(repr(c) for c in missing)}")


def to_markdown(frame: pd.DataFrame, *, index: bool = False) -> str:
    """A GitHub-flavoured Markdown table (no optional dependency needed)."""
    table = frame.reset_index() if index else frame
    header = "| " + " | ".join(str(c) for c in table.columns) + " |"
    rule = "|" + "|".join("---" for _ in table.columns) + "|"
    body = ["| " + " | ".join(str(v) for v in row) + " |" for row in table.itertuples(index=False)]
    return "\n".join([header, rule, *body]) + "\n"


def to_latex(frame: pd.DataFrame, *, index: bool = False, caption: str = "") -> str:
    """A plain LaTeX tabular (booktabs rules), escaping LaTeX's special characters."""

    def escape(value: object) -> str:
        text = str(value)
        for char, replacement in (
            ("\\", r"\textbackslash{}"),
            ("&", r"\&"),
            ("%", r"\%"),
            ("_", r"\_"),
            ("#", r"\#"),
        ):
            text = text.replace(char, replacement)
        return text

    table = frame.reset_index() if index else frame
    lines = [r"\begin{table}", r"\centering"]
    if caption:
        lines.append(rf"\caption{{{escape(caption)}}}")
    lines.append(r"\begin{tabular}{" + "l" * len(table.columns) + "}")
    lines.append(r"\toprule")
    lines.append(" & ".join(escape(c) for c in table.columns) + r" \\")
    lines.append(r"\midrule")
    for row in table.itertuples(index=False):
        lines.append(" & ".join(escape(v) for v in row) + r" \\")
    lines += [r"\bottomrule", r"\end{tabular}", r"\end{table}"]
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class StatisticsResult:
    """Everything :func:`compute_statistics` derives from a results folder's tables."""

    trial_table: pd.DataFrame
    step_table: pd.DataFrame
    correlations: pd.DataFrame
    correlation_matrix: pd.DataFrame
    regressions: pd.DataFrame


def compute_statistics(
    steps: pd.DataFrame,
    trials: pd.DataFrame,
    *,
    pairs: tuple[tuple[str, str], ...] = PAPER_REGRESSIONS,
    accepted_only: bool = True,
) -> StatisticsResult:
    """Table 1 and Table 2 (with mixed models) from the steps and trials tables.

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
    >>> round(float(row.slope), 6), int(row.n)
    (1.2, 12)
    """
    trial_table = trial_level_table(steps, trials, accepted_only=accepted_only)
    step_table = step_level_table(steps, trials, accepted_only=accepted_only)
    correlations = correlation_table(trial_table, step_table)
    return StatisticsResult(
        trial_table=trial_table,
        step_table=step_table,
        correlations=correlations,
        correlation_matrix=correlation_matrix(correlations),
        regressions=regression_table(trial_table, step_table, pairs=pairs),
    )


MIXED_MODEL_NOTE = (
    "Mixed models: each regression refitted with the animal as a random intercept "
    "(statsmodels MixedLM, REML). Trials of one bird are not independent; where birds differ "
    "in their mean, the OLS slope mixes within-bird and between-bird variation and its p-value "
    "overstates the evidence. A 'singular' status means no between-animal variance was "
    "estimable (the mixed slope then equals the OLS slope); 'not_identifiable' means one observation "
    "per animal. The mixed p-value is a Wald z-test and is optimistic with few animals."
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
        write_csv_atomic(out / "table1_correlations.csv", result.correlation_matrix, index=True),
    ]
    n_trials = len(result.trial_table)
    n_steps = len(result.step_table)
    n_animals = result.trial_table["animal_id"].nunique()
    caption1 = (
        f"Table 1. Pearson correlations between model-based parameters (*: p < 0.05; **: p < 0.01). "
        f"n = {n_trials} trials from {n_animals} animals (GR–k̂: n = {n_steps} stances; otherwise "
        "two-step means of GR, k̂ and ψ)."
    )
    caption2 = (
        "Table 2. Linear regressions (OLS) beside mixed models with animal as random intercept."
    )
    display = regression_display(result.regressions)
    written.append(
        write_text_atomic(
            out / "table1_correlations.md",
            caption1 + "\n\n" + to_markdown(result.correlation_matrix, index=True),
        )
    )
    written.append(
        write_text_atomic(
            out / "table1_correlations.tex",
            to_latex(result.correlation_matrix, index=True, caption=caption1),
        )
    )
    written.append(
        write_text_atomic(
            out / "table2_regressions.md",
            caption2 + "\n\n" + to_markdown(display) + "\n" + MIXED_MODEL_NOTE + "\n",
        )
    )
    written.append(
        write_text_atomic(out / "table2_regressions.tex", to_latex(display, caption=caption2))
    )
    return written


def read_results_table(path: Path) -> pd.DataFrame:
    """Read one of the pipeline's CSV tables, with a one-line error if it is missing or malformed."""
    if not path.is_file():
        raise DataError(path, "not found (run `groundrun process` or `groundrun run` first)")
    try:
        return pd.read_csv(path)
    except (pd.errors.ParserError, UnicodeDecodeError, pd.errors.EmptyDataError) as exc:
        raise DataError(path, f"not a readable CSV table ({str(exc).splitlines()[0]})") from None

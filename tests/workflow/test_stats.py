"""Statistics: Table 1 correlations and Table 2 regressions against independent computations."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pipeline.workflow import stats


def _paper_like_tables(seed: int = 1, n_animals: int = 4, trials_per_animal: int = 5):
    """Trials whose parameters follow Table 2's regressions with known scatter."""
    rng = np.random.default_rng(seed)
    trial_rows, step_rows = [], []
    for a in range(n_animals):
        for t in range(trials_per_animal):
            trial_id = f"A{a}T{t}"
            gr_steps = rng.uniform(0.9, 2.0) + rng.normal(0, 0.05, 2)
            gr_mean = gr_steps.mean()
            step_rows += [
                {
                    "trial_id": trial_id,
                    "step": s + 1,
                    "gr": g,
                    "k_hat": 1.21 * g + 3.24 + rng.normal(0, 0.4),
                    "psi": 0.27 * g + 0.883 + rng.normal(0, 0.05),
                }
                for s, g in enumerate(gr_steps)
            ]
            phi_leg0 = 15.46 * gr_mean + 38.4 + rng.normal(0, 2)
            trial_rows.append(
                {
                    "trial_id": trial_id,
                    "animal_id": f"A{a}",
                    "alpha0_deg": rng.normal(57.6, 3.4),
                    "phi_leg0_deg": phi_leg0,
                    "phi0_deg": 10.12 * gr_mean + 49.2 + rng.normal(0, 1.5),
                    "accepted": t != 0 or a != 0,  # one rejected trial must be left out
                }
            )
    return pd.DataFrame(step_rows), pd.DataFrame(trial_rows)


def test_trial_level_table_uses_two_step_means_and_only_accepted_trials():
    steps, trials = _paper_like_tables()
    table = stats.trial_level_table(steps, trials)
    assert "A0T0" not in set(table.trial_id)
    assert len(table) == len(trials) - 1
    expected = steps[steps.trial_id == "A1T2"][["k_hat", "psi", "gr"]].mean()
    row = table.set_index("trial_id").loc["A1T2"]
    np.testing.assert_allclose(
        row[["k_hat", "psi", "gr"]].to_numpy(dtype=float), expected.to_numpy(), rtol=1e-12
    )


def test_correlations_match_numpy_and_use_stances_only_for_gr_k_hat():
    steps, trials = _paper_like_tables()
    result = stats.compute_statistics(steps, trials)
    corr = result.correlations.set_index(["a", "b"])
    gr_k = corr.loc[("k_hat", "gr")]
    accepted_steps = result.step_table
    assert gr_k.level == "step" and gr_k.n == len(accepted_steps)
    assert gr_k.r == pytest.approx(
        np.corrcoef(accepted_steps.k_hat, accepted_steps.gr)[0, 1], abs=1e-12
    )
    phi = corr.loc[("phi0_deg", "gr")]
    assert phi.level == "trial" and phi.n == len(result.trial_table)
    assert phi.r == pytest.approx(
        np.corrcoef(result.trial_table.phi0_deg, result.trial_table.gr)[0, 1], abs=1e-12
    )
    assert phi.mark == "**"  # a strong built-in relation over 19 trials


def test_correlation_matrix_is_a_symmetric_float_matrix_of_the_long_table_r():
    steps, trials = _paper_like_tables()
    result = stats.compute_statistics(steps, trials)
    matrix = result.correlation_matrix
    assert all(pd.api.types.is_float_dtype(t) for t in matrix.dtypes)
    assert list(matrix.index) == list(matrix.columns) == list(stats.PARAMETER_LABELS)
    values = matrix.to_numpy()
    np.testing.assert_array_equal(np.diag(values), 1.0)
    np.testing.assert_array_equal(values, values.T)
    for row in result.correlations.itertuples():
        assert matrix.loc[row.a, row.b] == row.r
    # it is the numeric table an analyst computes with
    assert matrix.loc["phi0_deg", "gr"] == pytest.approx(
        np.corrcoef(result.trial_table.phi0_deg, result.trial_table.gr)[0, 1], abs=1e-12
    )


def test_table1_display_shows_r_with_marks_and_n_a_where_r_is_undefined():
    correlations = pd.DataFrame(
        {"a": ["psi", "psi"], "b": ["k_hat", "gr"], "r": [0.9771, np.nan], "mark": ["**", ""]}
    )
    display = stats.correlation_matrix_display(correlations, parameters=("psi", "k_hat", "gr"))
    assert list(display.columns) == ["Parameter", "ψ", "k̂", "GR"]
    assert list(display["Parameter"]) == [stats.PARAMETER_LABELS[p] for p in ("psi", "k_hat", "gr")]
    rows = display.set_index("Parameter")
    assert rows.loc["Leg compression (ψ)", "k̂"] == "0.977**"
    assert rows.loc["Dimensionless stiffness (k̂)", "ψ"] == "0.977**"
    assert rows.loc["Leg compression (ψ)", "GR"] == "n/a"
    assert rows.loc["Dimensionless speed (GR)", "GR"] == "1"
    assert rows.loc["Dimensionless stiffness (k̂)", "GR"] == "n/a"  # pair absent from the table


def test_table1_files_have_a_named_first_header_cell_and_no_index_column(tmp_path):
    steps, trials = _paper_like_tables()
    stats.write_statistics(stats.compute_statistics(steps, trials), tmp_path)
    header = ["Parameter", "α0", "φleg0", "φ0", "ψ", "k̂", "GR"]
    csv = pd.read_csv(tmp_path / "table1_correlations.csv", dtype=str)
    assert list(csv.columns) == header
    assert len(csv) == 6 and csv.iloc[0, 0] == "Angle of attack (α0)"
    md_lines = (tmp_path / "table1_correlations.md").read_text().splitlines()
    md_header = next(line for line in md_lines if line.startswith("| "))
    assert [cell.strip() for cell in md_header.strip("|").split("|")] == header
    tex = (tmp_path / "table1_correlations.tex").read_text()
    tex_header = tex.split(r"\toprule")[1].split(r"\midrule")[0].strip()
    assert tex_header.startswith("Parameter & ")
    assert "index" not in tex_header and not tex_header.startswith("&")


def test_markdown_of_an_unnamed_index_has_no_invented_header():
    frame = pd.DataFrame({"x": [1, 2]}, index=pd.Index(["a", "b"], name="name"))
    assert stats.to_markdown(frame, index=True).splitlines()[0] == "| name | x |"
    assert "index" not in stats.to_markdown(frame.rename_axis(None), index=True)


def test_regressions_recover_the_generating_slopes_and_match_polyfit():
    steps, trials = _paper_like_tables(seed=3, n_animals=6, trials_per_animal=8)
    result = stats.compute_statistics(steps, trials)
    table = result.regressions.set_index("model")
    assert len(table) == len(stats.PAPER_REGRESSIONS)
    k = table.loc["k̂–GR"]
    slope, intercept = np.polyfit(result.step_table.gr, result.step_table.k_hat, 1)
    assert k.slope == pytest.approx(slope, rel=1e-10) and k.intercept == pytest.approx(
        intercept, rel=1e-10
    )
    assert k.slope == pytest.approx(1.21, abs=0.3)
    phi = table.loc["φ0–GR"]
    assert phi.slope == pytest.approx(10.12, abs=1.5)
    assert 0 < phi.r_squared <= 1 and phi.p_value < 1e-3


def test_mixed_model_removes_between_animal_confounding_that_biases_ols():
    # Within each animal y rises with slope 1 in x; animals with larger x have much
    # lower y (a between-animal effect). OLS mixes the two; the random intercept does not.
    rng = np.random.default_rng(7)
    rows = []
    for a in range(8):
        x_centre = a * 1.0
        offset = -3.0 * x_centre
        for _ in range(12):
            x = x_centre + rng.uniform(-0.5, 0.5)
            rows.append({"animal_id": f"A{a}", "x": x, "y": 1.0 * x + offset + rng.normal(0, 0.05)})
    data = pd.DataFrame(rows).rename(columns={"x": "gr", "y": "k_hat"})
    fit = stats.fit_regression(data, "k_hat", "gr", level="step")
    assert fit.slope < 0  # OLS is dominated by the between-animal trend
    assert fit.mixed_status in {"ok", "not_converged"}
    assert fit.mixed_slope == pytest.approx(1.0, abs=0.1)
    assert fit.mixed_animal_sd > 1.0


def test_outputs_are_written_as_csv_markdown_and_latex(tmp_path):
    steps, trials = _paper_like_tables()
    written = stats.write_statistics(stats.compute_statistics(steps, trials), tmp_path)
    names = {p.name for p in written}
    assert {
        "table1_correlations.md",
        "table1_correlations.tex",
        "table2_regressions.md",
        "table2_regressions.tex",
        "regressions.csv",
    } <= names
    md = (tmp_path / "table2_regressions.md").read_text()
    assert "k̂–GR" in md and "MixedLM" in md
    tex = (tmp_path / "table2_regressions.tex").read_text()
    assert r"\begin{tabular}" in tex and r"\toprule" in tex
    back = pd.read_csv(tmp_path / "regressions.csv")
    assert list(back.model) == [m for m in back.model] and len(back) == 8


def test_missing_column_is_a_data_error_naming_it():
    steps, trials = _paper_like_tables()
    with pytest.raises(stats.DataError, match="phi0_deg"):
        stats.compute_statistics(steps, trials.drop(columns="phi0_deg"))


def test_mixed_model_is_not_identifiable_with_one_observation_per_animal():
    data = pd.DataFrame(
        {
            "animal_id": ["A", "B", "C", "D"],
            "gr": [1.0, 1.4, 1.7, 2.0],
            "k_hat": [4.4, 4.9, 5.3, 5.6],
        }
    )
    fit = stats.fit_regression(data, "k_hat", "gr", level="trial")
    assert fit.mixed_status == "not_identifiable"
    assert np.isnan(fit.mixed_slope) and np.isfinite(fit.slope)


def test_mixed_fit_with_two_repeated_animals_is_not_ok_and_says_why():
    # the bundled examples' shape: 6 trials, 4 animals, two of them with one trial only
    data = pd.DataFrame(
        {
            "animal_id": ["A", "B", "C", "D", "A", "B"],
            "gr": [1.658197, 1.773059, 2.149920, 1.219272, 1.738321, 1.687732],
            "psi": [1.604769, 1.311072, 1.596504, 1.250414, 1.585113, 1.332988],
        }
    )
    fit = stats.fit_regression(data, "psi", "gr", level="trial")
    # one within-animal degree of freedom is left for the residual, which the REML fit
    # drives to zero; that is what made the Wald p-value 0.0
    assert fit.mixed_status == "boundary"
    assert fit.diagnostics.residual_variance_on_boundary
    assert fit.diagnostics.n_animals_repeated == 2
    assert 0 < fit.mixed_p_value <= 1 and fit.mixed_p_value >= 1 / 1000


def test_mixed_fit_of_well_posed_data_is_ok_with_its_checks_recorded():
    rng = np.random.default_rng(11)
    groups = np.repeat(np.arange(10), 6)
    x = rng.normal(size=60) + rng.normal(size=10)[groups]
    y = 2.0 + 0.8 * x + rng.normal(0, 1.0, 10)[groups] + rng.normal(0, 0.5, 60)
    data = pd.DataFrame({"animal_id": groups.astype(str), "gr": x, "k_hat": y})
    fit = stats.fit_regression(data, "k_hat", "gr", level="step")
    assert fit.mixed_status == "ok"
    assert fit.diagnostics.converged and not fit.diagnostics.group_variance_on_boundary
    assert fit.mixed_slope_ci_low < 0.8 < fit.mixed_slope_ci_high
    assert fit.slope_ci_low < fit.slope < fit.slope_ci_high
    assert fit.mixed_p_value < 0.01 and fit.mixed_p_lrt < 0.01


def test_mixed_fit_with_no_between_animal_variance_is_on_its_boundary():
    rng = np.random.default_rng(12)
    groups = np.repeat(np.arange(8), 6)
    x = rng.normal(size=48)
    y = 0.5 * x + rng.normal(0, 1.0, 48)
    y -= np.bincount(groups, y - 0.5 * x)[groups] / 6  # every animal's mean residual is 0
    data = pd.DataFrame({"animal_id": groups.astype(str), "gr": x, "k_hat": y})
    fit = stats.fit_regression(data, "k_hat", "gr", level="step")
    # at the boundary the likelihood is also flat: either check may fail first
    assert fit.mixed_status in {"boundary", "singular_hessian"}
    assert fit.diagnostics.group_variance_on_boundary


def test_bootstraps_are_reproducible_with_the_seed_and_change_with_it():
    rng = np.random.default_rng(13)
    groups = np.repeat(np.arange(6), 4)
    x = rng.normal(size=24)
    data = pd.DataFrame(
        {
            "animal_id": groups.astype(str),
            "gr": x,
            "k_hat": x + rng.normal(size=6)[groups] + rng.normal(size=24),
        }
    )
    first = stats.fit_regression(data, "k_hat", "gr", level="step")
    again = stats.fit_regression(data, "k_hat", "gr", level="step")
    other = stats.fit_regression(
        data, "k_hat", "gr", level="step", options=stats.StatisticsOptions(seed=1)
    )
    assert (first.slope_ci_low, first.mixed_p_value) == (again.slope_ci_low, again.mixed_p_value)
    assert first.slope_ci_low != other.slope_ci_low


def test_disagreement_between_ols_and_mixed_slopes_is_written_as_a_sentence(tmp_path):
    # confounded data as above: OLS slope negative, within-animal slope positive
    rng = np.random.default_rng(7)
    animals = np.repeat(np.arange(8), 12)
    gr = animals + rng.uniform(-0.5, 0.5, animals.size)
    k_hat = gr - 3.0 * animals + rng.normal(0, 0.3, animals.size)
    regressions = stats.regression_table(
        pd.DataFrame(),
        pd.DataFrame({"animal_id": animals.astype(str), "gr": gr, "k_hat": k_hat}),
        pairs=(("k_hat", "gr"),),
    )
    notes = stats.disagreement_notes(regressions)
    assert len(notes) == 1 and "disagree in sign" in notes[0]


def test_latex_text_writes_the_symbols_as_math_macros_in_ascii():
    assert stats.latex_text("α0") == r"$\alpha_0$"
    assert stats.latex_text("φ0 = 0.49φleg0 + 35.4 [°]") == (
        r"$\varphi_0$ = 0.49$\varphi_{\mathrm{leg},0}$ + 35.4 [$^{\circ}$]"
    )
    assert stats.latex_text("k̂–GR") == r"$\hat{k}$--GR"  # k + combining circumflex
    assert stats.latex_text("r²") == r"r$^{2}$"
    assert stats.latex_text("ψ ≥ 2 obs.") == r"$\psi$ $\geq$ 2 obs."
    assert stats.latex_text("few_repeated & 95 % #1 $x") == (r"few\_repeated \& 95 \% \#1 \$x")
    assert stats.latex_text("p < 0.05") == r"p $<$ 0.05"
    assert stats.latex_text("ŷ, é, 漢").isascii()


def _latex_structure_problems(tex: str) -> list[str]:
    """What would stop pdfLaTeX (with booktabs) on one of the written tables."""
    import re

    problems = []
    if not tex.isascii():
        problems.append(f"non-ASCII characters {sorted({c for c in tex if not c.isascii()})}")
    environments = re.findall(r"\\(begin|end)\{(\w+)\}", tex)
    stack = []
    for kind, name in environments:
        if kind == "begin":
            stack.append(name)
        elif not stack or stack.pop() != name:
            problems.append(f"\\end{{{name}}} does not close the open environment")
    if stack:
        problems.append(f"unclosed environments {stack}")
    rules = [r for r in re.findall(r"\\(toprule|midrule|bottomrule)", tex)]
    if rules != ["toprule", "midrule", "bottomrule"]:
        problems.append(f"booktabs rules {rules}")
    spec = re.search(r"\\begin\{tabular\}\{([lcr]+)\}", tex)
    if spec is None:
        return [*problems, "no tabular column specification"]
    body = tex.split(r"\toprule")[1].split(r"\bottomrule")[0]
    rows = [line for line in body.splitlines() if line.strip().endswith(r"\\")]
    for line in [*rows, *re.findall(r"\\caption\{.*\}", tex)]:
        unescaped = re.sub(r"\\[\\&%$#_{}]", "", line.removesuffix(r"\\"))
        if unescaped.count("$") % 2:
            problems.append(f"unbalanced $ in {line!r}")
        text_mode = re.sub(r"\$[^$]*\$", "", unescaped)
        for char in "_^#%":
            if char in text_mode:
                problems.append(f"raw {char!r} outside math in {line!r}")
        depth = 0
        for char in unescaped:
            depth += {"{": 1, "}": -1}.get(char, 0)
            if depth < 0:
                break
        if depth:
            problems.append(f"unbalanced braces in {line!r}")
    for line in rows:
        cells = len(re.split(r"(?<!\\)&", line))
        if cells != len(spec.group(1)):
            problems.append(f"{cells} cells for {len(spec.group(1))} columns in {line!r}")
    return problems


def test_latex_tables_are_ascii_booktabs_tables_with_one_cell_per_column(tmp_path):
    steps, trials = _paper_like_tables()
    stats.write_statistics(stats.compute_statistics(steps, trials), tmp_path)
    for name in ("table1_correlations.tex", "table2_regressions.tex"):
        tex = (tmp_path / name).read_text(encoding="utf-8")
        assert _latex_structure_problems(tex) == [], name
        assert r"\caption{" in tex and "Table 1." not in tex and "Table 2." not in tex
    table1 = (tmp_path / "table1_correlations.tex").read_text()
    assert r"Angle of attack ($\alpha_0$)" in table1 and r"$\hat{k}$" in table1
    table2 = (tmp_path / "table2_regressions.tex").read_text()
    assert r"r$^{2}$" in table2 and r"[$^{\circ}$]" in table2


def test_latex_structure_check_finds_what_pdflatex_would_reject():
    good = stats.to_latex(pd.DataFrame({"a": ["x"], "b": [1]}))
    assert _latex_structure_problems(good) == []
    assert _latex_structure_problems(good.replace(r"x & 1", "x & 1 & 2"))
    assert _latex_structure_problems(good.replace("x", "ψ"))
    assert _latex_structure_problems(good.replace("x", "a_b"))
    assert _latex_structure_problems(good.replace(r"\midrule", ""))


def _tex_engine() -> tuple[str | None, str]:
    import shutil
    import subprocess

    # tectonic is left out: it fetches its support files from the network on first use
    engine = next((e for e in ("pdflatex", "lualatex", "xelatex") if shutil.which(e)), None)
    if engine is None:
        return None, "no TeX engine (pdflatex, lualatex or xelatex) on PATH"
    found = subprocess.run(["kpsewhich", "booktabs.sty"], capture_output=True, text=True)
    if not found.stdout.strip():
        return None, f"{engine} found but not booktabs.sty (texlive-latex-recommended on Debian)"
    return engine, ""


def test_latex_tables_compile_in_a_minimal_document(tmp_path):
    import subprocess

    engine, reason = _tex_engine()
    if engine is None:
        pytest.skip(reason)
    steps, trials = _paper_like_tables()
    stats.write_statistics(stats.compute_statistics(steps, trials), tmp_path)
    for name in ("table1_correlations.tex", "table2_regressions.tex"):
        document = tmp_path / f"doc_{name}"
        document.write_text(
            "\\documentclass{article}\n\\usepackage{booktabs}\n\\begin{document}\n"
            f"\\input{{{name}}}\n\\end{{document}}\n"
        )
        done = subprocess.run(
            [engine, "-interaction=nonstopmode", "-halt-on-error", document.name],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert done.returncode == 0, done.stdout[-2000:]
        assert (tmp_path / document.with_suffix(".pdf").name).stat().st_size > 1000

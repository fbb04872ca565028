"""Batch tables read back against their schemas: a cut or corrupted table is an error, never a result."""

from __future__ import annotations

import re

import pytest

from pipeline.cli import main
from pipeline.errors import DataError
from pipeline.workflow.outputs import STEP_COLUMNS, TRIAL_COLUMNS, read_output_table
from tests.workflow.written_tables import as_written


@pytest.fixture
def results(tmp_path):
    """A results folder: steps.csv and trials.csv written the way write_outputs writes them."""
    import pandas as pd

    folder = tmp_path / "results"
    folder.mkdir()
    steps = pd.DataFrame([{c: 1.5 for c in STEP_COLUMNS} for _ in range(3)])
    steps["trial_id"], steps["animal_id"], steps["leg"], steps["status"] = "T1", "A1", "left", "ok"
    steps["step"], steps["plate"], steps["filter_order"], steps["filter_effective_order"] = (
        1,
        1,
        4,
        8,
    )
    steps["touchdown_check_ok"] = True
    steps.to_csv(folder / "steps.csv", index=False)
    trials = pd.DataFrame([{c: 2.5 for c in TRIAL_COLUMNS}])
    for column in ("trial_id", "animal_id", "reject_reasons", "warnings", "settings_digest"):
        trials[column] = "x"
    for column in ("n_steps", "filter_order", "filter_effective_order"):
        trials[column] = 2
    trials["accepted"], trials["mirrored"] = True, False
    trials.to_csv(folder / "trials.csv", index=False)
    return folder


def test_a_whole_table_reads_back(results):
    assert len(read_output_table(results / "steps.csv")) == 3


def test_a_steps_table_cut_mid_row_names_the_file_and_line(results):
    path = results / "steps.csv"
    text = path.read_text()
    path.write_text(text[: len(text) - 40])  # the third row loses its end
    with pytest.raises(DataError) as err:
        read_output_table(path)
    assert str(err.value).startswith(f"{path}: line 4: ")


def test_a_row_with_too_few_fields_is_refused(results):
    path = results / "steps.csv"
    lines = path.read_text().splitlines()
    lines[2] = ",".join(lines[2].split(",")[:10])
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError, match="line 3: 10 fields"):
        read_output_table(path)


def test_text_in_a_number_column_names_line_and_column(results):
    path = results / "steps.csv"
    lines = path.read_text().splitlines()
    fields = lines[1].split(",")
    fields[STEP_COLUMNS.index("k_hat")] = "abc"
    lines[1] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError, match="line 2, column 'k_hat': 'abc' is not a number"):
        read_output_table(path)


def test_stats_on_a_cut_steps_table_exits_1_with_one_line(results, capsys):
    path = results / "steps.csv"
    text = path.read_text()
    path.write_text(text[: len(text) - 40])
    assert main(["stats", str(results)]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "steps.csv: line 4" in err


def test_a_trial_id_of_digits_reads_back_as_text(results):
    text = (results / "trials.csv").read_text()
    header, row = text.splitlines()[:2]
    (results / "trials.csv").write_text(f"{header}\n{row.replace('x', '007', 1)}\n")
    trials = read_output_table(results / "trials.csv")
    assert trials["trial_id"].tolist() == ["007"]


def _edit_field(path, line: int, column: str, value: str) -> None:
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    fields = lines[line - 1].split(",")
    fields[header.index(column)] = value
    lines[line - 1] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize(
    ("column", "value", "message"),
    [
        ("step", "nan", r"column 'step': 'nan' where a number is required"),
        ("k_hat", "NaN", r"column 'k_hat': 'NaN' where a number is required \(a missing value"),
        ("step", "", r"column 'step': empty field where a value is required"),
        ("plate", "1.5", r"column 'plate': '1.5' is not an integer"),
        ("leg", "L", r"column 'leg': 'L' is not one of 'left', 'right'"),
        ("touchdown_check_ok", "yes", r"column 'touchdown_check_ok': 'yes' is not a boolean"),
    ],
)
def test_a_field_of_the_wrong_type_or_a_forbidden_nan_names_line_and_column(
    results, column, value, message
):
    path = results / "steps.csv"
    _edit_field(path, 3, column, value)
    with pytest.raises(DataError, match=rf"steps\.csv: line 3, {message}"):
        read_output_table(path)


def test_a_missing_column_is_refused_even_when_the_rest_is_whole(results):
    import pandas as pd

    path = results / "trials.csv"
    pd.read_csv(path).drop(columns=["gr_mean"]).to_csv(path, index=False)
    with pytest.raises(DataError, match=r"trials.csv: line 1: has no column 'gr_mean'"):
        read_output_table(path)
    assert main(["stats", str(results)]) == 1


def test_an_extra_column_is_refused(results):
    import pandas as pd

    path = results / "steps.csv"
    pd.read_csv(path).assign(my_note="x").to_csv(path, index=False)
    with pytest.raises(DataError, match=r"line 1: unknown column\(s\) \['my_note'\]"):
        read_output_table(path)


def test_a_table_cut_inside_its_header_is_refused(results):
    path = results / "steps.csv"
    path.write_text(path.read_text()[:30])
    with pytest.raises(DataError, match=r"steps\.csv: line 1: "):
        read_output_table(path)


def test_the_statistics_tables_read_back_against_their_schemas(tmp_path):
    import numpy as np
    import pandas as pd

    from pipeline.workflow import stats

    rng = np.random.default_rng(1)
    gr = rng.uniform(0.8, 2.0, 12)
    steps = pd.DataFrame(
        {
            "trial_id": [f"T{i // 2}" for i in range(12)],
            "animal_id": [f"A{i % 3}" for i in range(12)],
            "k_hat": 1.2 * gr + 3 + rng.normal(0, 0.1, 12),
            "psi": 0.27 * gr + 0.88,
            "gr": gr,
        }
    )
    trials = steps.groupby("trial_id", as_index=False).first()
    trials[["alpha0_deg", "phi_leg0_deg", "phi0_deg"]] = rng.normal(60, 4, (len(trials), 3))
    trials["accepted"] = True
    result = stats.compute_statistics(steps, trials, options=stats.StatisticsOptions())
    stats.write_statistics(result, tmp_path / "stats")
    for name in ("correlations", "regressions"):
        written = pd.read_csv(tmp_path / "stats" / f"{name}.csv")
        back = read_output_table(tmp_path / "stats" / f"{name}.csv")
        assert back.shape == written.shape
    path = tmp_path / "stats" / "regressions.csv"
    _edit_field(path, 2, "level", "animal")
    with pytest.raises(DataError, match=r"regressions\.csv: line 2, column 'level': 'animal'"):
        read_output_table(path)


def _series(tmp_path, **changes):
    import numpy as np
    import pandas as pd

    from pipeline.fileio import write_parquet_atomic
    from pipeline.schemas import load_schema

    n = 5
    columns = load_schema("series.schema.json")["required"] + ["force_p1_z_n", "cop_p1_x_m"]
    frame = pd.DataFrame({c: np.linspace(0.0, 1.0, n) for c in columns})
    frame["contact_count"] = np.arange(n) % 3
    frame["in_com_window"] = np.arange(n) > 1
    frame.loc[0, "cop_p1_x_m"] = np.nan  # the CoP may be missing
    for column, values in changes.items():
        if values is None:
            frame = frame.drop(columns=[column])
        else:
            frame[column] = values
    return write_parquet_atomic(tmp_path / "series" / "T1.parquet", frame)


def test_a_whole_series_reads_back(tmp_path):
    from pipeline.workflow.outputs import read_series

    assert read_series(_series(tmp_path)).shape == (5, 20)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (
            {"com_fused_x_m": [0.0, float("nan"), 0.0, 0.0, 0.0]},
            "column 'com_fused_x_m': row 1: NaN",
        ),
        ({"ep_j": None}, "column 'ep_j': has no column 'ep_j'"),
        ({"my_column": 1.0}, "column 'my_column': a column the series schema does not describe"),
        ({"time_s": ["a"] * 5}, "column 'time_s': holds "),
        ({"contact_count": [0, 1, -1, 1, 0]}, "column 'contact_count': row 2: -1 is below"),
        (
            {"in_com_window": [0.0] * 5},
            "column 'in_com_window': holds float64 values where booleans",
        ),
    ],
)
def test_a_series_of_the_wrong_shape_names_the_file_and_column(tmp_path, changes, message):
    from pipeline.workflow.outputs import read_series

    path = _series(tmp_path, **changes)
    with pytest.raises(DataError, match=re.escape(f"T1.parquet: {message}")):
        read_series(path)


def test_a_series_cut_short_is_not_a_readable_parquet_file(tmp_path):
    from pipeline.workflow.outputs import read_series

    path = _series(tmp_path)
    path.write_bytes(path.read_bytes()[:-100])
    with pytest.raises(DataError, match=r"T1\.parquet: not a readable Parquet file"):
        read_series(path)


def test_a_table_of_a_folder_whose_last_run_did_not_finish_is_refused(results):
    (results / "manifest.json").write_text(
        '{"groundrun_version": "0.1.0", "status": "running", "command": "run", '
        '"started_utc": "then", "journal": "manifest.journal", "outputs": [], "known_sha256": {}}'
    )
    with pytest.raises(DataError, match=r"manifest\.json: the `groundrun run` .* did not finish"):
        read_output_table(results / "steps.csv")


def test_an_overlay_table_with_monte_carlo_intervals_reads_back(tmp_path):
    import pandas as pd

    from pipeline.fileio import write_csv_atomic
    from pipeline.workflow import overlay

    points = pd.DataFrame(
        {"trial_id": ["T"], "animal_id": ["A"], "k_hat": [5.3], "phi0_deg": [65.0], "gr": [3.21]}
    )
    trials = pd.DataFrame(
        {
            "trial_id": ["T"],
            **{
                f"{p}_ci_{e}": [v]
                for p in ("k_hat_mean", "phi0_deg", "gr_mean")
                for e, v in (("low", 1.0), ("high", 2.0))
            },
        }
    )
    draws = pd.DataFrame({"k_hat_mean": [2.0], "phi0_deg": [45.0], "gr_mean": [1.0]})
    table = overlay.with_uncertainty(overlay.overlay_points(points), trials, {"T": draws})
    path = write_csv_atomic(tmp_path / "overlay.csv", as_written(table, "overlay"))
    back = read_output_table(path)
    assert back["draws_inside_share"].tolist() == [0.0]
    assert back["gr_ci_high"].tolist() == [2.0]

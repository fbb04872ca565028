"""Batch tables read back against their schemas: a cut or corrupted table is an error, never a result."""

from __future__ import annotations

import pytest

from pipeline.cli import main
from pipeline.errors import DataError
from pipeline.workflow.outputs import STEP_COLUMNS, TRIAL_COLUMNS, read_output_table


@pytest.fixture
def results(tmp_path):
    """A results folder: steps.csv and trials.csv written the way write_outputs writes them."""
    import pandas as pd

    folder = tmp_path / "results"
    folder.mkdir()
    steps = pd.DataFrame([{c: 1.5 for c in STEP_COLUMNS} for _ in range(3)])
    steps["trial_id"], steps["animal_id"], steps["leg"], steps["status"] = "T1", "A1", "L", "ok"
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

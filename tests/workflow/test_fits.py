"""Stance fits of processed trials: fits.csv against its schema and the bundled trials' truth."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline.errors import DataError
from pipeline.settings import load_settings
from pipeline.workflow.fits import FIT_COLUMNS, check_fit_rows, stance_window
from pipeline.workflow.outputs import read_output_table
from pipeline.workflow.process import process_trial

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "trials"


@pytest.fixture(scope="module")
def example_fits():
    trial = EXAMPLES / "S2013_T001"
    truth = json.loads((trial / "truth.json").read_text())
    return process_trial(trial, settings=load_settings(), fits=True), truth


def test_every_model_is_fitted_to_both_stances_of_an_accepted_trial(example_fits):
    result, _ = example_fits
    fits = pd.DataFrame(result.fits, columns=FIT_COLUMNS)
    assert result.trial["accepted"]
    assert len(fits) == 6
    assert sorted(fits["step"].unique()) == [1, 2]
    assert set(fits["model"]) == {"conservative", "lengthening", "stiffness"}
    assert (fits["status"] == "ok").all()
    assert fits.groupby("step")["preferred"].sum().tolist() == [1, 1]
    check_fit_rows(fits, source="fits")  # the schema


def test_fit_windows_lie_where_every_contact_is_on_a_plate(example_fits):
    result, _ = example_fits
    fits = pd.DataFrame(result.fits, columns=FIT_COLUMNS)
    steps = pd.DataFrame(result.steps).set_index("step")
    for row in fits.itertuples():
        stance = steps.loc[row.step]
        assert row.window_start_s >= stance.touchdown_s - 1e-9
        assert row.window_end_s <= stance.takeoff_s + 1e-9
        assert row.window_start_s >= result.trial["window_start_s"] - 1e-9
        assert row.window_end_s <= result.trial["window_end_s"] + 1e-9
    # the first stance starts after its own touch-down (the previous foot stood off the plates),
    # the second ends before its take-off (the next foot lands off the plates)
    first, second = fits[fits.step == 1].iloc[0], fits[fits.step == 2].iloc[0]
    assert first.window_start_s > steps.loc[1].touchdown_s
    assert second.window_end_s < steps.loc[2].takeoff_s


def test_the_conservative_truth_of_the_bundled_trial_is_recovered(example_fits):
    result, truth = example_fits
    fits = pd.DataFrame(result.fits, columns=FIT_COLUMNS)
    conservative = fits[fits.model == "conservative"]
    k_hat = truth["model"]["k_hat"]
    assert np.allclose(conservative["k_hat"], k_hat, rtol=0.01)
    assert np.allclose(conservative["l0_m"], truth["model"]["rest_length_m"], rtol=0.01)
    # the variants find no lengthening and no stiffness change worth the name, preferred or not
    assert (fits["epsilon"].abs() < 0.01).all() and (fits["eta"].abs() < 0.02).all()
    # clean synthetic forces: the template leaves well under 0.01 BW
    assert (conservative["rms_grf_bw"] < 0.01).all()


def test_a_rejected_trial_gets_no_fits(tmp_path):
    from pipeline.synth.trials import SynthOptions, generate_trials

    settings = load_settings()
    (trial,) = generate_trials(1, 11, tmp_path / "t", options=SynthOptions(fail="speed_change"),
                               settings=settings)  # fmt: skip
    result = process_trial(trial, settings=settings, fits=True)
    assert not result.trial["accepted"]
    assert result.fits == [] and result.fit_series is None


def test_the_whole_stance_window_is_the_contact(example_fits):
    time = np.arange(0.0, 0.3, 0.001)
    inside = stance_window(time, touchdown_s=0.05, takeoff_s=0.2, com_window=(80, 250),
                           window="stance")  # fmt: skip
    on_plate = stance_window(time, touchdown_s=0.05, takeoff_s=0.2, com_window=(80, 250))
    assert inside[0] == 50 and inside[-1] == 200
    assert on_plate[0] == 80 and on_plate[-1] == 200
    with pytest.raises(ValueError, match="unknown fit window"):
        stance_window(time, touchdown_s=0.05, takeoff_s=0.2, com_window=(80, 250), window="x")


def test_a_fits_table_read_back_is_checked_row_by_row(example_fits, tmp_path):
    result, _ = example_fits
    fits = pd.DataFrame(result.fits, columns=FIT_COLUMNS)
    path = tmp_path / "fits.csv"
    fits.to_csv(path, index=False)
    back = read_output_table(path)
    assert list(back.columns) == FIT_COLUMNS and len(back) == 6
    fits.loc[3, "status"] = "fine"
    fits.to_csv(path, index=False)
    with pytest.raises(DataError, match=r"line 5.*status"):
        read_output_table(path)


def test_a_batch_with_fits_writes_them_and_leaves_the_other_tables_unchanged(tmp_path):
    from pipeline.workflow.run import run_batch

    root = tmp_path / "trials"
    for name in ("S2013_T001", "S2013_T002"):
        shutil.copytree(EXAMPLES / name, root / name)
    settings = load_settings()
    plain = run_batch(root, tmp_path / "plain", settings=settings, backend="serial",
                      progress=False, check_figures=False)  # fmt: skip
    out = tmp_path / "fitted"
    fitted = run_batch(root, out, settings=settings, backend="serial", progress=False,
                       check_figures=True, fits=True)  # fmt: skip
    for name in ("steps.csv", "trials.csv", "overlay.csv"):
        assert (out / name).read_bytes() == (tmp_path / "plain" / name).read_bytes(), name
    assert not (tmp_path / "plain" / "fits.csv").exists()
    fits = read_output_table(out / "fits.csv")
    assert len(fits) == 12
    outputs = set(fitted.manifest["outputs"])
    assert {"fits.csv", "fits/S2013_T001.parquet", "figures/grf_fitted.png"} <= outputs
    assert fitted.manifest["options"]["fits"] is True and plain.manifest["options"]["fits"] is False
    curves = pd.read_parquet(out / "fits" / "S2013_T001.parquet")
    assert set(curves["model"]) == {"conservative", "lengthening", "stiffness"}
    # rerun without the fits in the same folder: no stale fits are left behind
    run_batch(root, out, settings=settings, backend="serial", progress=False,
              check_figures=False)  # fmt: skip
    assert not (out / "fits.csv").exists() and not list((out / "fits").glob("*.parquet"))


def test_the_whole_stance_window_misses_the_off_plate_foot_and_fits_worse():
    trial = EXAMPLES / "S2013_T004"  # long double supports: the off-plate feet carry much
    truth = json.loads((trial / "truth.json").read_text())["model"]["k_hat"]
    settings = load_settings()
    on_plate = pd.DataFrame(process_trial(trial, settings=settings, fits=True).fits)
    whole = pd.DataFrame(
        process_trial(trial, settings=settings, fits=True, fit_window="stance").fits
    )
    assert (whole["window"] == "stance").all() and (on_plate["window"] == "on_plate").all()
    first = {w: f[(f.step == 1) & (f.model == "conservative")].iloc[0]
             for w, f in (("on_plate", on_plate), ("stance", whole))}  # fmt: skip
    assert first["on_plate"].k_hat == pytest.approx(truth, rel=0.01)
    assert abs(first["on_plate"].start_velocity_offset_y_m_s) < 0.005
    # without the off-plate foot's force the fit invents a TD velocity (0.1-0.2 m/s here),
    # misses the GRF several times more and reads a stiffer leg
    assert abs(first["stance"].start_velocity_offset_y_m_s) > 0.05
    assert first["stance"].rms_grf_bw > 3 * first["on_plate"].rms_grf_bw
    assert first["stance"].k_hat > 1.01 * truth
    # and prefers a lengthening leg that is not there
    preferred = whole[(whole.step == 1) & whole.preferred].iloc[0]
    assert preferred.model != "conservative"

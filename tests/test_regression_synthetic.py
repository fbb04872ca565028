"""End-to-end regression: the real pipeline (process_trials) recovers synthetic trials' truth.

Trials are written by ``pipeline.synth`` in the lab's formats (XMALab 2-D points + DLT, LabVIEW
.lvm volts) and read back through every stage. Tolerances are the issue's: at the default noise
(docs/synthetic_trials.md) k̂, ψ and GR within 2 %, α0 and φ0 within 0.5°; with the noise off
within 0.2 % and 0.1°. Each ``--fail`` variant must be rejected for its reason and no other. The
``--com-bias 3`` test pins the documented sensitivity (docs/synthetic_trials.md), it is not an
accuracy target.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.settings import load_settings
from pipeline.synth.trials import FAIL_CRITERION, SynthOptions, generate_trials

SETTINGS = load_settings()
SEED = 2013
STANCE_KEYS = ("k_hat", "psi", "gr")
ANGLE_KEYS = ("alpha0_deg", "phi0_deg")

#: Mean change caused by --com-bias 3 (quiet trials, seed 2013, n = 6), as documented in
#: docs/synthetic_trials.md: the paper's definitions applied to the exact signals with the
#: drifted CoM (truth.json "com_bias_effect"); relative (%) for k̂, ψ, GR, degrees for α0, φ0.
COM_BIAS_3MM_SENSITIVITY = {
    "k_hat": -1.280,
    "psi": 0.0,
    "gr": 0.500,
    "alpha0_deg": 0.872,
    "phi0_deg": 0.187,
}
#: How closely the pipeline's shift must follow the exact-signal shift, per stance / trial.
SHIFT_TOLERANCE = {"k_hat": 0.3, "psi": 0.1, "gr": 0.3, "alpha0_deg": 0.15, "phi0_deg": 0.15}


def _run(tmp_path_factory, name, n, **options):
    from pipeline.workflow.batch import process_trials

    out = tmp_path_factory.mktemp(name)
    folders = generate_trials(n, SEED, out, options=SynthOptions(**options), settings=SETTINGS)
    result = process_trials(folders, settings=SETTINGS, progress=False)
    truths = {json.loads((f / "truth.json").read_text())["trial_id"]: json.loads((f / "truth.json").read_text()) for f in folders}  # fmt: skip
    return result, truths


def _errors(result, truths):
    """Per trial: relative errors (%) of each stance's k̂, ψ, GR and absolute errors (deg) of α0, φ0."""
    assert result.failed.empty, result.failed.to_dict("records")
    out = {}
    for trial_id, truth in truths.items():
        steps = result.steps[result.steps.trial_id == trial_id].sort_values("step")
        trial = result.trials[result.trials.trial_id == trial_id].iloc[0]
        assert len(steps) == len(truth["stances"]) == 2, trial_id
        errors = {}
        for (_, row), stance in zip(steps.iterrows(), truth["stances"]):
            assert int(row["plate"]) == stance["plate"]
            for key in STANCE_KEYS:
                errors.setdefault(key, []).append(100.0 * (row[key] - stance[key]) / stance[key])
        for key in ANGLE_KEYS:
            errors[key] = [float(trial[key] - truth["trial"][key])]
        out[trial_id] = (errors, trial)
    return out


def _worst(errors):
    worst = {}
    for per_trial, _ in errors.values():
        for key, values in per_trial.items():
            worst[key] = max(worst.get(key, 0.0), float(np.nanmax(np.abs(values))) if np.all(np.isfinite(values)) else np.inf)  # fmt: skip
    return worst


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    return _run(tmp_path_factory, "default", 18)


@pytest.fixture(scope="module")
def quiet_run(tmp_path_factory):
    return _run(tmp_path_factory, "quiet", 6, noise="off")


@pytest.fixture(scope="module")
def biased_run(tmp_path_factory):
    return _run(tmp_path_factory, "biased", 6, noise="off", com_bias_mm=3.0)


@pytest.mark.slow
def test_default_noise_recovers_the_truth_on_18_trials(default_run):
    result, truths = default_run
    errors = _errors(result, truths)
    worst = _worst(errors)
    for key in STANCE_KEYS:
        assert worst[key] <= 2.0, (key, worst)
    for key in ANGLE_KEYS:
        assert worst[key] <= 0.5, (key, worst)
    for trial_id, (_, trial) in errors.items():
        assert bool(trial["accepted"]), (trial_id, trial["reject_reasons"])


@pytest.mark.slow
def test_noise_off_recovers_the_truth_tightly(quiet_run):
    result, truths = quiet_run
    worst = _worst(_errors(result, truths))
    for key in STANCE_KEYS:
        assert worst[key] <= 0.2, (key, worst)
    for key in ANGLE_KEYS:
        assert worst[key] <= 0.1, (key, worst)


@pytest.mark.slow
@pytest.mark.parametrize("kind", sorted(FAIL_CRITERION))
def test_each_fail_variant_is_rejected_for_its_reason_only(tmp_path_factory, kind):
    result, truths = _run(tmp_path_factory, f"fail-{kind}", 1, fail=kind)
    assert result.failed.empty, result.failed.to_dict("records")
    for trial_id, truth in truths.items():
        row = result.trials[result.trials.trial_id == trial_id].iloc[0]
        assert not bool(row["accepted"])
        reasons = [
            r.split(":")[0].strip() for r in str(row["reject_reasons"]).split(";") if r.strip()
        ]
        assert reasons == truth["expected"]["reject_reasons"], row["reject_reasons"]


@pytest.mark.slow
@pytest.mark.parametrize("style", ["split_labview", "minus_x_radial", "opencv_tdms"])
def test_each_lab_style_described_by_its_lab_json_recovers_the_truth(tmp_path_factory, style):
    # the trials carry no complete trial.json: only their lab.json says how to read them
    result, truths = _run(tmp_path_factory, f"style-{style}", 4, lab_style=style)
    worst = _worst(_errors(result, truths))
    for key in STANCE_KEYS:
        assert worst[key] <= 2.0, (style, key, worst)
    for key in ANGLE_KEYS:
        assert worst[key] <= 0.5, (style, key, worst)
    assert bool(result.trials["accepted"].all()), result.trials["reject_reasons"].tolist()


@pytest.mark.slow
@pytest.mark.parametrize("kind", sorted(FAIL_CRITERION))
def test_each_fail_variant_of_a_lab_style_is_rejected_for_its_reason_only(tmp_path_factory, kind):
    result, truths = _run(
        tmp_path_factory, f"style-fail-{kind}", 1, fail=kind, lab_style="minus_x_radial"
    )
    assert result.failed.empty, result.failed.to_dict("records")
    for trial_id, truth in truths.items():
        row = result.trials[result.trials.trial_id == trial_id].iloc[0]
        reasons = [
            r.split(":")[0].strip() for r in str(row["reject_reasons"]).split(";") if r.strip()
        ]
        assert reasons == truth["expected"]["reject_reasons"], row["reject_reasons"]


def test_documented_com_bias_sensitivity_is_what_the_definitions_give(tmp_path):
    # generation only (no pipeline): pins the numbers quoted in docs/synthetic_trials.md
    folders = generate_trials(
        6, SEED, tmp_path, options=SynthOptions(noise="off", com_bias_mm=3.0), settings=SETTINGS
    )
    changes = {key: [] for key in COM_BIAS_3MM_SENSITIVITY}
    for folder in folders:
        effect = json.loads((folder / "truth.json").read_text())["com_bias_effect"]
        for key in STANCE_KEYS:
            changes[key].extend(effect["relative_change_percent"][key])
        for key in ANGLE_KEYS:
            changes[key].append(effect["change_deg"][key])
    for key, documented in COM_BIAS_3MM_SENSITIVITY.items():
        assert float(np.mean(changes[key])) == pytest.approx(documented, abs=1e-3), key


@pytest.mark.slow
def test_com_bias_moves_the_pipelines_parameters_as_the_definitions_predict(quiet_run, biased_run):
    base = _errors(*quiet_run)
    biased_result, biased_truths = biased_run
    biased = _errors(biased_result, biased_truths)
    for trial_id, (errors, _) in biased.items():
        effect = biased_truths[trial_id]["com_bias_effect"]
        for key in STANCE_KEYS:
            # pipeline shift (biased − unbiased, both relative to the unbiased truth) vs the exact shift
            shift = np.subtract(errors[key], base[trial_id][0][key])
            assert np.all(np.abs(shift - np.array(effect["relative_change_percent"][key])) <= SHIFT_TOLERANCE[key]), (trial_id, key, shift)  # fmt: skip
        for key in ANGLE_KEYS:
            shift = errors[key][0] - base[trial_id][0][key][0]
            assert abs(shift - effect["change_deg"][key]) <= SHIFT_TOLERANCE[key], (
                trial_id,
                key,
                shift,
            )

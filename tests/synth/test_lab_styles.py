"""Lab styles: each style's trials validate from their lab.json alone, and a wrong description is caught."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.settings import load_settings
from pipeline.synth import imaging
from pipeline.synth.lab_styles import LAB_STYLES, lab_description, lab_style
from pipeline.synth.trials import SynthOptions, generate_trials
from pipeline.workflow.load import validation_findings

SETTINGS = load_settings()


def _write(tmp_path, style):
    return generate_trials(
        1, 2013, tmp_path, options=SynthOptions(lab_style=style), settings=SETTINGS
    )[0]


def _edit_lab(folder, edit):
    path = folder.parent / "lab.json"
    lab = json.loads(path.read_text())
    edit(lab["defaults"])
    path.write_text(json.dumps(lab))


def _problems(folder):
    report = validation_findings(folder, SETTINGS)
    return [str(p) for p in report.problems], [str(w) for w in report.warnings]


@pytest.mark.parametrize("style", ["minus_x_radial", "opencv_tdms"])
def test_a_style_trial_validates_from_its_lab_json_alone(tmp_path, style):
    folder = _write(tmp_path, style)
    spec = json.loads((folder / "trial.json").read_text())
    assert spec["schema_version"] == 2 and "plates" not in spec and "sync" not in spec
    assert _problems(folder) == ([], [])


def test_the_known_distortions_are_the_generators_exactly():
    # radial_known and opencv coefficients written by the styles reproduce imaging.distort
    from pipeline.physics.xray.undistort_known import known_distortion

    points = np.random.default_rng(3).uniform(100, 900, (200, 2))
    for name in ("minus_x_radial", "opencv_tdms"):
        lab, _ = lab_description(lab_style(name), settings=SETTINGS)
        for c, camera in enumerate(lab["defaults"]["kinematics"]["undistortion"]["cameras"]):
            model = known_distortion(camera, image_size_px=imaging.IMAGE_SIZE_PX)
            np.testing.assert_allclose(
                model.distort(points), imaging.distort(points, camera=c), atol=1e-9
            )
            np.testing.assert_allclose(
                model.undistort(imaging.distort(points, camera=c)), points, atol=1e-8
            )


def test_a_start_alignment_contradicting_the_absolute_clocks_is_an_error(tmp_path):
    folder = _write(tmp_path, "split_labview")

    def edit(defaults):
        defaults["forces"]["recordings"]["plate2"]["alignment"] = {"method": "start"}

    _edit_lab(folder, edit)
    problems, _ = _problems(folder)
    assert any(
        "key 'forces.recordings.plate2.alignment'" in p and "started +37.000 ms after 'plate1'" in p
        for p in problems
    ), problems


def test_a_sample_window_beyond_the_record_names_its_key(tmp_path):
    folder = _write(tmp_path, "split_labview")

    def edit(defaults):
        defaults["plates"][1]["bias_window_samples"] = [0, 10**6]

    _edit_lab(folder, edit)
    problems, _ = _problems(folder)
    assert any("key 'plates[1].bias_window_samples'" in p for p in problems), problems


def test_a_radial_model_normalised_by_the_wrong_radius_is_an_error(tmp_path):
    folder = _write(tmp_path, "minus_x_radial")

    def edit(defaults):
        defaults["kinematics"]["undistortion"]["cameras"][0]["radius_px"] = 1.0

    _edit_lab(folder, edit)
    problems, _ = _problems(folder)
    assert any(
        "key 'kinematics.undistortion.cameras[0]'" in p and "quarter" in p for p in problems
    ), problems


def test_a_minus_x_run_described_as_plus_x_is_caught(tmp_path):
    folder = _write(tmp_path, "minus_x_radial")
    _edit_lab(folder, lambda d: d.update(direction_of_travel="+x"))
    problems, warnings = _problems(folder)
    assert any("key 'direction_of_travel'" in p for p in problems + warnings), (problems, warnings)


def test_the_cli_offers_every_lab_style():
    from pipeline.commands.synth import _LAB_STYLES

    assert set(_LAB_STYLES) == {"default", *LAB_STYLES}


def test_synth_refuses_to_mix_two_labs_in_one_folder(tmp_path):
    from pipeline.errors import UsageError

    _write(tmp_path, "minus_x_radial")
    with pytest.raises(UsageError, match="different lab's description"):
        generate_trials(
            1, 7, tmp_path, options=SynthOptions(lab_style="opencv_tdms"), settings=SETTINGS
        )

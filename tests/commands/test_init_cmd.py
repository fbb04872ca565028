"""``groundrun init``: drafts from a folder of exports, placeholders named by validate, no overwrites."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from pipeline.cli import main

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "trials" / "S2013_T001"


@pytest.fixture
def exports(tmp_path):
    folder = tmp_path / "trials" / "Q1_T03"
    shutil.copytree(EXAMPLE, folder)
    (folder / "trial.json").unlink()
    (folder / "truth.json").unlink()
    return folder


def test_init_lists_the_exports_and_infers_channels_markers_and_files(exports, capsys):
    assert main(["init", str(exports)]) == 0
    out = capsys.readouterr().out
    assert "force file force/plates.lvm: lvm, 1000 Hz, 13 channels" in out
    assert "2-D landmarks xray/points2d.csv: 2 camera(s), 17 markers" in out
    spec = json.loads((exports / "trial.json").read_text())
    assert spec["schema_version"] == 1 and spec["trial_id"] == "Q1_T03"
    assert [p["channels"]["Mz"] for p in spec["plates"]] == ["Mz1", "Mz2"]
    assert spec["sync"]["trigger_channel"] == "Trigger"
    assert spec["landmarks"]["hip_l"] == "hipL" and spec["landmarks"]["trunk"] == [
        "tr1",
        "tr2",
        "tr3",
    ]
    assert spec["kinematics"]["dlt_coefficients"] == "xray/dlt.csv"


def test_validate_names_each_placeholder_with_its_file_and_key(exports, capsys):
    main(["init", str(exports), "--new-lab"])
    capsys.readouterr()
    assert main(["validate", str(exports)]) == 1
    err = capsys.readouterr().err.splitlines()
    assert any(
        line.endswith(
            "trial.json: key 'body_mass_kg': placeholder left by groundrun init: body mass (kg)"
        )
        for line in err
    ), err
    assert any(
        "lab.json: key 'defaults.plates[0].sensor_offset_h_m': placeholder" in line for line in err
    ), err
    assert all("placeholder" in line for line in err if line.startswith("error:")), err


def test_init_never_replaces_a_file_without_force(exports, capsys):
    assert main(["init", str(exports)]) == 0
    (exports / "trial.json").write_text('{"mine": true}')
    assert main(["init", str(exports)]) == 2  # a usage error, as synth's refusal
    assert "already exists" in capsys.readouterr().err
    assert json.loads((exports / "trial.json").read_text()) == {"mine": True}
    assert main(["init", str(exports), "--force"]) == 0
    assert json.loads((exports / "trial.json").read_text())["trial_id"] == "Q1_T03"


def test_a_dry_run_writes_nothing(exports, capsys):
    assert main(["init", str(exports), "--new-lab", "--dry-run"]) == 0
    assert not (exports / "trial.json").exists() and not (exports.parent / "lab.json").exists()
    assert '"schema_version": 2' in capsys.readouterr().out

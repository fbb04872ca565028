"""``groundrun synth``: folders, determinism through the CLI, usage errors."""

from __future__ import annotations

import pytest

from pipeline import cli


def _files(folder):
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_synth_writes_n_trial_folders_and_is_deterministic(tmp_path, capsys):
    assert (
        cli.main(
            [
                "synth",
                "--n",
                "2",
                "--seed",
                "4",
                "--out",
                str(tmp_path / "a"),
                "--force-format",
                "csv",
            ]
        )
        == 0
    )
    assert (
        cli.main(
            [
                "synth",
                "--n",
                "2",
                "--seed",
                "4",
                "--out",
                str(tmp_path / "b"),
                "--force-format",
                "csv",
            ]
        )
        == 0
    )
    a, b = _files(tmp_path / "a"), _files(tmp_path / "b")
    assert len([p for p in a if p.name == "truth.json"]) == 2
    assert a == b
    assert "wrote 2 synthetic trial(s)" in capsys.readouterr().out


def test_fail_trials_are_named_for_their_variant(tmp_path):
    assert (
        cli.main(["synth", "--n", "1", "--seed", "4", "--out", str(tmp_path), "--fail", "aerial"])
        == 0
    )
    assert (tmp_path / "S4_T001_fail-aerial" / "truth.json").is_file()


@pytest.mark.parametrize("argv", [["--n", "0"], ["--fail", "walking"], ["--noise", "loud"]])
def test_bad_usage_exits_2(tmp_path, argv, capsys):
    try:
        status = cli.main(["synth", "--seed", "1", "--out", str(tmp_path), *argv])
    except SystemExit as exit_info:
        status = exit_info.code
    assert status == 2
    assert not any(tmp_path.iterdir())


def test_leg_lengthening_trials_record_the_family_and_lengthen_their_legs(tmp_path):
    import json

    assert (
        cli.main(
            [
                "synth",
                "--n",
                "1",
                "--seed",
                "3",
                "--out",
                str(tmp_path),
                "--leg-lengthening",
                "0.07",
            ]
        )
        == 0
    )
    truth = json.loads(next(tmp_path.glob("*/truth.json")).read_text())
    assert truth["options"]["leg_lengthening"] == 0.07
    assert truth["model"]["lengthening"] == 0.07
    assert truth["model"]["damping_hat"] > 0.0
    for stance in truth["stances"]:
        # the measured leg is longer at take-off than at touch-down, and the paper's midstance
        # stiffness reads higher than the template's (docs/bslip_family.md)
        assert stance["l_to_m"] > 1.02 * stance["l_td_m"]
        assert stance["k_hat"] > truth["model"]["k_hat"]


@pytest.mark.parametrize(
    "args", [["--leg-lengthening", "-0.1"], ["--leg-lengthening", "0.05", "--fail", "aerial"]]
)
def test_leg_lengthening_usage_errors(tmp_path, capsys, args):
    assert cli.main(["synth", "--n", "1", "--seed", "1", "--out", str(tmp_path), *args]) != 0
    assert "--leg-lengthening" in capsys.readouterr().err

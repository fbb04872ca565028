"""Settings: defaults load and validate, overrides merge, typos are refused."""

from __future__ import annotations

import pytest

from pipeline.constants import GRAVITY_M_S2
from pipeline.errors import DataError
from pipeline.settings import load_settings


def test_defaults_load_and_every_section_is_a_table():
    settings = load_settings()
    assert all(isinstance(dict(settings[s]), dict) for s in settings)


def test_user_file_overrides_only_the_keys_it_names(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("[filter]\nforce_cutoff_hz = 42.5\n")
    settings = load_settings(path)
    assert settings["filter"]["force_cutoff_hz"] == 42.5
    assert settings["filter"]["order"] == load_settings()["filter"]["order"]
    assert settings.digest() != load_settings().digest()


@pytest.mark.parametrize(
    ("text", "named"),
    [
        ("[filtr]\norder = 2\n", "filtr"),
        ("[filter]\nordr = 2\n", "filter.ordr"),
        ("[filter]\norder = 0\n", "filter.order"),
        ("[filter\n", "not valid TOML"),
    ],
)
def test_bad_settings_file_names_the_key(tmp_path, text, named):
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(DataError) as info:
        load_settings(path)
    assert named in str(info.value)
    assert str(path) in str(info.value)


def test_the_default_gravity_setting_is_the_solver_constant():
    # the pipeline reads g from [com] only; the solver's SI conversion from the constant
    assert load_settings()["com"]["gravity_m_s2"] == GRAVITY_M_S2

"""One settings file (TOML) holding every threshold, cutoff and tolerance.

The packaged defaults live in ``pipeline/default_settings.toml``, one table per
stage, each key documented there. A user's file (``--settings FILE``) overrides
any subset of keys; an unknown section or key is an error naming it, so that a
typo never silently falls back to a default. Each section is validated by
``data_schemas/settings/<section>.schema.json``. The settings actually used are
written into every output's provenance (:meth:`Settings.as_dict`,
:meth:`Settings.digest`).
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
import tomllib
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any

from pipeline.errors import DataError
from pipeline.schemas import SCHEMA_DIR, schema_problems

DEFAULTS_PATH = Path(__file__).resolve().parent / "default_settings.toml"


class Settings(Mapping):
    """Read-only, nested settings: ``settings["filter"]["force_cutoff_hz"]``.

    Parameters
    ----------
    values : dict
        Complete settings, one dict per section.
    source : str
        Where the overrides came from (``"defaults"`` or the user's file).
    """

    def __init__(self, values: dict[str, dict[str, Any]], *, source: str = "defaults"):
        self._values = copy.deepcopy(values)
        self.source = source

    def __getitem__(self, section: str) -> Mapping[str, Any]:
        return MappingProxyType(self._values[section])

    def __iter__(self):
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def as_dict(self) -> dict[str, dict[str, Any]]:
        """A deep copy of all values, for provenance records."""
        return copy.deepcopy(self._values)

    def digest(self) -> str:
        """SHA-256 of the canonical JSON of the values (identifies a configuration)."""
        canonical = json.dumps(self._values, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canonical.encode()).hexdigest()

    def with_overrides(
        self, overrides: Mapping[str, Mapping[str, Any]], *, source: str = "overrides"
    ) -> Settings:
        """A new :class:`Settings` with ``overrides`` merged in (checked like a user file)."""
        merged = _merge(self._values, overrides, source=source)
        _validate_sections(merged, source=source)
        return Settings(merged, source=source)


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        with open(path, "rb") as handle:
            return tomllib.load(handle)
    except FileNotFoundError:
        raise DataError(path, "settings file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise DataError(path, f"not valid TOML ({exc})") from None


def default_settings() -> Settings:
    """The packaged defaults."""
    return Settings(_read_toml(DEFAULTS_PATH), source="defaults")


def _merge(base: dict[str, dict[str, Any]], overrides: Mapping[str, Any], *, source: str) -> dict:
    merged = copy.deepcopy(base)
    for section, values in overrides.items():
        if section not in merged:
            known = ", ".join(sorted(merged))
            raise DataError(
                source, f"unknown settings section (known: {known})", where=f"key '{section}'"
            )
        if not isinstance(values, Mapping):
            raise DataError(source, "must be a table of settings", where=f"key '{section}'")
        for key, value in values.items():
            if key not in merged[section]:
                raise DataError(source, "unknown setting", where=f"key '{section}.{key}'")
            default = merged[section][key]
            if isinstance(default, Mapping) and isinstance(value, Mapping):
                merged[section][key] = {**default, **value}
            else:
                merged[section][key] = value
    return merged


def _validate_sections(values: dict[str, Any], *, source: str) -> None:
    for section, section_values in values.items():
        schema_file = SCHEMA_DIR / "settings" / f"{section}.schema.json"
        if not schema_file.is_file():
            continue
        problems = schema_problems(section_values, f"settings/{section}.schema.json")
        if problems:
            key, message = problems[0]
            raise DataError(source, message, where=f"key '{section}.{key}'")


def load_settings(path: str | os.PathLike | None = None) -> Settings:
    """Defaults, overridden by the TOML file at ``path`` if given.

    Parameters
    ----------
    path : str or path-like, optional
        A TOML file with any subset of the default sections and keys.

    Returns
    -------
    Settings
        The complete, validated settings.

    Examples
    --------
    >>> s = load_settings()
    >>> s["events"]["force_threshold_n"] > 0
    True
    """
    defaults = default_settings()
    if path is None:
        _validate_sections(defaults.as_dict(), source=str(DEFAULTS_PATH))
        return defaults
    path = Path(path)
    merged = _merge(defaults.as_dict(), _read_toml(path), source=str(path))
    _validate_sections(merged, source=str(path))
    return Settings(merged, source=str(path))

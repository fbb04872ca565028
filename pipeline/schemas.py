"""The JSON Schemas in ``data_schemas/`` and validation against them.

Every file the pipeline reads (``trial.json``, the settings file, the segment
table) or writes (its tables) has a schema there. Validation errors name the
file and the key, and list every problem, not only the first.

The schemas live in the repository's top-level ``data_schemas/`` folder, which is
installed as the package ``pipeline.data_schemas`` (see ``setup.py``), so they are
found the same way from a checkout, an editable install and a wheel.
"""

from __future__ import annotations

import csv
import functools
import importlib.resources
import io
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pipeline.errors import DataError

#: Where the schemas are, as installed (a :class:`importlib.resources.abc.Traversable`).
SCHEMA_DIR = importlib.resources.files("pipeline.data_schemas")


@functools.cache
def load_schema(name: str) -> dict[str, Any]:
    """Load ``data_schemas/<name>`` (``name`` may include a sub-folder, e.g. ``settings/com.schema.json``)."""
    path = SCHEMA_DIR.joinpath(*name.split("/"))
    if not path.is_file():
        raise FileNotFoundError(f"schema {name!r} not found in {SCHEMA_DIR}")
    return json.loads(path.read_text(encoding="utf-8"))


def _key_path(error: Any) -> str:
    parts = []
    for part in error.absolute_path:
        parts.append(f"[{part}]" if isinstance(part, int) else (f".{part}" if parts else str(part)))
    return "".join(parts) or "(top level)"


def schema_problems(instance: Any, schema_name: str) -> list[tuple[str, str]]:
    """All schema violations of ``instance`` as ``(key path, message)`` pairs, sorted by key."""
    # jsonschema loads only when a document is validated
    import jsonschema

    schema = load_schema(schema_name)
    validator_cls = jsonschema.validators.validator_for(schema)
    validator = validator_cls(schema)
    problems = []
    for error in validator.iter_errors(instance):
        problems.append((_key_path(error), error.message))
    return sorted(problems)


def validate_instance(instance: Any, schema_name: str, *, source: str) -> None:
    """Raise :class:`DataError` naming the first offending key if ``instance`` fails its schema."""
    problems = schema_problems(instance, schema_name)
    if problems:
        key, message = problems[0]
        more = f" (and {len(problems) - 1} more problem(s))" if len(problems) > 1 else ""
        raise DataError(source, message + more, where=f"key '{key}'")


def read_csv_table(path: str | os.PathLike, schema_name: str) -> Any:
    """Read a CSV table groundrun wrote, checked row by row against ``data_schemas/<schema_name>``.

    The schema's ``properties`` are the columns, with their types and allowed values
    (``enum``); its ``required`` the columns that must be there. A file cut short (a last
    row without its line end, or with too few fields), a required column missing, a column
    the schema does not know, a field not of its column's type or not among its allowed
    values, or a NaN where the column allows none (a missing value is an empty field) is a
    :class:`DataError` naming the file, the line and the column.

    Parameters
    ----------
    path : path-like
    schema_name : str
        E.g. ``"trials.schema.json"``.

    Returns
    -------
    pandas.DataFrame
        Text columns (and columns of allowed values) as text: a trial "007" stays "007".
    """
    # pandas loads only when a table is read back (`groundrun --help` does not need it)
    import pandas as pd

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        line = path.read_bytes()[: exc.start].count(b"\n") + 1
        raise DataError(path, "not UTF-8 text", where=f"line {line}") from None
    if not text:
        raise DataError(path, "is empty (no header line)", where="line 1")
    reader = csv.reader(io.StringIO(text))
    rows = [(reader.line_num, row) for row in reader]  # line_num: the row's last file line
    header = rows[0][1]
    schema = load_schema(schema_name)
    properties = schema["properties"]
    # a column the schema does not know (a header cut short, another tool's table) or one
    # it requires that is missing: not a table groundrun wrote whole
    unknown = [c for c in header if c not in properties]
    if unknown or len(set(header)) != len(header):
        what = f"unknown column(s) {unknown}" if unknown else "a column named twice"
        raise DataError(path, f"{what}; not a table written by groundrun", where="line 1")
    missing = [c for c in schema.get("required", []) if c not in header]
    if missing:
        more = f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""
        raise DataError(
            path,
            f"has no column {missing[0]!r}{more}, which groundrun writes; not a whole table "
            "written by groundrun (cut short, or edited)",
            where="line 1",
        )
    if not text.endswith("\n"):
        raise DataError(
            path,
            "ends in the middle of a row (the file was cut short)",
            where=f"line {rows[-1][0]}",
        )
    for number, row in rows[1:]:
        if len(row) != len(header):
            raise DataError(
                path,
                f"{len(row)} fields where the header has {len(header)} (the row is cut or shifted)",
                where=f"line {number}",
            )
        for column, field_text in zip(header, row):
            problem = _field_problem(field_text, properties[column])
            if problem:
                raise DataError(path, problem, where=f"line {number}, column {column!r}")
    # text columns stay text: a trial "007" is not the number 7 (its files are named 007)
    text_columns = {c: str for c in header if column_kinds(properties[c]) & {"string"} or "enum" in properties[c]}  # fmt: skip
    frame = pd.read_csv(path, dtype=text_columns, keep_default_na=False, na_values=[""])
    return frame


def column_kinds(spec: Mapping[str, Any]) -> set[str]:
    """The JSON types a schema property allows, as a set (``{"number", "null"}``)."""
    kinds = spec.get("type")
    return {kinds} if isinstance(kinds, str) else set(kinds or [])


def _field_problem(text: str, spec: Mapping[str, Any]) -> str | None:
    kinds = column_kinds(spec)
    allowed = spec.get("enum")
    if allowed is not None:
        if text == "" and (None in allowed or "" in allowed or "null" in kinds):
            return None
        if text not in allowed:
            shown = ", ".join(repr(v) for v in allowed if v)
            return f"{text!r} is not one of {shown}"
        return None
    if not kinds or "string" in kinds:
        return None
    if text == "":
        return None if "null" in kinds else "empty field where a value is required"
    if "boolean" in kinds and text in ("True", "False", "true", "false"):
        return None
    try:
        value = float(text)
    except ValueError:
        return f"{text!r} is not a {' or '.join(sorted(kinds - {'null'}))}"
    if value != value:
        # groundrun writes a missing value as an empty field, never as text
        return f"{text!r} where a number is required" + (
            " (a missing value is an empty field)" if "null" in kinds else ""
        )
    if "integer" in kinds and "number" not in kinds and not value.is_integer():
        return f"{text!r} is not an integer"
    if "boolean" in kinds and "number" not in kinds and "integer" not in kinds:
        return f"{text!r} is not True or False"
    return None

"""The JSON Schemas in ``data_schemas/`` and validation against them.

Every file the pipeline reads (``trial.json``, the settings file, the segment
table) or writes (its tables) has a schema there. Validation errors name the
file and the key, and list every problem, not only the first.

The schemas live in the repository's top-level ``data_schemas/`` folder, which is
installed as the package ``pipeline.data_schemas`` (see ``setup.py``), so they are
found the same way from a checkout, an editable install and a wheel.
"""

from __future__ import annotations

import functools
import importlib.resources
import json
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

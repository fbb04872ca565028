"""A lab's description (``lab.json``) and its resolution into one trial's description.

A lab records hundreds of trials with the same cameras, plates, calibrations,
channel and landmark names and segment model. ``lab.json``
(``data_schemas/lab.schema.json``) says so once: ``defaults`` hold any key of a
trial description, ``sessions`` hold what changes between calibration sessions
(DLT coefficients, grid images, plate calibrations, ...). A ``trial.json`` with
``schema_version`` 2 (``data_schemas/trial_v2.schema.json``) then holds only what
is per trial (ids, body mass, files, the ``session``) and may override any key.

Resolution, key by key: lab ``defaults`` ← the trial's session ← ``trial.json``.
Objects merge key by key; any other value (a list, a number, ``null``) replaces
the one below it. ``plates`` is a list in the layer that introduces it; a later
layer may give it as an object keyed by plate id (``{"2": {"bias_window_s":
[0, 0.05]}}``), merged onto the plate with that id. The result is a complete
``schema_version`` 1 description, checked by ``trial.schema.json`` like any
``trial.json``; every key records its origin (file and key) for error messages
and ``groundrun validate --show``.

Paths written in the lab are relative to the lab file's folder and may not leave
it; in the resolved description they are rewritten relative to the trial folder
(so ``../calibration/2012-05-03/dlt.csv``), and the lab folder is an allowed root
for them (:attr:`ResolvedDescription.roots`). A ``schema_version`` 1 ``trial.json``
is complete on its own and is never merged with a lab.

Which lab: the trial's own ``"lab"`` key (a path relative to the trial folder),
else the file given on the command line (``--lab``), else ``lab.json`` in the
folder holding the trial folder (the trials folder).
"""

from __future__ import annotations

import copy
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pipeline.errors import DataError
from pipeline.fileio import read_json_object, sha256_of_file
from pipeline.trial.checks import schema_problems_beside_placeholders

LAB_FILE = "lab.json"

#: Keys of a trial description that hold file paths (lists: every entry is a path).
PATH_KEYS = (
    ("forces", "file"),
    ("kinematics", "points_2d"),
    ("kinematics", "points_3d"),
    ("kinematics", "dlt_coefficients"),
    ("kinematics", "offsets"),
    ("kinematics", "residuals_3d"),
    ("kinematics", "camera_calibrations"),
    ("kinematics", "undistortion", "grid_images"),
    ("kinematics", "undistortion", "model_file"),
)

# Keys of a v2 trial.json that belong to the trial layer and are not part of the
# resolved description.
_TRIAL_ONLY_KEYS = ("lab", "session")


@dataclass(frozen=True)
class ResolvedDescription:
    """A trial's complete description and where each key came from.

    Attributes
    ----------
    spec : dict
        The ``schema_version`` 1 description (what a complete ``trial.json`` holds).
    origins : dict of str to (str, str)
        Resolved key path (``"plates[1].bias_window_s"``, lists of numbers are one
        key) -> ``(file, key in that file)``.
    lab_file : Path or None
        The lab description used, if any.
    lab_sha256 : str or None
        Its SHA-256.
    session : str or None
        The calibration session selected.
    roots : tuple of Path
        Folders the description's paths may lie in: the trial folder, and the lab
        file's folder when a lab is used.
    """

    spec: dict[str, Any]
    origins: dict[str, tuple[str, str]] = field(default_factory=dict)
    lab_file: Path | None = None
    lab_sha256: str | None = None
    session: str | None = None
    roots: tuple[Path, ...] = ()

    def origin_of(self, key: str) -> tuple[str, str] | None:
        """The origin of ``key`` or of its nearest parent key that has one."""
        probe = key
        while probe:
            if probe in self.origins:
                return self.origins[probe]
            cut = max(probe.rfind("."), probe.rfind("["))
            probe = probe[:cut] if cut > 0 else ""
        return None


def find_lab_file(
    trial_dir: Path, spec: dict[str, Any], *, lab: str | os.PathLike | None, source: str
) -> Path | None:
    """The lab file a ``schema_version`` 2 trial uses (see the module docstring), or None."""
    named = spec.get("lab")
    if isinstance(named, str) and named:
        if os.path.isabs(named):
            raise DataError(source, "must be relative to the trial folder", where="key 'lab'")
        path = (trial_dir / named).resolve()
        if not path.is_file():
            raise DataError(source, f"lab file {named!r} not found", where="key 'lab'")
        return path
    if lab is not None:
        path = Path(lab).resolve()
        if not path.is_file():
            raise DataError(path, "lab file not found (--lab)")
        return path
    candidate = trial_dir.parent / LAB_FILE
    return candidate.resolve() if candidate.is_file() else None


def lab_problems(lab_spec: dict[str, Any], source: str) -> list[DataError]:
    """Schema violations of a parsed ``lab.json``, each naming its key."""
    # placeholders (groundrun init) are named once the description is resolved
    return schema_problems_beside_placeholders(lab_spec, "lab.schema.json", source)


def resolve_description(
    trial_dir: Path, spec: dict[str, Any], *, lab: str | os.PathLike | None = None
) -> tuple[ResolvedDescription | None, list[DataError]]:
    """Resolve a parsed ``trial.json`` into a complete description (see the module docstring).

    Parameters
    ----------
    trial_dir : Path
        The trial folder (absolute).
    spec : dict
        The parsed ``trial.json``.
    lab : path-like, optional
        The lab file given on the command line (``--lab``).

    Returns
    -------
    resolved : ResolvedDescription or None
        None when the trial or its lab description is unusable.
    problems : list of DataError
        Problems of ``trial.json`` (v2 schema), of the lab file (its schema, an
        unknown session, paths leaving its folder); the resolved description is
        checked afterwards by :func:`pipeline.trial.checks.description_problems`.
    """
    trial_dir = Path(trial_dir)
    source = str(trial_dir / "trial.json")
    if spec.get("schema_version") != 2:
        origins = {key: (source, key) for key in _leaf_keys(spec)}
        return ResolvedDescription(spec=spec, origins=origins, roots=(trial_dir,)), []
    problems = schema_problems_beside_placeholders(spec, "trial_v2.schema.json", source)
    if problems:
        return None, problems
    try:
        lab_path = find_lab_file(trial_dir, spec, lab=lab, source=source)
    except DataError as exc:
        return None, [exc]
    layers: list[tuple[str, str, dict[str, Any]]] = []  # (file, key prefix in that file, partial)
    lab_sha = None
    session = spec.get("session")
    roots = [trial_dir]
    if lab_path is None:
        if session is not None:
            return None, [
                DataError(
                    source,
                    f"selects session {session!r} but no lab file was found (no 'lab' key, no "
                    f"--lab, no {LAB_FILE} beside the trial folder)",
                    where="key 'session'",
                )
            ]
    else:
        lab_source = str(lab_path)
        try:
            lab_spec = read_json_object(lab_path, "the lab description")
        except DataError as exc:
            return None, [exc]
        problems = lab_problems(lab_spec, lab_source)
        if problems:
            return None, problems
        lab_sha = sha256_of_file(lab_path)
        lab_dir = lab_path.parent
        roots.append(lab_dir)
        sessions = lab_spec.get("sessions") or {}
        if session is None:
            session = lab_spec.get("default_session")
        if session is not None and session not in sessions:
            where_source, where_key = (
                (source, "session") if "session" in spec else (lab_source, "default_session")
            )
            return None, [
                DataError(
                    where_source,
                    f"session {session!r} is not in {lab_source} (sessions: "
                    f"{', '.join(sorted(sessions)) or 'none'})",
                    where=f"key '{where_key}'",
                )
            ]
        try:
            layers.append(
                (
                    lab_source,
                    "defaults",
                    _rebase_paths(
                        lab_spec.get("defaults") or {}, lab_dir, trial_dir, lab_source, "defaults"
                    ),
                )
            )
            if session is not None:
                prefix = f"sessions.{session}"
                layers.append(
                    (
                        lab_source,
                        prefix,
                        _rebase_paths(sessions[session], lab_dir, trial_dir, lab_source, prefix),
                    )
                )
        except DataError as exc:
            return None, [exc]
    trial_layer = {k: v for k, v in spec.items() if k not in _TRIAL_ONLY_KEYS}
    layers.append((source, "", trial_layer))
    merged: dict[str, Any] = {}
    origins: dict[str, tuple[str, str]] = {}
    for file, prefix, layer in layers:
        try:
            _merge(merged, origins, layer, file=file, prefix=prefix, path="")
        except DataError as exc:
            return None, [exc]
    merged["schema_version"] = 1
    origins["schema_version"] = (source, "schema_version")
    return (
        ResolvedDescription(
            spec=merged,
            origins=origins,
            lab_file=lab_path,
            lab_sha256=lab_sha,
            session=session,
            roots=tuple(roots),
        ),
        [],
    )


def _join(prefix: str, key: str) -> str:
    return f"{prefix}.{key}" if prefix else key


def _merge(
    target: dict[str, Any],
    origins: dict[str, tuple[str, str]],
    layer: dict[str, Any],
    *,
    file: str,
    prefix: str,
    path: str,
) -> None:
    for key, value in layer.items():
        here = _join(path, key)
        written = _join(prefix, key)
        if here == "plates" and isinstance(value, dict):
            _merge_plates_by_id(target, origins, value, file=file, prefix=written)
            continue
        if isinstance(value, dict) and isinstance(target.get(key), dict):
            _merge(target[key], origins, value, file=file, prefix=written, path=here)
            continue
        _forget(origins, here)
        target[key] = copy.deepcopy(value)
        for leaf in _leaf_keys(value, here):
            origins[leaf] = (file, _join(prefix, leaf[len(path) + 1 :] if path else leaf))


def _merge_plates_by_id(
    target: dict[str, Any],
    origins: dict[str, tuple[str, str]],
    by_id: dict[str, Any],
    *,
    file: str,
    prefix: str,
) -> None:
    plates = target.get("plates")
    if not isinstance(plates, list):
        raise DataError(
            file,
            "plates given by id, but no earlier layer (lab defaults or session) lists the plates",
            where=f"key '{prefix}'",
        )
    index = {str(p.get("id")): i for i, p in enumerate(plates) if isinstance(p, dict)}
    for plate_id, override in by_id.items():
        if plate_id not in index:
            raise DataError(
                file,
                f"no plate with id {plate_id} below this layer (ids: {', '.join(index)})",
                where=f"key '{prefix}.{plate_id}'",
            )
        i = index[plate_id]
        for key, value in override.items():
            here = f"plates[{i}].{key}"
            if isinstance(value, dict) and isinstance(plates[i].get(key), dict):
                _merge(
                    plates[i][key],
                    origins,
                    value,
                    file=file,
                    prefix=f"{prefix}.{plate_id}.{key}",
                    path=here,
                )
                continue
            _forget(origins, here)
            plates[i][key] = copy.deepcopy(value)
            for leaf in _leaf_keys(value, here):
                origins[leaf] = (file, f"{prefix}.{plate_id}" + leaf[len(f"plates[{i}]") :])


def _forget(origins: dict[str, tuple[str, str]], key: str) -> None:
    for old in [k for k in origins if k == key or k.startswith((key + ".", key + "["))]:
        del origins[old]


def _leaf_keys(value: Any, path: str = "") -> list[str]:
    """Key paths of the leaves of ``value``; a list of scalars (a vector, a matrix) is one leaf."""
    if isinstance(value, dict) and value:
        keys: list[str] = []
        for key, item in value.items():
            keys += _leaf_keys(item, _join(path, key))
        return keys
    if isinstance(value, list) and any(isinstance(item, dict) for item in value):
        keys = []
        for i, item in enumerate(value):
            keys += _leaf_keys(item, f"{path}[{i}]")
        return keys
    return [path] if path else []


def _rebase_paths(
    layer: dict[str, Any], lab_dir: Path, trial_dir: Path, source: str, prefix: str
) -> dict[str, Any]:
    """A copy of a lab layer whose paths are relative to ``trial_dir`` (checked to stay in ``lab_dir``)."""
    layer = copy.deepcopy(layer)

    def rebase(value: Any, key: str) -> Any:
        if isinstance(value, list):
            return [rebase(item, f"{key}[{j}]") for j, item in enumerate(value)]
        if not isinstance(value, str):
            return value
        if os.path.isabs(value):
            raise DataError(
                source,
                f"path {value!r} must be relative to the lab file's folder",
                where=f"key '{key}'",
            )
        target = (lab_dir / value).resolve()
        if target != lab_dir and lab_dir not in target.parents:
            raise DataError(
                source, f"path {value!r} leaves the lab file's folder", where=f"key '{key}'"
            )
        return os.path.relpath(target, trial_dir)

    for keys in PATH_KEYS:
        node = layer
        for part in keys[:-1]:
            node = node.get(part) if isinstance(node, dict) else None
        if isinstance(node, dict) and keys[-1] in node:
            node[keys[-1]] = rebase(node[keys[-1]], f"{prefix}." + ".".join(keys))
    plates = layer.get("plates")
    entries = (
        enumerate(plates)
        if isinstance(plates, list)
        else plates.items()
        if isinstance(plates, dict)
        else []
    )
    for i, plate in entries:
        calibration = plate.get("calibration") if isinstance(plate, dict) else None
        if isinstance(calibration, dict) and isinstance(calibration.get("file"), str):
            where = f"{prefix}.plates[{i}]" if isinstance(plates, list) else f"{prefix}.plates.{i}"
            calibration["file"] = rebase(calibration["file"], f"{where}.calibration.file")
    table = layer.get("segment_table")
    if isinstance(table, str) and not table.startswith("builtin:"):
        layer["segment_table"] = rebase(table, f"{prefix}.segment_table")
    return layer


def describe_origins(resolved: ResolvedDescription) -> list[str]:
    """The resolved description, one key a line, each with the file and key it came from.

    Lines read ``key = value    <- file: key``, in the order of the description;
    ``groundrun validate --show`` prints them.
    """
    lines = []
    if resolved.lab_file is not None:
        lines.append(f"# lab {resolved.lab_file} (sha256 {resolved.lab_sha256})")
        lines.append(f"# session {resolved.session if resolved.session else '(none)'}")
    for key in _leaf_keys(resolved.spec):
        value = _value_at(resolved.spec, key)
        origin = resolved.origin_of(key)
        where = f"{origin[0]}: {origin[1]}" if origin else "(resolution)"
        lines.append(f"{key} = {json.dumps(value, ensure_ascii=False)}    <- {where}")
    return lines


def _value_at(spec: Any, key: str) -> Any:
    node = spec
    for part in key.replace("[", ".[").split("."):
        if not part:
            continue
        node = node[int(part[1:-1])] if part.startswith("[") else node[part]
    return node

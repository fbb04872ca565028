"""The scan directory (manifest + one file per finished chunk) and the assembled dataset.

Layout of a scan directory::

    SCAN_DIR/
      manifest.json          # what the chunks are results of (see build_manifest)
      chunk_000000.npz       # one per finished chunk, written atomically
      chunk_000001.npz
      ...

A chunk file exists only once its chunk is complete (it is written to a
temporary name and renamed), so the set of files *is* the progress of the
scan, and a scan killed at any moment resumes by computing the chunks whose
files are missing. Each chunk file carries the manifest's fingerprint and its
point range, and is checked against them when read.

The final result is one :class:`xarray.Dataset` over
``(k_hat, phi0_deg | alpha0_deg, energy_hat)`` written as NetCDF-4 with the
h5netcdf engine, one variable at a time, so that at most one full-size
variable is in memory at once. Each variable (data and coordinates) carries the SHA-256 of
its values and attributes (:data:`DIGEST_ATTR`, see :func:`variable_digest`), and the
dataset that of its global attributes (:data:`ATTRIBUTES_DIGEST_ATTR`), checked when the
dataset is read back (:func:`load_scan`): HDF5 checks its own metadata but not the data or
the attributes' text, so a byte changed there would otherwise be read as a wrong number.
"""

from __future__ import annotations

import contextlib
import gc
import hashlib
import json
import os
import sys
import zipfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from pipeline import __version__
from pipeline.errors import DataError
from pipeline.fileio import atomic_path, write_json_atomic
from pipeline.scan.grid import Chunk, Grid, grid_from_dict

FORMAT = "groundrun-scan"
FORMAT_VERSION = 1
MANIFEST_NAME = "manifest.json"

# Manifest keys compared on resume, in the order a difference is reported.
_COMPARED_KEYS = (
    "format",
    "format_version",
    "grid",
    "policy",
    "chunk_points",
    "evaluator",
    "evaluator_version",
    "options",
    "settings_digest",
    "package_version",
)

_COORD_ATTRS = {
    "k_hat": {"units": "1", "long_name": "dimensionless stiffness k_hat = leg rest length l0_hat"},
    "phi0_deg": {"units": "deg", "long_name": "aperture angle between the legs at touch-down phi0"},
    "alpha0_deg": {"units": "deg", "long_name": "angle of attack at touch-down alpha0"},
    "energy_hat": {"units": "1", "long_name": "dimensionless system energy E_hat"},
}


def build_manifest(
    grid: Grid,
    *,
    chunk_points: int,
    evaluator: str,
    evaluator_version: str,
    options: Mapping[str, Any],
    settings: Mapping[str, Any],
    settings_digest: str,
) -> dict[str, Any]:
    """The manifest of a scan: everything its chunks depend on.

    Parameters
    ----------
    grid : Grid
    chunk_points : int
        Points per chunk (setting ``scan.chunk_points``).
    evaluator, evaluator_version : str
        ``"module:function"`` and its module's ``VERSION``.
    options : dict
        The evaluator's options (solver tolerances etc.).
    settings : dict
        All settings in effect (recorded for provenance).
    settings_digest : str
        :meth:`pipeline.settings.Settings.digest` of them (compared on resume).

    Returns
    -------
    dict
        JSON-serializable; its ``fingerprint`` is the SHA-256 of the other keys.
    """

    manifest = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "grid": grid.to_dict(),
        "grid_fingerprint": grid.fingerprint(),
        "policy": grid.policy,
        "chunk_points": int(chunk_points),
        "n_chunks": -(-grid.n_points // int(chunk_points)),
        "evaluator": evaluator,
        "evaluator_version": evaluator_version,
        "options": json.loads(json.dumps(dict(options))),
        "settings_digest": settings_digest,
        "settings": json.loads(json.dumps(dict(settings))),
        "package_version": __version__,
    }
    manifest["fingerprint"] = manifest_fingerprint(manifest)
    return manifest


def manifest_fingerprint(manifest: Mapping[str, Any]) -> str:
    """SHA-256 (hex) of the canonical JSON of the compared manifest keys."""
    compared = {key: manifest.get(key) for key in _COMPARED_KEYS}
    canonical = json.dumps(compared, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()


def _first_difference(old: Any, new: Any, key: str) -> tuple[str, Any, Any] | None:
    if isinstance(old, Mapping) and isinstance(new, Mapping):
        for sub in sorted(set(old) | set(new)):
            found = _first_difference(old.get(sub), new.get(sub), f"{key}.{sub}")
            if found:
                return found
        return None
    if isinstance(old, list) and isinstance(new, list) and len(old) == len(new):
        for i, (a, b) in enumerate(zip(old, new)):
            found = _first_difference(a, b, f"{key}[{i}]")
            if found:
                return found
        return None
    return None if old == new else (key, old, new)


def open_scan_dir(scan_dir: str | os.PathLike, manifest: Mapping[str, Any]) -> Path:
    """Create ``scan_dir`` with ``manifest``, or check that an existing one matches.

    Parameters
    ----------
    scan_dir : path
    manifest : dict
        From :func:`build_manifest`.

    Returns
    -------
    Path
        The scan directory.

    Raises
    ------
    DataError
        If the directory holds a manifest that differs in a compared key
        (grid, policy, chunk size, evaluator, its VERSION, options, settings
        digest, package version); the message names the first difference.
    """
    scan_dir = Path(scan_dir)
    path = scan_dir / MANIFEST_NAME
    if path.is_file():
        try:
            old = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as exc:
            raise DataError(path, f"unreadable scan manifest ({exc})") from None
        for key in _COMPARED_KEYS:
            found = _first_difference(old.get(key), manifest.get(key), key)
            if found:
                where, was, now = found
                raise DataError(
                    path,
                    f"this scan directory holds chunks of a different scan ({was!r} there, {now!r} now); "
                    "use another --scan-dir or delete this one",
                    where=f"key '{where}'",
                )
        return scan_dir
    if scan_dir.exists() and any(scan_dir.iterdir()):
        raise DataError(
            scan_dir,
            "exists, is not empty and has no manifest.json; refusing to write chunks into it",
        )
    write_json_atomic(path, manifest)
    return scan_dir


def chunk_path(scan_dir: str | os.PathLike, index: int) -> Path:
    """File of chunk ``index`` in ``scan_dir``."""
    return Path(scan_dir) / f"chunk_{index:06d}.npz"


def finished_chunks(scan_dir: str | os.PathLike, n_chunks: int) -> set[int]:
    """Indices of the chunks whose files exist (complete, since they are renamed into place)."""
    return {i for i in range(n_chunks) if chunk_path(scan_dir, i).is_file()}


def write_chunk(
    scan_dir: str | os.PathLike,
    chunk: Chunk,
    results: Mapping[str, np.ndarray],
    *,
    fingerprint: str,
) -> Path:
    """Write one chunk's results atomically (uncompressed npz, no pickles).

    Parameters
    ----------
    scan_dir : path
    chunk : Chunk
    results : dict of str to ndarray, each (chunk.n_points,)
        Checked by :func:`pipeline.scan.evaluator.check_chunk_result`.
    fingerprint : str
        The manifest's fingerprint, stored with the chunk.
    """
    destination = chunk_path(scan_dir, chunk.index)
    arrays = {name: np.asarray(values) for name, values in results.items()}
    arrays["__range__"] = np.array([chunk.index, chunk.start, chunk.stop], dtype=np.int64)
    arrays["__fingerprint__"] = np.array(fingerprint)
    with atomic_path(destination) as tmp, open(tmp, "wb") as handle:
        np.savez(handle, **arrays)
    return destination


def _open_chunk(scan_dir: Path, chunk: Chunk, fingerprint: str) -> Any:
    path = chunk_path(scan_dir, chunk.index)
    try:
        data = np.load(path, allow_pickle=False)
        fingerprint_found, range_found = str(data["__fingerprint__"]), data["__range__"]
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        raise DataError(
            path, f"unreadable chunk file ({exc}); delete it to recompute the chunk"
        ) from None
    if fingerprint_found != fingerprint:
        raise DataError(
            path,
            "chunk of a different scan (fingerprint differs from manifest.json)",
            where="key '__fingerprint__'",
        )
    if range_found.tolist() != [chunk.index, chunk.start, chunk.stop]:
        raise DataError(
            path,
            f"covers points {range_found.tolist()[1:]}, expected [{chunk.start}, {chunk.stop}]",
            where="key '__range__'",
        )
    return data


def chunk_variables(
    scan_dir: str | os.PathLike, chunk: Chunk, fingerprint: str
) -> dict[str, np.dtype]:
    """Names and dtypes of the variables in one chunk file."""
    with _open_chunk(Path(scan_dir), chunk, fingerprint) as data:
        return {
            name: _read_member(Path(scan_dir), chunk, data, name).dtype
            for name in data.files
            if not name.startswith("__")
        }


def assemble_dataset(
    scan_dir: str | os.PathLike,
    out: str | os.PathLike,
    *,
    grid: Grid,
    chunk_list: list[Chunk],
    manifest: Mapping[str, Any],
    variables: Mapping[str, Mapping[str, str]] | None = None,
) -> Path:
    """Assemble the chunk files into one NetCDF file, one variable at a time.

    Parameters
    ----------
    scan_dir : path
        A complete scan directory.
    out : path
        The NetCDF file (written atomically, h5netcdf engine).
    grid : Grid
    chunk_list : list of Chunk
        All chunks of the grid (:func:`pipeline.scan.grid.chunks`).
    manifest : dict
        The scan's manifest; its grid, policy, evaluator, VERSION, options,
        settings and package version become attributes (JSON strings where
        structured).
    variables : dict, optional
        Per-variable NetCDF attributes (the evaluator's ``VARIABLES``).

    Returns
    -------
    Path
        ``out``.

    Notes
    -----
    Each chunk file is read once. Peak memory is every variable at full size (8 bytes per
    point for floats and integers, 4 for the codes of a string variable, which is written
    as variable-length strings), within the scan's estimate
    (:func:`pipeline.scan.grid.scan_memory_bytes`).
    """
    import xarray as xr

    scan_dir = Path(scan_dir)
    fingerprint = manifest["fingerprint"]
    kinds = chunk_variables(scan_dir, chunk_list[0], fingerprint)
    # every chunk file is opened once (opening a zip costs more than reading a member):
    # numbers straight into the full-size arrays, strings as int32 codes of their labels
    numbers = {
        name: np.empty(grid.n_points, dtype=dtype)
        for name, dtype in kinds.items()
        if dtype.kind != "U"
    }
    codes = {
        name: np.empty(grid.n_points, dtype=np.int32)
        for name, dtype in kinds.items()
        if dtype.kind == "U"
    }
    labels: dict[str, dict[str, int]] = {name: {} for name in codes}
    for chunk in chunk_list:
        with _open_chunk(scan_dir, chunk, fingerprint) as data:
            _check_chunk_variables(scan_dir, chunk, data, kinds)
            for name, dtype in kinds.items():
                values = _chunk_variable(scan_dir, chunk, data, name, dtype)
                if name in numbers:
                    numbers[name][chunk.start : chunk.stop] = values
                    continue
                found, inverse = np.unique(values, return_inverse=True)
                index = labels[name]
                mapping = np.array(
                    [index.setdefault(str(label), len(index)) for label in found], dtype=np.int32
                )
                codes[name][chunk.start : chunk.stop] = mapping[inverse]
    coords = grid.coords()
    attrs = dataset_attributes(manifest)
    out = Path(out)
    with atomic_path(out) as tmp:
        coord_ds = xr.Dataset(
            coords={
                name: (name, values, _with_digest(values, _COORD_ATTRS[name]))
                for name, values in coords.items()
            }
        )
        coord_ds.attrs.update(attrs)
        coord_ds.attrs[ATTRIBUTES_DIGEST_ATTR] = attributes_digest(attrs)
        coord_ds.to_netcdf(tmp, mode="w", engine="h5netcdf")
        for name in kinds:
            var_attrs = dict((variables or {}).get(name, {}))
            if name in codes:
                names = list(labels[name])
                var_attrs = _with_digest(np.array(names, dtype=str)[codes[name]], var_attrs)
                _write_strings(
                    tmp, name, codes.pop(name).reshape(grid.shape), names,
                    dims=grid.dims, attrs=var_attrs,
                )  # fmt: skip
                continue
            var_attrs = _with_digest(numbers[name], var_attrs)
            ds = xr.Dataset({name: (grid.dims, numbers.pop(name).reshape(grid.shape), var_attrs)})
            ds.to_netcdf(tmp, mode="a", engine="h5netcdf")
            del ds
    return out


def _check_chunk_variables(
    scan_dir: Path, chunk: Chunk, data: Any, kinds: Mapping[str, np.dtype]
) -> None:
    expected = set(kinds) | {"__range__", "__fingerprint__"}
    if set(data.files) != expected:
        extra = sorted(set(data.files) ^ expected)
        raise DataError(
            chunk_path(scan_dir, chunk.index),
            f"holds other variables than chunk 0 (differing: {', '.join(extra)}); the evaluator broke its contract",
            where=f"key {extra[0]!r}",
        )


def _read_member(scan_dir: Path, chunk: Chunk, data: Any, name: str) -> np.ndarray:
    # a chunk's bytes changed since it was written fail the zip member's CRC-32 here
    try:
        return data[name]
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise DataError(
            chunk_path(scan_dir, chunk.index),
            f"unreadable chunk file ({exc}); delete it to recompute the chunk",
            where=f"key {name!r}",
        ) from None


def _chunk_variable(scan_dir: Path, chunk: Chunk, data: Any, name: str, dtype: np.dtype) -> np.ndarray:  # fmt: skip
    values = _read_member(scan_dir, chunk, data, name)
    if values.dtype.kind != dtype.kind or values.shape != (chunk.n_points,):
        raise DataError(
            chunk_path(scan_dir, chunk.index),
            f"variable has dtype {values.dtype} shape {values.shape}, chunk 0 has {dtype} ({chunk.n_points},)",
            where=f"key {name!r}",
        )
    return values


def _write_strings(
    path: Path,
    name: str,
    codes: np.ndarray,
    labels: list[str],
    *,
    dims: tuple[str, ...],
    attrs: Mapping[str, str],
) -> None:
    """Write a variable-length string variable slab by slab along the first dimension."""
    import h5netcdf
    import h5py

    lookup = np.array(labels, dtype=object)
    with h5netcdf.File(path, "a") as handle:
        variable = handle.create_variable(name, dims, dtype=h5py.string_dtype())
        for key, value in attrs.items():
            variable.attrs[key] = value
        for i in range(codes.shape[0]):
            variable[i, ...] = lookup[codes[i]]


def dataset_attributes(manifest: Mapping[str, Any]) -> dict[str, Any]:
    """NetCDF global attributes of a scan (structured values as JSON strings)."""
    return {
        "groundrun_scan_format": f"{FORMAT}/{FORMAT_VERSION}",
        "policy": manifest["policy"],
        "grid": json.dumps(manifest["grid"], sort_keys=True),
        "grid_fingerprint": manifest["grid_fingerprint"],
        "chunk_points": int(manifest["chunk_points"]),
        "evaluator": manifest["evaluator"],
        "evaluator_version": manifest["evaluator_version"],
        "options": json.dumps(manifest["options"], sort_keys=True),
        "settings": json.dumps(manifest["settings"], sort_keys=True),
        "settings_digest": manifest["settings_digest"],
        "package_version": manifest["package_version"],
        "scan_fingerprint": manifest["fingerprint"],
    }


#: The attribute of each variable (data and coordinates) holding the SHA-256 of its values
#: and its other attributes (:func:`variable_digest`).
DIGEST_ATTR = "content_sha256"
#: The global attribute holding the SHA-256 of the other global attributes (:func:`attributes_digest`).
ATTRIBUTES_DIGEST_ATTR = "attributes_sha256"


def variable_digest(values: Any, attrs: Mapping[str, Any] | None = None) -> str:
    """The SHA-256 of a variable's values and attributes, as stored in its :data:`DIGEST_ATTR`.

    Computed from what is stored alone (no time, no chunking), so that the same results give
    the same digest (a resumed scan's dataset is ``identical`` to an undisturbed one's), and
    from a form the values have
    both when they are written and when xarray has read them back: numbers as little-endian
    bytes with every NaN the same NaN, booleans as bytes, text as the code points of each
    value padded to the longest one (one byte each when all are below 256, as a status
    label's are). The attributes (units, long name) as :func:`attributes_digest` reads them.

    Parameters
    ----------
    values : array-like
        A variable's values, of any shape (flattened in C order).
    attrs : mapping, optional
        Its attributes (:data:`DIGEST_ATTR` itself left out).

    Returns
    -------
    str
        Hexadecimal SHA-256.
    """
    values = np.ascontiguousarray(values).ravel()
    if values.dtype.kind in "OS":
        values = values.astype(str)  # a rarer form of text (object arrays): slower
    if values.dtype.kind == "U":
        canonical = _text_code_points(values)
    elif values.dtype.kind == "f":
        canonical = np.where(np.isnan(values), np.nan, values).astype(
            values.dtype.newbyteorder("<"), copy=False
        )
    else:
        canonical = values.astype(values.dtype.newbyteorder("<"), copy=False)
    digest = hashlib.sha256(f"{values.dtype.kind}{values.size}:".encode())
    digest.update(np.ascontiguousarray(canonical).reshape(-1).view(np.uint8))
    digest.update(_attributes_text(attrs or {}, DIGEST_ATTR).encode())
    return digest.hexdigest()


def attributes_digest(attrs: Mapping[str, Any]) -> str:
    """The SHA-256 of a dataset's global attributes, as stored in :data:`ATTRIBUTES_DIGEST_ATTR`.

    Each attribute as ``key=JSON``, sorted by key; numbers and arrays as the Python values
    they hold, since the file gives back NumPy ones.
    """
    return hashlib.sha256(_attributes_text(attrs, ATTRIBUTES_DIGEST_ATTR).encode()).hexdigest()


def _attributes_text(attrs: Mapping[str, Any], leave_out: str) -> str:
    lines = []
    for key in sorted(attrs):
        if key == leave_out:
            continue
        value = attrs[key]
        value = value.tolist() if hasattr(value, "tolist") else value
        if isinstance(value, list | tuple) and len(value) == 1:
            value = value[0]  # a one-value attribute may come back as a scalar
        lines.append(f"{key}={json.dumps(value, default=str, sort_keys=True)}\n")
    return "".join(lines)


def _with_digest(values: Any, attrs: Mapping[str, Any]) -> dict[str, Any]:
    return {**attrs, DIGEST_ATTR: variable_digest(values, attrs)}


def _text_code_points(text: np.ndarray) -> np.ndarray:
    # (n, width) code points, width the longest value's: the written labels and the text
    # xarray reads back are of that width already, so that the padding check is all it costs
    width = text.dtype.itemsize // 4
    if text.size == 0 or width == 0:
        return np.zeros((text.size, 0), dtype=np.uint8)
    points = text.view(np.uint32).reshape(text.size, width)
    if not points[:, -1].any():
        used = np.flatnonzero(points.any(axis=0))
        points = points[:, : used[-1] + 1 if len(used) else 0]
    return points.astype(np.uint8) if points.size and points.max() < 256 else points


def verify_variables(ds: Any, path: str | os.PathLike, names: Any = None) -> None:
    """Check a dataset against the digests written with it.

    The global attributes (:data:`ATTRIBUTES_DIGEST_ATTR`) and the coordinates are always
    checked (they are small), the data variables ``names`` (all by default) too: each
    variable's values and attributes against its :data:`DIGEST_ATTR`. What was written
    without a digest (datasets of earlier versions) is not checked.

    Parameters
    ----------
    ds : xarray.Dataset
        As opened by :func:`load_scan` (the digests still among the attributes).
    path : path
        The file, for the message.
    names : iterable of str, optional
        The data variables to check (those present); all by default.

    Raises
    ------
    DataError
        Naming the file and the attributes, or the first variable, that are not those written.
    """
    expected = ds.attrs.get(ATTRIBUTES_DIGEST_ATTR)
    if expected is not None and attributes_digest(ds.attrs) != expected:
        raise DataError(
            path,
            "its attributes are not those groundrun wrote (their SHA-256 differs: the file "
            "was damaged or changed since); compute the map again",
            where="attributes",
        )
    data = list(ds.data_vars) if names is None else [n for n in names if n in ds.data_vars]
    for name in [*ds.coords, *data]:
        variable = ds.variables[name]
        expected = variable.attrs.get(DIGEST_ATTR)
        if expected is not None and variable_digest(variable.values, variable.attrs) != expected:
            raise DataError(
                path,
                "its values are not those groundrun wrote (their SHA-256 differs: the file "
                "was damaged or changed since); compute the map again",
                where=f"variable {name!r}",
            )


# How h5py reports a file whose HDF5 metadata is damaged: OSError or ValueError mostly, a
# KeyError for an object whose header fails its checksum, a RuntimeError from the dimension scales.
_UNREADABLE = (OSError, ValueError, KeyError, RuntimeError)


@contextlib.contextmanager
def _quiet_half_opened_files() -> Iterator[None]:
    # An h5netcdf File whose opening failed half-way complains when it is collected
    # ("Exception ignored in: File.close ... AttributeError"), a traceback on stderr after
    # the one-line error. Its complaint, and only that, is dropped.
    default = sys.unraisablehook

    def hook(unraisable: Any) -> None:
        if not (
            isinstance(unraisable.exc_value, AttributeError)
            and "h5netcdf" in getattr(unraisable.object, "__module__", "")
        ):
            default(unraisable)

    sys.unraisablehook = hook
    try:
        yield
    finally:
        sys.unraisablehook = default


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip("'\"")
    return text.splitlines()[0] if text else type(exc).__name__


def load_scan(path: str | os.PathLike, *, lazy: bool = False, verify: Any = None) -> Any:
    """Open a scan's NetCDF file without recomputing anything.

    Parameters
    ----------
    path : path
        A file written by :func:`pipeline.scan.run_scan`.
    lazy : bool
        Keep the file open and read variables on access (for 100³ scans);
        otherwise everything is loaded and the file closed.
    verify : iterable of str, optional
        The data variables whose values are checked against the SHA-256 written with them
        (:func:`verify_variables`; the attributes and coordinates always are). Default: every
        variable when loaded, none when lazy (each checked variable is read whole).

    Returns
    -------
    xarray.Dataset
        Dimensions ``(k_hat, phi0_deg | alpha0_deg, energy_hat)``, the
        evaluator's variables, attributes as written (see :func:`scan_metadata`) less
        the digests (:data:`DIGEST_ATTR`, :data:`ATTRIBUTES_DIGEST_ATTR`): they describe the
        file, and would be stale on a dataset changed in memory and saved again.

    Raises
    ------
    DataError
        If the file is missing, unreadable or not a groundrun scan, or a checked
        variable's values are not those written.
    """
    import xarray as xr

    path = Path(path)
    if not path.is_file():
        raise DataError(path, "scan file not found")
    problem = None
    with _quiet_half_opened_files():
        try:
            ds = xr.open_dataset(path, engine="h5netcdf")
        except _UNREADABLE as exc:
            problem = _first_line(exc)
        if problem is not None:
            gc.collect()  # the half-opened file goes now, while its complaint is kept quiet
    if problem is not None:
        raise DataError(path, f"not a readable NetCDF file ({problem})")
    if not str(ds.attrs.get("groundrun_scan_format", "")).startswith(FORMAT + "/"):
        ds.close()
        raise DataError(
            path,
            "not a groundrun scan (no groundrun_scan_format attribute)",
            where="attribute 'groundrun_scan_format'",
        )
    try:
        if not lazy:
            ds.load()
        # lazy: the attributes and coordinates only, unless asked (a variable is read whole)
        verify_variables(ds, path, verify if verify is not None or not lazy else ())
    except _UNREADABLE as exc:  # HDF5's own checks of what it reads
        ds.close()
        raise DataError(path, f"not a readable NetCDF file ({_first_line(exc)})") from None
    except BaseException:
        ds.close()
        raise
    ds.attrs.pop(ATTRIBUTES_DIGEST_ATTR, None)
    for variable in ds.variables.values():
        variable.attrs.pop(DIGEST_ATTR, None)
    if not lazy:
        ds.close()
    return ds


def scan_metadata(ds: Any) -> dict[str, Any]:
    """The attributes of a scan dataset with JSON strings decoded and the :class:`Grid` rebuilt.

    Returns
    -------
    dict
        The attributes, with ``grid`` a :class:`pipeline.scan.grid.Grid` and
        ``options``, ``settings`` dicts.
    """
    meta = dict(ds.attrs)
    for key in ("options", "settings"):
        meta[key] = json.loads(meta[key])
    meta["grid"] = grid_from_dict(json.loads(meta["grid"]), source="scan dataset")
    return meta

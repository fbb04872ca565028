"""Parameter scans: chunked, resumable, identical on every backend.

A scan evaluates an *evaluator* (see :mod:`pipeline.scan.evaluator` for the
contract) at every point of a regular (k̂, φ0 | α0, Ê) grid
(:mod:`pipeline.scan.grid`), on a local process pool or a Dask cluster
(:mod:`pipeline.scan.engine`), writing one file per finished chunk to a scan
directory and assembling one NetCDF dataset (:mod:`pipeline.scan.store`).
See docs/scan.md.

Examples
--------
>>> import tempfile, pathlib
>>> from pipeline.scan import make_grid, resolve_evaluator, run_scan, load_scan
>>> grid = make_grid(k_hat=(2, 10), angle_deg=(45, 80), energy_hat=(1.5, 15), counts=(3, 2, 4))
>>> out = pathlib.Path(tempfile.mkdtemp()) / "scan.nc"
>>> report = run_scan(grid, resolve_evaluator("admissible"), out=out, backend="serial", progress=False)
>>> ds = load_scan(out)
>>> ds["y_hat_max"].dims, int(ds["admissible"].sum())
(('k_hat', 'phi0_deg', 'energy_hat'), 16)
"""

import importlib

# Each name is imported from its module when first asked for, so that importing one of the
# light modules (the grid, the CLI options) does not load the engine and its dependencies
# (``groundrun --help`` builds every command's options).
_WHERE = {
    "BACKENDS": "engine",
    "ScanFailed": "engine",
    "ScanReport": "engine",
    "run_scan": "engine",
    "EVALUATOR_ALIASES": "evaluator",
    "EvaluatorError": "evaluator",
    "EvaluatorSpec": "evaluator",
    "check_chunk_result": "evaluator",
    "resolve_evaluator": "evaluator",
    "PAPER_DOMAIN": "grid",
    "POLICIES": "grid",
    "Axis": "grid",
    "Chunk": "grid",
    "Grid": "grid",
    "chunks": "grid",
    "grid_from_dict": "grid",
    "make_grid": "grid",
    "load_scan": "store",
    "scan_metadata": "store",
}


def __getattr__(name: str):
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_WHERE[name]}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_WHERE])


__all__ = [
    "BACKENDS",
    "EVALUATOR_ALIASES",
    "PAPER_DOMAIN",
    "POLICIES",
    "Axis",
    "Chunk",
    "EvaluatorError",
    "EvaluatorSpec",
    "Grid",
    "ScanFailed",
    "ScanReport",
    "check_chunk_result",
    "chunks",
    "grid_from_dict",
    "load_scan",
    "make_grid",
    "resolve_evaluator",
    "run_scan",
    "scan_metadata",
]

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

from pipeline.scan.engine import BACKENDS, ScanFailed, ScanReport, run_scan
from pipeline.scan.evaluator import (
    EVALUATOR_ALIASES,
    EvaluatorError,
    EvaluatorSpec,
    check_chunk_result,
    resolve_evaluator,
)
from pipeline.scan.grid import (
    PAPER_DOMAIN,
    POLICIES,
    Axis,
    Chunk,
    Grid,
    chunks,
    grid_from_dict,
    make_grid,
)
from pipeline.scan.store import load_scan, scan_metadata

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

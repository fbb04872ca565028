"""Steps to fall over every periodic point of a saved map, on the scan engine.

:func:`perturbation_scan` reuses :func:`pipeline.scan.run_scan` — its backends
(local pool, Dask), deterministic chunks and resume — with the evaluator
:func:`pipeline.perturb.scan_eval.evaluate_chunk` over the map's own grid.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pipeline.fileio import sha256_of_file
from pipeline.perturb.experiment import RunOptions
from pipeline.perturb.rules import ORDERS, RULE_KEYS
from pipeline.perturb.scan_eval import MAP_VARIABLES, load_map, variables_for
from pipeline.scan import load_scan, resolve_evaluator, run_scan, scan_metadata
from pipeline.settings import default_settings
from pipeline.validation import check_option, check_range

EVALUATOR_PATH = "pipeline.perturb.scan_eval:evaluate_chunk"


def perturbation_options(
    map_file: str | os.PathLike,
    settings: Any,
    *,
    orders: Sequence[str] = ORDERS,
    height_fraction: float | None = None,
    policy: str | None = None,
) -> dict[str, Any]:
    """Evaluator options for a map: its path and hash, orders, height, rules and integration.

    Parameters
    ----------
    map_file : path
        A map saved by the scan engine (``groundrun map``).
    settings : pipeline.settings.Settings
        ``[perturb]`` rules and integrator tolerances, ``[solver]`` budgets.
    orders : sequence of {"down-up", "up-down"}
    height_fraction : float, optional
        h / l̂0 (default ``[perturb] height_fraction``).
    policy : {"aperture", "attack"}, optional
        Policy of the runs (default: the map's).

    Returns
    -------
    dict
        JSON-serializable options (they enter the scan's manifest, so a changed rule
        or map never mixes with old chunks).
    """

    map_file = Path(map_file).resolve()
    orders = [check_option(order, ORDERS, name="order") for order in orders]
    if height_fraction is None:
        height_fraction = settings["perturb"]["height_fraction"]
    height_fraction = check_range(height_fraction, name="height_fraction", low=0.0, high=1.0)
    if policy is not None:
        check_option(policy, ("aperture", "attack"), name="policy")
    return {
        "map_file": str(map_file),
        "map_sha256": sha256_of_file(map_file),
        "policy": policy,
        "orders": orders,
        "height_fraction": height_fraction,
        "rules": {key: settings["perturb"][key] for key in RULE_KEYS},
        "run_options": RunOptions.from_settings(settings).to_dict(),
    }


def check_map(options: dict[str, Any]) -> int:
    """Read the map named in evaluator ``options`` as a worker would; return its periodic-point count.

    Raises
    ------
    DataError
        If the map lacks the fixed-point variables or changed since the options were made.
    """

    names = {**MAP_VARIABLES, **options.get("map_variables", {})}
    data = load_map(
        options["map_file"], options.get("map_sha256", ""), tuple(sorted(names.items()))
    )
    return int(data["periodic"].sum())


def perturbation_scan(
    map_file: str | os.PathLike,
    *,
    out: str | os.PathLike,
    settings: Any = None,
    orders: Sequence[str] = ORDERS,
    height_fraction: float | None = None,
    policy: str | None = None,
    **engine: Any,
):
    """Run the steps-to-fall experiment from every periodic point of ``map_file``.

    Parameters
    ----------
    map_file : path
        Saved map (NetCDF from :func:`pipeline.scan.run_scan`) with per-point fixed
        points ``y_hat``, ``x_rel_hat`` and ``status`` (or a bool ``periodic``).
    out : path
        NetCDF dataset to write (atomically), over the map's grid.
    settings : pipeline.settings.Settings, optional
        Default: the packaged settings.
    orders, height_fraction, policy
        See :func:`perturbation_options`.
    **engine
        ``backend``, ``workers``, ``scheduler``, ``scan_dir``, ``progress``, ``client``
        of :func:`pipeline.scan.run_scan`.

    Returns
    -------
    pipeline.scan.engine.ScanReport
        Where the dataset went, chunks computed and reused.
    """

    settings = settings if settings is not None else default_settings()
    map_ds = load_scan(map_file, lazy=True)
    try:
        grid = scan_metadata(map_ds)["grid"]
    finally:
        map_ds.close()
    options = perturbation_options(
        map_file, settings, orders=orders, height_fraction=height_fraction, policy=policy
    )
    # check the map in the client, so that a bad map is one line here, not a failed chunk on a worker
    check_map(options)
    spec = resolve_evaluator(EVALUATOR_PATH, options=options)
    spec = type(spec)(spec.path, spec.version, spec.options, variables_for(options["orders"]))
    return run_scan(grid, spec, out=Path(out), settings=settings, **engine)

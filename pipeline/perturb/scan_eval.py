"""Scan evaluator: the steps-to-fall experiment from every periodic point of a saved map.

Contract: :mod:`pipeline.scan.evaluator`. The scan runs over the map's own grid; at
each point the evaluator looks the fixed point (ŷ*, x̂_rel*) up in the map file
(``options["map_file"]``, checked against ``options["map_sha256"]``) and, where the
map has a periodic solution, runs :func:`pipeline.perturb.experiment.run_from_state`
for every order in ``options["orders"]``. Points are independent (no warm start), so
the result depends on nothing but the point, the map and the options.

The run policy (``options["policy"]``) may differ from the map's: the fixed-angle-of-
attack experiment on a fixed-aperture map uses α0 = the orbit's touch-down angle
(``td_angle_deg``), since a symmetric fixed-aperture orbit is also a fixed point of
the attack-angle map with that α0 (paper sec. 3.2 compares the policies so).
"""

from __future__ import annotations

import functools
import hashlib
import math
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.errors import DataError
from pipeline.fileio import sha256_of_file
from pipeline.perturb.experiment import RunOptions, run_from_state
from pipeline.perturb.rules import Rules, order_suffix
from pipeline.scan import load_scan


def _digest() -> str:
    here = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for path in [*sorted(here.glob("*.py")), here.parent / "bslip" / "fast.py"]:
        if path.name in ("plots.py", "animation.py", "summary.py", "command.py"):
            continue  # presentation and CLI only: results do not depend on them
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


#: Evaluator version: this package's computing modules and the solver kernel's source digest.
VERSION = f"1+perturb.{_digest()}"

#: Map variables read by default (``options["map_variables"]`` overrides the names).
MAP_VARIABLES = {
    "y_hat": "y_hat",
    "x_rel_hat": "x_rel_hat",
    "status": "status",
    "periodic": "periodic",  # else "exists" (pipeline.maps), else status == "ok"
    "td_angle_deg": "td_angle_deg",
    "psi": "psi",
}


def variables_for(orders) -> dict[str, dict[str, str]]:
    """NetCDF attributes of the evaluator's variables for the given orders."""
    out = {
        "periodic": {
            "units": "1",
            "long_name": "the map has a periodic grounded-running solution here",
        },
        "y_hat": {"units": "1", "long_name": "start: fixed-point LTP height y_hat*"},
        "x_rel_hat": {"units": "1", "long_name": "start: fixed-point x_rel_hat*"},
        "psi": {
            "units": "1",
            "long_name": "leg compression psi at the fixed point (from the map; NaN if absent)",
        },
        "angle_run_deg": {"units": "deg", "long_name": "policy angle of the runs (phi0 or alpha0)"},
    }
    for order in orders:
        s = order_suffix(order)
        out |= {
            f"steps_{s}": {"units": "1", "long_name": f"steps to fall, {order} (-1 where not run)"},
            f"fall_reason_{s}": {
                "units": "1",
                "long_name": f"why the {order} run ended ('' = reached the cap)",
            },
            f"first_flight_step_{s}": {
                "units": "1",
                "long_name": f"step of the first flight, {order} (-1 none)",
            },
            f"first_flight_in_perturbation_{s}": {
                "units": "1",
                "long_name": f"first flight before landing on level ground again, {order}",
            },
            f"flights_{s}": {"units": "1", "long_name": f"flight phases in the {order} run"},
            f"footholds_{s}": {"units": "1", "long_name": f"touch-downs made in the {order} run"},
        }
    return out


VARIABLES = variables_for(("down-up", "up-down"))


@functools.lru_cache(maxsize=4)
def load_map(path: str, sha256: str, names: tuple[tuple[str, str], ...]) -> dict[str, Any]:

    if sha256 and sha256_of_file(path) != sha256:
        raise DataError(path, "map file changed since the scan started (sha256 differs)")
    names = dict(names)
    # lazily: a maps dataset holds dozens of variables, a run needs five
    ds = load_scan(path, lazy=True)
    try:
        return _map_arrays(ds, path, names)
    finally:
        ds.close()


def _map_arrays(ds: Any, path: str, names: dict[str, str]) -> dict[str, Any]:
    missing = [names[key] for key in ("y_hat", "x_rel_hat") if names[key] not in ds]
    if missing:
        raise DataError(
            path,
            "map has no fixed-point variables",
            where=f"variables {', '.join(map(repr, missing))}",
        )
    dims = list(ds[names["y_hat"]].dims)
    if len(dims) != 3:
        raise DataError(
            path,
            f"expected 3 dimensions for {names['y_hat']!r}, got {dims}",
            where=f"variable {names['y_hat']!r}",
        )
    coords = [np.asarray(ds[d].values, dtype=float) for d in dims]

    def grab(key, default):
        name = names[key]
        if name in ds:
            return np.asarray(ds[name].transpose(*dims).values)
        return default

    y_hat = grab("y_hat", None)
    x_rel = grab("x_rel_hat", None)
    periodic = grab("periodic", None)
    if periodic is None and "exists" in ds:  # pipeline.maps.periodic names it so
        periodic = np.asarray(ds["exists"].transpose(*dims).values)
    if periodic is None:
        status = grab("status", None)
        if status is None:
            raise DataError(path, "map has neither a 'periodic' nor a 'status' variable")
        periodic = status.astype(str) == "ok"
    periodic = periodic.astype(bool) & np.isfinite(y_hat) & np.isfinite(x_rel)
    nan = np.full(y_hat.shape, np.nan)
    return {
        "dims": dims,
        "coords": coords,
        "y_hat": y_hat.astype(float),
        "x_rel_hat": x_rel.astype(float),
        "periodic": periodic,
        "td_angle_deg": grab("td_angle_deg", nan).astype(float),
        "psi": grab("psi", nan).astype(float),
    }


def _index(values: np.ndarray, value: float) -> int:
    i = int(np.argmin(np.abs(values - value)))
    if not math.isclose(values[i], value, rel_tol=1e-9, abs_tol=1e-9):
        return -1
    return i


def evaluate_chunk(
    points: np.ndarray, *, policy: str, options: dict[str, Any]
) -> dict[str, np.ndarray]:
    """Steps to fall at every point of a chunk (contract: :mod:`pipeline.scan.evaluator`).

    Parameters
    ----------
    points : ndarray, shape (n, 3)
        ``(k_hat, angle_rad, energy_hat)`` of the map's grid (angle of the map's policy).
    policy : str
        The map grid's policy.
    options : dict
        ``map_file``, ``map_sha256``, ``policy`` (of the runs; default the map's),
        ``orders``, ``height_fraction``, ``rules`` (:class:`pipeline.perturb.rules.Rules`
        fields), ``run_options`` (:class:`pipeline.perturb.experiment.RunOptions` fields),
        optional ``map_variables``.

    Returns
    -------
    dict of str to ndarray, each (n,)
        See :func:`variables_for`.
    """

    names = {**MAP_VARIABLES, **options.get("map_variables", {})}
    data = load_map(
        options["map_file"], options.get("map_sha256", ""), tuple(sorted(names.items()))
    )
    run_policy = options.get("policy") or policy
    orders = list(options["orders"])
    height = float(options["height_fraction"])
    rules = Rules(**options.get("rules", {}))
    run_options = RunOptions(**options.get("run_options", {}))
    n = len(points)
    out: dict[str, np.ndarray] = {
        "periodic": np.zeros(n, dtype=bool),
        "y_hat": np.full(n, np.nan),
        "x_rel_hat": np.full(n, np.nan),
        "psi": np.full(n, np.nan),
        "angle_run_deg": np.full(n, np.nan),
    }
    for order in orders:
        s = order_suffix(order)
        out[f"steps_{s}"] = np.full(n, -1, dtype=np.int64)
        out[f"fall_reason_{s}"] = np.full(n, "not_run", dtype=object)
        out[f"first_flight_step_{s}"] = np.full(n, -1, dtype=np.int64)
        out[f"first_flight_in_perturbation_{s}"] = np.zeros(n, dtype=bool)
        out[f"flights_{s}"] = np.zeros(n, dtype=np.int64)
        out[f"footholds_{s}"] = np.zeros(n, dtype=np.int64)
    k_axis, angle_axis, energy_axis = data["coords"]
    for p, (k_hat, angle, energy_hat) in enumerate(points):
        ijk = (
            _index(k_axis, k_hat),
            _index(angle_axis, math.degrees(angle)),
            _index(energy_axis, energy_hat),
        )
        if min(ijk) < 0 or not data["periodic"][ijk]:
            continue
        if run_policy == policy:
            run_angle = float(angle)
        else:
            run_angle = math.radians(data["td_angle_deg"][ijk])
            if not math.isfinite(run_angle):
                continue
        out["periodic"][p] = True
        out["y_hat"][p] = data["y_hat"][ijk]
        out["x_rel_hat"][p] = data["x_rel_hat"][ijk]
        out["psi"][p] = data["psi"][ijk]
        out["angle_run_deg"][p] = math.degrees(run_angle)
        for order in orders:
            s = order_suffix(order)
            r = run_from_state(
                data["x_rel_hat"][ijk],
                data["y_hat"][ijk],
                k_hat=float(k_hat),
                energy_hat=float(energy_hat),
                policy=run_policy,
                angle_rad=run_angle,
                order=order,
                height_fraction=height,
                rules=rules,
                options=run_options,
            )
            out[f"steps_{s}"][p] = r.steps
            out[f"fall_reason_{s}"][p] = r.fall_reason or ""
            out[f"first_flight_step_{s}"][p] = r.first_flight_step or -1
            out[f"first_flight_in_perturbation_{s}"][p] = r.first_flight_in_perturbation
            out[f"flights_{s}"][p] = r.flights
            out[f"footholds_{s}"][p] = r.footholds
    return {
        name: (values.astype(str) if values.dtype == object else values)
        for name, values in out.items()
    }

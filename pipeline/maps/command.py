"""The map-specific options of ``groundrun map``, kept out of the scan engine's command.

``pipeline/commands/map.py`` calls two functions from here when a map runs:
:func:`settings_for_map` (``--search`` overrides ``[maps] search``) and :func:`after_scan`
(the fixed-attack map, the summary and the plots once the dataset is written). The
options themselves (:func:`pipeline.maps.cli_args.add_map_arguments`) are in a module that
imports nothing heavy, so that building ``groundrun``'s parser does not load the solver.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from pipeline.errors import UsageError
from pipeline.fileio import write_json_atomic
from pipeline.maps.cli_args import wants_maps
from pipeline.maps.curves import read_curves
from pipeline.maps.periodic import resolve_search
from pipeline.maps.plots import write_plots
from pipeline.maps.summary import format_summary, summarize
from pipeline.scan import load_scan, make_grid, run_scan
from pipeline.scan.evaluator import EVALUATOR_ALIASES


def settings_for_map(
    args: argparse.Namespace, settings: Any, *, n_points: int | None = None
) -> tuple[Any, str | None]:
    """The settings with ``--search`` applied and "auto" resolved; refuses map options with another evaluator.

    Parameters
    ----------
    args : argparse.Namespace
        ``groundrun map``'s parsed options.
    settings : pipeline.settings.Settings
    n_points : int, optional
        Points of the grid, which decide a ``search = "auto"``
        (:func:`pipeline.maps.periodic.resolve_search`); None leaves it unresolved.

    Returns
    -------
    settings : pipeline.settings.Settings
    note : str or None
        One line saying which search "auto" chose and why (None when it was not "auto").
    """
    if wants_maps(args):
        _check_map_options(args)
    if args.search is not None:
        settings = settings.with_overrides({"maps": {"search": args.search}}, source="--search")
    note = None
    is_periodic = (
        EVALUATOR_ALIASES.get(args.evaluator, args.evaluator) == EVALUATOR_ALIASES["periodic"]
    )
    if n_points is not None and is_periodic and settings["maps"]["search"] == "auto":
        limit = int(settings["maps"]["auto_both_max_points"])
        search = resolve_search("auto", n_points, auto_both_max_points=limit)
        settings = settings.with_overrides(
            {"maps": {"search": search}}, source='[maps] search = "auto"'
        )
        if search == "both":
            note = f"search: both (the paper's ten-start seeding and the exhaustive search; grid of at most {limit} points)"  # fmt: skip
        else:
            note = (
                f"search: exhaustive (grid of more than {limit} points; --search both adds the "
                "paper's ten-start seeding, about five times the time)"
            )
    return settings, note


def _check_map_options(args: argparse.Namespace) -> None:
    if EVALUATOR_ALIASES.get(args.evaluator, args.evaluator) != EVALUATOR_ALIASES["periodic"]:
        raise UsageError(
            "--search/--summary-json/--plots/--curves/--attack-out/--attack-map need --evaluator periodic"
        )
    if args.curves is not None:
        if args.plots is None:
            raise UsageError("--curves goes with --plots (the figures it draws on)")
        read_curves(args.curves)  # a bad file fails before the scan, naming line and column
    if args.attack_out is not None and args.attack_map is not None:
        raise UsageError("give --attack-out or --attack-map, not both")
    if (args.attack_out or args.attack_map) and args.policy != "aperture":
        raise UsageError("--attack-out/--attack-map go with a --policy aperture map")


def attack_alpha0_range(ds: Any) -> tuple[float, float]:
    """Whole-degree α0 range covering every touch-down angle of a fixed-aperture map's solutions.

    Raises
    ------
    UsageError
        If the map has no solution (so no touch-down angle to cover).
    """
    import numpy as np

    exists = np.asarray(ds["exists"].values, dtype=bool)
    td = np.asarray(ds["td_angle_deg"].values)[exists]
    td = td[np.isfinite(td)]
    if td.size == 0:
        raise UsageError("the fixed-aperture map has no periodic solution: no alpha0 range to scan")
    return float(math.floor(td.min())), float(math.ceil(td.max()))


def after_scan(
    args: argparse.Namespace, settings: Any, grid: Any, evaluator: Any, backend: dict
) -> None:
    """The fixed-attack map (``--attack-out``), the printed/saved summary and the plots.

    Parameters
    ----------
    args : argparse.Namespace
        ``groundrun map``'s parsed options.
    settings : pipeline.settings.Settings
    grid : pipeline.scan.Grid
        The grid just scanned.
    evaluator : pipeline.scan.EvaluatorSpec
    backend : dict
        ``run_scan`` backend keywords (``backend_from_args``).
    """
    if not wants_maps(args):
        return

    ds = load_scan(args.out)
    attack_ds = None
    if args.attack_out is not None:
        low, high = attack_alpha0_range(ds)
        k_axis, _, e_axis = grid.axes
        attack_grid = make_grid(
            k_hat=(k_axis.start, k_axis.stop),
            angle_deg=(low, high),
            energy_hat=(e_axis.start, e_axis.stop),
            counts=grid.shape,
            policy="attack",
            source="--attack-out",
        )
        if not args.quiet:
            print(
                f"groundrun map: fixed-angle-of-attack map over alpha0 {low:g}-{high:g} deg "
                f"(every touch-down angle of the fixed-aperture solutions) -> {args.attack_out}",
                file=sys.stderr,
            )
        attack_backend = dict(backend)
        attack_backend["scan_dir"] = None
        run_scan(
            attack_grid, evaluator, out=Path(args.attack_out), settings=settings, **attack_backend
        )
        attack_ds = load_scan(args.attack_out)
    elif args.attack_map is not None:
        attack_ds = load_scan(args.attack_map)
    summary = summarize(
        ds, psi_share_threshold=float(settings["maps"]["psi_share_threshold"]), attack_ds=attack_ds
    )
    files = {"map_file": str(args.out)}
    if attack_ds is not None:
        files["attack_map_file"] = str(args.attack_out or args.attack_map)
    summary = {**files, **summary}
    print(format_summary(summary))
    if args.summary_json is not None:
        write_json_atomic(args.summary_json, summary)
    if args.plots is not None:
        written = write_plots(
            ds, args.plots, attack_ds=attack_ds, dpi=int(settings["maps"]["plot_dpi"]),
            curves=None if args.curves is None else read_curves(args.curves),
        )  # fmt: skip
        if not args.quiet:
            print(f"groundrun map: {len(written)} plot files -> {args.plots}", file=sys.stderr)

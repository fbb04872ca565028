"""The paper's Fig. 5: (A) steps to fall and (B) steps to the first flight over the periodic domain.

Each figure is a 3-D scatter over (k̂, φ0 | α0, Ê) of the map's periodic points,
coloured by the count, one file per order, written as PNG and SVG (atomically).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.fileio import atomic_path
from pipeline.perturb.rules import height_label, order_suffix
from pipeline.scan import scan_metadata

_AXIS_LABELS = {
    "k_hat": "dimensionless stiffness k̂",
    "phi0_deg": "aperture angle φ0 (deg)",
    "alpha0_deg": "angle of attack α0 (deg)",
    "energy_hat": "dimensionless energy Ê",
}


def _save(fig, destination: Path) -> list[str]:

    written = []
    for suffix in (".png", ".svg"):
        path = destination.with_suffix(suffix)
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format=suffix[1:], dpi=150, bbox_inches="tight")
        written.append(str(path))
    return written


def plot_figure5(ds: Any, out_dir: str | os.PathLike, *, max_steps: int) -> list[str]:
    """Write Fig. 5A and 5B for every order of a perturbation scan.

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`pipeline.perturb.map_scan.perturbation_scan` (via ``load_scan``).
    out_dir : path
        Folder for ``fig5a_steps_to_fall_<order>.png|svg`` and
        ``fig5b_first_flight_<order>.png|svg``.
    max_steps : int
        The step cap (upper end of the colour scale).

    Returns
    -------
    list of str
        Files written.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    meta = scan_metadata(ds)
    grid = meta["grid"]
    options = meta["options"]
    dims = grid.dims
    periodic = ds["periodic"].transpose(*dims).values.astype(bool)
    mesh = np.meshgrid(*(ds[d].values for d in dims), indexing="ij")
    coords = [m[periodic] for m in mesh]
    policy = options.get("policy") or grid.policy
    out_dir = Path(out_dir)
    written = []
    for order in options["orders"]:
        s = order_suffix(order)
        steps = ds[f"steps_{s}"].transpose(*dims).values[periodic]
        flight = ds[f"first_flight_step_{s}"].transpose(*dims).values[periodic].astype(float)
        panels = (
            (
                "fig5a_steps_to_fall",
                "A",
                "steps to fall",
                steps.astype(float),
                f"steps (capped at {max_steps})",
            ),
            (
                "fig5b_first_flight",
                "B",
                "steps to the first flight phase",
                flight,
                "step of the first flight",
            ),
        )
        for stem, letter, what, values, bar_label in panels:
            fig = Figure(figsize=(7.0, 5.5))
            FigureCanvasAgg(fig)
            ax = fig.add_subplot(projection="3d")
            has = values > 0 if letter == "B" else np.ones(len(values), dtype=bool)
            if letter == "B" and (~has).any():
                ax.scatter(
                    *(c[~has] for c in coords), s=6, c="0.8", alpha=0.4, label="no flight phase"
                )
            art = ax.scatter(
                *(c[has] for c in coords),
                s=10,
                c=values[has],
                cmap="viridis",
                vmin=0,
                vmax=max_steps,
            )
            fig.colorbar(art, ax=ax, shrink=0.7, pad=0.1, label=bar_label)
            ax.set_xlabel(_AXIS_LABELS[dims[0]])
            ax.set_ylabel(_AXIS_LABELS[dims[1]])
            ax.set_zlabel(_AXIS_LABELS[dims[2]])
            if letter == "B" and (~has).any():
                ax.legend(loc="upper left", fontsize=8)
            ax.set_title(
                f"Fig. 5{letter}: {what} after a {order} perturbation of "
                f"{height_label(options['height_fraction'], options.get('rules', {}).get('height_reference', 'leg_rest_length'))}\n{policy} policy, {int(periodic.sum())} periodic points",
                fontsize=10,
            )
            written += _save(fig, out_dir / f"{stem}_{s}")
    return written

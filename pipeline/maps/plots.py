"""Plots of the periodic-solution maps: Fig. 4A, 4C, 4D of Andrada et al. (2013), PNG and SVG.

- ``fig4a_psi``: ψ over the periodic domain in the (k̂, φ0, GR) view (energy replaced by the
  grounded-running speed, as the paper's Fig. 4A–C).
- ``fig4c_stability_aperture``: stability type of the fixed-aperture solutions, (k̂, φ0, GR).
- ``fig4d_stability_attack``: stability type of the fixed-angle-of-attack map's solutions over
  (k̂, α0, Ê), with its (k̂, α0) projection (the paper's J-shape), when that map is given.
- ``fig4d_attack_on_aperture_orbits``: stability type of the fixed-attack map linearised on the
  fixed-aperture orbits (α0 = each orbit's touch-down angle), in the (k̂, φ0, GR) view.

matplotlib (Agg) is imported inside the functions. Files are written atomically.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from pipeline.fileio import atomic_path

STABILITY_STYLE = {
    "stable_node": ("#1a9850", "stable node"),
    "stable_spiral": ("#91cf60", "stable spiral"),
    "saddle": ("#fc8d59", "saddle"),
    "unstable_spiral": ("#4575b4", "unstable spiral"),
    "unstable_node": ("#d73027", "unstable node"),
}


#: Colour and legend label of each boundary kind (traced curves and located events).
BOUNDARY_STYLE = {
    "fold": ("#000000", "fold (two fixed points meet)"),
    "neimark_sacker": ("#1a9850", "|λ| = 1 (spiral stability change)"),
    "period_doubling": ("#984ea3", "λ = −1"),
    "spiral_node": ("#ff7f00", "spiral ↔ node"),
    "flight_onset": ("#e41a1c", "flight onset"),
    "touchdown_apex": ("#377eb8", "touch-down at the CoM apex"),
    "psi_limit": ("#a65628", "ψ = 1"),
    "sequence_change": ("#999999", "event sequence changes"),
    "branch_end": ("#f781bf", "map undefined (branch end)"),
}


def nearest_gr_slice(curves: Any, gr: float) -> tuple[Any, float]:
    """The curves of the fixed-GR slice whose GR is nearest ``gr``: (rows, that slice's GR).

    ``curves`` is a boundary-curves table (:func:`pipeline.maps.curves.read_curves`); slices
    traced at fixed energy are not at one GR and are never chosen. (rows empty, NaN) if
    the table has no fixed-GR slice.
    """
    at_gr = curves[np.isfinite(curves["slice_gr"].to_numpy(dtype=float))]
    if at_gr.empty:
        return at_gr, float("nan")
    levels = np.unique(at_gr["slice_gr"].to_numpy(dtype=float))
    level = float(levels[np.argmin(np.abs(levels - gr))])
    return at_gr[at_gr["slice_gr"] == level], level


def draw_boundary_curves(ax: Any, curves: Any, *, x: str = "k_hat", y: str = "phi0_deg", z: str | None = None, gr: float | None = None, lw: float = 1.3) -> list:  # fmt: skip
    """Draw traced boundary curves on an existing axes, one line per curve, coloured by kind.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes to draw on (2-D, or 3-D when ``z`` is given).
    curves : pandas.DataFrame
        A boundary-curves table (``groundrun boundary``'s ``*_curves.csv``,
        :func:`pipeline.maps.curves.read_curves`).
    x, y, z : str
        The table's columns on the axes, e.g. ``x="phi0_deg", y="k_hat"`` (Fig. 4B's
        orientation) or ``z="gr"`` in the (k̂, φ0, GR) view.
    gr : float, optional
        Draw only the fixed-GR slice nearest this GR (:func:`nearest_gr_slice`; the legend
        says at which GR it was traced).
    lw : float
        Line width.

    Returns
    -------
    list
        The line artists drawn (one legend entry per kind).
    """
    if gr is not None:
        curves, level = nearest_gr_slice(curves, gr)
    drawn = []
    labelled = set()
    for (_, _, kind, _), c in curves.groupby(["policy", "slice_energy_hat", "kind", "curve"], sort=False, dropna=False):  # fmt: skip
        if y not in c.columns or x not in c.columns:
            continue
        colour, label = BOUNDARY_STYLE.get(kind, ("#444444", kind))
        if gr is not None:
            label = f"{label} (traced at GR {level:.3g})"
        c = c.sort_values("point")
        coords = [c[x].to_numpy(), c[y].to_numpy()] + ([c[z].to_numpy()] if z else [])
        line = ax.plot(*coords, "-", color=colour, lw=lw, label=None if kind in labelled else label)  # fmt: skip
        labelled.add(kind)
        drawn += line
    return drawn


def _points(ds: Any, third: str) -> dict[str, np.ndarray]:
    angle = "phi0_deg" if "phi0_deg" in ds.coords else "alpha0_deg"
    exists = np.asarray(ds["exists"].values, dtype=bool)
    grids = np.meshgrid(
        ds.coords["k_hat"].values,
        ds.coords[angle].values,
        ds.coords["energy_hat"].values,
        indexing="ij",
    )
    out = {"k_hat": grids[0][exists], "angle": grids[1][exists], "angle_name": angle}
    out["third"] = (
        grids[2][exists] if third == "energy_hat" else np.asarray(ds[third].values)[exists]
    )
    return out


def _save(fig: Any, out_dir: Path, stem: str, dpi: int) -> list[Path]:
    written = []
    for fmt in ("png", "svg"):
        target = out_dir / f"{stem}.{fmt}"
        with atomic_path(target) as tmp:
            fig.savefig(tmp, format=fmt, dpi=dpi, bbox_inches="tight")
        written.append(target)
    return written


def _axis_labels(ax: Any, angle_name: str, third: str) -> None:
    ax.set_xlabel("dimensionless stiffness k̂ = l̂₀ (–)")
    ax.set_ylabel("aperture angle φ₀ (°)" if angle_name == "phi0_deg" else "angle of attack α₀ (°)")
    label = "grounded-running speed GR (–)" if third == "gr" else "energy Ê (–)"
    if hasattr(ax, "set_zlabel"):
        ax.set_zlabel(label)


def _stability_scatter(ax: Any, pts: dict, stability: np.ndarray, *, size: float) -> None:
    for kind, (color, label) in STABILITY_STYLE.items():
        sel = stability == kind
        if not sel.any():
            continue
        ax.scatter(
            pts["k_hat"][sel], pts["angle"][sel], pts["third"][sel], s=size, c=color,
            label=f"{label} ({int(sel.sum())}, {100.0 * sel.mean():.1f} %)", depthshade=False,
        )  # fmt: skip


def _marker_size(n: int) -> float:
    return float(np.clip(4000.0 / max(n, 1), 0.5, 12.0))


def _curves_for(curves: Any, policy: str) -> Any:
    if curves is None or len(curves) == 0:
        return None
    sel = curves[curves["policy"] == policy]
    return sel if len(sel) else None


def plot_psi(ds: Any, out_dir: Path, *, dpi: int = 150, curves: Any = None) -> list[Path]:
    """Fig. 4A: leg compression ψ at the LTP over the periodic domain, (k̂, φ0, GR) view.

    ``curves`` (a boundary-curves table, optional): its fixed-aperture curves drawn at their
    (k̂, φ0, GR).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts = _points(ds, "gr")
    psi = np.asarray(ds["psi"].values)[np.asarray(ds["exists"].values, dtype=bool)]
    fig = plt.figure(figsize=(7.5, 6.0))
    ax = fig.add_subplot(projection="3d")
    sc = ax.scatter(pts["k_hat"], pts["angle"], pts["third"], c=psi, cmap="viridis",
                    s=_marker_size(psi.size), depthshade=False)  # fmt: skip
    fig.colorbar(
        sc, ax=ax, shrink=0.7, pad=0.12, label="leg compression ψ at the LTP (body weights)"
    )
    _axis_labels(ax, pts["angle_name"], "gr")
    traced = _curves_for(curves, "aperture")
    if traced is not None:
        if draw_boundary_curves(ax, traced, x="k_hat", y="phi0_deg", z="gr"):
            ax.legend(loc="upper left", fontsize="x-small", title="traced boundaries")
    ax.set_title(f"Fig. 4A: periodic grounded running, fixed aperture ({psi.size} solutions)")
    paths = _save(fig, out_dir, "fig4a_psi", dpi)
    plt.close(fig)
    return paths


def plot_stability(ds: Any, out_dir: Path, *, stem: str, title: str, third: str, stability_var: str = "stability", dpi: int = 150, projection: bool = False, curves: Any = None) -> list[Path]:  # fmt: skip
    """A stability-type scatter of a map's periodic points (Fig. 4C, 4D), optionally with its (k̂, angle) projection.

    ``curves`` (a boundary-curves table of the map's policy, optional) is drawn at each
    point's (k̂, angle, ``third``) and, on the projection, at (k̂, angle).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    exists = np.asarray(ds["exists"].values, dtype=bool)
    stability = np.asarray(ds[stability_var].values).astype(str)[exists]
    pts = _points(ds, third)
    fig = plt.figure(figsize=(13.0 if projection else 8.0, 6.0))
    ax = fig.add_subplot(1, 2 if projection else 1, 1, projection="3d")
    _stability_scatter(ax, pts, stability, size=_marker_size(stability.size))
    _axis_labels(ax, pts["angle_name"], third)
    angle_col = pts["angle_name"]
    if curves is not None:
        draw_boundary_curves(ax, curves, x="k_hat", y=angle_col, z=third)
    ax.set_title(title)
    ax.legend(
        loc="upper left", fontsize="small", title="stability type (count, share)", markerscale=3
    )
    if projection:
        ax2 = fig.add_subplot(1, 2, 2)
        for kind, (color, label) in STABILITY_STYLE.items():
            sel = stability == kind
            if sel.any():
                ax2.scatter(
                    pts["k_hat"][sel], pts["angle"][sel], s=6, c=color, label=label, alpha=0.5
                )
        if curves is not None:
            draw_boundary_curves(ax2, curves, x="k_hat", y=angle_col)
        _axis_labels(ax2, pts["angle_name"], third)
        ax2.set_title("(k̂, angle) projection")
        ax2.legend(fontsize="small", markerscale=2)
        fig.subplots_adjust(wspace=0.35)
    paths = _save(fig, out_dir, stem, dpi)
    plt.close(fig)
    return paths


def write_plots(
    ds: Any, out_dir: str | Path, *, attack_ds: Any = None, dpi: int = 150, curves: Any = None
) -> list[Path]:
    """Write every plot of a fixed-aperture map (and of the fixed-attack map, if given).

    Parameters
    ----------
    ds : xarray.Dataset
        The map of the ``periodic`` evaluator (fixed-aperture or fixed-attack policy).
    out_dir : path
        Folder for the PNG and SVG files (created).
    attack_ds : xarray.Dataset, optional
        The fixed-angle-of-attack map, for Fig. 4D.
    dpi : int
        PNG resolution.
    curves : pandas.DataFrame, optional
        Traced boundary curves (``groundrun boundary``'s ``*_curves.csv``): the fixed-aperture
        ones drawn on Fig. 4A/4C at their (k̂, φ0, GR), the fixed-attack ones on Fig. 4D at
        (k̂, α0, Ê).

    Returns
    -------
    list of Path
        The files written.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    aperture = "phi0_deg" in ds.coords
    if aperture:
        paths += plot_psi(ds, out_dir, dpi=dpi, curves=curves)
        paths += plot_stability(
            ds, out_dir, stem="fig4c_stability_aperture", third="gr", dpi=dpi,
            title="Fig. 4C: stability of the fixed-aperture solutions",
            curves=_curves_for(curves, "aperture"),
        )  # fmt: skip
        paths += plot_stability(
            ds, out_dir, stem="fig4d_attack_on_aperture_orbits", third="gr", dpi=dpi,
            stability_var="attack_stability",
            title="Fixed angle of attack (α₀ = TD angle) on the fixed-aperture orbits",
        )  # fmt: skip
    else:
        attack_ds = ds
    if attack_ds is not None:
        paths += plot_stability(
            attack_ds, out_dir, stem="fig4d_stability_attack", third="energy_hat", dpi=dpi,
            projection=True, title="Fig. 4D: stability of the fixed-angle-of-attack solutions",
            curves=_curves_for(curves, "attack"),
        )  # fmt: skip
    return paths

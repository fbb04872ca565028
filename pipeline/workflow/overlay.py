"""The birds' points on the BSLIP periodic-solution map (Andrada et al. 2013, Fig. 4B).

A bird's trial gives a point (k̂, φ0, GR) — the two-step means of k̂ and GR and the
aperture angle between virtual legs at touch-down. The point is *inside* the
periodic domain when the fixed-aperture BSLIP has a symmetric periodic
grounded-running solution at exactly that (k̂, φ0, GR): the solver then also
predicts the leg compression ψ there, which is compared with the measured ψ.

The background of the figure is a slice of the periodic domain in the (k̂, φ0)
plane at the birds' median GR, computed with the same solver (or taken from a
saved map, projected onto (k̂, φ0, GR), when one is given).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import pandas as pd

from pipeline.errors import DataError
from pipeline.fileio import atomic_path
from pipeline.maps.boundary import margins_table
from pipeline.maps.slice import periodic_at_gr, periodic_at_points
from pipeline.scan import load_scan


def overlay_points(trial_table: pd.DataFrame) -> pd.DataFrame:
    """Solve the fixed-aperture BSLIP at each bird's (k̂, φ0, GR).

    The symmetric fixed points of speed GR are found by the maps' exhaustive
    fixed-GR search (:func:`pipeline.maps.slice.periodic_at_points`: every root in ŷ
    of the symmetric residual at the energy that gives speed GR at the LTP), so a
    bird is *outside* only when no periodic solution exists there.

    Parameters
    ----------
    trial_table : DataFrame
        One row per trial with ``trial_id``, ``animal_id``, ``k_hat``, ``phi0_deg``,
        ``gr`` and ``psi`` (two-step means; see :func:`pipeline.workflow.stats.trial_level_table`).

    Returns
    -------
    DataFrame
        ``trial_id``, ``animal_id``, ``k_hat``, ``phi0_deg``, ``gr``, ``psi_measured``,
        ``inside`` (bool), ``psi_model``, ``psi_difference`` (model − measured),
        ``energy_hat_model``, ``stability_model``, ``model_status`` (``"ok"`` or why
        there is no solution), and the margin of safety of an inside point
        (:func:`pipeline.maps.boundary.margins_table`): the distance to the nearest edge of
        the periodic domain along k̂ and φ0 (at the bird's GR) and along GR, both ways
        (``margin_k_hat_minus`` ... ``margin_gr_plus``), and the nearest edge
        (``margin_nearest_edge``, ``margin_nearest_fraction`` of that axis's range).
    """
    table = trial_table.reset_index(drop=True)
    k_hat = table["k_hat"].to_numpy(dtype=float)
    phi0 = table["phi0_deg"].to_numpy(dtype=float)
    gr = table["gr"].to_numpy(dtype=float)
    usable = np.isfinite(k_hat) & np.isfinite(phi0) & np.isfinite(gr) & (gr > 0) & (k_hat > 1)
    n = len(table)
    inside = np.zeros(n, dtype=bool)
    psi_model = np.full(n, np.nan)
    energy = np.full(n, np.nan)
    stability = np.full(n, "", dtype=object)
    status = np.full(n, "invalid_parameters", dtype=object)
    if usable.any():
        found = periodic_at_points(k_hat[usable], phi0[usable], gr[usable])
        exists = np.asarray(found["exists"], dtype=bool)
        inside[usable] = exists
        psi_model[usable] = np.where(exists, found["psi"], np.nan)
        energy[usable] = np.where(exists, found["orbit_energy_hat"], np.nan)
        stability[usable] = np.where(exists, found["stability"], "")
        status[usable] = np.where(exists, "ok", found["status"])
    psi_measured = table["psi"].to_numpy(dtype=float) if "psi" in table else np.full(n, np.nan)
    margins = margins_table(
        np.where(inside, k_hat, np.nan),
        np.where(inside, phi0, np.nan),
        np.where(inside, gr, np.nan),
    )
    out = pd.DataFrame(
        {
            "trial_id": table["trial_id"],
            "animal_id": table["animal_id"],
            "k_hat": k_hat,
            "phi0_deg": phi0,
            "gr": gr,
            "psi_measured": psi_measured,
            "inside": inside,
            "psi_model": psi_model,
            "psi_difference": psi_model - psi_measured,
            "energy_hat_model": energy,
            "stability_model": stability,
            "model_status": status,
        }
    )
    return pd.concat([out, margins], axis=1)


def with_uncertainty(
    points: pd.DataFrame, trials: pd.DataFrame, draws: dict[str, pd.DataFrame]
) -> pd.DataFrame:
    """The overlay's points with their Monte Carlo intervals and share of draws inside the domain.

    Parameters
    ----------
    points : DataFrame
        From :func:`overlay_points`.
    trials : DataFrame
        The trials table with the interval columns of :mod:`pipeline.workflow.uncertainty`
        (``k_hat_mean_ci_low`` ...).
    draws : dict of str to DataFrame
        Each trial's draws (``k_hat_mean``, ``phi0_deg``, ``gr_mean`` per draw).

    Returns
    -------
    DataFrame
        ``points`` and ``k_hat_ci_low`` / ``_high``, ``phi0_deg_ci_*``, ``gr_ci_*``,
        ``draws_inside_share`` (the fraction of the trial's successful draws whose
        (k̂, φ0, GR) has a periodic solution, by the search of :func:`overlay_points`).
    """
    out = points.copy()
    by_id = trials.set_index("trial_id")
    for name, source in (("k_hat", "k_hat_mean"), ("phi0_deg", "phi0_deg"), ("gr", "gr_mean")):
        for end in ("low", "high"):
            column = f"{source}_ci_{end}"
            values = by_id[column] if column in by_id else pd.Series(dtype=float)
            out[f"{name}_ci_{end}"] = out["trial_id"].map(values).astype(float)
    share = np.full(len(out), np.nan)
    for index, trial_id in enumerate(out["trial_id"]):
        table = draws.get(trial_id)
        if table is None or "k_hat_mean" not in table:
            continue
        k, p, g = (table[c].to_numpy(dtype=float) for c in ("k_hat_mean", "phi0_deg", "gr_mean"))
        usable = np.isfinite(k) & np.isfinite(p) & np.isfinite(g) & (g > 0) & (k > 1)
        if not usable.any():
            continue
        found = periodic_at_points(k[usable], p[usable], g[usable])
        share[index] = float(np.mean(np.asarray(found["exists"], dtype=bool)))
    out["draws_inside_share"] = share
    return out


def draw_error_bars(ax, points: pd.DataFrame) -> None:
    """The Monte Carlo intervals of φ0 and k̂ as error bars on the map (nothing without them)."""
    needed = ("phi0_deg_ci_low", "phi0_deg_ci_high", "k_hat_ci_low", "k_hat_ci_high")
    if not all(c in points for c in needed) or points.empty:
        return
    x, y = points["phi0_deg"].to_numpy(float), points["k_hat"].to_numpy(float)
    xerr = np.abs(np.vstack([x - points["phi0_deg_ci_low"], points["phi0_deg_ci_high"] - x]))
    yerr = np.abs(np.vstack([y - points["k_hat_ci_low"], points["k_hat_ci_high"] - y]))
    ax.errorbar(x, y, xerr=xerr, yerr=yerr, fmt="none", ecolor="0.3", elinewidth=0.8, zorder=1)
    if "draws_inside_share" in points:
        for xi, yi, share in zip(x, y, points["draws_inside_share"]):
            if np.isfinite(share):
                ax.annotate(
                    f"{share:.0%}", (xi, yi), xytext=(4, 4), textcoords="offset points", fontsize=6
                )


@dataclass(frozen=True)
class MapSlice:
    """Periodic domain on a (k̂, φ0) grid at one GR.

    Attributes
    ----------
    k_hat : ndarray, shape (n_k,)
    phi0_deg : ndarray, shape (n_phi,)
    gr : float
    psi : ndarray, shape (n_k, n_phi)
        ψ of the periodic solution, NaN where there is none.
    source : str
        ``"solver"`` (computed here) or the saved map's path.
    """

    k_hat: np.ndarray
    phi0_deg: np.ndarray
    gr: float
    psi: np.ndarray
    source: str

    @property
    def periodic(self) -> np.ndarray:
        """Mask of the slice's grid points with a periodic solution."""
        return np.isfinite(self.psi)


def map_slice_at_gr(gr: float, *, k_hat=None, phi0_deg=None) -> MapSlice:
    """The periodic domain in the (k̂, φ0) plane at a fixed GR (exhaustive fixed-GR search).

    Parameters
    ----------
    gr : float
        Grounded-running speed of the slice (dimensionless).
    k_hat, phi0_deg : array_like, optional
        Grid axes (default: the paper's domain, k̂ 2–10 and φ0 45–80°, 25 × 25).
    """
    k_axis = np.linspace(2.0, 10.0, 25) if k_hat is None else np.asarray(k_hat, dtype=float)
    phi_axis = (
        np.linspace(45.0, 80.0, 25) if phi0_deg is None else np.asarray(phi0_deg, dtype=float)
    )
    dataset = periodic_at_gr(k_axis, phi_axis, float(gr))
    exists = np.asarray(dataset["exists"].transpose("k_hat", "phi0_deg").values, dtype=bool)
    psi = np.asarray(dataset["psi"].transpose("k_hat", "phi0_deg").values, dtype=float)
    return MapSlice(k_axis, phi_axis, float(gr), np.where(exists, psi, np.nan), "solver")


def check_overlay_map(path: str | os.PathLike) -> None:
    """Refuse a file that is not a saved fixed-aperture periodic-solution map.

    ``groundrun run --map FILE`` checks this before the first trial is processed, so
    that a perturbation dataset, an attack-policy map or a summary JSON given by
    mistake fails at once.

    Raises
    ------
    DataError
        Naming the file and the missing variable or dimension.
    """
    dataset = load_scan(path, lazy=True)
    try:
        for name in ("gr", "psi"):
            if name not in dataset.variables:
                raise DataError(
                    path,
                    f"has no variable {name!r}: not a periodic-solution map written by "
                    "'groundrun map' (a perturbation dataset or a summary cannot be the background)",
                    where=f"variable {name!r}",
                )
        dims = set(dataset["gr"].dims)
        if dims != {"k_hat", "phi0_deg", "energy_hat"}:
            raise DataError(
                path,
                f"variable 'gr' is over {sorted(dims)}; the overlay needs a fixed-aperture map "
                "over k_hat, phi0_deg, energy_hat",
                where="variable 'gr'",
            )
    finally:
        dataset.close()


def map_slice_from_saved(dataset, gr: float, *, gr_tolerance: float | None = None) -> MapSlice:
    """Project a saved fixed-aperture map over (k̂, φ0, Ê) onto (k̂, φ0) near one GR.

    For every (k̂, φ0) column of the map, the periodic point whose GR is nearest to
    ``gr`` (within ``gr_tolerance``, default: half the largest GR step along Ê in the
    map) gives ψ; columns with none stay NaN.

    Parameters
    ----------
    dataset : xarray.Dataset
        A map written by ``groundrun map`` (variables ``gr`` and ``psi`` over
        ``k_hat``, ``phi0_deg``, ``energy_hat``).
    gr : float
        The GR of the slice.
    """
    gr_values = np.asarray(
        dataset["gr"].transpose("k_hat", "phi0_deg", "energy_hat").values, dtype=float
    )
    psi_values = np.asarray(
        dataset["psi"].transpose("k_hat", "phi0_deg", "energy_hat").values, dtype=float
    )
    if gr_tolerance is None:
        steps = np.abs(np.diff(gr_values, axis=2))
        gr_tolerance = 0.5 * float(np.nanmax(steps)) if np.isfinite(steps).any() else np.inf
    distance = np.abs(gr_values - gr)
    distance[~np.isfinite(distance)] = np.inf
    nearest = np.argmin(distance, axis=2)
    best = np.take_along_axis(distance, nearest[..., None], axis=2)[..., 0]
    psi = np.take_along_axis(psi_values, nearest[..., None], axis=2)[..., 0]
    psi[best > gr_tolerance] = np.nan
    return MapSlice(
        np.asarray(dataset["k_hat"].values, dtype=float),
        np.asarray(dataset["phi0_deg"].values, dtype=float),
        float(gr),
        psi,
        str(dataset.attrs.get("source_path", "saved map")),
    )


def overlay_figure(points: pd.DataFrame, background: MapSlice, destination) -> None:
    """Fig. 4B: the periodic domain's ψ at the birds' GR with the birds' points on it (PNG).

    Filled markers are inside the periodic domain (a solution exists at the bird's
    own GR), open markers outside; one marker shape per animal.
    """
    # matplotlib (heavy) loads only when a figure is drawn
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_map, ax_psi) = plt.subplots(1, 2, figsize=(11, 4.6), constrained_layout=True)
    extent = [
        background.phi0_deg[0],
        background.phi0_deg[-1],
        background.k_hat[0],
        background.k_hat[-1],
    ]
    finite = points["psi_measured"].to_numpy(dtype=float)
    levels = background.psi[np.isfinite(background.psi)]
    vmin = (
        np.nanmin(np.concatenate([levels, finite[np.isfinite(finite)]]))
        if levels.size or np.isfinite(finite).any()
        else 1.0
    )
    vmax = (
        np.nanmax(np.concatenate([levels, finite[np.isfinite(finite)]]))
        if levels.size or np.isfinite(finite).any()
        else 1.7
    )
    image = ax_map.imshow(
        background.psi,
        origin="lower",
        aspect="auto",
        extent=extent,
        cmap="viridis",
        vmin=vmin,
        vmax=vmax,
        interpolation="nearest",
    )
    fig.colorbar(image, ax=ax_map, label="leg compression ψ (body weights)")
    markers = "osD^vP*Xh"
    for index, (animal, group) in enumerate(points.groupby("animal_id", sort=True)):
        marker = markers[index % len(markers)]
        inside = group[group["inside"]]
        outside = group[~group["inside"]]
        ax_map.scatter(
            inside["phi0_deg"],
            inside["k_hat"],
            c=inside["psi_measured"],
            cmap="viridis",
            vmin=vmin,
            vmax=vmax,
            marker=marker,
            edgecolors="white",
            s=60,
            label=f"{animal} (inside)",
        )
        ax_map.scatter(
            outside["phi0_deg"],
            outside["k_hat"],
            facecolors="none",
            edgecolors="red",
            marker=marker,
            s=60,
            label=f"{animal} (outside)" if len(outside) else None,
        )
        ax_psi.scatter(group["psi_measured"], group["psi_model"], marker=marker, label=str(animal))
    draw_error_bars(ax_map, points)
    ax_map.set_xlabel("aperture angle at touch-down φ0 (°)")
    ax_map.set_ylabel("dimensionless stiffness k̂")
    share = points["inside"].mean() if len(points) else np.nan
    ax_map.set_title(
        f"Periodic grounded running at GR = {background.gr:.2f} (map: {background.source})\n"
        f"birds inside the periodic domain at their own GR: {share:.0%}"
    )
    ax_map.legend(fontsize=7, loc="upper right")
    lims = [0.9, 1.8]
    ax_psi.plot(lims, lims, color="grey", lw=1, label="model = measured")
    ax_psi.set_xlim(lims)
    ax_psi.set_ylim(lims)
    ax_psi.set_xlabel("measured ψ (body weights)")
    ax_psi.set_ylabel("model ψ at the bird's (k̂, φ0, GR)")
    ax_psi.set_title("Leg compression: model vs bird")
    ax_psi.legend(fontsize=7)
    with atomic_path(destination) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)

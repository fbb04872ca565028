"""The birds' points on the BSLIP periodic-solution map (Andrada et al. 2013, Fig. 4B).

A bird's trial gives a point (k̂, φ0, GR) — the two-step means of k̂ and GR and the
aperture angle between virtual legs at touch-down. The point is *inside* the
periodic domain when the fixed-aperture BSLIP has a symmetric periodic
grounded-running solution at exactly that (k̂, φ0, GR): the solver then also
predicts the leg compression ψ there, which is compared with the measured ψ.

The figure draws each bird where its own test applies: the birds are grouped in
bands of GR (:func:`gr_bands`), and each band is a panel whose background is the
slice of the periodic domain in the (k̂, φ0) plane at the median GR of its birds,
computed with the same solver on a grid that holds every bird's own (k̂, φ0) as a
node (or taken from a saved map, projected onto (k̂, φ0, GR), when one is given).
Where the panel's slice and a bird's own verdict still differ (a bird near an edge
of the domain, whose GR is not its band's), the bird is drawn with a marker of its
own that says so (:data:`DRAWN_AS`), never as plainly inside or outside, and the
edge of the periodic domain at its own GR is drawn over the panel, dashed.

The figure is drawn by one function per layer (:func:`draw_background`,
:func:`draw_own_slice_outlines`, :func:`draw_birds`, :func:`draw_psi_comparison`,
:func:`draw_legend`), so that a further layer is one more call in :func:`overlay_figure`.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from pipeline.errors import DataError
from pipeline.fileio import atomic_path
from pipeline.maps.boundary import margins_table
from pipeline.maps.plots import draw_boundary_curves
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

    def cell_edges(self) -> tuple[np.ndarray, np.ndarray]:
        """Edges of the cells drawn around the grid nodes: midway between nodes, half a step beyond the ends.

        Returns
        -------
        k_edges : ndarray, shape (n_k + 1,)
        phi0_edges : ndarray, shape (n_phi + 1,)
        """
        return _edges(self.k_hat), _edges(self.phi0_deg)

    def periodic_at(self, k_hat, phi0_deg) -> np.ndarray:
        """Whether the cell drawn at each (k̂, φ0) is periodic (False outside the grid).

        The cells of :meth:`cell_edges` hold the nodes nearest to them, so this is the
        verdict of the nearest grid node, as the figure shows it.
        """
        k = np.atleast_1d(np.asarray(k_hat, dtype=float))
        phi = np.atleast_1d(np.asarray(phi0_deg, dtype=float))
        k_edges, phi_edges = self.cell_edges()
        i = np.searchsorted(k_edges, k, side="right") - 1
        j = np.searchsorted(phi_edges, phi, side="right") - 1
        on_grid = (i >= 0) & (i < len(self.k_hat)) & (j >= 0) & (j < len(self.phi0_deg))
        result = np.zeros(k.shape, dtype=bool)
        result[on_grid] = self.periodic[i[on_grid], j[on_grid]]
        return result


def _edges(nodes: np.ndarray) -> np.ndarray:
    nodes = np.asarray(nodes, dtype=float)
    if nodes.size == 1:
        return np.array([nodes[0] - 0.5, nodes[0] + 0.5])
    middle = 0.5 * (nodes[1:] + nodes[:-1])
    return np.concatenate([[2 * nodes[0] - middle[0]], middle, [2 * nodes[-1] - middle[-1]]])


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
        Naming the file and the missing variable or dimension, or the variable whose values
        are not those written (:func:`pipeline.scan.store.verify_variables`).
    """
    # the two variables the overlay reads are checked against their SHA-256 now, not after the trials
    dataset = load_scan(path, lazy=True, verify=("gr", "psi"))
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


#: Width of the overlay figure's GR bands (dimensionless GR); band edges are its multiples.
GR_BAND_WIDTH = 0.25

#: How a bird is drawn on its band's panel: its own verdict (``inside`` of
#: :func:`overlay_points`, at its own GR) against the panel's background under it.
DRAWN_AS: dict[str, str] = {
    "inside": "periodic solution at its own GR",
    "outside": "no periodic solution at its own GR",
    "inside_not_in_slice": "periodic at its own GR, not in this panel's slice (near an edge)",
    "outside_in_slice": "none at its own GR, periodic in this panel's slice (near an edge)",
}

#: Marker colours of :data:`DRAWN_AS`, off the background's ψ colormap (viridis) and its
#: white non-periodic area.
DRAWN_STYLE: dict[str, dict[str, str]] = {
    "inside": {"facecolor": "#d62728", "edgecolor": "white"},
    "outside": {"facecolor": "white", "edgecolor": "black"},
    "inside_not_in_slice": {"facecolor": "#ff00ff", "edgecolor": "black"},
    "outside_in_slice": {"facecolor": "white", "edgecolor": "#ff00ff"},
}

#: One marker shape per animal (in sorted order of the animal ids).
ANIMAL_MARKERS = "osD^vP*Xh<>p"

#: The ψ colormap of the backgrounds.
PSI_CMAP = "viridis"


@dataclass(frozen=True)
class OverlayPanel:
    """One GR band of the overlay figure: its slice and its birds.

    Attributes
    ----------
    gr_low, gr_high : float
        The band, ``gr_low <= GR < gr_high``.
    background : MapSlice
        The periodic domain at the median GR of the band's birds.
    points : DataFrame
        The band's rows of :func:`overlay_points`, plus ``background_periodic`` (the
        drawn cell under the bird is periodic) and ``drawn_as`` (a key of :data:`DRAWN_AS`).
    own_slices : dict of str to MapSlice
        For each bird whose own verdict differs from the background under it (by
        ``trial_id``): the slice at its own GR, drawn as an outline.
    """

    gr_low: float
    gr_high: float
    background: MapSlice
    points: pd.DataFrame
    own_slices: dict = field(default_factory=dict)


def gr_bands(gr, *, width: float = GR_BAND_WIDTH) -> np.ndarray:
    """Each GR's band index ``floor(GR / width)`` (-1 for a missing or non-positive GR).

    Examples
    --------
    >>> gr_bands([1.22, 1.66, 1.75, float("nan")]).tolist()
    [4, 6, 7, -1]
    """
    values = np.asarray(gr, dtype=float)
    usable = np.isfinite(values) & (values > 0)
    # a hair of tolerance so that GR = 1.75 falls in [1.75, 2.0) despite rounding
    index = np.floor(np.where(usable, values, 0.0) / width + 1e-9).astype(int)
    return np.where(usable, index, -1)


def drawn_as(inside, background_periodic) -> np.ndarray:
    """The :data:`DRAWN_AS` key of each bird from its own verdict and the cell under it."""
    inside = np.asarray(inside, dtype=bool)
    behind = np.asarray(background_periodic, dtype=bool)
    return np.select(
        [inside & behind, ~inside & ~behind, inside & ~behind],
        ["inside", "outside", "inside_not_in_slice"],
        "outside_in_slice",
    ).astype(object)


def overlay_panels(
    points: pd.DataFrame,
    slice_at_gr: Callable[[float, pd.DataFrame], MapSlice],
    *,
    width: float = GR_BAND_WIDTH,
) -> list[OverlayPanel]:
    """Group the birds in GR bands and give each band its slice and each bird its drawing.

    Parameters
    ----------
    points : DataFrame
        From :func:`overlay_points`.
    slice_at_gr : callable
        ``slice_at_gr(gr, band_points) -> MapSlice``: the background at one GR (for
        example :func:`solver_slice` or a saved map's :func:`map_slice_from_saved`). It is
        called once per band, and once more at the own GR of each bird whose verdict
        differs from its band's slice under it (``OverlayPanel.own_slices``).
    width : float
        Band width in GR.

    Returns
    -------
    list of OverlayPanel
        One per band holding a drawable bird (finite k̂, φ0 and GR), lowest GR first.
    """
    band = gr_bands(points["gr"], width=width)
    drawable = (
        (band >= 0)
        & np.isfinite(points["k_hat"].to_numpy(dtype=float))
        & np.isfinite(points["phi0_deg"].to_numpy(dtype=float))
    )
    panels = []
    for index in sorted(set(band[drawable].tolist())):
        rows = points[drawable & (band == index)].copy()
        gr_slice = float(np.median(rows["gr"]))
        background = slice_at_gr(gr_slice, rows)
        behind = background.periodic_at(rows["k_hat"], rows["phi0_deg"])
        rows["background_periodic"] = behind
        rows["drawn_as"] = drawn_as(rows["inside"], behind)
        differing = rows[rows["inside"].astype(bool) != behind]
        own = {
            str(row.trial_id): slice_at_gr(float(row.gr), differing.loc[[i]])
            for i, row in zip(differing.index, differing.itertuples())
        }
        panels.append(OverlayPanel(index * width, (index + 1) * width, background, rows, own))
    return panels


def solver_slice_axes(points: pd.DataFrame, *, n: int = 25) -> tuple[np.ndarray, np.ndarray]:
    """The (k̂, φ0) grid around all the birds (k̂ ± 1.5, φ0 ± 8°, within the paper's domain)."""
    k = points["k_hat"].to_numpy(dtype=float)
    phi = points["phi0_deg"].to_numpy(dtype=float)
    k, phi = k[np.isfinite(k)], phi[np.isfinite(phi)]
    k_lo, k_hi = (np.min(k), np.max(k)) if k.size else (2.0, 10.0)
    p_lo, p_hi = (np.min(phi), np.max(phi)) if phi.size else (45.0, 80.0)
    return (
        np.linspace(max(2.0, k_lo - 1.5), min(10.0, k_hi + 1.5), n),
        np.linspace(max(45.0, p_lo - 8.0), min(80.0, p_hi + 8.0), n),
    )


#: Most birds of a band whose (k̂, φ0) become grid nodes of its slice (the grid grows as
#: their square; beyond this the band's slice keeps its own grid).
MAX_BIRD_NODES = 40


def solver_slice(
    gr: float, band_points: pd.DataFrame, *, k_hat, phi0_deg, max_bird_nodes: int = MAX_BIRD_NODES
) -> MapSlice:
    """A band's background computed here: the slice at ``gr`` on the given axes plus the band's birds.

    Each bird's own (k̂, φ0) is added to the axes as a node (for up to
    ``max_bird_nodes`` birds), so that the cell drawn under it is the solver's verdict
    at exactly its (k̂, φ0) at the band's GR; a band of one bird is then drawn exactly
    as its own test.
    """
    k_axis = np.asarray(k_hat, dtype=float)
    phi_axis = np.asarray(phi0_deg, dtype=float)
    if len(band_points) <= max_bird_nodes:
        k_axis = np.union1d(k_axis, band_points["k_hat"].to_numpy(dtype=float))
        phi_axis = np.union1d(phi_axis, band_points["phi0_deg"].to_numpy(dtype=float))
    return map_slice_at_gr(gr, k_hat=k_axis, phi0_deg=phi_axis)


def overlay_layers(
    trial_table: pd.DataFrame,
    *,
    map_path: str | os.PathLike | None = None,
    uncertainty: tuple[pd.DataFrame, dict] | None = None,
) -> tuple[pd.DataFrame, list[OverlayPanel]]:
    """Everything of the overlay that the solver computes: the birds' points and the panels.

    :func:`overlay_points` (with :func:`with_uncertainty` when there are Monte Carlo draws)
    and :func:`overlay_panels` on either the saved map's slices
    (:func:`map_slice_from_saved`) or slices computed here (:func:`solver_slice` on
    :func:`solver_slice_axes`). :func:`overlay_figure` draws the result. ``groundrun run``
    runs this in a process of its own while it computes the statistics
    (:mod:`pipeline.workflow.solver_process`).

    Parameters
    ----------
    trial_table : DataFrame
        One row per trial (:func:`pipeline.workflow.stats.trial_level_table`).
    map_path : path-like, optional
        A saved fixed-aperture map for the backgrounds.
    uncertainty : (DataFrame, dict), optional
        The trials table with the interval columns and each trial's draws.

    Returns
    -------
    points : DataFrame
        :func:`overlay_points`' table (``overlay.csv``).
    panels : list of OverlayPanel
    """
    points = overlay_points(trial_table)
    if uncertainty is not None and uncertainty[1]:
        points = with_uncertainty(points, *uncertainty)
    if map_path is not None:
        dataset = load_scan(map_path)
        dataset.attrs["source_path"] = str(map_path)

        def slice_at_gr(gr, band_points):
            return map_slice_from_saved(dataset, gr)

    else:
        k_axis, phi_axis = solver_slice_axes(trial_table)

        def slice_at_gr(gr, band_points):
            return solver_slice(gr, band_points, k_hat=k_axis, phi0_deg=phi_axis)

    return points, overlay_panels(points, slice_at_gr)


def _animal_markers(points: pd.DataFrame) -> dict[str, str]:
    animals = sorted(points["animal_id"].astype(str).unique())
    return {a: ANIMAL_MARKERS[i % len(ANIMAL_MARKERS)] for i, a in enumerate(animals)}


def draw_background(ax, background: MapSlice, *, norm):
    """The slice's ψ on the ψ colormap; non-periodic cells stay blank (white)."""
    k_edges, phi_edges = background.cell_edges()
    mesh = ax.pcolormesh(
        phi_edges, k_edges, np.ma.masked_invalid(background.psi), cmap=PSI_CMAP, norm=norm
    )
    ax.set_xlim(phi_edges[0], phi_edges[-1])
    ax.set_ylim(k_edges[0], k_edges[-1])
    return mesh


def draw_birds(ax, panel_points: pd.DataFrame, *, markers: dict[str, str]) -> None:
    """The band's birds: shape by animal, colours by :data:`DRAWN_STYLE` (one collection per pair).

    Each collection's ``gid`` is its :data:`DRAWN_AS` key, so a reader of the figure
    (and the tests) can tell what each marker says.
    """
    for (animal, kind), group in panel_points.groupby(
        [panel_points["animal_id"].astype(str), "drawn_as"], sort=True
    ):
        collection = _scatter_birds(ax, group["phi0_deg"], group["k_hat"], markers[animal], kind)
        collection.set_label(f"_{animal}: {kind}")


def _scatter_birds(ax, x, y, marker: str, kind: str, *, size: float = 70):
    # every bird marker is drawn here, so its colours are always DRAWN_STYLE's (and the legend's)
    collection = ax.scatter(x, y, marker=marker, s=size, linewidths=1.3, zorder=3, **DRAWN_STYLE[kind])  # fmt: skip
    collection.set_gid(kind)
    return collection


#: The outline of a near-edge bird's own slice (:func:`draw_own_slice_outlines`).
OWN_SLICE_OUTLINE = {"colors": "#ff00ff", "linestyles": "--", "linewidths": 1.4}


def draw_own_slice_outlines(ax, own_slices: dict) -> None:
    """The edge of the periodic domain at each near-edge bird's own GR (dashed), over the panel."""
    for trial_id, own in own_slices.items():
        if own.psi.shape[0] < 2 or own.psi.shape[1] < 2 or own.periodic.all() or not own.periodic.any():  # fmt: skip
            continue
        contour = ax.contour(
            own.phi0_deg, own.k_hat, own.periodic.astype(float), levels=[0.5], **OWN_SLICE_OUTLINE
        )
        contour.set_gid(f"own_slice:{trial_id}")


def draw_psi_comparison(ax, points: pd.DataFrame, *, markers: dict[str, str]) -> None:
    """Model ψ at each inside bird's own (k̂, φ0, GR) against its measured ψ."""
    inside = points[points["inside"].astype(bool)]
    for animal, group in inside.groupby(inside["animal_id"].astype(str), sort=True):
        _scatter_birds(ax, group["psi_measured"], group["psi_model"], markers[animal], "inside", size=50)  # fmt: skip
    values = np.concatenate(
        [inside["psi_measured"].to_numpy(dtype=float), inside["psi_model"].to_numpy(dtype=float)]
    )
    values = values[np.isfinite(values)]
    lo, hi = (values.min() - 0.05, values.max() + 0.05) if values.size else (0.9, 1.8)
    ax.plot([lo, hi], [lo, hi], color="grey", lw=1)
    ax.set_xlim(lo, hi)
    ax.set_ylim(lo, hi)
    ax.set_aspect("equal")
    ax.set_xlabel("measured ψ (body weights)")
    ax.set_ylabel("model ψ at the bird's (k̂, φ0, GR)")
    ax.set_title(
        "Leg compression: model vs bird\n(birds inside; grey: model = measured)", fontsize=9
    )


def draw_legend(ax, points_drawn: pd.DataFrame, *, markers: dict[str, str]):
    """The legend of the markers drawn: one entry per :data:`DRAWN_AS` used, one per animal's shape."""
    from matplotlib.lines import Line2D

    handles = []
    for kind in DRAWN_AS:
        if (points_drawn["drawn_as"] == kind).any():
            style = DRAWN_STYLE[kind]
            handles.append(
                Line2D(
                    [],
                    [],
                    ls="none",
                    marker="o",
                    ms=8,
                    markeredgewidth=1.3,
                    markerfacecolor=style["facecolor"],
                    markeredgecolor=style["edgecolor"],
                    label=DRAWN_AS[kind],
                    gid=kind,
                )
            )
    for animal, marker in markers.items():
        handles.append(
            Line2D(
                [],
                [],
                ls="none",
                marker=marker,
                ms=8,
                markerfacecolor="lightgrey",
                markeredgecolor="black",
                label=f"animal {animal}",
            )
        )
    if (points_drawn["drawn_as"].isin(["inside_not_in_slice", "outside_in_slice"])).any():
        handles.append(
            Line2D(
                [],
                [],
                color=OWN_SLICE_OUTLINE["colors"],
                ls=OWN_SLICE_OUTLINE["linestyles"],
                lw=OWN_SLICE_OUTLINE["linewidths"],
                label="edge of the periodic domain at that bird's own GR",
            )
        )
    ax.set_axis_off()
    return ax.legend(handles=handles, loc="upper left", fontsize=8, frameon=False)


def overlay_figure(
    panels: list[OverlayPanel],
    points: pd.DataFrame,
    destination,
    *,
    source: str | None = None,
    curves: pd.DataFrame | None = None,
):
    """Fig. 4B: one panel per GR band (its slice's ψ, its birds), model vs measured ψ, a legend.

    Each panel is drawn by :func:`draw_background`, :func:`draw_own_slice_outlines` and
    :func:`draw_birds`; the ψ
    comparison by :func:`draw_psi_comparison`, the legend by :func:`draw_legend`.

    Parameters
    ----------
    panels : list of OverlayPanel
        From :func:`overlay_panels`.
    points : DataFrame
        From :func:`overlay_points` (all birds, for the ψ comparison and the counts).
    destination : path-like or None
        The PNG to write (atomically), or None to return the open figure.
    source : str, optional
        Where the slices come from (default: the first panel's ``background.source``).
    curves : DataFrame, optional
        Traced boundary curves (:func:`pipeline.maps.curves.read_curves`): on each panel,
        the fixed-GR slice nearest the panel's GR, clipped to the panel's axes.

    Returns
    -------
    pathlib.Path or matplotlib.figure.Figure
    """
    # matplotlib (heavy) loads only when a figure is drawn
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import Normalize

    n_columns = max(1, min(3, int(np.ceil(np.sqrt(len(panels))))))
    n_rows = max(1, -(-len(panels) // n_columns))
    fig = plt.figure(figsize=(3.9 * n_columns + 5.2, 3.6 * n_rows + 1.4), layout="constrained")
    maps_area, side = fig.subfigures(1, 2, width_ratios=[3.9 * n_columns, 5.2])
    map_axes = np.atleast_1d(maps_area.subplots(n_rows, n_columns, squeeze=False)).ravel()
    psi_ax, legend_ax = side.subplots(2, 1, height_ratios=[3, 2])
    levels = np.concatenate(
        [p.background.psi[np.isfinite(p.background.psi)] for p in panels] or [np.array([])]
    )
    norm = Normalize(*(np.percentile(levels, [0, 100]) if levels.size else (1.0, 1.7)))
    markers = _animal_markers(points)
    mesh = None
    for ax, panel in zip(map_axes, panels):
        mesh = draw_background(ax, panel.background, norm=norm)
        draw_own_slice_outlines(ax, panel.own_slices)
        draw_birds(ax, panel.points, markers=markers)
        draw_error_bars(ax, panel.points)
        if curves is not None:
            # the curves may run beyond the background's grid; the panel keeps its axes
            limits = ax.get_xlim(), ax.get_ylim()
            draw_boundary_curves(ax, curves, x="phi0_deg", y="k_hat", gr=panel.background.gr)
            ax.set_xlim(limits[0])
            ax.set_ylim(limits[1])
        ax.set_title(
            f"GR {panel.gr_low:.2f}–{panel.gr_high:.2f}: slice at GR = {panel.background.gr:.2f}\n"
            f"{len(panel.points)} bird(s)",
            fontsize=9,
        )
        ax.set_xlabel("aperture angle at touch-down φ0 (°)")
        ax.set_ylabel("dimensionless stiffness k̂")
    for ax in map_axes[len(panels) :]:
        ax.set_axis_off()
    if mesh is not None:
        maps_area.colorbar(
            mesh,
            ax=list(map_axes[: len(panels)]),
            label="leg compression ψ of the periodic solution",
            aspect=40,
        )
    draw_psi_comparison(psi_ax, points, markers=markers)
    drawn = pd.concat([p.points for p in panels]) if panels else points.assign(drawn_as="")
    draw_legend(legend_ax, drawn, markers=markers)
    share = points["inside"].mean() if len(points) else np.nan
    not_drawn = len(points) - len(drawn) if panels else len(points)
    source = source or (panels[0].background.source if panels else "none")
    fig.suptitle(
        "Birds on the periodic grounded-running domain, each at its own GR band "
        f"(slices: {source})\n"
        f"birds with a periodic solution at their own (k̂, φ0, GR): {share:.0%} of {len(points)}"
        + (f"; {not_drawn} without usable parameters not drawn" if not_drawn else ""),
        fontsize=10,
    )
    if destination is None:
        return fig
    with atomic_path(destination) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)
    return destination

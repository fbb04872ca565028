"""Boundaries of the periodic domain on a (k̂, φ0) slice at fixed Ê, traced by continuation.

The grid maps (:mod:`pipeline.maps.periodic`) know the edges of the periodic domain and of
the stability regions only to within a grid cell. Here they are located by one-parameter
continuation (:func:`pipeline.bslip.continuation.continue_branch`, pseudo-arclength with the
exact DP) along the lines of a (k̂, φ0) grid in both directions:

1. the exhaustive symmetric search runs at every grid point of the slice (the grid method,
   which also gives the start points);
2. along every k̂ line each fixed point not already on a continued branch is continued in
   φ0 both ways, and along every φ0 line in k̂; every sign change of a test function
   (fold, stability changes, flight onset, touch-down at the apex, ψ = 1) is located on
   the branch to 1e-9 in arclength, and where a branch ends because the map stops being
   defined the last point is kept as a ``branch_end`` event;
3. the located points of one kind are chained into curves, line by line
   (:func:`chain_curves`).

The lines are independent tasks: ``workers`` > 1 runs them in a process pool (results
are the same, in line order).

Every boundary point is exact along its line (to the corrector's 1e-10); a curve is the set
of its points across lines (a sweep, not a two-parameter continuation of the extended
system: its resolution across lines is the grid's, see docs/bifurcations.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pipeline.bslip import ltp_speed
from pipeline.bslip.continuation import continue_branch
from pipeline.fileio import atomic_path
from pipeline.maps.periodic import search_points
from pipeline.maps.plots import BOUNDARY_STYLE, STABILITY_STYLE, draw_boundary_curves
from pipeline.maps.slice import periodic_at_points

#: The located boundary kinds (continuation events, plus where a branch stops being defined).
KINDS = (
    "fold",
    "neimark_sacker",
    "period_doubling",
    "spiral_node",
    "flight_onset",
    "touchdown_apex",
    "psi_limit",
    "sequence_change",
    "branch_end",
)
#: Colour and label of each kind (:data:`pipeline.maps.plots.BOUNDARY_STYLE`).
STYLE = BOUNDARY_STYLE


@dataclass
class SliceBoundaries:
    """The traced boundary points of one slice and the grid search they started from."""

    energy_hat: float
    k_axis: np.ndarray
    phi0_axis: np.ndarray
    grid: dict
    points: pd.DataFrame  # kind, k_hat, phi0_deg, y_hat, line ("k" or "phi0"), detail
    gr: float | None = None  # a slice at fixed GR (energy_hat is then NaN)
    policy: str = "aperture"  # "attack": the angle axis and column are alpha0_deg

    @property
    def angle_column(self) -> str:
        """The name of the angle column: ``phi0_deg`` (fixed aperture) or ``alpha0_deg`` (fixed attack)."""
        return "phi0_deg" if self.policy == "aperture" else "alpha0_deg"

    def curves(self) -> pd.DataFrame:
        """The points chained into curves: the points' columns plus ``curve`` (an integer id)."""
        return chain_curves(self.points, self.k_axis, self.phi0_axis)


def _grid_search(k_axis, phi0_axis, energy_hat, options, gr=None, policy="aperture"):
    kk, pp = np.meshgrid(k_axis, phi0_axis, indexing="ij")
    third = energy_hat if gr is None else gr
    pts = np.column_stack([kk.ravel(), np.radians(pp.ravel()), np.full(kk.size, third)])
    opts = {"maps": {"search": "exhaustive"}}
    if options:
        opts = {**options, "maps": {**options.get("maps", {}), "search": "exhaustive"}}
    out = search_points(pts, policy=policy, options=opts, energy_mode=0 if gr is None else 1)
    shape = kk.shape
    return {name: np.asarray(v).reshape(shape) for name, v in out.items()}


def _on_branches(branches, value, y, tol=1e-4):
    for b in branches:
        vals = b.values()
        ys = b.y_hats()
        for i in range(len(vals) - 1):
            lo, hi = sorted((vals[i], vals[i + 1]))
            if lo - 1e-12 <= value <= hi + 1e-12:
                f = 0.0 if hi == lo else (value - vals[i]) / (vals[i + 1] - vals[i])
                if abs(ys[i] + f * (ys[i + 1] - ys[i]) - y) < tol:
                    return True
        if len(vals) == 1 and abs(vals[0] - value) < 1e-9 and abs(ys[0] - y) < tol:
            return True
    return False


def _trace_line(fixed, starts, energy_hat, parameter, bounds, ds_max, gr=None, policy="aperture"):
    """Continue every start (value, y) along one line; return (branches, event rows).

    At fixed ``gr`` each start's energy is that of its LTP (0, ŷ) at speed GR.
    """
    branches = []
    rows = []
    for value, y in starts:
        if _on_branches(branches, value, y):
            continue
        for direction in (1, -1):
            angle_kw = "phi0_deg" if policy == "aperture" else "alpha0_deg"
            if parameter == "angle":
                kw = {"k_hat": fixed, angle_kw: value}
            else:
                kw = {"k_hat": value, angle_kw: fixed}
            k_start = kw["k_hat"]
            e_start = energy_hat if gr is None else y + 0.5 * gr * gr + 0.5 * (k_start - y) ** 2
            b = continue_branch(
                energy_hat=e_start, parameter=parameter, start=(0.0, y), bounds=bounds,
                direction=direction, ds_max=ds_max, gr=gr, policy=policy, **kw,
            )  # fmt: skip
            if not b.points:
                continue
            branches.append(b)
            for e in b.events:
                rows.append((e.kind, e.value, e.y_hat, b.end, e.energy_hat, e.x_rel_hat))
            if b.end.startswith("map_failure") or b.end.startswith("start"):
                last = b.points[-1]
                rows.append(
                    ("branch_end", last.value, last.y_hat, b.end, last.energy_hat, last.x_rel_hat)
                )
    return branches, rows


def trace_slice(
    energy_hat: float,
    *,
    k_axis=None,
    phi0_axis=None,
    n: int = 24,
    k_range=(2.0, 10.0),
    phi0_range=(45.0, 80.0),
    options: dict[str, Any] | None = None,
    ds_max: float = 0.02,
    workers: int = 1,
    gr: float | None = None,
    policy: str = "aperture",
) -> SliceBoundaries:
    """Trace the boundaries of the fixed-aperture periodic domain on the (k̂, φ0) slice at Ê.

    Parameters
    ----------
    energy_hat : float
        Dimensionless energy of the slice.
    k_axis, phi0_axis : array_like, optional
        The grid lines (default ``n`` points over ``k_range`` and ``phi0_range``, degrees).
    options : dict, optional
        Search options as :func:`pipeline.maps.periodic.options_from_settings`.
    ds_max : float
        Largest continuation step (arclength in (x̂_rel, ŷ, parameter), angle in rad).
    workers : int
        Processes for the lines (1: in this process).
    policy : {"aperture", "attack"}
        Swing-leg policy; for "attack" the angle axis is α0 (``phi0_axis``/``phi0_range``
        then hold α0 in degrees, the points' column is ``alpha0_deg``).
    gr : float, optional
        Trace the slice at this fixed grounded-running speed instead (``energy_hat`` is
        then ignored; pass NaN): the grid search runs at fixed GR (:mod:`pipeline.maps.slice`)
        and the continuation keeps the speed, each point at its own energy.

    Returns
    -------
    SliceBoundaries
        ``points``: one row per located boundary point (kind, k_hat, phi0_deg, y_hat, line,
        detail = how the branch ended).
    """
    k_axis = np.linspace(*k_range, n) if k_axis is None else np.asarray(k_axis, dtype=float)
    phi0_axis = (
        np.linspace(*phi0_range, n) if phi0_axis is None else np.asarray(phi0_axis, dtype=float)
    )
    if gr is not None:
        energy_hat = math.nan
    grid = _grid_search(k_axis, phi0_axis, energy_hat, options, gr=gr, policy=policy)
    k_bounds = (float(k_axis[0]), float(k_axis[-1]))
    p_bounds = (float(phi0_axis[0]), float(phi0_axis[-1]))
    tasks = []
    for i, k in enumerate(k_axis):
        starts = _starts(grid, (i, slice(None)), phi0_axis)
        tasks.append((float(k), starts, energy_hat, "angle", p_bounds, ds_max, gr, policy))
    for j, p in enumerate(phi0_axis):
        starts = _starts(grid, (slice(None), j), k_axis)
        tasks.append((float(p), starts, energy_hat, "k_hat", k_bounds, ds_max, gr, policy))
    if workers > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=workers) as pool:
            results = list(
                pool.map(_line_task, tasks, chunksize=max(1, len(tasks) // (4 * workers)))
            )
    else:
        results = [_line_task(task) for task in tasks]
    rows = []
    for (fixed, _, _, parameter, _, _, _, _), r in zip(tasks, results):
        if parameter == "angle":
            rows += [(kind, fixed, v, y, "k", detail, e, x) for kind, v, y, detail, e, x in r]
        else:
            rows += [(kind, v, fixed, y, "phi0", detail, e, x) for kind, v, y, detail, e, x in r]
    columns = ["kind", "k_hat", "phi0_deg", "y_hat", "line", "detail", "energy_hat", "x_rel_hat"]
    points = pd.DataFrame(rows, columns=columns)
    # an event reached from two starts on the same branch is one point
    key = points[["k_hat", "phi0_deg", "y_hat"]].round(7).astype(str).agg("|".join, axis=1)
    points = points[~(points["kind"] + "|" + key).duplicated()].reset_index(drop=True)
    if gr is not None:
        points["gr"] = float(gr)
    sb = SliceBoundaries(energy_hat, k_axis, phi0_axis, grid, points, gr=gr, policy=policy)
    sb.points = points.rename(columns={"phi0_deg": sb.angle_column})
    return sb


def _line_task(task):
    fixed, starts, energy_hat, parameter, bounds, ds_max, gr, policy = task
    return _trace_line(fixed, starts, energy_hat, parameter, bounds, ds_max, gr, policy)[1]


def _starts(grid, index, axis):
    ok = np.asarray(grid["status"][index]) == "ok"
    y = np.asarray(grid["y_hat"][index])
    y2 = np.asarray(grid["y_hat_other"][index])
    starts = []
    for m in np.flatnonzero(ok):
        starts.append((float(axis[m]), float(y[m])))
        if np.isfinite(y2[m]):
            starts.append((float(axis[m]), float(y2[m])))
    return starts


def chain_curves(points: pd.DataFrame, k_axis, phi0_axis) -> pd.DataFrame:
    """Chain boundary points into curves, per kind and per sweep direction.

    Points found along the φ0 lines (``line`` "phi0") are joined line by line: a point
    continues the curve whose last point lies on the neighbouring line and is nearest in k̂
    (within 1.5 cells), else it starts a new curve; the same for the k̂ lines with φ0. A
    curve therefore never zigzags between two edges of a narrow band.
    """
    dk = float(np.diff(k_axis).mean()) if len(k_axis) > 1 else 1.0
    dp = float(np.diff(phi0_axis).mean()) if len(phi0_axis) > 1 else 1.0
    angle = "alpha0_deg" if "alpha0_deg" in points.columns else "phi0_deg"
    out = []
    curve_id = 0
    for (_, line), group in points.groupby(["kind", "line"], sort=False):
        fixed, moving, d_fixed, d_moving = (
            (angle, "k_hat", dp, dk) if line == "phi0" else ("k_hat", angle, dk, dp)
        )
        open_curves = []  # (curve id, last fixed value, last moving value)
        ids = np.empty(len(group), dtype=int)
        order = np.argsort(group[fixed].to_numpy(), kind="stable")
        fixed_v = group[fixed].to_numpy()
        moving_v = group[moving].to_numpy()
        for m in order:
            best = None
            for c, (_, f_last, m_last) in enumerate(open_curves):
                if 0.5 < (fixed_v[m] - f_last) / d_fixed < 1.5:
                    gap = abs(moving_v[m] - m_last) / d_moving
                    if gap <= 1.5 and (best is None or gap < best[1]):
                        best = (c, gap)
            if best is None:
                ids[m] = curve_id
                open_curves.append((curve_id, fixed_v[m], moving_v[m]))
                curve_id += 1
            else:
                cid = open_curves[best[0]][0]
                ids[m] = cid
                open_curves[best[0]] = (cid, fixed_v[m], moving_v[m])
        chunk = group.iloc[order].copy()
        chunk["curve"] = ids[order]
        out.append(chunk)
    if not out:
        return points.assign(curve=pd.Series(dtype=int))
    return pd.concat(out, ignore_index=True)


def grid_changes(grid: dict) -> np.ndarray:
    """Cells whose periodic status or stability type differs from a 4-neighbour: bool (nk, nφ)."""
    label = np.where(np.asarray(grid["status"]) == "ok", np.asarray(grid["stability"]), "none")
    changed = np.zeros(label.shape, dtype=bool)
    for axis in (0, 1):
        a = [slice(None)] * 2
        b = [slice(None)] * 2
        a[axis] = slice(0, -1)
        b[axis] = slice(1, None)
        d = label[tuple(a)] != label[tuple(b)]
        changed[tuple(a)] |= d
        changed[tuple(b)] |= d
    return changed


def coverage(sb: SliceBoundaries) -> dict:
    """The grid checks: changed cells within one cell of a traced point, traced points that separate.

    Returns
    -------
    dict
        ``changed_cells``, ``changed_cells_near_curve`` (a traced point within one cell, in
        both k̂ and φ0), ``traced_points``, ``traced_points_separating`` (the 2×2 grid cells
        around the point, widened to 4×4, hold more than one label).
    """
    changed = grid_changes(sb.grid)
    label = np.where(
        np.asarray(sb.grid["status"]) == "ok", np.asarray(sb.grid["stability"]), "none"
    )
    dk = float(np.diff(sb.k_axis).mean())
    dp = float(np.diff(sb.phi0_axis).mean())
    pk = sb.points["k_hat"].to_numpy()
    pp = sb.points[sb.angle_column].to_numpy()
    near = 0
    for i, j in np.argwhere(changed):
        d = np.maximum(np.abs(pk - sb.k_axis[i]) / dk, np.abs(pp - sb.phi0_axis[j]) / dp)
        near += bool(np.any(d <= 1.0 + 1e-9))
    separating = 0
    for k, p in zip(pk, pp):
        i = int(np.clip(np.searchsorted(sb.k_axis, k) - 1, 0, len(sb.k_axis) - 2))
        j = int(np.clip(np.searchsorted(sb.phi0_axis, p) - 1, 0, len(sb.phi0_axis) - 2))
        block = label[max(0, i - 1) : i + 3, max(0, j - 1) : j + 3]
        separating += len(set(block.ravel().tolist())) > 1
    return {
        "changed_cells": int(changed.sum()),
        "changed_cells_near_curve": int(near),
        "traced_points": len(pk),
        "traced_points_separating": int(separating),
    }


def write_boundaries(sb: SliceBoundaries, out_dir: str | Path, *, stem: str | None = None, curves: pd.DataFrame | None = None) -> list[Path]:  # fmt: skip
    """Write the located boundary points as CSV and drawn over the slice's grid map as PNG and SVG.

    With ``curves`` (the two-parameter curves, :func:`pipeline.maps.curves.curves_table`) these
    are written as ``<stem>_curves.csv`` and drawn as the lines, the one-parameter points as
    markers on the grid lines; without, the points chained line by line are the lines.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if stem is None:
        stem = f"boundaries_GR{sb.gr:g}" if sb.gr is not None else f"boundaries_E{sb.energy_hat:g}"
        if sb.policy != "aperture":
            stem += "_attack"
    chained = sb.curves()
    traced = curves
    written = []
    csv_path = out_dir / f"{stem}.csv"
    with atomic_path(csv_path) as tmp:
        chained.to_csv(tmp, index=False)
    written.append(csv_path)
    if traced is not None:
        curves_path = out_dir / f"{stem}_curves.csv"
        with atomic_path(curves_path) as tmp:
            traced.to_csv(tmp, index=False)
        written.append(curves_path)
    fig, ax = plt.subplots(figsize=(7.5, 5.5))
    status = np.asarray(sb.grid["status"])
    stab = np.asarray(sb.grid["stability"])
    kk, pp = np.meshgrid(sb.k_axis, sb.phi0_axis, indexing="ij")
    for name, (colour, label) in STABILITY_STYLE.items():
        m = (status == "ok") & (stab == name)
        if m.any():
            ax.scatter(kk[m], pp[m], s=14, c=colour, marker="s", alpha=0.45, label=f"grid: {label}")
    m = status != "ok"
    ax.scatter(kk[m], pp[m], s=6, c="#dddddd", marker="s", label="grid: no fixed point")
    if traced is not None:
        draw_boundary_curves(ax, traced, x="k_hat", y=sb.angle_column)
    for kind in KINDS:
        sel = chained[chained["kind"] == kind]
        if sel.empty:
            continue
        colour, label = STYLE[kind]
        first = True
        for _, c in sel.groupby("curve"):
            if traced is not None:
                ax.plot(c["k_hat"], c[sb.angle_column], ".", color=colour, ms=3,
                        label=f"{label}: on the grid lines" if first else None)  # fmt: skip
            else:
                ax.plot(c["k_hat"], c[sb.angle_column], "-", color=colour, lw=1.2, marker=".",
                        ms=3, label=label if first else None)  # fmt: skip
            first = False
    ax.set_xlabel("k̂ (dimensionless stiffness)")
    ax.set_ylabel("φ0 (deg)" if sb.policy == "aperture" else "α0 (deg)")
    where = f"GR = {sb.gr:.4g}" if sb.gr is not None else f"Ê = {sb.energy_hat:.4g}"
    policy = "fixed aperture" if sb.policy == "aperture" else "fixed attack"
    how = "traced in two parameters" if traced is not None else "traced along the grid lines"
    ax.set_title(f"Periodic domain boundaries ({policy}), {where}\n{how}, over the grid")
    ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    for ext in ("png", "svg"):
        path = out_dir / f"{stem}.{ext}"
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format=ext, dpi=150)
        written.append(path)
    plt.close(fig)
    return written


def benchmark_slice(energy_hat: float = 9.717391304347826, n: int = 24, workers: int = 2) -> None:
    """Print the time of one slice's complete boundary set and its grid checks."""
    import time

    t0 = time.perf_counter()
    sb = trace_slice(energy_hat, n=n, workers=workers)
    elapsed = time.perf_counter() - t0
    cov = coverage(sb)
    print(
        f"slice Ê = {energy_hat:.4g}, {n}x{n} grid, {workers} workers: {len(sb.points)} "
        f"boundary points in {elapsed:.2f} s wall (grid search included)"
    )
    print(f"  grid checks: {cov}")
    print(f"  kinds: {sb.points['kind'].value_counts().to_dict()}")
    t0 = time.perf_counter()
    acc = accuracy_against_finer_grid(sb)
    print(f"  against a 10x finer grid ({time.perf_counter() - t0:.1f} s for its search): {acc}")


def accuracy_against_finer_grid(sb: SliceBoundaries, *, factor: int = 10) -> dict:
    """Boundary positions along the slice's grid lines: traced and grid method vs a finer grid.

    The finer grid has ``factor`` times the resolution and contains every line of the slice's
    grid. Along each line, every change of label (periodic status and stability type) between
    neighbouring fine points is a reference crossing (to 1/(2·factor) of a cell). The grid
    method places it at the midpoint of the coarse cell pair around it (or misses it when the
    two coarse points have the same label); the traced boundary at the nearest traced point
    on that line. Errors in coarse cells.

    Returns
    -------
    dict
        ``crossings``, and for "grid" and "traced": ``median``, ``p95``, ``max`` error and
        ``missed`` (no estimate within one cell).
    """
    k_axis, p_axis = sb.k_axis, sb.phi0_axis
    fine_k = np.linspace(k_axis[0], k_axis[-1], factor * (len(k_axis) - 1) + 1)
    fine_p = np.linspace(p_axis[0], p_axis[-1], factor * (len(p_axis) - 1) + 1)
    fine = _grid_search(fine_k, fine_p, sb.energy_hat, None, gr=sb.gr, policy=sb.policy)
    lab_f = np.where(np.asarray(fine["status"]) == "ok", np.asarray(fine["stability"]), "none")
    lab_c = np.where(
        np.asarray(sb.grid["status"]) == "ok", np.asarray(sb.grid["stability"]), "none"
    )
    errors = {"grid": [], "traced": []}
    missed = {"grid": 0, "traced": 0}
    crossings = 0
    pts = sb.points
    for axis, (coarse_axis, fine_axis, line_col, pos_col, line_name) in enumerate(
        (
            (k_axis, fine_p, "k_hat", sb.angle_column, "k"),
            (p_axis, fine_k, sb.angle_column, "k_hat", "phi0"),
        )
    ):
        step = float(np.diff(p_axis if axis == 0 else k_axis).mean())
        other_axis = p_axis if axis == 0 else k_axis
        for i, value in enumerate(coarse_axis):
            f_line = lab_f[factor * i, :] if axis == 0 else lab_f[:, factor * i]
            c_line = lab_c[i, :] if axis == 0 else lab_c[:, i]
            traced = pts[(pts["line"] == line_name) & np.isclose(pts[line_col], value)][pos_col]
            traced = traced.to_numpy()
            for m in np.flatnonzero(f_line[:-1] != f_line[1:]):
                crossings += 1
                truth = 0.5 * (fine_axis[m] + fine_axis[m + 1])
                j = min(int(m // factor), len(other_axis) - 2)
                if c_line[j] != c_line[j + 1]:
                    est = 0.5 * (other_axis[j] + other_axis[j + 1])
                    errors["grid"].append(abs(est - truth) / step)
                else:
                    missed["grid"] += 1
                if len(traced):
                    err = float(np.min(np.abs(traced - truth))) / step
                    if err <= 1.0:
                        errors["traced"].append(err)
                    else:
                        missed["traced"] += 1
                else:
                    missed["traced"] += 1
    out = {"crossings": crossings, "factor": factor}
    for name, errs in errors.items():
        e = np.asarray(errs)
        out[name] = {
            "median": float(np.median(e)) if e.size else float("nan"),
            "p95": float(np.percentile(e, 95)) if e.size else float("nan"),
            "max": float(e.max()) if e.size else float("nan"),
            "missed": int(missed[name]),
        }
    return out


#: Events beyond which a fixed-point branch is no longer a grounded-running orbit (or no
#: longer exists: a fold), i.e. the edges of the periodic domain for that orbit.
DOMAIN_EDGES = (
    "fold",
    "flight_onset",
    "touchdown_apex",
    "psi_limit",
    "sequence_change",
    "branch_end",
)
#: Events where the orbit's stability type changes.
STABILITY_EDGES = ("neimark_sacker", "period_doubling", "spiral_node")


#: The paper's domain (k̂, φ0 in degrees, Ê) that a margin of safety looks for edges in.
MARGIN_RANGES = {"k_hat": (2.0, 10.0), "angle": (45.0, 80.0), "energy_hat": (1.5, 15.0)}
#: The continued parameter of each axis of :func:`margin_of_safety` (in its order) and its name there.
_MARGIN_AXES = (("k_hat", "k_hat"), ("angle", "phi0_deg"), ("energy_hat", "gr"))


@dataclass(frozen=True)
class MarginBranch:
    """One of the six continuations of a margin of safety: one parameter, one way.

    Attributes
    ----------
    k_hat, phi0_deg, gr : float
        The point (dimensionless stiffness, aperture angle in degrees, grounded-running speed).
    fixed_point : tuple of float
        Its fixed point (x̂_rel*, ŷ*, Ê*) of speed ``gr``.
    parameter : {"k_hat", "angle", "energy_hat"}
        The continued parameter (at fixed GR for k̂ and the angle).
    direction : {-1, 1}
    bounds : tuple of float
        The parameter's range (degrees for the angle).
    stability : bool
        Locate the first stability change too (else only the first domain edge).
    """

    k_hat: float
    phi0_deg: float
    gr: float
    fixed_point: tuple
    parameter: str
    direction: int
    bounds: tuple
    stability: bool = True


@dataclass(frozen=True)
class MarginEdge:
    """Where a margin's branch meets an edge: its kind, the parameter value and ŷ* there."""

    kind: str
    value: float
    y_hat: float


def margin_branches(
    k_hat, phi0_deg, gr, fixed_point, *, ranges=MARGIN_RANGES, stability=True
) -> list[MarginBranch]:
    """The six continuations of :func:`margin_of_safety` at one point, in its order (axis, then side)."""
    start = tuple(float(v) for v in fixed_point)
    point = (float(k_hat), float(phi0_deg), float(gr), start)
    return [
        MarginBranch(*point, parameter, direction, tuple(ranges[parameter]), bool(stability))
        for parameter, _ in _MARGIN_AXES
        for direction in (-1, 1)
    ]


def margin_branch_edges(branch: MarginBranch) -> tuple[MarginEdge | None, MarginEdge | None]:
    """Continue one :class:`MarginBranch`: its first domain edge and first stability change.

    Returns
    -------
    edge, stability : MarginEdge or None
        The first event of :data:`DOMAIN_EDGES` (or ``branch_end`` where the map stops being
        defined), and of :data:`STABILITY_EDGES` (None where the branch meets none, or
        ``branch.stability`` is False); in the order the branch meets them.
    """
    x_star, y_star, e_star = branch.fixed_point
    located = True if branch.stability else DOMAIN_EDGES
    continued = continue_branch(
        branch.k_hat, energy_hat=e_star, phi0_deg=branch.phi0_deg, parameter=branch.parameter,
        start=(x_star, y_star), bounds=branch.bounds, direction=branch.direction,
        gr=None if branch.parameter == "energy_hat" else branch.gr, locate=located,
    )  # fmt: skip
    edge = next((e for e in continued.events if e.kind in DOMAIN_EDGES), None)
    if edge is None and continued.end.startswith(("map_failure", "start")) and continued.points:
        last = continued.points[-1]
        edge = MarginEdge("branch_end", last.value, last.y_hat)
    stab = None
    if branch.stability:
        stab = next((e for e in continued.events if e.kind in STABILITY_EDGES), None)
    return tuple(None if e is None else MarginEdge(e.kind, e.value, e.y_hat) for e in (edge, stab))


def margin_of_safety(
    k_hat: float,
    phi0_deg: float,
    gr: float,
    *,
    k_range=(2.0, 10.0),
    phi0_range=(45.0, 80.0),
    energy_range=(1.5, 15.0),
    fixed_point=None,
    stability: bool = True,
) -> dict:
    """Distance of a (k̂, φ0, GR) point to the nearest boundary of the periodic domain, per axis.

    The fixed point with that speed -- the one the overlay reports, the highest symmetric root
    of the exhaustive fixed-GR search (:func:`pipeline.maps.slice.periodic_at_points`) -- is
    continued at fixed GR in k̂ and in φ0, and at its (k̂, φ0) in Ê, both ways, until the first
    domain edge (:data:`DOMAIN_EDGES`) and the first stability change (:data:`STABILITY_EDGES`)
    on each side. Along Ê the distance is reported in GR (the speed of the located fixed point),
    so that the three distances are in the bird's own coordinates (k̂, φ0 in degrees, GR), each
    with the other two held. A direction without an edge inside the ranges reports the distance
    to the range's end (k̂, φ0) or NaN (GR) with ``kind`` "range".

    Parameters
    ----------
    k_hat, phi0_deg, gr : float
        The point: dimensionless stiffness, aperture angle (degrees), grounded-running speed.
    k_range, phi0_range, energy_range : tuple of float
        The domain searched for edges (k̂, φ0 in degrees, Ê).
    fixed_point : tuple of float, optional
        The point's fixed point (x̂_rel*, ŷ*, Ê*) when already found by that search (as
        :func:`pipeline.workflow.overlay.overlay_points` has); else it is searched here.
    stability : bool
        Also locate the stability changes (``stability_minus`` / ``_plus``; NaN when False).

    Returns
    -------
    dict
        ``status`` ("ok", or why no fixed point: then no distances), ``energy_hat``, and for
        each of ``k_hat``, ``phi0_deg``, ``gr``: ``{"minus": d, "plus": d, "kind_minus": ...,
        "kind_plus": ..., "stability_minus": d, "stability_plus": d}``; ``nearest``: the axis,
        side, kind and the distance as a fraction of that axis's range (k̂ 2–10, φ0 45–80°,
        GR over the energy range at this point).
    """
    if fixed_point is None:
        found = periodic_at_points([float(k_hat)], [float(phi0_deg)], [float(gr)])
        if not bool(found["exists"][0]):
            return {"status": str(found["status"][0])}
        fixed_point = tuple(
            float(found[name][0]) for name in ("x_rel_hat", "y_hat", "orbit_energy_hat")
        )
    ranges = {"k_hat": k_range, "angle": phi0_range, "energy_hat": energy_range}
    branches = margin_branches(k_hat, phi0_deg, gr, fixed_point, ranges=ranges, stability=stability)
    return margin_from_edges(branches, [margin_branch_edges(b) for b in branches])


def margin_from_edges(branches: list[MarginBranch], edges: list) -> dict:
    """:func:`margin_of_safety`'s result from its six branches and their :func:`margin_branch_edges`."""
    first = branches[0]
    k_hat, gr = first.k_hat, first.gr
    _, y_star, e_star = first.fixed_point
    base = {"k_hat": k_hat, "angle": first.phi0_deg, "energy_hat": e_star}
    ranges = {b.parameter: b.bounds for b in branches}
    energy_range = ranges["energy_hat"]
    out = {"status": "ok", "energy_hat": e_star, "y_hat": y_star}
    names = dict(_MARGIN_AXES)
    spans = {name: ranges[name][1] - ranges[name][0] for name in ("k_hat", "angle")}
    nearest = None
    entries = {}
    for branch, (edge, stab) in zip(branches, edges):
        parameter, direction = branch.parameter, branch.direction
        side = "minus" if direction < 0 else "plus"
        entry = entries.setdefault(parameter, {})

        def distance(event, parameter=parameter, direction=direction):
            if event is None:
                end = ranges[parameter][0 if direction < 0 else 1]
                value, y = end, math.nan
            else:
                value, y = event.value, event.y_hat
            if parameter != "energy_hat":
                return abs(value - base[parameter])
            if not math.isfinite(y):
                return math.nan
            return abs(float(ltp_speed(0.0, y, value, k_hat)) - float(gr))

        entry[side] = distance(edge)
        entry[f"kind_{side}"] = edge.kind if edge is not None else "range"
        entry[f"stability_{side}"] = distance(stab) if stab is not None else math.nan
        span = spans.get(parameter)
        if span is None:
            lo = ltp_speed(0.0, y_star, energy_range[0], k_hat)
            hi = ltp_speed(0.0, y_star, energy_range[1], k_hat)
            span = abs(float(hi) - float(np.nan_to_num(lo))) or 1.0
        frac = entry[side] / span
        if edge is not None and math.isfinite(frac) and (nearest is None or frac < nearest[3]):
            nearest = (names[parameter], side, edge.kind, frac)
    for parameter, name in _MARGIN_AXES:
        out[name] = entries[parameter]
    out["nearest"] = (
        dict(zip(("axis", "side", "kind", "fraction_of_range"), nearest)) if nearest else None
    )
    return out


#: Columns of :func:`margins_table` (distances in k̂, degrees and GR; NaN where no domain edge
#: lies inside the paper's domain in that direction, or the point has no fixed point).
MARGIN_COLUMNS = (
    "margin_k_hat_minus",
    "margin_k_hat_plus",
    "margin_phi0_deg_minus",
    "margin_phi0_deg_plus",
    "margin_gr_minus",
    "margin_gr_plus",
    "margin_nearest_fraction",
    "margin_nearest_edge",
)


def margins_table(k_hat, phi0_deg, gr, *, fixed_points=None, run_branches=None) -> pd.DataFrame:
    """:func:`margin_of_safety` at each (k̂, φ0, GR) point, as the columns :data:`MARGIN_COLUMNS`.

    ``margin_nearest_edge`` names the nearest edge as "<axis><side> <kind>", e.g.
    "k_hat+ flight_onset" (the onset of flight at a stiffer leg); ``margin_nearest_fraction`` is
    its distance as a fraction of that axis's range. Points without a fixed point get NaN / "".

    Parameters
    ----------
    k_hat, phi0_deg, gr : array_like, shape (n,)
        The points (dimensionless stiffness, aperture angle in degrees, grounded-running speed).
    fixed_points : array_like, shape (n, 3), optional
        Each point's fixed point (x̂_rel*, ŷ*, Ê*) from the overlay's search, NaN where it
        has none (then no margins there); by default each point is searched here.
    run_branches : callable, optional
        ``run_branches(branches) -> edges``: :func:`margin_branch_edges` of each
        :class:`MarginBranch`, in order (default: one after the other here); for example
        shared between processes. The branches are independent.
    """
    per_point = margins_table_branches(k_hat, phi0_deg, gr, fixed_points=fixed_points)
    branches = [b for point in per_point for b in point]
    if run_branches is None:
        edges = [margin_branch_edges(b) for b in branches]
    else:
        edges = list(run_branches(branches))
    return margins_table_from_edges(per_point, edges)


def margins_table_branches(k_hat, phi0_deg, gr, *, fixed_points=None) -> list[list[MarginBranch]]:
    """The continuations :func:`margins_table` runs: six per point with a fixed point, none otherwise.

    Only the domain edges are located on them (the table has no stability distances).
    """
    k_all, p_all, g_all = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (k_hat, phi0_deg, gr))
    per_point = []
    for i, (k, p, g) in enumerate(zip(k_all, p_all, g_all)):
        given = None if fixed_points is None else np.asarray(fixed_points[i], dtype=float)
        start = _margin_start(k, p, g, given)
        per_point.append([] if start is None else margin_branches(k, p, g, start, stability=False))
    return per_point


def margins_table_from_edges(per_point: list[list[MarginBranch]], edges: list) -> pd.DataFrame:
    """:func:`margins_table` from its :func:`margins_table_branches` and their edges (flat, in order)."""
    rows = []
    edges = list(edges)
    for point in per_point:
        row = dict.fromkeys(MARGIN_COLUMNS[:-1], math.nan)
        row["margin_nearest_edge"] = ""
        if point:
            m = margin_from_edges(point, edges[: len(point)])
            edges = edges[len(point) :]
            for axis in ("k_hat", "phi0_deg", "gr"):
                for side in ("minus", "plus"):
                    edge = m[axis][f"kind_{side}"] != "range"
                    row[f"margin_{axis}_{side}"] = m[axis][side] if edge else math.nan
            if m["nearest"]:
                n = m["nearest"]
                row["margin_nearest_fraction"] = n["fraction_of_range"]
                sign = "+" if n["side"] == "plus" else "-"
                row["margin_nearest_edge"] = f"{n['axis']}{sign} {n['kind']}"
        rows.append(row)
    return pd.DataFrame(rows, columns=list(MARGIN_COLUMNS))


def _margin_start(k_hat, phi0_deg, gr, fixed_point):
    """The fixed point a margin starts from: the one given, or searched (None without one)."""
    if not (np.isfinite(k_hat) and np.isfinite(phi0_deg) and np.isfinite(gr) and gr > 0 and k_hat > 1):  # fmt: skip
        return None
    if fixed_point is not None:
        return tuple(float(v) for v in fixed_point) if np.all(np.isfinite(fixed_point)) else None
    found = periodic_at_points([float(k_hat)], [float(phi0_deg)], [float(gr)])
    if not bool(found["exists"][0]):
        return None
    return tuple(float(found[name][0]) for name in ("x_rel_hat", "y_hat", "orbit_energy_hat"))

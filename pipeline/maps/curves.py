"""Boundary curves of a (k̂, angle) slice by two-parameter continuation of the located events.

:func:`pipeline.maps.boundary.trace_slice` locates the events along the grid lines (one-parameter
continuation). Here each located event seeds :func:`pipeline.bslip.event_curves.trace_event_curve`,
which follows the event's defining condition through the plane: the curve between the grid
lines is solved, not interpolated. Seeds already on a traced curve of their kind (within 0.3 of
a grid cell and 0.01 in ŷ*) are skipped, so each curve is traced once from its first seed in
(k̂, angle) order; the kinds are independent tasks (``workers`` > 1: a process pool, the same
result in the same order).

Checks (:func:`curve_checks`, docs/bifurcations.md):

- every traced point lies within one grid cell (max-norm, in cells) of a grid cell whose
  label (no fixed point, or the highest fixed point's stability type) differs from a
  neighbour's -- a boundary the grid samples -- unless the curve belongs to a lower fixed
  point, whose events the grid's label cannot show (counted apart);
- every point satisfies its defining condition (:attr:`EventCurve.residual`);
- where a curve crosses a grid line, the crossing solved on that line
  (:func:`pipeline.bslip.event_curves.curve_crossings`) is compared with the one-parameter
  continuation's located event of the same kind on that line.

Table (``boundary_curves.csv``, ``data_schemas/boundary_curves.schema.json``): one row per
curve point.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.bslip.event_curves import CONTINUABLE, EventCurve, curve_crossings, trace_event_curve
from pipeline.errors import DataError
from pipeline.fileio import atomic_path, open_raw
from pipeline.maps.boundary import grid_changes
from pipeline.maps.periodic import search_points
from pipeline.schemas import load_schema, read_csv_table, schema_problems

#: Columns of the curves table, in order (the angle column is ``phi0_deg`` or ``alpha0_deg``).
TABLE_COLUMNS = (
    "policy",
    "slice_energy_hat",
    "slice_gr",
    "curve",
    "kind",
    "point",
    "k_hat",
    "angle_deg",
    "energy_hat",
    "gr",
    "x_rel_hat",
    "y_hat",
    "residual",
    "eigenvalue_residual",
    "fixed_point_residual",
    "turning",
    "status_first",
    "status_last",
)
SCHEMA = "boundary_curves.schema.json"


def _angle_column(policy):
    return "phi0_deg" if policy == "aperture" else "alpha0_deg"


def _covered(curves, k, angle, y, dk, da):
    for c in curves:
        if len(c) == 0:
            continue
        pk = (c.k_hat - k) / dk
        pa = (c.angle_deg - angle) / da
        # distance to the polyline's segments, in cells
        ax, ay, bx, by = pk[:-1], pa[:-1], pk[1:], pa[1:]
        if len(pk) == 1:
            d = np.hypot(pk, pa)
            seg_y = c.y_hat
        else:
            vx, vy = bx - ax, by - ay
            length2 = np.maximum(vx * vx + vy * vy, 1e-300)
            f = np.clip(-(ax * vx + ay * vy) / length2, 0.0, 1.0)
            d = np.hypot(ax + f * vx, ay + f * vy)
            seg_y = c.y_hat[:-1] + f * (c.y_hat[1:] - c.y_hat[:-1])
        m = int(np.argmin(d))
        if d[m] < 0.3 and abs(seg_y[m] - y) < 1e-2:
            return True
    return False


def _trace_kind(task):
    kind, seeds, slice_info = task
    energy, gr, policy, k_bounds, a_bounds, dk, da, ds_max = slice_info
    curves: list[EventCurve] = []
    failed = []
    for k, angle, y, x, e_seed in seeds:
        if _covered(curves, k, angle, y, dk, da):
            continue
        c = trace_event_curve(
            kind, k_hat=k, angle_deg=angle, y_hat=y, x_rel_hat=x,
            energy_hat=energy if gr is None else e_seed, gr=gr, policy=policy,
            k_bounds=k_bounds, angle_bounds=a_bounds, ds_max=ds_max,
        )  # fmt: skip
        if len(c) >= 2:
            curves.append(c)
        else:
            failed.append((k, angle, y, c.ends[0][1]))
    return curves, failed


def trace_curves(sb, *, kinds=None, ds_max: float = 0.01, workers: int = 1) -> dict:
    """Trace every located event of a slice as a curve in the (k̂, angle) plane.

    Parameters
    ----------
    sb : pipeline.maps.boundary.SliceBoundaries
        The slice's one-parameter results (:func:`pipeline.maps.boundary.trace_slice`): its
        located events are the seeds.
    kinds : sequence of str, optional
        The events to trace (default every continuable kind, :data:`CONTINUABLE`;
        ``sequence_change`` and ``branch_end`` have no defining condition and are not traced).
    ds_max : float
        Largest continuation step (arclength in (x̂_rel, ŷ, [Ê,] k̂, angle in rad)).
    workers : int
        Processes (one task per kind).

    Returns
    -------
    dict
        ``curves``: list of :class:`pipeline.bslip.event_curves.EventCurve` (≥ 2 points each),
        ``failed_seeds``: (kind, k̂, angle, ŷ, why) of seeds that did not start a curve.
    """
    kinds = tuple(CONTINUABLE if kinds is None else kinds)
    angle_col = sb.angle_column
    dk = float(np.diff(sb.k_axis).mean())
    da = float(np.diff(sb.phi0_axis).mean())
    info = (
        sb.energy_hat, sb.gr, sb.policy, (float(sb.k_axis[0]), float(sb.k_axis[-1])),
        (float(sb.phi0_axis[0]), float(sb.phi0_axis[-1])), dk, da, ds_max,
    )  # fmt: skip
    tasks = []
    for kind in kinds:
        sel = sb.points[sb.points["kind"] == kind].sort_values(["k_hat", angle_col], kind="stable")
        # a one-parameter branch may end just past the rectangle: not a seed inside it
        inside = sel["k_hat"].between(*info[3]) & sel[angle_col].between(*info[4])
        sel = sel[inside]
        columns = ["k_hat", angle_col, "y_hat", "x_rel_hat", "energy_hat"]
        seeds = [tuple(map(float, row)) for row in sel[columns].to_numpy()]
        if seeds:
            tasks.append((kind, seeds, info))
    if workers > 1 and len(tasks) > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=workers) as pool:
            results = list(pool.map(_trace_kind, tasks))
    else:
        results = [_trace_kind(task) for task in tasks]
    curves, failed = [], []
    for (kind, _, _), (cs, fs) in zip(tasks, results):
        curves += cs
        failed += [(kind, *f) for f in fs]
    return {"curves": curves, "failed_seeds": failed}


def curves_table(curves, *, policy="aperture", energy_hat=math.nan, gr=None) -> pd.DataFrame:
    """The traced curves as one table, a row per point (columns :data:`TABLE_COLUMNS`).

    ``angle_deg`` is renamed ``phi0_deg`` (fixed aperture) or ``alpha0_deg`` (fixed attack);
    ``turning`` names the parameter ("k_hat" or "angle") at a turning point of the curve, else
    empty; ``status_first`` / ``status_last`` how the curve's two ends were reached.
    """
    frames = []
    for number, c in enumerate(curves):
        turning = np.full(len(c), "", dtype=object)
        for index, name in c.turning_points:
            turning[index] = name if not turning[index] else f"{turning[index]}+{name}"
        frames.append(
            pd.DataFrame(
                {
                    "policy": policy,
                    "slice_energy_hat": float(energy_hat) if gr is None else math.nan,
                    "slice_gr": math.nan if gr is None else float(gr),
                    "curve": number,
                    "kind": c.kind,
                    "point": np.arange(len(c)),
                    "k_hat": c.k_hat,
                    "angle_deg": c.angle_deg,
                    "energy_hat": c.energy_hat,
                    "gr": c.speed,
                    "x_rel_hat": c.x_rel_hat,
                    "y_hat": c.y_hat,
                    "residual": c.residual,
                    "eigenvalue_residual": c.eigenvalue_residual,
                    "fixed_point_residual": c.fixed_point_residual,
                    "turning": turning,
                    "status_first": c.ends[0][0],
                    "status_last": c.ends[1][0],
                }
            )
        )
    table = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=TABLE_COLUMNS)
    return table[list(TABLE_COLUMNS)].rename(columns={"angle_deg": _angle_column(policy)})


def write_curves(table: pd.DataFrame, path: str | Path) -> Path:
    """Write a curves table as CSV (atomically)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        table.to_csv(tmp, index=False)
    return path


def read_curves(path: str | Path) -> pd.DataFrame:
    """Read a curves table written by ``groundrun boundary``, checked against its schema.

    The table is read back as groundrun reads its own tables (:func:`pipeline.schemas.read_csv_table`):
    a file cut short (a last row without its line end, or with too few fields), a field not of its
    column's type or a NaN written as text is refused, never read as a shorter curve or a
    truncated number.

    Raises
    ------
    DataError
        Naming the file and the line and column of the first problem (a missing or unknown
        column, a row cut short, a field of the wrong type).
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(path, "not found (write it with `groundrun boundary ... --out DIR`)")
    header = _header(path)
    schema = load_schema(SCHEMA)
    unknown = [c for c in header if c not in schema["properties"]]
    missing = [c for c in schema["required"] if c not in header]
    if "phi0_deg" not in header and "alpha0_deg" not in header:
        missing.append("phi0_deg or alpha0_deg")
    if unknown or missing:
        what = f"unknown column(s) {unknown}" if unknown else f"missing column(s) {missing}"
        raise DataError(path, f"{what}; not a boundary-curves table", where="line 1")
    table = read_csv_table(path, SCHEMA)
    for number, row in enumerate(table.to_dict(orient="records"), start=2):
        record = {
            k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()
        }
        problems = schema_problems(record, SCHEMA)
        if problems:
            key, message = problems[0]
            raise DataError(path, message, where=f"line {number}, column {key!r}")
    _check_point_sequence(path, table)
    for column in ("turning", "status_first", "status_last"):
        table[column] = table[column].fillna("").astype(str)
    return table


def _check_point_sequence(path: Path, table: pd.DataFrame) -> None:
    # Each curve's points are written in order, numbered from 0 (curves_table): a row deleted,
    # repeated or moved shows as a point out of sequence. Tables of several slices written
    # one after another (concatenated) are numbered per slice.
    keys = ["policy", "slice_energy_hat", "slice_gr", "curve"]
    expected = table.groupby(keys, dropna=False, sort=False).cumcount().to_numpy()
    wrong = np.flatnonzero(table["point"].to_numpy() != expected)
    if len(wrong):
        row = int(wrong[0])
        raise DataError(
            path,
            f"point {table['point'].iloc[row]} of curve {table['curve'].iloc[row]} where point "
            f"{expected[row]} was expected (a row is missing, repeated or out of order)",
            where=f"line {row + 2}, column 'point'",
        )


def _header(path: Path) -> list[str]:
    # the first line's column names, for a message that says what the file is not
    try:
        with open_raw(path, "r", encoding="utf-8", newline="") as handle:
            return next(csv.reader(handle), [])
    except UnicodeDecodeError:
        raise DataError(
            path, "not UTF-8 text; not a boundary-curves table", where="line 1"
        ) from None
    except csv.Error as exc:
        raise DataError(path, f"not a CSV table ({exc})", where="line 1") from None


def curve_checks(sb, curves) -> dict:
    """The traced curves against the slice's grid and its one-parameter results.

    Returns
    -------
    dict
        ``points``; ``points_near_grid_boundary`` (within one cell of a grid cell whose label
        changes), ``points_lower_fixed_point`` (on a curve of a fixed point below the grid's
        highest one: not visible in its labels) and ``points_near_grid_boundary_highest`` /
        ``points_highest`` (the same count for the highest fixed point's curves);
        ``max_residual`` per kind; ``crossings`` of grid lines, ``crossings_matched`` (a
        one-parameter event of the same kind on that line within 0.05 cell and 1e-4 in ŷ*),
        ``crossing_error_cells`` (median and max distance to it along the line) and
        ``crossings_unsolved`` (the exact solve on the line failed).
    """
    changed = grid_changes(sb.grid)
    cells = np.argwhere(changed)
    dk = float(np.diff(sb.k_axis).mean())
    da = float(np.diff(sb.phi0_axis).mean())
    k_axis, a_axis = sb.k_axis, sb.phi0_axis
    out = {"points": 0, "points_near_grid_boundary": 0, "points_highest": 0}
    out["points_near_grid_boundary_highest"] = 0
    out["points_lower_fixed_point"] = 0
    residuals: dict[str, float] = {}
    ck = k_axis[cells[:, 0]] if len(cells) else np.zeros(0)
    ca = a_axis[cells[:, 1]] if len(cells) else np.zeros(0)
    highest = _highest_fixed_points(sb, curves)
    for c, top in zip(curves, highest):
        residuals[c.kind] = max(residuals.get(c.kind, 0.0), float(np.max(c.residual)))
        for k, a, y, y_top in zip(c.k_hat, c.angle_deg, c.y_hat, top):
            near = bool(np.any(np.maximum(np.abs(ck - k) / dk, np.abs(ca - a) / da) <= 1.0 + 1e-9))
            out["points"] += 1
            out["points_near_grid_boundary"] += near
            # the grid's label is the highest fixed point's: a lower one's events are invisible
            if np.isfinite(y_top) and y < y_top - 1e-6:
                out["points_lower_fixed_point"] += 1
            else:
                out["points_highest"] += 1
                out["points_near_grid_boundary_highest"] += near
    out["max_residual"] = residuals
    # crossings of the grid lines against the one-parameter events
    angle_col = sb.angle_column
    errors, matched, total, unsolved = [], 0, 0, 0
    pts = sb.points
    for c in curves:
        for parameter, lines, line_name, pos, col, step in (
            ("k_hat", k_axis, "k", "angle_deg", angle_col, da),
            ("angle", a_axis, "phi0", "k_hat", "k_hat", dk),
        ):
            line_col = "k_hat" if parameter == "k_hat" else angle_col
            for x in curve_crossings(c, parameter=parameter, values=lines):
                total += 1
                if x["status"] != "ok":
                    unsolved += 1
                    continue
                same = pts[(pts["kind"] == c.kind) & (pts["line"] == line_name)]
                same = same[np.isclose(same[line_col], x["line"])]
                if same.empty:
                    continue
                d = np.abs(same[col].to_numpy() - x[pos]) / step
                m = int(np.argmin(d))
                if d[m] <= 0.05 and abs(same["y_hat"].to_numpy()[m] - x["y_hat"]) < 1e-4:
                    matched += 1
                    errors.append(float(d[m]))
    out["crossings"] = total
    out["crossings_matched"] = matched
    out["crossings_unsolved"] = unsolved
    e = np.asarray(errors)
    out["crossing_error_cells"] = {
        "median": float(np.median(e)) if e.size else math.nan,
        "max": float(e.max()) if e.size else math.nan,
    }
    return out


def _highest_fixed_points(sb, curves):
    """The highest symmetric fixed point's ŷ* at every curve point (the grid's search, NaN: none)."""
    if not curves:
        return []
    k = np.concatenate([c.k_hat for c in curves])
    a = np.radians(np.concatenate([c.angle_deg for c in curves]))
    third = np.concatenate([c.energy_hat for c in curves]) if sb.gr is None else np.full(k.size, sb.gr)  # fmt: skip
    found = search_points(
        np.column_stack([k, a, third]), policy=sb.policy, options={"maps": {"search": "exhaustive"}},
        energy_mode=0 if sb.gr is None else 1,
    )  # fmt: skip
    y = np.where(np.asarray(found["status"]) == "ok", np.asarray(found["y_hat"], dtype=float), np.nan)  # fmt: skip
    return np.split(y, np.cumsum([len(c) for c in curves])[:-1])

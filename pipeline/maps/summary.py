"""The summary numbers of a periodic-solution map (Andrada et al. 2013, sec. 3.2 and Fig. 4).

:func:`summarize` reduces a map dataset (as written by ``groundrun map`` with the
``periodic`` evaluator and read by :func:`pipeline.scan.load_scan`) to the
figures the paper quotes: the periodic share of the domain, the minimum energy,
the range of ψ and GR, the share of ψ below 1.6, the stability shares and the
mean ± s.d. of |λ| = max|λ_i| per stability type; plus what each search found
(the paper's seeding, and what the exhaustive search adds), the flags, and the
periodic volume in the units of the axes (k̂ · degree · Ê), whose ratio between
the fixed-aperture and the fixed-attack maps the paper reports as about 6.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

STABILITY_TYPES = ("stable_node", "stable_spiral", "saddle", "unstable_spiral", "unstable_node")


def _flat(ds: Any, name: str) -> np.ndarray:
    return np.asarray(ds[name].values if hasattr(ds[name], "values") else ds[name]).ravel()


def _finite_or_none(value: float) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


def _angle_name(ds: Any) -> str:
    for name in ("phi0_deg", "alpha0_deg"):
        if name in ds.coords:
            return name
    raise KeyError("dataset has neither a phi0_deg nor an alpha0_deg coordinate")


def stability_statistics(stability: np.ndarray, abs_lambda: np.ndarray) -> dict[str, Any]:
    """Shares, counts and mean ± s.d. of |λ| per stability type.

    Parameters
    ----------
    stability : ndarray of str, shape (n,)
        Stability type of each periodic point (``""`` entries are ignored).
    abs_lambda : ndarray, shape (n,)
        max|λ_i| of each point.

    Returns
    -------
    dict
        ``n``, ``stability_counts``, ``stability_shares`` (fractions of the classified
        points, every type present as a key), ``abs_lambda_mean`` and ``abs_lambda_sd``
        (sample standard deviation, ddof = 1; None for fewer than 2 points) per type.

    Examples
    --------
    >>> out = stability_statistics(np.array(["saddle", "saddle", "unstable_spiral"]), np.array([1.0, 3.0, 2.0]))
    >>> out["stability_shares"]["saddle"], out["abs_lambda_mean"]["saddle"], out["abs_lambda_sd"]["saddle"]
    (0.6666666666666666, 2.0, 1.4142135623730951)
    """
    stability = np.asarray(stability).astype(str)
    abs_lambda = np.asarray(abs_lambda, dtype=float)
    keep = stability != ""
    stability, abs_lambda = stability[keep], abs_lambda[keep]
    n = int(stability.size)
    counts, shares, means, sds = {}, {}, {}, {}
    for kind in STABILITY_TYPES:
        values = abs_lambda[stability == kind]
        counts[kind] = int(values.size)
        shares[kind] = counts[kind] / n if n else None
        means[kind] = float(np.mean(values)) if values.size else None
        sds[kind] = float(np.std(values, ddof=1)) if values.size > 1 else None
    return {
        "n": n,
        "stability_counts": counts,
        "stability_shares": shares,
        "abs_lambda_mean": means,
        "abs_lambda_sd": sds,
    }


def periodic_volume(ds: Any) -> dict[str, float]:
    """Volume of the periodic domain in the units of the axes (k̂ · degree · Ê).

    The grid box (k̂ range × angle range in degrees × Ê range) times the periodic share
    of the grid points.

    Returns
    -------
    dict
        ``box_volume``, ``periodic_volume`` and ``angle_axis``.
    """
    angle = _angle_name(ds)
    box = 1.0
    for name in ("k_hat", angle, "energy_hat"):
        values = np.asarray(ds.coords[name].values, dtype=float)
        box *= float(values.max() - values.min())
    exists = _flat(ds, "exists").astype(bool)
    return {
        "angle_axis": angle,
        "box_volume": box,
        "periodic_volume": box * float(exists.mean()) if exists.size else math.nan,
    }


def _searched(ds: Any, search: str) -> bool:
    """Whether ``search`` ("paper" or "exhaustive") ran on the map (its status is not all not_searched).

    A map without the status variable (a hand-built one) counts as searched both ways.
    """
    name = f"{search}_status"
    if name not in ds:
        return True
    return bool(np.any(_flat(ds, name).astype(str) != "not_searched"))


def _search_counts(ds: Any) -> dict[str, int | None]:
    """What each search found; None for the counts that need a search the map did not run."""
    paper = _flat(ds, "found_by_paper").astype(bool)
    exhaustive = _flat(ds, "found_by_exhaustive").astype(bool)
    ran_paper, ran_exhaustive = _searched(ds, "paper"), _searched(ds, "exhaustive")
    both = ran_paper and ran_exhaustive
    return {
        "n_periodic_paper_seeding": int(paper.sum()) if ran_paper else None,
        "n_periodic_exhaustive": int(exhaustive.sum()) if ran_exhaustive else None,
        "n_added_by_exhaustive": int((exhaustive & ~paper).sum()) if both else None,
        "n_paper_only": int((paper & ~exhaustive).sum()) if both else None,
    }


def _threshold_key(threshold: float) -> str:
    return "psi_share_below_" + f"{threshold:g}".replace(".", "_")


def summarize(
    ds: Any, *, psi_share_threshold: float = 1.6, attack_ds: Any = None
) -> dict[str, Any]:
    """Summary numbers of one map (and, with ``attack_ds``, the fixed-attack volume ratio).

    Parameters
    ----------
    ds : xarray.Dataset or mapping
        A map of the ``periodic`` evaluator over (k_hat, phi0_deg | alpha0_deg, energy_hat):
        needs ``exists``, ``found_by_paper``, ``found_by_exhaustive``, ``psi``, ``gr``,
        ``stability``, ``abs_lambda``, ``td_angle_deg``, the flags and, for the attack
        stability on the fixed-aperture orbits, ``attack_stability``, ``attack_abs_lambda``.
    psi_share_threshold : float
        ψ threshold of the share reported (paper: 97 % of the solutions below 1.6).
    attack_ds : xarray.Dataset, optional
        The fixed-angle-of-attack map; adds its periodic volume and
        ``fixed_attack_volume_ratio`` = aperture volume / attack volume (axis units).

    Returns
    -------
    dict
        JSON-ready; keys include ``n_points``, ``n_periodic``, ``n_periodic_paper_seeding``,
        ``n_periodic_exhaustive``, ``n_added_by_exhaustive``, ``n_paper_only``,
        ``fraction_periodic``, ``psi_min``, ``psi_max``, ``psi_share_below_1_6`` (for the
        default threshold), ``gr_min``, ``gr_max``, ``energy_min_periodic``,
        ``stability_shares``, ``abs_lambda_mean``, ``abs_lambda_sd``, ``td_angle_min_deg``,
        ``td_angle_max_deg``, ``n_multiple_fixed_points``, ``n_newton_asymmetric``,
        ``n_newton_extra``, ``attack_on_orbits`` and the volumes.
    """
    exists = _flat(ds, "exists").astype(bool)
    n_points = int(exists.size)
    n_periodic = int(exists.sum())
    psi = _flat(ds, "psi")[exists]
    gr = _flat(ds, "gr")[exists]
    td = _flat(ds, "td_angle_deg")[exists]
    energy = np.broadcast_to(
        np.asarray(ds.coords["energy_hat"].values, dtype=float), np.shape(ds["exists"])
    ).ravel()[exists]

    def extreme(values, fn):
        values = values[np.isfinite(values)]
        return _finite_or_none(fn(values)) if values.size else None

    out: dict[str, Any] = {
        "n_points": n_points,
        "n_periodic": n_periodic,
        **_search_counts(ds),
        "fraction_periodic": n_periodic / n_points if n_points else None,
        "psi_min": extreme(psi, np.min),
        "psi_max": extreme(psi, np.max),
        "psi_share_threshold": float(psi_share_threshold),
        _threshold_key(psi_share_threshold): (
            float(np.mean(psi < psi_share_threshold)) if n_periodic else None
        ),
        "gr_min": extreme(gr, np.min),
        "gr_max": extreme(gr, np.max),
        "energy_min_periodic": extreme(energy, np.min),
        "td_angle_min_deg": extreme(td, np.min),
        "td_angle_max_deg": extreme(td, np.max),
        "n_multiple_fixed_points": int(_flat(ds, "multiple_fixed_points").astype(bool).sum()),
        "n_newton_asymmetric": (
            int(_flat(ds, "newton_asymmetric").astype(bool).sum())
            if _searched(ds, "paper")
            else None
        ),
        "n_newton_extra": (
            int(_flat(ds, "newton_extra").astype(bool).sum())
            if _searched(ds, "paper") and _searched(ds, "exhaustive")
            else None
        ),
    }
    stats = stability_statistics(_flat(ds, "stability")[exists], _flat(ds, "abs_lambda")[exists])
    out.update({key: stats[key] for key in ("stability_counts", "stability_shares", "abs_lambda_mean", "abs_lambda_sd")})  # fmt: skip
    if "attack_stability" in ds:
        att = stability_statistics(
            _flat(ds, "attack_stability")[exists], _flat(ds, "attack_abs_lambda")[exists]
        )
        if att["n"]:
            out["attack_on_orbits"] = att
    volume = periodic_volume(ds)
    out["angle_axis"] = volume["angle_axis"]
    out["box_volume_axis_units"] = volume["box_volume"]
    out["periodic_volume_axis_units"] = volume["periodic_volume"]
    if attack_ds is not None:
        att_volume = periodic_volume(attack_ds)
        att_exists = _flat(attack_ds, "exists").astype(bool)
        out["attack_map"] = {
            "n_points": int(att_exists.size),
            "n_periodic": int(att_exists.sum()),
            **{
                key: value
                for key, value in _search_counts(attack_ds).items()
                if key != "n_periodic_exhaustive"
            },
            "n_multiple_fixed_points": int(
                _flat(attack_ds, "multiple_fixed_points").astype(bool).sum()
            ),
            "n_newton_asymmetric": (
                int(_flat(attack_ds, "newton_asymmetric").astype(bool).sum())
                if _searched(attack_ds, "paper")
                else None
            ),
            "fraction_periodic": float(att_exists.mean()) if att_exists.size else None,
            "psi_min": _finite_or_none(np.nanmin(_flat(attack_ds, "psi")[att_exists]))
            if att_exists.any()
            else None,
            "psi_max": _finite_or_none(np.nanmax(_flat(attack_ds, "psi")[att_exists]))
            if att_exists.any()
            else None,
            "box_volume_axis_units": att_volume["box_volume"],
            "periodic_volume_axis_units": att_volume["periodic_volume"],
            **{
                key: value
                for key, value in stability_statistics(
                    _flat(attack_ds, "stability")[att_exists],
                    _flat(attack_ds, "abs_lambda")[att_exists],
                ).items()
                if key != "n"
            },
        }
        v_att = att_volume["periodic_volume"]
        out["fixed_attack_volume_ratio"] = (
            volume["periodic_volume"] / v_att if v_att and v_att > 0 else None
        )
    return out


def format_summary(summary: Mapping[str, Any]) -> str:
    """A readable multi-line text of :func:`summarize`'s result (what ``groundrun map`` prints)."""

    def fmt(value):
        if value is None:
            return "-"
        if isinstance(value, float):
            return f"{value:.4g}"
        return str(value)

    lines = []
    for key, value in summary.items():
        if isinstance(value, Mapping):
            lines.append(f"{key}:")
            for sub, subvalue in value.items():
                if isinstance(subvalue, Mapping):
                    inner = ", ".join(f"{a}={fmt(b)}" for a, b in subvalue.items())
                    lines.append(f"  {sub}: {inner}")
                else:
                    lines.append(f"  {sub}: {fmt(subvalue)}")
        else:
            lines.append(f"{key}: {fmt(value)}")
    return "\n".join(lines)

"""A (k̂, φ0) slice of the periodic-solution map at a fixed grounded-running speed GR.

The paper shows its map in the (k̂, φ0, GR) view (Fig. 4A–C) and places the
birds' (k̂, φ0, GR) on it (Fig. 4B). Instead of interpolating an energy map, a
slice at fixed GR is computed exactly: at the LTP (x̂_rel = 0, ŷ) with speed GR
the energy is Ê(ŷ) = ŷ + GR²/2 + (k̂ − ŷ)²/2 (sec. 2.3.2), so the symmetric
fixed points of speed GR are the roots in ŷ of the symmetric residual at the
energy Ê(ŷ) -- the same exhaustive search as the energy maps
(:mod:`pipeline.bslip.symmetric_search`, ``energy_mode = 1``), over ψ = k̂ − ŷ > 1, ŷ > 0
and the touch-down-reachable heights. The paper's Newton seeding needs a fixed
energy and is not run here.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pipeline.maps.periodic import VARIABLES, search_points
from pipeline.validation import check_option, check_range


def periodic_at_gr(k_hat: Any, phi0_deg: Any, gr: float, *, policy: str = "aperture", options: dict | None = None) -> Any:  # fmt: skip
    """Periodic solutions over a (k̂, φ0 | α0) grid at one speed GR.

    Parameters
    ----------
    k_hat : array_like, shape (n_k,)
        Dimensionless stiffness values (= leg rest length l̂0).
    phi0_deg : array_like, shape (n_angle,)
        Aperture angles φ0 (fixed aperture) or angles of attack α0 (``policy="attack"``), degrees.
    gr : float
        Grounded-running speed GR = x̂' at the LTP (dimensionless, > 0).
    policy : {"aperture", "attack"}
    options : dict, optional
        Evaluator options as :func:`pipeline.maps.periodic.options_from_settings`
        (the ``search`` key is ignored: the exhaustive search is used).

    Returns
    -------
    xarray.Dataset
        Over (``k_hat``, ``phi0_deg`` | ``alpha0_deg``): the variables of
        :data:`pipeline.maps.periodic.VARIABLES`; ``orbit_energy_hat`` is the energy of the
        orbit found, ``gr`` equals the requested speed where ``exists``. Attribute ``gr``.

    Examples
    --------
    >>> ds = periodic_at_gr([5.3], [65.0], 3.2128040426)
    >>> bool(ds["exists"][0, 0]), round(float(ds["orbit_energy_hat"][0, 0]), 6)
    (True, 10.0)
    """
    import xarray as xr

    check_option(policy, ("aperture", "attack"), name="policy")
    gr = check_range(gr, name="gr", low=0.0, low_inclusive=False)
    k_axis = np.atleast_1d(np.asarray(k_hat, dtype=float))
    angle_axis = np.atleast_1d(np.asarray(phi0_deg, dtype=float))
    for name, axis in (("k_hat", k_axis), ("phi0_deg", angle_axis)):
        if axis.ndim != 1 or axis.size == 0 or not np.all(np.isfinite(axis)):
            raise ValueError(f"{name} must be a non-empty 1-D array of finite numbers")
    if np.any(k_axis <= 0.0):
        check_range(float(k_axis.min()), name="k_hat", low=0.0, low_inclusive=False)
    if np.any((angle_axis <= 0.0) | (angle_axis >= 180.0)):
        bad = float(angle_axis[(angle_axis <= 0.0) | (angle_axis >= 180.0)][0])
        check_range(
            bad, name="phi0_deg", low=0.0, high=180.0, low_inclusive=False, high_inclusive=False
        )
    opts = dict(options or {})
    opts["maps"] = {**opts.get("maps", {}), "search": "exhaustive"}
    kk, aa = np.meshgrid(k_axis, np.radians(angle_axis), indexing="ij")
    points = np.column_stack([kk.ravel(), aa.ravel(), np.full(kk.size, gr)])
    out = search_points(points, policy=policy, options=opts, energy_mode=1)
    angle_name = "phi0_deg" if policy == "aperture" else "alpha0_deg"
    dims = ("k_hat", angle_name)
    shape = (k_axis.size, angle_axis.size)
    newton_only = ("found_by_paper", "n_newton_solutions", "newton_asymmetric", "newton_extra")
    data = {
        name: (dims, values.reshape(shape), VARIABLES.get(name, {}))
        for name, values in out.items()
        if not name.startswith("paper_") and name not in newton_only
    }
    ds = xr.Dataset(
        data,
        coords={
            "k_hat": (
                "k_hat",
                k_axis,
                {"units": "1", "long_name": "dimensionless stiffness k_hat"},
            ),
            angle_name: (angle_name, angle_axis, {"units": "deg"}),
        },
        attrs={"gr": gr, "policy": policy, "method": "exhaustive symmetric search at fixed GR"},
    )
    return ds


def periodic_at_points(k_hat: Any, phi0_deg: Any, gr: Any, *, policy: str = "aperture", options: dict | None = None) -> dict[str, np.ndarray]:  # fmt: skip
    """Periodic solutions at scattered (k̂, φ0, GR) triples, e.g. the birds' steps.

    Parameters
    ----------
    k_hat, phi0_deg, gr : array_like, shape (n,)
        One triple per point (φ0 in degrees; α0 with ``policy="attack"``).
    policy : {"aperture", "attack"}
    options : dict, optional

    Returns
    -------
    dict of str to ndarray, each (n,)
        As :func:`pipeline.maps.periodic.search_points` at fixed GR (``exists``, ``psi``,
        ``orbit_energy_hat``, ``stability``, ...).

    Examples
    --------
    >>> out = periodic_at_points([5.3, 2.0], [65.0, 45.0], [3.2128040426, 1.0])
    >>> out["exists"].tolist()
    [True, False]
    """

    k_hat = np.atleast_1d(np.asarray(k_hat, dtype=float))
    angle = np.atleast_1d(np.asarray(phi0_deg, dtype=float))
    gr = np.atleast_1d(np.asarray(gr, dtype=float))
    if not (k_hat.shape == angle.shape == gr.shape) or k_hat.ndim != 1:
        raise ValueError("k_hat, phi0_deg and gr must be 1-D arrays of the same length")
    opts = dict(options or {})
    opts["maps"] = {**opts.get("maps", {}), "search": "exhaustive"}
    points = np.column_stack([k_hat, np.radians(angle), gr])
    return search_points(points, policy=policy, options=opts, energy_mode=1)


__all__ = ["periodic_at_gr", "periodic_at_points"]

"""Scan evaluator running the BSLIP solver's fixed-point search at every point.

At each grid point it calls :func:`pipeline.bslip.fixed_point.fixed_point` with
the ``[solver]`` settings: by default the paper's ten starts (0, ŷ_i) and
two-dimensional Newton-Raphson to |P(s) − s| < 1e-9 (Andrada et al. 2013,
section 2.3.2), then, where they find nothing, the exhaustive symmetric search;
then the linearized map DP (exact, from the variational equations) and its
eigenvalues. It is the engine's real-cost evaluator
(tests, ``benchmarks/bench_scan.py``) and a plain per-point record of that
search; the periodic-solution maps (exhaustive search, counts of
fixed points, the paper's comparison) are :mod:`pipeline.maps`.

Points are evaluated independently (no warm start), so a point's result does
not depend on its chunk at all. ``VERSION`` includes a digest of the solver's
source files, so any change to :mod:`pipeline.bslip` starts a new scan rather
than mixing with chunks of the old solver.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.bslip.fixed_point import fixed_point
from pipeline.bslip.options import SolverOptions

#: Option groups of :class:`pipeline.bslip.options.SolverOptions` the search uses.
SOLVER_GROUPS = ("newton", "jacobian", "seeds", "acceptance", "fast", "step")


def _solver_digest() -> str:
    bslip = Path(__file__).resolve().parent.parent / "bslip"
    digest = hashlib.sha256()
    for path in sorted(bslip.glob("*.py")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


#: Evaluator version: this module's revision plus a digest of ``pipeline/bslip/*.py``.
VERSION = f"1+bslip.{_solver_digest()}"

#: NetCDF attributes of the quantities every fixed-point evaluator reports (shared with
#: :mod:`pipeline.maps.periodic`).
ORBIT_VARIABLES: dict[str, dict[str, str]] = {
    "y_hat": {"units": "1", "long_name": "fixed point: LTP height y_hat*"},
    "x_rel_hat": {
        "units": "1",
        "long_name": "fixed point: LTP x_rel_hat* (0 for a symmetric orbit)",
    },
    "psi": {
        "units": "1",
        "long_name": "leg compression at the LTP psi = l0_hat - l_hat (body weights)",
    },
    "gr": {"units": "1", "long_name": "grounded-running speed GR at the LTP"},
    "td_angle_deg": {
        "units": "deg",
        "long_name": "acute angle of the new leg with the ground at touch-down",
    },
    "lambda1_re": {"units": "1", "long_name": "eigenvalue 1 of DP, real part"},
    "lambda1_im": {"units": "1", "long_name": "eigenvalue 1 of DP, imaginary part"},
    "lambda2_re": {"units": "1", "long_name": "eigenvalue 2 of DP, real part"},
    "lambda2_im": {"units": "1", "long_name": "eigenvalue 2 of DP, imaginary part"},
    "abs_lambda": {"units": "1", "long_name": "max |lambda_i| of DP"},
    "closure": {"units": "1", "long_name": "max |P(s*) - s*|"},
    "stability": {"units": "1", "long_name": "stability type ('' where no fixed point)"},
}

#: The float variables among them.
_FLOATS = tuple(name for name in ORBIT_VARIABLES if name != "stability")

VARIABLES: dict[str, dict[str, str]] = {
    "status": {"units": "1", "long_name": "fixed-point search status (ok or the failure)"},
    **ORBIT_VARIABLES,
    "newton_iterations": {
        "units": "1",
        "long_name": "iterations of the accepted Newton run (-1 where none)",
    },
    "seed_index": {"units": "1", "long_name": "paper seed (1-10) that converged (-1 where none)"},
}


def options_from_settings(settings: Any) -> dict[str, Any]:
    """The ``[solver]`` settings the search uses, passed explicitly (so ``--settings`` reaches workers).

    Parameters
    ----------
    settings : pipeline.settings.Settings

    Returns
    -------
    dict
        ``{"path": "fast", "solver": {settings key: value}}`` (the keys of :data:`SOLVER_GROUPS`).
    """
    return {"path": "fast", "solver": SolverOptions.from_settings(settings).subset(*SOLVER_GROUPS)}


def evaluate_chunk(
    points: np.ndarray, *, policy: str, options: dict[str, Any]
) -> dict[str, np.ndarray]:
    """Scan evaluator (contract: :mod:`pipeline.scan.evaluator`): the fixed point at every point.

    Parameters
    ----------
    points : ndarray, shape (n, 3)
        ``(k_hat, angle_rad, energy_hat)``; the angle is φ0 (aperture) or α0 (attack).
    policy : {"aperture", "attack"}
    options : dict
        ``path`` ("fast" or "reference") and ``solver`` (``[solver]`` settings, see
        :class:`pipeline.bslip.options.SolverOptions`); missing keys take the packaged
        defaults.

    Returns
    -------
    dict of str to ndarray, each of shape (n,)
        See :data:`VARIABLES`; eigenvalues as real and imaginary parts, NaN where
        no fixed point was found.
    """
    solver = SolverOptions.default().with_overrides(**options.get("solver", {}))
    path = options.get("path", "fast")
    angle_keyword = "phi0_deg" if policy == "aperture" else "alpha0_deg"
    n = len(points)
    out: dict[str, np.ndarray] = {name: np.full(n, np.nan) for name in _FLOATS}
    status = np.empty(n, dtype=object)
    stability = np.empty(n, dtype=object)
    iterations = np.full(n, -1, dtype=np.int64)
    seed_index = np.full(n, -1, dtype=np.int64)
    for i, (k_hat, angle, energy_hat) in enumerate(points):
        result = fixed_point(
            float(k_hat),
            energy_hat=float(energy_hat),
            policy=policy,
            path=path,
            options=solver,
            **{angle_keyword: math.degrees(angle)},
        )
        status[i] = result.status
        stability[i] = result.stability
        if result.ok:
            for name in (
                "y_hat",
                "x_rel_hat",
                "psi",
                "gr",
                "td_angle_deg",
                "abs_lambda",
                "closure",
            ):
                out[name][i] = getattr(result, name)
            (l1, l2) = result.eigenvalues
            out["lambda1_re"][i], out["lambda1_im"][i] = l1.real, l1.imag
            out["lambda2_re"][i], out["lambda2_im"][i] = l2.real, l2.imag
            iterations[i] = result.newton_iterations
            seed_index[i] = result.seed_index
    return {
        "status": status.astype(str),
        **out,
        "stability": stability.astype(str),
        "newton_iterations": iterations,
        "seed_index": seed_index,
    }

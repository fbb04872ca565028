"""Scan evaluator of the periodic-solution maps (Andrada et al. 2013, sec. 2.3.2, 3.2, Fig. 4).

At every grid point (k̂, φ0 | α0, Ê) the fixed-point searches of
:mod:`pipeline.bslip.symmetric_search` and :mod:`pipeline.bslip.paper_search` run inside
one compiled loop per chunk (:func:`pipeline.maps.search.search_chunk_nb`): the exhaustive symmetric search
(bracketing every root of the symmetric residual over the admissible LTP heights),
the paper's ten-start Newton seeding, or both (``options["search"]``). Returned
per point (contract of :mod:`pipeline.scan.evaluator`): existence, the fixed
point ŷ*, x̂_rel*, ψ, GR, the touch-down angle, both eigenvalues of DP and the
stability type, the number of fixed points found by each search, the failure
status where there is none, flags for more than one fixed point and for
asymmetric or additional solutions Newton found, and -- for the fixed-aperture
policy -- the eigenvalues and stability of the *fixed-angle-of-attack* map on the
same orbit (α0 = its touch-down angle; a symmetric fixed-aperture orbit is a
fixed point of that map), which is how the paper compares the two policies.

The reported solution at a point with several symmetric fixed points is the
highest one (smallest ψ); ``y_hat_other`` holds the next lower one.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.bslip import search_common
from pipeline.bslip.constants import STATUS_NAMES
from pipeline.bslip.options import SolverOptions
from pipeline.maps import search as S
from pipeline.scan.fixed_point_eval import ORBIT_VARIABLES, SOLVER_GROUPS
from pipeline.settings import default_settings
from pipeline.validation import check_option

SEARCHES = ("paper", "exhaustive", "both", "auto")
# "auto" is a choice over a whole grid (:func:`resolve_search`, made by `groundrun map`); a
# chunk evaluated with "auto" unresolved runs both searches
_SEARCH_CODES = {"paper": 1, "exhaustive": 2, "both": 3, "auto": 3}

#: ``[maps]`` settings used by the evaluator (the rest are for the summary and plots).
MAPS_KEYS = (
    "search",
    "residual_samples",
    "residual_samples_attack",
    "sample_spacing",
    "edge_bisections",
    "fold_iterations",
    "edge_fraction",
    "root_tolerance",
    "root_max_iterations",
    "match_tolerance",
    "symmetry_tolerance",
    "newton_all_seeds",
)


def _source_digest() -> str:
    here = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for path in [
        here / "periodic.py",
        here / "search.py",
        *sorted((here.parent / "bslip").glob("*.py")),
    ]:
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


#: Evaluator version: revision + digest of ``pipeline/maps/{periodic,search}.py`` and ``pipeline/bslip/*.py``,
#: so that a changed solver or search never mixes with old chunks.
VERSION = f"1+src.{_source_digest()}"

STABILITY_NAMES = ("stable_node", "stable_spiral", "saddle", "unstable_spiral", "unstable_node")

VARIABLES: dict[str, dict[str, str]] = {
    "exists": {
        "units": "1",
        "long_name": "a grounded-running fixed point was found (either search)",
    },
    "status": {"units": "1", "long_name": "ok, or why no fixed point was found"},
    "exhaustive_status": {"units": "1", "long_name": "status of the exhaustive symmetric search"},
    "paper_status": {"units": "1", "long_name": "status of the paper's ten-start seeding"},
    **ORBIT_VARIABLES,
    "orbit_energy_hat": {
        "units": "1",
        "long_name": "energy E_hat of the orbit (the grid's, or from GR in a fixed-GR slice)",
    },
    "period": {"units": "1/omega0", "long_name": "step period LTP to LTP"},
    "double_support_time": {"units": "1/omega0", "long_name": "double-support time"},
    "contact_time": {"units": "1/omega0", "long_name": "contact time of one leg"},
    "n_fixed_points": {
        "units": "1",
        "long_name": "symmetric fixed points found by the exhaustive search",
    },
    "n_newton_solutions": {
        "units": "1",
        "long_name": "distinct accepted fixed points of the paper's seeding",
    },
    "paper_seed_index": {
        "units": "1",
        "long_name": "first paper seed (1-10) giving an accepted fixed point, -1 none",
    },
    "found_by_exhaustive": {
        "units": "1",
        "long_name": "the exhaustive symmetric search found a fixed point",
    },
    "found_by_paper": {
        "units": "1",
        "long_name": "the paper's ten-start seeding found a fixed point",
    },
    "multiple_fixed_points": {
        "units": "1",
        "long_name": "more than one fixed point at this point (either search)",
    },
    "newton_asymmetric": {
        "units": "1",
        "long_name": "Newton found an asymmetric fixed point (|x_rel*| > symmetry_tolerance)",
    },
    "newton_extra": {
        "units": "1",
        "long_name": "Newton found a symmetric fixed point the exhaustive search missed",
    },
    "y_hat_other": {
        "units": "1",
        "long_name": "second-highest symmetric fixed point (NaN if only one)",
    },
    "paper_y_hat": {
        "units": "1",
        "long_name": "y_hat* of the paper seeding's first accepted solution",
    },
    "paper_x_rel_hat": {
        "units": "1",
        "long_name": "x_rel_hat* of the paper seeding's first accepted solution",
    },
    "paper_abs_lambda": {
        "units": "1",
        "long_name": "max |lambda_i| at the paper seeding's solution",
    },
    "paper_stability": {
        "units": "1",
        "long_name": "stability type at the paper seeding's solution",
    },
    "attack_status": {
        "units": "1",
        "long_name": "fixed-attack linearisation on this orbit: ok or why not",
    },
    "attack_lambda1_re": {
        "units": "1",
        "long_name": "fixed attack on this orbit: eigenvalue 1, real part",
    },
    "attack_lambda1_im": {
        "units": "1",
        "long_name": "fixed attack on this orbit: eigenvalue 1, imaginary part",
    },
    "attack_lambda2_re": {
        "units": "1",
        "long_name": "fixed attack on this orbit: eigenvalue 2, real part",
    },
    "attack_lambda2_im": {
        "units": "1",
        "long_name": "fixed attack on this orbit: eigenvalue 2, imaginary part",
    },
    "attack_abs_lambda": {"units": "1", "long_name": "fixed attack on this orbit: max |lambda_i|"},
    "attack_stability": {"units": "1", "long_name": "fixed attack on this orbit: stability type"},
    "attack_closure": {"units": "1", "long_name": "fixed attack on this orbit: max |P(s*) - s*|"},
    "y_hat_low": {
        "units": "1",
        "long_name": "lowest LTP height searched (open bound; NaN if none)",
    },
    "y_hat_high": {
        "units": "1",
        "long_name": "highest LTP height searched (open bound; NaN if none)",
    },
    "n_residual_evaluations": {
        "units": "1",
        "long_name": "symmetric-residual evaluations of the exhaustive search",
    },
    "n_rejected_roots": {
        "units": "1",
        "long_name": "polished residual roots rejected by the map verification (TD while falling not counted)",
    },
}


def resolve_search(search: str, n_points: int, *, auto_both_max_points: int) -> str:
    """The search a grid of ``n_points`` points runs: ``search``, with "auto" made concrete.

    "auto" is "both" (the paper's ten-start seeding beside the exhaustive search, so that the
    summary can count what each finds) up to ``auto_both_max_points`` points, and
    "exhaustive" above: the seeding costs about five times the exhaustive search per point,
    and the exhaustive search finds every symmetric fixed point the seeding finds
    (docs/maps.md).

    Examples
    --------
    >>> resolve_search("auto", 24**3, auto_both_max_points=200_000)
    'both'
    >>> resolve_search("auto", 100**3, auto_both_max_points=200_000)
    'exhaustive'
    >>> resolve_search("paper", 100**3, auto_both_max_points=200_000)
    'paper'
    """
    check_option(search, SEARCHES, name="maps.search")
    if search != "auto":
        return search
    return "both" if n_points <= auto_both_max_points else "exhaustive"


def status_name(code: int) -> str:
    """The status string of a search status code (see :mod:`pipeline.bslip.search_common`).

    Examples
    --------
    >>> status_name(0), status_name(1), status_name(102)
    ('ok', 'no_admissible_ltp', 'flight_not_allowed')
    """

    names = {
        search_common.ST_OK: "ok",
        search_common.ST_NO_ADMISSIBLE_LTP: "no_admissible_ltp",
        search_common.ST_TOUCHDOWN_IMPOSSIBLE: "touchdown_impossible",
        search_common.ST_NO_SIGN_CHANGE: "no_sign_change",
        search_common.ST_TOUCHDOWN_NOT_RISING: "touchdown_not_rising",
        search_common.ST_NOT_GROUNDED_RUNNING: "not_grounded_running",
        search_common.ST_NEWTON_DIVERGED: "newton_diverged",
        search_common.ST_NOT_SEARCHED: "not_searched",
        search_common.ST_CLOSURE_ABOVE_TOLERANCE: "closure_above_tolerance",
    }
    code = int(code)
    if code >= search_common.ST_SAMPLE_FAILURE:
        return STATUS_NAMES[code - search_common.ST_SAMPLE_FAILURE]
    return names[code]


def _stability_name(code: int) -> str:
    return "" if code < 0 else STABILITY_NAMES[code]


def default_options() -> dict[str, Any]:
    """The evaluator options of the packaged default settings."""

    return options_from_settings(default_settings())


def options_from_settings(settings: Any) -> dict[str, Any]:
    """Evaluator options from ``[maps]`` and ``[solver]`` (passed explicitly, so ``--settings`` reaches workers).

    Parameters
    ----------
    settings : pipeline.settings.Settings

    Returns
    -------
    dict
        ``{"maps": {key: value}, "solver": {key: value}}`` (keys :data:`MAPS_KEYS` and
        the ``[solver]`` keys of :data:`pipeline.scan.fixed_point_eval.SOLVER_GROUPS`).
    """
    return {
        "maps": {key: settings["maps"][key] for key in MAPS_KEYS},
        "solver": SolverOptions.from_settings(settings).subset(*SOLVER_GROUPS),
    }


def option_vectors(
    options: dict[str, Any], *, energy_mode: int = 0, policy: str = "aperture"
) -> tuple[np.ndarray, np.ndarray]:
    """The search kernels' option vectors ``(iopt, fopt)`` for :func:`search_points`' arguments.

    Parameters
    ----------
    options : dict
        As :func:`options_from_settings`; missing keys take the packaged defaults.
    energy_mode : {0, 1}
        0: the points' third column is Ê; 1: it is GR.
    policy : {"aperture", "attack"}

    Returns
    -------
    iopt, fopt : ndarray
        int64 and float64 vectors in the order of
        :data:`pipeline.bslip.search_common.IOPT_NAMES` and ``FOPT_NAMES``.
    """

    defaults = default_options()
    maps = {**defaults["maps"], **options.get("maps", {})}
    solver = {**defaults["solver"], **options.get("solver", {})}
    check_option(maps["search"], SEARCHES, name="maps.search")
    check_option(solver["jacobian_scheme"], ("central", "forward"), name="solver.jacobian_scheme")
    check_option(maps["sample_spacing"], ("cosine", "uniform"), name="maps.sample_spacing")
    return search_common.option_vectors(
        search=_SEARCH_CODES[maps["search"]], maps=maps,
        solver={**solver, "rtol": solver["fast_rtol"], "atol": solver["fast_atol"]},
        policy_code=0 if policy == "aperture" else 1, energy_mode=energy_mode,
        newton_all_seeds=maps["newton_all_seeds"],
    )  # fmt: skip


def search_points(points: np.ndarray, *, policy: str, options: dict[str, Any] | None = None, energy_mode: int = 0) -> dict[str, np.ndarray]:  # fmt: skip
    """Run the searches on rows (k̂, angle rad, Ê | GR) and return named per-point arrays.

    Parameters
    ----------
    points : ndarray, shape (n, 3)
        ``(k_hat, angle_rad, energy_hat)``; with ``energy_mode=1`` the third column is GR.
    policy : {"aperture", "attack"}
    options : dict, optional
        As :func:`options_from_settings`; missing keys take the packaged defaults.
    energy_mode : {0, 1}
        0: the third column is Ê; 1: it is GR (the paper seeding is then not run).

    Returns
    -------
    dict of str to ndarray, each of shape (n,)
        See :data:`VARIABLES`.
    """

    check_option(policy, ("aperture", "attack"), name="policy")
    points = np.ascontiguousarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must have shape (n, 3); got {points.shape}")
    iopt, fopt = option_vectors(options or {}, energy_mode=energy_mode, policy=policy)
    n = points.shape[0]
    floats = np.empty((n, S.N_FLOAT))
    ints = np.empty((n, S.N_INT), dtype=np.int64)
    S.search_chunk_nb(points, 0 if policy == "aperture" else 1, iopt, fopt, floats, ints)
    col = {name: floats[:, j] for j, name in enumerate(S.FLOAT_NAMES)}
    icol = {name: ints[:, j] for j, name in enumerate(S.INT_NAMES)}
    exists = icol["status_code"] == search_common.ST_OK
    out: dict[str, np.ndarray] = {
        "exists": exists,
        "status": np.array([status_name(c) for c in icol["status_code"]], dtype=str),
        "exhaustive_status": np.array(
            [status_name(c) for c in icol["exhaustive_status_code"]], dtype=str
        ),
        "paper_status": np.array([status_name(c) for c in icol["paper_status_code"]], dtype=str),
    }
    for name in ("y_hat", "x_rel_hat", "psi", "gr", "td_angle_deg", "period",
                 "double_support_time", "contact_time", "lambda1_re", "lambda1_im", "lambda2_re",
                 "lambda2_im", "abs_lambda", "closure"):  # fmt: skip
        out[name] = col[name]
    out["orbit_energy_hat"] = col["energy_hat"]
    out["stability"] = np.array([_stability_name(c) for c in icol["stability_code"]], dtype=str)
    out["n_fixed_points"] = icol["n_fixed_points"]
    out["n_newton_solutions"] = icol["n_newton_solutions"]
    out["paper_seed_index"] = icol["paper_seed_index"]
    out["found_by_exhaustive"] = icol["found_by_exhaustive"].astype(bool)
    out["found_by_paper"] = icol["found_by_paper"].astype(bool)
    out["multiple_fixed_points"] = (icol["n_fixed_points"] > 1) | (icol["n_newton_solutions"] > 1)
    out["newton_asymmetric"] = icol["newton_asymmetric"].astype(bool)
    out["newton_extra"] = icol["newton_extra"].astype(bool)
    out["y_hat_other"] = col["y_hat_other"]
    out["paper_y_hat"] = col["paper_y_hat"]
    out["paper_x_rel_hat"] = col["paper_x_rel_hat"]
    out["paper_abs_lambda"] = col["paper_abs_lambda"]
    out["paper_stability"] = np.array(
        [_stability_name(c) for c in icol["paper_stability_code"]], dtype=str
    )
    attack = policy == "aperture"
    out["attack_status"] = np.array(
        [status_name(c) if attack else "not_searched" for c in icol["attack_status_code"]],
        dtype=str,
    )
    for name in ("attack_lambda1_re", "attack_lambda1_im", "attack_lambda2_re", "attack_lambda2_im",
                 "attack_abs_lambda"):  # fmt: skip
        out[name] = col[name]
    out["attack_stability"] = np.array(
        [_stability_name(c) for c in icol["attack_stability_code"]], dtype=str
    )
    out["attack_closure"] = col["attack_closure"]
    out["y_hat_low"] = col["y_hat_low"]
    out["y_hat_high"] = col["y_hat_high"]
    out["n_residual_evaluations"] = icol["n_residual_evaluations"]
    out["n_rejected_roots"] = icol["n_rejected_roots"]
    return out


def search_is_compiled() -> bool:
    """Whether the compiled search loop is in memory or in numba's on-disk cache.

    False means the next :func:`search_points` compiles it first (about 17 s of CPU time on
    a 2-core machine, ``benchmarks/bench_compile.py``; once per installation and source
    version), so that a caller can say so before the wait. Reads numba's cache index only;
    nothing is compiled.
    """
    if S.search_chunk_nb.signatures:
        return True
    try:
        # the index lists the signatures saved for the current source file (empty when
        # missing or stale); numba has no public call for this
        return bool(S.search_chunk_nb._cache._cache_file._load_index())
    except (AttributeError, OSError, EOFError, ValueError):  # pragma: no cover - numba internals
        return False


def evaluate_chunk(
    points: np.ndarray, *, policy: str, options: dict[str, Any]
) -> dict[str, np.ndarray]:
    """Scan evaluator (contract: :mod:`pipeline.scan.evaluator`): the periodic-solution map at every point.

    Parameters
    ----------
    points : ndarray, shape (n, 3)
        ``(k_hat, angle_rad, energy_hat)``; the angle is φ0 (aperture) or α0 (attack), radians.
    policy : {"aperture", "attack"}
    options : dict
        ``{"maps": {...}, "solver": {...}}`` from :func:`options_from_settings`; empty means
        the packaged defaults.

    Returns
    -------
    dict of str to ndarray, each of shape (n,)
        See :data:`VARIABLES`. Points are independent (no warm start), so a point's
        result does not depend on its chunk.

    Examples
    --------
    >>> import math
    >>> out = evaluate_chunk(np.array([[5.3, math.radians(65.0), 10.0]]), policy="aperture", options={})
    >>> str(out["status"][0]), str(out["stability"][0]), round(float(out["y_hat"][0]), 5)
    ('ok', 'unstable_spiral', 4.02091)
    """
    return search_points(points, policy=policy, options=options)


def fixed_points_at(k_hat: float, *, energy_hat: float, policy: str = "aperture", phi0_deg: float | None = None,
                    alpha0_deg: float | None = None, options: dict[str, Any] | None = None) -> dict[str, Any]:  # fmt: skip
    """Both searches at one parameter point, as a plain dict (the evaluator's variables as scalars).

    Parameters
    ----------
    k_hat, energy_hat : float
        Dimensionless stiffness and energy.
    policy : {"aperture", "attack"}
    phi0_deg, alpha0_deg : float
        The policy's angle (degrees).
    options : dict, optional
        As :func:`options_from_settings`.

    Returns
    -------
    dict
        Every variable of :data:`VARIABLES` at this point.

    Examples
    --------
    >>> r = fixed_points_at(5.3, energy_hat=10.0, phi0_deg=65.0)
    >>> r["n_fixed_points"], r["found_by_paper"], r["stability"]
    (1, True, 'unstable_spiral')
    """
    angle = phi0_deg if policy == "aperture" else alpha0_deg
    if angle is None:
        raise ValueError(
            f"the {policy} policy needs {'phi0_deg' if policy == 'aperture' else 'alpha0_deg'}"
        )
    out = search_points(
        np.array([[float(k_hat), math.radians(float(angle)), float(energy_hat)]]),
        policy=policy,
        options=options,
    )
    return {name: values[0].item() for name, values in out.items()}

"""Grounded-running fixed points, their linearized map DP and stability (paper sec. 2.3.2).

:func:`fixed_point` answers "is there a periodic solution here?" with two searches
(``search``):

``"paper"``
    The paper's seeding: ten starts (0, ŷ_i) spaced by powers of 1.3 between the
    kinetic-energy lower bound and k̂ − 1.05, each followed by a two-dimensional
    Newton–Raphson on P(s) − s until both components are below ``newton_tolerance``
    (1e-9). The first converged candidate that is pure grounded running is accepted;
    every other candidate is recorded with the reason it was rejected.
``"exhaustive"``
    Every symmetric fixed point over the admissible LTP heights, as roots of the
    symmetric residual (:mod:`pipeline.bslip.symmetric_search`, docs/maps.md); the
    highest root (smallest ψ) is reported, as on the maps.
``"both"`` (default)
    The paper's seeding first; where it finds nothing, the exhaustive search. The
    result's ``found_by`` says which one produced it.

:func:`fixed_points` returns every fixed point at a parameter point (both searches,
all ten seeds). ``derivatives="exact"`` (default on the fast path) uses the variational
equations (:mod:`pipeline.bslip.variational`) for Newton's Jacobian and the reported DP;
``"finite_difference"`` the forward differences inside Newton and the central (or the
paper's forward) differences for DP, as before. ``search="paper",
derivatives="finite_difference"`` is the paper's algorithm exactly.
:func:`fixed_point_at_gr` solves for the energy that gives a prescribed grounded-running
speed GR.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from pipeline.bslip import constants as C
from pipeline.bslip import fast
from pipeline.bslip import search_common as S
from pipeline.bslip.model import acute_angle_deg, leg_angle, ltp_speed, paper_seeds
from pipeline.bslip.options import SolverOptions
from pipeline.bslip.poincare import PATHS, map_raw, resolve_policy, solver_option
from pipeline.bslip.symmetric_search import exhaustive_roots
from pipeline.bslip.variational import VARIATIONAL_TOL, exact_jacobian, newton_exact_nb
from pipeline.errors import DataError
from pipeline.settings import default_settings
from pipeline.validation import check_option, check_range


@dataclass(frozen=True)
class FixedPointResult:
    """A symmetric fixed point of the Poincaré map, or why none was found.

    Attributes
    ----------
    status, message : str
        "ok" or the failure status, and its explanation.
    k_hat, energy_hat : float
        Parameters (dimensionless stiffness = rest length, energy).
    policy : str
        "aperture" or "attack"; ``phi0_deg`` or ``alpha0_deg`` the policy's angle (deg).
    y_hat, x_rel_hat : float
        Fixed point (ŷ*, x̂_rel*) at the LTP (x̂_rel* ≈ 0 for a symmetric orbit).
    psi : float
        Leg compression at the LTP ψ = l̂0 − l̂ (body weights).
    gr : float
        Grounded-running speed x̂' at the LTP; GR <= √(2Ê).
    period, contact_time, double_support_time : float
        Step period (LTP to LTP), one leg's contact time (period + double support) and the
        double-support time, dimensionless (multiply by 1/ω0 for seconds).
    td_angle_deg : float
        Acute angle between the new leg and the ground at touch-down (deg).
    jacobian : tuple of tuple of float, shape (2, 2)
        DP = ∂(x̂_rel, ŷ)_{i+1} / ∂(x̂_rel, ŷ)_i.
    eigenvalues : tuple of complex
        The two eigenvalues of DP.
    abs_lambda : float
        max |λ_i|.
    stability : str
        stable_node, stable_spiral, saddle, unstable_spiral or unstable_node.
    closure : float
        max |P(s*) − s*|.
    newton_iterations, seed_index : int
        Iterations of the accepted Newton run and its seed (1-based).
    rejected : tuple of (float, str)
        (seed ŷ, reason) of every candidate tried and rejected before acceptance.
    path, jacobian_scheme : str
    jacobian_step : float
    found_by : str
        Which search produced this fixed point: "paper", "exhaustive" or (for
        :func:`fixed_points`) "both"; "" when none was found.
    derivatives : str
        "exact" (variational equations) or "finite_difference": how Newton's Jacobian
        and ``jacobian`` were computed.
    exhaustive_status : str
        The exhaustive search's outcome where it ran ("ok", or why no symmetric fixed
        point: no_sign_change, touchdown_not_rising, ...), else "".
    """

    status: str
    message: str
    k_hat: float
    energy_hat: float
    policy: str
    phi0_deg: float | None
    alpha0_deg: float | None
    y_hat: float = math.nan
    x_rel_hat: float = math.nan
    psi: float = math.nan
    gr: float = math.nan
    period: float = math.nan
    contact_time: float = math.nan
    double_support_time: float = math.nan
    td_angle_deg: float = math.nan
    jacobian: tuple = ()
    eigenvalues: tuple = ()
    abs_lambda: float = math.nan
    stability: str = ""
    closure: float = math.nan
    newton_iterations: int = -1
    seed_index: int = -1
    rejected: tuple = ()
    path: str = "fast"
    jacobian_scheme: str = "central"
    jacobian_step: float = math.nan
    found_by: str = ""
    derivatives: str = "finite_difference"
    exhaustive_status: str = ""

    @property
    def ok(self) -> bool:
        """True when a grounded-running fixed point was found."""
        return self.status == C.OK

    def to_dict(self) -> dict:
        """JSON-ready dict; eigenvalues as [real, imag] pairs, NaN as None."""
        out = asdict(self)
        out["eigenvalues"] = [[float(z.real), float(z.imag)] for z in self.eigenvalues]
        out["jacobian"] = [list(row) for row in self.jacobian]
        out["rejected"] = [{"seed_y_hat": y, "reason": why} for y, why in self.rejected]
        if self.policy == C.POLICY_APERTURE:
            out.pop("alpha0_deg")
        else:
            out.pop("phi0_deg")
        return {
            k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in out.items()
        }


def classify_stability(eigenvalues) -> str:
    """Stability type of a 2-D map fixed point from the eigenvalues of DP.

    Complex pair: stable_spiral if |λ| < 1 else unstable_spiral. Real pair: stable_node
    if both |λ| < 1, unstable_node if both > 1, else saddle.

    Examples
    --------
    >>> classify_stability([0.5 + 0.5j, 0.5 - 0.5j])
    'stable_spiral'
    >>> classify_stability([1.5, 0.3])
    'saddle'
    """
    lam = np.asarray(eigenvalues, dtype=complex)
    mags = np.abs(lam)
    if np.any(np.abs(lam.imag) > 0.0):
        return C.STABLE_SPIRAL if mags.max() < 1.0 else C.UNSTABLE_SPIRAL
    if np.all(mags < 1.0):
        return C.STABLE_NODE
    if np.all(mags > 1.0):
        return C.UNSTABLE_NODE
    return C.SADDLE


def eigenvalues_2x2(J):
    """Eigenvalues of a real 2×2 matrix from its trace and determinant (complex pair sorted ±imag)."""
    tr = J[0][0] + J[1][1]
    det = J[0][0] * J[1][1] - J[0][1] * J[1][0]
    disc = tr * tr / 4.0 - det
    if disc >= 0.0:
        r = math.sqrt(disc)
        return (complex(tr / 2.0 + r), complex(tr / 2.0 - r))
    r = math.sqrt(-disc)
    return (complex(tr / 2.0, r), complex(tr / 2.0, -r))


def linearized_map(x_rel_hat, y_hat, *, k_hat, energy_hat, policy_code, angle, scheme="central", step=1e-5, path="fast", **map_options):  # fmt: skip
    """DP at (x̂_rel, ŷ) by finite differences: (status code, J (2, 2) ndarray).

    ``scheme`` "central" (P(s+h) − P(s−h))/2h or "forward" (P(s+h) − P(s))/h, the paper's
    one-sided 1e-5 differences. Flight is allowed in the perturbed steps.
    """
    check_option(scheme, ("central", "forward"), name="jacobian_scheme")
    J = np.full((2, 2), np.nan)

    def p(xr, yy):
        st, nxt, *_ = map_raw(
            xr, yy, energy_hat=energy_hat, k_hat=k_hat, policy_code=policy_code, angle=angle,
            allow_flight=True, path=path, **map_options,
        )  # fmt: skip
        return st, np.asarray(nxt)

    if scheme == "forward":
        st, base = p(x_rel_hat, y_hat)
        if st != 0:
            return st, J
    for col in range(2):
        e = np.zeros(2)
        e[col] = step
        st, plus = p(x_rel_hat + e[0], y_hat + e[1])
        if st != 0:
            return st, J
        if scheme == "central":
            st, minus = p(x_rel_hat - e[0], y_hat - e[1])
            if st != 0:
                return st, J
            J[:, col] = (plus - minus) / (2.0 * step)
        else:
            J[:, col] = (plus - base) / step
    return 0, J


def _newton_reference(x_rel, y, *, energy_hat, k_hat, policy_code, angle, tol, max_iter, fd_step, map_options):  # fmt: skip
    """Python Newton–Raphson on the reference map (same algorithm as fast.newton_nb)."""
    sx, sy = x_rel, y
    closure = math.inf

    def p(xr, yy):
        st, nxt, *_ = map_raw(
            xr, yy, energy_hat=energy_hat, k_hat=k_hat, policy_code=policy_code, angle=angle,
            allow_flight=True, path="reference", **map_options,
        )  # fmt: skip
        return st, nxt

    for it in range(max_iter + 1):
        st, (px, py) = p(sx, sy)
        if st != 0:
            return st, it, closure, (sx, sy)
        f0, f1 = px - sx, py - sy
        closure = max(abs(f0), abs(f1))
        if closure < tol:
            return 0, it, closure, (sx, sy)
        if it == max_iter:
            break
        st, (qx0, qy0) = p(sx + fd_step, sy)
        if st != 0:
            return st, it, closure, (sx, sy)
        st, (qx1, qy1) = p(sx, sy + fd_step)
        if st != 0:
            return st, it, closure, (sx, sy)
        a = (qx0 - px) / fd_step - 1.0
        c = (qy0 - py) / fd_step
        b = (qx1 - px) / fd_step
        d = (qy1 - py) / fd_step - 1.0
        det = a * d - b * c
        if det == 0.0:
            break
        sx += (d * -f0 - b * -f1) / det
        sy += (-c * -f0 + a * -f1) / det
        if not math.isfinite(sx + sy):
            break
    return 0, -1, closure, (sx, sy)


SEARCHES = ("paper", "exhaustive", "both")
DERIVATIVES = ("exact", "finite_difference")

#: ``[maps]`` settings that tune the exhaustive symmetric search (docs/maps.md).
_SEARCH_SETTING_KEYS = S.SEARCH_MAPS_KEYS


def _search_settings(overrides):
    maps = default_settings()["maps"]
    out = {key: maps[key] for key in _SEARCH_SETTING_KEYS}
    out.update(overrides or {})
    return out


def fixed_point(
    k_hat,
    *,
    energy_hat,
    policy="aperture",
    phi0_deg=None,
    alpha0_deg=None,
    path="fast",
    search="both",
    derivatives=None,
    newton_tolerance=None,
    newton_max_iterations=None,
    newton_fd_step=None,
    jacobian_scheme=None,
    jacobian_step=None,
    seed_count=None,
    seed_base=None,
    seed_upper_margin=None,
    closure_tolerance=None,
    min_psi=None,
    rtol=None,
    atol=None,
    max_step_time=None,
    max_steps=None,
    max_events=None,
    max_step_size=None,
    seeds=None,
    search_options=None,
    options=None,
) -> FixedPointResult:
    """Grounded-running fixed point of P at (k̂, φ0 | α0, Ê): the paper's seeding, then the exhaustive search.

    Parameters
    ----------
    k_hat : float
        Dimensionless stiffness k̂ (= leg rest length l̂0); the paper's domain is 2–10.
    energy_hat : float
        Dimensionless energy Ê (paper: 1.5–15).
    policy : {"aperture", "attack"}
        Swing-leg policy; ``phi0_deg`` (paper: 45–80°) or ``alpha0_deg`` (acute TD angle).
    path : {"fast", "reference"}
        Compiled path or the scipy reference (the exhaustive search's residual is always
        compiled; on the reference path its roots are polished by the reference Newton).
    search : {"both", "paper", "exhaustive"}
        "both" (default): the paper's ten seeds, and where they give nothing the exhaustive
        symmetric search; "paper": the seeds only; "exhaustive": the symmetric search only.
    derivatives : {"exact", "finite_difference"}, optional
        Newton's Jacobian and the reported DP from the variational equations ("exact",
        default on the fast path) or by finite differences (default and only choice on
        the reference path).
    newton_tolerance, newton_max_iterations, newton_fd_step : optional
        Newton convergence (max |P(s) − s|), iteration cap, finite-difference Jacobian
        step inside Newton.
    jacobian_scheme, jacobian_step : optional
        Finite differences for the reported DP ("central" default, "forward" = paper).
    seed_count, seed_base, seed_upper_margin : optional
        The paper's seeding (10, 1.3, 1.05).
    closure_tolerance, min_psi : optional
        Acceptance: closure <= 1e-8 and ψ > 1.
    rtol, atol, max_step_time, max_steps, max_events, max_step_size : optional
        Integrator options for the chosen path.
    seeds : sequence of float, optional
        Explicit ŷ starts (x̂_rel = 0) instead of the paper's.
    search_options : dict, optional
        Overrides of the exhaustive search's ``[maps]`` settings (``residual_samples``, ...).
    options : SolverOptions, optional
        The ``[solver]`` settings to start from (default: the packaged ones); every
        keyword above that is given overrides its field (``rtol``, ``atol`` and
        ``max_steps`` those of the chosen path).

    Returns
    -------
    FixedPointResult
        ``status`` "ok" (``found_by`` "paper" or "exhaustive"), or no_admissible_ltp,
        newton_diverged, not_grounded_running (the paper seeding's outcome; with
        ``search="exhaustive"`` the exhaustive search's status, also in
        ``exhaustive_status``).

    Examples
    --------
    >>> r = fixed_point(5.3, energy_hat=10.0, phi0_deg=65.0)
    >>> r.status, r.stability, round(r.y_hat, 4), round(r.psi, 3), r.found_by
    ('ok', 'unstable_spiral', 4.0209, 1.279, 'paper')
    >>> r = fixed_point(5.556, energy_hat=6.0, policy="attack", alpha0_deg=55.0)
    >>> r.status, r.found_by, r.stability
    ('ok', 'exhaustive', 'saddle')
    """
    ctx = _context(
        k_hat, energy_hat, policy, phi0_deg, alpha0_deg, path, search, derivatives,
        dict(
            newton_tolerance=newton_tolerance, newton_max_iterations=newton_max_iterations,
            newton_fd_step=newton_fd_step, jacobian_scheme=jacobian_scheme,
            jacobian_step=jacobian_step, seed_count=seed_count, seed_base=seed_base,
            seed_upper_margin=seed_upper_margin, closure_tolerance=closure_tolerance,
            min_psi=min_psi,
        ),
        dict(
            rtol=rtol, atol=atol, max_step_time=max_step_time, max_steps=max_steps,
            max_events=max_events, max_step_size=max_step_size,
        ),
        search_options,
        options,
    )  # fmt: skip
    rejected = []
    paper_status = ""
    if ctx["search"] in ("paper", "both"):
        found, paper_status = _paper_candidates(ctx, seeds, rejected, stop_at_first=True)
        if found:
            return found[0]
    exhaustive_status = ""
    if ctx["search"] in ("exhaustive", "both"):
        found, exhaustive_status = _exhaustive_candidates(ctx, rejected)
        if found:
            # the highest symmetric fixed point (smallest psi), as on the maps
            best = max(found, key=lambda r: r.y_hat)
            return _replace(best, rejected=tuple(rejected), exhaustive_status=exhaustive_status)
    status = paper_status or exhaustive_status
    message = C.STATUS_MESSAGES.get(status, status.replace("_", " "))
    if ctx["search"] == "both":
        message += f"; exhaustive symmetric search: {exhaustive_status}"
    return FixedPointResult(
        status=status, message=message, rejected=tuple(rejected),
        exhaustive_status=exhaustive_status, **ctx["base"],
    )  # fmt: skip


@dataclass(frozen=True)
class FixedPointSet:
    """Every fixed point found at one parameter point (:func:`fixed_points`).

    Attributes
    ----------
    status : str
        "ok" if any was found, else the reason (as :func:`fixed_point`).
    points : tuple of FixedPointResult
        Distinct accepted fixed points, highest ŷ* first; ``found_by`` "paper",
        "exhaustive" or "both".
    rejected : tuple of (float, str)
        Every rejected candidate (seed or root ŷ, reason).
    exhaustive_status : str
        The exhaustive search's outcome.
    """

    status: str
    points: tuple
    rejected: tuple
    exhaustive_status: str

    @property
    def ok(self) -> bool:
        return self.status == C.OK

    def to_dict(self) -> dict:
        return {
            "status": self.status,
            "exhaustive_status": self.exhaustive_status,
            "n_fixed_points": len(self.points),
            "points": [p.to_dict() for p in self.points],
            "rejected": [{"seed_y_hat": y, "reason": why} for y, why in self.rejected],
        }


def fixed_points(
    k_hat, *, energy_hat, policy="aperture", phi0_deg=None, alpha0_deg=None, path="fast",
    search="both", derivatives=None, search_options=None, **options,
) -> FixedPointSet:  # fmt: skip
    """Every grounded-running fixed point at (k̂, φ0 | α0, Ê): all ten seeds and every symmetric root.

    Same parameters as :func:`fixed_point` (``options`` its solver keywords). Newton runs from
    all seeds (it may reach an asymmetric fixed point or a second one); the exhaustive
    search gives every symmetric root. Two solutions closer than ``match_tolerance``
    (1e-6) in x̂_rel and ŷ are one (``found_by`` "both").

    Examples
    --------
    >>> s = fixed_points(5.3, energy_hat=10.0, phi0_deg=65.0)
    >>> s.status, len(s.points), s.points[0].found_by
    ('ok', 1, 'both')
    """
    seeds = options.pop("seeds", None)
    solver_options = options.pop("options", None)
    solver = {key: options.pop(key, None) for key in list(_FP_OPTION_NAMES)}
    ctx = _context(
        k_hat, energy_hat, policy, phi0_deg, alpha0_deg, path, search, derivatives,
        solver, options, search_options, solver_options,
    )  # fmt: skip
    rejected = []
    found = []
    paper_status = ""
    if ctx["search"] in ("paper", "both"):
        found, paper_status = _paper_candidates(ctx, seeds, rejected, stop_at_first=False)
    exhaustive_status = ""
    if ctx["search"] in ("exhaustive", "both"):
        extra, exhaustive_status = _exhaustive_candidates(ctx, rejected)
        tol = float(ctx["search_settings"]["match_tolerance"])
        for r in extra:
            same = [
                i for i, p in enumerate(found)
                if abs(p.y_hat - r.y_hat) <= tol and abs(p.x_rel_hat - r.x_rel_hat) <= tol
            ]  # fmt: skip
            if same:
                found[same[0]] = _replace(found[same[0]], found_by="both")
            else:
                found.append(r)
    found.sort(key=lambda r: -r.y_hat)
    status = C.OK if found else (paper_status or exhaustive_status)
    return FixedPointSet(
        status=status, points=tuple(found), rejected=tuple(rejected),
        exhaustive_status=exhaustive_status,
    )  # fmt: skip


_FP_OPTION_NAMES = (
    "newton_tolerance", "newton_max_iterations", "newton_fd_step", "jacobian_scheme",
    "jacobian_step", "seed_count", "seed_base", "seed_upper_margin", "closure_tolerance",
    "min_psi",
)  # fmt: skip


def _replace(result, **changes):
    from dataclasses import replace

    return replace(result, **changes)


def _context(k_hat, energy_hat, policy, phi0_deg, alpha0_deg, path, search, derivatives, solver, map_options, search_options, options=None):  # fmt: skip
    """Validated parameters and options shared by the searches."""
    check_option(path, PATHS, name="path")
    check_option(search, SEARCHES, name="search")
    if derivatives is None:
        derivatives = "exact" if path == "fast" else "finite_difference"
    check_option(derivatives, DERIVATIVES, name="derivatives")
    if derivatives == "exact" and path != "fast":
        raise DataError(
            "argument", "exact derivatives need the fast path (the reference path uses finite differences)",
            where="key 'derivatives'",
        )  # fmt: skip
    k_hat = check_range(k_hat, name="k_hat", low=0.0, low_inclusive=False)
    energy_hat = check_range(energy_hat, name="energy_hat", low=0.0, low_inclusive=False)
    code, angle, angle_deg = resolve_policy(policy, phi0_deg, alpha0_deg)
    rtol, atol, max_steps = (map_options.get(key) for key in ("rtol", "atol", "max_steps"))
    resolved = (
        (options or SolverOptions.default())
        .with_overrides(
            **{name: solver.get(name) for name in _FP_OPTION_NAMES},
            max_step_time=map_options.get("max_step_time"),
            max_events=map_options.get("max_events"),
            max_step_size=map_options.get("max_step_size"),
        )
        .with_integrator(path, rtol=rtol, atol=atol, max_steps=max_steps)
    )
    opt = resolved.subset("newton", "jacobian", "seeds", "acceptance")
    check_option(opt["jacobian_scheme"], ("central", "forward"), name="jacobian_scheme")
    map_options = resolved.map_keywords(path)
    # the exhaustive search's residual is compiled: it runs at the fast path's tolerances
    fast_tolerances = resolved.integrator_tolerances("fast")
    base = {
        "k_hat": k_hat,
        "energy_hat": energy_hat,
        "policy": policy,
        "phi0_deg": angle_deg if code == 0 else None,
        "alpha0_deg": angle_deg if code == 1 else None,
        "path": path,
        "jacobian_scheme": "exact" if derivatives == "exact" else opt["jacobian_scheme"],
        "jacobian_step": float(opt["jacobian_step"]) if derivatives != "exact" else math.nan,
        "derivatives": derivatives,
    }
    return {
        "k_hat": k_hat, "energy_hat": energy_hat, "code": code, "angle": angle,
        "path": path, "search": search, "derivatives": derivatives, "opt": opt,
        "map_options": map_options, "base": base,
        "search_settings": _search_settings(search_options),
        "fast_tolerances": fast_tolerances, "max_integrator_steps": resolved.max_integrator_steps,
    }  # fmt: skip


def _candidate(ctx, xs, ys, closure, iterations, seed_index, found_by, rejected, seed):
    """A converged Newton iterate (or a verified root) as an accepted result, or None (reason logged)."""
    k_hat, energy_hat, code, angle = ctx["k_hat"], ctx["energy_hat"], ctx["code"], ctx["angle"]
    reason, info = _accept(xs, ys, closure, energy_hat, k_hat, code, angle, ctx["path"], ctx["opt"], ctx["map_options"])  # fmt: skip
    if reason:
        rejected.append((float(seed), reason))
        return None
    st, J = _dp(ctx, xs, ys)
    if st != 0:
        name = C.STATUS_NAMES[st] if st > 0 else "grazing event (map not differentiable)"
        rejected.append((float(seed), f"DP evaluation failed: {name}"))
        return None
    lam = eigenvalues_2x2(J)
    return FixedPointResult(
        status=C.OK,
        message="grounded-running fixed point found",
        y_hat=float(ys),
        x_rel_hat=float(xs),
        jacobian=tuple(tuple(float(v) for v in row) for row in J),
        eigenvalues=lam,
        abs_lambda=float(max(abs(z) for z in lam)),
        stability=classify_stability(lam),
        closure=float(closure),
        newton_iterations=int(iterations),
        seed_index=int(seed_index),
        rejected=tuple(rejected),
        found_by=found_by,
        **info,
        **ctx["base"],
    )


def _dp(ctx, xs, ys):
    if ctx["derivatives"] == "exact":
        st, J, _ = exact_jacobian(
            xs, ys, k_hat=ctx["k_hat"], energy_hat=ctx["energy_hat"], policy_code=ctx["code"],
            angle=ctx["angle"], **ctx["map_options"],
        )  # fmt: skip
        return st, J
    return linearized_map(
        xs, ys, k_hat=ctx["k_hat"], energy_hat=ctx["energy_hat"], policy_code=ctx["code"],
        angle=ctx["angle"], scheme=ctx["opt"]["jacobian_scheme"], step=ctx["opt"]["jacobian_step"],
        path=ctx["path"], **ctx["map_options"],
    )  # fmt: skip


def _paper_candidates(ctx, seeds, rejected, *, stop_at_first):
    """The paper's seeds with Newton: (accepted results, status if none)."""
    opt = ctx["opt"]
    if seeds is None:
        seeds = paper_seeds(
            ctx["k_hat"], ctx["energy_hat"], n_seeds=opt["seed_count"], base=opt["seed_base"],
            upper_margin=opt["seed_upper_margin"],
        )  # fmt: skip
        if len(seeds) == 0:
            return [], C.NO_ADMISSIBLE_LTP
    found = []
    any_converged = False
    tol = float(ctx["search_settings"]["match_tolerance"])
    for index, seed in enumerate(seeds, start=1):
        status, iterations, closure, (xs, ys) = _newton(0.0, float(seed), ctx)
        if status != 0:
            rejected.append((float(seed), f"map failed during Newton: {C.STATUS_NAMES[status]}"))
            continue
        if iterations < 0:
            rejected.append((float(seed), f"Newton did not converge (closure {closure:.3g})"))
            continue
        any_converged = True
        if any(abs(r.y_hat - ys) <= tol and abs(r.x_rel_hat - xs) <= tol for r in found):
            continue
        result = _candidate(ctx, xs, ys, closure, iterations, index, "paper", rejected, seed)
        if result is None:
            continue
        found.append(result)
        if stop_at_first:
            break
    if found:
        return found, C.OK
    return [], (C.NOT_GROUNDED_RUNNING if any_converged else C.NEWTON_DIVERGED)


def _exhaustive_candidates(ctx, rejected):
    """Every verified symmetric root as an accepted result: (results, exhaustive status name)."""
    iopt, fopt = _search_vectors(ctx)
    st_int, low, high = S.admissible_interval(
        ctx["k_hat"], ctx["angle"], ctx["energy_hat"], ctx["code"], S.ENERGY_MODE_ENERGY
    )
    if st_int != S.ST_OK:
        return [], _search_status_name(st_int)
    n = int(iopt[S.IO_MAXEV])
    roots = np.full(8, np.nan)
    n_roots, st, _, _ = exhaustive_roots(
        ctx["k_hat"], ctx["angle"], ctx["energy_hat"], ctx["code"], iopt, fopt, low, high, roots,
        np.zeros(n, dtype=np.int64), np.zeros(n), np.zeros((n, 4)), np.zeros((n, 2)),
    )  # fmt: skip
    found = []
    for y in roots[: min(n_roots, len(roots))]:
        xs, ys = 0.0, float(y)
        if ctx["path"] == "reference":
            status, iterations, closure, (xs, ys) = _newton(0.0, ys, ctx)
            if status != 0 or iterations < 0:
                rejected.append((float(y), "symmetric root: reference Newton did not converge"))
                continue
        else:
            status, closure = _closure(ctx, xs, ys)
            iterations = 0
            if status != 0:
                rejected.append((float(y), f"symmetric root: map failed: {C.STATUS_NAMES[status]}"))
                continue
        result = _candidate(ctx, xs, ys, closure, iterations, -1, "exhaustive", rejected, y)
        if result is not None:
            found.append(result)
    return found, _search_status_name(st) if not found or st != S.ST_OK else C.OK


def _closure(ctx, xs, ys):
    st, nxt, *_ = map_raw(
        xs, ys, energy_hat=ctx["energy_hat"], k_hat=ctx["k_hat"], policy_code=ctx["code"],
        angle=ctx["angle"], allow_flight=True, path=ctx["path"], **ctx["map_options"],
    )  # fmt: skip
    if st != 0:
        return st, math.inf
    return 0, float(max(abs(nxt[0] - xs), abs(nxt[1] - ys)))


def _search_status_name(code):
    names = {
        S.ST_OK: C.OK,
        S.ST_NO_ADMISSIBLE_LTP: C.NO_ADMISSIBLE_LTP,
        S.ST_TOUCHDOWN_IMPOSSIBLE: C.TOUCHDOWN_IMPOSSIBLE,
        S.ST_NO_SIGN_CHANGE: "no_sign_change",
        S.ST_TOUCHDOWN_NOT_RISING: "touchdown_not_rising",
        S.ST_NOT_GROUNDED_RUNNING: C.NOT_GROUNDED_RUNNING,
        S.ST_CLOSURE_ABOVE_TOLERANCE: "closure_above_tolerance",
    }
    code = int(code)
    if code >= S.ST_SAMPLE_FAILURE:
        return C.STATUS_NAMES[code - S.ST_SAMPLE_FAILURE]
    return names.get(code, "not_searched")


def _search_vectors(ctx):
    """The exhaustive search's option vectors from the solver options and ``[maps]`` settings."""
    mo = ctx["map_options"]
    solver = {
        **ctx["opt"],
        "max_integrator_steps": ctx["max_integrator_steps"],
        "max_events": mo["max_events"],
        "max_step_time": mo["max_step_time"],
        "max_step_size": mo["max_step_size"],
        # the residual is always the compiled one, at the fast path's tolerances
        "rtol": ctx["fast_tolerances"][0],
        "atol": ctx["fast_tolerances"][1],
    }
    return S.option_vectors(
        search=S.SEARCH_EXHAUSTIVE, maps=ctx["search_settings"], solver=solver,
        policy_code=ctx["code"], energy_mode=S.ENERGY_MODE_ENERGY, newton_all_seeds=False,
    )  # fmt: skip


def _newton(x_rel, y, ctx):
    opt, map_options, path = ctx["opt"], ctx["map_options"], ctx["path"]
    energy_hat, k_hat, policy_code, angle = (
        ctx["energy_hat"],
        ctx["k_hat"],
        ctx["code"],
        ctx["angle"],
    )
    if path == "reference":
        return _newton_reference(
            x_rel, y, energy_hat=energy_hat, k_hat=k_hat, policy_code=policy_code, angle=angle,
            tol=opt["newton_tolerance"], max_iter=opt["newton_max_iterations"],
            fd_step=opt["newton_fd_step"], map_options=map_options,
        )  # fmt: skip
    n = solver_option("max_events", map_options["max_events"])
    out = np.empty(2)
    common = (
        float(solver_option("fast_rtol", map_options["rtol"])),
        float(solver_option("fast_atol", map_options["atol"])),
        float(solver_option("max_step_time", map_options["max_step_time"])),
        float(solver_option("max_step_size", map_options["max_step_size"])),
        int(solver_option("max_integrator_steps", map_options["max_steps"])),
    )
    logs = (np.zeros(n, dtype=np.int64), np.zeros(n), np.zeros((n, 4)), np.zeros((n, 2)))
    head = (float(x_rel), float(y), float(energy_hat), int(policy_code), float(angle), float(k_hat),
            float(opt["newton_tolerance"]), int(opt["newton_max_iterations"]))  # fmt: skip
    if ctx["derivatives"] == "exact":
        status, iterations, closure = newton_exact_nb(*head, *common, VARIATIONAL_TOL, out, *logs)
    else:
        status, iterations, closure = fast.newton_nb(
            *head, float(opt["newton_fd_step"]), *common, out, *logs
        )
    return int(status), int(iterations), float(closure), (float(out[0]), float(out[1]))


def _accept(xs, ys, closure, energy_hat, k_hat, code, angle, path, opt, map_options):
    """Why a converged candidate is not grounded running ("" if it is), and its step figures."""
    st, _, kinds, times, states = map_raw(
        xs, ys, energy_hat=energy_hat, k_hat=k_hat, policy_code=code, angle=angle,
        allow_flight=True, path=path, **map_options,
    )  # fmt: skip
    if st != 0:
        return f"map failed at the converged point: {C.STATUS_NAMES[st]}", {}
    kinds = [int(k) for k in kinds]
    names = "->".join(C.EVENT_NAMES[k] for k in kinds)
    if C.EV_LIFTOFF in kinds:
        return f"flight phase in the orbit ({names})", {}
    if kinds != [C.EV_TOUCHDOWN, C.EV_TAKEOFF, C.EV_LTP]:
        return f"not the grounded-running sequence touchdown->takeoff->ltp ({names})", {}
    if not states[0][3] > 0.0:
        return "touch-down while the CoM is not rising", {}
    psi = k_hat - math.hypot(xs, ys)
    if not psi > opt["min_psi"]:
        return f"leg compression psi = {psi:.4g} not above {opt['min_psi']:g} (condition I)", {}
    if not closure <= opt["closure_tolerance"]:
        return f"closure {closure:.3g} above {opt['closure_tolerance']:g}", {}
    td_state = states[0]
    if code == 0:
        theta = float(leg_angle(td_state[0], td_state[1], 0.0, 0.0)) - angle
    else:
        theta = angle
    period = float(times[2])
    ds = float(times[1] - times[0])
    return "", {
        "psi": float(psi),
        "gr": float(ltp_speed(xs, ys, energy_hat, k_hat)),
        "period": period,
        "double_support_time": ds,
        "contact_time": period + ds,
        "td_angle_deg": acute_angle_deg(theta),
    }


def fixed_point_at_gr(
    k_hat,
    *,
    gr,
    policy="aperture",
    phi0_deg=None,
    alpha0_deg=None,
    path="fast",
    gr_energy_max=None,
    gr_energy_grid=None,
    gr_tolerance=None,
    **fixed_point_options,
) -> FixedPointResult:
    """Fixed point with a prescribed grounded-running speed GR: solves GR(Ê) = gr for Ê.

    GR(Ê) of the fixed points is evaluated on a grid of ``gr_energy_grid`` energies from
    just above the admissibility limit Ê > k̂ − 1/2 up to ``gr_energy_max``; the first
    bracket of GR(Ê) − gr is refined with Brent's method to ``gr_tolerance`` in Ê. Where
    the periodic domain begins between two grid energies and its first grid point is
    already faster than ``gr``, the domain's edge is found by bisection (to
    ``gr_tolerance``) so that slower orbits near the edge are bracketed too.
    (GR(Ê) increases with Ê wherever fixed points exist in the paper's domain, so
    the bracket is unique there; tested in tests/bslip.) Status ``gr_not_reached``
    when no bracket exists.

    Examples
    --------
    >>> r = fixed_point_at_gr(5.3, gr=3.0, phi0_deg=65.0)
    >>> r.status, round(r.gr, 8)
    ('ok', 3.0)
    """
    from scipy.optimize import brentq

    gr = check_range(gr, name="gr", low=0.0, low_inclusive=False)
    solver = (fixed_point_options.get("options") or SolverOptions.default()).with_overrides(
        gr_energy_max=gr_energy_max, gr_energy_grid=gr_energy_grid, gr_tolerance=gr_tolerance
    )
    e_max, n_grid, tol = solver.gr_energy_max, solver.gr_energy_grid, solver.gr_tolerance
    # GR <= sqrt(2E): energies below gr^2/2 cannot reach it
    e_min = max(k_hat - 0.5, gr * gr / 2.0) + 1e-9
    kwargs = dict(policy=policy, phi0_deg=phi0_deg, alpha0_deg=alpha0_deg, path=path)
    kwargs.update(fixed_point_options)

    def solve(e):
        return fixed_point(k_hat, energy_hat=e, **kwargs)

    def lowest_solvable(e_without, e_with, res_with):
        # Bisect the edge of the periodic domain between an energy without and one
        # with a fixed point; the fixed point there is the slowest at this (k̂, angle).
        for _ in range(60):
            if e_with - e_without <= tol:
                break
            middle = 0.5 * (e_without + e_with)
            res_middle = solve(middle)
            if res_middle.ok:
                e_with, res_with = middle, res_middle
            else:
                e_without = middle
        return e_with, res_with

    last = None
    previous_energy = None
    if e_max > e_min:
        for e in np.linspace(e_min, e_max, int(n_grid)):
            res = solve(float(e))
            if not res.ok:
                last = None
                previous_energy = float(e)
                continue
            if abs(res.gr - gr) == 0.0:
                return res
            if last is None and previous_energy is not None and res.gr > gr:
                # The domain starts between two grid energies and its first grid
                # point is already too fast: the bracket may lie below it.
                edge = lowest_solvable(previous_energy, float(e), res)
                if edge[1].gr < gr:
                    last = edge
            previous_energy = float(e)
            if last is not None and (last[1].gr - gr) * (res.gr - gr) < 0.0:
                cache = {}

                def f(energy, cache=cache):
                    r = solve(energy)
                    cache[energy] = r
                    return (r.gr - gr) if r.ok else math.nan

                try:
                    root = brentq(f, last[0], float(e), xtol=tol, rtol=4 * np.finfo(float).eps)
                except ValueError:
                    last = (float(e), res)
                    continue
                final = cache.get(root) or solve(root)
                if final.ok:
                    return final
            last = (float(e), res)
    # an energy inside the searched range (e_min is infinite for a GR too large to square)
    base = solve(min(e_max, max(e_min, k_hat)))
    return FixedPointResult(
        status=C.GR_NOT_REACHED,
        message=C.STATUS_MESSAGES[C.GR_NOT_REACHED] + f" (gr = {gr:g})",
        k_hat=k_hat,
        energy_hat=math.nan,
        policy=policy,
        phi0_deg=base.phi0_deg,
        alpha0_deg=base.alpha0_deg,
        path=path,
    )

"""Fixed points of the BSLIP family's Poincaré map, their eigenvalues and stability.

Two problems:

``fixed_point``
    Given all parameters (k̂, angle, ε, η, ĉ, ...): z* = P(z*) on the section
    z = (x̂_rel, ŷ, x̂', m), a 4-D Newton–Raphson with forward-difference Jacobians
    (the paper's method, sec. 2.3.2, in one more dimension). In the conservative member
    the orbits come in a one-parameter family (the energy) and this problem is singular;
    there use :func:`balanced_fixed_point` or the conservative solver.
``balanced_fixed_point``
    Given the orbit's energy Ê at the LTP and the lengthening ε (and η): the damping ĉ that
    balances the energy the actuator injects, with the orbit: unknowns (x̂_rel, ŷ, m, ĉ),
    x̂' from Ê. This is the family's counterpart of a point of the conservative map
    (k̂, φ0 | α0, Ê), so that its periodic domain can be laid over Fig. 4. Seeded from the
    conservative fixed point at the same (k̂, angle, Ê) (:func:`pipeline.bslip.fixed_point`),
    continued in ε in ``continuation_steps`` equal steps when the direct Newton fails.

DP is the 4×4 Jacobian of P at fixed parameters by central differences (step
``JACOBIAN_STEP``). Its eigenvalue of the memory direction is exactly 0 when the memory
does not act (the m column of DP is zero); eigenvalues with |λ| < ``NULL_EIGENVALUE`` are
not used for the stability type. Types as the conservative solver's
(:func:`pipeline.bslip.fixed_point.classify_stability`) over the remaining eigenvalues.
Acceptance: sequence LTP → TD → TO → LTP, TD while the CoM rises, closure
max|P(z) − z| <= ``CLOSURE_TOLERANCE``, ĉ >= 0.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from pipeline.bslip import constants as C
from pipeline.bslip import fixed_point as conservative_fixed_point
from pipeline.bslip.family import fast as F
from pipeline.bslip.family import model as M
from pipeline.bslip.family.model import FamilyParams
from pipeline.bslip.family.poincare import (
    GROUNDED_SEQUENCE,
    FastMap,
    ltp_energy,
    reference_map,
)
from pipeline.bslip.fixed_point import classify_stability

NEWTON_TOLERANCE = 1e-9
NEWTON_MAX_ITERATIONS = 30
NEWTON_FD_STEP = 1e-7
JACOBIAN_STEP = 1e-5
CLOSURE_TOLERANCE = 1e-8
NULL_EIGENVALUE = 1e-6
CONTINUATION_STEPS = 4
#: Largest damping a balanced-orbit Newton iterate may try (ĉ = c/(m ω0); the balances found on
#: the paper's domain at ε 0.07 are 0.015–0.32).
MAX_C_HAT = 3.0

#: A periodic orbit whose touch-down happens while the CoM falls (walking-like).
TOUCHDOWN_NOT_RISING = "touchdown_not_rising"


@dataclass
class FamilyFixedPoint:
    """A fixed point of the family's map (or why there is none).

    ``status`` ok | newton_diverged | not_grounded_running | touchdown_not_rising | a map
    status;
    ``z`` (x̂_rel, ŷ, x̂', m); ``params`` the member (with the balancing ĉ for
    :func:`balanced_fixed_point`); ``energy_hat`` Ê at the LTP; ``jacobian`` (4, 4);
    ``eigenvalues`` (4,) complex sorted by decreasing modulus; ``abs_lambda`` their largest
    modulus; ``stability``; ``period``, ``contact_time``, ``double_support_time``;
    ``work_actuator``, ``work_damper``, ``released`` per step; ``psi`` = λ_A − l̂ at the LTP
    (leg compression); ``closure``; ``iterations``.
    """

    status: str
    params: FamilyParams
    policy: str
    angle_deg: float
    z: np.ndarray = field(default_factory=lambda: np.full(4, np.nan))
    energy_hat: float = math.nan
    jacobian: np.ndarray = field(default_factory=lambda: np.full((4, 4), np.nan))
    eigenvalues: np.ndarray = field(default_factory=lambda: np.full(4, np.nan + 0j))
    abs_lambda: float = math.nan
    stability: str = "none"
    period: float = math.nan
    contact_time: float = math.nan
    double_support_time: float = math.nan
    work_actuator: float = math.nan
    work_damper: float = math.nan
    released: float = math.nan
    psi: float = math.nan
    closure: float = math.nan
    iterations: int = 0

    @property
    def ok(self) -> bool:
        return self.status == C.OK

    def to_dict(self) -> dict:
        d = asdict(self)
        d["params"] = self.params.to_dict()
        for key in ("z", "jacobian"):
            d[key] = np.asarray(d[key]).tolist()
        d["eigenvalues"] = [[float(v.real), float(v.imag)] for v in self.eigenvalues]
        return d


def classify(eigenvalues) -> str:
    """Stability type from the eigenvalues of DP, ignoring those below ``NULL_EIGENVALUE``."""

    lam = np.asarray(eigenvalues, dtype=complex)
    lam = lam[np.abs(lam) >= NULL_EIGENVALUE]
    if lam.size == 0:
        return C.STABLE_NODE
    return classify_stability(lam)


class _Map:
    """z -> (status, P(z), result-or-None) on one path, with the grounded-running check."""

    def __init__(self, params, policy, angle_deg, path):
        self.params = params
        self.policy = policy
        self.angle_deg = angle_deg
        self.path = path
        if path == "fast":
            self.fast = FastMap(params, policy, angle_deg)
        elif path != "reference":
            raise ValueError(f"path must be 'fast' or 'reference', not {path!r}")

    def __call__(self, z, full=False):
        if self.path == "fast":
            if full:
                res = self.fast(z)
                return res.status, res.z.copy(), res
            status, n_ev = self.fast.raw(z)
            if status != F.OK:
                return C.STATUS_NAMES[status], None, None
            kinds = tuple(int(k) for k in self.fast.ev_kind[: min(n_ev, len(self.fast.ev_kind))])
            if kinds != GROUNDED_SEQUENCE:
                return C.NOT_GROUNDED_RUNNING, None, None
            return C.OK, self.fast.out.copy(), None
        res, _ = reference_map(z, self.params, self.policy, self.angle_deg)
        if res.status == C.OK and not res.grounded_running and not full:
            return C.NOT_GROUNDED_RUNNING, None, res
        return res.status, res.z.copy(), res


def _newton(residual, w0, *, tol, max_iter, fd_step):
    """Newton–Raphson on residual(w) -> (status, r) with forward-difference Jacobians."""
    w = np.array(w0, dtype=float)
    n = w.size
    last = C.NEWTON_DIVERGED
    best = math.inf
    for it in range(1, max_iter + 1):
        status, r = residual(w)
        if status != C.OK:
            return status, w, it
        norm = float(np.max(np.abs(r)))
        if norm < tol:
            return C.OK, w, it
        # a Newton run whose residual grows far beyond its best does not come back
        if norm > 100.0 * best:
            return C.NEWTON_DIVERGED, w, it
        best = min(best, norm)
        J = np.empty((n, n))
        for j in range(n):
            wj = w.copy()
            h = fd_step * max(1.0, abs(w[j]))
            wj[j] += h
            st, rj = residual(wj)
            if st != C.OK:
                return st, w, it
            J[:, j] = (rj - r) / h
        try:
            dw = np.linalg.solve(J, -r)
        except np.linalg.LinAlgError:
            return C.NEWTON_DIVERGED, w, it
        if not np.all(np.isfinite(dw)):
            return C.NEWTON_DIVERGED, w, it
        w = w + dw
        last = C.NEWTON_DIVERGED
    return last, w, max_iter


def _describe(fp: FamilyFixedPoint, pmap: _Map) -> FamilyFixedPoint:
    """Closure, orbit timing, work, DP, eigenvalues and stability of an accepted point."""
    status, z1, res = pmap(fp.z, full=True)
    if status != C.OK or not res.grounded_running:
        fp.status = C.NOT_GROUNDED_RUNNING
        return fp
    fp.closure = float(np.max(np.abs(z1 - fp.z)))
    t_td, t_to, t_ltp = res.event_times
    fp.period = t_ltp
    fp.double_support_time = t_to - t_td
    # the stance leg touched down m (time law) before the LTP, i.e. at the previous TD
    fp.contact_time = t_to + (t_ltp - t_td)
    fp.work_actuator = res.work_actuator
    fp.work_damper = res.work_damper
    fp.released = res.released
    fp.energy_hat = ltp_energy(fp.z, fp.params)
    length = math.hypot(fp.z[0], fp.z[1])
    sigma = F.section_progress(fp.z[0], fp.z[1], fp.z[3], fp.params.vector())
    fp.psi = fp.params.k_hat * (1.0 + fp.params.epsilon * sigma) - length
    if not res.event_states[0][3] > 0.0:
        # grounded running touches down while the CoM rises (paper sec. 2.3.1)
        fp.status = TOUCHDOWN_NOT_RISING
        return fp
    if fp.closure > CLOSURE_TOLERANCE or fp.params.c_hat < 0.0:
        fp.status = C.NOT_GROUNDED_RUNNING
        return fp
    J = np.empty((4, 4))
    for j in range(4):
        h = JACOBIAN_STEP * max(1.0, abs(fp.z[j]))
        zp = fp.z.copy()
        zm = fp.z.copy()
        zp[j] += h
        zm[j] -= h
        sp, p1, _ = pmap(zp)
        sm, m1, _ = pmap(zm)
        if sp != C.OK or sm != C.OK:
            fp.status = C.OK
            fp.stability = "undetermined"
            return fp
        J[:, j] = (p1 - m1) / (2.0 * h)
    lam = np.linalg.eigvals(J)
    lam = lam[np.argsort(-np.abs(lam), kind="stable")]
    fp.jacobian = J
    fp.eigenvalues = lam
    fp.abs_lambda = float(np.max(np.abs(lam)))
    fp.stability = classify(lam)
    fp.status = C.OK
    return fp


def fixed_point(
    params: FamilyParams, *, policy: str = "aperture", angle_deg: float, z0, path: str = "fast",
    tol: float = NEWTON_TOLERANCE, max_iter: int = NEWTON_MAX_ITERATIONS,
) -> FamilyFixedPoint:  # fmt: skip
    """Fixed point z* = P(z*) of the family at fixed parameters, by Newton from ``z0``.

    Parameters
    ----------
    params : FamilyParams
        The member, including the damping ĉ.
    policy, angle_deg : str, float
        ``"aperture"`` (φ0) or ``"attack"`` (α0), degrees.
    z0 : array_like, shape (4,)
        Start (x̂_rel, ŷ, x̂', m), e.g. from :func:`balanced_fixed_point` or a nearby member.
    path : str
        ``"fast"`` or ``"reference"``.

    Returns
    -------
    FamilyFixedPoint
    """
    pmap = _Map(params, policy, angle_deg, path)

    def residual(w):
        st, z1, _ = pmap(w)
        return st, (None if z1 is None else z1 - w)

    status, w, it = _newton(residual, z0, tol=tol, max_iter=max_iter, fd_step=NEWTON_FD_STEP)
    fp = FamilyFixedPoint(status=status, params=params, policy=policy, angle_deg=angle_deg)
    fp.iterations = it
    if status != C.OK:
        return fp
    fp.z = w
    return _describe(fp, pmap)


def _balanced_newton(params, policy, angle_deg, energy_hat, w0, path, tol, max_iter):
    p_vec = params.vector()
    if path == "fast":
        # one compiled map whose damping entry is set per evaluation
        pmap = _Map(params, policy, angle_deg, path)

        def map_at(c_hat, z):
            pmap.fast.p[M.P_C_HAT] = c_hat
            return pmap(z)
    else:

        def map_at(c_hat, z):
            return _Map(params.replace(c_hat=float(c_hat)), policy, angle_deg, path)(z)

    def residual(w):
        x_rel, y, m, c_hat = w
        if not -0.5 <= c_hat <= MAX_C_HAT:
            # a heavily damped iterate makes the ODE stiff (tiny steps) and is no balance
            return C.INADMISSIBLE_STATE, None
        speed = F.ltp_speed(x_rel, y, m, energy_hat, p_vec)
        if not speed == speed:
            return C.INADMISSIBLE_STATE, None
        z = np.array([x_rel, y, speed, m])
        st, z1, _ = map_at(c_hat, z)
        return st, (None if z1 is None else z1 - z)

    return _newton(residual, w0, tol=tol, max_iter=max_iter, fd_step=NEWTON_FD_STEP)


def balanced_fixed_point(
    params: FamilyParams, *, policy: str = "aperture", angle_deg: float, energy_hat: float,
    seed=None, conservative=None, path: str = "fast", tol: float = NEWTON_TOLERANCE,
    max_iter: int = NEWTON_MAX_ITERATIONS, continuation_steps: int = CONTINUATION_STEPS,
) -> FamilyFixedPoint:  # fmt: skip
    """The periodic orbit of energy Ê with the damping ĉ that balances the lengthening.

    Parameters
    ----------
    params : FamilyParams
        The member; its ``c_hat`` is ignored (it is the unknown).
    policy, angle_deg : str, float
        ``"aperture"`` (φ0) or ``"attack"`` (α0), degrees.
    energy_hat : float
        Ê = ŷ + x̂'²/2 + κ (λ − l̂)²/2 at the LTP of the orbit.
    seed : array_like, shape (4,), optional
        Start (x̂_rel, ŷ, m, ĉ) of a single Newton run (no continuation).
    conservative : tuple of float, optional
        (x̂_rel, ŷ, GR) of the conservative orbit at (k̂, angle, Ê) to start from; default:
        the conservative solver's fixed point (``pipeline.bslip.fixed_point``). Newton runs
        from :func:`seed_from_conservative`; where it fails, it is continued in ε (and η)
        over ``continuation_steps`` equal steps.
    path : str
        ``"fast"`` or ``"reference"``.

    Returns
    -------
    FamilyFixedPoint
        With ``params.c_hat`` the balancing damping; ``status`` ``no_conservative_seed``
        where the conservative model has no fixed point to start from.
    """
    if seed is not None:
        status, w, it = _balanced_newton(
            params, policy, angle_deg, energy_hat, np.asarray(seed, float), path, tol, max_iter
        )
    else:
        if conservative is None:
            conservative = conservative_orbit(params, policy=policy, angle_deg=angle_deg,
                                              energy_hat=energy_hat)  # fmt: skip
        start = None
        if conservative is not None:
            start = seed_from_conservative(params, policy, angle_deg, *conservative)
        if start is None:
            return FamilyFixedPoint(
                status="no_conservative_seed", params=params, policy=policy, angle_deg=angle_deg
            )
        status, w, it = _balanced_newton(
            params, policy, angle_deg, energy_hat, start, path, tol, max_iter
        )
        if status != C.OK and continuation_steps > 1:
            status, w, it = _continue(
                params, policy, angle_deg, energy_hat, conservative, path, tol, max_iter,
                continuation_steps, it,
            )  # fmt: skip
    member = params.replace(c_hat=float(w[3]))
    fp = FamilyFixedPoint(status=status, params=member, policy=policy, angle_deg=angle_deg)
    fp.iterations = it
    if status != C.OK:
        return fp
    speed = F.ltp_speed(w[0], w[1], w[2], energy_hat, member.vector())
    fp.z = np.array([w[0], w[1], speed, w[2]])
    return _describe(fp, _Map(member, policy, angle_deg, path))


def _continue(params, policy, angle_deg, energy_hat, conservative, path, tol, max_iter, steps, it):
    """Continuation in (ε, η) from 0 to the member's: steps of 1/``steps``, halved on failure
    down to 1/(16 ``steps``), each Newton run from the previous orbit."""
    total = it
    done = 0.0
    step = 1.0 / steps
    w = None
    status = C.NEWTON_DIVERGED
    while done < 1.0 - 1e-12:
        frac = min(1.0, done + step)
        member = params.replace(epsilon=frac * params.epsilon, eta=frac * params.eta)
        start = (
            w if w is not None else seed_from_conservative(member, policy, angle_deg, *conservative)
        )
        if start is None:
            return C.NEWTON_DIVERGED, np.full(4, np.nan), total
        status, w_new, it = _balanced_newton(
            member, policy, angle_deg, energy_hat, start, path, tol, max_iter
        )
        total += it
        if status == C.OK:
            w = w_new
            done = frac
        else:
            step *= 0.5
            if step < 1.0 / (16 * steps):
                return status, (w if w is not None else w_new), total
    return status, w, total


def conservative_orbit(params: FamilyParams, *, policy: str, angle_deg: float, energy_hat: float):
    """(x̂_rel, ŷ, GR) of the conservative solver's fixed point at (k̂, angle, Ê), or None."""

    kw = {"phi0_deg": angle_deg} if policy == "aperture" else {"alpha0_deg": angle_deg}
    fp = conservative_fixed_point(params.k_hat, energy_hat=energy_hat, policy=policy, **kw)
    if fp.status != C.OK:
        return None
    return fp.x_rel_hat, fp.y_hat, fp.gr


def seed_from_conservative(params, policy, angle_deg, x_rel, y, gr):
    """(x̂_rel, ŷ, m, 0) from a conservative fixed point: m from one conservative step."""
    base = FamilyParams(params.k_hat, profile=params.profile, tau_hat=params.tau_hat)
    fm = FastMap(base, policy, angle_deg)
    status, _ = fm.raw(np.array([x_rel, y, gr, math.radians(angle_deg)]))
    if status != F.OK:
        return None
    z = np.array([x_rel, y, gr, fm.out[3]])
    c_hat = 0.0
    if params.epsilon != 0.0 or params.eta != 0.0:
        # first guess of the balancing damping on the conservative orbit: the actuator's
        # work per unit of lengthening over the damper's work per unit ĉ, both taken at
        # 1 % of the member's values so that the probe steps stay on the conservative orbit
        scale = 0.01
        drive = FastMap(
            params.replace(epsilon=scale * params.epsilon, eta=scale * params.eta, c_hat=0.0),
            policy,
            angle_deg,
        )
        probe = FastMap(base.replace(c_hat=scale), policy, angle_deg)
        if drive.raw(z)[0] == F.OK and probe.raw(z)[0] == F.OK and probe.account[1] < 0.0:
            c_hat = max(0.0, drive.account[0] / -probe.account[1])
        # the lengthened leg carries the body higher by about the rest-length change at the
        # LTP, at about the same compression
        sigma = F.section_progress(x_rel, y, z[3], params.vector())
        y = y + params.k_hat * params.epsilon * sigma
    return np.array([x_rel, y, z[3], c_hat])

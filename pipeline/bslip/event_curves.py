"""Two-parameter continuation of a located event: the boundary curve in a parameter plane.

A one-parameter branch (:mod:`pipeline.bslip.continuation`) locates where a test function
τ changes sign -- a fold, λ = −1, |λ| = 1, spiral ↔ node, the onset of flight, touch-down at
the CoM's apex, ψ = 1. Freeing a second parameter turns that point into a curve: the solutions
of the extended system

    G(u) = P(x̂_rel, ŷ; k̂, θ) − (x̂_rel, ŷ) = 0,   τ(u) = 0,

in u = (x̂_rel, ŷ, k̂, θ) at fixed Ê (θ the policy's angle, φ0 or α0, in radians), or in
u = (x̂_rel, ŷ, Ê, k̂, θ) with the extra row GR(x̂_rel, ŷ, Ê) − gr at fixed grounded-running
speed (the paper's (k̂, φ0, GR) view). This is the minimally extended system of the
fixed-point problem with the event's test function as the defining condition (Kuznetsov,
*Elements of Applied Bifurcation Theory*, ch. 10; the same events as Merker, Kaiser & Hermann
2015 for running, here by simple shooting on the compiled map). The curve is followed by
pseudo-arclength continuation: predictor along the unit null vector t of the Jacobian
(n − 1 rows, n columns), corrector by Newton on [F(u) = 0, t·(u − u_pred) = 0].

Derivatives
    DP (the (x̂_rel, ŷ) block of G) is exact (:func:`pipeline.bslip.variational.exact_jacobian`);
    the parameter (and energy) columns of G are central differences (step 1e-6 of each
    unknown's scale); the speed row is analytic; the τ row is a central difference of τ
    computed from the exact DP (τ of the stability events is a function of DP, so its
    gradient needs second derivatives of P). The corrector is a chord Newton: the Jacobian
    of the last accepted point is reused while the iteration contracts.

Tolerances
    The corrector stops at max|G| < ``tol`` (1e-10) and |τ|/s < ``tol`` with s the test
    function's scale at the seed (max(1, |det DP| + |tr DP|) for the stability events, 1
    otherwise); ``residual`` reports |τ|/s at every point. In the eigenvalues: for the fold
    and period doubling τ = (λ1 − c)(λ2 − c) with c = ±1, so the critical eigenvalue is within
    |τ|/|λ_other − c| of c -- about 1e-9 where the other eigenvalue is far from c, but up to
    √(|τ|) ≈ 1e-5 near a codimension-two point where both approach c (the λ = −1 curves
    running beside the spiral ↔ node curves); ``eigenvalue_residual`` reports it. For the
    other events |τ| itself is the residual (a leg length in l̂0, a speed in √(g l0), ψ).

Ends (statuses, never exceptions; each located to ``ds_min`` in arclength by halving the
step)

====================  =====================================================================
``closed``            the curve returned to its start (a closed curve, traced once)
``bounds``            it left the parameter rectangle (``k_bounds`` × ``angle_bounds``)
``left_domain``       the orbit stopped being grounded running: another event's test
                      function changed sign (flight onset, touch-down at the apex, ψ = 1) or
                      the event sequence changed; the message names which
``codimension_two``   the test function stopped being defined (a Neimark–Sacker curve ends
                      where the spiral pair becomes real: a strong resonance, λ1 = λ2 = ±1)
``step_too_small``    the corrector failed at ``ds_min`` (the map is undefined, e.g.
                      touch-down impossible, or not differentiable: a grazing event)
``singular``          the extended Jacobian lost rank (no unique tangent: a branch point)
``max_points``        the point cap was reached
``start_failed``      the seed did not converge onto the curve
====================  =====================================================================

Turning points of the curve (where k̂ or θ is extremal along it) are regular points of the
arclength parametrisation: they are passed and listed in ``turning_points``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pipeline.bslip import constants as C
from pipeline.bslip.continuation import TEST_NAMES, _speed, event_tests
from pipeline.bslip.fixed_point import eigenvalues_2x2
from pipeline.bslip.poincare import map_raw, resolve_policy, solver_option
from pipeline.bslip.variational import exact_jacobian

#: Events whose defining condition can be continued in two parameters (the test functions).
CONTINUABLE = TEST_NAMES
#: Test functions that bound the grounded-running domain: a curve ends where one changes sign.
DOMAIN_TESTS = ("flight_onset", "touchdown_apex", "psi_limit")
_GROUNDED_STEP = (C.EV_TOUCHDOWN, C.EV_TAKEOFF, C.EV_LTP)
_FLIGHT_STEP = (C.EV_LIFTOFF, C.EV_FLIGHT_TOUCHDOWN, C.EV_LTP)
_STABILITY = ("fold", "period_doubling", "neimark_sacker", "spiral_node")
#: Statuses of a curve end that are not failures of the method.
REGULAR_ENDS = ("closed", "bounds", "left_domain", "codimension_two", "max_points")


@dataclass
class EventCurve:
    """A traced event curve: its points in order of arclength and how each end was reached.

    Attributes
    ----------
    kind : str
        The event (:data:`CONTINUABLE`).
    policy : str
        "aperture" (the angle is φ0) or "attack" (α0).
    gr : float or None
        The fixed grounded-running speed (None: the curve is at fixed Ê, ``energy_hat``).
    k_hat, angle_deg, energy_hat, x_rel_hat, y_hat, speed : ndarray, shape (m,)
        The curve points: parameters, the fixed point at the LTP (dimensionless) and its GR.
    residual : ndarray, shape (m,)
        The defining condition's residual at each point, |τ|/s: the test function (as
        :func:`pipeline.bslip.continuation.event_tests`) over its scale s (module docstring).
    eigenvalue_residual : ndarray, shape (m,)
        For the stability events, the critical eigenvalues' distance from the condition:
        |λ − 1| (fold), |λ + 1| (period doubling), ||λ| − 1| (Neimark–Sacker), |λ1 − λ2|
        (spiral ↔ node: a double eigenvalue); NaN for the other events. Where the other
        eigenvalue is also near the critical value (a codimension-two point nearby) it
        grows as the square root of the residual.
    fixed_point_residual : ndarray, shape (m,)
        max |P(u) − u| at each point.
    ends : tuple of (str, str)
        (status, message) of the curve's start end and its finish end (:data:`REGULAR_ENDS`,
        "step_too_small", "singular", "start_failed").
    turning_points : list of (int, str)
        Indices where k̂ ("k_hat") or the angle ("angle") is extremal along the curve.
    evaluations : int
        Map evaluations spent (each with its exact DP).
    """

    kind: str
    policy: str
    gr: float | None
    k_hat: np.ndarray
    angle_deg: np.ndarray
    energy_hat: np.ndarray
    x_rel_hat: np.ndarray
    y_hat: np.ndarray
    speed: np.ndarray
    residual: np.ndarray
    eigenvalue_residual: np.ndarray
    fixed_point_residual: np.ndarray
    ends: tuple = (("", ""), ("", ""))
    turning_points: list = field(default_factory=list)
    evaluations: int = 0
    _problem: object = field(default=None, repr=False, compare=False)

    def __len__(self) -> int:
        return len(self.k_hat)

    @property
    def status(self) -> str:
        """ "ok" when both ends are regular (:data:`REGULAR_ENDS`), else the first failing end's status."""
        bad = [s for s, _ in self.ends if s not in REGULAR_ENDS]
        return "ok" if not bad and len(self) else (bad[0] if bad else "start_failed")


@dataclass
class _Eval:
    status: str
    F: np.ndarray | None = None
    J: np.ndarray | None = None
    tests: dict | None = None
    grounded: bool = False
    kinds: tuple = ()


class _Extended:
    """F(u) = [G; (GR − gr); τ/s] and its Jacobian, u = (x̂_rel, ŷ, [Ê,] k̂, θ)."""

    def __init__(self, kind, policy_code, energy_hat, gr, min_psi, map_options):
        self.kind = kind
        self.code = int(policy_code)
        self.energy_hat = float(energy_hat)
        self.gr = None if gr is None else float(gr)
        self.min_psi = float(min_psi)
        self.map_options = map_options
        self.scale = 1.0
        self.evaluations = 0
        self.tol = 1e-10

    @property
    def n(self):
        return 4 if self.gr is None else 5

    def unpack(self, u):
        energy = self.energy_hat if self.gr is None else float(u[2])
        return float(u[0]), float(u[1]), energy, float(u[-2]), float(u[-1])

    def evaluate(self, u) -> _Eval:
        x, y, energy, k, angle = self.unpack(u)
        self.evaluations += 1
        st, nxt, kinds, times, states = map_raw(
            x, y, energy_hat=energy, k_hat=k, policy_code=self.code, angle=angle,
            allow_flight=True, path="fast", **self.map_options,
        )  # fmt: skip
        if st != 0:
            return _Eval(f"map_failure: {C.STATUS_NAMES[st]}")
        kinds = tuple(int(v) for v in kinds)
        sj, J, _ = exact_jacobian(
            x, y, k_hat=k, energy_hat=energy, policy_code=self.code, angle=angle,
            **self.map_options,
        )  # fmt: skip
        if sj != 0:
            return _Eval("map not differentiable" if sj < 0 else C.STATUS_NAMES[sj])
        tests = event_tests(J, kinds, states, k_hat=k, x_rel_hat=x, y_hat=y, min_psi=self.min_psi)
        flying = kinds == _FLIGHT_STEP
        if flying:
            tests["flight_onset"] = _flight_extension(times, states)
        rows = [nxt[0] - x, nxt[1] - y]
        if self.gr is not None:
            rows.append(_speed(x, y, energy, k) - self.gr)
        rows.append(tests[self.kind] / self.scale)
        grounded = kinds == _GROUNDED_STEP or (flying and self.kind == "flight_onset")
        F = np.array(rows, dtype=float)
        if not np.all(np.isfinite(F)):
            return _Eval("test function undefined", J=J, tests=tests, grounded=grounded, kinds=kinds)  # fmt: skip
        return _Eval("ok", F, J, tests, grounded, kinds)

    def jacobian(self, u, at: _Eval):
        """The (n − 1) × n Jacobian at u (``at`` = the evaluation at u), or None."""
        n = self.n
        A = np.zeros((n - 1, n))
        A[:2, :2] = at.J - np.eye(2)
        for col in range(n):
            h = 1e-6 * (1.0 if col == n - 1 else max(1.0, abs(float(u[col]))))
            up = u.copy()
            um = u.copy()
            up[col] += h
            um[col] -= h
            ep, em = self.evaluate(up), self.evaluate(um)
            if ep.status != "ok" or em.status != "ok":
                return None
            d = (ep.F - em.F) / (2.0 * h)
            if col >= 2:
                A[:2, col] = d[:2]
            A[-1, col] = d[-1]
        if self.gr is not None:
            x, y, energy, k, _ = self.unpack(u)
            length = math.hypot(x, y)
            psi = k - length
            speed = _speed(x, y, energy, k)
            A[2, 0] = psi * x / length / speed
            A[2, 1] = (-1.0 + psi * y / length) / speed
            A[2, 2] = 1.0 / speed
            A[2, 3] = -psi / speed
            A[2, 4] = 0.0
        return A


def _flight_extension(times, states):
    """The flight-onset test continued beyond the onset: l̂' at lift-off × the flight's duration.

    On a grounded-running orbit the test is l̂ − l̂0 of the single-support leg at touch-down,
    ≈ l̂'·(t_TD − t_l̂=l̂0) < 0; beyond the onset the leg lifts off before the swing leg lands
    and the same first-order expression, l̂'(lift-off)·(t_flight TD − t_lift-off) > 0, continues
    it, so that the defining condition has a derivative on both sides of the curve (the
    map's own event sequence changes there).
    """
    x, y, u, v = states[0]
    rate = (x * u + y * v) / math.hypot(x, y)
    return float(rate * (times[1] - times[0]))


def _null_vector(A, previous=None):
    _, sv, vt = np.linalg.svd(A)
    t = vt[-1]
    if not np.all(np.isfinite(t)) or sv[-1] < 1e-12 * max(1.0, sv[0]):
        return None
    t = t / np.linalg.norm(t)
    if previous is not None and float(t @ previous) < 0.0:
        t = -t
    return t


def _correct(problem, u_pred, t, A, tol, max_iter):
    """Chord Newton on [F; t·(u − u_pred)] with the bordered matrix of A: (u, eval, its) or (None, reason, 0)."""
    M = np.vstack([A, t])
    u = u_pred.copy()
    previous = math.inf
    for it in range(max_iter):
        ev = problem.evaluate(u)
        if ev.status != "ok":
            return None, ev.status, 0
        size = float(np.max(np.abs(ev.F)))
        if size < tol and it > 0:
            return u, ev, it
        if size > previous and it > 1:
            return None, "corrector did not contract", 0
        previous = size
        rhs = -np.append(ev.F, float(t @ (u - u_pred)))
        try:
            du = np.linalg.solve(M, rhs)
        except np.linalg.LinAlgError:
            return None, "singular bordered system", 0
        u = u + du
        if not np.all(np.isfinite(u)):
            return None, "non-finite iterate", 0
    ev = problem.evaluate(u)
    if ev.status == "ok" and float(np.max(np.abs(ev.F))) < tol:
        return u, ev, max_iter
    return None, "corrector did not converge", 0


def _eigenvalue_residual(kind, J):
    """The critical eigenvalue's distance from its critical value (NaN for the other events)."""
    lam = eigenvalues_2x2(J)
    if kind == "fold":
        return float(min(abs(v - 1.0) for v in lam))
    if kind == "period_doubling":
        return float(min(abs(v + 1.0) for v in lam))
    if kind == "neimark_sacker":
        return float(abs(abs(lam[0]) - 1.0))
    if kind == "spiral_node":
        return float(abs(lam[0] - lam[1]))
    return math.nan


def _stop_reason(problem, ev, u, k_bounds, angle_bounds, inside_sign):
    """Why the corrected point ``u`` may not join the curve (None: it may)."""
    _, _, _, k, angle = problem.unpack(u)
    if not (k_bounds[0] <= k <= k_bounds[1] and angle_bounds[0] <= angle <= angle_bounds[1]):
        return "bounds", f"left the parameter range at k_hat {k:.6g}, angle {math.degrees(angle):.6g} deg"  # fmt: skip
    if not ev.grounded:
        names = "->".join(C.EVENT_NAMES[v] for v in ev.kinds)
        return "left_domain", f"event sequence changed to {names}"
    for name in DOMAIN_TESTS:
        if name == problem.kind:
            continue
        value = ev.tests[name]
        if not math.isfinite(value):
            continue
        if inside_sign.get(name) is None:
            inside_sign[name] = bool(value > 0)
        elif (value > 0) != inside_sign[name]:
            return "left_domain", f"crossed {name}"
    return None


def _march(problem, u0, ev0, A0, t0, *, k_bounds, angle_bounds, ds, ds_min, ds_max, max_points, tol, max_corrector, inside_sign):  # fmt: skip
    """Follow the curve from u0 along t0: (points [(u, eval)], (status, message))."""
    points = [(u0, ev0)]
    u, A, t = u0, A0, t0
    step = ds
    while len(points) < max_points:
        u_new, ev, its = _correct(problem, u + step * t, t, A, tol, max_corrector)
        reason = None
        if u_new is None:
            reason = ("codimension_two", f"{problem.kind} test function undefined") if ev == "test function undefined" else ("step_too_small", ev)  # fmt: skip
        else:
            reason = _stop_reason(problem, ev, u_new, k_bounds, angle_bounds, inside_sign)
        if reason is not None:
            if step > ds_min:
                step = max(ds_min, 0.5 * step)
                continue
            return points, reason
        A_new = problem.jacobian(u_new, ev)
        if A_new is None:
            if step > ds_min:
                step = max(ds_min, 0.5 * step)
                continue
            return points, ("step_too_small", "Jacobian not defined beside the curve")
        t_new = _null_vector(A_new, t)
        if t_new is None:
            return points, ("singular", "the extended Jacobian lost rank (a branch point)")
        points.append((u_new, ev))
        if len(points) > 8 and np.linalg.norm(u_new - u0) < 0.75 * step:
            return points, ("closed", "returned to the start")
        u, A, t = u_new, A_new, t_new
        step = min(ds_max, 1.3 * step) if its <= 2 else step
    return points, ("max_points", f"{max_points} points")


def trace_event_curve(
    kind: str,
    *,
    k_hat: float,
    angle_deg: float,
    y_hat: float,
    x_rel_hat: float = 0.0,
    energy_hat: float,
    gr: float | None = None,
    policy: str = "aperture",
    k_bounds=(2.0, 10.0),
    angle_bounds=(45.0, 80.0),
    ds: float = 0.005,
    ds_min: float = 1e-5,
    ds_max: float = 0.03,
    max_points: int = 2000,
    tol: float = 1e-10,
    max_corrector: int = 8,
    min_psi: float | None = None,
    **map_options,
) -> EventCurve:
    """Trace the curve of one event through a seed point, both ways, in the (k̂, angle) plane.

    Parameters
    ----------
    kind : str
        The event (:data:`CONTINUABLE`: "fold", "period_doubling", "neimark_sacker",
        "spiral_node", "flight_onset", "touchdown_apex", "psi_limit").
    k_hat, angle_deg, y_hat, x_rel_hat : float
        The seed: a located event of a one-parameter branch (e.g. a
        :class:`pipeline.bslip.continuation.BranchEvent`), or any point near the curve;
        the angle (φ0 or α0) in degrees, the fixed point at the LTP dimensionless.
    energy_hat : float
        The slice's energy (at fixed ``gr``: the seed orbit's energy, then an unknown).
    gr : float, optional
        Trace at this fixed grounded-running speed instead of at fixed Ê.
    policy : {"aperture", "attack"}
        The swing-leg policy (the angle is φ0 or α0).
    k_bounds, angle_bounds : tuple of float
        The parameter rectangle (angle in degrees); the curve ends where it leaves it.
    ds, ds_min, ds_max : float
        First, smallest and largest arclength step in u (k̂ and Ê in their units, the angle in
        radians, the fixed point in leg lengths).
    max_points, tol, max_corrector : int, float, int
        Points per direction, corrector tolerance (see the module docstring), iterations.
    min_psi : float, optional
        Condition I's bound on ψ (default ``[solver] min_psi``).
    **map_options
        The compiled map's options (``rtol``, ``atol``, ...; ``[solver]`` defaults).

    Returns
    -------
    EventCurve
        The points from one end to the other, the residuals, and both ends' statuses.
    """
    if kind not in CONTINUABLE:
        raise ValueError(f"kind must be one of {CONTINUABLE}; got {kind!r}")
    code, _, _ = resolve_policy(policy, *((angle_deg, None) if policy == "aperture" else (None, angle_deg)))  # fmt: skip
    problem = _Extended(kind, code, energy_hat, gr, solver_option("min_psi", min_psi), map_options)
    problem.tol = float(tol)
    angle = math.radians(angle_deg)
    mid = [] if gr is None else [float(energy_hat)]
    u = np.array([float(x_rel_hat), float(y_hat), *mid, float(k_hat), angle])
    k_b = tuple(map(float, k_bounds))
    a_b = (math.radians(angle_bounds[0]), math.radians(angle_bounds[1]))

    def empty(message):
        return _curve(problem, policy, [], (("start_failed", message), ("start_failed", message)))

    ev = problem.evaluate(u)
    if ev.status != "ok":
        return empty(f"seed: {ev.status}")
    if kind in _STABILITY:
        tr_ = float(np.trace(ev.J))
        problem.scale = max(1.0, abs(float(np.linalg.det(ev.J))) + abs(tr_))
        ev = problem.evaluate(u)
    # onto the curve: Newton in the hyperplane through the seed normal to the curve's tangent
    A = problem.jacobian(u, ev)
    t = _null_vector(A) if A is not None else None
    if t is None:
        return empty("seed: the extended Jacobian is singular or not defined")
    corrected, ev, _ = _correct(problem, u, t, A, tol, max_corrector)
    if corrected is None:
        return empty(f"seed: {ev}")
    u = corrected
    A = problem.jacobian(u, ev)
    t = _null_vector(A) if A is not None else None
    if t is None:
        return empty("seed: the extended Jacobian is singular on the curve")
    # the side of each domain edge the curve starts on (set where the test is first defined)
    inside_sign = {n: bool(ev.tests[n] > 0) for n in DOMAIN_TESTS if math.isfinite(ev.tests[n])}
    if not ev.grounded:
        return empty("seed: not a grounded-running orbit")
    options = {
        "k_bounds": k_b, "angle_bounds": a_b, "ds": ds, "ds_min": ds_min, "ds_max": ds_max,
        "max_points": max_points, "tol": tol, "max_corrector": max_corrector,
        "inside_sign": dict(inside_sign),
    }  # fmt: skip
    forward, end_forward = _march(problem, u, ev, A, t, **options)
    if end_forward[0] == "closed":
        return _curve(problem, policy, forward, (end_forward, end_forward))
    options["inside_sign"] = dict(inside_sign)
    backward, end_backward = _march(problem, u, ev, A, -t, **options)
    points = backward[::-1] + forward[1:]
    return _curve(problem, policy, points, (end_backward, end_forward))


def _curve(problem, policy, points, ends):
    rows = []
    for u, ev in points:
        x, y, energy, k, angle = problem.unpack(u)
        rows.append(
            (
                k, math.degrees(angle), energy, x, y, _speed(x, y, energy, k), abs(float(ev.F[-1])),
                _eigenvalue_residual(problem.kind, ev.J), float(np.max(np.abs(ev.F[: 2]))),
            )
        )  # fmt: skip
    cols = np.array(rows, dtype=float).reshape(-1, 9).T
    turning = []
    for name, col in (("k_hat", cols[0]), ("angle", cols[1])):
        d = np.diff(col)
        for i in np.flatnonzero(d[:-1] * d[1:] < 0.0):
            turning.append((int(i + 1), name))
    return EventCurve(
        kind=problem.kind, policy=policy, gr=problem.gr, k_hat=cols[0], angle_deg=cols[1],
        energy_hat=cols[2], x_rel_hat=cols[3], y_hat=cols[4], speed=cols[5], residual=cols[6],
        eigenvalue_residual=cols[7], fixed_point_residual=cols[8], ends=tuple(ends), turning_points=sorted(turning),
        evaluations=problem.evaluations, _problem=problem,
    )  # fmt: skip


def curve_crossings(curve: EventCurve, *, parameter: str, values) -> list[dict]:
    """Where the curve crosses the lines ``parameter`` = value, solved exactly there.

    Between two consecutive curve points on either side of a line the crossing is corrected
    by Newton on [F(u) = 0, (u − line) · e = 0] (e the parameter's unit vector), from the
    linear interpolation: the point of the extended system on that line, to the corrector's
    tolerance. Used to compare a traced curve with the one-parameter branches along grid lines.

    Parameters
    ----------
    curve : EventCurve
        A curve from :func:`trace_event_curve`.
    parameter : {"k_hat", "angle"}
        The line's parameter (the angle in degrees).
    values : array_like
        The lines.

    Returns
    -------
    list of dict
        One per crossing: ``line`` (the value), ``k_hat``, ``angle_deg``, ``y_hat``,
        ``energy_hat``, ``status`` ("ok" or why the correction failed: then the interpolated
        point).
    """
    problem = curve._problem
    if problem is None or len(curve) < 2:
        return []
    column = curve.k_hat if parameter == "k_hat" else curve.angle_deg
    n = problem.n
    mid = (lambda i: []) if problem.gr is None else (lambda i: [curve.energy_hat[i]])
    out = []
    for value in np.atleast_1d(np.asarray(values, dtype=float)):
        side = column - value
        for i in np.flatnonzero(side[:-1] * side[1:] < 0.0):
            f = side[i] / (side[i] - side[i + 1])
            us = [
                np.array([curve.x_rel_hat[j], curve.y_hat[j], *mid(j), curve.k_hat[j], math.radians(curve.angle_deg[j])])
                for j in (i, i + 1)
            ]  # fmt: skip
            guess = us[0] + f * (us[1] - us[0])
            e = np.zeros(n)
            e[-2 if parameter == "k_hat" else -1] = 1.0
            target = guess.copy()
            target[-2 if parameter == "k_hat" else -1] = value if parameter == "k_hat" else math.radians(value)  # fmt: skip
            status = "ok"
            ev = problem.evaluate(guess)
            A = problem.jacobian(guess, ev) if ev.status == "ok" else None
            u = None
            if A is not None:
                u, info, _ = _correct(problem, target, e, A, problem.tol, 12)
                status = "ok" if u is not None else info
            else:
                status = ev.status
            if u is None:
                u = target
            _, y, energy, k, angle = problem.unpack(u)
            out.append({
                "line": float(value), "k_hat": k, "angle_deg": math.degrees(angle), "y_hat": y,
                "energy_hat": energy, "status": status,
            })  # fmt: skip
    return out

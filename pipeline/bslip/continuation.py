"""Pseudo-arclength continuation of fixed-point branches and the events that bound them.

A branch is a curve u(σ) = (x̂_rel*, ŷ*, p) of fixed points G(u) = P(x̂_rel, ŷ; p) − (x̂_rel, ŷ)
= 0 in one parameter p: k̂, the policy's angle (φ0 or α0, in radians internally) or Ê. At
fixed grounded-running speed (``gr``) the energy joins the unknowns, u = (x̂_rel*, ŷ*, Ê, p),
and G gains the row GR(x̂_rel, ŷ, Ê) − gr (the paper's (k̂, φ0, GR) view, Fig. 4).
Each step predicts along the unit tangent t (the null vector of the Jacobian
[DP − I | ∂P/∂p], with the energy column and the speed row at fixed GR) and corrects by Newton on the bordered system
[G(u) = 0, t·(u − u_pred) = 0]. DP is exact (:mod:`pipeline.bslip.variational`); ∂P/∂p is a
central difference (step 1e-6 of the parameter's scale). Step control: the arclength step
halves when the corrector does not converge in ``max_corrector`` iterations or a point is
not a grounded-running fixed point, grows by 1.3 after a corrector that needed <= 2
iterations, within [``ds_min``, ``ds_max``].

Events (test functions evaluated at every branch point; a sign change between neighbours
is located by the secant method on the test function along the arclength, to 1e-9 in σ):

========================  ===========================  ==========================================
event                     test function                meaning
========================  ===========================  ==========================================
``fold``                  det(DP − I)                  λ = 1: two fixed points meet (turning point)
``period_doubling``       det(DP + I)                  λ = −1
``neimark_sacker``        det(DP) − 1 (complex pair)   |λ| = 1 of a spiral: stable ↔ unstable
``spiral_node``           tr(DP)²/4 − det(DP)          complex ↔ real eigenvalues
``flight_onset``          l − l0 at touch-down         the stance leg reaches its rest length
``touchdown_apex``        ŷ' at touch-down             the CoM no longer rises at touch-down
``psi_limit``             ψ − ψ_min                    condition I (ψ > 1) fails
========================  ===========================  ==========================================

``flight_onset``, ``touchdown_apex`` and ``psi_limit`` end the grounded-running branch
(beyond them the orbit is not grounded running); the branch also ends where the map
stops being defined (``map_failure``: e.g. touch-down impossible), at the parameter bounds,
or after ``max_points``. Folds are passed: the branch turns and continues on the other
fixed point.

Where a corrected point's event sequence is no longer touch-down → take-off → LTP (a lift-off
inside single support, a second touch-down, ...), the step halves down to ``ds_min`` and the
branch ends there with an event named after the change (``flight_onset`` if the new sequence
has a lift-off, else ``sequence_change``): such boundaries are located to ``ds_min`` in
arclength.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pipeline.bslip import constants as C
from pipeline.bslip.fixed_point import classify_stability, eigenvalues_2x2
from pipeline.bslip.poincare import map_raw, resolve_policy, solver_option
from pipeline.bslip.variational import exact_jacobian

PARAMETERS = ("k_hat", "angle", "energy_hat")
#: Events that end a grounded-running branch.
TERMINAL_EVENTS = ("flight_onset", "touchdown_apex", "psi_limit", "sequence_change")
TEST_NAMES = (
    "fold",
    "period_doubling",
    "neimark_sacker",
    "spiral_node",
    "flight_onset",
    "touchdown_apex",
    "psi_limit",
)


@dataclass(frozen=True)
class BranchPoint:
    """One fixed point on a branch.

    Attributes
    ----------
    x_rel_hat, y_hat : float
        The fixed point at the LTP.
    value : float
        The continuation parameter (k̂, the angle in degrees, or Ê).
    eigenvalues : tuple of complex
    stability : str
    tests : dict
        Test function values (:data:`TEST_NAMES`).
    energy_hat : float
        The orbit's energy (varies along a branch at fixed GR).
    """

    x_rel_hat: float
    y_hat: float
    value: float
    eigenvalues: tuple
    stability: str
    tests: dict
    energy_hat: float = math.nan


@dataclass(frozen=True)
class BranchEvent:
    """A located event: its kind, the parameter value and the fixed point there."""

    kind: str
    value: float
    x_rel_hat: float
    y_hat: float
    test_value: float
    energy_hat: float = math.nan


@dataclass
class Branch:
    """A continued branch: its points (in order of arclength), located events, how it ended."""

    parameter: str
    points: list = field(default_factory=list)
    events: list = field(default_factory=list)
    end: str = ""

    def values(self):
        """The continuation parameter at each point of the branch."""
        return np.array([p.value for p in self.points])

    def y_hats(self):
        """The fixed point's ŷ* (dimensionless LTP height) at each point of the branch."""
        return np.array([p.y_hat for p in self.points])


class _Problem:
    """G(u) and its derivatives, u = (x̂_rel, ŷ, p), or (x̂_rel, ŷ, Ê, p) at fixed GR.

    At fixed GR the energy is an unknown and G has the third row GR(x̂_rel, ŷ, Ê) − gr, the
    speed at the LTP from the energy (``fast.ltp_speed``), so that the branch keeps the speed.
    """

    def __init__(self, k_hat, energy_hat, policy_code, angle, parameter, map_options, min_psi, gr=None):  # fmt: skip
        self.base = {"k_hat": float(k_hat), "energy_hat": float(energy_hat), "angle": float(angle)}
        self.code = int(policy_code)
        self.parameter = parameter
        # the [solver] defaults looked up once per branch, not at every one of its map evaluations
        self.map_options = {
            **map_options,
            **{
                key: solver_option(name, map_options.get(key))
                for key, name in _MAP_OPTION_SETTINGS.items()
            },
        }
        self.min_psi = min_psi
        self.gr = None if gr is None else float(gr)
        self.p_step = 1e-6 * (1.0 if parameter == "angle" else max(1.0, self.base[parameter]))
        # the last point evaluated by residual(): the branch asks again for the point its
        # corrector has just converged on
        self._last_key = None
        self._last_residual = None

    def params(self, u):
        d = dict(self.base)
        d[self.parameter] = float(u[-1])
        if self.gr is not None:
            d["energy_hat"] = float(u[2])
        return d

    def residual(self, u):
        """(status, G(u), the step's event kinds, their states); the same u twice is evaluated once."""
        key = u.tobytes()
        if key != self._last_key:
            self._last_residual = self._evaluate(u)
            self._last_key = key
        return self._last_residual

    def _evaluate(self, u):
        d = self.params(u)
        st, nxt, kinds, _, states = map_raw(
            u[0], u[1], energy_hat=d["energy_hat"], k_hat=d["k_hat"], policy_code=self.code,
            angle=d["angle"], allow_flight=True, path="fast", **self.map_options,
        )  # fmt: skip
        if st != 0:
            return st, None, None, None
        g = [nxt[0] - u[0], nxt[1] - u[1]]
        if self.gr is not None:
            g.append(_speed(u[0], u[1], d["energy_hat"], d["k_hat"]) - self.gr)
        return 0, np.array(g), kinds.tolist(), states

    def jacobian(self, u):
        """(status, DP (2, 2), the Jacobian of G (n − 1, n) with DP − I in its first block)."""
        d = self.params(u)
        st, J, _ = exact_jacobian(
            u[0], u[1], k_hat=d["k_hat"], energy_hat=d["energy_hat"], policy_code=self.code,
            angle=d["angle"], **self.map_options,
        )  # fmt: skip
        if st != 0:
            return st, None, None
        n = len(u)
        A = np.zeros((n - 1, n))
        A[:2, :2] = J - np.eye(2)
        # the other columns (energy at fixed GR, the parameter) by central differences
        for col in range(2, n):
            h = self.p_step if col == n - 1 else 1e-6 * max(1.0, abs(u[col]))
            up = u.copy()
            um = u.copy()
            up[col] += h
            um[col] -= h
            sp, gp, _, _ = self._evaluate(up)
            sm, gm, _, _ = self._evaluate(um)
            if sp != 0 or sm != 0:
                return sp or sm, None, None
            A[:2, col] = (gp[:2] - gm[:2]) / (2.0 * h)
        if self.gr is not None:
            k, e = d["k_hat"], d["energy_hat"]
            length = math.hypot(u[0], u[1])
            psi = k - length
            speed = _speed(u[0], u[1], e, k)
            A[2, 0] = psi * u[0] / length / speed
            A[2, 1] = (-1.0 + psi * u[1] / length) / speed
            A[2, 2] = 1.0 / speed
            A[2, 3] = -psi / speed if self.parameter == "k_hat" else 0.0
        return 0, J, A


#: The map's keyword options (:func:`pipeline.bslip.poincare.map_raw`, as
#: :func:`pipeline.bslip.variational.exact_jacobian`) and the ``[solver]`` settings they default to.
_MAP_OPTION_SETTINGS = {
    "rtol": "fast_rtol",
    "atol": "fast_atol",
    "max_step_time": "max_step_time",
    "max_steps": "max_integrator_steps",
    "max_events": "max_events",
    "max_step_size": "max_step_size",
}


def _speed(x_rel, y, energy, k_hat):
    """GR at the LTP from the energy (NaN where the kinetic energy is negative)."""
    kinetic = energy - y - 0.5 * (k_hat - math.hypot(x_rel, y)) ** 2
    return math.sqrt(2.0 * kinetic) if kinetic > 0.0 else math.nan


def _tangent(A, previous=None):
    """Unit null vector of A (n − 1, n), oriented along ``previous``."""
    _, sv, vt = np.linalg.svd(A)
    t = vt[-1]
    if not np.all(np.isfinite(t)) or (len(sv) and sv[-1] < 1e-14 * max(1.0, sv[0])):
        # a rank-deficient Jacobian (a branch point) has no unique tangent
        return None
    t = t / np.linalg.norm(t)
    if previous is not None and float(t @ previous) < 0.0:
        t = -t
    return t


def _correct(problem, u_pred, t, tol, max_iter):
    """Newton on [G(u); t·(u − u_pred)] = 0: (u, iterations) or (None, reason)."""
    u = u_pred.copy()
    for it in range(max_iter):
        st, g, _, _ = problem.residual(u)
        if st != 0:
            return None, C.STATUS_NAMES[st]
        if not np.all(np.isfinite(g)):
            return None, "speed not defined (negative kinetic energy)"
        if np.max(np.abs(g)) < tol and it > 0:
            return u, it
        st, _, A = problem.jacobian(u)
        if st != 0:
            return None, "map not differentiable" if st < 0 else C.STATUS_NAMES[st]
        M = np.vstack([A, t])
        rhs = -np.append(g, float(t @ (u - u_pred)))
        try:
            du = np.linalg.solve(M, rhs)
        except np.linalg.LinAlgError:
            return None, "singular bordered system"
        u = u + du
        if not np.all(np.isfinite(u)):
            return None, "non-finite iterate"
        if np.max(np.abs(du)) < 1e-3 * tol:
            st, g, _, _ = problem.residual(u)
            if st == 0 and np.max(np.abs(g)) < tol:
                return u, it + 1
    return None, "corrector did not converge"


def event_tests(J, kinds, states, *, k_hat, x_rel_hat, y_hat, min_psi) -> dict:
    """The event test functions (:data:`TEST_NAMES`) at a fixed point.

    Parameters
    ----------
    J : ndarray, shape (2, 2)
        DP at the fixed point.
    kinds, states : sequence
        The step's event kinds and event states (as :func:`pipeline.bslip.poincare.map_raw`).
    k_hat, x_rel_hat, y_hat, min_psi : float
        Stiffness, the fixed point at the LTP and condition I's bound on ψ.

    Returns
    -------
    dict
        Test name -> value; each changes sign at its event (NaN where undefined:
        ``neimark_sacker`` for real eigenvalues, the touch-down tests without a touch-down).

    Notes
    -----
    ``flight_onset`` is l̂ − l̂0 of the single-support leg at touch-down (< 0 on a
    grounded-running orbit): from the LTP that leg lengthens until touch-down (and, by
    symmetry, shortens from take-off to the LTP), so its longest length in single support is
    at the phase's end; it reaches l̂0 where touch-down and take-off coincide and a flight
    phase begins. A lift-off inside single support (the leg's length not monotone) changes
    the event sequence instead.
    """
    tr_ = float(J[0, 0] + J[1, 1])
    det = float(J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0])
    complex_pair = tr_ * tr_ / 4.0 - det < 0.0
    touchdown = bool(len(kinds)) and kinds[0] == C.EV_TOUCHDOWN
    return {
        "fold": det - tr_ + 1.0,
        "period_doubling": det + tr_ + 1.0,
        "neimark_sacker": det - 1.0 if complex_pair else math.nan,
        "spiral_node": tr_ * tr_ / 4.0 - det,
        "flight_onset": float(math.hypot(states[0][0], states[0][1]) - k_hat)
        if touchdown
        else math.nan,
        "touchdown_apex": float(states[0][3]) if touchdown else math.nan,
        "psi_limit": k_hat - math.hypot(x_rel_hat, y_hat) - min_psi,
    }


def _point(problem, u, kinds, states, J):
    lam = eigenvalues_2x2(J)
    d = problem.params(u)
    tests = event_tests(
        J, kinds, states, k_hat=d["k_hat"], x_rel_hat=float(u[0]), y_hat=float(u[1]),
        min_psi=problem.min_psi,
    )  # fmt: skip
    value = math.degrees(u[-1]) if problem.parameter == "angle" else float(u[-1])
    return BranchPoint(
        x_rel_hat=float(u[0]), y_hat=float(u[1]), value=value, eigenvalues=lam,
        stability=classify_stability(lam), tests=tests, energy_hat=d["energy_hat"],
    )  # fmt: skip


def _grounded(kinds):
    return kinds == [C.EV_TOUCHDOWN, C.EV_TAKEOFF, C.EV_LTP]


def continue_branch(
    k_hat,
    *,
    energy_hat,
    parameter,
    start,
    bounds,
    policy="aperture",
    phi0_deg=None,
    alpha0_deg=None,
    direction=1,
    ds=0.01,
    ds_min=1e-5,
    ds_max=0.02,
    max_points=400,
    tol=1e-10,
    max_corrector=6,
    min_psi=None,
    locate=True,
    gr=None,
    **map_options,
) -> Branch:
    """Continue the fixed point ``start`` = (x̂_rel*, ŷ*) in one parameter and locate its events.

    Parameters
    ----------
    k_hat, energy_hat : float
        The fixed parameters (the continued one starts at its value here).
    parameter : {"k_hat", "angle", "energy_hat"}
        The continuation parameter; "angle" is φ0 or α0 of the policy (degrees at the edge).
    start : tuple of float
        A fixed point at the start parameters (e.g. from :func:`fixed_point`).
    bounds : tuple of float
        The parameter interval (degrees for the angle); the branch ends at its edges.
    policy, phi0_deg, alpha0_deg :
        As :func:`pipeline.bslip.fixed_point.fixed_point`.
    direction : {1, -1}
        Initial direction of the parameter.
    ds, ds_min, ds_max : float
        Initial, smallest and largest arclength step in (x̂_rel, ŷ, p) (p in its units, the
        angle in radians).
    max_points, tol, max_corrector : int, float, int
        Branch length cap, corrector tolerance on |G| and its iteration cap.
    locate : bool or collection of str
        Locate the events (else only the test functions at the points), or only those of
        these names (:data:`TEST_NAMES`; the others get the linear estimate between the two
        branch points, with ``test_value`` NaN).
    gr : float, optional
        Continue at this fixed grounded-running speed: the energy becomes an unknown
        (``energy_hat`` is its start value, e.g. the start fixed point's), and ``parameter``
        is "k_hat" or "angle".

    Returns
    -------
    Branch
        Points, events (located :class:`BranchEvent`), and ``end``: "bounds", "max_points",
        a terminal event name, or why the corrector failed at ``ds_min`` (e.g. "map_failure:
        touchdown_impossible").
    """
    code, angle, _ = resolve_policy(policy, phi0_deg, alpha0_deg)
    if parameter not in PARAMETERS:
        raise ValueError(f"parameter must be one of {PARAMETERS}")
    if gr is not None and parameter == "energy_hat":
        raise ValueError("at fixed GR the energy is not a free parameter")
    problem = _Problem(
        k_hat, energy_hat, code, angle, parameter, map_options, solver_option("min_psi", min_psi),
        gr=gr,
    )  # fmt: skip
    located = TEST_NAMES if locate is True else tuple(locate or ())
    lo, hi = bounds
    if parameter == "angle":
        lo, hi = math.radians(lo), math.radians(hi)
    branch = Branch(parameter=parameter)
    middle = [] if gr is None else [float(energy_hat)]
    u = np.array([float(start[0]), float(start[1]), *middle, problem.base[parameter]])
    t_prev = np.zeros(len(u))
    t_prev[-1] = float(np.sign(direction) or 1.0)
    u, it = _correct(problem, u, t_prev, tol, max_corrector)
    if u is None:
        branch.end = f"start not converged: {it}"
        return branch
    st, J, A = problem.jacobian(u)
    _, _, kinds, states = problem.residual(u)
    if st != 0 or not _grounded(kinds):
        branch.end = "start is not a grounded-running fixed point"
        return branch
    t = _tangent(A, t_prev)
    branch.points.append(_point(problem, u, kinds, states, J))
    step = ds
    while len(branch.points) < max_points:
        if not lo <= u[-1] <= hi:
            branch.end = "bounds"
            break
        u_new, info = _correct(problem, u + step * t, t, tol, max_corrector)
        kinds_new = None
        if u_new is not None:
            st, J_new, A_new = problem.jacobian(u_new)
            _, _, kinds_new, states_new = problem.residual(u_new)
            if st != 0:
                u_new, info = None, "map not differentiable"
        if u_new is None or (kinds_new is not None and not _grounded(kinds_new) and step > ds_min):
            if step <= ds_min:
                branch.end = f"map_failure: {info}"
                break
            step = max(ds_min, 0.5 * step)
            continue
        if not _grounded(kinds_new):
            name = "flight_onset" if C.EV_LIFTOFF in kinds_new else "sequence_change"
            last = branch.points[-1]
            branch.events.append(
                BranchEvent(name, last.value, last.x_rel_hat, last.y_hat, math.nan, last.energy_hat)
            )
            branch.end = name + ": " + "->".join(C.EVENT_NAMES[k] for k in kinds_new)
            break
        t_new = _tangent(A_new, t)
        if t_new is None:
            branch.end = "singular tangent"
            break
        p_new = _point(problem, u_new, kinds_new, states_new, J_new)
        prev = branch.points[-1]
        terminal = None
        for name in TEST_NAMES:
            a, b = prev.tests[name], p_new.tests[name]
            if not (math.isfinite(a) and math.isfinite(b)) or (a > 0) == (b > 0):
                continue
            event = None
            if name in located:
                event = _locate(problem, u, t, step, name, a, b, tol, max_corrector)
            if event is None:
                f = a / (a - b)
                value = prev.value + f * (p_new.value - prev.value)
                y = prev.y_hat + f * (p_new.y_hat - prev.y_hat)
                event = BranchEvent(name, value, 0.0, y, math.nan, p_new.energy_hat)
            branch.events.append(event)
            if name in TERMINAL_EVENTS:
                terminal = name
        if terminal:
            branch.end = terminal
            break
        branch.points.append(p_new)
        u, t = u_new, t_new
        step = min(ds_max, step * 1.3) if info <= 2 else step
    else:
        branch.end = "max_points"
    return branch


def _locate(problem, u0, t0, step, name, fa, fb, tol, max_corrector):
    """Secant (Illinois) on the test function along the arclength between u0 and u0 + step·t0."""
    a, b = 0.0, step
    best = None
    side = 0
    for _ in range(40):
        c = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
        if not (min(a, b) < c < max(a, b)):
            c = 0.5 * (a + b)
        u, _ = _correct(problem, u0 + c * t0, t0, tol, max_corrector)
        if u is None:
            return best
        st, J, _ = problem.jacobian(u)
        _, _, kinds, states = problem.residual(u)
        if st != 0 or not kinds:
            return best
        fc = _point(problem, u, kinds, states, J).tests[name]
        if not math.isfinite(fc):
            return best
        value = math.degrees(u[-1]) if problem.parameter == "angle" else float(u[-1])
        best = BranchEvent(
            name, value, float(u[0]), float(u[1]), float(fc), problem.params(u)["energy_hat"]
        )
        if fc == 0.0 or abs(b - a) < 1e-9:
            break
        if (fc > 0) == (fb > 0):
            b, fb = c, fc
            if side == -1:
                fa *= 0.5
            side = -1
        else:
            a, fa = c, fc
            if side == 1:
                fb *= 0.5
            side = 1
    return best

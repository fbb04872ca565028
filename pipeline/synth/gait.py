"""A dimensional BSLIP gait: the exact CoM, feet and leg forces the synthetic bird follows.

The gait is the paper's bipedal spring-loaded inverted pendulum (section 2.2, eqs. 1–4),
integrated in its dimensionless form (units T = 1/ω0, L = g/ω0², force m·g) and
converted to SI for a bird of mass m and natural frequency ω0. It starts at a
symmetric fixed point of the Poincaré map found by the solver
(:func:`pipeline.bslip.fixed_point.fixed_point_at_gr`), so the grounded run is
steady; the trajectory itself is integrated here with
:func:`scipy.integrate.solve_ivp` (DOP853, rtol 1e-11) with dense output, because
the synthetic trials need the signals at arbitrary times and, for the ``--fail``
variants, hybrid sequences the fixed-point solver does not offer (a rest length that
changes during push-off, flight phases under a fixed angle of attack, walking).
That this independent integration closes the solver's fixed point after one step is
tested (``tests/synth/test_gait.py``), so the two paths check each other.

Conventions (as :mod:`pipeline.bslip`): x forward, y up, feet on the ground y = 0;
the stance leg's angle α = π − atan2(y, x − x_F) with the ground on the forward side
(90° at midstance, above 90° once the foot is behind the CoM); under the fixed
aperture policy the swing leg is held φ0 ahead of the stance leg, at α − φ0, and
touches down when its foot reaches the ground, ŷ = l̂0 sin(α − φ0) (section 2.3.1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pipeline.bslip.constants import GRAVITY_M_S2

#: Integration tolerances of the gait (dimensionless state).
RTOL = 1e-11
ATOL = 1e-12

SINGLE = "single"
DOUBLE = "double"
FLIGHT = "flight"


@dataclass(frozen=True)
class GaitModel:
    """What drives one synthetic gait (dimensionless where hatted).

    Attributes
    ----------
    k_hat : float
        Dimensionless stiffness = leg rest length l̂0 (section 2.2).
    policy : str
        ``"aperture"`` (fixed φ0, the quails' policy), ``"attack"`` (fixed α0; touch-down
        when the CoM falls to ŷ = l̂0 sin α0, used by the walking variant) or
        ``"running"`` (fixed α0 from flight, no touch-down from single support; the aerial
        variant).
    angle_deg : float
        φ0 for ``"aperture"``, α0 for ``"attack"`` / ``"running"`` (deg).
    start_state : tuple of float
        (x̂, ŷ, x̂', ŷ') at t = 0, in single support on a foot at x̂ = 0
        (or in flight for ``"running"`` when ``start_in_flight``).
    push_foot : int or None
        Index of the foot (0 = the start foot) whose rest length changes while it is the
        hind leg of a double support (the ``speed_change`` variant), or None.
    push_fraction : float
        Relative change of that rest length, reached ``push_time_hat`` after the double
        support began (negative: the leg shortens and the bird loses energy).
    push_time_hat : float
        Dimensionless duration of the rest-length ramp.
    propulsion : float
        Each leg in contact also pushes horizontally with ``propulsion`` times its spring
        force's magnitude (a hip torque; the ``speed_change`` variant accelerates or brakes
        steadily with it); 0 for the pure BSLIP.
    propulsion_feet : tuple of int
        The feet whose legs push so (empty: every foot).
    start_in_flight : bool
        The running variant starts at a flight apex.
    lengthening, damping_hat : float
        The BSLIP family's leg (docs/bslip_family.md, angle law): every leg's rest length grows
        from l̂0 at its touch-down to (1 + ``lengthening``) l̂0 at the mirror angle, with a damper
        ĉ = ``damping_hat`` in parallel; a leg leaves the ground where its force falls to zero.
        0, 0: the conservative BSLIP.
    start_td_angle_deg : float
        Touch-down angle of the start foot's leg (for the lengthening law).
    """

    k_hat: float
    policy: str
    angle_deg: float
    start_state: tuple
    push_foot: int | None = None
    push_fraction: float = 0.0
    push_time_hat: float = 0.5
    propulsion: float = 0.0
    propulsion_feet: tuple = ()
    start_in_flight: bool = False
    lengthening: float = 0.0
    damping_hat: float = 0.0
    start_td_angle_deg: float = 90.0

    @property
    def family_leg(self) -> bool:
        return self.lengthening != 0.0 or self.damping_hat != 0.0


@dataclass
class _Phase:
    kind: str
    t0: float
    t1: float
    feet: tuple  # indices of the feet in contact
    solution: object  # scipy OdeSolution or None (zero-length)
    state0: np.ndarray


@dataclass
class GaitSimulation:
    """A dimensionless hybrid trajectory: phases with dense output, feet, events.

    Attributes
    ----------
    model : GaitModel
    feet_x_hat : list of float
        Foot positions x̂_F in order of touch-down (foot 0 is the start foot).
    touchdown_hat, takeoff_hat : list of float
        Dimensionless touch-down / take-off time of each foot (NaN: before the start /
        not yet taken off).
    phases : list
        The integrated phases, in time order.
    status : str
        ``"ok"`` or why the integration stopped early (``"fall"``, ``"leading_leg_unloaded"``,
        ``"no_touchdown"``, ``"touchdown_while_falling"``).
    """

    model: GaitModel
    feet_x_hat: list = field(default_factory=list)
    touchdown_hat: list = field(default_factory=list)
    takeoff_hat: list = field(default_factory=list)
    phases: list = field(default_factory=list)
    status: str = "ok"
    touchdown_angle_rad: list = field(default_factory=list)

    def family_force_hat(self, foot: int, t_hat: float, y) -> tuple[float, float, float]:
        """(F̂, f̂x, f̂y) of ``foot``'s leg with the family's force law (contact assumed)."""
        from pipeline.bslip.family import model as M

        xf = self.feet_x_hat[foot]
        a_td = self.touchdown_angle_rad[foot]
        ended = M.progress_end(t_hat, y[0], y[1], xf, 0.0, a_td, M.PROFILE_ANGLE, 1.0) >= 0.0
        f, ex, ey, _, _, _ = M.leg_terms(
            t_hat, y[0], y[1], y[2], y[3], xf, 0.0, a_td, ended, self.model.k_hat,
            self.model.lengthening, 0.0, self.model.damping_hat, M.PROFILE_ANGLE, 1.0,
        )  # fmt: skip
        return f, f * ex, f * ey

    @property
    def t_end_hat(self) -> float:
        return self.phases[-1].t1 if self.phases else 0.0

    def rest_length_hat(self, foot: int, t_hat) -> np.ndarray:
        """Rest length l̂0 of ``foot``'s leg at times ``t_hat`` (push-off ramp included)."""
        t_hat = np.asarray(t_hat, dtype=float)
        l0 = np.full(t_hat.shape, self.model.k_hat)
        m = self.model
        if m.push_foot is not None and foot == m.push_foot and foot + 1 < len(self.touchdown_hat):
            start = self.touchdown_hat[foot + 1]
            ramp = np.clip((t_hat - start) / m.push_time_hat, 0.0, 1.0)
            l0 = l0 * (1.0 + m.push_fraction * ramp)
        return l0

    def _phase_index(self, t_hat: np.ndarray) -> np.ndarray:
        starts = np.array([p.t0 for p in self.phases])
        return np.clip(np.searchsorted(starts, t_hat, side="right") - 1, 0, len(self.phases) - 1)

    def state(self, t_hat) -> np.ndarray:
        """State (x̂, ŷ, x̂', ŷ') at ``t_hat`` (shape (n,) → (n, 4)); dense output, exact to RTOL."""
        t_hat = np.atleast_1d(np.asarray(t_hat, dtype=float))
        out = np.empty((t_hat.size, 4))
        idx = self._phase_index(t_hat)
        for i in np.unique(idx):
            sel = idx == i
            phase = self.phases[i]
            if phase.solution is None:
                out[sel] = phase.state0
            else:
                out[sel] = phase.solution(np.clip(t_hat[sel], phase.t0, phase.t1)).T
        return out

    def in_contact(self, foot: int, t_hat) -> np.ndarray:
        """Whether ``foot`` is on the ground at ``t_hat`` (TD <= t < TO)."""
        t_hat = np.asarray(t_hat, dtype=float)
        td = self.touchdown_hat[foot]
        to = self.takeoff_hat[foot]
        to = np.inf if not np.isfinite(to) else to
        return (t_hat >= td) & (t_hat < to)

    def leg_force_hat(self, foot: int, t_hat, state=None) -> np.ndarray:
        """Ground reaction of ``foot`` on the body in body weights, shape (n, 2): spring along the leg.

        f̂ = (l̂0/l̂ − 1)(x̂ − x̂_F, ŷ) while in contact (eqs. 3–4), zero otherwise (plus the
        horizontal ``propulsion`` term of the speed-change variant).
        """
        t_hat = np.atleast_1d(np.asarray(t_hat, dtype=float))
        s = self.state(t_hat) if state is None else state
        if self.model.family_leg:
            on = self.in_contact(foot, t_hat)
            force = np.zeros((t_hat.size, 2))
            for i in np.nonzero(on)[0]:
                force[i] = self.family_force_hat(foot, t_hat[i], s[i])[1:]
            return force
        rel = np.stack([s[:, 0] - self.feet_x_hat[foot], s[:, 1]], axis=1)
        length = np.hypot(rel[:, 0], rel[:, 1])
        l0 = self.rest_length_hat(foot, t_hat)
        magnitude = np.where(self.in_contact(foot, t_hat), np.maximum(l0 / length - 1.0, 0.0), 0.0)
        force = rel * magnitude[:, None]
        m = self.model
        if m.propulsion and (not m.propulsion_feet or foot in m.propulsion_feet):
            force[:, 0] += m.propulsion * magnitude * length
        return force


def _leg_angle(x, y, x_foot):
    return math.pi - math.atan2(y, x - x_foot)


def simulate_gait(model: GaitModel, *, n_touchdowns: int, extra_time_hat: float = 0.0, max_phase_time_hat: float = 50.0) -> GaitSimulation:  # fmt: skip
    """Integrate the hybrid BSLIP from ``model.start_state`` through ``n_touchdowns`` touch-downs.

    Parameters
    ----------
    model : GaitModel
        Parameters, policy and start state (single support on foot 0 at x̂ = 0).
    n_touchdowns : int
        Number of new feet to place after the start foot.
    extra_time_hat : float
        Continue this long (dimensionless) after the last touch-down (its double support and
        the following single support, stopping at the next touch-down or take-off event).
    max_phase_time_hat : float
        A phase that lasts longer ends the simulation with status ``"no_touchdown"``.

    Returns
    -------
    GaitSimulation
        Dense trajectory; ``status`` says whether it completed.
    """
    from scipy.integrate import solve_ivp

    l0 = float(model.k_hat)
    angle = math.radians(model.angle_deg)
    sim = GaitSimulation(model=model)
    s = np.array(model.start_state, dtype=float)
    t = 0.0
    if model.start_in_flight:
        kind, stance = FLIGHT, ()
    else:
        kind, stance = SINGLE, (0,)
        sim.feet_x_hat.append(0.0)
        sim.touchdown_hat.append(-np.inf)
        sim.takeoff_hat.append(np.nan)
        sim.touchdown_angle_rad.append(math.radians(model.start_td_angle_deg))
    t_stop = np.inf
    family = model.family_leg

    def rest(foot, tt):
        if model.push_foot is None or foot != model.push_foot:
            return l0  # the common case, without numpy overhead inside the right-hand side
        return float(sim.rest_length_hat(foot, tt))

    while True:
        feet = tuple(stance)

        def rhs(tt, y, feet=feet):
            ax, ay = 0.0, -1.0
            if family:
                for f in feet:
                    _, fx, fy = sim.family_force_hat(f, tt, y)
                    ax += fx
                    ay += fy
                return [y[2], y[3], ax, ay]
            for f in feet:
                rx, ry = y[0] - sim.feet_x_hat[f], y[1]
                length = math.hypot(rx, ry)
                c = rest(f, tt) / length - 1.0
                ax += rx * c
                if model.propulsion and (not model.propulsion_feet or f in model.propulsion_feet):
                    ax += model.propulsion * abs(c) * length
                ay += ry * c
            return [y[2], y[3], ax, ay]

        events = []
        names = []

        def fall(tt, y):
            return y[1] - 0.2 * l0

        fall.terminal = True
        events.append(fall)
        names.append("fall")
        if kind == SINGLE:
            f0 = feet[0]

            def liftoff(tt, y, f0=f0, t_phase=t):
                if family:  # the ground cannot pull: off where the force falls to zero
                    return -sim.family_force_hat(f0, tt, y)[0] if tt > t_phase + 1e-9 else -1.0
                return math.hypot(y[0] - sim.feet_x_hat[f0], y[1]) - rest(f0, tt)

            liftoff.terminal, liftoff.direction = True, 1.0
            events.append(liftoff)
            names.append("liftoff")
            if model.policy == "aperture":

                def touchdown(tt, y, f0=f0):
                    return y[1] - l0 * math.sin(_leg_angle(y[0], y[1], sim.feet_x_hat[f0]) - angle)

                touchdown.terminal, touchdown.direction = True, -1.0
                events.append(touchdown)
                names.append("touchdown")
            elif model.policy == "attack":

                def touchdown(tt, y):
                    return y[1] - l0 * math.sin(angle)

                touchdown.terminal, touchdown.direction = True, -1.0
                events.append(touchdown)
                names.append("touchdown")
        elif kind == DOUBLE:
            hind, lead = feet

            def takeoff(tt, y, hind=hind):
                if family:
                    return -sim.family_force_hat(hind, tt, y)[0]
                return math.hypot(y[0] - sim.feet_x_hat[hind], y[1]) - rest(hind, tt)

            takeoff.terminal, takeoff.direction = True, 1.0

            def lead_unload(tt, y, lead=lead, t_phase=t):
                if family:
                    return -sim.family_force_hat(lead, tt, y)[0] if tt > t_phase + 1e-9 else -1.0
                return math.hypot(y[0] - sim.feet_x_hat[lead], y[1]) - rest(lead, tt)

            lead_unload.terminal, lead_unload.direction = True, 1.0
            events += [takeoff, lead_unload]
            names += ["takeoff", "leading_leg_unloaded"]
        else:  # flight, fixed angle of attack

            def touchdown(tt, y):
                return y[1] - l0 * math.sin(angle)

            touchdown.terminal, touchdown.direction = True, -1.0
            events.append(touchdown)
            names.append("touchdown")

        t_max = min(t + max_phase_time_hat, t_stop)
        sol = solve_ivp(
            rhs,
            (t, t_max),
            s,
            method="DOP853",
            rtol=RTOL,
            atol=ATOL,
            events=events,
            dense_output=True,
        )
        t_new = float(sol.t[-1])
        s_new = sol.y[:, -1].copy()
        fired = None
        for name, te, ye in zip(names, sol.t_events, sol.y_events):
            if len(te):
                t_new, s_new, fired = float(te[0]), ye[0].copy(), name
                break
        sim.phases.append(_Phase(kind, t, t_new, feet, sol.sol, s.copy()))
        t, s = t_new, s_new
        if fired is None:
            if t >= t_stop:
                return sim
            sim.status = "no_touchdown"
            return sim
        if fired in ("fall", "leading_leg_unloaded"):
            sim.status = fired
            return sim
        if fired == "touchdown":
            if kind == SINGLE and model.policy == "aperture" and s[3] <= 0.0:
                sim.status = "touchdown_while_falling"
                return sim
            if kind == SINGLE and model.policy == "aperture":
                theta = _leg_angle(s[0], s[1], sim.feet_x_hat[feet[0]]) - angle
            else:
                theta = angle
            sim.feet_x_hat.append(float(s[0] + l0 * math.cos(theta)))
            sim.touchdown_angle_rad.append(float(theta))
            sim.touchdown_hat.append(t)
            sim.takeoff_hat.append(np.nan)
            new = len(sim.feet_x_hat) - 1
            if kind == SINGLE:
                kind, stance = DOUBLE, (feet[0], new)
            else:
                kind, stance = SINGLE, (new,)
            if new == n_touchdowns and not np.isfinite(t_stop):
                t_stop = t + extra_time_hat
        elif fired == "takeoff":
            sim.takeoff_hat[feet[0]] = t
            kind, stance = SINGLE, (feet[1],)
        elif fired == "liftoff":
            sim.takeoff_hat[feet[0]] = t
            kind, stance = FLIGHT, ()
            if model.policy != "running":
                sim.status = "flight"
                return sim
        if t >= t_stop:
            return sim


@dataclass(frozen=True)
class BirdGait:
    """A gait in SI units: the simulation plus the bird's scale and a lab x-offset.

    Attributes
    ----------
    simulation : GaitSimulation
    mass_kg, omega0_rad_s : float
        Body mass (kg) and natural frequency ω0 = √(k/m) (rad/s).
    x_offset_m : float
        Lab x of the model's x̂ = 0.
    time_offset_s : float
        Lab (kinematic) time of the model's t̂ = 0.
    """

    simulation: GaitSimulation
    mass_kg: float
    omega0_rad_s: float
    x_offset_m: float = 0.0
    time_offset_s: float = 0.0

    @property
    def length_unit_m(self) -> float:
        return GRAVITY_M_S2 / self.omega0_rad_s**2

    @property
    def rest_length_m(self) -> float:
        return self.simulation.model.k_hat * self.length_unit_m

    @property
    def stiffness_n_m(self) -> float:
        return self.mass_kg * self.omega0_rad_s**2

    @property
    def body_weight_n(self) -> float:
        return self.mass_kg * GRAVITY_M_S2

    def to_hat_time(self, t_s) -> np.ndarray:
        return (np.asarray(t_s, dtype=float) - self.time_offset_s) * self.omega0_rad_s

    def to_s(self, t_hat) -> np.ndarray:
        return np.asarray(t_hat, dtype=float) / self.omega0_rad_s + self.time_offset_s

    @property
    def feet_x_m(self) -> np.ndarray:
        return np.asarray(self.simulation.feet_x_hat) * self.length_unit_m + self.x_offset_m

    @property
    def touchdown_s(self) -> np.ndarray:
        return self.to_s(self.simulation.touchdown_hat)

    @property
    def takeoff_s(self) -> np.ndarray:
        return self.to_s(self.simulation.takeoff_hat)

    def com_position(self, t_s) -> np.ndarray:
        """CoM position (m) in the sagittal plane, (n, 2) (cheaper than :meth:`com`)."""
        s = self.simulation.state(self.to_hat_time(t_s))
        position = s[:, :2] * self.length_unit_m
        position[:, 0] += self.x_offset_m
        return position

    def com(self, t_s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """CoM position (m), velocity (m/s) and acceleration (m/s²) in the sagittal plane, each (n, 2)."""
        th = self.to_hat_time(t_s)
        s = self.simulation.state(th)
        L = self.length_unit_m
        position = s[:, :2] * L
        position[:, 0] += self.x_offset_m
        velocity = s[:, 2:] * (L * self.omega0_rad_s)
        force = sum(
            self.simulation.leg_force_hat(f, th, s) for f in range(len(self.simulation.feet_x_hat))
        )
        acceleration = (force - np.array([0.0, 1.0])) * GRAVITY_M_S2
        return position, velocity, acceleration

    def leg_force_n(self, foot: int, t_s) -> np.ndarray:
        """Ground reaction of ``foot`` on the bird (N), shape (n, 2) (x, y)."""
        return self.simulation.leg_force_hat(foot, self.to_hat_time(t_s)) * self.body_weight_n

    def swing_foot_m(self, stance_foot: int, t_s) -> np.ndarray:
        """Where the swing-leg policy holds the swing foot (m), shape (n, 2).

        Fixed aperture: CoM + l0 (cos(α − φ0), −sin(α − φ0)) with α the angle of
        ``stance_foot``'s leg (section 2.3.1); fixed attack: CoM + l0 (cos α0, −sin α0). On the
        ground exactly at the swing leg's touch-down.
        """
        th = self.to_hat_time(t_s)
        s = self.simulation.state(th)
        if self.simulation.model.policy == "aperture":
            xf = self.simulation.feet_x_hat[stance_foot]
            alpha = np.pi - np.arctan2(s[:, 1], s[:, 0] - xf)
            theta = alpha - math.radians(self.simulation.model.angle_deg)
        else:  # fixed angle of attack: the swing leg keeps α0 to the ground
            theta = np.full(len(s), math.radians(self.simulation.model.angle_deg))
        l0 = self.simulation.model.k_hat
        out = np.stack([s[:, 0] + l0 * np.cos(theta), s[:, 1] - l0 * np.sin(theta)], axis=1)
        out *= self.length_unit_m
        out[:, 0] += self.x_offset_m
        return out

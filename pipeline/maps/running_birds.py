"""Running birds on the paper's dimensionless scale: SLIP fits of guinea fowl (Heim et al. 2020).

Heim, Millard, Le Mouel & Badri-Spröwitz (2020, Biol. Lett. 16: 20200467) fitted a SLIP to
running guinea fowl: mass m, virtual leg length L0, angle of attack a *from the vertical*
(vibly's convention: foot = CoM + L0 (sin a, −cos a)), apex height y_a and the forward speed
v at the apex. Their stiffness is not in the published fit table, so it is recovered here:
the leg stiffness k for which the apex state (y_a, v) with angle of attack a is a periodic
running orbit (apex → flight → stance → flight → apex) of the paper's BSLIP with one leg
in contact. Then the paper's dimensionless parameters: ω0 = √(k/m), k̂ = ω0² L0 / g,
α0 = 90° − a (from the ground, the paper's convention), Ê = k (g y_a + v²/2)/(m g²),
GR at the midstance LTP, and ψ there.

The check of the dimensional solver: from the recovered orbit's midstance LTP the project's
conservative solver (:func:`pipeline.bslip.simulate`, fixed attack, flight allowed) runs
one step; converted to SI with :class:`pipeline.bslip.BirdScale` its flight apex must come
back at the fitted y_a and v (an order-of-magnitude test of the dimensional scaling and of
the flight phase). On these symmetric orbits the solver's fixed-attack touch-down height
equals the lift-off height, and rounding can make it touch down in single support at the
lift-off instead of flying (status ``solver_touchdown_at_liftoff``).

The apex-to-apex map used to find k is written here with SciPy (flight is ballistic,
stance integrated by ``solve_ivp`` DOP853 rtol 1e-11 to the take-off at l̂ = k̂): it is
independent of the solver it checks.
"""

from __future__ import annotations

import csv
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from pipeline.bslip import BirdScale, simulate
from pipeline.constants import GRAVITY_M_S2
from pipeline.errors import DataError
from pipeline.scan import load_scan
from pipeline.schemas import read_csv_table

FIT_COLUMNS = (
    "name",
    "mass_kg",
    "virtual_leg_length_m",
    "angle_of_attack_rad",
    "apex_height_m",
    "velocity_m_per_s",
)


@dataclass(frozen=True)
class SlipFit:
    """One published SLIP fit (SI units; ``angle_of_attack_rad`` from the vertical)."""

    name: str
    mass_kg: float
    virtual_leg_length_m: float
    angle_of_attack_rad: float
    apex_height_m: float
    velocity_m_per_s: float


def read_slip_fits(path) -> list[SlipFit]:
    """Read the guinea fowl fit table (CSV with :data:`FIT_COLUMNS`), read-only.

    Raises
    ------
    pipeline.errors.DataError
        Missing column or a non-numeric value, naming the file and line.
    """

    path = Path(path)
    rows = []
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        missing = [c for c in FIT_COLUMNS if c not in (reader.fieldnames or [])]
        if missing:
            raise DataError(f"{path}: missing column(s) {', '.join(missing)}")
        for line, rec in enumerate(reader, start=2):
            try:
                values = {c: float(rec[c]) for c in FIT_COLUMNS[1:]}
            except (TypeError, ValueError) as exc:
                raise DataError(f"{path}, line {line}: not a number ({exc})") from None
            rows.append(SlipFit(name=rec["name"], **values))
    return rows


def _stance(y_td, u_td, v_td, k_hat, alpha0, rtol=1e-11):
    """Stance from touch-down (foot ahead at angle α0 with the ground) to take-off: state at TO."""
    from scipy.integrate import solve_ivp

    x_td = -k_hat * math.cos(alpha0)  # CoM relative to the new foot

    def rhs(t, s):
        x, y, u, v = s
        c = k_hat / math.hypot(x, y) - 1.0
        return [u, v, x * c, -1.0 + y * c]

    def takeoff(t, s):
        return math.hypot(s[0], s[1]) - k_hat if t > 1e-9 else -1.0

    takeoff.terminal = True
    takeoff.direction = 1.0

    def ground(t, s):
        return -s[1]

    ground.terminal = True
    sol = solve_ivp(rhs, (0.0, 50.0), [x_td, y_td, u_td, v_td], method="DOP853", rtol=rtol,
                    atol=1e-12, events=[takeoff, ground], max_step=0.1)  # fmt: skip
    if len(sol.t_events[0]) == 0:
        return None
    return sol.y_events[0][0], float(sol.t_events[0][0])


def apex_return(y_apex, energy, k_hat, alpha0):
    """Dimensionless apex height after one step from the apex (y_apex, speed from Ê); NaN if none."""
    u = math.sqrt(max(0.0, 2.0 * (energy - y_apex)))
    y_td = k_hat * math.sin(alpha0)
    if y_apex <= y_td:
        return math.nan
    v_td = -math.sqrt(2.0 * (y_apex - y_td))
    res = _stance(y_td, u, v_td, k_hat, alpha0)
    if res is None:
        return math.nan
    s_to, _ = res
    if s_to[3] <= 0.0:
        return math.nan
    return float(s_to[1] + 0.5 * s_to[3] ** 2)


@dataclass
class RunningBird:
    """A fit on the paper's scale; ``status`` ok or why not."""

    name: str
    status: str
    mass_kg: float
    stiffness_n_m: float = math.nan
    k_hat: float = math.nan
    dimensionless_stiffness: float = math.nan  # k L0 / (m g), the usual SLIP number
    alpha0_deg: float = math.nan
    energy_hat: float = math.nan
    gr: float = math.nan
    psi: float = math.nan
    froude: float = math.nan  # v² / (g L0)
    solver_apex_height_m: float = math.nan
    solver_apex_speed_m_s: float = math.nan
    apex_height_m: float = math.nan
    velocity_m_per_s: float = math.nan
    solver_events: str = ""

    def to_dict(self) -> dict:
        """The bird's fitted and converted parameters as a dict."""
        return asdict(self)


def _residual(k, fit):
    m, l0, g = fit.mass_kg, fit.virtual_leg_length_m, GRAVITY_M_S2
    alpha0 = math.pi / 2 - fit.angle_of_attack_rad
    omega2 = k / m
    scale = g / omega2  # L
    k_hat = l0 / scale
    energy = k * (g * fit.apex_height_m + 0.5 * fit.velocity_m_per_s**2) / (m * g * g)
    y_a = fit.apex_height_m / scale
    return apex_return(y_a, energy, k_hat, alpha0) - y_a


def bird_on_scale(fit: SlipFit, *, k_range=(200.0, 20000.0), n_bracket=60) -> RunningBird:
    """Recover the stiffness of a SLIP fit, convert it, and check it on the project's solver."""
    from scipy.optimize import brentq

    out = RunningBird(
        name=fit.name,
        status="ok",
        mass_kg=fit.mass_kg,
        apex_height_m=fit.apex_height_m,
        velocity_m_per_s=fit.velocity_m_per_s,
    )
    ks = np.geomspace(*k_range, n_bracket)
    vals = np.array([_residual(k, fit) for k in ks])
    roots = [
        (ks[i], ks[i + 1])
        for i in range(len(ks) - 1)
        if np.isfinite(vals[i]) and np.isfinite(vals[i + 1]) and vals[i] * vals[i + 1] < 0
    ]
    if not roots:
        out.status = "no_periodic_stiffness"
        return out
    # the stiffest periodic orbit: the softer roots come with deep, slow stances
    k = brentq(_residual, *roots[-1], args=(fit,), xtol=1e-10, rtol=1e-13)
    m, l0, g = fit.mass_kg, fit.virtual_leg_length_m, GRAVITY_M_S2
    scale = BirdScale.from_leg(mass_kg=m, stiffness_n_m=k, rest_length_m=l0)
    length_unit = g / (k / m)
    out.stiffness_n_m = float(k)
    out.k_hat = l0 / length_unit
    out.dimensionless_stiffness = k * l0 / (m * g)
    out.alpha0_deg = 90.0 - math.degrees(fit.angle_of_attack_rad)
    out.energy_hat = k * (g * fit.apex_height_m + 0.5 * fit.velocity_m_per_s**2) / (m * g * g)
    out.froude = fit.velocity_m_per_s**2 / (g * l0)
    # midstance (LTP) of the orbit: integrate the stance from touch-down to ŷ' = 0
    alpha0 = math.radians(out.alpha0_deg)
    y_a = fit.apex_height_m / length_unit
    u = math.sqrt(2.0 * (out.energy_hat - y_a))
    y_td = out.k_hat * math.sin(alpha0)
    v_td = -math.sqrt(2.0 * (y_a - y_td))
    ltp = _midstance(y_td, u, v_td, out.k_hat, alpha0)
    if ltp is None:
        out.status = "no_midstance"
        return out
    out.gr = float(ltp[2])
    out.psi = float(out.k_hat - math.hypot(ltp[0], ltp[1]))
    tr = simulate(
        [ltp[0], ltp[1], ltp[2], 0.0],
        k_hat=out.k_hat,
        policy="attack",
        alpha0_deg=out.alpha0_deg,
        n_steps=1,
        x_foot=0.0,
        allow_flight=True,
        sample_dt=0.002,
    )
    names = tuple(e[0] for e in tr.events)
    out.solver_events = " ".join(names)
    if names != ("liftoff", "flight_touchdown", "ltp"):
        # on a symmetric running orbit the lift-off height is exactly the fixed-attack
        # touch-down height k̂ sin α0, so the solver's single-support touch-down rule ("the
        # rising CoM reaches k̂ sin α0") and the lift-off coincide; rounding decides which
        # comes first, and a touch-down first makes the step a grounded one
        out.status = "solver_touchdown_at_liftoff"
        return out
    flying = ~tr.contact.any(axis=1)
    si = tr.to_si(scale)
    y_si = np.asarray(si.state)[:, 1]
    u_si = np.asarray(si.state)[:, 2]
    i = int(np.argmax(np.where(flying, y_si, -np.inf)))
    out.solver_apex_height_m = float(y_si[i])
    out.solver_apex_speed_m_s = float(u_si[i])
    return out


def _midstance(y_td, u_td, v_td, k_hat, alpha0):
    from scipy.integrate import solve_ivp

    x_td = -k_hat * math.cos(alpha0)

    def rhs(t, s):
        x, y, u, v = s
        c = k_hat / math.hypot(x, y) - 1.0
        return [u, v, x * c, -1.0 + y * c]

    def ltp(t, s):
        return s[3]

    ltp.terminal = True
    ltp.direction = 1.0
    sol = solve_ivp(rhs, (0.0, 50.0), [x_td, y_td, u_td, v_td], method="DOP853", rtol=1e-12,
                    atol=1e-13, events=[ltp], max_step=0.05)  # fmt: skip
    if len(sol.t_events[0]) == 0:
        return None
    return sol.y_events[0][0]


def running_domain(k_axis, alpha0_deg_axis, *, froude: float, apex_ratio: float) -> np.ndarray:
    """Where periodic running (flight) orbits exist on a (k̂, α0) grid at fixed Fr and apex.

    Each point has the apex speed of Froude number ``froude`` (v² = Fr g L0, i.e.
    x̂'² = Fr k̂) and energy Ê = k̂ (``apex_ratio`` + Fr/2); a periodic orbit exists where
    the apex return map has a fixed point ŷ_a in (k̂ sin α0, Ê) (sign change on 24 heights).

    Returns
    -------
    ndarray of bool, shape (len(k_axis), len(alpha0_deg_axis))
    """
    out = np.zeros((len(k_axis), len(alpha0_deg_axis)), dtype=bool)
    for i, k_hat in enumerate(k_axis):
        energy = k_hat * (apex_ratio + 0.5 * froude)
        for j, a_deg in enumerate(alpha0_deg_axis):
            alpha0 = math.radians(a_deg)
            lo = k_hat * math.sin(alpha0)
            ys = np.linspace(lo, energy, 26)[1:-1]
            r = np.array([apex_return(y, energy, k_hat, alpha0) - y for y in ys])
            ok = np.isfinite(r)
            out[i, j] = bool(np.any(ok[:-1] & ok[1:] & (np.sign(r[:-1]) != np.sign(r[1:]))))
    return out


def plot_birds(birds, out_dir, *, quails=None, attack_map=None, n_grid: int = 14) -> list[Path]:
    """The guinea fowl beside the quails on (k̂, α0): running domain at the fowl's Fr and apex,
    the conservative grounded-running domain (fixed attack) from a map, the birds' points."""
    import os
    import tempfile

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [b for b in birds if np.isfinite(b.k_hat)]
    froude = float(np.median([b.froude for b in ok]))
    apex_ratio = float(
        np.median([b.apex_height_m / (b.k_hat * 9.81 / (b.stiffness_n_m / b.mass_kg)) for b in ok])
    )
    k_axis = np.linspace(2.0, 24.0, n_grid)
    a_axis = np.linspace(40.0, 75.0, n_grid)
    dom = running_domain(k_axis, a_axis, froude=froude, apex_ratio=apex_ratio)
    fig, ax = plt.subplots(figsize=(6.5, 5), layout="constrained")
    ax.contourf(a_axis, k_axis, dom.astype(float), levels=[0.5, 1.5], colors=["#9ecae1"], alpha=0.6)
    ax.plot(
        [],
        [],
        "s",
        color="#9ecae1",
        label=f"running orbits (Fr {froude:.1f}, apex {apex_ratio:.2f} l̂0)",
    )
    if attack_map is not None:
        exists = (
            attack_map["exists"].transpose("k_hat", "alpha0_deg", "energy_hat").values.any(axis=2)
        )
        ax.contourf(attack_map["alpha0_deg"].values, attack_map["k_hat"].values, exists.astype(float),
                    levels=[0.5, 1.5], colors=["#fdae6b"], alpha=0.6)  # fmt: skip
        ax.plot([], [], "s", color="#fdae6b", label="grounded running (BSLIP, fixed attack, any Ê)")
    ax.plot(
        [b.alpha0_deg for b in ok],
        [b.k_hat for b in ok],
        "o",
        color="navy",
        label="guinea fowl (SLIP fits, running)",
    )
    if quails is not None:
        ax.plot(
            quails["alpha0_deg"],
            quails["k_hat"],
            "^",
            color="darkred",
            label="quails (groundrun example trials, grounded running)",
        )
    ax.set_xlabel("angle of attack α0 (deg, from the ground)")
    ax.set_ylabel("k̂ = ω0² l0 / g")
    ax.legend(fontsize=7, loc="upper left")
    out_dir = Path(out_dir)
    paths = []
    for ext in ("png", "svg"):
        fd, tmp = tempfile.mkstemp(dir=out_dir, suffix=f".{ext}")
        os.close(fd)
        fig.savefig(tmp, dpi=150, format=ext)
        path = out_dir / f"running_birds.{ext}"
        os.replace(tmp, path)
        paths.append(path)
    plt.close(fig)
    return paths


def main(argv=None) -> int:
    """``python -m pipeline.maps.running_birds --fits CSV --out DIR [--quail-trials trials.csv]
    [--attack-map attack24.nc]``: the table (running_birds.csv) and the figure."""
    import argparse
    import os
    import tempfile

    import pandas as pd

    parser = argparse.ArgumentParser(prog="python -m pipeline.maps.running_birds")
    parser.add_argument("--fits", type=Path, required=True, help="guineafowl_fit.csv")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument(
        "--quail-trials", type=Path, help="trials.csv of `groundrun run` (accepted rows)"
    )
    parser.add_argument("--attack-map", type=Path, help="conservative fixed-attack map (.nc)")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    birds = [bird_on_scale(f) for f in read_slip_fits(args.fits)]
    table = pd.DataFrame([b.to_dict() for b in birds])
    fd, tmp = tempfile.mkstemp(dir=args.out, suffix=".csv")
    os.close(fd)
    table.to_csv(tmp, index=False)
    os.replace(tmp, args.out / "running_birds.csv")
    quails = None
    if args.quail_trials:
        t = read_csv_table(
            args.quail_trials, "trials.schema.json"
        )  # checked, as groundrun wrote it
        t = t[t["accepted"].astype(bool)]
        quails = {"alpha0_deg": t["alpha0_deg"].to_numpy(), "k_hat": t["k_hat_mean"].to_numpy()}
    attack = None
    if args.attack_map:
        attack = load_scan(args.attack_map)
    plot_birds(birds, args.out, quails=quails, attack_map=attack)
    print(
        table[
            ["name", "status", "stiffness_n_m", "k_hat", "alpha0_deg", "gr", "psi", "froude"]
        ].to_string(index=False)
    )
    return 0


if __name__ == "__main__":
    import sys

    try:
        raise SystemExit(main())
    except DataError as exc:  # bad input: one line, as the groundrun commands say it
        print(f"running_birds: error: {exc}", file=sys.stderr)
        raise SystemExit(1) from None

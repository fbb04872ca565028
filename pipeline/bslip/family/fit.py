"""A template fitted to one measured stance: each model of the family by least squares.

Pure: arrays in, a :class:`StanceFit` out. The window is one leg's stance, from its touch-down
(TD) to its take-off (TO). The fitted leg is simulated from the measured TD state (CoM position
and velocity at the first sample) with the family's force law
F = k κ(σ) (l0 (1 + ε σ) − l) − c l' (docs/bslip_family.md, angle law, its TD angle from the
measured TD geometry); the other leg's measured GRF acts as a known input (its stance is only
partly inside the window and its TD state outside it; it is fitted in its own window). The
modelled leg leaves the ground where its force falls to zero.

Residuals (all samples of the window): the fitted leg's fore–aft and vertical GRF in body
weights, and the CoM (x, y) in units of the leg length l0 times ``com_weight`` (default 1:
1 mm of a 0.1 m leg weighs like 0.01 BW). A heavier CoM weight biases the lengthening low: the
modelled CoM integrates the other leg's *measured* (noisy) force, so its residuals are a
correlated random walk that ε and c then fit (on the synthetic stances, weight 10 gave
ε ≈ 0.040 for a true 0.05; weight 1 gives 0.042–0.052). Models:

======================  ===========================  ==========================
model                   free parameters              fixed
======================  ===========================  ==========================
``conservative``        k, l0                        ε = η = c = 0
``lengthening``         k, l0, ε, c                  η = 0
``stiffness``           k, l0, η, c                  ε = 0
======================  ===========================  ==========================

The preferred model has the smallest **BIC** = n_e ln(RSS/n) + p ln n_e (n residuals, n_e of
them independent, p parameters; :func:`compare_models`), the one with fewer parameters when
within 2 of it (:func:`preferred`): BIC rather than AIC, because with ~10³ residuals AIC's 2 per
parameter would let the extra damping parameter of a variant win on noise; n_e rather than n,
because measured GRF is low-pass filtered and a fused CoM integrated, so neighbouring residuals
are correlated (on the bundled example trials, conservative synthetic ones, a BIC on n preferred
a variant with ε ≤ 0.003 in all four stances, by 21–60; on n_e, by less than 1). Parameter intervals: ±1.96 standard errors
from the Jacobian at the optimum, cov = (JᵀJ)⁻¹ RSS/(n − p).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from pipeline.bslip import fixed_point_at_gr
from pipeline.bslip.family import model as M
from pipeline.bslip.family import reference as R
from pipeline.bslip.family.fixed_point import balanced_fixed_point
from pipeline.bslip.family.model import FamilyParams
from pipeline.bslip.family.simulate import _leg_samples
from pipeline.constants import GRAVITY_M_S2

MODELS = {
    "conservative": ("k_n_m", "l0_m"),
    "lengthening": ("k_n_m", "l0_m", "epsilon", "c_n_s_m"),
    "stiffness": ("k_n_m", "l0_m", "eta", "c_n_s_m"),
}
#: Offsets of the window's first CoM position and velocity, fitted with every model: the first
#: CoM sample carries the CoM's measurement noise, and the fused CoM's velocity there its
#: integration's error (on the bundled trials a free start velocity lowered the conservative
#: fit's RMS from 0.00125 to 0.00096 BW, and so stopped the variants from absorbing it).
NUISANCE = ("dx0_m", "dy0_m", "du0_m_s", "dv0_m_s")


@dataclass
class StanceData:
    """One measured stance (SI, flat ground, x forward).

    Parameters
    ----------
    t : ndarray, shape (n,)
        Time (s), the fitted leg's TD at t[0] and its TO at t[-1].
    grf : ndarray, shape (n, 2, 2)
        GRF (N) of [fitted leg, other leg] × [fore–aft, vertical].
    com : ndarray, shape (n, 2)
        Fused CoM (m).
    com_velocity0 : ndarray, shape (2,)
        CoM velocity at t[0] (m/s).
    foot_x : float
        Fore–aft position of the fitted leg's foot (CoP) (m).
    mass_kg : float
    touchdown_com : ndarray, shape (2,), optional
        The CoM at the fitted leg's TD (m), when the window starts later than the TD (the
        other leg's force is unknown before, see :func:`window`): the TD angle (the angle
        law's σ = 0) and the rest-length guess come from it. None: the window starts at TD.
    grf_filter_sos : ndarray, shape (n_sections, 6), optional
        The low-pass the measured GRF went through (second-order sections, applied forwards and
        backwards): the modelled GRF goes through it too before it is compared, so that the
        filter's rounding of the force step at a damped leg's TD (and of the kink at its TO)
        is not read as a feature of the model. The modelled force is padded with zeros where
        the leg is off the ground (before a window that starts at TD, after the leg's TO) and
        by odd reflection elsewhere.
    starts_at_touchdown : bool
        The window's first sample is the fitted leg's TD (its force is zero before).
    """

    t: np.ndarray
    grf: np.ndarray
    com: np.ndarray
    com_velocity0: np.ndarray
    foot_x: float
    mass_kg: float
    touchdown_com: np.ndarray | None = None
    grf_filter_sos: np.ndarray | None = None
    starts_at_touchdown: bool = True


def window(data: StanceData, start_s: float, end_s: float, com_velocity0) -> StanceData:
    """The samples of ``data`` in [start_s, end_s], the stance's TD kept for the TD angle.

    Parameters
    ----------
    data : StanceData
        A whole stance (``t[0]`` its TD) or a window of one.
    start_s, end_s : float
        The window (s).
    com_velocity0 : array_like, shape (2,)
        The CoM velocity at the window's first sample (m/s): the fused CoM's, never a finite
        difference of the noisy positions.
    """
    inside = (data.t >= start_s - 1e-12) & (data.t <= end_s + 1e-12)
    return StanceData(
        t=data.t[inside],
        grf=data.grf[inside],
        com=data.com[inside],
        com_velocity0=np.asarray(com_velocity0, dtype=float),
        foot_x=data.foot_x,
        mass_kg=data.mass_kg,
        touchdown_com=data.com[0] if data.touchdown_com is None else data.touchdown_com,
        grf_filter_sos=data.grf_filter_sos,
        starts_at_touchdown=bool(data.starts_at_touchdown and inside[0]),
    )


#: Statuses of a fit: ``ok``; ``not_converged`` (the optimiser stopped on its evaluation limit:
#: the parameters are its best point, not a minimum); ``too_few_samples`` (fewer samples in the
#: window than :data:`MIN_SAMPLES`); ``non_finite_input`` (NaN or inf in the window's GRF, CoM or
#: TD state); ``no_valid_start`` (the model could not be simulated from any start: the measured
#: TD state is not a stance of this leg, e.g. a leg longer than its rest length throughout).
STATUSES = ("ok", "not_converged", "too_few_samples", "non_finite_input", "no_valid_start")
#: At least this many samples in a window (ten per fitted parameter of the largest model).
MIN_SAMPLES = 60


@dataclass
class StanceFit:
    """The fit of one model: parameters (SI), intervals, k̂, RMS in BW, AIC and BIC, status.

    ``n_parameters`` counts every fitted parameter (the model's and the two TD offsets); AIC =
    n_e ln(RSS/n) + 2p and BIC = n_e ln(RSS/n) + p ln n_e with n = ``n_residuals`` and n_e
    = ``n_effective`` (n from :func:`fit_stance`; the AR(1) effective number after
    :func:`compare_models`). ``residual_lag1`` is the residuals' mean lag-1 autocorrelation.
    ``fitted_grf`` is the fitted leg's GRF (n, 2) in N on the window's samples (None when the
    fit has no result).
    """

    model: str
    status: str
    params: dict = field(default_factory=dict)
    intervals: dict = field(default_factory=dict)
    k_hat: float = math.nan
    k_hat_interval: float = math.nan
    rms_grf_bw: float = math.nan
    rms_com_m: float = math.nan
    aic: float = math.nan
    bic: float = math.nan
    n_parameters: int = 0
    n_residuals: int = 0
    n_effective: float = math.nan
    rss: float = math.nan
    residual_lag1: float = math.nan
    n_evaluations: int = 0
    fitted_grf: np.ndarray | None = None


@njit(cache=True)
def _leg_force(t, x, y, u, v, alpha_td, on, k_hat, eps, eta, c_hat):
    if not on:
        return 0.0, 0.0, 0.0
    # σ is held at 1 once the profile has ended (the family's rule)
    ended = M.progress_end(t, x, y, 0.0, 0.0, alpha_td, 0, 1.0) >= 0.0
    f, ex, ey, _, _, _ = M.leg_terms(t, x, y, u, v, 0.0, 0.0, alpha_td, ended, k_hat, eps, eta,
                                     c_hat, 0, 1.0)  # fmt: skip
    f = max(f, 0.0)
    return f, f * ex, f * ey


@njit(cache=True)
def _raw_force(t, x, y, u, v, alpha_td, on, k_hat, eps, eta, c_hat):
    if not on:
        return 0.0
    ended = M.progress_end(t, x, y, 0.0, 0.0, alpha_td, 0, 1.0) >= 0.0
    return M.leg_terms(t, x, y, u, v, 0.0, 0.0, alpha_td, ended, k_hat, eps, eta, c_hat, 0, 1.0)[0]


@njit(cache=True)
def simulate_window_nb(
    t_hat, other, s0, alpha_td, k_hat, eps, eta, c_hat, substeps, forces, states
):
    """Classical RK4 over the sample grid (``substeps`` per sample interval), the other leg's
    force (body weights) linearly interpolated; the fitted leg leaves the ground for good at the
    first (sub)step whose force is <= 0 after the start. Dimensionless (family units)."""
    n = t_hat.shape[0]
    x, y, u, v = s0[0], s0[1], s0[2], s0[3]
    on = True
    armed = False
    for i in range(n):
        _, fx, fy = _leg_force(t_hat[i], x, y, u, v, alpha_td, on, k_hat, eps, eta, c_hat)
        forces[i, 0] = fx
        forces[i, 1] = fy
        states[i, 0] = x
        states[i, 1] = y
        states[i, 2] = u
        states[i, 3] = v
        if i == n - 1:
            break
        dt = (t_hat[i + 1] - t_hat[i]) / substeps
        for j in range(substeps):
            t = t_hat[i] + j * dt
            w0 = j / substeps
            w1 = (j + 0.5) / substeps
            w2 = (j + 1.0) / substeps
            ox0 = other[i, 0] + w0 * (other[i + 1, 0] - other[i, 0])
            oy0 = other[i, 1] + w0 * (other[i + 1, 1] - other[i, 1])
            ox1 = other[i, 0] + w1 * (other[i + 1, 0] - other[i, 0])
            oy1 = other[i, 1] + w1 * (other[i + 1, 1] - other[i, 1])
            ox2 = other[i, 0] + w2 * (other[i + 1, 0] - other[i, 0])
            oy2 = other[i, 1] + w2 * (other[i + 1, 1] - other[i, 1])
            _, ax1, ay1 = _leg_force(t, x, y, u, v, alpha_td, on, k_hat, eps, eta, c_hat)
            k1 = (u, v, ax1 + ox0, ay1 - 1.0 + oy0)
            xa, ya, ua, va = (
                x + 0.5 * dt * k1[0],
                y + 0.5 * dt * k1[1],
                u + 0.5 * dt * k1[2],
                v + 0.5 * dt * k1[3],
            )
            _, ax2, ay2 = _leg_force(
                t + 0.5 * dt, xa, ya, ua, va, alpha_td, on, k_hat, eps, eta, c_hat
            )
            k2 = (ua, va, ax2 + ox1, ay2 - 1.0 + oy1)
            xb, yb, ub, vb = (
                x + 0.5 * dt * k2[0],
                y + 0.5 * dt * k2[1],
                u + 0.5 * dt * k2[2],
                v + 0.5 * dt * k2[3],
            )
            _, ax3, ay3 = _leg_force(
                t + 0.5 * dt, xb, yb, ub, vb, alpha_td, on, k_hat, eps, eta, c_hat
            )
            k3 = (ub, vb, ax3 + ox1, ay3 - 1.0 + oy1)
            xc, yc, uc, vc = x + dt * k3[0], y + dt * k3[1], u + dt * k3[2], v + dt * k3[3]
            _, ax4, ay4 = _leg_force(t + dt, xc, yc, uc, vc, alpha_td, on, k_hat, eps, eta, c_hat)
            k4 = (uc, vc, ax4 + ox2, ay4 - 1.0 + oy2)
            x += dt / 6.0 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            y += dt / 6.0 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
            u += dt / 6.0 * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2])
            v += dt / 6.0 * (k1[3] + 2 * k2[3] + 2 * k3[3] + k4[3])
            # the ground only pushes: a measured TD state a little beyond the rest length
            # (noise) gives no force until the leg is compressed; it leaves once it has pushed
            f_now = _raw_force(t + dt, x, y, u, v, alpha_td, on, k_hat, eps, eta, c_hat)
            if f_now > 0.0:
                armed = True
            elif on and armed:
                on = False


def _simulate(data: StanceData, theta: dict, substeps: int = 4):
    """Fitted-leg GRF (n, 2) in N and CoM (n, 2) in m of a parameter set; None if invalid."""
    m, g = data.mass_kg, GRAVITY_M_S2
    k, l0 = theta["k_n_m"], theta["l0_m"]
    if not (k > 0 and l0 > 0):
        return None
    eps, eta, c = theta.get("epsilon", 0.0), theta.get("eta", 0.0), theta.get("c_n_s_m", 0.0)
    omega = math.sqrt(k / m)
    unit = g / omega**2  # L
    t_hat = (data.t - data.t[0]) * omega
    other = np.ascontiguousarray(data.grf[:, 1, :] / (m * g))
    dx0, dy0 = theta.get("dx0_m", 0.0), theta.get("dy0_m", 0.0)
    du0, dv0 = theta.get("du0_m_s", 0.0), theta.get("dv0_m_s", 0.0)
    s0 = np.array([(data.com[0, 0] + dx0 - data.foot_x) / unit, (data.com[0, 1] + dy0) / unit,
                   (data.com_velocity0[0] + du0) * omega / g,
                   (data.com_velocity0[1] + dv0) * omega / g])  # fmt: skip
    if data.touchdown_com is None:
        alpha_td = math.pi - math.atan2(s0[1], s0[0])
    else:
        td = data.touchdown_com
        alpha_td = math.pi - math.atan2(td[1], td[0] - data.foot_x)
    forces = np.empty((t_hat.size, 2))
    states = np.empty((t_hat.size, 4))
    simulate_window_nb(t_hat, other, s0, alpha_td, l0 / unit, eps, eta, c / (m * omega), substeps,
                       forces, states)  # fmt: skip
    if not np.all(np.isfinite(states)):
        return None
    com = np.column_stack([states[:, 0] * unit + data.foot_x, states[:, 1] * unit])
    return forces * m * g, com


#: Padding of the modelled GRF before it is filtered (s): longer than the impulse response
#: of a 4th-order Butterworth above ~20 Hz.
FILTER_PAD_S = 0.05


def _pad_and_filter(data: StanceData, force: np.ndarray, *, tail_zero: bool) -> np.ndarray:
    """``force`` (n, ...) padded (zeros where the leg is off, odd reflection elsewhere) and
    filtered forwards and backwards with ``grf_filter_sos`` along axis 0."""
    from scipy.signal import sosfiltfilt

    n = force.shape[0]
    dt = float(np.median(np.diff(data.t)))
    pad = int(min(n - 1, round(FILTER_PAD_S / dt)))
    zeros = np.zeros((pad, *force.shape[1:]))
    head = zeros if data.starts_at_touchdown else 2 * force[0] - force[pad:0:-1]
    tail = zeros if tail_zero else 2 * force[-1] - force[-2 : -pad - 2 : -1]
    padded = np.concatenate([head, force, tail])
    return sosfiltfilt(data.grf_filter_sos, padded, axis=0, padtype=None)[pad : pad + n]


def _filtered(data: StanceData, force: np.ndarray) -> np.ndarray:
    """The modelled GRF (n, 2) through the measured GRF's filter (``grf_filter_sos``)."""
    if data.grf_filter_sos is None:
        return force
    n = force.shape[0]
    tail_zero = not np.any(force[-1])  # the modelled leg has left the ground
    # Padding and filter are linear in the force: one (n, n) matrix per tail rule, built once
    # per window by filtering the identity (a fit evaluates the filter ~10^4 times).
    cache = data.__dict__.setdefault("_filter_matrices", {})
    key = (n, tail_zero)
    if key not in cache:
        cache[key] = _pad_and_filter(data, np.eye(n), tail_zero=tail_zero)
    return cache[key] @ force


def _residuals(data, theta, com_weight):
    sim = _simulate(data, theta)
    n = data.t.size
    if sim is None:
        return np.full(4 * n, 1e3)
    f, com = sim
    f = _filtered(data, f)
    bw = data.mass_kg * GRAVITY_M_S2
    l0 = theta["l0_m"]
    return np.concatenate(
        [
            (f[:, 0] - data.grf[:, 0, 0]) / bw,
            (f[:, 1] - data.grf[:, 0, 1]) / bw,
            com_weight * (com[:, 0] - data.com[:, 0]) / l0,
            com_weight * (com[:, 1] - data.com[:, 1]) / l0,
        ]
    )


def initial_guess(data: StanceData) -> dict:
    """k and l0 from the measured stance as the paper does (sec. 2.1.4): l0 the mean of the TD and
    TO leg lengths, k = GRF at midstance / (l0 − l at midstance)."""
    length = np.hypot(data.com[:, 0] - data.foot_x, data.com[:, 1])
    l_td = length[0]
    if data.touchdown_com is not None:
        l_td = float(np.hypot(data.touchdown_com[0] - data.foot_x, data.touchdown_com[1]))
    l0 = 0.5 * (l_td + length[-1])
    # midstance: the middle sample of a whole stance; the shortest leg of a window cut at an end
    mid = len(length) // 2 if data.touchdown_com is None else int(np.argmin(length))
    force = np.hypot(*data.grf[mid, 0])
    k = force / max(l0 - length[mid], 1e-4)
    return {"k_n_m": k, "l0_m": l_td, "epsilon": 0.0, "eta": 0.0, "c_n_s_m": 0.0}


def _input_problem(data: StanceData) -> str | None:
    if data.t.size < MIN_SAMPLES:
        return "too_few_samples"
    arrays = [data.t, data.grf, data.com, data.com_velocity0, [data.foot_x, data.mass_kg]]
    if data.touchdown_com is not None:
        arrays.append(data.touchdown_com)
    if not all(np.all(np.isfinite(a)) for a in arrays) or not data.mass_kg > 0:
        return "non_finite_input"
    return None


def fit_stance(data: StanceData, model: str, *, com_weight: float = 1.0) -> StanceFit:
    """Least-squares fit of one family model to one stance (see the module docstring).

    Parameters
    ----------
    data : StanceData
        The window (SI).
    model : {"conservative", "lengthening", "stiffness"}
    com_weight : float
        Weight of the CoM residuals (in leg lengths) against the GRF's (in body weights).

    Returns
    -------
    StanceFit
        With a status from :data:`STATUSES`; a window that cannot be fitted gets a status and
        NaN parameters, never an exception.
    """
    from scipy.optimize import least_squares

    if model not in MODELS:
        raise ValueError(f"unknown model {model!r}; one of {', '.join(MODELS)}")
    names = MODELS[model] + NUISANCE
    problem = _input_problem(data)
    if problem:
        return StanceFit(model=model, status=problem, n_parameters=len(names))
    guess = {**initial_guess(data), "dx0_m": 0.0, "dy0_m": 0.0, "du0_m_s": 0.0, "dv0_m_s": 0.0}
    m = data.mass_kg
    if not (guess["k_n_m"] > 0 and guess["l0_m"] > 0):
        return StanceFit(model=model, status="no_valid_start", n_parameters=len(names))
    # scales so that a unit step of every parameter matters about equally
    scale = {"k_n_m": guess["k_n_m"], "l0_m": guess["l0_m"], "epsilon": 0.05, "eta": 0.2,
             "c_n_s_m": 0.1 * m * math.sqrt(guess["k_n_m"] / m), "dx0_m": 1e-3, "dy0_m": 1e-3,
             "du0_m_s": 1e-2, "dv0_m_s": 1e-2}  # fmt: skip
    x0 = np.array([guess[n] / scale[n] for n in names])
    lower = np.array(
        [1e-3 if n in ("k_n_m", "l0_m") else (0.0 if n == "c_n_s_m" else -np.inf) for n in names]
    )
    counter = [0]

    def fun(x):
        counter[0] += 1
        theta = {n: v * scale[n] for n, v in zip(names, x)}
        return _residuals(data, theta, com_weight)

    # the variants' objectives have local minima near ε = η = 0 (a little damping mimics a
    # little lengthening): a few starts over the extra parameters, the best kept
    starts = [x0]
    if len(MODELS[model]) > 2:
        extra = names[2]
        starts = []
        for e0 in (0.0, 0.05, 0.1) if extra == "epsilon" else (0.0, -0.2, 0.2):
            for c0 in (0.0, 2.0):
                start = {**guess, extra: e0, "c_n_s_m": c0 * scale["c_n_s_m"]}
                starts.append(np.array([start[n] / scale[n] for n in names]))
    res = None
    for start in starts:
        # finite-difference steps well above the simulation's rounding; the take-off switch
        # makes the objective piecewise smooth
        trial = least_squares(fun, start, bounds=(lower, np.inf), x_scale=1.0, diff_step=1e-5,
                              xtol=1e-10, ftol=1e-10, gtol=1e-10, max_nfev=300)  # fmt: skip
        if res is None or trial.cost < res.cost:
            res = trial
    theta = {n: float(v * scale[n]) for n, v in zip(names, res.x)}
    sim = _simulate(data, theta)
    if sim is None:
        return StanceFit(model=model, status="no_valid_start", n_parameters=len(names),
                         n_evaluations=counter[0])  # fmt: skip
    out = StanceFit(model=model, status="ok" if res.success else "not_converged")
    r = res.fun
    n_res = r.size
    rss = float(r @ r)
    p = len(names)
    try:
        cov = np.linalg.inv(res.jac.T @ res.jac) * rss / max(n_res - p, 1)
        variance = np.diag(cov)
        # a negative variance: the Jacobian is singular there (a parameter on its bound)
        se = np.sqrt(np.where(variance >= 0, variance, np.nan))
    except np.linalg.LinAlgError:
        se = np.full(p, np.nan)
    out.params = theta
    out.intervals = {n: float(1.96 * s * scale[n]) for n, s in zip(names, se)}
    g = GRAVITY_M_S2
    out.k_hat = theta["k_n_m"] * theta["l0_m"] / (m * g)
    rel = np.hypot(se[0] * scale["k_n_m"] / theta["k_n_m"], se[1] * scale["l0_m"] / theta["l0_m"])
    out.k_hat_interval = float(1.96 * rel * out.k_hat) if np.isfinite(rel) else math.nan
    n = data.t.size
    out.rms_grf_bw = float(np.sqrt(np.mean(r[: 2 * n] ** 2)))
    out.rms_com_m = float(np.sqrt(np.mean((r[2 * n :] * theta["l0_m"] / com_weight) ** 2)))
    out.rss = rss
    out.residual_lag1 = _lag1_autocorrelation(r, n)
    out.n_parameters = p
    out.n_residuals = n_res
    set_information_criteria(out, n_res)
    out.n_evaluations = counter[0]
    out.fitted_grf = _filtered(data, sim[0])
    return out


def _lag1_autocorrelation(r: np.ndarray, n: int) -> float:
    # mean lag-1 autocorrelation of the four residual blocks (GRF x, y; CoM x, y)
    values = []
    for block in r.reshape(4, n):
        centred = block - block.mean()
        denominator = float(centred @ centred)
        if denominator > 0:
            values.append(float(centred[1:] @ centred[:-1]) / denominator)
    return float(np.mean(values)) if values else math.nan


def set_information_criteria(fit: StanceFit, n_effective: float) -> None:
    """AIC and BIC of ``fit`` on ``n_effective`` independent residuals.

    AIC = n_e ln(RSS/n) + 2p, BIC = n_e ln(RSS/n) + p ln n_e: the Gaussian log-likelihood of
    ``n_residuals`` residuals of which only ``n_effective`` are independent.
    """
    if fit.n_residuals == 0 or not fit.rss > 0:
        return
    fit.n_effective = float(n_effective)
    log_term = n_effective * math.log(fit.rss / fit.n_residuals)
    fit.aic = log_term + 2 * fit.n_parameters
    fit.bic = log_term + fit.n_parameters * math.log(n_effective)


def compare_models(fits: list[StanceFit]) -> str:
    """Set every fit's AIC and BIC on the stance's effective number of residuals; the preferred model.

    Residuals of measured, low-pass filtered GRF and of an integrated CoM are correlated, so
    ``n`` samples carry fewer than ``n`` independent residuals and a BIC on ``n`` prefers any
    extra parameter that follows the correlated misfit. The effective number is the AR(1)
    one, n_e = n (1 − ρ)/(1 + ρ), with ρ the lag-1 autocorrelation of the residuals of the
    stance's simplest fitted model (the conservative one when fitted: the same n_e for every
    model of the stance, so that their criteria compare). White residuals give n_e ≈ n. The
    Jacobian's intervals, which assumed n independent residuals, are widened by √(n/n_e).
    """
    reference = next(
        (f for f in sorted(fits, key=lambda f: f.n_parameters) if math.isfinite(f.residual_lag1)),
        None,
    )
    if reference is not None:
        rho = min(max(reference.residual_lag1, 0.0), 0.99)
        for fit in fits:
            n_effective = max(fit.n_residuals * (1.0 - rho) / (1.0 + rho), fit.n_parameters + 2.0)
            if math.isfinite(fit.n_effective) and fit.n_effective > 0:
                # the Jacobian's intervals assumed n independent residuals: widen by √(n/n_e)
                widen = math.sqrt(fit.n_effective / n_effective)
                fit.intervals = {k: v * widen for k, v in fit.intervals.items()}
                fit.k_hat_interval *= widen
            set_information_criteria(fit, n_effective)
    return preferred(fits)


def fit_trial_models(stances, *, models=tuple(MODELS)) -> list[list[StanceFit]]:
    """Every model fitted to every stance: ``[[fit per model] per stance]``, compared by
    :func:`compare_models`."""
    if isinstance(stances, StanceData):
        stances = [stances]
    out = [[fit_stance(s, name) for name in models] for s in stances]
    for fits in out:
        compare_models(fits)
    return out


#: BIC differences up to this are "not worth more than a bare mention" (Kass & Raftery 1995):
#: within it the model with fewer parameters is preferred.
BIC_TIE = 2.0


def preferred(fits: list[StanceFit]) -> str:
    """The preferred model among the ``ok`` fits: the fewest parameters within :data:`BIC_TIE`
    of the smallest BIC (then the smallest BIC); ``""`` if no fit is ``ok``."""
    ok = [f for f in fits if f.status == "ok" and math.isfinite(f.bic)]
    if not ok:
        return ""
    best = min(f.bic for f in ok)
    close = [f for f in ok if f.bic <= best + BIC_TIE]
    return min(close, key=lambda f: (f.n_parameters, f.bic)).model


def synthetic_stances(*, epsilon: float = 0.0, eta: float = 0.0, k_hat: float = 5.05,
                      phi0_deg: float = 64.4, gr: float = 1.5, mass_kg: float = 0.2,
                      l0_m: float = 0.1, dt_s: float = 0.001, grf_noise_bw: float = 0.01,
                      com_noise_m: float = 2e-4, seed: int = 0,
                      with_events: bool = False):  # fmt: skip
    """One stance of a balanced family orbit, in SI with seeded Gaussian noise (the fit's oracle).

    The orbit: conservative fixed point at (k̂, φ0, GR) continued to the member (ε, η) with its
    balancing damping (:func:`pipeline.bslip.family.fixed_point.balanced_fixed_point`).
    With ``with_events`` also a dict of the other legs' events in the stance's time (s):
    ``other_takeoff_s`` (the previous leg leaves: the end of the first double support) and
    ``other_touchdown_s`` (the next leg lands: the start of the second), and the exact CoM
    velocity at every sample, ``com_velocity`` (n, 2) m/s (noise-free, as a fused CoM's).
    """

    base = fixed_point_at_gr(k_hat, gr=gr, phi0_deg=phi0_deg)
    energy = base.y_hat + base.gr**2 / 2 + base.psi**2 / 2
    fp = balanced_fixed_point(FamilyParams(k_hat, epsilon=epsilon, eta=eta), angle_deg=phi0_deg,
                              energy_hat=energy, conservative=(base.x_rel_hat, base.y_hat, base.gr))  # fmt: skip
    if fp.status != "ok":
        raise ValueError(f"no balanced orbit for epsilon {epsilon}, eta {eta}: {fp.status}")
    st = R.step(fp.z, fp.params, policy_code=0, angle=math.radians(phi0_deg), rtol=1e-11,
                atol=1e-12, dense=True)  # fmt: skip
    t_td, t_to, period = (e[1] for e in st.events)
    p = fp.params.vector()
    foot_new = next(c[5] for _, _, _, c in st.segments if c[4] > 0.5)
    g = GRAVITY_M_S2
    omega = math.sqrt(k_hat * g / l0_m)
    unit = g / omega**2
    contact = period - t_td + t_to
    t_si = np.arange(0.0, contact / omega, dt_s)
    tau = t_si * omega
    n = tau.size
    grf = np.zeros((n, 2, 2))
    com = np.zeros((n, 2))
    first = tau <= period - t_td
    a = _leg_samples(st.segments, t_td + tau[first], foot_new, p)
    grf[first, 0] = a[:, :2]
    com[first] = np.column_stack([a[:, 4] + foot_new, a[:, 5]])
    b_other = np.nan_to_num(_leg_samples(st.segments, t_td + tau[first], 0.0, p)[:, :2])
    grf[first, 1] = b_other
    s = tau[~first] - (period - t_td)
    b = _leg_samples(st.segments, s, 0.0, p)
    grf[~first, 0] = b[:, :2]
    com[~first] = np.column_stack([b[:, 4] + foot_new, b[:, 5]])
    grf[~first, 1] = np.nan_to_num(_leg_samples(st.segments, s, foot_new, p)[:, :2])
    # the CoM velocity at TD from the event state
    s_td = st.events[0][2]
    rng = np.random.default_rng(seed)
    bw = mass_kg * g
    noisy_grf = grf * bw + rng.normal(0.0, grf_noise_bw * bw, grf.shape)
    noisy_com = com * unit + rng.normal(0.0, com_noise_m, com.shape)
    data = StanceData(
        t=t_si,
        grf=noisy_grf,
        com=noisy_com,
        com_velocity0=np.array([s_td[2], s_td[3]]) * g / omega,
        foot_x=foot_new * unit,
        mass_kg=mass_kg,
    )
    if not with_events:
        return data
    step_time = np.where(first, t_td + tau, tau - (period - t_td))  # the orbit is periodic
    velocity = np.full((n, 2), np.nan)
    for t0, t1, sol, _ in st.segments:
        for i in np.flatnonzero((step_time >= t0 - 1e-9) & (step_time <= t1 + 1e-9)):
            velocity[i] = sol(min(max(step_time[i], t0), t1))[2:4]
    events = {
        "other_takeoff_s": (t_to - t_td) / omega,
        "other_touchdown_s": period / omega,
        "com_velocity": velocity * g / omega,
    }
    return data, events

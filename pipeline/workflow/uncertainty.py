"""Monte Carlo uncertainty intervals of a trial's template parameters.

Each draw perturbs every input the method has and re-runs
:func:`pipeline.workflow.process.process_signals` on the synchronized signals already
in memory (no file is read again, Winter's residual analysis is skipped):

``landmark_noise``
    white noise on every landmark coordinate, at the level its DLT reconstruction
    residuals show (:func:`landmark_noise_sd_m`);
``force_noise``
    white noise on each plate's force at the s.d. of its unloaded samples, and on the
    CoP at the moment noise over the vertical force (:func:`plate_noise_sd`);
``filter_cutoffs``
    both cutoffs drawn uniformly between the set cutoff and Winter's proposal, widened
    by ``[uncertainty] cutoff_margin`` (:func:`cutoff_range`);
``event_threshold``
    the touch-down threshold drawn uniformly over ``force_threshold_range_n``;
``body_mass``
    normal, s.d. ``body_mass_sd_kg``;
``com_position``, ``com_drift``
    a constant offset (s.d. ``com_position_sd_mm`` per axis) and a linear drift over the
    recording (s.d. ``com_drift_sd_mm`` per axis at its end) added to the kinematic CoM:
    the segment model's error, which the forces cannot see (they fix only accelerations).

The interval of a parameter is the central ``confidence_level`` percentile interval
of its draws (2.5 and 97.5 percentiles by default). Each draw has its own random
stream, spawned from the seed, the trial id and the draw's number, so the intervals do
not depend on workers, chunking or the order of the trials. docs/method.md section 9
says what the intervals include and exclude.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pandas as pd

from pipeline.errors import DataError, GroundrunError
from pipeline.timeseries import TimeSeries
from pipeline.trial import load_trial
from pipeline.workflow.load import load_synchronized
from pipeline.workflow.outputs import trial_provenance
from pipeline.workflow.process import TrialResult, process_signals, trial_meta
from pipeline.workflow.tables import TrialMeta

Settings = Mapping[str, Mapping[str, Any]]

SOURCES = (
    "landmark_noise",
    "force_noise",
    "filter_cutoffs",
    "event_threshold",
    "body_mass",
    "com_position",
    "com_drift",
)
# the noise sources are many numbers per draw: their shares come from draws with that
# source alone; the others' from a regression of the full draws on their values
NOISE_SOURCES = ("landmark_noise", "force_noise")
STEP_PARAMETERS = ("k_hat", "psi", "gr")
TRIAL_PARAMETERS = ("alpha0_deg", "phi0_deg", "k_hat_mean", "psi_mean", "gr_mean")

STEP_CI_COLUMNS = [f"{p}_ci_{end}" for p in STEP_PARAMETERS for end in ("low", "high")]
TRIAL_CI_COLUMNS = [f"{p}_ci_{end}" for p in TRIAL_PARAMETERS for end in ("low", "high")] + [
    "uncertainty_draws"
]

UNCERTAINTY_COLUMNS = [
    "trial_id",
    "animal_id",
    "step",
    "parameter",
    "estimate",
    "n_draws",
    "n_failed",
    "mean",
    "sd",
    "ci_low",
    "ci_high",
    "confidence_level",
    *(f"share_{s}" for s in SOURCES),
]

_STREAMS = {"all": 0, "landmark_noise": 1, "force_noise": 2, "description_error": 3}
# samples either side of a loaded sample that still count as loaded when the unloaded
# samples' s.d. is measured (the force's ramps and the filter's reach)
_LOADED_MARGIN_S = 0.01
_MIN_UNLOADED_SAMPLES = 20


@dataclass(frozen=True)
class UncertaintyPriors:
    """The ``[uncertainty]`` settings in SI units.

    Attributes
    ----------
    com_position_sd_m, com_drift_sd_m : float
        S.d. per axis of the kinematic CoM's constant offset and of its drift reached at
        the end of the recording (m).
    body_mass_sd_kg : float
    force_threshold_range_n : (float, float)
        The touch-down threshold's range (N).
    cutoff_margin : float
        The cutoffs' range is widened by this fraction on either side.
    landmark_noise_sd_m : float
        Per-axis landmark noise where the kinematics carry no DLT residual (m).
    confidence_level : float
    share_draws_fraction : float
        Draws with one noise source alone, as a fraction of the draws (at least 10).
    """

    com_position_sd_m: float
    com_drift_sd_m: float
    body_mass_sd_kg: float
    force_threshold_range_n: tuple[float, float]
    cutoff_margin: float
    landmark_noise_sd_m: float
    confidence_level: float
    share_draws_fraction: float

    @classmethod
    def from_settings(cls, settings: Settings) -> UncertaintyPriors:
        """Read the ``[uncertainty]`` table (mm converted to m)."""
        u = settings["uncertainty"]
        low, high = u["force_threshold_range_n"]
        return cls(
            com_position_sd_m=1e-3 * float(u["com_position_sd_mm"]),
            com_drift_sd_m=1e-3 * float(u["com_drift_sd_mm"]),
            body_mass_sd_kg=float(u["body_mass_sd_kg"]),
            force_threshold_range_n=(float(low), float(high)),
            cutoff_margin=float(u["cutoff_margin"]),
            landmark_noise_sd_m=1e-3 * float(u["landmark_noise_mm"]),
            confidence_level=float(u["confidence_level"]),
            share_draws_fraction=float(u["share_draws_fraction"]),
        )


def landmark_noise_sd_m(residual_m: np.ndarray, *, fallback_m: float) -> float:
    """Per-axis s.d. of a landmark's position noise from its DLT ray residuals (m).

    For two cameras the residual (:mod:`pipeline.physics.xray.dlt`) is the distance
    between the two rays; with independent ray errors of s.d. σ across each ray, its
    mean square is 2σ². A coordinate seen by one camera carries σ, one seen by both
    σ/√2: σ = RMS(residual)/√2 is taken for every axis (the larger, conservative value).

    Parameters
    ----------
    residual_m : ndarray, shape (n,)
        The landmark's residual per frame (m), NaN where not reconstructed.
    fallback_m : float
        Returned where no residual is finite (3-D exports without residuals).
    """
    residual = np.asarray(residual_m, dtype=float)
    finite = residual[np.isfinite(residual)]
    if finite.size == 0:
        return float(fallback_m)
    return float(np.sqrt(np.mean(finite**2) / 2.0))


@dataclass(frozen=True)
class PlateNoise:
    """A plate's noise in the travel frame: force (N) and moment (N·m) s.d. per axis."""

    force_sd_n: np.ndarray
    moment_sd_nm: np.ndarray


def plate_noise_sd(
    force: np.ndarray, moment: np.ndarray, *, threshold_n: float, sample_rate_hz: float
) -> PlateNoise | None:
    """The s.d. of a plate's unloaded samples (the bias window's spread), per axis.

    Unloaded: the vertical (y) force below ``threshold_n`` and at least 10 ms from any
    loaded sample. None with fewer than 20 such samples.
    """
    force = np.asarray(force, dtype=float)
    loaded = ~(np.abs(force[:, 1]) < threshold_n)
    reach = max(1, round(_LOADED_MARGIN_S * sample_rate_hz))
    near = np.convolve(loaded.astype(float), np.ones(2 * reach + 1), mode="same") > 0
    unloaded = ~near & np.all(np.isfinite(force), axis=1) & np.all(np.isfinite(moment), axis=1)
    if unloaded.sum() < _MIN_UNLOADED_SAMPLES:
        return None
    return PlateNoise(
        np.std(force[unloaded], axis=0, ddof=1),
        np.std(np.asarray(moment)[unloaded], axis=0, ddof=1),
    )


def cutoff_range(
    configured_hz: float, proposed_hz: float, *, margin: float, nyquist_hz: float
) -> tuple[float, float]:
    """The cutoffs a draw takes: between the set cutoff and Winter's proposal, widened.

    ``[min(c, p)(1 − margin), max(c, p)(1 + margin)]``, kept below 95 % of the Nyquist
    frequency; the set cutoff ± margin where the residual analysis proposed none.
    """
    values = [configured_hz] + ([proposed_hz] if math.isfinite(proposed_hz) else [])
    low = min(values) * (1.0 - margin)
    high = min(max(values) * (1.0 + margin), 0.95 * nyquist_hz)
    return float(max(low, 1.0)), float(max(high, low))


@dataclass(frozen=True)
class NoiseModel:
    """What a trial's draws perturb, measured on the trial itself."""

    landmark_sd_m: dict[str, float]
    plates: list[PlateNoise | None]
    force_cutoff_range_hz: tuple[float, float]
    kinematics_cutoff_range_hz: tuple[float, float]
    notes: list[str] = field(default_factory=list)


def noise_model(
    forces: list[TimeSeries],
    kinematics: TimeSeries,
    point_trial_row: Mapping[str, Any],
    *,
    settings: Settings,
    priors: UncertaintyPriors,
) -> NoiseModel:
    """Measure the noise levels and cutoff ranges of one trial (see the module docstring)."""
    notes = []
    channels = [
        n
        for n, v in kinematics.data.items()
        if v.ndim >= 2 and not n.startswith(("residual_", "gap_filled_"))
    ]
    landmark_sd = {}
    for name in channels:
        residual = kinematics.data.get(f"residual_{name}")
        landmark_sd[name] = landmark_noise_sd_m(
            np.full(1, np.nan) if residual is None else residual,
            fallback_m=priors.landmark_noise_sd_m,
        )
    threshold = float(settings["events"]["force_threshold_n"])
    plates = []
    for index, series in enumerate(forces):
        noise = plate_noise_sd(
            series["force"],
            series["moment"],
            threshold_n=threshold,
            sample_rate_hz=series.sample_rate_hz,
        )
        if noise is None:
            notes.append(f"plate {index + 1}: too few unloaded samples, force noise not drawn")
        plates.append(noise)
    f_set = settings["filter"]
    nyquist = kinematics.sample_rate_hz / 2.0
    ranges = [
        cutoff_range(
            float(f_set[key]),
            float(point_trial_row.get(f"residual_{key}", math.nan)),
            margin=priors.cutoff_margin,
            nyquist_hz=nyquist,
        )
        for key in ("force_cutoff_hz", "kinematics_cutoff_hz")
    ]
    return NoiseModel(landmark_sd, plates, ranges[0], ranges[1], notes)


def trial_key(trial_id: str) -> int:
    """A stable 63-bit integer of the trial id: the trial's part of every draw's seed."""
    return int.from_bytes(hashlib.sha256(str(trial_id).encode()).digest()[:8], "big") >> 1


def draw_rng(seed: int, trial_id: str, stream: str, draw: int) -> np.random.Generator:
    """The random stream of one draw (independent of every other draw and trial)."""
    return np.random.default_rng(
        np.random.SeedSequence(int(seed), spawn_key=(trial_key(trial_id), _STREAMS[stream], draw))
    )


def _draw_inputs(
    rng: np.random.Generator,
    forces: list[TimeSeries],
    kinematics: TimeSeries,
    meta: TrialMeta,
    settings: Settings,
    model: NoiseModel,
    priors: UncertaintyPriors,
    active: frozenset[str],
) -> tuple[list[TimeSeries], TimeSeries, TrialMeta, dict, np.ndarray, dict[str, float]]:
    """One draw's perturbed inputs; every value is drawn (fixed stream order), inactive ones unused."""
    time = kinematics.time
    n = time.size
    scalars = {
        "force_cutoff_hz": float(rng.uniform(*model.force_cutoff_range_hz)),
        "kinematics_cutoff_hz": float(rng.uniform(*model.kinematics_cutoff_range_hz)),
        "force_threshold_n": float(rng.uniform(*priors.force_threshold_range_n)),
        "body_mass_kg": float(rng.normal(0.0, priors.body_mass_sd_kg)),
    }
    position = rng.normal(0.0, priors.com_position_sd_m, 3)
    drift = rng.normal(0.0, priors.com_drift_sd_m, 3)
    landmark_noise = {
        name: rng.standard_normal((n, 3)) * sd for name, sd in model.landmark_sd_m.items()
    }
    plate_noise = [rng.standard_normal((n, 5)) for _ in forces]

    if "landmark_noise" in active:
        kinematics = kinematics.with_data(
            {name: kinematics[name] + noise for name, noise in landmark_noise.items()}
        )
    if "force_noise" in active:
        drawn = []
        for series, unit, noise in zip(forces, plate_noise, model.plates):
            if noise is None:
                drawn.append(series)
                continue
            force = series["force"] + unit[:, :3] * noise.force_sd_n
            cop = series["cop"].copy()
            with np.errstate(divide="ignore", invalid="ignore"):
                vertical = np.abs(series["force"][:, 1])
                # CoP x from the moment about z, CoP z from the moment about x (y up)
                cop[:, 0] += unit[:, 3] * noise.moment_sd_nm[2] / vertical
                cop[:, 2] += unit[:, 4] * noise.moment_sd_nm[0] / vertical
            drawn.append(series.with_data({"force": force, "cop": cop}))
        forces = drawn
    draw_settings = {name: dict(settings[name]) for name in settings}
    if "filter_cutoffs" in active:
        draw_settings["filter"]["force_cutoff_hz"] = scalars["force_cutoff_hz"]
        draw_settings["filter"]["kinematics_cutoff_hz"] = scalars["kinematics_cutoff_hz"]
    if "event_threshold" in active:
        threshold = scalars["force_threshold_n"]
        draw_settings["events"]["force_threshold_n"] = threshold
        hysteresis = float(settings["events"]["hysteresis_n"])
        draw_settings["events"]["hysteresis_n"] = min(hysteresis, 0.5 * threshold)
    if "body_mass" in active:
        meta = replace(meta, body_mass_kg=float(meta.body_mass_kg) + scalars["body_mass_kg"])
    ramp = (time - time[0]) / max(time[-1] - time[0], 1e-12)
    offset = np.zeros((n, 3))
    if "com_position" in active:
        offset += position
    if "com_drift" in active:
        offset += ramp[:, None] * drift
    values = {
        **scalars,
        **{f"com_position_{a}_m": float(v) for a, v in zip("xyz", position)},
        **{f"com_drift_{a}_m": float(v) for a, v in zip("xyz", drift)},
    }
    return forces, kinematics, meta, draw_settings, offset, values


# which drawn scalars belong to which source (for the regression shares)
_SCALARS_OF = {
    "filter_cutoffs": ("force_cutoff_hz", "kinematics_cutoff_hz"),
    "event_threshold": ("force_threshold_n",),
    "body_mass": ("body_mass_kg",),
    "com_position": tuple(f"com_position_{a}_m" for a in "xyz"),
    "com_drift": tuple(f"com_drift_{a}_m" for a in "xyz"),
}


def _outputs(result) -> dict[str, float]:
    row = {}
    for step in result.steps:
        for name in STEP_PARAMETERS:
            row[f"{name}_step{int(step['step'])}"] = float(step[name])
    for name in TRIAL_PARAMETERS:
        row[name] = float(result.trial[name])
    return row


def monte_carlo_draws(
    forces: list[TimeSeries],
    kinematics: TimeSeries,
    meta: TrialMeta,
    *,
    settings: Settings,
    model: NoiseModel,
    seed: int,
    draws: Iterable[int],
    stream: str = "all",
    com_offset_m: np.ndarray | None = None,
) -> pd.DataFrame:
    """Run the given draws of one trial: one row per draw with the drawn values and the results.

    Parameters
    ----------
    forces, kinematics, meta
        As for :func:`pipeline.workflow.process.process_signals` (synchronized signals).
    settings : Settings
        With the ``[uncertainty]`` table.
    model : NoiseModel
        From :func:`noise_model`.
    seed : int
    draws : iterable of int
        Draw numbers: draw ``i`` gives the same row whichever other draws run with it.
    stream : {"all", "landmark_noise", "force_noise"}
        Every source perturbed, or that noise source alone (for its variance share).
    com_offset_m : ndarray, shape (n, 3), optional
        A CoM error already in the data (the synthetic coverage studies), kept in every draw.

    Returns
    -------
    DataFrame
        ``draw``, ``status`` (``"ok"`` or the error), the drawn scalars and one column per
        parameter (``k_hat_step1`` ... and the trial's ``alpha0_deg`` ...; NaN where failed).
    """
    priors = UncertaintyPriors.from_settings(settings)
    active = frozenset(SOURCES) if stream == "all" else frozenset({stream})
    rows = []
    for draw in draws:
        rng = draw_rng(seed, meta.trial_id, stream, int(draw))
        f, k, m, s, offset, values = _draw_inputs(
            rng, forces, kinematics, meta, settings, model, priors, active
        )
        if com_offset_m is not None:
            offset = offset + com_offset_m
        row: dict[str, Any] = {"draw": int(draw), **values}
        try:
            result = process_signals(
                f, k, m, settings=s, com_offset_m=offset, residual_analysis=False
            )
            row.update(status="ok", **_outputs(result))
        except (GroundrunError, ValueError, FloatingPointError) as exc:
            row["status"] = str(exc).replace("\n", " ")
        rows.append(row)
    return pd.DataFrame(rows)


def _percentiles(level: float) -> tuple[float, float]:
    tail = 100.0 * (1.0 - level) / 2.0
    return tail, 100.0 - tail


def _shares(full: pd.DataFrame, alone: Mapping[str, pd.DataFrame], column: str) -> dict[str, float]:
    """Each source's share of the column's variance over the full draws."""
    ok = full[column].notna() if column in full else pd.Series(False, index=full.index)
    y = full.loc[ok, column].to_numpy(dtype=float) if ok.any() else np.empty(0)
    shares = dict.fromkeys(SOURCES, math.nan)
    if y.size < 3 or np.var(y) == 0:
        return shares
    total = float(np.var(y, ddof=1))
    names = [c for source in _SCALARS_OF.values() for c in source]
    x = full.loc[ok, names].to_numpy(dtype=float)
    spread = x.std(axis=0, ddof=1)
    used = spread > 0
    if y.size > used.sum() + 1:
        design = np.column_stack([np.ones(y.size), (x[:, used] - x[:, used].mean(0))])
        coef, *_ = np.linalg.lstsq(design, y, rcond=None)
        beta = np.zeros(len(names))
        beta[used] = coef[1:]
        contribution = beta**2 * spread**2
        for source, columns in _SCALARS_OF.items():
            idx = [names.index(c) for c in columns]
            shares[source] = float(np.sum(contribution[idx]) / total)
    for source, table in alone.items():
        if column in table and table[column].notna().sum() >= 3:
            shares[source] = float(np.var(table[column].dropna(), ddof=1) / total)
    return shares


@dataclass
class TrialUncertainty:
    """One trial's Monte Carlo: its draws, summary rows and the interval columns.

    Attributes
    ----------
    draws : DataFrame
        :func:`monte_carlo_draws` over every source.
    summary : DataFrame
        ``UNCERTAINTY_COLUMNS``: one row per (step, parameter); step 0 is the trial.
    step_columns : dict of int to dict
        ``<name>_ci_low`` / ``_ci_high`` for each step's k̂, ψ, GR, by step number.
    trial_columns : dict
        The same for the trial's parameters, and ``uncertainty_draws`` (successful draws).
    notes : list of str
        Sources not drawn, and failed draws.
    """

    draws: pd.DataFrame
    summary: pd.DataFrame
    step_columns: dict[int, dict[str, float]]
    trial_columns: dict[str, float]
    notes: list[str] = field(default_factory=list)


def trial_uncertainty(
    forces: list[TimeSeries],
    kinematics: TimeSeries,
    meta: TrialMeta,
    point,
    *,
    settings: Settings,
    n_draws: int,
    seed: int,
    com_offset_m: np.ndarray | None = None,
) -> TrialUncertainty:
    """The seeded Monte Carlo of one trial (see the module docstring).

    Parameters
    ----------
    forces, kinematics, meta
        The synchronized signals and trial metadata of ``point``.
    point : TrialResult
        The trial's point estimate (:func:`pipeline.workflow.process.process_signals`):
        its Winter proposals set the cutoffs' range, its values the ``estimate`` column.
    settings : Settings
    n_draws : int
        Draws over every source; the noise sources' shares add ``share_draws_fraction``
        of this (at least 10) with that source alone.
    seed : int
    com_offset_m : ndarray, shape (n, 3), optional
        A known CoM error in the data, kept in every draw (synthetic studies).

    Returns
    -------
    TrialUncertainty
    """
    if n_draws < 2:
        raise ValueError("the Monte Carlo needs at least 2 draws")
    priors = UncertaintyPriors.from_settings(settings)
    model = noise_model(forces, kinematics, point.trial, settings=settings, priors=priors)
    common = dict(settings=settings, model=model, seed=seed, com_offset_m=com_offset_m)
    full = monte_carlo_draws(forces, kinematics, meta, draws=range(n_draws), **common)
    n_alone = max(10, math.ceil(priors.share_draws_fraction * n_draws))
    alone = {
        source: monte_carlo_draws(
            forces, kinematics, meta, draws=range(n_alone), stream=source, **common
        )
        for source in NOISE_SOURCES
    }
    low_q, high_q = _percentiles(priors.confidence_level)
    ok = full["status"] == "ok"
    rows = []
    step_columns: dict[int, dict[str, float]] = {}
    trial_columns: dict[str, float] = {"uncertainty_draws": int(ok.sum())}
    targets = [
        (int(s["step"]), name, float(s[name])) for s in point.steps for name in STEP_PARAMETERS
    ]
    targets += [(0, name, float(point.trial[name])) for name in TRIAL_PARAMETERS]
    for step, name, estimate in targets:
        column = name if step == 0 else f"{name}_step{step}"
        values = full.loc[ok, column].to_numpy(dtype=float) if column in full else np.empty(0)
        values = values[np.isfinite(values)]
        if values.size >= 2:
            ci_low, ci_high = (float(v) for v in np.percentile(values, [low_q, high_q]))
            mean, sd = float(values.mean()), float(values.std(ddof=1))
        else:
            ci_low = ci_high = mean = sd = math.nan
        shares = _shares(full.loc[ok], alone, column)
        rows.append(
            {
                "trial_id": meta.trial_id,
                "animal_id": meta.animal_id,
                "step": step,
                "parameter": name,
                "estimate": estimate,
                "n_draws": int(values.size),
                "n_failed": int(n_draws - values.size),
                "mean": mean,
                "sd": sd,
                "ci_low": ci_low,
                "ci_high": ci_high,
                "confidence_level": priors.confidence_level,
                **{f"share_{s}": shares[s] for s in SOURCES},
            }
        )
        target = trial_columns if step == 0 else step_columns.setdefault(step, {})
        target[f"{name}_ci_low"], target[f"{name}_ci_high"] = ci_low, ci_high
    notes = list(model.notes)
    failed = int((~ok).sum())
    if failed:
        first = full.loc[~ok, "status"].iloc[0]
        notes.append(f"{failed} of {n_draws} uncertainty draws failed (first: {first})")
    summary = pd.DataFrame(rows, columns=UNCERTAINTY_COLUMNS)
    return TrialUncertainty(full, summary, step_columns, trial_columns, notes)


def process_trial_with_uncertainty(
    trial_dir,
    *,
    settings: Settings,
    n_draws: int,
    seed: int,
    lab=None,
    fits: bool = False,
) -> TrialResult:
    """:func:`pipeline.workflow.process.process_trial` and the trial's Monte Carlo on the same signals.

    The files are read once; the draws re-run the stages after synchronization. The
    result's ``uncertainty`` holds the :class:`TrialUncertainty`, its steps and trial rows
    the interval columns (``STEP_CI_COLUMNS``, ``TRIAL_CI_COLUMNS``) and its warnings the
    Monte Carlo's notes. ``fits`` fits the BSLIP family to the measured stances, as
    :func:`~pipeline.workflow.process.process_trial` does (the draws never fit).
    """
    trial = load_trial(trial_dir, lab=lab)
    load_warnings: list[DataError] = []
    synced = load_synchronized(trial, settings, warnings=load_warnings)
    meta = trial_meta(trial, settings)
    result = process_signals(synced.forces, synced.kinematics, meta, settings=settings, fits=fits)
    result.warnings[:0] = [str(w) for w in load_warnings]
    result.provenance = {**trial_provenance(trial, synced, settings), **result.provenance}
    mc = trial_uncertainty(
        synced.forces,
        synced.kinematics,
        meta,
        result,
        settings=settings,
        n_draws=n_draws,
        seed=seed,
    )
    for row in result.steps:
        row.update(mc.step_columns.get(int(row["step"]), {}))
    result.trial.update(mc.trial_columns)
    if mc.notes:
        result.warnings += mc.notes
        result.trial["warnings"] = "; ".join(result.warnings)
    result.uncertainty = mc
    return result


def uncertainty_table(trials: Mapping[str, TrialUncertainty]) -> pd.DataFrame:
    """``uncertainty.csv``: every trial's summary rows (``UNCERTAINTY_COLUMNS``), in batch order."""
    frames = [t.summary for t in trials.values()]
    if not frames:
        return pd.DataFrame(columns=UNCERTAINTY_COLUMNS)
    return pd.concat(frames, ignore_index=True)[UNCERTAINTY_COLUMNS]


def description_error(
    time: np.ndarray, *, trial_id: str, settings: Settings, seed: int
) -> tuple[np.ndarray, float]:
    """One trial description's error drawn from the ``[uncertainty]`` priors.

    What a coverage study puts into synthetic trials with known truth: the kinematic
    CoM's offset and drift (pass it as ``com_offset_m`` to
    :func:`pipeline.workflow.process.process_signals` and :func:`trial_uncertainty`) and
    the error of the stated body mass. Its stream is separate from every draw's.

    Returns
    -------
    com_offset_m : ndarray, shape (n, 3)
        Constant offset plus linear drift from the first sample (m).
    body_mass_error_kg : float
    """
    priors = UncertaintyPriors.from_settings(settings)
    rng = draw_rng(seed, trial_id, "description_error", 0)
    position = rng.normal(0.0, priors.com_position_sd_m, 3)
    drift = rng.normal(0.0, priors.com_drift_sd_m, 3)
    mass = float(rng.normal(0.0, priors.body_mass_sd_kg))
    time = np.asarray(time, dtype=float)
    ramp = (time - time[0]) / max(time[-1] - time[0], 1e-12)
    return position + ramp[:, None] * drift, mass

"""Synthetic quail trials: the whole chain from a seed to a trial folder with its truth.

:func:`build_trial` draws the bird (:mod:`pipeline.synth.draw`), runs its BSLIP gait
(:mod:`pipeline.synth.gait`), dresses it with a skeleton (:mod:`pipeline.synth.skeleton`),
images it through two distorted x-ray cameras (:mod:`pipeline.synth.imaging`), measures it
with two force plates in volts (:mod:`pipeline.synth.forces`), computes the truth
(:mod:`pipeline.synth.truth`) and renders every file in memory; :func:`generate_trials`
writes ``n`` of them. One :class:`numpy.random.SeedSequence` per batch is spawned into one
generator per trial, so trial *i* of seed *S* is the same whatever ``n`` is, and the same
seed writes byte-identical files (no timestamps anywhere).

Gait layout: the gait starts at the lower turning point of foot 0 (a steady fixed point);
foot 2 stands on plate 1 and foot 3 on plate 2, the plates in line along x, 2 mm apart,
centred on the cameras' field; feet 1 and 4 land off the plates. The kinematic recording
runs from plate 1's touch-down minus ``pre_touchdown_s`` to plate 2's take-off plus
``post_takeoff_s``; the force record starts ``force_lead_samples`` earlier (the offset
between the streams, recovered from the trigger channel) and ends ``force_tail_samples``
later.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from pipeline.errors import UsageError
from pipeline.io.segment_table import load_segment_table
from pipeline.synth import forces as F
from pipeline.synth import imaging, lab_styles
from pipeline.synth import writers as W
from pipeline.synth.draw import TemplateParameters, draw_template_parameters
from pipeline.synth.failures import margin_ok, variant_model
from pipeline.synth.gait import BirdGait, GaitModel, simulate_gait
from pipeline.synth.skeleton import MARKER_NAMES, NON_CRITICAL_MARKERS, build_skeleton
from pipeline.synth.truth import criteria_truth, stance_truth, touchdown_angles
from pipeline.synth.writers import write_files

#: Indices of the feet on plate 1 and plate 2.
PLATE_FEET = (2, 3)
NOISE_LEVELS = ("default", "off")
FAIL_KINDS = ("cop_off_plate", "speed_change", "aerial", "phase_shift")
#: Which criterion each --fail variant violates (pipeline.method.criteria names).
FAIL_CRITERION = {
    "cop_off_plate": "cop_outside_plate",
    "speed_change": "speed_difference",
    "aerial": "aerial_phase",
    "phase_shift": "phase_shift",
}
SCHEMA = "groundrun-synthetic-truth/1"


@dataclass(frozen=True)
class SynthOptions:
    """How to generate a batch (the ``groundrun synth`` flags).

    Attributes
    ----------
    kinematics_format : {"xmalab", "dltdv"}
    force_format : {"lvm", "csv", "tdms", "c3d"}
    noise : {"default", "off"}
        ``"off"``: no digitizing noise, no gaps, no force noise and no drift (bias offsets,
        calibration, distortion and the stream offset stay: they are exactly removable).
    com_bias_mm : float
        Drift of the kinematic CoM along +x over the recording (mm), 0 = none.
    fail : str or None
        One of :data:`FAIL_KINDS`: every trial of the batch violates that criterion.
    lab_style : str
        ``"default"`` (the formats above, a complete ``trial.json`` per trial) or a key of
        :data:`pipeline.synth.lab_styles.LAB_STYLES`: another lab's conventions, with its
        ``lab.json`` (``kinematics_format`` and ``force_format`` are then the style's).
    leg_lengthening : float
        ε of the BSLIP family (docs/bslip_family.md): every leg's rest length grows by this
        fraction over its stance, with the leg damping that balances it on a periodic orbit;
        0 = the conservative BSLIP.
    """

    kinematics_format: str = "xmalab"
    force_format: str = "lvm"
    noise: str = "default"
    com_bias_mm: float = 0.0
    fail: str | None = None
    leg_lengthening: float = 0.0
    lab_style: str = "default"


@dataclass
class SyntheticTrial:
    """One trial in memory: its files (relative path -> text or bytes) and its truth."""

    trial_id: str
    files: dict = field(default_factory=dict)
    truth: dict = field(default_factory=dict)
    gait: BirdGait | None = None
    skeleton: object = None


class _Redraw(Exception):
    """This draw cannot make a valid trial (layout, field of view, variant): draw again."""


def trial_rngs(seed: int, n: int) -> list[np.random.Generator]:
    """One independent generator per trial, spawned from ``seed`` (trial i does not depend on n)."""
    children = np.random.SeedSequence(int(seed)).spawn(int(n))
    return [np.random.default_rng(child) for child in children]


def _plate_layout(feet_x: np.ndarray, settings) -> float:
    """x-offset (m) putting foot 2 on plate 1 and foot 3 on plate 2, feet 1 and 4 off them."""
    length = F.PLATE_SIZE_M[0]
    pitch = length + F.PLATE_GAP_M
    m_in = settings["plate_margin_m"]
    m_off = 0.004
    c1 = -pitch / 2
    f1, f2, f3, f4 = (feet_x[i] for i in (1, 2, 3, 4))
    # a = position of foot 2 relative to plate 1's centre
    lo = max(
        -length / 2 + m_in,
        pitch - length / 2 + m_in - (f3 - f2),
        pitch + length / 2 + m_off - (f4 - f2),
    )
    hi = min(
        length / 2 - m_in, pitch + length / 2 - m_in - (f3 - f2), (f2 - f1) - length / 2 - m_off
    )
    if lo > hi:
        raise _Redraw("steps do not fit the in-line plates")
    return c1 + 0.5 * (lo + hi) - f2


def _gait_for(params: TemplateParameters, fail: str | None, settings, lengthening: float = 0.0):
    """The gait model and (for the walking variant, changed) bird parameters of a trial."""
    if lengthening:
        return _lengthening_gait(params, lengthening), params
    base = GaitModel(
        k_hat=params.k_hat,
        policy="aperture",
        angle_deg=params.phi0_deg,
        start_state=(params.x_rel_hat, params.y_hat, params.gr, 0.0),
    )
    if fail in (None, "cop_off_plate"):
        return base, params
    out = variant_model(base, params, fail, settings=settings)
    if out is None:
        raise _Redraw(f"no {fail} gait for this bird")
    return out


def _lengthening_gait(params: TemplateParameters, lengthening: float) -> GaitModel:
    """The balanced orbit of the lengthening BSLIP at the drawn (k̂, φ0) and the drawn orbit's Ê."""
    from pipeline.bslip.family.fixed_point import balanced_fixed_point
    from pipeline.bslip.family.model import FamilyParams

    psi = params.k_hat - math.hypot(params.x_rel_hat, params.y_hat)
    energy = params.y_hat + 0.5 * params.gr**2 + 0.5 * psi**2
    fp = balanced_fixed_point(
        FamilyParams(params.k_hat, epsilon=lengthening), angle_deg=params.phi0_deg,
        energy_hat=energy, conservative=(params.x_rel_hat, params.y_hat, params.gr),
    )  # fmt: skip
    if fp.status != "ok":
        raise _Redraw(f"no balanced lengthening orbit: {fp.status}")
    x_rel, y, speed, td_angle = fp.z
    return GaitModel(
        k_hat=params.k_hat,
        policy="aperture",
        angle_deg=params.phi0_deg,
        start_state=(x_rel, y, speed, 0.0),
        lengthening=lengthening,
        damping_hat=fp.params.c_hat,
        start_td_angle_deg=math.degrees(td_angle),
    )


def build_trial(rng: np.random.Generator, *, trial_id: str, animal_id: str, options: SynthOptions, settings) -> SyntheticTrial:  # fmt: skip
    """Draw and render one synthetic trial (nothing is written).

    Parameters
    ----------
    rng : numpy.random.Generator
        The trial's own generator.
    trial_id, animal_id : str
    options : SynthOptions
    settings : Settings
        Uses ``settings["synth"]`` and the pipeline's segment table.

    Returns
    -------
    SyntheticTrial
    """
    s = settings["synth"]
    for _attempt in range(int(s["max_draws"])):
        params = draw_template_parameters(rng, settings=s)
        try:
            return _render(
                rng,
                params,
                trial_id=trial_id,
                animal_id=animal_id,
                options=options,
                settings=settings,
            )
        except _Redraw:
            continue
    raise RuntimeError(f"{trial_id}: no valid synthetic trial in {s['max_draws']} draws")


def _render(
    rng, params: TemplateParameters, *, trial_id, animal_id, options: SynthOptions, settings
) -> SyntheticTrial:
    s = settings["synth"]
    noisy = options.noise == "default"
    model, params = _gait_for(params, options.fail, s, options.leg_lengthening)
    sim = simulate_gait(model, n_touchdowns=6, extra_time_hat=0.5)
    if sim.status != "ok" or len(sim.feet_x_hat) < 7:
        raise _Redraw(f"gait: {sim.status}")
    gait = BirdGait(sim, params.mass_kg, params.omega0_rad_s)
    x_offset = _plate_layout(gait.feet_x_m, s)
    td, to = gait.touchdown_s, gait.takeoff_s
    p1, p2 = PLATE_FEET
    pre = min(s["pre_touchdown_s"], 0.9 * (td[p1] - td[p1 - 1]))
    start = td[p1] - pre
    stop = min(to[p2] + s["post_takeoff_s"], to[p2 + 1] - 0.002, td[p2 + 3] - 0.002)
    rate = float(s["frame_rate_hz"])
    n_frames = math.floor((stop - start) * rate) + 1
    gait = replace(gait, x_offset_m=x_offset, time_offset_s=-start)
    time_s = np.arange(n_frames) / rate

    # skeleton ------------------------------------------------------------------------
    first_leg = "l" if rng.random() < 0.5 else "r"
    hold = {j: float(rng.uniform(*s["hold_range_s"])) for j in range(2, len(gait.feet_x_m))}
    for j in hold:
        hold[j] = _feasible_hold(gait, j, hold[j])
    style = None if options.lab_style == "default" else lab_styles.lab_style(options.lab_style)
    table = (
        lab_styles.segment_model()
        if style is not None and style.trunk_off_axis
        else load_segment_table("builtin:synthetic_quail")
    )
    try:
        skeleton = build_skeleton(
            gait,
            time_s,
            first_leg=first_leg,
            hold_s=hold,
            segment_table=table,
            com_bias_m=options.com_bias_mm * 1e-3,
        )
    except ValueError as exc:
        raise _Redraw(str(exc)) from None

    # plates --------------------------------------------------------------------------
    feet_z = {j: (-0.010 if skeleton.leg_of_foot[j] == "l" else 0.010) * skeleton.body_scale for j in range(len(gait.feet_x_m))}  # fmt: skip
    pitch = F.PLATE_SIZE_M[0] + F.PLATE_GAP_M
    plates = [
        F.PlateGeometry(1, np.array([-pitch / 2, 0.0, 0.0])),
        F.PlateGeometry(2, np.array([pitch / 2, 0.0, 0.0])),
    ]
    if options.fail == "cop_off_plate":
        # plate 2 sits laterally so that foot 3's CoP lies fail_cop_outside_m beyond its edge
        z3 = feet_z[p2]
        shift = z3 - np.sign(z3) * (F.PLATE_SIZE_M[1] / 2 + s["fail_cop_outside_m"])
        plates[1] = F.PlateGeometry(2, np.array([pitch / 2, 0.0, shift]))
    feet_points = {
        j: np.array([gait.feet_x_m[j], 0.0, feet_z[j]]) for j in range(len(gait.feet_x_m))
    }
    for j, plate in zip(PLATE_FEET, plates):
        if options.fail != "cop_off_plate" or plate.plate_id == 1:
            if not plate.contains(feet_points[j], margin_m=s["plate_margin_m"] - 1e-9):
                raise _Redraw("foot not on its plate")
    for j in (1, 4):
        if any(pl.contains(feet_points[j], margin_m=-0.004) for pl in plates):
            raise _Redraw("an off-plate foot lands on a plate")

    # kinematics: project, noise, gaps ------------------------------------------------
    cameras = imaging.default_cameras()
    roles = list(MARKER_NAMES)
    positions_mm = np.stack([skeleton.landmarks[r] for r in roles], axis=1) * 1000.0  # (n, m, 3)
    if style is not None:  # the lab's recorded frame (mirrored for a run towards -x)
        positions_mm = lab_styles.recorded_positions(style, positions_mm)
    pixels = np.stack([cam.project(positions_mm) for cam in cameras], axis=2)  # (n, m, 2 cams, 2)
    if not imaging.inside_field(pixels.reshape(-1, 2)).all():
        raise _Redraw("a landmark leaves the x-ray field")
    if noisy:
        pixels = pixels + rng.normal(0.0, s["digitizing_sd_px"], pixels.shape)
    gaps = []
    if noisy:
        candidates = [
            r for r in ("knee_l", "knee_r", "intertarsal_l", "intertarsal_r", "trunk_2", "occiput")
        ]
        chosen = rng.choice(len(candidates), size=int(s["short_gaps"]), replace=False)
        for c in sorted(int(i) for i in chosen):
            length = int(rng.integers(s["short_gap_frames"][0], s["short_gap_frames"][1] + 1))
            first = int(rng.integers(15, n_frames - 15 - length))
            m = roles.index(candidates[c])
            pixels[first : first + length, m] = np.nan
            gaps.append(
                {"marker": MARKER_NAMES[candidates[c]], "first_frame": first + 1, "frames": length}
            )
        for role in NON_CRITICAL_MARKERS:
            length = int(min(s["long_gap_frames"], n_frames - 20))
            first = int(rng.integers(10, n_frames - 10 - length))
            m = roles.index(role)
            pixels[first : first + length, m] = np.nan
            gaps.append({"marker": MARKER_NAMES[role], "first_frame": first + 1, "frames": length})
    markers = [MARKER_NAMES[r] for r in roles]

    # forces ----------------------------------------------------------------------------
    lead = int(rng.integers(s["force_lead_samples"][0], s["force_lead_samples"][1] + 1))
    n_force = lead + n_frames + int(s["force_tail_samples"])
    force_rate = float(s["force_rate_hz"])
    force_time_kin = (np.arange(n_force) - lead) / force_rate  # kinematic clock
    channels = {}
    plate_specs = []
    plate_loads, plate_volts = {}, {}
    for plate, foot in zip(plates, PLATE_FEET):
        grf2 = gait.leg_force_n(foot, force_time_kin)
        grf = np.column_stack([grf2, np.zeros(n_force)])
        loads = F.sensor_loads(grf, feet_points[foot], plate)
        if noisy:
            loads = loads + F.measurement_errors(
                rng,
                n_force,
                force_noise_sd_n=s["force_noise_sd_n"],
                torque_noise_sd_n_mm=s["torque_noise_sd_n_mm"],
                force_drift_n=s["force_drift_n"],
                torque_drift_n_mm=s["torque_drift_n_mm"],
            )
        matrix = F.calibration_matrix(plate.plate_id)
        bias = rng.uniform(-s["bias_range_v"], s["bias_range_v"], 6)
        volts = F.volts_from_loads(loads, matrix) + bias
        plate_loads[plate.plate_id], plate_volts[plate.plate_id] = loads, volts
        names = {c: f"{c}{plate.plate_id}" for c in ("Fx", "Fy", "Fz", "Mx", "My", "Mz")}
        for i, c in enumerate(("Fx", "Fy", "Fz", "Mx", "My", "Mz")):
            channels[names[c]] = volts[:, i]
        plate_specs.append(
            {
                "id": plate.plate_id,
                "channels": names,
                "size_m": list(plate.size_m),
                "origin_m": [float(v) for v in plate.origin_m],
                "rotation": plate.rotation.tolist(),
                "sensor_offset_h_m": plate.sensor_offset_h_m,
                "calibration": {"matrix": matrix.tolist(), "file": None, "torque_unit": "N·mm"},
                "bias_window_s": list(s["bias_window_s"]),
                "leg": "infer",
            }
        )
    channels["Trigger"] = F.trigger_signal(n_force, lead)
    force_time = np.arange(n_force) / force_rate

    # files ------------------------------------------------------------------------------
    if style is not None:
        last_frame = style.force_layout == "split_lvm"  # its trigger marks the last frame
        files = lab_styles.trial_files(
            style,
            trial_id=trial_id,
            animal_id=animal_id,
            body_mass_kg=params.mass_kg,
            markers=markers,
            pixels=pixels,
            loads=plate_loads,
            volts=plate_volts,
            n_force=n_force,
            trigger_index=lead + (n_frames - 1 if last_frame else 0),
            force_rate=force_rate,
            plate2_origin_m=plates[1].origin_m if options.fail == "cop_off_plate" else None,
        )
    else:
        files = _default_files(
            options, pixels, markers, cameras, channels, force_time, plate_specs, roles,
            trial_id=trial_id, animal_id=animal_id, mass_kg=params.mass_kg, rate=rate,
            force_rate=force_rate,
        )  # fmt: skip
    return _with_truth(
        files, gait=gait, skeleton=skeleton, plates=plates, feet_points=feet_points,
        options=options, settings=settings, params=params, model=model, hold=hold,
        first_leg=first_leg, x_offset=x_offset, start=start, n_frames=n_frames, lead=lead,
        n_force=n_force, gaps=gaps, noisy=noisy, trial_id=trial_id, time_s=time_s,
    )  # fmt: skip


def _default_files(
    options, pixels, markers, cameras, channels, force_time, plate_specs, roles, *,
    trial_id, animal_id, mass_kg, rate, force_rate,
) -> dict:  # fmt: skip
    """The default style's files: XMALab or DLTdv points, one force file, a complete trial.json."""
    files: dict = {}
    kin_fmt = options.kinematics_format
    if kin_fmt == "xmalab":
        points_name, dlt_name = "xray/points2d.csv", "xray/dlt.csv"
        convention = {"origin": 0, "y_axis": "down", "distorted": True}
        file_pixels = pixels
    else:  # dltdv: 1-based, y up
        points_name, dlt_name = "xray/xypts.csv", "xray/dlt_coefs.csv"
        convention = {"origin": 1, "y_axis": "up", "distorted": True}
        file_pixels = pixels.copy()
        file_pixels[..., 0] += 1.0
        file_pixels[..., 1] = imaging.IMAGE_SIZE_PX[1] - file_pixels[..., 1]
    files[points_name] = W.points_2d_csv(markers, file_pixels)
    files[dlt_name] = W.dlt_csv(np.stack([cam.dlt_coefficients() for cam in cameras]))
    files["xray/grid_cam1.png"] = _grid_png(0)
    files["xray/grid_cam2.png"] = _grid_png(1)
    force_file = f"force/plates.{options.force_format}"
    if options.force_format == "lvm":
        files[force_file] = W.lvm_text(force_time, channels)
    elif options.force_format == "csv":
        files[force_file] = W.force_csv_text(force_time, channels)
    elif options.force_format == "tdms":
        files[force_file] = W.tdms_bytes(force_time, channels)
    else:
        files[force_file] = W.c3d_bytes(force_time, channels)

    landmarks = {
        role: MARKER_NAMES[role]
        for role in roles
        if not role.startswith("trunk_") and role != "tail"
    }
    landmarks["trunk"] = [MARKER_NAMES[f"trunk_{i}"] for i in (1, 2, 3)]
    trial_json = {
        "schema_version": 1,
        "trial_id": trial_id,
        "animal_id": animal_id,
        "species": "Coturnix coturnix",
        "body_mass_kg": mass_kg,
        "date": "2012-05-03",
        "direction_of_travel": "+x",
        "notes": "synthetic trial (groundrun synth); truth in truth.json",
        "kinematics": {
            "format": kin_fmt,
            "points_2d": points_name,
            "points_3d": None,
            "dlt_coefficients": dlt_name,
            "offsets": None,
            "frame_rate_hz": rate,
            "first_frame": 1,
            "length_unit": "mm",
            "pixel_convention": convention,
            "undistortion": {
                "grid_images": ["xray/grid_cam1.png", "xray/grid_cam2.png"],
                "grid_spacing_px": imaging.GRID_SPACING_PX,
                "model": "local_weighted_mean",
            },
            "image_size_px": [list(imaging.IMAGE_SIZE_PX), list(imaging.IMAGE_SIZE_PX)],
        },
        "forces": {
            "format": options.force_format,
            "file": force_file,
            "sample_rate_hz": force_rate,
            "signal": "volts",
        },
        "plates": plate_specs,
        "sync": {
            "method": "trigger",
            "trigger_channel": "Trigger",
            "level_v": 2.5,
            "kinematics_trigger_frame": 1,
        },
        "landmarks": landmarks,
        "segment_table": "builtin:synthetic_quail",
    }
    files["trial.json"] = W.json_text(trial_json)
    return files


def _with_truth(
    files, *, gait, skeleton, plates, feet_points, options, settings, params, model, hold,
    first_leg, x_offset, start, n_frames, lead, n_force, gaps, noisy, trial_id, time_s,
) -> SyntheticTrial:  # fmt: skip
    """The trial's truth (checked against the criteria: a draw that misses them is redrawn)."""
    s = settings["synth"]
    p1, p2 = PLATE_FEET
    stances = []
    for step, (plate, foot) in enumerate(zip(plates, PLATE_FEET), start=1):
        st = stance_truth(gait, foot)
        st.update(
            step=step,
            plate=plate.plate_id,
            leg={"l": "left", "r": "right"}[skeleton.leg_of_foot[foot]],
        )
        st["cop_m"] = feet_points[foot].tolist()
        stances.append(st)
    angles = touchdown_angles(gait, skeleton, p1, p2)
    criteria = criteria_truth(gait, plates, PLATE_FEET, stances=stances)
    thresholds = settings["criteria"]
    failed = []
    if criteria["cop_outside_plate_m"] > thresholds["cop_margin_m"]:
        failed.append("cop_outside_plate")
    if criteria["speed_difference"] > thresholds["max_speed_difference"]:
        failed.append("speed_difference")
    if criteria["aerial_s"] > thresholds["max_aerial_s"]:
        failed.append("aerial_phase")
    if criteria["phase_shift_deg"] > thresholds["max_phase_shift_deg"]:
        failed.append("phase_shift")
    expected = [FAIL_CRITERION[options.fail]] if options.fail else []
    if failed != expected:
        raise _Redraw(f"criteria {failed} instead of {expected}")
    if not margin_ok(criteria, options.fail):
        raise _Redraw("criterion too close to its threshold")
    order = ("step", "plate", "leg", "k_hat", "psi", "gr")
    stance_out = [
        {**{k: st[k] for k in order}, **{k: v for k, v in st.items() if k not in order}}
        for st in stances
    ]
    truth = {
        "schema": SCHEMA,
        "trial_id": trial_id,
        # leg_lengthening and lab_style only when used: default trials stay byte-identical
        "options": {
            k: v
            for k, v in asdict(options).items()
            if (k != "leg_lengthening" or v) and (k != "lab_style" or v != "default")
        },
        "stances": stance_out,
        "trial": {
            "alpha0_deg": angles["alpha0_deg"],
            "phi0_deg": angles["phi0_deg"],
            "phi_leg0_deg": angles["phi_leg0_deg"],
            "alpha_leg0_deg": angles["alpha_leg0_deg"],
            "touchdown_plate2_s": angles["touchdown_s"],
            "k_hat_mean": 0.5 * (stances[0]["k_hat"] + stances[1]["k_hat"]),
            "gr_mean": 0.5 * (stances[0]["gr"] + stances[1]["gr"]),
        },
        "criteria": criteria,
        "expected": {"accepted": not expected, "reject_reasons": expected},
        "model": {
            **params.to_dict(),
            "policy": model.policy,
            "policy_angle_deg": model.angle_deg,
            "propulsion": model.propulsion,
            # only with --leg-lengthening, so that conservative trials stay byte-identical
            **(
                {"lengthening": model.lengthening, "damping_hat": model.damping_hat}
                if model.family_leg
                else {}
            ),
        },
        "generating": {
            "first_leg": {"l": "left", "r": "right"}[first_leg],
            "hold_before_touchdown_s": {str(j): hold[j] for j in sorted(hold)},
            "feet_x_m": [float(v) for v in gait.feet_x_m],
            "touchdown_s": [float(v) for v in gait.touchdown_s],
            "takeoff_s": [float(v) for v in gait.takeoff_s],
            "x_offset_m": x_offset,
            "kinematic_start_gait_s": start,
            "n_frames": n_frames,
            "force_lead_samples": lead,
            "n_force_samples": n_force,
            "segment_lengths_m": skeleton.segment_lengths_m,
            "body_scale": skeleton.body_scale,
            "com_bias_mm": options.com_bias_mm,
            "noise": options.noise,
            "digitizing_sd_px": s["digitizing_sd_px"] if noisy else 0.0,
            "force_noise_sd_n": s["force_noise_sd_n"] if noisy else 0.0,
            "torque_noise_sd_n_mm": s["torque_noise_sd_n_mm"] if noisy else 0.0,
            "force_drift_n": s["force_drift_n"] if noisy else 0.0,
            "gaps": gaps,
            "cameras": {
                "image_size_px": list(imaging.IMAGE_SIZE_PX),
                "distortion_k1_px2": list(imaging.DISTORTION_K1),
            },
        },
    }
    if options.com_bias_mm:
        truth["com_bias_effect"] = _com_bias_effect(
            gait, skeleton, stances, angles, options.com_bias_mm * 1e-3, time_s
        )
    files["truth.json"] = W.json_text(truth)
    return SyntheticTrial(trial_id=trial_id, files=files, truth=truth, gait=gait, skeleton=skeleton)


def _com_bias_effect(gait, skeleton, stances, angles, bias_m, time_s) -> dict:
    """What the paper's definitions give when the CoM carries the skeleton's drift (exact signals).

    The fused CoM inherits the kinematic CoM's drift: the forces fix only accelerations, and a
    linear drift is absorbed by the fitted initial velocity (section 2.1.4, Daley et al. 2006).
    """
    duration = float(time_s[-1] - time_s[0])

    def bias(t):
        t = np.asarray(t, dtype=float)
        offset = np.zeros((t.size, 2))
        offset[:, 0] = bias_m * (t - time_s[0]) / duration
        rate = np.zeros((t.size, 2))
        rate[:, 0] = bias_m / duration
        return offset, rate

    biased = [stance_truth(gait, st["foot"], com_bias=bias) for st in stances]
    biased_angles = touchdown_angles(gait, skeleton, PLATE_FEET[0], PLATE_FEET[1], com_bias=bias)
    return {
        "stances": [{k: b[k] for k in ("k_hat", "psi", "gr", "l0_m", "k_n_per_m")} for b in biased],
        "trial": {k: biased_angles[k] for k in ("alpha0_deg", "phi0_deg", "phi_leg0_deg")},
        "relative_change_percent": {
            k: [100.0 * (b[k] - st[k]) / st[k] for b, st in zip(biased, stances)]
            for k in ("k_hat", "psi", "gr")
        },
        "change_deg": {
            k: biased_angles[k] - angles[k] for k in ("alpha0_deg", "phi0_deg", "phi_leg0_deg")
        },
    }


def _feasible_hold(gait: BirdGait, foot: int, hold: float) -> float:
    """Shorten a swing toe's hold so that it starts after the leg's take-off (within ~half its
    swing) and the held toe never dips below the ground (fixed attack holds it at α0 while the
    CoM may still be low)."""
    swing = gait.touchdown_s[foot] - gait.takeoff_s[foot - 2]
    hold = min(hold, 0.45 * swing)
    td = gait.touchdown_s[foot]
    times = np.linspace(td - hold, td, 200, endpoint=False)
    height = gait.swing_foot_m(foot - 1, times)[:, 1]
    below = np.nonzero(height < 0.0)[0]
    if below.size:
        hold = td - times[below[-1]] - 0.001
    return float(hold)


_GRID_PNG: dict = {}


def _grid_png(camera: int) -> bytes:
    # the cameras never change: render each grid once per process
    if camera not in _GRID_PNG:
        _GRID_PNG[camera] = imaging.png_bytes(imaging.grid_image(camera))
    return _GRID_PNG[camera]


def generate_trials(
    n: int,
    seed: int,
    out_dir,
    *,
    options: SynthOptions,
    settings,
    progress=None,
    overwrite: bool = False,
) -> list[Path]:
    """Write ``n`` synthetic trial folders ``out_dir/<trial_id>/`` (each with its ``truth.json``).

    Parameters
    ----------
    n : int
    seed : int
    out_dir : path-like
    options : SynthOptions
    settings : Settings
    progress : callable, optional
        Called with each finished trial's folder.
    overwrite : bool
        Replace trial folders that already exist (``groundrun synth --force``); by
        default an existing one is refused before anything is written.

    Returns
    -------
    list of Path
        The trial folders, in order.

    Raises
    ------
    UsageError
        If a trial folder to be written exists already and ``overwrite`` is false.
    """
    out_dir = Path(out_dir)
    if not overwrite:
        existing = [
            out_dir / trial_name(seed, i, options)
            for i in range(n)
            if (out_dir / trial_name(seed, i, options)).exists()
        ]
        if existing:
            more = f" (and {len(existing) - 1} more)" if len(existing) > 1 else ""
            raise UsageError(
                f"{existing[0]}{more}: already exists; synth never replaces files it did not "
                "write in this run: choose another --out, or --force to replace them"
            )
    if options.lab_style != "default":
        _write_lab(out_dir, options, settings, overwrite=overwrite)
    folders = []
    for i, rng in enumerate(trial_rngs(seed, n)):
        trial_id = trial_name(seed, i, options)
        trial = build_trial(
            rng, trial_id=trial_id, animal_id=f"SQ{i % 4 + 1}", options=options, settings=settings
        )
        folder = out_dir / trial_id
        write_files(folder, trial.files)
        folders.append(folder)
        if progress is not None:
            progress(folder)
    return folders


def _write_lab(out_dir: Path, options: SynthOptions, settings, *, overwrite: bool) -> None:
    """The style's ``lab.json`` and the files it names, in ``out_dir`` (the trials folder).

    A ``lab.json`` already there is kept when it is this style's, and refused otherwise (the
    trials of two labs cannot share one folder) unless ``overwrite``.
    """
    lab, files = lab_styles.lab_description(
        lab_styles.lab_style(options.lab_style), settings=settings
    )
    files = {"lab.json": W.json_text(lab), **files}
    existing = out_dir / "lab.json"
    if existing.exists() and not overwrite and existing.read_text() != files["lab.json"]:
        raise UsageError(
            f"{existing}: a different lab's description is already there; the trials of two "
            "labs cannot share a folder: choose another --out, or --force to replace it"
        )
    write_files(out_dir, files)


def trial_name(seed: int, index: int, options: SynthOptions) -> str:
    """``S<seed>_T<index+1>`` plus the variant (``_fail-aerial``) — stable folder names."""
    suffix = f"_fail-{options.fail}" if options.fail else ""
    return f"S{seed}_T{index + 1:03d}{suffix}"

"""``groundrun synth``: write synthetic quail trials with known truth."""

from __future__ import annotations

import argparse

from pipeline.errors import UsageError
from pipeline.settings import Settings
from pipeline.validation import range_option

HELP = "write synthetic quail trial folders (lab formats + truth.json) from a seed"

_KINEMATICS = ("xmalab", "dltdv")
_FORCES = ("lvm", "csv", "tdms", "c3d")
_NOISE = ("default", "off")
_FAIL = ("cop_off_plate", "speed_change", "aerial", "phase_shift")
# kept in step with pipeline.synth.lab_styles.LAB_STYLES (tests/synth/test_command.py)
_LAB_STYLES = ("default", "split_labview", "minus_x_radial", "opencv_tdms")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``--n``, ``--seed``, ``--out`` and the format, noise, bias and failure options."""
    parser.add_argument(
        "--n",
        type=range_option(low=1, integer=True),
        default=18,
        help="number of trials (default 18, as the paper's steady runs)",
    )
    parser.add_argument(
        "--seed",
        type=range_option(low=0, integer=True),
        required=True,
        help="seed: the same seed writes byte-identical files",
    )
    parser.add_argument(
        "--out", required=True, metavar="DIR", help="folder to write the trial folders into"
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="replace trial folders of the same names that already exist in DIR",
    )
    parser.add_argument(
        "--kinematics-format",
        choices=_KINEMATICS,
        default="xmalab",
        help="x-ray landmark export format",
    )
    parser.add_argument(
        "--force-format", choices=_FORCES, default="lvm", help="force-plate file format (volts)"
    )
    parser.add_argument(
        "--noise",
        choices=_NOISE,
        default="default",
        help="measurement noise: the documented defaults, or none",
    )
    parser.add_argument(
        "--com-bias",
        type=range_option(),
        default=0.0,
        metavar="MM",
        help="drift of the kinematic CoM along +x over the recording (mm)",
    )
    parser.add_argument(
        "--fail",
        choices=_FAIL,
        default=None,
        metavar="KIND",
        help=f"every trial violates one acceptance criterion: {', '.join(_FAIL)}",
    )
    parser.add_argument(
        "--lab-style",
        choices=_LAB_STYLES,
        default="default",
        help="another lab's conventions, written with its lab.json in DIR (docs/synthetic_trials.md): "
        "split_labview (one LabVIEW file per plate, absolute time, a trigger on the last frame, "
        "an off-axis trunk CoM), minus_x_radial (runs towards -x, known radial distortion, "
        "metres, Excel CSV forces), opencv_tdms (DLTdv pixels, OpenCV coefficients, TDMS volts); "
        "--kinematics-format and --force-format apply to the default style only",
    )
    parser.add_argument(
        "--leg-lengthening",
        type=range_option(low=0.0, high=0.2),
        default=0.0,
        metavar="EPS",
        help="leg rest length grows by this fraction over each stance, balanced by leg damping "
        "(the BSLIP family, docs/bslip_family.md); default 0 = the conservative BSLIP",
    )


def run(args: argparse.Namespace, settings: Settings) -> int:
    """Generate the trials; print one line per trial folder."""
    # deferred: `groundrun --help` does not load the generator (SciPy, OpenCV, the solver)
    from pipeline.synth.trials import SynthOptions, generate_trials

    if args.leg_lengthening and args.fail:
        raise UsageError("--leg-lengthening cannot be combined with --fail")
    options = SynthOptions(
        kinematics_format=args.kinematics_format,
        force_format=args.force_format,
        noise=args.noise,
        com_bias_mm=float(args.com_bias),
        fail=args.fail,
        leg_lengthening=float(args.leg_lengthening),
        lab_style=args.lab_style,
    )
    folders = generate_trials(
        args.n,
        args.seed,
        args.out,
        options=options,
        settings=settings,
        progress=lambda f: print(f),
        overwrite=args.force,
    )
    print(f"wrote {len(folders)} synthetic trial(s) to {args.out}")
    return 0

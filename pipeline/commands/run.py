"""``groundrun run TRIALS/ --out RESULTS/``: the main job."""

from __future__ import annotations

import argparse
from pathlib import Path

from pipeline.commands._execution import (
    StageReporter,
    add_execution_arguments,
    execution_from_args,
    print_trial_diagnostics,
)
from pipeline.settings import Settings

HELP = (
    "process every trial, then statistics, the map overlay, figures and a manifest (the main job)"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``TRIALS``, ``--out RESULTS``, ``--map FILE``, ``--curves FILE``, ``--no-check-figures``, ``--fits``, ``--no-background-solver``, ``--lab FILE``, ``--force``, ``--quiet`` and the execution options."""
    parser.add_argument(
        "trials", metavar="TRIALS", help="a trial folder or a folder of trial folders"
    )
    parser.add_argument(
        "--out", metavar="RESULTS", required=True, help="results folder (tables, figures, manifest)"
    )
    parser.add_argument(
        "--map",
        metavar="FILE",
        help="a saved map (`groundrun map --out FILE`) for the overlay's background",
    )
    parser.add_argument(
        "--curves",
        metavar="FILE",
        help="traced boundary curves (`groundrun boundary --gr G`'s *_curves.csv) drawn on the overlay",
    )
    parser.add_argument(
        "--no-check-figures", action="store_true", help="skip the per-trial check figures"
    )
    parser.add_argument(
        "--fits",
        action="store_true",
        help="also fit the BSLIP family (conservative, lengthening, stiffness-changing leg) to "
        "each stance of each accepted trial: fits.csv, fits/, the fitted GRF in the figures "
        "(about 0.6 s of CPU per accepted trial, five times the processing)",
    )
    add_execution_arguments(parser)
    parser.add_argument(
        "--no-background-solver",
        action="store_true",
        help="compile or load the overlay's solver and compute the overlay in this process, after "
        "the statistics, instead of in a process of its own started with the trials (the same "
        "results, later)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument(
        "--force",
        action="store_true",
        help="write into an output folder holding files of the results' names that groundrun did not write",
    )
    parser.add_argument(
        "--uncertainty",
        metavar="N",
        type=_draws,
        default=0,
        help="Monte Carlo intervals from N seeded draws per trial ([uncertainty] settings): "
        "columns *_ci_low/*_ci_high, uncertainty.csv, error bars on the overlay",
    )
    parser.add_argument(
        "--lab",
        metavar="FILE",
        help="the lab description (lab.json) of trials that name none (default: lab.json in the trials folder)",
    )


def _solver_process():
    from pipeline.workflow.solver_process import SolverProcess

    return SolverProcess()


def _draws(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number of draws") from None
    if value != 0 and value < 2:
        raise argparse.ArgumentTypeError("needs at least 2 draws (0: no Monte Carlo)")
    return value


def run(args: argparse.Namespace, settings: Settings) -> int:
    """Run the main job; exit 1 if any trial failed (listed on stderr and in RESULTS/failed.csv), else 0."""
    # the solver process starts before this process loads the pipeline (a second or more), so
    # that it begins to compile or load the kernels at once
    solver = None if args.no_background_solver else _solver_process()
    try:
        return _run(args, settings, solver)
    finally:
        if solver is not None:
            solver.close()  # also when the inputs are refused before the run uses it


def _run(args: argparse.Namespace, settings: Settings, solver) -> int:
    # deferred: `groundrun --help` does not load the readers, pandas, SciPy and matplotlib
    from pipeline.workflow.run import run_batch, summary_line

    execution = execution_from_args(args)
    stages = StageReporter(enabled=not args.quiet)
    result = run_batch(
        Path(args.trials),
        args.out,  # as given: an empty name is refused, not read as "."
        settings=settings,
        map_path=args.map,
        curves_path=args.curves,
        lab=args.lab,
        check_figures=not args.no_check_figures,
        fits=args.fits,
        progress=not args.quiet,
        overwrite=args.force,
        on_stage=stages.begin,
        uncertainty_draws=args.uncertainty,
        background_solver=solver if solver is not None else False,
        **execution,
    )
    stages.end()
    processed = result.process
    print(summary_line(processed))
    if result.overlay is not None and len(result.overlay):
        line = f"overlay: {result.overlay['inside'].mean():.0%} of accepted trials inside the periodic domain"  # fmt: skip
        if "draws_inside_share" in result.overlay:
            share = result.overlay["draws_inside_share"].median()
            line += f"; median share of a trial's Monte Carlo draws inside: {share:.0%}"
        print(line)
    rerun = result.manifest.get("previous_run")
    if rerun:
        print(_rerun_summary(rerun))
    print_trial_diagnostics(processed.trials, processed.failed)
    print(f"results in {args.out}")
    return 1 if len(processed.failed) else 0


def _rerun_summary(rerun: dict) -> str:
    """One line comparing a rerun's outputs with the previous run's (the manifest's ``previous_run``)."""
    # deferred with the workflow above
    from pipeline.workflow.rerun import describe_previous_run

    return describe_previous_run(rerun)

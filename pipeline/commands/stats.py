"""``groundrun stats RESULTS/``: Table 1 and Table 2 (with mixed models) from a results folder."""

from __future__ import annotations

import argparse
from pathlib import Path

from pipeline.settings import Settings

HELP = "the paper's Table 1 correlations and Table 2 regressions (plus mixed models) from RESULTS/steps.csv and trials.csv"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``RESULTS`` (a results folder), ``--out DIR``, ``--all-trials``."""
    parser.add_argument(
        "results",
        metavar="RESULTS",
        help="a results folder written by `groundrun process` or `groundrun run`",
    )
    parser.add_argument(
        "--out", metavar="DIR", help="where to write the tables (default: RESULTS/stats)"
    )
    parser.add_argument(
        "--all-trials", action="store_true", help="include trials rejected by the paper's criteria"
    )


def run(args: argparse.Namespace, settings: Settings) -> int:
    """Read the results folder's tables (checked against their schemas) and write Table 1 and Table 2."""
    # deferred: `groundrun --help` does not load pandas and statsmodels
    from pipeline.workflow import stats
    from pipeline.workflow.outputs import read_output_table
    from pipeline.workflow.rerun import check_run_finished

    results = Path(args.results)
    check_run_finished(results)  # the tables of a killed run are not its results
    steps = read_output_table(results / "steps.csv")
    trials = read_output_table(results / "trials.csv")
    pairs = tuple(tuple(pair) for pair in settings["stats"]["regressions"])
    accepted_only = bool(settings["stats"]["accepted_only"]) and not args.all_trials
    result = stats.compute_statistics(
        steps,
        trials,
        pairs=pairs,
        accepted_only=accepted_only,
        options=stats.statistics_options(settings),
    )
    out = Path(args.out) if args.out else results / "stats"
    written = stats.write_statistics(result, out)
    print(
        f"{len(result.trial_table)} trials, {len(result.step_table)} stances, "
        f"{result.trial_table['animal_id'].nunique()} animals"
    )
    print(
        stats.to_markdown(
            stats.regression_display(result.regressions)[
                [
                    "Linear model",
                    "Regression's equation",
                    "r²",
                    "p-value",
                    "n",
                    "mixed slope",
                    "mixed p",
                ]
            ]
        )
    )
    print(f"wrote {len(written)} files to {out}")
    return 0

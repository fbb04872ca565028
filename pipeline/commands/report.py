"""``groundrun report RESULTS/``: the run's page (``report.html``) for an existing results folder."""

from __future__ import annotations

import argparse
from pathlib import Path

from pipeline.settings import Settings

HELP = "write RESULTS/report.html, one self-contained page of the run (groundrun run writes it too)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``RESULTS`` (a results folder of ``groundrun run``), ``--out FILE``, ``--force``."""
    parser.add_argument(
        "results", metavar="RESULTS", help="a results folder written by `groundrun run`"
    )
    parser.add_argument(
        "--out", metavar="FILE", help="where to write the page (default: RESULTS/report.html)"
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="replace a file of that name that is not a report groundrun wrote",
    )


def run(args: argparse.Namespace, settings: Settings) -> int:
    """Check the destination, read the results folder and write the page."""
    # deferred: `groundrun --help` does not load pandas and Pillow
    from pipeline.fileio import check_output_file
    from pipeline.workflow.report import check_report_destination, write_report

    results = Path(args.results)
    destination = Path(args.out) if args.out is not None else results / "report.html"
    if args.out is not None:
        check_output_file(args.out)  # an empty name, a folder, an unwritable folder: usage
    check_report_destination(destination, overwrite=args.force)
    written = write_report(results, destination)
    print(f"wrote {written} ({written.stat().st_size / 1e6:.1f} MB)")
    return 0

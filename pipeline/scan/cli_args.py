"""Command-line options of a scan, shared by ``groundrun map`` and ``groundrun perturb --map``.

:func:`add_grid_arguments` and :func:`add_backend_arguments` add the options;
:func:`grid_from_args` and :func:`backend_from_args` turn the parsed namespace
into :func:`pipeline.scan.run_scan` arguments. The execution options are also those
of the trial batches (``groundrun run``, ``process``: :func:`execution_from_args`),
and :func:`sigterm_as_interrupt` makes a time limit stop a scan like Ctrl-C.
Nothing heavy is imported here.
"""

from __future__ import annotations

import argparse
import contextlib
import re
import signal
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from pipeline.errors import DataError, UsageError
from pipeline.fileio import check_output_file, prepare_output_folder
from pipeline.scan.grid import PAPER_DOMAIN, POLICIES, Grid, make_grid
from pipeline.scan.store import load_scan
from pipeline.validation import range_option

_FINITE = range_option()
_COUNT = range_option(low=1, integer=True)
# what distributed.Client accepts: [protocol://]host:port (host a name, IPv4 or [IPv6])
_SCHEDULER_ADDRESS = re.compile(
    r"^([a-z][a-z0-9+.-]*://)?(\[[0-9a-fA-F:]+\]|[^\s:/\[\]]+):\d{1,5}/?$"
)


def add_grid_arguments(parser: argparse.ArgumentParser, *, default_n: int = 24) -> None:
    """Add ``--policy``, the three ranges, ``--n`` and the per-axis counts.

    Defaults are the paper's domain (section 2.3.2): k̂ 2-10, φ0 45-80°, Ê 1.5-15, 24 points per axis.
    """
    group = parser.add_argument_group(
        "grid (points at numpy.linspace of each range, both ends included)"
    )
    group.add_argument(
        "--policy",
        choices=tuple(POLICIES),
        default="aperture",
        help="leg placement: fixed aperture angle phi0 (default) or fixed angle of attack alpha0",
    )
    group.add_argument(
        "--k-hat-range",
        nargs=2,
        type=_FINITE,
        metavar=("LOW", "HIGH"),
        default=PAPER_DOMAIN["k_hat"],
        help="dimensionless stiffness range (default: %(default)s)",
    )
    group.add_argument(
        "--phi0-range",
        nargs=2,
        type=_FINITE,
        metavar=("LOW", "HIGH"),
        default=None,
        help=f"aperture angle range in degrees, --policy aperture (default: {PAPER_DOMAIN['phi0_deg']})",
    )
    group.add_argument(
        "--alpha0-range",
        nargs=2,
        type=_FINITE,
        metavar=("LOW", "HIGH"),
        default=None,
        help="angle-of-attack range in degrees, required with --policy attack",
    )
    group.add_argument(
        "--energy-range",
        nargs=2,
        type=_FINITE,
        metavar=("LOW", "HIGH"),
        default=PAPER_DOMAIN["energy_hat"],
        help="dimensionless energy range (default: %(default)s)",
    )
    group.add_argument(
        "--n", type=_COUNT, default=default_n, help="points per axis (default: %(default)s)"
    )
    group.add_argument(
        "--n-k-hat", type=_COUNT, default=None, help="points on the k_hat axis (overrides --n)"
    )
    group.add_argument(
        "--n-phi0",
        type=_COUNT,
        default=None,
        help="points on the angle axis, phi0 or alpha0 (overrides --n)",
    )
    group.add_argument(
        "--n-alpha0", type=_COUNT, default=None, help="alias of --n-phi0 for --policy attack"
    )
    group.add_argument(
        "--n-energy", type=_COUNT, default=None, help="points on the energy axis (overrides --n)"
    )


def add_backend_arguments(
    parser: argparse.ArgumentParser,
    *,
    scan_dir: bool = True,
    pool_size: bool = False,
    quiet: bool = True,
) -> None:
    """Add the execution options: ``--workers`` | ``--scheduler``, and optionally the others.

    Parameters
    ----------
    parser : argparse.ArgumentParser
    scan_dir : bool
        Add ``--scan-dir`` (scans: ``groundrun map``, ``groundrun perturb --map``).
    pool_size : bool
        Add ``--processes`` (the local pool's size; trial batches: ``run``, ``process``).
    quiet : bool
        Add ``--quiet`` (no progress bar).
    """
    group = parser.add_argument_group("execution (default: a local process pool on all cores)")
    if pool_size:
        group.add_argument(
            "--processes", type=int, metavar="N", help="size of the local process pool"
        )
    if scan_dir:
        group.add_argument(
            "--scan-dir",
            metavar="DIR",
            default=None,
            help="manifest and finished chunks; rerunning resumes from it (default: OUT.chunks/ beside --out)",
        )
    backend = group.add_mutually_exclusive_group()
    backend.add_argument(
        "--workers",
        type=int,
        metavar="N",
        default=None,
        help="start a dask LocalCluster of N worker processes",
    )
    backend.add_argument(
        "--scheduler",
        metavar="ADDR",
        default=None,
        help="use a running dask scheduler, e.g. tcp://HOST:8786",
    )
    if quiet:
        group.add_argument("--quiet", action="store_true", help="no progress bar")


def grid_from_args(args: argparse.Namespace) -> Grid:
    """The :class:`Grid` of the parsed grid options.

    Raises
    ------
    UsageError
        For an angle range that does not belong to the policy, a missing ``--alpha0-range``,
        or bad ranges or counts (names the option).
    """
    if args.policy == "aperture":
        if args.alpha0_range is not None or args.n_alpha0 is not None:
            raise UsageError(
                "--alpha0-range/--n-alpha0 need --policy attack (the aperture policy scans --phi0-range)"
            )
        angle = args.phi0_range if args.phi0_range is not None else PAPER_DOMAIN["phi0_deg"]
        n_angle = args.n_phi0
    else:
        if args.phi0_range is not None:
            raise UsageError(
                "--phi0-range needs --policy aperture (the attack policy scans --alpha0-range)"
            )
        if args.alpha0_range is None:
            raise UsageError("--policy attack needs --alpha0-range LOW HIGH (degrees)")
        if args.n_phi0 is not None and args.n_alpha0 is not None:
            raise UsageError("give --n-alpha0 or --n-phi0, not both")
        angle = args.alpha0_range
        n_angle = args.n_alpha0 if args.n_alpha0 is not None else args.n_phi0
    counts = tuple(args.n if n is None else n for n in (args.n_k_hat, n_angle, args.n_energy))
    try:
        return make_grid(
            k_hat=tuple(args.k_hat_range),
            angle_deg=tuple(angle),
            energy_hat=tuple(args.energy_range),
            counts=counts,
            policy=args.policy,
            source="command line",
        )
    except DataError as exc:  # every value came from the command line: bad usage, exit 2
        raise UsageError(str(exc)) from None


def execution_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """``backend``, ``workers`` and ``scheduler`` of the parsed execution options.

    Dask with ``--workers`` or ``--scheduler``, else the local pool (of ``--processes``
    workers where that option exists).

    Raises
    ------
    UsageError
        For ``--processes`` or ``--workers`` below 1, ``--processes`` with a Dask option,
        or a ``--scheduler`` that is not an address.
    """
    for name in ("processes", "workers"):
        value = getattr(args, name, None)
        if value is not None and value < 1:
            raise UsageError(f"--{name} must be at least 1; got {value}")
    if getattr(args, "processes", None) is not None and (
        args.workers is not None or args.scheduler is not None
    ):
        other = "--workers" if args.workers is not None else "--scheduler"
        raise UsageError(
            f"--processes sizes the local pool and {other} chooses Dask: give one backend"
        )
    if args.scheduler is not None and not _SCHEDULER_ADDRESS.match(args.scheduler):
        raise UsageError(
            f"--scheduler {args.scheduler!r}: not a scheduler address; give PROTOCOL://HOST:PORT, "
            "e.g. tcp://10.0.0.5:8786"
        )
    if args.workers is not None or args.scheduler is not None:
        return {"backend": "dask", "workers": args.workers, "scheduler": args.scheduler}
    return {"backend": "pool", "workers": getattr(args, "processes", None), "scheduler": None}


def backend_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """``run_scan`` keyword arguments for the parsed execution options.

    Returns
    -------
    dict
        ``backend``, ``workers``, ``scheduler`` (:func:`execution_from_args`), ``scan_dir``,
        ``progress``.
    """
    return {
        **execution_from_args(args),
        "scan_dir": Path(args.scan_dir) if args.scan_dir else None,
        "progress": not args.quiet,
    }


def check_scan_outputs(
    files: dict[str, str | None],
    folders: dict[str, str | None] | None = None,
    *,
    overwrite: bool = False,
) -> None:
    """Check a scan command's outputs before any work: one line for the first problem.

    Parameters
    ----------
    files : dict
        ``{option: path or None}`` of NetCDF, JSON ... files to write. Each must be
        writable (:func:`pipeline.fileio.check_output_file`); an existing NetCDF file
        (``.nc``) must be a groundrun scan (which a rerun replaces), or ``overwrite``.
    folders : dict
        ``{option: path or None}`` of folders to write into.
    overwrite : bool
        ``--force``: replace an existing file that groundrun did not write.

    Raises
    ------
    UsageError
    """
    for option, name in files.items():
        if name is None:
            continue
        path = check_output_file(name, option=option)
        if path.suffix == ".nc" and path.is_file() and not overwrite:
            try:
                load_scan(path, lazy=True).close()
            except DataError:
                raise UsageError(
                    f"{option} {name}: exists and is not a scan groundrun wrote; "
                    "choose another file, or --force to replace it"
                ) from None
    for option, name in (folders or {}).items():
        if name is not None:
            prepare_output_folder(name, option=option)


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM stops like Ctrl-C (raises KeyboardInterrupt).

    A batch system's time limit then cancels pending chunks and shuts the workers down
    while the finished chunks stay in the scan directory for a resume. Outside the main
    thread (where signal handlers cannot be set) the block runs unchanged.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)

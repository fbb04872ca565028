"""The ``groundrun`` command line: a thin layer over the Python API.

Each subcommand lives in ``pipeline/commands/<name>.py`` and provides

- ``HELP``: a one-line description for ``groundrun --help``;
- ``add_arguments(parser)``: its own options;
- ``run(args, settings) -> int``: the work, calling the Python API.

Every subcommand also takes ``--settings FILE`` and ``--debug``. Exit status:
0 on success, 1 on a data error (one line naming the file and the problem), 2 on
bad usage: an option value out of range (argparse types from
:func:`pipeline.validation.range_option`), contradicting options, an output that cannot
be written or would replace a file groundrun did not write, refused before any work.
Errors always go to stderr. A traceback is printed only with ``--debug``. A command whose
standard output is closed early (``groundrun stats RESULTS | head -1``) stops quietly with
status 141, as a Unix tool killed by SIGPIPE does (128 + 13).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import importlib.util
import os
import select
import sys
from collections.abc import Sequence

from pipeline import __version__
from pipeline.errors import GroundrunError
from pipeline.settings import load_settings

# Subcommand name -> module, in the order of the data flow. Only those whose
# module exists are offered.
COMMANDS: dict[str, str] = {
    "run": "pipeline.commands.run",
    "process": "pipeline.commands.process",
    "validate": "pipeline.commands.validate",
    "init": "pipeline.commands.init",
    "stats": "pipeline.commands.stats",
    "report": "pipeline.commands.report",
    "synth": "pipeline.commands.synth",
    "fixed-point": "pipeline.commands.fixed_point",
    "map": "pipeline.commands.map",
    "boundary": "pipeline.commands.boundary",
    "perturb": "pipeline.commands.perturb",
    "settings": "pipeline.commands.settings",
    "warmup": "pipeline.commands.warmup",
}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # argparse's usage errors exit 2, as ours do
        self.print_usage(sys.stderr)
        self.exit(2, f"{self.prog}: error: {message}\n")


def _available_commands() -> dict[str, object]:
    modules = {}
    for name, module_name in COMMANDS.items():
        if importlib.util.find_spec(module_name) is not None:
            modules[name] = importlib.import_module(module_name)
    return modules


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every available subcommand."""
    parser = _Parser(
        prog="groundrun",
        description="Grounded running in small birds: trials to BSLIP template parameters, and the BSLIP solver.",
    )
    parser.add_argument("--version", action="version", version=f"groundrun {__version__}")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--settings", metavar="FILE", help="TOML settings file overriding the defaults"
    )
    common.add_argument("--debug", action="store_true", help="show a traceback on errors")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, module in _available_commands().items():
        sub = subparsers.add_parser(
            name, help=module.HELP, description=module.HELP, parents=[common]
        )
        module.add_arguments(sub)
        sub.set_defaults(_module=module)
    return parser


#: The exit status of a command whose standard output was closed before it finished: the
#: shell's status for a process killed by SIGPIPE (128 + 13), which is what ``cat`` or
#: ``grep`` report in ``set -o pipefail`` pipelines. Status 1 would say the data were bad.
STDOUT_CLOSED_STATUS = 141


#: The thread-count variables OpenBLAS (NumPy's and SciPy's BLAS) reads, in its order.
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")


def single_threaded_blas() -> None:
    """One BLAS thread for this process and the processes it starts, unless the user chose a number.

    groundrun works in parallel with processes (the trials' pool, the solver process, Dask
    workers), and its linear algebra is on small matrices: BLAS threads of their own only
    spin for work, against each other and against the other processes on the same cores (the
    statistics of the bundled examples take twice as long with them on 2 cores). Set before
    NumPy loads its BLAS (which reads the variable once); the results are the same.
    """
    if not any(name in os.environ for name in BLAS_THREAD_VARIABLES):
        os.environ["OPENBLAS_NUM_THREADS"] = "1"


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``groundrun`` console script."""
    single_threaded_blas()  # before the commands import NumPy
    try:
        try:
            return _main(argv)
        finally:
            # output still buffered meets a closed pipe here, rather than as "Exception
            # ignored" at the interpreter's exit
            sys.stdout.flush()
    except BrokenPipeError:
        if not _stdout_closed():
            raise  # another pipe's, with --debug (without, _main reports it as a bug)
        # the reader of our output (`| head`) has gone: stop as Unix tools do, without a
        # word, and let nothing flush into the closed pipe at exit
        with contextlib.suppress(OSError, ValueError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return STDOUT_CLOSED_STATUS


def _stdout_closed() -> bool:
    # True when standard output is a pipe or socket whose reader has closed it
    try:
        poller = select.poll()
        poller.register(sys.stdout.fileno(), 0)
        return any(events & (select.POLLERR | select.POLLHUP) for _, events in poller.poll(0))
    except (AttributeError, OSError, ValueError):  # no poll(), or no stdout file descriptor
        return True


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    debug = getattr(args, "debug", False)
    try:
        settings = load_settings(args.settings)
        return int(args._module.run(args, settings) or 0)
    except GroundrunError as exc:
        if debug:
            raise
        print(f"groundrun {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_status
    except KeyboardInterrupt:
        print(f"groundrun {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug, not bad input: still one line unless --debug
        if isinstance(exc, BrokenPipeError) and _stdout_closed():
            raise  # not a bug: main() stops quietly
        if debug:
            raise
        print(
            f"groundrun {args.command}: internal error: {type(exc).__name__}: {exc} (rerun with --debug for a traceback)",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":
    sys.exit(main())

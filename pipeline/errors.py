"""Errors that reach the user as one line.

Every problem with the user's input is raised as a :class:`DataError` that
names the file and where in it (line, column or key) the problem is. The CLI
prints ``str(error)`` on one line and exits with status 1; bad command-line
usage is a :class:`UsageError` (exit status 2). Solver failures are *not*
exceptions: they are statuses on result objects (see :mod:`pipeline.bslip`).
"""

from __future__ import annotations

import os


class GroundrunError(Exception):
    """Base class of the errors the CLI reports as a single line."""

    exit_status = 1


class DataError(GroundrunError):
    """A problem with an input file or value, reported with its location.

    Parameters
    ----------
    source : str or os.PathLike
        The file (or other named input, such as ``"settings"``) at fault.
    problem : str
        What is wrong, in words a technician understands.
    where : str, optional
        The location inside ``source``: ``"line 12"``, ``"column 'Fz1'"``,
        ``"key 'plates[0].calibration'"``.

    Examples
    --------
    >>> str(DataError("trial.json", "must be a positive number, got -3", where="key 'body_mass_kg'"))
    "trial.json: key 'body_mass_kg': must be a positive number, got -3"
    """

    def __init__(self, source: str | os.PathLike, problem: str, *, where: str | None = None):
        self.source = os.fspath(source)
        self.problem = problem
        self.where = where
        super().__init__(self._message())

    def __reduce__(self):
        # Picklable despite the keyword-only ``where``, so that an error raised in a
        # process-pool or dask worker (pipeline.scan) reaches the client intact.
        return (_rebuild_data_error, (type(self), self.source, self.problem, self.where))

    def _message(self) -> str:
        parts = [self.source]
        if self.where:
            parts.append(self.where)
        parts.append(self.problem)
        return ": ".join(parts)


def _rebuild_data_error(cls: type, source: str, problem: str, where: str | None) -> DataError:
    return cls(source, problem, where=where)


class CheckFinding(DataError):
    """What a heuristic plausibility check found: plausible data may trip it.

    The ``[checks]`` settings decide, per check, whether a finding refuses the
    trial (``"error"``), is reported and recorded while the trial goes on
    (``"warn"``) or is not made (``"off"``). The message carries the measured
    value and the threshold. Impossible values (a body mass beyond any bird, a
    length in the wrong unit) are plain :class:`DataError`s.

    Parameters
    ----------
    source, problem, where
        As for :class:`DataError`.
    check : str
        The check's key in the ``[checks]`` settings.
    """

    def __init__(
        self, source: str | os.PathLike, problem: str, *, check: str, where: str | None = None
    ):
        self.check = check
        super().__init__(source, problem, where=where)

    def __reduce__(self):
        return (_rebuild_check_finding, (self.source, self.problem, self.check, self.where))


def _rebuild_check_finding(
    source: str, problem: str, check: str, where: str | None
) -> CheckFinding:
    return CheckFinding(source, problem, check=check, where=where)


#: What a plausibility check may do (the values of the ``[checks]`` settings).
CHECK_ACTIONS = ("warn", "error", "off")


def check_action(checks: object, finding: DataError) -> str:
    """``"error"`` for a plain :class:`DataError`; for a :class:`CheckFinding`, its ``[checks]`` setting."""
    if not isinstance(finding, CheckFinding):
        return "error"
    return str(checks[finding.check])  # type: ignore[index]


class UsageError(GroundrunError):
    """Bad command-line usage (exit status 2)."""

    exit_status = 2

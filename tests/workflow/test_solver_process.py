"""The solver process: tasks run there give the main process's results, and nothing is lost when it fails."""

from __future__ import annotations

import functools
import math
import multiprocessing
import os
import time

import pytest

from pipeline.errors import DataError
from pipeline.workflow.solver_process import SolverProcess


def _quick(report) -> None:
    report("kernel one: ready")


def _slow_then_mark(mark, report) -> None:
    # stands for a long compilation; the mark shows that it ran to its end
    time.sleep(30)
    with open(mark, "w") as fh:
        fh.write("prepared")


def _broken(report) -> None:
    raise RuntimeError("no compiler")


def _pid_and_sum(values) -> tuple[int, float]:
    return os.getpid(), math.fsum(values)


def _refuse(path) -> None:
    raise DataError(path, "is not a map", where="variable 'gr'")


def _die_in_a_child(value):
    if multiprocessing.parent_process() is not None:
        os._exit(3)  # the solver process dies mid-task
    return value * 2


def test_a_task_runs_in_the_solver_process_and_returns_its_result():
    with SolverProcess(prepare=_quick) as solver:
        solver.submit(_pid_and_sum, [0.1] * 10)
        pid, total = solver.result()
    assert pid != os.getpid()
    assert total == math.fsum([0.1] * 10)


def test_a_task_that_fails_there_raises_its_error_here():
    with SolverProcess(prepare=_quick) as solver:
        solver.submit(_refuse, "map.nc")
        with pytest.raises(DataError, match=r"map\.nc: variable 'gr': is not a map"):
            solver.result()


def test_a_task_is_computed_here_when_the_solver_process_dies():
    notes = []
    with SolverProcess(prepare=_quick, on_note=notes.append) as solver:
        solver.submit(_die_in_a_child, 21)
        assert solver.result() == 42
    assert any("ended" in note for note in notes)


def test_a_task_is_computed_here_when_the_kernels_cannot_be_prepared():
    notes = []
    with SolverProcess(prepare=_broken, on_note=notes.append) as solver:
        solver.submit(_pid_and_sum, [1.0, 2.0])
        pid, total = solver.result()
    assert pid == os.getpid() and total == 3.0
    assert any("no compiler" in note for note in notes)


@pytest.mark.parametrize("kernel_notes", [True, False])
def test_kernel_progress_is_passed_on_only_when_asked(kernel_notes):
    notes = []
    with SolverProcess(prepare=_quick, on_note=notes.append, kernel_notes=kernel_notes) as solver:
        solver.submit(_pid_and_sum, [1.0])
        solver.result()
    assert ("kernel one: ready" in notes) is kernel_notes


def test_close_stops_a_solver_process_that_is_still_preparing(tmp_path):
    mark = tmp_path / "prepared"
    solver = SolverProcess(prepare=functools.partial(_slow_then_mark, str(mark)))
    solver.close()
    solver.close()  # a second close is harmless
    assert not solver._process.is_alive()
    assert not mark.exists()


def test_one_task_at_a_time():
    with SolverProcess(prepare=_quick) as solver:
        solver.submit(_pid_and_sum, [1.0])
        with pytest.raises(RuntimeError, match="one task at a time"):
            solver.submit(_pid_and_sum, [2.0])
        solver.result()
        with pytest.raises(RuntimeError, match="no task"):
            solver.result()

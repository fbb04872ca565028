"""The solver process: tasks run there give the main process's results, and nothing is lost when it fails."""

from __future__ import annotations

import functools
import math
import multiprocessing
import os
import time

import pytest

from pipeline.errors import DataError
from pipeline.workflow.solver_process import SolverProcess, SolverUnavailable, note, shared_work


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


def _count_to_three_then(value):
    yield from range(3)
    return value


def test_a_generator_task_hands_over_each_value_in_order_and_then_ends():
    with SolverProcess(prepare=_quick) as solver:
        solver.submit(_count_to_three_then, "done")
        assert list(solver.partials()) == [0, 1, 2]
        assert solver.result() == "done"
        solver.submit(_pid_and_sum, [1.0])
        assert solver.result()[1] == 1.0


def _take_jobs(n):
    shared = shared_work()
    taken = [shared.take_job()]
    yield "taking"
    while taken[-1] < n:
        time.sleep(0.005)
        taken.append(shared.take_job())
    return taken[:-1]


def test_the_solver_process_and_its_caller_take_each_job_exactly_once():
    n = 200
    with SolverProcess(prepare=_quick) as solver:
        solver.submit(_take_jobs, n)
        replies = solver.partials()
        assert next(replies) == "taking"  # both take jobs from here on
        here = [solver.shared.take_job()]
        while here[-1] < n:
            time.sleep(0.005)
            here.append(solver.shared.take_job())
        assert list(replies) == []
        there = solver.result()
    here = here[:-1]
    assert here and there
    assert sorted(here + there) == list(range(n))


def _log_preparation(log, report):
    with open(log, "a") as fh:
        fh.write(f"begin {os.getpid()} {'reported' if report else 'silent'}\n")
    time.sleep(0.5)
    with open(log, "a") as fh:
        fh.write(f"end {os.getpid()}\n")


def _prepare_logged(log):
    shared_work().prepare("continuation", print, get_ready=functools.partial(_log_preparation, log))
    return "prepared"


def test_a_kernel_group_is_got_ready_by_one_process_at_a_time_and_said_once(tmp_path):
    log = tmp_path / "log"
    with SolverProcess(prepare=_quick) as solver:
        solver.submit(_prepare_logged, str(log))
        solver.shared.prepare(
            "continuation", print, get_ready=functools.partial(_log_preparation, str(log))
        )
        assert solver.result() == "prepared"
        assert solver.shared.is_ready("continuation")
    lines = [line.split() for line in log.read_text().splitlines()]
    assert [line[0] for line in lines] == ["begin", "end", "begin", "end"]
    first, second = lines[0][1], lines[2][1]
    assert first != second and lines[1][1] == first and lines[3][1] == second
    # the second process loads what the first compiled, without a word
    assert lines[0][2] == "reported" and lines[2][2] == "silent"


def _hold_the_lock_and_die():
    shared_work()._compiling["continuation"].acquire()
    yield "holding"
    time.sleep(1.0)  # the reply reaches the caller
    os._exit(3)


def test_a_caller_does_not_wait_for_ever_on_a_lock_a_dead_solver_process_held():
    with SolverProcess(prepare=_quick) as solver:
        solver.submit(_hold_the_lock_and_die)
        assert next(solver.partials()) == "holding"
        prepared = []
        solver.shared.prepare(
            "continuation", keep_waiting=solver.is_alive, get_ready=prepared.append
        )
        assert prepared == [None]
        with pytest.raises(SolverUnavailable, match="ended"):
            solver.wait_until(lambda: False)


def _hold_continuation_until(flag):
    def get_ready(report):
        note("holding continuation")
        deadline = time.monotonic() + 60.0
        while not os.path.exists(flag) and time.monotonic() < deadline:
            time.sleep(0.05)

    shared_work().prepare("continuation", get_ready=get_ready)
    return "prepared"


def test_a_caller_that_need_not_wait_skips_a_group_the_solver_process_is_compiling(tmp_path):
    flag = tmp_path / "done"
    notes = []
    with SolverProcess(prepare=_quick, on_note=notes.append) as solver:
        solver.submit(_hold_continuation_until, str(flag))
        solver.wait_until(lambda: "holding continuation" in notes)
        prepared = []
        shared = solver.shared
        assert shared.prepare("continuation", wait=False, get_ready=prepared.append) is False
        assert prepared == [] and not shared.is_ready("continuation")
        # each group has its own lock: another group is got ready meanwhile
        assert shared.prepare("paper", get_ready=prepared.append) is True
        assert prepared == [None] and not shared.is_ready("continuation")
        flag.write_text("")
        assert solver.result() == "prepared"
        assert shared.is_ready("continuation")

"""The overlay computed by the solver process and the main process together.

``groundrun run`` gives the overlay (:func:`pipeline.workflow.overlay.overlay_layers`) to its
solver process (:mod:`pipeline.workflow.solver_process`) as soon as the trials are processed.
The solver process (:func:`overlay_task`) finds the birds' fixed points, hands them over,
computes the slices behind them, and then takes the margins' continuations
(:func:`pipeline.maps.boundary.margin_branch_edges`) one at a time from the counter it shares
with the main process. The main process (:func:`collect_overlay`), once its statistics and
figures are done, compiles the search's "paper" half (unless the solver process has begun it)
and the continuation kernels, or loads them -- while the solver process may still be compiling
the search's other half, each process on its own core -- and takes continuations from the
same counter until none is left. Each continuation is computed once, by either process, with the
same code on the same inputs, so the tables are those of :func:`overlay_layers` in one process.

Whatever the solver process cannot deliver (it died, or a step failed there) is computed in
the main process, so that an error is raised there as without the solver process.
"""

from __future__ import annotations

from collections.abc import Callable

import pandas as pd

from pipeline.maps.boundary import margin_branch_edges, margins_table_from_edges
from pipeline.workflow import overlay
from pipeline.workflow.solver_process import SolverProcess, SolverUnavailable, note, shared_work


class RecordedSlices:
    """A ``slice_at_gr`` (:func:`pipeline.workflow.overlay.overlay_panels`) that keeps each slice it gives."""

    def __init__(self, slice_at_gr: Callable):
        self._slice_at_gr = slice_at_gr
        self.slices: list = []

    def __call__(self, gr: float, band_points: pd.DataFrame):
        found = self._slice_at_gr(gr, band_points)
        self.slices.append((float(gr), found))
        return found


def replayed_slices(slices: list) -> Callable:
    """A ``slice_at_gr`` that gives back recorded slices in their order (same calls, same GRs)."""
    remaining = iter(slices)

    def slice_at_gr(gr, band_points):
        recorded_gr, found = next(remaining)
        if recorded_gr != float(gr):  # pragma: no cover - the same table asks the same questions
            raise RuntimeError(f"slice at GR {gr} asked for, {recorded_gr} recorded")
        return found

    return slice_at_gr


def overlay_task(trial_table: pd.DataFrame, *, map_path=None, uncertainty=None):
    """The solver process's part of the overlay (a generator: :class:`SolverProcess` hands over each value).

    Yields ``("solved", SolvedBirds)``, then ``("slices", (uncertainty columns or None,
    recorded slices))``, then ``("edges", (index, edges))`` for each margin continuation it
    took from the shared counter.
    """
    solved = overlay.solve_birds(trial_table)
    yield "solved", solved
    extra = None
    points = solved.points
    if uncertainty is not None and uncertainty[1]:
        extra = overlay.uncertainty_columns(points, *uncertainty)
        points = pd.concat([points, extra], axis=1)
    recorder = RecordedSlices(overlay.slice_function(trial_table, map_path=map_path))
    overlay.overlay_panels(points, recorder)
    yield "slices", (extra, recorder.slices)
    branches = [b for point in overlay.margin_branches_of(solved) for b in point]
    shared = shared_work()
    if not branches or shared is None:
        return
    index = shared.take_job()
    if index < len(branches):
        shared.prepare("continuation", note)
    while index < len(branches):
        yield "edges", (index, margin_branch_edges(branches[index]))
        index = shared.take_job()


def collect_overlay(
    solver: SolverProcess,
    trial_table: pd.DataFrame,
    *,
    map_path=None,
    uncertainty=None,
    draw: Callable[[pd.DataFrame, list], object] | None = None,
):
    """The overlay (points, panels) of :func:`overlay_task` in ``solver``, with this process's help.

    Call once this process has nothing else to do: once the solver process has the
    integrator that every other kernel calls, it compiles here the search's "paper" group
    (unless the solver process is at it or done with it: it then loads it from the cache)
    and gets the continuation kernels ready (compiled, saying so through ``solver.on_note``
    when ``solver.kernel_notes``, or loaded), then computes margin continuations until none
    is left, and assembles what both processes computed.

    Parameters
    ----------
    solver : SolverProcess
        Running :func:`overlay_task` on ``trial_table``, ``map_path`` and ``uncertainty``.
    draw : callable, optional
        ``draw(points, panels)``, called once: as soon as the panels are known (while the
        solver process still computes margins; ``points`` may then lack the margin columns,
        which the figure does not show), else with the final points and panels.

    Returns
    -------
    points, panels
        As :func:`pipeline.workflow.overlay.overlay_layers`.
    """
    shared = solver.shared
    on_note = solver.on_note
    kernel_notes = on_note if solver.kernel_notes else None
    try:
        # the kernels left call the integrator, compiled first in the solver process
        solver.wait_until(lambda: shared.is_ready("map"))
        solver.poll()  # its notes so far are said before this process's own
        if not shared.is_ready("paper"):
            # half of the search, while the solver process compiles the other half
            shared.prepare("paper", kernel_notes, wait=False)
        if _may_have_margins(trial_table):
            shared.prepare("continuation", kernel_notes, keep_waiting=lambda: _still_there(solver))
        solved = _next(solver, "solved")
    except SolverUnavailable as why:
        on_note(f"{why}; computing here")
        points, panels = overlay.overlay_layers(
            trial_table, map_path=map_path, uncertainty=uncertainty
        )
        if draw is not None:
            draw(points, panels)
        return points, panels
    per_point = overlay.margin_branches_of(solved)
    branches = [b for point in per_point for b in point]
    edges: dict[int, tuple] = {}
    received: dict[str, object] = {}
    available = True

    def take_replies(block: bool) -> None:
        nonlocal available
        if not available:
            return
        try:
            for kind, value in solver.partials(block=block):
                if kind == "edges":
                    edges[value[0]] = value[1]
                else:
                    received[kind] = value
        except SolverUnavailable as why:
            available = False
            on_note(f"{why}; computing the rest here")

    drawn = draw is None

    def draw_early() -> None:
        # the figure shows no margins: drawn here while the solver process computes them
        nonlocal drawn
        if not drawn and "slices" in received:
            extra, slices = received["slices"]
            points = solved.points if extra is None else pd.concat([solved.points, extra], axis=1)
            draw(points, overlay.overlay_panels(points, replayed_slices(slices)))
            drawn = True

    while True:
        take_replies(block=False)
        draw_early()
        index = shared.take_job()
        if index >= len(branches):
            break
        edges[index] = margin_branch_edges(branches[index])
    take_replies(block=True)  # until the solver process's task is over (or it is not there)
    draw_early()
    for index in range(len(branches)):
        if index not in edges:  # taken by a solver process that did not deliver it
            edges[index] = margin_branch_edges(branches[index])
    margins = margins_table_from_edges(per_point, [edges[i] for i in range(len(branches))])
    points = overlay.with_margins(solved, margins)
    if "slices" in received:
        extra, slices = received["slices"]
        slice_at_gr = replayed_slices(slices)
    else:
        extra = None
        if uncertainty is not None and uncertainty[1]:
            extra = overlay.uncertainty_columns(points, *uncertainty)
        slice_at_gr = overlay.slice_function(trial_table, map_path=map_path)
    if extra is not None:
        points = pd.concat([points, extra], axis=1)
    panels = overlay.overlay_panels(points, slice_at_gr)
    if not drawn:
        draw(points, panels)
    return points, panels


def _next(solver: SolverProcess, wanted: str):
    for kind, value in solver.partials(block=True):
        if kind == wanted:
            return value
    raise SolverUnavailable(f"the solver process's task ended without {wanted!r}")


def _still_there(solver: SolverProcess) -> bool:
    try:
        solver.poll()
    except SolverUnavailable:
        return False
    return solver.is_alive()


def _may_have_margins(trial_table: pd.DataFrame) -> bool:
    # a bird without usable parameters is never inside, and has no margins
    k, p, g = (pd.to_numeric(trial_table[c], errors="coerce") for c in ("k_hat", "phi0_deg", "gr"))
    return bool((k.notna() & p.notna() & (g > 0) & (k > 1)).any())

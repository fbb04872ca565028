"""The overlay shared by the solver process and the main process: the tables of one process, whatever fails."""

from __future__ import annotations

import os
import time

import numpy as np
import pandas as pd
import pytest

from pipeline.errors import DataError
from pipeline.maps.boundary import MARGIN_COLUMNS
from pipeline.workflow import overlay
from pipeline.workflow.background_overlay import collect_overlay, overlay_task
from pipeline.workflow.solver_process import SolverProcess, shared_work

#: Two birds inside the periodic domain (one of them a bundled example's), one outside.
BIRDS = pd.DataFrame(
    {
        "trial_id": ["inside", "example", "outside"],
        "animal_id": ["A", "B", "A"],
        "k_hat": [5.3, 6.313754369065094, 2.0],
        "phi0_deg": [65.0, 67.39991144103915, 45.0],
        "gr": [3.0, 1.658197145958645, 1.0],
        "psi": [1.3, 1.6, 1.3],
    }
)


def _uncertainty():
    # intervals and three Monte Carlo draws per bird, around its own point
    trials = BIRDS[["trial_id"]].copy()
    for name, source in (("k_hat_mean", "k_hat"), ("phi0_deg", "phi0_deg"), ("gr_mean", "gr")):
        trials[f"{name}_ci_low"] = BIRDS[source] * 0.98
        trials[f"{name}_ci_high"] = BIRDS[source] * 1.02
    draws = {
        row.trial_id: pd.DataFrame(
            {
                "k_hat_mean": row.k_hat * np.array([0.99, 1.0, 1.01]),
                "phi0_deg": row.phi0_deg * np.array([1.0, 0.99, 1.01]),
                "gr_mean": row.gr * np.array([1.01, 1.0, 0.99]),
            }
        )
        for row in BIRDS.itertuples()
    }
    return trials, draws


def _assert_same_overlay(got, expected):
    points, panels = got
    ref_points, ref_panels = expected
    pd.testing.assert_frame_equal(points, ref_points, check_exact=True)
    assert len(panels) == len(ref_panels) > 0
    for panel, ref in zip(panels, ref_panels):
        assert (panel.gr_low, panel.gr_high) == (ref.gr_low, ref.gr_high)
        pd.testing.assert_frame_equal(panel.points, ref.points, check_exact=True)
        for mine, theirs in [(panel.background, ref.background)] + [
            (panel.own_slices[key], ref.own_slices[key]) for key in ref.own_slices
        ]:
            assert mine.gr == theirs.gr
            np.testing.assert_array_equal(mine.k_hat, theirs.k_hat)
            np.testing.assert_array_equal(mine.phi0_deg, theirs.phi0_deg)
            np.testing.assert_array_equal(mine.psi, theirs.psi)
        assert set(panel.own_slices) == set(ref.own_slices)


@pytest.fixture(scope="module")
def in_one_process():
    uncertainty = _uncertainty()
    return (
        overlay.overlay_layers(BIRDS),
        overlay.overlay_layers(BIRDS, uncertainty=uncertainty),
        uncertainty,
    )


def test_the_overlay_shared_by_two_processes_is_the_one_computed_in_one(in_one_process):
    alone, _, _ = in_one_process
    assert alone[0]["inside"].tolist() == [True, True, False]
    assert alone[0]["margin_nearest_edge"].iloc[0] == "k_hat+ flight_onset"
    drawn = []
    with SolverProcess() as solver:
        solver.submit(overlay_task, BIRDS)
        shared = collect_overlay(solver, BIRDS, draw=lambda *layers: drawn.append(layers))
    _assert_same_overlay(shared, alone)
    # the figure is drawn once, maybe before the margins are in: it shows everything else
    assert len(drawn) == 1
    points, panels = drawn[0]
    without = [c for c in alone[0].columns if c not in MARGIN_COLUMNS]
    pd.testing.assert_frame_equal(points[without], alone[0][without], check_exact=True)
    assert [p.background.gr for p in panels] == [p.background.gr for p in alone[1]]


def test_the_shared_overlay_keeps_the_monte_carlo_columns_in_their_place(in_one_process):
    _, alone, uncertainty = in_one_process
    assert "draws_inside_share" in alone[0] and "k_hat_ci_low" in alone[1][0].points
    with SolverProcess() as solver:
        solver.submit(overlay_task, BIRDS, uncertainty=uncertainty)
        shared = collect_overlay(solver, BIRDS, uncertainty=uncertainty)
    _assert_same_overlay(shared, alone)


def _wait_for_the_callers_paper_half(report):
    # a solver process that has the integrator and leaves the search's paper half to its caller
    shared = shared_work()
    shared.mark_ready("map")
    deadline = time.monotonic() + 120.0
    while not shared.is_ready("paper"):
        if time.monotonic() > deadline:
            raise RuntimeError("the caller did not get the paper half ready")
        time.sleep(0.05)


def test_the_main_process_gets_half_of_the_search_ready_for_the_solver_process(in_one_process):
    alone, _, _ = in_one_process
    notes = []
    with SolverProcess(prepare=_wait_for_the_callers_paper_half, on_note=notes.append) as solver:
        solver.submit(overlay_task, BIRDS)
        shared = collect_overlay(solver, BIRDS)
        assert solver.shared.is_ready("paper")
    _assert_same_overlay(shared, alone)
    # the solver process got its kernels ready and computed its part (nothing computed here)
    assert not any("here" in note for note in notes)


def _solve_then_die(trial_table):
    yield "solved", overlay.solve_birds(trial_table)
    time.sleep(1.0)  # the reply reaches the caller
    os._exit(3)


def test_what_a_dying_solver_process_did_not_deliver_is_computed_here(in_one_process):
    alone, _, _ = in_one_process
    notes = []
    with SolverProcess(on_note=notes.append) as solver:
        solver.submit(_solve_then_die, BIRDS)
        shared = collect_overlay(solver, BIRDS)
    _assert_same_overlay(shared, alone)
    assert any("ended" in note and "here" in note for note in notes)


def test_a_step_that_fails_in_the_solver_process_raises_its_error_here(tmp_path):
    not_a_map = tmp_path / "map.nc"
    not_a_map.write_text("not a dataset\n")
    notes = []
    with SolverProcess(on_note=notes.append) as solver:
        solver.submit(overlay_task, BIRDS, map_path=not_a_map)
        with pytest.raises(DataError, match=r"map\.nc"):
            collect_overlay(solver, BIRDS, map_path=not_a_map)
    assert any("DataError" in note for note in notes)

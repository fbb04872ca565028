"""The paper's ten-start seeding as compiled for the maps (pipeline/bslip/paper_search.py)."""

from __future__ import annotations

import math

import numpy as np

from pipeline.bslip import search_common
from pipeline.bslip.paper_search import paper_search, paper_search_linearised
from pipeline.maps.periodic import option_vectors


def _buffers(iopt):
    m = int(iopt[search_common.IO_MAXEV])
    return np.zeros(m, dtype=np.int64), np.zeros(m), np.zeros((m, 4)), np.zeros((m, 2))


def test_returned_dp_is_the_linearisation_at_the_first_solution_and_results_match_paper_search():
    iopt, fopt = option_vectors({})
    ev = _buffers(iopt)
    for k_hat, phi0_deg, energy in [(5.3, 65.0, 10.0), (7.0, 70.0, 12.0), (3.0, 55.0, 4.0)]:
        angle = math.radians(phi0_deg)
        sols = np.full((8, 2), np.nan)
        dp = np.full(7, np.nan)
        got = paper_search_linearised(k_hat, angle, energy, 0, iopt, fopt, sols, dp, *ev)
        plain_sols = np.full((8, 2), np.nan)
        assert got == paper_search(k_hat, angle, energy, 0, iopt, fopt, plain_sols, *ev)
        np.testing.assert_array_equal(sols, plain_sols)
        if got[1] == 0:
            continue
        direct = search_common.linearise(sols[0, 0], sols[0, 1], energy, 0, angle, k_hat, iopt, fopt, *ev)  # fmt: skip
        assert tuple(dp) == tuple(float(v) for v in direct)

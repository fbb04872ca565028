"""The shared kernels of the compiled fixed-point searches against the solver's Python path and analytic bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.bslip import search_common as S
from pipeline.bslip.constants import STABILITY_TYPES
from pipeline.bslip.fixed_point import classify_stability, eigenvalues_2x2
from pipeline.bslip.model import ltp_height_bounds


def test_admissible_interval_is_conditions_one_and_two_and_the_touchdown_bound():
    for k_hat, phi0_deg, energy in [(5.3, 65.0, 10.0), (2.0, 70.0, 3.0), (9.0, 45.0, 9.0)]:
        status, low, high = S.admissible_interval(k_hat, math.radians(phi0_deg), energy, 0, 0)
        bounds = ltp_height_bounds(k_hat, energy)
        lo = max(bounds[0], k_hat * math.cos(math.radians(phi0_deg)))
        if lo >= bounds[1]:
            assert status == S.ST_TOUCHDOWN_IMPOSSIBLE
        else:
            assert status == S.ST_OK
            assert low == pytest.approx(lo, abs=1e-15) and high == pytest.approx(
                bounds[1], abs=1e-15
            )
    # 2E - 2k + 1 <= 0: nothing admissible
    assert S.admissible_interval(10.0, 1.0, 8.0, 0, 0)[0] == S.ST_NO_ADMISSIBLE_LTP
    # fixed attack: the CoM must start below the touch-down height k sin(alpha0)
    status, low, high = S.admissible_interval(5.3, math.radians(40.0), 10.0, 1, 0)
    assert high == pytest.approx(5.3 * math.sin(math.radians(40.0)))


def test_energy_at_fixed_gr_is_the_ltp_energy_of_that_speed():
    k_hat, y, gr = 5.3, 4.0, 2.5
    psi = k_hat - y
    assert S.energy_for(y, k_hat, 10.0, S.ENERGY_MODE_ENERGY) == 10.0
    assert S.energy_for(y, k_hat, gr, S.ENERGY_MODE_GR) == pytest.approx(
        y + gr * gr / 2 + psi * psi / 2, rel=1e-15
    )


matrices = st.lists(st.floats(-3, 3, allow_nan=False), min_size=4, max_size=4)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(matrices)
def test_stability_code_and_eigenvalues_match_the_solver(values):
    J = np.array(values).reshape(2, 2)
    l1r, l1i, l2r, l2i = S.eigen2(J)
    ref = eigenvalues_2x2(J.tolist())
    assert complex(l1r, l1i) == ref[0] and complex(l2r, l2i) == ref[1]
    assert STABILITY_TYPES[S.classify_code(l1r, l1i, l2r, l2i)] == classify_stability(ref)


def test_fixed_point_and_the_maps_build_the_same_exhaustive_search_options():
    import importlib

    from pipeline.maps import periodic

    fp = importlib.import_module("pipeline.bslip.fixed_point")
    for policy, angle in (("aperture", {"phi0_deg": 60.0}), ("attack", {"alpha0_deg": 50.0})):
        ctx = fp._context(
            5.0, 9.0, policy, angle.get("phi0_deg"), angle.get("alpha0_deg"), "fast", "both",
            None, {}, {}, None,
        )  # fmt: skip
        iopt, fopt = fp._search_vectors(ctx)
        maps = {"search": "exhaustive", "newton_all_seeds": False}
        iopt_m, fopt_m = periodic.option_vectors({"maps": maps}, policy=policy)
        assert iopt.tolist() == iopt_m.tolist()
        assert fopt.tolist() == fopt_m.tolist()
        assert iopt[S.IO_SEARCH] == S.SEARCH_EXHAUSTIVE
